//! One instance of a plugin in its own store, with limits: a deadline per
//! call (epoch interruption), optional fuel, and a memory cap. A call that
//! traps, runs out of time or fuel, or grows past its cap drops the
//! instance; the next call instantiates the plugin afresh.

use std::collections::{BTreeMap, VecDeque};
use std::time::Duration;

use wasmtime::component::{Instance, Linker, Val};
use wasmtime::{ResourceLimiter, Store};

use crate::error::{ErrorKind, PluginError};
use crate::plugin::Plugin;
use crate::{Host, TICK};

#[derive(Clone, Debug, PartialEq)]
pub struct Limits {
    /// Longest one call may run.
    pub deadline: Duration,
    /// Fuel per call (roughly, instructions); `None` for no fuel limit.
    pub fuel: Option<u64>,
    /// Most linear memory one instance may have, in bytes.
    pub memory_bytes: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { deadline: Duration::from_secs(60), fuel: None, memory_bytes: 256 << 20 }
    }
}

/// The most log lines a sandbox keeps.
const LOG_LINES: usize = 1000;

/// What the host keeps per store: the limiter's state, the configuration
/// granted to the plugin, and its log.
pub struct StoreData {
    memory_cap: usize,
    /// Bytes of linear memory of all the instance's memories together.
    memory_used: usize,
    denied_growth: bool,
    pub(crate) config: BTreeMap<String, String>,
    pub(crate) log: VecDeque<(String, String)>,
}

/// The longest log line kept; longer ones are cut, so a plugin cannot make
/// the host hold its memory.
const LOG_LINE_BYTES: usize = 4096;

impl StoreData {
    pub(crate) fn push_log(&mut self, level: &str, mut message: String) {
        if message.len() > LOG_LINE_BYTES {
            let mut cut = LOG_LINE_BYTES;
            while !message.is_char_boundary(cut) {
                cut -= 1;
            }
            message.truncate(cut);
            message.push('…');
        }
        if self.log.len() == LOG_LINES {
            self.log.pop_front();
        }
        self.log.push_back((level.to_string(), message));
    }
}

impl ResourceLimiter for StoreData {
    /// The cap is on the sum of all memories: a component of several core
    /// instances gets it once, not once per memory.
    fn memory_growing(
        &mut self,
        current: usize,
        desired: usize,
        _maximum: Option<usize>,
    ) -> wasmtime::Result<bool> {
        let total = self.memory_used.saturating_add(desired.saturating_sub(current));
        if total > self.memory_cap {
            self.denied_growth = true;
            wasmtime::bail!("memory cap of {} bytes reached", self.memory_cap);
        }
        self.memory_used = total;
        Ok(true)
    }

    fn table_growing(
        &mut self,
        _current: usize,
        desired: usize,
        _maximum: Option<usize>,
    ) -> wasmtime::Result<bool> {
        Ok(desired <= 1 << 20)
    }
}

pub struct Sandbox {
    name: String,
    component: wasmtime::component::Component,
    engine: wasmtime::Engine,
    linker: Linker<StoreData>,
    limits: Limits,
    config: BTreeMap<String, String>,
    live: Option<(Store<StoreData>, Instance)>,
    /// The log of the last instance dropped after a failure.
    last_log: Vec<(String, String)>,
    /// How many times the plugin was instantiated.
    pub instantiations: usize,
}

impl Sandbox {
    /// A sandbox for `plugin`, instantiated at once (so missing imports
    /// show now). `config` is what `config.get` answers.
    pub fn new(
        host: &Host,
        plugin: &Plugin,
        limits: Limits,
        config: BTreeMap<String, String>,
    ) -> Result<Sandbox, PluginError> {
        let mut linker = Linker::new(host.engine());
        crate::llm::add_host_imports(&mut linker)
            .map_err(|e| PluginError::new(&plugin.name, ErrorKind::Engine(e.to_string())))?;
        let mut sandbox = Sandbox {
            name: plugin.name.clone(),
            component: plugin.component.clone(),
            engine: host.engine().clone(),
            linker,
            limits,
            config,
            live: None,
            last_log: Vec::new(),
            instantiations: 0,
        };
        sandbox.ensure()?;
        Ok(sandbox)
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The plugin's log lines (level, message), oldest first, kept across
    /// a trap (the lines that led to it matter most).
    pub fn log(&self) -> Vec<(String, String)> {
        let mut lines = self.last_log.clone();
        if let Some((store, _)) = &self.live {
            lines.extend(store.data().log.iter().cloned());
        }
        lines
    }

    fn ensure(&mut self) -> Result<(), PluginError> {
        if self.live.is_some() {
            return Ok(());
        }
        let data = StoreData {
            memory_cap: self.limits.memory_bytes,
            memory_used: 0,
            denied_growth: false,
            config: self.config.clone(),
            log: VecDeque::new(),
        };
        let mut store = Store::new(&self.engine, data);
        store.limiter(|data| data);
        self.arm(&mut store);
        let instance =
            self.linker.instantiate(&mut store, &self.component).map_err(|e| self.classify(&store, e))?;
        self.instantiations += 1;
        self.live = Some((store, instance));
        Ok(())
    }

    /// Sets the call's deadline and fuel.
    fn arm(&self, store: &mut Store<StoreData>) {
        // wasmtime adds the ticks to the current epoch: keep far from
        // overflow (u64::MAX / 4 ms is longer than any mission).
        let ticks = self.limits.deadline.as_nanos() / TICK.as_nanos() + 1;
        store.set_epoch_deadline(ticks.min(u128::from(u64::MAX / 4)) as u64);
        let _ = store.set_fuel(self.limits.fuel.unwrap_or(u64::MAX));
    }

    fn classify(&self, store: &Store<StoreData>, error: wasmtime::Error) -> PluginError {
        let kind = if store.data().denied_growth {
            ErrorKind::MemoryCap { bytes: self.limits.memory_bytes }
        } else {
            match error.downcast_ref::<wasmtime::Trap>() {
                Some(wasmtime::Trap::Interrupt) => {
                    ErrorKind::Deadline { milliseconds: self.limits.deadline.as_millis() as u64 }
                }
                Some(wasmtime::Trap::OutOfFuel) => ErrorKind::OutOfFuel,
                Some(trap) => ErrorKind::Trap(trap.to_string()),
                None => ErrorKind::Trap(format!("{error:#}")),
            }
        };
        PluginError::new(&self.name, kind)
    }

    /// Runs `call` on the live instance (instantiating it if needed) under
    /// the limits; on failure the instance is dropped.
    pub fn with_instance<R>(
        &mut self,
        call: impl FnOnce(&mut Store<StoreData>, &Instance) -> wasmtime::Result<R>,
    ) -> Result<R, PluginError> {
        self.ensure()?;
        let (mut store, instance) = self.live.take().expect("ensured above");
        self.arm(&mut store);
        match call(&mut store, &instance) {
            Ok(value) => {
                self.live = Some((store, instance));
                Ok(value)
            }
            Err(error) => {
                let classified = self.classify(&store, error);
                self.last_log = store.data().log.iter().cloned().collect();
                Err(classified)
            }
        }
    }

    /// Calls `function` of the exported interface `interface` with
    /// dynamically typed values.
    pub fn call(&mut self, interface: &str, function: &str, params: &[Val]) -> Result<Vec<Val>, PluginError> {
        let answer = self.with_instance(|store, instance| {
            let exported = instance.get_export_index(&mut *store, None, interface);
            let index = exported.and_then(|i| instance.get_export_index(&mut *store, Some(&i), function));
            let Some(func) = index.and_then(|index| instance.get_func(&mut *store, index)) else {
                return Ok(None);
            };
            let mut results = vec![Val::Bool(false); func.ty(&*store).results().len()];
            func.call(&mut *store, params, &mut results)?;
            Ok(Some(results))
        })?;
        answer.ok_or_else(|| {
            let missing = format!("it exports no function `{function}` in `{interface}`");
            PluginError::new(&self.name, ErrorKind::Malformed(missing))
        })
    }
}
