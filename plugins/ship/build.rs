//! Builds the plugins of `plugins/` for wasm32-wasip2 with the same cargo
//! and rustc, in a target folder of this build's own, so `cargo build` and
//! `cargo test` of the workspace are all it takes: no manual step.

use std::path::{Path, PathBuf};
use std::process::Command;

/// (folder, artifact name): the shipped plugins, and `line-world`, which
/// only tests use (`testing` feature).
const PLUGINS: [(&str, &str); 4] = [
    ("openai-compatible", "openai_compatible"),
    ("replay", "replay"),
    ("grid-world", "grid_world"),
    ("line-world", "line_world"),
];
const TARGET: &str = "wasm32-wasip2";

fn main() {
    let here = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let plugins = here.parent().expect("plugins/ship has a parent").to_path_buf();
    let llm = plugins.join("../runtime/llm");
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    for watched in
        ["Cargo.toml", "Cargo.lock", "chat", "openai-compatible", "replay", "grid-world", "line-world", "wit"]
    {
        println!("cargo::rerun-if-changed={}", plugins.join(watched).display());
    }
    println!("cargo::rerun-if-changed={}", llm.join("src").display());
    println!("cargo::rerun-if-changed={}", llm.join("Cargo.toml").display());
    // `runtime/llm` inherits its version and dependencies from here.
    println!("cargo::rerun-if-changed={}", plugins.join("../Cargo.toml").display());

    let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
    let sysroot = Command::new(&rustc).args(["--print", "sysroot"]).output().ok();
    let Some(sysroot) = sysroot.filter(|o| o.status.success()) else {
        fail("cannot ask rustc for its sysroot (`rustc --print sysroot` failed)");
    };
    let has_target = PathBuf::from(String::from_utf8_lossy(&sysroot.stdout).trim())
        .join("lib/rustlib")
        .join(TARGET)
        .is_dir();
    if !has_target {
        fail(&format!(
            "the Rust target {TARGET} is not installed; the shipped plugins are built for it.\n\
             Run: rustup target add {TARGET}"
        ));
    }

    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let target_dir = out.join("target");
    let mut command = Command::new(cargo);
    command
        .current_dir(&plugins)
        .args(["build", "--release", "--locked", "--target", TARGET, "--target-dir"])
        .arg(&target_dir)
        // Cargo reads a build script's stdout for instructions: the nested
        // build's output goes to stderr.
        .stdout(std::process::Stdio::from(std::io::stderr()));
    if std::env::var_os("CARGO_NET_OFFLINE").is_some_and(|v| v == "true") {
        command.arg("--offline");
    }
    // What the outer build set for itself must not leak into this one:
    // its flags, its target, and clippy's wrapper.
    for var in [
        "RUSTFLAGS",
        "CARGO_ENCODED_RUSTFLAGS",
        "CARGO_BUILD_RUSTFLAGS",
        "CARGO_TARGET_DIR",
        "CARGO_BUILD_TARGET",
        "RUSTC_WORKSPACE_WRAPPER",
        "CARGO_MANIFEST_DIR",
        "CARGO_MANIFEST_PATH",
        "CARGO_PKG_NAME",
    ] {
        command.env_remove(var);
    }
    match command.status() {
        Ok(status) if status.success() => {}
        Ok(status) => fail(&format!("building the plugins in {} failed ({status})", plugins.display())),
        Err(e) => fail(&format!("cannot run cargo to build the plugins: {e}")),
    }
    for (name, artifact) in PLUGINS {
        let built = target_dir.join(TARGET).join("release").join(format!("{artifact}.wasm"));
        copy(&built, &out.join(format!("{name}.wasm")));
        copy(&plugins.join(name).join("manifest.json"), &out.join(format!("{name}.wasm.json")));
    }
}

fn copy(from: &Path, to: &Path) {
    if let Err(e) = std::fs::copy(from, to) {
        fail(&format!("cannot copy {} to {}: {e}", from.display(), to.display()));
    }
}

fn fail(message: &str) -> ! {
    eprintln!("error: {message}");
    std::process::exit(1);
}
