//! One instance of a plugin in its own store, with limits: a deadline per
//! call (epoch interruption), optional fuel, and a memory cap. A call that
//! traps, runs out of time or fuel, or grows past its cap drops the
//! instance; the next call instantiates the plugin afresh.

use std::collections::{BTreeMap, VecDeque};
use std::time::Duration;

use wasmtime::component::{Instance, Linker, ResourceTable, Val};
use wasmtime::{ResourceLimiter, Store};
use wasmtime_wasi::{WasiCtx, WasiCtxView, WasiView};
use wasmtime_wasi_http::{WasiHttpCtx, WasiHttpCtxView, WasiHttpView};

use crate::error::{ErrorKind, PluginError};
use crate::grant::{Egress, Grant};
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
/// granted to the plugin, its log, and its WASI and `wasi:http` state.
pub struct StoreData {
    memory_cap: usize,
    /// Bytes of linear memory of all the instance's memories together.
    memory_used: usize,
    denied_growth: bool,
    pub(crate) config: BTreeMap<String, String>,
    pub(crate) log: VecDeque<(String, String)>,
    wasi: WasiCtx,
    table: ResourceTable,
    /// When the running call must end: waits in the host end there too.
    call_deadline: std::time::Instant,
    /// A wait of this call was cut at its deadline: the call has failed,
    /// however it goes on.
    wait_cut: bool,
    http: WasiHttpCtx,
    egress: Egress,
}

impl WasiView for StoreData {
    fn ctx(&mut self) -> WasiCtxView<'_> {
        WasiCtxView { ctx: &mut self.wasi, table: &mut self.table }
    }
}

impl WasiHttpView for StoreData {
    fn http(&mut self) -> WasiHttpCtxView<'_> {
        WasiHttpCtxView { ctx: &mut self.http, table: &mut self.table, hooks: &mut self.egress }
    }
}

/// Every import a plugin may have: the host's own (`dexter:host/*`), WASI
/// p2 (what Rust's standard library needs) and `wasi:http`'s outgoing
/// handler. What they reach is decided per store, by its [`Grant`].
pub(crate) fn linker(engine: &wasmtime::Engine) -> wasmtime::Result<Linker<StoreData>> {
    let mut linker = Linker::new(engine);
    crate::llm::add_host_imports(&mut linker)?;
    wasmtime_wasi::p2::add_to_linker_sync(&mut linker)?;
    wasmtime_wasi_http::p2::add_only_http_to_linker_sync(&mut linker)?;
    bound_sleeps(&mut linker)?;
    Ok(linker)
}

/// A guest waiting on a clock waits in the host, where the epoch deadline
/// cannot reach it: the clock's subscriptions are replaced by ones that end
/// at the call's deadline at the latest. The guest then resumes past its
/// deadline and is stopped at once.
fn bound_sleeps(linker: &mut Linker<StoreData>) -> wasmtime::Result<()> {
    use wasmtime::component::Resource;
    use wasmtime_wasi::p2::DynPollable;

    struct Sleep(tokio::time::Instant);

    #[async_trait::async_trait]
    impl wasmtime_wasi::p2::Pollable for Sleep {
        async fn ready(&mut self) {
            tokio::time::sleep_until(self.0).await;
        }
    }

    fn sleep(data: &mut StoreData, nanos: u64) -> wasmtime::Result<Resource<DynPollable>> {
        let now = std::time::Instant::now();
        let wanted = now.checked_add(Duration::from_nanos(nanos)).unwrap_or(data.call_deadline);
        if wanted > data.call_deadline {
            data.wait_cut = true;
        }
        let until = wanted.min(data.call_deadline).max(now);
        let sleep = data.table.push(Sleep(tokio::time::Instant::from_std(until)))?;
        wasmtime_wasi::p2::subscribe(&mut data.table, sleep)
    }

    linker.allow_shadowing(true);
    let mut clock = linker.instance("wasi:clocks/monotonic-clock@0.2.12")?;
    clock.func_wrap("subscribe-duration", |mut store, (nanos,): (u64,)| {
        Ok((sleep(store.data_mut(), nanos)?,))
    })?;
    clock.func_wrap("subscribe-instant", |mut store, (when,): (u64,)| {
        // The guest's clock is the host's monotonic clock, in nanoseconds.
        let data = store.data_mut();
        use wasmtime_wasi::clocks::WasiClocksView;
        let now = wasmtime_wasi::p2::bindings::clocks::monotonic_clock::Host::now(&mut data.clocks())?;
        Ok((sleep(data, when.saturating_sub(now))?,))
    })?;
    linker.allow_shadowing(false);
    Ok(())
}

/// The longest log line kept; longer ones are cut, so a plugin cannot make
/// the host hold its memory.
const LOG_LINE_BYTES: usize = 4096;

impl StoreData {
    fn lines(&self) -> Vec<(String, String)> {
        let denied = self.egress.denied.iter().map(|r| ("denied".to_string(), format!("HTTP request {r}")));
        let more = self.egress.denied_count.saturating_sub(self.egress.denied.len());
        let more = (more > 0).then(|| ("denied".to_string(), format!("{more} more HTTP requests")));
        self.log.iter().cloned().chain(denied).chain(more).collect()
    }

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
    grant: Grant,
    live: Option<(Store<StoreData>, Instance)>,
    /// The log of the last instance dropped after a failure.
    last_log: Vec<(String, String)>,
    /// How many times the plugin was instantiated.
    pub instantiations: usize,
}

impl Sandbox {
    /// A sandbox for `plugin`, instantiated at once (so missing imports
    /// show now), reaching only what `grant` gives.
    pub fn new(host: &Host, plugin: &Plugin, limits: Limits, grant: Grant) -> Result<Sandbox, PluginError> {
        let mut sandbox = Sandbox {
            name: plugin.name.clone(),
            component: plugin.component.clone(),
            engine: host.engine().clone(),
            linker: host.linker().clone(),
            limits,
            grant,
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

    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The plugin's log lines (level, message), oldest first, kept across
    /// a trap (the lines that led to it matter most). Refused HTTP
    /// requests are logged by the host, as `denied`.
    pub fn log(&self) -> Vec<(String, String)> {
        let mut lines = self.last_log.clone();
        if let Some((store, _)) = &self.live {
            lines.extend(store.data().lines());
        }
        lines
    }

    /// Instantiates the plugin if no instance is live.
    pub(crate) fn ensure(&mut self) -> Result<(), PluginError> {
        if self.live.is_some() {
            return Ok(());
        }
        let data = StoreData {
            memory_cap: self.limits.memory_bytes,
            memory_used: 0,
            denied_growth: false,
            config: self.grant.config.clone(),
            log: VecDeque::new(),
            wasi: self.grant.wasi(),
            // Both deadlines are set by `arm`, before anything runs.
            call_deadline: std::time::Instant::now(),
            wait_cut: false,
            table: {
                // Each resource (HTTP fields, streams) holds host memory
                // outside the cap: keep their number small.
                let mut table = ResourceTable::new();
                table.set_max_capacity(10_000);
                table
            },
            http: WasiHttpCtx::new(),
            egress: Egress {
                permissions: self.grant.permissions.clone(),
                deadline: std::time::Instant::now(),
                denied: Vec::new(),
                denied_count: 0,
            },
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
        let now = std::time::Instant::now();
        store.data_mut().call_deadline =
            now.checked_add(self.limits.deadline).unwrap_or_else(|| now + Duration::from_secs(1 << 32));
        store.data_mut().wait_cut = false;
        store.data_mut().egress.deadline = store.data().call_deadline;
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
        // A guest that fails on purpose (a panic) logs why first: say it.
        let kind = match kind {
            ErrorKind::Trap(reason) => {
                match store.data().log.iter().rev().find(|(level, _)| level == "error") {
                    Some((_, last)) => ErrorKind::Trap(format!("{reason}; its last error: {last}")),
                    None => ErrorKind::Trap(reason),
                }
            }
            other => other,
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
        let result = call(&mut store, &instance);
        // A guest whose wait was cut short ran past its deadline even if it
        // returned: its answer is not trusted, its instance not kept.
        let result = match result {
            Ok(_) if store.data().wait_cut => Err(wasmtime::Error::new(wasmtime::Trap::Interrupt)),
            other => other,
        };
        match result {
            Ok(value) => {
                self.live = Some((store, instance));
                Ok(value)
            }
            Err(error) => {
                let classified = self.classify(&store, error);
                self.last_log = store.data().lines();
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
