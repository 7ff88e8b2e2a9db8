//! End-to-end tests of `dexterc compile`: snapshots of `--emit ltl`,
//! `poset` and `dag` for the shipped missions, and its exit codes.

use std::process::Command;

mod common;

fn dexterc(args: &[&str]) -> std::process::Output {
    common::dexterc_in(std::path::Path::new(env!("CARGO_MANIFEST_DIR")), args, &[])
}

#[test]
fn emit_ltl_of_the_shipped_missions() {
    for mission in [
        "missions/industrial_emergency.dx",
        "missions/arctic_protection.dx",
        "missions/examples/hello.dx",
        "missions/examples/temporal.dx",
        "missions/examples/priorities.dx",
    ] {
        let name = mission.trim_start_matches("missions/").replace(['/', '.'], "_");
        let text = dexterc(&["compile", mission, "--emit", "ltl"]);
        assert_eq!(text.status.code(), Some(0), "{}", String::from_utf8_lossy(&text.stderr));
        insta::assert_snapshot!(format!("{name}.ltl.text"), String::from_utf8(text.stdout).unwrap());
        let json = dexterc(&["compile", mission, "--emit", "ltl", "--format", "json"]);
        let document: serde_json::Value = serde_json::from_slice(&json.stdout).expect("JSON");
        // The formula in the JSON parses back as Spot syntax.
        let phi = document["phi"].as_str().unwrap();
        let mut ltl = dexter_compiler::ltl::Ltl::new();
        assert!(ltl.parse(phi).is_ok(), "{phi}");
        insta::assert_snapshot!(format!("{name}.ltl.json"), String::from_utf8(json.stdout).unwrap());
    }
}

#[test]
fn rposets_and_task_dags_of_the_shipped_missions() {
    for mission in [
        "missions/industrial_emergency.dx",
        "missions/arctic_protection.dx",
        "missions/examples/temporal.dx",
        "missions/examples/priorities.dx",
    ] {
        let name = mission.trim_start_matches("missions/").replace(['/', '.'], "_");
        let run = |emit: &str, format: &str| {
            let out = dexterc(&["compile", mission, "--emit", emit, "--format", format]);
            assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
            assert!(out.stderr.is_empty(), "no bound is hit: {}", String::from_utf8_lossy(&out.stderr));
            String::from_utf8(out.stdout).unwrap()
        };
        insta::assert_snapshot!(format!("{name}.poset.text"), run("poset", "text"));
        insta::assert_snapshot!(format!("{name}.dag.text"), run("dag", "text"));
        let json: serde_json::Value = serde_json::from_str(&run("dag", "json")).expect("JSON");
        let nodes = json["nodes"].as_array().unwrap().len();
        for edge in json["edges"].as_array().unwrap() {
            assert!(
                edge["from"].as_u64().unwrap() < nodes as u64 && edge["to"].as_u64().unwrap() < nodes as u64
            );
        }
        let poset: serde_json::Value = serde_json::from_str(&run("poset", "json")).expect("JSON");
        assert_eq!(poset["version"], 1);
    }
    let industrial = "missions/industrial_emergency.dx";
    let mermaid = dexterc(&["compile", industrial, "--emit", "dag", "--format", "mermaid"]);
    insta::assert_snapshot!("industrial_emergency.dag.mermaid", String::from_utf8(mermaid.stdout).unwrap());
    let dot = dexterc(&["compile", industrial, "--emit", "dag", "--format", "dot"]);
    insta::assert_snapshot!("industrial_emergency.dag.dot", String::from_utf8(dot.stdout).unwrap());
}

#[test]
fn compile_exit_codes() {
    let bad = dexterc(&["compile", "tests/diagnostics/cases/E0204_undefined_task.dx", "--emit", "ltl"]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("E0204"));
    let library = dexterc(&["compile", "missions/fleets/common.dx", "--emit", "ltl"]);
    assert_eq!(library.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&library.stderr).contains("no mission"));
    assert_eq!(dexterc(&["compile", "missing.dx", "--emit", "ltl"]).status.code(), Some(2));
    assert_eq!(dexterc(&["compile", "missions/examples/hello.dx", "--emit", "trace"]).status.code(), Some(2));
    assert_eq!(
        dexterc(&["compile", "missions/examples/hello.dx", "--emit", "poset", "--format", "dot"])
            .status
            .code(),
        Some(1)
    );
    assert_eq!(
        dexterc(&["compile", "missions/examples/hello.dx", "--emit", "nba", "--format", "mermaid"])
            .status
            .code(),
        Some(1)
    );
    assert_eq!(
        dexterc(&["compile", "missions/examples/hello.dx", "--emit", "ltl", "--format", "dot"]).status.code(),
        Some(1)
    );
}

#[test]
fn ltl_translation_outputs() {
    let hoa = dexterc(&["ltl", "G (p0 -> F p1)"]);
    assert_eq!(hoa.status.code(), Some(0));
    insta::assert_snapshot!("ltl_response.hoa", String::from_utf8(hoa.stdout).unwrap());
    let ba = dexterc(&["ltl", "G (p0 -> F p1)", "--ba"]);
    insta::assert_snapshot!("ltl_response.ba.hoa", String::from_utf8(ba.stdout).unwrap());
    let dot = dexterc(&["ltl", "a U b", "--emit", "dot"]);
    assert!(String::from_utf8(dot.stdout).unwrap().starts_with("digraph automaton {"));
    let stats = String::from_utf8(dexterc(&["ltl", "GFa & GFb", "--emit", "stats"]).stdout).unwrap();
    assert!(stats.contains("2 acceptance sets"), "{stats}");
}

#[test]
fn ltl_translation_refuses_bad_and_huge_formulas() {
    for bad in ["", "G (a", "a U", "a $ b"] {
        let output = dexterc(&["ltl", bad]);
        assert_eq!(output.status.code(), Some(1), "{bad}");
        assert!(String::from_utf8_lossy(&output.stderr).contains("E0603"), "{bad}");
    }
    // A conjunction too large for one automaton is printed part by part.
    let huge: Vec<String> = (0..70).map(|i| format!("F p{i}")).collect();
    let output = dexterc(&["ltl", &huge.join(" & "), "--emit", "stats"]);
    assert_eq!(output.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&output.stderr).contains("70 conjuncts"));
    assert!(String::from_utf8_lossy(&output.stdout).starts_with("product of 70 "));
    // Anything else too large is refused.
    let wide: Vec<String> = (0..24).map(|i| format!("F p{i}")).collect();
    let output = dexterc(&["ltl", &format!("({}) | q", wide.join(" & ")), "--emit", "stats"]);
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("too large"));
}

#[test]
fn observations_never_share_a_proposition_with_a_task() {
    let dir = common::Scratch::new("observations");
    let mission = "feature fire\ntask obs_fire\ntask extinguish(f: fire)\n\
                   mission {\n    eventually obs_fire\n    on fire f => eventually extinguish(f)\n}\n";
    std::fs::write(dir.join("m.dx"), mission).unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_dexterc"))
        .args(["compile", "m.dx", "--emit", "ltl", "--format", "json"])
        .current_dir(&dir)
        .output()
        .unwrap();
    let document: serde_json::Value = serde_json::from_slice(&output.stdout).expect("JSON");
    let names: Vec<&str> =
        document["propositions"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    let unique: std::collections::BTreeSet<&&str> = names.iter().collect();
    assert_eq!(unique.len(), names.len(), "{names:?}");
    assert!(names.contains(&"obs_fire") && names.contains(&"obs_fire_"), "{names:?}");
}

#[test]
fn mission_automata() {
    let hoa = dexterc(&["compile", "missions/examples/hello.dx", "--emit", "hoa"]);
    assert_eq!(hoa.status.code(), Some(0));
    insta::assert_snapshot!("hello.nba.hoa", String::from_utf8(hoa.stdout).unwrap());
    let tgba = dexterc(&["compile", "missions/examples/priorities.dx", "--emit", "tgba", "--format", "json"]);
    let stats: serde_json::Value = serde_json::from_slice(&tgba.stdout).expect("JSON");
    assert_eq!(stats["kind"], "tgba");
    assert!(stats["states"].as_u64().unwrap() > 1);
    let dot = dexterc(&["compile", "missions/examples/temporal.dx", "--emit", "nba", "--format", "dot"]);
    assert!(String::from_utf8(dot.stdout).unwrap().contains("doublecircle"));
    // The scenarios' formulas are printed as the automata of their
    // conjuncts, one HOA document each.
    let big = dexterc(&["compile", "missions/industrial_emergency.dx", "--emit", "tgba"]);
    assert_eq!(big.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&big.stderr).contains("16 conjuncts"));
    let text = String::from_utf8(big.stdout).unwrap();
    assert_eq!(text.matches("HOA: v1").count(), 16);
    assert_eq!(text.matches("--END--").count(), 16);
    let stats = dexterc(&["compile", "missions/arctic_protection.dx", "--emit", "nba", "--format", "json"]);
    let stats: serde_json::Value = serde_json::from_slice(&stats.stdout).expect("JSON");
    assert_eq!(stats["product_of"].as_array().unwrap().len(), 15);
}
