//! A generation session: the stages run in order for each task, each one a
//! separate request whose rendered messages can be inspected
//! ([`Generator::messages`]); the repair loop of the JSON stage; the
//! fallback to the rules provider; the cache, the counts and the log.
//!
//! A task whose inputs (the feature kinds found that matter to it, news)
//! did not change since its last accepted generation is not asked again. The meta policy a run tunes
//! becomes the standing policy of the task's next run, as in the paper.

use std::collections::{BTreeSet, HashMap};
use std::time::Instant;

use dexter_compiler::model::{Model, TaskId};
use dexter_llm::{LlmProvider, Message, Options, Request, Role};

use super::answer::{self, SCHEMA};
use super::cache::{Cache, Stats};
use super::log::{LogEntry, LogEvent};
use super::validate::validate;
use super::{Source, Stage, Strategy, TaskStrategies, prompt, rules};
use crate::scene::Site;

/// Stages switched off for the paper's ablation study. A skipped stage's
/// output is replaced by its input: the raw features and news for the
/// context, the standing policy for the tuned one, nothing for the guide.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Ablation {
    pub skip_context: bool,
    pub skip_meta_policy: bool,
    pub skip_guide: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    pub ablation: Ablation,
    /// All four stages in one prompt, as the paper's published code does.
    pub one_shot: bool,
    /// Answers to the JSON stage before falling back (the first included).
    pub max_answers: u32,
    /// Off: every stage of every task is asked every time (the baseline of
    /// the query-economy measurement).
    pub cache: bool,
    /// Most queries the session may send (the policy's `llm budget`);
    /// once spent, the declared strategies stand in.
    pub budget: Option<u32>,
    pub model: String,
    pub temperature: Option<f32>,
    pub timeout_ms: u32,
}

impl Default for Config {
    fn default() -> Config {
        Config {
            ablation: Ablation::default(),
            one_shot: false,
            max_answers: 3,
            cache: true,
            budget: None,
            model: String::new(),
            temperature: Some(0.0),
            timeout_ms: 60_000,
        }
    }
}

/// What the stages of one task have produced so far, the inputs of the next.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StageInputs {
    pub standing_policy: String,
    pub context: String,
    pub meta_policy: String,
    pub guide: String,
}

pub struct Generator<'a> {
    model: &'a Model,
    provider: Option<Box<dyn LlmProvider + 'a>>,
    config: Config,
    cache: Cache,
    stats: Stats,
    log: Vec<LogEntry>,
    /// The last tuned meta policy of each task.
    policies: HashMap<TaskId, String>,
    /// The inputs and result of each task's last accepted generation.
    previous: HashMap<TaskId, (String, TaskStrategies)>,
}

/// Why a model run did not give strategies.
type Failure = String;

impl<'a> Generator<'a> {
    /// The rules provider alone: no model configured.
    pub fn rules(model: &'a Model) -> Generator<'a> {
        Generator {
            model,
            provider: None,
            config: Config::default(),
            cache: Cache::default(),
            stats: Stats::default(),
            log: Vec::new(),
            policies: HashMap::new(),
            previous: HashMap::new(),
        }
    }

    pub fn with_provider(
        model: &'a Model,
        provider: Box<dyn LlmProvider + 'a>,
        config: Config,
    ) -> Generator<'a> {
        Generator { provider: Some(provider), config, ..Generator::rules(model) }
    }

    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    pub fn log(&self) -> &[LogEntry] {
        &self.log
    }

    /// The strategies of each task, in the order given.
    pub fn generate(&mut self, site: &Site, tasks: &[TaskId]) -> Vec<TaskStrategies> {
        tasks.iter().map(|&task| self.generate_task(site, task)).collect()
    }

    pub fn generate_task(&mut self, site: &Site, task: TaskId) -> TaskStrategies {
        let kinds = prompt::relevant_kinds(self.model, task, site);
        let name = self.model.tasks[task.0 as usize].name.clone();
        if self.provider.is_none() {
            let result = rules::provide(self.model, task, &kinds, Source::Rules);
            self.note(&name, None, LogEvent::Rules { strategies: result.strategies.len() });
            return result;
        }
        let inputs = format!("{kinds:?}\n{:?}", site.news);
        if self.config.cache
            && let Some((previous, result)) = self.previous.get(&task)
            && *previous == inputs
        {
            let result = result.clone();
            for stage in self.stages() {
                self.stats.stage(stage).skipped += 1;
                self.note(&name, Some(stage), LogEvent::Unchanged);
            }
            return result;
        }
        match self.run_model(site, task, &kinds) {
            Ok((strategies, answers, tuned)) => {
                if let Some(tuned) = tuned {
                    self.policies.insert(task, tuned);
                }
                let declared = &self.model.tasks[task.0 as usize];
                let result = TaskStrategies {
                    task: name,
                    parameter: declared.params.first().map(|(_, k)| k.clone()),
                    source: Source::Model { answers },
                    strategies,
                };
                self.previous.insert(task, (inputs, result.clone()));
                result
            }
            Err(reason) => {
                self.note(&name, None, LogEvent::Fallback { reason: reason.clone() });
                rules::provide(self.model, task, &kinds, Source::Fallback { reason })
            }
        }
    }

    /// The stages a run asks, in order.
    fn stages(&self) -> Vec<Stage> {
        if self.config.one_shot {
            return vec![Stage::OneShot];
        }
        let a = self.config.ablation;
        [
            (Stage::Context, a.skip_context),
            (Stage::MetaPolicy, a.skip_meta_policy),
            (Stage::Guide, a.skip_guide),
        ]
        .into_iter()
        .filter(|(_, skip)| !skip)
        .map(|(stage, _)| stage)
        .chain([Stage::Sequences])
        .collect()
    }

    /// The messages `stage` sends for `task`, given the earlier stages'
    /// outputs: the system message (role, mission, team) and the stage's.
    pub fn messages(&self, stage: Stage, site: &Site, task: TaskId, inputs: &StageInputs) -> Vec<Message> {
        let kinds = prompt::relevant_kinds(self.model, task, site);
        let declared = &self.model.tasks[task.0 as usize];
        let features = prompt::features(self.model, &kinds);
        let news = prompt::news(&site.news);
        let text = prompt::render(
            prompt::template(stage),
            &[
                ("task", &prompt::task(self.model, declared)),
                ("features", &features),
                ("news", &news),
                ("standing_policy", &inputs.standing_policy),
                ("context", &inputs.context),
                ("meta_policy", &inputs.meta_policy),
                ("guide", &inputs.guide),
                ("parameter", &prompt::parameter_note(declared)),
                ("schema", SCHEMA.trim()),
            ],
        );
        vec![Message::new(Role::System, prompt::core(self.model)), Message::new(Role::User, text)]
    }

    fn standing_policy(&self, task: TaskId) -> String {
        self.policies.get(&task).cloned().unwrap_or_else(|| prompt::declared_policy(self.model, task))
    }

    /// Runs the stages; the accepted strategies, how many JSON answers it
    /// took, and the tuned policy (when stage II ran).
    fn run_model(
        &mut self,
        site: &Site,
        task: TaskId,
        kinds: &BTreeSet<&str>,
    ) -> Result<(Vec<Strategy>, u32, Option<String>), Failure> {
        let name = self.model.tasks[task.0 as usize].name.clone();
        let mut inputs =
            StageInputs { standing_policy: self.standing_policy(task), ..StageInputs::default() };
        if self.config.one_shot {
            let messages = self.messages(Stage::OneShot, site, task, &inputs);
            let (strategies, answers) = self.ask_json(Stage::OneShot, &name, task, kinds, messages)?;
            return Ok((strategies, answers, None));
        }
        let ablation = self.config.ablation;
        inputs.context = if ablation.skip_context {
            self.ablated(&name, Stage::Context);
            format!("{}\n\nNews:\n{}", prompt::features(self.model, kinds), prompt::news(&site.news))
        } else {
            let messages = self.messages(Stage::Context, site, task, &inputs);
            self.ask(Stage::Context, &name, &messages, 1, true)?
        };
        let tuned = if ablation.skip_meta_policy {
            self.ablated(&name, Stage::MetaPolicy);
            inputs.meta_policy = inputs.standing_policy.clone();
            None
        } else {
            let messages = self.messages(Stage::MetaPolicy, site, task, &inputs);
            inputs.meta_policy = self.ask(Stage::MetaPolicy, &name, &messages, 1, true)?;
            Some(inputs.meta_policy.clone())
        };
        inputs.guide = if ablation.skip_guide {
            self.ablated(&name, Stage::Guide);
            "(no guide: write the strategies from the meta policy)".into()
        } else {
            let messages = self.messages(Stage::Guide, site, task, &inputs);
            self.ask(Stage::Guide, &name, &messages, 1, true)?
        };
        let messages = self.messages(Stage::Sequences, site, task, &inputs);
        let (strategies, answers) = self.ask_json(Stage::Sequences, &name, task, kinds, messages)?;
        Ok((strategies, answers, tuned))
    }

    fn ablated(&mut self, task: &str, stage: Stage) {
        self.stats.stage(stage).skipped += 1;
        self.note(task, Some(stage), LogEvent::Ablated);
    }

    /// Asks until an answer parses and validates, sending each invalid one
    /// back with its errors; at most `max_answers` answers.
    fn ask_json(
        &mut self,
        stage: Stage,
        name: &str,
        task: TaskId,
        kinds: &BTreeSet<&str>,
        mut messages: Vec<Message>,
    ) -> Result<(Vec<Strategy>, u32), Failure> {
        let first = messages.clone();
        let declared = &self.model.tasks[task.0 as usize];
        for answer in 1..=self.config.max_answers.max(1) {
            // Only accepted answers are cached, so a cached one is valid.
            let text = self.ask(stage, name, &messages, answer, answer == 1)?;
            let checked = answer::parse(&text).map_err(|e| vec![e]).and_then(|parsed| {
                validate(&parsed, self.model, declared, kinds)
                    .map_err(|errors| errors.iter().map(ToString::to_string).collect())
            });
            match checked {
                Ok(strategies) => {
                    self.note(name, Some(stage), LogEvent::Accepted { answer, strategies: strategies.len() });
                    if self.config.cache {
                        self.cache.put(stage, &first, text);
                    }
                    return Ok((strategies, answer));
                }
                Err(errors) => {
                    let list = errors.iter().map(|e| format!("- {e}")).collect::<Vec<_>>().join("\n");
                    self.note(name, Some(stage), LogEvent::Invalid { answer, errors });
                    messages.push(Message::new(Role::Assistant, text));
                    messages
                        .push(Message::new(Role::User, prompt::render(prompt::REPAIR, &[("errors", &list)])));
                }
            }
        }
        Err(format!("no valid answer to `{stage}` in {} attempts", self.config.max_answers.max(1)))
    }

    /// One request, or its cached answer. Text stages are cached as soon as
    /// they are answered; JSON stages by `ask_json` once accepted.
    fn ask(
        &mut self,
        stage: Stage,
        name: &str,
        messages: &[Message],
        answer: u32,
        cached: bool,
    ) -> Result<String, Failure> {
        if self.config.cache
            && cached
            && let Some(hit) = self.cache.get(stage, messages)
        {
            let hit = hit.clone();
            self.stats.stage(stage).cache_hits += 1;
            self.note(name, Some(stage), LogEvent::CacheHit);
            return Ok(hit);
        }
        if let Some(budget) = self.config.budget
            && self.stats.queries() >= budget
        {
            let message = format!("the LLM budget of {budget} queries is spent");
            self.note(name, Some(stage), LogEvent::Failed { message: message.clone() });
            return Err(message);
        }
        let json = stage.answers_json();
        let request = Request {
            messages: messages.to_vec(),
            options: Options {
                model: self.config.model.clone(),
                temperature: self.config.temperature,
                max_tokens: None,
                json_mode: json,
                json_schema: json.then(|| SCHEMA.to_string()),
                timeout_ms: self.config.timeout_ms,
            },
        };
        let Some(provider) = self.provider.as_mut() else {
            return Err("no model is configured".into());
        };
        let started = Instant::now();
        let result = provider.complete(&request);
        let milliseconds = started.elapsed().as_secs_f64() * 1000.0;
        let completion = match result {
            Ok(Ok(completion)) => completion,
            Ok(Err(error)) => {
                let message = format!("the model's service refused: {error}");
                self.note(name, Some(stage), LogEvent::Failed { message: message.clone() });
                return Err(message);
            }
            Err(error) => {
                let message = error.to_string();
                self.note(name, Some(stage), LogEvent::Failed { message: message.clone() });
                return Err(message);
            }
        };
        self.stats.record_query(stage, completion.usage, milliseconds);
        self.note(
            name,
            Some(stage),
            LogEvent::Query {
                answer,
                prompt_tokens: completion.usage.prompt_tokens,
                completion_tokens: completion.usage.completion_tokens,
                milliseconds,
            },
        );
        if self.config.cache && !json {
            self.cache.put(stage, messages, completion.content.clone());
        }
        Ok(completion.content)
    }

    fn note(&mut self, task: &str, stage: Option<Stage>, event: LogEvent) {
        self.log.push(LogEntry { task: task.to_string(), stage, event });
    }
}
