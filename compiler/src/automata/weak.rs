//! Minimal weak deterministic Büchi automata, for the formulas that have
//! one (the obligation properties: `F a | G b`, `G(a -> (!b U c))`, ...).
//!
//! The construction of Dax, Eisinger and Klaedtke (2007): the subset
//! construction of the Büchi automaton, where a strongly connected
//! component of subsets is accepting when the runs inside it can meet an
//! accepting state forever. When the formula is an obligation this
//! deterministic automaton recognises its language; when it is not, it may
//! not, so the result is kept only after both inclusions are checked
//! against the formula and its negation. Minimisation follows Löding
//! (2001): each component gets a colour, never rising along an edge, even
//! exactly on accepting cycles and as low as that allows; the even states
//! are then the final states of a finite automaton whose minimisation by
//! partition refinement is the minimal weak automaton.
//!
//! A quotient by any partition that respects the final states and the
//! transitions keeps the language of "final states infinitely often", so
//! the check on the subset automaton covers the minimised one.

use std::sync::Arc;

use rustc_hash::FxHashMap as HashMap;

use super::accept::tarjan;
use super::degeneralize::Buchi;
use super::{CHECK_STATES, Edge, Label, Negation, Tgba};
use crate::ltl::Ltl;

/// Beyond these sizes the construction is not tried: the subset
/// automaton reads every letter of the propositions on its labels.
const MAX_STATES: usize = 128;
const MAX_PROPOSITIONS: usize = 8;
const MAX_SUBSETS: usize = 256;

/// The deterministic automaton over the subsets of a Büchi automaton's
/// states: `next[s][letter]`, with letters as bit sets over `props`.
struct Subsets {
    props: Vec<u32>,
    members: Vec<Vec<usize>>,
    next: Vec<Vec<usize>>,
    /// Each Büchi state's successors on each letter, as bits.
    successors: Vec<Vec<u128>>,
}

/// The minimal weak deterministic Büchi automaton equivalent to `buchi`,
/// the automaton of `formula`, when there is one with fewer states and it
/// is small enough to build; `None` otherwise.
pub fn smaller(buchi: &Buchi, ltl: &mut Ltl, negation: &mut Negation) -> Option<Buchi> {
    // Only a smaller one is checked: the check costs most.
    minimal_where(buchi, ltl, negation, |minimal| minimal.tgba.states.len() < buchi.tgba.states.len())
}

/// The minimal weak deterministic Büchi automaton equivalent to `buchi`,
/// the automaton of `formula`, when there is one and it is small enough to
/// build.
pub fn minimal(buchi: &Buchi, ltl: &mut Ltl, negation: &mut Negation) -> Option<Buchi> {
    minimal_where(buchi, ltl, negation, |_| true)
}

fn minimal_where(
    buchi: &Buchi,
    ltl: &mut Ltl,
    negation: &mut Negation,
    wanted: impl Fn(&Buchi) -> bool,
) -> Option<Buchi> {
    let automaton = &buchi.tgba;
    if automaton.states.len() > MAX_STATES {
        return None;
    }
    let subsets = Subsets::build(automaton)?;
    let colour = subsets.colours(buchi);
    let minimal = subsets.minimise(automaton, ltl, &colour);
    if !wanted(&minimal) {
        return None;
    }
    // For a syntactic obligation the construction is exact (Dax et al.);
    // debug builds check that too.
    let formula = negation.formula();
    let normal = ltl.nnf(formula);
    let syntactic = ltl.is_syntactic_obligation(normal);
    if syntactic && !cfg!(debug_assertions) {
        return Some(minimal);
    }
    let equivalent = subsets.equivalent(automaton, &colour, ltl, negation);
    debug_assert!(!syntactic || equivalent != Some(false), "{}", ltl.display(formula));
    (syntactic || equivalent == Some(true)).then_some(minimal)
}

impl Tgba {
    /// Whether no run is accepting. The automaton holds only states its
    /// initial state reaches (as the tableau and the product build them).
    pub(super) fn is_empty(&self) -> bool {
        !self.sccs().accepting.iter().any(|&a| a)
    }
}

impl Subsets {
    fn build(automaton: &Tgba) -> Option<Subsets> {
        let mut props: Vec<u32> = automaton
            .edges
            .iter()
            .flat_map(|e| e.label.positive.iter().chain(&e.label.negative))
            .copied()
            .collect();
        props.sort_unstable();
        props.dedup();
        if props.len() > MAX_PROPOSITIONS {
            return None;
        }
        let bit = |p: &u32| 1u32 << props.binary_search(p).unwrap_or(0);
        let letters = 1usize << props.len();
        // Sets of states as bits: there are at most 128.
        let mut successors = vec![vec![0u128; letters]; automaton.states.len()];
        for edge in &automaton.edges {
            let positive = edge.label.positive.iter().fold(0, |m, p| m | bit(p));
            let negative = edge.label.negative.iter().fold(0, |m, p| m | bit(p));
            for (letter, targets) in successors[edge.from].iter_mut().enumerate() {
                let letter = letter as u32;
                if letter & positive == positive && letter & negative == 0 {
                    *targets |= 1 << edge.to;
                }
            }
        }
        let mut sets = vec![1u128];
        let mut ids: HashMap<u128, usize> = HashMap::from_iter([(1, 0)]);
        let mut next = Vec::new();
        let mut at = 0;
        while at < sets.len() {
            let mut targets = vec![0u128; letters];
            for q in members_of(sets[at]) {
                for (target, from_q) in targets.iter_mut().zip(&successors[q]) {
                    *target |= from_q;
                }
            }
            let mut row = Vec::with_capacity(letters);
            for target in targets {
                let id = match ids.get(&target) {
                    Some(&id) => id,
                    None => {
                        if sets.len() >= MAX_SUBSETS {
                            return None;
                        }
                        ids.insert(target, sets.len());
                        sets.push(target);
                        sets.len() - 1
                    }
                };
                row.push(id);
            }
            next.push(row);
            at += 1;
        }
        let members = sets.into_iter().map(|set| members_of(set).collect()).collect();
        Some(Subsets { props, members, next, successors })
    }

    /// Each subset's colour: components in the order Tarjan's algorithm
    /// closes them (every successor component first), each the highest of
    /// its successors' colours, raised by one on a cycle whose acceptance
    /// that colour's parity does not tell.
    fn colours(&self, buchi: &Buchi) -> Vec<usize> {
        let count = self.members.len();
        let mut distinct = Distinct::new(count);
        let out: Vec<Vec<(usize, u64)>> =
            self.next.iter().map(|row| distinct.of(row.iter().copied()).map(|t| (t, 0)).collect()).collect();
        let components = tarjan(&out, &vec![true; count]);
        let accepting = self.accepting_components(buchi, &components.of);
        let mut colour_of = vec![0usize; components.count];
        let mut by_component: Vec<Vec<usize>> = vec![Vec::new(); components.count];
        for (s, &c) in components.of.iter().enumerate() {
            by_component[c].push(s);
        }
        for (c, subsets) in by_component.iter().enumerate() {
            let mut cyclic = false;
            let mut highest: Option<usize> = None;
            for &s in subsets {
                for &(t, _) in &out[s] {
                    let d = components.of[t];
                    if d == c {
                        cyclic = true;
                    } else {
                        highest = Some(highest.map_or(colour_of[d], |h| h.max(colour_of[d])));
                    }
                }
            }
            let wanted = usize::from(!accepting[c]);
            colour_of[c] = match highest {
                Some(h) if !cyclic || h % 2 == wanted => h,
                Some(h) => h + 1,
                None => wanted,
            };
        }
        components.of.iter().map(|&c| colour_of[c]).collect()
    }

    /// Per component of subsets, whether some run of the Büchi automaton
    /// can stay inside it and meet accepting states forever: a cycle of
    /// the pairs (subset, member) within the component through an
    /// accepting member.
    fn accepting_components(&self, buchi: &Buchi, component: &[usize]) -> Vec<bool> {
        let count = component.iter().max().map_or(0, |&c| c + 1);
        // Pair (subset s, its k-th member) is `first[s] + k`.
        let mut first = Vec::with_capacity(self.members.len() + 1);
        first.push(0);
        for members in &self.members {
            first.push(first[first.len() - 1] + members.len());
        }
        let pair = |s: usize, q: usize| first[s] + self.members[s].binary_search(&q).unwrap_or(0);
        let pairs = first[self.members.len()];
        let mut out: Vec<Vec<(usize, u64)>> = vec![Vec::new(); pairs];
        let mut distinct = Distinct::new(pairs);
        for (s, members) in self.members.iter().enumerate() {
            // Only a component with a cycle can be accepting.
            if !self.next[s].iter().any(|&t| component[t] == component[s]) {
                continue;
            }
            for &q in members {
                let inside = self.next[s].iter().enumerate().filter(|&(_, &t)| component[t] == component[s]);
                let targets = inside
                    .flat_map(|(letter, &t)| members_of(self.successors[q][letter]).map(move |to| (t, to)));
                out[pair(s, q)] = distinct.of(targets.map(|(t, to)| pair(t, to))).map(|j| (j, 0)).collect();
            }
        }
        let inner = tarjan(&out, &vec![true; out.len()]);
        let mut accepting = vec![false; count];
        for (s, members) in self.members.iter().enumerate() {
            for &q in members {
                let i = pair(s, q);
                let on_cycle = out[i].iter().any(|&(j, _)| inner.of[j] == inner.of[i]);
                if on_cycle && buchi.accepting[q] {
                    accepting[component[s]] = true;
                }
            }
        }
        accepting
    }

    /// Whether the subset automaton with its even subsets final accepts
    /// exactly the words of `formula`, whose Büchi automaton `automaton`
    /// is; `None` when a product is too large to tell. With the odd
    /// subsets final it accepts the complement, since colours settle on
    /// every run; the inclusion that needs no negation is tried first.
    fn equivalent(
        &self,
        automaton: &Tgba,
        colour: &[usize],
        ltl: &mut Ltl,
        negation: &mut Negation,
    ) -> Option<bool> {
        let odd = self.to_tgba(automaton, ltl, |s| !colour[s].is_multiple_of(2));
        if !automaton.product(&odd, ltl, CHECK_STATES).ok()??.is_empty() {
            return Some(false);
        }
        let even = self.to_tgba(automaton, ltl, |s| colour[s].is_multiple_of(2));
        let against = negation.automaton(ltl)?;
        Some(even.product(against, ltl, CHECK_STATES).ok()??.is_empty())
    }

    /// The subset automaton as a TGBA with one acceptance set, the edges
    /// leaving the subsets `final_state` picks; each subset stands for the
    /// disjunction of its members' obligations.
    fn to_tgba(&self, automaton: &Tgba, ltl: &mut Ltl, final_state: impl Fn(usize) -> bool) -> Tgba {
        let states =
            self.members.iter().map(|m| ltl.or_all(m.iter().map(|&q| automaton.states[q]))).collect();
        let edges = self.edges(|s| s, self.members.len(), |s| u64::from(final_state(s)));
        Tgba { states, edges, acceptance_sets: 1, props: automaton.props.clone() }
    }

    /// Edges between the classes `class` maps subsets to (one subset per
    /// class stands for it), letters to one target gathered into cubes.
    fn edges(
        &self,
        class: impl Fn(usize) -> usize,
        classes: usize,
        marks: impl Fn(usize) -> u64,
    ) -> Vec<Edge> {
        let mut representative = vec![usize::MAX; classes];
        for s in 0..self.members.len() {
            if representative[class(s)] == usize::MAX {
                representative[class(s)] = s;
            }
        }
        let mut edges = Vec::new();
        let mut labels: HashMap<Label, Arc<Label>> = HashMap::default();
        let mut letters_to: Vec<Vec<usize>> = vec![Vec::new(); classes];
        for (c, &s) in representative.iter().enumerate() {
            for (letter, &t) in self.next[s].iter().enumerate() {
                letters_to[class(t)].push(letter);
            }
            for (to, letters) in letters_to.iter_mut().enumerate() {
                for label in cubes(&self.props, &std::mem::take(letters)) {
                    let label = labels.entry(label.clone()).or_insert_with(|| Arc::new(label)).clone();
                    edges.push(Edge { from: c, label, to, acceptance: marks(s) });
                }
            }
        }
        edges
    }

    /// The finite automaton with the even subsets final, minimised by
    /// partition refinement; its final states are the accepting ones.
    /// Classes that reach no accepting cycle are trimmed.
    fn minimise(&self, automaton: &Tgba, ltl: &mut Ltl, colour: &[usize]) -> Buchi {
        let count = self.members.len();
        let mut class: Vec<usize> = colour.iter().map(|c| c % 2).collect();
        let mut classes = 0;
        loop {
            let mut ids: HashMap<(usize, Vec<usize>), usize> = HashMap::default();
            let mut next = vec![0; count];
            // Numbered in subset order, so the initial subset's class is 0.
            for s in 0..count {
                let key = (class[s], self.next[s].iter().map(|&t| class[t]).collect());
                let fresh = ids.len();
                next[s] = *ids.entry(key).or_insert(fresh);
            }
            class = next;
            if ids.len() == classes {
                break;
            }
            classes = ids.len();
        }
        let mut formulas = vec![None; classes];
        for s in 0..count {
            formulas[class[s]]
                .get_or_insert_with(|| ltl.or_all(self.members[s].iter().map(|&q| automaton.states[q])));
        }
        let states = formulas.into_iter().map(|f| f.unwrap_or(ltl.ff())).collect();
        let edges = self.edges(|s| class[s], classes, |s| u64::from(colour[s].is_multiple_of(2)));
        let tgba = Tgba { states, edges, acceptance_sets: 1, props: automaton.props.clone() }.trim();
        let mut accepting = vec![false; tgba.states.len()];
        for edge in &tgba.edges {
            accepting[edge.from] |= edge.acceptance == 1;
        }
        Buchi { tgba, accepting }
    }
}

/// Removes repeats from lists of numbers below a bound, keeping first
/// occurrences in order, with one stamp per number instead of a sort.
struct Distinct {
    stamp: Vec<usize>,
    round: usize,
}

impl Distinct {
    fn new(bound: usize) -> Self {
        Distinct { stamp: vec![0; bound], round: 0 }
    }

    fn of(&mut self, items: impl Iterator<Item = usize>) -> impl Iterator<Item = usize> {
        self.round += 1;
        let (stamp, round) = (&mut self.stamp, self.round);
        items.filter(move |&i| std::mem::replace(&mut stamp[i], round) != round)
    }
}

/// The states in a set of them.
fn members_of(mut set: u128) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (set != 0).then(|| {
            let q = set.trailing_zeros() as usize;
            set &= set - 1;
            q
        })
    })
}

/// Disjoint cubes over `props` (sorted) covering exactly `letters` (bit
/// sets over `props`, ascending, no repeats), found by splitting on one
/// proposition at a time, the highest first, so that each half of a sorted
/// run is a sorted run.
fn cubes(props: &[u32], letters: &[usize]) -> Vec<Label> {
    /// `letters` agree on every bit above `bit`; `fixed` holds those bits.
    fn split(props: &[u32], letters: &[usize], bit: usize, fixed: usize, out: &mut Vec<Label>) {
        if letters.is_empty() {
            return;
        }
        if letters.len() == 1 << bit {
            let mut label = Label::default();
            for (i, &p) in props.iter().enumerate().skip(bit) {
                if fixed >> i & 1 == 1 { label.positive.push(p) } else { label.negative.push(p) }
            }
            out.push(label);
            return;
        }
        let below = bit - 1;
        let half = letters.partition_point(|&l| l >> below & 1 == 0);
        split(props, &letters[..half], below, fixed, out);
        split(props, &letters[half..], below, fixed | 1 << below, out);
    }
    let mut out = Vec::new();
    split(props, letters, props.len(), 0, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weak(text: &str) -> Option<Buchi> {
        let mut ltl = Ltl::new();
        let f = ltl.parse(text).unwrap();
        let tgba = Tgba::from_ltl(&mut ltl, f, 10_000).unwrap();
        smaller(&tgba.degeneralize(), &mut ltl, &mut Negation::of(f))
    }

    /// No letter meets two labels of one state's edges.
    fn deterministic(buchi: &Buchi) -> bool {
        let disjoint = |a: &Label, b: &Label| {
            a.positive.iter().any(|p| b.negative.contains(p))
                || a.negative.iter().any(|p| b.positive.contains(p))
        };
        let edges = &buchi.tgba.edges;
        edges.iter().enumerate().all(|(i, e)| {
            edges[i + 1..].iter().filter(|f| f.from == e.from).all(|f| disjoint(&e.label, &f.label))
        })
    }

    #[test]
    fn an_obligation_gets_its_minimal_deterministic_automaton() {
        // `F p1 | G p2`: waiting on both, on `p1` alone, and done.
        let buchi = weak("F p1 | G p2").unwrap();
        assert_eq!(buchi.tgba.states.len(), 3);
        assert_eq!(buchi.accepting.iter().filter(|&&a| a).count(), 2);
        assert!(deterministic(&buchi));
        // A tautology in disguise: one state, accepting every word.
        let buchi = weak("(X p0 U p1) | !X(p0 U (p0 & p1))").unwrap();
        assert_eq!((buchi.tgba.states.len(), buchi.accepting[0]), (1, true));
    }

    #[test]
    fn a_semantic_obligation_passes_the_equivalence_check() {
        // `U` under `G`: no syntactic obligation, but an obligation still.
        let text = "G(p0 -> (F p1 -> (!p1 U (p2 | (!p1 & p3 & X(!p1 U p4))))))";
        let mut ltl = Ltl::new();
        let f = ltl.parse(text).unwrap();
        let normal = ltl.nnf(f);
        assert!(!ltl.is_syntactic_obligation(normal));
        let buchi = weak(text).unwrap();
        assert_eq!(buchi.tgba.states.len(), 3);
        assert!(deterministic(&buchi));
    }

    #[test]
    fn a_recurrence_has_no_weak_automaton() {
        assert!(weak("G F p").is_none());
        assert!(weak("G(p0 -> F p1)").is_none());
        assert!(weak("F G p").is_none());
    }
}
