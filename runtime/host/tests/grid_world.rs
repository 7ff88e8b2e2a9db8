//! `grid-world`, the shipped world simulator, in the host: A* paths at the
//! robots' speeds, detections once in range, timeline events, refusals of
//! bad scenarios, and determinism across a snapshot and restore.

use std::collections::BTreeMap;

use dexter_host::simulator::{
    CommandKind, Observations, Pose, RobotCommand, SavedState, SimulatorPlugin, SubtaskState,
};
use dexter_host::{Grant, Host, Limits, Plugin, Sandbox};
use dexter_plugins::GRID_WORLD;

fn simulator(host: &Host) -> SimulatorPlugin {
    let plugin =
        Plugin::with_manifest(host, GRID_WORLD.name, GRID_WORLD.wasm, Some(GRID_WORLD.manifest)).unwrap();
    let sandbox = Sandbox::new(host, &plugin, Limits::default(), Grant::config(BTreeMap::new())).unwrap();
    SimulatorPlugin::new(&plugin, sandbox).unwrap()
}

fn move_to(robot: &str, x: f64, y: f64) -> RobotCommand {
    RobotCommand { robot: robot.into(), kind: CommandKind::MoveTo(Pose { x, y, heading: 0.0 }) }
}

fn start(robot: &str, subtask: &str) -> RobotCommand {
    RobotCommand { robot: robot.into(), kind: CommandKind::StartSubtask(subtask.into()) }
}

/// A 5 m x 3 m area with a wall at x in [2, 3), y in [0, 2): the way from
/// (0.5, 0.5) to (4.5, 0.5) goes over the top of it.
fn walled(extra: &str) -> String {
    format!(
        r#"{{"format": "dexter-scenario/1", "seed": 7,
            "grid": {{"width_m": 5, "height_m": 3, "obstacles": [{{"x": 2, "y": 0, "w": 1, "h": 2}}]}},
            "robots": [{{"name": "ugv", "type": "transport_ugv", "position": [0.5, 0.5], "speed": 2.0,
                         "sensor_radius_m": 1.5}}],
            "skills": {{"scan": {{"duration_s": 8, "jitter_s": 2}}}}
            {extra}}}"#
    )
}

fn at(seen: &Observations, robot: &str) -> (f64, f64) {
    let pose = &seen.poses.iter().find(|p| p.robot == robot).unwrap().pose;
    (pose.x, pose.y)
}

#[test]
fn a_ground_robot_goes_around_an_obstacle_on_an_a_star_path_at_its_speed() {
    let host = Host::new(None).unwrap();
    let mut sim = simulator(&host);
    sim.load_scenario(&walled("")).unwrap();
    sim.apply(&[move_to("ugv", 4.5, 0.5)]).unwrap();
    // 8-connected without cutting corners: 4 straight steps and 2
    // diagonals, 4 + 2√2 m at 2 m/s. The straight line would take 2 s.
    let expected = (4.0 + 2.0 * std::f64::consts::SQRT_2) / 2.0;
    let mut time = 0.0;
    let mut arrived = None;
    while time < 10.0 {
        let seen = sim.step(0.05).unwrap();
        time = seen.time_s;
        let (x, y) = at(&seen, "ugv");
        assert!(
            !((2.0..3.0).contains(&x) && (0.0..2.0).contains(&y)),
            "inside the wall at {time}: ({x}, {y})"
        );
        if arrived.is_none() && (x - 4.5).abs() < 1e-9 && (y - 0.5).abs() < 1e-9 {
            arrived = Some(time);
        }
    }
    let arrived = arrived.expect("the robot reaches its goal");
    assert!((arrived - expected).abs() <= 0.05 + 1e-9, "arrived at {arrived} s, expected {expected} s");
}

#[test]
fn a_hidden_feature_is_detected_once_and_only_in_range() {
    let host = Host::new(None).unwrap();
    let mut sim = simulator(&host);
    let features = r#", "features": [{"id": "fire_a", "kind": "fire", "position": [4.5, 2.5],
                                      "attributes": {"size": "small", "spread": 0.1},
                                      "grow": {"attribute": "spread", "per_s": 0.01, "max": 0.2}}]"#;
    sim.load_scenario(&walled(features)).unwrap();
    // Far away: nothing, for as long as the robot stays put.
    for _ in 0..20 {
        assert!(sim.step(0.5).unwrap().detections.is_empty());
    }
    sim.apply(&[move_to("ugv", 4.5, 0.5)]).unwrap();
    let mut detections = Vec::new();
    for _ in 0..100 {
        let seen = sim.step(0.1).unwrap();
        if !seen.detections.is_empty() {
            let (x, y) = at(&seen, "ugv");
            let distance = (x - 4.5).hypot(y - 2.5);
            assert!(distance <= 1.5 + 1e-9, "seen from {distance} m");
        }
        detections.extend(seen.detections);
    }
    assert_eq!(detections.len(), 1, "{detections:?}");
    let d = &detections[0];
    assert_eq!((d.feature.as_str(), d.id.as_str(), d.by_robot.as_str()), ("fire", "fire_a", "ugv"));
    assert_eq!((d.at.x, d.at.y), (4.5, 2.5));
    // It grew while unseen: 10 s or more at 0.01/s, capped at 0.2.
    let attributes: serde_json::Value = serde_json::from_str(&d.attributes).unwrap();
    assert_eq!(attributes["size"], "small");
    assert_eq!(attributes["spread"].as_f64(), Some(0.2), "{attributes}");
}

#[test]
fn timeline_events_come_at_their_time_failures_delays_and_announced_features() {
    let host = Host::new(None).unwrap();
    let mut sim = simulator(&host);
    let scenario = r#"{"format": "dexter-scenario/1", "seed": 3,
        "grid": {"width_m": 20, "height_m": 20},
        "robots": [{"name": "a", "type": "uav", "position": [1, 1], "speed": 1, "flies": true},
                   {"name": "b", "type": "ugv", "position": [19, 19], "speed": 1}],
        "skills": {"scan": {"duration_s": 8}, "survey": {"duration_s": 30}},
        "timeline": [
            {"at_s": 3, "event": "failure", "robot": "b"},
            {"at_s": 2, "event": "feature", "seen_by": "operator",
             "feature": {"id": "station", "kind": "rescue_station", "position": [10, 10], "attributes": {"beds": 2}}},
            {"at_s": 4, "event": "delay", "robot": "a", "delay_s": 40}
        ]}"#;
    sim.load_scenario(scenario).unwrap();
    sim.apply(&[start("a", "survey"), start("b", "scan(fire_a)")]).unwrap();
    let mut failures = Vec::new();
    let mut announced = Vec::new();
    let mut b_failed = None;
    let mut a_delay = None;
    for _ in 0..10 {
        let seen = sim.step(0.5).unwrap();
        for f in &seen.failures {
            failures.push((seen.time_s, f.clone()));
        }
        for d in &seen.detections {
            announced.push((seen.time_s, d.id.clone(), d.by_robot.clone()));
        }
        for s in &seen.subtasks {
            if s.robot == "b" && s.state == SubtaskState::Failed {
                b_failed = Some((seen.time_s, s.subtask.clone()));
            }
            if s.robot == "a" && s.delay_s > 0.0 && a_delay.is_none() {
                a_delay = Some((seen.time_s, s.delay_s));
            }
        }
    }
    assert_eq!(failures, [(3.0, "b".to_string())]);
    assert_eq!(b_failed, Some((3.0, "scan(fire_a)".to_string())));
    assert_eq!(announced, [(2.0, "station".to_string(), "operator".to_string())]);
    assert_eq!(a_delay, Some((4.0, 40.0)));
    // A failed robot takes no more commands; the rest of the fleet does.
    let error = sim.apply(&[move_to("b", 5.0, 5.0)]).unwrap_err();
    assert!(error.to_string().contains("robot `b` has failed"), "{error}");
    sim.apply(&[move_to("a", 5.0, 5.0)]).unwrap();
}

#[test]
fn same_scenario_commands_and_steps_give_the_same_observations_across_a_snapshot() {
    let host = Host::new(None).unwrap();
    let scenario = std::fs::read_to_string(scenario_i()).unwrap();
    let mut first = simulator(&host);
    first.load_scenario(&scenario).unwrap();
    first
        .apply(&[
            move_to("transport_ugv_1", 14.0, 30.0),
            move_to("manipulation_uav_1", 30.0, 44.0),
            move_to("firefighting_ugv_1", 20.0, 50.0),
            start("suppression_uav_1", "survey"),
            start("manipulation_uav_2", "scan"),
        ])
        .unwrap();
    for _ in 0..40 {
        first.step(0.7).unwrap();
    }
    let saved = first.snapshot().unwrap();
    assert_eq!(saved.version, "grid-world/1");
    let later = |sim: &mut SimulatorPlugin| -> Vec<String> {
        let mut seen = Vec::new();
        sim.apply(&[start("manipulation_uav_1", "survey"), move_to("transport_ugv_2", 35.0, 30.0)]).unwrap();
        for i in 0..300 {
            seen.push(format!("{:?}", sim.step(0.25 + (i % 3) as f64 * 0.1).unwrap()));
        }
        seen
    };
    let original = later(&mut first);
    let mut second = simulator(&host);
    second.restore(&saved).unwrap();
    let restored = later(&mut second);
    assert_eq!(original, restored);
    // And it is not trivially equal: things happened.
    let all = original.join("\n");
    assert!(all.contains("victim_a") && all.contains("sand_heap_a"), "the timeline ran");

    // A snapshot of another version, or a corrupt one, is refused.
    let error =
        second.restore(&SavedState { version: "grid-world/0".into(), data: saved.data.clone() }).unwrap_err();
    assert!(error.to_string().contains("reads snapshots of `grid-world/1`, not `grid-world/0`"), "{error}");
    let error =
        second.restore(&SavedState { version: "grid-world/1".into(), data: b"{\"time_s\": 1".to_vec() });
    assert!(error.unwrap_err().to_string().contains("a corrupt snapshot"));
}

fn refused(host: &Host, scenario: &str) -> String {
    let mut sim = simulator(host);
    sim.load_scenario(scenario).unwrap_err().to_string()
}

#[test]
fn bad_scenarios_are_refused_with_what_is_wrong() {
    let host = Host::new(None).unwrap();
    let cases = [
        (
            walled(r#", "timeline": [{"at_s": 5, "event": "failure", "robot": "ghost"}]"#),
            "the timeline event at 5 s names robot `ghost`, which is not in the scenario",
        ),
        (
            walled("").replace("[0.5, 0.5]", "[7, 1]"),
            "robot `ugv` starts at (7, 1), outside the 5 m x 3 m area",
        ),
        (walled("").replace("[0.5, 0.5]", "[2.5, 1]"), "robot `ugv` starts at (2.5, 1), inside an obstacle"),
        (
            walled("").replace("\"speed\": 2.0", "\"speed\": 0"),
            "robot `ugv` has speed 0; it must be positive",
        ),
        (
            walled(r#", "features": [{"id": "f", "kind": "fire", "position": [2.5, 0.5]}]"#),
            "feature `f` is at (2.5, 0.5), inside an obstacle",
        ),
        (
            walled("").replace("dexter-scenario/1", "dexter-scene/1"),
            "the format is `dexter-scene/1`; this simulator reads `dexter-scenario/1`",
        ),
        (walled(r#", "wind": 3"#), "unknown field `wind`"),
    ];
    for (scenario, message) in cases {
        let error = refused(&host, &scenario);
        assert!(error.starts_with("plugin `grid-world` refused the scenario: "), "{error}");
        assert!(error.contains(message), "{error}\nexpected: {message}");
    }
    // Commands are checked as a whole: nothing moves when one is wrong.
    let mut sim = simulator(&host);
    sim.load_scenario(&walled("")).unwrap();
    let error = sim.apply(&[move_to("ugv", 4.5, 0.5), start("ugv", "dance")]).unwrap_err();
    assert!(error.to_string().contains("no skill `dance` in the scenario"), "{error}");
    assert_eq!(at(&sim.step(1.0).unwrap(), "ugv"), (0.5, 0.5));
    let error = sim.apply(&[move_to("ugv", 2.5, 1.0)]).unwrap_err();
    assert!(error.to_string().contains("inside an obstacle"), "{error}");
}

fn scenario_i() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../missions/scenarios/industrial_I.json")
}

#[test]
fn the_shipped_scenario_i_loads_and_runs_its_timeline() {
    let host = Host::new(None).unwrap();
    let mut sim = simulator(&host);
    sim.load_scenario(&std::fs::read_to_string(scenario_i()).unwrap()).unwrap();
    let mut found = Vec::new();
    let mut failures = Vec::new();
    let mut poses = 0;
    for _ in 0..200 {
        let seen = sim.step(1.0).unwrap();
        poses = seen.poses.len();
        found.extend(seen.detections.iter().map(|d| (seen.time_s, d.id.clone())));
        failures.extend(seen.failures.iter().map(|f| (seen.time_s, f.clone())));
    }
    assert_eq!(poses, 8, "eight robots of four types");
    let when = |id: &str| found.iter().find(|(_, f)| f == id).map(|(t, _)| *t);
    assert_eq!(when("fire_a"), Some(12.0));
    assert_eq!((when("victim_b"), when("victim_c")), (Some(25.0), Some(25.0)));
    assert_eq!(when("victim_a"), Some(40.0));
    assert_eq!(when("rescue_station_c"), Some(50.0));
    assert_eq!(when("sand_heap_a"), Some(60.0));
    assert_eq!(failures, [(100.0, "firefighting_ugv_2".to_string())]);
}

// ------------------------------------------------------------ the shipped scenarios

fn missions() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../missions")
}

/// Each scenario file beside the mission it is the ground truth of.
const SCENARIOS: [(&str, &str); 6] = [
    ("scenarios/industrial_I.json", "industrial_emergency.dx"),
    ("scenarios/arctic_II.json", "arctic_protection.dx"),
    ("trials/mono.json", "trials/mono.dx"),
    ("trials/dual.json", "trials/dual.dx"),
    ("trials/compound.json", "trials/compound.dx"),
    ("trials/scaled.json", "trials/scaled.dx"),
];

/// The lines of a `.dx` file and of everything it imports, comments and
/// strings removed, imports first.
fn dx_lines(path: &std::path::Path, out: &mut Vec<String>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    for line in text.lines() {
        let code = line.split("//").next().unwrap();
        // Outside strings: the even pieces between quotes.
        let code: String = code.split('"').step_by(2).collect::<Vec<_>>().join("\"\"");
        if let Some(import) = line.strip_prefix("import \"").and_then(|l| l.split('"').next()) {
            dx_lines(&path.parent().unwrap().join(import), out);
        }
        out.push(code.trim_end().to_string());
    }
}

/// What a scenario must agree with in its mission, read from the `.dx`
/// text (this crate does not depend on the compiler): the robots as the
/// runtime names them (`<type>_<n>`, in the order of the fleet's `robot`
/// items and their `starts at`), each with its start, speed and motion;
/// the skills the strategies use; the ids of the world's known features
/// (`<kind>_<n>`).
struct Declared {
    robots: Vec<(String, String, [f64; 2], f64, bool)>,
    skills: std::collections::BTreeSet<String>,
    known: std::collections::BTreeSet<String>,
}

fn declared(mission: &std::path::Path) -> Declared {
    let mut lines = Vec::new();
    dx_lines(mission, &mut lines);
    let numbers = |text: &str| -> Vec<f64> {
        text.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
            .filter(|t| !t.is_empty())
            .map(|t| t.parse().unwrap())
            .collect()
    };
    let mut robots = Vec::new();
    let mut skills = std::collections::BTreeSet::new();
    let mut known = std::collections::BTreeSet::new();
    let mut i = 0;
    while i < lines.len() {
        let words: Vec<&str> = lines[i].split_whitespace().collect();
        // The body of a top-level item: up to the `}` in the first column.
        let end = (i..lines.len()).find(|&j| lines[j].starts_with('}')).unwrap_or(i);
        match words.first() {
            Some(&"robot") => {
                // The rest of the line that starts with `key`.
                let after = |key: &str| -> String {
                    let line = lines[i..=end].iter().find_map(|l| l.trim_start().strip_prefix(key));
                    line.unwrap_or_else(|| panic!("robot {}: no `{key}`", words[1])).to_string()
                };
                let count = after("count").trim().parse::<usize>().unwrap();
                let flies = lines[i..=end].iter().any(|l| l.trim_start().starts_with("flies at"));
                let speed = numbers(&after(if flies { "flies at" } else { "drives at" }))[0];
                let mut starts: Vec<[f64; 2]> =
                    numbers(&after("starts at")).chunks(2).map(|p| [p[0], p[1]]).collect();
                if starts.len() == 1 {
                    starts = vec![starts[0]; count];
                }
                assert_eq!(starts.len(), count, "robot {}: one start, or one per robot", words[1]);
                for (n, start) in starts.into_iter().enumerate() {
                    robots.push((
                        format!("{}_{}", words[1], n + 1),
                        words[1].to_string(),
                        start,
                        speed,
                        flies,
                    ));
                }
            }
            Some(&"world") => {
                let mut count: BTreeMap<&str, usize> = BTreeMap::new();
                for line in &lines[i..=end] {
                    if let [kind, "at", ..] = line.split_whitespace().collect::<Vec<_>>()[..] {
                        let n = count.entry(kind).or_default();
                        *n += 1;
                        known.insert(format!("{kind}_{n}"));
                    }
                }
            }
            Some(&"strategy") => {
                for line in &lines[i..=end] {
                    let words: Vec<&str> = line.split_whitespace().collect();
                    if let Some(k) = words.iter().position(|w| *w == "does") {
                        skills.insert(words[k + 1].to_string());
                    }
                }
            }
            _ => {}
        }
        i = if words.first().is_some_and(|w| ["robot", "world", "strategy"].contains(w)) {
            end + 1
        } else {
            i + 1
        };
    }
    Declared { robots, skills, known }
}

#[test]
fn each_shipped_scenario_matches_its_missions_fleet_and_runs_its_whole_timeline() {
    let host = Host::new(None).unwrap();
    for (file, mission) in SCENARIOS {
        let text = std::fs::read_to_string(missions().join(file)).unwrap();
        let scenario: serde_json::Value = serde_json::from_str(&text).unwrap();
        // `dexterc run MISSION` finds its scenario by this field.
        let named = scenario["mission"].as_str().unwrap_or_else(|| panic!("{file}: no `mission`"));
        let named = missions().join(file).parent().unwrap().join(named);
        assert_eq!(named.canonicalize().unwrap(), missions().join(mission).canonicalize().unwrap(), "{file}");
        let declared = declared(&missions().join(mission));

        // The robots the runtime will command, where and as fast as the fleet says.
        let robots: Vec<(String, String, [f64; 2], f64, bool)> = scenario["robots"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| {
                let p = &r["position"];
                (
                    r["name"].as_str().unwrap().to_string(),
                    r["type"].as_str().unwrap().to_string(),
                    [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()],
                    r["speed"].as_f64().unwrap(),
                    r["flies"].as_bool().unwrap_or(false),
                )
            })
            .collect();
        assert_eq!(robots, declared.robots, "{file}: the robots of {mission}'s fleet");
        // No hazard takes the id of a known feature.
        let features: Vec<&serde_json::Value> = scenario["features"]
            .as_array()
            .into_iter()
            .flatten()
            .chain(scenario["timeline"].as_array().unwrap().iter().filter_map(|e| e.get("feature")))
            .collect();
        for f in &features {
            let id = f["id"].as_str().unwrap();
            assert!(!declared.known.contains(id), "{file}: `{id}` is the id of a feature {mission} knows");
        }

        let mut sim = simulator(&host);
        sim.load_scenario(&text).unwrap_or_else(|e| panic!("{file}: {e}"));
        // Every skill the strategies use runs, by its name as the runtime
        // sends it (`skill:subtask`).
        let first = &declared.robots[0].0;
        assert!(!declared.skills.is_empty(), "{mission} has strategies");
        for skill in &declared.skills {
            sim.apply(&[start(first, &format!("{skill}:check"))]).unwrap_or_else(|e| panic!("{file}: {e}"));
        }
        sim.apply(&[RobotCommand { robot: first.clone(), kind: CommandKind::Stop }]).unwrap();

        // To the end of the timeline: every announced feature at its time
        // and by whom it says, every failure; nothing hidden is seen while
        // the fleet stays at its starts.
        let timeline = scenario["timeline"].as_array().unwrap();
        let last = timeline.iter().map(|e| e["at_s"].as_f64().unwrap()).fold(0.0, f64::max);
        let dt = if last > 1_000.0 { 5.0 } else { 1.0 };
        let mut detections = BTreeMap::new();
        let mut failures = Vec::new();
        let mut time = 0.0;
        while time < last + dt {
            let seen = sim.step(dt).unwrap_or_else(|e| panic!("{file}: {e}"));
            assert_eq!(seen.poses.len(), robots.len(), "{file}");
            time = seen.time_s;
            for d in seen.detections {
                assert!(
                    detections.insert(d.id.clone(), (time, d.by_robot)).is_none(),
                    "{file}: {} twice",
                    d.id
                );
            }
            failures.extend(seen.failures.into_iter().map(|f| (time, f)));
        }
        let mut expected_failures = Vec::new();
        for event in timeline {
            let at = event["at_s"].as_f64().unwrap();
            // Seen in the step that reaches the event's time.
            let in_step = |t: f64| (at..at + dt).contains(&t);
            match event["event"].as_str().unwrap() {
                "feature" => {
                    let id = event["feature"]["id"].as_str().unwrap();
                    match event["seen_by"].as_str() {
                        Some(by) => {
                            let (t, who) = &detections[id];
                            assert!(
                                in_step(*t) && who == by,
                                "{file}: {id} seen at {t} s by {who}, not at {at} s by {by}"
                            );
                        }
                        None => assert!(!detections.contains_key(id), "{file}: {id} is hidden"),
                    }
                }
                "failure" => expected_failures.push((at, event["robot"].as_str().unwrap().to_string())),
                _ => {}
            }
        }
        for f in scenario["features"].as_array().into_iter().flatten() {
            let id = f["id"].as_str().unwrap();
            assert!(!detections.contains_key(id), "{file}: {id} is hidden, the fleet never moved");
        }
        assert_eq!(failures.len(), expected_failures.len(), "{file}: {failures:?}");
        for ((t, robot), (at, expected)) in failures.iter().zip(&expected_failures) {
            assert!((*at..at + dt).contains(t) && robot == expected, "{file}: {robot} failed at {t} s");
        }
    }
}
