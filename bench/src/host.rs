//! `bench-host`: the plugin host's costs on the hand-written echo provider
//! (`runtime/host/tests/guests/echo_provider.wat`): a small call through
//! the sandbox against the same call on a native provider in the same run,
//! a load from the artifact cache against a compilation, instantiation,
//! and the caller's pause during a swap; then the same on the shipped
//! `replay` plugin (a Rust component with WASI), whose `complete` is
//! measured against the native `Replay` on the same cassette. Targets:
//! call overhead 20 µs, cached load 2 ms, swap pause 1 ms.
//!
//! Usage: `cargo run --release -p dexter-bench --bin bench-host`

use std::time::{Duration, Instant};

use dexter_host::llm::{
    Completion, LlmError, LlmProvider, PluginProvider, ProviderError, ProviderInfo, Request,
};
use dexter_host::{Grant, Host, Limits, Plugin, Sandbox, Slot};

const ECHO: &str = include_str!("../../runtime/host/tests/guests/echo_provider.wat");

/// The same answers, in Rust: the baseline.
struct Native;

impl LlmProvider for Native {
    fn info(&mut self) -> Result<ProviderInfo, ProviderError> {
        Ok(ProviderInfo { name: "echo".into(), version: "0.1.0".into(), models: vec!["tiny".into()] })
    }
    fn complete(&mut self, _: &Request) -> Result<Result<Completion, LlmError>, ProviderError> {
        unreachable!("not measured")
    }
}

fn per_call(calls: usize, mut call: impl FnMut()) -> Duration {
    let started = Instant::now();
    for _ in 0..calls {
        call();
    }
    started.elapsed() / calls as u32
}

/// The median time of 20 runs of `run`.
fn median_of(mut run: impl FnMut()) -> Duration {
    median(
        (0..20)
            .map(|_| {
                let t = Instant::now();
                run();
                t.elapsed()
            })
            .collect(),
    )
}

fn us(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// The lines both plugins report: a call against its native baseline, a
/// cached load against a compilation, an instantiation.
struct Costs {
    call: (&'static str, Duration),
    baseline: (&'static str, Duration),
    cached: Duration,
    compiled: Duration,
    instantiate: Duration,
}

impl Costs {
    fn print(&self, instantiate_note: &str) {
        let (call, baseline) = (self.call.1, self.baseline.1);
        println!(
            "  call {:<13}{:8.2} µs   {} {:.3} µs (overhead {:.2} µs; target 20 µs)",
            self.call.0,
            us(call),
            self.baseline.0,
            us(baseline),
            us(call) - us(baseline)
        );
        println!(
            "  load              {:8.3} ms from the artifact cache, {:.3} ms compiling ({:.0}x; target 2 ms)",
            ms(self.cached),
            ms(self.compiled),
            ms(self.compiled) / ms(self.cached).max(1e-9)
        );
        println!("  instantiate       {:8.3} ms{instantiate_note}", ms(self.instantiate));
    }
}

fn median(mut samples: Vec<Duration>) -> Duration {
    samples.sort();
    samples[samples.len() / 2]
}

fn main() {
    let cache = std::env::temp_dir().join(format!("dexter-bench-host-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&cache);
    let host = Host::new(Some(cache.clone())).expect("host");
    let compile = Instant::now();
    let plugin = Plugin::from_bytes(&host, "echo", ECHO.as_bytes()).expect("echo loads");
    let compiled = compile.elapsed();
    let cached = median_of(|| {
        assert!(Plugin::from_bytes(&host, "echo", ECHO.as_bytes()).expect("echo loads").cached);
    });
    let instantiate = median_of(|| {
        Sandbox::new(&host, &plugin, Limits::default(), Grant::default()).expect("instantiates");
    });
    let sandbox = Sandbox::new(&host, &plugin, Limits::default(), Grant::default()).unwrap();
    let mut provider = PluginProvider::new(&plugin, sandbox).unwrap();
    let calls = 20_000;
    let mut native = Native;
    let baseline = per_call(calls, || {
        std::hint::black_box(native.info().unwrap());
    });
    let plugin_call = per_call(calls, || {
        std::hint::black_box(provider.info().unwrap());
    });
    let slot = Slot::new(provider);
    let pauses: Vec<Duration> = (0..20)
        .map(|_| {
            let sandbox = Sandbox::new(&host, &plugin, Limits::default(), Grant::default()).unwrap();
            let candidate = PluginProvider::new(&plugin, sandbox).unwrap();
            // The caller's pause: its first call on the new build.
            slot.swap(candidate, |_| Ok(())).unwrap();
            let t = Instant::now();
            slot.call(|p| p.plugin_info().unwrap());
            t.elapsed()
        })
        .collect();
    println!("plugin host, release, echo provider (a hand-written component)");
    Costs {
        call: ("info()", plugin_call),
        baseline: ("native baseline", baseline),
        cached,
        compiled,
        instantiate,
    }
    .print("");
    println!("  first call after a swap {:8.2} µs (the caller's pause; target 1 ms)", us(median(pauses)));
    replay(&host);
    let _ = std::fs::remove_dir_all(&cache);
}

/// The shipped `replay` plugin against the native `Replay`.
fn replay(host: &Host) {
    use dexter_llm::cassette::{Cassette, Replay};
    use dexter_llm::{Message, Options, Role};
    let shipped = dexter_plugins::REPLAY;
    let load =
        || Plugin::with_manifest(host, shipped.name, shipped.wasm, Some(shipped.manifest)).expect("loads");
    let compile = Instant::now();
    let plugin = load();
    let compiled = compile.elapsed();
    let cached = median_of(|| assert!(load().cached));
    let request = Request {
        messages: vec![Message::new(Role::System, "You plan."), Message::new(Role::User, "Split the task.")],
        options: Options { json_mode: true, ..Options::default() },
    };
    let mut cassette = Cassette::default();
    let answer =
        Completion { content: "{\"strategies\": []}".into(), model: "m".into(), usage: Default::default() };
    cassette.push(&request, &Ok(answer));
    let text = serde_json::to_string(&cassette).expect("serialises");
    let grant = Grant::config([("cassette".to_string(), text)].into());
    let instantiate = median_of(|| {
        Sandbox::new(host, &plugin, Limits::default(), grant.clone()).expect("instantiates");
    });
    let sandbox = Sandbox::new(host, &plugin, Limits::default(), grant).unwrap();
    let mut provider = PluginProvider::new(&plugin, sandbox).unwrap();
    let mut native = Replay::new("bench", cassette);
    let calls = 5_000;
    let baseline = per_call(calls, || {
        std::hint::black_box(native.complete(&request).unwrap().unwrap());
    });
    let plugin_call = per_call(calls, || {
        std::hint::black_box(provider.complete(&request).unwrap().unwrap());
    });
    println!("shipped replay plugin ({} KiB, Rust, WASI p2)", shipped.wasm.len() / 1024);
    Costs {
        call: ("complete()", plugin_call),
        baseline: ("native Replay", baseline),
        cached,
        compiled,
        instantiate,
    }
    .print(" (with its WASI context)");
}
