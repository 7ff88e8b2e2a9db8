//! The fleet link in one process, on each middleware: a planner-side
//! `FleetLink` and an agent thread over loopback, the agent's world a toy
//! one. A robot nobody serves fails at the start; commands reach the
//! agent's world, its poses and subtask reports come back, and so do its
//! refusals; a robot's failure in the agent's world is reported once; a
//! robot not in the fleet is refused; commands out of order or garbled
//! are dropped with a line.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use dexter_fleet::agent::{self, AgentOptions};
use dexter_fleet::bus::{Middleware, Rmw};
use dexter_fleet::link::{FleetLink, FleetOptions};
use dexter_runtime::run::world::{
    Command, CommandKind, Observations, Saved, SubtaskState, SubtaskStatus, World, WorldError,
};

/// Robots jump to where they are sent; a subtask takes 2 s; `b` fails at 5 s.
struct Toy {
    time: f64,
    poses: BTreeMap<String, [f64; 2]>,
    running: Vec<(String, String, f64)>,
    failed: bool,
}

impl World for Toy {
    fn apply(&mut self, commands: &[Command]) -> Result<(), WorldError> {
        for c in commands {
            match &c.kind {
                CommandKind::MoveTo(at) => {
                    self.poses.insert(c.robot.clone(), *at);
                }
                CommandKind::Start(name) if name.starts_with("fly:") => {
                    self.running.push((c.robot.clone(), name.clone(), self.time));
                }
                CommandKind::Start(name) => return Err(WorldError::Refused(format!("no skill for {name}"))),
                CommandKind::Stop => {}
            }
        }
        Ok(())
    }

    fn step(&mut self, dt: f64) -> Result<Observations, WorldError> {
        self.time += dt;
        let mut o = Observations { time: self.time, ..Observations::default() };
        o.poses = self.poses.iter().map(|(r, p)| (r.clone(), *p)).collect();
        let now = self.time;
        self.running.retain(|(robot, name, start)| {
            let done = now - start >= 2.0;
            let state = if done { SubtaskState::Done } else { SubtaskState::Running };
            o.subtasks.push(SubtaskStatus { robot: robot.clone(), name: name.clone(), state, delay: 0.0 });
            !done
        });
        if self.time >= 5.0 && !self.failed {
            self.failed = true;
            o.failures.push("b".into());
        }
        Ok(o)
    }

    fn save(&mut self) -> Result<Saved, WorldError> {
        Ok(Saved { version: "toy".into(), data: Vec::new() })
    }

    fn restore(&mut self, _: &Saved) -> Result<(), WorldError> {
        Ok(())
    }
}

/// Sends robot `a` of mission `toy` commands numbered 0 and 1 (both old by
/// now) and a message that is not commands, straight to the agent.
type Stranger = fn(run: &str, agent_endpoint: &str);

#[test]
fn over_zenoh_commands_go_out_reports_come_back_and_the_unserved_robot_fails() {
    exercise(Middleware::Zenoh, |run, agent_endpoint| {
        use dexter_fleet::zenoh::Wait;
        let stranger = dexter_fleet::open_session(&[], &[agent_endpoint.to_string()]).unwrap();
        let key = dexter_fleet::protocol::commands_key("toy", "a");
        for seq in [0, 1] {
            let message = serde_json::json!({
                "schema": "dexter-fleet/1", "run": run, "seq": seq, "time": 0.0,
                "commands": [{"kind": "move_to", "x": 9.0, "y": 9.0}],
            });
            stranger.put(&key, message.to_string()).wait().unwrap();
        }
        stranger.put(&key, "{oops").wait().unwrap();
        std::thread::sleep(Duration::from_millis(500));
    });
}

#[cfg(feature = "ros2")]
#[test]
fn over_ros2_commands_go_out_reports_come_back_and_the_unserved_robot_fails() {
    exercise(Middleware::Ros2 { domain: 0, rmw: Rmw::Zenoh }, |run, agent_endpoint| {
        use dexter_fleet::bus::ros2::msgs;
        use dexter_fleet::ros2_client::zenoh::{Context, ContextOptions};
        use dexter_fleet::ros2_client::{MessageTypeName, Name, NodeName, NodeOptions, QosProfile};
        let config = dexter_fleet::bus::zenoh_config(&[], &[agent_endpoint.to_string()]).unwrap();
        let context = Context::with_options(ContextOptions::new().zenoh_config(config)).unwrap();
        let options = NodeOptions::new().enable_rosout(false).start_parameter_services(false);
        let node = context.new_node(NodeName::new("/", "stranger").unwrap(), options).unwrap();
        let topic = node.create_topic(
            &Name::parse("/dexter/toy/a/plan").unwrap(),
            MessageTypeName::new("dexter_msgs", "Plan"),
            &QosProfile::default(),
        );
        let plans = node.create_publisher::<msgs::Plan>(&topic, None).unwrap();
        let garbage = node.create_publisher::<String>(&topic, None).unwrap();
        std::thread::sleep(Duration::from_millis(500)); // routes to the agent
        old_plans_and_garbage(
            run,
            |plan| plans.publish(plan).unwrap(),
            || garbage.publish("oops".into()).unwrap(),
        );
    });
}

/// Over DDS the two find each other by discovery, in a domain of this
/// test's own (peers on the same host meet on 127.0.0.1).
#[cfg(feature = "ros2")]
#[test]
fn over_ros2_on_dds_commands_go_out_reports_come_back_and_the_unserved_robot_fails() {
    exercise(Middleware::Ros2 { domain: DDS_DOMAIN, rmw: Rmw::Dds }, |run, _| {
        use dexter_fleet::bus::ros2::msgs;
        use dexter_fleet::ros2_client::dds::{Context, ContextOptions};
        use dexter_fleet::ros2_client::qos::WhenFull;
        use dexter_fleet::ros2_client::{MessageTypeName, Name, NodeName, NodeOptions, QosProfile};
        let context = Context::with_options(ContextOptions::new().domain_id(DDS_DOMAIN)).unwrap();
        let options = NodeOptions::new().enable_rosout(false).start_parameter_services(false);
        let mut node = context.new_node(NodeName::new("/", "stranger").unwrap(), options).unwrap();
        let topic = node
            .create_topic(
                &Name::parse("/dexter/toy/a/plan").unwrap(),
                MessageTypeName::new("dexter_msgs", "Plan"),
                // A reliable reader matches only reliable writers.
                &QosProfile::default().reliability_reliable(WhenFull::Block),
            )
            .unwrap();
        let plans = node.create_publisher::<msgs::Plan>(&topic, None).unwrap();
        let garbage = node.create_publisher::<String>(&topic, None).unwrap();
        // Until the agent's subscription is discovered, and our writers with it.
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        while node.subscription_count("/dexter/toy/a/plan") == 0 && std::time::Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(50));
        }
        std::thread::sleep(Duration::from_millis(200));
        old_plans_and_garbage(
            run,
            |plan| plans.publish(plan).unwrap(),
            || garbage.publish("oops".into()).unwrap(),
        );
    });
}

/// Over DDS a robot its agent withdraws, or whose agent's bus goes, is
/// seen to go at once: not at the participant's lease, 50 s later.
#[test]
fn over_ros2_on_dds_a_withdrawn_robot_and_a_closed_agent_go_at_once() {
    use dexter_fleet::bus::{self, Heard};
    let ros2 = Middleware::Ros2 { domain: DDS_DOMAIN + 1, rmw: Rmw::Dds };
    let mut planner = bus::open(&ros2, &[], &[]).unwrap();
    planner.watch_robots("toy", &["a".into()]).unwrap();
    let mut seen = |alive: bool, limit: Duration| {
        let deadline = std::time::Instant::now() + limit;
        while std::time::Instant::now() < deadline {
            let heard = planner.take();
            if heard
                .iter()
                .any(|h| matches!(h, Heard::Alive { robot, alive: a } if robot == "a" && *a == alive))
            {
                return true;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        false
    };
    let mut agent = bus::open(&ros2, &[], &[]).unwrap();
    agent.serve("toy", "a").unwrap();
    assert!(seen(true, Duration::from_secs(10)), "the served robot never came");
    agent.withdraw("toy", "a");
    assert!(seen(false, Duration::from_secs(3)), "the withdrawn robot did not go");
    agent.serve("toy", "a").unwrap();
    assert!(seen(true, Duration::from_secs(10)), "the robot served again never came");
    drop(agent);
    assert!(seen(false, Duration::from_secs(3)), "the closed agent's robot did not go");
}

/// Plans numbered 0 and 1 to robot `a` of `run` through `plan`, then
/// garbage through `garbage`; then time for them to arrive.
#[cfg(feature = "ros2")]
fn old_plans_and_garbage(
    run: &str,
    plan: impl Fn(dexter_fleet::bus::ros2::msgs::Plan),
    garbage: impl FnOnce(),
) {
    use dexter_fleet::bus::ros2::msgs;
    for seq in [0, 1] {
        let command = msgs::Command { kind: msgs::MOVE_TO, x: 9.0, y: 9.0, subtask: String::new() };
        plan(msgs::Plan {
            schema: "dexter-fleet/1".into(),
            run: run.into(),
            seq,
            time: 0.0,
            commands: vec![command],
        });
    }
    garbage();
    std::thread::sleep(Duration::from_millis(500));
}

/// The DDS domain of this file's tests: a port range of its own.
#[cfg(feature = "ros2")]
const DDS_DOMAIN: u16 = 57;

fn exercise(middleware: Middleware, stranger: Stranger) {
    let garbled = match middleware {
        Middleware::Zenoh => "not JSON",
        Middleware::Ros2 { .. } => "deserialization",
    };
    // DDS discovers its peers: no endpoints.
    let discovered = matches!(middleware, Middleware::Ros2 { rmw: Rmw::Dds, .. });
    let given = move |endpoint: &String| if discovered { Vec::new() } else { vec![endpoint.clone()] };
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    // The agent listens too, so a stranger can reach it directly.
    let agent_port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let agent_endpoint = format!("tcp/127.0.0.1:{agent_port}");
    let stop = Arc::new(AtomicBool::new(false));
    let said = Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
    let agent = {
        let (stop, endpoint, said, listen, middleware) =
            (stop.clone(), endpoint.clone(), said.clone(), agent_endpoint.clone(), middleware.clone());
        std::thread::spawn(move || {
            let options = AgentOptions {
                robots: vec!["a".into(), "b".into()],
                mission: Some("toy".into()),
                middleware,
                listen: given(&listen),
                connect: given(&endpoint),
                tick: Duration::from_millis(10),
            };
            let mut open = |_: &serde_json::Value| -> Result<Box<dyn World>, String> {
                Ok(Box::new(Toy { time: 0.0, poses: BTreeMap::new(), running: Vec::new(), failed: false }))
            };
            let mut log = |line: &str| said.lock().unwrap().push(line.to_string());
            agent::serve(&options, &mut open, &mut log, &|| stop.load(Ordering::SeqCst))
        })
    };
    let mut joined = Vec::new();
    let mut fleet = FleetLink::start(
        FleetOptions {
            mission: "toy".into(),
            robots: vec!["a".into(), "b".into(), "c".into()],
            pace: 20.0,
            scenario: serde_json::json!({}),
            join_timeout: Duration::from_secs(3),
            middleware,
            listen: given(&endpoint),
            connect: Vec::new(),
        },
        &mut |line| joined.push(line.to_string()),
    )
    .unwrap();
    assert_eq!(joined.len(), 2, "{joined:?}");
    let notes = fleet.maintain();
    assert!(notes.iter().any(|n| n.contains("c has no agent")), "{notes:?}");
    let first = fleet.step(0.5).unwrap();
    assert_eq!(first.failures, ["c"]);
    assert!(matches!(
        fleet.apply(&[Command { robot: "z".into(), kind: CommandKind::Stop }]),
        Err(WorldError::Refused(_))
    ));
    let go = |robot: &str, kind| Command { robot: robot.into(), kind };
    fleet
        .apply(&[
            go("a", CommandKind::MoveTo([3.0, 4.0])),
            go("a", CommandKind::Start("fly:s1".into())),
            go("b", CommandKind::Start("swim:s2".into())),
            go("c", CommandKind::Start("fly:s3".into())),
        ])
        .unwrap();
    let (mut done, mut refused, mut failures, mut pose) = (false, false, Vec::new(), None);
    let mut time = first.time;
    while time < 9.0 {
        let o = fleet.step(0.5).unwrap();
        time = o.time;
        for s in &o.subtasks {
            done |= s.robot == "a" && s.name == "fly:s1" && s.state == SubtaskState::Done;
        }
        refused |= o.refused.iter().any(|(c, why)| {
            c.robot == "b" && c.kind == CommandKind::Start("swim:s2".into()) && why.contains("no skill")
        });
        failures.extend(o.failures);
        if let Some((_, p)) = o.poses.iter().find(|(r, _)| r == "a") {
            pose = Some(*p);
        }
    }
    assert!(done, "a's subtask never finished");
    assert!(refused, "b's refused start did not come back as a refusal");
    assert_eq!(failures, ["b"], "b fails once, at 5 s in the agent's world");
    assert_eq!(pose, Some([3.0, 4.0]));
    // Numbered commands out of order, a zero and garbage: dropped with a line, no crash.
    stranger(fleet.run_id(), &agent_endpoint);
    let o = fleet.step(0.5).unwrap();
    assert!(!o.poses.iter().any(|(r, p)| r == "a" && *p == [9.0, 9.0]), "an old command was carried out");
    let said = said.lock().unwrap().clone();
    assert!(said.iter().any(|l| l.contains("commands 0 came again or out of order")), "{said:?}");
    assert!(said.iter().any(|l| l.contains("commands 1 came again")), "{said:?}");
    assert!(said.iter().any(|l| l.contains(garbled)), "{said:?}");
    let saved = fleet.save().unwrap();
    assert!(fleet.restore(&saved).is_err(), "a fleet cannot be restored");
    stop.store(true, Ordering::SeqCst);
    agent.join().unwrap().unwrap();
}
