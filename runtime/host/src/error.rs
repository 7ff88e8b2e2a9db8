//! Plugin errors as data: what went wrong, always with the plugin's name.

use std::fmt;

#[derive(Clone, Debug, PartialEq)]
pub enum ErrorKind {
    /// The file could not be read.
    Unreadable(String),
    /// Not WebAssembly at all.
    NotWasm,
    /// A core module, not a component.
    CoreModule,
    /// wasmtime refused to compile or link it.
    Invalid(String),
    /// It implements none of the worlds the host knows.
    UnknownWorld { exports: Vec<String> },
    /// It implements a known world at a version the host cannot run.
    IncompatibleVersion { world: String, found: String, supported: String },
    /// A different world than the one asked for.
    WrongWorld { expected: String, found: String },
    /// A call ran past its deadline.
    Deadline { milliseconds: u64 },
    /// A call used up its fuel.
    OutOfFuel,
    /// The guest tried to grow memory past its cap.
    MemoryCap { bytes: usize },
    /// The guest trapped.
    Trap(String),
    /// The guest returned something the host cannot use.
    Malformed(String),
    /// The guest refused an input, saying why.
    Refused(String),
    /// A trap took the plugin's state (a simulator's world) with it.
    StateLost,
    /// The manifest is unreadable or wrong.
    Manifest(String),
    /// The engine could not be set up.
    Engine(String),
}

#[derive(Clone, Debug, PartialEq)]
pub struct PluginError {
    pub plugin: String,
    pub kind: ErrorKind,
}

impl PluginError {
    pub fn new(plugin: impl Into<String>, kind: ErrorKind) -> Self {
        PluginError { plugin: plugin.into(), kind }
    }
}

impl fmt::Display for PluginError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let plugin = &self.plugin;
        match &self.kind {
            ErrorKind::Unreadable(reason) => write!(f, "plugin `{plugin}` cannot be read: {reason}"),
            ErrorKind::NotWasm => write!(f, "plugin `{plugin}` is not a WebAssembly file"),
            ErrorKind::CoreModule => write!(
                f,
                "plugin `{plugin}` is a core WebAssembly module, not a component; build it for wasm32-wasip2 or wrap it with `wasm-tools component new`"
            ),
            ErrorKind::Invalid(reason) => write!(f, "plugin `{plugin}` is not a valid component: {reason}"),
            ErrorKind::UnknownWorld { exports } => write!(
                f,
                "plugin `{plugin}` implements no world this host knows (it exports {}); expected `dexter:llm/provider` or `dexter:simulator/simulator`",
                if exports.is_empty() { "nothing".to_string() } else { exports.join(", ") }
            ),
            ErrorKind::IncompatibleVersion { world, found, supported } => write!(
                f,
                "plugin `{plugin}` implements {world} version {found}, but this host supports version {supported}"
            ),
            ErrorKind::WrongWorld { expected, found } => {
                write!(f, "plugin `{plugin}` is a {found} plugin where a {expected} plugin was expected")
            }
            ErrorKind::Deadline { milliseconds } => {
                write!(f, "plugin `{plugin}` did not answer within its {milliseconds} ms deadline")
            }
            ErrorKind::OutOfFuel => write!(f, "plugin `{plugin}` used up its fuel"),
            ErrorKind::MemoryCap { bytes } => {
                write!(f, "plugin `{plugin}` tried to use more than its {} MiB of memory", bytes / (1 << 20))
            }
            ErrorKind::Trap(reason) => write!(f, "plugin `{plugin}` crashed: {reason}"),
            ErrorKind::Malformed(reason) => write!(f, "plugin `{plugin}` returned malformed data: {reason}"),
            ErrorKind::Refused(reason) => write!(f, "plugin `{plugin}` refused {reason}"),
            ErrorKind::StateLost => write!(
                f,
                "plugin `{plugin}` lost its state in an earlier crash; load a scenario or restore a snapshot"
            ),
            ErrorKind::Manifest(reason) => write!(f, "plugin `{plugin}`: {reason}"),
            ErrorKind::Engine(reason) => write!(f, "the plugin host could not start: {reason}"),
        }
    }
}

impl PluginError {
    /// The message without the plugin's name, for listings.
    pub fn kind_summary(&self) -> String {
        let full = self.to_string();
        let prefix = format!("plugin `{}` ", self.plugin);
        full.strip_prefix(&prefix).map_or(full.clone(), str::to_string)
    }
}

impl std::error::Error for PluginError {}
