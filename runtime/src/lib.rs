//! The dexter runtime: what runs while a mission is under way. `draft`
//! (a natural-language mission to a checked `.dx` one), `generate`
//! (subtask generation: the strategies of each task, from the mission's
//! declared strategies or a language model in four checked stages),
//! `scene` (what is known of the site), `ground` (a layered DAG and a scene
//! to a scheduling problem), `schedule` (strategy choice, assignment and
//! timing of subtasks) and `run` (the event loop of a mission against a
//! world, with verification gates, the safety net and the run log).

pub mod draft;
pub mod generate;
pub mod ground;
pub mod run;
pub mod scene;
pub mod schedule;

/// Requests, completions, the provider trait and cassettes
/// (`dexter-llm`, shared with the plugin host and the plugins).
pub use dexter_llm as llm;
