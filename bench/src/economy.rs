//! Query economy of subtask generation: LLM queries over a scripted run of
//! events on each scenario mission, (a) querying every stage of every
//! active task at every event (the paper's baseline), (b) the same with the
//! cache and the unchanged-input skip, (c) only on the events whose policy
//! says `generate` (multi-rate), with the cache. The model is the scripted
//! one that answers with the declared strategies, so every answer is valid
//! and only the counting differs.
//!
//! `cargo run -p dexter-bench --bin bench-generate` (counts do not depend on
//! the build profile, and a debug build needs no release wasmtime)

use std::path::PathBuf;

use dexter_compiler::dag::TaskDag;
use dexter_compiler::model::{EventKind, Model, Module, TaskId};
use dexter_compiler::workspace::DiskFileSystem;
use dexter_runtime::generate::scripted::{Scripted, declared_answer};
use dexter_runtime::generate::{Config, Generator};
use dexter_runtime::ground;
use dexter_runtime::llm::Request;
use dexter_runtime::scene::{Site, SiteFeature};

enum Event {
    Found(&'static str, [f64; 2], &'static str),
    Delay,
    RobotFailure,
}

fn model(path: &str) -> Model {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let outcome = dexter_compiler::check_files(&DiskFileSystem, &[root.join(path)]);
    match outcome.models.into_iter().next() {
        Some((_, Some(model))) => model,
        _ => panic!("{path} does not check"),
    }
}

fn nominal(model: &Model) -> Vec<TaskId> {
    let mut ltl = dexter_compiler::ltl::Ltl::new();
    let Some(mission) = dexter_compiler::ltl::lower::lower_mission(model, &mut ltl) else {
        return Vec::new();
    };
    let Ok(posets) = dexter_compiler::poset::mission_posets(
        &mut ltl,
        &mission,
        &dexter_compiler::poset::Limits::default(),
    ) else {
        return Vec::new();
    };
    let dag = TaskDag::build(model, &ltl, &posets);
    dag.types
        .iter()
        .filter(|(_, n)| dag.graph[**n].nominal)
        .filter_map(|(name, _)| model.tasks.iter().position(|t| t.name == *name))
        .map(|i| TaskId(i as u32))
        .collect()
}

fn active(model: &Model, site: &Site, nominal: &[TaskId]) -> Vec<TaskId> {
    let mut tasks: Vec<TaskId> = ground::instances(model, site, nominal).iter().map(|i| i.task).collect();
    tasks.dedup();
    tasks
}

/// The event kind a step is, for the policy table.
fn kind(model: &Model, site: &Site, nominal: &[TaskId], event: &Event) -> EventKind {
    match event {
        Event::Delay => EventKind::SubtaskDelay,
        Event::RobotFailure => EventKind::RobotFailure,
        Event::Found(kind, ..) => {
            let before = active(model, site, nominal);
            let new_kind = !site.kinds().contains(kind);
            let mut after = site.clone();
            after.features.push(feature(kind, [0.0, 0.0], "{}", 0));
            let more_tasks = active(model, &after, nominal).len() > before.len();
            match (new_kind, more_tasks) {
                (true, true) => EventKind::NewTaskType,
                (true, false) => EventKind::NewFeatureType,
                (false, true) => EventKind::NewTaskInstance,
                (false, false) => EventKind::NewFeatureInstance,
            }
        }
    }
}

fn feature(kind: &str, position: [f64; 2], attributes: &str, n: usize) -> SiteFeature {
    SiteFeature {
        id: format!("{kind}_{n}"),
        kind: kind.into(),
        position,
        attributes: serde_json::from_str(attributes).unwrap_or_default(),
        known: false,
    }
}

fn run(name: &str, path: &str, events: &[Event]) {
    let model = model(path);
    let nominal = nominal(&model);
    let script = |request: &Request| declared_answer(&model, request);
    let mut every = Generator::with_provider(
        &model,
        Box::new(Scripted::new(script)),
        Config { cache: false, ..Config::default() },
    );
    let mut cached = Generator::with_provider(&model, Box::new(Scripted::new(script)), Config::default());
    let mut policy = Generator::with_provider(&model, Box::new(Scripted::new(script)), Config::default());
    let mut site = Site::initial(&model);
    let start = active(&model, &site, &nominal);
    every.generate(&site, &start);
    cached.generate(&site, &start);
    policy.generate(&site, &start);
    let mut triggered = 0;
    for (n, event) in events.iter().enumerate() {
        let kind = kind(&model, &site, &nominal, event);
        if let Event::Found(k, position, attributes) = event {
            site.features.push(feature(k, *position, attributes, n));
        }
        let tasks = active(&model, &site, &nominal);
        every.generate(&site, &tasks);
        cached.generate(&site, &tasks);
        let modules =
            model.policy.events.iter().find(|(e, _)| *e == kind).map(|(_, m)| m.clone()).unwrap_or_default();
        if modules.contains(&Module::Generate) {
            triggered += 1;
            policy.generate(&site, &tasks);
        }
    }
    let (a, b, c) = (every.stats().queries(), cached.stats().queries(), policy.stats().queries());
    let saving = |x: u32| if a == 0 { 0.0 } else { 100.0 * (1.0 - f64::from(x) / f64::from(a)) };
    let tokens = |g: &Generator| -> u64 {
        g.stats().stages.values().map(|s| s.prompt_tokens + s.completion_tokens).sum()
    };
    println!(
        "{name:<22} events {:>2} (generate on {triggered:>2})  every event {a:>4} queries {:>8} tokens | cache {b:>4} ({:>5.1}% fewer) | policy + cache {c:>4} ({:>5.1}% fewer) {:>8} tokens",
        events.len(),
        tokens(&every),
        saving(b),
        saving(c),
        tokens(&policy)
    );
}

fn main() {
    use Event::*;
    run(
        "industrial_emergency",
        "missions/industrial_emergency.dx",
        &[
            Found("fire", [14.0, 22.0], r#"{"size": "large", "spread": 0.1}"#),
            Found("fire", [30.0, 44.0], r#"{"size": "small", "spread": 0.05}"#),
            Found("victim", [12.0, 26.0], r#"{"severity": "severe", "trapped": false}"#),
            Delay,
            Found("victim", [33.0, 48.0], r#"{"severity": "mild", "trapped": false}"#),
            Found("fire", [20.0, 10.0], r#"{"size": "small", "spread": 0.1}"#),
            RobotFailure,
            Found("gas_leak", [26.0, 18.0], r#"{"rate": "low", "concentration": 400}"#),
            Found("sand_heap", [18.0, 34.0], "{}"),
            Found("fire", [8.0, 50.0], r#"{"size": "large", "spread": 0.1}"#),
            Found("victim", [25.0, 30.0], r#"{"severity": "mild", "trapped": true}"#),
            Delay,
            Found("fire", [35.0, 30.0], r#"{"size": "small", "spread": 0.05}"#),
            RobotFailure,
            Found("victim", [5.0, 10.0], r#"{"severity": "severe", "trapped": false}"#),
        ],
    );
    run(
        "arctic_protection",
        "missions/arctic_protection.dx",
        &[
            Found("biohazard_zone", [30.0, 30.0], r#"{"level": "high", "radius": 12}"#),
            Found("biohazard_zone", [12.0, 34.0], r#"{"level": "low", "radius": 5}"#),
            Found("animal", [28.0, 26.0], r#"{"species": "seal", "injured": true}"#),
            Delay,
            Found("algae", [36.0, 20.0], r#"{"density": "dense"}"#),
            Found("thin_ice", [20.0, 14.0], r#"{"thickness": 0.2}"#),
            Found("animal", [10.0, 10.0], r#"{"species": "walrus", "injured": true}"#),
            RobotFailure,
            Found("absorbent_cache", [40.0, 5.0], "{}"),
            Found("biohazard_zone", [20.0, 40.0], r#"{"level": "low", "radius": 3}"#),
            Found("algae", [5.0, 30.0], r#"{"density": "dense"}"#),
            Delay,
            Found("thin_ice", [30.0, 10.0], r#"{"thickness": 0.1}"#),
        ],
    );
}
