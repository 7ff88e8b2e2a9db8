//! `dexterc compile`: a checked mission's later forms: `--emit ltl` (the
//! mission formula, its nominal part, each reactive rule, and what each
//! proposition stands for) and its automata (`tgba`, `nba`, `hoa`); and the
//! automaton printing `dexterc ltl` shares.

use dexter_compiler::automata::{Tgba, TranslationError};
use dexter_compiler::ltl::lower::{MissionLtl, PropKind};
use dexter_compiler::ltl::{Formula, Ltl};
use dexter_compiler::model::Model;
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

/// The `--emit ltl` output, as text or JSON.
/// The mission in LTL, with the store its formulas live in.
fn lowered(model: &Model) -> Result<(Ltl, MissionLtl), String> {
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
/// automaton, in the given form.
pub fn automaton(ltl: &mut Ltl, f: Formula, form: AutomatonForm, ba: bool) -> Result<String, String> {
    let started = std::time::Instant::now();
    let tgba = Tgba::from_ltl(ltl, f, MAX_STATES).map_err(|error| match error {
        TranslationError::TooManyStates(n) => format!("the automaton has more than {n} states"),
        TranslationError::TooManyTerms(n) => {
            format!("a state expands into more than {n} terms; the formula is too large for now")
        }
        TranslationError::TooManyEventualities(_) => {
            "more than 64 eventualities (U, F, M); at most 64 are supported".to_string()
        }
    })?;
    let buchi = ba.then(|| tgba.degeneralize());
    let automaton = buchi.as_ref().map_or(&tgba, |b| &b.tgba);
    let elapsed = started.elapsed().as_secs_f64() * 1000.0;
    let name = ltl.display(f);
    Ok(match form {
        AutomatonForm::Hoa => match &buchi {
            Some(b) => b.to_hoa(&name),
            None => tgba.to_hoa(&name),
        },
        AutomatonForm::Dot => {
            let names: Vec<String> = automaton.states.iter().map(|s| ltl.display(*s)).collect();
            match &buchi {
                Some(b) => b.to_dot(&names),
                None => tgba.to_dot(&names),
            }
        }
        AutomatonForm::Stats { json } => {
            let (states, edges) = (automaton.states.len(), automaton.edges.len());
            let sets = if ba { 1 } else { tgba.acceptance_sets };
            if json {
                let kind = if ba { "buchi" } else { "tgba" };
                format!(
                    "{{\"kind\": \"{kind}\", \"states\": {states}, \"edges\": {edges}, \"acceptance_sets\": {sets}, \"milliseconds\": {elapsed:.3}}}\n"
                )
            } else {
                let kind = if ba { "state-based Büchi" } else { "transition-based generalised Büchi" };
                format!("{kind}: {states} states, {edges} edges, {sets} acceptance sets, {elapsed:.3} ms\n")
            }
        }
    })
}

/// The mission's automaton: `tgba`, or `nba` (state-based Büchi).
pub fn emit_automaton(model: &Model, form: AutomatonForm, ba: bool) -> Result<String, String> {
    let (mut ltl, mission) = lowered(model)?;
    automaton(&mut ltl, mission.phi, form, ba)
}
