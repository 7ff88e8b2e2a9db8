//! End-to-end tests of `dexterc draft`: a replayed answer that checks clean
//! is printed or written; one that does not is never written, and its
//! diagnostics are shown; a draft without a model is refused. (The repair
//! loop itself is tested in `dexter_runtime::draft`.)

use std::path::Path;

use dexter_runtime::llm::cassette::Cassette;
use dexter_runtime::llm::{Completion, Usage};

mod common;

const TEXT: &str = "Put out every fire; large fires first.";

const CLEAN: &str = r#"import "fleets/emergency.dx"

world plant {
    area 40 m x 60 m
    water_reservoir at (5, 30) { volume: large }
}

feature fire "a fire" { size: small | large }

task extinguish(f: fire) "put out fire f"

mission "Put out every fire, large ones first" {
    on fire f => eventually extinguish(f)
    prioritize extinguish(f) where f.size == large over extinguish(g) where g.size == small
}

strategy extinguish(f) when water_reservoir "fill, then spray" {
    fill:  suppression_uav does refill_water at nearest water_reservoir
    spray: same robot as fill does spray_water at f after fill
}
"#;

/// A folder with the fleet files and a cassette answering the first
/// request with `answer`.
fn folder(name: &str, answer: &str) -> common::Scratch {
    let dir = common::Scratch::new(name);
    std::fs::create_dir_all(dir.join("fleets")).unwrap();
    let fleets = Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/fleets");
    for file in ["emergency.dx", "common.dx"] {
        std::fs::copy(fleets.join(file), dir.join("fleets").join(file)).unwrap();
    }
    let fleet = std::fs::read_to_string(dir.join("fleets/emergency.dx")).unwrap();
    let request = dexter_runtime::draft::first_request(TEXT, &fleet, "fleets/emergency.dx");
    let mut cassette = Cassette::default();
    let completion = Completion { content: answer.into(), model: "hand".into(), usage: Usage::default() };
    cassette.push(&request, &Ok(completion));
    cassette.save(&dir.join("session.json")).unwrap();
    dir
}

fn draft(dir: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["draft", TEXT, "--fleet", "fleets/emergency.dx", "--llm", "replay:session.json"];
    args.extend_from_slice(extra);
    common::dexterc_in(dir, &args, &[])
}

#[test]
fn a_clean_answer_is_printed_or_written() {
    let dir = folder("clean", &format!("```dx\n{CLEAN}```"));
    let out = draft(&dir, &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(String::from_utf8_lossy(&out.stdout), CLEAN);
    assert!(String::from_utf8_lossy(&out.stderr).contains("checks clean after 1 answer"));
    let out = draft(&dir, &["--out", "draft.dx"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read_to_string(dir.join("draft.dx")).unwrap(), CLEAN);
    // The written mission checks clean on its own.
    assert!(common::dexterc_in(&dir, &["check", "draft.dx"], &[]).status.success());
}

#[test]
fn an_answer_that_does_not_check_is_never_written() {
    let broken = CLEAN.replace("spray_water at f", "sprey_water at f");
    let dir = folder("broken", &broken);
    let out = draft(&dir, &["--out", "draft.dx", "--max-answers", "1"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("sprey_water") && stderr.contains("nothing was written"), "{stderr}");
    assert!(!dir.join("draft.dx").exists());
    // A second answer is asked for, with the diagnostics; the cassette has none.
    let out = draft(&dir, &["--out", "draft.dx"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("has no answer for request"));
    assert!(!dir.join("draft.dx").exists());
    let out =
        common::dexterc_in(&dir, &["draft", TEXT, "--fleet", "fleets/emergency.dx", "--llm", "rules"], &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("`draft` needs a model"));
}
