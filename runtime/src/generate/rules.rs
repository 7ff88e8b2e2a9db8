//! The rules provider: a task's strategies are the mission's own `strategy`
//! blocks for it whose required features the site has, no model involved.
//! A strategy requires the feature kinds of its `when` clause and every
//! kind one of its subtasks goes to (`at nearest K`, `at K`); a target that
//! is the task's own feature instance needs nothing more.

use std::collections::BTreeSet;

use dexter_compiler::model::{self, Model, TaskId};

use super::{Source, Strategy, Subtask, Target, TaskStrategies};

/// A declared strategy in the generator's terms.
pub fn convert(model: &Model, strategy: &model::Strategy) -> Strategy {
    let subtasks = strategy
        .subtasks
        .iter()
        .map(|s| Subtask {
            id: s.label.clone(),
            robot_type: model.robots[s.robot.0 as usize].name.clone(),
            skill: model.skills[s.skill.0 as usize].name.clone(),
            target: match &s.target {
                model::Target::Anywhere => Target::None,
                model::Target::Variable(_) => Target::Instance,
                model::Target::Nearest(kind) | model::Target::Known(kind) => Target::Feature(kind.clone()),
                model::Target::Position(x, y) => Target::Position([*x, *y]),
            },
            same_robot_as: s.same_robot_as,
            after: s.after.clone(),
        })
        .collect();
    let description = strategy.description.clone().unwrap_or_default();
    Strategy { description, subtasks }
}

/// The feature kinds a declared strategy needs.
pub fn required_kinds(strategy: &model::Strategy) -> BTreeSet<&str> {
    let mut kinds: BTreeSet<&str> = strategy.needs.iter().map(String::as_str).collect();
    for subtask in &strategy.subtasks {
        if let model::Target::Nearest(kind) | model::Target::Known(kind) = &subtask.target {
            kinds.insert(kind);
        }
    }
    kinds
}

/// The declared strategies of `task` that the site allows, in the order
/// they are written.
pub fn strategies(model: &Model, task: TaskId, kinds: &BTreeSet<&str>) -> Vec<Strategy> {
    model
        .strategies
        .iter()
        .filter(|s| s.task == task && required_kinds(s).is_subset(kinds))
        .map(|s| convert(model, s))
        .collect()
}

pub fn provide(model: &Model, task: TaskId, kinds: &BTreeSet<&str>, source: Source) -> TaskStrategies {
    let declared = &model.tasks[task.0 as usize];
    TaskStrategies {
        task: declared.name.clone(),
        parameter: declared.params.first().map(|(_, kind)| kind.clone()),
        source,
        strategies: strategies(model, task, kinds),
    }
}
