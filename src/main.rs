//! `dexterc`, the dexter command line: `check` reports every mistake in
//! `.dx` files; `compile` prints a mission's later forms (LTL, automata,
//! R-posets, task DAG); `ltl` translates a formula; `schedule` and
//! `validate` solve and check `mrta-sched/1` scheduling instances; `plugin`
//! inspects WebAssembly plugins; `plan` generates a mission's strategies
//! and schedules them for one scene; `draft` asks a model for a mission and
//! keeps it only once it checks clean; `explain` describes a diagnostic code;
//! `fmt` lays `.dx` files out canonically; `lsp` is the editor server.

mod compile;
mod draft;
mod eval;
mod explain;
#[cfg(feature = "fleet")]
mod fleet;
mod fmt;
#[cfg(feature = "record")]
mod live;
mod plan;
mod plugin;
#[cfg(feature = "record")]
mod record;
mod report;
mod run;
mod schedule;

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use dexter_compiler::diagnostic::Code;
use dexter_compiler::model::Model;
use dexter_compiler::source::SourceMap;
use dexter_compiler::workspace::DiskFileSystem;

#[derive(Parser)]
#[command(name = "dexterc", version, about = "The dexter compiler for robot-fleet missions")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// Parsed once per process: the size of `run`'s options costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// Check .dx files and report every mistake.
    Check {
        /// The files to check; each is checked with everything it imports.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// `human` (rendered, with source) or `json` (one document on stdout).
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
    },
    /// Lay .dx files out in the one canonical layout (comments kept).
    Fmt {
        /// The files to format in place.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Only list the files that would change (exit 1 if any would).
        #[arg(long)]
        check: bool,
    },
    /// Run the language server on stdin and stdout (LSP 3.17).
    Lsp,
    /// Compile a mission and print one of its later forms.
    Compile {
        /// The mission file (checked with everything it imports).
        file: PathBuf,
        /// What to print: `ltl`, `tgba`, `nba`, `hoa`, `poset` or `dag`.
        #[arg(long, value_enum)]
        emit: Emit,
        /// `text`, `json`, `dot` (automata, dag) or `mermaid` (dag).
        #[arg(long, value_enum, default_value = "text")]
        format: OutputFormat,
    },
    /// Translate an LTL formula (Spot's syntax) to an automaton.
    Ltl {
        /// The formula, for instance 'G (fire -> F ext)'.
        formula: String,
        /// `hoa` (HOA v1), `dot`, or `stats` (states, edges, acceptance sets, time).
        #[arg(long, value_enum, default_value = "hoa")]
        emit: AutomatonEmit,
        /// State-based Büchi acceptance instead of transition-based generalised Büchi.
        #[arg(long)]
        ba: bool,
    },
    /// Inspect WebAssembly plugins (LLM providers, world simulators).
    Plugin {
        #[command(subcommand)]
        command: PluginCommand,
    },
    /// Schedule an `mrta-sched/1` instance; writes an `mrta-sched-solution/1` document.
    Schedule {
        /// The instance (JSON).
        instance: PathBuf,
        /// Seconds to search before returning the best schedule found.
        #[arg(long, default_value_t = 10.0)]
        time_limit: f64,
        /// Seed of the randomised search (the same seed gives the same search).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Where to write the solution (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Report progress on stderr even when it is not a terminal.
        #[arg(long)]
        progress: bool,
        /// The search: `hybrid` (priority rules, large-neighbourhood search and branch-and-bound
        /// over placements) or `milp` (the paper's: branch-and-bound over strategies with an
        /// assignment-and-timing MILP at each node; for small instances).
        #[arg(long, value_enum, default_value = "hybrid")]
        method: SearchMethod,
    },
    /// Check a solution against its instance; prints the makespan.
    Validate {
        /// The `mrta-sched/1` instance.
        instance: PathBuf,
        /// The `mrta-sched-solution/1` document.
        solution: PathBuf,
    },
    /// Comprehend a mission, generate each task's strategies and schedule them for one scene.
    Plan {
        /// The mission file (checked with everything it imports).
        file: PathBuf,
        /// A `dexter-scene/1` file: robots and the features found (default: the fleet at its
        /// starts and the world's known features).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// `rules` (the mission's declared strategies), `replay:CASSETTE.json` (a recorded
        /// session) or a provider plugin `FILE.wasm`.
        #[arg(long, default_value = "rules")]
        llm: String,
        /// What to print: the layered DAG or the plan.
        #[arg(long, value_enum, default_value = "plan")]
        emit: plan::PlanEmit,
        /// `text` or `json`; the layered DAG also as `dot` or `mermaid`.
        #[arg(long, value_enum, default_value = "text")]
        format: OutputFormat,
        /// Seconds the scheduler may search.
        #[arg(long, default_value_t = 5.0)]
        time_limit: f64,
        /// Seed of the scheduler's randomised search.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Ask all four stages in one prompt (the paper's published code).
        #[arg(long)]
        one_shot: bool,
        /// Stages to leave out (ablation), comma-separated.
        #[arg(long, value_enum, value_delimiter = ',')]
        skip: Vec<plan::SkipStage>,
        /// Answers to the JSON stage before falling back to the declared strategies.
        #[arg(long, default_value_t = 3)]
        max_answers: u32,
        /// Print the generation log and per-stage counts on stderr.
        #[arg(long)]
        log: bool,
    },
    /// Ask a model for a .dx mission over a fleet; diagnostics go back until it checks clean.
    Draft {
        /// The mission in the operator's words.
        text: String,
        /// The fleet file the mission imports.
        #[arg(long)]
        fleet: PathBuf,
        /// `replay:CASSETTE.json` (a recorded session) or a provider plugin `FILE.wasm`.
        #[arg(long)]
        llm: String,
        /// Where to write the checked mission (default: stdout, checked as `./draft.dx`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Answers before giving up (nothing is written then).
        #[arg(long, default_value_t = 4)]
        max_answers: u32,
    },
    /// Run a mission against a simulated world: events, re-planning, verification, a run log.
    Run {
        /// The mission file (checked with everything it imports).
        file: PathBuf,
        /// A `dexter-scenario/1` file (default: the one in `scenarios/` beside the mission whose
        /// `mission` field names it).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// `rules` (the mission's declared strategies), `replay:CASSETTE.json` or a provider
        /// plugin (`FILE.wasm` or a shipped one's name).
        #[arg(long, default_value = "rules")]
        llm: String,
        /// The world simulator plugin: `FILE.wasm` (a new build is swapped in while the mission
        /// runs) or a shipped one's name.
        #[arg(long, default_value = "grid-world")]
        sim: String,
        /// `auto` (approve every step), `ask` (prompt on the terminal) or `script FILE`
        /// (recorded decisions).
        #[arg(long, num_args = 1..=2, value_names = ["MODE", "FILE"])]
        approve: Vec<String>,
        /// Seed of the simulator's randomness (overrides the scenario's) and of the scheduler.
        #[arg(long)]
        seed: Option<u64>,
        /// Run to this many simulated seconds (default: until every task is done and nothing has
        /// happened for 120 s, at most 3600 s).
        #[arg(long)]
        until: Option<f64>,
        /// Simulated seconds per step of the world.
        #[arg(long, default_value_t = 1.0)]
        step: f64,
        /// Seconds the scheduler may search per re-plan.
        #[arg(long, default_value_t = 0.2)]
        plan_time: f64,
        /// Simulated seconds per wall-clock second (0: as fast as it goes; with `--fleet zenoh`
        /// the fleet runs in real time: 1 unless given).
        #[arg(long, default_value_t = 0.0)]
        pace: f64,
        /// Write the run log (JSON lines) here, as the run goes.
        #[arg(long)]
        log: Option<PathBuf>,
        /// Write the metrics (JSON) here at the end.
        #[arg(long)]
        metrics: Option<PathBuf>,
        /// Record the run as MCAP here (Foxglove opens it; `dexterc explain` reads it). Default:
        /// `runs/MISSION-YYYYMMDD-HHMMSS.mcap` (the folder is `$DEXTER_RUNS` when set).
        #[arg(long)]
        record: Option<PathBuf>,
        /// Write no recording.
        #[arg(long, conflicts_with = "record")]
        no_record: bool,
        /// Serve the run live to Foxglove (its WebSocket protocol) on this address.
        #[arg(long, num_args = 0..=1, default_missing_value = "127.0.0.1:8765", value_name = "HOST:PORT")]
        live: Option<String>,
        /// `sim` (the simulator plays every robot), `zenoh` (the robots are agents on the
        /// network: `dexterc robot`) or `ros2` (the same over ROS 2 topics, `ROS_DOMAIN_ID`;
        /// `RMW_IMPLEMENTATION` rmw_zenoh_cpp, the default, or a DDS one).
        #[arg(long, value_enum, default_value = "sim")]
        fleet: FleetKind,
        /// With `--fleet zenoh|ros2`: the endpoints to listen on (default tcp/127.0.0.1:7447;
        /// none over DDS, which discovers its peers).
        #[arg(long)]
        listen: Vec<String>,
        /// With `--fleet zenoh|ros2`: endpoints to connect to (a router, or agents that listen).
        #[arg(long)]
        connect: Vec<String>,
        /// With `--fleet zenoh|ros2`: seconds to wait for every robot's agent; robots without one
        /// then count as failed.
        #[arg(long)]
        join_timeout: Option<f64>,
        /// Baseline: the greedy list schedule instead of the optimiser.
        #[arg(long, hide = true)]
        greedy: bool,
        /// Baseline: generate strategies at every event, whatever the policy says.
        #[arg(long, hide = true)]
        generate_every_event: bool,
    },
    /// A robot agent: joins a run over Zenoh or ROS 2 and plays its robots in a simulator of its
    /// own.
    Robot {
        /// A robot this agent serves (repeat for several).
        #[arg(long = "id", required = true)]
        ids: Vec<String>,
        /// Join only this mission's runs (its file name without `.dx`; default: the first run
        /// that lists one of the robots).
        #[arg(long)]
        mission: Option<String>,
        /// Endpoints to connect to (default tcp/127.0.0.1:7447, where `dexterc run --fleet
        /// zenoh` listens).
        #[arg(long)]
        connect: Vec<String>,
        /// Endpoints to listen on, for a planner that connects.
        #[arg(long)]
        listen: Vec<String>,
        /// `zenoh` (dexter's own keys) or `ros2` (ROS 2 topics, `ROS_DOMAIN_ID`,
        /// `RMW_IMPLEMENTATION`), as the planner's `--fleet`.
        #[arg(long, value_enum, default_value = "zenoh")]
        link: LinkKind,
        /// The world simulator plugin the agent plays its robots in.
        #[arg(long, default_value = "grid-world")]
        sim: String,
    },
    /// Seeded trials of the shipped scenarios, dexter and two baselines side by side (Table II).
    Eval {
        /// Trials per scenario and method; trial k uses seed SEED + k.
        #[arg(long, default_value_t = 3)]
        trials: u32,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Only these cases (`I`, `II`, `mono`, `dual`, `compound`), comma-separated.
        #[arg(long, value_delimiter = ',')]
        only: Vec<String>,
        /// The provider: `declared` (a stand-in model in process answering with the declared
        /// strategies, so queries are counted), `rules`, or any `--llm` of `dexterc run`.
        #[arg(long, default_value = "declared")]
        llm: String,
        /// Seconds the scheduler may search per re-plan.
        #[arg(long, default_value_t = 0.2)]
        plan_time: f64,
        /// Simulated seconds per trial (default: I and II until every task is done and quiet, the
        /// task mixes 10 000 s).
        #[arg(long)]
        until: Option<f64>,
        /// Also write the table as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Explain a diagnostic code (`dexterc explain E0201`) or a run log (`dexterc explain run.jsonl`).
    Explain {
        /// The code (`all` lists every code), or a run log written by `dexterc run --log`.
        code: String,
    },
}

/// Who plays the robots of a run.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum FleetKind {
    Sim,
    Zenoh,
    Ros2,
}

/// How `dexterc schedule` searches.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SearchMethod {
    Hybrid,
    Milp,
}

/// What carries a robot agent's messages.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum LinkKind {
    Zenoh,
    Ros2,
}

#[derive(Subcommand)]
enum PluginCommand {
    /// The world and version a plugin implements, its imports and permissions, and a probe call.
    Check {
        /// The component (`.wasm`; its manifest is `FILE.wasm.json` when present), or the name
        /// of a plugin dexter ships (`openai-compatible`, `replay`).
        file: PathBuf,
        /// Keep watching the file: check each new build, and swap it in only if it passes.
        #[arg(long)]
        watch: bool,
    },
    /// The plugins dexter ships, and those in some folders (default: $DEXTER_PLUGIN_PATH, else
    /// ~/.local/share/dexter/plugins).
    List { folders: Vec<PathBuf> },
}

#[derive(Clone, Copy, ValueEnum)]
enum Emit {
    /// The mission formula and its propositions.
    Ltl,
    /// The mission's transition-based generalised Büchi automaton.
    Tgba,
    /// The mission's state-based Büchi automaton.
    Nba,
    /// The state-based Büchi automaton in HOA (the same as `nba` in text).
    Hoa,
    /// The R-posets of the nominal goals, of each rule and of rules that share tasks.
    Poset,
    /// The task DAG: task types with precedence, exclusion and priority edges.
    Dag,
}

#[derive(Clone, Copy, ValueEnum)]
enum AutomatonEmit {
    Hoa,
    Dot,
    Stats,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum OutputFormat {
    /// Readable text; HOA v1 for automata.
    Text,
    Json,
    /// Graphviz, for automata and the task DAG.
    Dot,
    /// A Mermaid flowchart, for the task DAG.
    Mermaid,
}

#[derive(Clone, Copy, ValueEnum)]
enum Format {
    Human,
    Json,
}

/// Exit codes: 0 no errors, 1 errors in the input, 2 unreadable input or wrong usage.
fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) => {
            let code = if error.use_stderr() { 2 } else { 0 };
            let _ = error.print();
            return ExitCode::from(code);
        }
    };
    match cli.command {
        Command::Check { files, format } => check(&files, format),
        Command::Fmt { files, check } => fmt::fmt(&files, check),
        Command::Lsp => ExitCode::from(dexter_lsp::run_stdio()),
        Command::Compile { file, emit, format } => compile(&file, emit, format),
        Command::Ltl { formula, emit, ba } => translate(&formula, emit, ba),
        Command::Plugin { command: PluginCommand::Check { file, watch } } => plugin::check(&file, watch),
        Command::Plugin { command: PluginCommand::List { folders } } => plugin::list(&folders),
        Command::Explain { code } if code.ends_with(".jsonl") || Path::new(&code).is_file() => {
            explain::explain_log(Path::new(&code))
        }
        Command::Explain { code } => explain(&code),
        Command::Eval { trials, seed, only, llm, plan_time, until, json } => eval::eval(&eval::EvalArgs {
            trials,
            seed,
            only: &only,
            llm: &llm,
            plan_time,
            until,
            json: json.as_deref(),
        }),
        Command::Run {
            file,
            scenario,
            llm,
            sim,
            approve,
            seed,
            until,
            step,
            plan_time,
            pace,
            log,
            metrics,
            record,
            no_record,
            live,
            fleet,
            listen,
            connect,
            join_timeout,
            greedy,
            generate_every_event,
        } => {
            if fleet == FleetKind::Sim
                && (!listen.is_empty() || !connect.is_empty() || join_timeout.is_some())
            {
                eprintln!("error: --listen, --connect and --join-timeout go with --fleet zenoh or ros2");
                return ExitCode::from(2);
            }
            let join_timeout = join_timeout.unwrap_or(30.0);
            let ros2 = fleet == FleetKind::Ros2;
            let link =
                (fleet != FleetKind::Sim).then_some(run::LinkArgs { listen, connect, join_timeout, ros2 });
            let args = run::RunArgs {
                mission: &file,
                scenario: scenario.as_deref(),
                llm: &llm,
                sim: &sim,
                approve: &approve,
                seed,
                until,
                step,
                plan_time,
                pace,
                log: log.as_deref(),
                metrics: metrics.as_deref(),
                record: match (record.as_deref(), no_record) {
                    (Some(path), _) => run::Record::To(path),
                    (None, true) => run::Record::Off,
                    (None, false) => run::Record::Default,
                },
                live: live.as_deref(),
                greedy,
                generate_every_event,
                quiet: false,
                link,
            };
            with_model(&file, |model, sources| run::run(model, sources, &args))
        }
        Command::Robot { ids, mission, connect, listen, link, sim } => {
            robot(&ids, mission.as_deref(), &connect, &listen, link == LinkKind::Ros2, &sim)
        }
        Command::Schedule { instance, time_limit, seed, out, progress, method } => {
            schedule::schedule(&schedule::ScheduleArgs {
                instance: &instance,
                time_limit,
                seed,
                out: out.as_deref(),
                progress,
                method: match method {
                    SearchMethod::Hybrid => dexter_runtime::schedule::Method::Hybrid,
                    SearchMethod::Milp => dexter_runtime::schedule::Method::StrategyMilp,
                },
            })
        }
        Command::Validate { instance, solution } => schedule::validate(&instance, &solution),
        Command::Plan {
            file,
            scene,
            llm,
            emit,
            format,
            time_limit,
            seed,
            one_shot,
            skip,
            max_answers,
            log,
        } => {
            let args = plan::PlanArgs {
                scene: scene.as_deref(),
                llm: &llm,
                emit,
                format,
                time_limit,
                seed,
                one_shot,
                skip: &skip,
                max_answers,
                log,
            };
            with_model(&file, |model, sources| plan::plan(model, sources, &args))
        }
        Command::Draft { text, fleet, llm, out, max_answers } => draft::draft(&draft::DraftArgs {
            text: &text,
            fleet: &fleet,
            llm: &llm,
            out: out.as_deref(),
            max_answers,
        }),
    }
}

#[cfg(feature = "fleet")]
fn robot(
    ids: &[String],
    mission: Option<&str>,
    connect: &[String],
    listen: &[String],
    ros2: bool,
    sim: &str,
) -> ExitCode {
    fleet::robot(&fleet::RobotArgs { ids, mission, connect, listen, ros2, sim })
}

#[cfg(not(feature = "fleet"))]
fn robot(_: &[String], _: Option<&str>, _: &[String], _: &[String], _: bool, _: &str) -> ExitCode {
    eprintln!("error: this build of dexterc has no fleet link (it was built without the `fleet` feature)");
    ExitCode::from(2)
}

/// Colour only on a terminal, and never when `NO_COLOR` is set.
fn colour() -> bool {
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}

fn check(files: &[PathBuf], format: Format) -> ExitCode {
    let outcome = dexter_compiler::check_files(&DiskFileSystem, files);
    let sources = &outcome.workspace.sources;
    for unreadable in &outcome.unreadable {
        eprintln!("error: cannot read `{}`: {}", unreadable.path.display(), unreadable.reason);
    }
    match format {
        Format::Json => {
            let document = report::json(sources, &outcome.diagnostics, &outcome.unreadable);
            let mut stdout = std::io::stdout().lock();
            let written =
                serde_json::to_writer_pretty(&mut stdout, &document).is_ok() && writeln!(stdout).is_ok();
            if !written {
                return ExitCode::from(2);
            }
        }
        Format::Human => {
            let mut stderr = std::io::stderr().lock();
            let _ = write!(stderr, "{}", report::render(sources, &outcome.diagnostics, colour()));
            let summary = report::summary(&outcome.diagnostics, sources.len(), outcome.unreadable.len());
            let _ = writeln!(stderr, "{summary}");
        }
    }
    if !outcome.unreadable.is_empty() {
        ExitCode::from(2)
    } else if outcome.diagnostics.iter().any(|d| d.is_error()) {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

/// Checks the mission like `check` (diagnostics on stderr, same exit
/// codes), then prints the requested form on stdout.
/// Checks one mission like `check` (diagnostics on stderr, exit 2 when
/// unreadable, 1 with errors), then hands its model to `then`.
fn with_model(file: &Path, then: impl FnOnce(&Model, &SourceMap) -> ExitCode) -> ExitCode {
    let outcome = dexter_compiler::check_files(&DiskFileSystem, &[file.to_path_buf()]);
    let sources = &outcome.workspace.sources;
    if let Some(unreadable) = outcome.unreadable.first() {
        eprintln!("error: cannot read `{}`: {}", unreadable.path.display(), unreadable.reason);
        return ExitCode::from(2);
    }
    if !outcome.diagnostics.is_empty() {
        eprint!("{}", report::render(sources, &outcome.diagnostics, colour()));
    }
    let Some((_, Some(model))) = outcome.models.first() else {
        eprintln!("{}", report::summary(&outcome.diagnostics, sources.len(), 0));
        return ExitCode::from(1);
    };
    then(model, sources)
}

fn compile(file: &Path, emit: Emit, format: OutputFormat) -> ExitCode {
    with_model(file, |model, sources| compile_model(model, sources, emit, format))
}

fn compile_model(model: &Model, sources: &SourceMap, emit: Emit, format: OutputFormat) -> ExitCode {
    let form = match format {
        OutputFormat::Text => Some(compile::AutomatonForm::Hoa),
        OutputFormat::Dot => Some(compile::AutomatonForm::Dot),
        OutputFormat::Json => Some(compile::AutomatonForm::Stats { json: true }),
        OutputFormat::Mermaid => None,
    };
    let json = matches!(format, OutputFormat::Json);
    let output = match (emit, format, form) {
        (Emit::Ltl | Emit::Poset, OutputFormat::Dot | OutputFormat::Mermaid, _) => {
            Err("`--emit ltl` and `--emit poset` print as text or json".to_string())
        }
        (Emit::Ltl, ..) => compile::emit_ltl(model, sources, json),
        (Emit::Poset, ..) => compile::emit_poset(model, sources, json),
        (Emit::Dag, ..) => compile::emit_dag(
            model,
            sources,
            match format {
                OutputFormat::Text => compile::DagForm::Text,
                OutputFormat::Json => compile::DagForm::Json,
                OutputFormat::Dot => compile::DagForm::Dot,
                OutputFormat::Mermaid => compile::DagForm::Mermaid,
            },
        ),
        (_, _, None) => Err("automata print as text (HOA), json (stats) or dot".to_string()),
        (Emit::Tgba, _, Some(form)) => compile::emit_automaton(model, form, false),
        (Emit::Nba | Emit::Hoa, _, Some(form)) => compile::emit_automaton(model, form, true),
    };
    match output {
        Ok(text) => {
            let mut stdout = std::io::stdout().lock();
            if write!(stdout, "{text}").is_err() || (!text.ends_with('\n') && writeln!(stdout).is_err()) {
                return ExitCode::from(2);
            }
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(1)
        }
    }
}

fn translate(text: &str, emit: AutomatonEmit, ba: bool) -> ExitCode {
    let mut ltl = dexter_compiler::ltl::Ltl::new();
    let formula = match ltl.parse(text) {
        Ok(f) => f,
        Err(error) => {
            // Shown like every other diagnostic, on the formula as a source.
            let mut sources = dexter_compiler::source::SourceMap::default();
            let file = sources.add("<formula>".into(), text.to_string());
            // Past the end, point at the last character: miette draws
            // nothing beyond its source.
            let span = |start: usize, end: usize| {
                let last = text.char_indices().last().map_or((0, 0), |(i, c)| (i, i + c.len_utf8()));
                let (start, end) = if start >= text.len() { last } else { (start, end) };
                dexter_compiler::source::Span::new(file, start, end)
            };
            let diagnostic = error.to_diagnostic(text, span, "propositions");
            eprint!("{}", report::render(&sources, &[diagnostic], colour()));
            return ExitCode::from(1);
        }
    };
    let form = match emit {
        AutomatonEmit::Hoa => compile::AutomatonForm::Hoa,
        AutomatonEmit::Dot => compile::AutomatonForm::Dot,
        AutomatonEmit::Stats => compile::AutomatonForm::Stats { json: false },
    };
    match compile::automaton(&mut ltl, formula, form, ba) {
        Ok(out) => {
            let mut stdout = std::io::stdout().lock();
            if write!(stdout, "{out}").is_err() {
                return ExitCode::from(2);
            }
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(1)
        }
    }
}

fn explain(code: &str) -> ExitCode {
    if code == "all" {
        for code in Code::ALL {
            println!("{}  {:<8} {}", code.as_str(), code.severity().as_str(), code.title());
        }
        return ExitCode::SUCCESS;
    }
    match Code::parse(code) {
        Some(code) => {
            println!(
                "{} ({}): {}\n\n{}",
                code.as_str(),
                code.severity().as_str(),
                code.title(),
                code.explanation()
            );
            ExitCode::SUCCESS
        }
        None => {
            eprintln!("error: no diagnostic code `{code}`; `dexterc explain all` lists them");
            ExitCode::from(2)
        }
    }
}
