//! The sandbox against guests written to misbehave: a loop that never
//! ends is stopped at its deadline, a memory hog at its cap, a spinner at
//! its fuel; each leaves the plugin ready for the next call. And loading:
//! files that are not components, the wrong world, a newer version, the
//! artifact cache.

use std::time::{Duration, Instant};

use dexter_host::{ErrorKind, Grant, Host, Limits, Plugin, Sandbox, World};
use wasmtime::component::Val;

/// `spin(n)` counts to `n`, `forever()` never returns, `grow(pages)` grows
/// its memory.
const PROBE: &str = include_str!("guests/probe.wat");

const INTERFACE: &str = "dexter:probe/probe@0.1.0";

fn sandbox(host: &Host, limits: Limits) -> Sandbox {
    let plugin = Plugin::from_bytes(host, "probe", PROBE.as_bytes()).expect("the probe loads");
    Sandbox::new(host, &plugin, limits, Grant::default()).expect("the probe instantiates")
}

fn spin(sandbox: &mut Sandbox, n: u64) -> Result<Vec<Val>, dexter_host::PluginError> {
    sandbox.call(INTERFACE, "spin", &[Val::U64(n)])
}

#[test]
fn a_call_answers() {
    let host = Host::new(None).unwrap();
    let mut probe = sandbox(&host, Limits::default());
    assert_eq!(spin(&mut probe, 1000).unwrap(), vec![Val::U64(1000)]);
}

#[test]
fn an_endless_loop_is_stopped_at_its_deadline_and_the_plugin_recovers() {
    let host = Host::new(None).unwrap();
    let limits = Limits { deadline: Duration::from_millis(100), ..Limits::default() };
    let mut probe = sandbox(&host, limits);
    let started = Instant::now();
    let error = probe.call(INTERFACE, "forever", &[]).unwrap_err();
    let took = started.elapsed();
    assert_eq!(error.kind, ErrorKind::Deadline { milliseconds: 100 });
    assert!(took >= Duration::from_millis(100) && took < Duration::from_secs(2), "{took:?}");
    assert!(error.to_string().contains("`probe`"), "{error}");
    // The next call gets a fresh instance.
    assert_eq!(spin(&mut probe, 5).unwrap(), vec![Val::U64(5)]);
    assert_eq!(probe.instantiations, 2);
}

#[test]
fn a_memory_hog_is_refused_at_its_cap() {
    let host = Host::new(None).unwrap();
    let limits = Limits { memory_bytes: 16 << 20, ..Limits::default() };
    let mut probe = sandbox(&host, limits);
    // 64 KiB pages: 10 more fit, 1000 more do not.
    assert_eq!(probe.call(INTERFACE, "grow", &[Val::U32(10)]).unwrap(), vec![Val::S32(1)]);
    let error = probe.call(INTERFACE, "grow", &[Val::U32(1000)]).unwrap_err();
    assert_eq!(error.kind, ErrorKind::MemoryCap { bytes: 16 << 20 });
    assert_eq!(spin(&mut probe, 3).unwrap(), vec![Val::U64(3)]);
}

#[test]
fn fuel_bounds_the_work_of_a_call() {
    let host = Host::new(None).unwrap();
    let limits = Limits { fuel: Some(100_000), ..Limits::default() };
    let mut probe = sandbox(&host, limits);
    assert_eq!(spin(&mut probe, 100).unwrap(), vec![Val::U64(100)]);
    assert_eq!(spin(&mut probe, 1 << 40).unwrap_err().kind, ErrorKind::OutOfFuel);
    // Each call gets its fuel afresh.
    assert_eq!(spin(&mut probe, 100).unwrap(), vec![Val::U64(100)]);
}

#[test]
fn files_that_are_not_components_are_named_as_such() {
    let host = Host::new(None).unwrap();
    let load = |bytes: &[u8]| Plugin::from_bytes(&host, "bad", bytes).err().map(|e| e.kind);
    assert_eq!(load(b"hello"), Some(ErrorKind::NotWasm));
    assert_eq!(load(b""), Some(ErrorKind::NotWasm));
    assert_eq!(load(b"\0asm\x01\0\0\0"), Some(ErrorKind::CoreModule));
    assert!(matches!(load(b"\0asm\x0d\0\x01\0garbage"), Some(ErrorKind::Invalid(_))));
    assert!(matches!(load(b"(component (export"), Some(ErrorKind::Invalid(_))));
}

#[test]
fn the_wrong_world_and_other_versions_are_refused_with_both_names() {
    let host = Host::new(None).unwrap();
    let probe = Plugin::from_bytes(&host, "probe", PROBE.as_bytes()).unwrap();
    let error = probe.expect(World::LlmProvider).unwrap_err();
    assert!(
        matches!(&error.kind, ErrorKind::UnknownWorld { exports } if exports == &[INTERFACE.to_string()])
    );
    let newer = PROBE.replace(INTERFACE, "dexter:llm/provider@0.2.0");
    let error = Plugin::from_bytes(&host, "newer", newer.as_bytes()).err().unwrap();
    assert_eq!(
        error.to_string(),
        "plugin `newer` implements dexter:llm/provider version 0.2.0, but this host supports version 0.1.0"
    );
    let simulator = PROBE.replace(INTERFACE, "dexter:simulator/simulator@0.1.0");
    let plugin = Plugin::from_bytes(&host, "sim", simulator.as_bytes()).unwrap();
    assert_eq!(
        plugin.expect(World::LlmProvider).unwrap_err().kind,
        ErrorKind::WrongWorld { expected: "llm-provider".into(), found: "world-simulator".into() }
    );
}

#[test]
fn compiled_plugins_are_cached_and_a_corrupt_artifact_is_rebuilt() {
    let dir = std::env::temp_dir().join(format!("dexter-host-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let host = Host::new(Some(dir.clone())).unwrap();
    let first = Plugin::from_bytes(&host, "probe", PROBE.as_bytes()).unwrap();
    assert!(!first.cached);
    let second = Plugin::from_bytes(&host, "probe", PROBE.as_bytes()).unwrap();
    assert!(second.cached);
    let artifacts: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(artifacts.len(), 1, "{artifacts:?}");
    std::fs::write(&artifacts[0], b"not an artifact").unwrap();
    let third = Plugin::from_bytes(&host, "probe", PROBE.as_bytes()).unwrap();
    assert!(!third.cached);
    let mut probe = Sandbox::new(&host, &third, Limits::default(), Grant::default()).unwrap();
    assert_eq!(spin(&mut probe, 2).unwrap(), vec![Val::U64(2)]);
    let _ = std::fs::remove_dir_all(&dir);
}

const ECHO: &str = include_str!("guests/echo_provider.wat");

#[test]
fn an_llm_provider_answers_through_the_typed_bindings() {
    use dexter_host::llm::{LlmProvider, Message, Options, PluginProvider, Request, Role};
    let host = Host::new(None).unwrap();
    let plugin = Plugin::from_bytes(&host, "echo", ECHO.as_bytes()).expect("the echo provider loads");
    assert_eq!(plugin.expect(World::LlmProvider).unwrap().version.to_string(), "0.1.0");
    let sandbox = Sandbox::new(&host, &plugin, Limits::default(), Grant::default()).unwrap();
    let mut provider = PluginProvider::new(&plugin, sandbox).unwrap();
    let info = provider.info().unwrap();
    assert_eq!(
        (info.name.as_str(), info.version.as_str(), info.models),
        ("echo", "0.1.0", vec!["tiny".to_string()])
    );
    let request = Request {
        messages: vec![
            Message { role: Role::System, content: "You plan for robots.".into() },
            Message { role: Role::User, content: "ping ünïcode".into() },
        ],
        options: Options {
            model: String::new(),
            temperature: Some(0.2),
            max_tokens: None,
            json_mode: true,
            json_schema: Some("{}".into()),
            timeout_ms: 1000,
        },
    };
    let completion = provider.complete(&request).unwrap().unwrap();
    assert_eq!((completion.content.as_str(), completion.model.as_str()), ("pong", "tiny"));
    assert_eq!((completion.usage.prompt_tokens, completion.usage.completion_tokens), (3, 1));
}

/// The echo provider, as an `llm-provider` ready to serve.
fn provider(
    host: &Host,
    wat: &str,
    limits: Limits,
) -> Result<dexter_host::llm::PluginProvider, dexter_host::PluginError> {
    let plugin = Plugin::from_bytes(host, "echo", wat.as_bytes())?;
    let sandbox = Sandbox::new(host, &plugin, limits, Grant::default())?;
    dexter_host::llm::PluginProvider::new(&plugin, sandbox)
}

#[test]
fn a_swap_mid_run_loses_no_call_and_a_bad_build_never_replaces_a_good_one() {
    use dexter_host::Slot;
    let host = Host::new(None).unwrap();
    let slot = std::sync::Arc::new(Slot::new(provider(&host, ECHO, Limits::default()).unwrap()));
    let caller = {
        let slot = slot.clone();
        std::thread::spawn(move || {
            let mut names = Vec::new();
            for _ in 0..300 {
                names.push(slot.call(|p| p.plugin_info()).expect("every call is answered").name);
            }
            names
        })
    };
    // The new build names itself `ech2`; the probe asks it who it is.
    let renamed = ECHO.replace("(data (i32.const 16) \"echo\")", "(data (i32.const 16) \"ech2\")");
    let candidate = provider(&host, &renamed, Limits::default()).unwrap();
    let generation = slot.swap(candidate, |new| new.plugin_info().map(|_| ())).unwrap();
    assert_eq!(generation, 1);
    let names = caller.join().unwrap();
    assert_eq!(names.len(), 300);
    assert!(names.iter().all(|n| n == "echo" || n == "ech2"));
    assert_eq!(slot.call(|p| p.plugin_info()).unwrap().name, "ech2");
    // A build whose probe never answers is refused; the running one stays.
    let stuck = ECHO.replace(
        "(func (export \"info\") (result i32) (i32.const 256))",
        "(func (export \"info\") (result i32) (loop $l (br $l)) (i32.const 256))",
    );
    let limits = Limits { deadline: Duration::from_millis(50), ..Limits::default() };
    let candidate = provider(&host, &stuck, limits).unwrap();
    let error = slot.swap(candidate, |new| new.plugin_info().map(|_| ())).unwrap_err();
    assert_eq!(error.kind, ErrorKind::Deadline { milliseconds: 50 });
    assert_eq!(slot.generation(), 1);
    assert_eq!(slot.call(|p| p.plugin_info()).unwrap().name, "ech2");
}

/// Three core instances, each with its own memory growing by 200 pages
/// (12.5 MiB): under a 16 MiB cap for the whole instance, the second growth
/// must fail.
const THREE_MEMORIES: &str = r#"
(component
  (core module $m
    (memory (export "memory") 1)
    (func (export "grow") (result i32) (memory.grow (i32.const 200))))
  (core instance $a (instantiate $m))
  (core instance $b (instantiate $m))
  (core instance $c (instantiate $m))
  (func $ga (result s32) (canon lift (core func $a "grow")))
  (func $gb (result s32) (canon lift (core func $b "grow")))
  (func $gc (result s32) (canon lift (core func $c "grow")))
  (instance $probe (export "a" (func $ga)) (export "b" (func $gb)) (export "c" (func $gc)))
  (export "dexter:probe/probe@0.1.0" (instance $probe)))
"#;

#[test]
fn the_memory_cap_holds_for_all_memories_together() {
    let host = Host::new(None).unwrap();
    let plugin = Plugin::from_bytes(&host, "three", THREE_MEMORIES.as_bytes()).unwrap();
    let limits = Limits { memory_bytes: 16 << 20, ..Limits::default() };
    let mut sandbox = Sandbox::new(&host, &plugin, limits, Grant::default()).unwrap();
    assert_eq!(sandbox.call(INTERFACE, "a", &[]).unwrap(), vec![Val::S32(1)]);
    assert_eq!(sandbox.call(INTERFACE, "b", &[]).unwrap_err().kind, ErrorKind::MemoryCap { bytes: 16 << 20 });
}

#[test]
fn a_huge_deadline_is_no_overflow() {
    let host = Host::new(None).unwrap();
    let mut probe = sandbox(&host, Limits { deadline: Duration::MAX, ..Limits::default() });
    assert_eq!(spin(&mut probe, 7).unwrap(), vec![Val::U64(7)]);
}

#[test]
fn a_slow_probe_does_not_hold_up_calls() {
    use dexter_host::Slot;
    let host = Host::new(None).unwrap();
    let slot = std::sync::Arc::new(Slot::new(provider(&host, ECHO, Limits::default()).unwrap()));
    let candidate = provider(&host, ECHO, Limits::default()).unwrap();
    let swapper = {
        let slot = slot.clone();
        std::thread::spawn(move || {
            slot.swap(candidate, |_| {
                std::thread::sleep(Duration::from_millis(800));
                Ok(())
            })
        })
    };
    std::thread::sleep(Duration::from_millis(100));
    let started = Instant::now();
    slot.call(|p| p.plugin_info()).unwrap();
    assert!(
        started.elapsed() < Duration::from_millis(400),
        "a call waited for the probe: {:?}",
        started.elapsed()
    );
    assert_eq!(swapper.join().unwrap().unwrap(), 1);
}

#[cfg(unix)]
#[test]
fn a_cache_folder_others_may_write_to_is_not_used() {
    use std::os::unix::fs::PermissionsExt;
    let dir = std::env::temp_dir().join(format!("dexter-host-open-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let host = Host::new(Some(dir.clone())).unwrap();
    Plugin::from_bytes(&host, "probe", PROBE.as_bytes()).unwrap();
    let second = Plugin::from_bytes(&host, "probe", PROBE.as_bytes()).unwrap();
    assert!(!second.cached);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "nothing written to a shared folder");
    let _ = std::fs::remove_dir_all(&dir);
    // A folder it creates is private.
    let fresh = dir.join("new");
    let host = Host::new(Some(fresh.clone())).unwrap();
    Plugin::from_bytes(&host, "probe", PROBE.as_bytes()).unwrap();
    assert_eq!(std::fs::metadata(&fresh).unwrap().permissions().mode() & 0o777, 0o700);
    let _ = std::fs::remove_dir_all(&dir);
}
