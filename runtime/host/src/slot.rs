//! Hot swap: a plugin lives in a slot; a new build is loaded, checked and
//! probed off the hot path, then put in the slot's place. A call that is
//! running when a swap comes finishes on the old build, so none is lost.
//! The caller's pause is one pointer swap under a lock. A stateful plugin
//! ([`Slot::swap_with_state`]) also has its state moved, after the running
//! call and before any other: calls that waited for the old build go to
//! the new one (the old build is retired), so none runs on a build whose
//! state has moved on. A build that fails to load, answer its probe or
//! take the state never replaces the running one.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use crate::error::PluginError;

struct Build<P> {
    plugin: Mutex<P>,
    retired: AtomicBool,
}

pub struct Slot<P> {
    current: Mutex<Arc<Build<P>>>,
    generation: AtomicU64,
}

fn build<P>(plugin: P) -> Arc<Build<P>> {
    Arc::new(Build { plugin: Mutex::new(plugin), retired: AtomicBool::new(false) })
}

impl<P> Slot<P> {
    pub fn new(plugin: P) -> Self {
        Slot { current: Mutex::new(build(plugin)), generation: AtomicU64::new(0) }
    }

    /// How many swaps have succeeded.
    pub fn generation(&self) -> u64 {
        self.generation.load(Ordering::SeqCst)
    }

    fn current(&self) -> Arc<Build<P>> {
        self.current.lock().unwrap_or_else(PoisonError::into_inner).clone()
    }

    /// Runs `call` on the current build.
    pub fn call<R>(&self, call: impl FnOnce(&mut P) -> R) -> R {
        loop {
            let build = self.current();
            let mut plugin = build.plugin.lock().unwrap_or_else(PoisonError::into_inner);
            if !build.retired.load(Ordering::SeqCst) {
                return call(&mut plugin);
            }
        }
    }

    /// Puts `candidate` in the slot once `probe` accepts it. The probe
    /// runs first, without holding the running build (calls go on
    /// meanwhile); a call in flight finishes on the old build, and the swap
    /// does not wait for it. On failure the old build stays and the error
    /// says why.
    pub fn swap(
        &self,
        mut candidate: P,
        probe: impl FnOnce(&mut P) -> Result<(), PluginError>,
    ) -> Result<u64, PluginError> {
        probe(&mut candidate)?;
        *self.current.lock().unwrap_or_else(PoisonError::into_inner) = build(candidate);
        Ok(self.generation.fetch_add(1, Ordering::SeqCst) + 1)
    }

    /// [`Slot::swap`] for a plugin with state: after the probe, waits for
    /// the running call to finish, then `carry(old, new)` moves the state
    /// (a simulator's snapshot and restore) while no call can reach either
    /// build, and swaps; calls that waited meanwhile go to the new build.
    /// If `carry` fails the old build stays, unchanged by anything but the
    /// carry's own reads.
    pub fn swap_with_state(
        &self,
        mut candidate: P,
        probe: impl FnOnce(&mut P) -> Result<(), PluginError>,
        carry: impl FnOnce(&mut P, &mut P) -> Result<(), PluginError>,
    ) -> Result<u64, PluginError> {
        probe(&mut candidate)?;
        loop {
            // The old build's lock first (waiting for its call), then the
            // slot's, so new callers are held up only by the carry itself.
            let old = self.current();
            let mut running = old.plugin.lock().unwrap_or_else(PoisonError::into_inner);
            let mut current = self.current.lock().unwrap_or_else(PoisonError::into_inner);
            if !Arc::ptr_eq(&current, &old) {
                continue; // Another swap came first: carry from its build.
            }
            carry(&mut running, &mut candidate)?;
            *current = build(candidate);
            old.retired.store(true, Ordering::SeqCst);
            return Ok(self.generation.fetch_add(1, Ordering::SeqCst) + 1);
        }
    }
}
