//! Subtask assignment and scheduling: choose one strategy per task, give each
//! subtask a capable robot, order and time every robot's plan, minimising
//! the makespan. `problem` holds the model (and the `mrta-sched/1` format),
//! `search::solve` the anytime solver, `validate` an independent checker.

pub mod behavior_tree;
pub mod bound;
pub mod greedy;
pub mod local;
pub mod lp;
pub mod milp;
pub mod partial;
pub mod problem;
pub mod search;
pub mod sequence;
pub mod solution;
pub mod timing;
pub mod travel;
pub mod validate;

pub use problem::{Fixed, Instance, InstanceError, Problem};
pub use search::{Method, Options, Outcome, Progress, solve};
pub use solution::{Plan, SolutionFile, Status};
