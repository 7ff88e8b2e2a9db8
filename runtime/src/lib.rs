//! The dexter runtime: what runs while a mission is under way. For now the
//! scheduler (`schedule`): strategy choice, assignment and timing of subtasks.

pub mod schedule;

/// Requests, completions, the provider trait and cassettes
/// (`dexter-llm`, shared with the plugin host and the plugins).
pub use dexter_llm as llm;
