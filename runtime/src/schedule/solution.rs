//! Plans and their `mrta-sched-solution/1` form: the chosen strategy of each
//! task and each robot's timed sequence of subtasks.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::partial::{NONE, Partial};
use super::problem::{Fixed, Problem};

/// A complete schedule in the solver's indices.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// Chosen strategy of each task, as an index into the task's strategies.
    pub strategies: Vec<usize>,
    /// Each robot's subtasks (global indices) with their starts, in execution order.
    pub robots: Vec<Vec<(usize, f64)>>,
    pub makespan: f64,
}

impl Plan {
    /// The plan of a complete partial schedule.
    pub fn from_partial(problem: &Problem, partial: &Partial) -> Plan {
        let strategies = (0..problem.tasks.len())
            .map(|t| partial.strategy[t].map_or(0, |s| s - problem.tasks[t].strategies.start))
            .collect();
        let robots = partial
            .robot_plan
            .iter()
            .map(|plan| plan.iter().map(|&j| (j, partial.start[j])).collect())
            .collect();
        Plan { strategies, robots, makespan: partial.makespan }
    }

    /// The plan an `mrta-sched-solution/1` document of `problem` holds, or
    /// what in it does not fit `problem` (check it with `validate` first:
    /// this only maps ids to indices).
    pub fn from_solution_file(problem: &Problem, file: &SolutionFile) -> Result<Plan, String> {
        let subtask_index: BTreeMap<&str, usize> =
            problem.subtasks.iter().enumerate().map(|(j, s)| (s.id.as_str(), j)).collect();
        if file.strategies.len() != problem.tasks.len() {
            return Err(format!("{} strategies for {} tasks", file.strategies.len(), problem.tasks.len()));
        }
        let mut robots = vec![Vec::new(); problem.robots.len()];
        let mut makespan: f64 = 0.0;
        for schedule in &file.robots {
            let list = robots.get_mut(schedule.robot).ok_or(format!("no robot {}", schedule.robot))?;
            for entry in &schedule.schedule {
                let &j = subtask_index
                    .get(entry.subtask.as_str())
                    .ok_or(format!("no subtask {}", entry.subtask))?;
                list.push((j, entry.start));
                makespan = makespan.max(entry.start + problem.subtasks[j].duration);
            }
        }
        Ok(Plan { strategies: file.strategies.clone(), robots, makespan })
    }

    /// What this plan has under way or done at `now` (started by then): what
    /// a re-plan at `now` keeps fixed.
    pub fn started_by(&self, now: f64) -> Vec<Fixed> {
        let robots = self.robots.iter().enumerate();
        robots
            .flat_map(|(robot, list)| {
                list.iter().filter(|&&(_, start)| start <= now).map(move |&(subtask, start)| Fixed {
                    subtask,
                    robot,
                    start,
                })
            })
            .collect()
    }

    /// This plan, a schedule of `previous`, in `problem`'s indices (matched
    /// by id): per robot of the plan, that robot in `problem` (`NONE` when it
    /// is gone) and its subtasks that `problem` still has, with their starts.
    pub fn carried_over(&self, problem: &Problem, previous: &Problem) -> Vec<(usize, Vec<(usize, f64)>)> {
        let subtask_index: BTreeMap<&str, usize> =
            problem.subtasks.iter().enumerate().map(|(j, s)| (s.id.as_str(), j)).collect();
        let robot_index: BTreeMap<&str, usize> =
            problem.robots.iter().enumerate().map(|(r, robot)| (robot.id.as_str(), r)).collect();
        self.robots
            .iter()
            .enumerate()
            .map(|(old_robot, list)| {
                let r = robot_index.get(previous.robots[old_robot].id.as_str()).copied().unwrap_or(NONE);
                let kept = list
                    .iter()
                    .filter_map(|&(old, start)| {
                        subtask_index.get(previous.subtasks[old].id.as_str()).map(|&j| (j, start))
                    })
                    .collect();
                (r, kept)
            })
            .collect()
    }
}

/// How far the search got.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum Status {
    /// The makespan meets the proven lower bound.
    Optimal,
    /// A schedule, not proven optimal when the time ran out.
    Feasible,
}

/// An `mrta-sched-solution/1` document.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SolutionFile {
    #[serde(default)]
    pub format: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub status: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub makespan: Option<f64>,
    #[serde(default)]
    pub bound: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_time_s: Option<f64>,
    pub strategies: Vec<usize>,
    pub robots: Vec<RobotSchedule>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RobotSchedule {
    pub robot: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot_id: Option<String>,
    pub schedule: Vec<Entry>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Entry {
    pub subtask: String,
    pub start: f64,
    pub end: f64,
}

impl SolutionFile {
    /// The document for a plan, with the search's bound, status and time.
    pub fn new(problem: &Problem, plan: &Plan, bound: f64, status: Status, wall_time_s: f64) -> SolutionFile {
        let robots = plan
            .robots
            .iter()
            .enumerate()
            .map(|(r, list)| RobotSchedule {
                robot: r,
                robot_id: Some(problem.robots[r].id.clone()),
                schedule: list
                    .iter()
                    .map(|&(j, start)| Entry {
                        subtask: problem.subtasks[j].id.clone(),
                        start,
                        end: start + problem.subtasks[j].duration,
                    })
                    .collect(),
            })
            .collect();
        SolutionFile {
            format: Some("mrta-sched-solution/1".into()),
            instance: Some(problem.name.clone()),
            solver: Some(format!("dexter-runtime {}", env!("CARGO_PKG_VERSION"))),
            status: Some(match status {
                Status::Optimal => "OPTIMAL".into(),
                Status::Feasible => "FEASIBLE".into(),
            }),
            makespan: Some(plan.makespan),
            bound: Some(bound),
            wall_time_s: Some(wall_time_s),
            strategies: plan.strategies.clone(),
            robots,
        }
    }
}
