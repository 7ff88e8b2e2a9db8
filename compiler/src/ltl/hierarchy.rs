//! Syntactic classes of the temporal hierarchy (Manna and Pnueli; the
//! grammar of Černá and Pelánek, 2003) over formulas in negation normal
//! form: safety (`G`, `R`, `W` over safety), guarantee (`F`, `U`, `M` over
//! guarantee) and obligation (their closure under `&`, `|` and `X`). A
//! formula in a class has that class's property; one outside may still
//! have it.

use super::{Formula, Ltl, Node};

const SAFETY: u8 = 1;
const GUARANTEE: u8 = 2;
const OBLIGATION: u8 = 4;
const ALL: u8 = SAFETY | GUARANTEE | OBLIGATION;

impl Ltl {
    /// Whether `f` (in negation normal form) is a syntactic obligation.
    pub fn is_syntactic_obligation(&self, f: Formula) -> bool {
        self.classes(f) & OBLIGATION != 0
    }

    fn classes(&self, f: Formula) -> u8 {
        let mut of = rustc_hash::FxHashMap::default();
        for g in self.subformulas(f) {
            let class = |h: &Formula| of.get(h).copied().unwrap_or(0);
            let both = |a: &Formula, b: &Formula| class(a) & class(b);
            let classes = match self.node(g) {
                Node::True | Node::False | Node::Prop(_) => ALL,
                Node::Not(h) => match self.node(*h) {
                    Node::Prop(_) => ALL,
                    _ => 0,
                },
                Node::And(hs) | Node::Or(hs) => hs.iter().fold(ALL, |c, h| c & class(h)),
                Node::Next(h) => class(h),
                Node::Finally(h) => class(h) & GUARANTEE,
                Node::Globally(h) => class(h) & SAFETY,
                Node::Until(a, b) | Node::StrongRelease(a, b) => both(a, b) & GUARANTEE,
                Node::Release(a, b) | Node::WeakUntil(a, b) => both(a, b) & SAFETY,
                Node::Implies(..) | Node::Equiv(..) | Node::Xor(..) => 0,
            };
            // Safety and guarantee formulas are obligations too.
            let classes = if classes & (SAFETY | GUARANTEE) != 0 { classes | OBLIGATION } else { classes };
            of.insert(g, classes);
        }
        of.get(&f).copied().unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obligation(text: &str) -> bool {
        let mut ltl = Ltl::new();
        let f = ltl.parse(text).unwrap();
        let f = ltl.nnf(f);
        ltl.is_syntactic_obligation(f)
    }

    #[test]
    fn classes_follow_the_grammar() {
        assert!(obligation("G(a -> X b)"));
        assert!(obligation("F(a & X F b)"));
        assert!(obligation("F a | G b"));
        assert!(obligation("X(G a & (b U c))"));
        assert!(obligation("a W (b R c)"));
        assert!(!obligation("G F a"));
        assert!(!obligation("G(a -> F b)"));
        assert!(!obligation("F G a"));
        assert!(!obligation("G(a | F b) & F c"));
    }
}
