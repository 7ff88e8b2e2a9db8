//! What dexter's LLM plugins share: the `llm-provider` bindings (each
//! plugin exports its own `Guest` with [`export_provider!`]), conversion to
//! and from `dexter_llm`'s types, and [`Endpoint`], the chat-completions
//! protocol of `dexter_llm::chat` sent over `wasi:http` with retries.

pub mod bindings {
    wit_bindgen::generate!({
        world: "llm-provider",
        path: "../wit/llm/0.1.0",
        pub_export_macro: true,
        export_macro_name: "export_provider",
        default_bindings_module: "dexter_chat::bindings",
        generate_all,
    });
}

mod http;

pub use bindings::dexter::host::{clock, config, log};
use bindings::dexter::llm::types as wit;
pub use bindings::export_provider;
pub use bindings::exports::dexter::llm::provider::Guest;

use dexter_llm::chat::{self, Verdict};
use dexter_llm::{Completion, LlmError, Message, Options, Request, Role};

pub fn from_wit_request(r: wit::Request) -> Request {
    let role = |r: wit::Role| match r {
        wit::Role::System => Role::System,
        wit::Role::User => Role::User,
        wit::Role::Assistant => Role::Assistant,
    };
    let o = r.options;
    Request {
        messages: r
            .messages
            .into_iter()
            .map(|m| Message { role: role(m.role), content: m.content })
            .collect(),
        options: Options {
            model: o.model,
            temperature: o.temperature,
            max_tokens: o.max_tokens,
            json_mode: o.json_mode,
            json_schema: o.json_schema,
            timeout_ms: o.timeout_ms,
        },
    }
}

pub fn to_wit_answer(answer: Result<Completion, LlmError>) -> Result<wit::Completion, wit::LlmError> {
    match answer {
        Ok(c) => Ok(wit::Completion {
            content: c.content,
            model: c.model,
            usage: wit::Usage {
                prompt_tokens: c.usage.prompt_tokens,
                completion_tokens: c.usage.completion_tokens,
            },
        }),
        Err(e) => Err(match e {
            LlmError::Unauthorized(m) => wit::LlmError::Unauthorized(m),
            LlmError::RateLimited(ms) => wit::LlmError::RateLimited(ms),
            LlmError::BadRequest(m) => wit::LlmError::BadRequest(m),
            LlmError::Unavailable(m) => wit::LlmError::Unavailable(m),
            LlmError::Timeout => wit::LlmError::Timeout,
        }),
    }
}

pub fn info(name: &str, models: Vec<String>) -> wit::ProviderInfo {
    wit::ProviderInfo { name: name.to_string(), version: env!("CARGO_PKG_VERSION").to_string(), models }
}

/// A chat-completions server, configured from `config.get`.
pub struct Endpoint {
    /// `https://api.openai.com/v1`, `http://127.0.0.1:11434/v1`, ...
    pub base_url: String,
    pub model: String,
    pub api_key: Option<String>,
    /// Retries after a 429 or 5xx before giving up.
    pub retries: u32,
    /// The whole call's budget, retries and waits included, when the
    /// request sets none.
    pub timeout_ms: u32,
}

impl Endpoint {
    /// Reads `base_url`, `model`, `retries`, `timeout_ms` and the key from
    /// the variable `api_key_env` names (default `OPENAI_API_KEY`).
    pub fn from_config() -> Endpoint {
        let get = |key: &str| config::get(key).filter(|v| !v.is_empty());
        let key_var = get("api_key_env").unwrap_or_else(|| "OPENAI_API_KEY".to_string());
        Endpoint {
            base_url: get("base_url").unwrap_or_else(|| "https://api.openai.com/v1".to_string()),
            model: get("model").unwrap_or_else(|| "gpt-4o-mini".to_string()),
            api_key: get(&key_var),
            retries: get("retries").and_then(|v| v.parse().ok()).unwrap_or(3),
            timeout_ms: get("timeout_ms").and_then(|v| v.parse().ok()).unwrap_or(60_000),
        }
    }

    pub fn complete(&self, request: &Request) -> Result<Completion, LlmError> {
        // A key goes in clear text only to this machine.
        let base = self.base_url.to_ascii_lowercase();
        let loopback = ["http://localhost", "http://127.0.0.1", "http://[::1]"].iter().any(|p| {
            base.strip_prefix(p).is_some_and(|rest| rest.is_empty() || rest.starts_with([':', '/']))
        });
        if self.api_key.is_some() && base.starts_with("http://") && !loopback {
            return Err(LlmError::BadRequest(format!(
                "refusing to send the API key in clear text to {}: use https",
                self.base_url
            )));
        }
        let body = chat::body(request, &self.model).to_string();
        let url = format!("{}{}", self.base_url.trim_end_matches('/'), chat::PATH);
        let budget =
            if request.options.timeout_ms > 0 { request.options.timeout_ms } else { self.timeout_ms };
        let start = clock::now_ms();
        let mut attempt = 0;
        loop {
            let spent = clock::now_ms().saturating_sub(start);
            let left = u64::from(budget).saturating_sub(spent);
            if left == 0 {
                return Err(LlmError::Timeout);
            }
            let answer = http::post(&url, self.api_key.as_deref(), body.as_bytes(), left)?;
            let verdict =
                match chat::read(answer.status, answer.retry_after.as_deref(), &answer.body, attempt) {
                    Ok(completion) => return Ok(completion),
                    Err(verdict) => verdict,
                };
            match verdict {
                Verdict::Fail(error) => return Err(error),
                Verdict::Retry { after_ms, error } => {
                    let spent = clock::now_ms().saturating_sub(start);
                    if attempt >= self.retries || spent + u64::from(after_ms) >= u64::from(budget) {
                        return Err(error);
                    }
                    log::log(log::Level::Warn, &format!("{error}; retry {} in {after_ms} ms", attempt + 1));
                    http::sleep_ms(after_ms);
                    attempt += 1;
                }
            }
        }
    }
}
