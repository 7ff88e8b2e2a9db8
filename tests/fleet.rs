//! End-to-end tests of the fleet link on loopback: `dexterc run --fleet
//! zenoh` as the planner and `dexterc robot` agents as separate processes,
//! each agent playing its robots in a simulator of its own. Scenario I to
//! the end with three agents; an agent killed with SIGKILL mid-mission,
//! its robots lost and their work done by the others; malformed and
//! old-version messages dropped with a log line; a planner restarted while
//! the agents stay up. Over ROS 2 topics (`--fleet ros2`), scenario I to
//! the end with an agent killed and bad messages on a status topic, as
//! `rmw_zenoh` carries them and over DDS (`RMW_IMPLEMENTATION`).

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

mod common;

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

/// A port nothing listens on now.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A `dexterc` process whose stderr goes to a file in `dir`, its ROS
/// transport the one `link` names.
fn spawn(dir: &Path, name: &str, args: &[String], link: Link) -> Child {
    let stderr = std::fs::File::create(dir.join(format!("{name}.stderr"))).unwrap();
    let mut command = Command::new(env!("CARGO_BIN_EXE_dexterc"));
    if link == "ros2-dds" {
        command.env("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp").env("ROS_DOMAIN_ID", DDS_DOMAIN.to_string());
    } else {
        command.env_remove("RMW_IMPLEMENTATION").env_remove("ROS_DOMAIN_ID");
    }
    command
        .current_dir(root())
        .args(args)
        .env("NO_COLOR", "1")
        // Default recordings out of the checkout.
        .env("DEXTER_RUNS", common::runs_folder())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .unwrap()
}

/// The middleware of a test: `zenoh`, `ros2` (as `rmw_zenoh` carries it)
/// or `ros2-dds` (ROS 2 over DDS, in the domain [`DDS_DOMAIN`]).
type Link = &'static str;

/// The ROS domain of the DDS test: a port range of its own.
const DDS_DOMAIN: u16 = 61;

/// The `--fleet` or `--link` of `link`, and its endpoint options: DDS
/// discovers its peers.
fn link_args(link: Link, endpoint_option: &'static str, port: u16) -> Vec<String> {
    let name = if link == "ros2-dds" { "ros2" } else { link };
    let mut args = vec![name.to_string()];
    if link != "ros2-dds" {
        args.extend([endpoint_option.to_string(), format!("tcp/127.0.0.1:{port}")]);
    }
    args
}

fn agent(dir: &Path, name: &str, port: u16, robots: &[&str], link: Link) -> Child {
    let mut args = vec!["robot".to_string(), "--link".into()];
    args.extend(link_args(link, "--connect", port));
    for robot in robots {
        args.extend(["--id".into(), robot.to_string()]);
    }
    spawn(dir, name, &args, link)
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
    let log = dir.join(format!("{name}.jsonl"));
    let metrics = dir.join(format!("{name}.metrics.json"));
    let mut args: Vec<String> = ["run", INDUSTRIAL, "--seed", "7", "--fleet"].map(String::from).into();
    args.extend(link_args(link, "--listen", port));
    args.extend(
        [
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
        ]
        .map(String::from),
    );
    spawn(dir, name, &args, link)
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

/// Kills the last agent with SIGKILL once the run reaches 10 s, while one
/// of its robots is under way (in the plans of this scenario
/// `suppression_uav_2` explores from 6 s to 37 s; killed later, its robots
/// may have nothing left to do and the mission end before their loss is
/// noticed): no goodbye, the planner learns of it from the robots'
/// liveliness. The simulated time of the kill.
fn kill_last_agent(agents: &mut Agents, log: &Path) -> f64 {
    wait_until(log, 10.0);
    let now = entries(log);
    let busy = |robot: &str| {
        let state = |s: &str| now.iter().filter(|e| e["robot"] == robot && e["state"] == s).count();
        state("started") > state("done")
    };
    assert!(AGENTS[2].iter().any(|r| busy(r)), "no robot of the last agent is under way at the kill");
    let at_kill = now.iter().filter_map(|e| e["t"].as_f64()).fold(0.0, f64::max);
    let last = agents.0.last_mut().unwrap();
    last.kill().unwrap();
    last.wait().unwrap();
    at_kill
}

/// The killed agent's robots were lost within `within` simulated seconds
/// of the kill, did nothing after, and the log says why.
fn assert_lost_with_their_agent(log: &[Value], at_kill: f64, within: f64) {
    let lost = failure_time(log, "suppression_uav_2").expect("the killed agent's robot fails");
    assert!((at_kill..at_kill + within).contains(&lost), "killed after {at_kill} s, lost at {lost} s");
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
    let dir = common::Scratch::new("three");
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
    let dir = common::Scratch::new("kill");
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
    assert_lost_with_their_agent(&entries(&log), at_kill, 30.0);
    let failed: Vec<&str> =
        metrics["robots_failed"].as_array().unwrap().iter().map(|r| r.as_str().unwrap()).collect();
    assert!(failed.contains(&"suppression_uav_2") && failed.contains(&"firefighting_ugv_2"), "{failed:?}");
}

#[test]
fn a_restarted_planner_finds_the_agents_again() {
    let dir = common::Scratch::new("restart");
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
    // Zenoh's session goes with the process: the robots are lost at once.
    over_ros2("ros2", 30.0);
}

#[cfg(feature = "ros2")]
#[test]
fn over_ros2_on_dds_three_agents_run_scenario_i_survive_a_kill_and_drop_bad_messages() {
    // A killed DDS participant is heard no more at the end of its lease,
    // 50 s for RustDDS's, 1250 s of the run at pace 25 (plus a cleanup
    // round of 2 s).
    over_ros2("ros2-dds", 25.0 * 55.0);
}

/// Scenario I over ROS 2 topics to the end with an agent killed; a
/// stranger's node on the planner's ROS graph puts bytes that are no
/// Status on one status topic, and a Status of an old schema on another.
#[cfg(feature = "ros2")]
fn over_ros2(link: Link, lost_within: f64) {
    let dir = common::Scratch::new(link);
    let port = free_port();
    let mut planners = Agents(vec![planner(&dir, "planner", port, link)]);
    let run = &mut planners.0[0];
    let mut agents = all_agents(&dir, port, link);
    let log = dir.join("planner.jsonl");
    let at_kill = kill_last_agent(&mut agents, &log);
    stranger_on_status_topics(link, port, &run_id(&dir));
    let status = finish(run, Duration::from_secs(180), "the planner", &dir);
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
    assert_lost_with_their_agent(&log, at_kill, lost_within);
    let world: Vec<&str> =
        log.iter().filter(|e| e["entry"] == "world").map(|e| e["message"].as_str().unwrap()).collect();
    let topic = "/dexter/industrial_emergency/transport_ugv_1/status";
    assert!(world.iter().any(|m| m.contains(topic) && m.contains("deserialization")), "{world:?}");
    assert!(world.iter().any(|m| m.contains("schema `dexter-fleet/0`")), "{world:?}");
}

/// A stranger's node sends `not a status` on transport_ugv_1's status topic
/// and a Status of schema `dexter-fleet/0` on transport_ugv_2's, through
/// `ros2-client` on `link`'s transport, and leaves.
#[cfg(feature = "ros2")]
fn stranger_on_status_topics(link: Link, port: u16, run: &str) {
    use dexter_fleet::bus::ros2::msgs;
    use dexter_fleet::ros2_client::qos::WhenFull;
    use dexter_fleet::ros2_client::{MessageTypeName, Name, NodeName, NodeOptions, QosProfile};

    let old = msgs::Status {
        schema: "dexter-fleet/0".into(),
        run: run.into(),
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
    let name = |robot: &str| Name::parse(&format!("/dexter/industrial_emergency/{robot}/status")).unwrap();
    let kind = || MessageTypeName::new("dexter_msgs", "Status");
    // A reliable reader hears only reliable writers over DDS.
    let qos = QosProfile::default().reliability_reliable(WhenFull::Block);
    let options = NodeOptions::new().enable_rosout(false).start_parameter_services(false);
    let node_name = NodeName::new("/", "stranger").unwrap();
    if link == "ros2-dds" {
        use dexter_fleet::ros2_client::dds::{Context, ContextOptions};
        let context = Context::with_options(ContextOptions::new().domain_id(DDS_DOMAIN)).unwrap();
        let mut node = context.new_node(node_name, options).unwrap();
        let garbage_topic = node.create_topic(&name("transport_ugv_1"), kind(), &qos).unwrap();
        let old_topic = node.create_topic(&name("transport_ugv_2"), kind(), &qos).unwrap();
        let garbage = node.create_publisher::<String>(&garbage_topic, None).unwrap();
        let stale = node.create_publisher::<msgs::Status>(&old_topic, None).unwrap();
        // Until the planner's subscriptions are discovered, our writers with them.
        let deadline = Instant::now() + Duration::from_secs(10);
        while node.subscription_count("/dexter/industrial_emergency/transport_ugv_2/status") == 0
            && Instant::now() < deadline
        {
            std::thread::sleep(Duration::from_millis(50));
        }
        std::thread::sleep(Duration::from_millis(500));
        garbage.publish("not a status".into()).unwrap();
        stale.publish(old).unwrap();
        std::thread::sleep(Duration::from_millis(500)); // sent before the participant goes
    } else {
        use dexter_fleet::ros2_client::zenoh::{Context, ContextOptions};
        let config = dexter_fleet::bus::zenoh_config(&[], &[format!("tcp/127.0.0.1:{port}")]).unwrap();
        let context = Context::with_options(ContextOptions::new().zenoh_config(config)).unwrap();
        let node = context.new_node(node_name, options).unwrap();
        let garbage =
            node.create_publisher::<String>(&node.create_topic(&name("transport_ugv_1"), kind(), &qos), None);
        let stale = node.create_publisher::<msgs::Status>(
            &node.create_topic(&name("transport_ugv_2"), kind(), &qos),
            None,
        );
        std::thread::sleep(Duration::from_millis(500)); // routes to the planner
        garbage.unwrap().publish("not a status".into()).unwrap();
        stale.unwrap().publish(old).unwrap();
    }
}

/// What ROS's environment says is read as ROS's tools read it, and what
/// cannot hold is refused before anything opens: a transport dexter does
/// not speak, a domain out of range, endpoints given to DDS.
#[cfg(feature = "ros2")]
#[test]
fn ros_environment_that_cannot_hold_is_refused() {
    let cases: [(&str, &str, &[&str], &str); 4] = [
        ("rmw_connextdds_typo", "0", &[], "RMW_IMPLEMENTATION is `rmw_connextdds_typo`"),
        ("rmw_zenoh_cpp", "300", &[], "ROS_DOMAIN_ID is `300`"),
        ("rmw_fastrtps_cpp", "5", &["--connect", "tcp/127.0.0.1:7447"], "--listen and --connect are Zenoh's"),
        (
            "rmw_cyclonedds_cpp",
            "5",
            &["--listen", "tcp/127.0.0.1:7447"],
            "--listen and --connect are Zenoh's",
        ),
    ];
    for (rmw, domain, endpoints, said) in cases {
        let output = Command::new(env!("CARGO_BIN_EXE_dexterc"))
            .current_dir(root())
            .args(["robot", "--link", "ros2", "--id", "a"])
            .args(endpoints)
            .env("RMW_IMPLEMENTATION", rmw)
            .env("ROS_DOMAIN_ID", domain)
            .env("NO_COLOR", "1")
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{rmw} {domain} {endpoints:?}: {stderr}");
        assert!(stderr.contains(said), "{rmw} {domain} {endpoints:?}: {stderr}");
    }
}
