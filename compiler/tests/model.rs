//! Snapshots of the checked model of the teaching examples: what later
//! stages receive (SI units, resolved ids, desugared formulas, the policy's
//! full event table).

use std::path::Path;

use dexter_compiler::workspace::DiskFileSystem;

fn model_of(example: &str) -> dexter_compiler::model::Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions/examples").join(example);
    let outcome = dexter_compiler::check_files(&DiskFileSystem, &[path]);
    assert!(outcome.diagnostics.is_empty(), "{example}: {:?}", outcome.diagnostics);
    outcome.models.into_iter().next().and_then(|(_, m)| m).expect("model")
}

#[test]
fn hello_model() {
    insta::assert_debug_snapshot!(model_of("hello.dx"));
}

#[test]
fn strategies_model() {
    let model = model_of("strategies.dx");
    // Every subtask's robot type can do its skill: the checker's guarantee.
    for strategy in &model.strategies {
        for subtask in &strategy.subtasks {
            assert!(model.robots[subtask.robot.0 as usize].skills.contains(&subtask.skill), "{subtask:?}");
        }
    }
    insta::assert_debug_snapshot!(model.strategies);
}

#[test]
fn policy_model_fills_defaults() {
    let model = model_of("policy.dx");
    assert_eq!(model.policy.events.len(), dexter_compiler::model::EventKind::ALL.len());
    insta::assert_debug_snapshot!(model.policy);
}
