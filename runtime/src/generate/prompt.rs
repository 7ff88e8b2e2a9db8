//! Prompt templates and what fills them. Each stage's template is its own
//! file under `runtime/prompts/` (Markdown with `{{name}}` placeholders),
//! compiled in. The parts rendered here depend only on normalised inputs:
//! the fleet model, the task, the sorted set of feature *kinds* found (a new
//! instance of a kind already known changes no prompt) and the news, so the
//! rendered prompt is the cache key.

use std::collections::BTreeSet;
use std::fmt::Write;

use dexter_compiler::model::{AttributeType, Feature, Model, Motion, Task, TaskId};

use super::{Stage, Strategy, Target, rules};
use crate::scene::Site;

pub const CORE: &str = include_str!("../../prompts/core.md");
pub const CONTEXT: &str = include_str!("../../prompts/context.md");
pub const META_POLICY: &str = include_str!("../../prompts/meta_policy.md");
pub const GUIDE: &str = include_str!("../../prompts/guide.md");
pub const SEQUENCES: &str = include_str!("../../prompts/sequences.md");
pub const ONE_SHOT: &str = include_str!("../../prompts/one_shot.md");
pub const REPAIR: &str = include_str!("../../prompts/repair.md");

pub fn template(stage: Stage) -> &'static str {
    match stage {
        Stage::Context => CONTEXT,
        Stage::MetaPolicy => META_POLICY,
        Stage::Guide => GUIDE,
        Stage::Sequences => SEQUENCES,
        Stage::OneShot => ONE_SHOT,
    }
}

/// Fills `{{name}}` placeholders. A placeholder without a value is left as
/// it is, which the template tests catch.
pub fn render(template: &str, values: &[(&str, &str)]) -> String {
    let mut out = template.to_string();
    for (name, value) in values {
        out = out.replace(&format!("{{{{{name}}}}}"), value);
    }
    out
}

/// The role and mission for the system message.
pub fn core(model: &Model) -> String {
    let mission = model
        .mission
        .as_ref()
        .and_then(|m| m.description.as_deref())
        .map(|d| d.split_whitespace().collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|| "Do the mission's tasks with the robots available, safely and quickly.".into());
    let role = "an expert in coordinating teams of robots in emergencies and field work";
    render(CORE, &[("role", role), ("mission", &mission), ("team", &team(model))])
}

/// "a" or "an" before a name, by its first letter.
pub fn article(word: &str) -> &'static str {
    if word.trim_start_matches('`').starts_with(['a', 'e', 'i', 'o', 'u']) { "an" } else { "a" }
}

fn seconds(s: f64) -> String {
    if s >= 60.0 && s % 60.0 == 0.0 { format!("{} min", s / 60.0) } else { format!("{s} s") }
}

/// The robot team description: each type with its description, count,
/// motion and skills (description, duration, place constraints).
pub fn team(model: &Model) -> String {
    let mut out = String::new();
    for robot in &model.robots {
        let motion = match robot.motion {
            Motion::Flies => "flies",
            Motion::Drives => "drives",
        };
        let _ = write!(out, "- `{}` ({} robots, {motion} at {} m/s)", robot.name, robot.count, robot.speed);
        if let Some(d) = &robot.description {
            let _ = write!(out, ": {d}");
        }
        out.push_str("\n  skills:\n");
        for skill in &robot.skills {
            let skill = &model.skills[skill.0 as usize];
            let _ = write!(out, "  - `{}`", skill.name);
            if let Some(d) = &skill.description {
                let _ = write!(out, ": {d}");
            }
            let _ = write!(out, ". Takes {}.", seconds(skill.duration));
            if let Some(at) = &skill.at {
                let _ = write!(out, " Only at {} `{at}`.", article(at));
            }
            if let Some(to) = &skill.to {
                let _ = write!(out, " Ends at {} `{to}`.", article(to));
            }
            out.push('\n');
        }
    }
    out.trim_end().to_string()
}

fn attributes(feature: &Feature) -> String {
    let parts: Vec<String> = feature
        .attributes
        .iter()
        .map(|a| {
            let ty = match &a.ty {
                AttributeType::Enum(v) => v.join(" | "),
                other => AttributeType::NAMED
                    .iter()
                    .find(|(_, t)| t == other)
                    .map_or("value", |(n, _)| n)
                    .to_string(),
            };
            format!("{}: {ty}", a.name)
        })
        .collect();
    if parts.is_empty() { String::new() } else { format!(" (attributes: {})", parts.join(", ")) }
}

fn feature_line(model: &Model, kind: &str) -> String {
    match model.features.iter().find(|f| f.name == kind) {
        Some(f) => format!(
            "- `{kind}`{}{}",
            f.description.as_deref().map(|d| format!(": {d}")).unwrap_or_default(),
            attributes(f)
        ),
        None => format!("- `{kind}`"),
    }
}

/// The feature kinds found that a subtask of `task` could go to: its own
/// feature's kind, every kind a skill must happen at or ends at (a
/// resource such as water or sand), and every kind its declared strategies
/// target. Another task's hazard (a victim, for `extinguish`) is left out,
/// so finding one changes none of this task's prompts.
pub fn relevant_kinds<'a>(model: &'a Model, task: TaskId, site: &'a Site) -> BTreeSet<&'a str> {
    let declared = &model.tasks[task.0 as usize];
    let mut relevant: BTreeSet<&str> = declared.params.iter().map(|(_, k)| k.as_str()).collect();
    for skill in &model.skills {
        relevant.extend(skill.at.as_deref());
        relevant.extend(skill.to.as_deref());
    }
    for strategy in model.strategies.iter().filter(|s| s.task == task) {
        relevant.extend(rules::required_kinds(strategy));
    }
    site.kinds().into_iter().filter(|k| relevant.contains(k)).collect()
}

/// The feature kinds found so far, sorted, with their descriptions.
pub fn features(model: &Model, kinds: &BTreeSet<&str>) -> String {
    if kinds.is_empty() {
        return "(nothing found yet)".into();
    }
    kinds.iter().map(|k| feature_line(model, k)).collect::<Vec<_>>().join("\n")
}

pub fn news(news: &[String]) -> String {
    if news.is_empty() {
        return "(none)".into();
    }
    news.iter()
        .map(|n| format!("- {}", n.split_whitespace().collect::<Vec<_>>().join(" ")))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The task, its description and its parameter's feature kind.
pub fn task(model: &Model, task: &Task) -> String {
    let params: Vec<String> = task.params.iter().map(|(v, k)| format!("{v}: {k}")).collect();
    let mut out = format!("`{}`", task.name);
    if !params.is_empty() {
        let _ = write!(out, "({})", params.join(", "));
    }
    if let Some(d) = &task.description {
        let _ = write!(out, ": {d}");
    }
    for (var, kind) in &task.params {
        let _ = write!(
            out,
            "\n`{var}` is one `{kind}`, the one this task instance is for:\n{}",
            feature_line(model, kind)
        );
    }
    out
}

/// How the `target` may name the task's own feature, for the schema notes.
pub fn parameter_note(task: &Task) -> String {
    match task.params.first() {
        Some((_, kind)) => format!("the task's own `{kind}` is written `\"{kind}\"`"),
        None => "this task has no feature of its own".into(),
    }
}

/// A strategy in words, as the standing policy and the logs show it.
pub fn describe(strategy: &Strategy, parameter: Option<&str>) -> String {
    let parts: Vec<String> = strategy
        .subtasks
        .iter()
        .map(|s| {
            let who = match s.same_robot_as {
                Some(j) => format!("the same robot as {}", strategy.subtasks[j].id),
                None => format!("{} {}", article(&s.robot_type), s.robot_type),
            };
            let target = match &s.target {
                Target::None => String::new(),
                Target::Instance => format!(" at the task's {}", parameter.unwrap_or("feature")),
                Target::Feature(kind) => format!(" at any {kind}"),
                Target::Position([x, y]) => format!(" at ({x}, {y})"),
            };
            let after = if s.after.is_empty() {
                String::new()
            } else {
                let ids: Vec<&str> = s.after.iter().map(|&j| strategy.subtasks[j].id.as_str()).collect();
                format!(", after {}", ids.join(" and "))
            };
            format!("{}: {who} does {}{target}{after}", s.id, s.skill)
        })
        .collect();
    parts.join("; ")
}

/// The meta policy the mission declares for a task: one entry per declared
/// strategy, conditioned on the features it requires.
pub fn declared_policy(model: &Model, task: TaskId) -> String {
    let declared = &model.tasks[task.0 as usize];
    let parameter = declared.params.first().map(|(_, k)| k.as_str());
    let lines: Vec<String> = model
        .strategies
        .iter()
        .filter(|s| s.task == task)
        .map(|s| {
            let kinds = rules::required_kinds(s);
            let situation = if kinds.is_empty() {
                "always".to_string()
            } else {
                let list: Vec<String> =
                    kinds.iter().map(|k| format!("{} {k} is known", article(k))).collect();
                format!("if {}", list.join(" and "))
            };
            let strategy = rules::convert(model, s);
            let name = if strategy.description.is_empty() {
                String::new()
            } else {
                format!("{}: ", strategy.description)
            };
            format!("{situation}, then {name}{}", describe(&strategy, parameter))
        })
        .collect();
    if lines.is_empty() { "(no standing policy for this task)".into() } else { lines.join("\n") }
}
