//! Semantic checking of one compilation unit (a root file and everything it
//! imports) into the [`Model`].
//!
//! The checker keeps going after a mistake so that the user sees every
//! independent error at once; the model is returned only when there is no
//! error. Submodules: [`names`] (declarations, visibility, lookups),
//! [`fleet`] (world, features, skills, robots, tasks), [`mission`],
//! [`strategy`] and [`policy`].

mod fleet;
mod mission;
mod names;
mod policy;
mod strategy;
mod values;

use crate::diagnostic::{Code, Diagnostic};
use std::collections::{HashMap, HashSet};

use crate::model::{Model, RobotId, SkillId, TaskId};
use crate::source::FileId;
use crate::syntax::Item;
use crate::workspace::Workspace;

use names::Names;

/// The outcome of checking one unit.
#[derive(Debug)]
pub struct Checked {
    /// Present when there is no error (warnings allowed).
    pub model: Option<Model>,
    pub diagnostics: Vec<Diagnostic>,
}

/// Checks the unit rooted at `root`. Parse and import diagnostics are not
/// repeated here: they live in [`Workspace::diagnostics`].
pub fn check(ws: &Workspace, root: FileId) -> Checked {
    let unit = ws.closure(root);
    let mut checker = Checker {
        ws,
        names: Names::collect(ws, &unit),
        model: Model::default(),
        ids: Ids::default(),
        undeclared_features: HashSet::new(),
        diagnostics: Vec::new(),
    };
    checker.diagnostics.append(&mut checker.names.diagnostics);

    let items: Vec<(FileId, &Item)> = (0..ws.files.len())
        .filter(|&i| unit[i])
        .flat_map(|i| ws.files[i].items.iter().map(move |item| (FileId(i as u32), item)))
        .collect();

    checker.features(&items);
    checker.skills(&items);
    checker.world(&items);
    checker.robots(&items);
    checker.tasks(&items);
    checker.mission(&items);
    checker.strategies(&items);
    checker.policy(&items);
    let has_error = checker.diagnostics.iter().any(Diagnostic::is_error)
        || ws.diagnostics.iter().any(|d| d.is_error() && unit[d.primary.span.file.0 as usize]);
    checker.unused_skills(has_error);
    Checked { model: (!has_error).then_some(checker.model), diagnostics: checker.diagnostics }
}

struct Checker<'w> {
    ws: &'w Workspace,
    names: Names<'w>,
    model: Model,
    ids: Ids,
    /// Feature kinds already warned about (W0001 once per kind).
    undeclared_features: HashSet<String>,
    diagnostics: Vec<Diagnostic>,
}

/// Positions in the model's vectors by name, filled as they are pushed, so
/// large missions check in linear time.
#[derive(Default)]
struct Ids {
    features: HashMap<String, usize>,
    skills: HashMap<String, SkillId>,
    robots: HashMap<String, RobotId>,
    tasks: HashMap<String, TaskId>,
}

impl Checker<'_> {
    fn feature(&self, name: &str) -> Option<&crate::model::Feature> {
        self.ids.features.get(name).map(|&i| &self.model.features[i])
    }

    fn skill_id(&self, name: &str) -> Option<SkillId> {
        self.ids.skills.get(name).copied()
    }

    fn robot_id(&self, name: &str) -> Option<RobotId> {
        self.ids.robots.get(name).copied()
    }

    fn task_id(&self, name: &str) -> Option<TaskId> {
        self.ids.tasks.get(name).copied()
    }
}

impl Checker<'_> {
    fn push(&mut self, diagnostic: Diagnostic) {
        self.diagnostics.push(diagnostic);
    }

    /// Skills no robot has; only in a unit with a mission, since a library
    /// of skills is allowed to offer more than one fleet uses.
    fn unused_skills(&mut self, unit_has_errors: bool) {
        // With errors, a skill may look unused only because the robot that
        // has it did not parse or check.
        if self.model.mission.is_none() || unit_has_errors {
            return;
        }
        for (index, skill) in self.model.skills.iter().enumerate() {
            let id = SkillId(index as u32);
            if self.model.robots.iter().any(|r| r.skills.contains(&id)) {
                continue;
            }
            let span = self.names.name_span(&skill.name).unwrap_or(skill.span);
            self.diagnostics.push(
                Diagnostic::new(
                    Code::UnusedSkill,
                    span,
                    format!("no robot has skill `{}`", skill.name),
                    "never used",
                )
                .with_help(format!("add `can {}` to a robot type, or remove the skill", skill.name)),
            );
        }
    }
}
