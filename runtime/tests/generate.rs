//! Subtask generation on the two scenario missions, replayed from the
//! cassettes in `tests/cassettes/`: valid layered DAGs from the four
//! stages; a malformed answer, a hallucinated skill, a dependency cycle and
//! a wrong robot type each caught, sent back and repaired on the second
//! answer; a model that keeps failing ends on the rules provider; the rules
//! provider gives exactly the declared strategies.
//!
//! The cassettes were recorded from scripted answers (written out below):
//! `DEXTER_RECORD=1 cargo test -p dexter-runtime --test generate` records
//! them again, which a change to a prompt template requires. Without it the
//! tests only replay, and a request the cassette lacks fails the provider,
//! which the tests see as a fallback.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use dexter_compiler::model::{Model, TaskId};
use dexter_compiler::workspace::DiskFileSystem;
use dexter_runtime::generate::answer::{self, Answer};
use dexter_runtime::generate::layered::LayeredDag;
use dexter_runtime::generate::scripted::{self, Scripted};
use dexter_runtime::generate::session::StageInputs;
use dexter_runtime::generate::{Config, Generator, LogEvent, Source, Stage, Target, TaskStrategies, rules};
use dexter_runtime::llm::cassette::{Recorder, Replay};
use dexter_runtime::llm::{LlmError, LlmProvider, Request};
use dexter_runtime::scene::{Scene, Site};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn model(mission: &str) -> Model {
    let path = root().join("missions").join(mission);
    let outcome = dexter_compiler::check_files(&DiskFileSystem, &[path]);
    match outcome.models.into_iter().next() {
        Some((_, Some(model))) => model,
        _ => panic!("{mission} does not check: {:?}", outcome.diagnostics),
    }
}

fn site(model: &Model, scene: &str) -> Site {
    let text = std::fs::read_to_string(root().join("missions/scenes").join(scene)).unwrap();
    Scene::parse(&text).unwrap().check(model).unwrap()
}

fn task(model: &Model, name: &str) -> TaskId {
    TaskId(model.tasks.iter().position(|t| t.name == name).unwrap() as u32)
}

/// The cassette `name`: recorded from `script` with `DEXTER_RECORD=1`,
/// replayed otherwise.
fn provider<'a>(
    name: &str,
    script: impl FnMut(&Request) -> Result<String, LlmError> + 'a,
) -> Box<dyn LlmProvider + 'a> {
    let path = root().join("runtime/tests/cassettes").join(format!("{name}.json"));
    if std::env::var_os("DEXTER_RECORD").is_some_and(|v| v == "1") {
        Box::new(Recorder::new(Scripted::new(script), path))
    } else {
        Box::new(Replay::open(&path).unwrap_or_else(|e| panic!("{e}; record with DEXTER_RECORD=1")))
    }
}

/// A scripted model that knows the declared strategies and, for
/// `extinguish`, proposes one more of its own: two suppression drones
/// filling and spraying together (no mission declares it, so it can only
/// come from the model).
fn good_model(model: &Model) -> impl FnMut(&Request) -> Result<String, LlmError> + '_ {
    move |request| {
        let mut text = scripted::declared_answer(model, request)?;
        if request.options.json_mode
            && let Some((task, _)) = scripted::task_and_kinds(model, request)
            && model.tasks[task.0 as usize].name == "extinguish"
        {
            let mut answer: Answer = serde_json::from_str(&text).unwrap();
            answer.strategies.push(pair_of_drones());
            text = serde_json::to_string(&answer).unwrap();
        }
        Ok(text)
    }
}

fn pair_of_drones() -> answer::AnswerStrategy {
    let text = r#"{"description": "two suppression drones fill and spray together", "subtasks": [
        {"id": "fill_1", "robot_type": "suppression_uav", "skill": "refill_water", "target": "water_reservoir", "same_robot_as": null, "dependencies": []},
        {"id": "fill_2", "robot_type": "suppression_uav", "skill": "refill_water", "target": "water_reservoir", "same_robot_as": null, "dependencies": []},
        {"id": "spray_1", "robot_type": "suppression_uav", "skill": "spray_water", "target": "fire", "same_robot_as": "fill_1", "dependencies": ["fill_1"]},
        {"id": "spray_2", "robot_type": "suppression_uav", "skill": "spray_water", "target": "fire", "same_robot_as": "fill_2", "dependencies": ["fill_2"]}]}"#;
    serde_json::from_str(text).unwrap()
}

/// The tasks the scene's features call for: every task whose parameter
/// kind is present, and every parameterless one.
fn scene_tasks(model: &Model, site: &Site) -> Vec<TaskId> {
    let kinds = site.kinds();
    (0..model.tasks.len())
        .filter(|&i| model.tasks[i].params.first().is_none_or(|(_, k)| kinds.contains(k.as_str())))
        .map(|i| TaskId(i as u32))
        .collect()
}

fn answers_of(result: &TaskStrategies) -> u32 {
    match result.source {
        Source::Model { answers } => answers,
        ref other => panic!("{}: not from the model: {other:?}", result.task),
    }
}

#[test]
fn four_stages_give_valid_layered_dags_for_both_scenarios() {
    for (mission, scene, cassette) in [
        ("industrial_emergency.dx", "industrial_first_fires.json", "industrial_four_stages"),
        ("arctic_protection.dx", "arctic_first_zones.json", "arctic_four_stages"),
    ] {
        let model = model(mission);
        let site = site(&model, scene);
        let tasks = scene_tasks(&model, &site);
        let mut generator =
            Generator::with_provider(&model, provider(cassette, good_model(&model)), Config::default());
        let generated = generator.generate(&site, &tasks);
        let kinds = site.kinds();
        for (result, &task) in generated.iter().zip(&tasks) {
            assert_eq!(answers_of(result), 1, "{}", result.task);
            let declared = rules::strategies(&model, task, &kinds);
            if result.task == "extinguish" {
                assert_eq!(result.strategies.len(), declared.len() + 1);
                assert_eq!(
                    result.strategies.last().unwrap().description,
                    "two suppression drones fill and spray together"
                );
            } else {
                assert_eq!(result.strategies, declared, "{}", result.task);
            }
        }
        // Four queries per task, one per stage, nothing from the cache.
        let stats = generator.stats();
        for stage in [Stage::Context, Stage::MetaPolicy, Stage::Guide, Stage::Sequences] {
            assert_eq!(stats.stages[&stage].queries as usize, tasks.len(), "{mission} {stage}");
        }
        assert!(stats.stages[&Stage::Sequences].prompt_tokens > 0);
        let layered = LayeredDag::build(&generated, &[]);
        insta::assert_snapshot!(format!("{cassette}_text"), layered.to_text());
        if cassette == "industrial_four_stages" {
            insta::assert_snapshot!("industrial_four_stages_mermaid", layered.to_mermaid());
            insta::assert_snapshot!("industrial_four_stages_dot", layered.to_dot());
            insta::assert_json_snapshot!("industrial_four_stages_json", layered.to_json());
        }
    }
}

/// One repair: the first stage IV answer is `bad` (of the declared
/// answer), the second the declared one. Checks that the errors went
/// back to the model, and returns those the first answer was rejected with.
fn repaired(
    mission: &str,
    scene: &str,
    task_name: &str,
    cassette: &str,
    bad: impl Fn(&str) -> String,
) -> Vec<String> {
    let model = model(mission);
    let site = site(&model, scene);
    let task = task(&model, task_name);
    let mut sent = Vec::new();
    let script = |request: &Request| {
        let good = scripted::declared_answer(&model, request)?;
        // The first JSON request has the system and the stage message only.
        if request.options.json_mode && request.messages.len() == 2 { Ok(bad(&good)) } else { Ok(good) }
    };
    let recording = provider(cassette, script);
    // Keep the requests the generator sends, to see what went back.
    struct Spy<'a, P> {
        inner: P,
        sent: &'a mut Vec<Request>,
    }
    impl<P: LlmProvider> LlmProvider for Spy<'_, P> {
        fn info(&mut self) -> Result<dexter_runtime::llm::ProviderInfo, dexter_runtime::llm::ProviderError> {
            self.inner.info()
        }
        fn complete(
            &mut self,
            request: &Request,
        ) -> Result<Result<dexter_runtime::llm::Completion, LlmError>, dexter_runtime::llm::ProviderError>
        {
            self.sent.push(request.clone());
            self.inner.complete(request)
        }
    }
    let result;
    let log;
    {
        let spy = Spy { inner: recording, sent: &mut sent };
        let mut generator = Generator::with_provider(&model, Box::new(spy), Config::default());
        result = generator.generate_task(&site, task);
        log = generator.log().to_vec();
    }
    let errors = log
        .iter()
        .find_map(|e| match &e.event {
            LogEvent::Invalid { answer: 1, errors } => Some(errors.clone()),
            _ => None,
        })
        .unwrap_or_else(|| panic!("the first answer was not rejected: {log:#?}"));
    assert!(
        log.iter().any(|e| matches!(e.event, LogEvent::Accepted { answer: 2, .. })),
        "not repaired on the second answer: {log:#?}"
    );
    assert_eq!(answers_of(&result), 2);
    let declared = rules::strategies(&model, task, &site.kinds());
    assert_eq!(result.strategies, declared);
    sent_back(&sent, &errors);
    errors
}

/// The errors went back to the model in the repair request.
fn sent_back(sent: &[Request], errors: &[String]) {
    let repair = sent.iter().find(|r| r.messages.len() == 4).expect("a repair request");
    let last = &repair.messages[3].content;
    for error in errors {
        assert!(last.contains(error.as_str()), "{error} not in {last}");
    }
}

fn edit(good: &str, f: impl FnOnce(&mut Answer)) -> String {
    let mut answer: Answer = serde_json::from_str(good).unwrap();
    f(&mut answer);
    serde_json::to_string(&answer).unwrap()
}

#[test]
fn a_malformed_answer_is_sent_back_and_repaired() {
    let errors = repaired(
        "industrial_emergency.dx",
        "industrial_first_fires.json",
        "extinguish",
        "industrial_repair_malformed",
        |good| good[..good.len() / 2].to_string(),
    );
    assert_eq!(errors.len(), 1);
    assert!(errors[0].starts_with("the answer is not JSON of the requested form"), "{errors:?}");
}

#[test]
fn a_hallucinated_skill_is_sent_back_and_repaired() {
    let errors = repaired(
        "industrial_emergency.dx",
        "industrial_first_fires.json",
        "rescue",
        "industrial_repair_skill",
        |good| edit(good, |a| a.strategies[0].subtasks[0].skill = "teleport_victim".into()),
    );
    assert_eq!(
        errors,
        ["strategy 1, subtask `lift`: unknown skill `teleport_victim`; no robot of the fleet has it"]
    );
}

#[test]
fn a_dependency_cycle_is_sent_back_and_repaired() {
    let errors = repaired(
        "arctic_protection.dx",
        "arctic_first_zones.json",
        "decontaminate",
        "arctic_repair_cycle",
        |good| {
            edit(good, |a| {
                let subtasks = &mut a.strategies[0].subtasks;
                // The last subtask depends on the first (through the
                // others): making the first wait for the last closes a cycle.
                let last = subtasks.last().unwrap().id.clone();
                subtasks[0].dependencies.push(last);
            })
        },
    );
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].starts_with("strategy 1: the dependencies form a cycle: "), "{errors:?}");
}

#[test]
fn a_wrong_robot_type_is_sent_back_and_repaired() {
    let errors = repaired(
        "arctic_protection.dx",
        "arctic_first_zones.json",
        "explore",
        "arctic_repair_robot_type",
        |good| edit(good, |a| a.strategies[0].subtasks[0].robot_type = "heavy_ugv".into()),
    );
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(
        errors[0].contains("robot type `heavy_ugv` cannot do `survey`; the types that can are"),
        "{errors:?}"
    );
}

#[test]
fn a_model_that_keeps_failing_ends_on_the_rules_provider() {
    let model = model("industrial_emergency.dx");
    let site = site(&model, "industrial_first_fires.json");
    let extinguish = task(&model, "extinguish");
    let script = |request: &Request| {
        let good = scripted::declared_answer(&model, request)?;
        // Every JSON answer names a robot type the fleet lacks.
        Ok(if request.options.json_mode {
            edit(&good, |a| a.strategies[0].subtasks[0].robot_type = "fire_truck".into())
        } else {
            good
        })
    };
    let mut generator =
        Generator::with_provider(&model, provider("industrial_keeps_failing", script), Config::default());
    let result = generator.generate_task(&site, extinguish);
    assert!(
        matches!(&result.source, Source::Fallback { reason } if reason.contains("3 attempts")),
        "{:?}",
        result.source
    );
    assert_eq!(result.strategies, rules::strategies(&model, extinguish, &site.kinds()));
    let rejected = generator.log().iter().filter(|e| matches!(e.event, LogEvent::Invalid { .. })).count();
    assert_eq!(rejected, 3);
    assert_eq!(generator.stats().stages[&Stage::Sequences].queries, 3);
}

/// A provider that fails outright (a service error, a cassette without the
/// request) is a fallback too, logged with the reason.
#[test]
fn provider_failures_fall_back_with_the_reason_logged() {
    let model = model("industrial_emergency.dx");
    let site = Site::initial(&model);
    let explore = task(&model, "explore");
    let refusing = Scripted::new(|_: &Request| Err(LlmError::RateLimited(500)));
    let mut generator = Generator::with_provider(&model, Box::new(refusing), Config::default());
    let result = generator.generate_task(&site, explore);
    assert!(
        matches!(&result.source, Source::Fallback { reason } if reason.contains("rate limited")),
        "{:?}",
        result.source
    );
    let empty = Replay::new("empty", dexter_runtime::llm::cassette::Cassette::default());
    let mut generator = Generator::with_provider(&model, Box::new(empty), Config::default());
    let result = generator.generate_task(&site, explore);
    assert!(
        matches!(&result.source, Source::Fallback { reason } if reason.contains("no answer")),
        "{:?}",
        result.source
    );
    assert_eq!(result.strategies.len(), 2);
}

/// Declared strategies counted from the file's text, apart from the compiler.
fn strategy_blocks(mission: &str) -> usize {
    let text = std::fs::read_to_string(root().join("missions").join(mission)).unwrap();
    text.lines().filter(|l| l.starts_with("strategy ")).count()
}

#[test]
fn the_rules_provider_gives_the_declared_strategies_the_scene_allows() {
    let model = model("industrial_emergency.dx");
    let initial = Site::initial(&model);
    let extinguish = task(&model, "extinguish");
    let descriptions = |site: &Site| -> Vec<String> {
        let mut generator = Generator::rules(&model);
        let result = generator.generate_task(site, extinguish);
        assert_eq!(result.source, Source::Rules);
        result.strategies.iter().map(|s| s.description.clone()).collect()
    };
    // No sand heap known: the sand strategy is left out.
    assert_eq!(
        descriptions(&initial),
        [
            "one suppression drone: fill, then spray",
            "portable extinguisher from the depot",
            "drone and firefighting UGV both spray water",
            "foam, water and extinguisher together"
        ]
    );
    let sand = site(&model, "industrial_sand_found.json");
    assert_eq!(descriptions(&sand)[2], "smother with sand");
    let first = &rules::strategies(&model, extinguish, &initial.kinds())[0];
    assert_eq!(first.subtasks[0].robot_type, "suppression_uav");
    assert_eq!(first.subtasks[0].target, Target::Feature("water_reservoir".into()));
    assert_eq!((first.subtasks[1].same_robot_as, &first.subtasks[1].after[..]), (Some(0), &[0][..]));
    assert_eq!(first.subtasks[1].target, Target::Instance);

    // With every feature kind present, every declared strategy of both
    // missions comes out, and none twice.
    for mission in ["industrial_emergency.dx", "arctic_protection.dx"] {
        let model = self::model(mission);
        let mut everything = Site::initial(&model);
        for feature in &model.features {
            everything.features.push(dexter_runtime::scene::SiteFeature {
                id: format!("{}_x", feature.name),
                kind: feature.name.clone(),
                position: [1.0, 1.0],
                attributes: Default::default(),
                known: false,
            });
        }
        let kinds: BTreeSet<&str> = everything.kinds();
        let total: usize =
            (0..model.tasks.len()).map(|t| rules::strategies(&model, TaskId(t as u32), &kinds).len()).sum();
        assert_eq!(total, strategy_blocks(mission), "{mission}");
    }
}

#[test]
fn unchanged_inputs_skip_every_stage_and_a_new_kind_asks_again() {
    let model = model("industrial_emergency.dx");
    let mut site = site(&model, "industrial_first_fires.json");
    let extinguish = task(&model, "extinguish");
    let script = |request: &Request| scripted::declared_answer(&model, request);
    let mut generator = Generator::with_provider(&model, Box::new(Scripted::new(script)), Config::default());
    let first = generator.generate_task(&site, extinguish);
    assert_eq!(generator.stats().queries(), 4);
    // Another fire: an instance of a kind already known changes nothing.
    let mut fire = site.features.iter().find(|f| f.kind == "fire").unwrap().clone();
    fire.id = "fire_z".into();
    site.features.push(fire);
    assert_eq!(generator.generate_task(&site, extinguish), first);
    assert_eq!(generator.stats().queries(), 4);
    assert_eq!(generator.stats().stages[&Stage::Context].skipped, 1);
    // A new kind that no subtask of this task could go to (another task's
    // hazard) changes none of its prompts either.
    let mut spill = site.features.iter().find(|f| f.kind == "fire").unwrap().clone();
    (spill.id, spill.kind) = ("spill_z".into(), "chemical_spill".into());
    site.features.push(spill);
    assert_eq!(generator.generate_task(&site, extinguish), first);
    assert_eq!(generator.stats().queries(), 4);
    // Sand found: a new kind, so every stage is asked again (stage II's
    // standing policy is now the tuned one).
    let sand = dexter_runtime::scene::SiteFeature {
        id: "sand_z".into(),
        kind: "sand_heap".into(),
        position: [5.0, 5.0],
        attributes: Default::default(),
        known: false,
    };
    site.features.push(sand);
    let later = generator.generate_task(&site, extinguish);
    assert_eq!(generator.stats().queries(), 8);
    assert_eq!(later.strategies.len(), first.strategies.len() + 1);
    // Without the cache, the same three calls ask twelve times.
    let mut uncached = Generator::with_provider(
        &model,
        Box::new(Scripted::new(script)),
        Config { cache: false, ..Config::default() },
    );
    for _ in 0..3 {
        uncached.generate_task(&site, extinguish);
    }
    assert_eq!(uncached.stats().queries(), 12);
}

#[test]
fn ablations_and_one_shot_ask_only_their_stages() {
    let model = model("industrial_emergency.dx");
    let site = site(&model, "industrial_first_fires.json");
    let rescue = task(&model, "rescue");
    let script = |request: &Request| scripted::declared_answer(&model, request);
    let config = Config {
        ablation: dexter_runtime::generate::Ablation {
            skip_context: true,
            skip_meta_policy: true,
            skip_guide: false,
        },
        ..Config::default()
    };
    let mut ablated = Generator::with_provider(&model, Box::new(Scripted::new(script)), config);
    assert_eq!(answers_of(&ablated.generate_task(&site, rescue)), 1);
    let stats = ablated.stats();
    assert_eq!(stats.queries(), 2);
    assert_eq!((stats.stages[&Stage::Context].skipped, stats.stages[&Stage::MetaPolicy].skipped), (1, 1));
    let mut one_shot = Generator::with_provider(
        &model,
        Box::new(Scripted::new(script)),
        Config { one_shot: true, ..Config::default() },
    );
    let result = one_shot.generate_task(&site, rescue);
    assert_eq!(answers_of(&result), 1);
    assert_eq!(one_shot.stats().queries(), 1);
    assert_eq!(one_shot.stats().stages[&Stage::OneShot].queries, 1);
}

#[test]
fn prompts_carry_the_fleet_the_features_and_the_earlier_stages() {
    let model = model("industrial_emergency.dx");
    let site = site(&model, "industrial_first_fires.json");
    let generator = Generator::rules(&model);
    let extinguish = task(&model, "extinguish");
    let inputs = StageInputs {
        standing_policy: dexter_runtime::generate::prompt::declared_policy(&model, extinguish),
        context: "<stage I output>".into(),
        meta_policy: "<stage II output>".into(),
        guide: "<stage III output>".into(),
    };
    let system = &generator.messages(Stage::Context, &site, extinguish, &inputs)[0].content;
    insta::assert_snapshot!("prompt_system", system);
    for stage in Stage::ALL {
        let messages = generator.messages(stage, &site, extinguish, &inputs);
        let user = &messages[1].content;
        assert!(!user.contains("{{"), "{stage}: a placeholder is left: {user}");
        insta::assert_snapshot!(format!("prompt_{stage}"), user);
    }
    // Every robot type and every skill of a type is in the team description.
    for robot in &model.robots {
        assert!(system.contains(&format!("`{}`", robot.name)));
    }
    let guide = &generator.messages(Stage::Guide, &site, extinguish, &inputs)[1].content;
    assert!(guide.contains("<stage I output>") && guide.contains("<stage II output>"));
    let sequences = &generator.messages(Stage::Sequences, &site, extinguish, &inputs)[1].content;
    assert!(sequences.contains("<stage III output>") && sequences.contains("\"strategies\""));
}

/// Every kind of mistake in an answer, each reported once, all together.
#[test]
fn every_kind_of_invalid_answer_is_reported() {
    use dexter_runtime::generate::validate::{Problem, validate};
    let model = model("industrial_emergency.dx");
    let site = site(&model, "industrial_first_fires.json");
    let extinguish = task(&model, "extinguish");
    let declared = &model.tasks[extinguish.0 as usize];
    let text = r#"{"strategies": [
        {"description": "everything wrong", "subtasks": [
            {"id": "a", "robot_type": "fire_truck", "skill": "spray_water", "target": "fire", "same_robot_as": null, "dependencies": []},
            {"id": "b", "robot_type": "suppression_uav", "skill": "refill_water", "target": "lava", "same_robot_as": null, "dependencies": ["zz"]},
            {"id": "c", "robot_type": "suppression_uav", "skill": "refill_water", "target": "sand_heap", "same_robot_as": "nobody", "dependencies": ["c"]},
            {"id": "d", "robot_type": "manipulation_uav", "skill": "spray_water", "target": "fire", "same_robot_as": "b", "dependencies": []},
            {"id": "d", "robot_type": "suppression_uav", "skill": "refill_water", "target": "fire", "same_robot_as": null, "dependencies": []}]},
        {"description": "empty", "subtasks": []}]}"#;
    let answer = answer::parse(text).unwrap();
    let errors = validate(&answer, &model, declared, &site.kinds()).unwrap_err();
    let problems: Vec<(Option<usize>, Option<&str>, &Problem)> =
        errors.iter().map(|e| (e.strategy, e.subtask.as_deref(), &e.problem)).collect();
    let has = |s: usize, id: Option<&str>, f: &dyn Fn(&Problem) -> bool| {
        assert!(problems.iter().any(|(a, b, p)| *a == Some(s) && *b == id && f(p)), "{s} {id:?}: {errors:#?}")
    };
    has(1, Some("a"), &|p| matches!(p, Problem::UnknownRobotType { name, .. } if name == "fire_truck"));
    has(1, Some("b"), &|p| matches!(p, Problem::UnknownFeature { name, .. } if name == "lava"));
    has(1, Some("b"), &|p| matches!(p, Problem::WrongPlace { place, .. } if place == "water_reservoir"));
    has(1, Some("b"), &|p| matches!(p, Problem::DanglingDependency { id } if id == "zz"));
    has(1, Some("c"), &|p| matches!(p, Problem::FeatureNotFound { name } if name == "sand_heap"));
    has(1, Some("c"), &|p| matches!(p, Problem::DanglingSameRobot { id } if id == "nobody"));
    has(1, Some("c"), &|p| *p == Problem::SelfDependency);
    has(
        1,
        Some("d"),
        &|p| matches!(p, Problem::SkillNotOfType { robot_type, .. } if robot_type == "manipulation_uav"),
    );
    has(
        1,
        Some("d"),
        &|p| matches!(p, Problem::SameRobotAcrossTypes { other_type, .. } if other_type == "suppression_uav"),
    );
    has(1, Some("d"), &|p| *p == Problem::DuplicateId);
    has(2, None, &|p| *p == Problem::NoSubtasks);
    assert_eq!(errors.len(), 13, "{errors:#?}");
    let none = answer::parse(r#"{"strategies": []}"#).unwrap();
    let errors = validate(&none, &model, declared, &site.kinds()).unwrap_err();
    assert_eq!(errors[0].to_string(), "the answer has no strategies");
}

/// Which task instances a scene calls for: rule conditions are evaluated
/// on the features' attributes, and an attribute left out meets none.
#[test]
fn rules_whose_conditions_hold_give_task_instances() {
    use dexter_runtime::ground::instances;
    use dexter_runtime::scene::SiteFeature;
    let model = model("industrial_emergency.dx");
    let mut site = Site::initial(&model);
    let mut add = |id: &str, kind: &str, attributes: &str| {
        site.features.push(SiteFeature {
            id: id.into(),
            kind: kind.into(),
            position: [10.0, 10.0],
            attributes: serde_json::from_str(attributes).unwrap(),
            known: false,
        })
    };
    add("small_spill", "chemical_spill", r#"{"radius": 1.0}"#);
    add("big_spill", "chemical_spill", r#"{"radius": 3.0}"#);
    add("slow_fire", "fire", r#"{"size": "small", "spread": 0.1}"#);
    add("unknown_spill", "chemical_spill", "{}");
    let names =
        |site: &Site| -> Vec<String> { instances(&model, site, &[]).into_iter().map(|i| i.name).collect() };
    assert_eq!(names(&site), ["extinguish(slow_fire)", "contain_spill(big_spill)"]);
    let mut fast = site.clone();
    fast.features.push(SiteFeature {
        id: "fast_fire".into(),
        kind: "fire".into(),
        position: [1.0, 1.0],
        attributes: serde_json::from_str(r#"{"spread": 0.5}"#).unwrap(),
        known: false,
    });
    // A fast fire makes cooling the tank farm a goal too.
    assert_eq!(
        names(&fast),
        ["cool_tank_farm", "extinguish(slow_fire)", "extinguish(fast_fire)", "contain_spill(big_spill)"]
    );
}

#[test]
fn a_spent_budget_falls_back_without_asking() {
    let model = model("industrial_emergency.dx");
    let site = site(&model, "industrial_first_fires.json");
    let script = |request: &Request| scripted::declared_answer(&model, request);
    let config = Config { budget: Some(6), ..Config::default() };
    let mut generator = Generator::with_provider(&model, Box::new(Scripted::new(script)), config);
    let results = generator.generate(&site, &[task(&model, "explore"), task(&model, "rescue")]);
    assert_eq!(answers_of(&results[0]), 1);
    assert!(
        matches!(&results[1].source, Source::Fallback { reason } if reason.contains("budget of 6")),
        "{:?}",
        results[1].source
    );
    assert_eq!(generator.stats().queries(), 6);
}
