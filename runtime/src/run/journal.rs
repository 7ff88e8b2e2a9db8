//! The run log: one JSON object per line (`dexter-run/1`), written as the
//! run goes, so a run cut short still explains itself. Each entry says what
//! happened at a simulated time: the events that came and the modules they
//! ran (why, how long, what changed, LLM stage ids), the plan that went
//! out, reviews at the gates, subtasks starting and ending, and the summary.
//! `dexterc explain run.jsonl` reads it back.

use serde::{Deserialize, Serialize};

use super::metrics::Metrics;

pub const FORMAT: &str = "dexter-run/1";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "entry", rename_all = "snake_case")]
pub enum Entry {
    Start {
        format: String,
        mission: String,
        scenario: String,
        seed: u64,
        robots: Vec<String>,
        approver: String,
        llm: String,
    },
    Events {
        t: f64,
        events: Vec<EventRecord>,
        modules: Vec<ModuleRecord>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        plan: Option<PlanRecord>,
        /// Why no new plan went out, when none did.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        refused: Option<String>,
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        warnings: Vec<String>,
        /// Every task type's strategies (the layered DAG's JSON form), when
        /// generation changed them.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        layered_dag: Option<serde_json::Value>,
    },
    Review {
        t: f64,
        gate: String,
        occurrence: usize,
        by: String,
        decision: String,
        #[serde(default, skip_serializing_if = "String::is_empty")]
        reason: String,
    },
    Subtask {
        t: f64,
        robot: String,
        subtask: String,
        task: String,
        state: String,
    },
    World {
        t: f64,
        message: String,
    },
    End {
        t: f64,
        reason: String,
        metrics: Metrics,
    },
}

impl Entry {
    pub fn time(&self) -> f64 {
        match self {
            Entry::Start { .. } => 0.0,
            Entry::Events { t, .. }
            | Entry::Review { t, .. }
            | Entry::Subtask { t, .. }
            | Entry::World { t, .. }
            | Entry::End { t, .. } => *t,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventRecord {
    /// The event kind as the policy names it (`new task instance`).
    pub kind: String,
    /// What it is about (`extinguish(fire_a)`, `suppression_uav_1`).
    pub what: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModuleRecord {
    pub module: String,
    /// The event kinds that asked for it.
    pub why: Vec<String>,
    pub ms: f64,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub changes: Vec<String>,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub llm_queries: u32,
    /// Generation stages run, as `stage:task`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stages: Vec<String>,
}

fn is_zero(n: &u32) -> bool {
    *n == 0
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanRecord {
    /// When the last planned subtask ends, simulated seconds.
    pub makespan: f64,
    pub bound: f64,
    pub status: String,
    pub robots: Vec<RobotPlan>,
    /// Subtasks added, dropped or moved to another robot.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub changes: Vec<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotPlan {
    pub robot: String,
    pub entries: Vec<PlanEntry>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanEntry {
    pub subtask: String,
    pub start: f64,
    pub end: f64,
    /// Where it is done (older logs lack it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub location: Option<[f64; 2]>,
}

/// Reads a whole log; an error names the line. A last line cut off in
/// the middle (the run was killed while writing it) is left out: the
/// returned flag says so.
pub fn read(text: &str) -> Result<(Vec<Entry>, bool), String> {
    let mut entries = Vec::new();
    let lines: Vec<&str> = text.lines().collect();
    let mut cut = false;
    for (n, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let entry: Entry = match serde_json::from_str(line) {
            Ok(entry) => entry,
            Err(e) if n + 1 == lines.len() && !text.ends_with('\n') && e.is_eof() => {
                cut = true;
                continue;
            }
            Err(e) => return Err(format!("line {}: not a run log entry: {e}", n + 1)),
        };
        if let Entry::Start { format, .. } = &entry
            && format != FORMAT
        {
            return Err(format!(
                "line {}: the log's format is `{format}`; this dexterc reads `{FORMAT}`",
                n + 1
            ));
        }
        entries.push(entry);
    }
    match entries.first() {
        Some(Entry::Start { .. }) => Ok((entries, cut)),
        Some(_) => Err("line 1: a run log starts with its `start` entry".into()),
        None => Err("the log is empty".into()),
    }
}
