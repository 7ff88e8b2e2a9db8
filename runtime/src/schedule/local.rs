//! Local and large-neighbourhood search over genomes: move a subtask ahead
//! of another in the priority order, swap two (or a subtask and its
//! neighbour in that order), switch a task's strategy, pin a subtask to a
//! robot, or destroy a task's (or a few tasks') order and strategies and let
//! the list scheduler repair them. Half the subtasks moved are drawn from
//! the critical chain (what made the last subtask end when it does). Ties in makespan are broken by the robots'
//! mean finishing time. Late acceptance: a move is kept when
//! it is no worse than the current makespan or than the current makespan of
//! a fixed number of moves ago; after a long stall the search restarts from
//! the best genome.

use super::greedy::{Decoder, Genome, Placement, Rng, TraceIndex};
use super::partial::{NONE, Partial};
use super::problem::Problem;
use super::solution::Plan;

/// One search, stepped by the caller (so it can share a time budget).
pub struct Improver<'a> {
    problem: &'a Problem,
    rng: Rng,
    current: Genome,
    current_score: f64,
    /// The current genome's decode, step by step, and its index: a move's
    /// decode starts from what it shares with it.
    trace: Vec<Placement>,
    index: TraceIndex,
    decoder: Decoder,
    /// A genome's buffers, reused for each move's.
    spare: Genome,
    /// The subtasks of the robot that finishes last in the current plan.
    critical: Vec<usize>,
    pub best: Genome,
    pub best_partial: Partial,
    stall: usize,
    /// Late acceptance: the current makespan of some moves ago, in a ring.
    history: Vec<f64>,
    moves: usize,
    /// Tasks whose strategy is fixed by already placed subtasks.
    locked: Vec<bool>,
    multi: Vec<usize>,
}

impl<'a> Improver<'a> {
    pub fn new(problem: &'a Problem, start: Genome, seed: u64) -> Improver<'a> {
        let mut decoder = Decoder::new(problem);
        decoder.decode(problem, &start, &[], |_| false);
        let partial = decoder.partial.clone();
        let trace = decoder.trace.clone();
        let current_score = score(&partial);
        let mut locked = vec![false; problem.tasks.len()];
        for fixed in &problem.fixed {
            locked[problem.subtasks[fixed.subtask].task] = true;
        }
        let multi = (0..problem.tasks.len())
            .filter(|&t| !locked[t] && problem.tasks[t].strategies.len() > 1)
            .collect();
        Improver {
            problem,
            rng: Rng::new(seed),
            current_score,
            index: TraceIndex::new(problem, &start, &trace),
            trace,
            decoder,
            spare: start.clone(),
            critical: critical(problem, &partial),
            current: start.clone(),
            best: start,
            best_partial: partial,
            stall: 0,
            history: vec![current_score; 400],
            moves: 0,
            locked,
            multi,
        }
    }

    pub fn best_makespan(&self) -> f64 {
        makespan(&self.best_partial)
    }

    pub fn best_plan(&self) -> Plan {
        Plan::from_partial(self.problem, &self.best_partial)
    }

    /// Offers a genome found elsewhere; kept if it beats the best.
    pub fn offer(&mut self, genome: Genome) {
        self.decoder.decode(self.problem, &genome, &[], |_| false);
        if makespan(&self.decoder.partial) < self.best_makespan() - 1e-9 {
            self.current_score = score(&self.decoder.partial);
            self.best_partial = self.decoder.partial.clone();
            self.make_current(&genome);
            self.best = genome;
        }
    }

    /// Starts again from `genome`, which becomes this search's best.
    pub fn restart_from(&mut self, genome: Genome) {
        self.decoder.decode(self.problem, &genome, &[], |_| false);
        self.current_score = score(&self.decoder.partial);
        self.history.iter_mut().for_each(|h| *h = self.current_score);
        self.best_partial = self.decoder.partial.clone();
        self.make_current(&genome);
        self.best = genome;
        self.stall = 0;
    }

    /// Makes `genome`, whose whole decode the decoder holds, the current one.
    fn make_current(&mut self, genome: &Genome) {
        self.critical = critical(self.problem, &self.decoder.partial);
        std::mem::swap(&mut self.trace, &mut self.decoder.trace);
        self.index.reindex(self.problem, genome, &self.trace);
        self.current.clone_from(genome);
    }

    /// One move; true when it improved the best makespan.
    pub fn step(&mut self) -> bool {
        let problem = self.problem;
        let mut genome = std::mem::take(&mut self.spare);
        genome.clone_from(&self.current);
        self.mutate(&mut genome);
        let slot = self.moves % self.history.len();
        self.moves += 1;
        // A move is kept when its score is within the larger of these; the
        // score of a partial schedule only grows as the decode goes on, so
        // a decode past it can stop: the move is lost anyway.
        let limit = self.current_score.max(self.history[slot]) + 1e-9;
        let shared = self.index.shared_prefix(problem, &self.current, &genome);
        let finished = self
            .decoder
            .decode(problem, &genome, &self.trace[..shared], |partial| partial_score(partial) > limit + 1e-6);
        let mut improved = false;
        if finished && score(&self.decoder.partial) <= limit {
            self.current_score = score(&self.decoder.partial);
            if makespan(&self.decoder.partial) < self.best_makespan() - 1e-9 {
                self.best.clone_from(&genome);
                self.best_partial.reset_to(&self.decoder.partial);
                self.stall = 0;
                improved = true;
            }
            self.make_current(&genome);
        }
        self.spare = genome;
        self.history[slot] = self.current_score;
        self.stall += 1;
        if self.stall > 20_000 {
            self.stall = 0;
            let mut genome = self.best.clone();
            let tasks = 2 + self.rng.below(3);
            self.destroy(&mut genome, tasks);
            self.decoder.decode(problem, &genome, &[], |_| false);
            self.current_score = score(&self.decoder.partial);
            self.make_current(&genome);
            let best = score(&self.best_partial);
            self.history.iter_mut().for_each(|h| *h = best);
        }
        improved
    }

    /// A subtask of the current plan, half the time one of the critical robot's.
    fn chosen_subtask(&mut self, genome: &Genome) -> usize {
        if !self.critical.is_empty() && self.rng.below(2) == 0 {
            return self.critical[self.rng.below(self.critical.len())];
        }
        let t = self.rng.below(self.problem.tasks.len());
        let range = self.problem.strategies[genome.choice[t]].subtasks.clone();
        range.start + self.rng.below(range.len())
    }

    fn mutate(&mut self, genome: &mut Genome) {
        let problem = self.problem;
        match self.rng.below(10) {
            0..=2 => {
                // Move j just ahead of k.
                let (j, k) = (self.chosen_subtask(genome), self.chosen_subtask(genome));
                genome.priority[j] = genome.priority[k] - 1e-7 * (1.0 + genome.priority[k].abs());
            }
            3 => {
                let (j, k) = (self.chosen_subtask(genome), self.chosen_subtask(genome));
                genome.priority.swap(j, k);
            }
            4 => {
                // Swap j with its neighbour in the order of chosen subtasks.
                let j = self.chosen_subtask(genome);
                let earlier = self.rng.below(2) == 0;
                let mut neighbour: Option<usize> = None;
                for &s in &genome.choice {
                    for k in problem.strategies[s].subtasks.clone() {
                        let (pk, pj) = (genome.priority[k], genome.priority[j]);
                        let on_side = if earlier { pk < pj } else { pk > pj };
                        let closer = neighbour.is_none_or(|n| {
                            let pn = genome.priority[n];
                            if earlier { pk > pn } else { pk < pn }
                        });
                        if k != j && on_side && closer {
                            neighbour = Some(k);
                        }
                    }
                }
                if let Some(k) = neighbour {
                    genome.priority.swap(j, k);
                }
            }
            5 if !self.multi.is_empty() => {
                let t = self.multi[self.rng.below(self.multi.len())];
                let range = problem.tasks[t].strategies.clone();
                genome.choice[t] = range.start + self.rng.below(range.len());
            }
            6 | 7 => {
                let j = self.chosen_subtask(genome);
                let capable = &problem.subtasks[j].capable;
                let pick = self.rng.below(capable.len() + 1);
                let r = if pick == capable.len() { NONE } else { capable[pick] };
                for &k in &problem.groups[problem.subtasks[j].group] {
                    genome.robot[k] = r;
                }
            }
            8 => {
                let j = self.chosen_subtask(genome);
                let t = problem.subtasks[j].task;
                self.destroy_task(genome, t);
            }
            _ => {
                let tasks = 1 + self.rng.below(2);
                self.destroy(genome, tasks);
            }
        }
    }

    /// Forgets the order, robots and (unless locked) strategies of a few tasks.
    fn destroy(&mut self, genome: &mut Genome, tasks: usize) {
        let problem = self.problem;
        for _ in 0..tasks {
            let t = self.rng.below(problem.tasks.len());
            self.destroy_task(genome, t);
        }
    }

    /// Forgets one task's order, robots and (unless locked) strategy.
    fn destroy_task(&mut self, genome: &mut Genome, t: usize) {
        let problem = self.problem;
        let (lo, hi) = genome
            .priority
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &p| (a.min(p), b.max(p)));
        {
            if !self.locked[t] {
                let range = problem.tasks[t].strategies.clone();
                genome.choice[t] = range.start + self.rng.below(range.len());
            }
            for s in problem.tasks[t].strategies.clone() {
                // Keep `after` order roughly: a random offset shared by the strategy.
                let base = lo + self.rng.unit() * (hi - lo);
                for (i, &j) in problem.strategies[s].topological.iter().enumerate() {
                    genome.priority[j] = base + i as f64 * 1e-6 * (1.0 + hi - lo);
                    genome.robot[j] = NONE;
                }
            }
        }
    }
}

/// The critical chain of a plan: from the subtask that ends last, back
/// through whatever made each one wait (the robot's previous subtask and the
/// way from it, an `after` dependency, a preceding or excluded task), plus
/// the rest of the last robot's plan.
fn critical(problem: &Problem, partial: &Partial) -> Vec<usize> {
    const TIGHT: f64 = 1e-6;
    let end = |j: usize| partial.start[j] + problem.subtasks[j].duration;
    let placed = || (0..problem.subtasks.len()).filter(|&j| partial.is_placed(j));
    // The placed subtasks of task `t`: those of the strategy it started.
    let placed_of = |t: usize| {
        let subtasks = partial.strategy[t].map_or(0..0, |s| problem.strategies[s].subtasks.clone());
        subtasks.filter(|&k| partial.is_placed(k))
    };
    let Some(mut j) = placed().max_by(|&a, &b| end(a).total_cmp(&end(b)).then(b.cmp(&a))) else {
        return Vec::new();
    };
    let mut chain = partial.robot_plan[partial.robot_of[j]].clone();
    for _ in 0..problem.subtasks.len() {
        chain.push(j);
        let start = partial.start[j];
        let r = partial.robot_of[j];
        let plan = &partial.robot_plan[r];
        let at = plan.iter().position(|&k| k == j).unwrap_or(0);
        let sub = &problem.subtasks[j];
        let by_robot = (at > 0)
            .then(|| plan[at - 1])
            .filter(|&p| end(p) + problem.travel_time(r, Some(p), j) >= start - TIGHT);
        let by_after = sub.after.iter().copied().find(|&a| end(a) >= start - TIGHT);
        let task = &problem.tasks[sub.task];
        let by_task = task
            .start_after_end
            .iter()
            .chain(&task.excluded)
            .flat_map(|&t| placed_of(t))
            .find(|&k| end(k) >= start - TIGHT && end(k) <= start + TIGHT)
            .or_else(|| {
                task.start_after_start
                    .iter()
                    .flat_map(|&t| placed_of(t))
                    .find(|&k| (partial.start[k] - start).abs() <= TIGHT)
            });
        match by_robot.or(by_after).or(by_task) {
            Some(next) if next != j => j = next,
            _ => break,
        }
    }
    chain.sort_unstable();
    chain.dedup();
    chain
}

/// What the local search minimises: the makespan, with ties broken towards
/// schedules whose robots are free earlier on average (room to improve).
fn score(partial: &Partial) -> f64 {
    if partial.is_complete() { partial_score(partial) } else { f64::INFINITY }
}

/// The score of a schedule still being decoded: no more than that of any
/// completion, since placing a subtask moves no robot's free time earlier.
fn partial_score(partial: &Partial) -> f64 {
    let robots = partial.robot_free.len().max(1) as f64;
    partial.makespan + SECONDARY * partial.free_total / robots
}

/// Weight of the robots' mean free time in the score (also the tabu
/// search's over robot sequences).
pub(super) const SECONDARY: f64 = 0.02;

/// The makespan of a decoded genome, infinite if it did not complete.
pub fn makespan(partial: &Partial) -> f64 {
    if partial.is_complete() { partial.makespan } else { f64::INFINITY }
}

/// The genome that decodes back to (at most) `plan`, a plan of `previous`
/// (the same problem, or the one before an event): its subtasks in start
/// order on the same robots with the same strategies, matched by id. Tasks
/// and subtasks the plan does not know come after, longest tail first; a
/// robot that is gone leaves its subtasks to whichever robot is first free.
pub fn genome_of_plan(problem: &Problem, previous: &Problem, plan: &Plan) -> Genome {
    let n = problem.subtasks.len();
    let mut choice = super::greedy::least_work_choice(problem);
    let mut priority: Vec<f64> = vec![f64::MAX; n];
    let mut robot = vec![NONE; n];
    let mut placed: Vec<(f64, usize, usize)> = Vec::new();
    for (r, list) in plan.carried_over(problem, previous) {
        for (position, (j, start)) in list.into_iter().enumerate() {
            placed.push((start, position, j));
            if problem.subtasks[j].capable.contains(&r) {
                robot[j] = r;
            }
            choice[problem.subtasks[j].task] = problem.subtasks[j].strategy;
        }
    }
    for fixed in &problem.fixed {
        let sub = &problem.subtasks[fixed.subtask];
        choice[sub.task] = sub.strategy;
    }
    placed.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    for (rank, &(_, _, j)) in placed.iter().enumerate() {
        priority[j] = rank as f64;
    }
    let tail = super::greedy::tails(problem);
    for j in 0..n {
        if priority[j] == f64::MAX {
            priority[j] = placed.len() as f64 - tail[j] * 1e-3;
        }
    }
    Genome { choice, priority, robot }
}

/// The genome of a schedule of `problem` itself (a plan another search found).
pub fn genome_of_partial(problem: &Problem, partial: &Partial) -> Genome {
    genome_of_plan(problem, problem, &Plan::from_partial(problem, partial))
}

/// Warm starts from `plan`: [`genome_of_plan`], and the same with the
/// subtasks the plan does not know (a new task's) moved to each eighth of
/// the known order instead of its end, so the decoder tries the new work
/// early as well as late.
pub fn warm_genomes(problem: &Problem, previous: &Problem, plan: &Plan) -> Vec<Genome> {
    let base = genome_of_plan(problem, previous, plan);
    let known: std::collections::BTreeSet<&str> =
        plan.robots.iter().flatten().map(|&(j, _)| previous.subtasks[j].id.as_str()).collect();
    let unknown: Vec<usize> =
        (0..problem.subtasks.len()).filter(|&j| !known.contains(problem.subtasks[j].id.as_str())).collect();
    let ranks = known.len() as f64;
    let mut out = vec![base.clone()];
    if unknown.is_empty() {
        return out;
    }
    for eighth in 0..8 {
        let mut genome = base.clone();
        let at = ranks * f64::from(eighth) / 8.0 - 0.5;
        for &j in &unknown {
            // Keep their own order (longest tail first), squeezed below one rank.
            genome.priority[j] = at + (base.priority[j] - ranks) * 1e-3;
        }
        out.push(genome);
    }
    out
}
