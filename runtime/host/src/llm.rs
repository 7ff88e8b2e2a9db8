//! The LLM side: typed bindings of the `llm-provider` world, the host
//! functions every plugin may import (log, clock, config), and
//! [`PluginProvider`], a plugin behind `dexter_llm::LlmProvider`, the one
//! interface the runtime asks for completions. The WIT types and
//! `dexter_llm`'s are converted field for field at this boundary.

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

use dexter::llm::types as wit;
pub use dexter_llm::{
    Completion, LlmError, LlmProvider, Message, Options, ProviderError, ProviderInfo, Request, Role, Usage,
};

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

    /// The plugin's log (see [`Sandbox::log`]).
    pub fn log(&self) -> Vec<(String, String)> {
        self.sandbox.log()
    }

    fn bindings(
        store: &mut wasmtime::Store<StoreData>,
        instance: &wasmtime::component::Instance,
    ) -> wasmtime::Result<bindings::LlmProvider> {
        bindings::LlmProvider::new(store, instance)
    }
}

impl PluginProvider {
    /// `info()`, with the plugin's own error.
    pub fn plugin_info(&mut self) -> Result<ProviderInfo, PluginError> {
        let info = self.sandbox.with_instance(|store, instance| {
            let bindings = Self::bindings(store, instance)?;
            bindings.dexter_llm_provider().call_info(store)
        })?;
        Ok(ProviderInfo { name: info.name, version: info.version, models: info.models })
    }

    /// `complete(request)`, with the plugin's own error.
    pub fn plugin_complete(
        &mut self,
        request: &Request,
    ) -> Result<Result<Completion, LlmError>, PluginError> {
        let name = self.sandbox.name().to_string();
        let mut request = to_wit(request);
        // The plugin's own budget (retries and waits included) ends before
        // the host's deadline, so a slow service is its `timeout`, not a
        // killed instance.
        let budget = (self.sandbox.limits().deadline.as_millis() * 9 / 10).min(u128::from(u32::MAX)) as u32;
        request.options.timeout_ms =
            if request.options.timeout_ms == 0 { budget } else { request.options.timeout_ms.min(budget) };
        let answer = self.sandbox.with_instance(|store, instance| {
            let bindings = Self::bindings(store, instance)?;
            bindings.dexter_llm_provider().call_complete(store, &request)
        })?;
        if let Ok(completion) = &answer
            && completion.content.len() > 16 << 20
        {
            return Err(PluginError::new(name, ErrorKind::Malformed("a completion over 16 MiB".into())));
        }
        Ok(answer.map(from_wit_completion).map_err(from_wit_error))
    }
}

impl LlmProvider for PluginProvider {
    fn info(&mut self) -> Result<ProviderInfo, ProviderError> {
        self.plugin_info().map_err(provider_error)
    }

    fn complete(&mut self, request: &Request) -> Result<Result<Completion, LlmError>, ProviderError> {
        self.plugin_complete(request).map_err(provider_error)
    }
}

fn provider_error(error: PluginError) -> ProviderError {
    ProviderError::new(error.plugin.clone(), error.to_string())
}

fn to_wit(request: &Request) -> wit::Request {
    let role = |r: Role| match r {
        Role::System => wit::Role::System,
        Role::User => wit::Role::User,
        Role::Assistant => wit::Role::Assistant,
    };
    let o = &request.options;
    wit::Request {
        messages: request
            .messages
            .iter()
            .map(|m| wit::Message { role: role(m.role), content: m.content.clone() })
            .collect(),
        options: wit::Options {
            model: o.model.clone(),
            temperature: o.temperature,
            max_tokens: o.max_tokens,
            json_mode: o.json_mode,
            json_schema: o.json_schema.clone(),
            timeout_ms: o.timeout_ms,
        },
    }
}

fn from_wit_completion(c: wit::Completion) -> Completion {
    Completion {
        content: c.content,
        model: c.model,
        usage: Usage { prompt_tokens: c.usage.prompt_tokens, completion_tokens: c.usage.completion_tokens },
    }
}

fn from_wit_error(e: wit::LlmError) -> LlmError {
    match e {
        wit::LlmError::Unauthorized(m) => LlmError::Unauthorized(m),
        wit::LlmError::RateLimited(ms) => LlmError::RateLimited(ms),
        wit::LlmError::BadRequest(m) => LlmError::BadRequest(m),
        wit::LlmError::Unavailable(m) => LlmError::Unavailable(m),
        wit::LlmError::Timeout => LlmError::Timeout,
    }
}
