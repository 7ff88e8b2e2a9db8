//! Automata as text: HOA v1 (read by Spot, Owl and others) and DOT.

use super::degeneralize::Buchi;
use super::{Label, Tgba};

fn hoa_label(label: &Label) -> String {
    if label.positive.is_empty() && label.negative.is_empty() {
        return "t".into();
    }
    let mut literals: Vec<(u32, bool)> =
        label.positive.iter().map(|p| (*p, true)).chain(label.negative.iter().map(|p| (*p, false))).collect();
    literals.sort_unstable();
    literals
        .iter()
        .map(|(p, pos)| format!("{}{p}", if *pos { "" } else { "!" }))
        .collect::<Vec<_>>()
        .join("&")
}

fn marks(acceptance: u64, sets: usize) -> String {
    let list: Vec<String> = (0..sets).filter(|i| acceptance >> i & 1 == 1).map(|i| i.to_string()).collect();
    if list.is_empty() { String::new() } else { format!(" {{{}}}", list.join(" ")) }
}

/// A HOA string's contents: `"` and `\` escaped, line breaks as spaces
/// (HOA strings may not span lines in the tools that read them).
fn hoa_escape(text: &str) -> String {
    text.replace('\\', "\\\\").replace('"', "\\\"").replace(['\n', '\r'], " ")
}

fn header(out: &mut String, tgba: &Tgba, name: &str) {
    out.push_str("HOA: v1\n");
    out.push_str(&format!("name: \"{}\"\n", hoa_escape(name)));
    out.push_str(&format!("States: {}\nStart: 0\n", tgba.states.len()));
    out.push_str(&format!("AP: {}", tgba.props.len()));
    for p in &tgba.props {
        out.push_str(&format!(" \"{}\"", hoa_escape(p)));
    }
    out.push('\n');
}

impl Tgba {
    /// HOA with transition-based generalised Büchi acceptance.
    pub fn to_hoa(&self, name: &str) -> String {
        let mut out = String::new();
        header(&mut out, self, name);
        let n = self.acceptance_sets;
        if n == 0 {
            out.push_str("acc-name: all\nAcceptance: 0 t\n");
        } else {
            let inf: Vec<String> = (0..n).map(|i| format!("Inf({i})")).collect();
            out.push_str(&format!("acc-name: generalized-Buchi {n}\nAcceptance: {n} {}\n", inf.join("&")));
        }
        out.push_str("properties: trans-labels explicit-labels trans-acc\n--BODY--\n");
        for state in 0..self.states.len() {
            out.push_str(&format!("State: {state}\n"));
            for edge in self.edges.iter().filter(|e| e.from == state) {
                out.push_str(&format!(
                    "[{}] {}{}\n",
                    hoa_label(&edge.label),
                    edge.to,
                    marks(edge.acceptance, n)
                ));
            }
        }
        out.push_str("--END--\n");
        out
    }

    /// DOT, states named by the obligation they stand for.
    pub fn to_dot(&self, state_names: &[String]) -> String {
        self.dot(state_names, None)
    }

    fn dot(&self, state_names: &[String], accepting: Option<&[bool]>) -> String {
        let mut out = String::from("digraph automaton {\n  rankdir=LR;\n  node [shape=circle];\n");
        out.push_str("  init [shape=point];\n  init -> 0;\n");
        for (i, name) in state_names.iter().enumerate() {
            let shape = if accepting.is_some_and(|a| a[i]) { ", shape=doublecircle" } else { "" };
            out.push_str(&format!("  {i} [label=\"{i}\", tooltip=\"{}\"{shape}];\n", dot_escape(name)));
        }
        for edge in &self.edges {
            let label = dot_escape(&self.label_text(&edge.label));
            // State-based acceptance is drawn on the states, not the edges.
            let acc = if accepting.is_some() {
                String::new()
            } else {
                marks(edge.acceptance, self.acceptance_sets)
            };
            out.push_str(&format!("  {} -> {} [label=\"{label}{acc}\"];\n", edge.from, edge.to));
        }
        out.push_str("}\n");
        out
    }

    /// A label with proposition names: `fire & !ext`, or `true`.
    pub fn label_text(&self, label: &Label) -> String {
        let mut parts: Vec<String> = label.positive.iter().map(|p| self.props[*p as usize].clone()).collect();
        parts.extend(label.negative.iter().map(|p| format!("!{}", self.props[*p as usize])));
        if parts.is_empty() { "true".into() } else { parts.join(" & ") }
    }
}

fn dot_escape(text: &str) -> String {
    text.replace('\\', "\\\\").replace('"', "\\\"").replace('\n', "\\n")
}

impl Buchi {
    /// DOT with accepting states drawn as double circles.
    pub fn to_dot(&self, state_names: &[String]) -> String {
        self.tgba.dot(state_names, Some(&self.accepting))
    }

    /// HOA with state-based Büchi acceptance.
    pub fn to_hoa(&self, name: &str) -> String {
        let mut out = String::new();
        header(&mut out, &self.tgba, name);
        out.push_str("acc-name: Buchi\nAcceptance: 1 Inf(0)\nproperties: trans-labels explicit-labels state-acc\n--BODY--\n");
        for state in 0..self.tgba.states.len() {
            out.push_str(&format!("State: {state}{}\n", if self.accepting[state] { " {0}" } else { "" }));
            for edge in self.tgba.edges.iter().filter(|e| e.from == state) {
                out.push_str(&format!("[{}] {}\n", hoa_label(&edge.label), edge.to));
            }
        }
        out.push_str("--END--\n");
        out
    }
}
