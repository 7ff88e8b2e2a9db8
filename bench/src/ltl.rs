//! `bench-ltl`: translates every formula of `shared/bench/ltl/*.ltl` to a
//! TGBA and a state-based Büchi automaton, timing each in process (best of
//! several runs), and sets the Büchi state counts beside those of LTL2BA
//! 1.2b1 and Spot 2.12.1 (`ltl2tgba -B`) from `reference.tsv`.
//!
//! Usage: `cargo run --release -p dexter-bench --bin bench-ltl [DIR]`
//! (DIR defaults to `../shared/bench/ltl` from the repository root).

mod files;

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use dexter_compiler::automata::Tgba;
use dexter_compiler::ltl::Ltl;

const MAX_STATES: usize = 50_000;

struct Reference {
    ltl2ba: Option<usize>,
    spot: Option<usize>,
}

fn references(dir: &std::path::Path) -> HashMap<(String, usize), Reference> {
    let mut out = HashMap::new();
    let Ok(text) = std::fs::read_to_string(dir.join("reference.tsv")) else { return out };
    for line in text.lines().skip(1) {
        let cols: Vec<&str> = line.split('\t').collect();
        if cols.len() < 5 {
            continue;
        }
        let key = (cols[0].to_string(), cols[1].parse().unwrap_or(0));
        let states = if cols[3] == "ok" { cols[4].parse().ok() } else { None };
        let entry = out.entry(key).or_insert(Reference { ltl2ba: None, spot: None });
        match cols[2] {
            "ltl2ba-1.2b1" => entry.ltl2ba = states,
            t if t.starts_with("spot") => entry.spot = states,
            _ => {}
        }
    }
    out
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = std::env::args().nth(1).map(PathBuf::from).unwrap_or_else(|| root.join("../shared/bench/ltl"));
    let reference = references(&dir);
    let files = files::with_extension(&dir, "ltl");
    println!(
        "{:<24} {:>4} {:>7} {:>9} {:>4} {:>7} {:>9} {:>7} {:>7}",
        "file", "line", "tgba", "edges", "acc", "ba", "time_ms", "ltl2ba", "spot"
    );
    let (mut total, mut done, mut le_ltl2ba, mut with_ltl2ba, mut le_spot, mut with_spot) =
        (0, 0, 0, 0, 0, 0);
    let mut times: Vec<Duration> = Vec::new();
    for file in &files {
        let name = file.file_name().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(file).unwrap_or_default();
        for (index, formula) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            total += 1;
            let line = index + 1;
            let mut best = Duration::MAX;
            let mut result = None;
            for _ in 0..3 {
                let start = Instant::now();
                let mut ltl = Ltl::new();
                let Ok(f) = ltl.parse(formula) else { break };
                let tgba = Tgba::from_ltl(&mut ltl, f, MAX_STATES);
                let buchi = tgba.as_ref().ok().map(|t| t.to_buchi(&mut ltl, f));
                best = best.min(start.elapsed());
                result = Some((tgba, buchi));
                if best > Duration::from_secs(1) {
                    break;
                }
            }
            let refs = reference.get(&(name.clone(), line));
            let show = |v: Option<usize>| v.map_or("-".to_string(), |v| v.to_string());
            let (ltl2ba, spot) = (refs.and_then(|r| r.ltl2ba), refs.and_then(|r| r.spot));
            match result {
                Some((Ok(tgba), Some(buchi))) => {
                    done += 1;
                    times.push(best);
                    let ba = buchi.tgba.states.len();
                    if let Some(l) = ltl2ba {
                        with_ltl2ba += 1;
                        le_ltl2ba += usize::from(ba <= l);
                    }
                    if let Some(s) = spot {
                        with_spot += 1;
                        le_spot += usize::from(ba <= s);
                    }
                    println!(
                        "{name:<24} {line:>4} {:>7} {:>9} {:>4} {ba:>7} {:>9.3} {:>7} {:>7}",
                        tgba.states.len(),
                        tgba.edges.len(),
                        tgba.acceptance_sets,
                        best.as_secs_f64() * 1000.0,
                        show(ltl2ba),
                        show(spot)
                    );
                }
                _ => println!(
                    "{name:<24} {line:>4} {:>7} {:>9} {:>4} {:>7} {:>9} {:>7} {:>7}",
                    "over",
                    "-",
                    "-",
                    "-",
                    "-",
                    show(ltl2ba),
                    show(spot)
                ),
            }
        }
    }
    times.sort();
    let median = times.get(times.len() / 2).copied().unwrap_or_default();
    println!();
    println!(
        "translated {done} of {total} formulas (limit {MAX_STATES} TGBA states); median {:.3} ms",
        median.as_secs_f64() * 1000.0
    );
    println!(
        "Büchi states <= LTL2BA 1.2b1 on {le_ltl2ba} of {with_ltl2ba} formulas it translated; <= Spot 2.12.1 on {le_spot} of {with_spot}"
    );
}
