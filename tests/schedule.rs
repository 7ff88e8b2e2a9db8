//! End-to-end tests of `dexterc schedule` and `dexterc validate`: a tiny
//! instance scheduled and validated through the real binary, an edited
//! solution rejected, and clean errors (no panic, exit 2) on broken input.

use std::path::PathBuf;
use std::process::Output;

mod common;

fn dexterc(args: &[&str]) -> Output {
    common::dexterc_in(std::path::Path::new(env!("CARGO_MANIFEST_DIR")), args, &[])
}

fn tiny(name: &str) -> String {
    // CI lays shared/ beside the clone; the tests need it.
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/bench/sched/tiny").join(name);
    assert!(path.is_file(), "{} is missing", path.display());
    path.to_string_lossy().into_owned()
}

#[test]
fn schedule_then_validate_a_tiny_instance() {
    let instance = tiny("tiny_03.json");
    let dir = common::Scratch::new("ok");
    let out = dir.join("solution.json");
    let run =
        dexterc(&["schedule", &instance, "--time-limit", "5", "--seed", "3", "--out", out.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(0), "{}", String::from_utf8_lossy(&run.stderr));
    let document: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(document["format"], "mrta-sched-solution/1");
    assert_eq!(document["status"], "OPTIMAL");
    for field in ["strategies", "robots", "makespan", "bound", "wall_time_s"] {
        assert!(!document[field].is_null(), "{field}");
    }
    let check = dexterc(&["validate", &instance, out.to_str().unwrap()]);
    assert_eq!(check.status.code(), Some(0), "{}", String::from_utf8_lossy(&check.stderr));
    let printed = String::from_utf8(check.stdout).unwrap();
    let makespan: f64 = printed.trim().trim_start_matches("makespan ").parse().unwrap();
    assert!((makespan - document["makespan"].as_f64().unwrap()).abs() < 1e-5, "{printed}");
    // No leftover temporary file beside the output.
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);

    // A planted violation: the claimed makespan is off.
    let mut edited = document.clone();
    edited["makespan"] = serde_json::json!(makespan + 1.0);
    let bad = dir.join("bad.json");
    std::fs::write(&bad, edited.to_string()).unwrap();
    let check = dexterc(&["validate", &instance, bad.to_str().unwrap()]);
    assert_eq!(check.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&check.stderr).contains("violation: makespan"));

    // Without --out the document goes to stdout; progress only when asked (stderr is a pipe here).
    let run = dexterc(&["schedule", &instance, "--time-limit", "5"]);
    assert_eq!(run.status.code(), Some(0));
    let quiet = String::from_utf8_lossy(&run.stderr).into_owned();
    assert_eq!(quiet.lines().count(), 1, "only the summary line: {quiet}");
    let loud = dexterc(&["schedule", &instance, "--time-limit", "5", "--progress"]);
    let progress = String::from_utf8_lossy(&loud.stderr).into_owned();
    assert!(progress.lines().count() > 1 && progress.contains("bound"), "{progress}");
    let stdout: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(stdout["makespan"], document["makespan"]);

    // The paper's method gives the same optimum, and the validator agrees.
    let paper = dir.join("milp.json");
    let run = dexterc(&["schedule", &instance, "--method", "milp", "--out", paper.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(0), "{}", String::from_utf8_lossy(&run.stderr));
    let milp: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&paper).unwrap()).unwrap();
    assert_eq!(milp["status"], "OPTIMAL");
    assert!((milp["makespan"].as_f64().unwrap() - makespan).abs() < 1e-6, "{milp}");
    let check = dexterc(&["validate", &instance, paper.to_str().unwrap()]);
    assert_eq!(check.status.code(), Some(0), "{}", String::from_utf8_lossy(&check.stderr));
    let wrong = dexterc(&["schedule", &instance, "--method", "simplex"]);
    assert_eq!(wrong.status.code(), Some(2));
}

#[test]
fn broken_inputs_are_clean_errors() {
    let dir = common::Scratch::new("broken");
    let cases = [
        ("not_json.json", "{ this is not json".to_string(), "malformed instance"),
        (
            "negative.json",
            std::fs::read_to_string(tiny("tiny_00.json")).unwrap().replacen("16.0", "-16.0", 1),
            "negative",
        ),
        (
            "skill.json",
            std::fs::read_to_string(tiny("tiny_00.json")).unwrap().replacen(
                "\"skill2\"",
                "\"skill_nobody\"",
                1,
            ),
            "needs skill `skill2`, which no robot has",
        ),
    ];
    for (name, text, expected) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let run = dexterc(&["schedule", path.to_str().unwrap(), "--time-limit", "1"]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{name}: {stderr}");
        assert!(stderr.contains("error:") && stderr.contains(expected), "{name}: {stderr}");
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    }
    let missing = dexterc(&["schedule", "no/such/file.json"]);
    assert_eq!(missing.status.code(), Some(2));
    let bad_solution = dir.join("solution.json");
    std::fs::write(&bad_solution, "[1, 2").unwrap();
    let check = dexterc(&["validate", &tiny("tiny_00.json"), bad_solution.to_str().unwrap()]);
    assert_eq!(check.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&check.stderr).contains("malformed solution"));
}
