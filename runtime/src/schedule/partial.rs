//! A partial schedule built one subtask at a time (a serial schedule
//! generation scheme): the state that the list scheduler, the local search
//! and branch-and-bound all extend. It knows which subtasks may come next and
//! the earliest time each can start on each robot.
//!
//! Rules that make appending complete and never stuck: a task starts with one
//! subtask of the strategy it then commits to; a start-start successor may
//! start once one subtask of its predecessor is placed (and not before the
//! predecessor's earliest placed start); an end-start successor, or a task
//! excluded from another that has started, waits until that one is complete.

use super::problem::Problem;

/// Placed subtasks, robots' positions and tasks' windows.
#[derive(Clone, Debug)]
pub struct Partial {
    /// Start of each subtask, `NaN` while unplaced.
    pub start: Vec<f64>,
    pub robot_of: Vec<usize>,
    /// Robot of each same-robot group once one member is placed.
    pub group_robot: Vec<usize>,
    /// When each robot's last placed subtask ends, and which it is.
    pub robot_free: Vec<f64>,
    pub robot_last: Vec<Option<usize>>,
    /// The sum of `robot_free`, kept as subtasks are placed.
    pub free_total: f64,
    /// Chosen strategy (global index) of each started task.
    pub strategy: Vec<Option<usize>>,
    pub task_start: Vec<f64>,
    pub task_end: Vec<f64>,
    /// Unplaced subtasks of each started task's strategy.
    pub task_left: Vec<usize>,
    /// Placed subtasks, in placement order.
    pub sequence: Vec<usize>,
    /// Each robot's placed subtasks in execution (start) order.
    pub robot_plan: Vec<Vec<usize>>,
    pub unfinished_tasks: usize,
    /// Latest start placed so far (branch-and-bound places in start order).
    pub last_start: f64,
    pub makespan: f64,
    /// How many fixed subtasks lead each robot's plan.
    fixed_per_robot: Vec<usize>,
}

/// Not placed yet.
pub const NONE: usize = usize::MAX;

impl Partial {
    /// The empty schedule, with the problem's fixed subtasks in place.
    pub fn new(problem: &Problem) -> Partial {
        let nt = problem.tasks.len();
        let mut partial = Partial {
            start: vec![f64::NAN; problem.subtasks.len()],
            robot_of: vec![NONE; problem.subtasks.len()],
            group_robot: vec![NONE; problem.groups.len()],
            robot_free: vec![problem.now; problem.robots.len()],
            robot_last: vec![None; problem.robots.len()],
            free_total: 0.0,
            strategy: vec![None; nt],
            task_start: vec![f64::INFINITY; nt],
            task_end: vec![f64::NEG_INFINITY; nt],
            task_left: vec![0; nt],
            sequence: Vec::with_capacity(problem.subtasks.len()),
            // Room for an even share of the work, so most plans never grow.
            robot_plan: (0..problem.robots.len())
                .map(|_| Vec::with_capacity(2 * problem.subtasks.len() / problem.robots.len() + 2))
                .collect(),
            unfinished_tasks: nt,
            last_start: problem.now,
            makespan: 0.0,
            fixed_per_robot: vec![0; problem.robots.len()],
        };
        for fixed in &problem.fixed {
            partial.place(problem, fixed.subtask, fixed.robot, fixed.start);
            // Fixed work may end before `now`; nothing new starts before it.
            let r = fixed.robot;
            partial.robot_free[r] = partial.robot_free[r].max(problem.now);
            partial.fixed_per_robot[r] += 1;
        }
        partial.last_start = problem.now;
        partial.free_total = partial.robot_free.iter().sum();
        partial
    }

    /// Makes this schedule a copy of `other` (of the same problem), reusing
    /// its buffers. (Field by field, named, so a new field cannot be missed.)
    pub fn reset_to(&mut self, other: &Partial) {
        let Partial {
            start,
            robot_of,
            group_robot,
            robot_free,
            robot_last,
            free_total,
            strategy,
            task_start,
            task_end,
            task_left,
            sequence,
            robot_plan,
            unfinished_tasks,
            last_start,
            makespan,
            fixed_per_robot,
        } = self;
        start.clone_from(&other.start);
        robot_of.clone_from(&other.robot_of);
        group_robot.clone_from(&other.group_robot);
        robot_free.clone_from(&other.robot_free);
        robot_last.clone_from(&other.robot_last);
        *free_total = other.free_total;
        strategy.clone_from(&other.strategy);
        task_start.clone_from(&other.task_start);
        task_end.clone_from(&other.task_end);
        task_left.clone_from(&other.task_left);
        sequence.clone_from(&other.sequence);
        robot_plan.clone_from(&other.robot_plan);
        *unfinished_tasks = other.unfinished_tasks;
        *last_start = other.last_start;
        *makespan = other.makespan;
        fixed_per_robot.clone_from(&other.fixed_per_robot);
    }

    pub fn is_placed(&self, j: usize) -> bool {
        !self.start[j].is_nan()
    }

    pub fn is_complete(&self) -> bool {
        self.unfinished_tasks == 0
    }

    fn task_done(&self, t: usize) -> bool {
        self.strategy[t].is_some() && self.task_left[t] == 0
    }

    /// The earliest start the task-level rules allow for a new subtask of
    /// task `t`, or `None` while a rule forbids any.
    pub fn task_release(&self, problem: &Problem, t: usize) -> Option<f64> {
        self.task_release_or_blocker(problem, t).ok()
    }

    /// Like [`Partial::task_release`], but says which task it waits for: the
    /// answer can only change when that task places a subtask.
    pub fn task_release_or_blocker(&self, problem: &Problem, t: usize) -> Result<f64, usize> {
        let task = &problem.tasks[t];
        let mut release = problem.now;
        for &p in &task.start_after_start {
            if self.strategy[p].is_none() {
                return Err(p);
            }
            release = release.max(self.task_start[p]);
        }
        for &p in &task.start_after_end {
            if !self.task_done(p) {
                return Err(p);
            }
            release = release.max(self.task_end[p]);
        }
        for &x in &task.excluded {
            if self.task_done(x) {
                release = release.max(self.task_end[x]);
            } else if self.strategy[x].is_some() {
                return Err(x);
            }
        }
        Ok(release)
    }

    /// Calls `each(j, release)` for every subtask that may be placed next,
    /// with the earliest start its task and `after` rules allow. A task not
    /// started offers the roots of every strategy (or only of `only[t]`).
    pub fn for_each_candidate(
        &self,
        problem: &Problem,
        only: Option<&[usize]>,
        mut each: impl FnMut(usize, f64),
    ) {
        for t in 0..problem.tasks.len() {
            if self.task_done(t) {
                continue;
            }
            let Some(release) = self.task_release(problem, t) else { continue };
            match self.strategy[t] {
                Some(s) => {
                    for j in problem.strategies[s].subtasks.clone() {
                        if self.is_placed(j) {
                            continue;
                        }
                        let mut ready = release;
                        let mut waiting = false;
                        for &a in &problem.subtasks[j].after {
                            if !self.is_placed(a) {
                                waiting = true;
                                break;
                            }
                            ready = ready.max(self.start[a] + problem.subtasks[a].duration);
                        }
                        if !waiting {
                            each(j, ready);
                        }
                    }
                }
                None => {
                    let strategies = match only {
                        Some(choice) => choice[t]..choice[t] + 1,
                        None => problem.tasks[t].strategies.clone(),
                    };
                    for s in strategies {
                        for &j in &problem.strategies[s].roots {
                            each(j, release);
                        }
                    }
                }
            }
        }
    }

    /// The robots that may do subtask `j` now: its group's robot once chosen.
    pub fn robots_for<'a>(&self, problem: &'a Problem, j: usize) -> &'a [usize] {
        let sub = &problem.subtasks[j];
        let r = self.group_robot[sub.group];
        if r == NONE {
            &sub.capable
        } else {
            let at = sub.capable.binary_search(&r).unwrap_or(0);
            &sub.capable[at..at + 1]
        }
    }

    /// When robot `r` can start subtask `j` at the earliest, appended to its
    /// plan, given the `release` from the task and `after` rules.
    pub fn earliest_start(&self, problem: &Problem, j: usize, r: usize, release: f64) -> f64 {
        let arrive = self.robot_free[r] + problem.travel_time(r, self.robot_last[r], j);
        arrive.max(release)
    }

    /// The earliest start of subtask `j` on robot `r` in any gap of its
    /// plan (or after it) that fits the subtask and the travel on to the
    /// next one, given `release`; with the position in the robot's plan.
    pub fn earliest_insertion(&self, problem: &Problem, j: usize, r: usize, release: f64) -> (f64, usize) {
        let plan = &self.robot_plan[r];
        let duration = problem.subtasks[j].duration;
        // Plans are in start order, so the gaps that close before the release
        // (too early to hold the subtask) are a prefix: skip it at once.
        // Fixed subtasks are in the past: nothing goes before them either.
        let first = plan
            .partition_point(|&next| release + duration > self.start[next] + 1e-9)
            .max(self.fixed_count(r));
        let end = |k: usize| self.start[k] + problem.subtasks[k].duration;
        let (mut free, mut last) = match first.checked_sub(1) {
            Some(at) => (end(plan[at]), Some(plan[at])),
            None => (problem.now, None),
        };
        for (position, &next) in plan.iter().enumerate().skip(first) {
            // Travel takes no negative time: a gap shorter than the subtask
            // cannot hold it, whatever the way in and out.
            if release.max(free) + duration <= self.start[next] + 1e-9 {
                let start = release.max(free + problem.travel_time(r, last, j));
                if start + duration + problem.travel_time(r, Some(j), next) <= self.start[next] + 1e-9 {
                    return (start, position);
                }
            }
            free = end(next);
            last = Some(next);
        }
        (self.earliest_start(problem, j, r, release), plan.len())
    }

    fn fixed_count(&self, r: usize) -> usize {
        // Fixed subtasks are placed first, so they lead each robot's plan.
        self.fixed_per_robot.get(r).copied().unwrap_or(0)
    }

    /// Appends subtask `j` to robot `r`'s plan at `start`.
    pub fn place(&mut self, problem: &Problem, j: usize, r: usize, start: f64) {
        let position = self.robot_plan[r].len();
        self.insert(problem, j, r, position, start);
    }

    /// Puts subtask `j` at `position` in robot `r`'s plan, starting at `start`.
    pub fn insert(&mut self, problem: &Problem, j: usize, r: usize, position: usize, start: f64) {
        let sub = &problem.subtasks[j];
        let end = start + sub.duration;
        self.start[j] = start;
        self.robot_of[j] = r;
        self.group_robot[sub.group] = r;
        self.robot_plan[r].insert(position, j);
        if position + 1 == self.robot_plan[r].len() {
            self.free_total += end - self.robot_free[r];
            self.robot_free[r] = end;
            self.robot_last[r] = Some(j);
        }
        let t = sub.task;
        if self.strategy[t].is_none() {
            self.strategy[t] = Some(sub.strategy);
            self.task_left[t] = problem.strategies[sub.strategy].subtasks.len();
        }
        self.task_left[t] -= 1;
        if self.task_left[t] == 0 {
            self.unfinished_tasks -= 1;
        }
        self.task_start[t] = self.task_start[t].min(start);
        self.task_end[t] = self.task_end[t].max(end);
        self.sequence.push(j);
        self.last_start = self.last_start.max(start);
        self.makespan = self.makespan.max(end);
    }
}
