//! What dexter asks of a language model, as plain data: chat requests,
//! completions, the service's errors, and [`LlmProvider`], the one trait the
//! runtime calls whether the model sits behind a WebAssembly plugin or is
//! built in. The types mirror `plugins/wit/llm/0.1.0` field for field; the
//! plugin host converts between the two.
//!
//! `cassette` records and replays sessions, keyed by a hash of the request;
//! `chat` is the chat-completions protocol, without its transport.

pub mod cassette;
pub mod chat;

use std::fmt;

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    System,
    User,
    Assistant,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Message {
    pub role: Role,
    pub content: String,
}

impl Message {
    pub fn new(role: Role, content: impl Into<String>) -> Message {
        Message { role, content: content.into() }
    }
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Options {
    /// The provider's model name; empty for the provider's default.
    #[serde(default)]
    pub model: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temperature: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_tokens: Option<u32>,
    /// Ask for a JSON object in the answer.
    #[serde(default)]
    pub json_mode: bool,
    /// A JSON Schema the answer should follow, as a hint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub json_schema: Option<String>,
    /// Milliseconds the provider may take.
    #[serde(default)]
    pub timeout_ms: u32,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Request {
    pub messages: Vec<Message>,
    #[serde(default)]
    pub options: Options,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Usage {
    pub prompt_tokens: u32,
    pub completion_tokens: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Completion {
    pub content: String,
    /// The model that answered.
    #[serde(default)]
    pub model: String,
    #[serde(default)]
    pub usage: Usage,
}

/// The model's service refusing or failing, as the service said it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LlmError {
    /// The key was refused.
    Unauthorized(String),
    /// Too many requests; retry after this many milliseconds.
    RateLimited(u32),
    /// The provider refused the request as malformed.
    BadRequest(String),
    /// The provider is down or answered with a server error.
    Unavailable(String),
    /// No answer within the deadline.
    Timeout,
}

impl fmt::Display for LlmError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LlmError::Unauthorized(m) => write!(f, "unauthorized: {m}"),
            LlmError::RateLimited(ms) => write!(f, "rate limited: retry after {ms} ms"),
            LlmError::BadRequest(m) => write!(f, "bad request: {m}"),
            LlmError::Unavailable(m) => write!(f, "unavailable: {m}"),
            LlmError::Timeout => write!(f, "no answer within the deadline"),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProviderInfo {
    pub name: String,
    pub version: String,
    /// Models the provider offers, if it knows.
    #[serde(default)]
    pub models: Vec<String>,
}

/// The provider itself failing (a plugin that trapped or overran its
/// deadline, a cassette without the request), as opposed to the model's
/// service answering with an [`LlmError`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ProviderError {
    /// The provider's name, as the operator knows it.
    pub provider: String,
    /// A whole sentence that names the provider or its file.
    pub message: String,
}

impl ProviderError {
    pub fn new(provider: impl Into<String>, message: impl Into<String>) -> ProviderError {
        ProviderError { provider: provider.into(), message: message.into() }
    }
}

impl fmt::Display for ProviderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ProviderError {}

/// Where completions come from. `Err` is the provider's own failure;
/// `Ok(Err)` is the model's service refusing.
pub trait LlmProvider {
    fn info(&mut self) -> Result<ProviderInfo, ProviderError>;
    fn complete(&mut self, request: &Request) -> Result<Result<Completion, LlmError>, ProviderError>;
}

impl<P: LlmProvider + ?Sized> LlmProvider for Box<P> {
    fn info(&mut self) -> Result<ProviderInfo, ProviderError> {
        (**self).info()
    }
    fn complete(&mut self, request: &Request) -> Result<Result<Completion, LlmError>, ProviderError> {
        (**self).complete(request)
    }
}
