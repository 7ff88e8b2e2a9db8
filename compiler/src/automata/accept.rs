//! Whether an automaton accepts a lasso word: the product with the word,
//! then a search for a reachable strongly connected component whose inner
//! edges meet every acceptance set.

use super::Tgba;
use crate::ltl::eval::Lasso;

impl Tgba {
    pub fn accepts(&self, word: &Lasso) -> bool {
        let positions = word.prefix.len() + word.cycle.len();
        let letter = |i: usize| {
            if i < word.prefix.len() { &word.prefix[i] } else { &word.cycle[i - word.prefix.len()] }
        };
        let next = |i: usize| if i + 1 < positions { i + 1 } else { word.prefix.len() };
        let id = |state: usize, i: usize| state * positions + i;
        let nodes = self.states.len() * positions;
        // Product edges (from, to, acceptance), from the initial node.
        let mut out: Vec<Vec<(usize, u64)>> = vec![Vec::new(); nodes];
        let mut seen = vec![false; nodes];
        let by_source = self.outgoing();
        let mut stack = vec![id(0, 0)];
        seen[id(0, 0)] = true;
        while let Some(node) = stack.pop() {
            let (state, i) = (node / positions, node % positions);
            for edge in by_source[state].iter().filter(|e| e.label.holds(letter(i))) {
                let target = id(edge.to, next(i));
                out[node].push((target, edge.acceptance));
                if !seen[target] {
                    seen[target] = true;
                    stack.push(target);
                }
            }
        }
        let components = tarjan(&out, &seen);
        let all = self.all_sets();
        let mut marks = vec![0u64; components.count];
        let mut has_cycle = vec![false; components.count];
        for (node, edges) in out.iter().enumerate() {
            for &(target, acceptance) in edges {
                let c = components.of[node];
                if c != usize::MAX && c == components.of[target] {
                    marks[c] |= acceptance;
                    has_cycle[c] = true;
                }
            }
        }
        (0..components.count).any(|c| has_cycle[c] && marks[c] & all == all)
    }
}

pub(super) struct Components {
    pub(super) of: Vec<usize>,
    pub(super) count: usize,
}

/// Strongly connected components of the nodes marked `live`, iteratively.
pub(super) fn tarjan(out: &[Vec<(usize, u64)>], live: &[bool]) -> Components {
    let n = out.len();
    let mut index = vec![usize::MAX; n];
    let mut low = vec![0; n];
    let mut on_stack = vec![false; n];
    let mut stack = Vec::new();
    let mut of = vec![usize::MAX; n];
    let mut count = 0;
    let mut counter = 0;
    for root in 0..n {
        if !live[root] || index[root] != usize::MAX {
            continue;
        }
        let mut call: Vec<(usize, usize)> = vec![(root, 0)];
        index[root] = counter;
        low[root] = counter;
        counter += 1;
        stack.push(root);
        on_stack[root] = true;
        while let Some(&mut (node, ref mut child)) = call.last_mut() {
            if let Some(&(next, _)) = out[node].get(*child) {
                *child += 1;
                if index[next] == usize::MAX {
                    index[next] = counter;
                    low[next] = counter;
                    counter += 1;
                    stack.push(next);
                    on_stack[next] = true;
                    call.push((next, 0));
                } else if on_stack[next] {
                    low[node] = low[node].min(index[next]);
                }
                continue;
            }
            call.pop();
            if let Some(&(parent, _)) = call.last() {
                low[parent] = low[parent].min(low[node]);
            }
            if low[node] == index[node] {
                while let Some(member) = stack.pop() {
                    on_stack[member] = false;
                    of[member] = count;
                    if member == node {
                        break;
                    }
                }
                count += 1;
            }
        }
    }
    Components { of, count }
}

/// The strongly connected components of an automaton's states, and which
/// of them are accepting: some cycle inside meets every acceptance set.
pub(super) struct SccInfo {
    pub(super) of: Vec<usize>,
    pub(super) accepting: Vec<bool>,
}

impl Tgba {
    pub(super) fn sccs(&self) -> SccInfo {
        self.sccs_over(|_| true)
    }

    /// Components and their acceptance over the edges `keep` accepts.
    pub(super) fn sccs_over(&self, keep: impl Fn(&super::Edge) -> bool) -> SccInfo {
        let n = self.states.len();
        let mut out: Vec<Vec<(usize, u64)>> = vec![Vec::new(); n];
        for edge in self.edges.iter().filter(|e| keep(e)) {
            out[edge.from].push((edge.to, edge.acceptance));
        }
        let components = tarjan(&out, &vec![true; n]);
        let all = self.all_sets();
        let mut marks = vec![0u64; components.count];
        let mut cyclic = vec![false; components.count];
        for (from, edges) in out.iter().enumerate() {
            for &(to, acceptance) in edges {
                let c = components.of[from];
                if c == components.of[to] {
                    marks[c] |= acceptance;
                    cyclic[c] = true;
                }
            }
        }
        let accepting = (0..components.count).map(|c| cyclic[c] && marks[c] & all == all).collect();
        SccInfo { of: components.of, accepting }
    }

    /// The automaton without states from which no accepting cycle can be
    /// reached (their words are all rejected); state 0 stays, perhaps with
    /// no edges.
    pub fn trim(self) -> Tgba {
        let info = self.sccs();
        let seeds: Vec<bool> = (0..self.states.len()).map(|s| info.accepting[info.of[s]]).collect();
        let useful = backward_closure(seeds, self.edges.iter().map(|e| (e.from, e.to)));
        if useful.iter().all(|&u| u) {
            return self;
        }
        let kept = Tgba {
            states: self.states,
            edges: self.edges.into_iter().filter(|e| useful[e.from] && useful[e.to]).collect(),
            acceptance_sets: self.acceptance_sets,
            props: self.props,
        };
        kept.reachable()
    }
}

/// `seeds` and every state with an edge (`from`, `to`) into the set.
pub(super) fn backward_closure(mut set: Vec<bool>, edges: impl Iterator<Item = (usize, usize)>) -> Vec<bool> {
    let mut into: Vec<Vec<usize>> = vec![Vec::new(); set.len()];
    for (from, to) in edges {
        into[to].push(from);
    }
    let mut stack: Vec<usize> = (0..set.len()).filter(|&s| set[s]).collect();
    while let Some(state) = stack.pop() {
        for &from in &into[state] {
            if !set[from] {
                set[from] = true;
                stack.push(from);
            }
        }
    }
    set
}
