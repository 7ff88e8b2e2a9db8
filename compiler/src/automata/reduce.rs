//! Merging states that no word can tell apart: the coarsest direct
//! bisimulation (same outgoing labels, acceptance marks and target classes),
//! found by partition refinement. Sound for any acceptance on edges, since
//! bisimilar states have the same runs up to the classes they pass.

use std::sync::Arc;

use rustc_hash::FxHashMap as HashMap;

use super::{Edge, Label, Tgba};

/// One move of a state in a signature: label id, marks, target class.
type Move = (u32, u64, usize);

impl Tgba {
    /// The automaton with bisimilar states merged and repeated edges
    /// dropped; state 0 stays initial.
    pub fn reduce(self) -> Tgba {
        let n = self.states.len();
        // Labels by id, so signatures are plain numbers. Edges mostly share
        // their labels, so each shared label is hashed by value once.
        let mut label_ids: HashMap<&Label, u32> = HashMap::default();
        let mut shared: HashMap<*const Label, u32> = HashMap::default();
        let mut label_of: Vec<u32> = self
            .edges
            .iter()
            .map(|e| {
                *shared.entry(Arc::as_ptr(&e.label)).or_insert_with(|| {
                    let fresh = label_ids.len() as u32;
                    *label_ids.entry(&e.label).or_insert(fresh)
                })
            })
            .collect();
        // Ids renumbered in the order of the labels themselves, so edges
        // come out sorted by label as before, comparing numbers (and edges
        // that came sorted need no sorting).
        let mut by_value: Vec<(&Label, u32)> = label_ids.iter().map(|(l, &id)| (*l, id)).collect();
        by_value.sort_unstable();
        let mut rank = vec![0u32; by_value.len()];
        for (place, &(_, id)) in by_value.iter().enumerate() {
            rank[id as usize] = place as u32;
        }
        for label in &mut label_of {
            *label = rank[*label as usize];
        }
        // Every state's edges as (label id, marks, target, edge), side by
        // side, in (label, marks) order, so a signature comes out sorted
        // but for runs of edges that differ only in their target.
        let offsets = self.source_offsets();
        let mut out = vec![(0u32, 0u64, 0usize, 0usize); self.edges.len()];
        let mut fill = offsets.clone();
        for (i, edge) in self.edges.iter().enumerate() {
            out[fill[edge.from]] = (label_of[i], edge.acceptance, edge.to, i);
            fill[edge.from] += 1;
        }
        for state in 0..n {
            let edges = &mut out[offsets[state]..offsets[state + 1]];
            if !edges.is_sorted() {
                edges.sort_unstable();
            }
        }
        let mut class = vec![0usize; n];
        let mut classes = 1;
        // All states' signatures (their edges in class terms), one buffer
        // reused every round; a state's is `spans[state]` of it.
        let mut signatures: Vec<Move> = Vec::with_capacity(out.len());
        let mut spans = vec![(0usize, 0usize); n];
        loop {
            signatures.clear();
            for state in 0..n {
                let start = signatures.len();
                let edges = &out[offsets[state]..offsets[state + 1]];
                signatures.extend(edges.iter().map(|&(label, marks, to, _)| (label, marks, class[to])));
                let signature = &mut signatures[start..];
                if !signature.is_sorted() {
                    signature.sort_unstable();
                }
                let mut kept = start;
                for at in start..signatures.len() {
                    if kept == start || signatures[at] != signatures[kept - 1] {
                        signatures[kept] = signatures[at];
                        kept += 1;
                    }
                }
                signatures.truncate(kept);
                spans[state] = (start, kept);
            }
            // A state's class next round: its class and signature this one.
            let mut ids: HashMap<(usize, &[Move]), usize> = HashMap::default();
            let mut next = vec![0usize; n];
            for state in 0..n {
                let (start, end) = spans[state];
                let fresh = ids.len();
                next[state] = *ids.entry((class[state], &signatures[start..end])).or_insert(fresh);
            }
            let count = ids.len();
            class = next;
            if count == classes {
                break;
            }
            classes = count;
        }
        // Renumber so that the initial state's class is 0, in first-seen
        // order of the original states (deterministic output).
        let mut order: Vec<Option<usize>> = vec![None; classes];
        let mut representatives = Vec::new();
        for state in 0..n {
            if order[class[state]].is_none() {
                order[class[state]] = Some(representatives.len());
                representatives.push(state);
            }
        }
        let new = |state: usize| order[class[state]].unwrap_or(0);
        let kept: usize = representatives.iter().map(|&rep| offsets[rep + 1] - offsets[rep]).sum();
        let mut edges: Vec<Edge> = Vec::with_capacity(kept);
        let mut sorted: Vec<(u32, usize, u64, usize)> = Vec::new();
        for &rep in &representatives {
            sorted.clear();
            sorted.extend(
                out[offsets[rep]..offsets[rep + 1]]
                    .iter()
                    .map(|&(label, marks, to, i)| (label, new(to), marks, i)),
            );
            if !sorted.is_sorted() {
                sorted.sort_unstable();
            }
            sorted.dedup_by_key(|&mut (label, to, acceptance, _)| (label, to, acceptance));
            edges.extend(sorted.iter().map(|&(_, to, acceptance, i)| Edge {
                from: new(rep),
                label: self.edges[i].label.clone(),
                to,
                acceptance,
            }));
        }
        Tgba {
            states: representatives.iter().map(|&s| self.states[s]).collect(),
            edges,
            acceptance_sets: self.acceptance_sets,
            props: self.props.clone(),
        }
    }
}
