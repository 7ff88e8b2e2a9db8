//! Diagnostics as plain data, and the table of stable diagnostic codes.
//!
//! Every stage returns its output together with a `Vec<Diagnostic>`; nothing
//! here renders. The CLI renders with miette and prints JSON; the editor
//! server converts the same data to LSP ranges.

use crate::source::Span;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Severity {
    Error,
    Warning,
}

impl Severity {
    pub fn as_str(self) -> &'static str {
        match self {
            Severity::Error => "error",
            Severity::Warning => "warning",
        }
    }
}

/// A span with a short text saying what is there.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Label {
    pub span: Span,
    pub message: String,
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Diagnostic {
    pub code: Code,
    pub message: String,
    /// The offending place; its text says what is wrong there.
    pub primary: Label,
    /// Related places (the first declaration of a duplicate, ...).
    pub secondary: Vec<Label>,
    pub help: Option<String>,
}

impl Diagnostic {
    pub fn new(code: Code, span: Span, message: impl Into<String>, label: impl Into<String>) -> Self {
        Diagnostic {
            code,
            message: message.into(),
            primary: Label { span, message: label.into() },
            secondary: Vec::new(),
            help: None,
        }
    }

    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }

    pub fn with_label(mut self, span: Span, message: impl Into<String>) -> Self {
        self.secondary.push(Label { span, message: message.into() });
        self
    }

    pub fn severity(&self) -> Severity {
        self.code.severity()
    }

    pub fn is_error(&self) -> bool {
        self.severity() == Severity::Error
    }
}

macro_rules! codes {
    ($($variant:ident = $code:literal, $severity:ident, $title:literal, $explain:literal;)*) => {
        /// A stable diagnostic code. The string form (`E0201`) never changes
        /// meaning once released; tools and users rely on it.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Code { $($variant),* }

        impl Code {
            pub const ALL: &'static [Code] = &[$(Code::$variant),*];

            pub fn as_str(self) -> &'static str {
                match self { $(Code::$variant => $code),* }
            }

            pub fn severity(self) -> Severity {
                match self { $(Code::$variant => Severity::$severity),* }
            }

            /// A few words naming the mistake.
            pub fn title(self) -> &'static str {
                match self { $(Code::$variant => $title),* }
            }

            /// A paragraph for `dexterc explain`.
            pub fn explanation(self) -> &'static str {
                match self { $(Code::$variant => $explain),* }
            }

            pub fn parse(text: &str) -> Option<Code> {
                Code::ALL.iter().copied().find(|c| c.as_str().eq_ignore_ascii_case(text))
            }
        }
    };
}

codes! {
    Syntax = "E0001", Error, "syntax error",
        "The text does not follow the grammar of the .dx language. The message says what was expected at that point. Each top-level item (import, world, feature, skill, robot, task, mission, strategy, policy) is parsed on its own, so one broken item does not hide mistakes in the others.";
    TooDeep = "E0002", Error, "nesting too deep or formula too large",
        "Parentheses or braces are nested more deeply than the compiler accepts (64 levels), or one formula has more than 1000 operators. No real mission needs this; split the formula into several statements.";
    BadEscape = "E0003", Error, "invalid escape in a string",
        "Strings accept the escapes \\\" \\\\ \\n \\t \\r \\0 and \\u{XXXX}. Any other backslash sequence is an error; write \\\\ for a backslash.";
    NotUtf8 = "E0004", Error, "file is not UTF-8",
        "A .dx file must be UTF-8 text. The label points at the first byte that is not; the file may be binary, or saved in another encoding.";
    EmptyFile = "E0005", Error, "empty file",
        "The file holds no item at all (only white space or comments). A .dx file declares at least one thing: a world, a feature, a skill, a robot, a task, a mission, a strategy or a policy.";
    ImportNotFound = "E0101", Error, "imported file not found",
        "An import names a file that does not exist. Import paths are relative to the directory of the file that contains the import.";
    ImportDirectory = "E0102", Error, "import of a directory",
        "An import must name a .dx file, not a directory.";
    ImportCycle = "E0103", Error, "import cycle",
        "Files import each other in a circle (a file that imports itself is the smallest circle). Move the shared declarations into a file that both import.";
    MapNotFound = "E0105", Error, "map file not found",
        "A world names an occupancy map file that does not exist. Map paths are relative to the directory of the file that declares the world.";
    NotImported = "E0104", Error, "name declared in a file that is not imported",
        "The name is declared in another file of this check, but the file that uses it does not import that file, directly or through its imports. Add the import the help line suggests.";
    UnknownName = "E0201", Error, "unknown name",
        "No declaration with this name is visible here. Check the spelling (the help line suggests close names) or declare it.";
    Duplicate = "E0202", Error, "declared twice",
        "Two declarations, entries or labels share one name where names must be unique: top-level names (features, skills, robots, tasks, the world) share one namespace across all imported files, and a mission, a world and a policy may each appear once.";
    WrongKind = "E0203", Error, "wrong kind of name",
        "The name exists but names another kind of thing than this place needs, for instance a feature where a skill is expected.";
    UndefinedTask = "E0204", Error, "task used but not defined",
        "The mission, a priority or a strategy uses a task that no `task` declaration defines.";
    ArgumentCount = "E0301", Error, "wrong number of task arguments",
        "A task is used with another number of arguments than its declaration has parameters. `task extinguish(f: fire)` is used as `extinguish(f)`.";
    TypeMismatch = "E0302", Error, "type mismatch",
        "A value has another type than its place needs: a variable bound to one feature kind passed to a task parameter of another kind, an ordering comparison on an enumeration, or a number where a name is expected.";
    UnknownAttribute = "E0303", Error, "unknown attribute",
        "The feature kind has no attribute of this name. Attributes are declared with the feature: `feature fire { size: small | large }`.";
    ValueOutOfType = "E0304", Error, "value outside the attribute's type",
        "An attribute value is not one its feature allows: a name not in the enumeration, a fraction for a whole number, or a word for a number.";
    UnboundVariable = "E0305", Error, "unbound variable",
        "A task argument names a variable that nothing binds here. Variables are bound by `on <feature> <var> =>`, by the task reference of a priority, or by the task reference of a strategy.";
    UnknownUnit = "E0401", Error, "unknown unit",
        "Quantities take the units m and km (length), s, min and h (duration), m/s and km/h (speed).";
    UnitMismatch = "E0402", Error, "unit mismatch",
        "A quantity has a unit of another dimension than its place needs (a length where a duration is expected), or no unit where one is required.";
    NotPositive = "E0403", Error, "value must be positive",
        "Areas, speeds, durations, robot counts and budgets must be greater than zero (counts and budgets also whole numbers).";
    OutsideWorld = "E0404", Error, "position outside the world",
        "A position lies outside the world's area, which spans from (0, 0) to (width, height) in metres.";
    MissingSkill = "E0501", Error, "robot type lacks the skill",
        "A strategy gives a subtask to a robot type whose declaration does not list the skill in its `can` line. Add the skill to the robot, or give the subtask to a robot type that has it.";
    DependencyCycle = "E0502", Error, "dependency cycle in a strategy",
        "The subtasks of a strategy depend on each other in a circle (through `after` or `same robot as`), so none of them could ever start.";
    WrongLocation = "E0503", Error, "subtask at the wrong kind of place",
        "The skill must happen at a feature of one kind (`skill refill { at water_reservoir }`) but the subtask sends the robot to another kind of place.";
    StartCount = "E0504", Error, "start positions do not match the count",
        "A robot type lists either one start position, shared by all its robots, or exactly one per robot.";
    MissingEntry = "E0505", Error, "required entry missing",
        "A declaration lacks an entry it needs: a world its `area`, a skill its duration (`takes`), a robot how it moves (`flies at` or `drives at`), a strategy its subtasks.";
    NoKnownInstance = "E0506", Error, "no known instance of a feature kind",
        "A subtask targets a feature kind by name (`at rescue_station`), which means an instance the world lists, but the world lists none. Write `at nearest <kind>` for an instance found during the mission, or list one in the world.";
    PriorityCycle = "E0601", Error, "priority cycle",
        "`prioritize` statements order task classes in a circle (A over B, B over A), so no order satisfies them all.";
    EmptyMission = "E0602", Error, "empty mission",
        "A mission block holds no statement. Say at least one goal, for instance `always eventually explore`.";
    LtlSyntax = "E0603", Error, "raw LTL syntax error",
        "The string of an `ltl \"...\"` statement is not a formula in Spot's syntax: G F X U R W M, ! & | -> <-> xor, true, false, parentheses, and task names (without parameters) as propositions.";
    UnknownEvent = "E0701", Error, "unknown event kind",
        "A policy names an event kind that does not exist. The kinds are: new task instance, new priority instance, new task type, new feature type, new feature instance, delay over <duration>, subtask status and robot failure.";
    UnknownModule = "E0702", Error, "unknown module",
        "A policy names a module that does not exist. Events re-run comprehend, generate and reschedule; `verify` gates comprehend, generate, schedule and execution.";
    UndeclaredFeature = "W0001", Warning, "feature kind never declared",
        "A feature kind is observed or used but never declared. That is allowed, since the world may show kinds nobody expected, but its attributes are unknown and cannot be checked, and a misspelling goes unnoticed.";
    UnusedSkill = "W0002", Warning, "skill no robot has",
        "No robot type lists this skill in its `can` line, so no plan can ever use it.";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_unique_and_parse_back() {
        let mut seen = std::collections::HashSet::new();
        for &code in Code::ALL {
            assert!(seen.insert(code.as_str()), "{} twice", code.as_str());
            assert_eq!(Code::parse(code.as_str()), Some(code));
            let warning = code.as_str().starts_with('W');
            assert_eq!(code.severity() == Severity::Warning, warning);
        }
    }
}
