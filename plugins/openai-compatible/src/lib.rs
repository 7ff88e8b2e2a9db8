//! `openai-compatible`: an `llm-provider` plugin for any server speaking
//! the chat-completions API (OpenAI, DeepSeek, Qwen, Grok, Ollama, vLLM,
//! llama.cpp). Configured through `config.get`: `base_url`, `model`,
//! `api_key_env` (the granted variable holding the key), `retries`,
//! `timeout_ms`.

use dexter_chat::bindings::dexter::llm::types::{Completion, LlmError, ProviderInfo, Request};
use dexter_chat::{Endpoint, Guest, export_provider};

struct OpenAiCompatible;

impl Guest for OpenAiCompatible {
    fn info() -> ProviderInfo {
        dexter_chat::info("openai-compatible", vec![Endpoint::from_config().model])
    }

    fn complete(request: Request) -> Result<Completion, LlmError> {
        let request = dexter_chat::from_wit_request(request);
        dexter_chat::to_wit_answer(Endpoint::from_config().complete(&request))
    }
}

export_provider!(OpenAiCompatible);
