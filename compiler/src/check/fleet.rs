//! The world, feature kinds, skills, robot types and tasks.

use super::Checker;
use super::names::{Kind, duplicate, said_twice};
use crate::diagnostic::{Code, Diagnostic};
use crate::model::{self, AttributeType};
use crate::source::{FileId, Span};
use crate::syntax::{self, Ident, Item, Quantity, TypeExpr};
use crate::units::{self, Bare, Dimension};

impl Checker<'_> {
    /// A use of a feature kind where an undeclared one is allowed (the world
    /// may reveal kinds nobody expected): warns, unless it is another kind
    /// of name, which is an error.
    pub(super) fn feature_kind(&mut self, name: &Ident) {
        match self.names.find(name, Kind::Feature) {
            Ok(_) => {}
            Err(d) if self.names.is_cascade(&d, name) => {}
            Err(d) if d.code == Code::UnknownName => {
                // One warning per kind: later uses are the same decision.
                if !self.undeclared_features.insert(name.text.clone()) {
                    return;
                }
                let mut warning = Diagnostic::new(
                    Code::UndeclaredFeature,
                    name.span,
                    format!("feature `{}` is never declared", name.text),
                    "undeclared feature",
                );
                warning = match d.help.as_deref().filter(|h| h.starts_with("did you mean")) {
                    Some(help) => warning.with_help(help.to_string()),
                    None => warning.with_help(format!(
                        "declare it with `feature {}` so its attributes can be checked",
                        name.text
                    )),
                };
                self.push(warning);
            }
            Err(d) => self.push(d),
        }
    }

    /// A quantity that must be positive, in SI units.
    pub(super) fn positive(&mut self, q: &Quantity, dimension: Dimension, what: &str) -> Option<f64> {
        let value = units::to_si(q, dimension, Bare::Rejected, what, &mut self.diagnostics)?;
        if value <= 0.0 {
            self.push(
                Diagnostic::new(
                    Code::NotPositive,
                    q.span,
                    format!("{what} must be positive"),
                    "not positive",
                )
                .with_help(format!(
                    "use a value greater than 0 {}",
                    q.unit.as_ref().map_or("", |u| u.text.as_str())
                )),
            );
            return None;
        }
        Some(value)
    }

    /// Reports a unit on a quantity that must be a plain number.
    pub(super) fn has_unit(&mut self, q: &Quantity, what: &str) -> bool {
        let Some(unit) = &q.unit else { return false };
        self.push(
            Diagnostic::new(
                Code::UnitMismatch,
                unit.span,
                format!("{what} is a plain number"),
                "no unit allowed",
            )
            .with_help(format!("write {}", q.value)),
        );
        true
    }

    /// A whole number greater than zero (robot counts, budgets).
    pub(super) fn positive_count(&mut self, q: &Quantity, what: &str) -> Option<u32> {
        if self.has_unit(q, what) {
            return None;
        }
        if q.value > u32::MAX as f64 {
            self.push(
                Diagnostic::new(Code::NotPositive, q.span, format!("{what} is too large"), "too large")
                    .with_help(format!("use at most {}", u32::MAX)),
            );
            return None;
        }
        if q.value < 1.0 || q.value.fract() != 0.0 {
            self.push(
                Diagnostic::new(
                    Code::NotPositive,
                    q.span,
                    format!("{what} must be a whole number of at least 1"),
                    "not a positive whole number",
                )
                .with_help("use 1, 2, 3, ..."),
            );
            return None;
        }
        Some(q.value as u32)
    }

    /// The names of a list, each once; a repeat is reported (`can a, a`).
    pub(super) fn once_each<'n>(&mut self, names: &'n [Ident], what: &str) -> Vec<&'n Ident> {
        let mut kept: Vec<&Ident> = Vec::new();
        for name in names {
            match kept.iter().find(|k| k.text == name.text) {
                Some(first) => {
                    self.push(said_twice(name.span, first.span, &format!("{what} `{}`", name.text)))
                }
                None => kept.push(name),
            }
        }
        kept
    }

    /// At most one of a repeated entry; reports the extra ones.
    pub(super) fn at_most_one<'a, T>(
        &mut self,
        entries: &'a [T],
        span: impl Fn(&T) -> Span,
        what: &str,
    ) -> Option<&'a T> {
        for extra in entries.iter().skip(1) {
            let first = span(&entries[0]);
            let second = span(extra);
            self.push(said_twice(second, first, what));
        }
        entries.first()
    }

    pub(super) fn features(&mut self, items: &[(FileId, &Item)]) {
        for (_, item) in items {
            let Item::Feature(feature) = item else {
                continue;
            };
            if self.names.name_span(&feature.name.text) != Some(feature.name.span) {
                continue; // a duplicate, already reported
            }
            let mut attributes: Vec<model::Attribute> = Vec::new();
            let mut seen: Vec<&Ident> = Vec::new();
            for attribute in &feature.attributes {
                if let Some(first) = seen.iter().find(|i| i.text == attribute.name.text) {
                    self.push(duplicate(
                        &attribute.name,
                        first.span,
                        &format!("attribute `{}`", attribute.name.text),
                    ));
                    continue;
                }
                seen.push(&attribute.name);
                let ty = match &attribute.ty {
                    TypeExpr::Enum(variants) => {
                        let mut names: Vec<&Ident> = Vec::new();
                        for variant in variants {
                            match names.iter().find(|v| v.text == variant.text) {
                                Some(first) => self.push(duplicate(
                                    variant,
                                    first.span,
                                    &format!("value `{}`", variant.text),
                                )),
                                None => names.push(variant),
                            }
                        }
                        AttributeType::Enum(names.iter().map(|v| v.text.clone()).collect())
                    }
                    TypeExpr::Named(name) => {
                        match AttributeType::NAMED.iter().find(|(n, _)| *n == name.text) {
                            Some((_, ty)) => ty.clone(),
                            None => {
                                let known = AttributeType::NAMED.iter().map(|(n, _)| *n);
                                let mut diagnostic = Diagnostic::new(
                                    Code::UnknownName,
                                    name.span,
                                    format!("unknown attribute type `{}`", name.text),
                                    "not a type",
                                );
                                diagnostic = match crate::suggest::closest(&name.text, known) {
                                    Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
                                    None => diagnostic.with_help(
                                        "types are bool, int, number, length, duration, speed, or values like `small | large`",
                                    ),
                                };
                                self.push(diagnostic);
                                continue;
                            }
                        }
                    }
                };
                attributes.push(model::Attribute { name: attribute.name.text.clone(), ty });
            }
            self.ids.features.insert(feature.name.text.clone(), self.model.features.len());
            self.model.features.push(model::Feature {
                name: feature.name.text.clone(),
                description: feature.description.as_ref().map(|d| d.value.clone()),
                attributes,
                span: feature.span,
            });
        }
    }

    pub(super) fn skills(&mut self, items: &[(FileId, &Item)]) {
        for (_, item) in items {
            let Item::Skill(skill) = item else { continue };
            if self.names.name_span(&skill.name.text) != Some(skill.name.span) {
                continue;
            }
            let what = format!("the duration of skill `{}`", skill.name.text);
            let duration = match self.at_most_one(&skill.takes, |q| q.span, "the duration") {
                Some(takes) => self.positive(takes, Dimension::Duration, &what),
                None => {
                    self.push(
                        Diagnostic::new(
                            Code::MissingEntry,
                            skill.name.span,
                            format!("skill `{}` has no duration", skill.name.text),
                            "how long does it take?",
                        )
                        .with_help("add `takes <duration>`, for instance `takes 5 s`"),
                    );
                    None
                }
            };
            let at = self.at_most_one(&skill.at, |i| i.span, "the place (`at`)").cloned();
            let to = self.at_most_one(&skill.to, |i| i.span, "the destination (`to`)").cloned();
            for place in at.iter().chain(&to) {
                self.feature_kind(place);
            }
            self.ids.skills.insert(skill.name.text.clone(), model::SkillId(self.model.skills.len() as u32));
            self.model.skills.push(model::Skill {
                name: skill.name.text.clone(),
                description: skill.description.as_ref().map(|d| d.value.clone()),
                duration: duration.unwrap_or(1.0),
                at: at.map(|i| i.text),
                to: to.map(|i| i.text),
                span: skill.span,
            });
        }
    }

    pub(super) fn world(&mut self, items: &[(FileId, &Item)]) {
        let worlds: Vec<&syntax::World> = items
            .iter()
            .filter_map(|(_, item)| if let Item::World(w) = item { Some(w) } else { None })
            .collect();
        // A second world with another name is still a second world.
        for extra in worlds.iter().skip(1) {
            if self.names.name_span(&extra.name.text) == Some(extra.name.span) {
                self.push(said_twice(extra.name.span, worlds[0].name.span, "a world"));
            }
        }
        let Some(world) = worlds.first() else { return };
        let (mut width, mut height) = (None, None);
        match self.at_most_one(&world.areas, |a| a.2, "the area") {
            Some((w, h, _)) => {
                width = self.positive(w, Dimension::Length, "the width of the world");
                height = self.positive(h, Dimension::Length, "the height of the world");
            }
            None => self.push(
                Diagnostic::new(
                    Code::MissingEntry,
                    world.name.span,
                    format!("world `{}` has no area", world.name.text),
                    "how large is it?",
                )
                .with_help("add `area <width> m x <height> m`"),
            ),
        }
        let map = self.at_most_one(&world.maps, |m| m.span, "the map").map(|m| {
            let dir =
                self.ws.sources.path(world.span.file).parent().map(|p| p.to_path_buf()).unwrap_or_default();
            dir.join(&m.value)
        });
        self.model.world = Some(model::World {
            name: world.name.text.clone(),
            // An unusable area must not make every position an error too.
            width: width.unwrap_or(f64::INFINITY),
            height: height.unwrap_or(f64::INFINITY),
            map,
            known: Vec::new(),
            span: world.span,
        });
        for known in &world.known {
            self.feature_kind(&known.kind);
            let what = format!("`{}`", known.kind.text);
            let position = self.position(&known.position, &what);
            let declared = self.feature(&known.kind.text).cloned();
            let mut attributes = Vec::new();
            for (index, (name, value)) in known.attributes.iter().enumerate() {
                if let Some((first, _)) = known.attributes[..index].iter().find(|(n, _)| n.text == name.text)
                {
                    self.push(said_twice(name.span, first.span, &format!("attribute `{}`", name.text)));
                    continue;
                }
                let Some(feature) = &declared else { continue };
                match feature.attributes.iter().find(|a| a.name == name.text) {
                    Some(attribute) => {
                        if let Some(v) = self.attribute_value(&attribute.ty, &attribute.name, value) {
                            attributes.push((name.text.clone(), v));
                        }
                    }
                    None => {
                        let mut diagnostic = Diagnostic::new(
                            Code::UnknownAttribute,
                            name.span,
                            format!("feature `{}` has no attribute `{}`", feature.name, name.text),
                            "unknown attribute",
                        );
                        if let Some(close) = crate::suggest::closest(
                            &name.text,
                            feature.attributes.iter().map(|a| a.name.as_str()),
                        ) {
                            diagnostic = diagnostic.with_help(format!("did you mean `{close}`?"));
                        }
                        self.push(diagnostic);
                    }
                }
            }
            if let (Some(position), Some(world)) = (position, self.model.world.as_mut()) {
                world.known.push(model::KnownFeature {
                    kind: known.kind.text.clone(),
                    position,
                    attributes,
                    span: known.span,
                });
            }
        }
    }

    pub(super) fn robots(&mut self, items: &[(FileId, &Item)]) {
        for (_, item) in items {
            let Item::Robot(robot) = item else { continue };
            if self.names.name_span(&robot.name.text) != Some(robot.name.span) {
                continue;
            }
            let name = &robot.name.text;
            let count = match self.at_most_one(&robot.counts, |q| q.span, "the count") {
                Some(q) => self.positive_count(q, &format!("the count of robot `{name}`")).unwrap_or(1),
                None => 1,
            };
            let (motion, speed) = match self.at_most_one(&robot.motions, |m| m.2, "the motion") {
                Some((kind, speed, _)) => {
                    let motion = match kind {
                        syntax::MotionKind::Flies => model::Motion::Flies,
                        syntax::MotionKind::Drives => model::Motion::Drives,
                    };
                    (
                        motion,
                        self.positive(speed, Dimension::Speed, &format!("the speed of robot `{name}`"))
                            .unwrap_or(1.0),
                    )
                }
                None => {
                    self.push(
                        Diagnostic::new(
                            Code::MissingEntry,
                            robot.name.span,
                            format!("robot `{name}` does not say how it moves"),
                            "no motion",
                        )
                        .with_help(
                            "add `drives at <speed>` or `flies at <speed>`, for instance `drives at 1.5 m/s`",
                        ),
                    );
                    (model::Motion::Drives, 1.0)
                }
            };
            let mut skills = Vec::new();
            for skill in self.once_each(&robot.skills, "skill") {
                if self.names.lookup(skill, Kind::Skill, &mut self.diagnostics).is_some()
                    && let Some(id) = self.skill_id(&skill.text)
                {
                    skills.push(id);
                }
            }
            let mut starts = Vec::new();
            if let Some((positions, span)) = self.at_most_one(&robot.starts, |s| s.1, "the start positions") {
                let what = format!("a start of robot `{name}`");
                let resolved: Vec<_> = positions.iter().filter_map(|p| self.position(p, &what)).collect();
                if positions.len() != 1 && positions.len() != count as usize {
                    self.push(
                        Diagnostic::new(
                            Code::StartCount,
                            *span,
                            format!(
                                "robot `{name}` has {count} robots but {} start positions",
                                positions.len()
                            ),
                            format!("{} positions", positions.len()),
                        )
                        .with_help(format!("give one position for all, or exactly {count}")),
                    );
                } else if resolved.len() == positions.len() {
                    starts = if resolved.len() == 1 { vec![resolved[0]; count as usize] } else { resolved };
                }
            } else {
                starts = vec![(0.0, 0.0); count as usize];
            }
            self.ids.robots.insert(name.clone(), model::RobotId(self.model.robots.len() as u32));
            self.model.robots.push(model::Robot {
                name: name.clone(),
                description: robot.description.as_ref().map(|d| d.value.clone()),
                count,
                motion,
                speed,
                skills,
                starts,
                span: robot.span,
            });
        }
    }

    pub(super) fn tasks(&mut self, items: &[(FileId, &Item)]) {
        for (_, item) in items {
            let Item::Task(task) = item else { continue };
            if self.names.name_span(&task.name.text) != Some(task.name.span) {
                continue;
            }
            let mut params: Vec<(String, String)> = Vec::new();
            let mut seen: Vec<&Ident> = Vec::new();
            for param in &task.params {
                if let Some(first) = seen.iter().find(|i| i.text == param.name.text) {
                    self.push(duplicate(
                        &param.name,
                        first.span,
                        &format!("parameter `{}`", param.name.text),
                    ));
                    continue;
                }
                seen.push(&param.name);
                self.names.lookup(&param.kind, Kind::Feature, &mut self.diagnostics);
                params.push((param.name.text.clone(), param.kind.text.clone()));
            }
            self.ids.tasks.insert(task.name.text.clone(), model::TaskId(self.model.tasks.len() as u32));
            self.model.tasks.push(model::Task {
                name: task.name.text.clone(),
                description: task.description.as_ref().map(|d| d.value.clone()),
                params,
                span: task.span,
            });
        }
    }
}
