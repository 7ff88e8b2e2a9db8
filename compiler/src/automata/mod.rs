//! LTL to transition-based generalised Büchi automata (TGBA).
//!
//! A tableau translation over the hash-consed store: a state *is* a
//! formula (the conjunction of what must still hold), so equal obligations
//! are one state without any extra table. Each state's formula is expanded
//! into terms: the literals that must hold now, the formulas that must hold
//! next, and the eventualities (`U`, `F`, `M`) the term postpones. A
//! transition belongs to acceptance set `i` when it does not postpone
//! eventuality `i`; a run is accepting when it meets every set infinitely
//! often, which is when no eventuality is postponed forever.
//!
//! Terms are simplified as they are built: contradictory literals drop a
//! term, and a term implied by a weaker one with no more postponements is
//! dropped (subsumption). A conjunction of parts over propositions of their
//! own is translated part by part and composed ([`product`]).

pub mod accept;
pub mod degeneralize;
pub mod finite;
pub mod merge;
pub mod output;
pub mod product;
pub mod reduce;
pub mod simulate;
pub mod weak;

use std::sync::Arc;

use rustc_hash::FxHashMap as HashMap;

use crate::ltl::{Formula, Ltl, Node};

/// An edge label: propositions that must hold and must not hold (by index
/// into the store's names). Empty means `true`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Label {
    pub positive: Vec<u32>,
    pub negative: Vec<u32>,
}

impl Label {
    pub fn holds(&self, letter: &[u32]) -> bool {
        self.positive.iter().all(|p| letter.contains(p)) && self.negative.iter().all(|p| !letter.contains(p))
    }

    /// Whether every letter meeting `self` meets `other`.
    pub fn implies(&self, other: &Label) -> bool {
        subset(&other.positive, &self.positive) && subset(&other.negative, &self.negative)
    }

    /// The positive and negative propositions as bit sets, when all are
    /// below 64: degeneralisation's fast test of one label implying
    /// another. (The simulation numbers an automaton's own propositions
    /// instead, to reach 128 whatever their store indices.)
    pub(crate) fn masks(&self) -> Option<(u64, u64)> {
        let mask = |props: &[u32]| props.iter().try_fold(0u64, |m, &p| (p < 64).then(|| m | 1 << p));
        Some((mask(&self.positive)?, mask(&self.negative)?))
    }

    pub(crate) fn literals(&self) -> usize {
        self.positive.len() + self.negative.len()
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Edge {
    pub from: usize,
    /// Shared: copies of an automaton share their labels.
    pub label: Arc<Label>,
    pub to: usize,
    /// Bit `i` set: the edge is in acceptance set `i`.
    pub acceptance: u64,
}

/// A TGBA with state 0 initial.
#[derive(Clone, Debug)]
pub struct Tgba {
    /// The obligation each state stands for.
    pub states: Vec<Formula>,
    pub edges: Vec<Edge>,
    /// How many acceptance sets (one per eventuality).
    pub acceptance_sets: usize,
    /// Proposition names, by index.
    pub props: Vec<String>,
}

/// The most acceptance sets (eventualities) a formula may have.
pub const MAX_ACCEPTANCE_SETS: usize = 64;

#[derive(Debug, PartialEq)]
pub enum TranslationError {
    TooManyEventualities(usize),
    TooManyStates(usize),
    /// One state's obligations expand into more than this many terms.
    TooManyTerms(usize),
}

/// The most terms one expansion may produce before translation gives up.
pub const MAX_TERMS: usize = 100_000;

/// One way to satisfy an obligation now.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
struct Term {
    positive: Vec<u32>,
    negative: Vec<u32>,
    next: Vec<Formula>,
    postponed: u64,
    /// A Bloom filter of the three sets, so that most failed subsumption
    /// tests fail on one word: a set is never a subset of another unless
    /// its bits are. Always [`Term::masked`].
    mask: u64,
}

impl Term {
    fn empty() -> Self {
        Term { positive: vec![], negative: vec![], next: vec![], postponed: 0, mask: 0 }
    }

    fn masked(mut self) -> Self {
        let bit = |offset: u32, width: u32, value: u32| 1u64 << (offset + value % width);
        self.mask = self.positive.iter().fold(0, |m, &p| m | bit(0, 21, p))
            | self.negative.iter().fold(0, |m, &p| m | bit(21, 21, p))
            | self.next.iter().fold(0, |m, f| m | bit(42, 22, f.index()));
        self
    }

    /// The conjunction of two terms, or `None` if their literals clash.
    fn and(&self, other: &Term) -> Option<Term> {
        let positive = merge(&self.positive, &other.positive);
        let negative = merge(&self.negative, &other.negative);
        if positive.iter().any(|p| negative.binary_search(p).is_ok()) {
            return None;
        }
        Some(Term {
            positive,
            negative,
            next: merge(&self.next, &other.next),
            postponed: self.postponed | other.postponed,
            mask: self.mask | other.mask,
        })
    }

    /// Whether `self` is implied by `other` with no fewer postponements:
    /// then `self` adds nothing next to `other`.
    fn subsumed_by(&self, other: &Term) -> bool {
        other.mask & !self.mask == 0
            && other.postponed & !self.postponed == 0
            && subset(&other.positive, &self.positive)
            && subset(&other.negative, &self.negative)
            && subset(&other.next, &self.next)
    }
}

/// The sorted union of two sorted, duplicate-free lists.
fn merge<T: Ord + Copy>(a: &[T], b: &[T]) -> Vec<T> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Less => {
                out.push(a[i]);
                i += 1;
            }
            std::cmp::Ordering::Greater => {
                out.push(b[j]);
                j += 1;
            }
            std::cmp::Ordering::Equal => {
                out.push(a[i]);
                i += 1;
                j += 1;
            }
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
}

fn subset<T: Ord>(small: &[T], large: &[T]) -> bool {
    small.iter().all(|x| large.binary_search(x).is_ok())
}

/// Above this many terms, subsumption (quadratic) is skipped: duplicates
/// are still removed, and the automaton stays correct, only larger.
const SUBSUMPTION_LIMIT: usize = 2048;

fn simplify(mut terms: Vec<Term>) -> Vec<Term> {
    terms.sort_unstable();
    terms.dedup();
    if terms.len() > SUBSUMPTION_LIMIT {
        return terms;
    }
    let mut kept: Vec<Term> = Vec::with_capacity(terms.len());
    // Fewer requirements first, so subsuming terms are kept before the
    // terms they subsume.
    terms.sort_by_cached_key(|t| {
        t.positive.len() + t.negative.len() + t.next.len() + t.postponed.count_ones() as usize
    });
    for term in terms {
        if !kept.iter().any(|k| term.subsumed_by(k)) {
            kept.push(term);
        }
    }
    kept.sort_unstable();
    kept
}

fn product(a: &[Term], b: &[Term]) -> Result<Vec<Term>, TranslationError> {
    if a.len().saturating_mul(b.len()) > MAX_TERMS {
        return Err(TranslationError::TooManyTerms(MAX_TERMS));
    }
    let mut out = Vec::with_capacity(a.len() * b.len());
    for x in a {
        for y in b {
            if let Some(t) = x.and(y) {
                out.push(t);
            }
        }
    }
    // Two simplified sets over disjoint literals, obligations and
    // eventualities: no product term can subsume another, so only the
    // order needs restoring. (The masks are Bloom filters: disjoint masks
    // mean disjoint sets; overlapping ones are simplified as usual.)
    let union = |terms: &[Term]| terms.iter().fold((0u64, 0u64), |(m, p), t| (m | t.mask, p | t.postponed));
    let ((mask_a, post_a), (mask_b, post_b)) = (union(a), union(b));
    if mask_a & mask_b == 0 && post_a & post_b == 0 {
        out.sort_unstable();
        return Ok(out);
    }
    Ok(simplify(out))
}

struct Translator<'a> {
    ltl: &'a mut Ltl,
    expansions: HashMap<Formula, Vec<Term>>,
    eventualities: HashMap<Formula, usize>,
}

impl Translator<'_> {
    fn eventuality(&mut self, f: Formula) -> Result<u64, TranslationError> {
        let next = self.eventualities.len();
        let index = *self.eventualities.entry(f).or_insert(next);
        if index >= MAX_ACCEPTANCE_SETS {
            return Err(TranslationError::TooManyEventualities(index + 1));
        }
        Ok(1 << index)
    }

    fn next_term(f: Formula, postponed: u64) -> Term {
        Term { next: vec![f], postponed, ..Term::empty() }.masked()
    }

    /// The terms of `f`, which must be in negation normal form.
    fn expand(&mut self, f: Formula) -> Result<Vec<Term>, TranslationError> {
        if let Some(terms) = self.expansions.get(&f) {
            return Ok(terms.clone());
        }
        let terms = match self.ltl.node(f).clone() {
            Node::True => vec![Term::empty()],
            Node::False => vec![],
            Node::Prop(p) => vec![Term { positive: vec![p], ..Term::empty() }.masked()],
            Node::Not(g) => match *self.ltl.node(g) {
                Node::Prop(p) => vec![Term { negative: vec![p], ..Term::empty() }.masked()],
                _ => unreachable!("not in negation normal form"),
            },
            Node::And(fs) => {
                let mut acc = vec![Term::empty()];
                for g in fs {
                    let terms = self.expand(g)?;
                    acc = product(&acc, &terms)?;
                }
                acc
            }
            Node::Or(fs) => {
                let mut all = Vec::new();
                for g in fs {
                    all.extend(self.expand(g)?);
                }
                simplify(all)
            }
            Node::Next(g) => vec![Self::next_term(g, 0)],
            Node::Finally(g) => {
                let mark = self.eventuality(f)?;
                let mut all = self.expand(g)?;
                all.push(Self::next_term(f, mark));
                simplify(all)
            }
            Node::Globally(g) => product(&self.expand(g)?, &[Self::next_term(f, 0)])?,
            Node::Until(a, b) => {
                let mark = self.eventuality(f)?;
                let mut all = self.expand(b)?;
                all.extend(product(&self.expand(a)?, &[Self::next_term(f, mark)])?);
                simplify(all)
            }
            Node::WeakUntil(a, b) => {
                let mut all = self.expand(b)?;
                all.extend(product(&self.expand(a)?, &[Self::next_term(f, 0)])?);
                simplify(all)
            }
            Node::Release(a, b) => {
                let eb = self.expand(b)?;
                let mut all = product(&self.expand(a)?, &eb)?;
                all.extend(product(&eb, &[Self::next_term(f, 0)])?);
                simplify(all)
            }
            Node::StrongRelease(a, b) => {
                let mark = self.eventuality(f)?;
                let eb = self.expand(b)?;
                let mut all = product(&self.expand(a)?, &eb)?;
                all.extend(product(&eb, &[Self::next_term(f, mark)])?);
                simplify(all)
            }
            Node::Implies(..) | Node::Equiv(..) | Node::Xor(..) => {
                unreachable!("not in negation normal form")
            }
        };
        self.expansions.insert(f, terms.clone());
        Ok(terms)
    }
}

impl Tgba {
    /// Translates `f` (any formula of the store; it is put in negation
    /// normal form first). `max_states` bounds the work.
    pub fn from_ltl(ltl: &mut Ltl, f: Formula, max_states: usize) -> Result<Tgba, TranslationError> {
        let initial = ltl.nnf(f);
        let initial = ltl.simplify(initial);
        let formulas = product::independent_parts(ltl, initial);
        if formulas.len() < 2 {
            return Self::tableau(ltl, initial, max_states);
        }
        let parts: Vec<Tgba> = formulas
            .into_iter()
            .map(|part| Self::tableau(ltl, part, max_states))
            .collect::<Result<_, _>>()?;
        let Some((first, rest)) = parts.split_first() else {
            return Self::tableau(ltl, initial, max_states);
        };
        let mut product: Option<Tgba> = None;
        for part in rest {
            let left = product.as_ref().unwrap_or(first);
            product = match left.product(part, ltl, max_states)? {
                Some(product) => Some(product),
                // The bound counts every pair of edges; the joint tableau
                // builds only the reachable ones.
                None => return Self::tableau(ltl, initial, max_states),
            };
        }
        let Some(mut whole) = product else {
            return Self::tableau(ltl, initial, max_states);
        };
        // Where the simulation will not reach the Büchi automaton, the
        // order of the sets decides its size, and the parts predict a good
        // one (the paper's formula: 512 states against 608). Where it will,
        // the prediction, which counts copies before any merging, can do
        // worse than the formula's order (dexter.ltl line 7: 74 against 66).
        // (A Büchi automaton has at most one copy of an edge per level.)
        let levels = whole.acceptance_sets + 1;
        if whole.edges.len().saturating_mul(levels) > simulate::MAX_EDGES {
            let order = degeneralize::block_order(&parts);
            if whole.edges.len() as f64 * order.copies > simulate::MAX_EDGES as f64 {
                whole = whole.with_sets_in(&order.sets);
            }
        }
        // The parts share no proposition and each is trimmed, reduced and
        // simulated, so their product is too: any two runs of the parts make
        // a run of the product, and over disjoint propositions and marks a
        // pair of states simulates another exactly when each part's state
        // simulates the other's (an edge pair covers another when each edge
        // does), so simulating the product would merge nothing.
        Ok(whole)
    }

    /// The tableau translation of `initial`, in negation normal form.
    fn tableau(ltl: &mut Ltl, initial: Formula, max_states: usize) -> Result<Tgba, TranslationError> {
        let mut translator =
            Translator { ltl, expansions: HashMap::default(), eventualities: HashMap::default() };
        let mut states = vec![initial];
        let mut index: HashMap<Formula, usize> = HashMap::from_iter([(initial, 0)]);
        let mut edges = Vec::new();
        // Equal labels share one allocation, which a product's cache of
        // label conjunctions (by address) then finds again.
        let mut labels: HashMap<Label, Arc<Label>> = HashMap::default();
        let mut at = 0;
        while at < states.len() {
            let terms = translator.expand(states[at])?;
            for term in terms {
                let next = translator.ltl.and_all(term.next.iter().copied());
                let to = match index.get(&next) {
                    Some(&i) => i,
                    None => {
                        if states.len() >= max_states {
                            return Err(TranslationError::TooManyStates(max_states));
                        }
                        states.push(next);
                        index.insert(next, states.len() - 1);
                        states.len() - 1
                    }
                };
                let label = Label { positive: term.positive, negative: term.negative };
                let label = labels.entry(label).or_insert_with_key(|label| Arc::new(label.clone())).clone();
                edges.push(Edge { from: at, label, to, acceptance: !term.postponed });
            }
            at += 1;
        }
        let sets = translator.eventualities.len();
        let mask = sets_mask(sets);
        for edge in &mut edges {
            edge.acceptance &= mask;
        }
        let props = translator.ltl.prop_names().to_vec();
        Ok(Tgba { states, edges, acceptance_sets: sets, props }.trim().reduce().simulate())
    }

    /// The marks of all acceptance sets.
    pub fn all_sets(&self) -> u64 {
        sets_mask(self.acceptance_sets)
    }

    /// Where each state's edges start once edges are grouped by source:
    /// state `q`'s are `offsets[q]..offsets[q + 1]`, in the order of `edges`.
    pub(crate) fn source_offsets(&self) -> Vec<usize> {
        let n = self.states.len();
        let mut offsets = vec![0usize; n + 1];
        for edge in &self.edges {
            offsets[edge.from + 1] += 1;
        }
        for state in 0..n {
            offsets[state + 1] += offsets[state];
        }
        offsets
    }

    /// Each state's outgoing edges, in the order of `edges`.
    pub(crate) fn outgoing(&self) -> Vec<Vec<&Edge>> {
        let mut by_source: Vec<Vec<&Edge>> = vec![Vec::new(); self.states.len()];
        for edge in &self.edges {
            by_source[edge.from].push(edge);
        }
        by_source
    }
}

/// The bound on the negation's tableau and on each product of the
/// language checks ([`weak`], [`merge`]).
pub(crate) const CHECK_STATES: usize = 10_000;

/// The automaton of a formula's negation, translated the first time a
/// language check asks for it, so the checks of one translation share it.
pub struct Negation {
    formula: Formula,
    automaton: Option<Option<Tgba>>,
}

impl Negation {
    /// For the checks of `formula`'s automata (the negation is not built yet).
    pub fn of(formula: Formula) -> Negation {
        Negation { formula, automaton: None }
    }

    /// The formula itself (not its negation).
    pub fn formula(&self) -> Formula {
        self.formula
    }

    /// The negation's automaton; `None` when it passes [`CHECK_STATES`].
    pub(crate) fn automaton(&mut self, ltl: &mut Ltl) -> Option<&Tgba> {
        let formula = self.formula;
        self.automaton
            .get_or_insert_with(|| {
                let negation = ltl.not(formula);
                Tgba::from_ltl(ltl, negation, CHECK_STATES).ok()
            })
            .as_ref()
    }
}

/// The marks of the first `sets` acceptance sets (at most 64).
fn sets_mask(sets: usize) -> u64 {
    if sets >= 64 { u64::MAX } else { (1u64 << sets) - 1 }
}
