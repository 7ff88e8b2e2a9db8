//! `bench-comprehension`: the full comprehension of each shipped mission,
//! in process: check, LTL, one automaton per conjunct (the trace
//! checker's), R-posets and the task DAG. Prints the median and best of the
//! runs per stage, and the ratio of the total to checking `hello.dx`
//! alone, measured in the same run. Target: under 50 ms per mission.
//!
//! Usage: `cargo run --release -p dexter-bench --bin bench-comprehension [RUNS]`

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use dexter_compiler::dag::TaskDag;
use dexter_compiler::ltl::Ltl;
use dexter_compiler::ltl::lower::lower_mission;
use dexter_compiler::poset::{Limits, mission_posets};
use dexter_compiler::trace::TraceChecker;
use dexter_compiler::workspace::DiskFileSystem;

/// Stage times of one run: check, lower, automata, R-posets, DAG.
fn once(path: &Path) -> [Duration; 5] {
    let mut times = [Duration::ZERO; 5];
    let mut lap = Instant::now();
    let mut stage = |i: usize, times: &mut [Duration; 5]| {
        times[i] = lap.elapsed();
        lap = Instant::now();
    };
    let outcome = dexter_compiler::check_files(&DiskFileSystem, &[path.to_path_buf()]);
    let model = outcome.models[0].1.as_ref().expect("the mission checks");
    stage(0, &mut times);
    let mut ltl = Ltl::new();
    let Some(mission) = lower_mission(model, &mut ltl) else { return times };
    stage(1, &mut times);
    let mut automata_ltl = Ltl::new();
    let copy = lower_mission(model, &mut automata_ltl).expect("lowered once already");
    let checker = TraceChecker::new(automata_ltl, &copy, 20_000).expect("each conjunct translates");
    std::hint::black_box(&checker);
    stage(2, &mut times);
    let posets = mission_posets(&mut ltl, &mission, &Limits::default()).expect("R-posets");
    stage(3, &mut times);
    let dag = TaskDag::build(model, &ltl, &posets);
    std::hint::black_box(&dag);
    stage(4, &mut times);
    times
}

fn main() {
    let runs: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(20);
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../missions");
    let ms = |d: Duration| d.as_secs_f64() * 1000.0;
    let median_and_best = |path: &Path, pick: &dyn Fn(&[Duration; 5]) -> Duration| {
        let mut samples: Vec<Duration> = (0..runs).map(|_| pick(&once(path))).collect();
        samples.sort();
        (samples[samples.len() / 2], samples[0])
    };
    let (baseline, _) = median_and_best(&root.join("examples/hello.dx"), &|t| t[0]);
    println!("full comprehension, release, in process, {runs} runs (median ms; total also best)");
    println!(
        "  {:<28} {:>7} {:>7} {:>8} {:>8} {:>7} {:>15} {:>7}",
        "mission", "check", "ltl", "automata", "R-posets", "dag", "total (best)", "ratio"
    );
    let files = [
        "industrial_emergency.dx",
        "arctic_protection.dx",
        "examples/hello.dx",
        "examples/temporal.dx",
        "examples/priorities.dx",
        "examples/strategies.dx",
        "examples/policy.dx",
    ];
    for file in files {
        let path = root.join(file);
        let mut all: Vec<[Duration; 5]> = (0..runs).map(|_| once(&path)).collect();
        let mut column = |i: usize| {
            all.sort_by_key(|t| t[i]);
            all[all.len() / 2][i]
        };
        let stages: Vec<Duration> = (0..5).map(&mut column).collect();
        let (total, best) = median_and_best(&path, &|t| t.iter().sum());
        println!(
            "  {:<28} {:>7.2} {:>7.2} {:>8.2} {:>8.2} {:>7.2} {:>7.2} ({:>5.2}) {:>6.1}x",
            file,
            ms(stages[0]),
            ms(stages[1]),
            ms(stages[2]),
            ms(stages[3]),
            ms(stages[4]),
            ms(total),
            ms(best),
            ms(total) / ms(baseline)
        );
    }
    println!(
        "  baseline: check of examples/hello.dx alone, {:.2} ms; target: total under 50 ms",
        ms(baseline)
    );
}
