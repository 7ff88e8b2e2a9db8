//! Fuzz target: any bytes as a root file (importing the shipped fleets is
//! possible through the in-memory file system) must parse, lower and check
//! without panicking, and a model must exist exactly when there is no error.
#![no_main]

use dexter_compiler::workspace::MemoryFileSystem;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut fs = MemoryFileSystem::new();
    fs.insert("fleets/common.dx", include_str!("../../missions/fleets/common.dx"));
    fs.insert("fleets/emergency.dx", include_str!("../../missions/fleets/emergency.dx"));
    fs.insert("main.dx", data.to_vec());
    let outcome = dexter_compiler::check_files(&fs, &["main.dx".into()]);
    let has_error = outcome.diagnostics.iter().any(|d| d.is_error());
    assert_eq!(outcome.models[0].1.is_none(), has_error);
});
