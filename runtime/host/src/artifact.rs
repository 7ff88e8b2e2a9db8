//! Compiled components cached on disk, keyed by a hash of the component's
//! bytes and of the engine's compatibility (wasmtime version and
//! settings), so a cached load skips compilation and a changed engine
//! never loads a stale artifact. Writes go to a temporary file renamed into
//! place, so a crash never leaves half an artifact. Artifacts are native
//! code: the folder is created private to its owner and not used when
//! others may write to it.

use std::hash::{Hash, Hasher};
use std::path::Path;

use sha2::{Digest, Sha256};
use wasmtime::component::Component;

/// The artifact's file name for these bytes on this engine.
pub fn key(engine: &wasmtime::Engine, bytes: &[u8]) -> String {
    let mut engine_hash = std::collections::hash_map::DefaultHasher::new();
    engine.precompile_compatibility_hash().hash(&mut engine_hash);
    let digest = Sha256::digest(bytes);
    let hex: String = digest.iter().take(16).map(|b| format!("{b:02x}")).collect();
    format!("{hex}-{:016x}.cwasm", engine_hash.finish())
}

/// Loads the component from the cache, or compiles it and stores the
/// artifact. Cache trouble (unwritable folder, corrupt artifact) only costs
/// a compilation. Returns whether the cache answered.
pub fn load(
    engine: &wasmtime::Engine,
    cache: Option<&Path>,
    bytes: &[u8],
) -> wasmtime::Result<(Component, bool)> {
    let Some(dir) = cache.filter(|dir| private(dir)) else {
        return Ok((Component::new(engine, bytes)?, false));
    };
    let path = dir.join(key(engine, bytes));
    // Read, not mapped: a file truncated under a mapping would crash the
    // host (SIGBUS), a copy in memory cannot.
    if let Ok(artifact) = std::fs::read(&path) {
        // SAFETY: the file is one this host wrote, named by the hash of
        // the source and of the engine's compatibility; wasmtime checks the
        // header and refuses an artifact from another engine version.
        if let Ok(component) = unsafe { Component::deserialize(engine, &artifact) } {
            return Ok((component, true));
        }
    }
    let component = Component::new(engine, bytes)?;
    if let Ok(serialized) = component.serialize() {
        let _ = store(&path, &serialized);
    }
    Ok((component, false))
}

/// Whether the cache folder is safe to run artifacts from: created if
/// missing with only its owner allowed in, and refused when others may
/// write to it (an artifact is native code the host runs).
fn private(dir: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::{DirBuilderExt, PermissionsExt};
        if !dir.exists() && std::fs::DirBuilder::new().recursive(true).mode(0o700).create(dir).is_err() {
            return false;
        }
        std::fs::metadata(dir).is_ok_and(|m| m.is_dir() && m.permissions().mode() & 0o022 == 0)
    }
    #[cfg(not(unix))]
    {
        std::fs::create_dir_all(dir).is_ok()
    }
}

fn store(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    // One temporary name per writer, so two threads compiling the same
    // plugin never write one file.
    static WRITERS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let writer = WRITERS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let temporary = path.with_extension(format!("tmp{}-{writer}", std::process::id()));
    std::fs::write(&temporary, bytes)?;
    std::fs::rename(&temporary, path)
}
