//! Merging states that no word can tell apart: the coarsest direct
//! bisimulation (same outgoing labels, acceptance marks and target classes),
//! found by partition refinement. Sound for any acceptance on edges, since
//! bisimilar states have the same runs up to the classes they pass.

use std::sync::Arc;

use rustc_hash::FxHashMap as HashMap;

use super::{Edge, Label, Tgba};

/// A state's class and its outgoing edges (label id, marks, target class).
type Signature = (usize, Vec<(u32, u64, usize)>);

impl Tgba {
    /// The automaton with bisimilar states merged and repeated edges
    /// dropped; state 0 stays initial.
    pub fn reduce(self) -> Tgba {
        let n = self.states.len();
        // Labels by id, so signatures are plain numbers. Edges mostly share
        // their labels, so each shared label is hashed by value once.
        let mut label_ids: HashMap<&Label, u32> = HashMap::default();
        let mut shared: HashMap<*const Label, u32> = HashMap::default();
        let label_of: Vec<u32> = self
            .edges
            .iter()
            .map(|e| {
                *shared.entry(Arc::as_ptr(&e.label)).or_insert_with(|| {
                    let fresh = label_ids.len() as u32;
                    *label_ids.entry(&e.label).or_insert(fresh)
                })
            })
            .collect();
        // Each id's place in the order of the labels themselves, so edges
        // come out sorted by label as before, comparing numbers.
        let mut by_value: Vec<(&Label, u32)> = label_ids.iter().map(|(l, &id)| (*l, id)).collect();
        by_value.sort_unstable();
        let mut rank = vec![0u32; by_value.len()];
        for (place, &(_, id)) in by_value.iter().enumerate() {
            rank[id as usize] = place as u32;
        }
        let mut by_source_ids: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (i, edge) in self.edges.iter().enumerate() {
            by_source_ids[edge.from].push(i);
        }
        // In (label, marks) order, so a signature comes out sorted but for
        // runs of edges that differ only in their target, usually none.
        for edges in &mut by_source_ids {
            edges.sort_unstable_by_key(|&i| (label_of[i], self.edges[i].acceptance));
        }
        let mut class = vec![0usize; n];
        let mut classes = 1;
        let mut signature: Signature = (0, Vec::new());
        loop {
            // A state's signature: its class and its edges in class terms.
            // Looked up by reference, so only a new class's is kept.
            let mut ids: HashMap<Signature, usize> = HashMap::default();
            let mut next = vec![0usize; n];
            for state in 0..n {
                signature.0 = class[state];
                signature.1.clear();
                signature.1.extend(
                    by_source_ids[state]
                        .iter()
                        .map(|&i| (label_of[i], self.edges[i].acceptance, class[self.edges[i].to])),
                );
                if !signature.1.is_sorted() {
                    signature.1.sort_unstable();
                }
                signature.1.dedup();
                next[state] = match ids.get(&signature) {
                    Some(&id) => id,
                    None => {
                        let fresh = ids.len();
                        ids.insert(signature.clone(), fresh);
                        fresh
                    }
                };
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
        let mut edges: Vec<Edge> = Vec::new();
        for &rep in &representatives {
            let mut out: Vec<(u32, usize, u64, usize)> = by_source_ids[rep]
                .iter()
                .map(|&i| (rank[label_of[i] as usize], new(self.edges[i].to), self.edges[i].acceptance, i))
                .collect();
            out.sort_unstable();
            out.dedup_by_key(|&mut (label, to, acceptance, _)| (label, to, acceptance));
            edges.extend(out.into_iter().map(|(_, to, acceptance, i)| Edge {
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
