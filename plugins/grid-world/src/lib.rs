//! `grid-world`: the world simulator dexter ships. The area is an
//! occupancy grid (square cells, rectangular obstacles); ground robots move
//! along 8-connected A* paths (a diagonal step never cuts the corner of an
//! obstacle; 4-connected if the scenario says so), flying robots in straight
//! lines, each at its speed. `start-subtask` runs a skill for the duration
//! the scenario gives it plus a seeded random delay. Hidden features are
//! reported once, by the first robot that comes within its sensor radius;
//! a feature may grow (a numeric attribute increasing over time, as a fire
//! does). The scenario's timeline injects new features, robot failures and
//! long delays at given times.
//!
//! The whole state, random generator included, is JSON in a snapshot of
//! version `grid-world/1`: the same scenario, commands and steps give the
//! same observations, across a snapshot and restore too.

use std::cell::RefCell;
use std::collections::{BTreeMap, BinaryHeap, HashSet};

use serde::{Deserialize, Serialize};
use serde_json::Value;

wit_bindgen::generate!({
    world: "world-simulator",
    path: "../wit/simulator/0.1.0",
    generate_all,
});

use dexter::simulator::types::{
    CommandKind, Detection, Observations, Pose, RobotCommand, RobotPose, SavedState, SubtaskState,
    SubtaskStatus,
};
use exports::dexter::simulator::simulator::Guest;

const FORMAT: &str = "dexter-scenario/1";
const VERSION: &str = "grid-world/1";
/// The longest simulated interval moved in one go: detections and events
/// are checked at least this often.
const SUBSTEP_S: f64 = 0.1;
/// Who reports a feature the operator announces.
const OPERATOR: &str = "operator";

// ------------------------------------------------------------ the scenario

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Scenario {
    format: String,
    #[serde(default)]
    #[allow(dead_code)]
    name: String,
    /// The mission the scenario is for, relative to the file (the runtime
    /// reads it; the simulator does not need it).
    #[serde(default)]
    #[allow(dead_code)]
    mission: String,
    /// Tasks the operator asks for at given times: the runtime's, not the
    /// world's, so the simulator only lets them through.
    #[serde(default)]
    #[allow(dead_code)]
    operator: Vec<Value>,
    #[serde(default)]
    seed: u64,
    grid: GridSpec,
    /// The default sensor radius, metres.
    #[serde(default = "default_sensor_radius")]
    sensor_radius_m: f64,
    robots: Vec<RobotSpec>,
    #[serde(default)]
    skills: BTreeMap<String, SkillSpec>,
    #[serde(default)]
    features: Vec<FeatureSpec>,
    #[serde(default)]
    timeline: Vec<EventSpec>,
}

fn default_sensor_radius() -> f64 {
    5.0
}

fn default_cell() -> f64 {
    1.0
}

fn default_connectivity() -> u8 {
    8
}

#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridSpec {
    width_m: f64,
    height_m: f64,
    #[serde(default = "default_cell")]
    cell_m: f64,
    /// 8 (default) or 4.
    #[serde(default = "default_connectivity")]
    connectivity: u8,
    #[serde(default)]
    obstacles: Vec<Rect>,
}

/// A rectangle in metres: every cell it overlaps is blocked.
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Rect {
    x: f64,
    y: f64,
    w: f64,
    h: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotSpec {
    name: String,
    #[serde(rename = "type")]
    robot_type: String,
    position: [f64; 2],
    speed: f64,
    #[serde(default)]
    flies: bool,
    sensor_radius_m: Option<f64>,
}

#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SkillSpec {
    duration_s: f64,
    /// The random delay is uniform in [0, jitter_s].
    #[serde(default)]
    jitter_s: f64,
}

#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FeatureSpec {
    id: String,
    kind: String,
    position: [f64; 2],
    #[serde(default = "empty_object")]
    attributes: Value,
    grow: Option<Growth>,
}

fn empty_object() -> Value {
    Value::Object(Default::default())
}

/// A numeric attribute that increases while the simulation runs.
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Growth {
    attribute: String,
    per_s: f64,
    max: Option<f64>,
}

/// One event of the timeline, at `at_s` seconds.
#[derive(Clone, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case", deny_unknown_fields)]
enum EventSpec {
    /// A feature appears: hidden until a robot comes close, or reported
    /// right away by `seen_by` (a robot, or `operator`).
    Feature { at_s: f64, feature: FeatureSpec, seen_by: Option<String> },
    /// The robot stops for good.
    Failure { at_s: f64, robot: String },
    /// The robot's running subtask (or its next one) takes `delay_s` longer.
    Delay { at_s: f64, robot: String, delay_s: f64 },
}

impl EventSpec {
    fn at_s(&self) -> f64 {
        match self {
            EventSpec::Feature { at_s, .. }
            | EventSpec::Failure { at_s, .. }
            | EventSpec::Delay { at_s, .. } => *at_s,
        }
    }
}

// ------------------------------------------------------------ the state

#[derive(Clone, Serialize, Deserialize)]
struct Robot {
    name: String,
    robot_type: String,
    x: f64,
    y: f64,
    heading: f64,
    speed: f64,
    flies: bool,
    sensor_radius_m: f64,
    failed: bool,
    /// Waypoints left, the goal last.
    path: Vec<(f64, f64)>,
    subtask: Option<Subtask>,
    /// A delay injected while no subtask ran, for the next one.
    pending_delay_s: f64,
}

#[derive(Clone, Serialize, Deserialize)]
struct Subtask {
    name: String,
    elapsed_s: f64,
    nominal_s: f64,
    jitter_s: f64,
    injected_s: f64,
}

impl Subtask {
    fn total(&self) -> f64 {
        self.nominal_s + self.jitter_s + self.injected_s
    }

    /// Seconds behind the plan: an injected delay shows at once, the random
    /// one as it accrues.
    fn delay(&self) -> f64 {
        self.injected_s.max(self.elapsed_s - self.nominal_s).max(0.0)
    }
}

#[derive(Clone, Serialize, Deserialize)]
struct Feature {
    spec: FeatureSpec,
    detected: bool,
}

#[derive(Clone, Serialize, Deserialize)]
struct World {
    time_s: f64,
    rng: u64,
    grid: GridSpec,
    cols: usize,
    rows: usize,
    blocked: Vec<bool>,
    robots: Vec<Robot>,
    skills: BTreeMap<String, SkillSpec>,
    features: Vec<Feature>,
    /// Events still to come, in time order.
    timeline: Vec<EventSpec>,
}

thread_local! {
    static WORLD: RefCell<Option<World>> = const { RefCell::new(None) };
}

// ------------------------------------------------------------ randomness

/// splitmix64 to spread the seed, then xorshift64*.
fn seed_rng(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    let z = z ^ (z >> 31);
    if z == 0 { 1 } else { z }
}

fn next_unit(state: &mut u64) -> f64 {
    let mut x = *state;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    *state = x;
    (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
}

// ------------------------------------------------------------ loading

fn finite_positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

fn load(text: &str) -> Result<World, String> {
    let scenario: Scenario = serde_json::from_str(text).map_err(|e| format!("not a scenario: {e}"))?;
    if scenario.format != FORMAT {
        return Err(format!("the format is `{}`; this simulator reads `{FORMAT}`", scenario.format));
    }
    let grid = scenario.grid;
    if !finite_positive(grid.width_m) || !finite_positive(grid.height_m) || !finite_positive(grid.cell_m) {
        return Err("the grid's width_m, height_m and cell_m must be positive".into());
    }
    if grid.connectivity != 4 && grid.connectivity != 8 {
        return Err(format!("the grid's connectivity is {}; it must be 4 or 8", grid.connectivity));
    }
    let cols = (grid.width_m / grid.cell_m).ceil() as usize;
    let rows = (grid.height_m / grid.cell_m).ceil() as usize;
    if cols.saturating_mul(rows) > 4_000_000 {
        return Err(format!("a grid of {cols} x {rows} cells is too large"));
    }
    let mut blocked = vec![false; cols * rows];
    for (i, r) in grid.obstacles.iter().enumerate() {
        if ![r.x, r.y, r.w, r.h].iter().all(|v| v.is_finite()) || r.w <= 0.0 || r.h <= 0.0 {
            return Err(format!("obstacle {}: its size must be positive", i + 1));
        }
        let c0 = (r.x / grid.cell_m).floor().max(0.0) as usize;
        let r0 = (r.y / grid.cell_m).floor().max(0.0) as usize;
        let c1 = (((r.x + r.w) / grid.cell_m).ceil().max(0.0) as usize).min(cols);
        let r1 = (((r.y + r.h) / grid.cell_m).ceil().max(0.0) as usize).min(rows);
        for row in r0..r1 {
            for col in c0..c1 {
                blocked[row * cols + col] = true;
            }
        }
    }
    let mut world = World {
        time_s: 0.0,
        rng: seed_rng(scenario.seed),
        grid,
        cols,
        rows,
        blocked,
        robots: Vec::new(),
        skills: BTreeMap::new(),
        features: Vec::new(),
        timeline: Vec::new(),
    };
    if !finite_positive(scenario.sensor_radius_m) {
        return Err(format!("sensor_radius_m is {}; it must be positive", scenario.sensor_radius_m));
    }
    let mut names = HashSet::new();
    for r in scenario.robots {
        if !names.insert(r.name.clone()) {
            return Err(format!("robot `{}` is listed twice", r.name));
        }
        if !finite_positive(r.speed) {
            return Err(format!("robot `{}` has speed {}; it must be positive", r.name, r.speed));
        }
        let radius = r.sensor_radius_m.unwrap_or(scenario.sensor_radius_m);
        if !finite_positive(radius) {
            return Err(format!("robot `{}` has sensor radius {radius}; it must be positive", r.name));
        }
        world.check_place(&format!("robot `{}` starts at", r.name), r.position)?;
        world.robots.push(Robot {
            name: r.name,
            robot_type: r.robot_type,
            x: r.position[0],
            y: r.position[1],
            heading: 0.0,
            speed: r.speed,
            flies: r.flies,
            sensor_radius_m: radius,
            failed: false,
            path: Vec::new(),
            subtask: None,
            pending_delay_s: 0.0,
        });
    }
    for (name, s) in &scenario.skills {
        if !(s.duration_s.is_finite() && s.duration_s >= 0.0 && s.jitter_s.is_finite() && s.jitter_s >= 0.0) {
            return Err(format!("skill `{name}`: duration_s and jitter_s must be zero or more"));
        }
    }
    world.skills = scenario.skills;
    let mut ids = HashSet::new();
    let mut check_feature = |world: &World, f: &FeatureSpec| -> Result<(), String> {
        if !ids.insert(f.id.clone()) {
            return Err(format!("feature `{}` is listed twice", f.id));
        }
        if !f.attributes.is_object() {
            return Err(format!("feature `{}`: its attributes must be a JSON object", f.id));
        }
        if let Some(g) = &f.grow {
            if !g.per_s.is_finite() || g.max.is_some_and(|m| !m.is_finite()) {
                return Err(format!("feature `{}`: its growth must be a finite number", f.id));
            }
            if !f.attributes.get(&g.attribute).is_none_or(Value::is_number) {
                return Err(format!(
                    "feature `{}`: the growing attribute `{}` is not a number",
                    f.id, g.attribute
                ));
            }
        }
        world.check_place(&format!("feature `{}` is at", f.id), f.position)
    };
    for f in scenario.features {
        check_feature(&world, &f)?;
        world.features.push(Feature { spec: f, detected: false });
    }
    for e in &scenario.timeline {
        let at_s = e.at_s();
        if !(at_s.is_finite() && at_s >= 0.0) {
            return Err(format!("a timeline event is at {at_s} s; its time must be zero or more"));
        }
        let robot = match e {
            EventSpec::Feature { feature, seen_by, .. } => {
                check_feature(&world, feature)?;
                seen_by.as_ref().filter(|r| *r != OPERATOR)
            }
            EventSpec::Failure { robot, .. } => Some(robot),
            EventSpec::Delay { robot, delay_s, .. } => {
                if !(delay_s.is_finite() && *delay_s >= 0.0) {
                    return Err(format!("the delay at {at_s} s is {delay_s} s; it must be zero or more"));
                }
                Some(robot)
            }
        };
        if let Some(robot) = robot
            && !names.contains(robot)
        {
            return Err(format!(
                "the timeline event at {at_s} s names robot `{robot}`, which is not in the scenario"
            ));
        }
    }
    world.timeline = scenario.timeline;
    // Stable: events at one time keep the file's order.
    world.timeline.sort_by(|a, b| a.at_s().total_cmp(&b.at_s()));
    Ok(world)
}

// ------------------------------------------------------------ the grid

impl World {
    fn inside(&self, p: [f64; 2]) -> bool {
        p.iter().all(|v| v.is_finite())
            && (0.0..=self.grid.width_m).contains(&p[0])
            && (0.0..=self.grid.height_m).contains(&p[1])
    }

    fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        let col = ((x / self.grid.cell_m).floor().max(0.0) as usize).min(self.cols - 1);
        let row = ((y / self.grid.cell_m).floor().max(0.0) as usize).min(self.rows - 1);
        (col, row)
    }

    fn is_blocked(&self, (col, row): (usize, usize)) -> bool {
        self.blocked[row * self.cols + col]
    }

    fn centre(&self, (col, row): (usize, usize)) -> (f64, f64) {
        ((col as f64 + 0.5) * self.grid.cell_m, (row as f64 + 0.5) * self.grid.cell_m)
    }

    fn check_place(&self, what: &str, p: [f64; 2]) -> Result<(), String> {
        if !self.inside(p) {
            return Err(format!(
                "{what} ({}, {}), outside the {} m x {} m area",
                p[0], p[1], self.grid.width_m, self.grid.height_m
            ));
        }
        if self.is_blocked(self.cell_of(p[0], p[1])) {
            return Err(format!("{what} ({}, {}), inside an obstacle", p[0], p[1]));
        }
        Ok(())
    }

    /// A* from one cell to another; the cells after `from`, `to` last.
    fn a_star(&self, from: (usize, usize), to: (usize, usize)) -> Option<Vec<(usize, usize)>> {
        let index = |(c, r): (usize, usize)| r * self.cols + c;
        let eight = self.grid.connectivity == 8;
        let heuristic = |(c, r): (usize, usize)| {
            let dx = c.abs_diff(to.0) as f64;
            let dy = r.abs_diff(to.1) as f64;
            if eight { dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy) } else { dx + dy }
        };
        let mut cost = vec![f64::INFINITY; self.cols * self.rows];
        let mut came = vec![usize::MAX; self.cols * self.rows];
        let mut open = BinaryHeap::new();
        cost[index(from)] = 0.0;
        // Ties broken by the cell index: the same path every time.
        open.push(Open { f: heuristic(from), cell: index(from) });
        while let Some(Open { f, cell }) = open.pop() {
            let (c, r) = (cell % self.cols, cell / self.cols);
            if (c, r) == to {
                let mut path = vec![to];
                let mut at = cell;
                while came[at] != usize::MAX && came[at] != index(from) {
                    at = came[at];
                    path.push((at % self.cols, at / self.cols));
                }
                path.reverse();
                return Some(path);
            }
            if f > cost[cell] + heuristic((c, r)) + 1e-9 {
                continue;
            }
            for (dc, dr) in [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)] {
                let diagonal = dc != 0 && dr != 0;
                if diagonal && !eight {
                    continue;
                }
                let (nc, nr) = (c as i64 + dc, r as i64 + dr);
                if nc < 0 || nr < 0 || nc >= self.cols as i64 || nr >= self.rows as i64 {
                    continue;
                }
                let next = (nc as usize, nr as usize);
                if self.is_blocked(next) {
                    continue;
                }
                // No cutting an obstacle's corner.
                if diagonal && (self.is_blocked((nc as usize, r)) || self.is_blocked((c, nr as usize))) {
                    continue;
                }
                let step = if diagonal { std::f64::consts::SQRT_2 } else { 1.0 };
                let g = cost[cell] + step;
                if g < cost[index(next)] {
                    cost[index(next)] = g;
                    came[index(next)] = cell;
                    open.push(Open { f: g + heuristic(next), cell: index(next) });
                }
            }
        }
        None
    }

    fn plan(&self, robot: &Robot, x: f64, y: f64) -> Result<Vec<(f64, f64)>, String> {
        if !self.inside([x, y]) {
            return Err(format!(
                "robot `{}` cannot go to ({x}, {y}), outside the {} m x {} m area",
                robot.name, self.grid.width_m, self.grid.height_m
            ));
        }
        if robot.flies {
            return Ok(vec![(x, y)]);
        }
        let (from, to) = (self.cell_of(robot.x, robot.y), self.cell_of(x, y));
        if self.is_blocked(to) {
            return Err(format!("robot `{}` cannot go to ({x}, {y}), inside an obstacle", robot.name));
        }
        if from == to {
            return Ok(vec![(x, y)]);
        }
        let cells = self
            .a_star(from, to)
            .ok_or_else(|| format!("robot `{}` has no path to ({x}, {y})", robot.name))?;
        let mut path: Vec<(f64, f64)> = cells.into_iter().map(|c| self.centre(c)).collect();
        // The goal itself, not its cell's centre.
        if let Some(last) = path.last_mut() {
            *last = (x, y);
        }
        Ok(path)
    }
}

#[derive(PartialEq)]
struct Open {
    f: f64,
    cell: usize,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        // A min-heap on f, then on the cell.
        other.f.total_cmp(&self.f).then_with(|| other.cell.cmp(&self.cell))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

// ------------------------------------------------------------ running

fn pose(x: f64, y: f64, heading: f64) -> Pose {
    Pose { x, y, heading }
}

fn detection(f: &FeatureSpec, by: &str) -> Detection {
    Detection {
        feature: f.kind.clone(),
        id: f.id.clone(),
        at: pose(f.position[0], f.position[1], 0.0),
        attributes: f.attributes.to_string(),
        by_robot: by.to_string(),
    }
}

/// The skill a subtask name runs: the whole name, or the part before a
/// `(`, `:` or space (`spray_water(fire_a)`).
fn skill_of<'a>(skills: &'a BTreeMap<String, SkillSpec>, name: &str) -> Option<&'a SkillSpec> {
    skills.get(name).or_else(|| {
        let head = name.split(['(', ':', ' ']).next().unwrap_or(name);
        skills.get(head)
    })
}

impl World {
    fn apply(&mut self, commands: Vec<RobotCommand>) -> Result<(), String> {
        // Checked as a whole first: a refused batch changes nothing.
        let mut changes = Vec::new();
        for command in commands {
            let i = self
                .robots
                .iter()
                .position(|r| r.name == command.robot)
                .ok_or_else(|| format!("no robot `{}`", command.robot))?;
            let robot = &self.robots[i];
            if robot.failed {
                return Err(format!("robot `{}` has failed", robot.name));
            }
            let change = match command.kind {
                CommandKind::MoveTo(p) => Change::Path(self.plan(robot, p.x, p.y)?),
                CommandKind::StartSubtask(name) => {
                    let skill = skill_of(&self.skills, &name)
                        .ok_or_else(|| format!("no skill `{name}` in the scenario"))?;
                    Change::Subtask(name, skill.duration_s, skill.jitter_s)
                }
                CommandKind::Stop => Change::Stop,
            };
            changes.push((i, change));
        }
        for (i, change) in changes {
            match change {
                Change::Path(path) => self.robots[i].path = path,
                Change::Subtask(name, nominal_s, jitter) => {
                    let jitter_s = jitter * next_unit(&mut self.rng);
                    let robot = &mut self.robots[i];
                    robot.path.clear();
                    let injected_s = std::mem::take(&mut robot.pending_delay_s);
                    robot.subtask = Some(Subtask { name, elapsed_s: 0.0, nominal_s, jitter_s, injected_s });
                }
                Change::Stop => {
                    let robot = &mut self.robots[i];
                    robot.path.clear();
                    robot.subtask = None;
                }
            }
        }
        Ok(())
    }

    fn step(&mut self, dt_s: f64) -> Observations {
        let dt = if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
        let t0 = self.time_s;
        let n = (dt / SUBSTEP_S).ceil().max(1.0) as usize;
        let h = dt / n as f64;
        let mut seen = Observations {
            time_s: 0.0,
            poses: Vec::new(),
            detections: Vec::new(),
            subtasks: Vec::new(),
            failures: Vec::new(),
        };
        // The last status of each subtask in this step.
        let mut statuses: Vec<SubtaskStatus> = Vec::new();
        for k in 1..=n {
            let now = if k == n { t0 + dt } else { t0 + dt * (k as f64 / n as f64) };
            self.events(now, &mut seen, &mut statuses);
            for robot in self.robots.iter_mut().filter(|r| !r.failed) {
                advance(robot, h);
                if let Some(mut task) = robot.subtask.take() {
                    task.elapsed_s += h;
                    let done = task.elapsed_s >= task.total() - 1e-9;
                    let state = if done { SubtaskState::Done } else { SubtaskState::Running };
                    record(&mut statuses, &robot.name, &task, state);
                    if !done {
                        robot.subtask = Some(task);
                    }
                }
            }
            for f in &mut self.features {
                if let Some(g) = &f.spec.grow {
                    grow(&mut f.spec.attributes, g, h);
                }
            }
            for f in self.features.iter_mut().filter(|f| !f.detected) {
                let by = self.robots.iter().find(|r| {
                    !r.failed
                        && (r.x - f.spec.position[0]).hypot(r.y - f.spec.position[1]) <= r.sensor_radius_m
                });
                if let Some(by) = by {
                    f.detected = true;
                    seen.detections.push(detection(&f.spec, &by.name));
                }
            }
        }
        self.time_s = t0 + dt;
        seen.time_s = self.time_s;
        seen.subtasks = statuses;
        seen.poses = self
            .robots
            .iter()
            .map(|r| RobotPose { robot: r.name.clone(), pose: pose(r.x, r.y, r.heading) })
            .collect();
        seen
    }

    fn events(&mut self, now: f64, seen: &mut Observations, statuses: &mut Vec<SubtaskStatus>) {
        let due = self.timeline.iter().take_while(|e| e.at_s() <= now + 1e-9).count();
        for event in self.timeline.drain(..due).collect::<Vec<_>>() {
            match event {
                EventSpec::Feature { feature, seen_by, .. } => {
                    let detected = seen_by.is_some();
                    if let Some(by) = seen_by {
                        seen.detections.push(detection(&feature, &by));
                    }
                    self.features.push(Feature { spec: feature, detected });
                }
                EventSpec::Failure { robot, .. } => {
                    if let Some(r) = self.robots.iter_mut().find(|r| r.name == robot && !r.failed) {
                        r.failed = true;
                        r.path.clear();
                        if let Some(task) = r.subtask.take() {
                            record(statuses, &r.name, &task, SubtaskState::Failed);
                        }
                        seen.failures.push(robot);
                    }
                }
                EventSpec::Delay { robot, delay_s, .. } => {
                    if let Some(r) = self.robots.iter_mut().find(|r| r.name == robot && !r.failed) {
                        match &mut r.subtask {
                            Some(task) => task.injected_s += delay_s,
                            None => r.pending_delay_s += delay_s,
                        }
                    }
                }
            }
        }
    }
}

enum Change {
    Path(Vec<(f64, f64)>),
    Subtask(String, f64, f64),
    Stop,
}

fn record(statuses: &mut Vec<SubtaskStatus>, robot: &str, task: &Subtask, state: SubtaskState) {
    let status =
        SubtaskStatus { robot: robot.to_string(), subtask: task.name.clone(), state, delay_s: task.delay() };
    match statuses.iter_mut().find(|s| s.robot == robot && s.subtask == task.name) {
        Some(old) => *old = status,
        None => statuses.push(status),
    }
}

/// Moves a robot along its path for `h` seconds.
fn advance(robot: &mut Robot, h: f64) {
    let mut reach = robot.speed * h;
    while reach > 0.0 {
        let Some(&(wx, wy)) = robot.path.first() else { break };
        let (dx, dy) = (wx - robot.x, wy - robot.y);
        let distance = dx.hypot(dy);
        if distance > 0.0 {
            robot.heading = dy.atan2(dx);
        }
        if distance <= reach {
            (robot.x, robot.y) = (wx, wy);
            robot.path.remove(0);
            reach -= distance;
        } else {
            robot.x += dx / distance * reach;
            robot.y += dy / distance * reach;
            reach = 0.0;
        }
    }
}

fn grow(attributes: &mut Value, g: &Growth, h: f64) {
    let Some(map) = attributes.as_object_mut() else { return };
    let old = map.get(&g.attribute).and_then(Value::as_f64).unwrap_or(0.0);
    let mut new = old + g.per_s * h;
    if let Some(max) = g.max {
        new = new.min(max);
    }
    if let Some(number) = serde_json::Number::from_f64(new) {
        map.insert(g.attribute.clone(), Value::Number(number));
    }
}

// ------------------------------------------------------------ the component

struct GridWorld;

fn with_world<T>(f: impl FnOnce(&mut World) -> T) -> Result<T, String> {
    WORLD.with(|w| w.borrow_mut().as_mut().map(f).ok_or_else(|| "no scenario is loaded".to_string()))
}

impl Guest for GridWorld {
    fn load_scenario(scenario: String) -> Result<(), String> {
        let world = load(&scenario)?;
        WORLD.with(|w| *w.borrow_mut() = Some(world));
        Ok(())
    }

    fn apply(commands: Vec<RobotCommand>) -> Result<(), String> {
        with_world(|w| w.apply(commands))?
    }

    fn step(dt_s: f64) -> Observations {
        with_world(|w| w.step(dt_s)).unwrap_or(Observations {
            time_s: 0.0,
            poses: Vec::new(),
            detections: Vec::new(),
            subtasks: Vec::new(),
            failures: Vec::new(),
        })
    }

    fn snapshot() -> SavedState {
        WORLD.with(|w| SavedState {
            version: VERSION.to_string(),
            data: serde_json::to_vec(&*w.borrow()).unwrap_or_default(),
        })
    }

    fn restore(state: SavedState) -> Result<(), String> {
        if state.version != VERSION {
            return Err(format!("this build reads snapshots of `{VERSION}`, not `{}`", state.version));
        }
        let world: Option<World> =
            serde_json::from_slice(&state.data).map_err(|e| format!("a corrupt snapshot: {e}"))?;
        if let Some(w) = &world
            && (w.blocked.len() != w.cols * w.rows || w.cols == 0 || w.rows == 0)
        {
            return Err("a corrupt snapshot: the grid does not match its size".into());
        }
        WORLD.with(|w| *w.borrow_mut() = world);
        Ok(())
    }
}

export!(GridWorld);
