//! Watching a plugin file for new builds: a thread polls the file (size,
//! modification time, contents) and, once a change has settled (the same for two
//! polls in a row, so a half-written file is not loaded), calls back with
//! the path. What to do with a new build (load, probe, swap into a
//! [`crate::Slot`]) is the caller's; the watcher only notices.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime};

/// Stops watching when dropped.
pub struct Watcher {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// What tells one build from the next: size and modification time, and
/// a hash of the contents, since a rewrite of the same size can land
/// within the file system's time resolution.
fn stamp(path: &Path) -> Option<(u64, SystemTime, [u8; 32])> {
    use sha2::{Digest, Sha256};
    let meta = std::fs::metadata(path).ok()?;
    let bytes = std::fs::read(path).ok()?;
    Some((meta.len(), meta.modified().ok()?, Sha256::digest(&bytes).into()))
}

impl Watcher {
    /// Calls `changed` from a thread of its own each time `path` settles
    /// after a change, polling every `interval`.
    pub fn new(path: &Path, interval: Duration, mut changed: impl FnMut(&Path) + Send + 'static) -> Watcher {
        let stop = Arc::new(AtomicBool::new(false));
        let path: PathBuf = path.to_path_buf();
        // Taken now, not in the thread: a change made right after `new`
        // returns must count as one.
        let mut seen = stamp(&path);
        let thread = {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut pending = None;
                while !stop.load(Ordering::Relaxed) {
                    std::thread::sleep(interval);
                    let now = stamp(&path);
                    if now == seen {
                        pending = None;
                        continue;
                    }
                    // Changed since the last build we took: act once it
                    // stays the same for a whole interval.
                    if pending.is_some() && pending == now && now.is_some() {
                        seen = now;
                        pending = None;
                        changed(&path);
                    } else {
                        pending = now;
                    }
                }
            })
        };
        Watcher { stop, thread: Some(thread) }
    }
}

impl Drop for Watcher {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}
