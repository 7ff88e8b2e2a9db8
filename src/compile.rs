//! `dexterc compile`: a checked mission's later forms: `--emit ltl` (the
//! mission formula, its nominal part, each reactive rule, and what each
//! proposition stands for), its automata (`tgba`, `nba`, `hoa`), its
//! R-posets (`poset`) and task DAG (`dag`); and the automaton printing
//! `dexterc ltl` shares.

use dexter_compiler::automata::degeneralize::Buchi;
use dexter_compiler::automata::{Tgba, TranslationError};
use dexter_compiler::dag::TaskDag;
use dexter_compiler::ltl::lower::{MissionLtl, PropKind};
use dexter_compiler::ltl::{Formula, Ltl};
use dexter_compiler::model::Model;
use dexter_compiler::poset::{self, Bound, Limits, MissionPosets, PosetError, PosetSet, RPoset};
use dexter_compiler::source::{SourceMap, Span};
use serde::Serialize;

#[derive(Serialize)]
struct JsonLtl {
    version: u32,
    phi: String,
    nominal: String,
    rules: Vec<JsonRule>,
    propositions: Vec<JsonProposition>,
}

#[derive(Serialize)]
struct JsonRule {
    observation: String,
    response: String,
    formula: String,
    file: String,
    line: usize,
}

#[derive(Serialize)]
struct JsonProposition {
    name: String,
    /// `task` or `observation`
    kind: &'static str,
    /// The task or the observed feature kind.
    of: String,
    file: String,
    line: usize,
}

fn place(sources: &SourceMap, span: Span) -> (String, usize) {
    let file = sources.get(span.file);
    (file.path.display().to_string(), file.line_column(span.start).line)
}

/// The mission in LTL, with the store its formulas live in.
pub fn lowered(model: &Model) -> Result<(Ltl, MissionLtl), String> {
    let mut ltl = Ltl::new();
    match dexter_compiler::ltl::lower::lower_mission(model, &mut ltl) {
        Some(mission) => Ok((ltl, mission)),
        None => Err("the file has no mission to compile".into()),
    }
}

pub fn emit_ltl(model: &Model, sources: &SourceMap, json: bool) -> Result<String, String> {
    let (ltl, mission) = lowered(model)?;
    let MissionLtl { phi, nominal, rules, propositions } = &mission;
    let describe = |kind: &PropKind| match kind {
        PropKind::Task(task) => ("task", model.tasks[task.0 as usize].name.clone()),
        PropKind::Observation { feature, .. } => ("observation", feature.clone()),
    };
    if json {
        let document = JsonLtl {
            version: 1,
            phi: ltl.display(*phi),
            nominal: ltl.display(*nominal),
            rules: rules
                .iter()
                .map(|r| {
                    let (file, line) = place(sources, r.span);
                    JsonRule {
                        observation: ltl.display(r.observation),
                        response: ltl.display(r.response),
                        formula: ltl.display(r.formula),
                        file,
                        line,
                    }
                })
                .collect(),
            propositions: propositions
                .iter()
                .map(|p| {
                    let (kind, of) = describe(&p.kind);
                    let (file, line) = place(sources, p.span);
                    JsonProposition { name: p.name.clone(), kind, of, file, line }
                })
                .collect(),
        };
        return serde_json::to_string_pretty(&document).map_err(|e| e.to_string());
    }
    let mut out = format!("phi     = {}\nnominal = {}\n", ltl.display(*phi), ltl.display(*nominal));
    for (index, rule) in rules.iter().enumerate() {
        let (file, line) = place(sources, rule.span);
        out.push_str(&format!("rule {:<3} = {}   ({file}:{line})\n", index + 1, ltl.display(rule.formula)));
    }
    out.push_str("propositions:\n");
    let width = propositions.iter().map(|p| p.name.len()).max().unwrap_or(0);
    for p in propositions {
        let (kind, of) = describe(&p.kind);
        let (file, line) = place(sources, p.span);
        out.push_str(&format!("  {:<width$}  {kind} `{of}` ({file}:{line})\n", p.name));
    }
    Ok(out)
}

/// How an automaton is printed.
#[derive(Clone, Copy)]
pub enum AutomatonForm {
    Hoa,
    Dot,
    /// One line of text, or a JSON object.
    Stats {
        json: bool,
    },
}

/// Most automaton states a translation builds before it gives up.
pub const MAX_STATES: usize = 100_000;

/// Translates `f` and prints the TGBA, or with `ba` the state-based Büchi
/// automaton, in the given form. A conjunction too large for one
/// automaton is printed as the automata of its conjuncts, translated
/// apart: their product is the automaton of `f`, and every check the
/// compiler makes on it (acceptance of a trace) is made part by part.
pub fn automaton(ltl: &mut Ltl, f: Formula, form: AutomatonForm, ba: bool) -> Result<String, String> {
    let started = std::time::Instant::now();
    let parts: Vec<(Formula, Tgba)> = match Tgba::from_ltl(ltl, f, MAX_STATES) {
        Ok(tgba) => vec![(f, tgba)],
        Err(TranslationError::TooManyTerms(_) | TranslationError::TooManyStates(_))
            if ltl.conjuncts(f).len() > 1 =>
        {
            let conjuncts = ltl.conjuncts(f);
            let mut parts = Vec::new();
            for part in conjuncts {
                parts.push((part, Tgba::from_ltl(ltl, part, MAX_STATES).map_err(translation_message)?));
            }
            eprintln!(
                "note: the formula is too large for one automaton; printing the automata of its {} conjuncts, \
                 whose product (generalised Büchi) is its automaton",
                parts.len()
            );
            parts
        }
        Err(error) => return Err(translation_message(error)),
    };
    let printed: Vec<(Formula, Tgba, Option<Buchi>)> = parts
        .into_iter()
        .map(|(g, tgba)| {
            let buchi = ba.then(|| tgba.to_buchi(ltl, g));
            (g, tgba, buchi)
        })
        .collect();
    let elapsed = started.elapsed().as_secs_f64() * 1000.0;
    let many = printed.len() > 1;
    let mut out = String::new();
    let mut stats = Vec::new();
    for (index, (g, tgba, buchi)) in printed.iter().enumerate() {
        let automaton = buchi.as_ref().map_or(tgba, |b| &b.tgba);
        let name = if many {
            format!("conjunct {} of {}: {}", index + 1, printed.len(), ltl.display(*g))
        } else {
            ltl.display(*g)
        };
        match form {
            AutomatonForm::Hoa => out.push_str(&match buchi {
                Some(b) => b.to_hoa(&name),
                None => tgba.to_hoa(&name),
            }),
            AutomatonForm::Dot => {
                let names: Vec<String> = automaton.states.iter().map(|s| ltl.display(*s)).collect();
                out.push_str(&match buchi {
                    Some(b) => b.to_dot(&names),
                    None => tgba.to_dot(&names),
                });
            }
            AutomatonForm::Stats { .. } => {
                let sets = if ba { 1 } else { tgba.acceptance_sets };
                stats.push((automaton.states.len(), automaton.edges.len(), sets));
            }
        }
    }
    if let AutomatonForm::Stats { json } = form {
        let kind = if ba { "buchi" } else { "tgba" };
        let (states, edges, sets) = stats[0];
        if json && !many {
            out = format!(
                "{{\"kind\": \"{kind}\", \"states\": {states}, \"edges\": {edges}, \"acceptance_sets\": {sets}, \"milliseconds\": {elapsed:.3}}}\n"
            );
        } else if json {
            let parts: Vec<String> = stats
                .iter()
                .map(|(s, e, a)| format!("{{\"states\": {s}, \"edges\": {e}, \"acceptance_sets\": {a}}}"))
                .collect();
            out = format!(
                "{{\"kind\": \"{kind}\", \"product_of\": [{}], \"milliseconds\": {elapsed:.3}}}\n",
                parts.join(", ")
            );
        } else {
            let kind = if ba { "state-based Büchi" } else { "transition-based generalised Büchi" };
            if many {
                out.push_str(&format!("product of {} {kind} automata, {elapsed:.3} ms:\n", stats.len()));
                for (index, (s, e, a)) in stats.iter().enumerate() {
                    out.push_str(&format!(
                        "  conjunct {}: {s} states, {e} edges, {a} acceptance sets\n",
                        index + 1
                    ));
                }
            } else {
                out.push_str(&format!(
                    "{kind}: {states} states, {edges} edges, {sets} acceptance sets, {elapsed:.3} ms\n"
                ));
            }
        }
    }
    Ok(out)
}

pub fn translation_message(error: TranslationError) -> String {
    match error {
        TranslationError::TooManyStates(n) => format!("the automaton has more than {n} states"),
        TranslationError::TooManyTerms(n) => {
            format!("a state expands into more than {n} terms; the formula is too large for now")
        }
        TranslationError::TooManyEventualities(_) => {
            "more than 64 eventualities (U, F, M); at most 64 are supported".to_string()
        }
    }
}

/// The mission's automaton: `tgba`, or `nba` (state-based Büchi).
pub fn emit_automaton(model: &Model, form: AutomatonForm, ba: bool) -> Result<String, String> {
    let (mut ltl, mission) = lowered(model)?;
    automaton(&mut ltl, mission.phi, form, ba)
}

/// The mission's R-posets, or an error message.
fn mission_posets(model: &Model) -> Result<(Ltl, MissionLtl, MissionPosets), String> {
    let (mut ltl, mission) = lowered(model)?;
    let posets =
        poset::mission_posets(&mut ltl, &mission, &Limits::default()).map_err(|error| match error {
            PosetError::Translation(error) => translation_message(error),
            PosetError::TooManySubtasks(n) => {
                format!("an R-poset would have {n} subtasks; at most {} are supported", poset::MAX_SUBTASKS)
            }
        })?;
    Ok((ltl, mission, posets))
}

/// One part of a mission's R-posets, as the outputs name it.
struct Part<'a> {
    /// `rule 2`, for warnings.
    name: String,
    /// `rule 2 (file:line) with the nominal goals`, for the listing.
    title: String,
    rule: Option<usize>,
    rules: Option<[usize; 2]>,
    set: &'a PosetSet,
}

fn parts<'a>(mission: &MissionLtl, sources: &SourceMap, posets: &'a MissionPosets) -> Vec<Part<'a>> {
    let mut parts = vec![Part {
        name: "the nominal goals".into(),
        title: "nominal goals".into(),
        rule: None,
        rules: None,
        set: &posets.nominal,
    }];
    for (i, set) in posets.rules.iter().enumerate() {
        let (file, line) = place(sources, mission.rules[i].span);
        parts.push(Part {
            name: format!("rule {}", i + 1),
            title: format!("rule {} ({file}:{line}) with the nominal goals", i + 1),
            rule: Some(i + 1),
            rules: None,
            set,
        });
    }
    for ((i, j), set) in &posets.pairs {
        parts.push(Part {
            name: format!("rules {} and {}", i + 1, j + 1),
            title: format!("rules {} and {} with the nominal goals", i + 1, j + 1),
            rule: None,
            rules: Some([i + 1, j + 1]),
            set,
        });
    }
    parts
}

/// One warning per part whose R-posets stopped at a bound, and one per
/// part no finite trace meets.
fn warn_bounds(parts: &[Part]) {
    for part in parts {
        for bound in &part.set.bounds_hit {
            let what = match bound {
                Bound::Subtasks(n) => format!("R-posets of at most {n} subtasks were searched"),
                Bound::Posets(n) => format!("only the best {n} R-posets are kept"),
                Bound::Search(n) => format!("the search stopped after {n} steps"),
            };
            eprintln!("warning: {}: {what}; more R-posets may exist", part.name);
        }
        if part.set.posets.is_empty() {
            eprintln!("warning: {}: no finite task trace meets it, so it has no R-poset", part.name);
        }
    }
}

/// `explore`, `a & b`, and `report#2` for a second subtask doing the same.
fn subtask_names(names: &[String], poset: &RPoset) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for (i, letter) in poset.subtasks.iter().enumerate() {
        let name = if letter.is_empty() {
            dexter_compiler::dag::OTHER_TASK.to_string()
        } else {
            letter.iter().map(|&p| names[p as usize].as_str()).collect::<Vec<_>>().join(" & ")
        };
        let repeat = poset.subtasks[..i].iter().filter(|l| *l == letter).count();
        out.push(if repeat == 0 { name } else { format!("{name}#{}", repeat + 1) });
    }
    out
}

#[derive(Serialize)]
struct JsonPosetSet {
    #[serde(skip_serializing_if = "Option::is_none")]
    rule: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rules: Option<[usize; 2]>,
    recurring: Vec<String>,
    /// Which bounds were hit: `subtasks`, `posets` or `search`.
    bounds_hit: Vec<&'static str>,
    posets: Vec<JsonPoset>,
}

#[derive(Serialize)]
struct JsonPoset {
    /// Each subtask's propositions.
    subtasks: Vec<Vec<String>>,
    /// `[earlier, later]` subtask indices.
    precedence: Vec<[usize; 2]>,
    exclusion: Vec<[usize; 2]>,
}

/// The `--emit poset` output, as text or JSON.
pub fn emit_poset(model: &Model, sources: &SourceMap, json: bool) -> Result<String, String> {
    let (ltl, mission, posets) = mission_posets(model)?;
    let names = ltl.prop_names();
    let parts = parts(&mission, sources, &posets);
    warn_bounds(&parts);
    if json {
        let document: Vec<JsonPosetSet> = parts
            .iter()
            .map(|Part { rule, rules, set, .. }| JsonPosetSet {
                rule: *rule,
                rules: *rules,
                recurring: set.recurring.iter().map(|&p| names[p as usize].clone()).collect(),
                bounds_hit: set
                    .bounds_hit
                    .iter()
                    .map(|b| match b {
                        Bound::Subtasks(_) => "subtasks",
                        Bound::Posets(_) => "posets",
                        Bound::Search(_) => "search",
                    })
                    .collect(),
                posets: set
                    .posets
                    .iter()
                    .map(|p| JsonPoset {
                        subtasks: p
                            .subtasks
                            .iter()
                            .map(|l| l.iter().map(|&i| names[i as usize].clone()).collect())
                            .collect(),
                        precedence: p.precedence.iter().map(|&(a, b)| [a, b]).collect(),
                        exclusion: p.exclusion.iter().map(|&(a, b)| [a, b]).collect(),
                    })
                    .collect(),
            })
            .collect();
        let document = serde_json::json!({ "version": 1, "parts": document });
        return serde_json::to_string_pretty(&document).map_err(|e| e.to_string());
    }
    let mut out = String::new();
    for Part { title, set, .. } in &parts {
        out.push_str(title);
        if !set.recurring.is_empty() {
            let recurring: Vec<&str> = set.recurring.iter().map(|&p| names[p as usize].as_str()).collect();
            out.push_str(&format!(" (recurring: {})", recurring.join(", ")));
        }
        out.push('\n');
        if set.posets.is_empty() {
            out.push_str("  no R-poset: no finite task trace meets it\n");
        }
        for (k, p) in set.posets.iter().enumerate() {
            let subtasks = subtask_names(names, p);
            let listed = if subtasks.is_empty() { "nothing to do".to_string() } else { subtasks.join(", ") };
            out.push_str(&format!("  R-poset {} of {}: {listed}\n", k + 1, set.posets.len()));
            for &(a, b) in &p.precedence {
                out.push_str(&format!("    {} -> {}\n", subtasks[a], subtasks[b]));
            }
            for &(a, b) in &p.exclusion {
                out.push_str(&format!("    {} <not with> {}\n", subtasks[a], subtasks[b]));
            }
        }
    }
    Ok(out)
}

/// How the task DAG is printed.
#[derive(Clone, Copy)]
pub enum DagForm {
    Text,
    Json,
    Dot,
    Mermaid,
}

/// The `--emit dag` output.
/// The mission's task DAG; a bound hit while finding its R-posets is a
/// warning on stderr.
pub fn task_dag(model: &Model, sources: &SourceMap) -> Result<TaskDag, String> {
    let (ltl, mission, posets) = mission_posets(model)?;
    warn_bounds(&parts(&mission, sources, &posets));
    Ok(TaskDag::build(model, &ltl, &posets))
}

pub fn emit_dag(model: &Model, sources: &SourceMap, form: DagForm) -> Result<String, String> {
    let dag = task_dag(model, sources)?;
    Ok(match form {
        DagForm::Text => dag.to_text(),
        DagForm::Json => serde_json::to_string_pretty(&dag.to_json()).map_err(|e| e.to_string())?,
        DagForm::Dot => dag.to_dot(),
        DagForm::Mermaid => dag.to_mermaid(),
    })
}
