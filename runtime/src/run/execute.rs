//! Carrying a plan out: each robot's queue of planned subtasks, when a
//! subtask may start (its strategy's `after` subtasks done, the tasks it
//! must follow started, the tasks the plan puts before it in an exclusion
//! finished), the commands that move a robot to its next subtask and start
//! it there, and what started and ended when.
//!
//! Execution follows the plan's order, not its clock: a subtask starts as
//! soon as its robot is there and it is released. Every wait points at
//! something the plan puts earlier, so a valid plan cannot deadlock.

use std::collections::{BTreeMap, BTreeSet, VecDeque};

use super::world::{Command, CommandKind};
use crate::schedule::problem::SubtaskSpec;

/// How close counts as "there", metres.
pub const ARRIVED_M: f64 = 0.05;

/// A robot of the run.
#[derive(Clone, Debug)]
pub struct RobotRun {
    pub id: String,
    pub alive: bool,
    pub pose: [f64; 2],
    /// The subtask it is doing.
    pub running: Option<String>,
    /// Where it was last sent, and for which subtask.
    pub heading: Option<(String, [f64; 2])>,
    pub queue: VecDeque<String>,
}

/// A subtask of the current plan, with what it waits for.
#[derive(Clone, Debug)]
pub struct Planned {
    /// The task instance (`extinguish(fire_a)`).
    pub task: String,
    pub spec: SubtaskSpec,
    /// The skill as the world knows it (without the robot type).
    pub skill: String,
    pub after: Vec<String>,
    /// Tasks that must have started.
    pub wait_started: Vec<String>,
    /// Tasks that must be finished (exclusions the plan orders first, or
    /// that were under way when it was made).
    pub wait_done: Vec<String>,
    /// Tasks that must not be under way when this one's first subtask
    /// starts (every exclusion partner): the guard behind the plan.
    pub excluded: Vec<String>,
}

/// A subtask that started, and perhaps ended.
#[derive(Clone, Debug)]
pub struct Started {
    pub task: String,
    pub robot: String,
    pub spec: SubtaskSpec,
    pub start: f64,
    pub end: Option<f64>,
    /// Seconds behind, as the world last said.
    pub delay: f64,
    pub late_reported: bool,
}

/// The execution state shared by dispatch and re-planning.
#[derive(Clone, Debug, Default)]
pub struct Execution {
    pub robots: Vec<RobotRun>,
    pub planned: BTreeMap<String, Planned>,
    pub started: BTreeMap<String, Started>,
    /// The name each subtask was started with in the world, to its id.
    pub names: BTreeMap<String, String>,
}

/// The world name of a subtask: `skill:id`.
pub fn world_name(skill: &str, id: &str) -> String {
    format!("{skill}:{id}")
}

impl Execution {
    pub fn robot(&self, id: &str) -> Option<&RobotRun> {
        self.robots.iter().find(|r| r.id == id)
    }

    pub fn robot_mut(&mut self, id: &str) -> Option<&mut RobotRun> {
        self.robots.iter_mut().find(|r| r.id == id)
    }

    pub fn done(&self, id: &str) -> bool {
        self.started.get(id).is_some_and(|s| s.end.is_some())
    }

    /// The next commands: for each idle robot, go to its next subtask, or
    /// start it when there and released. `task_started`/`task_done` answer
    /// for task instances. Starts are recorded at `now`.
    pub fn dispatch(
        &mut self,
        now: f64,
        task_started: &dyn Fn(&str) -> bool,
        task_done: &dyn Fn(&str) -> bool,
    ) -> (Vec<Command>, Vec<String>) {
        let mut commands = Vec::new();
        let mut starts = Vec::new();
        let done: BTreeSet<String> =
            self.started.iter().filter(|(_, s)| s.end.is_some()).map(|(id, _)| id.clone()).collect();
        let mut newly: BTreeSet<String> = BTreeSet::new();
        for r in 0..self.robots.len() {
            let robot = &self.robots[r];
            if !robot.alive || robot.running.is_some() {
                continue;
            }
            let Some(next) = robot.queue.front().cloned() else { continue };
            let Some(planned) = self.planned.get(&next) else {
                self.robots[r].queue.pop_front();
                continue;
            };
            let here = distance(robot.pose, planned.spec.location) <= ARRIVED_M;
            let own_started = task_started(&planned.task) || newly.contains(&planned.task);
            let partner_running = |t: &String| (task_started(t) || newly.contains(t)) && !task_done(t);
            let released = planned.after.iter().all(|a| done.contains(a))
                && planned.wait_started.iter().all(|t| task_started(t) || newly.contains(t))
                && planned.wait_done.iter().all(|t| task_done(t))
                && (own_started || !planned.excluded.iter().any(partner_running));
            let robot_id = robot.id.clone();
            if here && released {
                let name = world_name(&planned.skill, &next);
                commands.push(Command { robot: robot_id.clone(), kind: CommandKind::Start(name.clone()) });
                self.names.insert(name, next.clone());
                newly.insert(planned.task.clone());
                self.started.insert(
                    next.clone(),
                    Started {
                        task: planned.task.clone(),
                        robot: robot_id,
                        spec: planned.spec.clone(),
                        start: now,
                        end: None,
                        delay: 0.0,
                        late_reported: false,
                    },
                );
                let robot = &mut self.robots[r];
                robot.queue.pop_front();
                robot.running = Some(next.clone());
                robot.heading = None;
                starts.push(next);
            } else if !here && robot.heading.as_ref().is_none_or(|(id, _)| *id != next) {
                // Go there now, even if it must wait: travel overlaps the wait.
                let to = planned.spec.location;
                commands.push(Command { robot: robot_id, kind: CommandKind::MoveTo(to) });
                self.robots[r].heading = Some((next, to));
            }
        }
        (commands, starts)
    }
}

pub fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}
