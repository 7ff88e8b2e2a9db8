//! The plan checker, written apart from the solver on purpose: it reads the
//! instance as written and the solution file, computes its own distances and
//! windows, and lists every broken rule. It shares no code with the solver
//! beyond the serde types of the two file formats.

use std::collections::BTreeMap;
use std::fmt;

use super::problem::{Instance, PrecedenceKind};
use super::solution::SolutionFile;

/// Absolute tolerance on times, as in the shared benchmark's checker.
pub const TOLERANCE: f64 = 1e-6;

/// The kinds of broken rule.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum ViolationKind {
    WrongStrategy,
    UnknownRobot,
    UnknownSubtask,
    DuplicateSubtask,
    MissingSubtask,
    WrongEnd,
    NegativeStart,
    SkillMismatch,
    Overlap,
    TravelTooShort,
    AfterViolated,
    SameRobotViolated,
    StartStartViolated,
    EndStartViolated,
    ExclusionOverlap,
    WrongMakespan,
    BoundAboveMakespan,
}

/// One broken rule, worded for a person.
#[derive(Clone, Debug, PartialEq)]
pub struct Violation {
    pub kind: ViolationKind,
    pub message: String,
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

/// What the checker found.
#[derive(Clone, Debug)]
pub struct Report {
    /// The latest end over all entries.
    pub makespan: f64,
    pub violations: Vec<Violation>,
}

struct Placed {
    robot: usize,
    start: f64,
    end: f64,
}

/// Checks `solution` against `instance`.
pub fn validate(instance: &Instance, solution: &SolutionFile) -> Report {
    let mut violations = Vec::new();
    let mut fail = |kind, message: String| violations.push(Violation { kind, message });
    // Where each subtask id lives: (task, strategy, local index).
    let mut home: BTreeMap<&str, (usize, usize, usize)> = BTreeMap::new();
    for (t, task) in instance.tasks.iter().enumerate() {
        for (s, strategy) in task.strategies.iter().enumerate() {
            for (k, sub) in strategy.subtasks.iter().enumerate() {
                home.insert(sub.id.as_str(), (t, s, k));
            }
        }
    }
    let chosen: Vec<Option<usize>> = (0..instance.tasks.len())
        .map(|t| {
            let s = solution.strategies.get(t).copied();
            match s {
                Some(s) if s < instance.tasks[t].strategies.len() => Some(s),
                _ => None,
            }
        })
        .collect();
    if solution.strategies.len() != instance.tasks.len() {
        fail(
            ViolationKind::WrongStrategy,
            format!("{} strategies given for {} tasks", solution.strategies.len(), instance.tasks.len()),
        );
    }
    for (t, c) in chosen.iter().enumerate() {
        if c.is_none() && t < solution.strategies.len() {
            fail(
                ViolationKind::WrongStrategy,
                format!("task {t}: strategy {} does not exist", solution.strategies[t]),
            );
        }
    }
    let mut placed: BTreeMap<&str, Placed> = BTreeMap::new();
    let mut seen_robots = vec![false; instance.robots.len()];
    let mut makespan: f64 = 0.0;
    for entry in &solution.robots {
        let r = entry.robot;
        let Some(robot) = instance.robots.get(r) else {
            fail(ViolationKind::UnknownRobot, format!("robot index {r} does not exist"));
            continue;
        };
        if std::mem::replace(&mut seen_robots[r], true) {
            fail(ViolationKind::UnknownRobot, format!("robot {r} has two schedules"));
        }
        let mut position = robot.start;
        let mut free = 0.0f64;
        let mut previous: Option<&str> = None;
        for item in &entry.schedule {
            let id = item.subtask.as_str();
            let Some(&(t, s, k)) = home.get(id) else {
                fail(ViolationKind::UnknownSubtask, format!("robot {r}: subtask `{id}` does not exist"));
                continue;
            };
            let sub = &instance.tasks[t].strategies[s].subtasks[k];
            if chosen[t].is_some_and(|c| c != s) {
                fail(
                    ViolationKind::WrongStrategy,
                    format!("subtask `{id}` belongs to strategy {s} of task {t}, not the chosen one"),
                );
            }
            if !item.start.is_finite() || !item.end.is_finite() || item.start < -TOLERANCE {
                fail(ViolationKind::NegativeStart, format!("subtask `{id}` starts at {}", item.start));
            }
            if (item.end - item.start - sub.duration).abs() > TOLERANCE {
                fail(
                    ViolationKind::WrongEnd,
                    format!(
                        "subtask `{id}` ends at {} but starts at {} and lasts {}",
                        item.end, item.start, sub.duration
                    ),
                );
            }
            if !robot.skills.iter().any(|s| s == &sub.skill) {
                fail(
                    ViolationKind::SkillMismatch,
                    format!("robot {r} lacks skill `{}` for `{id}`", sub.skill),
                );
            }
            let distance =
                ((sub.location[0] - position[0]).powi(2) + (sub.location[1] - position[1]).powi(2)).sqrt();
            let arrival = free + distance / robot.speed;
            if item.start < free - TOLERANCE {
                fail(
                    ViolationKind::Overlap,
                    format!(
                        "robot {r}: `{id}` starts at {} before `{}` ends at {free}",
                        item.start,
                        previous.unwrap_or("?")
                    ),
                );
            } else if item.start < arrival - TOLERANCE {
                fail(
                    ViolationKind::TravelTooShort,
                    format!(
                        "robot {r}: `{id}` starts at {} but the robot can arrive at {arrival} at the earliest",
                        item.start
                    ),
                );
            }
            position = sub.location;
            free = free.max(item.end);
            previous = Some(id);
            makespan = makespan.max(item.end);
            if placed.insert(id, Placed { robot: r, start: item.start, end: item.end }).is_some() {
                fail(ViolationKind::DuplicateSubtask, format!("subtask `{id}` is scheduled twice"));
            }
        }
    }
    // Per task: every chosen subtask present, `after`, same-robot, window.
    let mut window: Vec<Option<(f64, f64)>> = vec![None; instance.tasks.len()];
    for (t, task) in instance.tasks.iter().enumerate() {
        let Some(s) = chosen[t] else { continue };
        let subtasks = &task.strategies[s].subtasks;
        for sub in subtasks {
            let Some(p) = placed.get(sub.id.as_str()) else {
                fail(
                    ViolationKind::MissingSubtask,
                    format!("subtask `{}` of task {t} is not scheduled", sub.id),
                );
                continue;
            };
            let w = window[t].get_or_insert((p.start, p.end));
            w.0 = w.0.min(p.start);
            w.1 = w.1.max(p.end);
            for &a in &sub.after {
                let Some(before) = subtasks.get(a).and_then(|b| placed.get(b.id.as_str())) else { continue };
                if p.start < before.end - TOLERANCE {
                    fail(
                        ViolationKind::AfterViolated,
                        format!(
                            "`{}` starts at {} before `{}` ends at {}",
                            sub.id, p.start, subtasks[a].id, before.end
                        ),
                    );
                }
            }
            for &other in &sub.same_robot_as {
                let Some(q) = subtasks.get(other).and_then(|b| placed.get(b.id.as_str())) else { continue };
                if q.robot != p.robot {
                    fail(
                        ViolationKind::SameRobotViolated,
                        format!(
                            "`{}` (robot {}) and `{}` (robot {}) must share a robot",
                            sub.id, p.robot, subtasks[other].id, q.robot
                        ),
                    );
                }
            }
        }
    }
    for precedence in &instance.task_precedences {
        let (Some(Some(b)), Some(Some(a))) = (window.get(precedence.before), window.get(precedence.after))
        else {
            continue;
        };
        match precedence.kind {
            PrecedenceKind::StartStart if a.0 < b.0 - TOLERANCE => fail(
                ViolationKind::StartStartViolated,
                format!(
                    "task {} starts at {} before task {} starts at {}",
                    precedence.after, a.0, precedence.before, b.0
                ),
            ),
            PrecedenceKind::EndStart if a.0 < b.1 - TOLERANCE => fail(
                ViolationKind::EndStartViolated,
                format!(
                    "task {} starts at {} before task {} ends at {}",
                    precedence.after, a.0, precedence.before, b.1
                ),
            ),
            _ => {}
        }
    }
    for &[x, y] in &instance.task_exclusions {
        let (Some(Some(a)), Some(Some(b))) = (window.get(x), window.get(y)) else { continue };
        if a.1 > b.0 + TOLERANCE && b.1 > a.0 + TOLERANCE {
            fail(
                ViolationKind::ExclusionOverlap,
                format!(
                    "tasks {x} [{}, {}] and {y} [{}, {}] exclude each other but overlap",
                    a.0, a.1, b.0, b.1
                ),
            );
        }
    }
    if let Some(claimed) = solution.makespan
        && (claimed - makespan).abs() > TOLERANCE
    {
        fail(
            ViolationKind::WrongMakespan,
            format!("makespan {claimed} is given, but the latest end is {makespan}"),
        );
    }
    if let Some(bound) = solution.bound
        && bound > makespan + TOLERANCE
    {
        fail(ViolationKind::BoundAboveMakespan, format!("bound {bound} is above the makespan {makespan}"));
    }
    Report { makespan, violations }
}
