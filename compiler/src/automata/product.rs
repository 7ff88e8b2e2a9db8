//! Conjunctions of independent parts, translated apart and composed. A
//! mission is mostly a conjunction of rules over propositions of their own
//! (`G F explore`, `G(fire -> F extinguish)`, ...): the tableau of the
//! whole conjunction expands every rule again in every combination of the
//! others' obligations, while each rule alone is a handful of states. So
//! the top-level conjuncts are grouped by shared propositions, each group
//! is translated and reduced alone, and the groups' automata are composed
//! by the synchronous product, whose acceptance sets are the parts' side by
//! side. With no proposition in common no label of the product clashes,
//! and the product of reduced parts is what the joint tableau would reduce
//! to, at a fraction of the work.

use std::sync::Arc;

use rustc_hash::FxHashMap as HashMap;

use super::{Edge, Label, MAX_ACCEPTANCE_SETS, Tgba, TranslationError, merge};
use crate::ltl::{Formula, Ltl, Node};

/// The most edges a product may have: it is refused, before any work, when
/// the parts' edge counts multiply past this.
pub const MAX_EDGES: usize = 1_000_000;

/// The top-level conjuncts of `f` in groups that share no proposition,
/// each group one formula, in the order of their first conjunct.
/// Conjuncts without propositions join the first group.
pub fn independent_parts(ltl: &mut Ltl, f: Formula) -> Vec<Formula> {
    let conjuncts = ltl.conjuncts(f);
    if conjuncts.len() < 2 {
        return vec![f];
    }
    // Union-find over conjuncts, joined through the propositions they use.
    let mut parent: Vec<usize> = (0..conjuncts.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut owner: HashMap<u32, usize> = HashMap::default();
    let mut uses_props = vec![false; conjuncts.len()];
    for (i, &c) in conjuncts.iter().enumerate() {
        for g in ltl.subformulas(c) {
            if let Node::Prop(p) = *ltl.node(g) {
                uses_props[i] = true;
                let first = *owner.entry(p).or_insert(i);
                let (a, b) = (root(&mut parent, first), root(&mut parent, i));
                if a != b {
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
    }
    let mut groups: Vec<(usize, Vec<Formula>)> = Vec::new();
    for (i, &c) in conjuncts.iter().enumerate() {
        let r = if uses_props[i] { root(&mut parent, i) } else { usize::MAX };
        match groups.iter_mut().find(|(g, _)| *g == r) {
            Some((_, members)) => members.push(c),
            None => groups.push((r, vec![c])),
        }
    }
    if groups.len() < 2 {
        return vec![f];
    }
    // The prop-less conjuncts (constants) go with the first real group.
    if let Some(at) = groups.iter().position(|(r, _)| *r == usize::MAX) {
        let (_, constants) = groups.remove(at);
        groups[0].1.extend(constants);
    }
    groups.into_iter().map(|(_, members)| ltl.and_all(members)).collect()
}

/// The conjunction of two labels, or `None` when they clash.
fn conjoin(a: &Label, b: &Label) -> Option<Label> {
    let label =
        Label { positive: merge(&a.positive, &b.positive), negative: merge(&a.negative, &b.negative) };
    let clash = label.positive.iter().any(|p| label.negative.binary_search(p).is_ok());
    (!clash).then_some(label)
}

impl Tgba {
    /// The synchronous product: both automata read each letter together; a
    /// state is a pair, standing for the conjunction of the two
    /// obligations; the acceptance sets are `self`'s, then `other`'s.
    /// `None` when the pairs of edges would pass [`MAX_EDGES`] (the caller
    /// then translates the conjunction in one, which builds only the
    /// reachable ones).
    pub(crate) fn product(
        &self,
        other: &Tgba,
        ltl: &mut Ltl,
        max_states: usize,
    ) -> Result<Option<Tgba>, TranslationError> {
        let sets = self.acceptance_sets + other.acceptance_sets;
        if sets > MAX_ACCEPTANCE_SETS {
            return Err(TranslationError::TooManyEventualities(sets));
        }
        if self.edges.len().saturating_mul(other.edges.len()) > MAX_EDGES {
            return Ok(None);
        }
        let (left, right) = (self.outgoing(), other.outgoing());
        let mut pairs = vec![(0usize, 0usize)];
        let mut ids: HashMap<(usize, usize), usize> = HashMap::from_iter([((0, 0), 0)]);
        let mut labels: HashMap<(usize, usize), Arc<Label>> = HashMap::default();
        let mut edges = Vec::new();
        let mut at = 0;
        while at < pairs.len() {
            let (p, q) = pairs[at];
            for a in &left[p] {
                for b in &right[q] {
                    let key = (Arc::as_ptr(&a.label) as usize, Arc::as_ptr(&b.label) as usize);
                    let label = match labels.get(&key) {
                        Some(label) => label.clone(),
                        None => match conjoin(&a.label, &b.label) {
                            Some(label) => labels.entry(key).or_insert(Arc::new(label)).clone(),
                            None => continue,
                        },
                    };
                    let target = (a.to, b.to);
                    let to = match ids.get(&target) {
                        Some(&to) => to,
                        None => {
                            if pairs.len() >= max_states {
                                return Err(TranslationError::TooManyStates(max_states));
                            }
                            pairs.push(target);
                            ids.insert(target, pairs.len() - 1);
                            pairs.len() - 1
                        }
                    };
                    let shifted = b.acceptance.checked_shl(self.acceptance_sets as u32).unwrap_or(0);
                    let acceptance = a.acceptance | shifted;
                    edges.push(Edge { from: at, label, to, acceptance });
                }
            }
            at += 1;
        }
        let states = pairs.iter().map(|&(p, q)| ltl.and(self.states[p], other.states[q])).collect();
        // Every part names its propositions from the one store, as the tableau does.
        Ok(Some(Tgba { states, edges, acceptance_sets: sets, props: ltl.prop_names().to_vec() }))
    }
}
