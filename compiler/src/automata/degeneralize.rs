//! Generalised to state-based Büchi acceptance: each state carries a level
//! (how many acceptance sets were met, in order, since the last accepting
//! visit); a state is accepting at the top level. Levels are kept only in
//! accepting strongly connected components (Spot's SCC-aware
//! degeneralisation); useless states are trimmed and the result reduced by
//! bisimulation and simulation. [`Tgba::to_buchi`] then prefers the
//! minimal weak deterministic automaton ([`super::weak`]) when the formula
//! has a smaller one, and merges the states of a small automaton that the
//! formula's negation allows ([`super::merge`]).
//!
//! The order the levels count the sets in decides which states need
//! copies. A small automaton's orders are all tried; for a product of
//! independent parts, [`block_order`] predicts a good one from the parts
//! alone.

use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

use super::{Edge, Negation, Tgba, merge, weak};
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
        let mut negation = Negation::of(formula);
        let buchi = weak::smaller(&buchi, ltl, &mut negation).unwrap_or(buchi);
        merge::merged(buchi, ltl, &mut negation)
    }

    /// The smallest construction over the orders of the acceptance sets
    /// (all of them for a small automaton: the order levels count the sets
    /// in decides which states need copies), each the smaller of starting
    /// the initial state at the bottom or at the top level; for a large
    /// automaton (more than [`BOTH_LEVELS_UP_TO`] edges) the bottom level's
    /// alone, to spare half the work (on the benchmark's large automata it
    /// is never the larger).
    pub fn degeneralize(&self) -> Buchi {
        let identity: Vec<usize> = (0..self.acceptance_sets).collect();
        let mut best = self.degeneralize_levels(&identity);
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
                let buchi = self.degeneralize_levels(&order);
                if buchi.tgba.states.len() < best.tgba.states.len() {
                    best = buchi;
                }
            }
        }
        best
    }

    /// The smaller of the constructions from the bottom and the top level.
    fn degeneralize_levels(&self, order: &[usize]) -> Buchi {
        let low = self.degeneralize_from(order, 0);
        if self.acceptance_sets == 0 || self.edges.len() > BOTH_LEVELS_UP_TO {
            return low;
        }
        let high = self.degeneralize_from(order, self.acceptance_sets);
        if high.tgba.states.len() <= low.tgba.states.len() { high } else { low }
    }

    /// The construction counting the sets in `order`, the initial state at
    /// `initial_level`.
    fn degeneralize_from(&self, order: &[usize], initial_level: usize) -> Buchi {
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
                    advance(order, edge.acceptance, if level == n { 0 } else { level })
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

/// The level after an edge with `marks` from `level`: past every set of
/// `order` from there on that the edge is in.
fn advance(order: &[usize], marks: u64, mut level: usize) -> usize {
    while level < order.len() && marks >> order[level] & 1 == 1 {
        level += 1;
    }
    level
}

/// What one part of a product adds to the (state, level) pairs of the
/// product's construction when its sets are counted as one block of the
/// levels. Over independent parts the levels reach a part's block on any
/// of its edges (the step that completes the block before), and while the
/// levels are in it only its own marks move them, whatever the other parts
/// do; so the product has about `pairs` times the other parts' states at
/// these levels, and, if the block is last, `completing` times them at the
/// top level.
#[derive(Clone, Copy, Debug)]
struct BlockCost {
    /// Pairs (state, level below the block's end) reached from any edge.
    pairs: usize,
    /// States on which the block is completed.
    completing: usize,
}

impl Tgba {
    /// The cost of this automaton's sets, counted in `order`, as one block
    /// of a product's levels. An estimate: states outside accepting
    /// components keep no level, as in the construction, but an edge into
    /// another accepting component moves the levels here, where the
    /// construction gives its target the level it was first given.
    /// `in_accepting` tells the states of accepting components and
    /// `by_source` is [`Tgba::outgoing`], both computed once per part.
    fn block_cost(&self, order: &[usize], in_accepting: &[bool], by_source: &[Vec<&Edge>]) -> BlockCost {
        let n = order.len();
        let in_accepting = |state: usize| in_accepting[state];
        let mut seen: HashSet<(usize, usize)> = HashSet::default();
        let mut completing: HashSet<usize> = HashSet::default();
        let mut queue: Vec<(usize, usize)> = Vec::new();
        let mut reach = |to: usize, level: usize, queue: &mut Vec<(usize, usize)>| {
            if level == n {
                completing.insert(to);
            } else if seen.insert((to, level)) {
                queue.push((to, level));
            }
        };
        for edge in self.edges.iter().filter(|e| in_accepting(e.to)) {
            reach(edge.to, advance(order, edge.acceptance, 0), &mut queue);
        }
        while let Some((state, level)) = queue.pop() {
            for edge in by_source[state].iter().filter(|e| in_accepting(e.to)) {
                reach(edge.to, advance(order, edge.acceptance, level), &mut queue);
            }
        }
        BlockCost { pairs: seen.len(), completing: completing.len() }
    }

    /// The automaton with acceptance set `order[i]` renumbered `i`.
    pub(super) fn with_sets_in(mut self, order: &[usize]) -> Tgba {
        for edge in &mut self.edges {
            edge.acceptance =
                order.iter().enumerate().fold(0, |m, (i, &set)| m | (edge.acceptance >> set & 1) << i);
        }
        self
    }
}

/// An order for the acceptance sets of the product of some parts, and
/// about how many (state, level) pairs per product state its construction
/// makes.
pub(super) struct BlockOrder {
    pub(super) sets: Vec<usize>,
    pub(super) copies: f64,
}

/// The order of the acceptance sets of the product of `parts` (composed in
/// this order, so part `j`'s sets follow those of the parts before it)
/// that [`BlockCost`] predicts the fewest pairs for: each part's sets
/// together, in the order of fewest pairs (all orders are tried up to
/// [`MAX_ORDERED_SETS`] sets), and last the part whose top-level copies
/// cost the least relative to its size.
pub(super) fn block_order(parts: &[Tgba]) -> BlockOrder {
    /// A part's sets in its best order, and in its best order to be last.
    struct Choice {
        offset: usize,
        states: usize,
        inner: (Vec<usize>, BlockCost),
        last: (Vec<usize>, BlockCost),
    }
    let mut offset = 0;
    let mut fixed = Vec::new();
    let mut choices = Vec::new();
    for part in parts {
        let n = part.acceptance_sets;
        let info = part.sccs();
        let in_accepting: Vec<bool> = info.of.iter().map(|&c| info.accepting[c]).collect();
        let states = in_accepting.iter().filter(|&&a| a).count();
        let by_source = part.outgoing();
        let candidates = if n <= MAX_ORDERED_SETS { orders(n) } else { vec![(0..n).collect()] };
        let costed: Vec<(Vec<usize>, BlockCost)> = candidates
            .into_iter()
            .map(|order| {
                let cost = part.block_cost(&order, &in_accepting, &by_source);
                (order, cost)
            })
            .collect();
        let inner = costed.iter().min_by_key(|(_, c)| (c.pairs, c.completing));
        // Fewer completing states first among equals: on the benchmark,
        // the reduction then merges more of the top-level copies.
        let last = costed.iter().min_by_key(|(_, c)| (c.pairs + c.completing, c.completing));
        match (inner, last) {
            (Some(inner), Some(last)) if n > 0 && states > 0 => {
                choices.push(Choice { offset, states, inner: inner.clone(), last: last.clone() })
            }
            _ => fixed.extend(offset..offset + n),
        }
        offset += n;
    }
    // What being last adds, in copies of the product's states.
    let extra =
        |c: &Choice| (c.last.1.pairs + c.last.1.completing - c.inner.1.pairs) as f64 / c.states as f64;
    let last = (0..choices.len()).min_by(|&a, &b| extra(&choices[a]).total_cmp(&extra(&choices[b])));
    let mut sets = fixed;
    let mut copies = 0.0;
    for choice in choices.iter().enumerate().filter(|&(k, _)| Some(k) != last).map(|(_, c)| c) {
        sets.extend(choice.inner.0.iter().map(|&set| choice.offset + set));
        copies += choice.inner.1.pairs as f64 / choice.states as f64;
    }
    if let Some(choice) = last.map(|k| &choices[k]) {
        sets.extend(choice.last.0.iter().map(|&set| choice.offset + set));
        copies += (choice.last.1.pairs + choice.last.1.completing) as f64 / choice.states as f64;
    }
    BlockOrder { sets, copies }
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
