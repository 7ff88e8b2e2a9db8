//! The layered DAG: task types on top (with the task DAG's relations
//! between them), each expanding into its alternative strategies, each a
//! DAG of subtasks (dependencies and same-robot links). A petgraph graph,
//! exported as text, JSON, DOT and Mermaid for the human check.

use std::fmt::Write;

use petgraph::graph::{DiGraph, NodeIndex};
use petgraph::visit::EdgeRef;
use serde::Serialize;

use super::{Source, Target, TaskStrategies};

#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "layer")]
pub enum Node {
    Task { task: String, parameter: Option<String>, source: Source },
    Strategy { task: String, index: usize, description: String },
    Subtask { id: String, robot_type: String, skill: String, target: Target },
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Edge {
    /// Task to one of its alternative strategies.
    Alternative,
    /// Strategy to one of its subtasks.
    Contains,
    /// A dependency to the subtask that waits for it.
    Before,
    /// The subtask named by `same_robot_as` to the one that names it.
    SameRobot,
    /// Between tasks, from the task DAG (`precedence`, `exclusion`, ...).
    Task(String),
}

/// A relation between two task types, as the task DAG gives it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TaskRelation {
    pub from: String,
    pub to: String,
    pub kind: String,
}

#[derive(Clone, Debug, Default)]
pub struct LayeredDag {
    pub graph: DiGraph<Node, Edge>,
    /// Task nodes, in the order given.
    pub tasks: Vec<NodeIndex>,
}

impl LayeredDag {
    pub fn build(tasks: &[TaskStrategies], relations: &[TaskRelation]) -> LayeredDag {
        let mut dag = LayeredDag::default();
        for task in tasks {
            let t = dag.graph.add_node(Node::Task {
                task: task.task.clone(),
                parameter: task.parameter.clone(),
                source: task.source.clone(),
            });
            dag.tasks.push(t);
            for (index, strategy) in task.strategies.iter().enumerate() {
                let s = dag.graph.add_node(Node::Strategy {
                    task: task.task.clone(),
                    index,
                    description: strategy.description.clone(),
                });
                dag.graph.add_edge(t, s, Edge::Alternative);
                let nodes: Vec<NodeIndex> = strategy
                    .subtasks
                    .iter()
                    .map(|sub| {
                        let n = dag.graph.add_node(Node::Subtask {
                            id: sub.id.clone(),
                            robot_type: sub.robot_type.clone(),
                            skill: sub.skill.clone(),
                            target: sub.target.clone(),
                        });
                        dag.graph.add_edge(s, n, Edge::Contains);
                        n
                    })
                    .collect();
                for (i, sub) in strategy.subtasks.iter().enumerate() {
                    for &j in &sub.after {
                        dag.graph.add_edge(nodes[j], nodes[i], Edge::Before);
                    }
                    if let Some(j) = sub.same_robot_as {
                        dag.graph.add_edge(nodes[j], nodes[i], Edge::SameRobot);
                    }
                }
            }
        }
        for relation in relations {
            let find = |name: &str| {
                dag.tasks
                    .iter()
                    .copied()
                    .find(|&n| matches!(&dag.graph[n], Node::Task { task, .. } if task == name))
            };
            if let (Some(a), Some(b)) = (find(&relation.from), find(&relation.to)) {
                dag.graph.add_edge(a, b, Edge::Task(relation.kind.clone()));
            }
        }
        dag
    }

    fn strategies(&self, task: NodeIndex) -> Vec<NodeIndex> {
        self.children(task, &Edge::Alternative)
    }

    fn children(&self, node: NodeIndex, kind: &Edge) -> Vec<NodeIndex> {
        // petgraph lists outgoing edges newest first; sort for the order added.
        let mut out: Vec<NodeIndex> =
            self.graph.edges(node).filter(|e| e.weight() == kind).map(|e| e.target()).collect();
        out.sort();
        out
    }

    fn subtask_edges(&self, strategy: NodeIndex) -> Vec<(NodeIndex, NodeIndex, &Edge)> {
        let subtasks = self.children(strategy, &Edge::Contains);
        let mut edges: Vec<(NodeIndex, NodeIndex, &Edge)> = subtasks
            .iter()
            .flat_map(|&n| self.graph.edges(n))
            .filter(|e| matches!(e.weight(), Edge::Before | Edge::SameRobot))
            .map(|e| (e.source(), e.target(), e.weight()))
            .collect();
        edges.sort_by_key(|&(a, b, kind)| (a, b, *kind == Edge::SameRobot));
        edges
    }

    fn task_edges(&self) -> Vec<(NodeIndex, NodeIndex, &str)> {
        let mut edges: Vec<(NodeIndex, NodeIndex, &str)> = self
            .graph
            .edge_references()
            .filter_map(|e| match e.weight() {
                Edge::Task(kind) => Some((e.source(), e.target(), kind.as_str())),
                _ => None,
            })
            .collect();
        edges.sort();
        edges
    }

    fn task_name(&self, node: NodeIndex) -> &str {
        match &self.graph[node] {
            Node::Task { task, .. } => task,
            Node::Strategy { task, .. } => task,
            Node::Subtask { id, .. } => id,
        }
    }

    fn subtask_label(&self, node: NodeIndex) -> String {
        match &self.graph[node] {
            Node::Subtask { id, robot_type, skill, target } => {
                format!("{id}: {robot_type} does {skill}{}", target_text(target))
            }
            _ => String::new(),
        }
    }

    pub fn to_text(&self) -> String {
        let mut out = String::new();
        for &t in &self.tasks {
            let Node::Task { task, parameter, source } = &self.graph[t] else { continue };
            let parameter = parameter.as_deref().map(|p| format!("({p})")).unwrap_or_default();
            let _ = writeln!(out, "task {task}{parameter}  [{}]", source_text(source));
            let strategies = self.strategies(t);
            if strategies.is_empty() {
                let _ = writeln!(out, "  (no strategy applies)");
            }
            for s in strategies {
                let Node::Strategy { index, description, .. } = &self.graph[s] else { continue };
                let _ = writeln!(out, "  strategy {}{}", index + 1, colon(description));
                let subtasks = self.children(s, &Edge::Contains);
                let edges = self.subtask_edges(s);
                for n in subtasks {
                    let mut line = format!("    {}", self.subtask_label(n));
                    let after: Vec<&str> = edges
                        .iter()
                        .filter(|(_, b, kind)| *b == n && **kind == Edge::Before)
                        .map(|(a, _, _)| self.task_name(*a))
                        .collect();
                    if let Some((a, _, _)) =
                        edges.iter().find(|(_, b, kind)| *b == n && **kind == Edge::SameRobot)
                    {
                        let _ = write!(line, ", same robot as {}", self.task_name(*a));
                    }
                    if !after.is_empty() {
                        let _ = write!(line, ", after {}", after.join(", "));
                    }
                    let _ = writeln!(out, "{line}");
                }
            }
        }
        for (a, b, kind) in self.task_edges() {
            let _ = writeln!(out, "{} -> {} ({kind})", self.task_name(a), self.task_name(b));
        }
        out
    }

    /// `{version: 1, tasks: [{task, parameter, source, strategies:
    /// [{description, subtasks: [{id, robot_type, skill, target,
    /// same_robot_as, after}]}]}], relations: [{from, to, kind}]}`.
    pub fn to_json(&self) -> serde_json::Value {
        let tasks: Vec<serde_json::Value> = self
            .tasks
            .iter()
            .map(|&t| {
                let Node::Task { task, parameter, source } = &self.graph[t] else { return serde_json::Value::Null };
                let strategies: Vec<serde_json::Value> = self
                    .strategies(t)
                    .into_iter()
                    .map(|s| {
                        let description = match &self.graph[s] {
                            Node::Strategy { description, .. } => description.clone(),
                            _ => String::new(),
                        };
                        let edges = self.subtask_edges(s);
                        let subtasks: Vec<serde_json::Value> = self
                            .children(s, &Edge::Contains)
                            .into_iter()
                            .map(|n| {
                                let Node::Subtask { id, robot_type, skill, target } = &self.graph[n] else {
                                    return serde_json::Value::Null;
                                };
                                let linked = |kind: Edge| -> Vec<&str> {
                                    edges
                                        .iter()
                                        .filter(|(_, b, k)| *b == n && **k == kind)
                                        .map(|(a, _, _)| self.task_name(*a))
                                        .collect()
                                };
                                serde_json::json!({
                                    "id": id,
                                    "robot_type": robot_type,
                                    "skill": skill,
                                    "target": target,
                                    "same_robot_as": linked(Edge::SameRobot).first(),
                                    "after": linked(Edge::Before),
                                })
                            })
                            .collect();
                        serde_json::json!({ "description": description, "subtasks": subtasks })
                    })
                    .collect();
                serde_json::json!({ "task": task, "parameter": parameter, "source": source, "strategies": strategies })
            })
            .collect();
        let relations: Vec<serde_json::Value> = self
            .task_edges()
            .into_iter()
            .map(|(a, b, kind)| serde_json::json!({ "from": self.task_name(a), "to": self.task_name(b), "kind": kind }))
            .collect();
        serde_json::json!({ "version": 1, "tasks": tasks, "relations": relations })
    }

    /// Graphviz: a cluster per task, a nested cluster per strategy.
    pub fn to_dot(&self) -> String {
        let mut out = String::from("digraph layered {\n  compound=true;\n  node [shape=box, fontsize=10];\n");
        for &t in &self.tasks {
            let Node::Task { task, source, .. } = &self.graph[t] else { continue };
            let _ = writeln!(out, "  subgraph cluster_t{} {{", t.index());
            let _ = writeln!(out, "    label={};", quote(&format!("{task} [{}]", source_text(source))));
            let _ = writeln!(out, "    t{} [label={}, shape=ellipse];", t.index(), quote(task));
            for s in self.strategies(t) {
                let Node::Strategy { index, description, .. } = &self.graph[s] else { continue };
                let _ = writeln!(out, "    subgraph cluster_s{} {{", s.index());
                let _ =
                    writeln!(out, "      label={};", quote(&format!("{}{}", index + 1, colon(description))));
                for n in self.children(s, &Edge::Contains) {
                    let _ = writeln!(out, "      n{} [label={}];", n.index(), quote(&self.subtask_label(n)));
                }
                out.push_str("    }\n");
                if let Some(first) = self.children(s, &Edge::Contains).first() {
                    let _ = writeln!(
                        out,
                        "    t{} -> n{} [lhead=cluster_s{}, style=dotted];",
                        t.index(),
                        first.index(),
                        s.index()
                    );
                }
                for (a, b, kind) in self.subtask_edges(s) {
                    let style =
                        if *kind == Edge::SameRobot { " [style=dashed, label=\"same robot\"]" } else { "" };
                    let _ = writeln!(out, "    n{} -> n{}{style};", a.index(), b.index());
                }
            }
            out.push_str("  }\n");
        }
        for (a, b, kind) in self.task_edges() {
            let _ = writeln!(out, "  t{} -> t{} [label={}, penwidth=2];", a.index(), b.index(), quote(kind));
        }
        out.push_str("}\n");
        out
    }

    /// A Mermaid flowchart: a subgraph per strategy.
    pub fn to_mermaid(&self) -> String {
        let mut out = String::from("flowchart TD\n");
        for &t in &self.tasks {
            let Node::Task { task, source, .. } = &self.graph[t] else { continue };
            let _ = writeln!(
                out,
                "  t{}([\"{}\"])",
                t.index(),
                mermaid(&format!("{task} [{}]", source_text(source)))
            );
            for s in self.strategies(t) {
                let Node::Strategy { index, description, .. } = &self.graph[s] else { continue };
                let _ = writeln!(
                    out,
                    "  subgraph s{} [\"{}\"]",
                    s.index(),
                    mermaid(&format!("{task} {}{}", index + 1, colon(description)))
                );
                for n in self.children(s, &Edge::Contains) {
                    let _ = writeln!(out, "    n{}[\"{}\"]", n.index(), mermaid(&self.subtask_label(n)));
                }
                out.push_str("  end\n");
                let _ = writeln!(out, "  t{} -.-> s{}", t.index(), s.index());
                for (a, b, kind) in self.subtask_edges(s) {
                    let arrow = if *kind == Edge::SameRobot { "-. same robot .->" } else { "-->" };
                    let _ = writeln!(out, "  n{} {arrow} n{}", a.index(), b.index());
                }
            }
        }
        for (a, b, kind) in self.task_edges() {
            let _ = writeln!(out, "  t{} == {} ==> t{}", a.index(), mermaid(kind), b.index());
        }
        out
    }
}

fn colon(description: &str) -> String {
    if description.is_empty() { String::new() } else { format!(": {description}") }
}

fn target_text(target: &Target) -> String {
    match target {
        Target::None => String::new(),
        Target::Instance => " at the task's feature".into(),
        Target::Feature(kind) => format!(" at any {kind}"),
        Target::Position([x, y]) => format!(" at ({x}, {y})"),
    }
}

fn source_text(source: &Source) -> String {
    match source {
        Source::Rules => "declared".into(),
        Source::Model { answers } => format!("model, answer {answers}"),
        Source::Fallback { .. } => "declared, model failed".into(),
    }
}

fn quote(text: &str) -> String {
    format!("\"{}\"", text.replace('\\', "\\\\").replace('"', "\\\""))
}

/// Mermaid labels are quoted; a quote inside is written as `#quot;`.
fn mermaid(text: &str) -> String {
    text.replace('"', "#quot;")
}
