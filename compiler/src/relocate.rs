//! Moving parsed syntax to another place: every span of a tree (or of a
//! diagnostic) moved by a byte offset, and into another file.
//!
//! `parse::parse_file_reusing` parses an edited file item by item and takes
//! every item whose text is unchanged from the previous parse; such an item
//! usually sits at another offset (the edit before it changed the length),
//! so its spans are moved here instead of parsing it again.

use crate::diagnostic::{Diagnostic, Label};
use crate::source::{FileId, Span};
use crate::syntax::*;

/// Something holding spans.
pub trait Relocate {
    /// Adds `delta` to every offset and puts every span in `file`.
    fn relocate(&mut self, file: FileId, delta: isize);
}

impl Relocate for Span {
    fn relocate(&mut self, file: FileId, delta: isize) {
        self.file = file;
        self.start = self.start.saturating_add_signed(delta);
        self.end = self.end.saturating_add_signed(delta);
    }
}

impl<T: Relocate> Relocate for Vec<T> {
    fn relocate(&mut self, file: FileId, delta: isize) {
        self.iter_mut().for_each(|x| x.relocate(file, delta));
    }
}

impl<T: Relocate> Relocate for Option<T> {
    fn relocate(&mut self, file: FileId, delta: isize) {
        if let Some(x) = self {
            x.relocate(file, delta);
        }
    }
}

impl<T: Relocate> Relocate for Box<T> {
    fn relocate(&mut self, file: FileId, delta: isize) {
        (**self).relocate(file, delta);
    }
}

impl<A: Relocate, B: Relocate> Relocate for (A, B) {
    fn relocate(&mut self, file: FileId, delta: isize) {
        self.0.relocate(file, delta);
        self.1.relocate(file, delta);
    }
}

impl<A: Relocate, B: Relocate, C: Relocate> Relocate for (A, B, C) {
    fn relocate(&mut self, file: FileId, delta: isize) {
        self.0.relocate(file, delta);
        self.1.relocate(file, delta);
        self.2.relocate(file, delta);
    }
}

impl Relocate for MotionKind {
    fn relocate(&mut self, _: FileId, _: isize) {}
}

/// A struct: the fields that hold spans.
macro_rules! fields {
    ($($ty:ident { $($field:ident),* })*) => {$(
        impl Relocate for $ty {
            fn relocate(&mut self, file: FileId, delta: isize) {
                $(self.$field.relocate(file, delta);)*
            }
        }
    )*};
}

fields! {
    Ident { span }
    Str { span }
    Quantity { unit, span }
    Position { x, y, span }
    BrokenItem { name }
    Import { path, span }
    World { name, areas, maps, known, span }
    KnownFeature { kind, position, attributes, span }
    Feature { name, description, attributes, span }
    AttributeType { name, ty, span }
    Skill { name, description, takes, at, to, span }
    Robot { name, description, counts, motions, skills, starts, span }
    Task { name, params, description, span }
    Param { name, kind }
    Mission { description, statements, head, span }
    ReactiveRule { observations, condition, body, span }
    Observation { kind, var }
    Priority { high, low, span }
    PrioritySide { task, condition, span }
    Comparison { var, attribute, value, span }
    Formula { kind, span }
    TaskRef { name, args, span }
    Strategy { task, needs, description, subtasks, span }
    Subtask { label, robot, skill, target, after, span }
    Policy { entries, span }
    Label { span }
    Diagnostic { primary, secondary }
}

impl Relocate for Item {
    fn relocate(&mut self, file: FileId, delta: isize) {
        match self {
            Item::Import(x) => x.relocate(file, delta),
            Item::World(x) => x.relocate(file, delta),
            Item::Feature(x) => x.relocate(file, delta),
            Item::Skill(x) => x.relocate(file, delta),
            Item::Robot(x) => x.relocate(file, delta),
            Item::Task(x) => x.relocate(file, delta),
            Item::Mission(x) => x.relocate(file, delta),
            Item::Strategy(x) => x.relocate(file, delta),
            Item::Policy(x) => x.relocate(file, delta),
            Item::Broken(x) => x.relocate(file, delta),
        }
    }
}

impl Relocate for TypeExpr {
    fn relocate(&mut self, file: FileId, delta: isize) {
        match self {
            TypeExpr::Enum(values) => values.relocate(file, delta),
            TypeExpr::Named(name) => name.relocate(file, delta),
        }
    }
}

impl Relocate for Statement {
    fn relocate(&mut self, file: FileId, delta: isize) {
        match self {
            Statement::Goal(x) => x.relocate(file, delta),
            Statement::Rule(x) => x.relocate(file, delta),
            Statement::Priority(x) => x.relocate(file, delta),
            Statement::NeverTogether(tasks, span) => (tasks, span).relocate(file, delta),
            Statement::RawLtl(x) => x.relocate(file, delta),
        }
    }
}

impl<T: Relocate + ?Sized> Relocate for &mut T {
    fn relocate(&mut self, file: FileId, delta: isize) {
        (**self).relocate(file, delta);
    }
}

impl Relocate for Value {
    fn relocate(&mut self, file: FileId, delta: isize) {
        match self {
            Value::Bool(_, span) => span.relocate(file, delta),
            Value::Quantity(x) => x.relocate(file, delta),
            Value::Name(x) => x.relocate(file, delta),
        }
    }
}

impl Relocate for FormulaKind {
    fn relocate(&mut self, file: FileId, delta: isize) {
        // Formulas are at most `parse::MAX_FORMULA_OPERATORS` deep.
        match self {
            FormulaKind::Bool(_) => {}
            FormulaKind::Task(x) => x.relocate(file, delta),
            FormulaKind::Unary(_, x) => x.relocate(file, delta),
            FormulaKind::Binary(_, a, b) => (a, b).relocate(file, delta),
        }
    }
}

impl Relocate for SubtaskRobot {
    fn relocate(&mut self, file: FileId, delta: isize) {
        match self {
            SubtaskRobot::Type(x) | SubtaskRobot::SameAs(x) => x.relocate(file, delta),
        }
    }
}

impl Relocate for Target {
    fn relocate(&mut self, file: FileId, delta: isize) {
        match self {
            Target::Nearest(x) | Target::Name(x) => x.relocate(file, delta),
            Target::Position(x) => x.relocate(file, delta),
        }
    }
}

impl Relocate for PolicyEntry {
    fn relocate(&mut self, file: FileId, delta: isize) {
        match self {
            PolicyEntry::On { event, modules, span } => {
                event.relocate(file, delta);
                (modules, span).relocate(file, delta);
            }
            PolicyEntry::Verify { gates, span } => (gates, span).relocate(file, delta),
            PolicyEntry::Budget { queries, span } => (queries, span).relocate(file, delta),
        }
    }
}

impl Relocate for EventPhrase {
    fn relocate(&mut self, file: FileId, delta: isize) {
        match self {
            EventPhrase::Words(words, span) => (words, span).relocate(file, delta),
            EventPhrase::Delay(quantity, span) => (quantity, span).relocate(file, delta),
        }
    }
}
