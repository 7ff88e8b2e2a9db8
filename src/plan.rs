//! `dexterc plan`: comprehension (the task DAG), subtask generation (the
//! layered DAG, from the declared strategies or a model) and scheduling for
//! one scene, printing the layered DAG or the plan. The generation log goes
//! to stderr.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use clap::ValueEnum;
use dexter_compiler::model::{Model, TaskId};
use dexter_compiler::source::SourceMap;
use dexter_runtime::generate::{Ablation, Config, Generator, LayeredDag, LogEvent, Source};
use dexter_runtime::ground::{self, TaskInstance};
use dexter_runtime::llm::LlmProvider;
use dexter_runtime::llm::cassette::Replay;
use dexter_runtime::scene::{Scene, Site};
use dexter_runtime::schedule::{Options, Problem, SolutionFile, solve};

#[derive(Clone, Copy, ValueEnum)]
pub enum PlanEmit {
    /// Each task's strategies, as subtask DAGs.
    LayeredDag,
    /// Each robot's timed sequence of subtasks.
    Plan,
    /// Each robot's local plan as a BehaviorTree.CPP v4 tree, one XML document.
    Bt,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SkipStage {
    Context,
    MetaPolicy,
    Guide,
}

/// What `dexterc plan` was asked.
pub struct PlanArgs<'a> {
    pub scene: Option<&'a Path>,
    pub llm: &'a str,
    pub emit: PlanEmit,
    pub format: crate::OutputFormat,
    pub time_limit: f64,
    pub seed: u64,
    pub one_shot: bool,
    pub skip: &'a [SkipStage],
    pub max_answers: u32,
    pub log: bool,
}

/// Where completions come from, as `--llm` names it.
pub enum LlmChoice {
    Rules,
    /// A stand-in model in process that answers every stage with the
    /// mission's declared strategies: queries counted, no network.
    Declared,
    Replay(PathBuf),
    Plugin(PathBuf),
}

impl LlmChoice {
    pub fn parse(text: &str) -> Result<LlmChoice, String> {
        /// The shipped plugins that are LLM providers.
        fn llm_plugins() -> impl Iterator<Item = &'static str> {
            dexter_plugins::ALL
                .into_iter()
                .filter(|p| p.manifest.contains("\"llm-provider\""))
                .map(|p| p.name)
        }
        if text == "rules" {
            Ok(LlmChoice::Rules)
        } else if text == "declared" {
            Ok(LlmChoice::Declared)
        } else if let Some(path) = text.strip_prefix("replay:") {
            Ok(LlmChoice::Replay(path.into()))
        } else if text.ends_with(".wasm") || llm_plugins().any(|name| name == text) {
            Ok(LlmChoice::Plugin(text.into()))
        } else {
            Err(format!(
                "--llm `{text}`: expected `rules`, `declared`, `replay:CASSETTE.json`, a plugin `FILE.wasm` or a shipped plugin ({})",
                llm_plugins().collect::<Vec<_>>().join(", ")
            ))
        }
    }

    /// The provider, or `None` for the rules provider. `declared` plays the
    /// mission's strategies, so it needs the mission.
    pub fn open<'a>(&self, model: Option<&'a Model>) -> Result<Option<Box<dyn LlmProvider + 'a>>, String> {
        match self {
            LlmChoice::Rules => Ok(None),
            LlmChoice::Declared => match model {
                Some(model) => Ok(Some(Box::new(dexter_runtime::generate::scripted::Scripted::new(
                    move |request: &dexter_runtime::llm::Request| {
                        dexter_runtime::generate::scripted::declared_answer(model, request)
                    },
                )))),
                None => {
                    Err("`--llm declared` answers with a mission's declared strategies; there is none here"
                        .into())
                }
            },
            LlmChoice::Replay(path) => Ok(Some(Box::new(Replay::open(path).map_err(|e| e.to_string())?))),
            LlmChoice::Plugin(path) => crate::plugin::llm_provider(path).map(Some),
        }
    }
}

fn read_site(model: &Model, scene: Option<&Path>) -> Result<Site, String> {
    let Some(path) = scene else { return Ok(Site::initial(model)) };
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
    let scene = Scene::parse(&text).map_err(|e| format!("`{}`: {e}", path.display()))?;
    scene.check(model).map_err(|errors| {
        let mut message = format!("`{}` does not fit the mission:", path.display());
        for error in errors {
            let _ = write!(message, "\n  {error}");
        }
        message
    })
}

/// Exit codes: 0 printed, 1 errors in the mission (diagnostics) or no plan
/// exists, 2 unreadable or invalid input (scene, cassette, plugin, options).
pub fn plan(model: &Model, sources: &SourceMap, args: &PlanArgs) -> ExitCode {
    match run(model, sources, args) {
        Ok(text) => {
            let mut stdout = std::io::stdout().lock();
            if write!(stdout, "{text}").is_err() || (!text.ends_with('\n') && writeln!(stdout).is_err()) {
                return ExitCode::from(2);
            }
            ExitCode::SUCCESS
        }
        Err((code, message)) => {
            eprintln!("error: {message}");
            ExitCode::from(code)
        }
    }
}

fn run(model: &Model, sources: &SourceMap, args: &PlanArgs) -> Result<String, (u8, String)> {
    use crate::OutputFormat as F;
    if matches!(args.emit, PlanEmit::Plan) && matches!(args.format, F::Dot | F::Mermaid) {
        return Err((2, "`--emit plan` prints as text or json".into()));
    }
    if matches!(args.emit, PlanEmit::Bt) && !matches!(args.format, F::Text) {
        return Err((2, "`--emit bt` prints XML; leave out --format".into()));
    }
    if !args.time_limit.is_finite() || args.time_limit < 0.0 {
        return Err((2, "--time-limit must be a non-negative number of seconds".into()));
    }
    let choice = LlmChoice::parse(args.llm).map_err(|e| (2, e))?;
    let site = read_site(model, args.scene).map_err(|e| (2, e))?;
    let dag = crate::compile::task_dag(model, sources).map_err(|e| (1, e))?;
    let nominal: Vec<TaskId> = dag
        .types
        .iter()
        .filter(|(_, n)| dag.graph[**n].nominal)
        .filter_map(|(name, _)| model.tasks.iter().position(|t| t.name == *name))
        .map(|i| TaskId(i as u32))
        .collect();
    let instances = ground::instances(model, &site, &nominal);
    if instances.is_empty() {
        return Err((
            1,
            "the mission asks for no task in this scene: it has no nominal task, and no rule's \
             observations are in the scene (give one with --scene)"
                .into(),
        ));
    }
    let mut tasks: Vec<TaskId> = instances.iter().map(|i| i.task).collect();
    tasks.dedup();
    let provider = choice.open(Some(model)).map_err(|e| (2, e))?;
    let mut generator = match provider {
        None => Generator::rules(model),
        Some(provider) => {
            let config = Config {
                ablation: Ablation {
                    skip_context: args.skip.contains(&SkipStage::Context),
                    skip_meta_policy: args.skip.contains(&SkipStage::MetaPolicy),
                    skip_guide: args.skip.contains(&SkipStage::Guide),
                },
                one_shot: args.one_shot,
                max_answers: args.max_answers,
                budget: model.policy.llm_budget,
                ..Config::default()
            };
            Generator::with_provider(model, provider, config)
        }
    };
    let generated = generator.generate(&site, &tasks);
    for entry in generator.log() {
        // Fallbacks are always worth a line; the rest on request.
        if args.log || matches!(entry.event, LogEvent::Fallback { .. }) {
            eprintln!("generate: {entry}");
        }
    }
    if args.log && generator.stats().queries() > 0 {
        eprint!("{}", generator.stats().to_text());
    }
    let relations = ground::relations(&dag);
    if let PlanEmit::LayeredDag = args.emit {
        let layered = LayeredDag::build(&generated, &relations);
        return Ok(match args.format {
            F::Text => layered.to_text(),
            F::Json => pretty(&layered.to_json())?,
            F::Dot => layered.to_dot(),
            F::Mermaid => layered.to_mermaid(),
        });
    }
    let grounding = ground::ground(model, &site, &generated, &instances, &relations);
    for (instance, why) in &grounding.unplanned {
        eprintln!("warning: `{}` is left out of the plan: {why}", instance.name);
    }
    if grounding.instance.tasks.is_empty() {
        return Err((1, "no task of this scene can be planned".into()));
    }
    let problem = Problem::new(grounding.instance.clone()).map_err(|e| (1, format!("no plan: {e}")))?;
    let options = Options {
        time_limit: Duration::from_secs_f64(args.time_limit),
        seed: args.seed,
        ..Options::default()
    };
    let outcome = solve(&problem, &options, |_| {}).map_err(|e| (1, format!("no plan: {e}")))?;
    let solution = outcome.solution_file(&problem);
    eprintln!(
        "plan: {} task instances, makespan {:.3} s, bound {:.3} s, gap {:.2}%, {:?}",
        grounding.tasks.len(),
        outcome.plan.makespan,
        outcome.bound,
        outcome.gap() * 100.0,
        outcome.status
    );
    if let PlanEmit::Bt = args.emit {
        let title = format!(
            "dexter plan: {} task instances, makespan {:.3} s",
            grounding.tasks.len(),
            outcome.plan.makespan
        );
        return Ok(dexter_runtime::schedule::behavior_tree::to_xml(&problem, &outcome.plan, &title));
    }
    match args.format {
        F::Json => pretty(&serde_json::json!({
            "version": 1,
            "instance": grounding.instance,
            "solution": solution,
            "unplanned": grounding.unplanned.iter().map(|(i, why)| serde_json::json!({"task": i.name, "reason": why})).collect::<Vec<_>>(),
        })),
        _ => Ok(plan_text(&grounding.tasks, &problem, &solution, &generated_sources(&generated))),
    }
}

fn pretty(value: &serde_json::Value) -> Result<String, (u8, String)> {
    serde_json::to_string_pretty(value).map_err(|e| (2, format!("cannot encode the output: {e}")))
}

fn generated_sources(generated: &[dexter_runtime::generate::TaskStrategies]) -> BTreeMap<String, &Source> {
    generated.iter().map(|g| (g.task.clone(), &g.source)).collect()
}

fn plan_text(
    tasks: &[TaskInstance],
    problem: &Problem,
    solution: &SolutionFile,
    sources: &BTreeMap<String, &Source>,
) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "makespan {:.3} s (bound {:.3} s, {})",
        solution.makespan.unwrap_or(0.0),
        solution.bound.unwrap_or(0.0),
        solution.status.as_deref().unwrap_or("-")
    );
    out.push_str("\nstrategies:\n");
    for (t, (task, chosen)) in problem.instance.tasks.iter().zip(&solution.strategies).enumerate() {
        let name = tasks.get(t).map(|i| i.name.as_str()).unwrap_or(&task.id);
        let kind = name.split('(').next().unwrap_or(name);
        let source = match sources.get(kind) {
            Some(Source::Model { .. }) => "model",
            Some(Source::Fallback { .. }) => "declared, model failed",
            _ => "declared",
        };
        let strategy = task.strategies.get(*chosen).map(|s| s.id.as_str()).unwrap_or("?");
        let _ = writeln!(out, "  {name}: {strategy} ({source})");
    }
    out.push_str("\nrobots:\n");
    for robot in &solution.robots {
        let _ = writeln!(out, "  {}:", robot.robot_id.as_deref().unwrap_or("?"));
        if robot.schedule.is_empty() {
            out.push_str("    (idle)\n");
        }
        for entry in &robot.schedule {
            let subtask = problem.subtasks.iter().find(|s| s.id == entry.subtask);
            let (skill, at) = match subtask {
                Some(s) => (
                    problem.skills[s.skill].as_str(),
                    format!(" at ({:.1}, {:.1})", s.location[0], s.location[1]),
                ),
                None => ("", String::new()),
            };
            let _ = writeln!(
                out,
                "    {:>8.2} - {:>8.2}  {skill}{at}  {}",
                entry.start, entry.end, entry.subtask
            );
        }
    }
    out
}
