//! Properties of the LTL layer against an independent oracle: a direct,
//! recursive evaluation of the parsed tree on lasso words, written here
//! apart from the store's fixpoint evaluation. Random formulas (size up to
//! 15, five propositions) and random words `u v^ω`:
//! - the store's formula (built with simplifications) has the tree's truth;
//! - its negation normal form too;
//! - printing and parsing back gives the same formula;
//! - the TGBA translated from it, and its degeneralised Büchi automaton,
//!   accept the word exactly when it holds (the Büchi automaton is the
//!   minimal weak deterministic one when that is smaller).

use dexter_compiler::automata::{Negation, Tgba};
use dexter_compiler::ltl::eval::Lasso;
use dexter_compiler::ltl::{BinaryOp, Expr, ExprKind, Ltl, Node, UnaryOp};
use proptest::prelude::*;

const PROPS: [&str; 5] = ["a", "b", "c", "d", "e"];

fn expr() -> impl Strategy<Value = Expr> {
    let leaf = prop_oneof![
        (0..5usize).prop_map(|i| ExprKind::Prop(PROPS[i].to_string())),
        any::<bool>().prop_map(ExprKind::Bool),
    ]
    .prop_map(|kind| Expr { kind, start: 0, end: 0 });
    leaf.prop_recursive(4, 15, 2, |inner| {
        let unary =
            prop::sample::select(vec![UnaryOp::Not, UnaryOp::Next, UnaryOp::Finally, UnaryOp::Globally]);
        let binary = prop::sample::select(vec![
            BinaryOp::And,
            BinaryOp::Or,
            BinaryOp::Xor,
            BinaryOp::Implies,
            BinaryOp::Equiv,
            BinaryOp::Until,
            BinaryOp::Release,
            BinaryOp::WeakUntil,
            BinaryOp::StrongRelease,
        ]);
        prop_oneof![
            (unary, inner.clone()).prop_map(|(op, x)| ExprKind::Unary(op, Box::new(x))),
            (binary, inner.clone(), inner).prop_map(|(op, a, b)| ExprKind::Binary(
                op,
                Box::new(a),
                Box::new(b)
            )),
        ]
        .prop_map(|kind| Expr { kind, start: 0, end: 0 })
    })
}

/// Letters as bit sets over the five propositions.
fn lasso() -> impl Strategy<Value = (Vec<u8>, Vec<u8>)> {
    (proptest::collection::vec(0..32u8, 0..4), proptest::collection::vec(0..32u8, 1..4))
}

/// The oracle: truth of `e` at position `i` of the word `letters` whose
/// position after the last is `loop_start`. Until-like operators look at
/// the next `letters.len()` positions, which cover every position the
/// suffix from `i` ever reaches.
fn holds(e: &Expr, letters: &[u8], loop_start: usize, i: usize) -> bool {
    let next = |j: usize| if j + 1 < letters.len() { j + 1 } else { loop_start };
    // The positions i, next(i), ... until they repeat: one full orbit.
    let orbit = || {
        let mut positions = vec![i];
        let mut j = next(i);
        while !positions.contains(&j) {
            positions.push(j);
            j = next(j);
        }
        positions
    };
    let until = |a: &dyn Fn(usize) -> bool, b: &dyn Fn(usize) -> bool| {
        for j in orbit() {
            if b(j) {
                return true;
            }
            if !a(j) {
                return false;
            }
        }
        false
    };
    let always = |a: &dyn Fn(usize) -> bool| orbit().into_iter().all(a);
    fn at<'a>(x: &'a Expr, letters: &'a [u8], loop_start: usize) -> impl Fn(usize) -> bool + 'a {
        move |j| holds(x, letters, loop_start, j)
    }
    let at = |x| at(x, letters, loop_start);
    match &e.kind {
        ExprKind::Bool(v) => *v,
        ExprKind::Prop(p) => letters[i] >> PROPS.iter().position(|q| q == p).unwrap() & 1 == 1,
        ExprKind::Unary(op, x) => match op {
            UnaryOp::Not => !at(x)(i),
            UnaryOp::Next => at(x)(next(i)),
            UnaryOp::Finally => orbit().into_iter().any(at(x)),
            UnaryOp::Globally => always(&at(x)),
        },
        ExprKind::Binary(op, a, b) => {
            let (fa, fb) = (at(a), at(b));
            match op {
                BinaryOp::And => fa(i) && fb(i),
                BinaryOp::Or => fa(i) || fb(i),
                BinaryOp::Xor => fa(i) != fb(i),
                BinaryOp::Implies => !fa(i) || fb(i),
                BinaryOp::Equiv => fa(i) == fb(i),
                BinaryOp::Until => until(&fa, &fb),
                BinaryOp::WeakUntil => until(&fa, &fb) || always(&fa),
                // a R b: b holds up to and including the first a, or forever.
                BinaryOp::Release => !until(&|j| !fa(j), &|j| !fb(j)),
                // a M b: a R b, and a does happen.
                BinaryOp::StrongRelease => until(&fb, &|j| fa(j) && fb(j)),
            }
        }
    }
}

fn word(ltl: &mut Ltl, prefix: &[u8], cycle: &[u8]) -> Lasso {
    let ids: Vec<u32> = PROPS
        .iter()
        .map(|p| {
            let f = ltl.prop(p);
            match ltl.node(f) {
                Node::Prop(i) => *i,
                _ => unreachable!(),
            }
        })
        .collect();
    let letter = |bits: &u8| (0..5).filter(|k| bits >> k & 1 == 1).map(|k| ids[k]).collect();
    Lasso { prefix: prefix.iter().map(letter).collect(), cycle: cycle.iter().map(letter).collect() }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    #[test]
    fn store_nnf_and_printing_agree_with_the_oracle(e in expr(), (prefix, cycle) in lasso()) {
        let mut ltl = Ltl::new();
        let w = word(&mut ltl, &prefix, &cycle);
        let letters: Vec<u8> = prefix.iter().chain(&cycle).copied().collect();
        let expected = holds(&e, &letters, prefix.len(), 0);
        let f = ltl.from_expr(&e);
        prop_assert_eq!(ltl.eval(f, &w), expected, "{}", ltl.display(f));
        let n = ltl.nnf(f);
        prop_assert_eq!(ltl.eval(n, &w), expected, "nnf {}", ltl.display(n));
        let printed = ltl.display(f);
        prop_assert_eq!(ltl.parse(&printed).unwrap(), f, "printed {}", printed);
        let tgba = Tgba::from_ltl(&mut ltl, f, 10_000).unwrap();
        prop_assert_eq!(tgba.accepts(&w), expected, "automaton of {} ({} states)", printed, tgba.states.len());
        let buchi = tgba.to_buchi(&mut ltl, f);
        prop_assert_eq!(buchi.tgba.accepts(&w), expected, "Büchi automaton of {}", printed);
    }
}

/// `e` with its propositions renamed into `props` (by index, modulo).
fn rename(e: &Expr, props: &[&str]) -> Expr {
    let kind = match &e.kind {
        ExprKind::Prop(p) => {
            let i = PROPS.iter().position(|q| q == p).unwrap_or(0);
            ExprKind::Prop(props[i % props.len()].to_string())
        }
        ExprKind::Unary(op, x) => ExprKind::Unary(*op, Box::new(rename(x, props))),
        ExprKind::Binary(op, a, b) => {
            ExprKind::Binary(*op, Box::new(rename(a, props)), Box::new(rename(b, props)))
        }
        other => other.clone(),
    };
    Expr { kind, start: e.start, end: e.end }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, ..ProptestConfig::default() })]

    /// Conjunctions of parts over disjoint propositions are translated
    /// part by part and composed by the product: the same oracle holds.
    #[test]
    fn products_of_independent_parts_agree_with_the_oracle(
        x in expr(), y in expr(), z in expr(), (prefix, cycle) in lasso(),
    ) {
        let parts = [rename(&x, &["a", "b"]), rename(&y, &["c", "d"]), rename(&z, &["e"])];
        let both = |a: Expr, b: Expr| Expr { kind: ExprKind::Binary(BinaryOp::And, Box::new(a), Box::new(b)), start: 0, end: 0 };
        let [a, b, c] = parts;
        let e = both(both(a, b), c);
        let mut ltl = Ltl::new();
        let w = word(&mut ltl, &prefix, &cycle);
        let letters: Vec<u8> = prefix.iter().chain(&cycle).copied().collect();
        let expected = holds(&e, &letters, prefix.len(), 0);
        let f = ltl.from_expr(&e);
        let tgba = Tgba::from_ltl(&mut ltl, f, 10_000).unwrap();
        prop_assert_eq!(tgba.accepts(&w), expected, "automaton of {}", ltl.display(f));
        let buchi = tgba.to_buchi(&mut ltl, f);
        prop_assert_eq!(buchi.tgba.accepts(&w), expected, "Büchi automaton of {}", ltl.display(f));
    }
}

#[test]
fn every_benchmark_formula_parses_and_round_trips() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/bench/ltl");
    // CI always has shared/ beside the clone; elsewhere it may be absent.
    let Ok(entries) = std::fs::read_dir(&dir) else {
        assert!(std::env::var_os("CI").is_none(), "{} is missing", dir.display());
        eprintln!("no {}: skipped", dir.display());
        return;
    };
    let mut count = 0;
    for entry in entries {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "ltl") {
            continue;
        }
        for line in std::fs::read_to_string(&path).unwrap().lines().filter(|l| !l.trim().is_empty()) {
            let mut ltl = Ltl::new();
            let f = ltl.parse(line).unwrap_or_else(|e| panic!("{}: {line}: {e:?}", path.display()));
            let printed = ltl.display(f);
            assert_eq!(ltl.parse(&printed).unwrap(), f, "{line} printed as {printed}");
            count += 1;
        }
    }
    assert!(count > 100, "{count} formulas");
}

/// Büchi state counts that Spot 2.12.1 (`ltl2tgba -B`) also reaches, or
/// betters, each through a different reduction: the minimal weak
/// deterministic automaton of an obligation, the order of acceptance sets
/// in degeneralisation, merging states the negation allows (the last: 4
/// states, where Spot has 5 and LTL2BA 6).
#[test]
fn buchi_automata_as_small_as_spots() {
    for (text, states) in [
        ("F p1 | G p2", 3),
        ("(X p0 U p1) | !X(p0 U (p0 & p1))", 1),
        ("F p0 -> (!p1 U p0)", 3),
        ("G(p0 -> (F p1 -> (!p1 U (p2 | (!p1 & p3 & X(!p1 U p4))))))", 3),
        ("G(p0 -> F(p1 & X F p2))", 5),
        ("G(p0 -> F(p1 & !p2 & X(!p2 U p3)))", 5),
        ("(G F p1 & G F p0) -> G F p2", 4),
    ] {
        let mut ltl = Ltl::new();
        let f = ltl.parse(text).unwrap();
        let buchi = Tgba::from_ltl(&mut ltl, f, 10_000).unwrap().to_buchi(&mut ltl, f);
        assert_eq!(buchi.tgba.states.len(), states, "{text}");
    }
}

#[test]
fn absorption_keeps_conjunctions_of_recurrences_small() {
    let mut ltl = Ltl::new();
    let text: Vec<String> = (0..12).map(|i| format!("G F p{i}")).collect();
    let f = ltl.parse(&text.join(" & ")).unwrap();
    let tgba = Tgba::from_ltl(&mut ltl, f, 10_000).unwrap();
    assert_eq!((tgba.states.len(), tgba.acceptance_sets), (1, 12));
    let f = ltl.parse("F a & G F a").unwrap();
    assert_eq!(ltl.display(f), "G F a");
    let f = ltl.parse("a | G a").unwrap();
    assert_eq!(ltl.display(f), "a");
}

#[test]
fn a_mission_of_rules_over_their_own_propositions_is_translated_part_by_part() {
    use dexter_compiler::automata::product::independent_parts;
    let mut ltl = Ltl::new();
    let f = ltl
        .parse(
            "(G F exp) & G(insp & (fire -> F ext) & (hm -> F res)) & G((lf & sf) -> F(ext_sf & F ext_lf)) \
             & G(hm -> X !fire)",
        )
        .unwrap();
    let f = ltl.nnf(f);
    let parts: Vec<String> = independent_parts(&mut ltl, f).iter().map(|&p| ltl.display(p)).collect();
    // `hm` ties the last rule to the second; `ext` is not `ext_sf`.
    assert_eq!(parts.len(), 3, "{parts:?}");
    assert!(parts.iter().any(|p| p.contains("insp") && p.contains("X !fire")), "{parts:?}");
    let tgba = Tgba::from_ltl(&mut ltl, f, 10_000).unwrap();
    let sets: usize = ["G F exp", "G((lf & sf) -> F(ext_sf & F ext_lf))"]
        .iter()
        .map(|text| {
            let g = ltl.parse(text).unwrap();
            Tgba::from_ltl(&mut ltl, g, 10_000).unwrap().acceptance_sets
        })
        .sum();
    assert!(tgba.acceptance_sets > sets, "the parts' sets side by side");
}

/// The first of `words` on which `automaton` and the oracle disagree.
fn misread(
    e: &Expr,
    ltl: &mut Ltl,
    automaton: &Tgba,
    words: &[(Vec<u8>, Vec<u8>)],
) -> Option<(Vec<u8>, Vec<u8>)> {
    words
        .iter()
        .find(|(prefix, cycle)| {
            let w = word(ltl, prefix, cycle);
            let letters: Vec<u8> = prefix.iter().chain(cycle).copied().collect();
            automaton.accepts(&w) != holds(e, &letters, prefix.len(), 0)
        })
        .cloned()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 600, ..ProptestConfig::default() })]

    /// The minimal weak deterministic automaton, where a formula has one,
    /// accepts exactly the words where the formula holds, and reads each
    /// letter one way. (Debug builds also check a syntactic obligation's
    /// automaton against the formula's negation.)
    #[test]
    fn minimal_weak_automata_agree_with_the_oracle(
        e in expr(), words in proptest::collection::vec(lasso(), 24),
    ) {
        let mut ltl = Ltl::new();
        let f = ltl.from_expr(&e);
        let tgba = Tgba::from_ltl(&mut ltl, f, 10_000).unwrap();
        let Some(weak) = dexter_compiler::automata::weak::minimal(&tgba.degeneralize(), &mut ltl, &mut Negation::of(f)) else {
            return Ok(());
        };
        prop_assert_eq!(misread(&e, &mut ltl, &weak.tgba, &words), None, "weak automaton of {}", ltl.display(f));
        for letter in 0..32u8 {
            let w = word(&mut ltl, &[], &[letter]);
            for state in 0..weak.tgba.states.len() {
                let moves = weak.tgba.edges.iter().filter(|e| e.from == state && e.label.holds(&w.cycle[0])).count();
                prop_assert!(moves <= 1, "state {} of {} reads a letter two ways", state, ltl.display(f));
            }
        }
    }

    /// Merging Büchi states that the negation's automaton allows keeps the
    /// language: the merged automaton accepts exactly the words where the
    /// formula holds.
    #[test]
    fn merged_automata_agree_with_the_oracle(
        e in expr(), words in proptest::collection::vec(lasso(), 24),
    ) {
        let mut ltl = Ltl::new();
        let f = ltl.from_expr(&e);
        let buchi = Tgba::from_ltl(&mut ltl, f, 10_000).unwrap().degeneralize();
        let merged = dexter_compiler::automata::merge::merged(buchi, &mut ltl, &mut Negation::of(f));
        prop_assert_eq!(misread(&e, &mut ltl, &merged.tgba, &words), None, "merged automaton of {}", ltl.display(f));
    }
}

/// The paper's mission formula: seven response rules over twelve
/// propositions, in four independent parts.
const PAPER_FORMULA: &str = "(G F exp) & G(insp & (fire -> F ext) & (hm -> F res) & ((hm & fire) -> F(res & F ext))) \
    & G((lf & sf) -> F(ext_sf & F ext_lf)) & G((shm & mhm) -> F(res_shm & F res_mhm))";

/// Too large for the simulation once degeneralised, the paper's formula
/// is as small as the order of its acceptance sets makes it: counted part
/// by part, 512 states, where the order of the formula gives 608 and
/// LTL2BA 576.
#[test]
fn the_papers_formula_degeneralises_in_the_order_its_parts_predict() {
    let mut ltl = Ltl::new();
    let f = ltl.parse(PAPER_FORMULA).unwrap();
    let tgba = Tgba::from_ltl(&mut ltl, f, 50_000).unwrap();
    assert_eq!((tgba.states.len(), tgba.acceptance_sets), (128, 8));
    assert_eq!(tgba.to_buchi(&mut ltl, f).tgba.states.len(), 512);
}

/// Automata large enough for the reductions' size limits to matter (the
/// Büchi automata of these were too large to simulate before their
/// redundant edges were left out) agree with the store's evaluation on
/// random words, biased per proposition so that both answers occur.
#[test]
fn large_automata_agree_with_evaluation_on_random_words() {
    let formulas = [
        "(GFp1 | FGp2) & (GFp2 | FGp3) & (GFp3 | FGp4) & (GFp4 | FGp5) & (GFp5 | FGp6) & (GFp6 | FGp7)",
        "(G F exp) & G(insp & (fire -> F ext) & (hm -> F res) & ((hm & fire) -> F(res & F ext))) \
         & G((lf & sf) -> F(ext_sf & F ext_lf))",
        PAPER_FORMULA,
    ];
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut random = move |below: u64| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed % below
    };
    for text in formulas {
        let mut ltl = Ltl::new();
        let f = ltl.parse(text).unwrap();
        let tgba = Tgba::from_ltl(&mut ltl, f, 50_000).unwrap();
        let buchi = tgba.to_buchi(&mut ltl, f);
        let props = ltl.prop_names().len() as u32;
        let mut answers = [0usize; 2];
        for _ in 0..800 {
            let odds: Vec<u64> = (0..props).map(|_| [1, 5, 9][random(3) as usize]).collect();
            let (prefix_len, cycle_len) = (random(4), 1 + random(4));
            let mut letters: Vec<Vec<u32>> = (0..prefix_len + cycle_len)
                .map(|_| (0..props).filter(|&p| random(10) < odds[p as usize]).collect())
                .collect();
            let cycle = letters.split_off(prefix_len as usize);
            let w = Lasso { prefix: letters, cycle };
            let expected = ltl.eval(f, &w);
            answers[usize::from(expected)] += 1;
            assert_eq!(tgba.accepts(&w), expected, "TGBA of {text} on {w:?}");
            assert_eq!(buchi.tgba.accepts(&w), expected, "Büchi automaton of {text} on {w:?}");
        }
        assert!(answers[0] > 20 && answers[1] > 20, "{text}: answers {answers:?}");
    }
}
