//! The root LP bound, solved with clarabel: strategies chosen fractionally,
//! subtasks split over capable robots (same-robot groups split alike), each
//! robot's work (durations plus the least travel into each subtask) at most
//! C, and each task's chosen strategies' critical paths at most C; minimise
//! C. Every schedule gives a feasible point, so the optimum (its dual value,
//! less a safety margin for the interior-point tolerance) is a lower bound.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};

use super::bound::Bounds;
use super::problem::Problem;

/// The LP bound, or 0 when clarabel does not reach an answer.
pub fn load_bound(problem: &Problem, bounds: &Bounds) -> f64 {
    let ns = problem.strategies.len();
    // Variables: x (one per strategy), y (one per subtask and capable robot), C.
    let mut y_index = Vec::with_capacity(problem.subtasks.len());
    let mut next = ns;
    for sub in &problem.subtasks {
        y_index.push(next);
        next += sub.capable.len();
    }
    let c = next;
    let n = c + 1;
    let (mut rows, mut cols, mut vals, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut row = 0;
    let mut entry = |r: usize, col: usize, v: f64, rows: &mut Vec<usize>| {
        rows.push(r);
        cols.push(col);
        vals.push(v);
    };
    // Equalities: one strategy per task; each subtask split as its strategy.
    for task in &problem.tasks {
        for s in task.strategies.clone() {
            entry(row, s, 1.0, &mut rows);
        }
        b.push(1.0);
        row += 1;
    }
    for (j, sub) in problem.subtasks.iter().enumerate() {
        for k in 0..sub.capable.len() {
            entry(row, y_index[j] + k, 1.0, &mut rows);
        }
        entry(row, sub.strategy, -1.0, &mut rows);
        b.push(0.0);
        row += 1;
    }
    for group in problem.groups.iter().filter(|g| g.len() > 1) {
        let first = group[0];
        for &j in &group[1..] {
            for k in 0..problem.subtasks[j].capable.len() {
                entry(row, y_index[j] + k, 1.0, &mut rows);
                entry(row, y_index[first] + k, -1.0, &mut rows);
                b.push(0.0);
                row += 1;
            }
        }
    }
    let equalities = row;
    // Inequalities: robot loads, task critical paths, and every variable >= 0.
    for r in 0..problem.robots.len() {
        for (j, sub) in problem.subtasks.iter().enumerate() {
            if let Ok(k) = sub.capable.binary_search(&r) {
                entry(row, y_index[j] + k, bounds.cost_on(problem, j, r), &mut rows);
            }
        }
        entry(row, c, -1.0, &mut rows);
        b.push(0.0);
        row += 1;
    }
    let finish = bounds.strategy_finish_at_root(problem);
    for task in &problem.tasks {
        for s in task.strategies.clone() {
            entry(row, s, finish[s], &mut rows);
        }
        entry(row, c, -1.0, &mut rows);
        b.push(0.0);
        row += 1;
    }
    for v in 0..c {
        entry(row, v, -1.0, &mut rows);
        b.push(0.0);
        row += 1;
    }
    let inequalities = row - equalities;
    let a = CscMatrix::new_from_triplets(row, n, rows, cols, vals);
    let p = CscMatrix::zeros((n, n));
    let mut q = vec![0.0; n];
    q[c] = 1.0;
    let cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(equalities), NonnegativeConeT(inequalities)];
    let Ok(settings) = DefaultSettingsBuilder::default().verbose(false).max_iter(200).build() else {
        return 0.0;
    };
    let Ok(mut solver) = DefaultSolver::new(&p, &q, &a, &b, &cones, settings) else {
        return 0.0;
    };
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved => {
            let value = solver.solution.obj_val_dual.min(solver.solution.obj_val);
            if value.is_finite() { (value - 1e-6 * (1.0 + value.abs())).max(0.0) } else { 0.0 }
        }
        _ => 0.0,
    }
}
