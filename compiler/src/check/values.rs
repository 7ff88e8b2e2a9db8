//! Attribute values against their declared types, comparisons in `where`
//! conditions, and positions inside the world.

use super::Checker;
use crate::diagnostic::{Code, Diagnostic};
use crate::model::{AttributeType, AttributeValue, Condition};
use crate::source::Span;
use crate::syntax::{Comparison, Ident, Position, Value};
use crate::units::{self, Bare, Dimension};

impl Checker<'_> {
    /// The value as the attribute's type, or a diagnostic.
    pub(super) fn attribute_value(
        &mut self,
        ty: &AttributeType,
        attribute: &str,
        value: &Value,
    ) -> Option<AttributeValue> {
        let what = format!("attribute `{attribute}`");
        let dimension = match ty {
            AttributeType::Length => Some(Dimension::Length),
            AttributeType::Duration => Some(Dimension::Duration),
            AttributeType::Speed => Some(Dimension::Speed),
            _ => None,
        };
        match (ty, value) {
            (AttributeType::Enum(variants), Value::Name(name)) => {
                if variants.contains(&name.text) {
                    return Some(AttributeValue::Variant(name.text.clone()));
                }
                let mut diagnostic = Diagnostic::new(
                    Code::ValueOutOfType,
                    name.span,
                    format!("`{}` is not a value of {what}", name.text),
                    "not allowed here",
                );
                let allowed = variants.iter().map(|v| format!("`{v}`")).collect::<Vec<_>>().join(", ");
                diagnostic = match crate::suggest::closest(&name.text, variants.iter().map(String::as_str)) {
                    Some(close) => {
                        diagnostic.with_help(format!("did you mean `{close}`? {what} is one of {allowed}"))
                    }
                    None => diagnostic.with_help(format!("{what} is one of {allowed}")),
                };
                self.push(diagnostic);
                None
            }
            (AttributeType::Bool, Value::Bool(b, _)) => Some(AttributeValue::Bool(*b)),
            (AttributeType::Int | AttributeType::Number, Value::Quantity(q)) => {
                if self.has_unit(q, &what) {
                    return None;
                }
                if *ty == AttributeType::Int && q.value.fract() != 0.0 {
                    let (low, high) = (q.value.floor(), q.value.ceil());
                    self.push(
                        Diagnostic::new(
                            Code::ValueOutOfType,
                            q.span,
                            format!("{what} is a whole number"),
                            "a fraction",
                        )
                        .with_help(format!("write a whole number, like {low} or {high}")),
                    );
                    return None;
                }
                // Beyond 2^53 a float no longer holds every whole number.
                if *ty == AttributeType::Int && q.value.abs() > 9_007_199_254_740_992.0 {
                    self.push(
                        Diagnostic::new(
                            Code::ValueOutOfType,
                            q.span,
                            format!("{what} is too large"),
                            "too large",
                        )
                        .with_help("whole numbers go up to 9007199254740992"),
                    );
                    return None;
                }
                Some(AttributeValue::Number(q.value))
            }
            (_, Value::Quantity(q)) if dimension.is_some() => {
                let dimension = dimension.unwrap_or(Dimension::Length);
                units::to_si(q, dimension, Bare::Rejected, &what, &mut self.diagnostics)
                    .map(AttributeValue::Number)
            }
            _ => {
                let expected = match ty {
                    AttributeType::Enum(variants) => format!("one of {}", variants.join(", ")),
                    AttributeType::Bool => "`true` or `false`".into(),
                    AttributeType::Int => "a whole number".into(),
                    AttributeType::Number => "a number".into(),
                    AttributeType::Length | AttributeType::Duration | AttributeType::Speed => {
                        let d = dimension.unwrap_or(Dimension::Length);
                        format!("{} ({})", d.noun(), d.examples())
                    }
                };
                self.push(
                    Diagnostic::new(
                        Code::ValueOutOfType,
                        value.span(),
                        format!("{what} expects {expected}"),
                        "wrong kind of value",
                    )
                    .with_help(format!("write {expected}")),
                );
                None
            }
        }
    }

    /// Checks `where` comparisons; `vars` maps variables to feature kinds.
    pub(super) fn conditions(
        &mut self,
        comparisons: &[Comparison],
        vars: &[(String, String, Span)],
    ) -> Option<Vec<Condition>> {
        let mut out = Vec::new();
        let mut ok = true;
        for comparison in comparisons {
            let Some((_, kind, _)) = vars.iter().find(|(v, ..)| *v == comparison.var.text) else {
                self.unbound(&comparison.var, vars);
                ok = false;
                continue;
            };
            let Some(feature) = self.feature(kind) else {
                // Undeclared feature kind: warned where it is observed; its
                // attributes cannot be checked, so the value is kept as written.
                out.push(Condition {
                    var: comparison.var.text.clone(),
                    attribute: comparison.attribute.text.clone(),
                    op: comparison.op,
                    value: unchecked_value(&comparison.value),
                });
                continue;
            };
            let Some(attribute) =
                feature.attributes.iter().find(|a| a.name == comparison.attribute.text).cloned()
            else {
                let names = feature.attributes.iter().map(|a| a.name.as_str());
                let mut diagnostic = Diagnostic::new(
                    Code::UnknownAttribute,
                    comparison.attribute.span,
                    format!("feature `{kind}` has no attribute `{}`", comparison.attribute.text),
                    "unknown attribute",
                );
                if let Some(close) = crate::suggest::closest(&comparison.attribute.text, names) {
                    diagnostic = diagnostic.with_help(format!("did you mean `{close}`?"));
                } else if let Some(span) = self.names.name_span(kind) {
                    diagnostic = diagnostic.with_label(span, format!("`{kind}` is declared here"));
                }
                self.push(diagnostic);
                ok = false;
                continue;
            };
            if comparison.op.is_ordering()
                && matches!(attribute.ty, AttributeType::Enum(_) | AttributeType::Bool)
            {
                self.push(
                    Diagnostic::new(
                        Code::TypeMismatch,
                        comparison.span,
                        format!("attribute `{}` has no order", attribute.name),
                        "ordering comparison",
                    )
                    .with_help("compare it with `==` or `!=`"),
                );
                ok = false;
                continue;
            }
            match self.attribute_value(&attribute.ty, &attribute.name, &comparison.value) {
                Some(value) => out.push(Condition {
                    var: comparison.var.text.clone(),
                    attribute: attribute.name.clone(),
                    op: comparison.op,
                    value,
                }),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    pub(super) fn unbound(&mut self, var: &Ident, vars: &[(String, String, Span)]) {
        let mut diagnostic = Diagnostic::new(
            Code::UnboundVariable,
            var.span,
            format!("variable `{}` is not bound here", var.text),
            "unbound",
        );
        diagnostic = match crate::suggest::closest(&var.text, vars.iter().map(|(v, ..)| v.as_str())) {
            Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
            None => {
                diagnostic.with_help(format!("bind it first, for instance `on fire {} => ...`", var.text))
            }
        };
        self.push(diagnostic);
    }

    /// A position in metres, checked to lie inside the world's area.
    pub(super) fn position(&mut self, position: &Position, what: &str) -> Option<(f64, f64)> {
        let x = units::to_si(&position.x, Dimension::Length, Bare::Metres, what, &mut self.diagnostics);
        let y = units::to_si(&position.y, Dimension::Length, Bare::Metres, what, &mut self.diagnostics);
        let (x, y) = (x?, y?);
        if let Some(world) = &self.model.world
            && (!(0.0..=world.width).contains(&x) || !(0.0..=world.height).contains(&y))
        {
            let (width, height, name) = (world.width, world.height, world.name.clone());
            let world_span = self.names.name_span(&name).unwrap_or(world.span);
            self.push(
                Diagnostic::new(
                    Code::OutsideWorld,
                    position.span,
                    format!("{what} ({x}, {y}) lies outside world `{name}`"),
                    "outside the area",
                )
                .with_label(world_span, format!("the area is {width} m x {height} m"))
                .with_help(format!("positions run from (0, 0) to ({width}, {height})")),
            );
            return None;
        }
        Some((x, y))
    }
}

/// A comparison value of an undeclared feature's attribute, as written
/// (quantities in SI when their unit is known).
fn unchecked_value(value: &Value) -> AttributeValue {
    match value {
        Value::Bool(b, _) => AttributeValue::Bool(*b),
        Value::Name(name) => AttributeValue::Variant(name.text.clone()),
        Value::Quantity(q) => {
            let factor = q.unit.as_ref().and_then(|u| units::lookup(&u.text)).map_or(1.0, |(_, f)| f);
            AttributeValue::Number(q.value * factor)
        }
    }
}
