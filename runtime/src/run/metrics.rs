//! What a run measured, in the paper's terms: success, SPL against the
//! declared strategies, plan time per module, plan length, tasks and
//! subtasks completed, LLM queries, and how often each event kind
//! triggered each module.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ModuleTime {
    pub runs: u32,
    pub total_ms: f64,
    pub max_ms: f64,
}

impl ModuleTime {
    pub fn add(&mut self, ms: f64) {
        self.runs += 1;
        self.total_ms += ms;
        self.max_ms = self.max_ms.max(ms);
    }

    pub fn mean_ms(&self) -> f64 {
        if self.runs == 0 { 0.0 } else { self.total_ms / self.runs as f64 }
    }
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Every task the run knew of was completed, every plan that went out
    /// passed the safety net, and the executed trace satisfies the mission.
    pub success: bool,
    /// Success weighted by path length: per completed task, the subtasks of
    /// the shortest declared strategy over the subtasks it took.
    pub spl: f64,
    pub tasks_known: usize,
    pub tasks_completed: usize,
    pub subtasks_completed: usize,
    /// Subtasks in the plans that went out, summed over re-plans.
    pub plan_length: usize,
    pub llm_queries: u32,
    pub plan_time: BTreeMap<String, ModuleTime>,
    /// Event kind to module to count.
    pub triggers: BTreeMap<String, BTreeMap<String, u32>>,
    pub events: BTreeMap<String, u32>,
    pub refused_plans: u32,
    pub robots_failed: Vec<String>,
    /// Parts of the mission the executed trace breaks, and tasks left undone.
    pub violations: Vec<String>,
    /// Rules observed only after their tasks had started: they could not
    /// order them (not counted against success).
    pub notes: Vec<String>,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Why the run ended (`interrupted` after Ctrl-C).
    pub ended: String,
}
