//! Merging states of a small Büchi automaton where the formula allows it.
//! Merging two states (the merged state accepting when either was) only
//! adds words, so the result is equivalent exactly when it accepts no word
//! of the formula's negation: one product with the negation's automaton
//! decides each candidate merge. Pairs are tried in a fixed order and a
//! merge that holds is kept before the next is tried.

use super::degeneralize::Buchi;
use super::{CHECK_STATES, Edge, Negation, Tgba};
use crate::ltl::Ltl;

/// Merges are tried on automata of at most this many states (each try is
/// a product with the negation's automaton).
const MAX_STATES: usize = 12;

/// `buchi`, the automaton of `negation`'s formula, with every pair of
/// states merged that can be without changing its language.
pub fn merged(buchi: Buchi, ltl: &mut Ltl, negation: &mut Negation) -> Buchi {
    let n = buchi.tgba.states.len();
    if !(2..=MAX_STATES).contains(&n) {
        return buchi;
    }
    let Some(against) = negation.automaton(ltl) else { return buchi };
    let mut current = buchi;
    let mut keep = 0;
    while keep < current.tgba.states.len() {
        let mut merged_any = false;
        for gone in keep + 1..current.tgba.states.len() {
            let candidate = quotient(&current, ltl, keep, gone);
            let empty =
                candidate.tgba.product(against, ltl, CHECK_STATES).ok().flatten().map(|p| p.is_empty());
            if empty == Some(true) {
                current = candidate;
                merged_any = true;
                break;
            }
        }
        if !merged_any {
            keep += 1;
        }
    }
    current
}

/// `buchi` with state `gone` merged into `keep` (`keep < gone`, so the
/// initial state stays 0; the merged state stands for the disjunction of
/// both obligations) and the states after `gone` moved down by one.
fn quotient(buchi: &Buchi, ltl: &mut Ltl, keep: usize, gone: usize) -> Buchi {
    let map = |s: usize| match s.cmp(&gone) {
        std::cmp::Ordering::Less => s,
        std::cmp::Ordering::Equal => keep,
        std::cmp::Ordering::Greater => s - 1,
    };
    let mut accepting: Vec<bool> = buchi.accepting.clone();
    accepting[keep] |= accepting[gone];
    accepting.remove(gone);
    let mut states = buchi.tgba.states.clone();
    states[keep] = ltl.or(states[keep], states[gone]);
    states.remove(gone);
    let mut edges: Vec<Edge> = buchi
        .tgba
        .edges
        .iter()
        .map(|e| {
            let from = map(e.from);
            Edge { from, label: e.label.clone(), to: map(e.to), acceptance: u64::from(accepting[from]) }
        })
        .collect();
    edges.sort_by(|a, b| (a.from, &a.label, a.to).cmp(&(b.from, &b.label, b.to)));
    edges.dedup_by(|a, b| (a.from, &a.label, a.to) == (b.from, &b.label, b.to));
    let tgba = Tgba { states, edges, acceptance_sets: 1, props: buchi.tgba.props.clone() };
    Buchi { tgba, accepting }
}
