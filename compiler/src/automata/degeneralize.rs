//! Generalised to state-based Büchi acceptance: each state carries a level
//! (how many acceptance sets were met, in order, since the last accepting
//! visit); a state is accepting at the top level. Levels are kept only in
//! accepting strongly connected components (Spot's SCC-aware
//! degeneralisation); useless states are trimmed and the result reduced by
//! bisimulation and simulation. [`Tgba::to_buchi`] then prefers the
//! minimal weak deterministic automaton ([`super::weak`]) when the formula
//! has a smaller one, and merges the states of a small automaton that the
//! formula's negation allows ([`super::merge`]).

use rustc_hash::FxHashMap as HashMap;

use super::{Edge, Tgba, merge, weak};
use crate::ltl::{Formula, Ltl};

/// Up to this many edges both initial levels are tried.
pub const BOTH_LEVELS_UP_TO: usize = 10_000;

/// Orders of the acceptance sets are tried (all of them) up to this many
/// sets and this many edges.
const MAX_ORDERED_SETS: usize = 4;
const ORDERS_UP_TO: usize = 400;

/// Every order of `n` items, the identity first.
fn orders(n: usize) -> Vec<Vec<usize>> {
    if n == 0 {
        return vec![vec![]];
    }
    let mut out = Vec::new();
    for shorter in orders(n - 1) {
        for at in (0..n).rev() {
            let mut order = shorter.clone();
            order.insert(at, n - 1);
            out.push(order);
        }
    }
    out
}

/// A state-based Büchi automaton. Its `tgba` has one acceptance set, the
/// edges leaving accepting states, so [`Tgba::accepts`] applies to it.
#[derive(Clone, Debug)]
pub struct Buchi {
    pub tgba: Tgba,
    pub accepting: Vec<bool>,
}

impl Tgba {
    /// The state-based Büchi automaton of `formula`, whose automaton this
    /// is: degeneralised, or the minimal weak deterministic one when the
    /// formula has one with fewer states; then, if small, with the states
    /// merged that the formula's negation allows.
    pub fn to_buchi(&self, ltl: &mut Ltl, formula: Formula) -> Buchi {
        let buchi = self.degeneralize();
        let buchi = weak::smaller(&buchi, ltl, formula).unwrap_or(buchi);
        merge::merged(buchi, ltl, formula)
    }

    /// The smallest construction over the orders of the acceptance sets
    /// (all of them for a small automaton: the order levels count the sets
    /// in decides which states need copies), each the smaller of starting
    /// the initial state at the bottom or at the top level; for a large
    /// automaton (more than [`BOTH_LEVELS_UP_TO`] edges) the bottom level's
    /// alone, to spare half the work (on the benchmark's large automata it
    /// is never the larger).
    pub fn degeneralize(&self) -> Buchi {
        let mut best = self.degeneralize_levels();
        if self.acceptance_sets > 1
            && self.acceptance_sets <= MAX_ORDERED_SETS
            && self.edges.len() <= ORDERS_UP_TO
        {
            for order in orders(self.acceptance_sets).into_iter().skip(1) {
                // As few states as the TGBA: another order could do better
                // only through the simulation, which seldom happens.
                if best.tgba.states.len() <= self.states.len() {
                    break;
                }
                let buchi = self.with_sets_in(&order).degeneralize_levels();
                if buchi.tgba.states.len() < best.tgba.states.len() {
                    best = buchi;
                }
            }
        }
        best
    }

    /// The automaton with acceptance set `order[i]` renumbered `i`.
    fn with_sets_in(&self, order: &[usize]) -> Tgba {
        let mut tgba = self.clone();
        for edge in &mut tgba.edges {
            edge.acceptance =
                order.iter().enumerate().fold(0, |m, (i, &set)| m | (edge.acceptance >> set & 1) << i);
        }
        tgba
    }

    /// The smaller of the constructions from the bottom and the top level.
    fn degeneralize_levels(&self) -> Buchi {
        let low = self.degeneralize_from(0);
        if self.acceptance_sets == 0 || self.edges.len() > BOTH_LEVELS_UP_TO {
            return low;
        }
        let high = self.degeneralize_from(self.acceptance_sets);
        if high.tgba.states.len() <= low.tgba.states.len() { high } else { low }
    }

    fn degeneralize_from(&self, initial_level: usize) -> Buchi {
        let n = self.acceptance_sets;
        // The initial level changes no run's acceptance; starting at the
        // top (as if acceptance had just been seen) often makes the initial
        // state one that runs come back to, saving a copy of it.
        let mut ids: HashMap<(usize, usize), usize> = HashMap::from_iter([((0, initial_level), 0)]);
        let mut pairs = vec![(0usize, initial_level)];
        let mut edges = Vec::new();
        let by_source = self.outgoing();
        // Levels matter only inside accepting components: elsewhere every
        // state keeps level 0, and an edge entering a component may take
        // any level, so it takes the one its target was first given.
        let info = self.sccs();
        let stronger: Vec<Vec<Vec<usize>>> = by_source.iter().map(|edges| weaker_siblings(edges)).collect();
        let mut first_level: Vec<Option<usize>> = vec![None; self.states.len()];
        first_level[0] = Some(initial_level);
        let mut targets = Vec::new();
        let mut at = 0;
        while at < pairs.len() {
            let (state, level) = pairs[at];
            targets.clear();
            for edge in &by_source[state] {
                let target = info.of[edge.to];
                let next = if !info.accepting[target] {
                    0
                } else if info.of[state] != target && first_level[edge.to].is_some() {
                    first_level[edge.to].unwrap_or(0)
                } else {
                    let mut next = if level == n { 0 } else { level };
                    while next < n && edge.acceptance >> next & 1 == 1 {
                        next += 1;
                    }
                    next
                };
                first_level[edge.to].get_or_insert(next);
                let key = (edge.to, next);
                let to = *ids.entry(key).or_insert_with(|| {
                    pairs.push(key);
                    pairs.len() - 1
                });
                targets.push(to);
            }
            // Edges that differed only in their marks may now lead to one
            // state: of those, one whose letters a weaker one reads is
            // left out.
            for (k, edge) in by_source[state].iter().enumerate() {
                if !stronger[state][k].iter().any(|&j| targets[j] == targets[k]) {
                    edges.push(Edge { from: at, label: edge.label.clone(), to: targets[k], acceptance: 0 });
                }
            }
            at += 1;
        }
        let accepting: Vec<bool> = pairs.iter().map(|&(_, level)| level == n).collect();
        for edge in &mut edges {
            edge.acceptance = u64::from(accepting[edge.from]);
        }
        // An accepting state without edges keeps its flag through the
        // reduction only by its edges; such a state accepts nothing anyway.
        let states = pairs.iter().map(|&(state, _)| self.states[state]).collect();
        let tgba =
            Tgba { states, edges, acceptance_sets: 1, props: self.props.clone() }.trim().reduce().simulate();
        // Edge marks are the source's acceptance, so reduction kept them.
        let mut accepting = vec![false; tgba.states.len()];
        for edge in &tgba.edges {
            accepting[edge.from] |= edge.acceptance == 1;
        }
        Buchi { tgba, accepting }
    }
}

/// For each of one state's edges, the earlier siblings with the same
/// target whose labels it implies (weaker labels count as earlier, and of
/// equal ones the first), so that dropping an edge for one of them never
/// drops both.
fn weaker_siblings(edges: &[&Edge]) -> Vec<Vec<usize>> {
    let mut order: Vec<(usize, usize, usize)> =
        edges.iter().enumerate().map(|(k, e)| (e.to, e.label.literals(), k)).collect();
    order.sort_unstable();
    // Labels as bit masks when their propositions allow, for speed.
    let masks: Option<Vec<(u64, u64)>> = edges.iter().map(|e| e.label.masks()).collect();
    let implies = |k: usize, j: usize| match &masks {
        Some(m) => m[j].0 & !m[k].0 == 0 && m[j].1 & !m[k].1 == 0,
        None => edges[k].label.implies(&edges[j].label),
    };
    let mut out = vec![Vec::new(); edges.len()];
    let mut start = 0;
    for at in 0..order.len() {
        let (to, _, k) = order[at];
        if order[start].0 != to {
            start = at;
        }
        for &(.., j) in &order[start..at] {
            if implies(k, j) {
                out[k].push(j);
            }
        }
    }
    out
}
