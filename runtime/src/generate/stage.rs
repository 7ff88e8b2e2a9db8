//! The stages of a generation, in the order they run, with their names (for
//! logs, counts and cache keys) and whether they answer in JSON.

use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// I: keep the observations and events that matter now.
    Context,
    /// II: update the standing policy ("water found: refill first").
    MetaPolicy,
    /// III: candidate sequences and their inter-dependencies, in words.
    Guide,
    /// IV: the candidate sequences as JSON.
    Sequences,
    /// All four in one prompt, as the paper's published code asks.
    OneShot,
}

impl Stage {
    pub const ALL: [Stage; 5] =
        [Stage::Context, Stage::MetaPolicy, Stage::Guide, Stage::Sequences, Stage::OneShot];

    pub fn name(self) -> &'static str {
        match self {
            Stage::Context => "context",
            Stage::MetaPolicy => "meta_policy",
            Stage::Guide => "guide",
            Stage::Sequences => "sequences",
            Stage::OneShot => "one_shot",
        }
    }

    /// Stages whose answer is JSON, validated against the fleet model.
    pub fn answers_json(self) -> bool {
        matches!(self, Stage::Sequences | Stage::OneShot)
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
