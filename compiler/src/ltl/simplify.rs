//! Rewrites that make automata smaller, applied to a formula in negation
//! normal form before translation (they would surprise a reader of
//! `--emit ltl`, so the store's constructors do not make them):
//! - `X a & X b = X (a & b)`, and so for `|`, `U`, `R`, `W`, `M`;
//! - `G F a | G F b = G F (a | b)`, `F G a & F G b = F G (a & b)`;
//! - a pure eventuality `e` (true of a word whenever true of a suffix)
//!   gives `F e = e` and `a U e = e`; a purely universal `u` (true of every
//!   suffix of a word it is true of) gives `G u = u` and `a R u = u`; a
//!   formula both gives `X s = s` (Etessami and Holzmann; Babiak et al.);
//!   and, with the same classes, `G (a & e) = G a & G e`, `G X e = G e`,
//!   `G F (a & e) = G F a & G F e`, `F X u = F u`, `F G (a | u) = F G a |
//!   F G u` (not `F (a | b) = F a | F b`, which would undo `G F` merging);
//! - `f & g` is false and `f | g` true when `g` is the negation of `f`.

use rustc_hash::FxHashMap as HashMap;

use super::{Formula, Ltl, Node};

#[derive(Default)]
struct Classes {
    eventual: HashMap<Formula, bool>,
    universal: HashMap<Formula, bool>,
}

impl Ltl {
    /// `f` (in negation normal form) rewritten until nothing changes, at
    /// most a few rounds; the result is equivalent and in negation normal
    /// form.
    pub fn simplify(&mut self, f: Formula) -> Formula {
        let mut classes = Classes::default();
        let mut current = f;
        for _ in 0..8 {
            let mut memo = HashMap::default();
            let next = self.rewrite(current, &mut memo, &mut classes);
            if next == current {
                break;
            }
            current = next;
        }
        current
    }

    fn rewrite(
        &mut self,
        f: Formula,
        memo: &mut HashMap<Formula, Formula>,
        classes: &mut Classes,
    ) -> Formula {
        if let Some(&done) = memo.get(&f) {
            return done;
        }
        let mut go = |ltl: &mut Self, g: Formula| ltl.rewrite(g, memo, classes);
        let result = match self.node(f).clone() {
            Node::True | Node::False | Node::Prop(_) | Node::Not(_) => f,
            Node::Next(g) => {
                let g = go(self, g);
                self.next(g)
            }
            Node::Finally(g) => {
                let g = go(self, g);
                self.finally(g)
            }
            Node::Globally(g) => {
                let g = go(self, g);
                self.globally(g)
            }
            Node::And(fs) => {
                let parts: Vec<Formula> = fs.iter().map(|&g| go(self, g)).collect();
                self.merged(parts, true)
            }
            Node::Or(fs) => {
                let parts: Vec<Formula> = fs.iter().map(|&g| go(self, g)).collect();
                self.merged(parts, false)
            }
            Node::Until(a, b) | Node::Release(a, b) | Node::WeakUntil(a, b) | Node::StrongRelease(a, b) => {
                let (a2, b2) = (go(self, a), go(self, b));
                let rebuild = |ltl: &mut Self, x: Formula, y: Formula| match ltl.node(f) {
                    Node::Until(..) => ltl.until(x, y),
                    Node::Release(..) => ltl.release(x, y),
                    Node::WeakUntil(..) => ltl.weak_until(x, y),
                    _ => ltl.strong_release(x, y),
                };
                match (self.node(a2).clone(), self.node(b2).clone()) {
                    (Node::Next(x), Node::Next(y)) => {
                        let inner = rebuild(self, x, y);
                        self.next(inner)
                    }
                    _ => rebuild(self, a2, b2),
                }
            }
            Node::Implies(..) | Node::Equiv(..) | Node::Xor(..) => f,
        };
        let result = self.by_class(result, classes);
        memo.insert(f, result);
        result
    }

    /// The rules that need the eventual/universal classes, at the root;
    /// a rewritten formula is rewritten again.
    fn by_class(&mut self, f: Formula, classes: &mut Classes) -> Formula {
        let rewritten = match self.node(f).clone() {
            Node::Finally(g) | Node::Until(_, g) if self.eventual(g, classes) => g,
            Node::Globally(g) | Node::Release(_, g) if self.universal(g, classes) => g,
            Node::Next(g) if self.eventual(g, classes) && self.universal(g, classes) => g,
            Node::Globally(g) => match self.node(g).clone() {
                // G (a & e) = G a & G e, for e eventual (then `G e` can
                // shrink further); splitting every conjunction only
                // multiplies the tableau's terms.
                Node::And(operands) if operands.iter().any(|&o| self.eventual(o, classes)) => {
                    let parts: Vec<Formula> = operands.into_iter().map(|o| self.globally(o)).collect();
                    self.and_all(parts)
                }
                // G X e = X G e = G e, since G e is then suspendable.
                Node::Next(h) if self.eventual(h, classes) => self.globally(h),
                // G F (a & e) = G F a & G F e, for e eventual: e met
                // infinitely often is met everywhere.
                Node::Finally(x) => match self.node(x).clone() {
                    Node::And(operands) if operands.iter().any(|&o| self.eventual(o, classes)) => {
                        let (eventual, rest): (Vec<Formula>, Vec<Formula>) =
                            operands.into_iter().partition(|&o| self.eventual(o, classes));
                        let mut parts: Vec<Formula> =
                            eventual.into_iter().map(|e| self.globally(e)).collect();
                        if !rest.is_empty() {
                            let rest = self.and_all(rest);
                            let rest = self.finally(rest);
                            parts.push(self.globally(rest));
                        }
                        self.and_all(parts)
                    }
                    _ => f,
                },
                _ => f,
            },
            Node::Finally(g) => match self.node(g).clone() {
                // F X u = X F u = F u, since F u is then suspendable.
                Node::Next(h) if self.universal(h, classes) => self.finally(h),
                // F G (a | u) = F G a | F G u, for u universal.
                Node::Globally(x) => match self.node(x).clone() {
                    Node::Or(operands) if operands.iter().any(|&o| self.universal(o, classes)) => {
                        let (universal, rest): (Vec<Formula>, Vec<Formula>) =
                            operands.into_iter().partition(|&o| self.universal(o, classes));
                        let mut parts: Vec<Formula> =
                            universal.into_iter().map(|u| self.finally(u)).collect();
                        if !rest.is_empty() {
                            let rest = self.or_all(rest);
                            let rest = self.globally(rest);
                            parts.push(self.finally(rest));
                        }
                        self.or_all(parts)
                    }
                    _ => f,
                },
                _ => f,
            },
            _ => f,
        };
        if rewritten == f {
            return f;
        }
        let mut memo = HashMap::default();
        self.rewrite(rewritten, &mut memo, classes)
    }

    /// `&` (or `|`) of `parts` with `X` operands merged, `G F` (in `|`) or
    /// `F G` (in `&`) operands merged, and complementary operands found.
    fn merged(&mut self, parts: Vec<Formula>, is_and: bool) -> Formula {
        let mut nexts = Vec::new();
        let mut recurrences = Vec::new();
        let mut rest = Vec::new();
        for part in parts {
            match self.node(part).clone() {
                Node::Next(x) => nexts.push(x),
                Node::Globally(g) if !is_and && matches!(self.node(g), Node::Finally(_)) => {
                    let Node::Finally(x) = self.node(g).clone() else { unreachable!() };
                    recurrences.push(x);
                }
                Node::Finally(g) if is_and && matches!(self.node(g), Node::Globally(_)) => {
                    let Node::Globally(x) = self.node(g).clone() else { unreachable!() };
                    recurrences.push(x);
                }
                _ => rest.push(part),
            }
        }
        let combine =
            |ltl: &mut Self, xs: Vec<Formula>| if is_and { ltl.and_all(xs) } else { ltl.or_all(xs) };
        if nexts.len() > 1 {
            let inner = combine(self, nexts);
            rest.push(self.next(inner));
        } else {
            rest.extend(nexts.into_iter().map(|x| self.next(x)));
        }
        if !recurrences.is_empty() {
            let inner = combine(self, recurrences);
            let merged = if is_and {
                let g = self.globally(inner);
                self.finally(g)
            } else {
                let g = self.finally(inner);
                self.globally(g)
            };
            rest.push(merged);
        }
        let whole = combine(self, rest);
        // Complements: `f` beside its negation.
        let operands = match self.node(whole).clone() {
            Node::And(fs) | Node::Or(fs) if fs.len() <= 16 => fs,
            _ => return whole,
        };
        for &g in &operands {
            if matches!(self.node(g), Node::Prop(_) | Node::Not(_)) {
                continue; // the constructors see these
            }
            let negated = self.not(g);
            let negated = self.nnf(negated);
            if operands.binary_search(&negated).is_ok() {
                return self.boolean(!is_and);
            }
        }
        whole
    }

    /// Whether `f` is a pure eventuality: if a suffix of a word meets it,
    /// the word does (syntactic, so a sufficient test).
    fn eventual(&self, f: Formula, classes: &mut Classes) -> bool {
        if let Some(&known) = classes.eventual.get(&f) {
            return known;
        }
        let result = match self.node(f) {
            Node::True | Node::False | Node::Finally(_) => true,
            Node::Prop(_) | Node::Not(_) => false,
            Node::Next(g) | Node::Globally(g) => self.eventual(*g, classes),
            Node::Until(_, b) => self.eventual(*b, classes),
            Node::And(fs) | Node::Or(fs) => fs.clone().iter().all(|&g| self.eventual(g, classes)),
            Node::Release(a, b) | Node::WeakUntil(a, b) | Node::StrongRelease(a, b) => {
                self.eventual(*a, classes) && self.eventual(*b, classes)
            }
            Node::Implies(..) | Node::Equiv(..) | Node::Xor(..) => false,
        };
        classes.eventual.insert(f, result);
        result
    }

    /// Whether `f` is purely universal: if a word meets it, every suffix
    /// does (syntactic, so a sufficient test).
    fn universal(&self, f: Formula, classes: &mut Classes) -> bool {
        if let Some(&known) = classes.universal.get(&f) {
            return known;
        }
        let result = match self.node(f) {
            Node::True | Node::False | Node::Globally(_) => true,
            Node::Prop(_) | Node::Not(_) => false,
            Node::Next(g) | Node::Finally(g) => self.universal(*g, classes),
            Node::Release(_, b) => self.universal(*b, classes),
            Node::And(fs) | Node::Or(fs) => fs.clone().iter().all(|&g| self.universal(g, classes)),
            Node::Until(a, b) | Node::WeakUntil(a, b) | Node::StrongRelease(a, b) => {
                self.universal(*a, classes) && self.universal(*b, classes)
            }
            Node::Implies(..) | Node::Equiv(..) | Node::Xor(..) => false,
        };
        classes.universal.insert(f, result);
        result
    }
}
