//! The fleet link in the CLI: `dexterc run --fleet zenoh|ros2` (the run's
//! world is the robots' agents on the network) and `dexterc robot` (an
//! agent that plays its robots in a simulator of its own).

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use dexter_fleet::agent::{self, AgentOptions};
use dexter_fleet::bus::{Middleware, Rmw};
use dexter_fleet::link::{FleetLink, FleetOptions};
use dexter_runtime::run::world::World;

use crate::run::LinkArgs;

/// Where the planner listens unless told otherwise, and where agents connect.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// The middleware: dexter's own keys, or ROS 2 in the domain
/// `ROS_DOMAIN_ID` names (0 when unset) over the transport
/// `RMW_IMPLEMENTATION` names (`rmw_zenoh_cpp` when unset, a DDS one for
/// DDS), as ROS's own tools read them.
fn middleware(ros2: bool) -> Result<Middleware, String> {
    if !ros2 {
        return Ok(Middleware::Zenoh);
    }
    let set = |name: &str| std::env::var(name).ok().filter(|text| !text.trim().is_empty());
    let domain = match set("ROS_DOMAIN_ID") {
        Some(text) => match text.trim().parse::<u16>() {
            Ok(domain) if domain <= 232 => domain,
            _ => return Err(format!("ROS_DOMAIN_ID is `{text}`: a ROS domain is a number from 0 to 232")),
        },
        None => 0,
    };
    let rmw = match set("RMW_IMPLEMENTATION").as_deref().map(str::trim) {
        None | Some("rmw_zenoh_cpp") => Rmw::Zenoh,
        Some("rmw_fastrtps_cpp" | "rmw_fastrtps_dynamic_cpp" | "rmw_cyclonedds_cpp" | "rmw_connextdds") => {
            Rmw::Dds
        }
        Some(other) => {
            return Err(format!(
                "RMW_IMPLEMENTATION is `{other}`: dexter speaks rmw_zenoh_cpp (Zenoh) or DDS (rmw_fastrtps_cpp, \
                 rmw_fastrtps_dynamic_cpp, rmw_cyclonedds_cpp, rmw_connextdds)"
            ));
        }
    };
    Ok(Middleware::Ros2 { domain, rmw })
}

/// The endpoints a side opens when it was given none: the default one over
/// Zenoh, none over DDS, which discovers its peers.
fn endpoints_or(middleware: &Middleware, given: &[String], others: &[String]) -> Vec<String> {
    let discovered = matches!(middleware, Middleware::Ros2 { rmw: Rmw::Dds, .. });
    if given.is_empty() && others.is_empty() && !discovered {
        vec![DEFAULT_ENDPOINT.into()]
    } else {
        given.to_vec()
    }
}

/// The planner's side: waits for the agents, then is the run's world.
pub fn open(
    link: &LinkArgs,
    mission: &str,
    robots: Vec<String>,
    pace: f64,
    scenario: &str,
    quiet: bool,
) -> Result<Box<dyn World>, String> {
    if !(link.join_timeout.is_finite() && (0.0..=86_400.0).contains(&link.join_timeout)) {
        return Err("--join-timeout must be a number of seconds from 0 to 86400".into());
    }
    let scenario: serde_json::Value =
        serde_json::from_str(scenario).map_err(|e| format!("the scenario is not JSON: {e}"))?;
    let middleware = middleware(link.ros2)?;
    let listen = endpoints_or(&middleware, &link.listen, &link.connect);
    if !quiet {
        let (over, on) = match &middleware {
            Middleware::Zenoh => ("", None),
            Middleware::Ros2 { rmw: Rmw::Zenoh, .. } => (" over ROS 2", None),
            Middleware::Ros2 { domain, rmw: Rmw::Dds } => {
                (" over ROS 2", Some(format!("DDS, domain {domain}")))
            }
        };
        let on =
            on.unwrap_or_else(|| listen.iter().chain(&link.connect).cloned().collect::<Vec<_>>().join(", "));
        eprintln!(
            "fleet: mission `{mission}`{over} on {on}, waiting up to {:.0} s for {} robots",
            link.join_timeout,
            robots.len()
        );
    }
    let options = FleetOptions {
        mission: mission.to_string(),
        robots,
        pace,
        scenario,
        join_timeout: Duration::from_secs_f64(link.join_timeout),
        middleware,
        listen,
        connect: link.connect.clone(),
    };
    let fleet = FleetLink::start(options, &mut |line| {
        if !quiet {
            eprintln!("fleet: {line}");
        }
    })?;
    Ok(Box::new(fleet))
}

/// What `dexterc robot` was asked.
pub struct RobotArgs<'a> {
    pub ids: &'a [String],
    pub mission: Option<&'a str>,
    pub connect: &'a [String],
    pub listen: &'a [String],
    pub ros2: bool,
    pub sim: &'a str,
}

/// Exit codes: 0 stopped by a signal (Ctrl-C), 2 unusable options or no
/// session.
pub fn robot(args: &RobotArgs) -> ExitCode {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let runtime = match tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_io().build() {
        Ok(runtime) => runtime,
        Err(e) => {
            eprintln!("error: cannot start the runtime: {e}");
            return ExitCode::from(2);
        }
    };
    runtime.spawn(async move {
        while tokio::signal::ctrl_c().await.is_ok() {
            if flag.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        }
    });
    let middleware = match middleware(args.ros2) {
        Ok(middleware) => middleware,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let connect = endpoints_or(&middleware, args.connect, args.listen);
    let options = AgentOptions {
        robots: args.ids.to_vec(),
        mission: args.mission.map(str::to_string),
        middleware,
        listen: args.listen.to_vec(),
        connect,
        tick: Duration::from_millis(20),
    };
    let sim = args.sim.to_string();
    let mut open_world = |scenario: &serde_json::Value| -> Result<Box<dyn World>, String> {
        let world = crate::run::SimWorld::open(&sim, &scenario.to_string(), 0.0)?;
        Ok(Box::new(world) as Box<dyn World>)
    };
    let mut log = |line: &str| eprintln!("agent: {line}");
    match agent::serve(&options, &mut open_world, &mut log, &|| stop.load(Ordering::SeqCst)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
