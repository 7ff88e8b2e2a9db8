//! A small mixed-integer linear programming solver: branch-and-bound over
//! LP relaxations, each LP solved with clarabel. clarabel is an
//! interior-point method, so an LP's value is taken less a margin for its
//! tolerance wherever it serves as a bound, and integrality is judged to a
//! tolerance. Variables that branching has fixed are substituted out before
//! each LP is built, so deep nodes solve small LPs.
//!
//! Nodes are explored depth first (the nearer rounding first) until a
//! solution is known, then best bound first. The caller may pass a cutoff
//! (only solutions below it are wanted) and a rounding that turns an LP
//! solution into the value of a solution of its own problem (a plan built
//! from it, say); both prune like a solution found here.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};

/// How a constraint's left side compares with its right side.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sense {
    Le,
    Ge,
    Eq,
}

/// A model: minimise `objective · x` subject to the constraints and bounds.
#[derive(Clone, Debug, Default)]
pub struct Model {
    lower: Vec<f64>,
    upper: Vec<f64>,
    integer: Vec<bool>,
    /// Branching goes to the fractional variables of highest priority first.
    priority: Vec<u8>,
    objective: Vec<f64>,
    rows: Vec<Row>,
}

#[derive(Clone, Debug)]
struct Row {
    terms: Vec<(usize, f64)>,
    sense: Sense,
    rhs: f64,
}

impl Model {
    pub fn new() -> Model {
        Model::default()
    }

    /// A continuous variable in `[lower, upper]` (either may be infinite).
    pub fn continuous(&mut self, lower: f64, upper: f64, cost: f64) -> usize {
        self.variable(lower, upper, cost, false)
    }

    /// An integer variable in `[lower, upper]`.
    pub fn integer(&mut self, lower: f64, upper: f64, cost: f64) -> usize {
        self.variable(lower.ceil(), upper.floor(), cost, true)
    }

    /// A 0-1 variable.
    pub fn binary(&mut self, cost: f64) -> usize {
        self.integer(0.0, 1.0, cost)
    }

    fn variable(&mut self, lower: f64, upper: f64, cost: f64, integer: bool) -> usize {
        self.lower.push(lower);
        self.upper.push(upper);
        self.integer.push(integer);
        self.priority.push(0);
        self.objective.push(cost);
        self.lower.len() - 1
    }

    /// Adds `sum(terms) sense rhs`; repeated variables are summed.
    pub fn constraint(&mut self, terms: &[(usize, f64)], sense: Sense, rhs: f64) {
        let mut merged: Vec<(usize, f64)> = Vec::with_capacity(terms.len());
        for &(v, a) in terms {
            match merged.iter_mut().find(|(w, _)| *w == v) {
                Some(entry) => entry.1 += a,
                None => merged.push((v, a)),
            }
        }
        merged.retain(|&(_, a)| a != 0.0);
        self.rows.push(Row { terms: merged, sense, rhs });
    }

    /// Branch on `v` before fractional variables of lower priority (all
    /// start at 0): decisions that give the others their meaning go first.
    pub fn set_priority(&mut self, v: usize, priority: u8) {
        self.priority[v] = priority;
    }

    pub fn variables(&self) -> usize {
        self.lower.len()
    }

    pub fn constraints(&self) -> usize {
        self.rows.len()
    }

    /// The objective's value at `x`.
    pub fn value(&self, x: &[f64]) -> f64 {
        self.objective.iter().zip(x).map(|(c, v)| c * v).sum()
    }
}

/// When to stop, and what is already known.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    pub deadline: Option<Instant>,
    pub max_nodes: u64,
    /// Only solutions of value below this are wanted.
    pub cutoff: f64,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits { deadline: None, max_nodes: u64::MAX, cutoff: f64::INFINITY }
    }
}

/// What branch-and-bound found.
#[derive(Clone, Debug)]
pub struct Solved {
    /// The best integral solution found here, with its value.
    pub best: Option<(f64, Vec<f64>)>,
    /// A proven lower bound on every solution (the least of the best value
    /// found, the cutoff and the open nodes' bounds; once the tree is
    /// exhausted, the best value or the cutoff, infinite when there was no
    /// cutoff and nothing is feasible).
    pub bound: f64,
    /// True when the tree was exhausted (no limit stopped it, and clarabel
    /// answered for every part of it).
    pub complete: bool,
    pub nodes: u64,
}

const INTEGRAL: f64 = 1e-5;
const FIXED: f64 = 1e-9;
const FEASIBLE: f64 = 1e-7;

/// One open node: the bound changes from the root, and its LP's bound.
struct Node {
    bound: f64,
    depth: usize,
    /// Order of creation, for a total order (reproducible runs).
    id: u64,
    changes: Vec<(usize, f64, f64)>,
    /// Explored depth first (before any solution is known).
    diving: bool,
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
    /// The heap pops the greatest: when diving the deepest, newest; else the
    /// least bound, then the deepest.
    fn cmp(&self, other: &Node) -> Ordering {
        if self.diving {
            self.depth.cmp(&other.depth).then(self.id.cmp(&other.id))
        } else {
            other.bound.total_cmp(&self.bound).then(self.depth.cmp(&other.depth)).then(other.id.cmp(&self.id))
        }
    }
}

/// An LP relaxation's answer.
enum Relaxation {
    Infeasible,
    /// A bound (value less the tolerance margin), the point, and which
    /// variables matter there (those in a constraint that can still bind,
    /// or with a cost): the others are not branched on.
    Solved(f64, Vec<f64>, Vec<bool>),
    /// clarabel gave no answer: nothing can be pruned here.
    Unknown,
}

/// Solves `model` by branch-and-bound. `rounding` sees each LP solution and
/// may return the value of a solution the caller built from it.
pub fn solve(model: &Model, limits: Limits, mut rounding: impl FnMut(&[f64]) -> Option<f64>) -> Solved {
    let mut incumbent = limits.cutoff;
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut open = BinaryHeap::new();
    let mut next_id = 0;
    let mut diving = incumbent.is_infinite();
    open.push(Node { bound: f64::NEG_INFINITY, depth: 0, id: 0, changes: Vec::new(), diving });
    // Once anything is known, the open nodes are re-ordered best bound first.
    let settle = |open: &mut BinaryHeap<Node>, diving: &mut bool| {
        if std::mem::replace(diving, false) {
            let rest: Vec<Node> = open.drain().map(|n| Node { diving: false, ..n }).collect();
            open.extend(rest);
        }
    };
    let mut nodes = 0;
    let mut lower = model.lower.clone();
    let mut upper = model.upper.clone();
    // Subtrees clarabel could not answer for: their bounds stay open.
    let mut lost = f64::INFINITY;
    let prune = |bound: f64, incumbent: f64| {
        incumbent.is_finite() && bound >= incumbent - 1e-9 * (1.0 + incumbent.abs())
    };
    while let Some(node) = open.pop() {
        if prune(node.bound, incumbent) {
            if diving {
                continue;
            }
            // Best first: every other open node is at least as bad.
            open.clear();
            break;
        }
        let stop = nodes >= limits.max_nodes || limits.deadline.is_some_and(|d| Instant::now() >= d);
        if stop {
            open.push(node);
            break;
        }
        nodes += 1;
        lower.copy_from_slice(&model.lower);
        upper.copy_from_slice(&model.upper);
        for &(v, lo, hi) in &node.changes {
            lower[v] = lo;
            upper[v] = hi;
        }
        let (bound, x, relevant) = match relax(model, &lower, &upper) {
            Relaxation::Infeasible => continue,
            Relaxation::Solved(bound, x, relevant) => (bound.max(node.bound), Some(x), relevant),
            Relaxation::Unknown => (node.bound, None, vec![true; model.variables()]),
        };
        if prune(bound, incumbent) {
            continue;
        }
        if let Some(x) = &x
            && let Some(value) = rounding(x)
        {
            incumbent = incumbent.min(value);
            settle(&mut open, &mut diving);
            if prune(bound, incumbent) {
                continue;
            }
        }
        let branch = match &x {
            Some(x) => most_fractional(model, x, &relevant, &lower, &upper),
            // No point to go by: split the first unfixed integer variable.
            None => (0..model.variables())
                .find(|&v| model.integer[v] && upper[v] - lower[v] > 0.5)
                .map(|v| (v, (lower[v] + upper[v]) / 2.0)),
        };
        let Some((v, at)) = branch else {
            let Some(x) = x else {
                // Every integer fixed and no answer: this part stays unknown.
                lost = lost.min(bound);
                continue;
            };
            // Integral to the tolerance: fix the integers where they round
            // to and solve for the continuous part again, so a point that
            // bends a constraint by the tolerance never becomes the best.
            for (v, &integer) in model.integer.iter().enumerate() {
                if integer {
                    (lower[v], upper[v]) = (x[v].round(), x[v].round());
                }
            }
            match relax(model, &lower, &upper) {
                Relaxation::Solved(_, exact, _) => {
                    let value = model.value(&exact);
                    if value < incumbent {
                        incumbent = value;
                        best = Some((value, exact));
                        settle(&mut open, &mut diving);
                    }
                }
                Relaxation::Infeasible => {}
                Relaxation::Unknown => lost = lost.min(bound),
            }
            continue;
        };
        let down = (v, lower[v], at.floor());
        let up = (v, at.floor() + 1.0, upper[v]);
        // The nearer rounding is explored first when diving (pushed last).
        let up_first = at - at.floor() >= 0.5;
        let children = if up_first { [down, up] } else { [up, down] };
        for change in children {
            next_id += 1;
            let mut changes = node.changes.clone();
            changes.push(change);
            open.push(Node { bound, depth: node.depth + 1, id: next_id, changes, diving });
        }
    }
    let complete = open.is_empty() && lost.is_infinite();
    let open_bound = open.iter().map(|n| n.bound).fold(lost, f64::min);
    let bound = if complete { incumbent } else { open_bound.min(incumbent) };
    Solved { best, bound, complete, nodes }
}

/// The integer variable farthest from an integer, with its value.
fn most_fractional(
    model: &Model,
    x: &[f64],
    relevant: &[bool],
    lower: &[f64],
    upper: &[f64],
) -> Option<(usize, f64)> {
    let mut chosen: Option<(usize, f64, (u8, f64))> = None;
    for v in 0..model.variables() {
        if !model.integer[v] || !relevant[v] || upper[v] - lower[v] < 0.5 {
            continue;
        }
        let value = x[v].clamp(lower[v], upper[v]);
        let fraction = (value - value.round()).abs();
        let rank = (model.priority[v], fraction);
        let better = chosen.is_none_or(|(_, _, (p, f))| rank.0 > p || (rank.0 == p && fraction > f + 1e-12));
        if fraction > INTEGRAL && better {
            chosen = Some((v, value, rank));
        }
    }
    chosen.map(|(v, value, _)| (v, value))
}

/// The LP relaxation under the given bounds, fixed variables substituted.
fn relax(model: &Model, lower: &[f64], upper: &[f64]) -> Relaxation {
    let n = model.variables();
    if (0..n).any(|v| lower[v] > upper[v] + FIXED) {
        return Relaxation::Infeasible;
    }
    let fixed = |v: usize| upper[v] - lower[v] <= FIXED;
    // Free variables get LP columns.
    let free: Vec<usize> = (0..n).filter(|&v| !fixed(v)).collect();
    let mut column = vec![usize::MAX; n];
    for (c, &v) in free.iter().enumerate() {
        column[v] = c;
    }
    let constant: f64 = (0..n).filter(|&v| fixed(v)).map(|v| model.objective[v] * lower[v]).sum();
    let mut relevant: Vec<bool> = model.objective.iter().map(|&c| c != 0.0).collect();
    let (mut eq_rows, mut ineq_rows) = (Vec::new(), Vec::new());
    for row in &model.rows {
        let mut rhs = row.rhs;
        let mut terms = Vec::new();
        // The left side's range over the box of free variables.
        let (mut least, mut most) = (0.0, 0.0);
        for &(v, a) in &row.terms {
            if fixed(v) {
                rhs -= a * lower[v];
            } else {
                terms.push((column[v], a));
                let (at_lower, at_upper) = (a * lower[v], a * upper[v]);
                least += at_lower.min(at_upper);
                most += at_lower.max(at_upper);
            }
        }
        // A constraint that holds everywhere in the box constrains nothing
        // (a big-M disjunction whose switch is off).
        let slack = FEASIBLE * (1.0 + rhs.abs());
        let redundant = match row.sense {
            Sense::Le => most <= rhs - slack,
            Sense::Ge => least >= rhs + slack,
            Sense::Eq => false,
        };
        if redundant && !terms.is_empty() {
            continue;
        }
        for &(v, _) in &row.terms {
            relevant[v] = true;
        }
        if terms.is_empty() {
            let scale = 1.0 + row.rhs.abs();
            let holds = match row.sense {
                Sense::Le => 0.0 <= rhs + FEASIBLE * scale,
                Sense::Ge => 0.0 >= rhs - FEASIBLE * scale,
                Sense::Eq => rhs.abs() <= FEASIBLE * scale,
            };
            if !holds {
                return Relaxation::Infeasible;
            }
            continue;
        }
        match row.sense {
            Sense::Le => ineq_rows.push((terms, rhs)),
            Sense::Ge => ineq_rows.push((terms.into_iter().map(|(c, a)| (c, -a)).collect(), -rhs)),
            Sense::Eq => eq_rows.push((terms, rhs)),
        }
    }
    for (c, &v) in free.iter().enumerate() {
        if upper[v].is_finite() {
            ineq_rows.push((vec![(c, 1.0)], upper[v]));
        }
        if lower[v].is_finite() {
            ineq_rows.push((vec![(c, -1.0)], -lower[v]));
        }
    }
    let mut x = lower.to_vec();
    if free.is_empty() {
        return Relaxation::Solved(constant, x, relevant);
    }
    let (mut rows, mut cols, mut vals, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (r, (terms, rhs)) in eq_rows.iter().chain(&ineq_rows).enumerate() {
        for &(c, a) in terms {
            rows.push(r);
            cols.push(c);
            vals.push(a);
        }
        b.push(*rhs);
    }
    let m = b.len();
    let a = CscMatrix::new_from_triplets(m, free.len(), rows, cols, vals);
    let p = CscMatrix::zeros((free.len(), free.len()));
    let q: Vec<f64> = free.iter().map(|&v| model.objective[v]).collect();
    let cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(eq_rows.len()), NonnegativeConeT(ineq_rows.len())];
    let Ok(settings) = DefaultSettingsBuilder::default().verbose(false).max_iter(200).build() else {
        return Relaxation::Unknown;
    };
    let Ok(mut solver) = DefaultSolver::new(&p, &q, &a, &b, &cones, settings) else {
        return Relaxation::Unknown;
    };
    solver.solve();
    match solver.solution.status {
        status @ (SolverStatus::Solved | SolverStatus::AlmostSolved) => {
            let solution = &solver.solution;
            let value = solution.obj_val_dual.min(solution.obj_val) + constant;
            if !value.is_finite() {
                return Relaxation::Unknown;
            }
            for (c, &v) in free.iter().enumerate() {
                x[v] = solution.x[c].clamp(lower[v], upper[v]);
            }
            // At reduced accuracy the point still guides branching, but its
            // value bounds nothing.
            let bound = if status == SolverStatus::Solved {
                value - 1e-6 * (1.0 + value.abs())
            } else {
                f64::NEG_INFINITY
            };
            Relaxation::Solved(bound, x, relevant)
        }
        SolverStatus::PrimalInfeasible => Relaxation::Infeasible,
        _ => Relaxation::Unknown,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Every integer point of a pure integer program, the least value.
    fn brute_force(model: &Model) -> Option<f64> {
        let n = model.variables();
        let mut point: Vec<f64> = model.lower.clone();
        let mut best: Option<f64> = None;
        loop {
            let holds = model.rows.iter().all(|row| {
                let lhs: f64 = row.terms.iter().map(|&(v, a)| a * point[v]).sum();
                match row.sense {
                    Sense::Le => lhs <= row.rhs + 1e-9,
                    Sense::Ge => lhs >= row.rhs - 1e-9,
                    Sense::Eq => (lhs - row.rhs).abs() <= 1e-9,
                }
            });
            if holds {
                let value = model.value(&point);
                best = Some(best.map_or(value, |b: f64| b.min(value)));
            }
            let mut v = 0;
            loop {
                if v == n {
                    return best;
                }
                if point[v] < model.upper[v] {
                    point[v] += 1.0;
                    break;
                }
                point[v] = model.lower[v];
                v += 1;
            }
        }
    }

    #[test]
    fn a_knapsack_is_solved_exactly() {
        // Maximise 5a + 4b + 3c with 2a + 3b + c <= 5 over binaries: the LP
        // relaxation takes c, a and two thirds of b; the optimum is a and b.
        let mut model = Model::new();
        let (a, b, c) = (model.binary(-5.0), model.binary(-4.0), model.binary(-3.0));
        model.constraint(&[(a, 2.0), (b, 3.0), (c, 1.0)], Sense::Le, 5.0);
        let solved = solve(&model, Limits::default(), |_| None);
        let (value, x) = solved.best.expect("feasible");
        assert!((value + 9.0).abs() < 1e-6, "{value}");
        assert_eq!(x.iter().map(|v| v.round() as i32).collect::<Vec<_>>(), [1, 1, 0]);
        assert!(solved.complete);
        assert!((solved.bound - value).abs() < 1e-6);
    }

    #[test]
    fn a_mixed_model_gets_its_continuous_part_solved_exactly() {
        // min y with y >= |x - 2.4| for an integer x in 0..=5: x = 2, y = 0.4.
        let mut model = Model::new();
        let x = model.integer(0.0, 5.0, 0.0);
        let y = model.continuous(0.0, 10.0, 1.0);
        model.constraint(&[(y, 1.0), (x, 1.0)], Sense::Ge, 2.4);
        model.constraint(&[(y, 1.0), (x, -1.0)], Sense::Ge, -2.4);
        let solved = solve(&model, Limits::default(), |_| None);
        let (value, point) = solved.best.expect("feasible");
        assert!((value - 0.4).abs() < 1e-6, "{value}");
        assert_eq!(point[x], 2.0);
        assert!(solved.complete && (solved.bound - 0.4).abs() < 1e-6);
    }

    #[test]
    fn an_infeasible_model_has_no_solution_and_an_infinite_bound() {
        let mut model = Model::new();
        let x = model.integer(0.0, 3.0, 1.0);
        // 2x = 3 has no integer solution; its LP relaxation has one.
        model.constraint(&[(x, 2.0)], Sense::Eq, 3.0);
        let solved = solve(&model, Limits::default(), |_| None);
        assert!(solved.best.is_none());
        assert!(solved.complete);
        assert!(solved.bound.is_infinite());
    }

    #[test]
    fn a_cutoff_below_the_optimum_prunes_everything_and_is_the_bound() {
        let mut model = Model::new();
        let x = model.integer(0.0, 10.0, 1.0);
        model.constraint(&[(x, 1.0)], Sense::Ge, 3.5);
        let solved = solve(&model, Limits { cutoff: 2.0, ..Limits::default() }, |_| None);
        assert!(solved.best.is_none());
        assert_eq!(solved.bound, 2.0);
        let solved = solve(&model, Limits::default(), |_| None);
        assert!((solved.best.unwrap().0 - 4.0).abs() < 1e-6);
    }

    #[test]
    fn a_node_limit_stops_early_with_a_bound_below_the_optimum() {
        let mut model = Model::new();
        let vars: Vec<usize> = (0..6).map(|_| model.binary(-1.0)).collect();
        let terms: Vec<(usize, f64)> = vars.iter().map(|&v| (v, 2.0)).collect();
        model.constraint(&terms, Sense::Le, 7.0);
        let solved = solve(&model, Limits { max_nodes: 1, ..Limits::default() }, |_| None);
        assert!(!solved.complete);
        assert!(solved.bound <= -3.0 + 1e-6);
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        /// Random small integer programs: the optimum is the brute force's.
        #[test]
        fn small_integer_programs_match_brute_force(
            costs in proptest::collection::vec(-5i32..=5, 3..=4),
            rows in proptest::collection::vec(
                (proptest::collection::vec(-4i32..=4, 4), 0u8..3, -6i32..=10), 1..=4),
        ) {
            let mut model = Model::new();
            let vars: Vec<usize> = costs.iter().map(|&c| model.integer(0.0, 3.0, f64::from(c))).collect();
            for (coefs, sense, rhs) in &rows {
                let terms: Vec<(usize, f64)> =
                    vars.iter().zip(coefs).map(|(&v, &a)| (v, f64::from(a))).collect();
                let sense = [Sense::Le, Sense::Ge, Sense::Eq][usize::from(*sense)];
                model.constraint(&terms, sense, f64::from(*rhs));
            }
            let expected = brute_force(&model);
            let solved = solve(&model, Limits::default(), |_| None);
            prop_assert!(solved.complete);
            match expected {
                None => prop_assert!(solved.best.is_none(), "found {:?}", solved.best),
                Some(optimum) => {
                    let (value, _) = solved.best.clone().expect("a solution");
                    prop_assert!((value - optimum).abs() < 1e-5, "{} vs {}", value, optimum);
                    prop_assert!(solved.bound <= optimum + 1e-5);
                }
            }
        }
    }
}
