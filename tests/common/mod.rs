//! Running the real `dexterc` binary from the end-to-end tests: no colour,
//! in a given folder, with extra environment variables.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Where the tests' runs put their default recordings (`DEXTER_RUNS`), out
/// of the checkout.
pub fn runs_folder() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("runs")
}

pub fn dexterc_in(dir: &Path, args: &[&str], env: &[(&str, &Path)]) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_dexterc"));
    command.args(args).current_dir(dir).env("NO_COLOR", "1").env("DEXTER_RUNS", runs_folder());
    for (name, value) in env {
        command.env(name, value);
    }
    command.output().expect("run dexterc")
}
