//! `dexterc explain run.jsonl`: a run log as a readable timeline (events,
//! the modules they ran and why, what changed, reviews, the world's
//! messages) and a Gantt chart of what each robot did, in the terminal.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;

use dexter_runtime::run::journal::{self, Entry};

/// Most plan changes listed per re-plan.
const CHANGES_SHOWN: usize = 6;
/// Columns of the Gantt chart's time axis.
const WIDTH: usize = 72;

/// A run log (`dexter-run/1` JSON lines) or a recording (MCAP) of a run.
pub fn explain_log(path: &Path) -> ExitCode {
    let bytes = match std::fs::read(path) {
        Ok(bytes) => bytes,
        Err(e) => {
            eprintln!("error: cannot read `{}`: {e}", path.display());
            return ExitCode::from(2);
        }
    };
    let read = if bytes.starts_with(MCAP_MAGIC) {
        read_recording(&bytes)
    } else {
        match String::from_utf8(bytes) {
            Ok(text) => journal::read(&text).map(|(entries, cut)| {
                let cut = cut.then_some(
                    "the log's last line is cut off (the run was stopped while writing it); left out",
                );
                (entries, cut)
            }),
            Err(_) => Err("neither a run log (UTF-8 JSON lines) nor an MCAP recording".into()),
        }
    };
    match read {
        Ok((entries, cut)) => {
            print!("{}", render(&entries));
            if let Some(note) = cut {
                eprintln!("note: {note}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: `{}`: {e}", path.display());
            ExitCode::from(2)
        }
    }
}

/// The first bytes of an MCAP file.
const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

type Read = Result<(Vec<Entry>, Option<&'static str>), String>;

#[cfg(feature = "record")]
fn read_recording(bytes: &[u8]) -> Read {
    let (entries, cut) = crate::record::read_log(bytes)?;
    Ok((entries, cut.then_some("the recording ends early (the run was stopped while writing it)")))
}

#[cfg(not(feature = "record"))]
fn read_recording(_: &[u8]) -> Read {
    Err("an MCAP recording, which this build of dexterc cannot read (built without `record`)".into())
}

pub fn render(entries: &[Entry]) -> String {
    let mut out = String::new();
    for entry in entries {
        match entry {
            Entry::Start { mission, scenario, seed, robots, approver, llm, .. } => {
                let _ = writeln!(
                    out,
                    "run of {mission} on {scenario} (seed {seed}, llm {llm}, approve {approver})"
                );
                let _ = writeln!(out, "robots: {}\n", robots.join(", "));
            }
            Entry::Events { t, events, modules, plan, refused, warnings, .. } => {
                for (i, e) in events.iter().enumerate() {
                    let time = if i == 0 { format!("{t:>8.1} s") } else { " ".repeat(10) };
                    let _ = writeln!(out, "{time}  {}: {}", e.kind, e.what);
                }
                for m in modules {
                    let llm = if m.llm_queries > 0 {
                        format!(", {} LLM queries", m.llm_queries)
                    } else {
                        String::new()
                    };
                    let _ =
                        writeln!(out, "{:12}{} ({:.1} ms{llm}) for {}", "", m.module, m.ms, m.why.join(", "));
                    if !m.stages.is_empty() {
                        let _ = writeln!(out, "{:14}stages {}", "", m.stages.join(", "));
                    }
                    let shown = if m.module == "reschedule" { CHANGES_SHOWN } else { usize::MAX };
                    for c in m.changes.iter().take(shown) {
                        let _ = writeln!(out, "{:14}{c}", "");
                    }
                    if m.changes.len() > shown {
                        let _ = writeln!(out, "{:14}... {} more changes", "", m.changes.len() - shown);
                    }
                    if m.module == "reschedule"
                        && let Some(p) = plan
                    {
                        let subtasks: usize = p.robots.iter().map(|r| r.entries.len()).sum();
                        let _ = writeln!(
                            out,
                            "{:14}plan: {subtasks} subtasks, ends at {:.1} s (bound {:.1} s, {})",
                            "", p.makespan, p.bound, p.status
                        );
                    }
                }
                if let Some(why) = refused {
                    let _ = writeln!(out, "{:12}refused: {why}", "");
                }
                for w in warnings {
                    let _ = writeln!(out, "{:12}warning: {w}", "");
                }
            }
            Entry::Review { t, gate, occurrence, by, decision, reason } => {
                if by == "auto" && decision == "approve" {
                    continue;
                }
                let reason = if reason.is_empty() { String::new() } else { format!(" ({reason})") };
                let _ = writeln!(out, "{t:>8.1} s  {gate} review {occurrence} by {by}: {decision}{reason}");
            }
            Entry::World { t, message } => {
                let _ = writeln!(out, "{t:>8.1} s  world: {message}");
            }
            Entry::Subtask { t, task, state, .. } if state == "task done" => {
                let _ = writeln!(out, "{t:>8.1} s  done: {task}");
            }
            Entry::Subtask { t, robot, subtask, state, .. } if state == "failed" || state == "redo" => {
                let _ = writeln!(out, "{t:>8.1} s  {subtask} on {robot}: {state}");
            }
            Entry::Subtask { .. } => {}
            Entry::End { t, reason, metrics } => {
                let _ = writeln!(out, "{t:>8.1} s  end: {reason}\n");
                out.push_str(&crate::run::summary(metrics));
            }
        }
    }
    out.push('\n');
    out.push_str(&gantt(entries));
    out
}

/// What each robot did, one row per robot; a letter per task instance
/// (listed below the chart), `x` where a robot was lost.
fn gantt(entries: &[Entry]) -> String {
    let robots: Vec<String> = match entries.first() {
        Some(Entry::Start { robots, .. }) => robots.clone(),
        _ => return String::new(),
    };
    let end = entries.iter().map(Entry::time).fold(0.0f64, f64::max).max(1.0);
    let mut open: BTreeMap<String, (String, String, f64)> = BTreeMap::new();
    let mut bars: Vec<(String, String, f64, f64)> = Vec::new();
    let mut lost: BTreeMap<String, f64> = BTreeMap::new();
    for entry in entries {
        match entry {
            Entry::Subtask { t, robot, subtask, task, state } => match state.as_str() {
                "started" => {
                    open.insert(subtask.clone(), (robot.clone(), task.clone(), *t));
                }
                "done" | "failed" => {
                    if let Some((robot, task, start)) = open.remove(subtask) {
                        bars.push((robot, task, start, *t));
                    }
                }
                _ => {}
            },
            Entry::Events { t, events, .. } => {
                for e in events.iter().filter(|e| e.kind == "robot failure") {
                    lost.entry(e.what.clone()).or_insert(*t);
                }
            }
            _ => {}
        }
    }
    for (_, (robot, task, start)) in open {
        bars.push((robot, task, start, end));
    }
    let mut tasks: Vec<&str> = bars.iter().map(|b| b.1.as_str()).collect();
    tasks.sort();
    tasks.dedup();
    let letter = |task: &str| -> char {
        match tasks.iter().position(|t| *t == task) {
            Some(i) if tasks.len() <= 52 => {
                (if i < 26 { b'a' + i as u8 } else { b'A' + (i - 26) as u8 }) as char
            }
            _ => '#',
        }
    };
    let column = |t: f64| ((t / end * WIDTH as f64).floor() as usize).min(WIDTH - 1);
    let name_width = robots.iter().map(String::len).max().unwrap_or(5);
    let mut out = format!("what each robot did, 0 - {end:.0} s ({:.1} s per column):\n", end / WIDTH as f64);
    for robot in &robots {
        let mut row = vec!['.'; WIDTH];
        for (_, task, start, stop) in bars.iter().filter(|b| b.0 == *robot) {
            for cell in row.iter_mut().take(column(*stop) + 1).skip(column(*start)) {
                *cell = letter(task);
            }
        }
        if let Some(t) = lost.get(robot) {
            for cell in row.iter_mut().skip(column(*t)) {
                *cell = 'x';
            }
        }
        let _ = writeln!(out, "  {robot:<name_width$} |{}|", row.into_iter().collect::<String>());
    }
    if tasks.len() <= 52 {
        let legend: Vec<String> = tasks.iter().map(|t| format!("{} {t}", letter(t))).collect();
        for chunk in legend.chunks(4) {
            let _ = writeln!(out, "  {}", chunk.join("   "));
        }
    }
    out
}
