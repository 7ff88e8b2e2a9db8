//! End-to-end tests of `dexterc plugin check` and `dexterc plugin list` on
//! the host's test guests.

use std::path::Path;

mod common;

fn dexterc(args: &[&str], cache: &Path) -> std::process::Output {
    common::dexterc_in(std::path::Path::new(env!("CARGO_MANIFEST_DIR")), args, &[("DEXTER_CACHE_DIR", cache)])
}

#[test]
fn check_names_the_world_and_probes_a_provider() {
    let cache = common::Scratch::new("check");
    let echo = "runtime/host/tests/guests/echo_provider.wat";
    let out = dexterc(&["plugin", "check", echo], &cache);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("world    llm-provider 0.1.0"), "{text}");
    assert!(text.contains("probe    info() = echo 0.1.0 (models: tiny)"), "{text}");
    assert!(text.contains("compiled now"), "{text}");
    // The second time the artifact cache answers.
    let again = dexterc(&["plugin", "check", echo], &cache);
    assert!(String::from_utf8_lossy(&again.stdout).contains("compiled from the artifact cache"));
}

#[test]
fn check_refuses_what_is_not_a_plugin() {
    let dir = common::Scratch::new("refuse");
    let module = dir.join("core.wasm");
    std::fs::write(&module, b"\0asm\x01\0\0\0").unwrap();
    let text = dir.join("notes.wasm");
    std::fs::write(&text, b"hello").unwrap();
    let probe = "runtime/host/tests/guests/probe.wat";
    for (file, expected) in [
        (module.to_str().unwrap(), "is a core WebAssembly module, not a component"),
        (text.to_str().unwrap(), "is not a WebAssembly file"),
        (probe, "implements no world this host knows (it exports dexter:probe/probe@0.1.0)"),
        ("missing.wasm", "cannot be read"),
    ] {
        let out = dexterc(&["plugin", "check", file], &dir);
        assert_eq!(out.status.code(), Some(1), "{file}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(expected), "{file}: {stderr}");
    }
    let listed = dexterc(&["plugin", "list", dir.to_str().unwrap()], &dir);
    assert_eq!(listed.status.code(), Some(0));
    let listing = String::from_utf8_lossy(&listed.stdout);
    assert_eq!(listing.lines().count(), 5, "{listing}");
    assert!(listing.contains("openai-compatible        llm-provider 0.1.0"), "{listing}");
    assert!(listing.contains("grid-world               world-simulator 0.1.0"), "{listing}");
    assert!(listing.contains("error: is a core WebAssembly module"), "{listing}");
}

#[test]
fn check_takes_a_shipped_plugin_by_name_and_shows_what_the_operator_narrowed() {
    let dir = common::Scratch::new("shipped");
    let operator = dir.join("plugins.json");
    std::fs::write(
        &operator,
        r#"{"plugins": {"openai-compatible": {"permissions": {"http": ["api.openai.com", "evil.example"],
            "env": ["OPENAI_API_KEY"]}, "config": {"model": "gpt-test"}}}}"#,
    )
    .unwrap();
    let out = common::dexterc_in(
        Path::new(env!("CARGO_MANIFEST_DIR")),
        &["plugin", "check", "openai-compatible"],
        &[("DEXTER_CACHE_DIR", &dir), ("DEXTER_PLUGINS_CONFIG", &operator)],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("world    llm-provider 0.1.0"), "{text}");
    assert!(text.contains("imports  ") && text.contains("wasi:http/outgoing-handler"), "{text}");
    // The operator's extra host is not granted: narrowing never widens.
    assert!(text.contains("granted  http api.openai.com; env OPENAI_API_KEY"), "{text}");
    assert!(text.contains("probe    info() = openai-compatible 0.1.0 (models: gpt-test)"), "{text}");

    std::fs::write(&operator, r#"{"plugins": {"replay": {"files": []}}}"#).unwrap();
    let bad = common::dexterc_in(
        Path::new(env!("CARGO_MANIFEST_DIR")),
        &["plugin", "check", "replay"],
        &[("DEXTER_CACHE_DIR", &dir), ("DEXTER_PLUGINS_CONFIG", &operator)],
    );
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown field `files`"));
}

#[test]
fn check_watch_takes_each_new_build_that_passes_and_keeps_the_old_one_otherwise() {
    use std::io::{BufRead, BufReader};
    let dir = common::Scratch::new("watch");
    let echo = std::fs::read_to_string("runtime/host/tests/guests/echo_provider.wat").unwrap();
    let file = dir.join("echo.wat");
    std::fs::write(&file, &echo).unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_dexterc"))
        .args(["plugin", "check", "--watch", file.to_str().unwrap()])
        .env("DEXTER_CACHE_DIR", dir.as_os_str())
        .env("NO_COLOR", "1")
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Lines arrive through a channel so a missing one fails the test after
    // a minute instead of hanging it.
    let (sender, received) = std::sync::mpsc::channel();
    let stdout = child.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if sender.send(line).is_err() {
                return;
            }
        }
    });
    let wait_for = |needle: &str, child: &mut std::process::Child| loop {
        match received.recv_timeout(std::time::Duration::from_secs(60)) {
            Ok(line) if line.contains(needle) => return line,
            Ok(_) => {}
            Err(_) => {
                let _ = child.kill();
                panic!("dexterc printed no {needle:?} within a minute");
            }
        }
    };
    wait_for("watching", &mut child);
    std::fs::write(&file, echo.replace("(data (i32.const 16) \"echo\")", "(data (i32.const 16) \"ech2\")"))
        .unwrap();
    wait_for("build 1 swapped in", &mut child);
    wait_for("probe    info() = ech2", &mut child);
    std::fs::write(&file, "(component broken").unwrap();
    let kept = wait_for("kept build 1", &mut child);
    assert!(kept.contains("the new one failed"), "{kept}");
    child.kill().unwrap();
    let _ = child.wait();
}
