//! The dexter runtime: what runs while a mission is under way. For now the
//! scheduler (`schedule`): strategy choice, assignment and timing of subtasks.

pub mod schedule;
