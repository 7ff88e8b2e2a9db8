//! `bench`: times `dexterc check` (release build) on a generated mission of
//! 10 000 lines, against a baseline of the same binary on the smallest
//! shipped mission, in the same run on the same machine. Prints wall time
//! (median and best of the runs), the peak resident memory of each, and the
//! ratio to the baseline.
//!
//! Usage: `cargo build --release && cargo run --release -p dexter-bench [RUNS]`

mod generate;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

struct Sample {
    wall: Duration,
    peak_rss_kib: i64,
    status: i32,
}

/// Runs the command once, measuring wall time and the child's peak RSS.
#[allow(clippy::zombie_processes)] // reaped by wait4 below, which also gives the rusage
fn run_once(binary: &Path, file: &Path) -> Sample {
    let start = Instant::now();
    let child = Command::new(binary)
        .args(["check", "--format", "json"])
        .arg(file)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start dexterc");
    let mut status = 0;
    // SAFETY: an all-zero rusage is a valid value, and wait4 on our own
    // child's pid fills it; std's Child is not waited on afterwards.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = child.id() as libc::pid_t;
    let waited = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let wall = start.elapsed();
    assert_eq!(waited, pid, "wait4 failed");
    Sample { wall, peak_rss_kib: usage.ru_maxrss, status: libc::WEXITSTATUS(status) }
}

fn measure(binary: &Path, file: &Path, runs: usize) -> (Duration, Duration, i64, i32) {
    let mut samples: Vec<Sample> = (0..runs).map(|_| run_once(binary, file)).collect();
    samples.sort_by_key(|s| s.wall);
    let peak = samples.iter().map(|s| s.peak_rss_kib).max().unwrap_or(0);
    (samples[samples.len() / 2].wall, samples[0].wall, peak, samples[0].status)
}

fn main() {
    let runs: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(20);
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let binary = root.join("target/release/dexterc");
    if !binary.exists() {
        eprintln!("error: {} not found; run `cargo build --release` first", binary.display());
        std::process::exit(2);
    }
    let dir = root.join("target/bench");
    std::fs::create_dir_all(&dir).expect("create target/bench");
    let generated = dir.join("generated_10k.dx");
    let text = generate::mission(10_000);
    std::fs::write(&generated, &text).expect("write generated mission");
    let lines = text.lines().count();
    let baseline_file = root.join("missions/examples/hello.dx");

    // Warm the page cache and check that both inputs are clean.
    for file in [&baseline_file, &generated] {
        let sample = run_once(&binary, file);
        if sample.status != 0 {
            eprintln!("error: `dexterc check {}` exited {}", file.display(), sample.status);
            std::process::exit(1);
        }
    }
    let (base_median, base_best, base_peak, _) = measure(&binary, &baseline_file, runs);
    let (median, best, peak, _) = measure(&binary, &generated, runs);
    let ms = |d: Duration| d.as_secs_f64() * 1000.0;
    println!("dexterc check, release, {runs} runs each (median / best wall time, peak RSS)");
    println!(
        "  baseline  hello.dx ({} lines)        {:7.2} ms / {:7.2} ms  {:6.1} MiB",
        std::fs::read_to_string(&baseline_file).map_or(0, |t| t.lines().count()),
        ms(base_median),
        ms(base_best),
        base_peak as f64 / 1024.0
    );
    println!(
        "  generated {lines} lines               {:7.2} ms / {:7.2} ms  {:6.1} MiB",
        ms(median),
        ms(best),
        peak as f64 / 1024.0
    );
    println!(
        "  ratio to baseline: {:.1}x time, {:.1}x memory; target: under 100 ms and 64 MiB",
        ms(median) / ms(base_median),
        peak as f64 / base_peak.max(1) as f64
    );
}
