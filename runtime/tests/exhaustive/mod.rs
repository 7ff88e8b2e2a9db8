//! An exhaustive solver for tiny instances, the tests' oracle. It shares
//! nothing with the solver: from the instance as written it enumerates every
//! strategy choice, every robot for every same-robot group, every order of
//! each robot's subtasks and every order of each excluded pair, and times
//! each combination by iterating the constraints to their least fixed point.

use dexter_runtime::schedule::problem::{Instance, PrecedenceKind};

struct Job {
    task: usize,
    duration: f64,
    location: [f64; 2],
    skill: String,
    after: Vec<usize>,
    /// Index of the job whose robot this one takes (itself for a group's first).
    group: usize,
}

/// The optimal makespan, or `None` when no combination is feasible.
pub fn optimum(instance: &Instance) -> Option<f64> {
    let mut best: Option<f64> = None;
    let counts: Vec<usize> = instance.tasks.iter().map(|t| t.strategies.len()).collect();
    for choice in product(&counts) {
        // The jobs of this choice.
        let mut jobs: Vec<Job> = Vec::new();
        for (t, &s) in choice.iter().enumerate() {
            let base = jobs.len();
            let subs = &instance.tasks[t].strategies[s].subtasks;
            for (k, sub) in subs.iter().enumerate() {
                jobs.push(Job {
                    task: t,
                    duration: sub.duration,
                    location: sub.location,
                    skill: sub.skill.clone(),
                    after: sub.after.iter().map(|&a| base + a).collect(),
                    group: base + k,
                });
            }
            // Same-robot: the least index reachable through the relation.
            let mut changed = true;
            while changed {
                changed = false;
                for (k, sub) in subs.iter().enumerate() {
                    for &o in &sub.same_robot_as {
                        let (a, b) = (jobs[base + k].group, jobs[base + o].group);
                        let low = a.min(b);
                        if jobs[base + k].group != low || jobs[base + o].group != low {
                            jobs[base + k].group = low;
                            jobs[base + o].group = low;
                            changed = true;
                        }
                    }
                }
            }
        }
        let leaders: Vec<usize> = (0..jobs.len()).filter(|&j| jobs[j].group == j).collect();
        let options: Vec<Vec<usize>> = leaders
            .iter()
            .map(|&l| {
                (0..instance.robots.len())
                    .filter(|&r| {
                        jobs.iter()
                            .filter(|j| j.group == l)
                            .all(|j| instance.robots[r].skills.contains(&j.skill))
                    })
                    .collect()
            })
            .collect();
        let option_counts: Vec<usize> = options.iter().map(Vec::len).collect();
        for pick in product(&option_counts) {
            let robot_of = |j: usize| {
                let l = leaders.iter().position(|&l| l == jobs[j].group).unwrap();
                options[l][pick[l]]
            };
            let per_robot: Vec<Vec<usize>> = (0..instance.robots.len())
                .map(|r| (0..jobs.len()).filter(|&j| robot_of(j) == r).collect())
                .collect();
            let exclusion_orders = product(&vec![2; instance.task_exclusions.len()]);
            for orders in permutations_per_robot(&per_robot) {
                for flip in &exclusion_orders {
                    if let Some(m) = time(instance, &jobs, &orders, flip)
                        && best.is_none_or(|b| m < b)
                    {
                        best = Some(m);
                    }
                }
            }
        }
    }
    best
}

/// The least fixed point of the start-time constraints, or `None` if they
/// do not settle (a cycle of orders).
fn time(instance: &Instance, jobs: &[Job], orders: &[Vec<usize>], flip: &[usize]) -> Option<f64> {
    let mut start = vec![0.0f64; jobs.len()];
    let end = |start: &[f64], j: usize| start[j] + jobs[j].duration;
    for _round in 0..=(4 * jobs.len() + 4) {
        let mut changed = false;
        let mut raise = |start: &mut Vec<f64>, j: usize, t: f64| {
            if t > start[j] + 1e-12 {
                start[j] = t;
                changed = true;
            }
        };
        for (r, order) in orders.iter().enumerate() {
            let robot = &instance.robots[r];
            let mut at = robot.start;
            let mut free = 0.0;
            for &j in order {
                let d =
                    ((jobs[j].location[0] - at[0]).powi(2) + (jobs[j].location[1] - at[1]).powi(2)).sqrt();
                raise(&mut start, j, free + d / robot.speed);
                at = jobs[j].location;
                free = end(&start, j);
            }
        }
        for (j, job) in jobs.iter().enumerate() {
            for &a in &job.after {
                let t = end(&start, a);
                raise(&mut start, j, t);
            }
        }
        let window = |start: &[f64], t: usize| {
            let mut w = (f64::INFINITY, f64::NEG_INFINITY);
            for (j, job) in jobs.iter().enumerate().filter(|(_, job)| job.task == t) {
                w.0 = w.0.min(start[j]);
                w.1 = w.1.max(start[j] + job.duration);
            }
            w
        };
        for p in &instance.task_precedences {
            let w = window(&start, p.before);
            let need = if p.kind == PrecedenceKind::StartStart { w.0 } else { w.1 };
            for (j, job) in jobs.iter().enumerate() {
                if job.task == p.after {
                    raise(&mut start, j, need);
                }
            }
        }
        for (x, &[a, b]) in instance.task_exclusions.iter().enumerate() {
            let (first, second) = if flip[x] == 0 { (a, b) } else { (b, a) };
            let need = window(&start, first).1;
            for (j, job) in jobs.iter().enumerate() {
                if job.task == second {
                    raise(&mut start, j, need);
                }
            }
        }
        if !changed {
            return Some((0..jobs.len()).map(|j| end(&start, j)).fold(0.0, f64::max));
        }
    }
    None
}

/// Every vector `v` with `v[i] < counts[i]`.
fn product(counts: &[usize]) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new()];
    for &c in counts {
        out = out.into_iter().flat_map(|v| (0..c).map(move |i| [v.clone(), vec![i]].concat())).collect();
    }
    out
}

fn permutations(items: &[usize]) -> Vec<Vec<usize>> {
    if items.is_empty() {
        return vec![Vec::new()];
    }
    let mut out = Vec::new();
    for i in 0..items.len() {
        let mut rest = items.to_vec();
        let first = rest.remove(i);
        for mut p in permutations(&rest) {
            p.insert(0, first);
            out.push(p);
        }
    }
    out
}

fn permutations_per_robot(per_robot: &[Vec<usize>]) -> Vec<Vec<Vec<usize>>> {
    let mut out = vec![Vec::new()];
    for list in per_robot {
        let perms = permutations(list);
        out = out
            .into_iter()
            .flat_map(|prefix: Vec<Vec<usize>>| {
                perms.iter().map(move |p| {
                    let mut v = prefix.clone();
                    v.push(p.clone());
                    v
                })
            })
            .collect();
    }
    out
}

/// How many combinations `optimum` would time (to keep tests fast).
pub fn size(instance: &Instance) -> f64 {
    let mut total = 0.0;
    let counts: Vec<usize> = instance.tasks.iter().map(|t| t.strategies.len()).collect();
    for choice in product(&counts) {
        let n: usize =
            choice.iter().enumerate().map(|(t, &s)| instance.tasks[t].strategies[s].subtasks.len()).sum();
        let factorial: f64 = (1..=n).map(|k| k as f64).product();
        total += factorial * (instance.robots.len() as f64).powi(n as i32);
    }
    total * 2f64.powi(instance.task_exclusions.len() as i32)
}
