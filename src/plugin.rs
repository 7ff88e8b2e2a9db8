//! `dexterc plugin check FILE.wasm` (world, version, imports, permissions
//! and a probe call) and `dexterc plugin list [DIR...]`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use dexter_host::llm::PluginProvider;
use dexter_host::{ErrorKind, Host, Limits, Plugin, PluginError, Sandbox, World};

fn host() -> Result<Host, PluginError> {
    Host::new(Host::default_cache())
}

/// What one plugin is, or why it cannot be used.
fn describe(host: &Host, path: &Path, probe: bool) -> Result<Vec<String>, PluginError> {
    let plugin = Plugin::load(host, path)?;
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
                let sandbox = Sandbox::new(host, &plugin, limits, BTreeMap::new())?;
                let info = PluginProvider::new(&plugin, sandbox)?.plugin_info()?;
                let models = if info.models.is_empty() { "-".to_string() } else { info.models.join(", ") };
                lines.push(format!("probe    info() = {} {} (models: {models})", info.name, info.version));
            }
            Some(World::WorldSimulator) => {
                Sandbox::new(host, &plugin, Limits::default(), BTreeMap::new())?;
                lines.push("probe    instantiated".to_string());
            }
        }
    }
    Ok(lines)
}

/// An LLM provider plugin ready for calls (60 s per call), for `plan` and
/// `draft`; the message names the plugin.
pub fn llm_provider(path: &Path) -> Result<Box<dyn dexter_runtime::llm::LlmProvider>, String> {
    let host = host().map_err(|e| e.to_string())?;
    let plugin = Plugin::load(&host, path).map_err(|e| e.to_string())?;
    let limits = Limits { deadline: std::time::Duration::from_secs(60), ..Limits::default() };
    let sandbox = Sandbox::new(&host, &plugin, limits, BTreeMap::new()).map_err(|e| e.to_string())?;
    let provider = PluginProvider::new(&plugin, sandbox).map_err(|e| e.to_string())?;
    Ok(Box::new(provider))
}

pub fn check(path: &Path) -> ExitCode {
    let result = host().and_then(|host| describe(&host, path, true));
    match result {
        Ok(lines) => {
            for line in lines {
                println!("{line}");
            }
            ExitCode::SUCCESS
        }
        Err(error) => {
            eprintln!("error: {error}");
            ExitCode::from(1)
        }
    }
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
    let mut found = 0;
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
            found += 1;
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
    if found == 0 {
        println!("no plugins found");
    }
    ExitCode::SUCCESS
}
