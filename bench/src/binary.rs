//! The release `dexterc` beside the bench binary, and the repository root
//! it runs in: what the benches that go through the real binary share.

use std::path::PathBuf;

/// The `dexterc` next to this bench; exits with a hint when it is not built.
pub fn dexterc() -> PathBuf {
    let exe = std::env::current_exe().expect("the bench knows where it is");
    let path = exe.with_file_name("dexterc");
    if !path.exists() {
        let bench = exe.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        eprintln!("{bench}: no `{}`: build it first (`cargo build --release`)", path.display());
        std::process::exit(2);
    }
    path
}

/// The repository root: the shipped missions are relative to it.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}
