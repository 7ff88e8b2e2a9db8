//! End-to-end tests of `dexterc plan` on the shipped missions and scenes:
//! the layered DAG from the declared strategies and from a replayed model
//! session, plans that the independent validator accepts, a model that
//! cannot answer falling back, and clean errors on bad input.

use std::path::Path;
use std::process::Output;

mod common;

fn dexterc(args: &[&str]) -> Output {
    common::dexterc_in(Path::new(env!("CARGO_MANIFEST_DIR")), args, &[])
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

const INDUSTRIAL: &str = "missions/industrial_emergency.dx";
const ARCTIC: &str = "missions/arctic_protection.dx";
const INDUSTRIAL_SCENE: &str = "missions/scenes/industrial_first_fires.json";
const ARCTIC_SCENE: &str = "missions/scenes/arctic_first_zones.json";

#[test]
fn layered_dags_of_the_declared_strategies() {
    for (mission, scene, name) in
        [(INDUSTRIAL, INDUSTRIAL_SCENE, "industrial"), (ARCTIC, ARCTIC_SCENE, "arctic")]
    {
        let out = dexterc(&["plan", mission, "--scene", scene, "--emit", "layered-dag"]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        insta::assert_snapshot!(format!("plan_layered_{name}"), text(&out.stdout));
    }
    let out = dexterc(&[
        "plan",
        INDUSTRIAL,
        "--scene",
        INDUSTRIAL_SCENE,
        "--emit",
        "layered-dag",
        "--format",
        "json",
    ]);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let tasks: Vec<&str> =
        json["tasks"].as_array().unwrap().iter().map(|t| t["task"].as_str().unwrap()).collect();
    // Nominal tasks and the rules the scene triggers; no spill, no fast fire.
    assert_eq!(tasks, ["explore", "inspect", "report", "restore_power", "extinguish", "rescue", "seal_leak"]);
    let relations = json["relations"].as_array().unwrap();
    assert!(
        relations.iter().any(|r| r["from"] == "inspect" && r["to"] == "report" && r["kind"] == "precedence")
    );
    for format in ["dot", "mermaid"] {
        let out =
            dexterc(&["plan", ARCTIC, "--scene", ARCTIC_SCENE, "--emit", "layered-dag", "--format", format]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        let first = text(&out.stdout).lines().next().unwrap_or("").to_string();
        assert!(first.starts_with(if format == "dot" { "digraph" } else { "flowchart" }), "{first}");
    }
}

/// The plan's instance and solution, checked by `dexterc validate`.
fn validated_plan(mission: &str, scene: &str, llm: &str, name: &str) -> serde_json::Value {
    let out =
        dexterc(&["plan", mission, "--scene", scene, "--llm", llm, "--format", "json", "--time-limit", "1"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let dir = common::Scratch::new(name);
    let instance = dir.join("instance.json");
    let solution = dir.join("solution.json");
    std::fs::write(&instance, json["instance"].to_string()).unwrap();
    std::fs::write(&solution, json["solution"].to_string()).unwrap();
    let checked = dexterc(&["validate", instance.to_str().unwrap(), solution.to_str().unwrap()]);
    assert!(checked.status.success(), "{}", text(&checked.stderr));
    json
}

#[test]
fn plans_for_both_scenarios_pass_the_validator() {
    let json = validated_plan(INDUSTRIAL, INDUSTRIAL_SCENE, "rules", "industrial");
    let ids: Vec<&str> =
        json["instance"]["tasks"].as_array().unwrap().iter().map(|t| t["id"].as_str().unwrap()).collect();
    for expected in [
        "extinguish(fire_a)",
        "extinguish(fire_b)",
        "rescue(victim_a)",
        "rescue(victim_b)",
        "seal_leak(leak_a)",
    ] {
        assert!(ids.contains(&expected), "{expected} not in {ids:?}");
    }
    // The large fire is served before the small one (a `prioritize`).
    let index = |id: &str| ids.iter().position(|t| *t == id).unwrap();
    let precedences = json["instance"]["task_precedences"].as_array().unwrap();
    assert!(
        precedences
            .iter()
            .any(|p| p["before"] == index("extinguish(fire_a)") && p["after"] == index("extinguish(fire_b)"))
    );
    // Each subtask goes to a robot of the type its strategy names.
    for robot in json["solution"]["robots"].as_array().unwrap() {
        let id = robot["robot_id"].as_str().unwrap();
        for entry in robot["schedule"].as_array().unwrap() {
            let subtask = entry["subtask"].as_str().unwrap();
            let skill = json["instance"]["tasks"]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(|t| t["strategies"].as_array().unwrap())
                .flat_map(|s| s["subtasks"].as_array().unwrap())
                .find(|s| s["id"] == subtask)
                .map(|s| s["skill"].as_str().unwrap().to_string())
                .unwrap();
            let robot_type = skill.split('/').next().unwrap();
            assert!(id.starts_with(robot_type), "{id} does {skill}");
        }
    }
    let out = dexterc(&["plan", ARCTIC, "--scene", ARCTIC_SCENE, "--time-limit", "0.5"]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{}", text(&out.stderr));
    for line in ["strategies:", "  decontaminate(zone_a): ", "robots:", "  multi_uav_1:"] {
        assert!(stdout.contains(line), "{line} not in {stdout}");
    }
    let arctic = validated_plan(ARCTIC, ARCTIC_SCENE, "rules", "arctic");
    assert!(arctic["solution"]["makespan"].as_f64().unwrap() > 0.0);
    // Later, with a sand heap and fewer robots (the scene lists them).
    let sand = validated_plan(INDUSTRIAL, "missions/scenes/industrial_sand_found.json", "rules", "sand");
    let robots = sand["instance"]["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 6);
    let fire = &sand["instance"]["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["id"] == "extinguish(fire_c)")
        .unwrap();
    let strategies: Vec<&str> =
        fire["strategies"].as_array().unwrap().iter().map(|s| s["id"].as_str().unwrap()).collect();
    assert!(strategies.contains(&"smother with sand [sand_a]"), "{strategies:?}");
}

#[test]
fn a_replayed_model_session_plans_with_the_models_strategies() {
    let llm = "replay:runtime/tests/cassettes/industrial_four_stages.json";
    let out = dexterc(&[
        "plan",
        INDUSTRIAL,
        "--scene",
        INDUSTRIAL_SCENE,
        "--llm",
        llm,
        "--emit",
        "layered-dag",
        "--log",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(stdout.contains("task extinguish(fire)  [model, answer 1]"), "{stdout}");
    assert!(stdout.contains("two suppression drones fill and spray together"), "{stdout}");
    let stderr = text(&out.stderr);
    assert!(stderr.contains("extinguish [sequences]: answer 1 accepted"), "{stderr}");
    assert!(stderr.contains("total"), "{stderr}");
    validated_plan(INDUSTRIAL, INDUSTRIAL_SCENE, llm, "replayed");
}

#[test]
fn a_model_without_answers_falls_back_to_the_declared_strategies() {
    // The arctic session has no answer for the industrial prompts.
    let llm = "replay:runtime/tests/cassettes/arctic_four_stages.json";
    let out =
        dexterc(&["plan", INDUSTRIAL, "--scene", INDUSTRIAL_SCENE, "--llm", llm, "--emit", "layered-dag"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("task extinguish(fire)  [declared, model failed]"));
    let stderr = text(&out.stderr);
    assert!(stderr.contains("falling back to the declared strategies"), "{stderr}");
    assert!(stderr.contains("has no answer for request"), "{stderr}");
}

#[test]
fn bad_input_is_a_clear_message_and_no_panic() {
    let dir = common::Scratch::new("bad");
    let scene = dir.join("scene.json");
    std::fs::write(
        &scene,
        r#"{"format": "dexter-scene/1",
            "robots": [{"id": "r1", "type": "fire_truck", "position": [1, 1]}],
            "features": [{"id": "f1", "kind": "lava", "position": [1, 1]},
                         {"id": "f2", "kind": "fire", "position": [100, 1], "attributes": {"size": "huge"}}]}"#,
    )
    .unwrap();
    let scene = scene.to_str().unwrap();
    let cases: [(&[&str], u8, &str); 8] = [
        (&["plan", INDUSTRIAL, "--scene", "missing.json"], 2, "cannot read `missing.json`"),
        (&["plan", INDUSTRIAL, "--scene", "Cargo.toml"], 2, "not a scene"),
        (&["plan", INDUSTRIAL, "--scene", scene], 2, "unknown robot type `fire_truck`"),
        (&["plan", INDUSTRIAL, "--llm", "gpt"], 2, "expected `rules`, `declared`, `replay:CASSETTE.json`"),
        (&["plan", INDUSTRIAL, "--llm", "replay:missing.json"], 2, "cannot read missing.json"),
        (&["plan", INDUSTRIAL, "--llm", "missing.wasm"], 2, "plugin `missing` cannot be read"),
        (&["plan", INDUSTRIAL, "--format", "dot"], 2, "`--emit plan` prints as text or json"),
        (&["plan", "tests/diagnostics/cases/E0201_unknown_name.dx"], 1, "E0201"),
    ];
    for (args, code, message) in cases {
        let out = dexterc(args);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(i32::from(code)), "{args:?}: {stderr}");
        assert!(stderr.contains(message), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    let out = dexterc(&["plan", "missions/examples/strategies.dx"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("the mission asks for no task in this scene"));
    // The switches reach the generator: a one-shot prompt the cassette lacks.
    let llm = "replay:runtime/tests/cassettes/industrial_four_stages.json";
    let out =
        dexterc(&["plan", INDUSTRIAL, "--scene", INDUSTRIAL_SCENE, "--llm", llm, "--one-shot", "--log"]);
    assert!(out.status.success());
    assert!(text(&out.stderr).contains("extinguish [one_shot]: failed"), "{}", text(&out.stderr));
    let skip =
        ["plan", INDUSTRIAL, "--scene", INDUSTRIAL_SCENE, "--llm", llm, "--skip", "context,guide", "--log"];
    let stderr = text(&dexterc(&skip).stderr);
    assert!(stderr.contains("rescue [context]: skipped (ablation)"), "{stderr}");
    assert!(stderr.contains("rescue [meta_policy]: failed"), "{stderr}");
    // Every mistake of the scene at once.
    let out = dexterc(&["plan", INDUSTRIAL, "--scene", scene]);
    let stderr = text(&out.stderr);
    for part in
        ["unknown feature kind `lava`", "outside the world", "attribute `size` is \"huge\", expected one of"]
    {
        assert!(stderr.contains(part), "{part}: {stderr}");
    }
}

#[test]
fn the_shipped_replay_plugin_in_its_sandbox_answers_as_the_native_replay_does() {
    // The same session, once through the native replay and once through
    // the `replay` WebAssembly plugin (the cassette handed over as the
    // operator's configuration value), must give the same layered DAG.
    let cassette = "runtime/tests/cassettes/industrial_four_stages.json";
    let dir = common::Scratch::new("wasm-replay");
    let operator = dir.join("plugins.json");
    let text_of_cassette = std::fs::read_to_string(cassette).unwrap();
    let settings = serde_json::json!({"plugins": {"replay": {"config": {"cassette": text_of_cassette}}}});
    std::fs::write(&operator, settings.to_string()).unwrap();
    let args = |llm: &'static str| {
        ["plan", INDUSTRIAL, "--scene", INDUSTRIAL_SCENE, "--llm", llm, "--emit", "layered-dag"]
    };
    let native = dexterc(&args("replay:runtime/tests/cassettes/industrial_four_stages.json"));
    let env: [(&str, &Path); 2] = [("DEXTER_PLUGINS_CONFIG", &operator), ("DEXTER_CACHE_DIR", &dir)];
    let plugin = common::dexterc_in(Path::new(env!("CARGO_MANIFEST_DIR")), &args("replay"), &env);
    assert!(plugin.status.success(), "{}", text(&plugin.stderr));
    assert!(text(&plugin.stdout).contains("[model, answer 1]"), "{}", text(&plugin.stdout));
    assert_eq!(text(&plugin.stdout), text(&native.stdout));
}

#[test]
fn behavior_trees_hold_each_robots_plan_in_order_with_its_waits() {
    let args = ["plan", INDUSTRIAL, "--scene", INDUSTRIAL_SCENE, "--time-limit", "0"];
    let json = dexterc(&[&args[..], &["--format", "json"]].concat());
    assert!(json.status.success(), "{}", text(&json.stderr));
    let json: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    let out = dexterc(&[&args[..], &["--emit", "bt"]].concat());
    assert!(out.status.success(), "{}", text(&out.stderr));
    let xml = text(&out.stdout);
    let document = roxmltree::Document::parse(&xml).unwrap_or_else(|e| panic!("{e}\n{xml}"));
    let root = document.root_element();
    assert_eq!(root.tag_name().name(), "root");
    assert_eq!(root.attribute("BTCPP_format"), Some("4"));
    let trees: Vec<_> = root.children().filter(|n| n.has_tag_name("BehaviorTree")).collect();
    let robots = json["solution"]["robots"].as_array().unwrap();
    assert_eq!(trees.len(), json["instance"]["robots"].as_array().unwrap().len());
    let tasks = json["instance"]["tasks"].as_array().unwrap();
    let subtask = |id: &str| {
        tasks
            .iter()
            .flat_map(|t| t["strategies"].as_array().unwrap().iter().map(move |s| (t, s)))
            .find_map(|(t, s)| {
                let subs = s["subtasks"].as_array().unwrap();
                subs.iter()
                    .find(|x| x["id"] == id)
                    .map(|x| (t["id"].as_str().unwrap(), subs.clone(), x.clone()))
            })
            .unwrap()
    };
    let robot_of = |id: &str| {
        robots
            .iter()
            .find(|r| r["schedule"].as_array().unwrap().iter().any(|e| e["subtask"] == id))
            .map(|r| r["robot_id"].as_str().unwrap().to_string())
    };
    let mut skills_run = 0;
    for robot in robots {
        let id = robot["robot_id"].as_str().unwrap();
        let tree = trees.iter().find(|t| t.attribute("ID") == Some(id)).expect(id);
        let nodes: Vec<_> = tree.descendants().filter(|n| n.is_element()).collect();
        let runs: Vec<&str> = nodes
            .iter()
            .filter(|n| n.has_tag_name("RunSkill"))
            .map(|n| n.attribute("subtask").unwrap())
            .collect();
        let planned: Vec<&str> =
            robot["schedule"].as_array().unwrap().iter().map(|e| e["subtask"].as_str().unwrap()).collect();
        assert_eq!(runs, planned, "{id}");
        skills_run += runs.len();
        // Each RunSkill comes after a MoveTo its location (only waits between
        // them), and after a wait for each subtask it follows that another
        // robot does.
        for (k, node) in nodes.iter().enumerate() {
            if !node.has_tag_name("RunSkill") {
                continue;
            }
            let (_, strategy, spec) = subtask(node.attribute("subtask").unwrap());
            // The robot goes first, then waits there: the MoveTo before the waits.
            let go = nodes[..k].iter().rev().find(|n| !n.tag_name().name().starts_with("Wait")).unwrap();
            assert!(go.has_tag_name("MoveTo"), "{:?} before a RunSkill", go.tag_name());
            let x: f64 = go.attribute("x").unwrap().parse().unwrap();
            assert!((x - spec["location"][0].as_f64().unwrap()).abs() < 1e-9);
            let waits: Vec<&str> = nodes[..k]
                .iter()
                .filter(|n| n.has_tag_name("WaitSubtask"))
                .map(|n| n.attribute("subtask").unwrap())
                .collect();
            for after in spec["after"].as_array().into_iter().flatten() {
                let before = strategy[after.as_u64().unwrap() as usize]["id"].as_str().unwrap();
                if robot_of(before).as_deref() != Some(id) {
                    assert!(waits.contains(&before), "{id}: {} does not wait for {before}", spec["id"]);
                }
            }
        }
    }
    assert!(skills_run > 0);
    // The large fire first: the small fire's first subtask waits for it to start.
    assert!(xml.contains(r#"<WaitTask task="extinguish(fire_a)" until="started"/>"#), "{xml}");
    let model: Vec<&str> = root
        .children()
        .filter(|n| n.has_tag_name("TreeNodesModel"))
        .flat_map(|m| m.children().filter(|n| n.is_element()).map(|n| n.attribute("ID").unwrap()))
        .collect();
    assert_eq!(model, ["MoveTo", "RunSkill", "WaitSubtask", "WaitTask"]);
    let bad = dexterc(&[&args[..], &["--emit", "bt", "--format", "json"]].concat());
    assert_eq!(bad.status.code(), Some(2));
    assert!(text(&bad.stderr).contains("`--emit bt` prints XML"));
}
