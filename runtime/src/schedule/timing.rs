//! The paper's method: best-first branch-and-bound over strategy choices,
//! with at each node an assignment-and-timing MILP, solved by
//! [`milp`](super::milp)'s branch-and-bound over clarabel LPs.
//!
//! A node chooses the strategies of the first tasks in precedence order;
//! its MILP schedules those tasks alone (dropping tasks only relaxes the
//! problem, so its optimum bounds every completion), and a leaf's MILP
//! schedules them all. The MILP: a binary per same-robot group and capable
//! robot, a start time per subtask, sequencing by big-M disjunctions with
//! the travel between the two subtasks (one order binary per pair that can
//! share a robot), start-start and end-start precedences, exclusions as
//! disjoint task windows, and a workload cut per robot (its subtasks'
//! durations and least travel in, at most the makespan), which the big-M
//! relaxation lacks. Each LP point is turned into a plan (robots by
//! largest assignment, order by start time) that prunes the MILP's tree.
//! The first incumbent is the best priority rule's plan.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::time::Instant;

use super::bound::Bounds;
use super::greedy::best_rule;
use super::local::{Improver, makespan};
use super::milp::{self, Limits, Model, Sense};
use super::partial::{NONE, Partial};
use super::problem::{Fixed, Instance, InstanceError, PrecedenceKind, PrecedenceSpec, Problem, TaskSpec};
use super::search::{Options, Outcome, Progress, root_bound};
use super::solution::{Plan, Status};

const EPS: f64 = 1e-7;

/// Relative differences an LP's accuracy explains.
const LP_TOLERANCE: f64 = 1e-6;

/// Local-search moves that improve the first incumbent.
const WARM_MOVES: u64 = 20_000;

/// The problem restricted to some tasks, each with its one chosen strategy.
struct Restricted {
    problem: Problem,
    /// Each task's task in the full problem, and its chosen global strategy.
    task_of: Vec<(usize, usize)>,
    /// Each subtask's subtask in the full problem.
    subtask_of: Vec<usize>,
}

/// The tasks `chosen` (task, global strategy) of `problem`, alone: the
/// precedences and exclusions among them, their fixed subtasks, the same
/// travel.
fn restrict(problem: &Problem, chosen: &[(usize, usize)]) -> Result<Restricted, InstanceError> {
    let full = &problem.instance;
    let mut position = vec![NONE; problem.tasks.len()];
    let mut tasks = Vec::with_capacity(chosen.len());
    let mut subtask_of = Vec::new();
    for (i, &(t, s)) in chosen.iter().enumerate() {
        position[t] = i;
        let local = s - problem.tasks[t].strategies.start;
        tasks.push(TaskSpec {
            id: full.tasks[t].id.clone(),
            strategies: vec![full.tasks[t].strategies[local].clone()],
        });
        subtask_of.extend(problem.strategies[s].subtasks.clone());
    }
    let kept = |t: usize| position[t] != NONE;
    let task_precedences = problem
        .precedences
        .iter()
        .filter(|&&(b, a, _)| kept(b) && kept(a))
        .map(|&(b, a, kind)| PrecedenceSpec { before: position[b], after: position[a], kind })
        .collect();
    let task_exclusions = problem
        .exclusions
        .iter()
        .filter(|&&(a, b)| kept(a) && kept(b))
        .map(|&(a, b)| [position[a], position[b]])
        .collect();
    let instance = Instance {
        format: full.format.clone(),
        name: full.name.clone(),
        robots: full.robots.clone(),
        tasks,
        task_precedences,
        task_exclusions,
        meta: None,
    };
    let mut restricted = Problem::new(instance)?;
    restricted.travel = problem.travel.restricted(&subtask_of);
    let mut local_of = vec![NONE; problem.subtasks.len()];
    for (local, &j) in subtask_of.iter().enumerate() {
        local_of[j] = local;
    }
    let fixed: Vec<Fixed> = problem
        .fixed
        .iter()
        .filter(|f| local_of[f.subtask] != NONE)
        .map(|f| Fixed { subtask: local_of[f.subtask], ..*f })
        .collect();
    let restricted = restricted.with_fixed(fixed, problem.now)?;
    Ok(Restricted { problem: restricted, task_of: chosen.to_vec(), subtask_of })
}

impl Restricted {
    /// A plan of the full problem from a complete schedule of this one.
    fn plan(&self, full: &Problem, partial: &Partial) -> Plan {
        let mut strategies = vec![0; full.tasks.len()];
        for &(t, s) in &self.task_of {
            strategies[t] = s - full.tasks[t].strategies.start;
        }
        let robots = partial
            .robot_plan
            .iter()
            .map(|plan| plan.iter().map(|&j| (self.subtask_of[j], partial.start[j])).collect())
            .collect();
        Plan { strategies, robots, makespan: partial.makespan }
    }
}

/// The assignment-and-timing MILP of a problem whose tasks have one
/// strategy each, for plans of makespan at most `horizon`.
struct TimingModel {
    model: Model,
    /// Per same-robot group: (robot, variable) for each robot it may go to.
    assign: Vec<Vec<(usize, usize)>>,
    /// Start-time variable of each subtask.
    start: Vec<usize>,
}

fn timing_model(p: &Problem, horizon: f64) -> TimingModel {
    let n = p.subtasks.len();
    let root = Partial::new(p);
    let mut fixed: Vec<Option<Fixed>> = vec![None; n];
    for f in &p.fixed {
        fixed[f.subtask] = Some(*f);
    }
    let unfixed: Vec<usize> = (0..n).filter(|&j| fixed[j].is_none()).collect();
    let mut model = Model::new();
    let c = model.continuous(0.0, horizon, 1.0);
    // Assignment: a fixed member pins its group's robot.
    let assign: Vec<Vec<(usize, usize)>> = p
        .groups
        .iter()
        .map(|group| {
            let robots: Vec<usize> = match group.iter().find_map(|&j| fixed[j].map(|f| f.robot)) {
                Some(r) => vec![r],
                None => p.subtasks[group[0]].capable.clone(),
            };
            let vars: Vec<(usize, usize)> = robots.into_iter().map(|r| (r, model.binary(0.0))).collect();
            for &(_, v) in &vars {
                model.set_priority(v, 1);
            }
            let terms: Vec<(usize, f64)> = vars.iter().map(|&(_, v)| (v, 1.0)).collect();
            model.constraint(&terms, Sense::Eq, 1.0);
            vars
        })
        .collect();
    // Earliest starts (the robots' reach, then `after` chains) and latest
    // ones (the chains to the end, back from the horizon): they bound the
    // start variables and shrink each big-M to what its disjunction needs.
    let (mut earliest, mut latest) = (vec![p.now; n], vec![horizon; n]);
    // When robot r, from where the fixed work leaves it, can be at j.
    let reach = |j: usize, r: usize| root.earliest_start(p, j, r, p.now);
    for strategy in &p.strategies {
        for &j in &strategy.topological {
            if let Some(f) = fixed[j] {
                (earliest[j], latest[j]) = (f.start, f.start);
                continue;
            }
            let sub = &p.subtasks[j];
            let reach = assign[sub.group].iter().map(|&(r, _)| reach(j, r)).fold(f64::INFINITY, f64::min);
            earliest[j] =
                sub.after.iter().fold(reach.max(p.now), |e, &a| e.max(earliest[a] + p.subtasks[a].duration));
        }
        for &j in strategy.topological.iter().rev() {
            if fixed[j].is_none() {
                let sub = &p.subtasks[j];
                latest[j] = sub.successors.iter().fold(horizon, |l, &k| l.min(latest[k])) - sub.duration;
            }
        }
    }
    let start: Vec<usize> = (0..n).map(|j| model.continuous(earliest[j], latest[j], 0.0)).collect();
    // The switch size that relaxes `s_second - s_first >= gap` entirely.
    let switch = |first: usize, second: usize, gap: f64| (gap + latest[first] - earliest[second]).max(0.0);
    let var_of =
        |j: usize, r: usize| assign[p.subtasks[j].group].iter().find(|&&(q, _)| q == r).map(|&(_, v)| v);
    for (j, sub) in p.subtasks.iter().enumerate() {
        model.constraint(&[(c, 1.0), (start[j], -1.0)], Sense::Ge, sub.duration);
        if fixed[j].is_some() {
            continue;
        }
        for &a in &sub.after {
            model.constraint(&[(start[j], 1.0), (start[a], -1.0)], Sense::Ge, p.subtasks[a].duration);
        }
        for &(r, x) in &assign[sub.group] {
            model.constraint(&[(start[j], 1.0), (x, -reach(j, r))], Sense::Ge, 0.0);
        }
    }
    // Workload: each robot's subtasks, with the least travel into each, fit before C.
    for r in 0..p.robots.len() {
        let mut terms = vec![(c, -1.0)];
        for &j in &unfixed {
            let Some(x) = var_of(j, r) else { continue };
            let least_in = unfixed
                .iter()
                .filter(|&&k| k != j && var_of(k, r).is_some())
                .map(|&k| p.travel_time(r, Some(k), j))
                .fold(p.travel_time(r, root.robot_last[r], j), f64::min);
            terms.push((x, p.subtasks[j].duration + least_in));
        }
        if terms.len() > 1 {
            model.constraint(&terms, Sense::Le, -root.robot_free[r]);
        }
    }
    // Sequencing on a shared robot, in the order `after` implies when it does.
    let precedes = after_closure(p);
    for (a, &j) in unfixed.iter().enumerate() {
        for &k in &unfixed[a + 1..] {
            let common: Vec<(usize, usize, usize)> = assign[p.subtasks[j].group]
                .iter()
                .filter_map(|&(r, xj)| var_of(k, r).map(|xk| (r, xj, xk)))
                .collect();
            if common.is_empty() {
                continue;
            }
            let (dj, dk) = (p.subtasks[j].duration, p.subtasks[k].duration);
            let ordered = if precedes[j * n + k] {
                Some((j, k))
            } else if precedes[k * n + j] {
                Some((k, j))
            } else {
                None
            };
            if let Some((first, second)) = ordered {
                let d = p.subtasks[first].duration;
                for &(r, xj, xk) in &common {
                    let gap = d + p.travel_time(r, Some(first), second);
                    let m = switch(first, second, gap);
                    let terms = [(start[second], 1.0), (start[first], -1.0), (xj, -m), (xk, -m)];
                    model.constraint(&terms, Sense::Ge, gap - 2.0 * m);
                }
                continue;
            }
            let o = model.binary(0.0);
            for &(r, xj, xk) in &common {
                let gap = dj + p.travel_time(r, Some(j), k);
                let m = switch(j, k, gap);
                let forward = [(start[k], 1.0), (start[j], -1.0), (xj, -m), (xk, -m), (o, -m)];
                model.constraint(&forward, Sense::Ge, gap - 3.0 * m);
                let gap = dk + p.travel_time(r, Some(k), j);
                let m = switch(k, j, gap);
                let backward = [(start[j], 1.0), (start[k], -1.0), (xj, -m), (xk, -m), (o, m)];
                model.constraint(&backward, Sense::Ge, gap - 2.0 * m);
            }
        }
    }
    // Task-level rules on windows: first start and last end of each task.
    let roots = |t: usize| &p.strategies[p.tasks[t].strategies.start].roots;
    let soonest = |t: usize| roots(t).iter().map(|&j| earliest[j]).fold(horizon, f64::min);
    let members = |t: usize| p.strategies[p.tasks[t].strategies.start].subtasks.clone();
    for &(before, after, kind) in &p.precedences {
        match kind {
            PrecedenceKind::StartStart => {
                let first = roots(before);
                // Which of `before`'s roots starts first, when it has several.
                let chooser: Vec<Option<usize>> = if first.len() == 1 {
                    vec![None]
                } else {
                    let z: Vec<Option<usize>> = first.iter().map(|_| Some(model.binary(0.0))).collect();
                    let terms: Vec<(usize, f64)> = z.iter().flatten().map(|&v| (v, 1.0)).collect();
                    model.constraint(&terms, Sense::Eq, 1.0);
                    z
                };
                for (&rho, z) in first.iter().zip(&chooser) {
                    for &k in roots(after) {
                        match z {
                            None => model.constraint(&[(start[k], 1.0), (start[rho], -1.0)], Sense::Ge, 0.0),
                            Some(z) => {
                                let m = switch(rho, k, 0.0);
                                model.constraint(
                                    &[(start[k], 1.0), (start[rho], -1.0), (*z, -m)],
                                    Sense::Ge,
                                    -m,
                                );
                            }
                        }
                    }
                }
            }
            PrecedenceKind::EndStart => {
                for j in members(before) {
                    for &k in roots(after) {
                        model.constraint(
                            &[(start[k], 1.0), (start[j], -1.0)],
                            Sense::Ge,
                            p.subtasks[j].duration,
                        );
                    }
                }
            }
        }
    }
    for &(a, b) in &p.exclusions {
        let window = |t: usize, model: &mut Model| {
            let (first, last) =
                (model.continuous(soonest(t), horizon, 0.0), model.continuous(0.0, horizon, 0.0));
            for &j in roots(t) {
                model.constraint(&[(first, 1.0), (start[j], -1.0)], Sense::Le, 0.0);
            }
            for j in members(t) {
                model.constraint(&[(last, 1.0), (start[j], -1.0)], Sense::Ge, p.subtasks[j].duration);
            }
            (first, last)
        };
        let (sa, ea) = window(a, &mut model);
        let (sb, eb) = window(b, &mut model);
        let w = model.binary(0.0);
        model.set_priority(w, 2);
        // w = 1: a before b; w = 0: b before a.
        let (ma, mb) = (horizon - soonest(b), horizon - soonest(a));
        model.constraint(&[(ea, 1.0), (sb, -1.0), (w, ma)], Sense::Le, ma);
        model.constraint(&[(eb, 1.0), (sa, -1.0), (w, -mb)], Sense::Le, 0.0);
    }
    TimingModel { model, assign, start }
}

/// `precedes[j * n + k]`: k waits, through `after`, for j.
fn after_closure(p: &Problem) -> Vec<bool> {
    let n = p.subtasks.len();
    let mut precedes = vec![false; n * n];
    for strategy in &p.strategies {
        for &k in &strategy.topological {
            for &a in &p.subtasks[k].after {
                precedes[a * n + k] = true;
                for j in strategy.subtasks.clone() {
                    if precedes[j * n + a] {
                        precedes[j * n + k] = true;
                    }
                }
            }
        }
    }
    precedes
}

/// The plan that gives each group `robot[group]` and places subtasks, as
/// early as the rules allow, in the order of `key` (each robot's sequence
/// is that order); `None` if the rules hold some subtask back for good.
fn replay(p: &Problem, robot: &[usize], key: &[f64]) -> Option<Partial> {
    let mut partial = Partial::new(p);
    let mut order: Vec<usize> = (0..p.subtasks.len()).filter(|&j| !partial.is_placed(j)).collect();
    order.sort_by(|&a, &b| key[a].total_cmp(&key[b]).then(a.cmp(&b)));
    while !order.is_empty() {
        let next = order.iter().position(|&j| {
            let sub = &p.subtasks[j];
            sub.after.iter().all(|&a| partial.is_placed(a)) && partial.task_release(p, sub.task).is_some()
        })?;
        let j = order.remove(next);
        let sub = &p.subtasks[j];
        let release = sub.after.iter().fold(partial.task_release(p, sub.task)?, |r, &a| {
            r.max(partial.start[a] + p.subtasks[a].duration)
        });
        let r = robot[sub.group];
        let start = partial.earliest_start(p, j, r, release);
        partial.place(p, j, r, start);
    }
    Some(partial)
}

/// What one node's MILP gave.
struct NodeResult {
    /// The best plan of makespan below the `upper` it was given.
    best: Option<Partial>,
    /// A lower bound on the makespan of every plan of the node's problem.
    bound: f64,
    complete: bool,
    nodes: u64,
}

/// Solves the timing MILP of `p` (one strategy per task) for plans better
/// than `upper`, until `deadline`.
fn solve_node(p: &Problem, upper: f64, deadline: Instant) -> NodeResult {
    // The priority rules first: a plan of this node's problem caps its horizon.
    let mut best = Some(best_rule(p).1).filter(|partial| makespan(partial) < upper - EPS);
    let cutoff = best.as_ref().map_or(upper, makespan);
    if !cutoff.is_finite() {
        return NodeResult { best: None, bound: f64::INFINITY, complete: true, nodes: 0 };
    }
    let timing = timing_model(p, cutoff + EPS);
    let limits = Limits { deadline: Some(deadline), cutoff, ..Limits::default() };
    let solved = milp::solve(&timing.model, limits, |x| {
        let robot: Vec<usize> = timing
            .assign
            .iter()
            .map(|vars| {
                vars.iter().max_by(|a, b| x[a.1].total_cmp(&x[b.1]).then(b.0.cmp(&a.0))).map_or(NONE, |v| v.0)
            })
            .collect();
        let key: Vec<f64> = timing.start.iter().map(|&v| x[v]).collect();
        let partial = replay(p, &robot, &key)?;
        let m = makespan(&partial);
        if m < best.as_ref().map_or(upper, makespan) - EPS {
            best = Some(partial);
        }
        Some(m)
    });
    // Below the cutoff the MILP's bound holds; at or above it, the cutoff is
    // this node's plan or `upper`, and the MILP's bound is no higher.
    NodeResult { best, bound: solved.bound, complete: solved.complete, nodes: solved.nodes }
}

/// An open node of the strategy search.
struct Choice {
    bound: f64,
    /// (task, global strategy) for the first tasks in precedence order.
    chosen: Vec<(usize, usize)>,
}

impl PartialEq for Choice {
    fn eq(&self, other: &Choice) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Choice {}
impl PartialOrd for Choice {
    fn partial_cmp(&self, other: &Choice) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Choice {
    /// Least bound first, then the deepest, then the first strategies.
    fn cmp(&self, other: &Choice) -> Ordering {
        other
            .bound
            .total_cmp(&self.bound)
            .then(self.chosen.len().cmp(&other.chosen.len()))
            .then(other.chosen.cmp(&self.chosen))
    }
}

/// The paper's search, within `options.time_limit` (warm starts, targets
/// and patience are the hybrid solver's; this one ignores them).
pub fn solve(
    problem: &Problem,
    options: &Options,
    mut progress: impl FnMut(&Progress),
) -> Result<Outcome, InstanceError> {
    let started = Instant::now();
    let deadline = started + options.time_limit;
    let root_bound = root_bound(problem, &Bounds::new(problem));
    let (genome, partial) = best_rule(problem);
    let greedy_makespan = makespan(&partial);
    if !greedy_makespan.is_finite() {
        return Err(InstanceError::NoSchedule(
            "the list scheduler got stuck: the precedences and exclusions cannot all hold".into(),
        ));
    }
    // Local search improves the incumbent the tree prunes against.
    let mut improver = Improver::new(problem, genome, options.seed);
    let mut moves = 0;
    while moves < WARM_MOVES && (moves % 256 != 0 || Instant::now() < deadline) {
        improver.step();
        moves += 1;
    }
    let mut best = improver.best_plan();
    let mut found_after = started.elapsed();
    let mut nodes = 0;
    let report = |best: &Plan, bound: f64, nodes: u64, phase, progress: &mut dyn FnMut(&Progress)| {
        progress(&Progress {
            makespan: best.makespan,
            bound,
            nodes,
            moves,
            elapsed: started.elapsed(),
            phase,
        })
    };
    report(&best, root_bound, nodes, "local search", &mut progress);
    // Started tasks keep the strategy of their fixed subtasks.
    let mut started_with: Vec<Option<usize>> = vec![None; problem.tasks.len()];
    for f in &problem.fixed {
        let sub = &problem.subtasks[f.subtask];
        started_with[sub.task] = Some(sub.strategy);
    }
    let allowed = |t: usize| -> Vec<usize> {
        match started_with[t] {
            Some(s) => vec![s],
            None => problem.tasks[t].strategies.clone().collect(),
        }
    };
    // Started tasks first (a started task's predecessors have started), so
    // a node's restricted problem knows every robot's fixed work.
    let (first, rest): (Vec<usize>, Vec<usize>) =
        problem.task_order.iter().partition(|&&t| started_with[t].is_some());
    let order: Vec<usize> = first.into_iter().chain(rest).collect();
    let mut open = BinaryHeap::from([Choice { bound: root_bound, chosen: Vec::new() }]);
    // The least bound of what was left unproved (stopped by the deadline, or a MILP floor).
    let mut unproved = f64::INFINITY;
    'search: while let Some(node) = open.pop() {
        if node.bound >= best.makespan - EPS {
            open.clear();
            break;
        }
        let t = order[node.chosen.len()];
        for s in allowed(t) {
            if Instant::now() >= deadline {
                unproved = unproved.min(node.bound);
                break 'search;
            }
            let mut chosen = node.chosen.clone();
            chosen.push((t, s));
            let Ok(restricted) = restrict(problem, &chosen) else {
                // Not expected (every part of a valid problem is valid); the
                // subtree stays open rather than being ruled out.
                unproved = unproved.min(node.bound);
                continue;
            };
            let leaf = chosen.len() == problem.tasks.len();
            let result = solve_node(&restricted.problem, best.makespan, deadline);
            nodes += result.nodes;
            let bound = result.bound.max(node.bound);
            if leaf && let Some(partial) = &result.best {
                let plan = restricted.plan(problem, partial);
                if plan.makespan < best.makespan - EPS {
                    best = plan;
                    found_after = started.elapsed();
                    report(&best, root_bound, nodes, "strategy milp", &mut progress);
                }
            }
            if leaf && result.bound < best.makespan * (1.0 - LP_TOLERANCE) - EPS {
                // The MILP's bound is below every plan replayed from it by
                // more than an LP's tolerance: it stays the proof's floor.
                unproved = unproved.min(bound);
            }
            if !result.complete && Instant::now() >= deadline {
                // This node's other children are unexplored: its bound stays open.
                unproved = unproved.min(node.bound);
                break 'search;
            }
            if !leaf && bound < best.makespan - EPS {
                open.push(Choice { bound, chosen });
            }
        }
    }
    let open_bound = open.iter().map(|c| c.bound).fold(unproved, f64::min);
    let bound = open_bound.min(best.makespan).max(root_bound.min(best.makespan));
    let status = if best.makespan <= bound + EPS { Status::Optimal } else { Status::Feasible };
    report(&best, bound, nodes, "done", &mut progress);
    Ok(Outcome {
        plan: best,
        bound,
        status,
        nodes,
        moves,
        elapsed: started.elapsed(),
        greedy_makespan,
        found_after,
    })
}
