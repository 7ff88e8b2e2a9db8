//! The trace checker on the shipped missions, against direct evaluation
//! of the whole mission formula (an oracle that shares no code with the
//! automata), and the R-poset check on traces.

use std::path::Path;

use dexter_compiler::ltl::Ltl;
use dexter_compiler::ltl::eval::Lasso;
use dexter_compiler::ltl::lower::{MissionLtl, lower_mission};
use dexter_compiler::poset::{Limits, RPoset, rposets};
use dexter_compiler::trace::{Part, PosetViolation, Trace, TraceChecker, TraceError, respects};
use dexter_compiler::workspace::DiskFileSystem;
use proptest::prelude::*;

fn mission(file: &str) -> (Ltl, MissionLtl) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions").join(file);
    let outcome = dexter_compiler::check_files(&DiskFileSystem, &[path]);
    let model = outcome.models[0].1.as_ref().expect("the shipped mission checks");
    let mut ltl = Ltl::new();
    let lowered = lower_mission(model, &mut ltl).expect("it has a mission");
    (ltl, lowered)
}

fn checker(file: &str) -> (TraceChecker, MissionLtl) {
    let (ltl, lowered) = mission(file);
    (TraceChecker::new(ltl, &lowered, 20_000).expect("each conjunct translates"), lowered)
}

fn steps(names: &[&[&str]]) -> Vec<Vec<String>> {
    names.iter().map(|step| step.iter().map(|s| s.to_string()).collect()).collect()
}

#[test]
fn a_trace_in_the_missions_order_satisfies_it() {
    let (checker, _) = checker("industrial_emergency.dx");
    let good =
        Trace { steps: steps(&[&["explore"], &["inspect"], &["restore_power"], &["report"]]), cycle: vec![] };
    assert_eq!(checker.check(&good), Ok(vec![]));
}

#[test]
fn a_violation_names_the_broken_part() {
    let (checker, _) = checker("industrial_emergency.dx");
    // Reporting before inspecting breaks `!report U inspect`.
    let early = Trace {
        steps: steps(&[&["explore"], &["report"], &["inspect"], &["restore_power"], &["report"]]),
        cycle: vec![],
    };
    let violations = checker.check(&early).unwrap();
    assert_eq!(violations.len(), 1);
    assert_eq!(violations[0].formula, "!report U inspect");
    assert!(matches!(violations[0].part, Part::Goal(_)));
    // A fire seen and never put out breaks rule 1, at its line.
    let fire = Trace {
        steps: steps(&[&["explore", "obs_fire"], &["inspect"], &["restore_power"], &["report"]]),
        cycle: vec![],
    };
    let violations = checker.check(&fire).unwrap();
    assert_eq!(violations.len(), 1);
    assert_eq!(violations[0].formula, "G (obs_fire -> F extinguish)");
    assert!(matches!(violations[0].part, Part::Rule(0, _)));
}

#[test]
fn recurring_goals_need_a_cycle() {
    let (checker, _) = checker("arctic_protection.dx");
    let once = steps(&[
        &["explore"],
        &["map_ice"],
        &["inspect"],
        &["drill_ice_cores"],
        &["acoustic_census"],
        &["report"],
    ]);
    let finite = Trace { steps: once.clone(), cycle: vec![] };
    let violations = checker.check(&finite).unwrap();
    assert_eq!(violations.iter().map(|v| v.formula.as_str()).collect::<Vec<_>>(), vec!["G F report"]);
    let forever = Trace { steps: once, cycle: steps(&[&["report"]]) };
    assert_eq!(checker.check(&forever), Ok(vec![]));
}

#[test]
fn unknown_propositions_are_errors() {
    let (checker, _) = checker("industrial_emergency.dx");
    let typo = Trace { steps: steps(&[&["explore"], &["inspekt"]]), cycle: vec![] };
    assert_eq!(
        checker.check(&typo),
        Err(TraceError::UnknownProposition { step: 1, name: "inspekt".to_string() })
    );
}

#[test]
fn every_order_of_the_nominal_rposet_satisfies_the_goals() {
    for file in ["industrial_emergency.dx", "arctic_protection.dx", "examples/temporal.dx"] {
        let (mut ltl, lowered) = mission(file);
        let set = rposets(&mut ltl, lowered.nominal, &Limits::default()).unwrap();
        let best: RPoset = set.posets[0].clone();
        let names = ltl.prop_names().to_vec();
        let recurring: Vec<Vec<String>> =
            set.recurring.iter().map(|&p| vec![names[p as usize].clone()]).collect();
        let checker = TraceChecker::new(ltl, &lowered, 20_000).unwrap();
        let mut orders = vec![vec![]];
        for _ in 0..best.subtasks.len() {
            orders = orders
                .into_iter()
                .flat_map(|order: Vec<usize>| {
                    (0..best.subtasks.len())
                        .filter(|x| !order.contains(x))
                        .map(|x| {
                            let mut o = order.clone();
                            o.push(x);
                            o
                        })
                        .collect::<Vec<_>>()
                })
                .collect();
        }
        let mut kept = 0;
        for order in orders {
            let word: Vec<Vec<u32>> = order.iter().map(|&i| best.subtasks[i].clone()).collect();
            let trace = Trace {
                steps: word.iter().map(|l| l.iter().map(|&p| names[p as usize].clone()).collect()).collect(),
                cycle: recurring.clone(),
            };
            let satisfied = checker.check(&trace).unwrap().is_empty();
            let ordered = respects(&best, &word).is_ok();
            // The R-poset allows exactly the orders that meet the goals.
            assert_eq!(satisfied, ordered, "{file}: {:?}", trace.steps);
            kept += usize::from(ordered);
        }
        assert!(kept > 0, "{file}");
    }
}

#[test]
fn respects_reports_what_is_wrong() {
    let poset = RPoset {
        subtasks: vec![vec![0], vec![1], vec![2]],
        precedence: vec![(0, 1)],
        exclusion: vec![(1, 2)],
    };
    assert_eq!(respects(&poset, &[vec![0], vec![1], vec![2]]), Ok(()));
    assert_eq!(respects(&poset, &[vec![0, 2], vec![1]]), Ok(()));
    assert_eq!(respects(&poset, &[vec![1], vec![0], vec![2]]), Err(PosetViolation::Order(0, 1)));
    assert_eq!(respects(&poset, &[vec![0], vec![1, 2]]), Err(PosetViolation::Together(1, 2)));
    assert_eq!(respects(&poset, &[vec![0], vec![1]]), Err(PosetViolation::Missing(2)));
    // A step before the one that counts does not spoil the order: with
    // 0 -> 1, the trace 1, 0, 1 does 0 then 1.
    let ordered = RPoset { subtasks: vec![vec![0], vec![1]], precedence: vec![(0, 1)], exclusion: vec![] };
    assert_eq!(respects(&ordered, &[vec![1], vec![0], vec![1]]), Ok(()));
    // An exclusive pair is checked on every step, not only the ones taken.
    let apart = RPoset { subtasks: vec![vec![0], vec![1]], precedence: vec![], exclusion: vec![(0, 1)] };
    assert_eq!(respects(&apart, &[vec![0], vec![0, 1], vec![1]]), Err(PosetViolation::Together(0, 1)));
    // Equal subtasks need steps of their own.
    let twice = RPoset { subtasks: vec![vec![0], vec![0]], precedence: vec![], exclusion: vec![] };
    assert_eq!(respects(&twice, &[vec![0]]), Err(PosetViolation::Missing(1)));
    assert_eq!(respects(&twice, &[vec![0], vec![2], vec![0]]), Ok(()));
}

fn industrial_props() -> Vec<String> {
    let (ltl, _) = mission("industrial_emergency.dx");
    ltl.prop_names().to_vec()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// Random lassos over the mission's propositions, biased towards few
    /// per step: the checker agrees with evaluating the whole formula.
    #[test]
    fn the_checker_agrees_with_direct_evaluation(
        prefix in proptest::collection::vec(proptest::collection::vec(0..17usize, 0..3), 0..8),
        cycle in proptest::collection::vec(proptest::collection::vec(0..17usize, 0..3), 0..3),
    ) {
        let names = industrial_props();
        prop_assert_eq!(names.len(), 17);
        let (checker, lowered) = checker("industrial_emergency.dx");
        let named = |steps: &[Vec<usize>]| -> Vec<Vec<String>> {
            steps.iter().map(|s| s.iter().map(|&i| names[i].clone()).collect()).collect()
        };
        let trace = Trace { steps: named(&prefix), cycle: named(&cycle) };
        let satisfied = checker.check(&trace).unwrap().is_empty();
        let letters = |steps: &[Vec<usize>]| -> Vec<Vec<u32>> {
            steps
                .iter()
                .map(|s| {
                    let mut l: Vec<u32> = s.iter().map(|&i| checker.ltl().prop_index(&names[i]).unwrap()).collect();
                    l.sort_unstable();
                    l.dedup();
                    l
                })
                .collect()
        };
        let mut cycle_letters = letters(&cycle);
        if cycle_letters.is_empty() {
            cycle_letters.push(vec![]);
        }
        let word = Lasso { prefix: letters(&prefix), cycle: cycle_letters };
        prop_assert_eq!(satisfied, checker.ltl().eval(lowered.phi, &word));
    }
}
