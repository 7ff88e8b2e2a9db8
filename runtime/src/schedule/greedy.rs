//! List scheduling: a [`Genome`] (strategy per task, a priority per subtask,
//! optionally a preferred robot per subtask) decoded into a plan by placing,
//! again and again, the ready subtask of best priority on the robot that can
//! start it first. Priority rules for the first genomes, and the seeded
//! random numbers every heuristic uses.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::local::makespan;
use super::partial::{NONE, Partial};
use super::problem::Problem;

/// SplitMix64: small, fast, and the same sequence for the same seed everywhere.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x9E37_79B9_7F4A_7C15)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// What the list scheduler decodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Genome {
    /// Global strategy index per task.
    pub choice: Vec<usize>,
    /// Lower is placed first among ready subtasks.
    pub priority: Vec<f64>,
    /// Preferred robot per subtask (`NONE`: the one that can start it first).
    pub robot: Vec<usize>,
}

/// Decodes a genome. Tasks keep their fixed strategy when they have one.
///
/// The ready subtasks wait in a heap by priority; one whose task is held
/// back by another task (a predecessor not started or not done, an excluded
/// task under way) is parked with that task and comes back when it places a
/// subtask. So each step costs a heap operation, not a scan of all tasks,
/// and the choice is the same: the ready subtask of least priority (then
/// index).
pub fn decode(problem: &Problem, genome: &Genome) -> Partial {
    let mut partial = Partial::new(problem);
    let mut heap: BinaryHeap<Ready> = BinaryHeap::new();
    let mut parked: Vec<Vec<usize>> = vec![Vec::new(); problem.tasks.len()];
    let push_ready = |heap: &mut BinaryHeap<Ready>, partial: &Partial, j: usize| {
        let waiting = problem.subtasks[j].after.iter().any(|&a| !partial.is_placed(a));
        if !partial.is_placed(j) && !waiting {
            heap.push(Ready { priority: genome.priority[j], subtask: j });
        }
    };
    for t in 0..problem.tasks.len() {
        let s = partial.strategy[t].unwrap_or(genome.choice[t]);
        for j in problem.strategies[s].subtasks.clone() {
            push_ready(&mut heap, &partial, j);
        }
    }
    while let Some(Ready { subtask: j, .. }) = heap.pop() {
        if partial.is_placed(j) {
            continue;
        }
        let t = problem.subtasks[j].task;
        let release = match partial.task_release_or_blocker(problem, t) {
            Ok(release) => release,
            Err(blocker) => {
                parked[blocker].push(j);
                continue;
            }
        };
        let release = problem.subtasks[j]
            .after
            .iter()
            .fold(release, |r, &a| r.max(partial.start[a] + problem.subtasks[a].duration));
        let robots = partial.robots_for(problem, j);
        let preferred = genome.robot[j];
        let mut chosen = (f64::INFINITY, NONE, 0);
        for &r in robots {
            let (start, position) = partial.earliest_insertion(problem, j, r, release);
            if r == preferred {
                chosen = (start, r, position);
                break;
            }
            if start < chosen.0 - 1e-12 {
                chosen = (start, r, position);
            }
        }
        partial.insert(problem, j, chosen.1, chosen.2, chosen.0);
        for &k in &problem.subtasks[j].successors {
            push_ready(&mut heap, &partial, k);
        }
        for k in std::mem::take(&mut parked[t]) {
            heap.push(Ready { priority: genome.priority[k], subtask: k });
        }
    }
    partial
}

/// A ready subtask in the decoder's heap: least priority, then least index, first.
struct Ready {
    priority: f64,
    subtask: usize,
}

impl PartialEq for Ready {
    fn eq(&self, other: &Ready) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Ready {}
impl PartialOrd for Ready {
    fn partial_cmp(&self, other: &Ready) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Ready {
    fn cmp(&self, other: &Ready) -> Ordering {
        other.priority.total_cmp(&self.priority).then(other.subtask.cmp(&self.subtask))
    }
}

/// Static facts the priority rules use: the longest chain of durations from
/// each subtask to the end of its task and of every task after it.
pub fn tails(problem: &Problem) -> Vec<f64> {
    // Task tails: the shortest strategy's critical path plus the longest tail after.
    let nt = problem.tasks.len();
    let mut task_tail = vec![0.0f64; nt];
    let critical = |s: usize| -> Vec<f64> {
        let strategy = &problem.strategies[s];
        let mut tail = vec![0.0; problem.subtasks.len()];
        for &j in strategy.topological.iter().rev() {
            let sub = &problem.subtasks[j];
            let after = sub.successors.iter().map(|&k| tail[k]).fold(0.0, f64::max);
            tail[j] = sub.duration + after;
        }
        tail
    };
    let mut sub_tail = vec![0.0; problem.subtasks.len()];
    for &t in problem.task_order.iter().rev() {
        let after = problem.tasks[t].successors.iter().map(|&u| task_tail[u]).fold(0.0, f64::max);
        let mut shortest = f64::INFINITY;
        for s in problem.tasks[t].strategies.clone() {
            let tail = critical(s);
            let length = problem.strategies[s].roots.iter().map(|&j| tail[j]).fold(0.0, f64::max);
            shortest = shortest.min(length);
            for j in problem.strategies[s].subtasks.clone() {
                sub_tail[j] = tail[j] + after;
            }
        }
        task_tail[t] = shortest + after;
    }
    sub_tail
}

/// The strategy of each task with the least total work, fixed ones kept.
pub fn least_work_choice(problem: &Problem) -> Vec<usize> {
    let mut choice: Vec<usize> = problem
        .tasks
        .iter()
        .map(|task| {
            task.strategies
                .clone()
                .min_by(|&a, &b| work(problem, a).total_cmp(&work(problem, b)).then(a.cmp(&b)))
                .unwrap_or(task.strategies.start)
        })
        .collect();
    for fixed in &problem.fixed {
        let sub = &problem.subtasks[fixed.subtask];
        choice[sub.task] = sub.strategy;
    }
    choice
}

fn work(problem: &Problem, s: usize) -> f64 {
    problem.strategies[s].subtasks.clone().map(|j| problem.subtasks[j].duration).sum()
}

/// The genomes of the priority rules: longest tail first, task order first,
/// shortest first; each with the least-work strategies.
pub fn rule_genomes(problem: &Problem) -> Vec<Genome> {
    let n = problem.subtasks.len();
    let choice = least_work_choice(problem);
    let tail = tails(problem);
    let position: Vec<usize> = {
        let mut p = vec![0; problem.tasks.len()];
        for (i, &t) in problem.task_order.iter().enumerate() {
            p[t] = i;
        }
        p
    };
    let robot = vec![NONE; n];
    let longest_tail: Vec<f64> = tail.iter().map(|t| -t).collect();
    let task_first: Vec<f64> =
        (0..n).map(|j| position[problem.subtasks[j].task] as f64 * 1e6 - tail[j]).collect();
    let shortest: Vec<f64> = (0..n).map(|j| problem.subtasks[j].duration).collect();
    [longest_tail, task_first, shortest]
        .into_iter()
        .map(|priority| Genome { choice: choice.clone(), priority, robot: robot.clone() })
        .collect()
}

/// The best of the priority rules (the first of equals), with its plan:
/// the baseline every search starts from.
pub fn best_rule(problem: &Problem) -> (Genome, Partial) {
    let mut best: Option<(Genome, Partial)> = None;
    for genome in rule_genomes(problem) {
        let partial = decode(problem, &genome);
        if best.as_ref().is_none_or(|(_, b)| makespan(&partial) < makespan(b)) {
            best = Some((genome, partial));
        }
    }
    best.expect("there are priority rules")
}

/// A random genome: random strategies (fixed ones kept) and priorities drawn
/// around the longest-tail rule.
pub fn random_genome(problem: &Problem, rng: &mut Rng, tail: &[f64]) -> Genome {
    let mut choice: Vec<usize> =
        problem.tasks.iter().map(|task| task.strategies.start + rng.below(task.strategies.len())).collect();
    for fixed in &problem.fixed {
        let sub = &problem.subtasks[fixed.subtask];
        choice[sub.task] = sub.strategy;
    }
    let scale = tail.iter().fold(1.0f64, |a, &b| a.max(b));
    let priority = tail.iter().map(|&t| -t + rng.unit() * scale * 0.5).collect();
    Genome { choice, priority, robot: vec![NONE; problem.subtasks.len()] }
}
