//! The anytime solver. Priority rules and the previous plan (when re-planning)
//! give the first incumbent; large-neighbourhood search over genomes
//! improves it, and a tabu search over robot sequences (`sequence`) takes
//! each of those searches' better plans further (and walks on from the best
//! plan in rounds when none found one); a best-first
//! branch-and-bound then places subtasks in order of start time
//! (strategy chosen with a task's first subtask, robot with each subtask),
//! pruning with the bounds of `bound` and the LP bound of `lp`, which proves
//! optimality when its open list runs dry. The two phases alternate until
//! the time limit; everything is deterministic for a seed (no clocks decide
//! what is explored, only when to stop).

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::time::{Duration, Instant};

use super::bound::Bounds;
use super::greedy::{Genome, Rng, best_rule, decode, random_genome, tails};
use super::local::{Improver, genome_of_partial, makespan, warm_genomes};
use super::lp;
use super::partial::Partial;
use super::problem::{InstanceError, Problem};
use super::sequence::Sequences;
use super::solution::{Plan, Status};

/// How to solve.
#[derive(Clone, Debug)]
pub struct Options {
    pub time_limit: Duration,
    pub seed: u64,
    /// A plan to start from: of this problem, or of the problem before an event.
    pub warm_start: Option<(Problem, Plan)>,
    /// Stop as soon as a plan this good is found.
    pub target: Option<f64>,
    /// Stop once the best plan has not improved for this long (re-plans
    /// in a running mission: a good plan now beats a slightly better one
    /// later).
    pub patience: Option<Duration>,
    /// Most branch-and-bound nodes kept open at once; the solver lowers it
    /// further so that the open nodes take about 256 MiB at most.
    pub max_open_nodes: usize,
    pub method: Method,
}

/// Which search.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Method {
    /// Priority rules, large-neighbourhood search and branch-and-bound over
    /// subtask placements, alternating (this module).
    #[default]
    Hybrid,
    /// The paper's: branch-and-bound over strategy choices with an
    /// assignment-and-timing MILP at each node ([`super::timing`]).
    StrategyMilp,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            time_limit: Duration::from_secs(10),
            seed: 0,
            warm_start: None,
            target: None,
            patience: None,
            max_open_nodes: 400_000,
            method: Method::Hybrid,
        }
    }
}

/// What the solver reports as it goes.
#[derive(Clone, Debug)]
pub struct Progress {
    pub makespan: f64,
    pub bound: f64,
    pub nodes: u64,
    /// Local-search moves tried.
    pub moves: u64,
    pub elapsed: Duration,
    pub phase: &'static str,
}

/// The result of a solve.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub plan: Plan,
    /// Proven lower bound on the optimal makespan.
    pub bound: f64,
    pub status: Status,
    pub nodes: u64,
    pub moves: u64,
    pub elapsed: Duration,
    /// The best of the priority rules alone.
    pub greedy_makespan: f64,
    /// When the returned plan was found.
    pub found_after: Duration,
}

impl Outcome {
    /// Relative gap between makespan and bound.
    /// The outcome as an `mrta-sched-solution/1` document.
    pub fn solution_file(&self, problem: &Problem) -> super::SolutionFile {
        super::SolutionFile::new(problem, &self.plan, self.bound, self.status, self.elapsed.as_secs_f64())
    }

    pub fn gap(&self) -> f64 {
        if self.plan.makespan <= 0.0 {
            0.0
        } else {
            (self.plan.makespan - self.bound).max(0.0) / self.plan.makespan
        }
    }
}

const EPS: f64 = 1e-7;

/// The tabu search's timings per round, as a share of the round's decodes
/// (split among the searches): twice as many since its moves go to estimated
/// places (the same with 10 s on the benchmark, 0.6% shorter with half the
/// processor; half as many before), and the steps it goes without a better
/// plan before a kick (12 or 25 about the same on the benchmark, 100 0.3%
/// longer).
const TABU_SHARE: f64 = 2.0;
pub const TABU_KICK_AFTER: usize = 50;
/// The tabu search's timings on a re-plan's carried-over orders.
const WARM_TABU: usize = 16_000;

/// Memory the open list of branch-and-bound may take.
const OPEN_LIST_BYTES: usize = 256 << 20;

/// About what one open node takes: its partial schedule's vectors.
fn node_bytes(problem: &Problem) -> usize {
    let (n, t, r, g) =
        (problem.subtasks.len(), problem.tasks.len(), problem.robots.len(), problem.groups.len());
    // Per subtask start, robot and (once placed) its place in two sequences;
    // per task strategy, window and count; per robot time, place and plan;
    // plus a few dozen vector headers and allocator overhead.
    32 * n + 8 * g + 48 * t + 64 * r + 1024
}

struct Node {
    bound: f64,
    partial: Partial,
}

impl PartialEq for Node {
    fn eq(&self, other: &Node) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, other: &Node) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Node {
    /// The heap pops the least bound first, then the deepest, then the
    /// earliest placed sequence (a total order, so runs are reproducible).
    fn cmp(&self, other: &Node) -> Ordering {
        other
            .bound
            .total_cmp(&self.bound)
            .then(self.partial.sequence.len().cmp(&other.partial.sequence.len()))
            .then(other.partial.sequence.cmp(&self.partial.sequence))
    }
}

/// Everything one solve shares between phases.
struct Solver<'a, F: FnMut(&Progress)> {
    problem: &'a Problem,
    options: &'a Options,
    bounds: Bounds,
    started: Instant,
    deadline: Instant,
    best: Partial,
    found_after: Duration,
    bound: f64,
    nodes: u64,
    moves: u64,
    /// The open list's limit: the option, or what fits the memory budget.
    max_open: usize,
    progress: F,
    last_report: Instant,
}

impl<F: FnMut(&Progress)> Solver<'_, F> {
    fn out_of_time(&self) -> bool {
        Instant::now() >= self.deadline
            || self.options.patience.is_some_and(|p| self.started.elapsed() >= self.found_after + p)
    }

    fn best_makespan(&self) -> f64 {
        makespan(&self.best)
    }

    fn done(&self) -> bool {
        self.best_makespan() <= self.bound + EPS
            || self.options.target.is_some_and(|t| self.best_makespan() <= t + EPS)
    }

    fn offer(&mut self, partial: &Partial, phase: &'static str) {
        if makespan(partial) < self.best_makespan() - EPS {
            self.best = partial.clone();
            self.found_after = self.started.elapsed();
            self.report(phase, true);
        }
    }

    fn report(&mut self, phase: &'static str, forced: bool) {
        if forced || self.last_report.elapsed() >= Duration::from_secs(1) {
            self.last_report = Instant::now();
            let progress = Progress {
                makespan: self.best_makespan(),
                bound: self.bound,
                nodes: self.nodes,
                moves: self.moves,
                elapsed: self.started.elapsed(),
                phase,
            };
            (self.progress)(&progress);
        }
    }

    /// Best-first branch-and-bound, for about `budget` bound evaluations.
    /// Returns the open list when it stopped early (to resume), or `None`
    /// once the search space is exhausted.
    fn branch_and_bound(&mut self, mut open: BinaryHeap<Node>, budget: u64) -> Option<BinaryHeap<Node>> {
        let problem = self.problem;
        let mut evaluated = 0;
        let mut candidates = Vec::new();
        while let Some(node) = open.pop() {
            if node.bound >= self.best_makespan() - EPS {
                // Best-first: every other open node is at least as bad.
                open.clear();
                break;
            }
            self.bound = self.bound.max(node.bound);
            if evaluated >= budget || self.out_of_time() || open.len() >= self.max_open {
                open.push(node);
                return Some(open);
            }
            self.nodes += 1;
            if self.nodes.is_multiple_of(4096) {
                self.report("branch-and-bound", false);
            }
            let partial = node.partial;
            candidates.clear();
            partial.for_each_candidate(problem, None, |j, release| candidates.push((j, release)));
            for &(j, release) in &candidates {
                for &r in partial.robots_for(problem, j) {
                    let start = partial.earliest_start(problem, j, r, release);
                    if start < partial.last_start - EPS {
                        continue;
                    }
                    let mut child = partial.clone();
                    child.place(problem, j, r, start);
                    if child.is_complete() {
                        self.offer(&child, "branch-and-bound");
                        continue;
                    }
                    evaluated += 1;
                    let bound = self.bounds.lower_bound(problem, &child).max(node.bound);
                    if bound < self.best_makespan() - EPS {
                        open.push(Node { bound, partial: child });
                    }
                }
            }
        }
        // Exhausted: nothing better than the incumbent exists.
        self.bound = self.bound.max(self.best_makespan());
        None
    }
}

/// The bound before anything is placed: the critical-path and workload
/// bounds, and the LP bound when nothing is fixed.
pub(super) fn root_bound(problem: &Problem, bounds: &Bounds) -> f64 {
    let bound = bounds.lower_bound(problem, &Partial::new(problem));
    if problem.fixed.is_empty() { bound.max(lp::load_bound(problem, bounds)) } else { bound }
}

/// Solves `problem` within `options.time_limit`, calling `progress` on each
/// improvement and about once a second.
pub fn solve(
    problem: &Problem,
    options: &Options,
    progress: impl FnMut(&Progress),
) -> Result<Outcome, InstanceError> {
    if options.method == Method::StrategyMilp {
        return super::timing::solve(problem, options, progress);
    }
    let started = Instant::now();
    let bounds = Bounds::new(problem);
    let root = Partial::new(problem);
    let bound = root_bound(problem, &bounds);
    // The priority rules: the baseline and the first incumbent.
    let (genome, partial) = best_rule(problem);
    let greedy_makespan = makespan(&partial);
    let mut best = Some(partial);
    let mut best_genome = Some(genome);
    // A warm start's second search starts from the best of its genomes
    // with the robots left to the decoder.
    let mut free_start: Option<Genome> = None;
    if let Some((previous, plan)) = &options.warm_start {
        let mut unpinned: Option<(Partial, Genome)> = None;
        for genome in warm_genomes(problem, previous, plan) {
            let free = Genome { robot: vec![super::partial::NONE; genome.robot.len()], ..genome.clone() };
            let free_partial = decode(problem, &free);
            if unpinned.as_ref().is_none_or(|(p, _)| makespan(&free_partial) < makespan(p)) {
                unpinned = Some((free_partial, free));
            }
            let partial = decode(problem, &genome);
            if best.as_ref().is_none_or(|b| makespan(&partial) <= makespan(b)) {
                best = Some(partial);
                best_genome = Some(genome);
            }
        }
        if let Some((free_partial, free)) = unpinned {
            if best.as_ref().is_some_and(|b| makespan(&free_partial) < makespan(b) - EPS) {
                best = Some(free_partial);
            }
            free_start = Some(free);
        }
    }
    let (Some(best), Some(best_genome)) = (best, best_genome) else {
        return Err(InstanceError::NoSchedule("no priority rule produced a schedule".into()));
    };
    if !best.is_complete() {
        return Err(InstanceError::NoSchedule(
            "the list scheduler got stuck: the precedences and exclusions cannot all hold".into(),
        ));
    }
    let mut solver = Solver {
        problem,
        options,
        bounds,
        started,
        deadline: started + options.time_limit,
        found_after: started.elapsed(),
        best,
        bound,
        nodes: 0,
        moves: 0,
        max_open: options.max_open_nodes.min(OPEN_LIST_BYTES / node_bytes(problem)),
        progress,
        last_report: started,
    };
    solver.report("greedy", true);
    // A few local searches side by side, from the same start with their own
    // seeds; after each round the worst restarts from the best one's plan.
    // A warm start is already good: two searches, one from the old plan's
    // robots and one from the decoder's choice of them, reach a cold
    // solve's plan soonest on the benchmark (fewer re-plans past 10% of the
    // cold time than one search from the old robots).
    let population = if options.warm_start.is_some() { 2 } else { 4 };
    let mut improvers: Vec<Improver> = (0..population)
        .map(|k| {
            let start = match (&free_start, k) {
                (Some(free), 1) => free.clone(),
                _ => best_genome.clone(),
            };
            Improver::new(problem, start, options.seed.wrapping_mul(31).wrapping_add(k as u64))
        })
        .collect();
    let mut rng = Rng::new(options.seed.wrapping_add(1));
    let tail = tails(problem);
    for _ in 0..8 {
        improvers[0].offer(random_genome(problem, &mut rng, &tail));
    }
    // A re-plan also carries the old robot sequences over as they are, puts
    // what they lack where it costs least, and hands that to the tabu search
    // before anything else: the old orders are most of a good new plan.
    if let Some((previous, plan)) = &options.warm_start
        && let Some(mut sequences) = Sequences::of_plan(problem, previous, plan)
    {
        let inserted = sequences.partial();
        solver.offer(&inserted, "insertion");
        let better = sequences.improve(WARM_TABU, TABU_KICK_AFTER, || solver.out_of_time());
        if let Some(better) = &better {
            solver.offer(better, "tabu search");
        }
        let start = better.unwrap_or(inserted);
        improvers[0].offer(genome_of_partial(problem, &start));
    }
    let mut open = Some(BinaryHeap::from([Node { bound: solver.bound, partial: root }]));
    // Work is split in rounds counted in decodes and bound evaluations (not
    // clock time, so a seed gives the same path). The tree's share halves
    // whenever four slices in a row neither raised the bound nor found a plan.
    let mut round: u64 = 0;
    // A re-plan's first job is a plan as good as a cold solve's, soon: its
    // tree starts with a small share (which still proves small instances).
    let mut tree_share = if options.warm_start.is_some() { 1.0 / 16.0 } else { 1.0 };
    let mut flat_slices = 0;
    // Each search's best makespan when the tabu search last had it.
    let mut tabu_had = vec![f64::INFINITY; population];
    // A tabu walk that goes on from round to round while the searches
    // stall, and the best makespan it started from or found.
    let mut walker: Option<(Sequences, f64)> = None;
    while !solver.done() && !solver.out_of_time() {
        round += 1;
        let moves = 4000 * round.min(16);
        for i in 0..moves {
            solver.moves += 1;
            let improver = &mut improvers[i as usize % population];
            if improver.step() {
                let partial = improver.best_partial.clone();
                solver.offer(&partial, "local search");
                if solver.done() {
                    break;
                }
            }
            if i % 256 == 0 && solver.out_of_time() {
                break;
            }
        }
        if population > 1 {
            let by_best = |a: &&Improver, b: &&Improver| a.best_makespan().total_cmp(&b.best_makespan());
            let leader =
                improvers.iter().enumerate().min_by(|a, b| by_best(&a.1, &b.1)).map_or(0, |(k, _)| k);
            let worst = improvers.iter().enumerate().max_by(|a, b| by_best(&a.1, &b.1)).map_or(0, |(k, _)| k);
            if leader != worst {
                let genome = improvers[leader].best.clone();
                improvers[worst].restart_from(genome);
            }
        }
        if solver.done() || solver.out_of_time() {
            break;
        }
        // Each search whose best improved this round hands it to the tabu
        // search over robot sequences, which finds what the genomes' moves
        // step over (seeds 0-3 on the benchmark: about 0.7% shorter
        // makespans than the genome searches alone, README "Scheduling").
        let mut any_tabu = false;
        for (improver, had) in improvers.iter_mut().zip(&mut tabu_had) {
            if improver.best_makespan() >= *had - EPS {
                continue;
            }
            any_tabu = true;
            let budget = (moves as f64 * TABU_SHARE) as usize / population;
            if let Some(better) = Sequences::of_partial(problem, &improver.best_partial)
                .and_then(|mut sequences| sequences.improve(budget, TABU_KICK_AFTER, || solver.out_of_time()))
            {
                solver.offer(&better, "tabu search");
                improver.offer(genome_of_partial(problem, &better));
            }
            *had = improver.best_makespan();
        }
        // A round in which no search found a better plan: the tabu search
        // walks on from the best plan instead, kicks and all (seeds 0-3 on
        // the benchmark: 0.7% shorter than without the walk and the kicks).
        if !any_tabu && !solver.out_of_time() {
            let best = solver.best_makespan();
            if walker.as_ref().is_none_or(|(_, from)| best < *from - EPS) {
                walker = Sequences::of_partial(problem, &solver.best).map(|walk| (walk, best));
            }
            if let Some((walk, from)) = walker.as_mut() {
                let budget = (moves as f64 * TABU_SHARE) as usize;
                if let Some(better) = walk.improve(budget, TABU_KICK_AFTER, || solver.out_of_time())
                    && makespan(&better) < best - EPS
                {
                    solver.offer(&better, "tabu walk");
                    improvers[0].offer(genome_of_partial(problem, &better));
                    *from = makespan(&better);
                }
            }
        }
        let Some(heap) = open.take() else { continue };
        let (bound, incumbent) = (solver.bound, solver.best_makespan());
        let budget = (moves as f64 * tree_share).max(1000.0) as u64;
        open = solver.branch_and_bound(heap, budget);
        if open.as_ref().is_some_and(|h| h.len() >= solver.max_open) {
            // Full: its bound stays, the tree goes; local search from now on.
            open = None;
        }
        if solver.best_makespan() < incumbent - EPS {
            improvers[0].offer(genome_of_partial(problem, &solver.best));
            flat_slices = 0;
        } else if solver.bound <= bound + EPS {
            flat_slices += 1;
            if flat_slices == 4 {
                flat_slices = 0;
                tree_share = (tree_share / 2.0).max(1.0 / 64.0);
            }
        } else {
            flat_slices = 0;
        }
    }
    let best_makespan = solver.best_makespan();
    let status = if best_makespan <= solver.bound + EPS { Status::Optimal } else { Status::Feasible };
    solver.bound = solver.bound.min(best_makespan);
    solver.report("done", true);
    Ok(Outcome {
        plan: Plan::from_partial(problem, &solver.best),
        bound: solver.bound,
        status,
        nodes: solver.nodes,
        moves: solver.moves,
        elapsed: solver.started.elapsed(),
        greedy_makespan,
        found_after: solver.found_after,
    })
}
