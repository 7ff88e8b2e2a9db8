//! `dexterc run`: a mission against a world simulator plugin, with the
//! event loop of `dexter_runtime::run`, and `--approve ask` at the
//! terminal. The loop runs on a blocking thread of a tokio runtime whose
//! other job is Ctrl-C: the run then ends at the next step, log and
//! metrics written.

use std::collections::BTreeMap;
use std::io::{BufRead, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use dexter_compiler::model::Model;
use dexter_compiler::source::SourceMap;
use dexter_host::simulator::{self as sim, SimulatorPlugin};
use dexter_host::watch::Watcher;
use dexter_host::{ErrorKind, Grant, Host, Limits, PluginError, Sandbox};
use dexter_runtime::generate::{Config, Generator};
use dexter_runtime::run::journal::Entry;
use dexter_runtime::run::metrics::Metrics;
use dexter_runtime::run::safety::MissionCheck;
use dexter_runtime::run::verify::{Approver, AutoApprove, Decision, Review, Script};
use dexter_runtime::run::world::{
    Command, CommandKind, Detection, Observations, Saved, SubtaskState, SubtaskStatus, World, WorldError,
};
use dexter_runtime::run::{self, Names, Options, Run, Setup};
use dexter_runtime::scene::{Scene, Site};

use crate::plan::LlmChoice;

/// What `dexterc run` was asked.
pub struct RunArgs<'a> {
    pub mission: &'a Path,
    pub scenario: Option<&'a Path>,
    pub llm: &'a str,
    pub sim: &'a str,
    pub approve: &'a [String],
    pub seed: Option<u64>,
    /// Run to this time; `None`: until quiet, at most an hour.
    pub until: Option<f64>,
    pub step: f64,
    pub plan_time: f64,
    pub pace: f64,
    pub log: Option<&'a Path>,
    /// Where the MCAP recording goes.
    pub record: Record<'a>,
    /// Serve the recording's channels live (Foxglove's WebSocket protocol) on this address.
    pub live: Option<&'a str>,
    pub metrics: Option<&'a Path>,
    pub greedy: bool,
    pub generate_every_event: bool,
    /// Print nothing (for `dexterc eval`).
    pub quiet: bool,
    /// The robots are agents on the network (`--fleet zenoh|ros2`), not the simulator's.
    pub link: Option<LinkArgs>,
}

/// Where a run's recording goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Record<'a> {
    /// A new file in the runs folder (`$DEXTER_RUNS`, else `runs`); a run
    /// that cannot write it goes on without, with a warning.
    Default,
    To(&'a Path),
    Off,
}

/// How `dexterc run --fleet zenoh|ros2` reaches the robots' agents.
#[cfg_attr(not(feature = "fleet"), allow(dead_code))]
pub struct LinkArgs {
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    /// Seconds to wait for every robot's agent before starting without it.
    pub join_timeout: f64,
    /// Over ROS 2 topics, not dexter's own keys.
    pub ros2: bool,
}

/// Exit codes: 0 the run succeeded, 1 it ran but the mission was not
/// accomplished (or the mission has errors), 2 unusable input, 130 it was
/// interrupted (Ctrl-C).
pub fn run(model: &Model, sources: &SourceMap, args: &RunArgs) -> ExitCode {
    match execute(model, sources, args) {
        Ok(metrics) if metrics.ended == "interrupted" => ExitCode::from(130),
        Ok(metrics) if metrics.success => ExitCode::SUCCESS,
        Ok(_) => ExitCode::from(1),
        Err((code, message)) => {
            eprintln!("error: {message}");
            ExitCode::from(code)
        }
    }
}

/// An exit code and a message.
pub type Failure = (u8, String);

/// One run, as `args` say; its metrics.
pub fn execute(model: &Model, sources: &SourceMap, args: &RunArgs) -> Result<Metrics, Failure> {
    if args.until.is_some_and(|u| !(u.is_finite() && u > 0.0)) {
        return Err((2, "--until must be a positive number of seconds".into()));
    }
    if !(args.step.is_finite() && args.step > 0.0 && args.step <= 60.0) {
        return Err((2, "--step must be a number of seconds in (0, 60]".into()));
    }
    if !(args.pace.is_finite() && args.pace >= 0.0) {
        return Err((
            2,
            "--pace must be a non-negative number (simulated seconds per second; 0 for as fast as it goes)"
                .into(),
        ));
    }
    if !(args.plan_time.is_finite() && args.plan_time >= 0.0) {
        return Err((2, "--plan-time must be a non-negative number of seconds".into()));
    }
    if let Some(path) = args.metrics {
        let folder = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        if !folder.is_dir() {
            return Err((2, format!("cannot write `{}`: no folder `{}`", path.display(), folder.display())));
        }
    }
    let stop = Arc::new(AtomicBool::new(false));
    let mut approver = approver(args.approve, &stop)?;
    let choice = LlmChoice::parse(args.llm).map_err(|e| (2, e))?;
    let scenario_path = match args.scenario {
        Some(path) => path.to_path_buf(),
        None => default_scenario(args.mission).map_err(|e| (2, e))?,
    };
    let site = Site::initial(model);
    let scenario = Scenario::read(&scenario_path, model, &site, args.seed).map_err(|e| (2, e))?;
    let dag = crate::compile::task_dag(model, sources).map_err(|e| (1, e))?;
    let relations = dexter_runtime::ground::relations(&dag);
    let (ltl, lowered) = crate::compile::lowered(model).map_err(|e| (1, e))?;
    let checker = dexter_compiler::trace::TraceChecker::new(ltl, &lowered, 20_000)
        .map_err(|e| (1, format!("the mission checker: {}", crate::compile::translation_message(e))))?;
    let check = MissionCheck::new(checker, &lowered);
    // The every-event baseline asks afresh each time: no cache, no skip, no budget.
    let config = if args.generate_every_event {
        Config { cache: false, budget: None, ..Config::default() }
    } else {
        Config { budget: model.policy.llm_budget, ..Config::default() }
    };
    let generator = match choice.open(Some(model)).map_err(|e| (2, e))? {
        None => Generator::rules(model),
        Some(provider) => Generator::with_provider(model, provider, config),
    };
    let mut world: Box<dyn World> = match &args.link {
        None => Box::new(SimWorld::open(args.sim, &scenario.text, args.pace).map_err(|e| (2, e))?),
        Some(link) => fleet_world(link, args, &site, &scenario.text)?,
    };
    let options = Options {
        seed: args.seed.unwrap_or(0),
        until: args.until.unwrap_or(3600.0),
        idle_stop: if args.until.is_some() { f64::INFINITY } else { Options::default().idle_stop },
        step: args.step,
        plan_time: Duration::from_secs_f64(args.plan_time),
        greedy: args.greedy,
        generate_every_event: args.generate_every_event,
        ..Options::default()
    };
    let names = Names {
        mission: args.mission.display().to_string(),
        scenario: scenario_path.display().to_string(),
        llm: args.llm.to_string(),
    };
    if let Record::To(path) = args.record
        && Some(path) == args.log
    {
        return Err((2, "--record and --log name the same file".into()));
    }
    // Every output opened before any is written.
    let mut log = match args.log {
        Some(path) => Some(std::io::BufWriter::new(
            std::fs::File::create(path)
                .map_err(|e| (2, format!("cannot write `{}`: {e}", path.display())))?,
        )),
        None => None,
    };
    // The default recording is a convenience: without it the run goes on.
    let unrecorded =
        |why: String| eprintln!("warning: not recording this run: {why} (--no-record says so quietly)");
    let default_path = match args.record {
        Record::Default if cfg!(feature = "record") => {
            new_recording_path(args.mission).map_err(unrecorded).ok()
        }
        _ => None,
    };
    let mut record_path = match args.record {
        Record::To(path) => Some(path),
        _ => default_path.as_deref(),
    };
    let recorder = match (record_path, args.live) {
        (None, None) => None,
        (path, live) => match recorder(path, live, &site, &dag, args.quiet) {
            Ok(recorder) => Some(recorder),
            Err((_, why)) if default_path.is_some() && live.is_none() => {
                unrecorded(why);
                record_path = None;
                None
            }
            Err(failure) => return Err(failure),
        },
    };
    if let Some(recorder) = &recorder {
        world = recorded(world, recorder);
    }
    let requests = scenario.requests.clone();
    let setup = Setup { model, dag, relations, check, generator, site, options, names, requests };
    let mut log_failed = None;
    let terminal = std::io::stderr().is_terminal() && !args.quiet;
    let quiet = args.quiet;
    let mut journal = |entry: &Entry| {
        if let Some(out) = log.as_mut() {
            let line = serde_json::to_string(entry).unwrap_or_default();
            if let Err(e) = writeln!(out, "{line}").and_then(|()| out.flush()) {
                log_failed.get_or_insert(e.to_string());
            }
        }
        if !quiet {
            narrate(entry, terminal);
        }
        record(&recorder, entry);
    };
    if !quiet {
        eprintln!(
            "run: {} on {} ({} robots), llm {}, approve {}",
            args.mission.display(),
            scenario_path.display(),
            setup.site.robots.len(),
            args.llm,
            approver.name()
        );
    }
    // Ctrl-C on the runtime's one worker; the loop runs on this thread.
    // A second Ctrl-C ends the process at once.
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_io()
        .build()
        .map_err(|e| (2, format!("cannot start the runtime: {e}")))?;
    let flag = stop.clone();
    runtime.spawn(async move {
        while tokio::signal::ctrl_c().await.is_ok() {
            if flag.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!("\ninterrupted: ending the run after this step (Ctrl-C again to quit now)");
        }
    });
    let stopped = stop.clone();
    let mut progress = |p: &run::Progress| {
        if terminal {
            eprint!(
                "\r  t = {:>7.0} s   tasks {:>3}/{:<3} done   {:>2} robots busy   {:>4} events ",
                p.time, p.tasks_done, p.tasks_known, p.running, p.events
            );
        }
    };
    let metrics = Run::new(setup, approver.as_mut(), &mut journal).run(
        world.as_mut(),
        &|| stopped.load(Ordering::SeqCst),
        &mut progress,
    );
    if terminal {
        eprintln!();
    }
    if let Some(e) = log_failed {
        eprintln!("warning: the run log could not be written completely: {e}");
    }
    drop(world);
    if let Some(e) = finish_recording(recorder, record_path) {
        eprintln!("warning: the recording could not be written completely: {e}");
    }
    if !quiet {
        eprint!("{}", summary(&metrics));
        if let Some(path) = record_path {
            eprintln!("recorded: {} (dexterc explain reads it; Foxglove opens it)", path.display());
        }
    }
    if let Some(path) = args.metrics {
        let text = serde_json::to_string_pretty(&metrics).map_err(|e| (2, e.to_string()))?;
        crate::schedule::write_atomically(path, &(text + "\n"))
            .map_err(|e| (2, format!("cannot write `{}`: {e}", path.display())))?;
    }
    Ok(metrics)
}

/// A new file for this run's recording in the runs folder: the mission's
/// name and the UTC time it started, numbered if that is taken; why not,
/// when the folder cannot be made or every number is taken.
fn new_recording_path(mission: &Path) -> Result<PathBuf, String> {
    let folder = std::env::var_os("DEXTER_RUNS").map_or_else(|| PathBuf::from("runs"), PathBuf::from);
    std::fs::create_dir_all(&folder).map_err(|e| format!("cannot make `{}`: {e}", folder.display()))?;
    let stem = mission.file_stem().map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
    let stamp = utc_stamp(std::time::SystemTime::now());
    (1..1000)
        .map(|n| if n == 1 { format!("{stem}-{stamp}.mcap") } else { format!("{stem}-{stamp}-{n}.mcap") })
        .map(|name| folder.join(name))
        .find(|path| !path.exists())
        .ok_or_else(|| format!("`{}` holds a thousand recordings of this second", folder.display()))
}

/// `YYYYMMDD-HHMMSS` in UTC.
fn utc_stamp(time: std::time::SystemTime) -> String {
    let seconds = time.duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rest) = ((seconds / 86_400) as i64, seconds % 86_400);
    let (year, month, day) = civil_date(days);
    format!("{year:04}{month:02}{day:02}-{:02}{:02}{:02}", rest / 3600, rest / 60 % 60, rest % 60)
}

/// The proleptic Gregorian date `days` after 1970-01-01: count in 400-year
/// eras of 146 097 days from 0000-03-01, so that leap days end each year.
fn civil_date(days: i64) -> (i64, u32, u32) {
    let shifted = days + 719_468;
    let era = shifted.div_euclid(146_097);
    let day_of_era = shifted.rem_euclid(146_097);
    let year_of_era = (day_of_era - day_of_era / 1460 + day_of_era / 36_524 - day_of_era / 146_096) / 365;
    let day_of_year = day_of_era - (365 * year_of_era + year_of_era / 4 - year_of_era / 100);
    let month_from_march = (5 * day_of_year + 2) / 153;
    let day = (day_of_year - (153 * month_from_march + 2) / 5 + 1) as u32;
    let month = if month_from_march < 10 { month_from_march + 3 } else { month_from_march - 9 } as u32;
    let year = year_of_era + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

#[cfg(feature = "record")]
type Recording = crate::record::Shared;
#[cfg(not(feature = "record"))]
type Recording = ();

#[cfg(feature = "record")]
fn recorder(
    path: Option<&Path>,
    live: Option<&str>,
    site: &Site,
    dag: &dexter_compiler::dag::TaskDag,
    quiet: bool,
) -> Result<Recording, Failure> {
    let robots: Vec<_> =
        site.robots.iter().map(|r| (r.id.clone(), r.robot_type.clone(), r.position)).collect();
    let features: Vec<_> = site.features.iter().map(|f| (f.id.clone(), f.kind.clone(), f.position)).collect();
    let live = match live {
        Some(address) => {
            let server = crate::live::Server::start(address).map_err(|e| (2, e))?;
            if !quiet {
                eprintln!(
                    "live: Foxglove WebSocket on ws://{} ({})",
                    server.address,
                    crate::live::SUBPROTOCOL
                );
            }
            Some(server)
        }
        None => None,
    };
    let recorder = crate::record::Recorder::create(path, live, &robots, &features, &dag.to_json())
        .map_err(|e| (2, e))?;
    Ok(recorder.shared())
}

#[cfg(not(feature = "record"))]
fn recorder(
    _: Option<&Path>,
    _: Option<&str>,
    _: &Site,
    _: &dexter_compiler::dag::TaskDag,
    _: bool,
) -> Result<Recording, Failure> {
    Err((2, "this build of dexterc cannot record (it was built without the `record` feature)".into()))
}

#[cfg(feature = "record")]
fn recorded(world: Box<dyn World>, recorder: &Recording) -> Box<dyn World> {
    Box::new(crate::record::Recorded { world, recorder: recorder.clone() })
}

#[cfg(not(feature = "record"))]
fn recorded(world: Box<dyn World>, _: &Recording) -> Box<dyn World> {
    world
}

#[cfg(feature = "record")]
fn record(recorder: &Option<Recording>, entry: &Entry) {
    if let Some(recorder) = recorder {
        recorder.borrow_mut().entry(entry);
    }
}

#[cfg(not(feature = "record"))]
fn record(_: &Option<Recording>, _: &Entry) {}

/// Ends the recording; the error that kept it from being complete, if any.
#[cfg(feature = "record")]
fn finish_recording(recorder: Option<Recording>, path: Option<&Path>) -> Option<String> {
    let recorder = recorder?;
    let Ok(recorder) = std::rc::Rc::try_unwrap(recorder) else {
        return Some("the recorder is still in use".into());
    };
    let path = path.map(|p| p.display().to_string()).unwrap_or_default();
    recorder.into_inner().finish().err().map(|e| format!("`{path}`: {e}"))
}

#[cfg(not(feature = "record"))]
fn finish_recording(_: Option<Recording>, _: Option<&Path>) -> Option<String> {
    None
}

/// The robots' agents on the network as the run's world. The mission's key
/// on the link is its file name; a fleet runs in real time (`--pace`
/// simulated seconds per second, 1 unless given).
#[cfg(feature = "fleet")]
fn fleet_world(
    link: &LinkArgs,
    args: &RunArgs,
    site: &Site,
    scenario: &str,
) -> Result<Box<dyn World>, Failure> {
    let mission = args.mission.file_stem().and_then(|s| s.to_str()).unwrap_or("mission");
    let robots = site.robots.iter().map(|r| r.id.clone()).collect();
    let pace = if args.pace > 0.0 { args.pace } else { 1.0 };
    crate::fleet::open(link, mission, robots, pace, scenario, args.quiet).map_err(|e| (2, e))
}

#[cfg(not(feature = "fleet"))]
fn fleet_world(_: &LinkArgs, _: &RunArgs, _: &Site, _: &str) -> Result<Box<dyn World>, Failure> {
    Err((2, "this build of dexterc has no fleet link (it was built without the `fleet` feature)".into()))
}

/// A short line per event batch, review and world message, on stderr.
fn narrate(entry: &Entry, terminal: bool) {
    let line = match entry {
        Entry::Events { t, events, modules, refused, warnings, .. } => {
            let what: Vec<String> = events.iter().map(|e| format!("{} {}", e.kind, e.what)).collect();
            let ran: Vec<String> = modules.iter().map(|m| format!("{} {:.0} ms", m.module, m.ms)).collect();
            let mut line = format!("{t:>7.1} s  {}  -> {}", what.join(", "), ran.join(", "));
            if let Some(why) = refused {
                line.push_str(&format!("\n           plan refused: {why}"));
            }
            for w in warnings {
                line.push_str(&format!("\n           warning: {w}"));
            }
            line
        }
        Entry::Review { t, gate, occurrence, by, decision, reason }
            if decision != "approve" || by != "auto" =>
        {
            format!("{t:>7.1} s  {gate} review {occurrence} ({by}): {decision} {reason}")
        }
        Entry::World { t, message } => format!("{t:>7.1} s  world: {message}"),
        _ => return,
    };
    if terminal {
        eprint!("\r\x1b[K");
    }
    eprintln!("{line}");
}

pub fn summary(m: &Metrics) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "{}: {}/{} tasks, {} subtasks done in {:.0} s simulated ({:.2} s wall); SPL {:.2}; {} LLM queries\n",
        if m.success { "mission accomplished" } else { "mission not accomplished" },
        m.tasks_completed,
        m.tasks_known,
        m.subtasks_completed,
        m.sim_time_s,
        m.wall_time_s,
        m.spl,
        m.llm_queries
    ));
    for (module, time) in &m.plan_time {
        out.push_str(&format!(
            "  {module:<11} {:>4} runs, mean {:>7.1} ms, max {:>7.1} ms\n",
            time.runs,
            time.mean_ms(),
            time.max_ms
        ));
    }
    if m.refused_plans > 0 {
        out.push_str(&format!("  {} plans refused by the safety net\n", m.refused_plans));
    }
    if !m.robots_failed.is_empty() {
        out.push_str(&format!("  robots lost: {}\n", m.robots_failed.join(", ")));
    }
    for v in m.violations.iter().take(10) {
        out.push_str(&format!("  - {v}\n"));
    }
    if m.violations.len() > 10 {
        out.push_str(&format!("  ... and {} more\n", m.violations.len() - 10));
    }
    out
}

// ------------------------------------------------------------ approvers

fn approver(words: &[String], stop: &Arc<AtomicBool>) -> Result<Box<dyn Approver>, Failure> {
    match words {
        [] => Ok(Box::new(AutoApprove)),
        [mode] if mode == "auto" => Ok(Box::new(AutoApprove)),
        [mode] if mode == "ask" => Ok(Box::new(Ask { stop: stop.clone() })),
        [mode, file] if mode == "script" => {
            let text =
                std::fs::read_to_string(file).map_err(|e| (2, format!("cannot read `{file}`: {e}")))?;
            Ok(Box::new(Script::parse(&text).map_err(|e| (2, format!("`{file}`: {e}")))?))
        }
        [mode] if mode == "script" => {
            Err((2, "--approve script needs the decisions file: --approve script FILE".into()))
        }
        _ => Err((2, format!("--approve {}: expected `auto`, `ask` or `script FILE`", words.join(" ")))),
    }
}

/// The terminal prompt: the review on stderr, a decision line from stdin.
struct Ask {
    stop: Arc<AtomicBool>,
}

impl Approver for Ask {
    fn review(&mut self, review: &Review) -> Decision {
        let mut stderr = std::io::stderr();
        let _ = writeln!(
            stderr,
            "\n--- {} review {} at {:.1} s ---\n{}",
            review.gate.name(),
            review.occurrence,
            review.time,
            review.summary.trim_end()
        );
        let stdin = std::io::stdin();
        loop {
            let _ =
                write!(stderr, "approve | reject REASON | forbid ROBOT TASK | pin TASK N | drop TASK N > ");
            let _ = stderr.flush();
            let mut line = String::new();
            match stdin.lock().read_line(&mut line) {
                Ok(0) | Err(_) => {
                    let _ = writeln!(stderr, "\nno more input: approving this step and ending the run");
                    self.stop.store(true, Ordering::SeqCst);
                    return Decision::Approve;
                }
                Ok(_) => {}
            }
            match Decision::parse(&line) {
                Ok(decision) => return decision,
                Err(e) => {
                    let _ = writeln!(stderr, "{e}");
                }
            }
        }
    }

    fn name(&self) -> &'static str {
        "ask"
    }
}

// ------------------------------------------------------------ the scenario

/// The scenario (`*.json` in `scenarios/` beside the mission, or beside it)
/// whose `mission` field names the mission.
pub fn default_scenario(mission: &Path) -> Result<PathBuf, String> {
    let folder = mission.parent().unwrap_or(Path::new("."));
    let mut found = Vec::new();
    let mission_file = std::fs::canonicalize(mission).ok();
    for dir in [folder.join("scenarios"), folder.to_path_buf()] {
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        paths.sort();
        for path in paths.into_iter().filter(|p| p.extension().is_some_and(|e| e == "json")) {
            let Ok(text) = std::fs::read_to_string(&path) else { continue };
            let Ok(value) = serde_json::from_str::<serde_json::Value>(&text) else { continue };
            let Some(named) = value.get("mission").and_then(|m| m.as_str()) else { continue };
            let named = std::fs::canonicalize(dir.join(named)).ok();
            if named.is_some() && named == mission_file {
                found.push(path);
            }
        }
    }
    match found.len() {
        0 => Err(format!(
            "no scenario for `{}`: no JSON file in `{}` or beside it names it in its `mission` field; give one with --scenario",
            mission.display(),
            folder.join("scenarios").display()
        )),
        _ => Ok(found.remove(0)),
    }
}

struct Scenario {
    text: String,
    requests: Vec<run::OperatorRequest>,
}

impl Scenario {
    /// Reads a `dexter-scenario/1` file and checks it against the mission:
    /// the fleet, the feature kinds and attributes, the skills its
    /// strategies use. Every mistake is listed.
    fn read(path: &Path, model: &Model, site: &Site, seed: Option<u64>) -> Result<Scenario, String> {
        let text =
            std::fs::read_to_string(path).map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
        let mut value: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| format!("`{}`:{}:{}: not JSON: {e}", path.display(), e.line(), e.column()))?;
        let mut errors = Vec::new();
        if value.get("format").and_then(|f| f.as_str()) != Some("dexter-scenario/1") {
            errors.push("`format` must be \"dexter-scenario/1\"".to_string());
        }
        let robots = value.get("robots").and_then(|r| r.as_array()).cloned().unwrap_or_default();
        let mut named = Vec::new();
        for (i, robot) in robots.iter().enumerate() {
            let name = robot.get("name").and_then(|n| n.as_str()).unwrap_or("?");
            let kind = robot.get("type").and_then(|n| n.as_str()).unwrap_or("?");
            named.push(name.to_string());
            match site.robots.iter().find(|r| r.id == name) {
                None => errors.push(format!(
                    "robots[{i}]: `{name}` is not a robot of the mission's fleet ({})",
                    site.robots.iter().map(|r| r.id.as_str()).collect::<Vec<_>>().join(", ")
                )),
                Some(r) if r.robot_type != kind => errors.push(format!(
                    "robots[{i}]: `{name}` is a `{}` in the mission, not a `{kind}`",
                    r.robot_type
                )),
                Some(_) => {}
            }
        }
        for r in &site.robots {
            if !named.contains(&r.id) {
                errors.push(format!("the mission's robot `{}` is not in the scenario", r.id));
            }
        }
        // Features, hidden and on the timeline, checked as a scene would be.
        let mut features: Vec<serde_json::Value> =
            value.get("features").and_then(|f| f.as_array()).cloned().unwrap_or_default();
        for event in value.get("timeline").and_then(|t| t.as_array()).into_iter().flatten() {
            if let Some(f) = event.get("feature") {
                features.push(f.clone());
            }
        }
        let scene_features: Vec<serde_json::Value> = features
            .iter()
            .map(|f| {
                serde_json::json!({
                    "id": f.get("id"), "kind": f.get("kind"), "position": f.get("position"),
                    "attributes": f.get("attributes").cloned().unwrap_or_else(|| serde_json::json!({})),
                })
            })
            .collect();
        let scene = serde_json::json!({"format": dexter_runtime::scene::FORMAT, "features": scene_features});
        match Scene::parse(&scene.to_string()) {
            Ok(scene) => {
                if let Err(list) = scene.check(model) {
                    errors.extend(list);
                }
            }
            Err(e) => errors.push(format!("the features: {e}")),
        }
        let skills = value.get("skills").and_then(|s| s.as_object());
        let mut missing: Vec<&str> = model
            .strategies
            .iter()
            .flat_map(|s| s.subtasks.iter())
            .map(|sub| model.skills[sub.skill.0 as usize].name.as_str())
            .filter(|skill| !skills.is_some_and(|s| s.contains_key(*skill)))
            .collect();
        missing.sort();
        missing.dedup();
        if !missing.is_empty() {
            errors
                .push(format!("`skills` lacks skills the mission's strategies use: {}", missing.join(", ")));
        }
        let mut requests = Vec::new();
        for (i, r) in value.get("operator").and_then(|o| o.as_array()).into_iter().flatten().enumerate() {
            let what = format!("operator[{i}]");
            let at = r.get("at_s").and_then(|t| t.as_f64()).filter(|t| t.is_finite() && *t >= 0.0);
            let name = r.get("task").and_then(|t| t.as_str()).unwrap_or("");
            let feature = r.get("feature").and_then(|f| f.as_str()).map(str::to_string);
            let Some(at) = at else {
                errors.push(format!("{what}: `at_s` must be a time in seconds, zero or more"));
                continue;
            };
            let Some(index) = model.tasks.iter().position(|t| t.name == name) else {
                errors.push(format!(
                    "{what}: no task `{name}` in the mission ({})",
                    model.tasks.iter().map(|t| t.name.as_str()).collect::<Vec<_>>().join(", ")
                ));
                continue;
            };
            let parameterised = !model.tasks[index].params.is_empty();
            if parameterised != feature.is_some() {
                errors.push(if parameterised {
                    format!("{what}: task `{name}` is about a feature: give its id in `feature`")
                } else {
                    format!("{what}: task `{name}` takes no feature")
                });
                continue;
            }
            requests.push(run::OperatorRequest {
                at,
                task: dexter_compiler::model::TaskId(index as u32),
                feature,
            });
        }
        requests.sort_by(|a, b| a.at.total_cmp(&b.at));
        if !errors.is_empty() {
            let mut message = format!("the scenario `{}` does not fit the mission:", path.display());
            for e in errors {
                message.push_str(&format!("\n  {e}"));
            }
            return Err(message);
        }
        if let (Some(seed), Some(object)) = (seed, value.as_object_mut()) {
            object.insert("seed".into(), seed.into());
        }
        Ok(Scenario { text: value.to_string(), requests })
    }
}

// ------------------------------------------------------------ the simulator

/// A world-simulator plugin as the run's world. With a plugin file, a new
/// build of it is swapped in between steps, the world carried over.
pub struct SimWorld {
    host: Host,
    path: Option<PathBuf>,
    plugin: SimulatorPlugin,
    changes: Option<std::sync::mpsc::Receiver<()>>,
    _watcher: Option<Watcher>,
    builds: u32,
    /// Simulated seconds per wall second, and when the run began; 0 for
    /// as fast as it goes.
    pace: f64,
    began: std::time::Instant,
}

impl SimWorld {
    pub fn open(sim: &str, scenario: &str, pace: f64) -> Result<SimWorld, String> {
        let host = Host::new(Host::default_cache()).map_err(|e| e.to_string())?;
        let path = PathBuf::from(sim);
        let is_file = path.exists() || path.extension().is_some();
        let mut plugin = Self::load(&host, &path)?;
        plugin.load_scenario(scenario).map_err(|e| format!("the simulator refuses the scenario: {e}"))?;
        let (watcher, changes) = if is_file {
            let (send, receive) = std::sync::mpsc::channel();
            let watcher = Watcher::new(&path, Duration::from_millis(200), move |_| {
                let _ = send.send(());
            });
            (Some(watcher), Some(receive))
        } else {
            (None, None)
        };
        Ok(SimWorld {
            host,
            path: is_file.then_some(path),
            plugin,
            changes,
            _watcher: watcher,
            builds: 1,
            pace,
            began: std::time::Instant::now(),
        })
    }

    fn load(host: &Host, path: &Path) -> Result<SimulatorPlugin, String> {
        let plugin = crate::plugin::open(host, path).map_err(|e| e.to_string())?;
        // A step simulates at most a minute: ten seconds is a stall.
        let limits = Limits { deadline: Duration::from_secs(10), ..Limits::default() };
        let sandbox =
            Sandbox::new(host, &plugin, limits, Grant::config(BTreeMap::new())).map_err(|e| e.to_string())?;
        SimulatorPlugin::new(&plugin, sandbox).map_err(|e| e.to_string())
    }
}

fn world_error(error: PluginError) -> WorldError {
    match error.kind {
        ErrorKind::Refused(m) => WorldError::Refused(m),
        _ => WorldError::Lost(error.to_string()),
    }
}

impl World for SimWorld {
    fn apply(&mut self, commands: &[Command]) -> Result<(), WorldError> {
        let commands: Vec<sim::RobotCommand> = commands
            .iter()
            .map(|c| sim::RobotCommand {
                robot: c.robot.clone(),
                kind: match &c.kind {
                    CommandKind::MoveTo([x, y]) => {
                        sim::CommandKind::MoveTo(sim::Pose { x: *x, y: *y, heading: 0.0 })
                    }
                    CommandKind::Start(name) => sim::CommandKind::StartSubtask(name.clone()),
                    CommandKind::Stop => sim::CommandKind::Stop,
                },
            })
            .collect();
        self.plugin.apply(&commands).map_err(world_error)
    }

    fn step(&mut self, dt: f64) -> Result<Observations, WorldError> {
        let o = self.plugin.step(dt).map_err(world_error)?;
        if self.pace > 0.0 {
            let due = Duration::from_secs_f64(o.time_s / self.pace);
            if let Some(wait) = due.checked_sub(self.began.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        Ok(Observations {
            time: o.time_s,
            poses: o.poses.into_iter().map(|p| (p.robot, [p.pose.x, p.pose.y])).collect(),
            detections: o
                .detections
                .into_iter()
                .map(|d| Detection {
                    kind: d.feature,
                    id: d.id,
                    position: [d.at.x, d.at.y],
                    attributes: serde_json::from_str(&d.attributes).unwrap_or_default(),
                    by: d.by_robot,
                })
                .collect(),
            subtasks: o
                .subtasks
                .into_iter()
                .map(|s| SubtaskStatus {
                    robot: s.robot,
                    name: s.subtask,
                    state: match s.state {
                        sim::SubtaskState::Running => SubtaskState::Running,
                        sim::SubtaskState::Done => SubtaskState::Done,
                        sim::SubtaskState::Failed => SubtaskState::Failed,
                    },
                    delay: s.delay_s,
                })
                .collect(),
            failures: o.failures,
            refused: Vec::new(),
        })
    }

    fn save(&mut self) -> Result<Saved, WorldError> {
        let s = self.plugin.snapshot().map_err(world_error)?;
        Ok(Saved { version: s.version, data: s.data })
    }

    fn restore(&mut self, saved: &Saved) -> Result<(), WorldError> {
        let state = sim::SavedState { version: saved.version.clone(), data: saved.data.clone() };
        self.plugin.restore(&state).map_err(world_error)
    }

    fn maintain(&mut self) -> Vec<String> {
        self.swap().into_iter().collect()
    }
}

impl SimWorld {
    /// A new build of the plugin file swapped in, if there is one.
    fn swap(&mut self) -> Option<String> {
        let changes = self.changes.as_ref()?;
        if changes.try_recv().is_err() {
            return None;
        }
        while changes.try_recv().is_ok() {}
        let path = self.path.clone()?;
        let mut next = match Self::load(&self.host, &path) {
            Ok(next) => next,
            Err(e) => return Some(format!("a new build of {} was not swapped in: {e}", path.display())),
        };
        match SimulatorPlugin::carry(&mut self.plugin, &mut next) {
            Ok(()) => {
                self.plugin = next;
                self.builds += 1;
                Some(format!(
                    "build {} of {} swapped in, the world carried over",
                    self.builds,
                    path.display()
                ))
            }
            Err(e) => Some(format!("a new build of {} was not swapped in: {e}", path.display())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{civil_date, utc_stamp};

    #[test]
    fn dates_of_days_since_the_epoch() {
        // Days counted by Python's `datetime.date` subtraction.
        let known = [
            (0, (1970, 1, 1)),
            (-1, (1969, 12, 31)),
            (11_016, (2000, 2, 29)),
            (11_017, (2000, 3, 1)),
            (20_807, (2026, 12, 20)),
            (47_540, (2100, 2, 28)),
            (47_541, (2100, 3, 1)),
            (-25_567, (1900, 1, 1)),
        ];
        for (days, date) in known {
            assert_eq!(civil_date(days), date, "{days}");
        }
        let time = std::time::UNIX_EPOCH + std::time::Duration::from_secs(1_797_728_523);
        assert_eq!(utc_stamp(time), "20261220-010203");
    }
}
