//! The event loop against a small world written here (robots fly straight
//! at their speed, a subtask takes its skill's time, features appear on a
//! timeline): tasks done and the mission kept, a world that loses its state
//! restored from its last save, one that keeps losing it ending the run
//! cleanly, a command the world refuses, and operator decisions at the
//! gates.

use std::collections::BTreeMap;
use std::path::Path;

use dexter_compiler::dag::TaskDag;
use dexter_compiler::ltl::Ltl;
use dexter_compiler::model::Model;
use dexter_compiler::trace::TraceChecker;
use dexter_compiler::workspace::DiskFileSystem;
use dexter_runtime::generate::Generator;
use dexter_runtime::ground;
use dexter_runtime::run::journal::Entry;
use dexter_runtime::run::metrics::Metrics;
use dexter_runtime::run::safety::MissionCheck;
use dexter_runtime::run::verify::{Approver, AutoApprove, Script};
use dexter_runtime::run::world::{
    Checkpointed, Command, CommandKind, Detection, Observations, Saved, SubtaskState, SubtaskStatus, World,
    WorldError,
};
use dexter_runtime::run::{Names, Options, Run, Setup};
use dexter_runtime::scene::Site;
use serde::{Deserialize, Serialize};

fn model() -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions/industrial_emergency.dx");
    let outcome = dexter_compiler::check_files(&DiskFileSystem, &[path]);
    match outcome.models.into_iter().next() {
        Some((_, Some(model))) => model,
        _ => panic!("the mission does not check: {:?}", outcome.diagnostics),
    }
}

fn setup(model: &Model) -> Setup<'_> {
    let mut ltl = Ltl::new();
    let mission = dexter_compiler::ltl::lower::lower_mission(model, &mut ltl).unwrap();
    let posets = dexter_compiler::poset::mission_posets(
        &mut ltl,
        &mission,
        &dexter_compiler::poset::Limits::default(),
    )
    .unwrap();
    let dag = TaskDag::build(model, &ltl, &posets);
    let relations = ground::relations(&dag);
    let checker = TraceChecker::new(ltl, &mission, 20_000).unwrap();
    Setup {
        model,
        relations,
        dag,
        check: MissionCheck::new(checker, &mission),
        generator: Generator::rules(model),
        site: Site::initial(model),
        options: Options {
            until: 2000.0,
            plan_time: std::time::Duration::from_millis(50),
            ..Options::default()
        },
        names: Names::default(),
        requests: Vec::new(),
    }
}

/// When a feature appears: time, kind, id, position, attributes.
type Appearance = (f64, String, String, [f64; 2], BTreeMap<String, serde_json::Value>);

#[derive(Clone, Serialize, Deserialize)]
struct Bot {
    id: String,
    at: [f64; 2],
    goal: Option<[f64; 2]>,
    /// Subtask name and seconds left.
    doing: Option<(String, f64)>,
}

/// Robots fly straight at 2 m/s; every subtask takes 3 s; features appear
/// at their times, seen by the operator.
#[derive(Clone, Serialize, Deserialize)]
struct Toy {
    time: f64,
    bots: Vec<Bot>,
    timeline: Vec<Appearance>,
    /// Steps after which the world loses its state (once each).
    #[serde(skip)]
    lose_at: Vec<u32>,
    #[serde(skip)]
    steps: u32,
    /// A skill whose start the world refuses.
    #[serde(skip)]
    refuse: Option<String>,
    #[serde(skip)]
    lost: bool,
    /// Robots that fail for good at a time.
    fail_at: Vec<(f64, String)>,
}

impl Toy {
    fn new(site: &Site) -> Toy {
        let fire = BTreeMap::from([("size".to_string(), "large".into()), ("spread".to_string(), 0.1.into())]);
        let victim = BTreeMap::from([
            ("severity".to_string(), "severe".into()),
            ("trapped".to_string(), false.into()),
        ]);
        Toy {
            time: 0.0,
            bots: site
                .robots
                .iter()
                .map(|r| Bot { id: r.id.clone(), at: r.position, goal: None, doing: None })
                .collect(),
            timeline: vec![
                (10.0, "fire".into(), "fire_x".into(), [14.0, 22.0], fire),
                (20.0, "victim".into(), "victim_x".into(), [12.0, 26.0], victim),
            ],
            lose_at: Vec::new(),
            steps: 0,
            refuse: None,
            lost: false,
            fail_at: Vec::new(),
        }
    }
}

impl World for Toy {
    fn apply(&mut self, commands: &[Command]) -> Result<(), WorldError> {
        for c in commands {
            if let (CommandKind::Start(name), Some(skill)) = (&c.kind, &self.refuse)
                && name.starts_with(skill.as_str())
            {
                return Err(WorldError::Refused(format!("{} cannot {skill} here", c.robot)));
            }
        }
        for c in commands {
            let bot = self.bots.iter_mut().find(|b| b.id == c.robot).unwrap();
            match &c.kind {
                CommandKind::MoveTo(p) => bot.goal = Some(*p),
                CommandKind::Start(name) => bot.doing = Some((name.clone(), 3.0)),
                CommandKind::Stop => bot.goal = None,
            }
        }
        Ok(())
    }

    fn step(&mut self, dt: f64) -> Result<Observations, WorldError> {
        if self.lost {
            return Err(WorldError::Lost("still lost".into()));
        }
        self.steps += 1;
        if let Some(i) = self.lose_at.iter().position(|&s| s == self.steps) {
            self.lose_at.remove(i);
            self.lost = true;
            return Err(WorldError::Lost("a trap".into()));
        }
        self.time += dt;
        let mut seen = Observations { time: self.time, ..Observations::default() };
        let failing: Vec<String> =
            self.fail_at.iter().filter(|(t, _)| *t <= self.time).map(|(_, r)| r.clone()).collect();
        self.fail_at.retain(|(t, _)| *t > self.time);
        for robot in failing {
            if let Some(bot) = self.bots.iter_mut().find(|b| b.id == robot) {
                if let Some((name, _)) = bot.doing.take() {
                    seen.subtasks.push(SubtaskStatus {
                        robot: robot.clone(),
                        name,
                        state: SubtaskState::Failed,
                        delay: 0.0,
                    });
                }
                bot.goal = None;
            }
            self.bots.retain(|b| b.id != robot);
            seen.failures.push(robot);
        }
        for bot in &mut self.bots {
            if let Some(goal) = bot.goal {
                let (dx, dy) = (goal[0] - bot.at[0], goal[1] - bot.at[1]);
                let d = dx.hypot(dy);
                if d <= 2.0 * dt {
                    bot.at = goal;
                    bot.goal = None;
                } else {
                    bot.at = [bot.at[0] + dx / d * 2.0 * dt, bot.at[1] + dy / d * 2.0 * dt];
                }
            }
            if let Some((name, left)) = bot.doing.take() {
                let left = left - dt;
                let state = if left <= 1e-9 { SubtaskState::Done } else { SubtaskState::Running };
                seen.subtasks.push(SubtaskStatus {
                    robot: bot.id.clone(),
                    name: name.clone(),
                    state,
                    delay: 0.0,
                });
                if left > 1e-9 {
                    bot.doing = Some((name, left));
                }
            }
            seen.poses.push((bot.id.clone(), bot.at));
        }
        let due = self.timeline.iter().take_while(|e| e.0 <= self.time).count();
        for (_, kind, id, position, attributes) in self.timeline.drain(..due) {
            seen.detections.push(Detection { kind, id, position, attributes, by: "operator".into() });
        }
        Ok(seen)
    }

    fn save(&mut self) -> Result<Saved, WorldError> {
        Ok(Saved { version: "toy/1".into(), data: serde_json::to_vec(self).unwrap() })
    }

    fn restore(&mut self, saved: &Saved) -> Result<(), WorldError> {
        let back: Toy = serde_json::from_slice(&saved.data).unwrap();
        self.time = back.time;
        self.bots = back.bots;
        self.fail_at = back.fail_at;
        self.timeline = back.timeline;
        self.lost = false;
        Ok(())
    }
}

fn run(model: &Model, world: &mut Toy, approver: &mut dyn Approver) -> (Metrics, Vec<Entry>) {
    let mut log = Vec::new();
    let mut journal = |e: &Entry| log.push(e.clone());
    let metrics = Run::new(setup(model), approver, &mut journal).run(world, &|| false, &mut |_| {});
    (metrics, log)
}

fn world_messages(log: &[Entry]) -> Vec<String> {
    log.iter()
        .filter_map(|e| match e {
            Entry::World { message, .. } => Some(message.clone()),
            _ => None,
        })
        .collect()
}

#[test]
fn a_toy_world_gets_every_task_done() {
    let model = model();
    let mut world = Toy::new(&Site::initial(&model));
    let (metrics, log) = run(&model, &mut world, &mut AutoApprove);
    assert!(metrics.success, "{metrics:#?}");
    // Nominal tasks, the fire and the victim.
    assert_eq!(metrics.tasks_known, 6, "{metrics:#?}");
    assert_eq!(metrics.tasks_completed, 6);
    assert!(matches!(log.first(), Some(Entry::Start { .. })));
    assert!(matches!(log.last(), Some(Entry::End { .. })));
    // The victim is severe: rescued before the fire is fought.
    let started = |task: &str| {
        log.iter()
            .find_map(|e| match e {
                Entry::Subtask { t, task: x, state, .. } if x == task && state == "started" => Some(*t),
                _ => None,
            })
            .unwrap()
    };
    assert!(started("rescue(victim_x)") <= started("extinguish(fire_x)"));
    assert!(metrics.triggers["new task type"]["generate"] >= 1);
}

#[test]
fn a_world_that_loses_its_state_is_restored_from_its_last_save() {
    let model = model();
    let mut world = Toy::new(&Site::initial(&model));
    world.lose_at = vec![15];
    let (metrics, log) = run(&model, &mut world, &mut AutoApprove);
    assert!(metrics.success, "{metrics:#?}");
    let messages = world_messages(&log);
    assert!(messages.iter().any(|m| m.contains("restarted from the last save")), "{messages:?}");
}

#[test]
fn a_world_lost_for_good_ends_the_run_with_its_log() {
    let model = model();
    let mut world = Toy::new(&Site::initial(&model));
    world.lose_at = vec![15, 16];
    let (metrics, log) = run(&model, &mut world, &mut AutoApprove);
    assert!(!metrics.success);
    match log.last() {
        Some(Entry::End { reason, t, .. }) => {
            assert!(reason.contains("failed again after a restart"), "{reason}");
            assert!(*t < 20.0);
        }
        other => panic!("the log ends with {other:?}"),
    }
}

#[test]
fn a_refused_command_is_logged_and_the_rest_carries_on() {
    let model = model();
    let mut world = Toy::new(&Site::initial(&model));
    world.refuse = Some("upload_data".into());
    let (metrics, log) = run(&model, &mut world, &mut AutoApprove);
    let messages = world_messages(&log);
    assert!(
        messages.iter().any(|m| m.contains("refused a command") && m.contains("upload_data")),
        "{messages:?}"
    );
    // `report` needs that skill: it cannot be done, and the run says so.
    // `explore` started a way that needs it too, and starts over the other
    // way; everything else is done.
    assert!(!metrics.success);
    let undone: Vec<&String> =
        metrics.violations.iter().filter(|v| v.ends_with("was not completed")).collect();
    assert_eq!(undone, ["report was not completed"], "{:?}", metrics.violations);
    assert_eq!(metrics.tasks_completed, metrics.tasks_known - 1);
    let restarted = log.iter().any(|e| {
        matches!(e, Entry::Events { warnings, .. } if warnings.iter().any(|w| w.starts_with("explore starts over") || w.starts_with("explore cannot be planned")))
    });
    assert!(restarted, "explore starts over");
    let excused = log.iter().any(|e| {
        matches!(e, Entry::Events { warnings, .. } if warnings.iter().any(|w| w.contains("waits on report")))
    });
    assert!(excused, "the plan without `report` goes out, with a warning");
}

#[test]
fn a_rejected_comprehension_holds_the_new_instances() {
    let model = model();
    let mut world = Toy::new(&Site::initial(&model));
    // Review 1 is the mission's start; review 2 is the fire at 10 s.
    let mut script = Script::parse("comprehend 2: reject that is steam, not a fire").unwrap();
    let (metrics, log) = run(&model, &mut world, &mut script);
    assert!(metrics.success, "{metrics:#?}");
    assert_eq!(metrics.tasks_known, 5, "the fire is not a task: {metrics:#?}");
    assert!(!log.iter().any(|e| matches!(e, Entry::Subtask { task, .. } if task == "extinguish(fire_x)")));
}

#[test]
fn losing_the_world_at_any_step_loses_no_command() {
    let model = model();
    for k in 1..60 {
        let mut world = Toy::new(&Site::initial(&model));
        world.lose_at = vec![k];
        let (metrics, _) = run(&model, &mut world, &mut AutoApprove);
        assert!(metrics.success, "lost at step {k}: {:?}", metrics.violations);
        assert!(
            metrics.sim_time_s < 400.0,
            "lost at step {k}: the run dragged on to {} s",
            metrics.sim_time_s
        );
    }
}

#[test]
fn findings_after_their_response_started_do_not_block_later_plans() {
    let model = model();
    let mut world = Toy::new(&Site::initial(&model));
    let small = BTreeMap::from([("size".to_string(), "small".into()), ("spread".to_string(), 0.05.into())]);
    let leak =
        BTreeMap::from([("rate".to_string(), "low".into()), ("concentration".to_string(), 2000.into())]);
    // A fire after the severe victim's rescue began (the rule pairing them
    // comes too late to order them), and a leak that asks for a report after
    // the report was sent: another report.
    world.timeline.push((60.0, "fire".into(), "fire_y".into(), [30.0, 44.0], small));
    world.timeline.push((90.0, "gas_leak".into(), "leak_y".into(), [26.0, 18.0], leak));
    let (metrics, log) = run(&model, &mut world, &mut AutoApprove);
    assert!(metrics.success, "{:?}", metrics.violations);
    assert_eq!(metrics.refused_plans, 0);
    let done = |task: &str| {
        log.iter()
            .any(|e| matches!(e, Entry::Subtask { task: t, state, .. } if t == task && state == "task done"))
    };
    for task in ["extinguish(fire_y)", "seal_leak(leak_y)", "report#2"] {
        assert!(done(task), "{task} was not done");
    }
}

#[test]
fn a_task_that_must_wait_for_an_impossible_one_is_never_started() {
    let model = model();
    let mut world = Toy::new(&Site::initial(&model));
    // Both manipulation drones are lost at once: nobody can scan the tanks,
    // so `inspect` cannot be done, and power must stay off
    // (`not restore_power until inspect`).
    world.fail_at = vec![(1.0, "manipulation_uav_1".into()), (1.0, "manipulation_uav_2".into())];
    let (metrics, log) = run(&model, &mut world, &mut AutoApprove);
    assert!(!metrics.success);
    let started = |task: &str| {
        log.iter()
            .any(|e| matches!(e, Entry::Subtask { task: t, state, .. } if t == task && state == "started"))
    };
    assert!(!started("restore_power"), "power went on over an uninspected plant");
    assert!(started("extinguish(fire_x)") && started("rescue(victim_x)"), "the rest goes on");
    assert!(metrics.violations.iter().any(|v| v == "inspect was not completed"), "{:?}", metrics.violations);
}

#[test]
fn a_restored_world_is_brought_forward_to_where_it_was() {
    let model = model();
    let site = Site::initial(&model);
    let (a, b) = (site.robots[0].id.clone(), site.robots[1].id.clone());
    let commands = [
        vec![Command { robot: a.clone(), kind: CommandKind::MoveTo([30.0, 5.0]) }],
        vec![Command { robot: b.clone(), kind: CommandKind::Start("survey:s1".into()) }],
        vec![Command { robot: a.clone(), kind: CommandKind::Stop }],
    ];
    // The same commands and steps to a world that never loses its state and
    // to one that loses it on its eighth step and is restored from a save
    // taken after its first.
    let mut steady = Toy::new(&site);
    let mut lossy = Toy::new(&site);
    lossy.lose_at = vec![8];
    let mut world = Checkpointed::new(&mut lossy);
    for step in 1..=10 {
        if let Some(batch) = commands.get(step % 4) {
            steady.apply(batch).unwrap();
            world.apply(batch).unwrap();
        }
        let expected = steady.step(1.0).unwrap();
        let observed = match world.step(1.0) {
            Ok(o) => o,
            Err(WorldError::Lost(_)) => {
                world.restore_last().unwrap();
                world.step(1.0).unwrap()
            }
            Err(e) => panic!("{e}"),
        };
        assert_eq!(observed, expected, "step {step}");
        if step == 1 {
            world.checkpoint();
        }
    }
    drop(world);
    assert_eq!(serde_json::to_value(&lossy).unwrap(), serde_json::to_value(&steady).unwrap());
}
