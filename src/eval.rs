//! `dexterc eval`: seeded trials of the shipped scenarios and task mixes,
//! each run three ways in the same process (dexter as its policy says; a
//! baseline that generates strategies at every event; a baseline that
//! assigns greedily instead of optimising), printed in the layout of the
//! paper's Table II.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use dexter_compiler::workspace::DiskFileSystem;
use dexter_runtime::run::metrics::Metrics;

use crate::run::{RunArgs, execute};

/// The scenarios: a label, the mission, and simulated seconds per trial
/// (`None`: until every task is done and quiet).
const CASES: [(&str, &str, Option<f64>); 5] = [
    ("I", "missions/industrial_emergency.dx", None),
    ("II", "missions/arctic_protection.dx", None),
    ("mono", "missions/trials/mono.dx", Some(10_000.0)),
    ("dual", "missions/trials/dual.dx", Some(10_000.0)),
    ("compound", "missions/trials/compound.dx", Some(10_000.0)),
];

#[derive(Clone, Copy, PartialEq)]
enum Method {
    Dexter,
    GenerateEveryEvent,
    Greedy,
}

impl Method {
    const ALL: [Method; 3] = [Method::Dexter, Method::GenerateEveryEvent, Method::Greedy];

    fn label(self) -> &'static str {
        match self {
            Method::Dexter => "dexter",
            Method::GenerateEveryEvent => "LLM at every event",
            Method::Greedy => "greedy assignment",
        }
    }
}

pub struct EvalArgs<'a> {
    pub trials: u32,
    pub seed: u64,
    /// Labels to run (empty: all).
    pub only: &'a [String],
    pub llm: &'a str,
    pub plan_time: f64,
    /// Overrides each case's simulated seconds (and runs each to that time).
    pub until: Option<f64>,
    pub json: Option<&'a Path>,
}

/// One row of the table: a case, a method, the mean over its trials.
#[derive(serde::Serialize)]
struct Row {
    case: String,
    method: String,
    trials: u32,
    success_rate: f64,
    spl: f64,
    tasks_completed: f64,
    tasks_known: f64,
    subtasks_completed: f64,
    llm_queries: f64,
    generate_runs: f64,
    reschedule_mean_ms: f64,
    plan_length: f64,
    wall_time_s: f64,
}

pub fn eval(args: &EvalArgs) -> ExitCode {
    if args.trials == 0 {
        eprintln!("error: --trials must be at least 1");
        return ExitCode::from(2);
    }
    for label in args.only {
        if !CASES.iter().any(|(l, _, _)| l == label) {
            let all: Vec<&str> = CASES.iter().map(|c| c.0).collect();
            eprintln!("error: no case `{label}`; the cases are {}", all.join(", "));
            return ExitCode::from(2);
        }
    }
    let mut rows = Vec::new();
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    for (label, mission, until) in CASES {
        if !args.only.is_empty() && !args.only.iter().any(|l| l == label) {
            continue;
        }
        let path = PathBuf::from(mission);
        if !path.exists() {
            eprintln!("eval: {label}: `{mission}` is not here (run from the repository); skipped");
            continue;
        }
        let outcome = dexter_compiler::check_files(&DiskFileSystem, std::slice::from_ref(&path));
        let Some((_, Some(model))) = outcome.models.first() else {
            eprintln!("error: `{mission}` does not check; `dexterc check {mission}` shows why");
            return ExitCode::from(1);
        };
        let sources = &outcome.workspace.sources;
        for method in Method::ALL {
            let mut runs: Vec<Metrics> = Vec::new();
            for trial in 0..args.trials {
                let seed = args.seed + u64::from(trial);
                if terminal {
                    eprint!(
                        "\reval: {label:<9} {:<19} trial {}/{} (seed {seed})   ",
                        method.label(),
                        trial + 1,
                        args.trials
                    );
                }
                let run = RunArgs {
                    mission: &path,
                    scenario: None,
                    llm: args.llm,
                    sim: "grid-world",
                    approve: &[],
                    seed: Some(seed),
                    until: args.until.or(until),
                    step: 1.0,
                    plan_time: args.plan_time,
                    pace: 0.0,
                    log: None,
                    metrics: None,
                    greedy: method == Method::Greedy,
                    generate_every_event: method == Method::GenerateEveryEvent,
                    quiet: true,
                    link: None,
                    record: crate::run::Record::Off,
                    live: None,
                };
                match execute(model, sources, &run) {
                    Ok(metrics) => runs.push(metrics),
                    Err((code, message)) => {
                        eprintln!("\nerror: {label}, {}: {message}", method.label());
                        return ExitCode::from(code);
                    }
                }
            }
            let row = row(label, method, &runs);
            if !terminal {
                eprintln!(
                    "eval: {label} {}: {} trials, SR {:.2}",
                    method.label(),
                    runs.len(),
                    row.success_rate
                );
            }
            rows.push(row);
        }
    }
    if terminal {
        eprintln!();
    }
    print!("{}", table(&rows));
    if let Some(path) = args.json {
        let text = serde_json::json!({"format": "dexter-eval/1", "trials": args.trials, "seed": args.seed, "rows": rows});
        let text = serde_json::to_string_pretty(&text).unwrap_or_default() + "\n";
        if let Err(e) = crate::schedule::write_atomically(path, &text) {
            eprintln!("error: cannot write `{}`: {e}", path.display());
            return ExitCode::from(2);
        }
    }
    ExitCode::SUCCESS
}

fn row(case: &str, method: Method, runs: &[Metrics]) -> Row {
    let n = runs.len().max(1) as f64;
    let mean = |f: &dyn Fn(&Metrics) -> f64| runs.iter().map(f).sum::<f64>() / n;
    let module = |m: &Metrics, name: &str| m.plan_time.get(name).cloned().unwrap_or_default();
    Row {
        case: case.into(),
        method: method.label().into(),
        trials: runs.len() as u32,
        success_rate: mean(&|m| f64::from(u8::from(m.success))),
        spl: mean(&|m| m.spl),
        tasks_completed: mean(&|m| m.tasks_completed as f64),
        tasks_known: mean(&|m| m.tasks_known as f64),
        subtasks_completed: mean(&|m| m.subtasks_completed as f64),
        llm_queries: mean(&|m| f64::from(m.llm_queries)),
        generate_runs: mean(&|m| f64::from(module(m, "generate").runs)),
        reschedule_mean_ms: mean(&|m| module(m, "reschedule").mean_ms()),
        plan_length: mean(&|m| m.plan_length as f64),
        wall_time_s: mean(&|m| m.wall_time_s),
    }
}

fn table(rows: &[Row]) -> String {
    let mut out = format!(
        "{:<9} {:<19} {:>4} {:>5} {:>10} {:>8} {:>7} {:>6} {:>9} {:>7} {:>7}\n",
        "case", "method", "SR", "SPL", "tasks", "subtasks", "LLM q", "gen", "sched ms", "plan", "wall s"
    );
    for r in rows {
        out.push_str(&format!(
            "{:<9} {:<19} {:>4.2} {:>5.2} {:>4.1}/{:<5.1} {:>8.1} {:>7.1} {:>6.1} {:>9.1} {:>7.1} {:>7.2}\n",
            r.case,
            r.method,
            r.success_rate,
            r.spl,
            r.tasks_completed,
            r.tasks_known,
            r.subtasks_completed,
            r.llm_queries,
            r.generate_runs,
            r.reschedule_mean_ms,
            r.plan_length,
            r.wall_time_s
        ));
    }
    out.push_str(
        "\nSR: share of trials with every task done and the mission kept; SPL: the declared strategies'\n\
         length over the executed one; tasks: completed/known; LLM q: model queries (the four stages);\n\
         gen: generation runs; sched ms: mean re-plan time; plan: subtasks sent to robots. Means per trial.\n",
    );
    out
}
