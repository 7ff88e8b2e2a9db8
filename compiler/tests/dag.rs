//! The task DAG of the shipped missions: precedence is acyclic, every task
//! of the mission has a node, and a new instance copies its type's edges.

use std::path::Path;

use dexter_compiler::dag::{RelationKind, TaskDag};
use dexter_compiler::ltl::Ltl;
use dexter_compiler::ltl::lower::{PropKind, lower_mission};
use dexter_compiler::poset::{Limits, mission_posets};
use dexter_compiler::workspace::DiskFileSystem;
use petgraph::visit::EdgeRef;

fn dag(file: &str) -> (TaskDag, Vec<String>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions").join(file);
    let outcome = dexter_compiler::check_files(&DiskFileSystem, &[path]);
    let model = outcome.models[0].1.as_ref().expect("the shipped mission checks");
    let mut ltl = Ltl::new();
    let mission = lower_mission(model, &mut ltl).unwrap();
    let posets = mission_posets(&mut ltl, &mission, &Limits::default()).unwrap();
    let tasks = mission
        .propositions
        .iter()
        .filter(|p| matches!(p.kind, PropKind::Task(_)))
        .map(|p| p.name.clone())
        .collect();
    (TaskDag::build(model, &ltl, &posets), tasks)
}

#[test]
fn precedence_is_acyclic_and_every_needed_task_has_a_node() {
    for file in
        ["industrial_emergency.dx", "arctic_protection.dx", "examples/temporal.dx", "examples/priorities.dx"]
    {
        let (dag, tasks) = dag(file);
        let precedence = dag
            .graph
            .filter_map(|_, n| Some(n.clone()), |_, e| (e.kind == RelationKind::Precedence).then_some(()));
        assert!(!petgraph::algo::is_cyclic_directed(&precedence), "{file}");
        for node in dag.graph.node_weights() {
            assert!(tasks.contains(&node.task), "{file}: {} is not a task of the mission", node.task);
            assert!(node.nominal || !node.rules.is_empty(), "{file}: {} is needed by nothing", node.task);
        }
    }
}

#[test]
fn an_instance_copies_its_types_edges() {
    let (mut dag, _) = dag("industrial_emergency.dx");
    let template = dag.types["extinguish"];
    let before = edges_of(&dag, template);
    assert!(before.iter().any(|(from, _, kind)| from == "rescue" && *kind == RelationKind::Precedence));
    let copy = dag.instantiate("extinguish", "fire 3").unwrap();
    assert_eq!(dag.graph[copy].instance.as_deref(), Some("fire 3"));
    assert_eq!(dag.graph[copy].task, "extinguish");
    // The copy has the type's edges, its self-priority (large fires over
    // small ones) included; the type keeps its own.
    assert_eq!(edges_of(&dag, copy), before);
    assert_eq!(edges_of(&dag, template), before);
    assert_eq!(dag.types["extinguish"], template, "the type's node stays the template");
    assert!(dag.instantiate("no_such_task", "x").is_none());
}

/// A node's edges as (from, to, kind), the node itself named `self`.
fn edges_of(dag: &TaskDag, node: petgraph::graph::NodeIndex) -> Vec<(String, String, RelationKind)> {
    let name = |n: petgraph::graph::NodeIndex| {
        if n == node { "self".to_string() } else { dag.graph[n].task.clone() }
    };
    let mut edges: Vec<(String, String, RelationKind)> = dag
        .graph
        .edges_directed(node, petgraph::Direction::Outgoing)
        .chain(dag.graph.edges_directed(node, petgraph::Direction::Incoming).filter(|e| e.source() != node))
        .map(|e| (name(e.source()), name(e.target()), e.weight().kind))
        .collect();
    edges.sort();
    edges
}
