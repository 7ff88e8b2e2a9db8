//! Running the real `dexterc` binary from the end-to-end tests: no colour,
//! in a given folder, with extra environment variables; and the folders the
//! tests write their files in.

// Each test binary takes what it needs of these.
#![allow(dead_code)]

use std::ops::Deref;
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

/// A folder for one test's files, in the build's scratch space rather than
/// the system's temporary folder: emptied when made, removed when the test
/// passes, kept when it fails so its files can be looked at.
pub struct Scratch(PathBuf);

impl Scratch {
    pub fn new(name: &str) -> Scratch {
        let folder = format!("{}-{name}-{}", env!("CARGO_CRATE_NAME"), std::process::id());
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(folder);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }

    /// Writes `contents` to the file `name` in the folder, making the
    /// folders on its way.
    pub fn write(&self, name: &str, contents: impl AsRef<[u8]>) -> &Scratch {
        let path = self.0.join(name);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, contents).unwrap();
        self
    }
}

impl Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}
