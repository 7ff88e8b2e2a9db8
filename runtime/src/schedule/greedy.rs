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
#[derive(Debug, Default, PartialEq)]
pub struct Genome {
    /// Global strategy index per task.
    pub choice: Vec<usize>,
    /// Lower is placed first among ready subtasks.
    pub priority: Vec<f64>,
    /// Preferred robot per subtask (`NONE`: the one that can start it first).
    pub robot: Vec<usize>,
}

// By hand, so that `clone_from` reuses the vectors (the local search
// copies a genome on every move).
impl Clone for Genome {
    fn clone(&self) -> Genome {
        Genome { choice: self.choice.clone(), priority: self.priority.clone(), robot: self.robot.clone() }
    }

    fn clone_from(&mut self, source: &Genome) {
        self.choice.clone_from(&source.choice);
        self.priority.clone_from(&source.priority);
        self.robot.clone_from(&source.robot);
    }
}

/// Decodes a genome. Tasks keep their fixed strategy when they have one.
pub fn decode(problem: &Problem, genome: &Genome) -> Partial {
    let mut decoder = Decoder::new(problem);
    decoder.decode(problem, genome, &[], |_| false);
    decoder.partial
}

/// One placement of a decode: what the decoder chose at that step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    pub subtask: usize,
    pub robot: usize,
    pub position: usize,
    pub start: f64,
}

/// Decodes genome after genome, keeping its buffers: the last decode's
/// schedule and its placements in order (fixed subtasks not counted), so
/// that a later decode of a similar genome can start from a shared prefix.
pub struct Decoder {
    /// The empty schedule: only the fixed subtasks placed.
    root: Partial,
    pub partial: Partial,
    pub trace: Vec<Placement>,
    heap: BinaryHeap<Ready>,
    /// Subtasks waiting for a task to place one (see [`Decoder::decode`]).
    parked: Vec<Vec<usize>>,
}

impl Decoder {
    pub fn new(problem: &Problem) -> Decoder {
        let root = Partial::new(problem);
        Decoder {
            partial: root.clone(),
            root,
            trace: Vec::with_capacity(problem.subtasks.len()),
            heap: BinaryHeap::with_capacity(problem.subtasks.len()),
            parked: vec![Vec::new(); problem.tasks.len()],
        }
    }

    /// Decodes `genome` into `self.partial` and `self.trace`, taking the
    /// first placements from `prefix` (which must be what decoding `genome`
    /// places first, see [`TraceIndex::shared_prefix`]) and stopping early
    /// once `give_up` holds for the partial schedule. True when it decoded
    /// the whole genome.
    ///
    /// The ready subtasks wait in a heap by priority; one whose task is held
    /// back by another task (a predecessor not started or not done, an
    /// excluded task under way) is parked with that task and comes back when
    /// it places a subtask, the only thing that can free it. So each step
    /// costs a heap operation, not a scan of all tasks, and the choice is the
    /// same: the ready subtask of least priority (then index) that may start.
    pub fn decode(
        &mut self,
        problem: &Problem,
        genome: &Genome,
        prefix: &[Placement],
        mut give_up: impl FnMut(&Partial) -> bool,
    ) -> bool {
        let Decoder { root, partial, trace, heap, parked } = self;
        partial.reset_to(root);
        for step in prefix {
            partial.insert(problem, step.subtask, step.robot, step.position, step.start);
        }
        trace.clear();
        trace.extend_from_slice(prefix);
        heap.clear();
        parked.iter_mut().for_each(Vec::clear);
        let ready = |partial: &Partial, j: usize| {
            !partial.is_placed(j) && problem.subtasks[j].after.iter().all(|&a| partial.is_placed(a))
        };
        for t in 0..problem.tasks.len() {
            let s = partial.strategy[t].unwrap_or(genome.choice[t]);
            for j in problem.strategies[s].subtasks.clone() {
                if ready(partial, j) {
                    heap.push(Ready { priority: genome.priority[j], subtask: j });
                }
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
            let (start, robot, position) = best_insertion(problem, partial, j, genome.robot[j], release);
            partial.insert(problem, j, robot, position, start);
            trace.push(Placement { subtask: j, robot, position, start });
            if give_up(partial) {
                return false;
            }
            for &k in &problem.subtasks[j].successors {
                if ready(partial, k) {
                    heap.push(Ready { priority: genome.priority[k], subtask: k });
                }
            }
            for k in parked[t].drain(..) {
                heap.push(Ready { priority: genome.priority[k], subtask: k });
            }
        }
        true
    }
}

/// Where the decoder puts subtask `j`: on the `preferred` robot if it may
/// do it now, else on the robot that can start it first (the first of
/// equals); with the start and the place in that robot's plan.
fn best_insertion(
    problem: &Problem,
    partial: &Partial,
    j: usize,
    preferred: usize,
    release: f64,
) -> (f64, usize, usize) {
    let robots = partial.robots_for(problem, j);
    if preferred != NONE && robots.binary_search(&preferred).is_ok() {
        let (start, position) = partial.earliest_insertion(problem, j, preferred, release);
        return (start, preferred, position);
    }
    let mut chosen = (f64::INFINITY, NONE, 0);
    for &r in robots {
        let (start, position) = partial.earliest_insertion(problem, j, r, release);
        if start < chosen.0 - 1e-12 {
            chosen = (start, r, position);
            if start <= release + 1e-12 {
                // No robot starts it before its release.
                break;
            }
        }
    }
    chosen
}

/// A finished decode of a genome, indexed to tell how much of it the
/// decode of a changed genome shares.
#[derive(Clone, Debug)]
pub struct TraceIndex {
    /// The priority of each step's subtask.
    popped: Vec<f64>,
    /// The greatest of `popped` in each block of `BLOCK` steps.
    block_most: Vec<f64>,
    /// After how many steps each subtask is placed: 0 for fixed ones,
    /// `NONE` for those the decode does not place.
    placed_by: Vec<usize>,
    /// The same for each task's first and last placed subtask.
    first_by: Vec<usize>,
    last_by: Vec<usize>,
}

const BLOCK: usize = 8;

impl TraceIndex {
    /// Indexes `trace`, the finished decode of `genome`.
    pub fn new(problem: &Problem, genome: &Genome, trace: &[Placement]) -> TraceIndex {
        let mut index = TraceIndex {
            popped: Vec::new(),
            block_most: Vec::new(),
            placed_by: Vec::new(),
            first_by: Vec::new(),
            last_by: Vec::new(),
        };
        index.reindex(problem, genome, trace);
        index
    }

    /// Indexes another decode instead, reusing the buffers.
    pub fn reindex(&mut self, problem: &Problem, genome: &Genome, trace: &[Placement]) {
        let TraceIndex { popped, block_most, placed_by, first_by, last_by } = self;
        placed_by.clear();
        placed_by.resize(problem.subtasks.len(), NONE);
        first_by.clear();
        first_by.resize(problem.tasks.len(), NONE);
        last_by.clear();
        last_by.resize(problem.tasks.len(), NONE);
        for fixed in &problem.fixed {
            placed_by[fixed.subtask] = 0;
            let t = problem.subtasks[fixed.subtask].task;
            (first_by[t], last_by[t]) = (0, 0);
        }
        popped.clear();
        for (i, step) in trace.iter().enumerate() {
            let t = problem.subtasks[step.subtask].task;
            placed_by[step.subtask] = i + 1;
            first_by[t] = first_by[t].min(i + 1);
            last_by[t] = i + 1;
            popped.push(genome.priority[step.subtask]);
        }
        block_most.clear();
        block_most.extend(popped.chunks(BLOCK).map(|b| b.iter().copied().fold(f64::NEG_INFINITY, f64::max)));
    }

    /// How many of the first placements of the indexed decode of `old`
    /// decoding `new` makes too. It is the step at which a subtask whose
    /// priority, preferred robot or strategy changed is placed, or could be
    /// placed first. Until then the two decodes meet the same states and the
    /// same candidates, so they choose alike. Conservative: the decodes may
    /// agree for longer.
    pub fn shared_prefix(&self, problem: &Problem, old: &Genome, new: &Genome) -> usize {
        let mut shared = self.popped.len();
        let placed_at = |j: usize| self.placed_by[j].wrapping_sub(1);
        for t in 0..problem.tasks.len() {
            let (was, is) = (old.choice[t], new.choice[t]);
            if was == is {
                continue;
            }
            for j in problem.strategies[was].subtasks.clone() {
                shared = shared.min(placed_at(j));
            }
            for j in problem.strategies[is].subtasks.clone() {
                shared = shared.min(self.offered(problem, new, j));
            }
        }
        for j in 0..problem.subtasks.len() {
            if old.priority[j] == new.priority[j] && old.robot[j] == new.robot[j] {
                continue;
            }
            shared = shared.min(placed_at(j));
            // A subtask is a candidate if its strategy is chosen, or if the
            // indexed decode placed it (a task started by fixed work keeps
            // its own strategy); fixed subtasks never are.
            let sub = &problem.subtasks[j];
            let fixed = self.placed_by[j] == 0;
            let candidate =
                !fixed && (new.choice[sub.task] == sub.strategy || placed_at(j) < self.popped.len());
            if old.priority[j] != new.priority[j] && candidate {
                shared = shared.min(self.offered(problem, new, j));
            }
        }
        shared
    }

    /// The first step at which `j`, under `new`, could be chosen before the
    /// subtask the indexed decode chose: once what it waits for is placed,
    /// at a step whose choice has a priority no better than its own.
    fn offered(&self, problem: &Problem, new: &Genome, j: usize) -> usize {
        let sub = &problem.subtasks[j];
        let task = &problem.tasks[sub.task];
        // Each wait is a placement of the shared prefix; `NONE` (never, in
        // the indexed decode) means only after some other change.
        let ready = sub
            .after
            .iter()
            .map(|&a| self.placed_by[a])
            .chain(task.start_after_start.iter().map(|&p| self.first_by[p]))
            .chain(task.start_after_end.iter().map(|&p| self.last_by[p]))
            .fold(0, usize::max);
        let priority = new.priority[j];
        let mut i = ready;
        while i < self.popped.len() {
            if i.is_multiple_of(BLOCK) && self.block_most[i / BLOCK] < priority {
                i += BLOCK;
                continue;
            }
            if self.popped[i] >= priority {
                return i;
            }
            i += 1;
        }
        self.popped.len()
    }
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
