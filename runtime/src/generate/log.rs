//! The structured log of a generation: one entry per thing that happened
//! (a query, a cache hit, a stage skipped or ablated, an invalid answer and
//! its errors, an accepted one, a provider failure, a fallback). The caller
//! prints it; nothing here writes anywhere.

use std::fmt;

use serde::Serialize;

use super::Stage;

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LogEntry {
    pub task: String,
    pub stage: Option<Stage>,
    pub event: LogEvent,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "event")]
pub enum LogEvent {
    /// A request went to the provider and was answered.
    Query { answer: u32, prompt_tokens: u32, completion_tokens: u32, milliseconds: f64 },
    /// The same rendered prompt was answered before.
    CacheHit,
    /// The task's inputs did not change since its last generation.
    Unchanged,
    /// Switched off for an ablation.
    Ablated,
    /// An answer that failed to parse or to validate, with every error.
    Invalid { answer: u32, errors: Vec<String> },
    /// An answer that passed, with how many strategies it has.
    Accepted { answer: u32, strategies: usize },
    /// The provider itself failed, or the model's service refused.
    Failed { message: String },
    /// The rules provider stands in for the model.
    Fallback { reason: String },
    /// The rules provider answered (no model configured).
    Rules { strategies: usize },
}

impl fmt::Display for LogEntry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.task)?;
        if let Some(stage) = self.stage {
            write!(f, " [{stage}]")?;
        }
        match &self.event {
            LogEvent::Query { answer, prompt_tokens, completion_tokens, milliseconds } => write!(
                f,
                ": query (answer {answer}): {prompt_tokens} + {completion_tokens} tokens, {milliseconds:.1} ms"
            ),
            LogEvent::CacheHit => write!(f, ": cached"),
            LogEvent::Unchanged => write!(f, ": inputs unchanged, previous strategies kept"),
            LogEvent::Ablated => write!(f, ": skipped (ablation)"),
            LogEvent::Invalid { answer, errors } => {
                write!(f, ": answer {answer} rejected ({} errors)", errors.len())?;
                for error in errors {
                    write!(f, "\n    {error}")?;
                }
                Ok(())
            }
            LogEvent::Accepted { answer, strategies } => {
                write!(f, ": answer {answer} accepted, {strategies} strategies")
            }
            LogEvent::Failed { message } => write!(f, ": failed: {message}"),
            LogEvent::Fallback { reason } => write!(f, ": falling back to the declared strategies: {reason}"),
            LogEvent::Rules { strategies } => write!(f, ": {strategies} declared strategies apply"),
        }
    }
}
