//! Units of measure: which unit names exist, their dimension, and the
//! conversion of a written quantity to SI (metres, seconds, metres per second).

use crate::diagnostic::{Code, Diagnostic};
use crate::syntax::Quantity;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dimension {
    Length,
    Duration,
    Speed,
}

impl Dimension {
    pub fn noun(self) -> &'static str {
        match self {
            Dimension::Length => "a length",
            Dimension::Duration => "a duration",
            Dimension::Speed => "a speed",
        }
    }

    pub fn examples(self) -> &'static str {
        match self {
            Dimension::Length => "m or km",
            Dimension::Duration => "s, min or h",
            Dimension::Speed => "m/s or km/h",
        }
    }
}

/// Unit name, dimension, factor to SI.
const UNITS: &[(&str, Dimension, f64)] = &[
    ("m", Dimension::Length, 1.0),
    ("km", Dimension::Length, 1000.0),
    ("s", Dimension::Duration, 1.0),
    ("min", Dimension::Duration, 60.0),
    ("h", Dimension::Duration, 3600.0),
    ("m/s", Dimension::Speed, 1.0),
    ("km/h", Dimension::Speed, 1000.0 / 3600.0),
];

pub fn lookup(unit: &str) -> Option<(Dimension, f64)> {
    UNITS.iter().find(|(name, ..)| *name == unit).map(|&(_, dim, factor)| (dim, factor))
}

pub fn unit_names() -> impl Iterator<Item = &'static str> {
    UNITS.iter().map(|(name, ..)| *name)
}

/// What a bare number (no unit) means where a quantity is expected.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Bare {
    /// Positions: a bare number is in metres.
    Metres,
    /// Everywhere else a unit is required.
    Rejected,
}

/// The quantity in SI units if it has `expected` dimension; otherwise a
/// diagnostic. `what` names the place ("the duration of skill `lift`").
pub fn to_si(
    quantity: &Quantity,
    expected: Dimension,
    bare: Bare,
    what: &str,
    diagnostics: &mut Vec<Diagnostic>,
) -> Option<f64> {
    let Some(unit) = &quantity.unit else {
        if bare == Bare::Metres && expected == Dimension::Length {
            return Some(quantity.value);
        }
        diagnostics.push(
            Diagnostic::new(
                Code::UnitMismatch,
                quantity.span,
                format!("{what} needs a unit"),
                format!("expected {}", expected.noun()),
            )
            .with_help(format!(
                "write the unit after the number: {} {}",
                quantity.value,
                first_unit(expected)
            )),
        );
        return None;
    };
    let Some((dimension, factor)) = lookup(&unit.text) else {
        let names: Vec<_> = unit_names().collect();
        let mut diagnostic = Diagnostic::new(
            Code::UnknownUnit,
            unit.span,
            format!("unknown unit `{}`", unit.text),
            "not a unit",
        );
        diagnostic = match crate::suggest::closest(&unit.text, names.iter().copied()) {
            Some(close) => {
                diagnostic.with_help(format!("did you mean `{close}`? units are {}", names.join(", ")))
            }
            None => diagnostic.with_help(format!("units are {}", names.join(", "))),
        };
        diagnostics.push(diagnostic);
        return None;
    };
    if dimension != expected {
        diagnostics.push(
            Diagnostic::new(
                Code::UnitMismatch,
                unit.span,
                format!("{what} must be {}, but `{}` is {}", expected.noun(), unit.text, dimension.noun()),
                format!("{} unit", dimension.noun()),
            )
            .with_help(format!("use {}", expected.examples())),
        );
        return None;
    }
    Some(quantity.value * factor)
}

fn first_unit(dimension: Dimension) -> &'static str {
    UNITS.iter().find(|(_, dim, _)| *dim == dimension).map_or("", |(name, ..)| name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::{FileId, Span};
    use crate::syntax::Ident;

    fn quantity(value: f64, unit: Option<&str>) -> Quantity {
        let span = Span::new(FileId(0), 0, 1);
        Quantity { value, unit: unit.map(|u| Ident { text: u.into(), span }), span }
    }

    #[test]
    fn converts_to_si() {
        let mut diags = vec![];
        let two_min =
            to_si(&quantity(2.0, Some("min")), Dimension::Duration, Bare::Rejected, "x", &mut diags);
        assert_eq!(two_min, Some(120.0));
        let speed = to_si(&quantity(36.0, Some("km/h")), Dimension::Speed, Bare::Rejected, "x", &mut diags);
        assert!((speed.unwrap() - 10.0).abs() < 1e-9);
        assert!(diags.is_empty());
    }

    #[test]
    fn rejects_wrong_dimension_unknown_unit_and_missing_unit() {
        let mut diags = vec![];
        assert_eq!(
            to_si(&quantity(4.0, Some("m")), Dimension::Duration, Bare::Rejected, "x", &mut diags),
            None
        );
        assert_eq!(
            to_si(&quantity(4.0, Some("sec")), Dimension::Duration, Bare::Rejected, "x", &mut diags),
            None
        );
        assert_eq!(to_si(&quantity(4.0, None), Dimension::Duration, Bare::Rejected, "x", &mut diags), None);
        assert_eq!(to_si(&quantity(4.0, None), Dimension::Length, Bare::Metres, "x", &mut diags), Some(4.0));
        let codes: Vec<_> = diags.iter().map(|d| d.code).collect();
        assert_eq!(codes, [Code::UnitMismatch, Code::UnknownUnit, Code::UnitMismatch]);
    }
}
