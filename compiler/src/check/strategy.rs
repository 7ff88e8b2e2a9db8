//! Strategies: known decompositions of a task into subtasks, checked
//! against the fleet (who can do what, where) and for dependency cycles.

use super::Checker;
use super::mission::Vars;
use super::names::{Kind, duplicate};
use crate::diagnostic::{Code, Diagnostic};
use crate::model::{self, RobotId, Target};
use crate::source::FileId;
use crate::syntax::{self, Ident, Item, SubtaskRobot};

impl Checker<'_> {
    pub(super) fn strategies(&mut self, items: &[(FileId, &Item)]) {
        for (_, item) in items {
            let Item::Strategy(strategy) = item else {
                continue;
            };
            if let Some(checked) = self.strategy(strategy) {
                self.model.strategies.push(checked);
            }
        }
    }

    fn strategy(&mut self, strategy: &syntax::Strategy) -> Option<model::Strategy> {
        let (task_id, vars) = self.binding_task_ref(&strategy.task)?;
        for need in self.once_each(&strategy.needs, "feature") {
            self.feature_kind(need);
        }

        // Labels first, so that `after` and `same robot as` may point forward.
        let mut labels: Vec<&Ident> = Vec::new();
        for subtask in &strategy.subtasks {
            match labels.iter().find(|l| l.text == subtask.label.text) {
                Some(first) => self.push(duplicate(
                    &subtask.label,
                    first.span,
                    &format!("subtask `{}`", subtask.label.text),
                )),
                None => labels.push(&subtask.label),
            }
        }
        let index_of = |name: &Ident| strategy.subtasks.iter().position(|s| s.label.text == name.text);
        let robot_of = self.robot_types(strategy, &labels);

        let mut ok = true;
        let mut subtasks = Vec::new();
        for (index, subtask) in strategy.subtasks.iter().enumerate() {
            let skill = self
                .names
                .lookup(&subtask.skill, Kind::Skill, &mut self.diagnostics)
                .and(self.skill_id(&subtask.skill.text));
            let robot = robot_of[index];
            if let (Some(skill), Some(robot)) = (skill, robot) {
                self.capability(subtask, robot, skill);
            }
            let target = self.target(subtask, &vars, skill);
            let mut after = Vec::new();
            for dependency in &subtask.after {
                match index_of(dependency) {
                    Some(i) => after.push(i),
                    None => {
                        self.unknown_label(dependency, &labels);
                        ok = false;
                    }
                }
            }
            let same_robot_as = match &subtask.robot {
                SubtaskRobot::SameAs(label) => index_of(label),
                SubtaskRobot::Type(_) => None,
            };
            match (skill, robot, target) {
                (Some(skill), Some(robot), Some(target)) => subtasks.push(model::Subtask {
                    label: subtask.label.text.clone(),
                    robot,
                    same_robot_as,
                    skill,
                    target,
                    after,
                    span: subtask.span,
                }),
                _ => ok = false,
            }
        }
        if strategy.subtasks.is_empty() {
            self.push(
                Diagnostic::new(
                    Code::MissingEntry,
                    strategy.task.span,
                    format!("this strategy for `{}` has no subtasks", strategy.task.name.text),
                    "empty strategy",
                )
                .with_help("add a subtask, like `go: drone does survey at f`"),
            );
            return None;
        }
        if !self.dependency_cycle(strategy) || !ok {
            return None;
        }
        Some(model::Strategy {
            task: task_id,
            vars: vars.into_iter().map(|(v, ..)| v).collect(),
            needs: strategy.needs.iter().map(|n| n.text.clone()).collect(),
            description: strategy.description.as_ref().map(|d| d.value.clone()),
            subtasks,
            span: strategy.span,
        })
    }

    /// The robot type of each subtask, following `same robot as` chains.
    fn robot_types(&mut self, strategy: &syntax::Strategy, labels: &[&Ident]) -> Vec<Option<RobotId>> {
        let subtasks = &strategy.subtasks;
        let mut types = vec![None; subtasks.len()];
        for (index, subtask) in subtasks.iter().enumerate() {
            let mut at = index;
            let mut chain = vec![index];
            types[index] = loop {
                match &subtasks[at].robot {
                    SubtaskRobot::Type(name) => {
                        if at != index {
                            break self.robot_id(&name.text); // reported where it is written
                        }
                        break self
                            .names
                            .lookup(name, Kind::Robot, &mut self.diagnostics)
                            .and(self.robot_id(&name.text));
                    }
                    SubtaskRobot::SameAs(label) => {
                        let Some(next) = subtasks.iter().position(|s| s.label.text == label.text) else {
                            if at == index {
                                self.unknown_label(label, labels);
                            }
                            break None;
                        };
                        if chain.contains(&next) {
                            // Report a circle once, from its first subtask.
                            let circle = &chain[chain.iter().position(|&c| c == next).unwrap_or(0)..];
                            if circle.iter().min() == Some(&index) {
                                self.push(
                                    Diagnostic::new(
                                        Code::DependencyCycle,
                                        subtask.span,
                                        format!(
                                            "`same robot as` goes in a circle from subtask `{}`",
                                            subtask.label.text
                                        ),
                                        "no subtask in this circle names a robot type",
                                    )
                                    .with_help("give one of these subtasks a robot type"),
                                );
                            }
                            break None;
                        }
                        chain.push(next);
                        at = next;
                    }
                }
            };
        }
        types
    }

    fn unknown_label(&mut self, label: &Ident, labels: &[&Ident]) {
        let mut diagnostic = Diagnostic::new(
            Code::UnknownName,
            label.span,
            format!("no subtask `{}` in this strategy", label.text),
            "unknown subtask",
        );
        diagnostic = match crate::suggest::closest(&label.text, labels.iter().map(|l| l.text.as_str())) {
            Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
            None => diagnostic.with_help("name a subtask of the same strategy"),
        };
        self.push(diagnostic);
    }

    fn capability(&mut self, subtask: &syntax::Subtask, robot: RobotId, skill: model::SkillId) {
        let robot_model = &self.model.robots[robot.0 as usize];
        if robot_model.skills.contains(&skill) {
            return;
        }
        let robot_name = robot_model.name.clone();
        let skill_name = &subtask.skill.text;
        let able: Vec<String> = self
            .model
            .robots
            .iter()
            .filter(|r| r.skills.contains(&skill))
            .map(|r| format!("`{}`", r.name))
            .collect();
        let mut diagnostic = Diagnostic::new(
            Code::MissingSkill,
            subtask.skill.span,
            format!("robot type `{robot_name}` cannot `{skill_name}`"),
            format!("`{robot_name}` lacks this skill"),
        );
        if let Some(span) = self.names.name_span(&robot_name) {
            diagnostic = diagnostic
                .with_label(span, format!("`{robot_name}` is declared here without `{skill_name}`"));
        }
        diagnostic = if able.is_empty() {
            diagnostic.with_help(format!("add `can {skill_name}` to robot `{robot_name}`"))
        } else {
            diagnostic.with_help(format!(
                "give the subtask to {}, or add `can {skill_name}` to `{robot_name}`",
                able.join(" or ")
            ))
        };
        self.push(diagnostic);
    }

    fn target(
        &mut self,
        subtask: &syntax::Subtask,
        vars: &Vars,
        skill: Option<model::SkillId>,
    ) -> Option<Target> {
        let required = skill.and_then(|s| self.model.skills[s.0 as usize].at.clone());
        let (target, kind, span) = match &subtask.target {
            None => (Target::Anywhere, None, subtask.skill.span),
            Some(syntax::Target::Nearest(kind)) => {
                if vars.iter().any(|(v, ..)| *v == kind.text) {
                    self.push(
                        Diagnostic::new(
                            Code::WrongKind,
                            kind.span,
                            format!("`{}` is a variable of this strategy, not a feature kind", kind.text),
                            "a variable",
                        )
                        .with_help(format!("write `at {}` to go to that very instance", kind.text)),
                    );
                    return None;
                }
                self.feature_kind(kind);
                (Target::Nearest(kind.text.clone()), Some(kind.text.clone()), kind.span)
            }
            Some(syntax::Target::Position(position)) => {
                let what = format!("the target of subtask `{}`", subtask.label.text);
                let (x, y) = self.position(position, &what)?;
                (Target::Position(x, y), None, position.span)
            }
            Some(syntax::Target::Name(name)) => {
                if let Some((_, kind, _)) = vars.iter().find(|(v, ..)| *v == name.text) {
                    (Target::Variable(name.text.clone()), Some(kind.clone()), name.span)
                } else if self.names.kind_of(&name.text) == Some(Kind::Feature)
                    || self.model.world.as_ref().is_some_and(|w| w.known.iter().any(|k| k.kind == name.text))
                {
                    self.feature_kind(name);
                    let known =
                        self.model.world.as_ref().map(|w| w.known.iter().any(|k| k.kind == name.text));
                    if known == Some(false) {
                        let world = self.model.world.as_ref().map_or(String::new(), |w| w.name.clone());
                        self.push(
                            Diagnostic::new(
                                Code::NoKnownInstance,
                                name.span,
                                format!("world `{world}` lists no `{}`", name.text),
                                "no known instance",
                            )
                            .with_help(format!(
                                "write `at nearest {}` for one found during the mission, or list one in the world",
                                name.text
                            )),
                        );
                        return None;
                    }
                    (Target::Known(name.text.clone()), Some(name.text.clone()), name.span)
                } else {
                    let candidates = vars.iter().map(|(v, ..)| v.as_str());
                    let mut diagnostic = Diagnostic::new(
                        Code::UnknownName,
                        name.span,
                        format!("`{}` is neither a variable of this strategy nor a feature kind", name.text),
                        "unknown target",
                    );
                    diagnostic = match crate::suggest::closest(&name.text, candidates) {
                        Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
                        None => diagnostic.with_help(
                            "targets are a variable, `nearest <feature>`, a known feature kind or a position",
                        ),
                    };
                    self.push(diagnostic);
                    return None;
                }
            }
        };
        if let Some(required) = required
            && kind.as_deref() != Some(required.as_str())
        {
            let skill_name = &subtask.skill.text;
            let found = match &kind {
                Some(kind) => format!("a {kind}"),
                None if subtask.target.is_none() => "no place".to_string(),
                None => "a bare position".to_string(),
            };
            self.push(
                Diagnostic::new(
                    Code::WrongLocation,
                    span,
                    format!(
                        "skill `{skill_name}` must happen at a {required}, but this subtask goes to {found}"
                    ),
                    format!("not a {required}"),
                )
                .with_help(format!("write `at nearest {required}`")),
            );
            return None;
        }
        Some(target)
    }

    /// `true` when the `after` relation has no cycle; reports the first.
    fn dependency_cycle(&mut self, strategy: &syntax::Strategy) -> bool {
        let subtasks = &strategy.subtasks;
        let deps: Vec<Vec<usize>> = subtasks
            .iter()
            .map(|s| {
                s.after.iter().filter_map(|d| subtasks.iter().position(|t| t.label.text == d.text)).collect()
            })
            .collect();
        // Colour-marking depth-first search, iterative.
        let mut colour = vec![0u8; subtasks.len()];
        for start in 0..subtasks.len() {
            if colour[start] != 0 {
                continue;
            }
            let mut path: Vec<(usize, usize)> = vec![(start, 0)];
            colour[start] = 1;
            while let Some(&mut (node, ref mut next)) = path.last_mut() {
                let Some(&dep) = deps[node].get(*next) else {
                    colour[node] = 2;
                    path.pop();
                    continue;
                };
                *next += 1;
                if colour[dep] == 1 {
                    let from = path.iter().position(|(n, _)| *n == dep).unwrap_or(0);
                    let mut names: Vec<&str> =
                        path[from..].iter().map(|(n, _)| subtasks[*n].label.text.as_str()).collect();
                    names.push(&subtasks[dep].label.text);
                    let closing = subtasks[node].after.iter().find(|d| d.text == subtasks[dep].label.text);
                    let span = closing.map_or(subtasks[node].span, |d| d.span);
                    let mut diagnostic = Diagnostic::new(
                        Code::DependencyCycle,
                        span,
                        format!("subtasks depend on each other in a circle: {}", names.join(" after ")),
                        "this dependency closes the circle",
                    )
                    .with_help("remove one of these `after` dependencies");
                    for (n, _) in &path[from..] {
                        if *n != node {
                            diagnostic = diagnostic.with_label(subtasks[*n].label.span, "in the circle");
                        }
                    }
                    self.push(diagnostic);
                    return false;
                }
                if colour[dep] == 0 {
                    colour[dep] = 1;
                    path.push((dep, 0));
                }
            }
        }
        true
    }
}
