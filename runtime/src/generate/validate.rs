//! Checking a model's answer against the fleet model before anything uses
//! it: robot types, skills and the skills each type has, targets that are
//! feature types the site has, a skill's required place, subtask ids,
//! dependencies that exist and form no cycle, and same-robot links that stay
//! within one robot type. Every error is collected (the model repairs them
//! all in one go), each worded to be sent back to the model as it is.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

use dexter_compiler::model::{Model, Task};

use super::answer::{Answer, AnswerTarget};
use super::{Strategy, Subtask, Target};

/// What is wrong with one part of an answer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Problem {
    NoStrategies,
    NoSubtasks,
    DuplicateId,
    UnknownRobotType { name: String, known: Vec<String> },
    UnknownSkill { name: String },
    SkillNotOfType { robot_type: String, skill: String, types_with_it: Vec<String> },
    UnknownFeature { name: String, known: Vec<String> },
    FeatureNotFound { name: String },
    WrongPlace { skill: String, place: String },
    DanglingDependency { id: String },
    SelfDependency,
    DependencyCycle { through: Vec<String> },
    DanglingSameRobot { id: String },
    SameRobotAcrossTypes { other: String, robot_type: String, other_type: String },
}

/// One error: where it is (strategy, 1-based; subtask id) and what.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AnswerError {
    pub strategy: Option<usize>,
    pub subtask: Option<String>,
    pub problem: Problem,
}

fn names(list: &[String]) -> String {
    if list.is_empty() {
        return "none".into();
    }
    list.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
}

impl fmt::Display for AnswerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.strategy, &self.subtask) {
            (Some(s), Some(id)) => write!(f, "strategy {s}, subtask `{id}`: ")?,
            (Some(s), None) => write!(f, "strategy {s}: ")?,
            _ => {}
        }
        match &self.problem {
            Problem::NoStrategies => write!(f, "the answer has no strategies"),
            Problem::NoSubtasks => write!(f, "the strategy has no subtasks"),
            Problem::DuplicateId => write!(f, "the id is used by two subtasks of this strategy"),
            Problem::UnknownRobotType { name, known } => {
                write!(f, "unknown robot type `{name}`; the fleet has {}", names(known))
            }
            Problem::UnknownSkill { name } => {
                write!(f, "unknown skill `{name}`; no robot of the fleet has it")
            }
            Problem::SkillNotOfType { robot_type, skill, types_with_it } => write!(
                f,
                "robot type `{robot_type}` cannot do `{skill}`; the types that can are {}",
                names(types_with_it)
            ),
            Problem::UnknownFeature { name, known } => {
                write!(f, "target `{name}` is not a feature type; the known types are {}", names(known))
            }
            Problem::FeatureNotFound { name } => {
                write!(f, "target `{name}`: no {name} has been found, so it cannot be used now")
            }
            Problem::WrongPlace { skill, place } => {
                let a = super::prompt::article(place);
                write!(f, "`{skill}` can only be done at {a} {place}, so its target must be `{place}`")
            }
            Problem::DanglingDependency { id } => {
                write!(f, "depends on `{id}`, which is not a subtask of this strategy")
            }
            Problem::SelfDependency => write!(f, "depends on itself"),
            Problem::DependencyCycle { through } => {
                write!(f, "the dependencies form a cycle: {}", through.join(" -> "))
            }
            Problem::DanglingSameRobot { id } => {
                write!(f, "same_robot_as `{id}`, which is not a subtask of this strategy")
            }
            Problem::SameRobotAcrossTypes { other, robot_type, other_type } => write!(
                f,
                "same_robot_as `{other}`, but that subtask is for a `{other_type}` and this one for a `{robot_type}`; \
                 one robot is of one type"
            ),
        }
    }
}

/// Resolves and checks an answer for `task`, given the feature kinds the
/// site has. Either every strategy is valid, or every error is returned.
pub fn validate(
    answer: &Answer,
    model: &Model,
    task: &Task,
    kinds: &BTreeSet<&str>,
) -> Result<Vec<Strategy>, Vec<AnswerError>> {
    let mut errors = Vec::new();
    if answer.strategies.is_empty() {
        errors.push(AnswerError { strategy: None, subtask: None, problem: Problem::NoStrategies });
    }
    let parameter = task.params.first().map(|(_, kind)| kind.as_str());
    let robot_types: Vec<String> = model.robots.iter().map(|r| r.name.clone()).collect();
    let feature_types: BTreeSet<String> = model
        .features
        .iter()
        .map(|f| f.name.clone())
        .chain(model.world.iter().flat_map(|w| w.known.iter().map(|k| k.kind.clone())))
        .collect();
    let mut strategies = Vec::new();
    for (s, strategy) in answer.strategies.iter().enumerate() {
        let number = Some(s + 1);
        let mut push = |subtask: Option<&str>, problem| {
            errors.push(AnswerError { strategy: number, subtask: subtask.map(str::to_string), problem });
        };
        if strategy.subtasks.is_empty() {
            push(None, Problem::NoSubtasks);
        }
        let mut index: BTreeMap<&str, usize> = BTreeMap::new();
        for (i, subtask) in strategy.subtasks.iter().enumerate() {
            if index.insert(subtask.id.as_str(), i).is_some() {
                push(Some(&subtask.id), Problem::DuplicateId);
            }
        }
        let mut resolved = Vec::new();
        for subtask in &strategy.subtasks {
            let id = Some(subtask.id.as_str());
            let robot = model.robots.iter().find(|r| r.name == subtask.robot_type);
            let skill = model.skills.iter().position(|k| k.name == subtask.skill);
            if robot.is_none() {
                push(
                    id,
                    Problem::UnknownRobotType {
                        name: subtask.robot_type.clone(),
                        known: robot_types.clone(),
                    },
                );
            }
            match skill {
                None => push(id, Problem::UnknownSkill { name: subtask.skill.clone() }),
                Some(k) => {
                    if let Some(robot) = robot
                        && !robot.skills.iter().any(|id| id.0 as usize == k)
                    {
                        let types_with_it = model
                            .robots
                            .iter()
                            .filter(|r| r.skills.iter().any(|id| id.0 as usize == k))
                            .map(|r| r.name.clone())
                            .collect();
                        push(
                            id,
                            Problem::SkillNotOfType {
                                robot_type: subtask.robot_type.clone(),
                                skill: subtask.skill.clone(),
                                types_with_it,
                            },
                        );
                    }
                }
            }
            let target = match &subtask.target {
                None => Target::None,
                Some(AnswerTarget::Position(p)) => Target::Position(*p),
                Some(AnswerTarget::Feature(name)) => {
                    // The paper's form braces the type: `{fire}`.
                    let name = name.trim().trim_start_matches('{').trim_end_matches('}');
                    if name.is_empty() || name.eq_ignore_ascii_case("none") {
                        Target::None
                    } else if Some(name) == parameter {
                        Target::Instance
                    } else if !feature_types.contains(name) {
                        push(
                            id,
                            Problem::UnknownFeature {
                                name: name.to_string(),
                                known: feature_types.iter().cloned().collect(),
                            },
                        );
                        Target::None
                    } else {
                        if !kinds.contains(name) {
                            push(id, Problem::FeatureNotFound { name: name.to_string() });
                        }
                        Target::Feature(name.to_string())
                    }
                }
            };
            if let Some(place) = skill.and_then(|k| model.skills[k].at.as_deref()) {
                let there = match &target {
                    Target::Feature(kind) => kind == place,
                    Target::Instance => parameter == Some(place),
                    _ => false,
                };
                if !there {
                    push(id, Problem::WrongPlace { skill: subtask.skill.clone(), place: place.to_string() });
                }
            }
            let mut after = Vec::new();
            for dependency in &subtask.dependencies {
                match index.get(dependency.as_str()) {
                    None => push(id, Problem::DanglingDependency { id: dependency.clone() }),
                    Some(_) if *dependency == subtask.id => push(id, Problem::SelfDependency),
                    Some(&j) => after.push(j),
                }
            }
            let mut same_robot_as = None;
            if let Some(other) = subtask.same_robot_as.as_deref().filter(|o| !o.eq_ignore_ascii_case("none"))
            {
                match index.get(other) {
                    None => push(id, Problem::DanglingSameRobot { id: other.to_string() }),
                    Some(&j) => {
                        let other_type = &strategy.subtasks[j].robot_type;
                        if *other_type != subtask.robot_type {
                            push(
                                id,
                                Problem::SameRobotAcrossTypes {
                                    other: other.to_string(),
                                    robot_type: subtask.robot_type.clone(),
                                    other_type: other_type.clone(),
                                },
                            );
                        }
                        same_robot_as = Some(j);
                    }
                }
            }
            resolved.push(Subtask {
                id: subtask.id.clone(),
                robot_type: subtask.robot_type.clone(),
                skill: subtask.skill.clone(),
                target,
                same_robot_as,
                after,
            });
        }
        if let Some(through) = cycle(&resolved) {
            push(None, Problem::DependencyCycle { through });
        }
        strategies.push(Strategy { description: strategy.description.clone(), subtasks: resolved });
    }
    if errors.is_empty() { Ok(strategies) } else { Err(errors) }
}

/// A cycle of `after` links, as ids from one subtask back to itself.
/// Depth-first with colours; self-links are reported on their own.
pub fn cycle(subtasks: &[Subtask]) -> Option<Vec<String>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Colour {
        White,
        Grey,
        Black,
    }
    let n = subtasks.len();
    let mut colour = vec![Colour::White; n];
    for root in 0..n {
        if colour[root] != Colour::White {
            continue;
        }
        // Stack of (node, next dependency to look at); the path is the greys.
        let mut stack = vec![(root, 0usize)];
        colour[root] = Colour::Grey;
        while let Some(&(node, next)) = stack.last() {
            let deps = &subtasks[node].after;
            if next == deps.len() {
                colour[node] = Colour::Black;
                stack.pop();
                continue;
            }
            let dep = deps[next];
            if let Some(top) = stack.last_mut() {
                top.1 += 1;
            }
            if dep == node {
                continue;
            }
            match colour[dep] {
                Colour::White => {
                    colour[dep] = Colour::Grey;
                    stack.push((dep, 0));
                }
                Colour::Grey => {
                    let start = stack.iter().position(|&(v, _)| v == dep).unwrap_or(0);
                    let mut through: Vec<String> =
                        stack[start..].iter().map(|&(v, _)| subtasks[v].id.clone()).collect();
                    through.push(subtasks[dep].id.clone());
                    return Some(through);
                }
                Colour::Black => {}
            }
        }
    }
    None
}
