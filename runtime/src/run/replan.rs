//! The scheduling problem of a re-plan: what is left to do, from where the
//! fleet is now.
//!
//! Finished tasks are gone. A task under way keeps the strategy it started
//! (as grounded then), without its finished subtasks; its running subtasks
//! are fixed where and when they started, their robot starting there; a
//! subtask that must share a robot with one already done goes to that
//! robot, and a task whose robot is lost that way starts over. Idle robots
//! start where they are, and nothing new starts before now. Precedences
//! whose earlier task has started hold already and are dropped. Operator
//! edits (`forbid`, `pin`) become constraints of the instance: a subtask a
//! robot may not do gets a skill of its own that only the allowed robots
//! have.

use std::collections::{BTreeMap, BTreeSet};

use super::execute::Execution;
use super::verify::Edit;
use crate::ground::Grounding;
use crate::schedule::problem::{Instance, PrecedenceKind, PrecedenceSpec, StrategySpec, SubtaskSpec};

/// A subtask fixed in the re-plan: it is running.
#[derive(Clone, Debug, PartialEq)]
pub struct FixedRun {
    pub subtask: String,
    pub robot: String,
    pub start: f64,
}

/// The instance and its fixed subtasks.
pub struct Replan {
    pub instance: Instance,
    pub fixed: Vec<FixedRun>,
    pub warnings: Vec<String>,
}

pub fn build(
    grounding: &Grounding,
    // Tasks under way, with the strategy each started (as grounded).
    under_way: &BTreeMap<String, &StrategySpec>,
    execution: &Execution,
    edits: &[Edit],
    now: f64,
    step: f64,
) -> Replan {
    let mut instance = grounding.instance.clone();
    let mut fixed = Vec::new();
    let mut warnings = Vec::new();
    // Robots: alive ones, where they are or where their subtask runs.
    instance.robots.retain(|r| execution.robot(&r.id).is_some_and(|x| x.alive));
    for robot in &mut instance.robots {
        let run = execution.robot(&robot.id).expect("kept robots are in the run");
        robot.start = match run.running.as_ref().and_then(|id| execution.started.get(id)) {
            Some(started) => started.spec.location,
            None => run.pose,
        };
    }
    let mut started_tasks = BTreeSet::new();
    for task in &mut instance.tasks {
        let Some(strategy) = under_way.get(&task.id) else { continue };
        let (strategy, running) = remaining(strategy, execution, now, step);
        task.strategies = vec![strategy];
        fixed.extend(running);
        started_tasks.insert(task.id.clone());
    }
    // Precedences: an earlier task that started satisfies them for good; a
    // later one that started without it cannot be helped any more.
    let started = |t: usize| started_tasks.contains(&instance.tasks[t].id);
    let keep: Vec<bool> =
        instance.task_precedences.iter().map(|p| !started(p.before) && !started(p.after)).collect();
    let mut index = 0;
    instance.task_precedences.retain(|_| {
        index += 1;
        keep[index - 1]
    });
    // An exclusion with a task under way orders the other after its end;
    // two under way already overlap, and nothing can be done about it.
    let mut exclusions = Vec::new();
    for &[a, b] in &instance.task_exclusions {
        match (started(a), started(b)) {
            (false, false) => exclusions.push([a, b]),
            (true, true) => warnings.push(format!(
                "{} and {} exclude each other but are both under way",
                instance.tasks[a].id, instance.tasks[b].id
            )),
            (true, false) => instance.task_precedences.push(PrecedenceSpec {
                before: a,
                after: b,
                kind: PrecedenceKind::EndStart,
            }),
            (false, true) => instance.task_precedences.push(PrecedenceSpec {
                before: b,
                after: a,
                kind: PrecedenceKind::EndStart,
            }),
        }
    }
    instance.task_exclusions = exclusions;
    for edit in edits {
        match edit {
            Edit::Pin { task, strategy } => {
                if let Some(spec) = instance.tasks.iter_mut().find(|t| t.id == *task)
                    && !started_tasks.contains(task)
                {
                    // Numbered as generated (as `drop` counts), whatever
                    // groundings each became.
                    let chosen: Vec<StrategySpec> = spec
                        .strategies
                        .iter()
                        .filter(|s| generated_number(&spec.id, s) == Some(*strategy))
                        .cloned()
                        .collect();
                    if chosen.is_empty() {
                        warnings.push(format!("pin {task} {strategy}: no such strategy applies now"));
                    } else {
                        spec.strategies = chosen;
                    }
                }
            }
            Edit::Forbid { robot, task } => {
                let ids: Vec<String> = instance
                    .tasks
                    .iter()
                    .filter(|t| t.id == *task)
                    .flat_map(|t| t.strategies.iter().flat_map(|s| s.subtasks.iter().map(|x| x.id.clone())))
                    .collect();
                // A running subtask stays where it is.
                for id in ids.iter().filter(|id| !fixed.iter().any(|f: &FixedRun| f.subtask == **id)) {
                    restrict(&mut instance, id, &|r: &str| r != robot);
                }
            }
            Edit::Drop { .. } => {}
        }
    }
    // A subtask tied by `same robot as` to one already done goes to that robot.
    let mut ties = Vec::new();
    for task in &instance.tasks {
        if !started_tasks.contains(&task.id) {
            continue;
        }
        for sub in &task.strategies[0].subtasks {
            if let Some(robot) = tied_robot(&sub.id, under_way.get(&task.id).copied(), execution) {
                ties.push((sub.id.clone(), robot));
            }
        }
    }
    for (id, robot) in ties {
        restrict(&mut instance, &id, &|r: &str| r == robot);
    }
    Replan { instance, fixed, warnings }
}

/// Which generated strategy (1-based) a grounded one comes from: the number
/// after the task in its subtasks' ids (`extinguish(fire_a)/2[...]/fetch`).
fn generated_number(task: &str, strategy: &StrategySpec) -> Option<usize> {
    let rest = strategy.subtasks.first()?.id.strip_prefix(task)?.strip_prefix('/')?;
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    digits.parse().ok()
}

/// The strategy without its finished subtasks, and its running ones. A
/// subtask tied to a done partner's robot is restricted to it below; when
/// that robot is lost, no robot qualifies and the task starts over
/// (`prune_unplannable`).
fn remaining(
    strategy: &StrategySpec,
    execution: &Execution,
    now: f64,
    step: f64,
) -> (StrategySpec, Vec<FixedRun>) {
    let kept: Vec<usize> =
        (0..strategy.subtasks.len()).filter(|&i| !execution.done(&strategy.subtasks[i].id)).collect();
    let position = |i: usize| kept.iter().position(|&k| k == i);
    let mut subtasks = Vec::new();
    let mut running = Vec::new();
    for &i in &kept {
        let sub = &strategy.subtasks[i];
        let mut spec = SubtaskSpec {
            after: sub.after.iter().filter_map(|&a| position(a)).collect(),
            same_robot_as: sub.same_robot_as.iter().filter_map(|&a| position(a)).collect(),
            ..sub.clone()
        };
        if let Some(started) = execution.started.get(&sub.id) {
            // Running: it ends no earlier than now, and later when late.
            spec.duration = (sub.duration + started.delay).max(now - started.start + step);
            running.push(FixedRun {
                subtask: sub.id.clone(),
                robot: started.robot.clone(),
                start: started.start,
            });
        }
        subtasks.push(spec);
    }
    (StrategySpec { id: strategy.id.clone(), subtasks }, running)
}

/// The robot a subtask must use because a `same robot as` partner is done.
fn tied_robot(id: &str, strategy: Option<&StrategySpec>, execution: &Execution) -> Option<String> {
    let strategy = strategy?;
    let sub = strategy.subtasks.iter().find(|s| s.id == id)?;
    let partners = sub.same_robot_as.iter().copied().chain(
        strategy
            .subtasks
            .iter()
            .enumerate()
            .filter(|(_, s)| s.same_robot_as.iter().any(|&k| strategy.subtasks[k].id == id))
            .map(|(j, _)| j),
    );
    for j in partners {
        if let Some(done) = execution.started.get(&strategy.subtasks[j].id)
            && done.end.is_some()
        {
            return Some(done.robot.clone());
        }
    }
    None
}

/// Lets only the robots `allowed` picks do subtask `id`.
fn restrict(instance: &mut Instance, id: &str, allowed: &dyn Fn(&str) -> bool) {
    let Some(sub) = instance
        .tasks
        .iter_mut()
        .flat_map(|t| t.strategies.iter_mut().flat_map(|s| s.subtasks.iter_mut()))
        .find(|s| s.id == id)
    else {
        return;
    };
    // A second restriction narrows the first: only robots with the
    // restricted skill qualify.
    let had = sub.skill.clone();
    let own = format!("{had}#{id}");
    sub.skill = own.clone();
    for robot in &mut instance.robots {
        if robot.skills.contains(&had) && allowed(&robot.id) {
            robot.skills.push(own.clone());
        }
    }
}

/// The skill as grounded, without any restriction suffix
/// (`suppression_uav/spray_water#...` is `suppression_uav/spray_water`).
pub fn base_skill(skill: &str) -> &str {
    skill.split('#').next().unwrap_or(skill)
}

/// The skill as the world knows it: without the robot type and any
/// restriction suffix (`suppression_uav/spray_water#..` is `spray_water`).
pub fn world_skill(skill: &str) -> &str {
    let skill = base_skill(skill);
    skill.rsplit('/').next().unwrap_or(skill)
}

/// Drops the strategies no robot left can carry out (a subtask no robot has
/// the skill for, or a same-robot group no one robot covers), then the tasks
/// left without any, renumbering the task relations. Says why for each task
/// dropped (by id, then why): one task that cannot be done does not stop
/// the others.
pub fn prune_unplannable(instance: &mut Instance) -> Vec<(String, String)> {
    let robots = &instance.robots;
    let can = |skills: &[&str]| robots.iter().any(|r| skills.iter().all(|s| r.skills.iter().any(|k| k == s)));
    let mut why = Vec::new();
    let mut keep = Vec::new();
    for task in &mut instance.tasks {
        let mut missing = Vec::new();
        task.strategies.retain(|strategy| {
            let subs = &strategy.subtasks;
            let mut ok = true;
            for (i, sub) in subs.iter().enumerate() {
                // The subtask with every subtask it must share a robot with.
                let mut group: Vec<&str> = vec![sub.skill.as_str()];
                for (j, other) in subs.iter().enumerate() {
                    if sub.same_robot_as.contains(&j) || other.same_robot_as.contains(&i) {
                        group.push(other.skill.as_str());
                    }
                }
                if !can(&group) {
                    missing.push(world_skill(&sub.skill).to_string());
                    ok = false;
                }
            }
            ok
        });
        if task.strategies.is_empty() {
            missing.sort();
            missing.dedup();
            why.push((task.id.clone(), format!("no robot left can do {}", missing.join(", "))));
        }
        keep.push(!task.strategies.is_empty());
    }
    if keep.iter().all(|k| *k) {
        return why;
    }
    let mut index = Vec::new();
    let mut next = 0;
    for &k in &keep {
        index.push(k.then_some(next));
        next += usize::from(k);
    }
    let mut t = 0;
    instance.tasks.retain(|_| {
        t += 1;
        keep[t - 1]
    });
    instance.task_precedences = instance
        .task_precedences
        .iter()
        .filter_map(|p| {
            let (before, after) = (index[p.before]?, index[p.after]?);
            Some(crate::schedule::problem::PrecedenceSpec { before, after, ..p.clone() })
        })
        .collect();
    instance.task_exclusions =
        instance.task_exclusions.iter().filter_map(|&[a, b]| Some([index[a]?, index[b]?])).collect();
    why
}
