//! The chat-completions protocol that OpenAI, DeepSeek, Qwen, Grok,
//! Ollama, vLLM and llama.cpp servers all speak, without the transport:
//! the request body for a [`Request`], the reading of an answer, and what
//! an HTTP status means for retrying. The `openai-compatible` plugin sends
//! these bodies over `wasi:http`; keeping the protocol here lets it be
//! tested natively.

use serde_json::{Value, json};

use crate::{Completion, LlmError, Request, Role, Usage};

/// The endpoint's path below the base URL.
pub const PATH: &str = "/chat/completions";

/// The JSON body for `request`; `default_model` when the request names none.
pub fn body(request: &Request, default_model: &str) -> Value {
    let o = &request.options;
    let model = if o.model.is_empty() { default_model } else { &o.model };
    let messages: Vec<Value> = request
        .messages
        .iter()
        .map(|m| {
            let role = match m.role {
                Role::System => "system",
                Role::User => "user",
                Role::Assistant => "assistant",
            };
            json!({"role": role, "content": m.content})
        })
        .collect();
    let mut body = json!({"model": model, "messages": messages});
    if let Some(t) = o.temperature {
        body["temperature"] = json!(t);
    }
    if let Some(n) = o.max_tokens {
        body["max_tokens"] = json!(n);
    }
    // A schema that is not JSON is passed on as plain JSON mode rather
    // than failing the request: it is only a hint.
    let schema = o.json_schema.as_deref().and_then(|s| serde_json::from_str::<Value>(s).ok());
    if let Some(schema) = schema {
        body["response_format"] =
            json!({"type": "json_schema", "json_schema": {"name": "answer", "schema": schema}});
    } else if o.json_mode || o.json_schema.is_some() {
        body["response_format"] = json!({"type": "json_object"});
    }
    body
}

/// What to do after an answer that was not a success.
#[derive(Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Try again after this many milliseconds (429, 5xx).
    Retry { after_ms: u32, error: LlmError },
    /// Give up with this error.
    Fail(LlmError),
}

/// Reads an HTTP answer. `retry_after` is the `Retry-After` header as sent
/// (seconds, possibly fractional); `attempt` counts from 0 and sets the
/// backoff when the server names no delay.
pub fn read(
    status: u16,
    retry_after: Option<&str>,
    body: &[u8],
    attempt: u32,
) -> Result<Completion, Verdict> {
    let text = String::from_utf8_lossy(body);
    if status == 200 {
        return parse_completion(&text).map_err(|m| Verdict::Fail(LlmError::Unavailable(m)));
    }
    let message = error_message(&text, status);
    let backoff = 500u32.saturating_mul(1 << attempt.min(6));
    let named = retry_after
        .and_then(|v| v.trim().parse::<f64>().ok())
        .map(|s| (s * 1000.0).clamp(0.0, 600_000.0) as u32);
    match status {
        401 | 403 => Err(Verdict::Fail(LlmError::Unauthorized(message))),
        429 => {
            let after_ms = named.unwrap_or(backoff);
            Err(Verdict::Retry { after_ms, error: LlmError::RateLimited(after_ms) })
        }
        408 | 504 => Err(Verdict::Retry { after_ms: named.unwrap_or(backoff), error: LlmError::Timeout }),
        500..=599 => {
            Err(Verdict::Retry { after_ms: named.unwrap_or(backoff), error: LlmError::Unavailable(message) })
        }
        _ => Err(Verdict::Fail(LlmError::BadRequest(message))),
    }
}

fn error_message(text: &str, status: u16) -> String {
    let from_json = serde_json::from_str::<Value>(text).ok().and_then(|v| {
        let error = v.get("error")?;
        error
            .get("message")
            .and_then(Value::as_str)
            .map(str::to_string)
            .or_else(|| error.as_str().map(str::to_string))
    });
    let message = from_json.unwrap_or_else(|| text.trim().chars().take(300).collect());
    if message.is_empty() { format!("HTTP {status}") } else { format!("HTTP {status}: {message}") }
}

fn parse_completion(text: &str) -> Result<Completion, String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("the answer is not JSON: {e}"))?;
    let content = v
        .pointer("/choices/0/message/content")
        .and_then(Value::as_str)
        .ok_or("the answer has no choices[0].message.content")?;
    let tokens = |key: &str| {
        v.pointer(&format!("/usage/{key}")).and_then(Value::as_u64).unwrap_or(0).min(u32::MAX as u64) as u32
    };
    Ok(Completion {
        content: content.to_string(),
        model: v.get("model").and_then(Value::as_str).unwrap_or("").to_string(),
        usage: Usage {
            prompt_tokens: tokens("prompt_tokens"),
            completion_tokens: tokens("completion_tokens"),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Message, Options};

    #[test]
    fn bodies_carry_every_option() {
        let request = Request {
            messages: vec![Message::new(Role::System, "plan"), Message::new(Role::User, "go")],
            options: Options {
                model: String::new(),
                temperature: Some(0.5),
                max_tokens: Some(100),
                json_mode: true,
                json_schema: Some(r#"{"type": "object"}"#.into()),
                timeout_ms: 0,
            },
        };
        let b = body(&request, "gpt-x");
        assert_eq!(b["model"], "gpt-x");
        assert_eq!(b["messages"][1], json!({"role": "user", "content": "go"}));
        assert_eq!(b["temperature"], 0.5);
        assert_eq!(b["max_tokens"], 100);
        assert_eq!(b["response_format"]["json_schema"]["schema"], json!({"type": "object"}));
        let mut plain = request.clone();
        plain.options = Options { model: "m2".into(), json_mode: true, ..Options::default() };
        let b = body(&plain, "gpt-x");
        assert_eq!(
            (b["model"].as_str(), &b["response_format"]),
            (Some("m2"), &json!({"type": "json_object"}))
        );
        plain.options.json_mode = false;
        assert!(body(&plain, "x").get("response_format").is_none());
    }

    #[test]
    fn answers_and_statuses_are_read() {
        let ok = br#"{"model": "m", "choices": [{"message": {"role": "assistant", "content": "hi"}}],
                      "usage": {"prompt_tokens": 7, "completion_tokens": 2}}"#;
        let c = read(200, None, ok, 0).unwrap();
        assert_eq!(
            (c.content.as_str(), c.model.as_str(), c.usage.prompt_tokens, c.usage.completion_tokens),
            ("hi", "m", 7, 2)
        );
        assert!(matches!(read(200, None, b"{}", 0), Err(Verdict::Fail(LlmError::Unavailable(_)))));
        let denied = br#"{"error": {"message": "Incorrect API key"}}"#;
        assert_eq!(
            read(401, None, denied, 0),
            Err(Verdict::Fail(LlmError::Unauthorized("HTTP 401: Incorrect API key".into())))
        );
        assert_eq!(
            read(429, Some("1.5"), b"", 0),
            Err(Verdict::Retry { after_ms: 1500, error: LlmError::RateLimited(1500) })
        );
        assert_eq!(
            read(429, None, b"", 2),
            Err(Verdict::Retry { after_ms: 2000, error: LlmError::RateLimited(2000) })
        );
        assert!(matches!(
            read(503, None, b"down", 0),
            Err(Verdict::Retry { error: LlmError::Unavailable(_), .. })
        ));
        assert!(
            matches!(read(400, None, b"bad", 0), Err(Verdict::Fail(LlmError::BadRequest(m))) if m == "HTTP 400: bad")
        );
    }
}
