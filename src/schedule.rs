//! `dexterc schedule` and `dexterc validate`: read an `mrta-sched/1`
//! instance, solve it (progress on stderr), write an `mrta-sched-solution/1`
//! document atomically; check a solution with the independent validator.

use std::io::{IsTerminal, Write};
use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

use dexter_runtime::schedule::problem::{Instance, Problem};
use dexter_runtime::schedule::validate::validate as check_solution;
use dexter_runtime::schedule::{Method, Options, SolutionFile, solve};

/// What `dexterc schedule` was asked.
pub struct ScheduleArgs<'a> {
    pub instance: &'a Path,
    pub time_limit: f64,
    pub seed: u64,
    pub out: Option<&'a Path>,
    pub progress: bool,
    pub method: Method,
}

fn read(path: &Path) -> Result<String, ExitCode> {
    std::fs::read_to_string(path).map_err(|error| {
        eprintln!("error: cannot read `{}`: {error}", path.display());
        ExitCode::from(2)
    })
}

fn load_problem(path: &Path) -> Result<Problem, ExitCode> {
    let text = read(path)?;
    Problem::from_json(&text).map_err(|error| {
        eprintln!("error: `{}`: {error}", path.display());
        ExitCode::from(2)
    })
}

/// Writes `text` to `path` through a temporary file beside it, so a reader
/// never sees half a document. A file that is replaced keeps its permissions.
pub fn write_atomically(path: &Path, text: &str) -> std::io::Result<()> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    let temporary = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let written = std::fs::write(&temporary, text)
        .and_then(|()| match std::fs::metadata(path) {
            Ok(old) => std::fs::set_permissions(&temporary, old.permissions()),
            Err(_) => Ok(()),
        })
        .and_then(|()| std::fs::rename(&temporary, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    written
}

/// Exit codes: 0 a schedule was written, 2 unreadable or invalid input (or
/// output that cannot be written).
pub fn schedule(args: &ScheduleArgs) -> ExitCode {
    let problem = match load_problem(args.instance) {
        Ok(p) => p,
        Err(code) => return code,
    };
    if !args.time_limit.is_finite() || args.time_limit < 0.0 {
        eprintln!("error: --time-limit must be a non-negative number of seconds");
        return ExitCode::from(2);
    }
    let options = Options {
        time_limit: Duration::from_secs_f64(args.time_limit),
        seed: args.seed,
        method: args.method,
        ..Options::default()
    };
    let show = args.progress || std::io::stderr().is_terminal();
    let outcome = solve(&problem, &options, |p| {
        if show {
            eprintln!(
                "{:>8.3}s  makespan {:>10.4}  bound {:>10.4}  nodes {:>9}  ({})",
                p.elapsed.as_secs_f64(),
                p.makespan,
                p.bound,
                p.nodes,
                p.phase
            );
        }
    });
    let outcome = match outcome {
        Ok(o) => o,
        Err(error) => {
            eprintln!("error: `{}`: {error}", args.instance.display());
            return ExitCode::from(2);
        }
    };
    let document = outcome.solution_file(&problem);
    let text = match serde_json::to_string_pretty(&document) {
        Ok(t) => t + "\n",
        Err(error) => {
            eprintln!("error: cannot encode the solution: {error}");
            return ExitCode::from(2);
        }
    };
    match args.out {
        Some(path) => {
            if let Err(error) = write_atomically(path, &text) {
                eprintln!("error: cannot write `{}`: {error}", path.display());
                return ExitCode::from(2);
            }
        }
        None => {
            if std::io::stdout().lock().write_all(text.as_bytes()).is_err() {
                return ExitCode::from(2);
            }
        }
    }
    eprintln!(
        "{}: makespan {:.4}, bound {:.4}, gap {:.2}%, {:?}, {:.3} s",
        problem.name,
        outcome.plan.makespan,
        outcome.bound,
        outcome.gap() * 100.0,
        outcome.status,
        outcome.elapsed.as_secs_f64()
    );
    ExitCode::SUCCESS
}

/// Exit codes: 0 valid (the makespan on stdout), 1 violations (listed on
/// stderr), 2 unreadable or malformed files.
pub fn validate(instance_path: &Path, solution_path: &Path) -> ExitCode {
    // The instance must itself be valid; then the checker reads it as written.
    let problem = match load_problem(instance_path) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let instance: &Instance = &problem.instance;
    let text = match read(solution_path) {
        Ok(t) => t,
        Err(code) => return code,
    };
    let solution: SolutionFile = match serde_json::from_str(&text) {
        Ok(s) => s,
        Err(error) => {
            eprintln!("error: `{}`: malformed solution: {error}", solution_path.display());
            return ExitCode::from(2);
        }
    };
    let report = check_solution(instance, &solution);
    for violation in &report.violations {
        eprintln!("violation: {violation}");
    }
    println!("makespan {:.6}", report.makespan);
    if report.violations.is_empty() {
        ExitCode::SUCCESS
    } else {
        eprintln!("{} violation(s)", report.violations.len());
        ExitCode::from(1)
    }
}
