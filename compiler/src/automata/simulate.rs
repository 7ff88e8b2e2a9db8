//! Reduction by direct simulation. State `r` simulates `q` when every edge
//! of `q` is matched by an edge of `r` whose label is implied by `q`'s,
//! whose acceptance marks include `q`'s, and whose target simulates `q`'s
//! target. Then `r` accepts every word `q` accepts with no fewer marks met,
//! so states that simulate each other are merged, and an edge is dropped
//! when a sibling edge with a weaker label and more marks leads to a state
//! simulating its target (the "little brother" rule). Both keep the
//! language, for generalised and state-based acceptance alike.
//!
//! The relation is the greatest fixed point of that rule, found by
//! refining one bit row per state (the states that may still simulate it).
//! Edges are compared through their keys, the distinct (label, marks)
//! pairs: a table lists, for each state and key, the targets of the
//! state's edges that cover the key, so matching an edge is a short scan.
//! Rows start from what keys alone allow, and a row is rechecked only
//! against its edges into rows that changed.

use std::sync::Arc;

use rustc_hash::FxHashMap as HashMap;

use super::{Edge, Label, Tgba};

/// The most work (label pairs compared, table entries, pair tests) the
/// simulation may take; past it the automaton is left as it is. At most
/// about 70 ms on the benchmark machine.
const WORK_LIMIT: usize = 20_000_000;

/// The most edges simulated. Larger automata go over the work limit
/// anyway, and finding their keys alone takes milliseconds: the paper's
/// mission formula, 608 states and 135 840 edges once degeneralised, would
/// go from 608 to 252 states but take 130 ms more.
pub(super) const MAX_EDGES: usize = 50_000;

/// The most states simulated (targets are stored in 16 bits).
const MAX_STATES: usize = 1 << 14;

/// Bit rows: bit `r` of row `q`.
struct Rows {
    words: usize,
    bits: Vec<u64>,
}

impl Rows {
    fn new(n: usize, words: usize) -> Rows {
        Rows { words, bits: vec![0; n * words] }
    }

    fn holds(&self, q: usize, r: usize) -> bool {
        self.bits[q * self.words + r / 64] >> (r % 64) & 1 == 1
    }

    fn set(&mut self, q: usize, r: usize) {
        self.bits[q * self.words + r / 64] |= 1 << (r % 64);
    }

    fn clear(&mut self, q: usize, r: usize) {
        self.bits[q * self.words + r / 64] &= !(1 << (r % 64));
    }

    fn row(&self, q: usize) -> &[u64] {
        &self.bits[q * self.words..(q + 1) * self.words]
    }
}

/// An automaton's edges as simulation compares them.
struct Keyed {
    /// State `q`'s edges are `offsets[q]..offsets[q + 1]`, in edge order.
    offsets: Vec<usize>,
    /// Each edge's key: its (label, marks) pair, by id.
    key: Vec<u32>,
    to: Vec<u16>,
    /// For each key, the keys it covers (weaker or equal label, no fewer
    /// marks): an edge with it may match an edge with any of them.
    covers: Vec<Vec<u32>>,
    /// The inverse: for each key, the keys covering it.
    covered_by: Vec<Vec<u32>>,
}

/// The keys of `tgba`'s edges, or `None` when the labels use more than 128
/// propositions or the key pairs to compare pass the work limit.
fn keyed(tgba: &Tgba, work: &mut usize) -> Option<Keyed> {
    let offsets = tgba.source_offsets();
    // Labels by id: edges mostly share their labels, so each shared label
    // is hashed by value once.
    let mut by_value: HashMap<&Label, u32> = HashMap::default();
    let mut shared: HashMap<*const Label, u32> = HashMap::default();
    let mut labels: Vec<&Label> = Vec::new();
    let label_of: Vec<u32> = tgba
        .edges
        .iter()
        .map(|edge| {
            *shared.entry(Arc::as_ptr(&edge.label)).or_insert_with(|| {
                *by_value.entry(&edge.label).or_insert_with(|| {
                    labels.push(&edge.label);
                    labels.len() as u32 - 1
                })
            })
        })
        .collect();
    // Labels as bit masks over the automaton's own propositions, and one id
    // per mask: labels listing the same literals apart are one label.
    let mut bit: HashMap<u32, u32> = HashMap::default();
    let mut mask = |props: &[u32]| -> Option<u128> {
        props.iter().try_fold(0u128, |m, &p| {
            let fresh = bit.len() as u32;
            let b = *bit.entry(p).or_insert(fresh);
            (b < 128).then(|| m | 1 << b)
        })
    };
    let mut by_mask: HashMap<(u128, u128), u32> = HashMap::default();
    let mut masks: Vec<(u128, u128)> = Vec::new();
    let mut canonical = Vec::with_capacity(labels.len());
    for label in &labels {
        let m = (mask(&label.positive)?, mask(&label.negative)?);
        canonical.push(*by_mask.entry(m).or_insert_with(|| {
            masks.push(m);
            masks.len() as u32 - 1
        }));
    }
    let mut keys: HashMap<(u32, u64), u32> = HashMap::default();
    let mut key_parts: Vec<(u32, u64)> = Vec::new();
    let mut key = vec![0u32; tgba.edges.len()];
    let mut to = vec![0u16; tgba.edges.len()];
    let mut fill = offsets.clone();
    for (edge, &label) in tgba.edges.iter().zip(&label_of) {
        let label = canonical[label as usize];
        let id = *keys.entry((label, edge.acceptance)).or_insert_with(|| {
            key_parts.push((label, edge.acceptance));
            key_parts.len() as u32 - 1
        });
        key[fill[edge.from]] = id;
        to[fill[edge.from]] = edge.to as u16;
        fill[edge.from] += 1;
    }
    let l = masks.len();
    let k = key_parts.len();
    *work += l * l + k;
    if *work > WORK_LIMIT {
        return None;
    }
    let mut keys_of_label: Vec<Vec<u32>> = vec![Vec::new(); l];
    for (id, &(label, _)) in key_parts.iter().enumerate() {
        keys_of_label[label as usize].push(id as u32);
    }
    // Labels may share their ids with many mark sets: what comparing those
    // costs counts too.
    let mut covers: Vec<Vec<u32>> = vec![Vec::new(); k];
    for (weak, &(wp, wn)) in masks.iter().enumerate() {
        for (strong, &(sp, sn)) in masks.iter().enumerate() {
            if wp & !sp != 0 || wn & !sn != 0 {
                continue;
            }
            *work += keys_of_label[weak].len() * keys_of_label[strong].len();
            if *work > WORK_LIMIT {
                return None;
            }
            for &a in &keys_of_label[weak] {
                let marks = key_parts[a as usize].1;
                for &b in &keys_of_label[strong] {
                    if key_parts[b as usize].1 & !marks == 0 {
                        covers[a as usize].push(b);
                    }
                }
            }
        }
    }
    let mut covered_by: Vec<Vec<u32>> = vec![Vec::new(); k];
    for (a, list) in covers.iter().enumerate() {
        for &b in list {
            covered_by[b as usize].push(a as u32);
        }
    }
    Some(Keyed { offsets, key, to, covers, covered_by })
}

/// The greatest direct simulation, or `None` past the work limit.
fn simulation(n: usize, keyed: &Keyed, work: &mut usize) -> Option<Rows> {
    let Keyed { offsets, key, to, covers, .. } = keyed;
    let k = covers.len();
    let words = n.div_ceil(64);
    let edges_of = |q: usize| offsets[q]..offsets[q + 1];
    // The table: for state r and key b, the targets of r's edges that
    // cover b are `targets[table[r * k + b]..table[r * k + b + 1]]`, the
    // edges with key b itself first (similar states match by them).
    let total: usize = key.iter().map(|&a| covers[a as usize].len()).sum();
    *work += total + n * k;
    if *work > WORK_LIMIT {
        return None;
    }
    let mut table = vec![0u32; n * k + 1];
    let mut targets = vec![0u16; total];
    let mut cursor = vec![0u32; k];
    let mut next = 0u32;
    for r in 0..n {
        for f in edges_of(r) {
            for &b in &covers[key[f] as usize] {
                cursor[b as usize] += 1;
            }
        }
        for b in 0..k {
            table[r * k + b] = next;
            next += std::mem::replace(&mut cursor[b], next);
        }
        for exact in [true, false] {
            for f in edges_of(r) {
                for &b in &covers[key[f] as usize] {
                    if (b == key[f]) == exact {
                        let slot = &mut cursor[b as usize];
                        targets[*slot as usize] = to[f];
                        *slot += 1;
                    }
                }
            }
        }
        cursor.fill(0);
    }
    table[n * k] = next;
    let matching =
        |r: usize, b: u32| table[r * k + b as usize] as usize..table[r * k + b as usize + 1] as usize;
    // Each state's edges as (key, target), repeats dropped.
    let edges: Vec<Vec<(u32, u16)>> = (0..n)
        .map(|q| {
            let mut list: Vec<(u32, u16)> = edges_of(q).map(|f| (key[f], to[f])).collect();
            list.sort_unstable();
            list.dedup();
            list
        })
        .collect();
    // Start from keys alone: r must have, for each of q's keys, an edge
    // covering it (`has[b]`: the states that do).
    let mut has = Rows::new(k, words);
    for r in 0..n {
        for b in 0..k as u32 {
            if !matching(r, b).is_empty() {
                has.set(b as usize, r);
            }
        }
    }
    *work += 2 * n * words;
    if *work > WORK_LIMIT {
        return None;
    }
    let mut rows = Rows { words, bits: vec![u64::MAX; n * words] };
    for (q, list) in edges.iter().enumerate() {
        let row = &mut rows.bits[q * words..(q + 1) * words];
        for &(b, _) in list {
            for (bits, allowed) in row.iter_mut().zip(has.row(b as usize)) {
                *bits &= allowed;
            }
        }
        if !n.is_multiple_of(64) {
            row[words - 1] &= (1 << (n % 64)) - 1;
        }
    }
    drop(has);
    let mut predecessors: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (q, list) in edges.iter().enumerate() {
        for &(_, t) in list {
            predecessors[t as usize].push(q);
        }
    }
    for list in &mut predecessors {
        list.dedup();
    }
    // Refine in rounds until no row changes. A round checks the rows of the
    // states with an edge into a row the last round changed, against those
    // edges only (the others match as they did). It takes the states r in
    // turn, so that the table entries of one r are read together.
    // The rows' columns too, so that a state r finds the rows it is in.
    let mut columns = Rows::new(n, words);
    for q in 0..n {
        for r in ones(rows.row(q)) {
            columns.set(r, q);
        }
    }
    let mut dirty: Vec<Vec<(u32, u16)>> = edges.clone();
    let mut active = vec![u64::MAX; words];
    let mut lost = vec![false; n];
    loop {
        *work += n * words;
        for r in 0..n {
            let column: Vec<usize> =
                ones(&columns.row(r).iter().zip(&active).map(|(c, a)| c & a).collect::<Vec<u64>>()).collect();
            for q in column {
                if q == r || q >= n {
                    continue;
                }
                let list = &mut dirty[q];
                let failed = list.iter().position(|&(b, t)| {
                    let candidates = &mut targets[matching(r, b)];
                    *work += 1;
                    match candidates.iter().position(|&u| rows.holds(t as usize, u as usize)) {
                        Some(at) => {
                            // What matched once is tried first next time.
                            candidates.swap(0, at);
                            *work += at;
                            false
                        }
                        None => {
                            *work += candidates.len();
                            true
                        }
                    }
                });
                if let Some(at) = failed {
                    rows.clear(q, r);
                    columns.clear(r, q);
                    lost[q] = true;
                    // The edge that told these states apart is likely to
                    // tell the next ones apart too.
                    list.swap(0, at);
                }
            }
            if *work > WORK_LIMIT {
                return None;
            }
        }
        active.fill(0);
        for q in (0..n).filter(|&q| lost[q]) {
            for &p in &predecessors[q] {
                active[p / 64] |= 1 << (p % 64);
            }
        }
        if active.iter().all(|&w| w == 0) {
            return Some(rows);
        }
        for p in ones(&active) {
            dirty[p] = edges[p].iter().copied().filter(|&(_, t)| lost[t as usize]).collect();
        }
        lost.fill(false);
    }
}

/// The positions of the set bits of `words`, in order.
fn ones(words: &[u64]) -> impl Iterator<Item = usize> + '_ {
    words.iter().enumerate().flat_map(|(w, &bits)| {
        let mut bits = bits;
        std::iter::from_fn(move || {
            (bits != 0).then(|| {
                let at = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                w * 64 + at
            })
        })
    })
}

impl Tgba {
    /// The automaton reduced by direct simulation; state 0 stays initial.
    pub fn simulate(self) -> Tgba {
        let n = self.states.len();
        let mut work = 0;
        if n > MAX_STATES || self.edges.len() > MAX_EDGES {
            return self;
        }
        let Some(keyed) = keyed(&self, &mut work) else {
            return self;
        };
        let Some(rows) = simulation(n, &keyed, &mut work) else {
            return self;
        };
        let simulates = |q: usize, r: usize| rows.holds(q, r);
        let Keyed { offsets, key, to, covered_by, .. } = &keyed;
        // Classes of mutual simulation, numbered from the initial state in
        // the order states are reached.
        let mut class = vec![usize::MAX; n];
        let mut representatives: Vec<usize> = Vec::new();
        let mut queue = vec![0usize];
        let mut seen = vec![false; n];
        seen[0] = true;
        let mut at = 0;
        while at < queue.len() {
            let q = queue[at];
            at += 1;
            if class[q] == usize::MAX {
                let c = representatives.len();
                representatives.push(q);
                for r in ones(rows.row(q)) {
                    if class[r] == usize::MAX && simulates(r, q) {
                        class[r] = c;
                    }
                }
            }
            let rep = representatives[class[q]];
            for &t in &to[offsets[rep]..offsets[rep + 1]] {
                if !seen[t as usize] {
                    seen[t as usize] = true;
                    queue.push(t as usize);
                }
            }
        }
        // Edges into the classes found; `reachable` then drops the classes
        // only dropped edges led to.
        let by_source = self.outgoing();
        let mut edges = Vec::new();
        let mut by_key: Vec<(u32, usize)> = Vec::new();
        for (c, &rep) in representatives.iter().enumerate() {
            let keys = &key[offsets[rep]..offsets[rep + 1]];
            let targets = &to[offsets[rep]..offsets[rep + 1]];
            by_key.clear();
            by_key.extend(keys.iter().copied().zip(0..));
            by_key.sort_unstable();
            for (k, edge) in by_source[rep].iter().enumerate() {
                let t = targets[k] as usize;
                // Dominated: a sibling covers it and leads to a state that
                // simulates its target; of two edges dominating each other
                // (one key, mutually simulating targets), the first stays.
                let dominated = covered_by[keys[k] as usize].iter().any(|&a| {
                    let from = by_key.partition_point(|&(b, _)| b < a);
                    by_key[from..].iter().take_while(|&&(b, _)| b == a).any(|&(_, j)| {
                        let u = targets[j] as usize;
                        j != k && simulates(t, u) && (a != keys[k] || !simulates(u, t) || j < k)
                    })
                });
                if !dominated && class[t] != usize::MAX {
                    edges.push(Edge {
                        from: c,
                        label: edge.label.clone(),
                        to: class[t],
                        acceptance: edge.acceptance,
                    });
                }
            }
        }
        let reduced = Tgba {
            states: representatives.iter().map(|&s| self.states[s]).collect(),
            edges,
            acceptance_sets: self.acceptance_sets,
            props: self.props.clone(),
        };
        reduced.reachable().reduce()
    }

    /// The automaton without the states the initial one cannot reach.
    pub fn reachable(&self) -> Tgba {
        let n = self.states.len();
        let by_source = self.outgoing();
        let mut new = vec![usize::MAX; n];
        let mut order = vec![0usize];
        new[0] = 0;
        let mut at = 0;
        while at < order.len() {
            let q = order[at];
            at += 1;
            for e in &by_source[q] {
                let to = e.to;
                if new[to] == usize::MAX {
                    new[to] = order.len();
                    order.push(to);
                }
            }
        }
        Tgba {
            states: order.iter().map(|&s| self.states[s]).collect(),
            edges: self
                .edges
                .iter()
                .filter(|e| new[e.from] != usize::MAX)
                .map(|e| Edge {
                    from: new[e.from],
                    label: e.label.clone(),
                    to: new[e.to],
                    acceptance: e.acceptance,
                })
                .collect(),
            acceptance_sets: self.acceptance_sets,
            props: self.props.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::ltl::Ltl;
    use crate::ltl::eval::Lasso;

    /// The greatest simulation by its definition: remove pairs until every
    /// remaining one has each edge matched.
    fn by_definition(tgba: &Tgba) -> Vec<bool> {
        let n = tgba.states.len();
        let out = tgba.outgoing();
        let mut sim = vec![true; n * n];
        loop {
            let mut changed = false;
            for q in 0..n {
                for r in 0..n {
                    let matched = out[q].iter().all(|e| {
                        out[r].iter().any(|f| {
                            e.acceptance & !f.acceptance == 0
                                && e.label.implies(&f.label)
                                && sim[e.to * n + f.to]
                        })
                    });
                    if sim[q * n + r] && !matched {
                        sim[q * n + r] = false;
                        changed = true;
                    }
                }
            }
            if !changed {
                return sim;
            }
        }
    }

    /// An automaton over three propositions from (from, to, positive,
    /// negative, marks) tuples; labels with clashing literals are left out.
    fn automaton(n: usize, edges: &[(usize, usize, u32, u32, u64)]) -> Tgba {
        let ltl = Ltl::new();
        let bits = |mask: u32| (0..3).filter(|b| mask >> b & 1 == 1).collect::<Vec<u32>>();
        let edges = edges
            .iter()
            .filter(|e| e.2 & e.3 == 0)
            .map(|&(from, to, positive, negative, acceptance)| Edge {
                from: from % n,
                label: Arc::new(Label { positive: bits(positive), negative: bits(negative) }),
                to: to % n,
                acceptance,
            })
            .collect();
        Tgba {
            states: vec![ltl.tt(); n],
            edges,
            acceptance_sets: 2,
            props: vec!["a".into(), "b".into(), "c".into()],
        }
    }

    fn agrees_with_the_definition(tgba: &Tgba) -> Result<(), TestCaseError> {
        let n = tgba.states.len();
        let mut work = 0;
        let keyed = keyed(tgba, &mut work).unwrap();
        let rows = simulation(n, &keyed, &mut work).unwrap();
        let expected = by_definition(tgba);
        for q in 0..n {
            for r in 0..n {
                prop_assert_eq!(rows.holds(q, r), expected[q * n + r], "does {} simulate {}?", r, q);
            }
        }
        Ok(())
    }

    type Edges = Vec<(usize, usize, u32, u32, u64)>;

    fn edges(most: usize, count: std::ops::Range<usize>) -> impl Strategy<Value = Edges> {
        prop::collection::vec((0..most, 0..most, 0u32..8, 0u32..8, 0u64..4), count)
    }

    fn letters() -> impl Strategy<Value = Vec<Vec<u32>>> {
        prop::collection::vec(prop::collection::vec(0u32..3, 0..3), 1..4)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]

        #[test]
        fn the_refined_relation_is_the_greatest_simulation(n in 1usize..8, edges in edges(8, 0..24)) {
            agrees_with_the_definition(&automaton(n, &edges))?;
        }

        #[test]
        fn simulation_keeps_the_language(
            n in 1usize..8,
            edges in edges(8, 0..24),
            words in prop::collection::vec((letters(), letters()), 8),
        ) {
            let tgba = automaton(n, &edges);
            let reduced = tgba.clone().simulate();
            prop_assert!(reduced.states.len() <= n);
            for (prefix, cycle) in words {
                let word = Lasso { prefix, cycle };
                prop_assert_eq!(reduced.accepts(&word), tgba.accepts(&word), "on {:?}", word);
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(40))]

        /// Rows of more than one word.
        #[test]
        fn the_relation_holds_past_one_word_of_states(n in 60usize..140, edges in edges(140, 100..400)) {
            agrees_with_the_definition(&automaton(n, &edges))?;
        }
    }
}
