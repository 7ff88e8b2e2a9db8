//! The LLM side: typed bindings of the `llm-provider` world, the host
//! functions every plugin may import (log, clock, config), and
//! [`LlmProvider`], the one interface the runtime asks for completions,
//! fronting plugins and built-in providers alike.

use wasmtime::component::{HasSelf, Linker};

use crate::error::{ErrorKind, PluginError};
use crate::sandbox::{Sandbox, StoreData};
use crate::version::World;

/// Generated from `plugins/wit/llm/0.1.0`.
pub mod bindings {
    wasmtime::component::bindgen!({
        world: "llm-provider",
        path: "../../plugins/wit/llm/0.1.0",
    });
}

use bindings::dexter;

pub use dexter::llm::types::{Completion, LlmError, Message, Options, ProviderInfo, Request, Role, Usage};

impl dexter::host::log::Host for StoreData {
    fn log(&mut self, level: dexter::host::log::Level, message: String) {
        use dexter::host::log::Level;
        let level = match level {
            Level::Debug => "debug",
            Level::Info => "info",
            Level::Warn => "warn",
            Level::Error => "error",
        };
        self.push_log(level, message);
    }
}

impl dexter::host::clock::Host for StoreData {
    fn now_ms(&mut self) -> u64 {
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
    }
}

impl dexter::host::config::Host for StoreData {
    fn get(&mut self, key: String) -> Option<String> {
        self.config.get(&key).cloned()
    }
}

/// Adds the host functions (`dexter:host/*`) to a linker.
pub fn add_host_imports(linker: &mut Linker<StoreData>) -> wasmtime::Result<()> {
    dexter::host::log::add_to_linker::<StoreData, HasSelf<StoreData>>(linker, |data| data)?;
    dexter::host::clock::add_to_linker::<StoreData, HasSelf<StoreData>>(linker, |data| data)?;
    dexter::host::config::add_to_linker::<StoreData, HasSelf<StoreData>>(linker, |data| data)?;
    Ok(())
}

/// Where completions come from: a plugin, or a provider built into the
/// runtime. `Err` is the provider's own failure (plugin crashed, deadline);
/// `Ok(Err)` is the model's service refusing.
pub trait LlmProvider {
    fn info(&mut self) -> Result<ProviderInfo, PluginError>;
    fn complete(&mut self, request: &Request) -> Result<Result<Completion, LlmError>, PluginError>;
}

/// An `llm-provider` plugin in its sandbox.
pub struct PluginProvider {
    sandbox: Sandbox,
}

impl PluginProvider {
    /// Checks that the sandbox's plugin implements `llm-provider`.
    pub fn new(plugin: &crate::Plugin, sandbox: Sandbox) -> Result<PluginProvider, PluginError> {
        plugin.expect(World::LlmProvider)?;
        Ok(PluginProvider { sandbox })
    }

    fn bindings(
        store: &mut wasmtime::Store<StoreData>,
        instance: &wasmtime::component::Instance,
    ) -> wasmtime::Result<bindings::LlmProvider> {
        bindings::LlmProvider::new(store, instance)
    }
}

impl LlmProvider for PluginProvider {
    fn info(&mut self) -> Result<ProviderInfo, PluginError> {
        self.sandbox.with_instance(|store, instance| {
            let bindings = Self::bindings(store, instance)?;
            bindings.dexter_llm_provider().call_info(store)
        })
    }

    fn complete(&mut self, request: &Request) -> Result<Result<Completion, LlmError>, PluginError> {
        let name = self.sandbox.name().to_string();
        let answer = self.sandbox.with_instance(|store, instance| {
            let bindings = Self::bindings(store, instance)?;
            bindings.dexter_llm_provider().call_complete(store, request)
        })?;
        if let Ok(completion) = &answer
            && completion.content.len() > 16 << 20
        {
            return Err(PluginError::new(name, ErrorKind::Malformed("a completion over 16 MiB".into())));
        }
        Ok(answer)
    }
}
