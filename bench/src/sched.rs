//! `bench-sched`: the scheduler on every `mrta-sched/1` instance of
//! `shared/bench/sched/instances`: makespan, proven bound, gap and time of a
//! cold solve, the priority rules' makespan and the best known from
//! `best_known.tsv`; then one new task is added (a copy of the last task with
//! new ids) and the changed instance is solved cold and warm (from the first
//! plan, stopping when it matches the cold makespan): their times and ratio.
//!
//! `--method milp` runs the paper's strategy search with a MILP per node
//! instead (cold solves only); `--tiny` takes the instances of `tiny/`.
//! `--moves N` measures the local search alone: N moves from the priority
//! rules' plan per instance, the same moves whatever the machine, timed;
//! `--tabu N` the same for the tabu search over robot sequences, N timings.
//! `--replans DIR` saves each instance's two cold solves in DIR (as
//! `mrta-sched-solution/1`, `NAME.sSEED.json` and `NAME.sSEED.changed.json`)
//! and, when they are there, reads them instead of solving again: two builds'
//! warm re-plans then start from the same plan and aim at the same makespan.
//! With `BENCH_VERBOSE` set, each improvement of the cold solve goes to
//! stderr, and so does when the changed instance's cold and warm solves
//! found their plans.
//!
//! Usage: `cargo run --release -p dexter-bench --bin bench-sched [--time-limit S] [--seed N] [--cold-only] [--method hybrid|milp] [--tiny] [--moves N] [--tabu N] [--replans DIR] [FILTER]`

mod files;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use dexter_runtime::schedule::greedy::best_rule;
use dexter_runtime::schedule::local::Improver;
use dexter_runtime::schedule::problem::{Instance, InstanceError, Problem};
use dexter_runtime::schedule::search::TABU_KICK_AFTER;
use dexter_runtime::schedule::sequence::Sequences;
use dexter_runtime::schedule::{Method, Options, Plan, Progress, SolutionFile, solve};

fn best_known(dir: &Path) -> BTreeMap<String, (f64, f64, String)> {
    let mut out = BTreeMap::new();
    let Ok(text) = std::fs::read_to_string(dir.join("best_known.tsv")) else { return out };
    for line in text.lines().skip(1) {
        let cols: Vec<&str> = line.split('\t').collect();
        if cols.len() >= 5 {
            let makespan = cols[1].parse().unwrap_or(f64::NAN);
            let bound = cols[3].parse().unwrap_or(f64::NAN);
            out.insert(cols[0].to_string(), (makespan, bound, cols[4].to_string()));
        }
    }
    out
}

/// The instance with one more task: a copy of the last, with fresh ids.
fn with_new_task(instance: &Instance) -> Instance {
    let mut changed = instance.clone();
    let mut task = changed.tasks.last().cloned().expect("an instance has tasks");
    task.id = format!("{}_new", task.id);
    for strategy in &mut task.strategies {
        strategy.id = format!("{}_new", strategy.id);
        for sub in &mut strategy.subtasks {
            sub.id = format!("{}_new", sub.id);
            sub.location = [sub.location[0] * 0.9 + 1.0, sub.location[1] * 0.9 + 1.0];
        }
    }
    changed.tasks.push(task);
    changed
}

fn main() {
    let mut time_limit = 10.0;
    let mut seed = 0;
    let mut filter = String::new();
    let mut cold_only = false;
    let mut method = Method::Hybrid;
    let mut set = "instances";
    let mut moves: Option<u64> = None;
    let mut timings: Option<usize> = None;
    let mut replans: Option<PathBuf> = None;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--time-limit" => time_limit = args.next().and_then(|s| s.parse().ok()).unwrap_or(time_limit),
            "--seed" => seed = args.next().and_then(|s| s.parse().ok()).unwrap_or(seed),
            "--cold-only" => cold_only = true,
            "--method" => match args.next().as_deref() {
                Some("milp") => {
                    method = Method::StrategyMilp;
                    cold_only = true;
                }
                Some("hybrid") => method = Method::Hybrid,
                other => {
                    eprintln!("--method takes hybrid or milp, not {other:?}");
                    std::process::exit(2);
                }
            },
            "--tiny" => set = "tiny",
            "--moves" => moves = args.next().and_then(|s| s.parse().ok()),
            "--tabu" => timings = args.next().and_then(|s| s.parse().ok()),
            "--replans" => replans = args.next().map(PathBuf::from),
            _ => filter = arg,
        }
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = root.join("../shared/bench/sched");
    let known = best_known(&dir);
    let files: Vec<PathBuf> = files::with_extension(&dir.join(set), "json")
        .into_iter()
        .filter(|p| p.to_string_lossy().contains(&filter))
        .collect();
    if let Some(moves) = moves {
        local_search_throughput(&files, moves, seed);
        return;
    }
    if let Some(timings) = timings {
        tabu_throughput(&files, timings);
        return;
    }
    println!(
        "{:<16} {:>9} {:>9} {:>6} {:>7} {:>8} {:>9} {:>9} {:>4} | {:>9} {:>7} {:>9} {:>7} {:>6}",
        "instance",
        "makespan",
        "bound",
        "gap%",
        "time_s",
        "status",
        "greedy",
        "best",
        "opt",
        "+1 cold",
        "time_s",
        "+1 warm",
        "time_s",
        "ratio"
    );
    let options =
        Options { time_limit: Duration::from_secs_f64(time_limit), seed, method, ..Options::default() };
    for path in files {
        let (name, problem) = read_instance(&path);
        let problem = match problem {
            Ok(p) => p,
            Err(error) => {
                println!("{name:<16} error: {error}");
                continue;
            }
        };
        let verbose = std::env::var_os("BENCH_VERBOSE").is_some();
        let show = |p: &Progress| {
            if verbose {
                eprintln!(
                    "  {:>8.3}s {:<16} {:>10.3} {:>10.3} {:>9}",
                    p.elapsed.as_secs_f64(),
                    p.phase,
                    p.makespan,
                    p.bound,
                    p.nodes
                )
            }
        };
        let changed = Problem::new(with_new_task(&problem.instance)).expect("still valid");
        let saved = replans.as_ref().map(|dir| {
            (dir.join(format!("{name}.s{seed}.json")), dir.join(format!("{name}.s{seed}.changed.json")))
        });
        let loaded = saved.as_ref().filter(|_| !cold_only).and_then(|(first, second)| {
            let (first, second) = (read_solution(first)?, read_solution(second)?);
            let plan = Plan::from_solution_file(&problem, &first).unwrap_or_else(|e| panic!("{name}: {e}"));
            Some(((plan, first), Some(second)))
        });
        let (cold, changed_cold) = match loaded {
            Some(both) => both,
            None => {
                let cold = solve(&problem, &options, show).expect("solvable");
                if verbose {
                    eprintln!(
                        "  {} nodes, {} moves in {:.3} s",
                        cold.nodes,
                        cold.moves,
                        cold.elapsed.as_secs_f64()
                    );
                }
                let cold = (cold.plan.clone(), cold.solution_file(&problem));
                if cold_only {
                    (cold, None)
                } else {
                    let changed_cold = solve(&changed, &options, |_| {}).expect("solvable");
                    if verbose {
                        eprintln!(
                            "  +1 cold found its plan after {:.3} s",
                            changed_cold.found_after.as_secs_f64()
                        );
                    }
                    let changed_file = changed_cold.solution_file(&changed);
                    if let Some((first, second)) = &saved {
                        write_solution(first, &cold.1);
                        write_solution(second, &changed_file);
                    }
                    (cold, Some(changed_file))
                }
            }
        };
        let ((cold_plan, cold_file), changed_cold) = (cold, changed_cold);
        // The tiny instances carry their brute-force optimum instead.
        let exhaustive = problem.instance.meta.as_ref().and_then(|m| m["brute_force_optimum"].as_f64());
        let (best, _, proven) = known
            .get(&name)
            .cloned()
            .or(exhaustive.map(|m| (m, m, "yes".into())))
            .unwrap_or((f64::NAN, f64::NAN, "?".into()));
        let bound = cold_file.bound.unwrap_or(0.0);
        let columns = format!(
            "{:<16} {:>9.3} {:>9.3} {:>6.2} {:>7.3} {:>8} {:>9.3} {:>9.3} {:>4}",
            name,
            cold_plan.makespan,
            bound,
            (cold_plan.makespan - bound).max(0.0) / cold_plan.makespan.max(1e-12) * 100.0,
            cold_file.wall_time_s.unwrap_or(f64::NAN),
            if cold_file.status.as_deref() == Some("OPTIMAL") { "Optimal" } else { "Feasible" },
            best_rule(&problem).1.makespan,
            best,
            proven
        );
        let Some(changed_cold) = changed_cold else {
            println!("{columns}");
            continue;
        };
        let target = changed_cold.makespan.unwrap_or(f64::NAN);
        let warm_options = Options {
            warm_start: Some((problem.clone(), cold_plan)),
            target: Some(target),
            ..options.clone()
        };
        let warm = solve(&changed, &warm_options, show).expect("solvable");
        if verbose {
            eprintln!("  warm {:.3} after {:.3} s", warm.plan.makespan, warm.found_after.as_secs_f64());
        }
        let cold_time = changed_cold.wall_time_s.unwrap_or(f64::NAN);
        println!(
            "{columns} | {:>9.3} {:>7.3} {:>9.3} {:>7.3} {:>6}",
            target,
            cold_time,
            warm.plan.makespan,
            warm.elapsed.as_secs_f64(),
            // Below 10 ms the ratio says more about timer noise than the search.
            if cold_time >= 0.01 {
                format!("{:.3}", warm.elapsed.as_secs_f64() / cold_time)
            } else {
                "-".into()
            },
        );
    }
}

/// A saved cold solve, if there is one.
fn read_solution(path: &Path) -> Option<SolutionFile> {
    let text = std::fs::read_to_string(path).ok()?;
    Some(serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
}

/// An instance file's name without its extension, and its problem.
fn read_instance(path: &Path) -> (String, Result<Problem, InstanceError>) {
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let text = std::fs::read_to_string(path).expect("readable instance");
    (name, Problem::from_json(&text))
}

fn write_solution(path: &Path, file: &SolutionFile) {
    let text = serde_json::to_string_pretty(file).expect("serialisable");
    std::fs::write(path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}

/// `--moves N`: one local search per instance, N moves from the best
/// priority rule's plan: how long they take and the makespan they reach
/// (the same for a seed on any machine, so two builds compare move for move).
fn local_search_throughput(files: &[PathBuf], moves: u64, seed: u64) {
    println!("{:<16} {:>8} {:>9} {:>9} {:>12}", "instance", "subtasks", "makespan", "time_s", "moves_per_s");
    let mut total = 0.0;
    for path in files {
        let (name, Ok(problem)) = read_instance(path) else { continue };
        let (genome, _) = best_rule(&problem);
        let mut improver = Improver::new(&problem, genome, seed);
        let started = std::time::Instant::now();
        for _ in 0..moves {
            improver.step();
        }
        let seconds = started.elapsed().as_secs_f64();
        total += seconds;
        println!(
            "{name:<16} {:>8} {:>9.3} {:>9.3} {:>12.0}",
            problem.subtasks.len(),
            improver.best_makespan(),
            seconds,
            moves as f64 / seconds
        );
    }
    println!("total {total:.3} s");
}

/// `--tabu N`: one tabu search over robot sequences per instance, N timings
/// from the best priority rule's plan: how long they take and the makespan
/// they reach (the same on any machine, so two builds compare timing for
/// timing).
fn tabu_throughput(files: &[PathBuf], timings: usize) {
    println!(
        "{:<16} {:>8} {:>9} {:>9} {:>12}",
        "instance", "subtasks", "makespan", "time_s", "timings_per_s"
    );
    let mut total = 0.0;
    for path in files {
        let (name, Ok(problem)) = read_instance(path) else { continue };
        let (_, partial) = best_rule(&problem);
        let Some(mut sequences) = Sequences::of_partial(&problem, &partial) else { continue };
        // Making the sequences timed them already: count only the search's.
        let timed_before = sequences.timings;
        let started = std::time::Instant::now();
        let better = sequences.improve(timings, TABU_KICK_AFTER, || false);
        let seconds = started.elapsed().as_secs_f64();
        total += seconds;
        let makespan = better.map_or(sequences.makespan, |p| p.makespan);
        println!(
            "{name:<16} {:>8} {:>9.3} {:>9.3} {:>12.0}",
            problem.subtasks.len(),
            makespan,
            seconds,
            (sequences.timings - timed_before) as f64 / seconds
        );
    }
    println!("total {total:.3} s");
}
