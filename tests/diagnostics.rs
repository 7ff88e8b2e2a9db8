//! Diagnostic tests: every file (or directory, through its `main.dx`) in
//! `tests/diagnostics/cases` is checked by the real binary. Expected
//! diagnostics are written inline, rustc-style: `//~ CODE` at the end of the
//! line the diagnostic's primary label starts on, `//~^ CODE` for the line
//! above. The test fails on a missing or an unexpected diagnostic, and the
//! rendered and JSON output of each case is an insta snapshot.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

const CASES: &str = "tests/diagnostics/cases";

fn cases() -> Vec<(String, PathBuf)> {
    let mut cases: Vec<(String, PathBuf)> = std::fs::read_dir(CASES)
        .expect("cases directory")
        .map(|entry| entry.expect("entry").path())
        .map(|path| {
            let name = path.file_stem().unwrap().to_string_lossy().into_owned();
            let root = if path.is_dir() { path.join("main.dx") } else { path };
            (name, root)
        })
        .collect();
    cases.sort();
    cases
}

/// Runs `dexterc check` from the case directory so paths in the output are
/// short and the same on every machine.
fn run(root: &Path, json: bool) -> (i32, String, String) {
    let dir = root.parent().unwrap();
    let mut command = Command::new(env!("CARGO_BIN_EXE_dexterc"));
    command.current_dir(dir).arg("check").arg(root.file_name().unwrap()).env("NO_COLOR", "1");
    if json {
        command.args(["--format", "json"]);
    }
    let output = command.output().expect("run dexterc");
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    (output.status.code().unwrap_or(-1), stdout, stderr)
}

/// `(file, line, code)` for every `//~` annotation in the `.dx` files of a case.
fn expected(root: &Path, case_is_dir: bool) -> BTreeSet<(String, usize, String)> {
    let files: Vec<PathBuf> =
        if case_is_dir { walk(root.parent().unwrap()) } else { vec![root.to_path_buf()] };
    let mut out = BTreeSet::new();
    for file in files {
        let text = String::from_utf8_lossy(&std::fs::read(&file).unwrap()).into_owned();
        let name = file.strip_prefix(root.parent().unwrap()).unwrap().display().to_string();
        for (index, line) in text.lines().enumerate() {
            let Some(annotation) = line.split("//~").nth(1) else { continue };
            let above = annotation.starts_with('^');
            let code = annotation.trim_start_matches('^').trim().to_string();
            out.insert((name.clone(), if above { index } else { index + 1 }, code));
        }
    }
    out
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files.extend(walk(&path));
        } else if path.extension().is_some_and(|e| e == "dx") {
            files.push(path);
        }
    }
    files
}

#[test]
fn every_case_reports_exactly_its_annotations() {
    let mut failures = Vec::new();
    for (name, root) in cases() {
        let is_dir =
            root.ends_with("main.dx") && root.parent().unwrap().file_name().unwrap() == name.as_str();
        let (status, stdout, _) = run(&root, true);
        let document: serde_json::Value = serde_json::from_str(&stdout).expect("json output");
        let actual: BTreeSet<(String, usize, String)> = document["diagnostics"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| {
                let file = d["file"].as_str().unwrap().to_string();
                let line = d["start"]["line"].as_u64().unwrap() as usize;
                let file = Path::new(&file).to_string_lossy().trim_start_matches("./").to_string();
                (file, line, d["code"].as_str().unwrap().to_string())
            })
            .collect();
        let expected = expected(&root, is_dir);
        if actual != expected {
            failures.push(format!(
                "{name}:\n  missing:    {:?}\n  unexpected: {:?}",
                expected.difference(&actual).collect::<Vec<_>>(),
                actual.difference(&expected).collect::<Vec<_>>()
            ));
        }
        let has_error = expected.iter().any(|(_, _, code)| code.starts_with('E'));
        if status != if has_error { 1 } else { 0 } {
            failures.push(format!("{name}: exit status {status}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn rendered_and_json_output_snapshots() {
    for (name, root) in cases() {
        let (_, _, rendered) = run(&root, false);
        insta::assert_snapshot!(format!("{name}.rendered"), rendered);
        let (_, json, _) = run(&root, true);
        insta::assert_snapshot!(format!("{name}.json"), json);
    }
}

#[test]
fn every_code_has_a_case() {
    let output = Command::new(env!("CARGO_BIN_EXE_dexterc")).args(["explain", "all"]).output().unwrap();
    let listing = String::from_utf8(output.stdout).unwrap();
    let covered: BTreeSet<String> = cases()
        .iter()
        .flat_map(|(_, root)| {
            let is_dir = root.ends_with("main.dx");
            expected(root, is_dir).into_iter().map(|(_, _, code)| code)
        })
        .collect();
    let codes: Vec<&str> = listing.lines().filter_map(|l| l.split_whitespace().next()).collect();
    assert!(codes.len() > 30, "explain all lists the codes");
    let missing: Vec<&&str> = codes.iter().filter(|c| !covered.contains(**c)).collect();
    assert!(missing.is_empty(), "codes without a bad example: {missing:?}");
}
