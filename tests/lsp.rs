//! The end-to-end tests of `dexterc lsp`: runs the pytest-lsp suite in
//! `tests/lsp/` against the binary cargo built, and fails with it. Without
//! pytest-lsp installed this fails too, saying how to install it: a
//! missing tool must not pass as a green run.

use std::path::Path;
use std::process::Command;

#[test]
fn the_pytest_lsp_suite_passes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let probe = Command::new("python3").args(["-c", "import pytest_lsp"]).output();
    match probe {
        Ok(out) if out.status.success() => {}
        _ => panic!(
            "pytest-lsp is not importable by python3; run `python3 -m pip install -r tests/lsp/requirements.txt`"
        ),
    }
    let status = Command::new("python3")
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/lsp"])
        .env("DEXTERC", env!("CARGO_BIN_EXE_dexterc"))
        .current_dir(root)
        .status()
        .expect("run python3 -m pytest");
    assert!(status.success(), "the pytest-lsp suite in tests/lsp failed (its output is above)");
}
