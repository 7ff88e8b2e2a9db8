//! A mission running against a world: the event loop of online adaptation.
//!
//! Each step of the [`World`] brings observations; they become events of
//! the seven kinds ([`EventKind`]); the mission's policy names the modules
//! each kind re-runs (comprehend: the task DAG grows a node per new
//! instance; generate: strategies for the task types in play, through the
//! generator and its cache; reschedule: an incremental re-plan from where
//! the fleet is, warm-started from the last plan). Every step a human
//! verifies (`verify` in the policy) goes through an [`Approver`]; every
//! plan goes through the safety net ([`safety`] and the schedule
//! validator) before a robot sees it; the plan is carried out by
//! [`execute`]. Everything is written to the [`journal`] as it happens.
//!
//! The loop is synchronous and deterministic for a seed and a world: the
//! caller (the CLI, on tokio) owns time, signals and printing.

pub mod execute;
pub mod journal;
pub mod metrics;
pub mod replan;
pub mod safety;
pub mod verify;
pub mod world;

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use dexter_compiler::dag::TaskDag;
use dexter_compiler::model::{EventKind, Gate, Model, Module, TaskId};

use crate::generate::layered::TaskRelation;
use crate::generate::{Generator, LayeredDag, TaskStrategies};
use crate::ground::{self, TaskInstance};
use crate::scene::{Site, SiteFeature};
use crate::schedule::problem::{PrecedenceKind, StrategySpec, SubtaskSpec};
use crate::schedule::validate::validate;
use crate::schedule::{self, Fixed, Plan, Problem};
use execute::{Execution, Planned, RobotRun, Started};
use journal::{Entry, EventRecord, ModuleRecord, PlanEntry, PlanRecord, RobotPlan};
use metrics::Metrics;
use safety::{MissionCheck, TaskWindow, Trigger};
use verify::{Approver, Decision, Edit, Review};
use world::{Observations, SubtaskState, World, WorldError};

/// How a run goes.
#[derive(Clone, Debug)]
pub struct Options {
    pub seed: u64,
    /// Simulated seconds after which the run ends.
    pub until: f64,
    /// Simulated seconds per world step.
    pub step: f64,
    /// The scheduler's time per re-plan.
    pub plan_time: Duration,
    /// End once every task is done and nothing happened for this long.
    pub idle_stop: f64,
    /// Baseline: the greedy list schedule instead of the optimiser.
    pub greedy: bool,
    /// Baseline: run generation at every event, whatever the policy says.
    pub generate_every_event: bool,
    /// Save the world every this many steps (and after a hot swap), to
    /// restart from after a crash; the steps since are replayed.
    pub save_every: u32,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            seed: 0,
            until: 3600.0,
            step: 1.0,
            plan_time: Duration::from_millis(200),
            idle_stop: 120.0,
            greedy: false,
            generate_every_event: false,
            save_every: 60,
        }
    }
}

/// What the log's first entry names.
#[derive(Clone, Debug, Default)]
pub struct Names {
    pub mission: String,
    pub scenario: String,
    pub llm: String,
}

/// Everything a run starts from.
pub struct Setup<'a> {
    pub model: &'a Model,
    /// The mission's task DAG (type level); it grows a node per instance.
    pub dag: TaskDag,
    /// Its precedences and exclusions between task types, by name.
    pub relations: Vec<TaskRelation>,
    pub check: MissionCheck,
    pub generator: Generator<'a>,
    /// The fleet at its starts and the world's known features.
    pub site: Site,
    pub options: Options,
    pub names: Names,
    /// Tasks the operator asks for at given times, in time order.
    pub requests: Vec<OperatorRequest>,
}

/// A task the operator asks for while the mission runs: another report, a
/// task type the mission's goals do not ask for, a task about a feature.
#[derive(Clone, Debug, PartialEq)]
pub struct OperatorRequest {
    /// Simulated seconds.
    pub at: f64,
    pub task: TaskId,
    /// The feature a parameterised task is about, by id (known by then).
    pub feature: Option<String>,
}

/// An event: its kind and what it is about.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    pub kind: EventKind,
    pub what: String,
}

/// What the loop reports as it goes.
#[derive(Clone, Debug)]
pub struct Progress {
    pub time: f64,
    pub tasks_known: usize,
    pub tasks_done: usize,
    pub running: usize,
    pub events: u32,
}

/// One task instance the run knows of.
#[derive(Clone, Debug)]
struct TaskRun {
    instance: TaskInstance,
    started: Option<f64>,
    done: Option<f64>,
    /// The strategy it started with, as grounded then.
    strategy: Option<StrategySpec>,
    /// Rejected at the comprehension gate: never planned.
    held: bool,
    /// Subtasks finished for it, redone ones included.
    subtasks_done: usize,
}

/// Why the safety net (or the scheduler) gave no plan, and the task types
/// the broken parts of the mission name.
struct Refusal {
    message: String,
    tasks: Vec<String>,
}

impl From<String> for Refusal {
    fn from(message: String) -> Refusal {
        Refusal { message, tasks: Vec::new() }
    }
}

/// What every subtask of a task waits for before it starts.
#[derive(Clone)]
struct TaskWaits {
    /// Tasks that must have started (start-start precedences).
    started_first: Vec<String>,
    /// Tasks that must be finished (end-start, and exclusion partners the
    /// plan puts first).
    done_first: Vec<String>,
    /// Every exclusion partner: none may be under way when it starts.
    excluded: Vec<String>,
}

/// The sim time of the last thing that moved the mission on.
const STALL_S: f64 = 60.0;

pub struct Run<'a, 'h> {
    model: &'a Model,
    dag: TaskDag,
    relations: Vec<TaskRelation>,
    check: MissionCheck,
    generator: Generator<'a>,
    options: Options,
    names: Names,
    nominal: Vec<TaskId>,
    site: Site,
    strategies: BTreeMap<String, TaskStrategies>,
    tasks: Vec<TaskRun>,
    seen_bindings: BTreeSet<(usize, Vec<usize>)>,
    triggers: Vec<Trigger>,
    execution: Execution,
    current: Option<(Problem, Plan)>,
    edits: Vec<Edit>,
    reviews: BTreeMap<Gate, usize>,
    comprehended: BTreeSet<String>,
    metrics: Metrics,
    now: f64,
    last_progress: f64,
    requests: std::collections::VecDeque<OperatorRequest>,
    /// Strategies the operator dropped, by task type and description.
    dropped: BTreeSet<(String, String)>,
    /// Parts of the mission already reported as set apart.
    said: BTreeSet<String>,
    approver: &'h mut dyn Approver,
    journal: &'h mut dyn FnMut(&Entry),
}

impl<'a, 'h> Run<'a, 'h> {
    pub fn new(setup: Setup<'a>, approver: &'h mut dyn Approver, journal: &'h mut dyn FnMut(&Entry)) -> Self {
        let nominal = setup
            .dag
            .types
            .iter()
            .filter(|(_, n)| setup.dag.graph[**n].nominal)
            .filter_map(|(name, _)| setup.model.tasks.iter().position(|t| t.name == *name))
            .map(|i| TaskId(i as u32))
            .collect();
        let robots = setup
            .site
            .robots
            .iter()
            .map(|r| RobotRun {
                id: r.id.clone(),
                alive: true,
                pose: r.position,
                running: None,
                heading: None,
                queue: Default::default(),
            })
            .collect();
        let mut check = setup.check;
        check.set_recurring(
            setup
                .dag
                .graph
                .node_weights()
                .filter(|n| n.recurring && n.instance.is_none())
                .map(|n| n.task.clone())
                .collect(),
        );
        Run {
            model: setup.model,
            dag: setup.dag,
            relations: setup.relations,
            check,
            generator: setup.generator,
            options: setup.options,
            names: setup.names,
            nominal,
            site: setup.site,
            strategies: BTreeMap::new(),
            tasks: Vec::new(),
            seen_bindings: BTreeSet::new(),
            triggers: Vec::new(),
            execution: Execution { robots, ..Execution::default() },
            current: None,
            edits: Vec::new(),
            reviews: BTreeMap::new(),
            comprehended: BTreeSet::new(),
            metrics: Metrics::default(),
            now: 0.0,
            last_progress: 0.0,
            requests: setup.requests.into(),
            dropped: BTreeSet::new(),
            said: BTreeSet::new(),
            approver,
            journal,
        }
    }

    /// Runs to the end: the time limit, every task done and quiet for
    /// `idle_stop`, `stop()` turning true, or a world lost for good. The
    /// log's last entry holds the metrics returned.
    pub fn run(
        mut self,
        world: &mut dyn World,
        stop: &dyn Fn() -> bool,
        progress: &mut dyn FnMut(&Progress),
    ) -> Metrics {
        let wall = Instant::now();
        (self.journal)(&Entry::Start {
            format: journal::FORMAT.into(),
            mission: self.names.mission.clone(),
            scenario: self.names.scenario.clone(),
            seed: self.options.seed,
            robots: self.execution.robots.iter().map(|r| r.id.clone()).collect(),
            approver: self.approver.name().into(),
            llm: self.names.llm.clone(),
        });
        let events = self.discover(&[]);
        if !events.is_empty() {
            self.respond(events);
        }
        let mut world = world::Checkpointed::new(world);
        let world = &mut world;
        let mut steps = 0u32;
        let mut idle_since: Option<f64> = None;
        let reason = loop {
            match self.dispatch(world) {
                Ok(events) if !events.is_empty() => {
                    self.respond(events);
                    continue;
                }
                Ok(_) => {}
                Err(reason) => break reason,
            }
            if stop() {
                break "interrupted".to_string();
            }
            if self.now + 1e-9 >= self.options.until {
                break format!("the time limit ({} s) was reached", self.options.until);
            }
            // Nothing running and nothing queued: done, or stuck with what
            // cannot be planned (reported at the end).
            let quiet = self.execution.robots.iter().all(|r| r.running.is_none() && r.queue.is_empty());
            idle_since = if quiet { idle_since.or(Some(self.now)) } else { None };
            if idle_since.is_some_and(|t| self.now - t >= self.options.idle_stop) {
                let undone = self.tasks.iter().filter(|t| t.done.is_none() && !t.held).count();
                break if undone == 0 {
                    format!("every task is done and nothing happened for {} s", self.options.idle_stop)
                } else {
                    format!("nothing could be done for {} s, {undone} tasks left", self.options.idle_stop)
                };
            }
            let messages = world.maintain();
            // Also after whatever `maintain` reports, a hot swap among them:
            // a restore must go to the build that runs now.
            let maintained = !messages.is_empty();
            for message in messages {
                (self.journal)(&Entry::World { t: self.now, message });
            }
            if self.options.save_every > 0 && (maintained || steps.is_multiple_of(self.options.save_every)) {
                world.checkpoint();
            }
            let observations = match world.step(self.options.step) {
                Ok(o) => o,
                Err(error) => match self.recover(world, error) {
                    Ok(o) => o,
                    Err(reason) => break reason,
                },
            };
            steps += 1;
            let mut events = self.absorb(observations);
            events.extend(self.requested());
            if !events.is_empty() {
                self.respond(events);
            }
            if steps.is_multiple_of(60) {
                progress(&Progress {
                    time: self.now,
                    tasks_known: self.tasks.iter().filter(|t| !t.held).count(),
                    tasks_done: self.tasks.iter().filter(|t| t.done.is_some()).count(),
                    running: self.execution.robots.iter().filter(|r| r.running.is_some()).count(),
                    events: self.metrics.events.values().sum(),
                });
            }
        };
        self.finish(reason, wall.elapsed())
    }

    /// A world that lost its state is restored from the last save, brought
    /// forward by what came after it, and the step tried again, once.
    fn recover(
        &mut self,
        world: &mut world::Checkpointed,
        error: WorldError,
    ) -> Result<Observations, String> {
        let WorldError::Lost(why) = &error else { return Err(format!("the world failed: {error}")) };
        let again = |e: WorldError| format!("the world failed again after a restart: {e}");
        world.restore_last().map_err(|failure| match failure {
            world::Recovery::NothingSaved => format!("the world {error}, and nothing was saved"),
            world::Recovery::Restore(e) => format!("the world {error}, and restoring failed: {e}"),
            world::Recovery::Replay(e) => again(e),
        })?;
        (self.journal)(&Entry::World {
            t: self.now,
            message: format!("the world lost its state ({why}); restarted from the last save"),
        });
        world.step(self.options.step).map_err(again)
    }

    // ------------------------------------------------------------ observing

    /// Folds one step's observations into the run; the events they make.
    fn absorb(&mut self, observations: Observations) -> Vec<Event> {
        self.now = observations.time;
        let mut events = Vec::new();
        for (id, pose) in &observations.poses {
            if let Some(robot) = self.execution.robot_mut(id) {
                robot.pose = *pose;
            }
            if let Some(robot) = self.site.robots.iter_mut().find(|r| r.id == *id) {
                robot.position = *pose;
            }
        }
        for status in &observations.subtasks {
            let Some(id) = self.execution.names.get(&status.name).cloned() else { continue };
            match status.state {
                SubtaskState::Done => events.extend(self.finished(&id)),
                SubtaskState::Failed => {
                    if let Some(started) = self.execution.started.remove(&id) {
                        self.free_robot(&started.robot, &id);
                        self.subtask_entry(&started.robot, &id, &started.task, "failed");
                        // A robot lost in this step is the event; its subtask goes with it.
                        if !observations.failures.contains(&started.robot) {
                            events
                                .push(Event { kind: EventKind::SubtaskStatus, what: format!("{id} failed") });
                        }
                    }
                }
                SubtaskState::Running => {
                    let threshold = self.model.policy.delay_threshold;
                    if let Some(started) = self.execution.started.get_mut(&id) {
                        started.delay = status.delay;
                        if status.delay > threshold && !started.late_reported {
                            started.late_reported = true;
                            events.push(Event {
                                kind: EventKind::SubtaskDelay,
                                what: format!("{id} is {:.0} s late", status.delay),
                            });
                        }
                    }
                }
            }
        }
        for (command, why) in &observations.refused {
            self.refused(command, why, &mut events);
        }
        for robot in &observations.failures {
            let Some(run) = self.execution.robot_mut(robot) else { continue };
            if !run.alive {
                continue;
            }
            run.alive = false;
            run.queue.clear();
            run.heading = None;
            if let Some(id) = run.running.take()
                && let Some(started) = self.execution.started.remove(&id)
            {
                self.subtask_entry(robot, &id, &started.task, "failed");
            }
            self.site.robots.retain(|r| r.id != *robot);
            self.metrics.robots_failed.push(robot.clone());
            events.push(Event { kind: EventKind::RobotFailure, what: robot.clone() });
        }
        let mut found = Vec::new();
        let mut new_kind = BTreeSet::new();
        for detection in &observations.detections {
            if self.site.features.iter().any(|f| f.id == detection.id) {
                continue;
            }
            if !self.model.features.iter().any(|f| f.name == detection.kind) {
                (self.journal)(&Entry::World {
                    t: self.now,
                    message: format!(
                        "{} reports `{}` of kind `{}`, which the mission does not declare; ignored",
                        detection.by, detection.id, detection.kind
                    ),
                });
                continue;
            }
            if !self.site.kinds().contains(detection.kind.as_str()) {
                new_kind.insert(detection.id.clone());
                events.push(Event {
                    kind: EventKind::NewFeatureType,
                    what: format!("{} ({})", detection.kind, detection.id),
                });
            }
            self.site.features.push(SiteFeature {
                id: detection.id.clone(),
                kind: detection.kind.clone(),
                position: detection.position,
                attributes: detection.attributes.clone(),
                known: false,
            });
            found.push(detection.id.clone());
        }
        if !found.is_empty() {
            // A feature of a new kind is already an event of its own.
            found.retain(|id| !new_kind.contains(id));
            let discovered = self.discover(&found);
            events.extend(discovered);
        }
        // Nothing running, nothing starting, work planned: something waits
        // on what will never come. Plan again.
        let waiting = self.execution.robots.iter().any(|r| r.alive && !r.queue.is_empty());
        let running = self.execution.robots.iter().any(|r| r.running.is_some());
        if events.is_empty() && waiting && !running && self.now - self.last_progress > STALL_S {
            self.last_progress = self.now;
            events.push(Event { kind: EventKind::SubtaskStatus, what: "the plan stalled".into() });
        }
        events
    }

    /// New task instances and rule bindings after features were found
    /// (`found`, by id); a feature that asks for nothing new is a new
    /// feature instance.
    fn discover(&mut self, found: &[String]) -> Vec<Event> {
        let mut events = Vec::new();
        let bindings = ground::rule_bindings(self.model, &self.site);
        for binding in &bindings {
            if !self.seen_bindings.insert((binding.rule, binding.features.clone())) {
                continue;
            }
            let mut tasks = Vec::new();
            for instance in binding.tasks.iter().cloned() {
                // A task without a parameter asked for again after its last
                // instance started (another `report` for a new leak) is a
                // fresh instance; one not started yet serves both.
                let latest = self
                    .tasks
                    .iter()
                    .rev()
                    .find(|t| t.instance.task == instance.task && t.instance.feature.is_none());
                let again = instance.feature.is_none()
                    && latest.is_some_and(|t| t.started.is_some() || t.done.is_some());
                if !again {
                    // The open instance serves this binding too.
                    tasks.push(latest.map_or(instance.name.clone(), |t| t.instance.name.clone()));
                    continue;
                }
                let name = self.fresh_name(&instance.name);
                let fresh = TaskInstance { name: name.clone(), ..instance };
                events.push(Event { kind: self.classify(&fresh), what: name.clone() });
                self.add_task(fresh);
                tasks.push(name);
            }
            self.triggers.push(Trigger { rule: binding.rule, at: self.now, tasks });
        }
        let mut asked_by: BTreeSet<usize> = BTreeSet::new();
        for instance in ground::instances_of(self.model, &self.nominal, &bindings) {
            if self.tasks.iter().any(|t| t.instance.name == instance.name) {
                continue;
            }
            let kind = self.classify(&instance);
            if let Some(f) = instance.feature {
                asked_by.insert(f);
            }
            events.push(Event { kind, what: instance.name.clone() });
            self.add_task(instance);
        }
        for id in found {
            let index = self.site.features.iter().position(|f| f.id == *id);
            if index.is_some_and(|i| !asked_by.contains(&i)) {
                events.push(Event { kind: EventKind::NewFeatureInstance, what: id.clone() });
            }
        }
        events
    }

    /// The operator's requests that are due: each a new task instance (of a
    /// new type when nothing of its type was generated yet). Asking again
    /// for a task done already makes a fresh instance of it (`report#2`).
    fn requested(&mut self) -> Vec<Event> {
        let mut events = Vec::new();
        while self.requests.front().is_some_and(|r| r.at <= self.now + 1e-9) {
            let Some(request) = self.requests.pop_front() else { break };
            let declared = &self.model.tasks[request.task.0 as usize].name;
            let feature =
                request.feature.as_ref().map(|id| self.site.features.iter().position(|f| f.id == *id));
            let feature = match feature {
                Some(None) => {
                    let id = request.feature.clone().unwrap_or_default();
                    (self.journal)(&Entry::World {
                        t: self.now,
                        message: format!(
                            "the operator asks for {declared}({id}), but `{id}` is not known yet; ignored"
                        ),
                    });
                    continue;
                }
                Some(Some(f)) => Some(f),
                None => None,
            };
            let base = match feature {
                Some(f) => format!("{declared}({})", self.site.features[f].id),
                None => declared.clone(),
            };
            // One not started yet serves the request; one under way or done
            // does not (the operator wants it done again).
            let waiting = self.tasks.iter().find(|t| {
                t.instance.task == request.task
                    && t.instance.feature == feature
                    && t.done.is_none()
                    && !t.held
                    && t.started.is_none()
            });
            if let Some(t) = waiting {
                let message = format!("the operator asks for {base}: {} is planned already", t.instance.name);
                (self.journal)(&Entry::World { t: self.now, message });
                continue;
            }
            let name = self.fresh_name(&base);
            let instance = TaskInstance { task: request.task, feature, name: name.clone() };
            events
                .push(Event { kind: self.classify(&instance), what: format!("{name} (the operator asks)") });
            self.add_task(instance);
        }
        events
    }

    /// `base`, or `base#2`, `base#3`, ... when taken.
    fn fresh_name(&self, base: &str) -> String {
        let taken = |name: &str| self.tasks.iter().any(|t| t.instance.name == name);
        let mut k = 1;
        let mut name = base.to_string();
        while taken(&name) {
            k += 1;
            name = format!("{base}#{k}");
        }
        name
    }

    /// The kind of event a new instance is: a new task type when nothing
    /// of its type was generated or asked for yet, a priority instance when
    /// a `prioritize` clause ranks it (its conditions met), else a new
    /// instance of a known task.
    fn classify(&self, instance: &TaskInstance) -> EventKind {
        let name = &self.model.tasks[instance.task.0 as usize].name;
        if !self.strategies.contains_key(name) && !self.tasks.iter().any(|t| t.instance.task == instance.task)
        {
            EventKind::NewTaskType
        } else if ground::ranked(self.model, &self.site, instance) {
            EventKind::NewPriorityInstance
        } else {
            EventKind::NewTaskInstance
        }
    }

    fn add_task(&mut self, instance: TaskInstance) {
        self.tasks.push(TaskRun {
            instance,
            started: None,
            done: None,
            strategy: None,
            held: false,
            subtasks_done: 0,
        });
    }

    fn finished(&mut self, id: &str) -> Vec<Event> {
        let Some(started) = self.execution.started.get_mut(id) else { return Vec::new() };
        if started.end.is_some() {
            return Vec::new();
        }
        started.end = Some(self.now);
        let (robot, task) = (started.robot.clone(), started.task.clone());
        self.free_robot(&robot, id);
        self.subtask_entry(&robot, id, &task, "done");
        self.last_progress = self.now;
        if let Some(t) = self.tasks.iter_mut().find(|t| t.instance.name == task) {
            t.subtasks_done += 1;
        }
        self.metrics.subtasks_completed += 1;
        if self.gated(Gate::Execution) {
            let summary = format!("{robot} reports `{id}` done at {:.1} s", self.now);
            if let Decision::Reject { reason, .. } = self.review(Gate::Execution, summary) {
                // Not done after all: it is planned again.
                self.execution.started.remove(id);
                self.metrics.subtasks_completed -= 1;
                self.subtask_entry(&robot, id, &task, "redo");
                return vec![Event {
                    kind: EventKind::SubtaskStatus,
                    what: format!("{id} is not done: {reason}"),
                }];
            }
        }
        self.complete_task(&task);
        Vec::new()
    }

    fn complete_task(&mut self, name: &str) {
        let Some(t) = self.tasks.iter_mut().find(|t| t.instance.name == name) else { return };
        let Some(strategy) = &t.strategy else { return };
        if t.done.is_none() && strategy.subtasks.iter().all(|s| self.execution.done(&s.id)) {
            t.done = Some(self.now);
            self.metrics.tasks_completed += 1;
            (self.journal)(&Entry::Subtask {
                t: self.now,
                robot: String::new(),
                subtask: String::new(),
                task: name.into(),
                state: "task done".into(),
            });
        }
    }

    fn free_robot(&mut self, robot: &str, id: &str) {
        if let Some(r) = self.execution.robot_mut(robot)
            && r.running.as_deref() == Some(id)
        {
            r.running = None;
        }
    }

    fn subtask_entry(&mut self, robot: &str, id: &str, task: &str, state: &str) {
        (self.journal)(&Entry::Subtask {
            t: self.now,
            robot: robot.into(),
            subtask: id.into(),
            task: task.into(),
            state: state.into(),
        });
    }

    // ------------------------------------------------------------ gates

    fn gated(&self, gate: Gate) -> bool {
        self.model.policy.verify.contains(&gate)
    }

    fn review(&mut self, gate: Gate, summary: String) -> Decision {
        let occurrence = {
            let n = self.reviews.entry(gate).or_default();
            *n += 1;
            *n
        };
        let review = Review { gate, occurrence, time: self.now, summary };
        let decision = self.approver.review(&review);
        let (word, reason) = match &decision {
            Decision::Approve => ("approve".to_string(), String::new()),
            Decision::Reject { reason, edits } if edits.is_empty() => ("reject".to_string(), reason.clone()),
            Decision::Reject { reason, edits } => (
                format!("reject: {}", edits.iter().map(Edit::to_string).collect::<Vec<_>>().join("; ")),
                reason.clone(),
            ),
        };
        (self.journal)(&Entry::Review {
            t: self.now,
            gate: gate.name().into(),
            occurrence,
            by: self.approver.name().into(),
            decision: word,
            reason,
        });
        decision
    }

    // ------------------------------------------------------------ responding

    /// Runs the modules the events' kinds name, in order, then logs it all.
    fn respond(&mut self, events: Vec<Event>) {
        let mut modules: BTreeMap<Module, Vec<String>> = BTreeMap::new();
        for event in &events {
            *self.metrics.events.entry(event.kind.name().into()).or_default() += 1;
            let mut named: Vec<Module> = self
                .model
                .policy
                .events
                .iter()
                .find(|(k, _)| *k == event.kind)
                .map(|(_, m)| m.clone())
                .unwrap_or_default();
            if self.options.generate_every_event && !named.contains(&Module::Generate) {
                named.push(Module::Generate);
            }
            for module in named {
                let why = modules.entry(module).or_default();
                let kind = event.kind.name().to_string();
                if !why.contains(&kind) {
                    why.push(kind);
                }
                *self
                    .metrics
                    .triggers
                    .entry(event.kind.name().into())
                    .or_default()
                    .entry(module.name().into())
                    .or_default() += 1;
            }
        }
        let mut records = Vec::new();
        let mut warnings = Vec::new();
        let mut plan = None;
        let mut refused = None;
        let mut layered_dag = None;
        for (module, why) in modules {
            let clock = Instant::now();
            let queries = self.generator.stats().queries();
            let log_mark = self.generator.log().len();
            let changes = match module {
                Module::Comprehend => self.comprehend(),
                Module::Generate => {
                    let changes = self.generate();
                    if !changes.is_empty() {
                        let all: Vec<TaskStrategies> = self.strategies.values().cloned().collect();
                        layered_dag = Some(LayeredDag::build(&all, &self.relations).to_json());
                    }
                    changes
                }
                Module::Reschedule => match self.reschedule(&mut warnings) {
                    Ok(Some(record)) => {
                        let changes = record.changes.clone();
                        plan = Some(record);
                        changes
                    }
                    Ok(None) => vec!["nothing left to plan".into()],
                    Err(why) => {
                        self.metrics.refused_plans += 1;
                        refused = Some(why);
                        Vec::new()
                    }
                },
            };
            let ms = clock.elapsed().as_secs_f64() * 1000.0;
            self.metrics.plan_time.entry(module.name().into()).or_default().add(ms);
            let llm_queries = self.generator.stats().queries() - queries;
            let stages = self.generator.log()[log_mark..]
                .iter()
                .filter(|e| matches!(e.event, crate::generate::LogEvent::Query { .. }))
                .map(|e| format!("{}:{}", e.stage.map_or("one-shot".to_string(), |s| s.to_string()), e.task))
                .collect();
            records.push(ModuleRecord {
                module: module.name().into(),
                why,
                ms,
                changes,
                llm_queries,
                stages,
            });
        }
        (self.journal)(&Entry::Events {
            t: self.now,
            events: events
                .iter()
                .map(|e| EventRecord { kind: e.kind.name().into(), what: e.what.clone() })
                .collect(),
            modules: records,
            plan,
            refused,
            warnings,
            layered_dag,
        });
    }

    /// The task DAG gains a node for each instance not in it yet.
    fn comprehend(&mut self) -> Vec<String> {
        let fresh: Vec<usize> = (0..self.tasks.len())
            .filter(|&i| !self.tasks[i].held && !self.comprehended.contains(&self.tasks[i].instance.name))
            .collect();
        let mut changes = Vec::new();
        for &i in &fresh {
            let instance = &self.tasks[i].instance;
            let task = &self.model.tasks[instance.task.0 as usize].name;
            if instance.feature.is_some() && self.dag.instantiate(task, &instance.name).is_some() {
                changes.push(format!("task DAG: + {}", instance.name));
            }
            self.comprehended.insert(instance.name.clone());
        }
        if !fresh.is_empty() && self.gated(Gate::Comprehend) {
            let mut summary = String::from("new task instances:\n");
            for &i in &fresh {
                summary.push_str(&format!("  {}\n", self.tasks[i].instance.name));
            }
            summary.push_str(&self.dag.to_text());
            if let Decision::Reject { reason, .. } = self.review(Gate::Comprehend, summary) {
                // Only what was observed can be a false alarm: the mission's
                // own goals and the operator's requests stay.
                for &i in &fresh {
                    if self.tasks[i].started.is_none() && self.tasks[i].instance.feature.is_some() {
                        self.tasks[i].held = true;
                        changes.push(format!(
                            "held by the operator: {} ({reason})",
                            self.tasks[i].instance.name
                        ));
                    }
                }
            }
        }
        changes
    }

    /// Strategies for every task type in play; the generator skips a type
    /// whose inputs did not change.
    fn generate(&mut self) -> Vec<String> {
        // In play, and every type generated before: a type with no task now
        // gets new ones later, and must not keep strategies from before a find.
        let mut types: Vec<TaskId> =
            self.tasks.iter().filter(|t| t.done.is_none() && !t.held).map(|t| t.instance.task).collect();
        types.extend(
            self.model
                .tasks
                .iter()
                .enumerate()
                .filter(|(_, t)| self.strategies.contains_key(&t.name))
                .map(|(i, _)| TaskId(i as u32)),
        );
        types.sort();
        types.dedup();
        let mut changes = Vec::new();
        let mut rounds = 0;
        loop {
            rounds += 1;
            let generated = self.generator.generate(&self.site, &types);
            let mut changed = Vec::new();
            for mut g in generated {
                // What the operator dropped stays dropped.
                g.strategies.retain(|s| !self.dropped.contains(&(g.task.clone(), s.description.clone())));
                if self.strategies.get(&g.task) != Some(&g) {
                    changes.push(format!("strategies of {}: {}", g.task, g.strategies.len()));
                    changed.push(g.task.clone());
                    self.strategies.insert(g.task.clone(), g);
                }
            }
            if changed.is_empty() || !self.gated(Gate::Generate) || rounds > 3 {
                break;
            }
            let shown: Vec<TaskStrategies> =
                changed.iter().filter_map(|t| self.strategies.get(t).cloned()).collect();
            let summary = LayeredDag::build(&shown, &self.relations).to_text();
            match self.review(Gate::Generate, summary) {
                Decision::Approve => break,
                Decision::Reject { reason, edits } if edits.is_empty() => {
                    // The reason goes to the model with the site's news.
                    self.site.news.push(format!("operator feedback: {reason}"));
                    changes.push(format!("regenerated with the operator's feedback: {reason}"));
                }
                Decision::Reject { edits, .. } => {
                    for edit in edits {
                        if let Edit::Drop { task, strategy } = &edit
                            && let Some(g) = self.strategies.get_mut(task)
                            && *strategy <= g.strategies.len()
                        {
                            let gone = g.strategies.remove(strategy - 1);
                            self.dropped.insert((task.clone(), gone.description.clone()));
                            changes.push(format!(
                                "dropped by the operator: {task} strategy {strategy} ({})",
                                gone.description
                            ));
                        } else {
                            changes.push(format!("ignored at the generate gate: {edit}"));
                        }
                    }
                    break;
                }
            }
        }
        changes
    }

    fn reschedule(&mut self, warnings: &mut Vec<String>) -> Result<Option<PlanRecord>, String> {
        let mut rounds = 0;
        loop {
            rounds += 1;
            let record = self.plan_set_aside(warnings)?;
            let Some((record, installed)) = record else { return Ok(None) };
            if !self.gated(Gate::Schedule) || rounds > 3 {
                installed(self);
                return Ok(Some(record));
            }
            let summary = plan_summary(&record);
            match self.review(Gate::Schedule, summary) {
                Decision::Approve => {
                    installed(self);
                    return Ok(Some(record));
                }
                Decision::Reject { reason, edits } => {
                    if edits.is_empty() {
                        warnings
                            .push(format!("the plan was rejected without an edit ({reason}); it is kept"));
                        installed(self);
                        return Ok(Some(record));
                    }
                    self.edits.extend(edits);
                }
            }
        }
    }

    /// A plan the safety net accepts: when it refuses one, the instances not
    /// yet started of the task types the broken parts name are set aside
    /// (with a warning) and the rest planned again, so one task no plan can
    /// fit does not hold up the others.
    #[allow(clippy::type_complexity)]
    fn plan_set_aside(
        &mut self,
        warnings: &mut Vec<String>,
    ) -> Result<Option<(PlanRecord, Box<dyn FnOnce(&mut Run<'a, 'h>)>)>, String> {
        let mut aside: BTreeSet<String> = BTreeSet::new();
        loop {
            let refusal = match self.plan_once(&aside, warnings) {
                Ok(plan) => return Ok(plan),
                Err(refusal) => refusal,
            };
            let more: Vec<String> = self
                .tasks
                .iter()
                .filter(|t| t.done.is_none() && t.started.is_none() && !t.held)
                .filter(|t| !aside.contains(&t.instance.name))
                .filter(|t| refusal.tasks.contains(&self.model.tasks[t.instance.task.0 as usize].name))
                .map(|t| t.instance.name.clone())
                .collect();
            if more.is_empty() || aside.len() > 64 {
                return Err(refusal.message);
            }
            warnings.push(format!("set aside {}: {}", more.join(", "), refusal.message));
            aside.extend(more);
        }
    }

    /// One re-plan through the safety net; the plan and how to install it.
    #[allow(clippy::type_complexity)]
    fn plan_once(
        &mut self,
        aside: &BTreeSet<String>,
        warnings: &mut Vec<String>,
    ) -> Result<Option<(PlanRecord, Box<dyn FnOnce(&mut Run<'a, 'h>)>)>, Refusal> {
        let active: Vec<TaskInstance> = self
            .tasks
            .iter()
            .filter(|t| t.done.is_none() && !t.held && !aside.contains(&t.instance.name))
            .map(|t| t.instance.clone())
            .collect();
        if active.is_empty() {
            self.install_nothing();
            return Ok(None);
        }
        let strategies: Vec<TaskStrategies> = self.strategies.values().cloned().collect();
        let grounding = ground::ground(self.model, &self.site, &strategies, &active, &self.relations);
        for (instance, why) in &grounding.unplanned {
            warnings.push(format!("{} is not planned: {why}", instance.name));
        }
        let mut replan = loop {
            let under_way: BTreeMap<String, &StrategySpec> = self
                .tasks
                .iter()
                .filter(|t| t.done.is_none())
                .filter_map(|t| t.strategy.as_ref().map(|s| (t.instance.name.clone(), s)))
                .collect();
            let mut replan = replan::build(
                &grounding,
                &under_way,
                &self.execution,
                &self.edits,
                self.now,
                self.options.step,
            );
            // A task under way that no robot left can finish its way (its
            // robots lost, or a `same robot as` partner's) starts over with
            // all its strategies.
            let mut restart = Vec::new();
            for (task, why) in replan::prune_unplannable(&mut replan.instance) {
                if under_way.contains_key(&task) {
                    replan.warnings.push(format!("{task} starts over: {why}"));
                    restart.push(task);
                } else {
                    replan.warnings.push(format!("{task} cannot be planned: {why}"));
                }
            }
            if restart.is_empty() {
                break replan;
            }
            warnings.append(&mut replan.warnings);
            for name in &restart {
                self.restart(name);
            }
        };
        warnings.append(&mut replan.warnings);
        replan.fixed.retain(|f| {
            replan
                .instance
                .tasks
                .iter()
                .any(|t| t.strategies.iter().any(|s| s.subtasks.iter().any(|x| x.id == f.subtask)))
        });
        if replan.instance.tasks.is_empty() {
            self.install_nothing();
            return Ok(None);
        }
        let problem = Problem::new(replan.instance.clone()).map_err(|e| format!("no plan: {e}"))?;
        let fixed = replan
            .fixed
            .iter()
            .map(|f| {
                let subtask = problem.subtasks.iter().position(|s| s.id == f.subtask);
                let robot = problem.robots.iter().position(|r| r.id == f.robot);
                match (subtask, robot) {
                    (Some(subtask), Some(robot)) => Ok(Fixed { subtask, robot, start: f.start }),
                    _ => Err(format!("no plan: the running subtask `{}` is not in the problem", f.subtask)),
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        let problem = problem.with_fixed(fixed, self.now).map_err(|e| format!("no plan: {e}"))?;
        let options = schedule::Options {
            time_limit: if self.options.greedy { Duration::ZERO } else { self.options.plan_time },
            seed: self.options.seed,
            warm_start: if self.options.greedy { None } else { self.current.clone() },
            patience: Some(self.options.plan_time / 4),
            ..schedule::Options::default()
        };
        let outcome = schedule::solve(&problem, &options, |_| {}).map_err(|e| format!("no plan: {e}"))?;
        let solution = outcome.solution_file(&problem);
        // The safety net: the validator, the present, the mission.
        let report = validate(&replan.instance, &solution);
        if let Some(v) = report.violations.first() {
            return Err(format!("the plan fails the schedule validator: {v}").into());
        }
        let fixed_ids: BTreeSet<&str> = replan.fixed.iter().map(|f| f.subtask.as_str()).collect();
        for robot in &solution.robots {
            for entry in &robot.schedule {
                if !fixed_ids.contains(entry.subtask.as_str()) && entry.start < self.now - 1e-6 {
                    return Err(format!(
                        "the plan starts `{}` at {:.1} s, in the past",
                        entry.subtask, entry.start
                    )
                    .into());
                }
            }
        }
        let planned_start: BTreeMap<String, f64> = {
            let mut m: BTreeMap<String, f64> = BTreeMap::new();
            for (t, task) in replan.instance.tasks.iter().enumerate() {
                let chosen = &task.strategies[outcome.plan.strategies[t]];
                let ids: BTreeSet<&str> = chosen.subtasks.iter().map(|s| s.id.as_str()).collect();
                for robot in &solution.robots {
                    for entry in robot.schedule.iter().filter(|e| ids.contains(e.subtask.as_str())) {
                        let start = m.entry(task.id.clone()).or_insert(f64::INFINITY);
                        *start = start.min(entry.start);
                    }
                }
            }
            m
        };
        let windows = self.windows(&planned_start);
        let in_trace: BTreeSet<&str> = windows.iter().map(|w| w.name.as_str()).collect();
        let triggers: Vec<Trigger> = self
            .triggers
            .iter()
            .filter(|t| t.tasks.iter().all(|name| in_trace.contains(name.as_str())))
            .cloned()
            .collect();
        // Task types with an instance that no plan can hold now.
        let planned_names: BTreeSet<&str> = replan.instance.tasks.iter().map(|t| t.id.as_str()).collect();
        let mut unplannable: Vec<String> = self
            .tasks
            .iter()
            .filter(|t| t.done.is_none() && t.started.is_none())
            .filter(|t| t.held || !planned_names.contains(t.instance.name.as_str()))
            .map(|t| self.model.tasks[t.instance.task.0 as usize].name.clone())
            .collect();
        unplannable.sort();
        unplannable.dedup();
        // The types this plan starts anew (not those already under way).
        let mut fresh_types: Vec<String> = self
            .tasks
            .iter()
            .filter(|t| t.started.is_none() && planned_names.contains(t.instance.name.as_str()))
            .map(|t| self.model.tasks[t.instance.task.0 as usize].name.clone())
            .collect();
        fresh_types.sort();
        fresh_types.dedup();
        let (broken, excused) = self.check.check("the plan", &windows, &triggers, &unplannable, &fresh_types);
        for line in excused {
            // Said once: the same part set apart again is no news.
            if self.said.insert(line.clone()) {
                warnings.push(line);
            }
        }
        if !broken.is_empty() {
            let lines: Vec<&str> = broken.iter().map(|b| b.line.as_str()).collect();
            return Err(Refusal {
                message: format!("the mission checker refuses the plan: {}", lines.join("; ")),
                tasks: broken.into_iter().flat_map(|b| b.tasks).collect(),
            });
        }
        // Accepted: what each robot will do, with what it waits for.
        let mut planned = BTreeMap::new();
        let mut queues: BTreeMap<String, Vec<String>> = BTreeMap::new();
        let mut robots_record = Vec::new();
        let specs: BTreeMap<&str, &SubtaskSpec> = replan
            .instance
            .tasks
            .iter()
            .flat_map(|t| t.strategies.iter().flat_map(|s| s.subtasks.iter()))
            .map(|s| (s.id.as_str(), s))
            .collect();
        // What a task's subtasks wait for, worked out once per task.
        let mut waits: BTreeMap<usize, TaskWaits> = BTreeMap::new();
        let waits_of = |t: usize| -> TaskWaits {
            let instance = &replan.instance;
            let before = |kind: PrecedenceKind| -> Vec<String> {
                instance
                    .task_precedences
                    .iter()
                    .filter(|p| p.after == t && p.kind == kind)
                    .map(|p| instance.tasks[p.before].id.clone())
                    .collect()
            };
            let own = planned_start.get(&instance.tasks[t].id).copied().unwrap_or(f64::INFINITY);
            let mut done_first = before(PrecedenceKind::EndStart);
            done_first.extend(
                instance
                    .task_exclusions
                    .iter()
                    .filter_map(|&[a, b]| (a == t).then_some(b).or((b == t).then_some(a)))
                    .map(|p| &instance.tasks[p].id)
                    .filter(|p| planned_start.get(*p).is_some_and(|s| *s < own))
                    .cloned(),
            );
            TaskWaits {
                started_first: before(PrecedenceKind::StartStart),
                done_first,
                excluded: self.excluded_partners(&instance.tasks[t].id),
            }
        };
        for (r, entries) in outcome.plan.robots.iter().enumerate() {
            let robot = problem.robots[r].id.clone();
            let mut record = Vec::new();
            for &(j, start) in entries {
                let sub = &problem.subtasks[j];
                record.push(PlanEntry {
                    subtask: sub.id.clone(),
                    start,
                    end: start + sub.duration,
                    location: Some(sub.location),
                });
                if fixed_ids.contains(sub.id.as_str()) {
                    continue;
                }
                let spec =
                    (*specs.get(sub.id.as_str()).expect("a planned subtask is in the instance")).clone();
                let task_waits = waits.entry(sub.task).or_insert_with(|| waits_of(sub.task)).clone();
                planned.insert(
                    sub.id.clone(),
                    Planned {
                        task: problem.tasks[sub.task].id.clone(),
                        skill: replan::world_skill(&spec.skill).to_string(),
                        after: sub.after.iter().map(|&a| problem.subtasks[a].id.clone()).collect(),
                        spec,
                        wait_started: task_waits.started_first,
                        wait_done: task_waits.done_first,
                        excluded: task_waits.excluded,
                    },
                );
                queues.entry(robot.clone()).or_default().push(sub.id.clone());
            }
            robots_record.push(RobotPlan { robot, entries: record });
        }
        let previous: BTreeMap<String, String> = self
            .execution
            .robots
            .iter()
            .flat_map(|r| r.queue.iter().map(move |id| (id.clone(), r.id.clone())))
            .collect();
        let mut changes = Vec::new();
        for (robot, ids) in &queues {
            for id in ids {
                match previous.get(id) {
                    None => changes.push(format!("+ {id} on {robot}")),
                    Some(before) if before != robot => changes.push(format!("~ {id}: {before} -> {robot}")),
                    _ => {}
                }
            }
        }
        for (id, robot) in &previous {
            if !queues.values().any(|ids| ids.contains(id)) {
                changes.push(format!("- {id} (was on {robot})"));
            }
        }
        let record = PlanRecord {
            makespan: outcome.plan.makespan,
            bound: outcome.bound,
            status: format!("{:?}", outcome.status).to_lowercase(),
            robots: robots_record,
            changes,
        };
        let length = planned.len();
        let install = move |run: &mut Run<'a, 'h>| {
            run.execution.planned = planned;
            for robot in &mut run.execution.robots {
                robot.queue = queues.remove(&robot.id).unwrap_or_default().into();
                if robot.heading.as_ref().is_some_and(|(id, _)| robot.queue.front() != Some(id)) {
                    robot.heading = None;
                }
            }
            run.metrics.plan_length += length;
            run.current = Some((problem, outcome.plan));
            run.last_progress = run.now;
        };
        Ok(Some((record, Box::new(install))))
    }

    /// The instances of the task types that must never run at the same time
    /// as this one's (`never together`, exclusions of the task DAG).
    fn excluded_partners(&self, task: &str) -> Vec<String> {
        let Some(own) = self.tasks.iter().find(|t| t.instance.name == task) else { return Vec::new() };
        let own_type = &self.model.tasks[own.instance.task.0 as usize].name;
        let partner_types: BTreeSet<&str> = self
            .relations
            .iter()
            .filter(|r| r.kind == "exclusion")
            .filter_map(|r| {
                if r.from == *own_type {
                    Some(r.to.as_str())
                } else if r.to == *own_type {
                    Some(r.from.as_str())
                } else {
                    None
                }
            })
            .collect();
        self.tasks
            .iter()
            .filter(|t| t.instance.name != task)
            .filter(|t| partner_types.contains(self.model.tasks[t.instance.task.0 as usize].name.as_str()))
            .map(|t| t.instance.name.clone())
            .collect()
    }

    /// A task under way starts over: its strategy and finished subtasks
    /// are forgotten (a running one finishes and counts if the new plan
    /// has it).
    fn restart(&mut self, name: &str) {
        if let Some(t) = self.tasks.iter_mut().find(|t| t.instance.name == name) {
            t.strategy = None;
            t.started = None;
        }
        self.execution.started.retain(|_, s| s.task != name || s.end.is_none());
    }

    fn install_nothing(&mut self) {
        self.execution.planned.clear();
        for robot in &mut self.execution.robots {
            robot.queue.clear();
        }
        self.current = None;
    }

    /// Each task's start: when it started, or when the plan starts it.
    fn windows(&self, planned: &BTreeMap<String, f64>) -> Vec<TaskWindow> {
        self.tasks
            .iter()
            .filter(|t| !t.held)
            .filter_map(|t| {
                let start = t.started.or_else(|| planned.get(&t.instance.name).copied())?;
                Some(TaskWindow {
                    name: t.instance.name.clone(),
                    task: self.model.tasks[t.instance.task.0 as usize].name.clone(),
                    start,
                })
            })
            .collect()
    }

    // ------------------------------------------------------------ acting

    /// Sends the next commands; a command the world refuses keeps that
    /// robot off that task from then on, and is an event (re-plan).
    fn dispatch(&mut self, world: &mut dyn World) -> Result<Vec<Event>, String> {
        // (started, done) by instance; a task the run no longer knows counts as both.
        let status: BTreeMap<&str, (bool, bool)> = self
            .tasks
            .iter()
            .map(|t| (t.instance.name.as_str(), (t.started.is_some(), t.done.is_some())))
            .collect();
        let started = |name: &str| status.get(name).is_none_or(|s| s.0);
        let done = |name: &str| status.get(name).is_none_or(|s| s.1);
        let (commands, starts) = self.execution.dispatch(self.now, &started, &done);
        let mut events = Vec::new();
        if commands.is_empty() {
            return Ok(events);
        }
        let mut refused = Vec::new();
        if world.apply(&commands).is_err() {
            // One at a time, to find the ones the world refuses.
            for command in &commands {
                match world.apply(std::slice::from_ref(command)) {
                    Ok(()) => {}
                    Err(WorldError::Refused(why)) => refused.push((command.clone(), why)),
                    Err(error @ WorldError::Lost(_)) => return Err(format!("the world failed: {error}")),
                }
            }
        }
        for (command, why) in refused {
            self.refused(&command, &why, &mut events);
        }
        for id in starts {
            let Some(Started { task, robot, .. }) = self.execution.started.get(&id).cloned() else {
                continue;
            };
            self.subtask_entry(&robot, &id, &task, "started");
            self.last_progress = self.now;
            let strategy = self.current.as_ref().and_then(|(problem, plan)| {
                let t = problem.tasks.iter().position(|x| x.id == task)?;
                let mut strategy = problem.instance.tasks[t].strategies.get(plan.strategies[t]).cloned()?;
                // Kept as grounded: the next re-plan restricts robots afresh.
                for sub in &mut strategy.subtasks {
                    sub.skill = replan::base_skill(&sub.skill).to_string();
                }
                Some(strategy)
            });
            if let Some(t) = self.tasks.iter_mut().find(|t| t.instance.name == task)
                && t.started.is_none()
            {
                t.started = Some(self.now);
                t.strategy = strategy;
            }
        }
        Ok(events)
    }

    /// A command the world would not carry out: that robot drops the
    /// subtask and keeps off its task from then on (an event: re-plan).
    fn refused(&mut self, command: &world::Command, why: &str, events: &mut Vec<Event>) {
        (self.journal)(&Entry::World {
            t: self.now,
            message: format!("{} refused a command: {why}", command.robot),
        });
        let id = match &command.kind {
            world::CommandKind::Start(name) => self.execution.names.get(name).cloned(),
            _ => self.execution.robot(&command.robot).and_then(|r| r.queue.front().cloned()),
        };
        if let world::CommandKind::Start(_) = &command.kind
            && let Some(id) = &id
        {
            self.execution.started.remove(id);
            self.free_robot(&command.robot, id);
        }
        // Not again: the robot drops the subtask, and keeps off its task.
        if let Some(robot) = self.execution.robot_mut(&command.robot) {
            robot.queue.clear();
            robot.heading = None;
        }
        let task = id.as_ref().and_then(|id| self.execution.planned.get(id)).map(|p| p.task.clone());
        if let Some(task) = task {
            self.edits.push(Edit::Forbid { robot: command.robot.clone(), task: task.clone() });
            events.push(Event {
                kind: EventKind::SubtaskStatus,
                what: format!("{} cannot work on {task}: {why}", command.robot),
            });
        }
    }

    // ------------------------------------------------------------ ending

    fn finish(mut self, reason: String, wall: Duration) -> Metrics {
        let mut metrics = std::mem::take(&mut self.metrics);
        let known: Vec<&TaskRun> = self.tasks.iter().filter(|t| !t.held).collect();
        metrics.tasks_known = known.len();
        metrics.llm_queries = self.generator.stats().queries();
        metrics.sim_time_s = self.now;
        metrics.wall_time_s = wall.as_secs_f64();
        let windows = self.windows(&BTreeMap::new());
        let held: BTreeSet<&str> =
            self.tasks.iter().filter(|t| t.held).map(|t| t.instance.name.as_str()).collect();
        let triggers: Vec<Trigger> = self
            .triggers
            .iter()
            .filter(|t| !t.tasks.iter().any(|n| held.contains(n.as_str())))
            .cloned()
            .collect();
        // A rule observed after its tasks had started could not order them:
        // said, not held against the run.
        let (broken, late) = self.check.check("the run", &windows, &triggers, &[], &[]);
        metrics.violations = broken.into_iter().map(|b| b.line).collect();
        metrics.notes = late;
        for t in &known {
            if t.done.is_none() {
                metrics.violations.push(format!("{} was not completed", t.instance.name));
            }
        }
        // Windows that must not overlap, on what really ran.
        for (i, a) in known.iter().enumerate() {
            let (Some(a_start), Some(a_end)) = (a.started, a.done) else { continue };
            let partners = self.excluded_partners(&a.instance.name);
            for b in known.iter().skip(i + 1).filter(|b| partners.contains(&b.instance.name)) {
                let (Some(b_start), b_end) = (b.started, b.done.unwrap_or(self.now)) else { continue };
                if a_start < b_end - 1e-9 && b_start < a_end - 1e-9 {
                    metrics.violations.push(format!(
                        "{} ({a_start:.0}-{a_end:.0} s) and {} ({b_start:.0}-{b_end:.0} s) ran at the same time",
                        a.instance.name, b.instance.name
                    ));
                }
            }
        }
        // SPL against the declared strategies (the rules provider's).
        let mut declared = Generator::rules(self.model);
        let mut shortest_of: BTreeMap<TaskId, Option<usize>> = BTreeMap::new();
        let mut spl = 0.0;
        for t in &known {
            if t.done.is_none() {
                continue;
            }
            let shortest = shortest_of
                .entry(t.instance.task)
                .or_insert_with(|| {
                    let generated = declared.generate_task(&self.site, t.instance.task);
                    generated.strategies.iter().map(|s| s.subtasks.len()).min()
                })
                .unwrap_or(t.subtasks_done);
            spl += shortest as f64 / shortest.max(t.subtasks_done).max(1) as f64;
        }
        metrics.spl = if known.is_empty() { 0.0 } else { spl / known.len() as f64 };
        metrics.success = !known.is_empty() && metrics.violations.is_empty();
        metrics.ended = reason.clone();
        (self.journal)(&Entry::End { t: self.now, reason, metrics: metrics.clone() });
        metrics
    }
}

/// A plan as the operator sees it at the schedule gate.
pub fn plan_summary(record: &PlanRecord) -> String {
    let mut out =
        format!("plan: makespan {:.1} s (bound {:.1} s, {})\n", record.makespan, record.bound, record.status);
    for robot in &record.robots {
        if robot.entries.is_empty() {
            continue;
        }
        out.push_str(&format!("  {}:\n", robot.robot));
        for e in &robot.entries {
            out.push_str(&format!("    {:>8.1} - {:>8.1}  {}\n", e.start, e.end, e.subtask));
        }
    }
    if !record.changes.is_empty() {
        out.push_str("changes:\n");
        for c in &record.changes {
            out.push_str(&format!("  {c}\n"));
        }
    }
    out
}
