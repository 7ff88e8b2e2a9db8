//! The dexter plugin host: LLM providers and world simulators are
//! WebAssembly components that the runtime loads, limits and swaps.
//!
//! A [`Host`] owns the one wasmtime engine (epoch interruption on, a ticker
//! thread advancing the epoch) and the on-disk cache of compiled
//! components. [`Plugin::load`] reads a component, checks which world and
//! version it implements against the WIT packages in `plugins/wit/`, and
//! compiles it (or loads the cached artifact). A [`Sandbox`] is one
//! instance of a plugin in its own store with the limits of its
//! [`Limits`]: a deadline per call, optional fuel, a memory cap; a trap
//! leaves the sandbox to be instantiated afresh on the next call.
//! [`Manifest`] says what a plugin may reach; an operator's permissions
//! ([`OperatorConfig`]) can only narrow it, and a [`Grant`] is what one
//! sandbox gets: configuration, granted variables, the HTTP allowlist
//! enforced in the `wasi:http` send hook. `plugins/ship` holds the
//! plugins dexter ships, built by the workspace.

pub mod artifact;
pub mod error;
pub mod grant;
pub mod llm;
pub mod manifest;
pub mod operator;
pub mod plugin;
pub mod sandbox;
pub mod simulator;
pub mod slot;
pub mod version;
pub mod watch;

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

pub use error::{ErrorKind, PluginError};
pub use grant::Grant;
pub use manifest::{Manifest, Permissions};
pub use operator::OperatorConfig;
pub use plugin::Plugin;
pub use sandbox::{Limits, Sandbox};
pub use slot::Slot;
pub use version::{Version, World, WorldVersion};

/// How often the epoch advances: the resolution of call deadlines.
pub const TICK: Duration = Duration::from_millis(1);

/// The engine every plugin runs on, and the artifact cache.
pub struct Host {
    engine: wasmtime::Engine,
    linker: wasmtime::component::Linker<sandbox::StoreData>,
    cache: Option<PathBuf>,
    stop: Arc<AtomicBool>,
    ticker: Option<JoinHandle<()>>,
}

impl Host {
    /// A host caching compiled plugins in `cache` (none: compile every
    /// time).
    pub fn new(cache: Option<PathBuf>) -> Result<Host, PluginError> {
        let mut config = wasmtime::Config::new();
        config.epoch_interruption(true);
        config.consume_fuel(true);
        config.wasm_component_model(true);
        let engine = wasmtime::Engine::new(&config)
            .map_err(|e| PluginError::new("(host)", ErrorKind::Engine(e.to_string())))?;
        let linker = sandbox::linker(&engine)
            .map_err(|e| PluginError::new("(host)", ErrorKind::Engine(e.to_string())))?;
        let stop = Arc::new(AtomicBool::new(false));
        let ticker = {
            let (engine, stop) = (engine.clone(), stop.clone());
            std::thread::Builder::new()
                .name("dexter-epoch".into())
                .spawn(move || {
                    while !stop.load(Ordering::Relaxed) {
                        std::thread::sleep(TICK);
                        engine.increment_epoch();
                    }
                })
                .map_err(|e| PluginError::new("(host)", ErrorKind::Engine(e.to_string())))?
        };
        Ok(Host { engine, linker, cache, stop, ticker: Some(ticker) })
    }

    /// The default cache folder: `$DEXTER_CACHE_DIR`, else
    /// `$XDG_CACHE_HOME/dexter/plugins`, else `~/.cache/dexter/plugins`.
    pub fn default_cache() -> Option<PathBuf> {
        let var = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty()).map(PathBuf::from);
        var("DEXTER_CACHE_DIR")
            .or_else(|| var("XDG_CACHE_HOME").map(|d| d.join("dexter/plugins")))
            .or_else(|| var("HOME").map(|d| d.join(".cache/dexter/plugins")))
    }

    pub fn engine(&self) -> &wasmtime::Engine {
        &self.engine
    }

    /// The imports every sandbox links against.
    pub fn linker(&self) -> &wasmtime::component::Linker<sandbox::StoreData> {
        &self.linker
    }

    pub fn cache(&self) -> Option<&PathBuf> {
        self.cache.as_ref()
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(ticker) = self.ticker.take() {
            let _ = ticker.join();
        }
    }
}
