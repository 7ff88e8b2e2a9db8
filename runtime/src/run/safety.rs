//! The safety net: no plan reaches a robot unless the mission checker
//! accepts the task trace it leads to and the schedule validator accepts
//! the schedule. The same check reads the executed trace at the end.
//!
//! A task trace here is read with *start* events: a task proposition holds
//! at the step where an instance of the task starts (its first subtask),
//! an observation proposition at the step where a rule's binding is
//! observed. That is the reading under which the scheduler's start-start
//! precedences are exactly the mission's `before`/`until` words; windows
//! that must not overlap (`never together`, exclusions) and tasks being
//! finished are checked on the schedule itself.
//!
//! Rules are checked one binding at a time: the trace of a binding holds
//! its observation and the starts of its own task instances (and of the
//! parameterless tasks), so `extinguish(fire_b)` cannot stand in for
//! `extinguish(fire_a)`. The nominal goals are checked on the starts of
//! every task.

use dexter_compiler::ltl::lower::MissionLtl;
use dexter_compiler::ltl::{Ltl, Node};
use dexter_compiler::trace::{Part, Trace, TraceChecker};

/// When an instance of a task type runs, from its first subtask's start.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskWindow {
    /// The instance (`extinguish(fire_a)`).
    pub name: String,
    /// Its task type, the proposition (`extinguish`).
    pub task: String,
    pub start: f64,
}

/// A rule binding observed at a time, with the instances it asks for.
#[derive(Clone, Debug, PartialEq)]
pub struct Trigger {
    pub rule: usize,
    pub at: f64,
    pub tasks: Vec<String>,
}

/// The mission's checker with each rule's observation propositions.
pub struct MissionCheck {
    checker: TraceChecker,
    observations: Vec<Vec<String>>,
    /// Propositions the checker knows.
    known: std::collections::BTreeSet<String>,
    /// The task propositions among them.
    tasks: std::collections::BTreeSet<String>,
    /// Task types the nominal goals ask for round after round (`always
    /// eventually`): after the plan's last step they go on being done.
    recurring: Vec<String>,
}

impl MissionCheck {
    pub fn new(checker: TraceChecker, mission: &MissionLtl) -> MissionCheck {
        let observations =
            mission.rules.iter().map(|rule| props_of(checker.ltl(), rule.observation)).collect();
        let known: std::collections::BTreeSet<String> = checker.ltl().prop_names().iter().cloned().collect();
        let tasks = mission
            .propositions
            .iter()
            .filter(|p| matches!(p.kind, dexter_compiler::ltl::lower::PropKind::Task(_)))
            .map(|p| p.name.clone())
            .collect();
        MissionCheck { checker, observations, known, tasks, recurring: Vec::new() }
    }

    /// The task types under `always eventually`, read as done again each
    /// round after a plan (as R-posets read them).
    pub fn set_recurring(&mut self, tasks: Vec<String>) {
        self.recurring = tasks.into_iter().filter(|t| self.known.contains(t)).collect();
    }

    /// The parts of the mission the trace breaks, worded for a person
    /// about `subject` ("the plan", "the run"); none when it satisfies the
    /// mission. What no plan could keep is set apart in the second list:
    /// parts that name a task type of `excused` (tasks that cannot be
    /// planned at all) and none of `planned` (types the plan starts anew: a
    /// plan that starts `restore_power` is refused while
    /// `!restore_power U inspect` waits on an `inspect` it cannot plan), and
    /// a rule binding observed after some of its own tasks had started (its
    /// order came too late for them). A binding's task that started before
    /// the binding was observed counts as starting when it was.
    pub fn check(
        &self,
        subject: &str,
        windows: &[TaskWindow],
        triggers: &[Trigger],
        excused: &[String],
        planned: &[String],
    ) -> (Vec<Broken>, Vec<String>) {
        let mut broken = Vec::new();
        let mut set_apart = Vec::new();
        let everything: Vec<(f64, String)> = windows
            .iter()
            .filter(|w| self.known.contains(&w.task))
            .map(|w| (w.start, w.task.clone()))
            .collect();
        let mut report = |trace: Trace, keep: &dyn Fn(&Part) -> bool, about: &str, late: bool| {
            let violations = match self.checker.check_parts(&trace, keep) {
                Ok(violations) => violations,
                Err(e) => {
                    return broken.push(Broken {
                        line: format!("{about}: the trace cannot be read ({e:?})"),
                        tasks: Vec::new(),
                    });
                }
            };
            for v in violations {
                let line = format!("{about} breaks `{}`", v.formula);
                let tasks: Vec<String> = v
                    .formula
                    .split(|c: char| !(c.is_alphanumeric() || c == '_'))
                    .filter(|word| self.tasks.contains(*word))
                    .map(str::to_string)
                    .collect();
                if late {
                    set_apart.push(format!("{line} (observed after its tasks had started)"));
                } else if tasks.iter().any(|t| excused.contains(t))
                    && !tasks.iter().any(|t| planned.contains(t))
                {
                    let waits: Vec<&str> =
                        tasks.iter().filter(|t| excused.contains(t)).map(String::as_str).collect();
                    set_apart.push(format!(
                        "{line} (it waits on {}, which cannot be planned now)",
                        waits.join(", ")
                    ));
                } else {
                    broken.push(Broken { line, tasks });
                }
            }
        };
        let mut goals = steps(everything);
        if !self.recurring.is_empty() {
            goals.cycle = vec![self.recurring.clone()];
        }
        report(goals, &|p| matches!(p, Part::Goal(_)), subject, false);
        for trigger in triggers {
            let mut late = false;
            let mut events: Vec<(f64, String)> = windows
                .iter()
                .filter(|w| self.known.contains(&w.task))
                .filter(|w| w.name == w.task || trigger.tasks.contains(&w.name))
                .map(|w| {
                    let own = trigger.tasks.contains(&w.name);
                    if own && w.start < trigger.at - 1e-9 {
                        late = true;
                        (trigger.at, w.task.clone())
                    } else {
                        (w.start, w.task.clone())
                    }
                })
                .collect();
            for prop in self.observations.get(trigger.rule).into_iter().flatten() {
                events.push((trigger.at, prop.clone()));
            }
            let rule = trigger.rule;
            let about = format!("{subject} for {}", trigger.tasks.join(", "));
            report(steps(events), &|p| matches!(p, Part::Rule(r, _) if *r == rule), &about, late);
        }
        broken.sort_by(|a, b| a.line.cmp(&b.line));
        broken.dedup_by(|a, b| a.line == b.line);
        set_apart.sort();
        set_apart.dedup();
        (broken, set_apart)
    }
}

/// A part of the mission a plan breaks, and the task types it names.
#[derive(Clone, Debug, PartialEq)]
pub struct Broken {
    pub line: String,
    pub tasks: Vec<String>,
}

/// Events at (nearly) one time make one step; nothing happens after the last.
fn steps(mut events: Vec<(f64, String)>) -> Trace {
    events.sort_by(|a, b| a.0.total_cmp(&b.0).then_with(|| a.1.cmp(&b.1)));
    let mut steps: Vec<(f64, Vec<String>)> = Vec::new();
    for (time, prop) in events {
        match steps.last_mut() {
            Some((t, props)) if time - *t <= 1e-6 => props.push(prop),
            _ => steps.push((time, vec![prop])),
        }
    }
    Trace { steps: steps.into_iter().map(|(_, props)| props).collect(), cycle: Vec::new() }
}

fn props_of(ltl: &Ltl, formula: dexter_compiler::ltl::Formula) -> Vec<String> {
    ltl.subformulas(formula)
        .into_iter()
        .filter_map(|f| match ltl.node(f) {
            Node::Prop(p) => ltl.prop_names().get(*p as usize).cloned(),
            _ => None,
        })
        .collect()
}
