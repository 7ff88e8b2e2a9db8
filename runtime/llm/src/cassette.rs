//! Cassettes: a session's requests and answers, kept in a file so a run can
//! be replayed bit for bit without the model. Each entry is keyed by the
//! SHA-256 of its request's canonical JSON (field order as declared, no
//! whitespace, the timeout left out), so a cassette can be written by hand
//! with the key left out:
//! it is computed on load, and checked when given.
//!
//! [`Replay`] answers from a cassette and fails loudly on a request it
//! lacks; [`Recorder`] wraps any provider and writes every exchange through
//! to the file, replacing it whole each time so a crash never leaves half a
//! cassette.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::{Completion, LlmError, LlmProvider, ProviderError, ProviderInfo, Request};

pub const FORMAT: &str = "dexter-cassette/1";

/// What the provider answered to one request.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Answer {
    Completion(Completion),
    Error(LlmError),
}

impl Answer {
    fn of(result: &Result<Completion, LlmError>) -> Answer {
        match result {
            Ok(c) => Answer::Completion(c.clone()),
            Err(e) => Answer::Error(e.clone()),
        }
    }

    fn result(&self) -> Result<Completion, LlmError> {
        match self {
            Answer::Completion(c) => Ok(c.clone()),
            Answer::Error(e) => Err(e.clone()),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// `key(&request)`; optional in a file written by hand.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub key: Option<String>,
    pub request: Request,
    pub answer: Answer,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cassette {
    pub format: String,
    #[serde(default)]
    pub entries: Vec<Entry>,
}

impl Default for Cassette {
    fn default() -> Cassette {
        Cassette { format: FORMAT.to_string(), entries: Vec::new() }
    }
}

/// The request's key: lowercase hex SHA-256 of its canonical JSON, less
/// its timeout, which does not change the answer (and which the plugin
/// host may tighten on the way).
pub fn key(request: &Request) -> String {
    let mut keyed = request.clone();
    keyed.options.timeout_ms = 0;
    // Serialising a struct of strings, numbers and options cannot fail.
    let bytes = serde_json::to_vec(&keyed).unwrap_or_default();
    let digest = Sha256::digest(&bytes);
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

impl Cassette {
    /// Reads a cassette's text; keys are filled in, and a given key that
    /// does not match its request is an error (the entry was edited).
    pub fn parse(text: &str) -> Result<Cassette, String> {
        let mut cassette: Cassette =
            serde_json::from_str(text).map_err(|e| format!("not a cassette: {e}"))?;
        if cassette.format != FORMAT {
            return Err(format!("format `{}`, expected `{FORMAT}`", cassette.format));
        }
        for (i, entry) in cassette.entries.iter_mut().enumerate() {
            let computed = key(&entry.request);
            match &entry.key {
                Some(given) if *given != computed => {
                    return Err(format!(
                        "entry {}: key {given} does not match its request (which hashes to {computed}); \
                         leave the key out to have it computed",
                        i + 1
                    ));
                }
                _ => entry.key = Some(computed),
            }
        }
        Ok(cassette)
    }

    pub fn load(path: &Path) -> Result<Cassette, String> {
        let text =
            std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        Cassette::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Writes the whole cassette to a temporary file beside `path`, then
    /// renames it over `path`.
    pub fn save(&self, path: &Path) -> Result<(), String> {
        let mut text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        text.push('\n');
        let temp = temp_path(path);
        std::fs::write(&temp, text).map_err(|e| format!("cannot write {}: {e}", temp.display()))?;
        std::fs::rename(&temp, path).map_err(|e| {
            let _ = std::fs::remove_file(&temp);
            format!("cannot replace {}: {e}", path.display())
        })
    }

    pub fn push(&mut self, request: &Request, result: &Result<Completion, LlmError>) {
        self.entries.push(Entry {
            key: Some(key(request)),
            request: request.clone(),
            answer: Answer::of(result),
        });
    }
}

fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(format!(".{}.tmp", std::process::id()));
    path.with_file_name(name)
}

/// Answers from a cassette. A request recorded several times is answered
/// in the recorded order; once its answers run out the last one repeats.
pub struct Replay {
    name: String,
    cassette: Cassette,
    by_key: HashMap<String, Vec<usize>>,
    served: HashMap<String, usize>,
}

impl Replay {
    /// `name` is how errors name the cassette (its path, usually).
    pub fn new(name: impl Into<String>, cassette: Cassette) -> Replay {
        let mut by_key: HashMap<String, Vec<usize>> = HashMap::new();
        for (i, entry) in cassette.entries.iter().enumerate() {
            let k = entry.key.clone().unwrap_or_else(|| key(&entry.request));
            by_key.entry(k).or_default().push(i);
        }
        Replay { name: name.into(), cassette, by_key, served: HashMap::new() }
    }

    pub fn open(path: &Path) -> Result<Replay, ProviderError> {
        let name = path.display().to_string();
        let cassette = Cassette::load(path).map_err(|e| ProviderError::new("replay", e))?;
        Ok(Replay::new(name, cassette))
    }

    /// How many requests were answered, per key, so far.
    pub fn served(&self) -> usize {
        self.served.values().sum()
    }
}

impl LlmProvider for Replay {
    fn info(&mut self) -> Result<ProviderInfo, ProviderError> {
        Ok(ProviderInfo {
            name: "replay".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            models: Vec::new(),
        })
    }

    fn complete(&mut self, request: &Request) -> Result<Result<Completion, LlmError>, ProviderError> {
        let k = key(request);
        let Some(indices) = self.by_key.get(&k) else {
            let last = request.messages.last().map(|m| m.content.as_str()).unwrap_or("");
            let start: String = last.chars().take(80).collect();
            return Err(ProviderError::new(
                "replay",
                format!(
                    "the cassette {} has no answer for request {k} ({} messages, the last beginning {start:?})",
                    self.name,
                    request.messages.len()
                ),
            ));
        };
        let count = self.served.entry(k).or_default();
        let index = indices[(*count).min(indices.len() - 1)];
        *count += 1;
        Ok(self.cassette.entries[index].answer.result())
    }
}

/// Passes requests to `inner` and writes each exchange through to `path`.
pub struct Recorder<P> {
    inner: P,
    path: PathBuf,
    cassette: Cassette,
}

impl<P: LlmProvider> Recorder<P> {
    /// Starts a new cassette at `path` (an existing one is replaced on the
    /// first exchange).
    pub fn new(inner: P, path: impl Into<PathBuf>) -> Recorder<P> {
        Recorder { inner, path: path.into(), cassette: Cassette::default() }
    }

    pub fn cassette(&self) -> &Cassette {
        &self.cassette
    }
}

impl<P: LlmProvider> LlmProvider for Recorder<P> {
    fn info(&mut self) -> Result<ProviderInfo, ProviderError> {
        self.inner.info()
    }

    fn complete(&mut self, request: &Request) -> Result<Result<Completion, LlmError>, ProviderError> {
        let result = self.inner.complete(request)?;
        self.cassette.push(request, &result);
        self.cassette.save(&self.path).map_err(|e| ProviderError::new("replay", e))?;
        Ok(result)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Message, Options, Role, Usage};

    fn request(text: &str) -> Request {
        Request { messages: vec![Message::new(Role::User, text)], options: Options::default() }
    }

    fn completion(text: &str) -> Completion {
        Completion { content: text.into(), model: "m".into(), usage: Usage::default() }
    }

    struct Counter(u32);

    impl LlmProvider for Counter {
        fn info(&mut self) -> Result<ProviderInfo, ProviderError> {
            Ok(ProviderInfo { name: "counter".into(), version: "1".into(), models: vec![] })
        }
        fn complete(&mut self, r: &Request) -> Result<Result<Completion, LlmError>, ProviderError> {
            self.0 += 1;
            if r.messages[0].content == "fail" {
                return Ok(Err(LlmError::RateLimited(250)));
            }
            Ok(Ok(completion(&format!("{} #{}", r.messages[0].content, self.0))))
        }
    }

    #[test]
    fn recorded_sessions_replay_bit_for_bit() {
        let dir = std::env::temp_dir().join(format!("dexter-cassette-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("session.json");
        let mut recorder = Recorder::new(Counter(0), &path);
        let asked = ["a", "b", "a", "fail"];
        let live: Vec<_> = asked.iter().map(|t| recorder.complete(&request(t)).unwrap()).collect();

        let mut replay = Replay::open(&path).unwrap();
        let replayed: Vec<_> = asked.iter().map(|t| replay.complete(&request(t)).unwrap()).collect();
        assert_eq!(live, replayed);
        assert_eq!(replayed[3], Err(LlmError::RateLimited(250)));
        // Past the recorded answers, the last repeats.
        assert_eq!(replay.complete(&request("a")).unwrap().unwrap().content, "a #3");
        let missing = replay.complete(&request("c")).unwrap_err();
        assert!(missing.message.contains("no answer"), "{missing}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn keys_are_computed_for_entries_written_by_hand_and_checked_when_given() {
        let text = r#"{"format": "dexter-cassette/1", "entries": [
            {"request": {"messages": [{"role": "user", "content": "hi"}]},
             "answer": {"completion": {"content": "hello"}}}]}"#;
        let cassette = Cassette::parse(text).unwrap();
        assert_eq!(cassette.entries[0].key.as_deref(), Some(key(&request("hi")).as_str()));
        let mut replay = Replay::new("hand", cassette);
        assert_eq!(replay.complete(&request("hi")).unwrap().unwrap().content, "hello");

        let wrong = text.replace(r#"{"request""#, r#"{"key": "00", "request""#);
        assert!(Cassette::parse(&wrong).unwrap_err().contains("does not match"));
        assert!(Cassette::parse(r#"{"format": "other/1"}"#).unwrap_err().contains("expected"));
    }

    #[test]
    fn keys_depend_on_every_part_of_the_request() {
        let base = request("x");
        let mut other = base.clone();
        other.options.json_mode = true;
        assert_ne!(key(&base), key(&other));
        other = base.clone();
        other.messages[0].role = Role::System;
        assert_ne!(key(&base), key(&other));
        other = base.clone();
        other.options.timeout_ms = 500;
        assert_eq!(key(&base), key(&other), "a timeout does not change the answer");
        assert_eq!(key(&base), key(&request("x")));
    }
}
