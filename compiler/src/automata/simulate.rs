//! Reduction by direct simulation. State `r` simulates `q` when every edge
//! of `q` is matched by an edge of `r` whose label is implied by `q`'s,
//! whose acceptance marks include `q`'s, and whose target simulates `q`'s
//! target. Then `r` accepts every word `q` accepts with no fewer marks met,
//! so states that simulate each other are merged, and an edge is dropped
//! when a sibling edge with a weaker label and more marks leads to a state
//! simulating its target (the "little brother" rule). Both keep the
//! language, for generalised and state-based acceptance alike.

use super::{Edge, Tgba};

/// The simulation is computed only when its cost estimate (state pairs
/// times edge pairs per round) is below this; larger automata are left
/// as they are.
const WORK_LIMIT: usize = 40_000_000;

impl Tgba {
    /// The automaton reduced by direct simulation; state 0 stays initial.
    pub fn simulate(self) -> Tgba {
        let n = self.states.len();
        let degree = self.edges.len() / n.max(1) + 1;
        if n.saturating_mul(n).saturating_mul(degree * degree) > WORK_LIMIT {
            return self;
        }
        let by_source = self.outgoing();
        // sim[q * n + r]: r simulates q.
        let mut sim = vec![true; n * n];
        let matched = |sim: &[bool], q: usize, r: usize| {
            by_source[q].iter().all(|e| {
                by_source[r].iter().any(|f| {
                    e.acceptance & !f.acceptance == 0 && sim[e.to * n + f.to] && e.label.implies(&f.label)
                })
            })
        };
        loop {
            let mut changed = false;
            for q in 0..n {
                for r in 0..n {
                    if q != r && sim[q * n + r] && !matched(&sim, q, r) {
                        sim[q * n + r] = false;
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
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
                for r in 0..n {
                    if class[r] == usize::MAX && sim[q * n + r] && sim[r * n + q] {
                        class[r] = c;
                    }
                }
            }
            let rep = representatives[class[q]];
            for e in &by_source[rep] {
                let to = e.to;
                if !seen[to] {
                    seen[to] = true;
                    queue.push(to);
                }
            }
        }
        // Only classes reached from the initial one through kept edges.
        let mut edges = Vec::new();
        for (c, &rep) in representatives.iter().enumerate() {
            let out = &by_source[rep];
            for (k, edge) in out.iter().enumerate() {
                let dominated = out.iter().enumerate().any(|(j, other)| {
                    if j == k || edge.acceptance & !other.acceptance != 0 || !sim[edge.to * n + other.to] {
                        return false;
                    }
                    if !edge.label.implies(&other.label) {
                        return false;
                    }
                    // Of two edges dominating each other, keep the first.
                    let mutual = other.acceptance & !edge.acceptance == 0
                        && sim[other.to * n + edge.to]
                        && other.label.implies(&edge.label);
                    !mutual || j < k
                });
                if !dominated && class[edge.to] != usize::MAX {
                    edges.push(Edge {
                        from: c,
                        label: edge.label.clone(),
                        to: class[edge.to],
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
