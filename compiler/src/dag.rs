//! The task DAG the scheduler works from: one node per task type, with
//! labelled precedence, exclusion and together edges taken from the best
//! R-poset of each part of the mission, and priority edges from
//! `prioritize`. A task an R-poset does twice gets a second node
//! (`report#2`); a step of "some other task" is a placeholder node. Edges
//! of one part never form a cycle; edges of different rules are
//! conditional on those rules and may order the same pair both ways (then
//! the rules' pair asks for them together). A new instance of a task type (event kind II) is a copy
//! of its type's node with the type's edges. Exported as JSON, DOT and
//! Mermaid.

use std::collections::BTreeMap;
use std::fmt::Write;

use petgraph::graph::{DiGraph, NodeIndex};
use petgraph::visit::EdgeRef;
use serde::Serialize;

use crate::ltl::Ltl;
use crate::model::{Condition, Model, TaskClass};
use crate::poset::{MissionPosets, RPoset};

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskNode {
    /// The task type (its proposition).
    pub task: String,
    /// Set on instances: what the instance is for (a feature id, say).
    pub instance: Option<String>,
    /// Whether the nominal goals need it.
    pub nominal: bool,
    /// The rules (0-based) whose response needs it beyond the nominal goals.
    pub rules: Vec<usize>,
    /// Under `always eventually`: done again each round.
    pub recurring: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RelationKind {
    /// The target may only start after the source has started.
    Precedence,
    /// Never at the same time (stored once, source before target).
    Exclusion,
    /// Done at one instant.
    Together,
    /// Instances of the source meeting its condition are served before
    /// instances of the target meeting its.
    Priority,
}

/// Why an edge is there.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case", tag = "part", content = "index")]
pub enum Origin {
    Nominal,
    Rule(usize),
    Rules(usize, usize),
    Priority(usize),
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Relation {
    pub kind: RelationKind,
    pub origins: Vec<Origin>,
    /// For priorities: the conditions, as written.
    pub condition: Option<String>,
}

#[derive(Clone, Debug, Default)]
pub struct TaskDag {
    pub graph: DiGraph<TaskNode, Relation>,
    /// Task type nodes by name (instances are not listed).
    pub types: BTreeMap<String, NodeIndex>,
    /// The second, third, ... time an R-poset does a task: nodes of their
    /// own (`report#2`), so an order between them is no cycle.
    repeats: BTreeMap<(String, usize), NodeIndex>,
}

/// The node of a subtask that is a step of some other task (only `X` asks
/// for one): a placeholder, so the orders it takes part in are kept.
pub const OTHER_TASK: &str = "(another task)";

impl TaskDag {
    /// The DAG of a mission from its R-posets.
    pub fn build(model: &Model, ltl: &Ltl, posets: &MissionPosets) -> TaskDag {
        let mut dag = TaskDag::default();
        let names = ltl.prop_names();
        if let Some(best) = posets.nominal.posets.first() {
            dag.add_poset(names, best, Origin::Nominal);
        }
        for &p in &posets.nominal.recurring {
            if let Some(&node) = dag.types.get(&names[p as usize]) {
                dag.graph[node].recurring = true;
            }
        }
        let nominal_props: Vec<u32> =
            posets.nominal.posets.first().map(|p| p.subtasks.concat()).unwrap_or_default();
        for (index, set) in posets.rules.iter().enumerate() {
            let Some(best) = set.posets.first() else { continue };
            dag.add_poset(names, best, Origin::Rule(index));
            // The rule needs what its R-poset does beyond the nominal one.
            for p in best.subtasks.concat() {
                if nominal_props.contains(&p) && !posets.nominal.posets.is_empty() {
                    continue;
                }
                if let Some(&node) = dag.types.get(&names[p as usize]) {
                    let rules = &mut dag.graph[node].rules;
                    if !rules.contains(&index) {
                        rules.push(index);
                    }
                }
            }
        }
        for ((i, j), set) in &posets.pairs {
            if let Some(best) = set.posets.first() {
                dag.add_poset(names, best, Origin::Rules(*i, *j));
            }
        }
        if let Some(declared) = &model.mission {
            for (index, priority) in declared.priorities.iter().enumerate() {
                let name = |class: &TaskClass| model.tasks[class.task.0 as usize].name.clone();
                let (high, low) = (dag.node(&name(&priority.high)), dag.node(&name(&priority.low)));
                let condition = format!(
                    "{} over {}",
                    class_text(model, &priority.high),
                    class_text(model, &priority.low)
                );
                dag.relate(high, low, RelationKind::Priority, Origin::Priority(index), Some(condition));
            }
        }
        dag
    }

    fn node(&mut self, task: &str) -> NodeIndex {
        if let Some(&node) = self.types.get(task) {
            return node;
        }
        let node = self.graph.add_node(TaskNode {
            task: task.to_string(),
            instance: None,
            nominal: false,
            rules: Vec::new(),
            recurring: false,
        });
        self.types.insert(task.to_string(), node);
        node
    }

    /// Adds an edge, or the origin to the same edge already there; nothing
    /// when the edge is there already from a part that `origin` includes
    /// (a rule's R-posets include the nominal goals').
    fn relate(
        &mut self,
        from: NodeIndex,
        to: NodeIndex,
        kind: RelationKind,
        origin: Origin,
        condition: Option<String>,
    ) {
        let (from, to) = if matches!(kind, RelationKind::Exclusion | RelationKind::Together) && to < from {
            (to, from)
        } else {
            (from, to)
        };
        let existing = self
            .graph
            .edges_connecting(from, to)
            .find(|e| e.weight().kind == kind && e.weight().condition == condition)
            .map(|e| e.id());
        match existing {
            Some(edge) => {
                let origins = &mut self.graph[edge].origins;
                let included = |o: &Origin| match (&origin, o) {
                    (Origin::Rule(_), Origin::Nominal) => true,
                    (Origin::Rules(i, j), Origin::Nominal | Origin::Rule(_)) => {
                        *o == Origin::Nominal || *o == Origin::Rule(*i) || *o == Origin::Rule(*j)
                    }
                    _ => false,
                };
                if !origins.contains(&origin) && !origins.iter().any(included) {
                    origins.push(origin);
                }
            }
            None => {
                self.graph.add_edge(from, to, Relation { kind, origins: vec![origin], condition });
            }
        }
    }

    /// The node of the `k`-th subtask doing `task` in one R-poset.
    fn occurrence(&mut self, task: &str, k: usize) -> NodeIndex {
        if k == 1 {
            return self.node(task);
        }
        if let Some(&node) = self.repeats.get(&(task.to_string(), k)) {
            return node;
        }
        let node = self.graph.add_node(TaskNode {
            task: task.to_string(),
            instance: Some(format!("#{k}")),
            nominal: false,
            rules: Vec::new(),
            recurring: false,
        });
        self.repeats.insert((task.to_string(), k), node);
        node
    }

    fn add_poset(&mut self, names: &[String], poset: &RPoset, origin: Origin) {
        let mut nodes: Vec<Vec<NodeIndex>> = Vec::new();
        for (i, letter) in poset.subtasks.iter().enumerate() {
            let earlier = &poset.subtasks[..i];
            if letter.is_empty() {
                let k = earlier.iter().filter(|l| l.is_empty()).count() + 1;
                nodes.push(vec![self.occurrence(OTHER_TASK, k)]);
                continue;
            }
            let mut here = Vec::new();
            for &p in letter {
                let k = earlier.iter().filter(|l| l.contains(&p)).count() + 1;
                here.push(self.occurrence(&names[p as usize], k));
            }
            nodes.push(here);
        }
        for letter in &nodes {
            for &node in letter {
                if origin == Origin::Nominal {
                    self.graph[node].nominal = true;
                }
            }
            for (i, &a) in letter.iter().enumerate() {
                for &b in &letter[i + 1..] {
                    self.relate(a, b, RelationKind::Together, origin.clone(), None);
                }
            }
        }
        let pairs = |pairs: &[(usize, usize)]| -> Vec<(NodeIndex, NodeIndex)> {
            let mut out = Vec::new();
            for &(a, b) in pairs {
                for &x in &nodes[a] {
                    out.extend(nodes[b].iter().filter(|&&y| y != x).map(|&y| (x, y)));
                }
            }
            out
        };
        for (a, b) in pairs(&poset.precedence) {
            self.relate(a, b, RelationKind::Precedence, origin.clone(), None);
        }
        for (a, b) in pairs(&poset.exclusion) {
            self.relate(a, b, RelationKind::Exclusion, origin.clone(), None);
        }
    }

    /// A new instance of a task type: a copy of the type's node, with its
    /// edges to and from other task types. `None` for an unknown type.
    pub fn instantiate(&mut self, task: &str, instance: &str) -> Option<NodeIndex> {
        let template = *self.types.get(task)?;
        let mut weight = self.graph[template].clone();
        weight.instance = Some(instance.to_string());
        let copy = self.graph.add_node(weight);
        let edges: Vec<(NodeIndex, NodeIndex, Relation)> = self
            .graph
            .edges_directed(template, petgraph::Direction::Outgoing)
            // A self-loop is outgoing and incoming: copy it once.
            .chain(
                self.graph
                    .edges_directed(template, petgraph::Direction::Incoming)
                    .filter(|e| e.source() != template),
            )
            .filter(|e| {
                self.graph[e.source()].instance.is_none() && self.graph[e.target()].instance.is_none()
            })
            .map(|e| {
                let swap = |n: NodeIndex| if n == template { copy } else { n };
                (swap(e.source()), swap(e.target()), e.weight().clone())
            })
            .collect();
        for (from, to, relation) in edges {
            self.graph.add_edge(from, to, relation);
        }
        Some(copy)
    }

    fn label(&self, node: NodeIndex) -> String {
        let n = &self.graph[node];
        match &n.instance {
            Some(instance) => format!("{}[{instance}]", n.task),
            None => n.task.clone(),
        }
    }

    fn edge_text(relation: &Relation) -> String {
        let origins: Vec<String> = relation
            .origins
            .iter()
            .map(|o| match o {
                Origin::Nominal => "nominal".to_string(),
                Origin::Rule(i) => format!("rule {}", i + 1),
                Origin::Rules(i, j) => format!("rules {}+{}", i + 1, j + 1),
                Origin::Priority(i) => format!("priority {}", i + 1),
            })
            .collect();
        match &relation.condition {
            Some(condition) => format!("{}: {condition}", origins.join(", ")),
            None => origins.join(", "),
        }
    }

    /// Edges in a fixed order: by kind, then by endpoints' names.
    fn sorted_edges(&self) -> Vec<(NodeIndex, NodeIndex, &Relation)> {
        let mut edges: Vec<_> =
            self.graph.edge_references().map(|e| (e.source(), e.target(), e.weight())).collect();
        edges.sort_by_key(|(a, b, r)| (r.kind, self.label(*a), self.label(*b), r.condition.clone()));
        edges
    }

    /// A readable listing.
    pub fn to_text(&self) -> String {
        let mut out = String::from("tasks:\n");
        for node in self.graph.node_indices() {
            let n = &self.graph[node];
            let mut parts: Vec<String> = Vec::new();
            if n.nominal {
                parts.push("nominal".into());
            }
            parts.extend(n.rules.iter().map(|r| format!("rule {}", r + 1)));
            if n.recurring {
                parts.push("recurring".into());
            }
            let _ = writeln!(out, "  {}  ({})", self.label(node), parts.join(", "));
        }
        out.push_str("edges:\n");
        for (a, b, relation) in self.sorted_edges() {
            let symbol = match relation.kind {
                RelationKind::Precedence => "->",
                RelationKind::Exclusion => "<not with>",
                RelationKind::Together => "<with>",
                RelationKind::Priority => "=>",
            };
            let _ = writeln!(
                out,
                "  {} {symbol} {}  ({})",
                self.label(a),
                self.label(b),
                Self::edge_text(relation)
            );
        }
        out
    }

    pub fn to_json(&self) -> serde_json::Value {
        let nodes: Vec<serde_json::Value> = self
            .graph
            .node_indices()
            .map(|n| {
                let mut value = serde_json::to_value(&self.graph[n]).unwrap_or_default();
                value["id"] = n.index().into();
                value
            })
            .collect();
        let edges: Vec<serde_json::Value> = self
            .sorted_edges()
            .into_iter()
            .map(|(a, b, r)| {
                let mut value = serde_json::to_value(r).unwrap_or_default();
                value["from"] = a.index().into();
                value["to"] = b.index().into();
                value
            })
            .collect();
        serde_json::json!({ "version": 1, "nodes": nodes, "edges": edges })
    }

    pub fn to_dot(&self) -> String {
        let mut out = String::from("digraph tasks {\n  rankdir=LR;\n  node [shape=box, style=rounded];\n");
        for node in self.graph.node_indices() {
            let n = &self.graph[node];
            let style = if n.nominal { "solid" } else { "dashed" };
            let _ = writeln!(
                out,
                "  n{} [label=\"{}\", style=\"rounded,{style}\"];",
                node.index(),
                self.label(node)
            );
        }
        for (a, b, relation) in self.sorted_edges() {
            let attributes = match relation.kind {
                RelationKind::Precedence => "",
                RelationKind::Exclusion => ", dir=none, style=dashed, color=red",
                RelationKind::Together => ", dir=none, style=bold",
                RelationKind::Priority => ", style=dotted",
            };
            let label = Self::edge_text(relation).replace('"', "\\\"");
            let _ = writeln!(out, "  n{} -> n{} [label=\"{label}\"{attributes}];", a.index(), b.index());
        }
        out.push_str("}\n");
        out
    }

    pub fn to_mermaid(&self) -> String {
        let mut out = String::from("flowchart LR\n");
        for node in self.graph.node_indices() {
            let n = &self.graph[node];
            let (open, close) = if n.nominal { ("[", "]") } else { ("([", "])") };
            let _ = writeln!(out, "  n{}{open}\"{}\"{close}", node.index(), self.label(node));
        }
        for (a, b, relation) in self.sorted_edges() {
            let arrow = match relation.kind {
                RelationKind::Precedence => "-->",
                RelationKind::Exclusion => "-.-x",
                RelationKind::Together => "===",
                RelationKind::Priority => "-.->",
            };
            let label = Self::edge_text(relation).replace('"', "'").replace('|', "/");
            let _ = writeln!(out, "  n{} {arrow}|\"{label}\"| n{}", a.index(), b.index());
        }
        out
    }
}

/// `extinguish where size == large`: a task class as the source words it.
fn class_text(model: &Model, class: &TaskClass) -> String {
    let name = &model.tasks[class.task.0 as usize].name;
    if class.condition.is_empty() {
        return name.clone();
    }
    let conditions: Vec<String> = class.condition.iter().map(condition_text).collect();
    format!("{name} where {}", conditions.join(" and "))
}

fn condition_text(c: &Condition) -> String {
    use crate::model::AttributeValue;
    use crate::syntax::CompareOp;
    let op = match c.op {
        CompareOp::Eq => "==",
        CompareOp::Ne => "!=",
        CompareOp::Lt => "<",
        CompareOp::Le => "<=",
        CompareOp::Gt => ">",
        CompareOp::Ge => ">=",
    };
    let value = match &c.value {
        AttributeValue::Bool(b) => b.to_string(),
        AttributeValue::Number(x) => x.to_string(),
        AttributeValue::Variant(v) => v.clone(),
    };
    format!("{} {op} {value}", c.attribute)
}
