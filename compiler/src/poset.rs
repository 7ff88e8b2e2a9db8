//! R-posets (Liu, Guo, Li et al., 2024): the partial orders of subtasks
//! that satisfy a formula read on finite task traces.
//!
//! A subtask is a letter: the task propositions done together. An R-poset
//! says which subtasks a plan does, which must start no earlier than which
//! (precedence) and which must never overlap (exclusion); every order of its
//! subtasks that keeps the precedences is a trace the formula accepts. A
//! formula has a set of them, one per way of meeting it, ranked by the work
//! they ask for.
//!
//! How they are found, on the formula's automaton read on finite words
//! ([`FiniteWords`]): a breadth-first search over words, a node being the
//! letters done and the automaton states reached, finds the multisets of
//! subtasks some order of which is accepted: the minimal ones, and those
//! holding one with up to [`Limits::extra_subtasks`] more subtasks, since
//! doing more can free orders. A word is not grown once accepted, nor once
//! it comes back to states it reached before (the word without the detour
//! does as well), which is what the paper's simple paths and its pruning of
//! self-loops and empty edges achieve. For each multiset the
//! accepted orders are searched; each one no R-poset found so far allows
//! is relaxed from its total order to the weakest precedences whose every
//! linear extension is still accepted: the extensions are searched (a
//! search state is the set of subtasks placed and the automaton states
//! reached) and each rejected one adds the order of the first adjacent
//! pair it swapped, as the paper's swap test does. Exclusion pairs are
//! pairs whose labels cannot hold together in any state a run may reach.
//! An R-poset is dropped when another asks for some of its subtasks with
//! no order or exclusion it lacks: every plan for it is one for the other.
//! So every accepted word (within the bounds) does the subtasks of some
//! R-poset in an order it allows. Propositions are automaton indices, so
//! matching is by whole symbol, and every choice is in a fixed order.
//!
//! A mission is not co-safe as a whole. `G F x` is read as "at least once
//! in this round" (`F x`) and listed as recurring; conjuncts that share no
//! proposition are solved apart and combined by the product of their
//! R-posets, which is exact when each part's automaton can wait in every
//! live state and no part needs a step of "some other task" (otherwise
//! the parts are solved together).

use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

use crate::automata::finite::FiniteWords;
use crate::automata::{Tgba, TranslationError};
use crate::ltl::{Formula, Ltl, Node};

/// Bounds on the work; hitting one is reported in [`PosetSet::bounds_hit`].
#[derive(Clone, Debug)]
pub struct Limits {
    /// Subtasks in one R-poset.
    pub subtasks: usize,
    /// R-posets kept per formula.
    pub posets: usize,
    /// Automaton states per translation.
    pub states: usize,
    /// Nodes of one search (paths, or the extensions of one word).
    pub search: usize,
    /// How many more subtasks an R-poset may have than a smaller set of
    /// subtasks that already meets the formula: doing more can free orders
    /// (a second `inspect` lets what waits for the first start before the
    /// second is due), and past a few more it seldom does.
    pub extra_subtasks: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { subtasks: 16, posets: 16, states: 20_000, search: 200_000, extra_subtasks: 2 }
    }
}

/// One R-poset. A subtask with no propositions is a step in which some
/// other task is done, which only `X` can ask for.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct RPoset {
    /// Each subtask's propositions (store indices, sorted), in a canonical
    /// order.
    pub subtasks: Vec<Vec<u32>>,
    /// `(earlier, later)`: `later` may only start after `earlier` has
    /// started. Transitively reduced, sorted.
    pub precedence: Vec<(usize, usize)>,
    /// Pairs `(a, b)`, `a < b`, that must never run at the same time.
    pub exclusion: Vec<(usize, usize)>,
}

/// Which bound stopped the work early: more R-posets may exist, or (for
/// `Search`) one R-poset was kept as the total order of its word.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Bound {
    Subtasks(usize),
    Posets(usize),
    Search(usize),
}

/// The R-posets of a formula, best first. Empty when no finite trace meets
/// the formula.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PosetSet {
    pub posets: Vec<RPoset>,
    /// Propositions under `G F`, read as at least once (sorted).
    pub recurring: Vec<u32>,
    pub bounds_hit: Vec<Bound>,
}

#[derive(Debug, PartialEq)]
pub enum PosetError {
    Translation(TranslationError),
    /// A word longer than 64 subtasks.
    TooManySubtasks(usize),
}

/// The most subtasks one R-poset may have (orders are 64-bit sets).
pub const MAX_SUBTASKS: usize = 64;

/// The ranked R-posets of `f`.
pub fn rposets(ltl: &mut Ltl, f: Formula, limits: &Limits) -> Result<PosetSet, PosetError> {
    let mut recurring = Vec::new();
    let conjuncts: Vec<Formula> = ltl
        .conjuncts(f)
        .into_iter()
        .map(|c| match recurrence(ltl, c) {
            Some(x) => {
                recurring.extend(props_of(ltl, x));
                ltl.finally(x)
            }
            None => c,
        })
        .collect();
    recurring.sort_unstable();
    recurring.dedup();
    let mut bounds_hit = Vec::new();
    let mut parts = Vec::new();
    for group in independent_groups(ltl, &conjuncts) {
        let part = ltl.and_all(group.iter().map(|&i| conjuncts[i]));
        parts.push(finite_words(ltl, part, limits)?);
    }
    if parts.len() > 1 && !parts.iter().all(FiniteWords::waits_everywhere) {
        let whole = ltl.and_all(conjuncts.iter().copied());
        parts = vec![finite_words(ltl, whole, limits)?];
    }
    let mut per_part = Vec::new();
    for part in &parts {
        per_part.push(part_posets(part, limits, &mut bounds_hit)?);
    }
    // A step of "some other task" in one part could be a task of another:
    // then only solving the parts together finds the smallest R-posets.
    let other_steps = per_part.iter().flatten().any(|p| p.subtasks.iter().any(Vec::is_empty));
    if per_part.len() > 1 && other_steps {
        bounds_hit.clear();
        let whole = ltl.and_all(conjuncts.iter().copied());
        let whole = finite_words(ltl, whole, limits)?;
        per_part = vec![part_posets(&whole, limits, &mut bounds_hit)?];
    }
    let mut posets = vec![RPoset::default()];
    for options in &per_part {
        posets = product(&posets, options);
        rank(&mut posets);
        if posets.len() > limits.posets {
            posets.truncate(limits.posets);
            bounds_hit.push(Bound::Posets(limits.posets));
        }
    }
    bounds_hit.dedup();
    Ok(PosetSet { posets, recurring, bounds_hit })
}

fn finite_words(ltl: &mut Ltl, f: Formula, limits: &Limits) -> Result<FiniteWords, PosetError> {
    let tgba = Tgba::from_ltl(ltl, f, limits.states).map_err(PosetError::Translation)?;
    Ok(FiniteWords::new(tgba))
}

/// `x` when `f` is `G F x`.
fn recurrence(ltl: &Ltl, f: Formula) -> Option<Formula> {
    match ltl.node(f) {
        Node::Globally(g) => match ltl.node(*g) {
            Node::Finally(x) => Some(*x),
            _ => None,
        },
        _ => None,
    }
}

/// The propositions `f` mentions, sorted.
pub fn props_of(ltl: &Ltl, f: Formula) -> Vec<u32> {
    let mut props: Vec<u32> = ltl
        .subformulas(f)
        .into_iter()
        .filter_map(|g| match ltl.node(g) {
            Node::Prop(p) => Some(*p),
            _ => None,
        })
        .collect();
    props.sort_unstable();
    props
}

/// Conjunct indices grouped so that no two groups share a proposition;
/// groups in order of their first conjunct.
fn independent_groups(ltl: &Ltl, conjuncts: &[Formula]) -> Vec<Vec<usize>> {
    let props: Vec<Vec<u32>> = conjuncts.iter().map(|&c| props_of(ltl, c)).collect();
    let mut group: Vec<usize> = (0..conjuncts.len()).collect();
    fn root(group: &mut [usize], mut i: usize) -> usize {
        while group[i] != i {
            group[i] = group[group[i]];
            i = group[i];
        }
        i
    }
    for i in 0..conjuncts.len() {
        for j in 0..i {
            if props[i].iter().any(|p| props[j].binary_search(p).is_ok()) {
                let (a, b) = (root(&mut group, i), root(&mut group, j));
                group[a.max(b)] = a.min(b);
            }
        }
    }
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut index_of = vec![usize::MAX; conjuncts.len()];
    for i in 0..conjuncts.len() {
        let r = root(&mut group, i);
        if index_of[r] == usize::MAX {
            index_of[r] = groups.len();
            groups.push(Vec::new());
        }
        groups[index_of[r]].push(i);
    }
    groups
}

/// The R-posets of one part: for each set of subtasks some order of which
/// is accepted (the minimal sets, and the larger ones reached on the way
/// that may allow more orders), a cover of its accepted orders; then the
/// R-posets another one dominates are dropped.
fn part_posets(
    fw: &FiniteWords,
    limits: &Limits,
    bounds: &mut Vec<Bound>,
) -> Result<Vec<RPoset>, PosetError> {
    let initial = fw.initial();
    if initial.is_empty() {
        return Ok(Vec::new());
    }
    if fw.any_final(&initial) {
        return Ok(vec![RPoset::default()]);
    }
    let letters = alphabet(fw);
    let word_of = |counts: &[u8]| -> Vec<Vec<u32>> {
        counts
            .iter()
            .enumerate()
            .flat_map(|(l, &n)| std::iter::repeat_n(letters[l].clone(), n as usize))
            .collect()
    };
    let mut posets: Vec<RPoset> = Vec::new();
    let mut too_long = None;
    let mut cover_bounds = Vec::new();
    // Whether a set's R-posets include one with no order and no exclusion,
    // which every larger set's R-posets are then dominated by.
    let free = |counts: &[u8], larger: bool| -> bool {
        let word = word_of(counts);
        if word.len() > MAX_SUBTASKS {
            // A larger set than one found is only a choice more.
            if !larger {
                too_long.get_or_insert(word.len());
            }
            return false;
        }
        let found = cover(fw, &word, limits, &mut cover_bounds);
        let free = found.iter().any(|p| p.precedence.is_empty() && p.exclusion.is_empty());
        posets.extend(found);
        free
    };
    contents(fw, &letters, limits, bounds, free);
    if let Some(len) = too_long {
        return Err(PosetError::TooManySubtasks(len));
    }
    bounds.extend(cover_bounds);
    // Of two that dominate each other (equal, or equal but for which of
    // two equal subtasks comes first), the earlier stays.
    let ancestors: Vec<Vec<u64>> = posets.iter().map(RPoset::ancestors).collect();
    let dominates = |j: usize, i: usize| posets[j].dominates(&ancestors[j], &posets[i], &ancestors[i]);
    let dominated: Vec<bool> = (0..posets.len())
        .map(|i| (0..posets.len()).any(|j| j != i && dominates(j, i) && (j < i || !dominates(i, j))))
        .collect();
    let mut kept: Vec<RPoset> =
        posets.into_iter().zip(dominated).filter(|(_, d)| !d).map(|(p, _)| p).collect();
    rank(&mut kept);
    Ok(kept)
}

/// The letters a trace may have: each proposition an edge needs alone, each
/// set of several an edge needs together, and the empty letter: a step in
/// which some other task is done (only `X` can need one).
fn alphabet(fw: &FiniteWords) -> Vec<Vec<u32>> {
    let mut letters: Vec<Vec<u32>> = fw.positive_props().into_iter().map(|p| vec![p]).collect();
    letters.push(Vec::new());
    letters.extend(
        fw.tgba.edges.iter().filter(|e| e.label.positive.len() > 1).map(|e| e.label.positive.clone()),
    );
    letters.sort();
    letters.dedup();
    letters
}

/// The multisets of letters (counts by letter) that some accepted word
/// has, each told to `found` as it is met (smaller ones first, with whether
/// it holds one told before): a breadth-first search by size over words, a
/// node being the letters done and the automaton states reached. Words
/// meeting in one node are searched on together. A word is dropped when it
/// comes back to states every word of its node passed through (the word
/// without the detour is accepted whenever this one is, and its R-posets
/// fit inside this one's), when it holds a multiset `found` called free
/// (one whose R-posets dominate those of every larger one), or when it
/// holds a multiset told before and has more than
/// [`Limits::extra_subtasks`] letters more. An accepted word is not grown
/// further (its R-posets fit inside any longer one's); a word not yet
/// accepted is, even past a multiset told: doing more may allow orders the
/// smaller set does not.
fn contents(
    fw: &FiniteWords,
    letters: &[Vec<u32>],
    limits: &Limits,
    bounds: &mut Vec<Bound>,
    mut found: impl FnMut(&[u8], bool) -> bool,
) {
    struct Node {
        counts: Vec<u8>,
        states: Vec<usize>,
        /// The state sets every word of the node reached after some
        /// prefix, its last states among them.
        passed: Vec<Vec<usize>>,
    }
    let within = |small: &[u8], big: &[u8]| small.iter().zip(big).all(|(s, b)| s <= b);
    let splits: Vec<Vec<Vec<u32>>> = letters.iter().map(|l| split_orders(l)).collect();
    let initial = fw.initial();
    let mut layer =
        vec![Node { counts: vec![0; letters.len()], passed: vec![initial.clone()], states: initial }];
    let mut free: Vec<Vec<u8>> = Vec::new();
    // Every multiset told, with its size.
    type Told = Vec<(Vec<u8>, usize)>;
    let mut told: Told = Vec::new();
    let mut nodes = 0usize;
    let mut tell = |accepted: &mut Vec<Vec<u8>>, free: &mut Vec<Vec<u8>>, told: &mut Told, size: usize| {
        accepted.sort();
        accepted.dedup();
        for counts in accepted.drain(..) {
            let larger = told.iter().any(|(t, _)| within(t, &counts));
            told.push((counts.clone(), size));
            if !free.iter().any(|f| within(f, &counts)) && found(&counts, larger) {
                free.push(counts);
            }
        }
    };
    for size in 1..=limits.subtasks {
        let mut next: Vec<Node> = Vec::new();
        let mut index: HashMap<(Vec<u8>, Vec<usize>), usize> = HashMap::default();
        let mut accepted = Vec::new();
        for node in &layer {
            for (l, letter) in letters.iter().enumerate() {
                let mut grown = node.counts.clone();
                grown[l] = grown[l].saturating_add(1);
                if free.iter().any(|f| within(f, &grown))
                    || told
                        .iter()
                        .any(|(t, n)| size > n.saturating_add(limits.extra_subtasks) && within(t, &grown))
                {
                    continue;
                }
                let after = fw.step(&node.states, letter);
                if after.is_empty()
                    || node.passed.contains(&after)
                    || split_reaches(fw, &node.states, &splits[l], &after)
                {
                    continue;
                }
                if fw.any_final(&after) {
                    accepted.push(grown);
                    continue;
                }
                match index.entry((grown, after)) {
                    std::collections::hash_map::Entry::Occupied(entry) => {
                        let other = &mut next[*entry.get()];
                        let states = other.states.clone();
                        other.passed.retain(|set| *set == states || node.passed.contains(set));
                    }
                    std::collections::hash_map::Entry::Vacant(entry) => {
                        nodes += 1;
                        if nodes > limits.search {
                            bounds.push(Bound::Search(limits.search));
                            tell(&mut accepted, &mut free, &mut told, size);
                            return;
                        }
                        let (counts, states) = entry.key().clone();
                        let mut passed = node.passed.clone();
                        passed.push(states.clone());
                        entry.insert(next.len());
                        next.push(Node { counts, states, passed });
                    }
                }
            }
        }
        tell(&mut accepted, &mut free, &mut told, size);
        layer = next;
        if layer.is_empty() {
            return;
        }
    }
    bounds.push(Bound::Subtasks(limits.subtasks));
}

/// The orders [`split_reaches`] tries doing a letter's propositions in:
/// all of them for letters of up to four propositions, else the letter's
/// own; none for a letter of one.
fn split_orders(letter: &[u32]) -> Vec<Vec<u32>> {
    match letter.len() {
        0 | 1 => Vec::new(),
        2..=4 => permutations(letter),
        _ => vec![letter.to_vec()],
    }
}

/// Whether doing a letter's propositions one at a time, in one of `orders`
/// ([`split_orders`]), reaches at least the states doing them at once
/// reaches: then the letter is never needed here.
fn split_reaches(fw: &FiniteWords, states: &[usize], orders: &[Vec<u32>], together: &[usize]) -> bool {
    orders.iter().any(|order| {
        let mut now = states.to_vec();
        for &p in order {
            now = fw.step(&now, &[p]);
            if now.is_empty() {
                return false;
            }
        }
        together.iter().all(|s| now.binary_search(s).is_ok())
    })
}

fn permutations(items: &[u32]) -> Vec<Vec<u32>> {
    if items.len() <= 1 {
        return vec![items.to_vec()];
    }
    let mut out = Vec::new();
    for i in 0..items.len() {
        let mut rest = items.to_vec();
        let first = rest.remove(i);
        for mut tail in permutations(&rest) {
            tail.insert(0, first);
            out.push(tail);
        }
    }
    out
}

/// R-posets whose orders together are every accepted order of `word`'s
/// letters: each accepted order that none found so far allows is relaxed
/// to a new one.
fn cover(fw: &FiniteWords, word: &[Vec<u32>], limits: &Limits, bounds: &mut Vec<Bound>) -> Vec<RPoset> {
    let k = word.len();
    let full = if k == 64 { u64::MAX } else { (1u64 << k) - 1 };
    let mut posets: Vec<RPoset> = Vec::new();
    // Placed positions and states from which no order is accepted.
    let mut dead: HashSet<(u64, Vec<usize>)> = HashSet::default();
    // (placed, states, next position to try, whether an accepted order
    // was found below).
    let mut stack: Vec<(u64, Vec<usize>, usize, bool)> = vec![(0, fw.initial(), 0, false)];
    let mut order: Vec<usize> = Vec::new();
    let mut nodes = 0usize;
    while let Some(&mut (placed, ref states, ref mut next, _)) = stack.last_mut() {
        // Equal letters are placed in their order, so each order is met once.
        let candidate = (*next..k).find(|&x| {
            placed & (1 << x) == 0 && (0..x).all(|y| word[y] != word[x] || placed & (1 << y) != 0)
        });
        let Some(x) = candidate else {
            let (placed, states, _, alive) = stack.pop().expect("the loop holds a frame");
            if !alive {
                dead.insert((placed, states));
            } else if let Some(parent) = stack.last_mut() {
                parent.3 = true;
            }
            order.pop();
            continue;
        };
        *next = x + 1;
        nodes += 1;
        if nodes > limits.search {
            bounds.push(Bound::Search(limits.search));
            break;
        }
        let after = fw.step(states, &word[x]);
        let now = placed | (1 << x);
        if after.is_empty() || dead.contains(&(now, after.clone())) {
            continue;
        }
        order.push(x);
        if now == full {
            if fw.any_final(&after) {
                stack.last_mut().expect("the loop holds a frame").3 = true;
                let accepted: Vec<Vec<u32>> = order.iter().map(|&i| word[i].clone()).collect();
                if !posets.iter().any(|p| p.allows(&accepted)) {
                    let relaxed = relax(fw, &accepted, limits, bounds);
                    // No precedence: it allows every order, nothing is left.
                    let unordered = relaxed.precedence.is_empty();
                    posets.push(relaxed);
                    if unordered {
                        return posets;
                    }
                }
            }
            order.pop();
        } else {
            stack.push((now, after, 0, false));
        }
    }
    posets
}

/// What the search of a word's linear extensions found.
enum Extensions {
    AllAccepted,
    /// A rejected order of the word's positions.
    Rejected(Vec<usize>),
    GaveUp,
}

/// The R-poset of an accepted word: the precedences its rejected
/// reorderings force, and the exclusions.
fn relax(fw: &FiniteWords, word: &[Vec<u32>], limits: &Limits, bounds: &mut Vec<Bound>) -> RPoset {
    let k = word.len();
    let mut before = vec![0u64; k];
    loop {
        match rejected_extension(fw, word, &before, limits.search) {
            Extensions::AllAccepted => break,
            Extensions::Rejected(order) => {
                // Every pair added keeps the word's own order, so the word
                // stays an extension and the loop ends.
                match order.windows(2).find(|w| w[0] > w[1]) {
                    Some(pair) => before[pair[0]] |= 1 << pair[1],
                    None => break,
                }
            }
            Extensions::GaveUp => {
                bounds.push(Bound::Search(limits.search));
                for (j, b) in before.iter_mut().enumerate() {
                    *b = (1u64 << j) - 1;
                }
                break;
            }
        }
    }
    let ancestors = closure(&before);
    // Exclusive: the two labels cannot hold together anywhere a run may be
    // (precedence is start-start, so ordered pairs may overlap too).
    let mut exclusion = Vec::new();
    for b in 0..k {
        for a in 0..b {
            let mut merged: Vec<u32> = word[a].iter().chain(&word[b]).copied().collect();
            merged.sort_unstable();
            merged.dedup();
            if !fw.possible(&merged) {
                exclusion.push((a, b));
            }
        }
    }
    let precedence = reduction(&ancestors)
        .iter()
        .enumerate()
        .flat_map(|(later, &earlier)| bits(earlier).map(move |e| (e, later)))
        .collect();
    RPoset { subtasks: word.to_vec(), precedence, exclusion }.canonical()
}

/// Searches the orders of `word`'s positions that keep `before` (bit `i`
/// of `before[j]`: `i` comes before `j`) for one the automaton rejects.
/// A search node is the set of positions placed with the states reached;
/// nodes met twice are searched once.
fn rejected_extension(fw: &FiniteWords, word: &[Vec<u32>], before: &[u64], budget: usize) -> Extensions {
    let k = word.len();
    let full = if k == 64 { u64::MAX } else { (1u64 << k) - 1 };
    let complete = |order: &mut Vec<usize>, placed: u64| {
        order.extend((0..k).filter(|&i| placed & (1 << i) == 0));
    };
    let mut seen: HashSet<(u64, Vec<usize>)> = HashSet::default();
    // (placed, states, next position to try); `order` is the path's order.
    let mut stack: Vec<(u64, Vec<usize>, usize)> = vec![(0, fw.initial(), 0)];
    let mut order: Vec<usize> = Vec::new();
    let mut nodes = 0usize;
    while let Some((placed, states, next)) = stack.last_mut() {
        let (placed, start) = (*placed, *next);
        let Some(x) = (start..k).find(|&x| placed & (1 << x) == 0 && before[x] & !placed == 0) else {
            stack.pop();
            order.pop();
            continue;
        };
        *next = x + 1;
        nodes += 1;
        if nodes > budget {
            return Extensions::GaveUp;
        }
        let after = fw.step(states, &word[x]);
        let now = placed | (1 << x);
        order.push(x);
        if after.is_empty() || (now == full && !fw.any_final(&after)) {
            complete(&mut order, now);
            return Extensions::Rejected(order);
        }
        if now != full && seen.insert((now, after.clone())) {
            stack.push((now, after, 0));
        } else {
            order.pop();
        }
    }
    Extensions::AllAccepted
}

/// For each position, all positions that must come before it.
fn closure(before: &[u64]) -> Vec<u64> {
    let mut ancestors = before.to_vec();
    loop {
        let mut changed = false;
        for j in 0..ancestors.len() {
            let widened = bits(ancestors[j]).fold(ancestors[j], |acc, i| acc | ancestors[i]);
            if widened != ancestors[j] {
                ancestors[j] = widened;
                changed = true;
            }
        }
        if !changed {
            return ancestors;
        }
    }
}

/// The transitive reduction of a closed order.
fn reduction(ancestors: &[u64]) -> Vec<u64> {
    ancestors
        .iter()
        .map(|&a| {
            let implied = bits(a).fold(0u64, |acc, i| acc | ancestors[i]);
            a & !implied
        })
        .collect()
}

fn bits(set: u64) -> impl Iterator<Item = usize> {
    (0..64).filter(move |i| set & (1u64 << i) != 0)
}

/// Every combination of one R-poset from each side.
fn product(left: &[RPoset], right: &[RPoset]) -> Vec<RPoset> {
    let mut out = Vec::new();
    for l in left {
        for r in right {
            let offset = l.subtasks.len();
            let shift = |pairs: &[(usize, usize)]| {
                pairs.iter().map(|&(a, b)| (a + offset, b + offset)).collect::<Vec<_>>()
            };
            out.push(
                RPoset {
                    subtasks: l.subtasks.iter().chain(&r.subtasks).cloned().collect(),
                    precedence: l.precedence.iter().copied().chain(shift(&r.precedence)).collect(),
                    exclusion: l.exclusion.iter().copied().chain(shift(&r.exclusion)).collect(),
                }
                .canonical(),
            );
        }
    }
    out
}

/// Best first: fewest subtasks, then fewest orders, then fewest exclusions;
/// ties in a fixed order, so the result never depends on hashing.
fn rank(posets: &mut Vec<RPoset>) {
    posets.sort_by(|a, b| {
        let size = |p: &RPoset| (p.subtasks.len(), p.precedence.len(), p.exclusion.len());
        size(a).cmp(&size(b)).then_with(|| {
            (&a.subtasks, &a.precedence, &a.exclusion).cmp(&(&b.subtasks, &b.precedence, &b.exclusion))
        })
    });
    posets.dedup();
}

impl RPoset {
    /// Subtasks sorted by their letters (stable), relations renumbered.
    fn canonical(self) -> RPoset {
        let mut order: Vec<usize> = (0..self.subtasks.len()).collect();
        order.sort_by(|&a, &b| self.subtasks[a].cmp(&self.subtasks[b]));
        let mut new_index = vec![0; order.len()];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new;
        }
        let renumber = |pairs: &[(usize, usize)], symmetric: bool| {
            let mut out: Vec<(usize, usize)> = pairs
                .iter()
                .map(|&(a, b)| {
                    let (a, b) = (new_index[a], new_index[b]);
                    if symmetric { (a.min(b), a.max(b)) } else { (a, b) }
                })
                .collect();
            out.sort_unstable();
            out.dedup();
            out
        };
        RPoset {
            precedence: renumber(&self.precedence, false),
            exclusion: renumber(&self.exclusion, true),
            subtasks: order.iter().map(|&i| self.subtasks[i].clone()).collect(),
        }
    }

    /// For each subtask, the bit set of subtasks that must start before it.
    pub fn ancestors(&self) -> Vec<u64> {
        let mut before = vec![0u64; self.subtasks.len()];
        for &(earlier, later) in &self.precedence {
            before[later] |= 1 << earlier;
        }
        closure(&before)
    }

    /// Which position of `word` each subtask takes, matching equal letters
    /// in order; `None` unless the word does exactly these subtasks.
    pub fn positions(&self, word: &[Vec<u32>]) -> Option<Vec<usize>> {
        if word.len() != self.subtasks.len() {
            return None;
        }
        let mut used = vec![false; word.len()];
        self.subtasks
            .iter()
            .map(|letter| {
                let at = (0..word.len()).find(|&i| !used[i] && word[i] == *letter)?;
                used[at] = true;
                Some(at)
            })
            .collect()
    }

    /// Whether `word` (one subtask a letter) does these subtasks in an
    /// order that keeps every precedence.
    pub fn allows(&self, word: &[Vec<u32>]) -> bool {
        self.positions(word).is_some_and(|at| self.precedence.iter().all(|&(a, b)| at[a] < at[b]))
    }

    /// Whether every plan for `other` is one for `self` once the subtasks
    /// `self` does not have are left out: `self`'s subtasks are some of
    /// `other`'s with no order or exclusion `other` lacks, under some
    /// matching of equal subtasks (searched within [`MATCHINGS`] steps).
    /// `mine` and `theirs` are the two R-posets' [`RPoset::ancestors`].
    fn dominates(&self, mine: &[u64], other: &RPoset, theirs: &[u64]) -> bool {
        // Both are canonical (subtasks sorted): a merge walk tells whether
        // `self`'s subtasks are a sub-multiset of `other`'s.
        let mut rest = other.subtasks.iter().peekable();
        for letter in &self.subtasks {
            while rest.next_if(|l| *l < letter).is_some() {}
            if rest.next_if(|l| *l == letter).is_none() {
                return false;
            }
        }
        // For each of `self`'s subtasks, the places in `other` it may take.
        let places: Vec<Vec<usize>> = self
            .subtasks
            .iter()
            .map(|letter| (0..other.subtasks.len()).filter(|&i| other.subtasks[i] == *letter).collect())
            .collect();
        let fits = |at: &[usize]| {
            mine.iter().enumerate().all(|(j, &m)| bits(m).all(|i| theirs[at[j]] >> at[i] & 1 == 1))
                && self
                    .exclusion
                    .iter()
                    .all(|&(a, b)| other.exclusion.contains(&(at[a].min(at[b]), at[a].max(at[b]))))
        };
        fn search(
            places: &[Vec<usize>],
            at: &mut Vec<usize>,
            used: &mut [bool],
            steps: &mut usize,
            fits: &dyn Fn(&[usize]) -> bool,
        ) -> bool {
            let Some(options) = places.get(at.len()) else {
                return fits(at);
            };
            for &i in options {
                if used[i] || *steps == 0 {
                    continue;
                }
                *steps -= 1;
                used[i] = true;
                at.push(i);
                if search(places, at, used, steps, fits) {
                    return true;
                }
                at.pop();
                used[i] = false;
            }
            false
        }
        let mut steps = MATCHINGS;
        let mut used = vec![false; other.subtasks.len()];
        search(&places, &mut Vec::with_capacity(places.len()), &mut used, &mut steps, &fits)
    }
}

/// The most steps [`RPoset::dominates`] takes matching equal subtasks.
const MATCHINGS: usize = 2_000;

/// The R-posets of a whole mission: its nominal part, each rule's response
/// with the nominal part, and each pair of rules whose responses share a
/// task, with the nominal part (rules read as if their observation fired
/// at the start; the runtime recomputes when one does).
#[derive(Clone, Debug, PartialEq)]
pub struct MissionPosets {
    pub nominal: PosetSet,
    pub rules: Vec<PosetSet>,
    /// `((i, j), posets)` for rules `i < j`.
    pub pairs: Vec<((usize, usize), PosetSet)>,
}

pub fn mission_posets(
    ltl: &mut Ltl,
    mission: &crate::ltl::lower::MissionLtl,
    limits: &Limits,
) -> Result<MissionPosets, PosetError> {
    let nominal = rposets(ltl, mission.nominal, limits)?;
    let mut rules = Vec::new();
    for rule in &mission.rules {
        let with_nominal = ltl.and(mission.nominal, rule.response);
        rules.push(rposets(ltl, with_nominal, limits)?);
    }
    let responses: Vec<Vec<u32>> = mission.rules.iter().map(|r| props_of(ltl, r.response)).collect();
    let mut pairs = Vec::new();
    for j in 0..mission.rules.len() {
        for i in 0..j {
            if responses[i].iter().any(|p| responses[j].binary_search(p).is_ok()) {
                let both =
                    ltl.and_all([mission.nominal, mission.rules[i].response, mission.rules[j].response]);
                pairs.push(((i, j), rposets(ltl, both, limits)?));
            }
        }
    }
    Ok(MissionPosets { nominal, rules, pairs })
}
