//! `dexterc fmt` through the binary: `--check` lists what would change and
//! exits 1 without writing; a rewrite is in place and then checks clean;
//! a file with syntax errors is reported and left byte for byte; an
//! unreadable file or a bad command line is exit 2.

mod common;

use common::dexterc_in;

const MESSY: &str =
    "task  explore\"map it\"   // the goal\nworld w{area 2 m x 2 m}\nmission {\n eventually explore\n}\n";
const TIDY: &str = "task explore \"map it\"  // the goal\nworld w { area 2 m x 2 m }\nmission {\n    eventually explore\n}\n";

#[test]
fn check_lists_files_that_would_change_and_writes_nothing() {
    let dir = common::Scratch::new("check");
    std::fs::write(dir.join("messy.dx"), MESSY).unwrap();
    std::fs::write(dir.join("tidy.dx"), TIDY).unwrap();
    let out = dexterc_in(&dir, &["fmt", "--check", "messy.dx", "tidy.dx"], &[]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(String::from_utf8_lossy(&out.stdout), "messy.dx\n");
    assert_eq!(std::fs::read_to_string(dir.join("messy.dx")).unwrap(), MESSY);
    let clean = dexterc_in(&dir, &["fmt", "--check", "tidy.dx"], &[]);
    assert_eq!(clean.status.code(), Some(0));
}

#[test]
fn fmt_rewrites_in_place_and_keeps_the_meaning() {
    let dir = common::Scratch::new("rewrite");
    std::fs::write(dir.join("messy.dx"), MESSY).unwrap();
    let out = dexterc_in(&dir, &["fmt", "messy.dx"], &[]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read_to_string(dir.join("messy.dx")).unwrap(), TIDY);
    // No temporary file is left behind.
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
    let again = dexterc_in(&dir, &["fmt", "--check", "messy.dx"], &[]);
    assert_eq!(again.status.code(), Some(0));
    let check = dexterc_in(&dir, &["check", "messy.dx"], &[]);
    assert!(check.status.success(), "{}", String::from_utf8_lossy(&check.stderr));
}

#[test]
fn syntax_errors_are_reported_and_the_file_left_alone() {
    let dir = common::Scratch::new("broken");
    let broken = "robot r {\n  count 1\n";
    std::fs::write(dir.join("broken.dx"), broken).unwrap();
    std::fs::write(dir.join("messy.dx"), MESSY).unwrap();
    let out = dexterc_in(&dir, &["fmt", "broken.dx", "messy.dx"], &[]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("E0001") && stderr.contains("has syntax errors; not formatted"), "{stderr}");
    assert_eq!(std::fs::read_to_string(dir.join("broken.dx")).unwrap(), broken);
    // The other file is still formatted.
    assert_eq!(std::fs::read_to_string(dir.join("messy.dx")).unwrap(), TIDY);
}

#[test]
fn unreadable_files_and_bad_usage_are_exit_two() {
    let dir = common::Scratch::new("unreadable");
    std::fs::write(dir.join("tidy.dx"), TIDY).unwrap();
    let missing = dexterc_in(&dir, &["fmt", "missing.dx", "tidy.dx"], &[]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("cannot read `missing.dx`"));
    assert_eq!(dexterc_in(&dir, &["fmt", "."], &[]).status.code(), Some(2));
    assert_eq!(dexterc_in(&dir, &["fmt"], &[]).status.code(), Some(2));
    std::fs::write(dir.join("binary.dx"), b"task \xff\n").unwrap();
    assert_eq!(dexterc_in(&dir, &["fmt", "binary.dx"], &[]).status.code(), Some(1));
}
