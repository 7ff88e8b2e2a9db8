//! The checked mission as one LTL formula,
//! `phi = phi_norm & AND_e G(obs_e -> rep_e)`, over one proposition per
//! task type and one per observation (a feature kind, with its `where`
//! condition), each mapped back to where the source declares or uses it.

use std::collections::HashSet;

use super::{BinaryOp, Formula, Ltl};
use crate::model::{self, AttributeValue, Condition, Model, TaskId};
use crate::source::Span;
use crate::syntax::CompareOp;

/// What a proposition stands for.
#[derive(Clone, Debug, PartialEq)]
pub enum PropKind {
    /// "An instance of this task type is done."
    Task(TaskId),
    /// "An instance of this feature kind, meeting the condition, is observed."
    Observation { feature: String, condition: Vec<Condition> },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Proposition {
    pub name: String,
    pub kind: PropKind,
    /// Where the source declares (tasks) or observes (rules) it.
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct RuleLtl {
    pub observation: Formula,
    pub response: Formula,
    /// `G(observation -> response)`, the rule's conjunct of `phi`.
    pub formula: Formula,
    pub span: Span,
}

/// The mission in LTL.
#[derive(Clone, Debug, PartialEq)]
pub struct MissionLtl {
    pub phi: Formula,
    pub nominal: Formula,
    pub rules: Vec<RuleLtl>,
    pub propositions: Vec<Proposition>,
}

/// Lowers the model's mission; `None` when the model has no mission.
pub fn lower_mission(model: &Model, ltl: &mut Ltl) -> Option<MissionLtl> {
    let mission = model.mission.as_ref()?;
    let mut lower = Lower { model, ltl, propositions: Vec::new(), named: HashSet::new() };
    let goals: Vec<Formula> = mission.goals.iter().map(|g| lower.formula(g)).collect();
    let nominal = lower.ltl.and_all(goals);
    let mut rules = Vec::new();
    for rule in &mission.rules {
        let observations: Vec<Formula> = rule
            .observations
            .iter()
            .map(|(feature, var)| {
                let condition: Vec<Condition> =
                    rule.condition.iter().filter(|c| c.var == *var).cloned().collect();
                lower.observation(feature, condition, rule.span)
            })
            .collect();
        let observation = lower.ltl.and_all(observations);
        let response = lower.formula(&rule.body);
        let step = lower.ltl.implies(observation, response);
        let formula = lower.ltl.globally(step);
        rules.push(RuleLtl { observation, response, formula, span: rule.span });
    }
    let all = std::iter::once(nominal).chain(rules.iter().map(|r| r.formula)).collect::<Vec<_>>();
    let phi = lower.ltl.and_all(all);
    Some(MissionLtl { phi, nominal, rules, propositions: lower.propositions })
}

struct Lower<'a> {
    model: &'a Model,
    ltl: &'a mut Ltl,
    propositions: Vec<Proposition>,
    /// Names in `propositions`, so each is listed once.
    named: HashSet<String>,
}

impl Lower<'_> {
    fn task(&mut self, task: TaskId) -> Formula {
        let declared = &self.model.tasks[task.0 as usize];
        if self.named.insert(declared.name.clone()) {
            self.propositions.push(Proposition {
                name: declared.name.clone(),
                kind: PropKind::Task(task),
                span: declared.span,
            });
        }
        self.ltl.prop(&declared.name)
    }

    fn observation(&mut self, feature: &str, mut condition: Vec<Condition>, span: Span) -> Formula {
        condition.sort_by_key(condition_name);
        let mut name = format!("obs_{feature}");
        for c in &condition {
            name.push('_');
            name.push_str(&condition_name(c));
        }
        // A task may be called like an observation (`task obs_fire`): the
        // observation then gets a longer name, never a shared proposition.
        while self.model.tasks.iter().any(|t| t.name == name) {
            name.push('_');
        }
        if self.named.insert(name.clone()) {
            let kind = PropKind::Observation { feature: feature.to_string(), condition };
            self.propositions.push(Proposition { name: name.clone(), kind, span });
        }
        self.ltl.prop(&name)
    }

    fn formula(&mut self, f: &model::Formula) -> Formula {
        use model::Formula as M;
        match f {
            M::Bool(b) => self.ltl.boolean(*b),
            M::Task(atom) => self.task(atom.task),
            M::Not(x) => {
                let x = self.formula(x);
                self.ltl.not(x)
            }
            M::Next(x) => {
                let x = self.formula(x);
                self.ltl.next(x)
            }
            M::Always(x) => {
                let x = self.formula(x);
                self.ltl.globally(x)
            }
            M::Eventually(x) => {
                let x = self.formula(x);
                self.ltl.finally(x)
            }
            M::And(a, b) => self.binary(BinaryOp::And, a, b),
            M::Or(a, b) => self.binary(BinaryOp::Or, a, b),
            M::Implies(a, b) => self.binary(BinaryOp::Implies, a, b),
            M::Equiv(a, b) => self.binary(BinaryOp::Equiv, a, b),
            M::Until(a, b) => self.binary(BinaryOp::Until, a, b),
            M::Release(a, b) => self.binary(BinaryOp::Release, a, b),
            M::WeakUntil(a, b) => self.binary(BinaryOp::WeakUntil, a, b),
            M::StrongRelease(a, b) => self.binary(BinaryOp::StrongRelease, a, b),
        }
    }

    fn binary(&mut self, op: BinaryOp, a: &model::Formula, b: &model::Formula) -> Formula {
        let (x, y) = (self.formula(a), self.formula(b));
        self.ltl.binary(op, x, y)
    }
}

/// `size_eq_large`, `spread_gt_0.2`: a condition as part of a proposition.
fn condition_name(c: &Condition) -> String {
    let op = match c.op {
        CompareOp::Eq => "eq",
        CompareOp::Ne => "ne",
        CompareOp::Lt => "lt",
        CompareOp::Le => "le",
        CompareOp::Gt => "gt",
        CompareOp::Ge => "ge",
    };
    let value = match &c.value {
        AttributeValue::Bool(b) => b.to_string(),
        // `-3.5` as `neg3.5`, so the name needs no quotes.
        AttributeValue::Number(x) => x.to_string().replace('-', "neg"),
        AttributeValue::Variant(v) => v.clone(),
    };
    format!("{}_{op}_{value}", c.attribute)
}
