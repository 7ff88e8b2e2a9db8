//! Subtask generation: for each task type, the strategies by which this
//! fleet can do it here, each a small DAG of subtasks (robot type, skill,
//! target feature type, same robot as, dependencies).
//!
//! Two providers: the rules provider (`rules`), which takes the mission's
//! own `strategy` blocks whose required features are in the scene, and a
//! language model asked in four guided stages (`stage`, `prompt`,
//! `session`): context analysis, meta-policy tuning, subtask guide and
//! subtask sequences (JSON). Every model answer is parsed (`answer`) and
//! checked against the fleet model (`validate`) before it is used; an
//! invalid one goes back with its errors, a bounded number of times, and
//! then the rules provider stands in. Each stage is cached by its rendered
//! (normalised) inputs and counted (`cache`); everything that happened is in
//! a structured `log`. The result is the layered DAG (`layered`).
//!
//! Which feature instance a target means (which reservoir) is not decided
//! here: a target is a feature *type*; grounding is the scheduler's choice.

pub mod answer;
pub mod cache;
pub mod layered;
pub mod log;
pub mod prompt;
pub mod rules;
pub mod scripted;
pub mod session;
pub mod stage;
pub mod validate;

use serde::Serialize;

pub use cache::{StageStats, Stats};
pub use layered::LayeredDag;
pub use log::{LogEntry, LogEvent};
pub use session::{Ablation, Config, Generator};
pub use stage::Stage;

/// Where a subtask happens.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "value")]
pub enum Target {
    /// Wherever the robot is.
    None,
    /// The feature instance the task is for (the fire of `extinguish(f)`).
    Instance,
    /// Some instance of this feature type; the scheduler chooses which.
    Feature(String),
    /// A fixed point, in metres.
    Position([f64; 2]),
}

/// One subtask of a strategy. Indices are into the strategy's subtasks.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Subtask {
    pub id: String,
    pub robot_type: String,
    pub skill: String,
    pub target: Target,
    /// The subtask whose robot must also do this one.
    pub same_robot_as: Option<usize>,
    /// Subtasks that must be done before this one starts.
    pub after: Vec<usize>,
}

/// One way of doing a task: a DAG of subtasks.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Strategy {
    pub description: String,
    pub subtasks: Vec<Subtask>,
}

/// Who proposed a task's strategies.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Source {
    /// The mission's `strategy` blocks; no model configured.
    Rules,
    /// The model, accepted after this many answers to stage IV.
    Model { answers: u32 },
    /// The mission's `strategy` blocks, because the model failed.
    Fallback { reason: String },
}

/// The strategies of one task type.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskStrategies {
    pub task: String,
    /// The parameter's feature kind (`fire` for `extinguish(f: fire)`).
    pub parameter: Option<String>,
    pub source: Source,
    pub strategies: Vec<Strategy>,
}
