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
        self.check_parts(trace, |_| true)
    }

    /// [`TraceChecker::check`] on the parts `keep` selects only: a trace
    /// of one rule binding says nothing of the other rules.
    pub fn check_parts(
        &self,
        trace: &Trace,
        keep: impl Fn(&Part) -> bool,
    ) -> Result<Vec<Violation>, TraceError> {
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
            .filter(|(part, _, tgba)| keep(part) && !tgba.accepts(&word))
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
/// and exclusions: no step does an exclusive pair together, and each
/// subtask can be given a step whose propositions include its own, no
/// earlier than the steps of the subtasks that must start before it (equal
/// subtasks on different steps; a step may do several subtasks). Taking
/// subtasks in precedence order, each at the earliest step it can have, finds
/// such an assignment whenever one exists, since every constraint is a lower
/// bound. Propositions are store indices.
pub fn respects(poset: &RPoset, steps: &[Vec<u32>]) -> Result<(), PosetViolation> {
    let does = |step: &[u32], props: &[u32]| props.iter().all(|p| step.contains(p));
    for &(a, b) in &poset.exclusion {
        let both: Vec<u32> = poset.subtasks[a].iter().chain(&poset.subtasks[b]).copied().collect();
        if steps.iter().any(|step| does(step, &both)) {
            return Err(PosetViolation::Together(a, b));
        }
    }
    let n = poset.subtasks.len();
    let ancestors = poset.ancestors();
    // Precedence order: fewer ancestors first (an ancestor has strictly fewer).
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| (ancestors[i].count_ones(), i));
    let mut at: Vec<Option<usize>> = vec![None; n];
    for &i in &order {
        let before: Vec<usize> =
            poset.precedence.iter().filter(|&&(_, later)| later == i).map(|&(e, _)| e).collect();
        let lower = before.iter().filter_map(|&e| at[e]).max().unwrap_or(0);
        let taken =
            |p: usize| (0..n).any(|j| j != i && poset.subtasks[j] == poset.subtasks[i] && at[j] == Some(p));
        let free = |p: &usize| does(&steps[*p], &poset.subtasks[i]) && !taken(*p);
        match (lower..steps.len()).find(free) {
            Some(p) => at[i] = Some(p),
            None => {
                // Done too early, or not at all.
                let anywhere = (0..steps.len()).any(|p| free(&p));
                let latest = before.iter().copied().max_by_key(|&e| at[e]);
                return Err(match latest {
                    Some(e) if anywhere => PosetViolation::Order(e, i),
                    _ => PosetViolation::Missing(i),
                });
            }
        }
    }
    Ok(())
}
