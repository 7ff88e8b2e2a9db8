//! Running the real `dexterc` binary from the end-to-end tests: no colour,
//! in a given folder, with extra environment variables.

use std::path::Path;
use std::process::{Command, Output};

pub fn dexterc_in(dir: &Path, args: &[&str], env: &[(&str, &Path)]) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_dexterc"));
    command.args(args).current_dir(dir).env("NO_COLOR", "1");
    for (name, value) in env {
        command.env(name, value);
    }
    command.output().expect("run dexterc")
}
