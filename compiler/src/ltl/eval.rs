//! Evaluation of a formula on an ultimately periodic word `u v^ω` (a
//! lasso): the reference semantics the automata are tested against.

use super::{Formula, Ltl, Node};

/// A lasso word: `prefix` then `cycle` forever. Each letter is the set of
/// propositions that hold, as indices into the store's names.
#[derive(Clone, Debug, PartialEq)]
pub struct Lasso {
    pub prefix: Vec<Vec<u32>>,
    pub cycle: Vec<Vec<u32>>,
}

impl Lasso {
    fn len(&self) -> usize {
        self.prefix.len() + self.cycle.len()
    }

    fn letter(&self, i: usize) -> &[u32] {
        if i < self.prefix.len() { &self.prefix[i] } else { &self.cycle[i - self.prefix.len()] }
    }

    /// The position after `i`; the last one loops back to the cycle.
    fn next(&self, i: usize) -> usize {
        if i + 1 < self.len() { i + 1 } else { self.prefix.len() }
    }
}

impl Ltl {
    /// Whether the word satisfies `f` (at its first position). The cycle
    /// must not be empty.
    pub fn eval(&self, f: Formula, word: &Lasso) -> bool {
        assert!(!word.cycle.is_empty(), "a lasso needs a cycle");
        let n = word.len();
        let mut truth: std::collections::HashMap<Formula, Vec<bool>> = Default::default();
        for g in self.subformulas(f) {
            let get = |h: &Formula| &truth[h];
            let values: Vec<bool> = match self.node(g) {
                Node::True => vec![true; n],
                Node::False => vec![false; n],
                Node::Prop(p) => (0..n).map(|i| word.letter(i).contains(p)).collect(),
                Node::Not(a) => get(a).iter().map(|v| !v).collect(),
                Node::Next(a) => (0..n).map(|i| get(a)[word.next(i)]).collect(),
                Node::And(fs) => (0..n).map(|i| fs.iter().all(|h| get(h)[i])).collect(),
                Node::Or(fs) => (0..n).map(|i| fs.iter().any(|h| get(h)[i])).collect(),
                Node::Xor(a, b) => (0..n).map(|i| get(a)[i] != get(b)[i]).collect(),
                Node::Implies(a, b) => (0..n).map(|i| !get(a)[i] || get(b)[i]).collect(),
                Node::Equiv(a, b) => (0..n).map(|i| get(a)[i] == get(b)[i]).collect(),
                Node::Finally(a) => fixpoint(word, false, |i| get(a)[i], |_| true),
                // G a = !F !a
                Node::Globally(a) => negated(fixpoint(word, false, |i| !get(a)[i], |_| true)),
                // a U b: b now, or a now and a U b next. Least fixpoint.
                Node::Until(a, b) => fixpoint(word, false, |i| get(b)[i], |i| get(a)[i]),
                // a W b: the same equation, greatest fixpoint.
                Node::WeakUntil(a, b) => fixpoint(word, true, |i| get(b)[i], |i| get(a)[i]),
                // a R b = !(!a U !b); a M b = !(!a W !b).
                Node::Release(a, b) => negated(fixpoint(word, false, |i| !get(b)[i], |i| !get(a)[i])),
                Node::StrongRelease(a, b) => negated(fixpoint(word, true, |i| !get(b)[i], |i| !get(a)[i])),
            };
            truth.insert(g, values);
        }
        truth[&f][0]
    }
}

fn negated(values: Vec<bool>) -> Vec<bool> {
    values.into_iter().map(|v| !v).collect()
}

/// The least (`greatest == false`) or greatest fixpoint of
/// `v(i) = now(i) || (keep(i) && v(next(i)))` over the lasso's positions.
fn fixpoint(
    word: &Lasso,
    greatest: bool,
    now: impl Fn(usize) -> bool,
    keep: impl Fn(usize) -> bool,
) -> Vec<bool> {
    let n = word.len();
    let mut values = vec![greatest; n];
    // Monotone iteration from the bottom (or top) of a finite lattice;
    // each pass from the back settles at least one more position.
    for _ in 0..=n {
        let mut changed = false;
        for i in (0..n).rev() {
            let value = now(i) || (keep(i) && values[word.next(i)]);
            if value != values[i] {
                values[i] = value;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    values
}
