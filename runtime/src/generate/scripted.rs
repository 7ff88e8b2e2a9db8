//! A scripted provider: answers computed in process by a function of the
//! request, for recording cassettes, for tests and for the query-economy
//! benchmark. [`declared_answer`] plays a model that knows the mission's
//! declared strategies: short texts for stages I to III and, for stage IV,
//! the declared strategies that fit the features listed in the prompt.

use std::collections::BTreeSet;

use dexter_compiler::model::{Model, TaskId};
use dexter_llm::{Completion, LlmError, LlmProvider, ProviderError, ProviderInfo, Request, Usage};

use super::answer::{Answer, AnswerStrategy, AnswerSubtask, AnswerTarget};
use super::{Target, rules};

pub struct Scripted<F> {
    script: F,
}

impl<F: FnMut(&Request) -> Result<String, LlmError>> Scripted<F> {
    pub fn new(script: F) -> Scripted<F> {
        Scripted { script }
    }
}

fn words(text: &str) -> u32 {
    u32::try_from(text.split_whitespace().count()).unwrap_or(u32::MAX)
}

impl<F: FnMut(&Request) -> Result<String, LlmError>> LlmProvider for Scripted<F> {
    fn info(&mut self) -> Result<ProviderInfo, ProviderError> {
        Ok(ProviderInfo {
            name: "scripted".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            models: vec![],
        })
    }

    /// Tokens are counted as words, so the counts are stable.
    fn complete(&mut self, request: &Request) -> Result<Result<Completion, LlmError>, ProviderError> {
        Ok((self.script)(request).map(|content| {
            let prompt_tokens = request.messages.iter().map(|m| words(&m.content)).sum();
            let usage = Usage { prompt_tokens, completion_tokens: words(&content) };
            Completion { content, model: "scripted".into(), usage }
        }))
    }
}

/// The lines of a `## Heading` section of the last user message.
fn section<'a>(text: &'a str, heading: &str) -> &'a str {
    let Some(start) = text.find(&format!("## {heading}\n")) else { return "" };
    let rest = &text[start + heading.len() + 4..];
    rest.find("\n## ").map_or(rest, |end| &rest[..end])
}

/// The first `name` in backticks of a text.
fn first_quoted(text: &str) -> Option<&str> {
    let start = text.find('`')? + 1;
    let len = text[start..].find('`')?;
    Some(&text[start..start + len])
}

/// The task a stage prompt is about, and the feature kinds it lists.
pub fn task_and_kinds<'a>(model: &Model, request: &'a Request) -> Option<(TaskId, BTreeSet<&'a str>)> {
    let prompt = &request.messages.iter().find(|m| m.role == dexter_llm::Role::User)?.content;
    let name = first_quoted(section(prompt, "Task"))?;
    let task = model.tasks.iter().position(|t| t.name == name)?;
    let kinds = section(prompt, "Features found so far")
        .lines()
        .filter(|l| l.starts_with("- `"))
        .filter_map(first_quoted)
        .collect();
    Some((TaskId(task as u32), kinds))
}

/// The declared strategies that fit, as a stage IV answer.
pub fn declared_strategies(model: &Model, task: TaskId, kinds: &BTreeSet<&str>) -> Answer {
    let parameter = model.tasks[task.0 as usize].params.first().map(|(_, k)| k.clone());
    let strategies = rules::strategies(model, task, kinds)
        .into_iter()
        .map(|s| AnswerStrategy {
            description: s.description.clone(),
            subtasks: s
                .subtasks
                .iter()
                .map(|sub| AnswerSubtask {
                    id: sub.id.clone(),
                    robot_type: sub.robot_type.clone(),
                    skill: sub.skill.clone(),
                    target: match &sub.target {
                        Target::None => None,
                        Target::Instance => parameter.clone().map(AnswerTarget::Feature),
                        Target::Feature(kind) => Some(AnswerTarget::Feature(kind.clone())),
                        Target::Position(p) => Some(AnswerTarget::Position(*p)),
                    },
                    same_robot_as: sub.same_robot_as.map(|j| s.subtasks[j].id.clone()),
                    dependencies: sub.after.iter().map(|&j| s.subtasks[j].id.clone()).collect(),
                })
                .collect(),
        })
        .collect();
    Answer { strategies }
}

/// What a model that knows the declared strategies answers.
pub fn declared_answer(model: &Model, request: &Request) -> Result<String, LlmError> {
    let Some((task, kinds)) = task_and_kinds(model, request) else {
        return Err(LlmError::BadRequest("the scripted model found no task in the prompt".into()));
    };
    let name = &model.tasks[task.0 as usize].name;
    let prompt = request.messages.last().map(|m| m.content.as_str()).unwrap_or("");
    let text = if request.options.json_mode {
        serde_json::to_string(&declared_strategies(model, task, &kinds)).unwrap_or_default()
    } else if prompt.starts_with("# Stage I:") {
        let found: Vec<&str> = kinds.iter().copied().collect();
        format!("- For `{name}` these features matter: {}.", found.join(", "))
    } else if prompt.starts_with("# Stage II:") {
        format!("if the features needed are known, then use the declared strategies of `{name}`")
    } else {
        format!("1. Follow the declared strategies of `{name}` that the features found allow.")
    };
    Ok(text)
}
