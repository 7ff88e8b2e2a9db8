//! The scheduling problem: the `mrta-sched/1` file format as written (serde),
//! its semantic checks (every cause of an unusable instance is an
//! [`InstanceError`] naming the task, strategy, subtask or skill), and the
//! indexed [`Problem`] the solver and the validator work on.

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Serialize};

use super::travel::{Grid, Travel};

/// A point `[x, y]` in metres.
pub type Point = [f64; 2];

/// An `mrta-sched/1` instance, field for field as in the shared schema.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Instance {
    pub format: String,
    #[serde(default)]
    pub name: String,
    pub robots: Vec<RobotSpec>,
    pub tasks: Vec<TaskSpec>,
    #[serde(default)]
    pub task_precedences: Vec<PrecedenceSpec>,
    #[serde(default)]
    pub task_exclusions: Vec<[usize; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub meta: Option<serde_json::Value>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RobotSpec {
    #[serde(default)]
    pub id: String,
    pub start: Point,
    pub speed: f64,
    pub skills: Vec<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TaskSpec {
    #[serde(default)]
    pub id: String,
    pub strategies: Vec<StrategySpec>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StrategySpec {
    #[serde(default)]
    pub id: String,
    pub subtasks: Vec<SubtaskSpec>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SubtaskSpec {
    pub id: String,
    pub skill: String,
    pub duration: f64,
    pub location: Point,
    #[serde(default)]
    pub after: Vec<usize>,
    #[serde(default)]
    pub same_robot_as: Vec<usize>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PrecedenceKind {
    /// start(after) >= start(before): the R-poset relation.
    StartStart,
    /// start(after) >= end(before).
    EndStart,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PrecedenceSpec {
    pub before: usize,
    pub after: usize,
    #[serde(rename = "type", default = "start_start")]
    pub kind: PrecedenceKind,
}

fn start_start() -> PrecedenceKind {
    PrecedenceKind::StartStart
}

/// Why an instance cannot be scheduled. Each names the cause by index and id.
#[derive(Clone, Debug, PartialEq)]
pub enum InstanceError {
    /// Not JSON, or JSON of the wrong shape.
    Malformed(String),
    WrongFormat(String),
    NoRobots,
    NoTasks,
    NotFinite {
        place: String,
        what: &'static str,
    },
    NonPositiveSpeed {
        robot: usize,
        id: String,
    },
    NegativeDuration {
        subtask: String,
    },
    EmptyStrategies {
        task: usize,
        id: String,
    },
    EmptyStrategy {
        task: usize,
        strategy: usize,
        id: String,
    },
    DuplicateSubtaskId {
        id: String,
    },
    IndexOutOfRange {
        place: String,
        field: &'static str,
        index: usize,
        len: usize,
    },
    SelfReference {
        subtask: String,
        field: &'static str,
    },
    AfterCycle {
        task: usize,
        strategy: usize,
        subtask: String,
    },
    PrecedenceCycle {
        tasks: Vec<String>,
    },
    NoCapableRobot {
        subtask: String,
        skill: String,
    },
    NoRobotForGroup {
        subtasks: Vec<String>,
        skills: Vec<String>,
    },
    SelfExclusion {
        task: usize,
    },
    /// Fixed (done or running) subtasks that break a rule before solving.
    Fixed(String),
    /// The rules cannot all hold together.
    NoSchedule(String),
    /// On the occupancy grid, no path leads to this subtask from somewhere a robot may be.
    Unreachable {
        subtask: String,
    },
    BadGrid(String),
}

impl fmt::Display for InstanceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use InstanceError::*;
        match self {
            Malformed(m) => write!(f, "malformed instance: {m}"),
            WrongFormat(got) => write!(f, "format is `{got}`, expected `mrta-sched/1`"),
            NoRobots => write!(f, "the instance has no robots"),
            NoTasks => write!(f, "the instance has no tasks"),
            NotFinite { place, what } => write!(f, "{place}: {what} is not a finite number"),
            NonPositiveSpeed { robot, id } => write!(f, "robot {robot} (`{id}`): speed must be positive"),
            NegativeDuration { subtask } => write!(f, "subtask `{subtask}`: duration is negative"),
            EmptyStrategies { task, id } => write!(f, "task {task} (`{id}`) has no strategies"),
            EmptyStrategy { task, strategy, id } => {
                write!(f, "task {task}, strategy {strategy} (`{id}`) has no subtasks")
            }
            DuplicateSubtaskId { id } => write!(f, "subtask id `{id}` is used twice"),
            IndexOutOfRange { place, field, index, len } => {
                write!(f, "{place}: `{field}` index {index} is out of range (there are {len})")
            }
            SelfReference { subtask, field } => write!(f, "subtask `{subtask}` names itself in `{field}`"),
            AfterCycle { task, strategy, subtask } => write!(
                f,
                "task {task}, strategy {strategy}: the `after` dependencies form a cycle through `{subtask}`"
            ),
            PrecedenceCycle { tasks } => {
                write!(f, "the task precedences form a cycle: {}", tasks.join(" -> "))
            }
            NoCapableRobot { subtask, skill } => {
                write!(f, "subtask `{subtask}` needs skill `{skill}`, which no robot has")
            }
            NoRobotForGroup { subtasks, skills } => write!(
                f,
                "subtasks {} must be done by one robot, but no robot has all of the skills {}",
                subtasks.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", "),
                skills.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", ")
            ),
            SelfExclusion { task } => write!(f, "task {task} is excluded from itself"),
            Fixed(m) => write!(f, "fixed subtasks: {m}"),
            NoSchedule(m) => write!(f, "no schedule exists: {m}"),
            Unreachable { subtask } => {
                write!(
                    f,
                    "subtask `{subtask}` cannot be reached on the occupancy grid from every robot and subtask"
                )
            }
            BadGrid(m) => write!(f, "occupancy grid: {m}"),
        }
    }
}

impl std::error::Error for InstanceError {}

/// A robot, indexed.
#[derive(Clone, Debug)]
pub struct Robot {
    pub id: String,
    pub start: Point,
    pub speed: f64,
}

/// One subtask of one strategy; `index` is its place in [`Problem::subtasks`].
#[derive(Clone, Debug)]
pub struct Subtask {
    pub id: String,
    pub task: usize,
    pub strategy: usize,
    pub skill: usize,
    pub duration: f64,
    pub location: Point,
    /// Global indices of the subtasks that must end before this one starts.
    pub after: Vec<usize>,
    /// Global indices of the subtasks that wait for this one.
    pub successors: Vec<usize>,
    /// The same-robot group (index into [`Problem::groups`]).
    pub group: usize,
    /// Robots that can do this subtask and every other one of its group, ascending.
    pub capable: Vec<usize>,
}

/// One strategy of a task: a contiguous range of subtasks.
#[derive(Clone, Debug)]
pub struct Strategy {
    pub id: String,
    pub task: usize,
    pub subtasks: std::ops::Range<usize>,
    /// The same subtasks, each after those it waits for (`after`).
    pub topological: Vec<usize>,
    /// Its subtasks that wait for none.
    pub roots: Vec<usize>,
}

#[derive(Clone, Debug)]
pub struct Task {
    pub id: String,
    /// Global strategy indices (into [`Problem::strategies`]).
    pub strategies: std::ops::Range<usize>,
    /// Tasks this one must start no earlier than (start-start).
    pub start_after_start: Vec<usize>,
    /// Tasks this one must start no earlier than the end of (end-start).
    pub start_after_end: Vec<usize>,
    /// Tasks whose windows never overlap this one's.
    pub excluded: Vec<usize>,
    /// Tasks that wait for this one (either precedence kind).
    pub successors: Vec<usize>,
}

/// A subtask already done or under way: its robot and start are given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fixed {
    pub subtask: usize,
    pub robot: usize,
    pub start: f64,
}

/// The indexed problem. Built by [`Problem::new`], which checks every rule.
#[derive(Clone, Debug)]
pub struct Problem {
    pub name: String,
    pub robots: Vec<Robot>,
    pub skills: Vec<String>,
    /// `robot_skills[r][s]`: robot r has skill s.
    pub robot_skills: Vec<Vec<bool>>,
    pub tasks: Vec<Task>,
    pub strategies: Vec<Strategy>,
    pub subtasks: Vec<Subtask>,
    /// Same-robot groups: global subtask indices, each group inside one strategy.
    pub groups: Vec<Vec<usize>>,
    pub precedences: Vec<(usize, usize, PrecedenceKind)>,
    pub exclusions: Vec<(usize, usize)>,
    /// Task indices in an order where every task comes after its predecessors.
    pub task_order: Vec<usize>,
    pub travel: Travel,
    /// Subtasks already done or running, with the time before which nothing new starts.
    pub fixed: Vec<Fixed>,
    pub now: f64,
    pub instance: Instance,
}

impl Problem {
    /// Parses `mrta-sched/1` JSON text and checks it.
    pub fn from_json(text: &str) -> Result<Problem, InstanceError> {
        let instance: Instance =
            serde_json::from_str(text).map_err(|e| InstanceError::Malformed(e.to_string()))?;
        Problem::new(instance)
    }

    /// Checks an instance and indexes it.
    pub fn new(instance: Instance) -> Result<Problem, InstanceError> {
        use InstanceError as E;
        if instance.format != "mrta-sched/1" {
            return Err(E::WrongFormat(instance.format.clone()));
        }
        if instance.robots.is_empty() {
            return Err(E::NoRobots);
        }
        if instance.tasks.is_empty() {
            return Err(E::NoTasks);
        }
        let finite = |v: f64, place: String, what| {
            if v.is_finite() { Ok(()) } else { Err(E::NotFinite { place, what }) }
        };
        let mut skill_index: BTreeMap<String, usize> = BTreeMap::new();
        let mut skills = Vec::new();
        let mut intern = |name: &str, skills: &mut Vec<String>| {
            *skill_index.entry(name.to_string()).or_insert_with(|| {
                skills.push(name.to_string());
                skills.len() - 1
            })
        };
        let mut robots = Vec::new();
        let mut robot_skill_ids = Vec::new();
        for (r, spec) in instance.robots.iter().enumerate() {
            let place = format!("robot {r} (`{}`)", spec.id);
            finite(spec.start[0], place.clone(), "start")?;
            finite(spec.start[1], place.clone(), "start")?;
            finite(spec.speed, place.clone(), "speed")?;
            if spec.speed <= 0.0 {
                return Err(E::NonPositiveSpeed { robot: r, id: spec.id.clone() });
            }
            let id = if spec.id.is_empty() { format!("r{r}") } else { spec.id.clone() };
            robots.push(Robot { id, start: spec.start, speed: spec.speed });
            robot_skill_ids.push(spec.skills.iter().map(|s| intern(s, &mut skills)).collect::<Vec<_>>());
        }
        let mut tasks = Vec::new();
        let mut strategies = Vec::new();
        let mut subtasks: Vec<Subtask> = Vec::new();
        let mut groups = Vec::new();
        let mut ids = BTreeMap::new();
        for (t, task) in instance.tasks.iter().enumerate() {
            if task.strategies.is_empty() {
                return Err(E::EmptyStrategies { task: t, id: task.id.clone() });
            }
            let first_strategy = strategies.len();
            for (k, strategy) in task.strategies.iter().enumerate() {
                if strategy.subtasks.is_empty() {
                    return Err(E::EmptyStrategy { task: t, strategy: k, id: strategy.id.clone() });
                }
                let base = subtasks.len();
                let n = strategy.subtasks.len();
                for (local, spec) in strategy.subtasks.iter().enumerate() {
                    let place = format!("subtask `{}`", spec.id);
                    finite(spec.duration, place.clone(), "duration")?;
                    finite(spec.location[0], place.clone(), "location")?;
                    finite(spec.location[1], place.clone(), "location")?;
                    if spec.duration < 0.0 {
                        return Err(E::NegativeDuration { subtask: spec.id.clone() });
                    }
                    if ids.insert(spec.id.clone(), ()).is_some() {
                        return Err(E::DuplicateSubtaskId { id: spec.id.clone() });
                    }
                    for (field, list) in [("after", &spec.after), ("same_robot_as", &spec.same_robot_as)] {
                        for &i in list {
                            if i >= n {
                                return Err(E::IndexOutOfRange {
                                    place: place.clone(),
                                    field,
                                    index: i,
                                    len: n,
                                });
                            }
                            if i == local {
                                return Err(E::SelfReference { subtask: spec.id.clone(), field });
                            }
                        }
                    }
                    let skill = intern(&spec.skill, &mut skills);
                    subtasks.push(Subtask {
                        id: spec.id.clone(),
                        task: t,
                        strategy: strategies.len(),
                        skill,
                        duration: spec.duration,
                        location: spec.location,
                        after: spec.after.iter().map(|&i| base + i).collect(),
                        successors: Vec::new(),
                        group: usize::MAX,
                        capable: Vec::new(),
                    });
                }
                // Same-robot groups: connected components of the symmetric relation.
                let mut component: Vec<usize> = (0..n).collect();
                fn root(c: &mut [usize], mut i: usize) -> usize {
                    while c[i] != i {
                        c[i] = c[c[i]];
                        i = c[i];
                    }
                    i
                }
                for (i, spec) in strategy.subtasks.iter().enumerate() {
                    for &j in &spec.same_robot_as {
                        let (a, b) = (root(&mut component, i), root(&mut component, j));
                        component[a.max(b)] = a.min(b);
                    }
                }
                let mut group_of_root = BTreeMap::new();
                for i in 0..n {
                    let r = root(&mut component, i);
                    let g = *group_of_root.entry(r).or_insert_with(|| {
                        groups.push(Vec::new());
                        groups.len() - 1
                    });
                    groups[g].push(base + i);
                    subtasks[base + i].group = g;
                }
                let topological = after_order(&subtasks[base..], base).map_err(|i| E::AfterCycle {
                    task: t,
                    strategy: k,
                    subtask: subtasks[i].id.clone(),
                })?;
                let id =
                    if strategy.id.is_empty() { format!("{}.s{k}", task.id) } else { strategy.id.clone() };
                let roots = (base..subtasks.len()).filter(|&j| subtasks[j].after.is_empty()).collect();
                strategies.push(Strategy { id, task: t, subtasks: base..subtasks.len(), topological, roots });
            }
            let id = if task.id.is_empty() { format!("t{t}") } else { task.id.clone() };
            tasks.push(Task {
                id,
                strategies: first_strategy..strategies.len(),
                start_after_start: Vec::new(),
                start_after_end: Vec::new(),
                excluded: Vec::new(),
                successors: Vec::new(),
            });
        }
        let mut robot_skills = vec![vec![false; skills.len()]; robots.len()];
        for (r, ids) in robot_skill_ids.iter().enumerate() {
            for &s in ids {
                robot_skills[r][s] = true;
            }
        }
        // Capability: a subtask's robots must hold every skill of its group.
        for group in &groups {
            let capable: Vec<usize> = (0..robots.len())
                .filter(|&r| group.iter().all(|&j| robot_skills[r][subtasks[j].skill]))
                .collect();
            if capable.is_empty() {
                let skill_names: Vec<String> = {
                    let mut s: Vec<usize> = group.iter().map(|&j| subtasks[j].skill).collect();
                    s.sort();
                    s.dedup();
                    s.iter().map(|&s| skills[s].clone()).collect()
                };
                if skill_names.len() == 1 || group.len() == 1 {
                    let j = group[0];
                    return Err(E::NoCapableRobot {
                        subtask: subtasks[j].id.clone(),
                        skill: skills[subtasks[j].skill].clone(),
                    });
                }
                if let Some(&j) =
                    group.iter().find(|&&j| !robot_skills.iter().any(|rs| rs[subtasks[j].skill]))
                {
                    return Err(E::NoCapableRobot {
                        subtask: subtasks[j].id.clone(),
                        skill: skills[subtasks[j].skill].clone(),
                    });
                }
                return Err(E::NoRobotForGroup {
                    subtasks: group.iter().map(|&j| subtasks[j].id.clone()).collect(),
                    skills: skill_names,
                });
            }
            for &j in group {
                subtasks[j].capable = capable.clone();
            }
        }
        for j in 0..subtasks.len() {
            for i in subtasks[j].after.clone() {
                subtasks[i].successors.push(j);
            }
        }
        let nt = tasks.len();
        let mut precedences = Vec::new();
        for (p, spec) in instance.task_precedences.iter().enumerate() {
            for (field, index) in [("before", spec.before), ("after", spec.after)] {
                if index >= nt {
                    return Err(E::IndexOutOfRange {
                        place: format!("task precedence {p}"),
                        field,
                        index,
                        len: nt,
                    });
                }
            }
            if spec.before == spec.after {
                return Err(E::PrecedenceCycle { tasks: vec![tasks[spec.before].id.clone(); 2] });
            }
            let (b, a) = (spec.before, spec.after);
            match spec.kind {
                PrecedenceKind::StartStart => push_unique(&mut tasks[a].start_after_start, b),
                PrecedenceKind::EndStart => push_unique(&mut tasks[a].start_after_end, b),
            }
            push_unique(&mut tasks[b].successors, a);
            precedences.push((b, a, spec.kind));
        }
        let mut exclusions = Vec::new();
        for (x, &[a, b]) in instance.task_exclusions.iter().enumerate() {
            for (field, index) in [("first", a), ("second", b)] {
                if index >= nt {
                    return Err(E::IndexOutOfRange {
                        place: format!("task exclusion {x}"),
                        field,
                        index,
                        len: nt,
                    });
                }
            }
            if a == b {
                return Err(E::SelfExclusion { task: a });
            }
            push_unique(&mut tasks[a].excluded, b);
            push_unique(&mut tasks[b].excluded, a);
            exclusions.push((a, b));
        }
        let task_order = topological_tasks(&tasks)?;
        let travel = Travel::euclidean(&robots, &subtasks);
        Ok(Problem {
            name: instance.name.clone(),
            robots,
            skills,
            robot_skills,
            tasks,
            strategies,
            subtasks,
            groups,
            precedences,
            exclusions,
            task_order,
            travel,
            fixed: Vec::new(),
            now: 0.0,
            instance,
        })
    }

    /// Declares subtasks done or running (robot and start given), and the
    /// present time before which nothing new may start. Checks that the fixed
    /// part is itself consistent; the solver then keeps it as it is.
    pub fn with_fixed(mut self, fixed: Vec<Fixed>, now: f64) -> Result<Problem, InstanceError> {
        use InstanceError::Fixed as F;
        if !now.is_finite() || now < 0.0 {
            return Err(F(format!("the present time {now} is not a non-negative number")));
        }
        let mut strategy_of_task: BTreeMap<usize, usize> = BTreeMap::new();
        let mut seen = vec![false; self.subtasks.len()];
        for f in &fixed {
            let Some(sub) = self.subtasks.get(f.subtask) else {
                return Err(F(format!("subtask index {} is out of range", f.subtask)));
            };
            if f.robot >= self.robots.len() || !sub.capable.contains(&f.robot) {
                let robot =
                    self.robots.get(f.robot).map_or(format!("{}", f.robot), |r| format!("`{}`", r.id));
                return Err(F(format!("subtask `{}` cannot be done by robot {robot}", sub.id)));
            }
            if !f.start.is_finite() || f.start < 0.0 || f.start > now {
                return Err(F(format!("subtask `{}` starts at {}, not in [0, now]", sub.id, f.start)));
            }
            if std::mem::replace(&mut seen[f.subtask], true) {
                return Err(F(format!("subtask `{}` is fixed twice", sub.id)));
            }
            if *strategy_of_task.entry(sub.task).or_insert(sub.strategy) != sub.strategy {
                return Err(F(format!(
                    "task `{}` has fixed subtasks of two strategies",
                    self.tasks[sub.task].id
                )));
            }
        }
        let window = |t: usize| {
            let mut w = (f64::INFINITY, f64::NEG_INFINITY);
            for f in fixed.iter().filter(|f| self.subtasks[f.subtask].task == t) {
                w.0 = w.0.min(f.start);
                w.1 = w.1.max(f.start + self.subtasks[f.subtask].duration);
            }
            w
        };
        let complete = |t: usize| {
            strategy_of_task.get(&t).is_some_and(|&s| {
                self.strategies[s].subtasks.clone().all(|j| fixed.iter().any(|f| f.subtask == j))
            })
        };
        for &(before, after, kind) in &self.precedences {
            let (wb, wa) = (window(before), window(after));
            if !wa.0.is_finite() {
                continue;
            }
            let holds = match kind {
                PrecedenceKind::StartStart => wb.0 <= wa.0 + 1e-9,
                PrecedenceKind::EndStart => complete(before) && wb.1 <= wa.0 + 1e-9,
            };
            if !holds {
                return Err(F(format!(
                    "task `{}` has started, but the precedence after task `{}` does not hold",
                    self.tasks[after].id, self.tasks[before].id
                )));
            }
        }
        for &(a, b) in &self.exclusions {
            let (wa, wb) = (window(a), window(b));
            if wa.0.is_finite() && wb.0.is_finite() && !complete(a) && !complete(b) {
                return Err(F(format!(
                    "tasks `{}` and `{}` exclude each other, but both have started and neither is done",
                    self.tasks[a].id, self.tasks[b].id
                )));
            }
            // One done and one under way: the second must have begun after the first ended.
            let overlap = wa.0 < wb.1 - 1e-9 && wb.0 < wa.1 - 1e-9;
            let late = match (complete(a), complete(b)) {
                (true, false) => wb.0 < wa.1 - 1e-9,
                (false, true) => wa.0 < wb.1 - 1e-9,
                _ => false,
            };
            if wa.0.is_finite() && wb.0.is_finite() && (overlap || late) {
                return Err(F(format!(
                    "tasks `{}` and `{}` exclude each other but their fixed subtasks overlap",
                    self.tasks[a].id, self.tasks[b].id
                )));
            }
        }
        let mut sorted = fixed;
        sorted.sort_by(|a, b| a.start.total_cmp(&b.start).then(a.subtask.cmp(&b.subtask)));
        self.fixed = sorted;
        self.now = now;
        Ok(self)
    }

    /// Travel on the world's occupancy grid instead of straight lines.
    pub fn with_grid(mut self, grid: &Grid) -> Result<Problem, InstanceError> {
        let cells = grid.width.checked_mul(grid.height);
        if grid.width == 0 || grid.height == 0 || cells != Some(grid.blocked.len()) {
            return Err(InstanceError::BadGrid(format!(
                "{} x {} cells but {} occupancy values",
                grid.width,
                grid.height,
                grid.blocked.len()
            )));
        }
        if !(grid.cell.is_finite() && grid.cell > 0.0 && grid.origin.iter().all(|v| v.is_finite())) {
            return Err(InstanceError::BadGrid(
                "the cell size must be positive and the origin finite".into(),
            ));
        }
        self.travel = Travel::on_grid(&self.robots, &self.subtasks, grid)
            .map_err(|j| InstanceError::Unreachable { subtask: self.subtasks[j].id.clone() })?;
        Ok(self)
    }

    /// The shortest time robot `r` needs from `from` (a subtask, or its start
    /// when `None`) to subtask `to`.
    pub fn travel_time(&self, r: usize, from: Option<usize>, to: usize) -> f64 {
        self.travel.time(r, from, to)
    }
}

fn push_unique(list: &mut Vec<usize>, value: usize) {
    if !list.contains(&value) {
        list.push(value);
    }
}

/// The subtasks of one strategy (global indices) each after those it waits
/// for, or `Err(global index)` of a subtask on a cycle of `after` dependencies.
fn after_order(subtasks: &[Subtask], base: usize) -> Result<Vec<usize>, usize> {
    let n = subtasks.len();
    let mut indegree: Vec<usize> = subtasks.iter().map(|s| s.after.len()).collect();
    let mut ready: Vec<usize> = (0..n).filter(|&i| indegree[i] == 0).collect();
    let mut order = Vec::new();
    let mut successors = vec![Vec::new(); n];
    for (i, s) in subtasks.iter().enumerate() {
        for &a in &s.after {
            successors[a - base].push(i);
        }
    }
    ready.reverse();
    while let Some(i) = ready.pop() {
        order.push(base + i);
        for &j in &successors[i] {
            indegree[j] -= 1;
            if indegree[j] == 0 {
                ready.push(j);
            }
        }
    }
    if order.len() == n { Ok(order) } else { Err(base + (0..n).find(|&i| indegree[i] > 0).unwrap_or(0)) }
}

/// Tasks in an order that respects every precedence, or the cycle.
fn topological_tasks(tasks: &[Task]) -> Result<Vec<usize>, InstanceError> {
    let n = tasks.len();
    let mut indegree: Vec<usize> =
        tasks.iter().map(|t| t.start_after_start.len() + t.start_after_end.len()).collect();
    let mut ready: std::collections::BTreeSet<usize> = (0..n).filter(|&t| indegree[t] == 0).collect();
    let mut order = Vec::new();
    while let Some(t) = ready.pop_first() {
        order.push(t);
        for &s in &tasks[t].successors {
            // A pair can be related by both kinds: count each edge.
            let edges = tasks[s]
                .start_after_start
                .iter()
                .chain(&tasks[s].start_after_end)
                .filter(|&&p| p == t)
                .count();
            indegree[s] -= edges;
            if indegree[s] == 0 {
                ready.insert(s);
            }
        }
    }
    if order.len() == n {
        return Ok(order);
    }
    // Walk predecessors inside the remaining tasks until one repeats.
    let mut path = vec![(0..n).find(|&t| indegree[t] > 0).unwrap_or(0)];
    loop {
        let t = *path.last().unwrap_or(&0);
        let Some(&p) =
            tasks[t].start_after_start.iter().chain(&tasks[t].start_after_end).find(|&&p| indegree[p] > 0)
        else {
            break;
        };
        if let Some(at) = path.iter().position(|&q| q == p) {
            // path[k + 1] comes before path[k], and p = path[at] before the last.
            let mut cycle: Vec<String> = path[at..].iter().rev().map(|&q| tasks[q].id.clone()).collect();
            cycle.push(tasks[t].id.clone());
            return Err(InstanceError::PrecedenceCycle { tasks: cycle });
        }
        path.push(p);
    }
    Err(InstanceError::PrecedenceCycle { tasks: path.iter().map(|&q| tasks[q].id.clone()).collect() })
}
