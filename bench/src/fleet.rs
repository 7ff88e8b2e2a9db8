//! The fleet link's speed on loopback.
//!
//! - Plan-to-status round trip with 50 robot agents (Zenoh sessions in this
//!   process, each answering its commands with a status at once): p50, p99
//!   and worst, against a plain TCP echo of the same bytes on loopback, in
//!   the same run; and the same over ROS 2 topics (`bus::ros2`, CDR, one
//!   ROS context per agent, each answering from a thread of its own), as
//!   `rmw_zenoh` carries them and over DDS.
//! - Scenario I with three `dexterc robot` agents against the simulator-only
//!   run at the same pace (both in real time), and the simulator-only run
//!   as fast as it goes.
//!
//! `cargo build --release && cargo run --release -p dexter-bench --bin bench-fleet [ROUND_TRIPS]`

mod binary;

use binary::{dexterc, root};

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use dexter_fleet::bus::ros2::{DdsRosBus, RosBus, Transport, ZenohRosBus};
use dexter_fleet::protocol::{self, Commands, SCHEMA, Status, WireCommand};
use dexter_fleet::zenoh::Wait;

const ROBOTS: usize = 50;
const MISSION: &str = "bench";

fn main() {
    let trips: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(5000);
    println!("fleet link, loopback, {ROBOTS} agents, {trips} round trips");
    let zenoh = zenoh_round_trips(trips);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let ros = ros2_round_trips(trips, |planner| {
        let (listen, connect) =
            if planner { (&[endpoint.clone()][..], &[][..]) } else { (&[][..], &[endpoint.clone()][..]) };
        ZenohRosBus::open(0, listen, connect)
    });
    // A domain of its own, out of the way of a ROS graph on domain 0.
    let dds = ros2_round_trips(trips, |_| DdsRosBus::open(97));
    let tcp = tcp_round_trips(trips, zenoh.1);
    let (z, r, d, t) = (summary(&zenoh.0), summary(&ros), summary(&dds), summary(&tcp));
    println!("  {:<34} {:>9} {:>9} {:>9}", "", "p50 ms", "p99 ms", "max ms");
    println!("  {:<34} {:>9.3} {:>9.3} {:>9.3}", "zenoh commands -> status", z[0], z[1], z[2]);
    println!("  {:<34} {:>9.3} {:>9.3} {:>9.3}", "ros 2 (rmw_zenoh) plan -> status", r[0], r[1], r[2]);
    println!("  {:<34} {:>9.3} {:>9.3} {:>9.3}", "ros 2 (dds) plan -> status", d[0], d[1], d[2]);
    println!("  {:<34} {:>9.3} {:>9.3} {:>9.3}", "tcp echo (baseline)", t[0], t[1], t[2]);
    println!("  ratio zenoh / tcp: p50 {:.1}x, p99 {:.1}x (target p99 < 5 ms)", z[0] / t[0], z[1] / t[1]);
    println!("  ratio ros 2 (rmw_zenoh) / tcp: p50 {:.1}x, p99 {:.1}x", r[0] / t[0], r[1] / t[1]);
    println!("  ratio ros 2 (dds) / tcp: p50 {:.1}x, p99 {:.1}x", d[0] / t[0], d[1] / t[1]);
    scenario_i();
}

/// p50, p99 and worst, in ms.
fn summary(samples: &[f64]) -> [f64; 3] {
    let mut sorted = samples.to_vec();
    sorted.sort_by(f64::total_cmp);
    let at = |q: f64| sorted[((sorted.len() - 1) as f64 * q).round() as usize];
    [at(0.5), at(0.99), *sorted.last().unwrap()]
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// The commands of every round trip, numbered `seq`.
fn message(seq: u64) -> Commands {
    Commands {
        schema: SCHEMA.into(),
        run: "bench".into(),
        seq,
        time: 0.0,
        commands: vec![
            WireCommand::MoveTo { x: 12.5, y: -3.0 },
            WireCommand::Start { subtask: "fly:s1".into() },
        ],
    }
}

/// An agent's answer to `commands`: a status carrying their sequence number.
fn answer(robot: &str, commands: Commands) -> Status {
    Status {
        schema: SCHEMA.into(),
        run: commands.run,
        robot: robot.into(),
        agent: "bench".into(),
        time: commands.seq as f64,
        pose: Some([0.0, 0.0]),
        subtasks: Vec::new(),
        detections: Vec::new(),
        failed: false,
        refused: Vec::new(),
    }
}

/// Round-trip times (ms) and the size of the command message.
fn zenoh_round_trips(trips: usize) -> (Vec<f64>, usize) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let planner = dexter_fleet::open_session(std::slice::from_ref(&endpoint), &[]).unwrap();
    let status = planner.declare_subscriber(protocol::all_status_key(MISSION)).wait().unwrap();
    // Each agent answers a command at once.
    let mut agents = Vec::new();
    for r in 0..ROBOTS {
        let session = dexter_fleet::open_session(&[], std::slice::from_ref(&endpoint)).unwrap();
        let robot = format!("robot_{r}");
        let reply = session.clone();
        let key = protocol::status_key(MISSION, &robot);
        let name = robot.clone();
        let subscriber = session
            .declare_subscriber(protocol::commands_key(MISSION, &robot))
            .callback(move |sample| {
                let Ok(commands) = protocol::decode::<Commands>(&sample.payload().to_bytes()) else { return };
                let _ = reply.put(key.clone(), protocol::encode(&answer(&name, commands))).wait();
            })
            .wait()
            .unwrap();
        agents.push((session, subscriber));
    }
    let size = protocol::encode(&message(0)).len();
    // Until every agent answers (the routes are set up).
    let mut seq = 0u64;
    for r in 0..ROBOTS {
        loop {
            seq += 1;
            planner
                .put(protocol::commands_key(MISSION, &format!("robot_{r}")), protocol::encode(&message(seq)))
                .wait()
                .unwrap();
            if wait_for(&status, seq, Duration::from_millis(200)) {
                break;
            }
        }
    }
    let mut times = Vec::with_capacity(trips);
    for i in 0..trips {
        seq += 1;
        let key = protocol::commands_key(MISSION, &format!("robot_{}", i % ROBOTS));
        let sent = Instant::now();
        planner.put(key, protocol::encode(&message(seq))).wait().unwrap();
        assert!(wait_for(&status, seq, Duration::from_secs(5)), "no answer to command {seq}");
        times.push(sent.elapsed().as_secs_f64() * 1000.0);
    }
    (times, size)
}

/// The same round trips over ROS 2 topics, through the fleet's own bus on
/// both ends: the planner's `Plan` out, the agent's `Status` back, over the
/// transport `open` gives (planner first: as `rmw_zenoh`, the agents connect
/// to it; over DDS, they discover it).
fn ros2_round_trips<T: Transport>(
    trips: usize,
    open: impl Fn(bool) -> Result<RosBus<T>, String>,
) -> Vec<f64> {
    use dexter_fleet::bus::{Bus, Heard};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};

    let mut planner = open(true).unwrap();
    let robots: Vec<String> = (0..ROBOTS).map(|r| format!("robot_{r}")).collect();
    planner.watch_robots(MISSION, &robots).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let agents: Vec<_> = robots
        .iter()
        .map(|robot| {
            let mut bus = open(false).unwrap();
            bus.serve(MISSION, robot).unwrap();
            let (robot, stop) = (robot.clone(), stop.clone());
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let Some(Heard::Commands { commands, .. }) = bus.next_heard(Duration::from_millis(50))
                    else {
                        continue;
                    };
                    let _ = bus.send_status(MISSION, &answer(&robot, commands));
                }
            })
        })
        .collect();
    let mut seq = 0u64;
    let mut round_trip = |planner: &mut RosBus<T>, robot: &str, limit: Duration| {
        seq += 1;
        let sent = Instant::now();
        planner.send_commands(MISSION, robot, &message(seq)).unwrap();
        let until = sent + limit;
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            if let Some(Heard::Status { status, .. }) = planner.next_heard(left)
                && status.time == seq as f64
            {
                return Some(sent.elapsed().as_secs_f64() * 1000.0);
            }
        }
        None
    };
    // Until every agent answers (the routes are set up).
    for robot in &robots {
        while round_trip(&mut planner, robot, Duration::from_millis(200)).is_none() {}
    }
    let times = (0..trips)
        .map(|i| {
            round_trip(&mut planner, &robots[i % ROBOTS], Duration::from_secs(5))
                .expect("an agent did not answer")
        })
        .collect();
    stop.store(true, Ordering::Relaxed);
    for agent in agents {
        agent.join().unwrap();
    }
    times
}

fn wait_for(
    status: &dexter_fleet::zenoh::pubsub::Subscriber<
        dexter_fleet::zenoh::handlers::FifoChannelHandler<dexter_fleet::zenoh::sample::Sample>,
    >,
    seq: u64,
    limit: Duration,
) -> bool {
    let until = Instant::now() + limit;
    while let Some(left) = until.checked_duration_since(Instant::now()) {
        match status.recv_timeout(left) {
            Ok(Some(sample)) => {
                if protocol::decode::<Status>(&sample.payload().to_bytes())
                    .is_ok_and(|s| s.time == seq as f64)
                {
                    return true;
                }
            }
            _ => return false,
        }
    }
    false
}

/// A TCP echo of `size` bytes on loopback, round-trip times (ms).
fn tcp_round_trips(trips: usize, size: usize) -> Vec<f64> {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let address = listener.local_addr().unwrap();
    let echo = std::thread::spawn(move || {
        let (mut stream, _) = listener.accept().unwrap();
        stream.set_nodelay(true).unwrap();
        let mut buffer = vec![0u8; size];
        while stream.read_exact(&mut buffer).is_ok() {
            if stream.write_all(&buffer).is_err() {
                break;
            }
        }
    });
    let mut stream = TcpStream::connect(address).unwrap();
    stream.set_nodelay(true).unwrap();
    let payload = vec![b'x'; size];
    let mut back = vec![0u8; size];
    let mut times = Vec::with_capacity(trips);
    for _ in 0..trips {
        let sent = Instant::now();
        stream.write_all(&payload).unwrap();
        stream.read_exact(&mut back).unwrap();
        times.push(sent.elapsed().as_secs_f64() * 1000.0);
    }
    drop(stream);
    echo.join().unwrap();
    times
}

fn spawn(args: &[&str]) -> Child {
    Command::new(dexterc())
        .current_dir(root())
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// Wall seconds of a run, and its metrics.
fn timed_run(extra: &[&str], metrics: &Path) -> (f64, serde_json::Value) {
    let began = Instant::now();
    let mut args = vec![
        "run",
        "missions/industrial_emergency.dx",
        "--seed",
        "7",
        "--metrics",
        metrics.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let status = spawn(&args).wait().unwrap();
    let wall = began.elapsed().as_secs_f64();
    let metrics = std::fs::read_to_string(metrics).ok().and_then(|t| serde_json::from_str(&t).ok());
    if !status.success() {
        eprintln!("bench-fleet: dexterc run {} ended with {status}", extra.join(" "));
    }
    (wall, metrics.unwrap_or_default())
}

fn scenario_i() {
    let dir = std::env::temp_dir().join(format!("dexter-bench-fleet-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let metrics = dir.join("metrics.json");
    let pace = "25";
    let (fast, _) = timed_run(&[], &metrics);
    let (sim, sim_metrics) = timed_run(&["--pace", pace, "--plan-time", "0.05"], &metrics);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let groups: [&[&str]; 3] = [
        &["manipulation_uav_1", "suppression_uav_1", "transport_ugv_1", "firefighting_ugv_1"],
        &["manipulation_uav_2", "transport_ugv_2"],
        &["suppression_uav_2", "firefighting_ugv_2"],
    ];
    let mut agents: Vec<Child> = groups
        .iter()
        .map(|robots| {
            let mut args = vec!["robot", "--connect", &endpoint];
            for robot in *robots {
                args.extend(["--id", robot]);
            }
            spawn(&args)
        })
        .collect();
    let (fleet, fleet_metrics) = timed_run(
        &[
            "--pace",
            pace,
            "--plan-time",
            "0.05",
            "--fleet",
            "zenoh",
            "--listen",
            &endpoint,
            "--join-timeout",
            "30",
        ],
        &metrics,
    );
    for agent in &mut agents {
        let _ = agent.kill();
        let _ = agent.wait();
    }
    let _ = std::fs::remove_dir_all(&dir);
    let line = |what: &str, wall: f64, m: &serde_json::Value| {
        println!(
            "  {what:<36} {wall:>7.2} s wall, {:>4.0} s simulated, {}/{} tasks",
            m["sim_time_s"].as_f64().unwrap_or(0.0),
            m["tasks_completed"],
            m["tasks_known"]
        );
    };
    println!("scenario I");
    println!("  {:<36} {fast:>7.2} s wall", "simulator, as fast as it goes");
    line(&format!("simulator, pace {pace}"), sim, &sim_metrics);
    line(&format!("three agents over zenoh, pace {pace}"), fleet, &fleet_metrics);
    println!("  ratio agents / simulator at the same pace: {:.2}x", fleet / sim);
}
