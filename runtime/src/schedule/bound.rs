//! Lower bounds on the makespan of every completion of a partial schedule
//! (whose remaining subtasks start no earlier than its latest start):
//! - critical path: through `after` (with the travel between two subtasks
//!   that share a robot) and task precedences, with minimum durations over
//!   the strategies not yet chosen and the earliest any capable robot can
//!   reach each subtask; an excluded pair adds one task's shortest critical
//!   path after the other's earliest finish, in the better order;
//! - workload: per skill, the remaining work (duration plus the shortest
//!   travel into the subtask) spread as evenly as possible over the robots
//!   with that skill, from when each is free (or, if that is before the
//!   latest start, from the latest start less the longest travel into its
//!   next subtask, which it may make while waiting).
//!
//! The paper's bound (sum of minimum remaining durations) is the workload
//! bound without travel and with all robots in one pool; both of these are
//! at least as tight.

use super::partial::Partial;
use super::problem::Problem;

/// Precomputed per problem: the least travel into each subtask, per robot.
#[derive(Clone, Debug)]
pub struct Bounds {
    /// `min_in[j * robots + r]`: robot r's shortest travel into subtask j from
    /// any place it could come from (its start, or a subtask of another
    /// strategy that is not an alternative of j's).
    min_in: Vec<f64>,
    robots: usize,
    /// Robots with each skill.
    skill_robots: Vec<Vec<usize>>,
    /// `gap[j]`: per `after` edge of j (same order), the least travel between
    /// the two when they share a robot, else 0.
    gap: Vec<Vec<f64>>,
    /// Least critical path of each task over its strategies.
    task_length: Vec<f64>,
}

impl Bounds {
    pub fn new(problem: &Problem) -> Bounds {
        let nr = problem.robots.len();
        let n = problem.subtasks.len();
        let mut min_in = vec![f64::INFINITY; n * nr];
        for j in 0..n {
            let sub = &problem.subtasks[j];
            for &r in &sub.capable {
                let mut m = problem.travel_time(r, None, j);
                for (i, other) in problem.subtasks.iter().enumerate() {
                    let alternative = other.task == sub.task && other.strategy != sub.strategy;
                    if i != j && !alternative && other.capable.contains(&r) {
                        m = m.min(problem.travel_time(r, Some(i), j));
                    }
                }
                min_in[j * nr + r] = m;
            }
        }
        let skill_robots = (0..problem.skills.len())
            .map(|s| (0..nr).filter(|&r| problem.robot_skills[r][s]).collect())
            .collect();
        let gap: Vec<Vec<f64>> = problem
            .subtasks
            .iter()
            .enumerate()
            .map(|(j, sub)| {
                sub.after
                    .iter()
                    .map(|&a| {
                        if problem.subtasks[a].group != sub.group {
                            return 0.0;
                        }
                        sub.capable
                            .iter()
                            .map(|&r| problem.travel_time(r, Some(a), j))
                            .fold(f64::INFINITY, f64::min)
                    })
                    .map(|g| if g.is_finite() { g } else { 0.0 })
                    .collect()
            })
            .collect();
        let task_length = problem
            .tasks
            .iter()
            .map(|task| {
                task.strategies
                    .clone()
                    .map(|s| {
                        let mut finish = vec![0.0f64; problem.subtasks.len()];
                        let mut length = 0.0f64;
                        for &j in &problem.strategies[s].topological {
                            let sub = &problem.subtasks[j];
                            let start = sub
                                .after
                                .iter()
                                .zip(&gap[j])
                                .map(|(&a, g)| finish[a] + g)
                                .fold(0.0, f64::max);
                            finish[j] = start + sub.duration;
                            length = length.max(finish[j]);
                        }
                        length
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        Bounds { min_in, robots: nr, skill_robots, gap, task_length }
    }

    /// The least time robot-side work subtask `j` costs any capable robot.
    fn least_cost(&self, problem: &Problem, j: usize) -> f64 {
        let sub = &problem.subtasks[j];
        let travel =
            sub.capable.iter().map(|&r| self.min_in[j * self.robots + r]).fold(f64::INFINITY, f64::min);
        sub.duration + if travel.is_finite() { travel } else { 0.0 }
    }

    /// The larger of the critical-path and workload bounds of `partial`.
    pub fn lower_bound(&self, problem: &Problem, partial: &Partial) -> f64 {
        self.critical_path(problem, partial).max(self.workload(problem, partial))
    }

    /// Robot r's least time on subtask j: its duration and shortest way in.
    pub fn cost_on(&self, problem: &Problem, j: usize, r: usize) -> f64 {
        let travel = self.min_in[j * self.robots + r];
        problem.subtasks[j].duration + if travel.is_finite() { travel } else { 0.0 }
    }

    /// The earliest finish of each strategy (global index) were it chosen,
    /// in the empty schedule.
    pub fn strategy_finish_at_root(&self, problem: &Problem) -> Vec<f64> {
        let mut finish = vec![0.0; problem.strategies.len()];
        self.forward(problem, &Partial::new(problem), Some(&mut finish));
        finish
    }

    /// Earliest finish of every task, forward through the task order.
    pub fn critical_path(&self, problem: &Problem, partial: &Partial) -> f64 {
        self.forward(problem, partial, None)
    }

    fn forward(
        &self,
        problem: &Problem,
        partial: &Partial,
        mut strategy_finish: Option<&mut Vec<f64>>,
    ) -> f64 {
        let nt = problem.tasks.len();
        let mut est = vec![0.0f64; nt];
        let mut eft = vec![0.0f64; nt];
        let mut finish = vec![0.0f64; problem.subtasks.len()];
        let mut bound = partial.makespan;
        let reach = |j: usize| -> f64 {
            let robots = partial.robots_for(problem, j);
            robots
                .iter()
                .map(|&r| partial.earliest_start(problem, j, r, partial.last_start))
                .fold(f64::INFINITY, f64::min)
        };
        for &t in &problem.task_order {
            let task = &problem.tasks[t];
            let mut release = partial.last_start;
            for &p in &task.start_after_start {
                release = release.max(est[p]);
            }
            for &p in &task.start_after_end {
                release = release.max(eft[p]);
            }
            let started = partial.strategy[t];
            est[t] = if started.is_some() { partial.task_start[t] } else { release };
            let strategies = match started {
                Some(s) => s..s + 1,
                None => task.strategies.clone(),
            };
            let mut best = f64::INFINITY;
            for s in strategies {
                let mut end = partial.task_end[t].max(0.0);
                for &j in &problem.strategies[s].topological {
                    if partial.is_placed(j) {
                        finish[j] = partial.start[j] + problem.subtasks[j].duration;
                        continue;
                    }
                    let mut start = release.max(reach(j));
                    for (&a, g) in problem.subtasks[j].after.iter().zip(&self.gap[j]) {
                        start = start.max(finish[a] + g);
                    }
                    finish[j] = start + problem.subtasks[j].duration;
                    end = end.max(finish[j]);
                }
                best = best.min(end);
                if let Some(out) = strategy_finish.as_deref_mut() {
                    out[s] = end;
                }
            }
            eft[t] = best;
            bound = bound.max(best);
        }
        // Excluded pairs run one after the other: the second task's shortest
        // critical path follows the first's earliest finish.
        for &(a, b) in &problem.exclusions {
            let after_a = eft[a] + self.task_length[b];
            let after_b = eft[b] + self.task_length[a];
            let pair = match (partial.strategy[a].is_some(), partial.strategy[b].is_some()) {
                (false, false) => after_a.min(after_b),
                (true, false) => after_a,
                (false, true) => after_b,
                (true, true) => 0.0,
            };
            bound = bound.max(pair);
        }
        bound
    }

    /// Remaining work per skill, levelled over the robots with that skill.
    pub fn workload(&self, problem: &Problem, partial: &Partial) -> f64 {
        let ns = problem.skills.len();
        let mut work = vec![0.0f64; ns];
        let mut total = 0.0;
        let mut per_strategy = vec![0.0f64; ns];
        for (t, task) in problem.tasks.iter().enumerate() {
            match partial.strategy[t] {
                Some(s) => {
                    for j in problem.strategies[s].subtasks.clone() {
                        if !partial.is_placed(j) {
                            let c = self.least_cost(problem, j);
                            work[problem.subtasks[j].skill] += c;
                            total += c;
                        }
                    }
                }
                None => {
                    let mut least = vec![f64::INFINITY; ns];
                    let mut least_total = f64::INFINITY;
                    for s in task.strategies.clone() {
                        per_strategy.iter_mut().for_each(|w| *w = 0.0);
                        let mut sum = 0.0;
                        for j in problem.strategies[s].subtasks.clone() {
                            let c = self.least_cost(problem, j);
                            per_strategy[problem.subtasks[j].skill] += c;
                            sum += c;
                        }
                        for k in 0..ns {
                            least[k] = least[k].min(per_strategy[k]);
                        }
                        least_total = least_total.min(sum);
                    }
                    for k in 0..ns {
                        work[k] += least[k];
                    }
                    total += least_total;
                }
            }
        }
        // The remaining subtasks start at `last_start` or later, but a robot
        // free before then may already be on its way to its next one: the
        // travel into its first remaining subtask (at most the longest from
        // where it is to any it could still do) can fall before `last_start`.
        // So its work, travel included, counts from no later than
        // `last_start` less that longest travel (and never before it is free).
        let mut reach = vec![0.0f64; problem.robots.len()];
        for (t, task) in problem.tasks.iter().enumerate() {
            let strategies = match partial.strategy[t] {
                Some(s) => s..s + 1,
                None => task.strategies.clone(),
            };
            let left = strategies.flat_map(|s| problem.strategies[s].subtasks.clone());
            for j in left.filter(|&j| !partial.is_placed(j)) {
                for &r in &problem.subtasks[j].capable {
                    reach[r] = reach[r].max(problem.travel_time(r, partial.robot_last[r], j));
                }
            }
        }
        let free: Vec<f64> = partial
            .robot_free
            .iter()
            .zip(&reach)
            .map(|(&f, &travel)| f.max(partial.last_start - travel))
            .collect();
        let mut bound = partial.makespan;
        let all: Vec<usize> = (0..problem.robots.len()).collect();
        bound = bound.max(level(&all, &free, total));
        for (k, robots) in self.skill_robots.iter().enumerate() {
            if work[k] > 0.0 {
                bound = bound.max(level(robots, &free, work[k]));
            }
        }
        bound
    }
}

/// The least level L with `sum over robots of max(0, L - free[r]) >= work`.
fn level(robots: &[usize], free: &[f64], work: f64) -> f64 {
    if robots.is_empty() || work <= 0.0 {
        return 0.0;
    }
    let mut times: Vec<f64> = robots.iter().map(|&r| free[r]).collect();
    times.sort_by(f64::total_cmp);
    let mut sum = 0.0;
    for (i, &t) in times.iter().enumerate() {
        sum += t;
        let level = (work + sum) / (i + 1) as f64;
        if i + 1 == times.len() || level <= times[i + 1] {
            return level;
        }
    }
    0.0
}
