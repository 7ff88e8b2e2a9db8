//! Property: a formula printed with the precedence the README documents
//! (loosest first: `implies` (right), `or`, `and`, `until`/`before` (right),
//! then the prefix words) parses back to the same tree. The printer and the
//! expected trees are written here, apart from the grammar, so they are an
//! independent statement of the precedence rules.

use dexter_compiler::model::{Formula, TaskAtom, TaskId};
use dexter_compiler::workspace::MemoryFileSystem;
use proptest::prelude::*;

#[derive(Clone, Debug)]
enum Tree {
    Task(u32),
    Bool(bool),
    Unary(&'static str, Box<Tree>),
    Binary(&'static str, Box<Tree>, Box<Tree>),
}

fn tree() -> impl Strategy<Value = Tree> {
    let leaf = prop_oneof![(0..4u32).prop_map(Tree::Task), any::<bool>().prop_map(Tree::Bool)];
    leaf.prop_recursive(5, 40, 2, |inner| {
        prop_oneof![
            (prop::sample::select(vec!["always", "eventually", "next", "not", "never"]), inner.clone())
                .prop_map(|(op, t)| Tree::Unary(op, Box::new(t))),
            (prop::sample::select(vec!["implies", "or", "and", "until", "before"]), inner.clone(), inner)
                .prop_map(|(op, a, b)| Tree::Binary(op, Box::new(a), Box::new(b))),
        ]
    })
}

fn level(tree: &Tree) -> u8 {
    match tree {
        Tree::Binary("implies", ..) => 1,
        Tree::Binary("or", ..) => 2,
        Tree::Binary("and", ..) => 3,
        Tree::Binary(..) => 4,
        Tree::Unary(..) => 5,
        _ => 6,
    }
}

fn print(tree: &Tree) -> String {
    let wrap = |t: &Tree, min: u8| if level(t) < min { format!("({})", print(t)) } else { print(t) };
    match tree {
        Tree::Task(i) => format!("t{i}"),
        Tree::Bool(b) => b.to_string(),
        Tree::Unary(op, t) => format!("{op} {}", wrap(t, 5)),
        Tree::Binary(op, a, b) => {
            let l = level(tree);
            let right_assoc = matches!(*op, "implies" | "until" | "before");
            let (left_min, right_min) = if right_assoc { (l + 1, l) } else { (l, l + 1) };
            format!("{} {op} {}", wrap(a, left_min), wrap(b, right_min))
        }
    }
}

fn expected(tree: &Tree) -> Formula {
    let b = Box::new;
    match tree {
        Tree::Task(i) => Formula::Task(TaskAtom { task: TaskId(*i), args: vec![] }),
        Tree::Bool(v) => Formula::Bool(*v),
        Tree::Unary(op, t) => {
            let t = expected(t);
            match *op {
                "always" => Formula::Always(b(t)),
                "eventually" => Formula::Eventually(b(t)),
                "next" => Formula::Next(b(t)),
                "not" => Formula::Not(b(t)),
                _ => Formula::Always(b(Formula::Not(b(t)))),
            }
        }
        Tree::Binary(op, x, y) => {
            let (x, y) = (expected(x), expected(y));
            match *op {
                "implies" => Formula::Implies(b(x), b(y)),
                "or" => Formula::Or(b(x), b(y)),
                "and" => Formula::And(b(x), b(y)),
                "until" => Formula::Until(b(x), b(y)),
                _ => Formula::Until(b(Formula::Not(b(y))), b(x)),
            }
        }
    }
}

fn goal_of(text: &str) -> Formula {
    let mut fs = MemoryFileSystem::new();
    let source = format!("task t0\ntask t1\ntask t2\ntask t3\nmission {{\n    {text}\n}}\n");
    fs.insert("m.dx", source);
    let outcome = dexter_compiler::check_files(&fs, &["m.dx".into()]);
    assert!(outcome.diagnostics.is_empty(), "{text}: {:?}", outcome.diagnostics);
    let model = outcome.models[0].1.clone().expect("model");
    model.mission.expect("mission").goals.remove(0)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn printed_formulas_parse_back_to_the_same_tree(tree in tree()) {
        let text = print(&tree);
        prop_assert_eq!(goal_of(&text), expected(&tree), "{}", text);
    }
}

#[test]
fn raw_ltl_and_words_agree() {
    let pairs = [
        ("always eventually t0", "G F t0"),
        ("t0 until t1 until t2", "t0 U (t1 U t2)"),
        ("not t0 and t1 or t2", "(!t0 & t1) | t2"),
        ("t0 implies t1 implies t2", "t0 -> (t1 -> t2)"),
        ("never t3", "G !t3"),
        ("t0 before t1", "!t1 U t0"),
    ];
    for (words, ltl) in pairs {
        assert_eq!(goal_of(words), goal_of(&format!("ltl \"{ltl}\"")), "{words} vs {ltl}");
    }
}
