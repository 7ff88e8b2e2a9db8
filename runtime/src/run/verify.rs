//! Human verification: the gates a run stops at (the policy's `verify`
//! list), what the operator sees there, and what they may answer. An
//! [`Approver`] answers: [`AutoApprove`], a [`Script`] of recorded decisions
//! (for tests and repeatable demos), or the terminal prompt in `dexterc`.
//!
//! Decisions are one line each, the same words at the prompt and in a
//! script:
//!
//! ```text
//! approve
//! reject REASON                      re-run the step with REASON as feedback
//! forbid ROBOT TASK [-- REASON]      (schedule) ROBOT must not work on TASK
//! pin TASK N [-- REASON]             (schedule) TASK uses its strategy N
//! drop TASK N [-- REASON]            (generate) remove strategy N of task type TASK
//! ```
//!
//! Several edits go on one line separated by `;`. A script holds lines
//! `GATE K: DECISION` (the K-th review at that gate, from 1); reviews it
//! does not name are approved. `#` starts a comment.

use std::collections::BTreeMap;

pub use dexter_compiler::model::Gate;

/// What the operator is shown at a gate.
#[derive(Clone, Debug)]
pub struct Review {
    pub gate: Gate,
    /// 1-based count of reviews at this gate so far.
    pub occurrence: usize,
    /// Simulated seconds.
    pub time: f64,
    /// The task DAG, layered DAG, plan changes or outcome, as text.
    pub summary: String,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Edit {
    Forbid { robot: String, task: String },
    Pin { task: String, strategy: usize },
    Drop { task: String, strategy: usize },
}

impl std::fmt::Display for Edit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Edit::Forbid { robot, task } => write!(f, "forbid {robot} {task}"),
            Edit::Pin { task, strategy } => write!(f, "pin {task} {strategy}"),
            Edit::Drop { task, strategy } => write!(f, "drop {task} {strategy}"),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum Decision {
    Approve,
    Reject { reason: String, edits: Vec<Edit> },
}

impl Decision {
    /// Reads one decision line.
    pub fn parse(line: &str) -> Result<Decision, String> {
        let line = line.trim();
        if line == "approve" || line == "a" {
            return Ok(Decision::Approve);
        }
        if let Some(reason) = line.strip_prefix("reject").filter(|r| r.is_empty() || r.starts_with(' ')) {
            let reason = reason.trim();
            if reason.is_empty() {
                return Err("`reject` needs a reason: it is the feedback the step re-runs with".into());
            }
            return Ok(Decision::Reject { reason: reason.into(), edits: Vec::new() });
        }
        let mut edits = Vec::new();
        let mut reasons = Vec::new();
        for part in line.split(';') {
            let (edit, reason) = match part.split_once("--") {
                Some((edit, reason)) => (edit.trim(), reason.trim()),
                None => (part.trim(), ""),
            };
            if !reason.is_empty() {
                reasons.push(reason.to_string());
            }
            let words: Vec<&str> = edit.split_whitespace().collect();
            let number = |w: &str| -> Result<usize, String> {
                w.parse::<usize>()
                    .ok()
                    .filter(|n| *n >= 1)
                    .ok_or_else(|| format!("`{w}` is not a strategy number (1, 2, ...)"))
            };
            edits.push(match words.as_slice() {
                ["forbid", robot, task] => Edit::Forbid { robot: robot.to_string(), task: task.to_string() },
                ["pin", task, n] => Edit::Pin { task: task.to_string(), strategy: number(n)? },
                ["drop", task, n] => Edit::Drop { task: task.to_string(), strategy: number(n)? },
                _ => {
                    return Err(format!(
                        "`{edit}`: expected `approve`, `reject REASON`, `forbid ROBOT TASK`, `pin TASK N` or `drop TASK N`"
                    ));
                }
            });
        }
        let reason = reasons.join("; ");
        Ok(Decision::Reject { reason, edits })
    }
}

/// Who answers at the gates.
pub trait Approver {
    fn review(&mut self, review: &Review) -> Decision;
    /// How the log names this approver (`auto`, `script`, `ask`).
    fn name(&self) -> &'static str;
}

/// Approves everything (the default: the run never waits).
pub struct AutoApprove;

impl Approver for AutoApprove {
    fn review(&mut self, _: &Review) -> Decision {
        Decision::Approve
    }

    fn name(&self) -> &'static str {
        "auto"
    }
}

/// Recorded decisions by gate and occurrence.
#[derive(Clone, Debug, Default)]
pub struct Script {
    decisions: BTreeMap<(Gate, usize), Decision>,
}

impl Script {
    /// Reads a script; errors name the line.
    pub fn parse(text: &str) -> Result<Script, String> {
        let mut decisions = BTreeMap::new();
        for (n, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let at = |m: String| format!("line {}: {m}", n + 1);
            let (head, decision) =
                line.split_once(':').ok_or_else(|| at("expected `GATE K: DECISION`".into()))?;
            let mut words = head.split_whitespace();
            let (Some(gate), Some(k), None) = (words.next(), words.next(), words.next()) else {
                return Err(at(format!("`{head}`: expected a gate and a number, like `schedule 1`")));
            };
            let gate =
                Gate::ALL.iter().find(|(_, name)| *name == gate).map(|(g, _)| *g).ok_or_else(|| {
                    at(format!(
                        "no gate `{gate}`; the gates are {}",
                        Gate::ALL.iter().map(|(_, n)| *n).collect::<Vec<_>>().join(", ")
                    ))
                })?;
            let k: usize = k
                .parse()
                .ok()
                .filter(|k| *k >= 1)
                .ok_or_else(|| at(format!("`{k}` is not a count (1, 2, ...)")))?;
            let decision = Decision::parse(decision).map_err(at)?;
            if decisions.insert((gate, k), decision).is_some() {
                return Err(at(format!("`{head}` is decided twice")));
            }
        }
        Ok(Script { decisions })
    }
}

impl Approver for Script {
    fn review(&mut self, review: &Review) -> Decision {
        self.decisions.remove(&(review.gate, review.occurrence)).unwrap_or(Decision::Approve)
    }

    fn name(&self) -> &'static str {
        "script"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decisions_read_as_written() {
        assert_eq!(Decision::parse("approve"), Ok(Decision::Approve));
        assert_eq!(
            Decision::parse("reject the fire is out already"),
            Ok(Decision::Reject { reason: "the fire is out already".into(), edits: vec![] })
        );
        assert_eq!(
            Decision::parse(
                "forbid suppression_uav_1 extinguish(fire_a) -- keep it at the tanks; pin rescue(victim_a) 2"
            ),
            Ok(Decision::Reject {
                reason: "keep it at the tanks".into(),
                edits: vec![
                    Edit::Forbid { robot: "suppression_uav_1".into(), task: "extinguish(fire_a)".into() },
                    Edit::Pin { task: "rescue(victim_a)".into(), strategy: 2 },
                ],
            })
        );
        assert!(Decision::parse("reject").is_err());
        assert!(Decision::parse("pin rescue 0").is_err());
        assert!(Decision::parse("rejected x").is_err());
    }

    #[test]
    fn a_script_answers_by_gate_and_count() {
        let mut script = Script::parse(
            "# demo\nschedule 2: drop extinguish 1\n\nexecution 1: reject smoke still rising\n",
        )
        .unwrap();
        let review = |gate, occurrence| Review { gate, occurrence, time: 0.0, summary: String::new() };
        assert_eq!(script.review(&review(Gate::Schedule, 1)), Decision::Approve);
        assert!(matches!(script.review(&review(Gate::Schedule, 2)), Decision::Reject { .. }));
        assert!(matches!(script.review(&review(Gate::Execution, 1)), Decision::Reject { .. }));
        let errors = [
            ("schedule: approve", "line 1"),
            ("plan 1: approve", "no gate `plan`"),
            ("schedule 0: approve", "not a count"),
            ("schedule 1: approve\nschedule 1: approve", "decided twice"),
        ];
        for (text, expected) in errors {
            let error = Script::parse(text).unwrap_err();
            assert!(error.contains(expected), "{text}: {error}");
        }
    }
}
