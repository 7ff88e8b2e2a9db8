//! Hot swap: a plugin lives in a slot; a new build is loaded, checked and
//! probed off the hot path, then put in the slot's place. A call takes the
//! build that is current when it starts and finishes on it, so calls in
//! flight during a swap finish on the old build and none is lost; the
//! caller's pause is one pointer swap under a lock. A build that fails to
//! load or to answer its probe never replaces the running one.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use crate::error::PluginError;

pub struct Slot<P> {
    current: Mutex<Arc<Mutex<P>>>,
    generation: AtomicU64,
}

impl<P> Slot<P> {
    pub fn new(build: P) -> Self {
        Slot { current: Mutex::new(Arc::new(Mutex::new(build))), generation: AtomicU64::new(0) }
    }

    /// How many swaps have succeeded.
    pub fn generation(&self) -> u64 {
        self.generation.load(Ordering::SeqCst)
    }

    /// The build calls go to now.
    pub fn current(&self) -> Arc<Mutex<P>> {
        self.current.lock().unwrap_or_else(PoisonError::into_inner).clone()
    }

    /// Runs `call` on the current build.
    pub fn call<R>(&self, call: impl FnOnce(&mut P) -> R) -> R {
        let build = self.current();
        let mut guard = build.lock().unwrap_or_else(PoisonError::into_inner);
        call(&mut guard)
    }

    /// Puts `candidate` in the slot once `probe` accepts it. The probe
    /// runs before the swap, off the hot path, without holding the running
    /// build (calls go on meanwhile); state to carry across (a simulator's
    /// snapshot) is taken from [`Slot::current`] by the caller first. On
    /// failure the old build stays and the error says why.
    pub fn swap(
        &self,
        mut candidate: P,
        probe: impl FnOnce(&mut P) -> Result<(), PluginError>,
    ) -> Result<u64, PluginError> {
        probe(&mut candidate)?;
        let fresh = Arc::new(Mutex::new(candidate));
        *self.current.lock().unwrap_or_else(PoisonError::into_inner) = fresh;
        Ok(self.generation.fetch_add(1, Ordering::SeqCst) + 1)
    }
}
