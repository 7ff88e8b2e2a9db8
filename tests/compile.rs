//! End-to-end tests of `dexterc compile`: snapshots of `--emit ltl` for the
//! shipped missions, and its exit codes.

use std::process::Command;

fn dexterc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dexterc"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NO_COLOR", "1")
        .output()
        .expect("run dexterc")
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
fn compile_exit_codes() {
    let bad = dexterc(&["compile", "tests/diagnostics/cases/E0204_undefined_task.dx", "--emit", "ltl"]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("E0204"));
    let library = dexterc(&["compile", "missions/fleets/common.dx", "--emit", "ltl"]);
    assert_eq!(library.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&library.stderr).contains("no mission"));
    assert_eq!(dexterc(&["compile", "missing.dx", "--emit", "ltl"]).status.code(), Some(2));
    assert_eq!(dexterc(&["compile", "missions/examples/hello.dx", "--emit", "nba"]).status.code(), Some(2));
}
