//! The spanned syntax tree of one `.dx` file, as written.
//!
//! Nothing here is resolved or checked: names are plain text, quantities keep
//! the unit the user wrote. `parse` builds it from pest pairs; `check` turns
//! it into the [`crate::model`].

use crate::source::Span;

#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub text: String,
    pub span: Span,
}

/// A string literal with its escapes resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Str {
    pub value: String,
    pub span: Span,
}

/// A number with the unit written after it, if any.
#[derive(Clone, Debug, PartialEq)]
pub struct Quantity {
    pub value: f64,
    pub unit: Option<Ident>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Position {
    pub x: Quantity,
    pub y: Quantity,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    Import(Import),
    World(World),
    Feature(Feature),
    Skill(Skill),
    Robot(Robot),
    Task(Task),
    Mission(Mission),
    Strategy(Strategy),
    Policy(Policy),
    /// An item with a syntax error whose keyword and name could still be
    /// read: the name is declared, so its uses are not reported as unknown.
    Broken(BrokenItem),
}

#[derive(Clone, Debug, PartialEq)]
pub struct BrokenItem {
    /// `world`, `feature`, `skill`, `robot` or `task`.
    pub keyword: String,
    pub name: Ident,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Import {
    pub path: Str,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct World {
    pub name: Ident,
    pub areas: Vec<(Quantity, Quantity, Span)>,
    pub maps: Vec<Str>,
    pub known: Vec<KnownFeature>,
    pub span: Span,
}

/// A feature instance known before the mission starts (`depot at (3, 4)`).
#[derive(Clone, Debug, PartialEq)]
pub struct KnownFeature {
    pub kind: Ident,
    pub position: Position,
    pub attributes: Vec<(Ident, Value)>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Feature {
    pub name: Ident,
    pub description: Option<Str>,
    pub attributes: Vec<AttributeType>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct AttributeType {
    pub name: Ident,
    pub ty: TypeExpr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum TypeExpr {
    /// `small | large`
    Enum(Vec<Ident>),
    /// `bool`, `int`, `number`, `length`, `duration`, `speed`
    Named(Ident),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Skill {
    pub name: Ident,
    pub description: Option<Str>,
    pub takes: Vec<Quantity>,
    /// `at water_reservoir`: where the skill must happen.
    pub at: Vec<Ident>,
    /// `to rescue_station`: where the skill ends.
    pub to: Vec<Ident>,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MotionKind {
    Flies,
    Drives,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    pub name: Ident,
    pub description: Option<Str>,
    pub counts: Vec<Quantity>,
    pub motions: Vec<(MotionKind, Quantity, Span)>,
    pub skills: Vec<Ident>,
    pub starts: Vec<(Vec<Position>, Span)>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    pub name: Ident,
    pub params: Vec<Param>,
    pub description: Option<Str>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    pub name: Ident,
    pub kind: Ident,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Mission {
    pub description: Option<Str>,
    pub statements: Vec<Statement>,
    /// The `mission` keyword and description, for labels.
    pub head: Span,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Statement {
    Goal(Formula),
    Rule(ReactiveRule),
    Priority(Priority),
    NeverTogether(Vec<TaskRef>, Span),
    RawLtl(Str),
}

#[derive(Clone, Debug, PartialEq)]
pub struct ReactiveRule {
    pub observations: Vec<Observation>,
    pub condition: Vec<Comparison>,
    pub body: Formula,
    pub span: Span,
}

/// `fire f`: a feature kind and the variable bound to the observed instance.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    pub kind: Ident,
    pub var: Ident,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Priority {
    pub high: PrioritySide,
    pub low: PrioritySide,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct PrioritySide {
    pub task: TaskRef,
    pub condition: Vec<Comparison>,
    pub span: Span,
}

/// `f.size == large`
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    pub var: Ident,
    pub attribute: Ident,
    pub op: CompareOp,
    pub value: Value,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CompareOp {
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

impl CompareOp {
    pub fn is_ordering(self) -> bool {
        !matches!(self, CompareOp::Eq | CompareOp::Ne)
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Bool(bool, Span),
    Quantity(Quantity),
    Name(Ident),
}

impl Value {
    pub fn span(&self) -> Span {
        match self {
            Value::Bool(_, span) => *span,
            Value::Quantity(q) => q.span,
            Value::Name(name) => name.span,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Formula {
    pub kind: FormulaKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum FormulaKind {
    Bool(bool),
    Task(TaskRef),
    Unary(UnaryOp, Box<Formula>),
    Binary(BinaryOp, Box<Formula>, Box<Formula>),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UnaryOp {
    Always,
    Eventually,
    Next,
    Not,
    Never,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinaryOp {
    And,
    Or,
    Implies,
    Until,
    /// `a before b`: `a` happens before `b` does.
    Before,
}

/// `extinguish(f)` or `explore`.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskRef {
    pub name: Ident,
    pub args: Vec<Ident>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Strategy {
    pub task: TaskRef,
    pub needs: Vec<Ident>,
    pub description: Option<Str>,
    pub subtasks: Vec<Subtask>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Subtask {
    pub label: Ident,
    pub robot: SubtaskRobot,
    pub skill: Ident,
    pub target: Option<Target>,
    pub after: Vec<Ident>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum SubtaskRobot {
    Type(Ident),
    /// `same robot as fill`
    SameAs(Ident),
}

#[derive(Clone, Debug, PartialEq)]
pub enum Target {
    /// `nearest water_reservoir`
    Nearest(Ident),
    Position(Position),
    /// A variable of the strategy or a known feature kind of the world.
    Name(Ident),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Policy {
    pub entries: Vec<PolicyEntry>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum PolicyEntry {
    On { event: EventPhrase, modules: Vec<Ident>, span: Span },
    Verify { gates: Vec<Ident>, span: Span },
    Budget { queries: Quantity, span: Span },
}

#[derive(Clone, Debug, PartialEq)]
pub enum EventPhrase {
    /// `new task instance`, as words.
    Words(Vec<Ident>, Span),
    /// `delay over 30 s`
    Delay(Quantity, Span),
}
