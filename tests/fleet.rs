//! End-to-end tests of the fleet link on loopback: `dexterc run --fleet
//! zenoh` as the planner and `dexterc robot` agents as separate processes,
//! each agent playing its robots in a simulator of its own. Scenario I to
//! the end with three agents; an agent killed with SIGKILL mid-mission,
//! its robots lost and their work done by the others; malformed and
//! old-version messages dropped with a log line; a planner restarted while
//! the agents stay up. Over ROS 2 topics (`--fleet ros2`), scenario I to
//! the end with an agent killed and bad messages on a status topic.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const INDUSTRIAL: &str = "missions/industrial_emergency.dx";

/// Three agents: each robot type has one robot on the first, so killing
/// the last leaves a robot of every type.
const AGENTS: [&[&str]; 3] = [
    &["manipulation_uav_1", "suppression_uav_1", "transport_ugv_1", "firefighting_ugv_1"],
    &["manipulation_uav_2", "transport_ugv_2"],
    &["suppression_uav_2", "firefighting_ugv_2"],
];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dexterc-fleet-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A port nothing listens on now.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A `dexterc` process whose stderr goes to a file in `dir`.
fn spawn(dir: &Path, name: &str, args: &[&str]) -> Child {
    let stderr = std::fs::File::create(dir.join(format!("{name}.stderr"))).unwrap();
    Command::new(env!("CARGO_BIN_EXE_dexterc"))
        .current_dir(root())
        .args(args)
        .env("NO_COLOR", "1")
        // Default recordings out of the checkout.
        .env("DEXTER_RUNS", Path::new(env!("CARGO_TARGET_TMPDIR")).join("runs"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .unwrap()
}

/// The middleware of a test: `zenoh` or `ros2`.
type Link = &'static str;

fn agent(dir: &Path, name: &str, port: u16, robots: &[&str], link: Link) -> Child {
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut args = vec!["robot", "--link", link, "--connect", &endpoint];
    for robot in robots {
        args.extend(["--id", robot]);
    }
    spawn(dir, name, &args)
}

/// The three agents, `agent0` to `agent2`.
fn all_agents(dir: &Path, port: u16, link: Link) -> Agents {
    Agents(
        AGENTS
            .iter()
            .enumerate()
            .map(|(i, robots)| agent(dir, &format!("agent{i}"), port, robots, link))
            .collect(),
    )
}

fn planner(dir: &Path, name: &str, port: u16, link: Link) -> Child {
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let log = dir.join(format!("{name}.jsonl"));
    let metrics = dir.join(format!("{name}.metrics.json"));
    spawn(
        dir,
        name,
        &[
            "run",
            INDUSTRIAL,
            "--seed",
            "7",
            "--fleet",
            link,
            "--listen",
            &endpoint,
            "--pace",
            "25",
            "--plan-time",
            "0.05",
            "--join-timeout",
            "30",
            "--log",
            log.to_str().unwrap(),
            "--metrics",
            metrics.to_str().unwrap(),
        ],
    )
}

/// Waits for a process to end, at most `limit`; kills it past that.
fn finish(child: &mut Child, limit: Duration, what: &str, dir: &Path) -> std::process::ExitStatus {
    let began = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if began.elapsed() > limit {
            let _ = child.kill();
            panic!("{what} did not finish in {limit:?}; stderr files in {}", dir.display());
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn entries(log: &Path) -> Vec<Value> {
    std::fs::read_to_string(log)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// Waits until the log being written reaches simulated time `t`.
fn wait_until(log: &Path, t: f64) {
    let waited = Instant::now();
    while !entries(log).iter().any(|e| e["t"].as_f64().is_some_and(|x| x >= t)) {
        assert!(waited.elapsed() < Duration::from_secs(90), "the run did not reach {t} s");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The run id the agents joined, from the first agent's log.
fn run_id(dir: &Path) -> String {
    let log = stderr_of(dir, "agent0");
    let line = log.lines().find(|l| l.contains("joined run ")).expect("agent0 joined a run");
    line.split("joined run ").nth(1).unwrap().split(' ').next().unwrap().to_string()
}

fn stderr_of(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(format!("{name}.stderr"))).unwrap_or_default()
}

fn metrics(dir: &Path, name: &str) -> Value {
    let path = dir.join(format!("{name}.metrics.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!("no metrics ({e}); planner said:\n{}", stderr_of(dir, name));
    });
    serde_json::from_str(&text).unwrap()
}

/// Subtasks started on `robot` at or after `t`.
fn started_on(log: &[Value], robot: &str, t: f64) -> Vec<String> {
    log.iter()
        .filter(|e| e["entry"] == "subtask" && e["state"] == "started" && e["robot"] == robot)
        .filter(|e| e["t"].as_f64().unwrap() >= t)
        .map(|e| e["subtask"].as_str().unwrap().to_string())
        .collect()
}

fn failure_time(log: &[Value], robot: &str) -> Option<f64> {
    log.iter().find_map(|e| {
        let failed = e["entry"] == "events"
            && e["events"]
                .as_array()
                .unwrap()
                .iter()
                .any(|ev| ev["kind"] == "robot failure" && ev["what"] == robot);
        failed.then(|| e["t"].as_f64().unwrap())
    })
}

/// Kills the last agent with SIGKILL once the run reaches 40 s: no
/// goodbye, the planner learns of it from the robots' liveliness. The
/// simulated time of the kill.
fn kill_last_agent(agents: &mut Agents, log: &Path) -> f64 {
    wait_until(log, 40.0);
    let at_kill = entries(log).iter().filter_map(|e| e["t"].as_f64()).fold(0.0, f64::max);
    let last = agents.0.last_mut().unwrap();
    last.kill().unwrap();
    last.wait().unwrap();
    at_kill
}

/// The killed agent's robots were lost within 30 s of the kill, did
/// nothing after, and the log says why.
fn assert_lost_with_their_agent(log: &[Value], at_kill: f64) {
    let lost = failure_time(log, "suppression_uav_2").expect("the killed agent's robot fails");
    assert!((at_kill..at_kill + 30.0).contains(&lost), "killed after {at_kill} s, lost at {lost} s");
    for robot in AGENTS[2] {
        assert!(started_on(log, robot, lost + 1.0).is_empty(), "{robot} worked after its agent died");
    }
    let world: Vec<&str> =
        log.iter().filter(|e| e["entry"] == "world").map(|e| e["message"].as_str().unwrap()).collect();
    assert!(world.iter().any(|m| m.contains("suppression_uav_2's agent is gone")), "{world:?}");
}

/// Processes killed when the test ends, passed or not.
struct Agents(Vec<Child>);

impl Drop for Agents {
    fn drop(&mut self) {
        for child in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

#[test]
fn three_agents_run_scenario_i_and_bad_messages_are_dropped() {
    let dir = scratch("three");
    let port = free_port();
    let mut planners = Agents(vec![planner(&dir, "planner", port, "zenoh")]);
    let run = &mut planners.0[0];
    let _agents = all_agents(&dir, port, "zenoh");
    let log = dir.join("planner.jsonl");
    wait_until(&log, 20.0);
    // A stranger on the link: garbage, an old schema, a message about another robot.
    let session = dexter_fleet::open_session(&[], &[format!("tcp/127.0.0.1:{port}")]).unwrap();
    let key = "dexter/industrial_emergency/robot/transport_ugv_1/status";
    let other = "dexter/industrial_emergency/robot/transport_ugv_2/status";
    let third = "dexter/industrial_emergency/robot/manipulation_uav_1/status";
    {
        use dexter_fleet::zenoh::Wait;
        session.put(key, "{not json").wait().unwrap();
        session.put(other, r#"{"schema":"dexter-fleet/0","run":"x"}"#).wait().unwrap();
        // Well formed, but about another robot than its key names.
        let about =
            r#"{"schema":"dexter-fleet/1","run":"RUN","robot":"transport_ugv_2","agent":"x","time":1}"#;
        session.put(third, about.replace("RUN", &run_id(&dir))).wait().unwrap();
    }
    let status = finish(run, Duration::from_secs(150), "the planner", &dir);
    let planner = stderr_of(&dir, "planner");
    assert!(status.success(), "{planner}");
    let metrics = metrics(&dir, "planner");
    assert_eq!(metrics["success"], true, "{metrics:#}");
    assert_eq!(metrics["tasks_completed"], metrics["tasks_known"]);
    let log = entries(&log);
    let world: Vec<&str> =
        log.iter().filter(|e| e["entry"] == "world").map(|e| e["message"].as_str().unwrap()).collect();
    assert!(world.iter().any(|m| m.contains(key) && m.contains("not JSON")), "{world:?}");
    assert!(world.iter().any(|m| m.contains("schema `dexter-fleet/0`")), "{world:?}");
    assert!(
        world.iter().any(|m| m.contains(third) && m.contains("it is about `transport_ugv_2`")),
        "{world:?}"
    );
    // Every robot did its part through its agent; the scenario's failure
    // came from the agent's own world.
    for robots in AGENTS {
        assert!(robots.iter().any(|r| !started_on(&log, r, 0.0).is_empty()), "{robots:?} did nothing");
    }
    let lost = failure_time(&log, "firefighting_ugv_2").expect("the scenario fails a robot");
    assert!((95.0..=130.0).contains(&lost), "lost at {lost}");
    assert!(started_on(&log, "firefighting_ugv_2", lost).is_empty());
    assert!(planner.contains("fleet: manipulation_uav_1 joined"), "{planner}");
    assert!(planner.contains("mission accomplished"), "{planner}");
}

#[test]
fn an_agent_killed_mid_mission_loses_its_robots_and_the_rest_carry_on() {
    let dir = scratch("kill");
    let port = free_port();
    let mut planners = Agents(vec![planner(&dir, "planner", port, "zenoh")]);
    let run = &mut planners.0[0];
    let mut agents = all_agents(&dir, port, "zenoh");
    let log = dir.join("planner.jsonl");
    let at_kill = kill_last_agent(&mut agents, &log);
    let status = finish(run, Duration::from_secs(150), "the planner", &dir);
    let planner = stderr_of(&dir, "planner");
    assert!(status.success(), "{planner}");
    let metrics = metrics(&dir, "planner");
    assert_eq!(metrics["success"], true, "{metrics:#}");
    assert_lost_with_their_agent(&entries(&log), at_kill);
    let failed: Vec<&str> =
        metrics["robots_failed"].as_array().unwrap().iter().map(|r| r.as_str().unwrap()).collect();
    assert!(failed.contains(&"suppression_uav_2") && failed.contains(&"firefighting_ugv_2"), "{failed:?}");
}

#[test]
fn a_restarted_planner_finds_the_agents_again() {
    let dir = scratch("restart");
    let port = free_port();
    let _agents = all_agents(&dir, port, "zenoh");
    let mut planners = Agents(vec![planner(&dir, "first", port, "zenoh")]);
    let first = &mut planners.0[0];
    wait_until(&dir.join("first.jsonl"), 30.0);
    first.kill().unwrap();
    first.wait().unwrap();
    planners.0.push(planner(&dir, "second", port, "zenoh"));
    let status = finish(&mut planners.0[1], Duration::from_secs(150), "the second planner", &dir);
    let planner = stderr_of(&dir, "second");
    assert!(status.success(), "{planner}");
    assert_eq!(metrics(&dir, "second")["success"], true);
    // Every agent joined the new run, and none of its robots was taken for lost.
    for i in 0..AGENTS.len() {
        let agent = stderr_of(&dir, &format!("agent{i}"));
        assert_eq!(agent.matches("joined run").count(), 2, "{agent}");
    }
    let log = entries(&dir.join("second.jsonl"));
    let lost: Vec<&str> =
        AGENTS.iter().flat_map(|a| a.iter()).copied().filter(|r| failure_time(&log, r).is_some()).collect();
    assert_eq!(lost, ["firefighting_ugv_2"], "only the scenario's own failure");
}

#[cfg(feature = "ros2")]
#[test]
fn over_ros2_three_agents_run_scenario_i_survive_a_kill_and_drop_bad_messages() {
    use dexter_fleet::bus::ros2::msgs;
    use dexter_fleet::ros2_client::zenoh::{Context, ContextOptions};
    use dexter_fleet::ros2_client::{MessageTypeName, Name, NodeName, NodeOptions, QosProfile};

    let dir = scratch("ros2");
    let port = free_port();
    let mut planners = Agents(vec![planner(&dir, "planner", port, "ros2")]);
    let run = &mut planners.0[0];
    let mut agents = all_agents(&dir, port, "ros2");
    let log = dir.join("planner.jsonl");
    wait_until(&log, 20.0);
    // A stranger's node on the planner's ROS graph: a status topic gets
    // bytes that are no Status, another a Status of an old schema.
    let config = dexter_fleet::bus::zenoh_config(&[], &[format!("tcp/127.0.0.1:{port}")]).unwrap();
    let context = Context::with_options(ContextOptions::new().zenoh_config(config)).unwrap();
    let options = NodeOptions::new().enable_rosout(false).start_parameter_services(false);
    let node = context.new_node(NodeName::new("/", "stranger").unwrap(), options).unwrap();
    let status_topic = |robot: &str| {
        let name = format!("/dexter/industrial_emergency/{robot}/status");
        let kind = MessageTypeName::new("dexter_msgs", "Status");
        node.create_topic(&Name::parse(&name).unwrap(), kind, &QosProfile::default())
    };
    let garbage = node.create_publisher::<String>(&status_topic("transport_ugv_1"), None).unwrap();
    let old = node.create_publisher::<msgs::Status>(&status_topic("transport_ugv_2"), None).unwrap();
    std::thread::sleep(Duration::from_millis(500)); // routes to the planner
    garbage.publish("not a status".into()).unwrap();
    let status = msgs::Status {
        schema: "dexter-fleet/0".into(),
        run: run_id(&dir),
        robot: "transport_ugv_2".into(),
        agent: "stranger".into(),
        time: 0.0,
        has_pose: false,
        x: 0.0,
        y: 0.0,
        subtasks: vec![],
        detections: vec![],
        failed: true,
        refused: vec![],
    };
    old.publish(status).unwrap();
    drop((garbage, old, node, context));
    let at_kill = kill_last_agent(&mut agents, &log);
    let status = finish(run, Duration::from_secs(150), "the planner", &dir);
    let planner = stderr_of(&dir, "planner");
    assert!(status.success(), "{planner}");
    assert!(planner.contains("over ROS 2"), "{planner}");
    let metrics = metrics(&dir, "planner");
    assert_eq!(metrics["success"], true, "{metrics:#}");
    assert_eq!(metrics["tasks_completed"], metrics["tasks_known"]);
    let log = entries(&log);
    for robots in &AGENTS[..2] {
        assert!(robots.iter().any(|r| !started_on(&log, r, 0.0).is_empty()), "{robots:?} did nothing");
    }
    // The old-schema report said transport_ugv_2 failed: it was not heard
    // (it was dropped for its schema, as the world line below shows; coming
    // from a stranger agent, it would have been dropped anyway).
    assert_eq!(failure_time(&log, "transport_ugv_2"), None);
    assert_lost_with_their_agent(&log, at_kill);
    let world: Vec<&str> =
        log.iter().filter(|e| e["entry"] == "world").map(|e| e["message"].as_str().unwrap()).collect();
    let topic = "/dexter/industrial_emergency/transport_ugv_1/status";
    assert!(world.iter().any(|m| m.contains(topic) && m.contains("deserialization")), "{world:?}");
    assert!(world.iter().any(|m| m.contains("schema `dexter-fleet/0`")), "{world:?}");
}
