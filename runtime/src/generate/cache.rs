//! Query economy: answers cached by stage and rendered prompt (the prompt
//! is rendered from normalised inputs, so equal inputs give equal keys),
//! and per-stage counts of queries, cache hits, skipped stages, tokens and
//! latency.

use std::collections::{BTreeMap, HashMap};

use dexter_llm::{Message, Usage};
use serde::Serialize;

use super::Stage;

/// Answers by stage and the exact messages sent.
#[derive(Debug, Default)]
pub struct Cache {
    answers: HashMap<(Stage, Vec<(dexter_llm::Role, String)>), String>,
}

fn key(stage: Stage, messages: &[Message]) -> (Stage, Vec<(dexter_llm::Role, String)>) {
    (stage, messages.iter().map(|m| (m.role, m.content.clone())).collect())
}

impl Cache {
    pub fn get(&self, stage: Stage, messages: &[Message]) -> Option<&String> {
        self.answers.get(&key(stage, messages))
    }

    pub fn put(&mut self, stage: Stage, messages: &[Message], answer: String) {
        self.answers.insert(key(stage, messages), answer);
    }
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StageStats {
    /// Requests sent to the provider (repairs included).
    pub queries: u32,
    pub cache_hits: u32,
    /// Times the stage was not needed: inputs unchanged or ablated.
    pub skipped: u32,
    pub prompt_tokens: u64,
    pub completion_tokens: u64,
    pub milliseconds: f64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Stats {
    pub stages: BTreeMap<Stage, StageStats>,
}

impl Stats {
    pub fn stage(&mut self, stage: Stage) -> &mut StageStats {
        self.stages.entry(stage).or_default()
    }

    pub fn record_query(&mut self, stage: Stage, usage: Usage, milliseconds: f64) {
        let s = self.stage(stage);
        s.queries += 1;
        s.prompt_tokens += u64::from(usage.prompt_tokens);
        s.completion_tokens += u64::from(usage.completion_tokens);
        s.milliseconds += milliseconds;
    }

    pub fn queries(&self) -> u32 {
        self.stages.values().map(|s| s.queries).sum()
    }

    /// One line per stage that did anything, and a total.
    pub fn to_text(&self) -> String {
        let row = |name: &str, s: &StageStats| {
            format!(
                "{name:<12} {:>8} {:>7} {:>8} {:>8}+{:<8} {:>8.1}\n",
                s.queries, s.cache_hits, s.skipped, s.prompt_tokens, s.completion_tokens, s.milliseconds
            )
        };
        let mut out = String::from("stage         queries  cached  skipped   tokens(in+out)      ms\n");
        let mut total = StageStats::default();
        for (stage, s) in &self.stages {
            out.push_str(&row(stage.name(), s));
            total.queries += s.queries;
            total.cache_hits += s.cache_hits;
            total.skipped += s.skipped;
            total.prompt_tokens += s.prompt_tokens;
            total.completion_tokens += s.completion_tokens;
            total.milliseconds += s.milliseconds;
        }
        out.push_str(&row("total", &total));
        out
    }
}
