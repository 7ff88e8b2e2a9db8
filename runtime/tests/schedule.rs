//! The scheduler against its oracles: the 40 tiny benchmark instances'
//! brute-force optima, an independent exhaustive solver on generated
//! instances, and the independent validator (which must accept every
//! solver output and reject each kind of planted violation); errors for
//! every kind of unusable instance; re-planning with fixed subtasks; a
//! snapshot of one plan.

mod exhaustive;

use std::path::PathBuf;
use std::time::Duration;

use dexter_runtime::schedule::greedy::{Decoder, Genome, Rng, TraceIndex, best_rule, random_genome, tails};
use dexter_runtime::schedule::problem::{
    Instance, InstanceError, PrecedenceKind, PrecedenceSpec, RobotSpec, StrategySpec, SubtaskSpec, TaskSpec,
};
use dexter_runtime::schedule::sequence::Sequences;
use dexter_runtime::schedule::solution::RobotSchedule;
use dexter_runtime::schedule::validate::{ViolationKind, validate};
use dexter_runtime::schedule::{Fixed, Method, Options, Outcome, Plan, Problem, SolutionFile, Status, solve};
use proptest::prelude::*;

fn bench_dir() -> PathBuf {
    // CI lays shared/ beside the clone; the tests need it.
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/bench/sched");
    assert!(dir.is_dir(), "{} is missing", dir.display());
    dir
}

fn load(path: &std::path::Path) -> Problem {
    Problem::from_json(&std::fs::read_to_string(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn options(seconds: f64) -> Options {
    Options { time_limit: Duration::from_secs_f64(seconds), ..Options::default() }
}

fn solved(problem: &Problem, seconds: f64) -> (Outcome, SolutionFile) {
    let outcome = solve(problem, &options(seconds), |_| {}).expect("solvable");
    let file = SolutionFile::new(problem, &outcome.plan, outcome.bound, outcome.status, 0.0);
    (outcome, file)
}

fn assert_valid(problem: &Problem, file: &SolutionFile) {
    let report = validate(&problem.instance, file);
    assert!(report.violations.is_empty(), "{}: {:?}", problem.name, report.violations);
    assert!((report.makespan - file.makespan.unwrap()).abs() < 1e-6);
}

fn tiny_instances() -> Vec<(String, Problem, f64)> {
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(bench_dir().join("tiny")).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    let out: Vec<_> = files
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .map(|p| {
            let problem = load(p);
            let value: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
            let optimum = value["meta"]["brute_force_optimum"].as_f64().expect("an optimum");
            (problem.name.clone(), problem, optimum)
        })
        .collect();
    assert_eq!(out.len(), 40);
    out
}

/// Every tiny instance solved with `options`: the brute-force optimum,
/// proved, a bound not above it, no worse than the priority rules, valid.
fn assert_tiny_optima(options: &Options) {
    for (name, problem, optimum) in tiny_instances() {
        let outcome = solve(&problem, options, |_| {}).expect("solvable");
        assert!(
            (outcome.plan.makespan - optimum).abs() < 1e-6,
            "{name}: {} vs {optimum}",
            outcome.plan.makespan
        );
        assert_eq!(outcome.status, Status::Optimal, "{name}");
        assert!(outcome.bound <= optimum + 1e-6, "{name}: bound {} above {optimum}", outcome.bound);
        assert!(outcome.plan.makespan <= outcome.greedy_makespan + 1e-9, "{name}");
        assert_valid(&problem, &outcome.solution_file(&problem));
    }
}

#[test]
fn tiny_instances_reach_the_brute_force_optimum_and_prove_it() {
    assert_tiny_optima(&options(10.0));
}

/// The paper's method (strategy branch-and-bound, a MILP per node) reaches
/// the same optima on its own, and proves them.
#[test]
fn the_strategy_milp_reaches_the_brute_force_optimum_and_proves_it() {
    assert_tiny_optima(&Options { method: Method::StrategyMilp, ..options(60.0) });
}

#[test]
fn the_exhaustive_oracle_agrees_with_the_tiny_optima() {
    let mut checked = 0;
    for (name, problem, optimum) in tiny_instances() {
        if exhaustive::size(&problem.instance) > 3e4 {
            continue;
        }
        let found = exhaustive::optimum(&problem.instance).expect("feasible");
        assert!((found - optimum).abs() < 1e-6, "{name}: oracle {found} vs {optimum}");
        checked += 1;
    }
    assert!(checked >= 10, "only {checked} tiny instances are small enough");
}

#[test]
fn small_benchmark_instances_are_solved_and_valid() {
    for name in ["small_01", "small_02", "small_03", "small_04"] {
        let problem = load(&bench_dir().join(format!("instances/{name}.json")));
        let (outcome, file) = solved(&problem, 5.0);
        assert_eq!(outcome.status, Status::Optimal, "{name}");
        assert_valid(&problem, &file);
    }
    // A large one within a short limit: still a valid plan and a bound below it.
    let problem = load(&bench_dir().join("instances/large_00.json"));
    let (outcome, file) = solved(&problem, 1.0);
    assert!(outcome.bound <= outcome.plan.makespan + 1e-9);
    assert!(outcome.plan.makespan <= outcome.greedy_makespan + 1e-9);
    assert_valid(&problem, &file);
}

/// A generated subtask: skill, duration, place, after the previous, with the previous.
type GeneratedSubtask = (u8, u8, u8, bool, bool);

/// A small random instance, from the proptest strategy's numbers.
fn generated(
    robots: &[(u8, u8, u8)],
    tasks: &[Vec<Vec<GeneratedSubtask>>],
    links: &[(u8, u8, u8)],
) -> Instance {
    let skills = ["a", "b", "c"];
    let robots: Vec<RobotSpec> = robots
        .iter()
        .enumerate()
        .map(|(r, &(x, speed, mask))| RobotSpec {
            id: format!("r{r}"),
            start: [f64::from(x % 10), f64::from(x / 10)],
            speed: 0.5 + f64::from(speed % 4) * 0.5,
            // Robot 0 can do everything, so every instance is feasible.
            skills: (0..3)
                .filter(|s| r == 0 || mask & (1 << s) != 0)
                .map(|s| skills[s].to_string())
                .collect(),
        })
        .collect();
    let tasks: Vec<TaskSpec> = tasks
        .iter()
        .enumerate()
        .map(|(t, strategies)| TaskSpec {
            id: format!("t{t}"),
            strategies: strategies
                .iter()
                .enumerate()
                .map(|(s, subs)| StrategySpec {
                    id: format!("t{t}.s{s}"),
                    subtasks: subs
                        .iter()
                        .enumerate()
                        .map(|(k, &(skill, duration, place, after, same))| SubtaskSpec {
                            id: format!("t{t}.s{s}.k{k}"),
                            skill: skills[usize::from(skill % 3)].to_string(),
                            duration: f64::from(duration % 9),
                            location: [f64::from(place % 10), f64::from(place / 10 % 10)],
                            after: if after && k > 0 { vec![k - 1] } else { vec![] },
                            same_robot_as: if same && k > 0 { vec![k - 1] } else { vec![] },
                        })
                        .collect(),
                })
                .collect(),
        })
        .collect();
    let nt = tasks.len();
    let mut task_precedences = Vec::new();
    let mut task_exclusions = Vec::new();
    for &(a, b, kind) in links {
        let (a, b) = (usize::from(a) % nt, usize::from(b) % nt);
        if a >= b {
            continue;
        }
        match kind % 3 {
            0 => task_precedences.push(PrecedenceSpec {
                before: a,
                after: b,
                kind: PrecedenceKind::StartStart,
            }),
            1 => {
                task_precedences.push(PrecedenceSpec { before: a, after: b, kind: PrecedenceKind::EndStart })
            }
            _ => task_exclusions.push([a, b]),
        }
    }
    Instance {
        format: "mrta-sched/1".into(),
        name: "generated".into(),
        robots,
        tasks,
        task_precedences,
        task_exclusions,
        meta: None,
    }
}

/// `PROPTEST_CASES` when set (an explicit `cases` would override it), else `default`.
fn proptest_cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn subtask() -> impl Strategy<Value = GeneratedSubtask> {
    (any::<u8>(), any::<u8>(), any::<u8>(), any::<bool>(), any::<bool>())
}

proptest! {
    // Fresh random cases every run (plus the saved failures, first); set
    // PROPTEST_CASES to run more than the default 40.
    #![proptest_config(ProptestConfig { cases: proptest_cases(40), ..ProptestConfig::default() })]

    #[test]
    fn the_solver_matches_the_exhaustive_oracle(
        robots in prop::collection::vec((any::<u8>(), any::<u8>(), any::<u8>()), 1..=2),
        tasks in prop::collection::vec(
            prop::collection::vec(prop::collection::vec(subtask(), 1..=2), 1..=2), 1..=3),
        links in prop::collection::vec((any::<u8>(), any::<u8>(), any::<u8>()), 0..=2),
    ) {
        let instance = generated(&robots, &tasks, &links);
        prop_assume!(exhaustive::size(&instance) <= 2e4);
        let problem = Problem::new(instance.clone()).expect("generated instances are valid");
        let (outcome, file) = solved(&problem, 5.0);
        let optimum = exhaustive::optimum(&instance).expect("feasible");
        prop_assert!((outcome.plan.makespan - optimum).abs() < 1e-6, "solver {} vs oracle {}", outcome.plan.makespan, optimum);
        prop_assert_eq!(outcome.status, Status::Optimal);
        prop_assert!(outcome.bound <= optimum + 1e-6);
        let report = validate(&instance, &file);
        prop_assert!(report.violations.is_empty(), "{:?}", report.violations);
    }
}

/// A solved instance with every constraint kind: skills, travel, `after`,
/// same-robot, both precedences and an exclusion.
fn rich() -> (Problem, SolutionFile) {
    let mut problem = load(&bench_dir().join("tiny/tiny_01.json")).instance;
    problem.task_precedences.push(PrecedenceSpec { before: 1, after: 0, kind: PrecedenceKind::EndStart });
    let problem = Problem::new(problem).unwrap();
    let (_, file) = solved(&problem, 5.0);
    assert_valid(&problem, &file);
    (problem, file)
}

fn kinds(problem: &Problem, file: &SolutionFile) -> Vec<ViolationKind> {
    let mut kinds: Vec<_> = validate(&problem.instance, file).violations.iter().map(|v| v.kind).collect();
    kinds.dedup();
    kinds
}

/// Takes subtask `id` from robot `from`'s schedule to the end of robot `to`'s.
fn move_to_robot(file: &mut SolutionFile, id: &str, from: usize, to: usize) {
    let entry = file.robots.iter_mut().find(|x| x.robot == from).unwrap();
    let at = entry.schedule.iter().position(|e| e.subtask == id).unwrap();
    let moved = entry.schedule.remove(at);
    match file.robots.iter_mut().find(|x| x.robot == to) {
        Some(x) => x.schedule.push(moved),
        None => file.robots.push(RobotSchedule { robot: to, robot_id: None, schedule: vec![moved] }),
    }
}

/// Moves one subtask by `delta` (start and end), as a planted violation.
fn shift(file: &mut SolutionFile, id: &str, delta: f64) {
    for robot in &mut file.robots {
        for entry in &mut robot.schedule {
            if entry.subtask == id {
                entry.start += delta;
                entry.end += delta;
            }
        }
    }
}

#[test]
fn the_validator_rejects_planted_violations_of_each_kind() {
    let (problem, file) = rich();
    let instance = &problem.instance;
    let find = |id: &str| {
        file.robots
            .iter()
            .find_map(|r| r.schedule.iter().find(|e| e.subtask == id).map(|e| (r.robot, e.clone())))
    };
    let all: Vec<(usize, String)> = file
        .robots
        .iter()
        .flat_map(|r| r.schedule.iter().map(move |e| (r.robot, e.subtask.clone())))
        .collect();

    // Wrong makespan; missing subtask; wrong strategy index.
    let mut bad = file.clone();
    bad.makespan = Some(bad.makespan.unwrap() + 1.0);
    assert!(kinds(&problem, &bad).contains(&ViolationKind::WrongMakespan));
    let mut bad = file.clone();
    let (r, _) = all[0].clone();
    bad.robots.iter_mut().find(|x| x.robot == r).unwrap().schedule.remove(0);
    assert!(kinds(&problem, &bad).contains(&ViolationKind::MissingSubtask));
    let mut bad = file.clone();
    let multi = instance.tasks.iter().position(|t| t.strategies.len() > 1);
    if let Some(t) = multi {
        bad.strategies[t] = (bad.strategies[t] + 1) % instance.tasks[t].strategies.len();
        assert!(kinds(&problem, &bad).contains(&ViolationKind::WrongStrategy));
    }
    let mut bad = file.clone();
    bad.strategies[0] = 99;
    assert!(kinds(&problem, &bad).contains(&ViolationKind::WrongStrategy));

    // Skill mismatch: give a subtask to a robot without its skill.
    let mut bad = file.clone();
    'outer: for (r, id) in &all {
        let sub =
            instance.tasks.iter().flat_map(|t| &t.strategies).flat_map(|s| &s.subtasks).find(|s| &s.id == id);
        let skill = &sub.unwrap().skill;
        for other in 0..instance.robots.len() {
            if other != *r && !instance.robots[other].skills.contains(skill) {
                move_to_robot(&mut bad, id, *r, other);
                break 'outer;
            }
        }
    }
    assert!(kinds(&problem, &bad).contains(&ViolationKind::SkillMismatch));

    // Overlap and travel on one robot: pull its second subtask onto the first.
    let busy = file.robots.iter().find(|r| r.schedule.len() >= 2).expect("a robot with two subtasks");
    let (first, second) = (busy.schedule[0].clone(), busy.schedule[1].clone());
    let mut bad = file.clone();
    shift(&mut bad, &second.subtask, first.start - second.start);
    let k = kinds(&problem, &bad);
    assert!(k.contains(&ViolationKind::Overlap), "{k:?}");
    let mut bad = file.clone();
    let travel_gap = second.start - first.end;
    if travel_gap > 1e-3 {
        shift(&mut bad, &second.subtask, -travel_gap / 2.0);
        assert!(kinds(&problem, &bad).contains(&ViolationKind::TravelTooShort));
    }
    let mut bad = file.clone();
    shift(&mut bad, &busy.schedule[0].subtask, -first.start - 1.0);
    assert!(kinds(&problem, &bad).contains(&ViolationKind::NegativeStart));
    let mut bad = file.clone();
    bad.robots[0].schedule[0].end += 0.5;
    assert!(kinds(&problem, &bad).contains(&ViolationKind::WrongEnd));

    // Precedences and exclusion: move the later task to time zero.
    let window = |t: usize, f: &SolutionFile| {
        let s = &instance.tasks[t].strategies[f.strategies[t]];
        s.subtasks.iter().map(|x| find(&x.id).unwrap().1).collect::<Vec<_>>()
    };
    let early = |t: usize, kind: ViolationKind| {
        let mut bad = file.clone();
        let entries = window(t, &bad);
        let start = entries.iter().map(|e| e.start).fold(f64::INFINITY, f64::min);
        for e in entries {
            shift(&mut bad, &e.subtask, -start);
        }
        assert!(kinds(&problem, &bad).contains(&kind), "{kind:?}: {:?}", kinds(&problem, &bad));
    };
    for p in &instance.task_precedences {
        let kind = match p.kind {
            PrecedenceKind::StartStart => ViolationKind::StartStartViolated,
            PrecedenceKind::EndStart => ViolationKind::EndStartViolated,
        };
        let before_start = window(p.before, &file).iter().map(|e| e.start).fold(f64::INFINITY, f64::min);
        if before_start > 1e-3 {
            early(p.after, kind);
        }
    }
    let &[a, b] = instance.task_exclusions.first().expect("an exclusion");
    let later = if window(a, &file)[0].start > window(b, &file)[0].start { a } else { b };
    early(later, ViolationKind::ExclusionOverlap);

    // `after` and same-robot within a strategy.
    let mut after_checked = false;
    let mut same_checked = false;
    for (t, task) in instance.tasks.iter().enumerate() {
        let s = &task.strategies[file.strategies[t]];
        for sub in &s.subtasks {
            if let Some(&a) = sub.after.first() {
                let before = find(&s.subtasks[a].id).unwrap().1;
                let mut bad = file.clone();
                let me = find(&sub.id).unwrap().1;
                shift(&mut bad, &sub.id, before.start - me.start);
                assert!(kinds(&problem, &bad).contains(&ViolationKind::AfterViolated));
                after_checked = true;
            }
            if let Some(&o) = sub.same_robot_as.first() {
                let mut bad = file.clone();
                let (r, _) = find(&s.subtasks[o].id).unwrap();
                move_to_robot(&mut bad, &s.subtasks[o].id, r, (r + 1) % instance.robots.len());
                assert!(kinds(&problem, &bad).contains(&ViolationKind::SameRobotViolated));
                same_checked = true;
            }
        }
    }
    assert!(after_checked && same_checked, "the instance lacks `after` or same-robot subtasks");
}

fn error_of(edit: impl FnOnce(&mut serde_json::Value)) -> InstanceError {
    let path = bench_dir().join("tiny/tiny_01.json");
    let mut value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut value);
    match Problem::from_json(&value.to_string()) {
        Ok(_) => panic!("accepted"),
        Err(e) => e,
    }
}

#[test]
fn unusable_instances_are_errors_naming_the_cause() {
    let e = error_of(|v| v["tasks"][0]["strategies"][0]["subtasks"][0]["skill"] = "teleport".into());
    assert!(matches!(&e, InstanceError::NoCapableRobot { skill, .. } if skill == "teleport"), "{e}");
    assert!(e.to_string().contains("teleport"));
    let e = error_of(|v| {
        v["task_precedences"] = serde_json::json!([{"before": 0, "after": 1}, {"before": 1, "after": 2}, {"before": 2, "after": 0}])
    });
    assert!(matches!(e, InstanceError::PrecedenceCycle { .. }), "{e}");
    assert!(e.to_string().contains("t0"), "{e}");
    let e = error_of(|v| {
        let subs = &mut v["tasks"][0]["strategies"][0]["subtasks"];
        subs[0]["after"] = serde_json::json!([1]);
        subs[1]["after"] = serde_json::json!([0]);
    });
    assert!(matches!(e, InstanceError::AfterCycle { task: 0, strategy: 0, .. }), "{e}");
    let e = error_of(|v| {
        let subs = &mut v["tasks"][0]["strategies"][0]["subtasks"];
        subs[0]["skill"] = "skill_x".into();
        subs[1]["skill"] = "skill_y".into();
        subs[1]["same_robot_as"] = serde_json::json!([0]);
        v["robots"][0]["skills"] = serde_json::json!(["skill_x"]);
        v["robots"][1]["skills"] = serde_json::json!(["skill_y"]);
        v["robots"][2]["skills"] = serde_json::json!(["skill0", "skill1", "skill2", "skill3"]);
    });
    assert!(matches!(e, InstanceError::NoRobotForGroup { .. }), "{e}");
    let e = error_of(|v| v["task_exclusions"] = serde_json::json!([[1, 1]]));
    assert!(matches!(e, InstanceError::SelfExclusion { task: 1 }), "{e}");
    let e = error_of(|v| v["task_exclusions"] = serde_json::json!([[0, 7]]));
    assert!(matches!(e, InstanceError::IndexOutOfRange { index: 7, .. }), "{e}");
    let e = error_of(|v| v["tasks"][0]["strategies"][0]["subtasks"][0]["duration"] = (-1.0).into());
    assert!(matches!(e, InstanceError::NegativeDuration { .. }), "{e}");
    let e = error_of(|v| v["robots"][0]["speed"] = 0.into());
    assert!(matches!(e, InstanceError::NonPositiveSpeed { robot: 0, .. }), "{e}");
    let e = error_of(|v| v["tasks"][0]["strategies"][0]["subtasks"][0]["after"] = serde_json::json!([5]));
    assert!(matches!(e, InstanceError::IndexOutOfRange { index: 5, field: "after", .. }), "{e}");
    let e = error_of(|v| v["tasks"][0]["strategies"][0]["subtasks"][0]["after"] = serde_json::json!([0]));
    assert!(matches!(e, InstanceError::SelfReference { .. }), "{e}");
    let e = error_of(|v| v["tasks"][1]["strategies"][0]["subtasks"][0]["id"] = "t0.s0.k0".into());
    assert!(matches!(e, InstanceError::DuplicateSubtaskId { .. }), "{e}");
    let e = error_of(|v| v["format"] = "other".into());
    assert!(matches!(e, InstanceError::WrongFormat(_)), "{e}");
    // Not JSON, NaN-like values and the wrong shapes never panic.
    for text in ["", "{", "[]", "{\"format\": \"mrta-sched/1\"}", "{\"robots\": 1e999}", "\u{0}"] {
        assert!(Problem::from_json(text).is_err(), "{text:?}");
    }
}

#[test]
fn fixed_subtasks_stay_and_a_warm_replan_is_no_worse() {
    let problem = load(&bench_dir().join("instances/small_03.json"));
    let (first, _) = solved(&problem, 5.0);
    // At half the makespan, what has started stays where it is.
    let now = first.plan.makespan / 2.0;
    let fixed = first.plan.started_by(now);
    assert!(!fixed.is_empty());
    let replan = problem.clone().with_fixed(fixed.clone(), now).unwrap();
    let warm = Options { warm_start: Some((problem.clone(), first.plan.clone())), ..options(2.0) };
    let milp = Options { method: Method::StrategyMilp, ..options(5.0) };
    for (options, method) in [(warm, "warm hybrid"), (milp, "strategy milp")] {
        let outcome = solve(&replan, &options, |_| {}).unwrap();
        for f in &fixed {
            assert!(
                outcome.plan.robots[f.robot]
                    .iter()
                    .any(|&(j, s)| j == f.subtask && (s - f.start).abs() < 1e-9),
                "{method}"
            );
        }
        for list in &outcome.plan.robots {
            for &(j, s) in list {
                assert!(
                    fixed.iter().any(|f| f.subtask == j) || s >= now - 1e-9,
                    "{method}: new work before now"
                );
            }
        }
        // Nothing changed, so the old plan is still optimal: the warm
        // start keeps it; no plan is better.
        assert!(outcome.plan.makespan >= first.plan.makespan - 1e-6, "{method}");
        if method == "warm hybrid" {
            assert!((outcome.plan.makespan - first.plan.makespan).abs() < 1e-6);
        }
        assert!(outcome.bound <= first.plan.makespan + 1e-6, "{method}: bound {}", outcome.bound);
        let file = SolutionFile::new(&replan, &outcome.plan, outcome.bound, outcome.status, 0.0);
        assert_valid(&replan, &file);
    }
    // Inconsistent fixed parts are errors.
    assert!(problem.clone().with_fixed(vec![Fixed { subtask: 0, robot: 99, start: 0.0 }], 1.0).is_err());
    assert!(problem.clone().with_fixed(fixed, -1.0).is_err());
}

#[test]
fn the_same_seed_gives_the_same_plan() {
    let problem = load(&bench_dir().join("instances/small_00.json"));
    let (a, file) = solved(&problem, 10.0);
    let (b, _) = solved(&problem, 10.0);
    assert_eq!(a.plan, b.plan);
    assert_eq!(a.status, Status::Optimal);
    let mut file = file;
    file.wall_time_s = None;
    file.solver = None;
    insta::assert_json_snapshot!("small_00_plan", file);
}

#[test]
fn a_robot_failure_is_replanned_from_the_previous_plan() {
    let problem = load(&bench_dir().join("instances/small_00.json"));
    let (first, _) = solved(&problem, 5.0);
    // Drop the first robot whose loss leaves every skill covered.
    let replanned = (0..problem.robots.len()).find_map(|r| {
        let mut instance = problem.instance.clone();
        instance.robots.remove(r);
        Problem::new(instance).ok()
    });
    let after = replanned.expect("some robot can fail");
    let warm = Options { warm_start: Some((problem.clone(), first.plan.clone())), ..options(1.0) };
    let outcome = solve(&after, &warm, |_| {}).unwrap();
    assert!(outcome.plan.makespan >= first.plan.makespan - 1e-6, "fewer robots cannot be faster");
    let file = SolutionFile::new(&after, &outcome.plan, outcome.bound, outcome.status, 0.0);
    assert_valid(&after, &file);
}

#[test]
fn travel_follows_the_occupancy_grid() {
    use dexter_runtime::schedule::travel::Grid;
    let problem = load(&bench_dir().join("tiny/tiny_00.json"));
    // 20 x 20 m in 1 m cells, with a wall at x = 7 from y = 0 to y = 18.
    let mut blocked = vec![false; 400];
    for row in 0..18 {
        blocked[row * 20 + 7] = true;
    }
    let grid = Grid { origin: [0.0, 0.0], cell: 1.0, width: 20, height: 20, blocked: blocked.clone() };
    let walled = problem.clone().with_grid(&grid).unwrap();
    let open = problem.clone().with_grid(&Grid { blocked: vec![false; 400], ..grid.clone() }).unwrap();
    for r in 0..problem.robots.len() {
        for j in 0..problem.subtasks.len() {
            let straight = problem.travel_time(r, None, j);
            assert!(open.travel_time(r, None, j) >= straight - 1e-9);
            assert!(walled.travel_time(r, None, j) >= open.travel_time(r, None, j) - 1e-9);
        }
    }
    // Robot 0 starts at x = 1.3; a subtask right of the wall needs the detour.
    let right = (0..problem.subtasks.len()).find(|&j| problem.subtasks[j].location[0] > 10.0).unwrap();
    assert!(walled.travel_time(0, None, right) > problem.travel_time(0, None, right) + 1.0);
    let (outcome, file) = solved(&walled, 5.0);
    assert!(outcome.plan.makespan >= solved(&problem, 5.0).0.plan.makespan - 1e-6);
    assert_valid(&walled, &file);
    // A subtask walled in is an error naming it; so is a grid of the wrong size.
    let cell =
        (problem.subtasks[right].location[1] as usize) * 20 + problem.subtasks[right].location[0] as usize;
    let mut closed = vec![false; 400];
    for d in [1usize, 19, 20, 21] {
        closed[cell + d] = true;
        closed[cell - d] = true;
    }
    let e = problem.clone().with_grid(&Grid { blocked: closed, ..grid.clone() }).unwrap_err();
    assert!(matches!(e, InstanceError::Unreachable { .. }), "{e}");
    assert!(problem.with_grid(&Grid { blocked: vec![false; 3], ..grid }).is_err());
}

#[test]
fn fixed_subtasks_that_break_a_rule_are_errors() {
    // tiny_01: task 2 precedes tasks 0 and 1 (start-start); tasks 0 and 1 exclude each other.
    let problem = load(&bench_dir().join("tiny/tiny_01.json"));
    let id = |name: &str| problem.subtasks.iter().position(|s| s.id == name).unwrap();
    let on = |j: usize| problem.subtasks[j].capable[0];
    // Task 0 started, its predecessor task 2 not.
    let first = id("t0.s0.k0");
    let e = problem.clone().with_fixed(vec![Fixed { subtask: first, robot: on(first), start: 1.0 }], 2.0);
    assert!(matches!(e, Err(InstanceError::Fixed(ref m)) if m.contains("precedence")), "{e:?}");
    // Tasks 0 and 1 both under way.
    let (a, b, c) = (id("t2.s0.k0"), id("t0.s0.k0"), id("t1.s1.k0"));
    let fixed = vec![
        Fixed { subtask: a, robot: on(a), start: 0.0 },
        Fixed { subtask: b, robot: on(b), start: 1.0 },
        Fixed { subtask: c, robot: on(c), start: 1.0 },
    ];
    let e = problem.clone().with_fixed(fixed, 2.0);
    assert!(matches!(e, Err(InstanceError::Fixed(ref m)) if m.contains("exclude")), "{e:?}");
}

/// The case proptest found (also in `schedule.proptest-regressions`), as a
/// plain test. Robot 1 finishes task 0's first subtask at 14.4 while robot 0
/// only reaches the second at 17.9; robot 1 can travel to task 1 in the wait.
/// The workload bound once counted that travel after 17.9, pruned the
/// optimum (18.89) and proved the 19 of another strategy "optimal".
#[test]
fn travel_while_waiting_for_the_latest_start_is_not_counted_after_it() {
    let instance = generated(
        &[(105, 32, 0), (160, 53, 87)],
        &[
            vec![
                vec![(0, 56, 0, false, false), (0, 27, 0, false, false)],
                vec![(0, 120, 53, false, false), (0, 54, 121, false, false)],
            ],
            vec![vec![(6, 64, 184, true, false)]],
        ],
        &[(108, 191, 58), (216, 85, 153)],
    );
    let optimum = 1.0 + 8.0 * 5f64.sqrt();
    let found = exhaustive::optimum(&instance).expect("feasible");
    assert!((found - optimum).abs() < 1e-9, "oracle {found}");
    let problem = Problem::new(instance.clone()).unwrap();
    let (outcome, file) = solved(&problem, 5.0);
    assert!((outcome.plan.makespan - optimum).abs() < 1e-6, "solver {} vs {optimum}", outcome.plan.makespan);
    assert_eq!(outcome.status, Status::Optimal);
    assert!(outcome.bound <= optimum + 1e-6, "bound {}", outcome.bound);
    assert_valid(&problem, &file);
}

/// A random change of the kinds the local search makes: a subtask moved
/// ahead of another, two swapped, a strategy switched, a robot preferred,
/// or several priorities redrawn.
fn mutated(problem: &Problem, genome: &Genome, rng: &mut Rng) -> Genome {
    let mut genome = genome.clone();
    let n = problem.subtasks.len();
    let (j, k) = (rng.below(n), rng.below(n));
    match rng.below(5) {
        0 => genome.priority[j] = genome.priority[k] - 1e-7,
        1 => genome.priority.swap(j, k),
        2 => {
            let t = rng.below(problem.tasks.len());
            let range = problem.tasks[t].strategies.clone();
            genome.choice[t] = range.start + rng.below(range.len());
        }
        3 => {
            let capable = &problem.subtasks[j].capable;
            genome.robot[j] = capable[rng.below(capable.len())];
        }
        _ => {
            for _ in 0..3 {
                let j = rng.below(n);
                genome.priority[j] += rng.unit() - 0.5;
            }
        }
    }
    genome
}

/// Re-planning `problem` at `fraction` of its greedy makespan: what had
/// started by then is fixed.
fn replanned_at(problem: &Problem, fraction: f64) -> Problem {
    let (_, plan) = best_rule(problem);
    let now = plan.makespan * fraction;
    let fixed = Plan::from_partial(problem, &plan).started_by(now);
    problem.clone().with_fixed(fixed, now).unwrap()
}

#[test]
fn a_decode_from_the_shared_prefix_places_what_a_whole_decode_does() {
    let mut problems: Vec<Problem> =
        ["small_03", "medium_01", "medium_02", "arc_medium_T12", "ind_medium_T12"]
            .iter()
            .map(|name| load(&bench_dir().join(format!("instances/{name}.json"))))
            .collect();
    problems.push(replanned_at(&problems[0], 0.5));
    let mut rng = Rng::new(7);
    let mut shared_steps = 0;
    for problem in &problems {
        let tail = tails(problem);
        let (mut whole, mut resumed) = (Decoder::new(problem), Decoder::new(problem));
        let mut genome = random_genome(problem, &mut rng, &tail);
        assert!(whole.decode(problem, &genome, &[], |_| false));
        let mut trace = whole.trace.clone();
        for _ in 0..300 {
            let index = TraceIndex::new(problem, &genome, &trace);
            let next = mutated(problem, &genome, &mut rng);
            let shared = index.shared_prefix(problem, &genome, &next);
            assert!(whole.decode(problem, &next, &[], |_| false));
            assert!(resumed.decode(problem, &next, &trace[..shared], |_| false));
            assert_eq!(resumed.trace, whole.trace, "{}: {shared} steps shared", problem.name);
            assert!(whole.partial.is_complete());
            assert_eq!(resumed.partial.makespan, whole.partial.makespan);
            shared_steps += shared;
            // Walk on, as the search does, from the changed genome.
            (genome, trace) = (next, whole.trace.clone());
        }
    }
    // The prefix is not trivially empty.
    assert!(shared_steps > 0);
}

#[test]
fn robot_sequences_time_no_later_than_the_decoder_and_their_search_keeps_every_rule() {
    let mut problems: Vec<Problem> =
        ["small_03", "medium_01", "medium_02", "large_01", "arc_medium_T12", "ind_large_T30"]
            .iter()
            .map(|name| load(&bench_dir().join(format!("instances/{name}.json"))))
            .collect();
    problems.push(replanned_at(&problems[0], 1.0 / 3.0));
    problems.push(replanned_at(&problems[2], 1.0 / 3.0));
    let mut rng = Rng::new(11);
    let (mut improved, mut kicks) = (0, 0);
    for problem in &problems {
        let tail = tails(problem);
        for _ in 0..4 {
            let genome = random_genome(problem, &mut rng, &tail);
            let mut decoder = Decoder::new(problem);
            assert!(decoder.decode(problem, &genome, &[], |_| false));
            let decoded = decoder.partial;
            // The decoder's starts keep the orders it chose, so the orders'
            // earliest timing ends no later.
            let mut sequences = Sequences::of_partial(problem, &decoded).expect("a decode's orders time");
            assert!(sequences.makespan <= decoded.makespan + 1e-9, "{}", problem.name);
            // Kicks soon, so that they are tested too.
            let found = sequences.improve(20_000, 20, || false);
            kicks += sequences.kicks;
            let Some(better) = found else { continue };
            improved += 1;
            assert!(better.is_complete());
            assert!(better.makespan < decoded.makespan);
            let plan = Plan::from_partial(problem, &better);
            let file = SolutionFile::new(problem, &plan, 0.0, Status::Feasible, 0.0);
            assert_valid(problem, &file);
            for f in &problem.fixed {
                assert!(plan.robots[f.robot].iter().any(|&(j, s)| j == f.subtask && s == f.start));
            }
            let fixed = |j: usize| problem.fixed.iter().any(|f| f.subtask == j);
            assert!(plan.robots.iter().flatten().all(|&(j, s)| fixed(j) || s >= problem.now - 1e-9));
        }
    }
    // Random genomes' plans leave room: the search finds it.
    assert!(improved >= problems.len(), "improved {improved} of {}", 4 * problems.len());
    assert!(kicks >= problems.len(), "{kicks} kicks");
}

/// `problem` with one more task: its first, under new ids (a second site
/// of the same kind, where the first one is).
fn with_new_task(problem: &Problem) -> Problem {
    let mut value = serde_json::to_value(&problem.instance).unwrap();
    let tasks = value["tasks"].as_array_mut().unwrap();
    let mut task = tasks[0].clone();
    let rename = |id: &mut serde_json::Value| *id = format!("{}+", id.as_str().unwrap()).into();
    rename(&mut task["id"]);
    for strategy in task["strategies"].as_array_mut().unwrap() {
        rename(&mut strategy["id"]);
        strategy["subtasks"].as_array_mut().unwrap().iter_mut().for_each(|sub| rename(&mut sub["id"]));
    }
    tasks.push(task);
    Problem::new(serde_json::from_value(value).unwrap()).unwrap()
}

/// `problem` with its first robot gone and one like it (another id, at the
/// next robot's start) come in last.
fn with_a_robot_replaced(problem: &Problem) -> Problem {
    let mut instance = problem.instance.clone();
    let mut robot = instance.robots.remove(0);
    robot.id = format!("{}_twin", robot.id);
    robot.start = instance.robots.first().map_or(robot.start, |r| r.start);
    instance.robots.push(robot);
    Problem::new(instance).unwrap()
}

#[test]
fn carried_over_orders_keep_each_robots_order_and_fit_in_what_they_lack() {
    let mut checked = 0;
    for name in ["small_03", "medium_01", "medium_02", "large_01", "arc_medium_T12", "ind_large_T30"] {
        let problem = load(&bench_dir().join(format!("instances/{name}.json")));
        let (_, decoded) = best_rule(&problem);
        let plan = Plan::from_partial(&problem, &decoded);
        let same = Sequences::of_plan(&problem, &problem, &plan).expect("the plan's own orders time");
        // The plan keeps its orders, so their earliest timing ends no later.
        assert!(same.makespan <= plan.makespan + 1e-9, "{name}");
        let later = replanned_at(&problem, 1.0 / 3.0);
        for (event, changed) in [
            ("new task", with_new_task(&problem)),
            ("robot replaced", with_a_robot_replaced(&problem)),
            ("fixed", later),
        ] {
            let sequences = Sequences::of_plan(&changed, &problem, &plan)
                .unwrap_or_else(|| panic!("{name}, {event}: the orders do not fit"));
            let partial = sequences.partial();
            assert!(partial.is_complete(), "{name}, {event}");
            assert!((partial.makespan - sequences.makespan).abs() < 1e-9, "{name}, {event}");
            if event == "new task" {
                // More work in the same orders starts nothing earlier.
                assert!(sequences.makespan >= same.makespan - 1e-9, "{name}");
            }
            let new_plan = Plan::from_partial(&changed, &partial);
            assert_valid(&changed, &SolutionFile::new(&changed, &new_plan, 0.0, Status::Feasible, 0.0));
            for f in &changed.fixed {
                assert!(new_plan.robots[f.robot].iter().any(|&(j, s)| j == f.subtask && s == f.start));
            }
            // Each robot still there does its old work in the old order.
            for (old_robot, list) in plan.robots.iter().enumerate() {
                let id = &problem.robots[old_robot].id;
                let Some(r) = changed.robots.iter().position(|robot| &robot.id == id) else { continue };
                let now: Vec<&str> =
                    new_plan.robots[r].iter().map(|&(j, _)| changed.subtasks[j].id.as_str()).collect();
                let old: Vec<&str> = list.iter().map(|&(j, _)| problem.subtasks[j].id.as_str()).collect();
                let kept: Vec<&str> = now.iter().copied().filter(|id| old.contains(id)).collect();
                assert_eq!(kept, old, "{name}, {event}: robot {id}");
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 18);
}
