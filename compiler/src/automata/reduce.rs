//! Merging states that no word can tell apart: the coarsest direct
//! bisimulation (same outgoing labels, acceptance marks and target classes),
//! found by partition refinement. Sound for any acceptance on edges, since
//! bisimilar states have the same runs up to the classes they pass.

use rustc_hash::FxHashMap as HashMap;

use super::{Edge, Label, Tgba};

/// A state's class and its outgoing edges (label id, marks, target class).
type Signature = (usize, Vec<(u32, u64, usize)>);

impl Tgba {
    /// The automaton with bisimilar states merged and repeated edges
    /// dropped; state 0 stays initial.
    pub fn reduce(&self) -> Tgba {
        let n = self.states.len();
        let mut by_source: Vec<Vec<&Edge>> = vec![Vec::new(); n];
        for edge in &self.edges {
            by_source[edge.from].push(edge);
        }
        // Labels by id, so signatures are plain numbers.
        let mut label_ids: HashMap<&Label, u32> = HashMap::default();
        let label_of: Vec<u32> = self
            .edges
            .iter()
            .map(|e| {
                let fresh = label_ids.len() as u32;
                *label_ids.entry(&e.label).or_insert(fresh)
            })
            .collect();
        let mut by_source_ids: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (i, edge) in self.edges.iter().enumerate() {
            by_source_ids[edge.from].push(i);
        }
        let mut class = vec![0usize; n];
        let mut classes = 1;
        loop {
            // A state's signature: its class and its edges in class terms.
            let mut ids: HashMap<Signature, usize> = HashMap::default();
            let mut next = vec![0usize; n];
            for state in 0..n {
                let mut signature: Vec<(u32, u64, usize)> = by_source_ids[state]
                    .iter()
                    .map(|&i| (label_of[i], self.edges[i].acceptance, class[self.edges[i].to]))
                    .collect();
                signature.sort();
                signature.dedup();
                let fresh = ids.len();
                next[state] = *ids.entry((class[state], signature)).or_insert(fresh);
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
            let mut out: Vec<Edge> = by_source[rep]
                .iter()
                .map(|e| Edge {
                    from: new(rep),
                    label: e.label.clone(),
                    to: new(e.to),
                    acceptance: e.acceptance,
                })
                .collect();
            out.sort_by(|a, b| (&a.label, a.to, a.acceptance).cmp(&(&b.label, b.to, b.acceptance)));
            out.dedup();
            edges.extend(out);
        }
        Tgba {
            states: representatives.iter().map(|&s| self.states[s]).collect(),
            edges,
            acceptance_sets: self.acceptance_sets,
            props: self.props.clone(),
        }
    }
}
