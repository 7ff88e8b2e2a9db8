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

fn dag_of(name: &str, mission: &str) -> TaskDag {
    let dir = std::env::temp_dir().join(format!("dexter-dag-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("m.dx");
    std::fs::write(&path, mission).unwrap();
    let outcome = dexter_compiler::check_files(&DiskFileSystem, std::slice::from_ref(&path));
    let _ = std::fs::remove_dir_all(&dir);
    let model = outcome.models[0].1.as_ref().unwrap_or_else(|| panic!("{:?}", outcome.diagnostics));
    let mut ltl = Ltl::new();
    let lowered = lower_mission(model, &mut ltl).unwrap();
    let posets = mission_posets(&mut ltl, &lowered, &Limits::default()).unwrap();
    TaskDag::build(model, &ltl, &posets)
}

#[test]
fn repeated_tasks_and_other_steps_get_nodes_and_no_cycle() {
    let tasks = "task inspect\ntask report\n";
    // inspect, then report, then inspect again: two inspect nodes.
    let dag = dag_of(
        "repeat",
        &format!("{tasks}mission {{\n    ltl \"F (inspect & X F (report & X F inspect))\"\n}}\n"),
    );
    let precedence = dag
        .graph
        .filter_map(|_, n| Some(n.clone()), |_, e| (e.kind == RelationKind::Precedence).then_some(()));
    assert!(!petgraph::algo::is_cyclic_directed(&precedence));
    assert_eq!(dag.graph.node_weights().filter(|n| n.task == "inspect").count(), 2);
    // A step without inspect, then inspect: the report is that step, so
    // the DAG orders report before inspect.
    let other = "mission {\n    ltl \"F (!inspect & X F inspect)\"\n    eventually report\n}\n";
    let dag = dag_of("other", &format!("{tasks}{other}"));
    let (report, inspect) = (dag.types["report"], dag.types["inspect"]);
    assert!(dag.graph.edges_connecting(report, inspect).any(|e| e.weight().kind == RelationKind::Precedence));
    // Alone, the step is a placeholder node ordered before inspect.
    let alone = "mission {\n    ltl \"F (!inspect & X F inspect)\"\n}\n";
    let dag = dag_of("alone", &format!("{tasks}{alone}"));
    let step = dag.types[dexter_compiler::dag::OTHER_TASK];
    let inspect = dag.types["inspect"];
    assert!(dag.graph.edges_connecting(step, inspect).any(|e| e.weight().kind == RelationKind::Precedence));
}
