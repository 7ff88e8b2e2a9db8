//! `dexterc plugin check FILE.wasm|NAME` (world, version, imports,
//! permissions as declared and as granted, and a probe call) and
//! `dexterc plugin list [DIR...]`. A NAME is one of the plugins dexter
//! ships (`openai-compatible`, `replay`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use dexter_host::llm::PluginProvider;
use dexter_host::simulator::SimulatorPlugin;
use dexter_host::watch::Watcher;
use dexter_host::{ErrorKind, Grant, Host, Limits, OperatorConfig, Plugin, PluginError, Sandbox, World};

fn host() -> Result<Host, PluginError> {
    Host::new(Host::default_cache())
}

/// A plugin file, or the shipped plugin of that name when no such file
/// exists and the name has no extension.
pub fn open(host: &Host, path: &Path) -> Result<Plugin, PluginError> {
    let shipped = (!path.exists() && path.extension().is_none())
        .then(|| path.to_str().and_then(dexter_plugins::find))
        .flatten();
    match shipped {
        Some(s) => Plugin::with_manifest(host, s.name, s.wasm, Some(s.manifest)),
        None => Plugin::load(host, path),
    }
}

/// What one plugin is, or why it cannot be used.
fn describe(
    host: &Host,
    operator: &OperatorConfig,
    path: &Path,
    probe: bool,
) -> Result<Vec<String>, PluginError> {
    let plugin = open(host, path)?;
    let grant = operator.grant(&plugin, BTreeMap::new());
    // The probe of a plugin being inspected gets the operator's settings
    // but no network and no environment: inspecting an unknown plugin must
    // not hand it a key or a way out.
    let probe_grant =
        Grant::config(operator.plugins.get(&plugin.name).map(|s| s.config.clone()).unwrap_or_default());
    let mut lines = Vec::new();
    let world = match &plugin.world {
        Some(w) => format!("{} {} ({})", w.world, w.version, w.export),
        None => "none this host knows".to_string(),
    };
    lines.push(format!("plugin   {}", plugin.name));
    lines.push(format!("world    {world}"));
    lines.push(format!(
        "imports  {}",
        if plugin.imports.is_empty() { "-".into() } else { plugin.imports.join(", ") }
    ));
    match &plugin.manifest {
        Some(m) => {
            let list = |l: &[String]| if l.is_empty() { "none".to_string() } else { l.join(", ") };
            lines.push(format!("version  {}", m.version));
            lines.push(format!("http     {}", list(&m.permissions.http)));
            lines.push(format!("env      {}", list(&m.permissions.env)));
            if grant.permissions != m.permissions {
                lines.push(format!(
                    "granted  http {}; env {}",
                    list(&grant.permissions.http),
                    list(&grant.permissions.env)
                ));
            }
        }
        None => lines.push("manifest none (no HTTP, no environment)".into()),
    }
    lines.push(format!("compiled {}", if plugin.cached { "from the artifact cache" } else { "now" }));
    if probe {
        match plugin.world.as_ref().map(|w| w.world) {
            None => {
                return Err(PluginError::new(
                    &plugin.name,
                    ErrorKind::UnknownWorld { exports: plugin.exports.clone() },
                ));
            }
            Some(World::LlmProvider) => {
                let limits = Limits { deadline: std::time::Duration::from_secs(5), ..Limits::default() };
                let sandbox = Sandbox::new(host, &plugin, limits, probe_grant)?;
                let info = PluginProvider::new(&plugin, sandbox)?.plugin_info()?;
                let models = if info.models.is_empty() { "-".to_string() } else { info.models.join(", ") };
                lines.push(format!("probe    info() = {} {} (models: {models})", info.name, info.version));
            }
            Some(World::WorldSimulator) => {
                let sandbox = Sandbox::new(host, &plugin, Limits::default(), probe_grant)?;
                let state = SimulatorPlugin::new(&plugin, sandbox)?.snapshot()?;
                lines.push(format!(
                    "probe    snapshot() = version {} ({} bytes)",
                    state.version,
                    state.data.len()
                ));
            }
        }
    }
    Ok(lines)
}

/// An LLM provider plugin ready for calls (60 s per call), for `plan` and
/// `draft`: a file or a shipped plugin's name, granted what its manifest
/// and the operator's settings allow; the message names the plugin.
pub fn llm_provider(path: &Path) -> Result<Box<dyn dexter_runtime::llm::LlmProvider>, String> {
    let operator =
        OperatorConfig::load_default().map_err(|e| format!("the operator's plugin configuration: {e}"))?;
    let host = host().map_err(|e| e.to_string())?;
    let plugin = open(&host, path).map_err(|e| e.to_string())?;
    let grant = operator.grant(&plugin, BTreeMap::new());
    let limits = Limits { deadline: Duration::from_secs(60), ..Limits::default() };
    let sandbox = Sandbox::new(&host, &plugin, limits, grant).map_err(|e| e.to_string())?;
    Ok(Box::new(PluginProvider::new(&plugin, sandbox).map_err(|e| e.to_string())?))
}

pub fn check(path: &Path, watch: bool) -> ExitCode {
    let operator = match OperatorConfig::load_default() {
        Ok(operator) => operator,
        Err(error) => {
            eprintln!("error: the operator's plugin configuration: {error}");
            return ExitCode::from(2);
        }
    };
    let host = match host() {
        Ok(host) => host,
        Err(error) => {
            eprintln!("error: {error}");
            return ExitCode::from(1);
        }
    };
    let first = describe(&host, &operator, path, true);
    let ok = first.is_ok();
    report(first);
    if !watch {
        return if ok { ExitCode::SUCCESS } else { ExitCode::from(1) };
    }
    watch_file(&host, &operator, path, ok)
}

fn report(result: Result<Vec<String>, PluginError>) {
    match result {
        Ok(lines) => {
            for line in lines {
                println!("{line}");
            }
        }
        Err(error) => eprintln!("error: {error}"),
    }
}

/// `check --watch`: each new build of the file is checked and probed; one
/// that passes becomes the build in use, one that fails leaves the build
/// in use as it was (a running mission swaps the same way, through
/// `dexter_host::Slot`). Runs until interrupted.
fn watch_file(host: &Host, operator: &OperatorConfig, path: &Path, first_ok: bool) -> ExitCode {
    let mut generation = 0;
    let mut running = first_ok;
    let (changed, changes) = std::sync::mpsc::channel();
    let _watcher = Watcher::new(path, Duration::from_millis(100), move |_| {
        let _ = changed.send(());
    });
    println!("watching {} for new builds (Ctrl-C ends)", path.display());
    for () in changes {
        match describe(host, operator, path, true) {
            Ok(lines) => {
                generation += 1;
                running = true;
                println!("build {generation} swapped in:");
                report(Ok(lines));
            }
            Err(error) if running => {
                println!("kept build {generation}: the new one failed: {error}");
            }
            Err(error) => println!("no build running: {error}"),
        }
    }
    ExitCode::SUCCESS
}

/// The folders `list` looks in: the given ones, else `$DEXTER_PLUGIN_PATH`
/// (separated by `:`), else `~/.local/share/dexter/plugins`.
fn folders(given: &[PathBuf]) -> Vec<PathBuf> {
    if !given.is_empty() {
        return given.to_vec();
    }
    if let Some(path) = std::env::var_os("DEXTER_PLUGIN_PATH").filter(|p| !p.is_empty()) {
        return std::env::split_paths(&path).collect();
    }
    std::env::var_os("HOME")
        .map(|h| vec![PathBuf::from(h).join(".local/share/dexter/plugins")])
        .unwrap_or_default()
}

pub fn list(given: &[PathBuf]) -> ExitCode {
    let host = match host() {
        Ok(host) => host,
        Err(error) => {
            eprintln!("error: {error}");
            return ExitCode::from(1);
        }
    };
    for shipped in dexter_plugins::ALL {
        let world = match Plugin::with_manifest(&host, shipped.name, shipped.wasm, Some(shipped.manifest)) {
            Ok(plugin) => {
                plugin.world.map_or("(no known world)".to_string(), |w| format!("{} {}", w.world, w.version))
            }
            Err(error) => format!("error: {}", error.kind_summary()),
        };
        println!("{:<24} {:<24} (shipped)", shipped.name, world);
    }
    for folder in folders(given) {
        let Ok(entries) = std::fs::read_dir(&folder) else {
            if !given.is_empty() {
                eprintln!("error: cannot read `{}`", folder.display());
                return ExitCode::from(2);
            }
            continue;
        };
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "wasm"))
            .collect();
        files.sort();
        for file in files {
            match Plugin::load(&host, &file) {
                Ok(plugin) => {
                    let world = plugin
                        .world
                        .as_ref()
                        .map_or("(no known world)".to_string(), |w| format!("{} {}", w.world, w.version));
                    println!("{:<24} {:<24} {}", plugin.name, world, file.display());
                }
                Err(error) => println!(
                    "{:<24} {:<24} {}",
                    "-",
                    format!("error: {}", error.kind_summary()),
                    file.display()
                ),
            }
        }
    }
    ExitCode::SUCCESS
}
