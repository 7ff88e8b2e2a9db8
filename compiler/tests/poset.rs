//! R-posets against an independent oracle: the store's direct evaluation
//! of the formula on the finite word followed by nothing (`w ∅^ω`).
//! Random formulas (size up to 15, three propositions) and every word of
//! up to three non-empty letters:
//! - every order of an R-poset's subtasks that keeps its precedences is
//!   accepted (soundness);
//! - every accepted word does the subtasks of some R-poset, several
//!   subtasks perhaps in one letter, in an order that R-poset allows, other
//!   letters perhaps between them (no way of meeting the formula is missed,
//!   nor an order of doing it);
//! - no accepted word does an exclusive pair in one letter (with or
//!   without other propositions).

use dexter_compiler::ltl::eval::Lasso;
use dexter_compiler::ltl::{Formula, Ltl, Node};
use dexter_compiler::poset::{Limits, PosetSet, RPoset, rposets};
use proptest::prelude::*;

const PROPS: [&str; 3] = ["a", "b", "c"];

fn formula() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        4 => (0..3usize).prop_map(|i| PROPS[i].to_string()),
        1 => (0..3usize).prop_map(|i| format!("!{}", PROPS[i])),
        1 => Just("true".to_string()),
    ];
    leaf.prop_recursive(4, 15, 2, |inner| {
        prop_oneof![
            3 => inner.clone().prop_map(|x| format!("F ({x})")),
            1 => inner.clone().prop_map(|x| format!("X ({x})")),
            1 => inner.clone().prop_map(|x| format!("G ({x})")),
            1 => inner.clone().prop_map(|x| format!("!({x})")),
            3 => (inner.clone(), inner.clone()).prop_map(|(x, y)| format!("({x}) & ({y})")),
            2 => (inner.clone(), inner.clone()).prop_map(|(x, y)| format!("({x}) | ({y})")),
            2 => (inner.clone(), inner.clone()).prop_map(|(x, y)| format!("({x}) U ({y})")),
            1 => (inner.clone(), inner).prop_map(|(x, y)| format!("({x}) W ({y})")),
        ]
    })
}

/// The formula the R-posets are of: `G F x` conjuncts read as `F x`.
fn finite_reading(ltl: &mut Ltl, f: Formula) -> Formula {
    let parts: Vec<Formula> = ltl
        .conjuncts(f)
        .into_iter()
        .map(|c| match ltl.node(c).clone() {
            Node::Globally(g) => match ltl.node(g).clone() {
                Node::Finally(x) => ltl.finally(x),
                _ => c,
            },
            _ => c,
        })
        .collect();
    ltl.and_all(parts)
}

fn accepted(ltl: &Ltl, f: Formula, word: &[Vec<u32>]) -> bool {
    ltl.eval(f, &Lasso { prefix: word.to_vec(), cycle: vec![vec![]] })
}

/// Every word of 0 to 3 letters, each a non-empty set of the propositions.
fn words(props: &[u32]) -> Vec<Vec<Vec<u32>>> {
    let letters: Vec<Vec<u32>> = (1..(1u32 << props.len()))
        .map(|bits| props.iter().enumerate().filter(|(i, _)| bits & (1 << i) != 0).map(|(_, &p)| p).collect())
        .collect();
    let mut all = vec![vec![]];
    let mut layer: Vec<Vec<Vec<u32>>> = vec![vec![]];
    for _ in 0..3 {
        layer = layer
            .iter()
            .flat_map(|w| {
                letters.iter().map(move |l| {
                    let mut w = w.clone();
                    w.push(l.clone());
                    w
                })
            })
            .collect();
        all.extend(layer.iter().cloned());
    }
    all
}

/// Orders of the poset's subtasks that keep its precedences.
fn extensions(p: &RPoset) -> Vec<Vec<usize>> {
    fn go(p: &RPoset, placed: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if placed.len() == p.subtasks.len() {
            out.push(placed.clone());
            return;
        }
        for x in 0..p.subtasks.len() {
            let ready =
                !placed.contains(&x) && p.precedence.iter().all(|&(a, b)| b != x || placed.contains(&a));
            if ready {
                placed.push(x);
                go(p, placed, out);
                placed.pop();
            }
        }
    }
    let mut out = Vec::new();
    go(p, &mut Vec::new(), &mut out);
    out
}

/// Whether the poset's subtasks can be put on positions of `word`, each
/// inside its letter (several in one letter if their union fits), and,
/// with `ordered`, no subtask after one that must start after it.
fn done_by(p: &RPoset, word: &[Vec<u32>], ordered: bool) -> bool {
    struct Search<'a> {
        p: &'a RPoset,
        word: &'a [Vec<u32>],
        ordered: bool,
        used: Vec<Vec<u32>>,
        at: Vec<usize>,
    }
    fn go(s: &mut Search, i: usize) -> bool {
        if i == s.p.subtasks.len() {
            return !s.ordered || s.p.precedence.iter().all(|&(a, b)| s.at[a] <= s.at[b]);
        }
        for at in 0..s.word.len() {
            let mut union = s.used[at].clone();
            union.extend(&s.p.subtasks[i]);
            union.sort_unstable();
            union.dedup();
            if union.iter().all(|x| s.word[at].contains(x)) {
                let saved = std::mem::replace(&mut s.used[at], union);
                s.at[i] = at;
                if go(s, i + 1) {
                    return true;
                }
                s.used[at] = saved;
            }
        }
        false
    }
    let used = vec![Vec::new(); word.len()];
    go(&mut Search { p, word, ordered, used, at: vec![0; p.subtasks.len()] }, 0)
}

fn check(text: &str) -> Result<(), TestCaseError> {
    let mut ltl = Ltl::new();
    for p in PROPS {
        ltl.prop(p);
    }
    let f = ltl.parse(text).expect("generated formulas parse");
    let set: PosetSet = match rposets(&mut ltl, f, &Limits::default()) {
        Ok(set) => set,
        Err(_) => return Ok(()),
    };
    let reading = finite_reading(&mut ltl, f);
    for p in &set.posets {
        if p.subtasks.len() <= 6 {
            for order in extensions(p) {
                let word: Vec<Vec<u32>> = order.iter().map(|&i| p.subtasks[i].clone()).collect();
                prop_assert!(
                    accepted(&ltl, reading, &word),
                    "{text}: {p:?} allows {word:?}, which is rejected"
                );
            }
        }
    }
    if !set.bounds_hit.is_empty() {
        return Ok(());
    }
    let props = [0, 1, 2];
    for word in words(&props) {
        if !accepted(&ltl, reading, &word) {
            continue;
        }
        prop_assert!(
            set.posets.iter().any(|p| done_by(p, &word, true)),
            "{text}: accepted {word:?} does the subtasks of no R-poset in {:?} in an order it allows",
            set.posets
        );
        for p in &set.posets {
            for &(a, b) in &p.exclusion {
                let mut both: Vec<u32> = p.subtasks[a].iter().chain(&p.subtasks[b]).copied().collect();
                both.sort_unstable();
                both.dedup();
                let together = word.iter().any(|l| both.iter().all(|x| l.contains(x)));
                prop_assert!(!together, "{text}: accepted {word:?} does exclusive {both:?} together");
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 600, ..ProptestConfig::default() })]

    #[test]
    fn rposets_agree_with_direct_evaluation(text in formula()) {
        check(&text)?;
    }
}

/// Formulas where doing more frees the order: the R-poset of the larger
/// set is needed for some accepted words.
#[test]
fn larger_sets_with_fewer_orders_are_kept() {
    for text in [
        "(!b U a & F b) | (F a & F b & F c)",
        "F (a & F b) | (F b & F (c & F a))",
        "(!a U b & F a) | (F (a & F c) & F b)",
    ] {
        check(text).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn known_formulas_have_the_expected_rposets() {
    let cases: &[(&str, &str)] = &[
        ("F a & F b", "a, b"),
        ("!b U a & F b", "b, a; a<b"),
        ("F (a & F b)", "a, b; a<b"),
        ("F a & F b & G !(a & b)", "a, b; a#b"),
        ("(F a & F b) | F c", "c | a, b"),
        ("F (a & b)", "a&b"),
        ("G F a & F b", "a, b"),
        ("a U b", "b"),
        ("true", ""),
        ("F a & G !a", "none"),
        ("(!b U a & F b) | (F a & F b & F c)", "b, a; a<b | b, a, c"),
        // A larger minimal set beside a smaller one is still found.
        ("F c | (F a & F b & F d & F e)", "c | a, b, d, e"),
        ("F c | F (a & F (b & F (d & F e)))", "c | a, b, d, e; a<b; b<d; d<e"),
        // A second `i` lets `r` start before `c` is done.
        ("(!r U i) & F r & G (c -> F i) & F c", "r, i, c; i<r; c<i | r, i, i, c; i<r; c<i"),
    ];
    for (text, expected) in cases {
        let mut ltl = Ltl::new();
        let f = ltl.parse(text).unwrap();
        let set = rposets(&mut ltl, f, &Limits::default()).unwrap();
        let names = ltl.prop_names().to_vec();
        let shown: Vec<String> = set
            .posets
            .iter()
            .map(|p| {
                let name = |i: usize| {
                    p.subtasks[i].iter().map(|&x| names[x as usize].as_str()).collect::<Vec<_>>().join("&")
                };
                let mut parts = vec![(0..p.subtasks.len()).map(name).collect::<Vec<_>>().join(", ")];
                parts.extend(p.precedence.iter().map(|&(a, b)| format!("{}<{}", name(a), name(b))));
                parts.extend(p.exclusion.iter().map(|&(a, b)| format!("{}#{}", name(a), name(b))));
                parts.join("; ")
            })
            .collect();
        let shown = if shown.is_empty() { "none".to_string() } else { shown.join(" | ") };
        assert_eq!(&shown, expected, "{text}");
    }
}

#[test]
fn independent_parts_combine_without_blowing_up() {
    // Nine independent goals: one R-poset, found without a 2^9-state product.
    let mut ltl = Ltl::new();
    let text = (0..9).map(|i| format!("F t{i}")).collect::<Vec<_>>().join(" & ");
    let f = ltl.parse(&text).unwrap();
    let set = rposets(&mut ltl, f, &Limits::default()).unwrap();
    assert_eq!(set.posets.len(), 1);
    assert_eq!(set.posets[0].subtasks.len(), 9);
    assert!(set.posets[0].precedence.is_empty() && set.bounds_hit.is_empty());
}

#[test]
fn a_step_of_another_task_is_filled_by_an_independent_goal() {
    // `F (!a & X F a)` needs a step without `a` before an `a`; `F c` can be
    // that step, so solving the two apart (three subtasks) is not minimal.
    for text in ["F (!a & X F a) & F c", "F (!a & X F a) & (F c | G (a & c))"] {
        let mut ltl = Ltl::new();
        let f = ltl.parse(text).unwrap();
        let set = rposets(&mut ltl, f, &Limits::default()).unwrap();
        assert_eq!(set.posets[0].subtasks.len(), 2, "{text}: {:?}", set.posets);
    }
}

#[test]
fn an_exclusion_chain_stays_fast() {
    // Seven goals each excluded from the next: one group, one R-poset
    // with no order (the search stops once every order is allowed).
    let mut ltl = Ltl::new();
    let goals: Vec<String> = (0..7).map(|i| format!("F t{i}")).collect();
    let exclusions: Vec<String> = (0..6).map(|i| format!("G !(t{i} & t{})", i + 1)).collect();
    let f = ltl.parse(&format!("{} & {}", goals.join(" & "), exclusions.join(" & "))).unwrap();
    let set = rposets(&mut ltl, f, &Limits::default()).unwrap();
    assert_eq!(set.posets.len(), 1);
    assert!(set.posets[0].precedence.is_empty());
    assert_eq!(set.posets[0].exclusion.len(), 6);
}

#[test]
fn propositions_match_as_whole_symbols() {
    // `ext` is not `ext_sf`: ordering one says nothing of the other.
    let mut ltl = Ltl::new();
    let f = ltl.parse("!ext U ext_sf & F ext & F ext_sf_2").unwrap();
    let set = rposets(&mut ltl, f, &Limits::default()).unwrap();
    let names = ltl.prop_names();
    let p = &set.posets[0];
    let pairs: Vec<(String, String)> = p
        .precedence
        .iter()
        .map(|&(a, b)| (names[p.subtasks[a][0] as usize].clone(), names[p.subtasks[b][0] as usize].clone()))
        .collect();
    assert_eq!(pairs, vec![("ext_sf".to_string(), "ext".to_string())]);
}
