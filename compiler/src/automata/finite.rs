//! An automaton read on finite words: a finite task trace is followed by
//! nothing happening, so a word `w` is accepted when `w ∅^ω` is. A state is
//! *final* when `∅^ω` is accepted from it, and *live* when some word leads
//! from it to a final state; runs are kept as sets of live states, so a
//! dead end shows as the empty set at once.

use super::Tgba;
use super::accept::backward_closure;

/// A TGBA with what finite words need: edges by source, final and live
/// states.
#[derive(Clone, Debug)]
pub struct FiniteWords {
    pub tgba: Tgba,
    /// Indices of the edges to live states, by source state.
    out: Vec<Vec<usize>>,
    /// Each edge's label as bit sets (positive, negative), when every
    /// proposition is below 64: `step` is the R-posets' inner loop.
    masks: Option<Vec<(u64, u64)>>,
    pub final_states: Vec<bool>,
    pub live: Vec<bool>,
    /// Live and reachable from the initial state through live states.
    reachable: Vec<bool>,
}

impl FiniteWords {
    pub fn new(tgba: Tgba) -> Self {
        let n = tgba.states.len();
        let final_states = empty_forever(&tgba);
        // Live: final, or an edge to a live state.
        let live = backward_closure(final_states.clone(), tgba.edges.iter().map(|e| (e.from, e.to)));
        let mut out = vec![Vec::new(); n];
        for (index, edge) in tgba.edges.iter().enumerate() {
            if live[edge.to] {
                out[edge.from].push(index);
            }
        }
        let masks = tgba.edges.iter().map(|e| e.label.masks()).collect();
        let mut reachable = vec![false; n];
        let mut stack: Vec<usize> = Vec::new();
        if live.first().copied().unwrap_or(false) {
            reachable[0] = true;
            stack.push(0);
        }
        while let Some(state) = stack.pop() {
            for &e in &out[state] {
                let to = tgba.edges[e].to;
                if !reachable[to] {
                    reachable[to] = true;
                    stack.push(to);
                }
            }
        }
        FiniteWords { tgba, out, masks, final_states, live, reachable }
    }

    /// Whether some run can read a letter holding at least `letter`'s
    /// propositions somewhere and stay live: an edge from a reachable state
    /// to a live one that forbids none of them (its own propositions can
    /// be added to the letter).
    pub fn possible(&self, letter: &[u32]) -> bool {
        self.tgba.edges.iter().any(|e| {
            self.reachable[e.from] && self.live[e.to] && !e.label.negative.iter().any(|p| letter.contains(p))
        })
    }

    /// The live states a run may be in before any letter.
    pub fn initial(&self) -> Vec<usize> {
        if self.live.first().copied().unwrap_or(false) { vec![0] } else { Vec::new() }
    }

    /// The live states after reading `letter` (sorted proposition indices)
    /// from any of `states`.
    pub fn step(&self, states: &[usize], letter: &[u32]) -> Vec<usize> {
        let bits = letter.iter().try_fold(0u64, |m, &p| (p < 64).then(|| m | 1 << p));
        let holds = |e: usize| match (&self.masks, bits) {
            (Some(masks), Some(letter)) => masks[e].0 & !letter == 0 && masks[e].1 & letter == 0,
            _ => self.tgba.edges[e].label.holds(letter),
        };
        let mut next: Vec<usize> = states
            .iter()
            .flat_map(|&s| self.out[s].iter().copied())
            .filter(|&e| holds(e))
            .map(|e| self.tgba.edges[e].to)
            .collect();
        next.sort_unstable();
        next.dedup();
        next
    }

    pub fn any_final(&self, states: &[usize]) -> bool {
        states.iter().any(|&s| self.final_states[s])
    }

    /// Whether `word ∅^ω` is accepted.
    pub fn accepts(&self, word: &[Vec<u32>]) -> bool {
        let mut states = self.initial();
        for letter in word {
            if states.is_empty() {
                return false;
            }
            states = self.step(&states, letter);
        }
        self.any_final(&states)
    }

    /// Whether every live state can wait: it has a self-loop that holds when
    /// nothing happens. Then letters over other propositions can be put
    /// anywhere in an accepted word and it stays accepted, which is what
    /// lets independent parts of a mission be combined without a product.
    pub fn waits_everywhere(&self) -> bool {
        (0..self.tgba.states.len()).filter(|&s| self.live[s]).all(|s| {
            self.out[s].iter().map(|&e| &self.tgba.edges[e]).any(|e| e.to == s && e.label.holds(&[]))
        })
    }

    /// Propositions some edge needs to hold, sorted.
    pub fn positive_props(&self) -> Vec<u32> {
        let mut props: Vec<u32> =
            self.tgba.edges.iter().flat_map(|e| e.label.positive.iter().copied()).collect();
        props.sort_unstable();
        props.dedup();
        props
    }
}

/// For each state, whether `∅^ω` is accepted from it: the edges that hold
/// on the empty letter reach a strongly connected component whose inner
/// edges meet every acceptance set.
fn empty_forever(tgba: &Tgba) -> Vec<bool> {
    let quiet = |e: &super::Edge| e.label.holds(&[]);
    let info = tgba.sccs_over(quiet);
    let seeds: Vec<bool> = (0..tgba.states.len()).map(|s| info.accepting[info.of[s]]).collect();
    backward_closure(seeds, tgba.edges.iter().filter(|e| quiet(e)).map(|e| (e.from, e.to)))
}
