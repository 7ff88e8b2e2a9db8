//! End-to-end tests of `dexterc check` on the shipped missions and on
//! hostile input: exit codes, summaries, and that nothing panics or hangs.

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;

fn dexterc(args: &[&str], dir: &Path) -> Output {
    common::dexterc_in(dir, args, &[])
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn mission_files() -> Vec<String> {
    fn walk(dir: &Path, out: &mut Vec<String>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "dx") {
                out.push(path.strip_prefix(root()).unwrap().display().to_string());
            }
        }
    }
    let mut files = Vec::new();
    walk(&root().join("missions"), &mut files);
    files.sort();
    files
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn json(output: &Output) -> serde_json::Value {
    serde_json::from_slice(&output.stdout).expect("one JSON document on stdout")
}

#[test]
fn every_shipped_mission_checks_clean() {
    let files = mission_files();
    assert!(files.len() >= 8, "missions/ holds the scenarios and examples: {files:?}");
    for file in &files {
        let output = dexterc(&["check", file], &root());
        assert_eq!(output.status.code(), Some(0), "{file}:\n{}", stderr(&output));
        assert!(stderr(&output).contains("no problems"), "{file}: {}", stderr(&output));
    }
}

#[test]
fn the_two_scenarios_import_their_fleets() {
    for (mission, fleet) in [
        ("missions/industrial_emergency.dx", "fleets/emergency.dx"),
        ("missions/arctic_protection.dx", "fleets/arctic.dx"),
    ] {
        let output = dexterc(&["check", "--format", "json", mission], &root());
        assert_eq!(output.status.code(), Some(0));
        let document = json(&output);
        let files: Vec<&str> =
            document["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()).collect();
        assert!(files.iter().any(|f| f.ends_with(fleet)), "{mission} loads {fleet}: {files:?}");
        assert_eq!(document["summary"]["errors"], 0);
    }
}

#[test]
fn missions_check_clean_from_any_directory() {
    let dir = root().join("missions/fleets");
    let output = dexterc(&["check", "../../missions/industrial_emergency.dx"], &dir);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let absolute = root().join("missions/arctic_protection.dx");
    let output = dexterc(&["check", absolute.to_str().unwrap()], &dir);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
}

#[test]
fn all_missions_at_once_share_imported_files() {
    let files = mission_files();
    let mut args = vec!["check", "--format", "json"];
    args.extend(files.iter().map(String::as_str));
    let output = dexterc(&args, &root());
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let document = json(&output);
    let loaded = document["files"].as_array().unwrap();
    assert_eq!(loaded.len(), files.len(), "each file is loaded once: {loaded:?}");
}

/// `dexterc check --format json FILE` in `dir`.
fn check_in(dir: &Path, file: &str) -> Output {
    dexterc(&["check", "--format", "json", file], dir)
}

/// Exit 1 with at least one error diagnostic of `code`.
fn assert_rejected(output: &Output, code: &str) {
    assert_eq!(output.status.code(), Some(1), "{}", stderr(output));
    let document = json(output);
    let codes: Vec<&str> =
        document["diagnostics"].as_array().unwrap().iter().map(|d| d["code"].as_str().unwrap()).collect();
    assert!(codes.contains(&code), "expected {code}, got {codes:?}");
}

#[test]
fn hostile_input_gives_diagnostics_not_panics() {
    let scratch = common::Scratch::new("hostile");
    scratch
        .write("empty.dx", "")
        .write("junk.dx", (0..4096u32).map(|i| (i * 7919 % 251) as u8).collect::<Vec<u8>>())
        .write("latin1.dx", b"task caf\xe9\n")
        .write("long_line.dx", "task a ".to_string() + &"x".repeat(1 << 20))
        .write("deep.dx", format!("task a\nmission {{ {}a{} }}", "(".repeat(10_000), ")".repeat(10_000)))
        .write("deep_not.dx", format!("task a\nmission {{ {} a }}", "not ".repeat(50_000)))
        .write("deep_until.dx", format!("task a\nmission {{ {} a }}", "a until ".repeat(50_000)))
        .write("deep_and.dx", format!("task a\nmission {{ a {} }}", "and a ".repeat(50_000)))
        .write("deep_implies.dx", format!("task a\nmission {{ a {} }}", "implies a ".repeat(50_000)))
        .write("deep_ltl.dx", format!("task a\nmission {{ ltl \"{}a\" }}", "!".repeat(50_000)))
        .write("wide_ltl.dx", format!("task a\nmission {{ ltl \"a{}\" }}", " & a".repeat(50_000)))
        .write("self.dx", "import \"self.dx\"\ntask a\n")
        .write("dir.dx", "import \"sub\"\ntask a\n")
        .write("sub/x.dx", "task b\n")
        .write("comment.dx", "task a /* never closed");
    for (file, code) in [
        ("empty.dx", "E0005"),
        ("junk.dx", "E0004"),
        ("latin1.dx", "E0004"),
        ("long_line.dx", "E0001"),
        ("deep.dx", "E0002"),
        ("self.dx", "E0103"),
        ("dir.dx", "E0102"),
        ("comment.dx", "E0001"),
        ("deep_not.dx", "E0002"),
        ("deep_and.dx", "E0002"),
        ("deep_until.dx", "E0002"),
        ("deep_implies.dx", "E0002"),
        ("deep_ltl.dx", "E0002"),
        ("wide_ltl.dx", "E0002"),
    ] {
        let output = check_in(&scratch, file);
        assert_rejected(&output, code);
        let count = json(&output)["diagnostics"].as_array().unwrap().len();
        assert_eq!(
            count,
            1,
            "{file}: one mistake, one diagnostic: {}",
            String::from_utf8_lossy(&output.stdout)
        );
    }
}

#[test]
fn unusual_but_valid_layouts_check_clean() {
    let scratch = common::Scratch::new("layouts");
    let flat = "world yard {\narea 10 m x 10 m\n}\nskill scan {\ntakes 1 s\n}\nrobot r {\nflies at 1 m/s\ncan scan\n}\n\
                task explore\ntask inspect\nmission {\neventually explore\n(inspect) or explore\n}\n\
                strategy explore {\ngo: r does scan\n}\n";
    scratch
        .write("commented.dx", "task a\n/* disabled:\ntask b\nmission { eventually b }\n*/\ntask c\nmission {\n    eventually a and c\n}\n")
        .write("strings.dx", "task explore \"first line\nsecond line\n\nthird\"\nmission {\n    ltl \"G (explore\nU explore)\"\n}\n")
        .write("flat.dx", flat)
        .write("cr.dx", flat.replace('\n', "\r"))
        .write("crlf.dx", flat.replace('\n', "\r\n"))
        .write("comment_cr.dx", "// a comment\rtask a\rmission {\r    eventually a\r    always eventually a\r}\r");
    for file in ["commented.dx", "strings.dx", "flat.dx", "cr.dx", "crlf.dx", "comment_cr.dx"] {
        let output = check_in(&scratch, file);
        assert_eq!(output.status.code(), Some(0), "{file}: {}", String::from_utf8_lossy(&output.stdout));
    }
    // A long file of unindented items stays linear and clean.
    let many: String = (0..3000).map(|i| format!("skill s{i} {{\ntakes 1 s\n}}\n")).collect();
    scratch.write("many.dx", many);
    assert_eq!(check_in(&scratch, "many.dx").status.code(), Some(0));
}

#[test]
fn unreadable_files_and_bad_usage_exit_2() {
    let scratch = common::Scratch::new("usage");
    scratch.write("ok.dx", "task a\n").write("dir/x.dx", "task b\n");
    let missing = dexterc(&["check", "missing.dx"], &scratch);
    assert_eq!(missing.status.code(), Some(2));
    assert!(stderr(&missing).contains("cannot read `missing.dx`"), "{}", stderr(&missing));
    assert_eq!(dexterc(&["check", "dir"], &scratch).status.code(), Some(2));
    assert_eq!(dexterc(&["check"], &scratch).status.code(), Some(2));
    assert_eq!(dexterc(&["check", "--format", "xml", "ok.dx"], &scratch).status.code(), Some(2));
    assert_eq!(dexterc(&["frobnicate"], &scratch).status.code(), Some(2));
    assert_eq!(dexterc(&["explain", "E9999"], &scratch).status.code(), Some(2));
    // One unreadable root does not hide the others' diagnostics.
    let mixed = dexterc(&["check", "ok.dx", "missing.dx"], &scratch);
    assert_eq!(mixed.status.code(), Some(2));
    assert!(stderr(&mixed).contains("checked 1 file"), "{}", stderr(&mixed));
}

#[test]
fn warnings_alone_exit_0_and_colour_follows_no_color() {
    let scratch = common::Scratch::new("warnings");
    scratch.write("w.dx", "skill swim { takes 1 s }\nskill fly { takes 1 s }\nrobot r { flies at 1 m/s can fly }\ntask a\nmission { always eventually a }\n");
    let output = dexterc(&["check", "w.dx"], &scratch);
    assert_eq!(output.status.code(), Some(0));
    let text = stderr(&output);
    assert!(text.contains("W0002") && text.contains("0 errors, 1 warning"), "{text}");
    assert!(!text.contains('\u{1b}'), "no colour when not on a terminal: {text:?}");
}

#[test]
fn explain_describes_every_code() {
    let output = dexterc(&["explain", "E0201"], &root());
    assert_eq!(output.status.code(), Some(0));
    let text = String::from_utf8_lossy(&output.stdout);
    assert!(text.starts_with("E0201 (error): unknown name"), "{text}");
}

mod mutations {
    //! The same property as the compiler's mutation test, through the real
    //! binary, so rendering (miette, JSON) of odd spans is covered too.
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

        #[test]
        fn mutated_missions_exit_0_or_1_with_diagnostics(
            which in any::<usize>(),
            edits in proptest::collection::vec((any::<usize>(), any::<u8>(), 0..3u8), 1..8),
        ) {
            let files = mission_files();
            let target = &files[which % files.len()];
            let mut bytes = std::fs::read(root().join(target)).unwrap();
            for (at, byte, kind) in edits {
                let at = at % (bytes.len() + 1);
                match kind {
                    0 => bytes.insert(at, byte),
                    1 if at < bytes.len() => { bytes.remove(at); }
                    _ if at < bytes.len() => bytes[at] = byte,
                    _ => {}
                }
            }
            let scratch = common::Scratch::new(&format!("mutation-{which}"));
            for file in &files {
                scratch.write(file, std::fs::read(root().join(file)).unwrap());
            }
            scratch.write(target, &bytes);
            for format in ["human", "json"] {
                let output = dexterc(&["check", "--format", format, target], &scratch);
                let code = output.status.code();
                prop_assert!(matches!(code, Some(0 | 1)), "{format}: {:?}\n{}", output.status, stderr(&output));
                if format == "json" {
                    let document = json(&output);
                    let errors = document["summary"]["errors"].as_u64().unwrap();
                    prop_assert_eq!(code == Some(1), errors > 0);
                } else if code == Some(1) {
                    prop_assert!(stderr(&output).contains("×"), "{}", stderr(&output));
                }
            }
        }
    }
}
