//! The checked mission model: what the later stages (comprehension,
//! generation, scheduling, the runtime) consume.
//!
//! Invariant: a model is only built from input without errors, so every id
//! is valid, every quantity is in SI units (m, s, m/s) and every formula
//! refers to declared tasks.

use crate::source::Span;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FeatureId(pub u32);
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SkillId(pub u32);
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RobotId(pub u32);
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TaskId(pub u32);

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Model {
    pub world: Option<World>,
    pub features: Vec<Feature>,
    pub skills: Vec<Skill>,
    pub robots: Vec<Robot>,
    pub tasks: Vec<Task>,
    pub mission: Option<Mission>,
    pub strategies: Vec<Strategy>,
    pub policy: Policy,
}

#[derive(Clone, Debug, PartialEq)]
pub struct World {
    pub name: String,
    pub width: f64,
    pub height: f64,
    pub map: Option<std::path::PathBuf>,
    pub known: Vec<KnownFeature>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct KnownFeature {
    pub kind: String,
    pub position: (f64, f64),
    pub attributes: Vec<(String, AttributeValue)>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Feature {
    pub name: String,
    pub description: Option<String>,
    pub attributes: Vec<Attribute>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Attribute {
    pub name: String,
    pub ty: AttributeType,
}

#[derive(Clone, Debug, PartialEq)]
pub enum AttributeType {
    Enum(Vec<String>),
    Bool,
    Int,
    Number,
    Length,
    Duration,
    Speed,
}

impl AttributeType {
    pub const NAMED: &'static [(&'static str, AttributeType)] = &[
        ("bool", AttributeType::Bool),
        ("int", AttributeType::Int),
        ("number", AttributeType::Number),
        ("length", AttributeType::Length),
        ("duration", AttributeType::Duration),
        ("speed", AttributeType::Speed),
    ];
}

#[derive(Clone, Debug, PartialEq)]
pub enum AttributeValue {
    Bool(bool),
    /// SI units for lengths, durations and speeds.
    Number(f64),
    Variant(String),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Skill {
    pub name: String,
    pub description: Option<String>,
    pub duration: f64,
    /// The feature kind where the skill must happen.
    pub at: Option<String>,
    /// The feature kind where the skill ends.
    pub to: Option<String>,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Motion {
    Flies,
    Drives,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    pub name: String,
    pub description: Option<String>,
    pub count: u32,
    pub motion: Motion,
    /// Metres per second.
    pub speed: f64,
    pub skills: Vec<SkillId>,
    /// One start position per robot of this type.
    pub starts: Vec<(f64, f64)>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    pub name: String,
    pub description: Option<String>,
    /// Parameter name and the feature kind it binds.
    pub params: Vec<(String, String)>,
    pub span: Span,
}

/// A temporal formula over task propositions. `before` and `never` are
/// already desugared: `a before b` is `!b U a`, `never a` is `G !a`.
#[derive(Clone, Debug, PartialEq)]
pub enum Formula {
    Bool(bool),
    Task(TaskAtom),
    Not(Box<Formula>),
    Next(Box<Formula>),
    Always(Box<Formula>),
    Eventually(Box<Formula>),
    And(Box<Formula>, Box<Formula>),
    Or(Box<Formula>, Box<Formula>),
    Implies(Box<Formula>, Box<Formula>),
    Equiv(Box<Formula>, Box<Formula>),
    Until(Box<Formula>, Box<Formula>),
    Release(Box<Formula>, Box<Formula>),
    WeakUntil(Box<Formula>, Box<Formula>),
    StrongRelease(Box<Formula>, Box<Formula>),
}

/// "Task `task` for the feature instances bound to `args` is done."
#[derive(Clone, Debug, PartialEq)]
pub struct TaskAtom {
    pub task: TaskId,
    pub args: Vec<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Mission {
    pub description: Option<String>,
    /// Nominal goals (`phi_norm`), raw LTL included.
    pub goals: Vec<Formula>,
    /// Reactive rules: `G(obs -> body)` for each observed instance.
    pub rules: Vec<Rule>,
    pub priorities: Vec<Priority>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Rule {
    /// Feature kind and variable of each observation.
    pub observations: Vec<(String, String)>,
    pub condition: Vec<Condition>,
    pub body: Formula,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Condition {
    pub var: String,
    pub attribute: String,
    pub op: crate::syntax::CompareOp,
    pub value: AttributeValue,
}

/// A class of task instances: a task and a condition on its arguments.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskClass {
    pub task: TaskId,
    pub args: Vec<String>,
    pub condition: Vec<Condition>,
}

/// Instances of `high` are served before instances of `low`.
#[derive(Clone, Debug, PartialEq)]
pub struct Priority {
    pub high: TaskClass,
    pub low: TaskClass,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Strategy {
    pub task: TaskId,
    /// The strategy's names for the task's parameters.
    pub vars: Vec<String>,
    /// Feature kinds that must be known for the strategy to apply.
    pub needs: Vec<String>,
    pub description: Option<String>,
    pub subtasks: Vec<Subtask>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Subtask {
    pub label: String,
    pub robot: RobotId,
    /// Index of the subtask whose robot must also do this one.
    pub same_robot_as: Option<usize>,
    pub skill: SkillId,
    pub target: Target,
    /// Indices of the subtasks that must be done first.
    pub after: Vec<usize>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Target {
    /// Wherever the robot is (no `at`).
    Anywhere,
    Nearest(String),
    Position(f64, f64),
    /// The feature instance bound to a strategy variable.
    Variable(String),
    /// A known feature of the world, by kind.
    Known(String),
}

/// The triggers of the seven event kinds of online adaptation. Kind VI has
/// two: a subtask's status changing, and a subtask running late by more
/// than the policy's delay threshold.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum EventKind {
    NewTaskInstance,
    NewPriorityInstance,
    NewTaskType,
    NewFeatureType,
    NewFeatureInstance,
    SubtaskStatus,
    SubtaskDelay,
    RobotFailure,
}

impl EventKind {
    pub const ALL: [(EventKind, &'static str); 8] = [
        (EventKind::NewTaskInstance, "new task instance"),
        (EventKind::NewPriorityInstance, "new priority instance"),
        (EventKind::NewTaskType, "new task type"),
        (EventKind::NewFeatureType, "new feature type"),
        (EventKind::NewFeatureInstance, "new feature instance"),
        (EventKind::SubtaskStatus, "subtask status"),
        (EventKind::SubtaskDelay, "delay over"),
        (EventKind::RobotFailure, "robot failure"),
    ];

    /// The name as the policy writes it.
    pub fn name(self) -> &'static str {
        EventKind::ALL.iter().find(|(x, _)| *x == self).map_or("?", |(_, name)| name)
    }

    /// The paper's table: which modules each event re-runs.
    pub fn default_modules(self) -> Vec<Module> {
        use Module::*;
        match self {
            EventKind::NewTaskInstance => vec![Reschedule],
            EventKind::NewPriorityInstance => vec![Comprehend, Reschedule],
            EventKind::NewTaskType => vec![Comprehend, Generate, Reschedule],
            EventKind::NewFeatureType => vec![Generate, Reschedule],
            EventKind::NewFeatureInstance => vec![Reschedule],
            EventKind::SubtaskStatus => vec![Reschedule],
            EventKind::SubtaskDelay => vec![Reschedule],
            EventKind::RobotFailure => vec![Reschedule],
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Module {
    Comprehend,
    Generate,
    Reschedule,
}

impl Module {
    pub const ALL: [(Module, &'static str); 3] = [
        (Module::Comprehend, "comprehend"),
        (Module::Generate, "generate"),
        (Module::Reschedule, "reschedule"),
    ];

    /// The name as the policy writes it.
    pub fn name(self) -> &'static str {
        Module::ALL.iter().find(|(x, _)| *x == self).map_or("?", |(_, name)| name)
    }
}

/// Steps a human verifies before they take effect.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Gate {
    Comprehend,
    Generate,
    Schedule,
    Execution,
}

impl Gate {
    pub const ALL: [(Gate, &'static str); 4] = [
        (Gate::Comprehend, "comprehend"),
        (Gate::Generate, "generate"),
        (Gate::Schedule, "schedule"),
        (Gate::Execution, "execution"),
    ];

    /// The name as the policy writes it.
    pub fn name(self) -> &'static str {
        Gate::ALL.iter().find(|(x, _)| *x == self).map_or("?", |(_, name)| name)
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Policy {
    /// Every event kind with the modules it re-runs (declared or default).
    pub events: Vec<(EventKind, Vec<Module>)>,
    /// Seconds of delay after which a subtask counts as late.
    pub delay_threshold: f64,
    pub verify: Vec<Gate>,
    pub llm_budget: Option<u32>,
}

impl Default for Policy {
    fn default() -> Self {
        Policy {
            events: EventKind::ALL.iter().map(|(kind, _)| (*kind, kind.default_modules())).collect(),
            delay_threshold: 30.0,
            verify: Vec::new(),
            llm_budget: None,
        }
    }
}
