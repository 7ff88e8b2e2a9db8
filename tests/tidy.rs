//! Repository tidiness: every Rust source file opens with a `//!` doc line
//! saying what it holds, and the README documents every diagnostic code.

use std::path::{Path, PathBuf};

mod common;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy();
        if path.is_dir() {
            if !matches!(name.as_ref(), "target" | ".git" | "snapshots") {
                rust_files(&path, out);
            }
        } else if name.ends_with(".rs") {
            out.push(path);
        }
    }
}

#[test]
fn every_rust_file_starts_with_a_module_doc() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(root, &mut files);
    assert!(files.len() > 10);
    let undocumented: Vec<_> = files
        .iter()
        .filter(|f| !std::fs::read_to_string(f).unwrap().starts_with("//!"))
        .map(|f| f.strip_prefix(root).unwrap().display().to_string())
        .collect();
    assert!(undocumented.is_empty(), "files without a leading `//!` line: {undocumented:?}");
}

#[test]
fn readme_lists_every_diagnostic_code() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let output =
        std::process::Command::new(env!("CARGO_BIN_EXE_dexterc")).args(["explain", "all"]).output().unwrap();
    let listing = String::from_utf8(output.stdout).unwrap();
    for code in listing.lines().filter_map(|l| l.split_whitespace().next()) {
        assert!(readme.contains(&format!("`{code}`")), "README does not list {code}");
    }
}

#[test]
fn the_readme_tour_checks_clean() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let tour = readme.split("```dx\n").nth(1).and_then(|rest| rest.split("```").next()).expect("a dx block");
    let dir = common::Scratch::new("tour");
    std::fs::write(dir.join("tour.dx"), tour).unwrap();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_dexterc"))
        .args(["check", "tour.dx"])
        .current_dir(&dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success() && stderr.contains("no problems"), "{stderr}");
}
