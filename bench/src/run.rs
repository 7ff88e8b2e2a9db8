//! The online runtime's speed, through the real binary: `dexterc run` on
//! the shipped scenarios, read back from its run log and metrics.
//!
//! - Adaptation latency per event kind (the modules an event batch ran,
//!   LLM time excluded: the providers here answer in process), median,
//!   90th percentile and worst, against the greedy-assignment baseline run
//!   on the same events in the same process run.
//! - Long trials (10 000 simulated seconds, the task mixes): wall time, and
//!   tasks completed against the paper's figures.
//! - The scaled scenario (50 robots, about 1 000 tasks), when present.
//!
//! `cargo build --release && cargo run --release -p dexter-bench --bin bench-run [SEEDS]`

mod binary;

use binary::{dexterc, root};

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use serde_json::Value;

struct Outcome {
    /// Event kind to latencies (ms) of the batches it was in.
    latency: BTreeMap<String, Vec<f64>>,
    metrics: Value,
}

fn run(mission: &str, seed: u64, until: f64, extra: &[&str]) -> Outcome {
    let dir = std::env::temp_dir().join(format!("dexter-bench-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (log, metrics) = (dir.join("run.jsonl"), dir.join("metrics.json"));
    let status = Command::new(dexterc())
        .current_dir(root())
        .args([
            "run",
            mission,
            "--llm",
            "declared",
            "--seed",
            &seed.to_string(),
            "--until",
            &until.to_string(),
        ])
        .args(["--log", log.to_str().unwrap(), "--metrics", metrics.to_str().unwrap()])
        .args(extra)
        .stderr(std::process::Stdio::null())
        .status()
        .expect("dexterc runs");
    if status.code() == Some(2) {
        panic!("dexterc run {mission} refused its input");
    }
    let mut latency: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for line in std::fs::read_to_string(&log).unwrap().lines() {
        let entry: Value = serde_json::from_str(line).unwrap();
        if entry["entry"] != "events" {
            continue;
        }
        // LLM time is not ours: a module that queried is counted without it.
        let ms: f64 = entry["modules"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|m| m["llm_queries"].as_u64().unwrap_or(0) == 0 || m["module"] != "generate")
            .map(|m| m["ms"].as_f64().unwrap())
            .sum();
        let mut kinds: Vec<String> = entry["events"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["kind"].as_str().unwrap().to_string())
            .collect();
        kinds.sort();
        kinds.dedup();
        for kind in kinds {
            latency.entry(kind).or_default().push(ms);
        }
    }
    let metrics = serde_json::from_str(&std::fs::read_to_string(&metrics).unwrap()).unwrap();
    Outcome { latency, metrics }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

fn main() {
    let seeds: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(5);
    println!("adaptation latency per event kind, scenario I, {seeds} seeds (ms, LLM time excluded)");
    println!(
        "{:<24} {:>6} {:>8} {:>8} {:>8}   {:>13} {:>7}",
        "event kind", "n", "median", "p90", "max", "greedy median", "ratio"
    );
    let mut ours: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut greedy: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut walls = (0.0, 0.0);
    for seed in 1..=seeds {
        let a = run("missions/industrial_emergency.dx", seed, 3600.0, &[]);
        let b = run("missions/industrial_emergency.dx", seed, 3600.0, &["--greedy"]);
        walls.0 += a.metrics["wall_time_s"].as_f64().unwrap();
        walls.1 += b.metrics["wall_time_s"].as_f64().unwrap();
        for (kind, v) in a.latency {
            ours.entry(kind).or_default().extend(v);
        }
        for (kind, v) in b.latency {
            greedy.entry(kind).or_default().extend(v);
        }
    }
    for (kind, v) in ours {
        let v = sorted(v);
        let g = sorted(greedy.remove(&kind).unwrap_or_default());
        let (median, gm) = (percentile(&v, 0.5), percentile(&g, 0.5));
        println!(
            "{kind:<24} {:>6} {median:>8.1} {:>8.1} {:>8.1}   {gm:>13.2} {:>6.0}x",
            v.len(),
            percentile(&v, 0.9),
            v.last().copied().unwrap_or(0.0),
            if gm > 0.0 { median / gm } else { f64::NAN }
        );
    }
    println!(
        "run wall time: {:.2} s optimised vs {:.2} s greedy, per run\n",
        walls.0 / seeds as f64,
        walls.1 / seeds as f64
    );

    // The paper's tasks completed per 10 000 s in scenario I.
    let paper = [("mono", 166.6), ("dual", 153.7), ("compound", 160.1)];
    println!("long trials, 10 000 s simulated, seed 1");
    println!(
        "{:<10} {:>8} {:>10} {:>10} {:>8} {:>10} {:>12}",
        "mix", "wall s", "sim/wall", "tasks", "paper", "success", "sched ms"
    );
    for (mix, figure) in paper {
        let mission = format!("missions/trials/{mix}.dx");
        if !root().join(&mission).exists() {
            println!("{mix:<10} (no {mission})");
            continue;
        }
        let o = run(&mission, 1, 10_000.0, &[]);
        let m = &o.metrics;
        let wall = m["wall_time_s"].as_f64().unwrap();
        println!(
            "{mix:<10} {wall:>8.2} {:>9.0}x {:>5}/{:<4} {figure:>8.1} {:>10} {:>12.1}",
            m["sim_time_s"].as_f64().unwrap() / wall.max(1e-9),
            m["tasks_completed"],
            m["tasks_known"],
            m["success"],
            m["plan_time"]["reschedule"]["total_ms"].as_f64().unwrap_or(0.0)
                / m["plan_time"]["reschedule"]["runs"].as_f64().unwrap_or(1.0)
        );
    }
    let scaled = "missions/trials/scaled.dx";
    if Path::new(&root().join(scaled)).exists() {
        println!("\nscaled scenario: 50 robots, about 1 000 tasks over 10 000 s");
        let o = run(scaled, 1, 10_000.0, &[]);
        let m = &o.metrics;
        let all: Vec<f64> = sorted(o.latency.into_values().flatten().collect());
        println!(
            "wall {:.1} s, tasks {}/{}, latency per event batch: median {:.1} ms, p90 {:.1} ms, max {:.1} ms",
            m["wall_time_s"].as_f64().unwrap(),
            m["tasks_completed"],
            m["tasks_known"],
            percentile(&all, 0.5),
            percentile(&all, 0.9),
            all.last().copied().unwrap_or(0.0)
        );
    }
}
