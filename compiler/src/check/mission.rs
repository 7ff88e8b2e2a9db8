//! The mission: goals, reactive rules, priorities (and their cycles),
//! exclusions and raw LTL, lowered to [`model::Formula`]s.

use super::Checker;
use super::names::{Kind, duplicate, said_twice};
use crate::diagnostic::{Code, Diagnostic};
use crate::model::{self, Formula, TaskAtom, TaskClass};
use crate::source::{FileId, Span};
use crate::syntax::{self, BinaryOp, FormulaKind, Ident, Item, Statement, TaskRef, UnaryOp};

/// Variables in scope: name, feature kind, where bound.
pub(super) type Vars = Vec<(String, String, Span)>;

impl Checker<'_> {
    pub(super) fn mission(&mut self, items: &[(FileId, &Item)]) {
        let missions: Vec<&syntax::Mission> = items
            .iter()
            .filter_map(|(_, item)| if let Item::Mission(m) = item { Some(m) } else { None })
            .collect();
        for extra in missions.iter().skip(1) {
            self.push(said_twice(extra.head, missions[0].head, "a mission"));
        }
        let Some(mission) = missions.first() else {
            return;
        };
        if mission.statements.is_empty() {
            self.push(
                Diagnostic::new(
                    Code::EmptyMission,
                    mission.head,
                    "the mission says nothing",
                    "empty mission",
                )
                .with_help("add a goal, for instance `always eventually explore`"),
            );
        }
        let mut out = model::Mission {
            description: mission.description.as_ref().map(|d| d.value.clone()),
            goals: vec![],
            rules: vec![],
            priorities: vec![],
            span: mission.span,
        };
        let mut priority_spans = Vec::new();
        for statement in &mission.statements {
            match statement {
                Statement::Goal(formula) => {
                    if let Some(f) = self.formula(formula, &Vec::new()) {
                        out.goals.push(f);
                    }
                }
                Statement::Rule(rule) => {
                    let mut vars: Vars = Vec::new();
                    for observation in &rule.observations {
                        self.feature_kind(&observation.kind);
                        if let Some((_, _, first)) = vars.iter().find(|(v, ..)| *v == observation.var.text) {
                            self.push(duplicate(
                                &observation.var,
                                *first,
                                &format!("variable `{}`", observation.var.text),
                            ));
                            continue;
                        }
                        vars.push((
                            observation.var.text.clone(),
                            observation.kind.text.clone(),
                            observation.var.span,
                        ));
                    }
                    let condition = self.conditions(&rule.condition, &vars);
                    let body = self.formula(&rule.body, &vars);
                    if let (Some(condition), Some(body)) = (condition, body) {
                        out.rules.push(model::Rule {
                            observations: vars.iter().map(|(v, k, _)| (k.clone(), v.clone())).collect(),
                            condition,
                            body,
                            span: rule.span,
                        });
                    }
                }
                Statement::Priority(priority) => {
                    let high = self.task_class(&priority.high);
                    let low = self.task_class(&priority.low);
                    if let (Some(high), Some(low)) = (high, low) {
                        out.priorities.push(model::Priority { high, low, span: priority.span });
                        priority_spans.push(priority.span);
                    }
                }
                Statement::NeverTogether(tasks, _) => {
                    for (index, task) in tasks.iter().enumerate() {
                        if let Some(first) = tasks[..index].iter().find(|t| {
                            t.name.text == task.name.text
                                && t.args.len() == task.args.len()
                                && t.args.iter().zip(&task.args).all(|(a, b)| a.text == b.text)
                        }) {
                            self.push(said_twice(task.span, first.span, &format!("`{}`", task.name.text)));
                        }
                    }
                    let atoms: Vec<Formula> = tasks
                        .iter()
                        .filter_map(|t| self.task_atom(t, &Vec::new()).map(Formula::Task))
                        .collect();
                    for (i, a) in atoms.iter().enumerate() {
                        for b in &atoms[i + 1..] {
                            let both = Formula::And(Box::new(a.clone()), Box::new(b.clone()));
                            out.goals.push(Formula::Always(Box::new(Formula::Not(Box::new(both)))));
                        }
                    }
                }
                Statement::RawLtl(text) => {
                    if let Some(f) = self.raw_ltl(text) {
                        out.goals.push(f);
                    }
                }
            }
        }
        self.priority_cycles(&out.priorities);
        self.model.mission = Some(out);
    }

    /// Lowers a formula; `None` if any part of it is wrong.
    pub(super) fn formula(&mut self, formula: &syntax::Formula, vars: &Vars) -> Option<Formula> {
        let b = Box::new;
        Some(match &formula.kind {
            FormulaKind::Bool(value) => Formula::Bool(*value),
            FormulaKind::Task(task) => Formula::Task(self.task_atom(task, vars)?),
            FormulaKind::Unary(op, inner) => {
                let inner = self.formula(inner, vars)?;
                match op {
                    UnaryOp::Always => Formula::Always(b(inner)),
                    UnaryOp::Eventually => Formula::Eventually(b(inner)),
                    UnaryOp::Next => Formula::Next(b(inner)),
                    UnaryOp::Not => Formula::Not(b(inner)),
                    UnaryOp::Never => Formula::Always(b(Formula::Not(b(inner)))),
                }
            }
            FormulaKind::Binary(op, left, right) => {
                let (left, right) = (self.formula(left, vars), self.formula(right, vars));
                let (left, right) = (left?, right?);
                match op {
                    BinaryOp::And => Formula::And(b(left), b(right)),
                    BinaryOp::Or => Formula::Or(b(left), b(right)),
                    BinaryOp::Implies => Formula::Implies(b(left), b(right)),
                    BinaryOp::Until => Formula::Until(b(left), b(right)),
                    // `a before b`: b does not happen until a has.
                    BinaryOp::Before => Formula::Until(b(Formula::Not(b(right))), b(left)),
                }
            }
        })
    }

    /// A task reference whose arguments are variables in scope.
    pub(super) fn task_atom(&mut self, task: &TaskRef, vars: &Vars) -> Option<TaskAtom> {
        self.names.lookup(&task.name, Kind::Task, &mut self.diagnostics)?;
        let id = self.task_id(&task.name.text)?;
        let params = self.model.tasks[id.0 as usize].params.clone();
        if !self.argument_count(task, &params) {
            return None;
        }
        let mut ok = true;
        for (arg, (param, kind)) in task.args.iter().zip(&params) {
            match vars.iter().find(|(v, ..)| *v == arg.text) {
                None => {
                    self.unbound(arg, vars);
                    ok = false;
                }
                Some((_, var_kind, bound)) if var_kind != kind => {
                    self.push(
                        Diagnostic::new(
                            Code::TypeMismatch,
                            arg.span,
                            format!(
                                "`{}` is a {var_kind}, but parameter `{param}` of `{}` takes a {kind}",
                                arg.text, task.name.text
                            ),
                            format!("a {var_kind}"),
                        )
                        .with_label(*bound, format!("`{}` is bound to a {var_kind} here", arg.text)),
                    );
                    ok = false;
                }
                Some(_) => {}
            }
        }
        ok.then(|| TaskAtom { task: id, args: task.args.iter().map(|a| a.text.clone()).collect() })
    }

    pub(super) fn argument_count(&mut self, task: &TaskRef, params: &[(String, String)]) -> bool {
        if task.args.len() == params.len() {
            return true;
        }
        let signature = params.iter().map(|(p, k)| format!("{p}: {k}")).collect::<Vec<_>>().join(", ");
        let declared = self.names.name_span(&task.name.text);
        let mut diagnostic = Diagnostic::new(
            Code::ArgumentCount,
            task.span,
            format!(
                "task `{}` takes {} argument(s), but {} given",
                task.name.text,
                params.len(),
                task.args.len()
            ),
            format!("{} argument(s)", task.args.len()),
        )
        .with_help(if params.is_empty() {
            format!("write `{}` without arguments", task.name.text)
        } else {
            format!(
                "write `{}({})`",
                task.name.text,
                params.iter().map(|(p, _)| p.as_str()).collect::<Vec<_>>().join(", ")
            )
        });
        if let Some(span) = declared {
            diagnostic =
                diagnostic.with_label(span, format!("declared as `{}({signature})`", task.name.text));
        }
        self.push(diagnostic);
        false
    }

    /// A task reference that binds its own arguments as variables of the
    /// task's parameter kinds (a priority side, a strategy's head).
    pub(super) fn binding_task_ref(&mut self, task: &TaskRef) -> Option<(model::TaskId, Vars)> {
        self.names.lookup(&task.name, Kind::Task, &mut self.diagnostics)?;
        let id = self.task_id(&task.name.text)?;
        let params = self.model.tasks[id.0 as usize].params.clone();
        if !self.argument_count(task, &params) {
            return None;
        }
        let mut vars: Vars = Vec::new();
        for (arg, (_, kind)) in task.args.iter().zip(&params) {
            if let Some((_, _, first)) = vars.iter().find(|(v, ..)| *v == arg.text) {
                self.push(duplicate(arg, *first, &format!("variable `{}`", arg.text)));
                return None;
            }
            vars.push((arg.text.clone(), kind.clone(), arg.span));
        }
        Some((id, vars))
    }

    /// One side of a priority.
    fn task_class(&mut self, side: &syntax::PrioritySide) -> Option<TaskClass> {
        let (task, vars) = self.binding_task_ref(&side.task)?;
        let condition = self.conditions(&side.condition, &vars)?;
        Some(TaskClass { task, args: vars.into_iter().map(|(v, ..)| v).collect(), condition })
    }

    /// Reports each cycle of priorities once. Priority `i` leads to `j`
    /// when some task instance can be in both `i`'s lower class and `j`'s
    /// higher class; a cycle of such steps orders some instances before
    /// themselves. Each strongly connected component is one cycle, reported
    /// at its last statement.
    fn priority_cycles(&mut self, priorities: &[model::Priority]) {
        let mut graph = petgraph::graphmap::DiGraphMap::<usize, ()>::new();
        for i in 0..priorities.len() {
            graph.add_node(i);
            for (j, other) in priorities.iter().enumerate() {
                if classes_overlap(&self.model, &priorities[i].low, &other.high) {
                    graph.add_edge(i, j, ());
                }
            }
        }
        let mut components = petgraph::algo::tarjan_scc(&graph);
        for component in &mut components {
            component.sort_unstable();
        }
        components.sort();
        for component in components {
            let Some(&last) = component.last() else { continue };
            if component.len() == 1 && !graph.contains_edge(last, last) {
                continue;
            }
            let name = self.model.tasks[priorities[last].high.task.0 as usize].name.clone();
            let message = if component.len() == 1 {
                format!("this priority orders instances of `{name}` before themselves")
            } else {
                format!("{} priorities form a cycle", component.len())
            };
            let mut diagnostic =
                Diagnostic::new(Code::PriorityCycle, priorities[last].span, message, "this priority closes the cycle")
                    .with_help(if component.len() == 1 {
                        "make the two sides' conditions exclude each other, e.g. `where f.size == large` over `where g.size == small`"
                    } else {
                        "remove or reverse one of these priorities"
                    });
            for &other in &component[..component.len() - 1] {
                diagnostic = diagnostic.with_label(priorities[other].span, "part of the cycle");
            }
            self.push(diagnostic);
        }
    }

    fn raw_ltl(&mut self, text: &syntax::Str) -> Option<Formula> {
        // The formula's offsets map into the file only when the string has
        // no escapes (then its text is the source between the quotes).
        let source = self.ws.sources.text(text.span);
        let exact = source.len() == text.value.len() + 2;
        let at = |start: usize, end: usize| {
            if exact {
                Span::new(text.span.file, text.span.start + 1 + start, text.span.start + 1 + end)
            } else {
                text.span
            }
        };
        let expr = match crate::ltl::parse::parse(&text.value) {
            Ok(expr) => expr,
            Err(error) => {
                // `always explore` fails to parse; say why.
                if let Some((start, word)) = mission_word(&text.value) {
                    self.not_ltl(word, at(start, start + word.len()));
                    return None;
                }
                self.push(error.to_diagnostic(&text.value, at, "task names"));
                return None;
            }
        };
        let mut ok = true;
        let formula = self.raw_formula(&expr, &at, &mut ok);
        ok.then_some(formula)
    }

    /// A parsed raw formula as a model formula; propositions are tasks
    /// without parameters.
    fn raw_formula(
        &mut self,
        expr: &crate::ltl::Expr,
        at: &dyn Fn(usize, usize) -> Span,
        ok: &mut bool,
    ) -> Formula {
        use crate::ltl::{BinaryOp as B, ExprKind, UnaryOp as U};
        let b = Box::new;
        match &expr.kind {
            ExprKind::Bool(v) => Formula::Bool(*v),
            ExprKind::Prop(name) => {
                let ident = Ident { text: name.clone(), span: at(expr.start, expr.end) };
                if MISSION_WORDS.iter().any(|(w, _)| w == name) {
                    self.not_ltl(name, ident.span);
                    *ok = false;
                    return Formula::Bool(true);
                }
                let Some(_) = self.names.lookup(&ident, Kind::Task, &mut self.diagnostics) else {
                    *ok = false;
                    return Formula::Bool(true);
                };
                let Some(id) = self.task_id(name) else {
                    *ok = false;
                    return Formula::Bool(true);
                };
                if !self.model.tasks[id.0 as usize].params.is_empty() {
                    self.push(
                        Diagnostic::new(
                            Code::ArgumentCount,
                            ident.span,
                            format!("task `{name}` takes arguments; raw LTL can only name tasks without parameters"),
                            "has parameters",
                        )
                        .with_help("use an `on ... =>` rule for tasks of observed features"),
                    );
                    *ok = false;
                    return Formula::Bool(true);
                }
                Formula::Task(TaskAtom { task: id, args: vec![] })
            }
            ExprKind::Unary(op, x) => {
                let x = b(self.raw_formula(x, at, ok));
                match op {
                    U::Not => Formula::Not(x),
                    U::Next => Formula::Next(x),
                    U::Finally => Formula::Eventually(x),
                    U::Globally => Formula::Always(x),
                }
            }
            ExprKind::Binary(op, l, r) => {
                let (l, r) = (b(self.raw_formula(l, at, ok)), b(self.raw_formula(r, at, ok)));
                match op {
                    B::And => Formula::And(l, r),
                    B::Or => Formula::Or(l, r),
                    B::Xor => Formula::Not(b(Formula::Equiv(l, r))),
                    B::Implies => Formula::Implies(l, r),
                    B::Equiv => Formula::Equiv(l, r),
                    B::Until => Formula::Until(l, r),
                    B::Release => Formula::Release(l, r),
                    B::WeakUntil => Formula::WeakUntil(l, r),
                    B::StrongRelease => Formula::StrongRelease(l, r),
                }
            }
        }
    }

    fn not_ltl(&mut self, word: &str, span: Span) {
        let ltl = MISSION_WORDS.iter().find(|(w, _)| *w == word).map_or("", |(_, l)| *l);
        self.push(
            Diagnostic::new(
                Code::LtlSyntax,
                span,
                format!("`{word}` is not LTL"),
                "a word of the mission language",
            )
            .with_help(format!("in `ltl \"...\"` write `{ltl}`, or write the statement outside `ltl`")),
        );
    }
}

/// Words of the mission language that users write in raw LTL by mistake,
/// with the LTL for each.
const MISSION_WORDS: &[(&str, &str)] = &[
    ("always", "G"),
    ("eventually", "F"),
    ("next", "X"),
    ("until", "U"),
    ("never", "G !"),
    ("not", "!"),
    ("and", "&"),
    ("or", "|"),
    ("implies", "->"),
];

/// The first mission word standing alone in `text`, with its offset.
fn mission_word(text: &str) -> Option<(usize, &'static str)> {
    let mut start = 0;
    for (i, c) in text.char_indices().chain(std::iter::once((text.len(), ' '))) {
        if c.is_ascii_alphanumeric() || c == '_' {
            continue;
        }
        if let Some((word, _)) = MISSION_WORDS.iter().find(|(w, _)| *w == &text[start..i]) {
            return Some((start, word));
        }
        start = i + c.len_utf8();
    }
    None
}

/// Whether one task instance can belong to both classes: the same task,
/// and conditions on each argument's attributes that can hold together.
fn classes_overlap(model: &model::Model, a: &TaskClass, b: &TaskClass) -> bool {
    if a.task != b.task {
        return false;
    }
    let params = &model.tasks[a.task.0 as usize].params;
    // Conditions by (argument position, attribute).
    let mut constraints: Vec<((usize, &str), &model::Condition)> = Vec::new();
    for class in [a, b] {
        for condition in &class.condition {
            let position = class.args.iter().position(|v| *v == condition.var).unwrap_or(usize::MAX);
            constraints.push(((position, condition.attribute.as_str()), condition));
        }
    }
    constraints.sort_by(|x, y| x.0.cmp(&y.0));
    constraints.chunk_by(|x, y| x.0 == y.0).all(|group| {
        let (position, attribute) = group[0].0;
        let ty = params
            .get(position)
            .and_then(|(_, kind)| model.features.iter().find(|f| f.name == *kind))
            .and_then(|f| f.attributes.iter().find(|x| x.name == attribute))
            .map(|x| &x.ty);
        satisfiable(group.iter().map(|(_, c)| *c).collect(), ty)
    })
}

/// Whether conditions on one attribute of type `ty` (unknown for an
/// undeclared feature) can all hold for some value.
fn satisfiable(conditions: Vec<&model::Condition>, ty: Option<&model::AttributeType>) -> bool {
    use crate::model::AttributeType as T;
    use crate::model::AttributeValue::{Bool, Number, Variant};
    use crate::syntax::CompareOp::*;
    let all_hold = |v: &model::AttributeValue| conditions.iter().all(|c| holds(c, v));
    // Finite domains: try every value.
    match ty {
        Some(T::Enum(variants)) => return variants.iter().any(|v| all_hold(&Variant(v.clone()))),
        Some(T::Bool) => return [true, false].iter().any(|b| all_hold(&Bool(*b))),
        _ => {}
    }
    if let Some(c) = conditions.iter().find(|c| c.op == Eq) {
        return all_hold(&c.value);
    }
    // Numbers: the interval the bounds leave, then its whole numbers for
    // `int`, then `!=` on a single remaining value.
    let (mut low, mut low_open, mut high, mut high_open) = (f64::NEG_INFINITY, false, f64::INFINITY, false);
    for c in &conditions {
        let Number(x) = c.value else { continue };
        match c.op {
            Gt | Ge if x > low || (same(x, low) && c.op == Gt) => (low, low_open) = (x, c.op == Gt),
            Lt | Le if x < high || (same(x, high) && c.op == Lt) => (high, high_open) = (x, c.op == Lt),
            _ => {}
        }
    }
    if matches!(ty, Some(T::Int)) {
        let first = if low_open { (low + 1.0).floor() } else { low.ceil() };
        let first = if same(first, low) && low_open { first + 1.0 } else { first };
        let last = if high_open { (high - 1.0).ceil() } else { high.floor() };
        let last = if same(last, high) && high_open { last - 1.0 } else { last };
        if first > last && !same(first, last) {
            return false;
        }
        if same(first, last) {
            return all_hold(&Number(first));
        }
        return true;
    }
    if same(low, high) {
        return !low_open && !high_open && all_hold(&Number(low));
    }
    low < high
}

/// Equal up to rounding: unit conversions make `4.1 min` 245.99999999999997 s.
fn same(a: f64, b: f64) -> bool {
    a == b || (a.is_finite() && b.is_finite() && (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0))
}

fn holds(condition: &model::Condition, value: &model::AttributeValue) -> bool {
    use crate::model::AttributeValue::Number;
    use crate::syntax::CompareOp::*;
    match (condition.op, &condition.value, value) {
        (Eq, Number(x), Number(v)) => same(*v, *x),
        (Ne, Number(x), Number(v)) => !same(*v, *x),
        (Eq, expected, v) => expected == v,
        (Ne, expected, v) => expected != v,
        (Lt, Number(x), Number(v)) => v < x && !same(*v, *x),
        (Le, Number(x), Number(v)) => v <= x || same(*v, *x),
        (Gt, Number(x), Number(v)) => v > x && !same(*v, *x),
        (Ge, Number(x), Number(v)) => v >= x || same(*v, *x),
        _ => true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{AttributeType, AttributeValue, Condition};
    use crate::syntax::CompareOp;
    use proptest::prelude::*;

    fn op() -> impl Strategy<Value = CompareOp> {
        prop::sample::select(vec![
            CompareOp::Eq,
            CompareOp::Ne,
            CompareOp::Lt,
            CompareOp::Le,
            CompareOp::Gt,
            CompareOp::Ge,
        ])
    }

    fn condition(op: CompareOp, value: AttributeValue) -> Condition {
        Condition { var: "x".into(), attribute: "n".into(), op, value }
    }

    proptest! {
        /// Against brute force: some whole number in -10..=10 meets them all
        /// (thresholds lie in -3..=3, so a wider search finds nothing new).
        #[test]
        fn whole_number_conditions(cs in proptest::collection::vec((op(), -3..=3i32), 0..5)) {
            let conditions: Vec<Condition> =
                cs.iter().map(|(op, x)| condition(*op, AttributeValue::Number(*x as f64))).collect();
            let brute = (-10..=10).any(|v| conditions.iter().all(|c| holds(c, &AttributeValue::Number(v as f64))));
            prop_assert_eq!(satisfiable(conditions.iter().collect(), Some(&AttributeType::Int)), brute);
        }

        /// Against brute force over the enumeration's values.
        #[test]
        fn enumeration_conditions(cs in proptest::collection::vec((any::<bool>(), 0..3usize), 0..4)) {
            let names = ["small", "medium", "large"];
            let conditions: Vec<Condition> = cs
                .iter()
                .map(|(eq, i)| {
                    let op = if *eq { CompareOp::Eq } else { CompareOp::Ne };
                    condition(op, AttributeValue::Variant(names[*i].into()))
                })
                .collect();
            let brute = names.iter().any(|n| conditions.iter().all(|c| holds(c, &AttributeValue::Variant((*n).into()))));
            let ty = AttributeType::Enum(names.iter().map(|n| n.to_string()).collect());
            prop_assert_eq!(satisfiable(conditions.iter().collect(), Some(&ty)), brute);
        }
    }

    #[test]
    fn unit_conversions_compare_equal() {
        let minutes = condition(CompareOp::Eq, AttributeValue::Number(4.1 * 60.0));
        let seconds = condition(CompareOp::Eq, AttributeValue::Number(246.0));
        assert!(satisfiable(vec![&minutes, &seconds], Some(&AttributeType::Duration)));
    }
}
