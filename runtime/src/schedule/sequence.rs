//! Plans as what a robot does in which order: each robot's sequence of
//! subtasks, each task's strategy and which of two excluded tasks goes
//! first, timed as early as those orders allow (longest paths through them).
//! A tabu search moves what lies on the longest path: swaps two subtasks
//! next to each other on a robot, moves a subtask (with its same-robot
//! group) to another robot or along its own, or turns an exclusion round. A
//! moved subtask goes, on each robot, to the one place where the longest
//! path through it is estimated shortest from the last timing's starts and
//! tails (the longest paths from each subtask to the end), so that only one
//! place per robot is timed exactly; when it stalls, a
//! kick takes two tasks of the longest path out and puts them back where
//! they cost least, each with its best strategy. Unlike the list
//! scheduler, whose decode re-decides every later subtask after a change,
//! such a move changes only the orders it names, so the search can walk a
//! plateau of plans the priority genomes jump across. A re-plan's orders
//! come from the plan before the event (`of_plan`).

use super::greedy::Rng;
use super::local::SECONDARY;
use super::partial::{NONE, Partial};
use super::problem::{PrecedenceKind, Problem};
use super::solution::Plan;

/// How many tasks a kick takes out and puts back (one or three: a few
/// tenths of a percent longer plans on the benchmark).
const KICK_TASKS: usize = 2;

/// The robot whose sequence holds subtask `j`, if one does.
fn robot_holding(sequences: &[Vec<usize>], j: usize) -> Option<usize> {
    sequences.iter().position(|s| s.contains(&j))
}

/// Why a subtask (or a task's end) starts when it does.
const RELEASED: usize = usize::MAX;

/// One change of orders; `undo` restores them (a swap or a flip is its own
/// undo).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Move {
    /// Swap the subtasks at `at - 1` and `at` of robot `robot`'s sequence.
    Swap { robot: usize, at: usize },
    /// Move subtask `subtask`'s group to robot `to` (which may be its own):
    /// `subtask` to index `at` of that robot's sequence without the group,
    /// the rest where their starts fall.
    Reassign { subtask: usize, to: usize, at: usize },
    /// Turn exclusion `pair` round.
    Flip { pair: usize },
}

impl Move {
    /// Whether `self`, a move's reverse, forbids `other` (a group goes
    /// back to its robot at any place).
    fn undoes(&self, other: &Move) -> bool {
        match (self, other) {
            (Move::Reassign { subtask: a, to: x, .. }, Move::Reassign { subtask: b, to: y, .. }) => {
                a == b && x == y
            }
            _ => self == other,
        }
    }
}

/// Robot sequences with their timing, and the tabu search over them.
pub struct Sequences<'a> {
    problem: &'a Problem,
    /// Global strategy of each task.
    choice: Vec<usize>,
    sequences: Vec<Vec<usize>>,
    /// Fixed subtasks lead their robot's sequence: so many on each.
    fixed_len: Vec<usize>,
    fixed_start: Vec<f64>,
    /// Per exclusion of the problem: true when its first task goes first.
    first_goes_first: Vec<bool>,
    /// Per start-start precedence: the subtask of the earlier task that the
    /// later one's subtasks wait for (its first to start).
    leader: Vec<usize>,
    /// The last timing: start of each subtask (`n + t`: task `t`'s end),
    /// what set it, the makespan and the search's score. Trying a move
    /// times over it.
    start: Vec<f64>,
    cause: Vec<usize>,
    /// The starts of the orders as they are (the last timing kept): where a
    /// moved subtask falls on another robot, which subtask a start-start
    /// successor waits for, the schedule handed out.
    anchor: Vec<f64>,
    pub makespan: f64,
    score: f64,
    /// Timings and kicks so far (the search's budget is counted in timings).
    pub timings: usize,
    pub kicks: usize,
    /// Which tasks a kick takes out.
    rng: Rng,
    // Buffers for the timing: the out-edges but the robots' orders in
    // compressed rows with their in-degrees, and the strategies, leaders and
    // exclusion orders they were built for; each subtask's successor on its
    // robot with the lag; in-degrees and queue.
    edges: Vec<(usize, usize, f64)>,
    row: Vec<usize>,
    targets: Vec<(usize, f64)>,
    row_indegree: Vec<usize>,
    rows_for: (Vec<usize>, Vec<usize>, Vec<bool>),
    successor: Vec<(usize, f64)>,
    indegree: Vec<usize>,
    queue: Vec<usize>,
    // For estimating where a moved subtask fits (`release_and_tails`).
    release: Vec<f64>,
    tail: Vec<f64>,
    tail_off_robot: Vec<f64>,
}

impl<'a> Sequences<'a> {
    /// The orders of a complete schedule, timed; `None` if they do not time
    /// (they always do for a schedule the decoder made).
    pub fn of_partial(problem: &'a Problem, partial: &Partial) -> Option<Sequences<'a>> {
        let choice = (0..problem.tasks.len())
            .map(|t| partial.strategy[t].unwrap_or(problem.tasks[t].strategies.start))
            .collect();
        let mut sequences =
            Sequences::with_orders(problem, choice, partial.robot_plan.clone(), &partial.start);
        sequences.time()?;
        sequences.anchor.clone_from(&sequences.start);
        Some(sequences)
    }

    /// The orders of `plan`, a schedule of `previous` (the problem before an
    /// event), carried over to `problem`, with what they leave out (a new
    /// task, the work of a robot that is gone) put in one subtask at a time
    /// where it lengthens the plan least, each strategy tried for a task the
    /// plan does not know. `None` when some subtask fits nowhere.
    pub fn of_plan(problem: &'a Problem, previous: &Problem, plan: &Plan) -> Option<Sequences<'a>> {
        let n = problem.subtasks.len();
        let mut chosen: Vec<Option<usize>> = vec![None; problem.tasks.len()];
        let mut start = vec![f64::NAN; n];
        let mut sequences = vec![Vec::new(); problem.robots.len()];
        let mut is_fixed = vec![false; n];
        let mut fixed = problem.fixed.clone();
        fixed.sort_by(|a, b| a.start.total_cmp(&b.start));
        for f in &fixed {
            chosen[problem.subtasks[f.subtask].task] = Some(problem.subtasks[f.subtask].strategy);
            sequences[f.robot].push(f.subtask);
            start[f.subtask] = f.start;
            is_fixed[f.subtask] = true;
        }
        // A task keeps the strategy of its fixed work, or else the plan's.
        let carried = plan.carried_over(problem, previous);
        for &(j, _) in carried.iter().flat_map(|(_, list)| list) {
            let sub = &problem.subtasks[j];
            chosen[sub.task].get_or_insert(sub.strategy);
        }
        // Work that moves keeps its old start for the exclusions' and
        // start-start precedences' orders (the old plan's, so they agree).
        for (r, list) in carried {
            for (j, at) in list {
                let sub = &problem.subtasks[j];
                if is_fixed[j] || chosen[sub.task] != Some(sub.strategy) {
                    continue;
                }
                start[j] = at;
                if r != NONE && sub.capable.contains(&r) {
                    sequences[r].push(j);
                }
            }
        }
        // A same-robot group the carried orders split goes in again whole.
        for group in &problem.groups {
            let mut robots: Vec<usize> = group.iter().filter_map(|&k| robot_holding(&sequences, k)).collect();
            robots.dedup();
            if robots.len() > 1 {
                for &k in group.iter().filter(|&&k| !is_fixed[k]) {
                    sequences.iter_mut().for_each(|s| s.retain(|&x| x != k));
                }
            }
        }
        let default = super::greedy::least_work_choice(problem);
        let choice = (0..problem.tasks.len()).map(|t| chosen[t].unwrap_or(default[t])).collect();
        let mut orders = Sequences::with_orders(problem, choice, sequences, &start);
        for &t in &problem.task_order {
            let strategies = match chosen[t] {
                Some(s) => s..s + 1,
                None => problem.tasks[t].strategies.clone(),
            };
            if !orders.insert_best(t, strategies) {
                return None;
            }
        }
        orders.settle()?;
        orders.anchor.clone_from(&orders.start);
        Some(orders)
    }

    /// Puts task `t`'s missing subtasks in (`insert_missing`) with each of
    /// `strategies` in turn and keeps the strategy that scores best; false
    /// when none fits (the orders are then as they were, but for `t`'s
    /// strategy).
    fn insert_best(&mut self, t: usize, strategies: std::ops::Range<usize>) -> bool {
        let before = self.sequences.clone();
        let mut best: Option<(f64, usize, Vec<Vec<usize>>)> = None;
        for s in strategies {
            self.choice[t] = s;
            self.sequences.clone_from(&before);
            self.choose_leaders();
            let Some(score) = self.insert_missing(t) else { continue };
            if best.as_ref().is_none_or(|(b, ..)| score < *b - 1e-9) {
                best = Some((score, s, self.sequences.clone()));
            }
        }
        let Some((_, s, sequences)) = best else {
            self.sequences = before;
            return false;
        };
        self.choice[t] = s;
        self.sequences = sequences;
        self.choose_leaders();
        true
    }

    /// Puts each subtask of task `t`'s strategy that no robot has yet where
    /// the score grows least (on the robot of its group, if one has it).
    /// Returns the score after, or `None` when one fits nowhere.
    fn insert_missing(&mut self, t: usize) -> Option<f64> {
        let problem = self.problem;
        for &j in &problem.strategies[self.choice[t]].topological {
            if robot_holding(&self.sequences, j).is_some() {
                continue;
            }
            let bound_to = problem.groups[problem.subtasks[j].group]
                .iter()
                .find_map(|&k| robot_holding(&self.sequences, k));
            let mut best: Option<(f64, usize, usize)> = None;
            for &r in &problem.subtasks[j].capable {
                if bound_to.is_some_and(|b| b != r) {
                    continue;
                }
                for at in self.fixed_len[r]..=self.sequences[r].len() {
                    self.sequences[r].insert(at, j);
                    if self.time().is_some() && best.is_none_or(|(score, ..)| self.score < score - 1e-9) {
                        best = Some((self.score, r, at));
                    }
                    self.sequences[r].remove(at);
                }
            }
            let (_, r, at) = best?;
            self.sequences[r].insert(at, j);
        }
        self.time()?;
        Some(self.score)
    }

    /// Orders not timed yet: fixed subtasks lead `sequences`, `start` gives
    /// which of two excluded tasks goes first and which subtask a start-start
    /// successor waits for (`NaN` where unknown: those go later).
    fn with_orders(
        problem: &'a Problem,
        choice: Vec<usize>,
        sequences: Vec<Vec<usize>>,
        start: &[f64],
    ) -> Sequences<'a> {
        let n = problem.subtasks.len();
        let mut fixed_len = vec![0; problem.robots.len()];
        let mut fixed_start = vec![f64::NAN; n];
        for fixed in &problem.fixed {
            fixed_len[fixed.robot] += 1;
            fixed_start[fixed.subtask] = fixed.start;
        }
        let task_start = |t: usize| {
            problem.strategies[choice[t]]
                .subtasks
                .clone()
                .filter(|&j| !start[j].is_nan())
                .map(|j| start[j])
                .fold(f64::INFINITY, f64::min)
        };
        let first_goes_first =
            problem.exclusions.iter().map(|&(a, b)| task_start(a) <= task_start(b)).collect();
        let mut sequences = Sequences {
            problem,
            choice,
            sequences,
            fixed_len,
            fixed_start,
            first_goes_first,
            leader: vec![NONE; problem.precedences.len()],
            start: vec![0.0; n + problem.tasks.len()],
            cause: vec![RELEASED; n + problem.tasks.len()],
            anchor: start.to_vec(),
            makespan: f64::INFINITY,
            score: f64::INFINITY,
            timings: 0,
            kicks: 0,
            rng: Rng::new(problem.subtasks.len() as u64),
            edges: Vec::new(),
            row: Vec::new(),
            targets: Vec::new(),
            row_indegree: Vec::new(),
            rows_for: (Vec::new(), Vec::new(), Vec::new()),
            successor: Vec::new(),
            indegree: Vec::new(),
            queue: Vec::new(),
            release: Vec::new(),
            tail: Vec::new(),
            tail_off_robot: Vec::new(),
        };
        sequences.choose_leaders();
        sequences
    }

    /// The schedule these orders time to.
    pub fn partial(&self) -> Partial {
        let problem = self.problem;
        let mut partial = Partial::new(problem);
        let mut order: Vec<(f64, usize, usize, usize)> = Vec::new();
        for (r, sequence) in self.sequences.iter().enumerate() {
            for (at, &j) in sequence.iter().enumerate().skip(self.fixed_len[r]) {
                order.push((self.anchor[j], r, at, j));
            }
        }
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        for (start, r, _, j) in order {
            partial.place(problem, j, r, start);
        }
        partial
    }

    /// Each start-start precedence waits for the earlier task's subtask
    /// that starts first now (so the later task starts after the earlier
    /// one has, whatever else the move changes).
    fn choose_leaders(&mut self) {
        let problem = self.problem;
        for (p, &(before, _, kind)) in problem.precedences.iter().enumerate() {
            if kind == PrecedenceKind::StartStart {
                let roots = &problem.strategies[self.choice[before]].roots;
                self.leader[p] = roots
                    .iter()
                    .copied()
                    .min_by(|&a, &b| self.anchor[a].total_cmp(&self.anchor[b]))
                    .unwrap_or(NONE);
            }
        }
    }

    /// The out-edges in compressed rows and the in-degrees of everything
    /// but the robots' orders: `after` within a strategy, subtask to its
    /// task's end, the precedences and the exclusions' orders.
    fn build_rows(&mut self) {
        let problem = self.problem;
        let n = problem.subtasks.len();
        let nodes = n + problem.tasks.len();
        let duration = |j: usize| problem.subtasks[j].duration;
        self.edges.clear();
        for t in 0..problem.tasks.len() {
            for j in problem.strategies[self.choice[t]].subtasks.clone() {
                for &a in &problem.subtasks[j].after {
                    self.edges.push((a, j, duration(a)));
                }
                self.edges.push((j, n + t, duration(j)));
            }
        }
        for (p, &(before, after, kind)) in problem.precedences.iter().enumerate() {
            let from = match kind {
                PrecedenceKind::StartStart => self.leader[p],
                PrecedenceKind::EndStart => n + before,
            };
            for &j in &problem.strategies[self.choice[after]].roots {
                self.edges.push((from, j, 0.0));
            }
        }
        for (x, &(a, b)) in problem.exclusions.iter().enumerate() {
            let (first, second) = if self.first_goes_first[x] { (a, b) } else { (b, a) };
            for &j in &problem.strategies[self.choice[second]].roots {
                self.edges.push((n + first, j, 0.0));
            }
        }
        self.row.clear();
        self.row.resize(nodes + 1, 0);
        self.row_indegree.clear();
        self.row_indegree.resize(nodes, 0);
        for &(a, b, _) in &self.edges {
            self.row[a + 1] += 1;
            self.row_indegree[b] += 1;
        }
        for v in 0..nodes {
            self.row[v + 1] += self.row[v];
        }
        self.targets.clear();
        self.targets.resize(self.edges.len(), (0, 0.0));
        // Fill each row from its start, which moves `row[a]` to where row
        // `a + 1` starts; shifting the starts up one restores them.
        for &(a, b, lag) in &self.edges {
            self.targets[self.row[a]] = (b, lag);
            self.row[a] += 1;
        }
        self.row.copy_within(0..nodes, 1);
        self.row[0] = 0;
        self.rows_for.0.clone_from(&self.choice);
        self.rows_for.1.clone_from(&self.leader);
        self.rows_for.2.clone_from(&self.first_goes_first);
    }

    /// Times the orders: every subtask as early as its robot's sequence, its
    /// `after` subtasks, its task's precedences and the exclusions' orders
    /// allow. Returns the makespan, or `None` when the orders form a cycle.
    fn time(&mut self) -> Option<f64> {
        let problem = self.problem;
        let n = problem.subtasks.len();
        let nodes = n + problem.tasks.len();
        let duration = |j: usize| problem.subtasks[j].duration;
        self.timings += 1;
        // The edges other than the robots' own orders change only with the
        // strategies, leaders and exclusion orders: rebuilt when those did.
        if self.row.len() != nodes + 1
            || self.rows_for.0 != self.choice
            || self.rows_for.1 != self.leader
            || self.rows_for.2 != self.first_goes_first
        {
            self.build_rows();
        }
        self.indegree.clone_from(&self.row_indegree);
        self.successor.clear();
        self.successor.resize(n, (NONE, 0.0));
        for (r, sequence) in self.sequences.iter().enumerate() {
            for pair in sequence.windows(2) {
                let (a, b) = (pair[0], pair[1]);
                self.successor[a] = (b, duration(a) + problem.travel_time(r, Some(a), b));
                self.indegree[b] += 1;
            }
        }
        self.start[n..].fill(f64::NEG_INFINITY);
        self.cause.fill(RELEASED);
        self.queue.clear();
        for t in 0..problem.tasks.len() {
            for j in problem.strategies[self.choice[t]].subtasks.clone() {
                self.start[j] = problem.now;
                if self.indegree[j] == 0 {
                    self.queue.push(j);
                }
            }
        }
        for (r, sequence) in self.sequences.iter().enumerate() {
            let fixed = self.fixed_len[r];
            if let Some(&first) = sequence.get(fixed) {
                let last_fixed = fixed.checked_sub(1).map(|at| sequence[at]);
                self.start[first] = problem.now + problem.travel_time(r, last_fixed, first);
            }
            for &j in &sequence[..fixed] {
                self.start[j] = self.fixed_start[j];
            }
        }
        let is_fixed = |v: usize| v < n && !self.fixed_start[v].is_nan();
        let mut head = 0;
        let mut breaks_fixed = false;
        while head < self.queue.len() {
            let v = self.queue[head];
            head += 1;
            let next = self.successor.get(v).filter(|(w, _)| *w != NONE);
            for &(w, lag) in next.into_iter().chain(&self.targets[self.row[v]..self.row[v + 1]]) {
                let at = self.start[v] + lag;
                if !is_fixed(w) {
                    if at > self.start[w] {
                        self.start[w] = at;
                        self.cause[w] = v;
                    }
                } else if !is_fixed(v) && at > self.start[w] + 1e-9 {
                    // Fixed subtasks keep their start (they are under way or
                    // done): orders that need new work before them cannot hold.
                    breaks_fixed = true;
                }
                self.indegree[w] -= 1;
                if self.indegree[w] == 0 {
                    self.queue.push(w);
                }
            }
        }
        let active =
            (0..problem.tasks.len()).map(|t| problem.strategies[self.choice[t]].subtasks.len() + 1).sum();
        if head < active || breaks_fixed {
            return None;
        }
        let makespan = (n..nodes).map(|v| self.start[v]).fold(0.0, f64::max);
        let robot_ends: f64 = self
            .sequences
            .iter()
            .map(|sequence| {
                sequence.last().map_or(problem.now, |&j| self.start[j] + duration(j)).max(problem.now)
            })
            .sum();
        self.makespan = makespan;
        self.score = makespan + SECONDARY * robot_ends / problem.robots.len().max(1) as f64;
        Some(makespan)
    }

    /// The subtasks on a longest path, latest first.
    fn critical_path(&self) -> Vec<usize> {
        let problem = self.problem;
        let n = problem.subtasks.len();
        let Some(mut v) =
            (n..n + problem.tasks.len()).max_by(|&a, &b| self.start[a].total_cmp(&self.start[b]))
        else {
            return Vec::new();
        };
        let mut path = Vec::new();
        while v != RELEASED && path.len() <= n + problem.tasks.len() {
            if v < n {
                path.push(v);
            }
            v = self.cause[v];
        }
        path
    }

    /// From the last timing (which must be of the orders as they are): each
    /// node's `release`, the earliest start its edges but its robot's order
    /// allow, and its `tail`, the longest path from its start to the end of
    /// the plan, and `tail_off_robot`, the same without its robot's order.
    fn release_and_tails(&mut self) {
        let problem = self.problem;
        let n = problem.subtasks.len();
        let nodes = n + problem.tasks.len();
        self.release.clear();
        self.release.resize(nodes, problem.now);
        self.tail.clear();
        self.tail.resize(nodes, 0.0);
        self.tail_off_robot.clear();
        self.tail_off_robot.resize(nodes, 0.0);
        for &v in &self.queue {
            for &(w, lag) in &self.targets[self.row[v]..self.row[v + 1]] {
                self.release[w] = self.release[w].max(self.start[v] + lag);
            }
        }
        for &v in self.queue.iter().rev() {
            let off_robot = self.targets[self.row[v]..self.row[v + 1]]
                .iter()
                .map(|&(w, lag)| lag + self.tail[w])
                .fold(0.0, f64::max);
            let on_robot = match self.successor.get(v) {
                Some(&(w, lag)) if w != NONE => lag + self.tail[w],
                _ => 0.0,
            };
            self.tail_off_robot[v] = off_robot;
            self.tail[v] = off_robot.max(on_robot);
        }
    }

    /// The longest path through `j` were it on robot `to` between `before`
    /// and `after` (`None`: first after the fixed work, or last), by the
    /// last timing's starts and tails: an estimate, the rest of the plan
    /// left as it is.
    fn estimate(&self, j: usize, to: usize, before: Option<usize>, after: Option<usize>) -> f64 {
        let problem = self.problem;
        let duration = |k: usize| problem.subtasks[k].duration;
        // After fixed work the robot also leaves no earlier than now.
        let leaves = before.map_or(problem.now, |u| (self.start[u] + duration(u)).max(problem.now));
        let head = leaves + problem.travel_time(to, before, j);
        let through = after.map_or(0.0, |w| duration(j) + problem.travel_time(to, Some(j), w) + self.tail[w]);
        head.max(self.release[j]) + through.max(self.tail_off_robot[j])
    }

    /// Where in robot `to`'s sequence without `j`'s group `j` is estimated
    /// to lengthen the plan least (`estimate`), but for the places within
    /// one of `near` (where it is, when on `to`: a swap reaches those);
    /// `None` when no place is left.
    fn best_place(&self, j: usize, to: usize, near: Option<usize>) -> Option<usize> {
        let group = &self.problem.groups[self.problem.subtasks[j].group];
        let mut rest = self.sequences[to].iter().copied().filter(|k| !group.contains(k)).peekable();
        let mut before = None;
        let mut best: Option<(f64, usize)> = None;
        for at in 0.. {
            if at >= self.fixed_len[to] && near.is_none_or(|s| s.abs_diff(at) > 1) {
                let estimate = self.estimate(j, to, before, rest.peek().copied());
                if best.is_none_or(|(e, _)| estimate < e) {
                    best = Some((estimate, at));
                }
            }
            let Some(next) = rest.next() else { break };
            before = Some(next);
        }
        best.map(|(_, at)| at)
    }

    /// The moves worth trying from the current orders: those of the
    /// subtasks on a longest path.
    fn moves(&mut self, out: &mut Vec<Move>) {
        let problem = self.problem;
        let n = problem.subtasks.len();
        out.clear();
        self.release_and_tails();
        let position = |r: usize, j: usize| self.sequences[r].iter().position(|&k| k == j);
        for j in self.critical_path() {
            if !self.fixed_start[j].is_nan() {
                continue;
            }
            let Some(r) = robot_holding(&self.sequences, j) else { continue };
            let Some(at) = position(r, j) else { continue };
            if at > self.fixed_len[r] && self.cause[j] == self.sequences[r][at - 1] {
                out.push(Move::Swap { robot: r, at });
            }
            if at + 1 < self.sequences[r].len() {
                out.push(Move::Swap { robot: r, at: at + 1 });
            }
            let group = &problem.groups[problem.subtasks[j].group];
            if group.iter().any(|&k| !self.fixed_start[k].is_nan()) {
                continue;
            }
            // To the place on each robot where it is estimated to lengthen
            // the plan least; on its own robot only if alone in its group (a
            // group's other members would follow it only by their starts).
            for &to in &problem.subtasks[j].capable {
                if to == r && group.len() > 1 {
                    continue;
                }
                if let Some(place) = self.best_place(j, to, (to == r).then_some(at)) {
                    out.push(Move::Reassign { subtask: j, to, at: place });
                }
            }
            let cause = self.cause[j];
            if cause != RELEASED && cause >= n {
                let t = problem.subtasks[j].task;
                let ended = cause - n;
                for (pair, &(a, b)) in problem.exclusions.iter().enumerate() {
                    if (a, b) == (t, ended) || (b, a) == (t, ended) {
                        out.push(Move::Flip { pair });
                    }
                }
            }
        }
        out.dedup();
    }

    /// Applies `change`, returning what restores the orders before it.
    fn apply(&mut self, change: &Move, saved: &mut Vec<(usize, Vec<usize>)>) {
        saved.clear();
        match *change {
            Move::Swap { robot, at } => self.sequences[robot].swap(at - 1, at),
            Move::Flip { pair } => self.first_goes_first[pair] = !self.first_goes_first[pair],
            Move::Reassign { subtask, to, at } => {
                let problem = self.problem;
                let group = &problem.groups[problem.subtasks[subtask].group];
                for r in 0..self.sequences.len() {
                    if r == to || group.iter().any(|k| self.sequences[r].contains(k)) {
                        saved.push((r, self.sequences[r].clone()));
                    }
                }
                for &k in group {
                    for sequence in &mut self.sequences {
                        sequence.retain(|&x| x != k);
                    }
                }
                let at = at.clamp(self.fixed_len[to], self.sequences[to].len());
                self.sequences[to].insert(at, subtask);
                for &k in group.iter().filter(|&&k| k != subtask) {
                    let sequence = &self.sequences[to];
                    let by_start = sequence.partition_point(|&x| self.anchor[x] <= self.anchor[k]);
                    self.sequences[to].insert(by_start.max(self.fixed_len[to]), k);
                }
            }
        }
    }

    fn undo(&mut self, change: &Move, saved: &mut Vec<(usize, Vec<usize>)>) {
        match *change {
            Move::Swap { .. } | Move::Flip { .. } => self.apply(change, saved),
            Move::Reassign { .. } => {
                for (r, sequence) in saved.drain(..) {
                    self.sequences[r] = sequence;
                }
            }
        }
    }

    /// Takes up to `count` tasks of the longest path out (none with fixed
    /// work) and puts them back one by one, each with the strategy and
    /// places that cost least given the rest: a step out of a local optimum
    /// that the single moves cannot take. Returns whether the orders changed.
    fn kick(&mut self, count: usize) -> bool {
        let problem = self.problem;
        let mut tasks: Vec<usize> = self.critical_path().iter().map(|&j| problem.subtasks[j].task).collect();
        tasks.sort_unstable();
        tasks.dedup();
        tasks.retain(|&t| {
            problem.strategies[self.choice[t]].subtasks.clone().all(|j| self.fixed_start[j].is_nan())
        });
        let mut out = Vec::new();
        while out.len() < count && !tasks.is_empty() {
            out.push(tasks.swap_remove(self.rng.below(tasks.len())));
        }
        if out.is_empty() {
            return false;
        }
        let before = (self.sequences.clone(), self.choice.clone());
        for &t in &out {
            let subtasks = problem.strategies[self.choice[t]].subtasks.clone();
            for sequence in &mut self.sequences {
                sequence.retain(|j| !subtasks.contains(j));
            }
        }
        for &t in &out {
            if !self.insert_best(t, problem.tasks[t].strategies.clone()) {
                (self.sequences, self.choice) = before;
                self.choose_leaders();
                self.time();
                return false;
            }
        }
        self.settle();
        self.kicks += 1;
        true
    }

    /// Times the orders, takes that as where they are (`anchor`), chooses
    /// the start-start leaders by it and times again with them.
    fn settle(&mut self) -> Option<f64> {
        self.time()?;
        self.anchor.clone_from(&self.start);
        self.choose_leaders();
        self.time()
    }

    /// Tabu search for about `evaluations` timings (or until `out_of_time`),
    /// with a kick after each `kick_after` steps without a better score;
    /// returns the best schedule found when it beats the starting one. The
    /// orders are left where the search got to, so a later call walks on.
    pub fn improve(
        &mut self,
        evaluations: usize,
        kick_after: usize,
        out_of_time: impl Fn() -> bool,
    ) -> Option<Partial> {
        // A search that stopped on a move it could not take left the last
        // move it tried timed: the moves and scores start from these orders.
        self.time()?;
        let start_makespan = self.makespan;
        let mut best: Option<(f64, Partial)> = None;
        let mut best_score = self.score;
        let mut tabu: Vec<(Move, usize)> = Vec::new();
        let mut moves = Vec::new();
        let mut saved = Vec::new();
        let budget_end = self.timings + evaluations;
        let mut step = 0;
        let mut since_better = 0;
        while self.timings < budget_end && !out_of_time() {
            if since_better >= kick_after {
                if !self.kick(KICK_TASKS) {
                    break;
                }
                since_better = 0;
                tabu.clear();
                self.note_if_better(&mut best_score, &mut best, start_makespan);
            }
            step += 1;
            self.moves(&mut moves);
            let mut chosen: Option<(f64, usize)> = None;
            for (i, change) in moves.iter().enumerate() {
                self.apply(change, &mut saved);
                let timed = self.time().map(|_| self.score);
                self.undo(change, &mut saved);
                let Some(score) = timed else { continue };
                let is_tabu = tabu.iter().any(|(m, until)| *until >= step && m.undoes(change));
                if (!is_tabu || score < best_score - 1e-9) && chosen.is_none_or(|(s, _)| score < s) {
                    chosen = Some((score, i));
                }
            }
            let Some((_, i)) = chosen else { break };
            let change = moves[i];
            // Undoing it at once is what the tabu list forbids.
            let reverse = match change {
                Move::Reassign { subtask, .. } => {
                    let from = robot_holding(&self.sequences, subtask).unwrap_or(NONE);
                    Move::Reassign { subtask, to: from, at: 0 }
                }
                other => other,
            };
            self.apply(&change, &mut saved);
            self.time();
            self.anchor.clone_from(&self.start);
            self.choose_leaders();
            tabu.retain(|(_, until)| *until >= step);
            tabu.push((reverse, step + 7 + step % 5));
            since_better += 1;
            if self.note_if_better(&mut best_score, &mut best, start_makespan) {
                since_better = 0;
            }
        }
        best.map(|(_, partial)| partial)
    }

    /// Whether the orders as they are score better than `best_score`; if
    /// so, that is their score now, and `best` their schedule when its
    /// makespan is also the shortest yet and shorter than `start_makespan`.
    fn note_if_better(
        &self,
        best_score: &mut f64,
        best: &mut Option<(f64, Partial)>,
        start_makespan: f64,
    ) -> bool {
        if self.score >= *best_score - 1e-9 {
            return false;
        }
        *best_score = self.score;
        if self.makespan < start_makespan - 1e-9
            && best.as_ref().is_none_or(|(m, _)| self.makespan < *m - 1e-9)
        {
            *best = Some((self.makespan, self.partial()));
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schedule::greedy::best_rule;

    fn instance(name: &str) -> Problem {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/bench/sched/instances");
        let text =
            std::fs::read_to_string(dir.join(format!("{name}.json"))).expect("the benchmark instances");
        Problem::from_json(&text).expect("a valid instance")
    }

    /// The backward pass agrees with the forward one: no path through a
    /// subtask is longer than the plan, the longest path's subtasks lie on
    /// one as long as the plan, and the estimate of a subtask where it is
    /// is the longest path through it.
    fn assert_tails_agree(orders: &mut Sequences) {
        orders.time().expect("the orders time");
        orders.release_and_tails();
        let makespan = orders.makespan;
        let critical = orders.critical_path();
        assert!(!critical.is_empty());
        for (r, sequence) in orders.sequences.iter().enumerate() {
            for (at, &j) in sequence.iter().enumerate().skip(orders.fixed_len[r]) {
                let through = orders.start[j] + orders.tail[j];
                assert!(through <= makespan + 1e-6, "{through} > {makespan}");
                assert!(orders.start[j] >= orders.release[j] - 1e-9);
                if critical.contains(&j) {
                    assert!((through - makespan).abs() < 1e-6, "{through} on the longest path of {makespan}");
                }
                let before = at.checked_sub(1).map(|b| sequence[b]);
                let estimate = orders.estimate(j, r, before, sequence.get(at + 1).copied());
                assert!((estimate - through).abs() < 1e-6, "estimate {estimate}, path {through}");
            }
        }
    }

    /// `problem` a third of the way through its priority rules' plan: what
    /// started by then is fixed.
    fn replanned(problem: Problem) -> Problem {
        let (_, partial) = best_rule(&problem);
        let now = partial.makespan / 3.0;
        let fixed = Plan::from_partial(&problem, &partial).started_by(now);
        problem.with_fixed(fixed, now).expect("a plan's own start is a valid re-plan")
    }

    #[test]
    fn tails_match_the_timing_before_and_after_a_search() {
        let mut problems: Vec<Problem> =
            ["medium_02", "large_01", "ind_large_T30"].into_iter().map(instance).collect();
        problems.push(replanned(instance("medium_04")));
        for problem in &problems {
            let name = &problem.name;
            let (_, partial) = best_rule(problem);
            let mut orders = Sequences::of_partial(problem, &partial).expect("a decode's orders time");
            assert_tails_agree(&mut orders);
            orders.improve(3000, 20, || false);
            assert!(orders.kicks > 0, "{name}: the search kicked");
            assert_tails_agree(&mut orders);
        }
    }
}
