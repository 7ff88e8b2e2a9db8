//! End-to-end tests of `dexterc run` and `dexterc explain run.jsonl` on the
//! shipped scenario I: the executed trace checked here, apart from the
//! runtime's own checker, against the mission's rules and priorities; a
//! robot failure survived; scripted rejections that change what happens;
//! the simulator swapped mid-run; Ctrl-C; bad input.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use serde_json::Value;

mod common;

const INDUSTRIAL: &str = "missions/industrial_emergency.dx";

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn dexterc(args: &[&str]) -> Output {
    common::dexterc_in(root(), args, &[])
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn entries(log: &Path) -> Vec<Value> {
    std::fs::read_to_string(log).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

/// What the log says happened, read without the runtime's types.
#[derive(Default)]
struct Executed {
    /// Task instance to (first start, done).
    tasks: BTreeMap<String, (Option<f64>, Option<f64>)>,
    /// When each task instance was first named by an event.
    observed: BTreeMap<String, f64>,
    /// (robot, subtask, start, end) of every subtask that ended.
    runs: Vec<(String, String, f64, f64)>,
    failures: BTreeMap<String, f64>,
    event_kinds: Vec<String>,
}

fn executed(log: &[Value]) -> Executed {
    let mut x = Executed::default();
    let mut open: BTreeMap<String, (String, f64)> = BTreeMap::new();
    for e in log {
        let t = e["t"].as_f64().unwrap_or(0.0);
        match e["entry"].as_str().unwrap() {
            "events" => {
                for ev in e["events"].as_array().unwrap() {
                    let (kind, what) = (ev["kind"].as_str().unwrap(), ev["what"].as_str().unwrap());
                    x.event_kinds.push(kind.to_string());
                    x.observed.entry(what.to_string()).or_insert(t);
                    if kind == "robot failure" {
                        x.failures.insert(what.to_string(), t);
                    }
                }
            }
            "subtask" => {
                let (robot, subtask, task) = (
                    e["robot"].as_str().unwrap(),
                    e["subtask"].as_str().unwrap(),
                    e["task"].as_str().unwrap(),
                );
                let entry = x.tasks.entry(task.to_string()).or_default();
                match e["state"].as_str().unwrap() {
                    "started" => {
                        entry.0.get_or_insert(t);
                        open.insert(subtask.to_string(), (robot.to_string(), t));
                    }
                    "done" => {
                        let (robot, start) = open.remove(subtask).expect("a subtask ends after it starts");
                        x.runs.push((robot, subtask.to_string(), start, t));
                    }
                    "failed" => {
                        open.remove(subtask);
                    }
                    "task done" => entry.1 = Some(t),
                    _ => {}
                }
            }
            _ => {}
        }
    }
    x
}

impl Executed {
    fn start(&self, task: &str) -> f64 {
        self.tasks.get(task).and_then(|t| t.0).unwrap_or_else(|| panic!("{task} never started"))
    }

    /// `first` started no later than `then`, wherever the rule applied
    /// (both known before `then` started).
    fn before(&self, first: &str, then: &str) {
        let (Some(a), Some(b)) = (self.observed.get(first), self.observed.get(then)) else { return };
        if a.max(*b) <= self.start(then) {
            assert!(
                self.start(first) <= self.start(then) + 1e-9,
                "{first} (started {}) must start before {then} (started {})",
                self.start(first),
                self.start(then)
            );
        }
    }
}

/// `dexterc run` in the background, its stderr kept.
fn spawn_run(args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_dexterc"))
        .current_dir(root())
        .args(args)
        .env("NO_COLOR", "1")
        .env("DEXTER_RUNS", common::runs_folder())
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until the log being written reaches simulated time `t`.
fn wait_until(log: &Path, t: f64) {
    let waited = std::time::Instant::now();
    while !reached(log, t) {
        assert!(waited.elapsed() < Duration::from_secs(60), "the run did not get going");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Whether a log being written has an entry at `t` or later.
fn reached(log: &Path, t: f64) -> bool {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    text.lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .any(|e| e["t"].as_f64().is_some_and(|x| x >= t))
}

/// Scenario I run to the end: the output, the log, the metrics and the
/// folder holding them.
fn run_scenario_i(name: &str, extra: &[&str]) -> (Output, Vec<Value>, Value, common::Scratch) {
    let dir = common::Scratch::new(name);
    let (log, metrics) = (dir.join("run.jsonl"), dir.join("metrics.json"));
    let mut args = vec![
        "run",
        INDUSTRIAL,
        "--seed",
        "7",
        "--log",
        log.to_str().unwrap(),
        "--metrics",
        metrics.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = dexterc(&args);
    let entries = entries(&log);
    let metrics: Value = serde_json::from_str(&std::fs::read_to_string(&metrics).unwrap()).unwrap();
    (out, entries, metrics, dir)
}

#[test]
fn scenario_i_runs_to_the_end_and_keeps_every_temporal_rule() {
    let (out, log, metrics, _) = run_scenario_i("scenario-i", &[]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(metrics["success"], true, "{metrics:#}");
    let x = executed(&log);
    // Every task the run learnt of was done: nominal ones and each hazard's.
    for task in [
        "explore",
        "inspect",
        "report",
        "restore_power",
        "extinguish(fire_a)",
        "extinguish(fire_b)",
        "rescue(victim_a)",
        "rescue(victim_b)",
        "rescue(victim_c)",
        "seal_leak(leak_a)",
        "contain_spill(spill_a)",
        "report#2", // the operator asks for another report at 120 s
    ] {
        assert!(
            x.tasks.get(task).is_some_and(|t| t.1.is_some()),
            "{task} was not done: {:?}",
            x.tasks.get(task)
        );
    }
    assert_eq!(metrics["tasks_completed"], metrics["tasks_known"]);
    // The kinds of event the scenario's timeline makes.
    for kind in [
        "new task type",
        "new task instance",
        "new priority instance",
        "new feature type",
        "new feature instance",
        "delay over",
        "robot failure",
    ] {
        assert!(x.event_kinds.iter().any(|k| k == kind), "no `{kind}` event: {:?}", x.event_kinds);
    }
    // The mission's words, on the executed trace.
    x.before("inspect", "report");
    x.before("inspect", "report#2");
    x.before("inspect", "restore_power");
    for fire in ["extinguish(fire_a)", "extinguish(fire_b)"] {
        x.before("seal_leak(leak_a)", fire); // gas feeds fires
        x.before("rescue(victim_a)", fire); // a severe victim first
    }
    x.before("extinguish(fire_a)", "extinguish(fire_b)"); // large before small
    x.before("rescue(victim_a)", "rescue(victim_b)"); // severe before mild
    x.before("rescue(victim_a)", "rescue(victim_c)");
    // No robot does two things at once, and a lost robot does nothing more.
    let mut by_robot: BTreeMap<&str, Vec<(f64, f64)>> = BTreeMap::new();
    for (robot, _, start, end) in &x.runs {
        by_robot.entry(robot).or_default().push((*start, *end));
    }
    for (robot, mut runs) in by_robot {
        runs.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert!(runs.windows(2).all(|w| w[0].1 <= w[1].0 + 1e-9), "{robot} overlaps itself: {runs:?}");
    }
    let lost = x.failures.get("firefighting_ugv_2").copied().expect("the scenario fails a robot");
    assert!(
        !x.runs.iter().any(|(robot, _, start, _)| robot == "firefighting_ugv_2" && *start >= lost),
        "the lost robot kept working"
    );
    // The log ends with the metrics the file holds.
    let last = log.last().unwrap();
    assert_eq!(last["entry"], "end");
    assert_eq!(last["metrics"], metrics);
    assert!(metrics["llm_queries"] == 0 && metrics["plan_time"]["reschedule"]["runs"].as_u64().unwrap() >= 8);
    let stderr = text(&out.stderr);
    assert!(stderr.contains("mission accomplished"), "{stderr}");
}

#[test]
fn the_run_log_replays_with_explain_even_cut_short() {
    let (out, _, _, dir) = run_scenario_i("explain", &[]);
    let log = dir.join("run.jsonl");
    assert!(out.status.success(), "{}", text(&out.stderr));
    let shown = dexterc(&["explain", log.to_str().unwrap()]);
    assert!(shown.status.success(), "{}", text(&shown.stderr));
    let page = text(&shown.stdout);
    for needle in [
        "run of missions/industrial_emergency.dx",
        "robot failure: firefighting_ugv_2",
        "new feature type: sand_heap",
        "reschedule (",
        "done: extinguish(fire_a)",
        "what each robot did",
        "end: every task is done",
    ] {
        assert!(page.contains(needle), "`{needle}` missing from:\n{page}");
    }
    // One Gantt row per robot, the lost one marked.
    let rows: Vec<&str> = page.lines().filter(|l| l.contains(" |") && l.ends_with('|')).collect();
    assert_eq!(rows.len(), 8, "{page}");
    assert!(rows.iter().any(|r| r.contains("firefighting_ugv_2") && r.contains('x')));
    // A run cut short still explains itself.
    let whole = std::fs::read_to_string(&log).unwrap();
    let half: String = whole.lines().take(whole.lines().count() / 2).map(|l| format!("{l}\n")).collect();
    let cut = log.with_file_name("cut.jsonl");
    std::fs::write(&cut, half).unwrap();
    let shown = dexterc(&["explain", cut.to_str().unwrap()]);
    assert!(shown.status.success(), "{}", text(&shown.stderr));
    assert!(text(&shown.stdout).contains("what each robot did"));
    // A broken line is named.
    std::fs::write(&cut, format!("{}\n{{\"entry\": \"nonsense\"}}\n", whole.lines().next().unwrap()))
        .unwrap();
    let shown = dexterc(&["explain", cut.to_str().unwrap()]);
    assert_eq!(shown.status.code(), Some(2));
    assert!(text(&shown.stderr).contains("line 2"), "{}", text(&shown.stderr));
}

#[test]
fn scripted_rejections_change_what_the_fleet_does() {
    // Left alone, both manipulation drones survey.
    let (out, log, _, _) = run_scenario_i("auto", &[]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let on_uav_1 = |log: &[Value]| {
        executed(log)
            .runs
            .iter()
            .filter(|(r, s, _, _)| r == "manipulation_uav_1" && s.starts_with("explore/"))
            .count()
    };
    assert!(on_uav_1(&log) > 0, "the test needs manipulation_uav_1 to survey when left alone");
    // The operator keeps manipulation_uav_1 off the survey, and refuses the
    // first reported outcome.
    let dir = common::Scratch::new("script");
    let script = dir.join("decisions.txt");
    std::fs::write(
        &script,
        "# keep one drone free for inspection\nschedule 1: forbid manipulation_uav_1 explore -- keep it for inspection\n\
         execution 1: reject the camera still shows smoke\n",
    )
    .unwrap();
    let (out, log, metrics, _) =
        run_scenario_i("scripted", &["--approve", "script", script.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(metrics["success"], true);
    assert_eq!(on_uav_1(&log), 0, "the forbidden robot surveyed");
    let reviews: Vec<&Value> =
        log.iter().filter(|e| e["entry"] == "review" && e["decision"] != "approve").collect();
    assert_eq!(reviews.len(), 2, "{reviews:?}");
    assert_eq!(reviews[0]["decision"], "reject: forbid manipulation_uav_1 explore");
    assert_eq!(reviews[0]["reason"], "keep it for inspection");
    assert_eq!(reviews[1]["gate"], "execution");
    // The refused outcome is done again.
    let redo =
        log.iter().find(|e| e["entry"] == "subtask" && e["state"] == "redo").expect("a subtask to redo");
    let subtask = redo["subtask"].as_str().unwrap();
    let starts =
        log.iter().filter(|e| e["entry"] == "subtask" && e["subtask"] == subtask && e["state"] == "started");
    assert_eq!(starts.count(), 2, "{subtask} should run twice");
}

#[test]
fn the_simulator_is_swapped_mid_run_and_keeps_its_world() {
    let dir = common::Scratch::new("swap");
    let wasm = dir.join("grid-world.wasm");
    std::fs::write(&wasm, dexter_plugins::GRID_WORLD.wasm).unwrap();
    let log = dir.join("run.jsonl");
    let child = spawn_run(&[
        "run",
        INDUSTRIAL,
        "--sim",
        wasm.to_str().unwrap(),
        "--pace",
        "60",
        "--log",
        log.to_str().unwrap(),
    ]);
    // Wait until the world has run a while, then put a new build in place:
    // the same simulator with a custom section of its own (a new hash).
    wait_until(&log, 40.0);
    let mut build = dexter_plugins::GRID_WORLD.wasm.to_vec();
    let (name, payload) = (b"dexter-test-build", b"2");
    build.push(0);
    build.push((1 + name.len() + payload.len()) as u8);
    build.push(name.len() as u8);
    build.extend_from_slice(name);
    build.extend_from_slice(payload);
    let next = dir.join("next.wasm");
    std::fs::write(&next, &build).unwrap();
    std::fs::rename(&next, &wasm).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let log = entries(&log);
    let swap = log
        .iter()
        .find(|e| e["entry"] == "world")
        .unwrap_or_else(|| panic!("no swap in the log: {}", text(&out.stderr)));
    assert!(swap["message"].as_str().unwrap().contains("swapped in, the world carried over"), "{swap}");
    // The world went on where it was: time only moves forward, and the
    // run ends with everything done.
    let times: Vec<f64> = log.iter().filter_map(|e| e["t"].as_f64()).collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "{times:?}");
    assert!(swap["t"].as_f64().unwrap() > 30.0);
    assert_eq!(log.last().unwrap()["metrics"]["success"], true);
}

#[test]
fn ctrl_c_ends_the_run_with_the_log_and_metrics_written() {
    let dir = common::Scratch::new("interrupt");
    let (log, metrics) = (dir.join("run.jsonl"), dir.join("metrics.json"));
    let child = spawn_run(&[
        "run",
        INDUSTRIAL,
        "--pace",
        "20",
        "--log",
        log.to_str().unwrap(),
        "--metrics",
        metrics.to_str().unwrap(),
    ]);
    wait_until(&log, 13.0);
    let killed = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(killed.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130), "an interrupted run says so: {}", text(&out.stderr));
    let last = entries(&log).pop().unwrap();
    assert_eq!(last["entry"], "end");
    assert_eq!(last["reason"], "interrupted");
    let metrics: Value = serde_json::from_str(&std::fs::read_to_string(&metrics).unwrap()).unwrap();
    assert_eq!(metrics["success"], false);
    assert!(metrics["sim_time_s"].as_f64().unwrap() < 200.0);
}

#[test]
fn bad_input_is_reported_without_a_run() {
    let dir = common::Scratch::new("bad");
    let scenario: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("missions/scenarios/industrial_I.json")).unwrap(),
    )
    .unwrap();
    let mut broken = scenario.clone();
    broken["robots"][0]["name"] = "manipulation_uav_9".into();
    broken["features"][0]["kind"] = "volcano".into();
    broken["skills"].as_object_mut().unwrap().remove("spray_water");
    let path = dir.join("broken.json");
    std::fs::write(&path, broken.to_string()).unwrap();
    let log = dir.join("never.jsonl");
    let out =
        dexterc(&["run", INDUSTRIAL, "--scenario", path.to_str().unwrap(), "--log", log.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = text(&out.stderr);
    for needle in [
        "`manipulation_uav_9` is not a robot of the mission's fleet",
        "the mission's robot `manipulation_uav_1` is not in the scenario",
        "unknown feature kind `volcano`",
        "lacks skills the mission's strategies use: spray_water",
    ] {
        assert!(stderr.contains(needle), "`{needle}` missing:\n{stderr}");
    }
    assert!(!log.exists(), "nothing is written for a run that never started");
    // The simulator's own refusals come through too.
    let mut outside = scenario.clone();
    outside["grid"]["cell_m"] = 0.into();
    std::fs::write(&path, outside.to_string()).unwrap();
    let out = dexterc(&["run", INDUSTRIAL, "--scenario", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("the simulator refuses the scenario"), "{}", text(&out.stderr));
    // Decisions scripts, options and missing scenarios.
    let script = dir.join("bad.txt");
    std::fs::write(&script, "schedule 1: approve\nplan 2: approve\n").unwrap();
    let out = dexterc(&["run", INDUSTRIAL, "--approve", "script", script.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("line 2: no gate `plan`"), "{}", text(&out.stderr));
    let out = dexterc(&["run", INDUSTRIAL, "--approve", "sometimes"]);
    assert_eq!(out.status.code(), Some(2));
    let out = dexterc(&["run", INDUSTRIAL, "--until", "-1"]);
    assert_eq!(out.status.code(), Some(2));
    let out = dexterc(&["run", "missions/examples/hello.dx"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("no scenario for"), "{}", text(&out.stderr));
}

#[test]
fn scenario_ii_and_the_start_of_a_long_trial() {
    let dir = common::Scratch::new("arctic");
    let metrics_path = dir.join("metrics.json");
    let read =
        || -> Value { serde_json::from_str(&std::fs::read_to_string(&metrics_path).unwrap()).unwrap() };
    let out = dexterc(&[
        "run",
        "missions/arctic_protection.dx",
        "--seed",
        "3",
        "--metrics",
        metrics_path.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let m = read();
    assert_eq!(m["success"], true, "{m:#}");
    assert!(m["tasks_completed"].as_u64().unwrap() >= 15, "{m:#}");
    for kind in
        ["new feature type", "new feature instance", "delay over", "robot failure", "new priority instance"]
    {
        assert!(m["events"][kind].as_u64().unwrap_or(0) >= 1, "no `{kind}` in scenario II: {m:#}");
    }
    // The mono trial's first 1 500 s: tasks keep coming and getting done;
    // at the cut only the ones under way are left.
    let out = dexterc(&[
        "run",
        "missions/trials/mono.dx",
        "--until",
        "1500",
        "--metrics",
        metrics_path.to_str().unwrap(),
    ]);
    // 0 when nothing was under way at the cut, 1 otherwise.
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", text(&out.stderr));
    let m = read();
    let (done, known) = (m["tasks_completed"].as_u64().unwrap(), m["tasks_known"].as_u64().unwrap());
    assert!(done >= 20 && known - done <= 8, "{done} of {known} done by 1 500 s");
    let violations = m["violations"].as_array().unwrap();
    assert!(violations.iter().all(|v| v.as_str().unwrap().ends_with("was not completed")), "{violations:?}");
    assert_eq!(m["sim_time_s"], 1500.0);
}

#[test]
fn ask_reads_decisions_from_the_terminal_and_stops_when_input_ends() {
    use std::io::Write;
    let dir = common::Scratch::new("ask");
    let log = dir.join("run.jsonl");
    let mut child = spawn_run(&["run", INDUSTRIAL, "--approve", "ask", "--log", log.to_str().unwrap()]);
    // The first review (the task DAG) gets a typo, then an approval; the
    // second (the strategies) a drop; then the input ends.
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"aprove\napprove\ndrop explore 2 -- ground vehicles stay south\n")
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("--- comprehend review 1"), "{stderr}");
    assert!(stderr.contains("expected `approve`"), "the typo is explained: {stderr}");
    assert!(stderr.contains("no more input"), "{stderr}");
    let log = entries(&log);
    let decisions: Vec<(&str, &str)> = log
        .iter()
        .filter(|e| e["entry"] == "review")
        .map(|e| (e["gate"].as_str().unwrap(), e["decision"].as_str().unwrap()))
        .collect();
    assert_eq!(
        decisions[..2],
        [("comprehend", "approve"), ("generate", "reject: drop explore 2")],
        "{decisions:?}"
    );
    assert_eq!(log.last().unwrap()["reason"], "interrupted");
}
