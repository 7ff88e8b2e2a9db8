//! Whether a task trace satisfies the mission and respects an R-poset: the
//! check the runtime makes before it accepts a plan.
//!
//! A trace is a list of steps, each the set of propositions (tasks done,
//! observations made) that hold at that step, then either a cycle repeated
//! forever or, for a finite trace, nothing happening ever after. Each
//! conjunct of the mission (each nominal goal, each rule) is translated on
//! its own and checked through its automaton, so the check stays cheap for
//! missions whose whole formula would make a large automaton, and a
//! violation names the part of the mission that is broken.

use crate::automata::{Tgba, TranslationError};
use crate::ltl::eval::Lasso;
use crate::ltl::lower::MissionLtl;
use crate::ltl::{Formula, Ltl};
use crate::poset::RPoset;
use crate::source::Span;

/// A trace: `steps` then `cycle` forever; an empty cycle means nothing
/// happens after the last step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    pub steps: Vec<Vec<String>>,
    pub cycle: Vec<Vec<String>>,
}

/// Which part of the mission a trace breaks.
#[derive(Clone, Debug, PartialEq)]
pub enum Part {
    /// A conjunct of the nominal goals (0-based, in the order printed by
    /// `--emit ltl`).
    Goal(usize),
    /// A rule (0-based), with where it is written.
    Rule(usize, Span),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Violation {
    pub part: Part,
    /// The broken conjunct, printed.
    pub formula: String,
}

#[derive(Clone, Debug, PartialEq)]
pub enum TraceError {
    /// A step names a proposition the mission does not have.
    UnknownProposition { step: usize, name: String },
}

/// The mission's conjuncts, each with its automaton.
pub struct TraceChecker {
    ltl: Ltl,
    parts: Vec<(Part, Formula, Tgba)>,
}

impl TraceChecker {
    /// Translates each conjunct of the mission; `max_states` bounds each.
    pub fn new(mut ltl: Ltl, mission: &MissionLtl, max_states: usize) -> Result<Self, TranslationError> {
        let mut parts = Vec::new();
        for (index, goal) in ltl.conjuncts(mission.nominal).into_iter().enumerate() {
            parts.push((Part::Goal(index), goal));
        }
        for (index, rule) in mission.rules.iter().enumerate() {
            parts.push((Part::Rule(index, rule.span), rule.formula));
        }
        let mut translated = Vec::new();
        for (part, formula) in parts {
            let tgba = Tgba::from_ltl(&mut ltl, formula, max_states)?;
            translated.push((part, formula, tgba));
        }
        Ok(TraceChecker { ltl, parts: translated })
    }

    /// The parts of the mission the trace breaks; empty when it satisfies
    /// the mission.
    pub fn check(&self, trace: &Trace) -> Result<Vec<Violation>, TraceError> {
        let letters = |steps: &[Vec<String>], offset: usize| -> Result<Vec<Vec<u32>>, TraceError> {
            steps
                .iter()
                .enumerate()
                .map(|(i, step)| {
                    let mut letter = step
                        .iter()
                        .map(|name| {
                            self.ltl.prop_index(name).ok_or_else(|| TraceError::UnknownProposition {
                                step: offset + i,
                                name: name.clone(),
                            })
                        })
                        .collect::<Result<Vec<u32>, _>>()?;
                    letter.sort_unstable();
                    letter.dedup();
                    Ok(letter)
                })
                .collect()
        };
        let prefix = letters(&trace.steps, 0)?;
        let mut cycle = letters(&trace.cycle, trace.steps.len())?;
        if cycle.is_empty() {
            cycle.push(Vec::new());
        }
        let word = Lasso { prefix, cycle };
        Ok(self
            .parts
            .iter()
            .filter(|(_, _, tgba)| !tgba.accepts(&word))
            .map(|(part, formula, _)| Violation { part: part.clone(), formula: self.ltl.display(*formula) })
            .collect())
    }

    /// The store the mission's formulas live in.
    pub fn ltl(&self) -> &Ltl {
        &self.ltl
    }
}

/// How a finite trace fails an R-poset.
#[derive(Clone, Debug, PartialEq)]
pub enum PosetViolation {
    /// No step does this subtask (after the subtasks matched before it).
    Missing(usize),
    /// `(earlier, later)` done the other way round.
    Order(usize, usize),
    /// An exclusive pair done at one step.
    Together(usize, usize),
}

/// Whether a finite trace does the R-poset's subtasks, keeping its orders
/// and exclusions. Each subtask takes the first step, after those taken by
/// equal subtasks before it, whose propositions include its own; a step may
/// do several subtasks. Propositions are store indices.
pub fn respects(poset: &RPoset, steps: &[Vec<u32>]) -> Result<(), PosetViolation> {
    let mut at = Vec::with_capacity(poset.subtasks.len());
    for (i, subtask) in poset.subtasks.iter().enumerate() {
        let after =
            poset.subtasks[..i].iter().zip(&at).filter(|(s, _)| *s == subtask).map(|(_, &p)| p + 1).max();
        let found = (after.unwrap_or(0)..steps.len()).find(|&p| subtask.iter().all(|x| steps[p].contains(x)));
        at.push(found.ok_or(PosetViolation::Missing(i))?);
    }
    if let Some(&(a, b)) = poset.precedence.iter().find(|&&(a, b)| at[a] > at[b]) {
        return Err(PosetViolation::Order(a, b));
    }
    if let Some(&(a, b)) = poset.exclusion.iter().find(|&&(a, b)| at[a] == at[b]) {
        return Err(PosetViolation::Together(a, b));
    }
    Ok(())
}
