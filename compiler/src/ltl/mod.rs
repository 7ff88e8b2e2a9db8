//! LTL formulas: Spot's syntax ([`parse`]), a hash-consed store ([`Ltl`])
//! whose constructors apply the standard simplifications, negation normal
//! form, printing in Spot's syntax, and evaluation on lasso words
//! ([`eval`]).
//!
//! Invariant: a formula is identified by its [`Formula`] id; equal formulas
//! built in one store have equal ids, and `&`/`|` operands are kept sorted
//! by id and free of duplicates, so structure never depends on hash order.

pub mod eval;
pub mod hierarchy;
pub mod lower;
pub mod parse;
pub mod simplify;

use rustc_hash::FxHashMap as HashMap;

pub use parse::{BinaryOp, Expr, ExprKind, LtlError, UnaryOp};

/// A formula in an [`Ltl`] store.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Formula(u32);

impl Formula {
    /// The formula's position in its store (stable for the store's life).
    pub fn index(self) -> u32 {
        self.0
    }
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    True,
    False,
    /// An atomic proposition, by index into the store's names.
    Prop(u32),
    Not(Formula),
    Next(Formula),
    Finally(Formula),
    Globally(Formula),
    /// At least two operands, sorted, no duplicates.
    And(Vec<Formula>),
    Or(Vec<Formula>),
    Xor(Formula, Formula),
    Implies(Formula, Formula),
    Equiv(Formula, Formula),
    Until(Formula, Formula),
    Release(Formula, Formula),
    WeakUntil(Formula, Formula),
    StrongRelease(Formula, Formula),
}

/// A store of hash-consed formulas over named propositions.
#[derive(Debug, Default)]
pub struct Ltl {
    nodes: Vec<Node>,
    ids: HashMap<Node, Formula>,
    props: Vec<String>,
    prop_ids: HashMap<String, u32>,
}

impl Ltl {
    pub fn new() -> Self {
        let mut ltl = Ltl::default();
        ltl.intern(Node::True);
        ltl.intern(Node::False);
        ltl
    }

    fn intern(&mut self, node: Node) -> Formula {
        if let Some(&id) = self.ids.get(&node) {
            return id;
        }
        let id = Formula(self.nodes.len() as u32);
        self.nodes.push(node.clone());
        self.ids.insert(node, id);
        id
    }

    pub fn node(&self, f: Formula) -> &Node {
        &self.nodes[f.0 as usize]
    }

    /// How many distinct formulas the store holds.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    pub fn prop_names(&self) -> &[String] {
        &self.props
    }

    pub fn tt(&self) -> Formula {
        Formula(0)
    }

    pub fn ff(&self) -> Formula {
        Formula(1)
    }

    pub fn boolean(&self, value: bool) -> Formula {
        if value { self.tt() } else { self.ff() }
    }

    /// The operands of a top-level `&`, or the formula itself.
    pub fn conjuncts(&self, f: Formula) -> Vec<Formula> {
        match self.node(f) {
            Node::And(operands) => operands.clone(),
            _ => vec![f],
        }
    }

    /// The index of a proposition the store has seen, without adding it.
    pub fn prop_index(&self, name: &str) -> Option<u32> {
        self.prop_ids.get(name).copied()
    }

    pub fn prop(&mut self, name: &str) -> Formula {
        let index = match self.prop_ids.get(name) {
            Some(&i) => i,
            None => {
                let i = self.props.len() as u32;
                self.props.push(name.to_string());
                self.prop_ids.insert(name.to_string(), i);
                i
            }
        };
        self.intern(Node::Prop(index))
    }

    pub fn not(&mut self, f: Formula) -> Formula {
        match *self.node(f) {
            Node::True => self.ff(),
            Node::False => self.tt(),
            Node::Not(g) => g,
            _ => self.intern(Node::Not(f)),
        }
    }

    pub fn next(&mut self, f: Formula) -> Formula {
        match self.node(f) {
            Node::True | Node::False => f,
            _ => self.intern(Node::Next(f)),
        }
    }

    pub fn finally(&mut self, f: Formula) -> Formula {
        match *self.node(f) {
            Node::True | Node::False | Node::Finally(_) => f,
            // F G F a = G F a
            Node::Globally(g) if matches!(self.node(g), Node::Finally(_)) => f,
            _ => self.intern(Node::Finally(f)),
        }
    }

    pub fn globally(&mut self, f: Formula) -> Formula {
        match *self.node(f) {
            Node::True | Node::False | Node::Globally(_) => f,
            // G F G a = F G a
            Node::Finally(g) if matches!(self.node(g), Node::Globally(_)) => f,
            _ => self.intern(Node::Globally(f)),
        }
    }

    pub fn and(&mut self, a: Formula, b: Formula) -> Formula {
        self.and_all([a, b])
    }

    pub fn or(&mut self, a: Formula, b: Formula) -> Formula {
        self.or_all([a, b])
    }

    /// The conjunction of all; `true` for none.
    pub fn and_all(&mut self, operands: impl IntoIterator<Item = Formula>) -> Formula {
        self.associative(operands, true)
    }

    /// The disjunction of all; `false` for none.
    pub fn or_all(&mut self, operands: impl IntoIterator<Item = Formula>) -> Formula {
        self.associative(operands, false)
    }

    fn associative(&mut self, operands: impl IntoIterator<Item = Formula>, is_and: bool) -> Formula {
        let (unit, zero) = if is_and { (self.tt(), self.ff()) } else { (self.ff(), self.tt()) };
        let mut flat = Vec::new();
        for f in operands {
            match self.node(f) {
                Node::And(fs) if is_and => flat.extend(fs.iter().copied()),
                Node::Or(fs) if !is_and => flat.extend(fs.iter().copied()),
                _ if f == unit => {}
                _ if f == zero => return zero,
                _ => flat.push(f),
            }
        }
        flat.sort_unstable();
        flat.dedup();
        // a & !a = false, a | !a = true
        if flat.iter().any(|&f| matches!(self.node(f), Node::Not(g) if flat.binary_search(g).is_ok())) {
            return zero;
        }
        // Absorption by `G`: `G x` implies `x`, and `G F y` implies `F y`.
        // So `x & G x = G x`, `F y & G F y = G F y`; dually `x | G x = x`,
        // `F y | G F y = F y`.
        let implied_by_globally =
            |ltl: &Self, f: Formula, g: Formula| matches!(*ltl.node(g), Node::Globally(x) if x == f);
        let before = flat.clone();
        flat.retain(|&f| {
            let strong = before.iter().any(|&g| g != f && implied_by_globally(self, f, g));
            // In a conjunction drop the weaker operand, in a disjunction the stronger.
            if is_and {
                !strong
            } else {
                !before.iter().any(|&weak| weak != f && implied_by_globally(self, weak, f))
            }
        });
        match flat.len() {
            0 => unit,
            1 => flat[0],
            _ if is_and => self.intern(Node::And(flat)),
            _ => self.intern(Node::Or(flat)),
        }
    }

    pub fn implies(&mut self, a: Formula, b: Formula) -> Formula {
        match (self.node(a), self.node(b)) {
            (Node::True, _) => b,
            (Node::False, _) | (_, Node::True) => self.tt(),
            (_, Node::False) => self.not(a),
            _ if a == b => self.tt(),
            _ => self.intern(Node::Implies(a, b)),
        }
    }

    pub fn equiv(&mut self, a: Formula, b: Formula) -> Formula {
        let (a, b) = (a.min(b), a.max(b));
        match (self.node(a), self.node(b)) {
            _ if a == b => self.tt(),
            (Node::True, _) => b,
            (Node::False, _) => self.not(b),
            _ => self.intern(Node::Equiv(a, b)),
        }
    }

    pub fn xor(&mut self, a: Formula, b: Formula) -> Formula {
        let (a, b) = (a.min(b), a.max(b));
        match (self.node(a), self.node(b)) {
            _ if a == b => self.ff(),
            (Node::False, _) => b,
            (Node::True, _) => self.not(b),
            _ => self.intern(Node::Xor(a, b)),
        }
    }

    pub fn until(&mut self, a: Formula, b: Formula) -> Formula {
        match (self.node(a), self.node(b)) {
            (_, Node::True | Node::False) => b,
            (Node::False, _) => b,
            (Node::True, _) => self.finally(b),
            _ if a == b => a,
            _ => self.intern(Node::Until(a, b)),
        }
    }

    pub fn release(&mut self, a: Formula, b: Formula) -> Formula {
        match (self.node(a), self.node(b)) {
            (_, Node::True | Node::False) => b,
            (Node::True, _) => b,
            (Node::False, _) => self.globally(b),
            _ if a == b => a,
            _ => self.intern(Node::Release(a, b)),
        }
    }

    pub fn weak_until(&mut self, a: Formula, b: Formula) -> Formula {
        match (self.node(a), self.node(b)) {
            (_, Node::True) | (Node::True, _) => self.tt(),
            (Node::False, _) => b,
            (_, Node::False) => self.globally(a),
            _ if a == b => a,
            _ => self.intern(Node::WeakUntil(a, b)),
        }
    }

    pub fn strong_release(&mut self, a: Formula, b: Formula) -> Formula {
        match (self.node(a), self.node(b)) {
            (_, Node::False) | (Node::False, _) => self.ff(),
            (Node::True, _) => b,
            (_, Node::True) => self.finally(a),
            _ if a == b => a,
            _ => self.intern(Node::StrongRelease(a, b)),
        }
    }

    /// Builds a parsed formula in this store.
    pub fn from_expr(&mut self, expr: &Expr) -> Formula {
        match &expr.kind {
            ExprKind::Bool(b) => self.boolean(*b),
            ExprKind::Prop(name) => self.prop(name),
            ExprKind::Unary(op, x) => {
                let x = self.from_expr(x);
                match op {
                    UnaryOp::Not => self.not(x),
                    UnaryOp::Next => self.next(x),
                    UnaryOp::Finally => self.finally(x),
                    UnaryOp::Globally => self.globally(x),
                }
            }
            ExprKind::Binary(op, a, b) => {
                let (a, b) = (self.from_expr(a), self.from_expr(b));
                self.binary(*op, a, b)
            }
        }
    }

    pub fn binary(&mut self, op: BinaryOp, a: Formula, b: Formula) -> Formula {
        match op {
            BinaryOp::And => self.and(a, b),
            BinaryOp::Or => self.or(a, b),
            BinaryOp::Xor => self.xor(a, b),
            BinaryOp::Implies => self.implies(a, b),
            BinaryOp::Equiv => self.equiv(a, b),
            BinaryOp::Until => self.until(a, b),
            BinaryOp::Release => self.release(a, b),
            BinaryOp::WeakUntil => self.weak_until(a, b),
            BinaryOp::StrongRelease => self.strong_release(a, b),
        }
    }

    /// Parses Spot's syntax into this store.
    pub fn parse(&mut self, text: &str) -> Result<Formula, LtlError> {
        Ok(self.from_expr(&parse::parse(text)?))
    }

    /// Negation normal form: negations only on propositions; `->`, `<->`
    /// and `xor` rewritten with `&`, `|`, `!`. Temporal operators stay
    /// (`! F a` is `G !a`, `! (a U b)` is `!a R !b`, ...).
    pub fn nnf(&mut self, f: Formula) -> Formula {
        let mut memo = HashMap::default();
        self.nnf_memo(f, false, &mut memo)
    }

    fn nnf_memo(
        &mut self,
        f: Formula,
        negate: bool,
        memo: &mut HashMap<(Formula, bool), Formula>,
    ) -> Formula {
        if let Some(&done) = memo.get(&(f, negate)) {
            return done;
        }
        let mut go = |ltl: &mut Self, g: Formula, n: bool| ltl.nnf_memo(g, n, memo);
        let result = match self.node(f).clone() {
            Node::True | Node::False => self.boolean((f == self.tt()) != negate),
            Node::Prop(_) => {
                if negate {
                    self.not(f)
                } else {
                    f
                }
            }
            Node::Not(g) => go(self, g, !negate),
            Node::Next(g) => {
                let g = go(self, g, negate);
                self.next(g)
            }
            Node::Finally(g) => {
                let g = go(self, g, negate);
                if negate { self.globally(g) } else { self.finally(g) }
            }
            Node::Globally(g) => {
                let g = go(self, g, negate);
                if negate { self.finally(g) } else { self.globally(g) }
            }
            Node::And(fs) | Node::Or(fs) => {
                let is_and = matches!(self.node(f), Node::And(_));
                let parts: Vec<Formula> = fs.iter().map(|&g| go(self, g, negate)).collect();
                if is_and != negate { self.and_all(parts) } else { self.or_all(parts) }
            }
            Node::Implies(a, b) => {
                // a -> b = !a | b; negated: a & !b
                let (na, b2) = (go(self, a, !negate), go(self, b, negate));
                if negate { self.and(na, b2) } else { self.or(na, b2) }
            }
            Node::Equiv(a, b) | Node::Xor(a, b) => {
                // a <-> b = (a & b) | (!a & !b); xor is its negation.
                let positive = matches!(self.node(f), Node::Equiv(..)) != negate;
                let (pa, pb) = (go(self, a, false), go(self, b, false));
                let (na, nb) = (go(self, a, true), go(self, b, true));
                let (both, neither) = if positive {
                    (self.and(pa, pb), self.and(na, nb))
                } else {
                    (self.and(pa, nb), self.and(na, pb))
                };
                self.or(both, neither)
            }
            Node::Until(a, b) | Node::Release(a, b) | Node::WeakUntil(a, b) | Node::StrongRelease(a, b) => {
                let (a2, b2) = (go(self, a, negate), go(self, b, negate));
                // Duals: !(a U b) = !a R !b, !(a W b) = !a M !b.
                match (self.node(f).clone(), negate) {
                    (Node::Until(..), false) | (Node::Release(..), true) => self.until(a2, b2),
                    (Node::Release(..), false) | (Node::Until(..), true) => self.release(a2, b2),
                    (Node::WeakUntil(..), false) | (Node::StrongRelease(..), true) => self.weak_until(a2, b2),
                    _ => self.strong_release(a2, b2),
                }
            }
        };
        memo.insert((f, negate), result);
        result
    }

    /// The formula in Spot's syntax, with the fewest parentheses its
    /// precedence needs; it parses back to the same formula.
    pub fn display(&self, f: Formula) -> String {
        let mut out = String::new();
        self.write(f, 0, &mut out);
        out
    }

    fn level(&self, f: Formula) -> u8 {
        match self.node(f) {
            Node::Implies(..) | Node::Equiv(..) => 1,
            Node::Or(_) => 2,
            Node::Xor(..) => 3,
            Node::And(_) => 4,
            Node::Until(..) | Node::Release(..) | Node::WeakUntil(..) | Node::StrongRelease(..) => 5,
            Node::Not(_) | Node::Next(_) | Node::Finally(_) | Node::Globally(_) => 6,
            _ => 7,
        }
    }

    fn write(&self, f: Formula, min_level: u8, out: &mut String) {
        let level = self.level(f);
        let parens = level < min_level;
        if parens {
            out.push('(');
        }
        let binary = |out: &mut String, a: Formula, op: &str, b: Formula, right_assoc: bool| {
            let (la, lb) = if right_assoc { (level + 1, level) } else { (level, level + 1) };
            self.write(a, la, out);
            out.push_str(op);
            self.write(b, lb, out);
        };
        match self.node(f) {
            Node::True => out.push_str("true"),
            Node::False => out.push_str("false"),
            Node::Prop(i) => write_prop(&self.props[*i as usize], out),
            Node::Not(g) | Node::Next(g) | Node::Finally(g) | Node::Globally(g) => {
                out.push_str(match self.node(f) {
                    Node::Not(_) => "!",
                    Node::Next(_) => "X ",
                    Node::Finally(_) => "F ",
                    _ => "G ",
                });
                self.write(*g, 6, out);
            }
            Node::And(fs) | Node::Or(fs) => {
                let op = if matches!(self.node(f), Node::And(_)) { " & " } else { " | " };
                for (i, g) in fs.iter().enumerate() {
                    if i > 0 {
                        out.push_str(op);
                    }
                    self.write(*g, level + 1, out);
                }
            }
            Node::Xor(a, b) => binary(out, *a, " xor ", *b, false),
            Node::Implies(a, b) => binary(out, *a, " -> ", *b, true),
            Node::Equiv(a, b) => binary(out, *a, " <-> ", *b, true),
            Node::Until(a, b) => binary(out, *a, " U ", *b, true),
            Node::Release(a, b) => binary(out, *a, " R ", *b, true),
            Node::WeakUntil(a, b) => binary(out, *a, " W ", *b, true),
            Node::StrongRelease(a, b) => binary(out, *a, " M ", *b, true),
        }
        if parens {
            out.push(')');
        }
    }

    /// Subformulas of `f`, each once, operands before the formulas using
    /// them.
    pub fn subformulas(&self, f: Formula) -> Vec<Formula> {
        let mut order = Vec::new();
        let mut seen = rustc_hash::FxHashSet::default();
        let mut stack = vec![(f, false)];
        while let Some((g, expanded)) = stack.pop() {
            if expanded {
                order.push(g);
                continue;
            }
            if !seen.insert(g) {
                continue;
            }
            stack.push((g, true));
            for child in self.children(g).into_iter().rev() {
                if !seen.contains(&child) {
                    stack.push((child, false));
                }
            }
        }
        order
    }

    pub fn children(&self, f: Formula) -> Vec<Formula> {
        match self.node(f) {
            Node::True | Node::False | Node::Prop(_) => vec![],
            Node::Not(g) | Node::Next(g) | Node::Finally(g) | Node::Globally(g) => vec![*g],
            Node::And(fs) | Node::Or(fs) => fs.clone(),
            Node::Xor(a, b)
            | Node::Implies(a, b)
            | Node::Equiv(a, b)
            | Node::Until(a, b)
            | Node::Release(a, b)
            | Node::WeakUntil(a, b)
            | Node::StrongRelease(a, b) => vec![*a, *b],
        }
    }
}

/// A proposition as Spot reads it back: bare when it is a plain word that
/// is no operator and would not be split (`Fire` would read as `F ire`),
/// else quoted with `"` and `\` escaped.
fn write_prop(name: &str, out: &mut String) {
    let plain = name.starts_with(|c: char| c.is_ascii_lowercase() || c == '_')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.')
        && !name.eq_ignore_ascii_case("true")
        && !name.eq_ignore_ascii_case("false")
        && name != "xor";
    if plain {
        out.push_str(name);
    } else {
        out.push('"');
        out.push_str(&name.replace('\\', "\\\\").replace('"', "\\\""));
        out.push('"');
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_consing_and_simplification() {
        let mut ltl = Ltl::new();
        let a = ltl.parse("G F a & b").unwrap();
        let b = ltl.parse("b & G F a & true").unwrap();
        assert_eq!(a, b);
        let c = ltl.parse("F G F a").unwrap();
        assert_eq!(ltl.display(c), "G F a");
        let d = ltl.parse("a & !a | true U b").unwrap();
        assert_eq!(ltl.display(d), "F b");
    }

    #[test]
    fn nnf_pushes_negation_to_propositions() {
        let mut ltl = Ltl::new();
        let f = ltl.parse("!(a U (b -> X c)) <-> d").unwrap();
        let n = ltl.nnf(f);
        let text = ltl.display(n);
        assert!(!text.contains("->") && !text.contains("<->"), "{text}");
        for g in ltl.subformulas(n) {
            if let Node::Not(x) = ltl.node(g) {
                assert!(matches!(ltl.node(*x), Node::Prop(_)), "{text}");
            }
        }
    }

    #[test]
    fn printing_round_trips() {
        let mut ltl = Ltl::new();
        for text in [
            "a -> (b -> c)",
            "(a -> b) -> c",
            "a U (b U c)",
            "(a U b) U c",
            "!(a & b)",
            "\"Fire\" | X \"a b\"",
        ] {
            let f = ltl.parse(text).unwrap();
            let printed = ltl.display(f);
            assert_eq!(ltl.parse(&printed).unwrap(), f, "{text} printed as {printed}");
        }
    }
}
