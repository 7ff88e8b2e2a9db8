//! Parsing the raw LTL of `ltl "..."` statements into [`model::Formula`].
//!
//! Syntax (Spot's common subset): `G F X`, `U R W M`, `! & | -> <->`
//! (also `&&`, `||`, `[]`, `<>`), `true`, `false`, parentheses, and task
//! names as propositions. Operators bind loosest first: `<->`, `->`
//! (right), `|`, `&`, then the binary temporal operators (right), then
//! prefix operators.

use crate::model::Formula;
use crate::parse::MAX_NESTING;

/// Most tokens one raw formula may have; it bounds the depth of the tree.
const MAX_TOKENS: usize = 4000;

/// A syntax error at a byte offset of the formula text.
#[derive(Debug, PartialEq)]
pub struct LtlError {
    pub offset: usize,
    pub message: String,
    /// Over the size or nesting limits, rather than malformed.
    pub too_large: bool,
}

impl LtlError {
    fn syntax(offset: usize, message: String) -> Self {
        LtlError { offset, message, too_large: false }
    }

    fn too_large(offset: usize, message: String) -> Self {
        LtlError { offset, message, too_large: true }
    }
}

/// Parses `text`; `atom` turns a proposition name at a byte offset into a
/// formula (or reports it and returns a placeholder).
pub fn parse(text: &str, atom: &mut dyn FnMut(&str, usize) -> Formula) -> Result<Formula, LtlError> {
    let tokens = lex(text)?;
    if tokens.len() > MAX_TOKENS {
        let message = format!("formula of {} tokens; the limit is {MAX_TOKENS}", tokens.len());
        return Err(LtlError::too_large(0, message));
    }
    let mut parser = Parser { tokens, pos: 0, depth: 0, end: text.len(), atom };
    let formula = parser.equiv()?;
    match parser.tokens.get(parser.pos) {
        None => Ok(formula),
        Some(&(offset, ref token)) => Err(LtlError::syntax(offset, format!("unexpected `{token}`"))),
    }
}

fn lex(text: &str) -> Result<Vec<(usize, String)>, LtlError> {
    let mut tokens = Vec::new();
    let mut chars = text.char_indices().peekable();
    while let Some(&(i, c)) = chars.peek() {
        if c.is_whitespace() {
            chars.next();
        } else if c.is_ascii_alphabetic() || c == '_' {
            let mut end = i;
            while let Some(&(j, d)) = chars.peek() {
                if !(d.is_ascii_alphanumeric() || d == '_') {
                    break;
                }
                end = j + d.len_utf8();
                chars.next();
            }
            tokens.push((i, text[i..end].to_string()));
        } else {
            let rest = &text[i..];
            let symbol = ["<->", "->", "&&", "||", "[]", "<>", "!", "&", "|", "(", ")"]
                .into_iter()
                .find(|s| rest.starts_with(s))
                .ok_or_else(|| LtlError::syntax(i, format!("unexpected character `{c}`")))?;
            tokens.push((i, symbol.to_string()));
            for _ in 0..symbol.len() {
                chars.next();
            }
        }
    }
    Ok(tokens)
}

struct Parser<'a> {
    tokens: Vec<(usize, String)>,
    pos: usize,
    depth: usize,
    end: usize,
    atom: &'a mut dyn FnMut(&str, usize) -> Formula,
}

fn boxed(f: fn(Box<Formula>, Box<Formula>) -> Formula, a: Formula, b: Formula) -> Formula {
    f(Box::new(a), Box::new(b))
}

impl Parser<'_> {
    fn peek(&self) -> Option<&str> {
        self.tokens.get(self.pos).map(|(_, t)| t.as_str())
    }

    fn eat(&mut self, token: &str) -> bool {
        let found = self.peek() == Some(token);
        if found {
            self.pos += 1;
        }
        found
    }

    fn offset(&self) -> usize {
        self.tokens.get(self.pos).map_or(self.end, |(o, _)| *o)
    }

    fn equiv(&mut self) -> Result<Formula, LtlError> {
        let mut left = self.implies()?;
        while self.eat("<->") {
            let right = self.implies()?;
            left = boxed(Formula::Equiv, left, right);
        }
        Ok(left)
    }

    fn implies(&mut self) -> Result<Formula, LtlError> {
        let left = self.or()?;
        if self.eat("->") {
            let right = self.nested(Self::implies)?;
            return Ok(boxed(Formula::Implies, left, right));
        }
        Ok(left)
    }

    fn or(&mut self) -> Result<Formula, LtlError> {
        let mut left = self.and()?;
        while self.eat("|") || self.eat("||") {
            let right = self.and()?;
            left = boxed(Formula::Or, left, right);
        }
        Ok(left)
    }

    fn and(&mut self) -> Result<Formula, LtlError> {
        let mut left = self.binary()?;
        while self.eat("&") || self.eat("&&") {
            let right = self.binary()?;
            left = boxed(Formula::And, left, right);
        }
        Ok(left)
    }

    fn binary(&mut self) -> Result<Formula, LtlError> {
        let left = self.unary()?;
        let op: fn(Box<Formula>, Box<Formula>) -> Formula = match self.peek() {
            Some("U") => Formula::Until,
            Some("R") => Formula::Release,
            Some("W") => Formula::WeakUntil,
            Some("M") => Formula::StrongRelease,
            _ => return Ok(left),
        };
        self.pos += 1;
        let right = self.nested(Self::binary)?;
        Ok(boxed(op, left, right))
    }

    fn unary(&mut self) -> Result<Formula, LtlError> {
        let op: fn(Box<Formula>) -> Formula = match self.peek() {
            Some("!") => Formula::Not,
            Some("G" | "[]") => Formula::Always,
            Some("F" | "<>") => Formula::Eventually,
            Some("X") => Formula::Next,
            _ => return self.primary(),
        };
        self.pos += 1;
        let operand = self.nested(Self::unary)?;
        Ok(op(Box::new(operand)))
    }

    fn primary(&mut self) -> Result<Formula, LtlError> {
        let offset = self.offset();
        let Some(token) = self.peek().map(str::to_string) else {
            return Err(LtlError::syntax(offset, "expected a formula, found the end".into()));
        };
        self.pos += 1;
        match token.as_str() {
            "true" => Ok(Formula::Bool(true)),
            "false" => Ok(Formula::Bool(false)),
            "(" => {
                let inner = self.nested(Self::equiv)?;
                if !self.eat(")") {
                    return Err(LtlError::syntax(self.offset(), "expected `)`".into()));
                }
                Ok(inner)
            }
            name if name.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_') => {
                Ok((self.atom)(name, offset))
            }
            other => Err(LtlError::syntax(offset, format!("expected a formula, found `{other}`"))),
        }
    }

    fn nested(&mut self, rule: fn(&mut Self) -> Result<Formula, LtlError>) -> Result<Formula, LtlError> {
        self.depth += 1;
        if self.depth > MAX_NESTING * 4 {
            return Err(LtlError::too_large(self.offset(), "formula nested too deeply".into()));
        }
        let result = rule(self);
        self.depth -= 1;
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_names(text: &str) -> Result<Formula, LtlError> {
        parse(text, &mut |name, _| {
            Formula::Task(crate::model::TaskAtom {
                task: crate::model::TaskId(name.len() as u32),
                args: vec![name.to_string()],
            })
        })
    }

    fn atom(name: &str) -> Box<Formula> {
        Box::new(Formula::Task(crate::model::TaskAtom {
            task: crate::model::TaskId(name.len() as u32),
            args: vec![name.into()],
        }))
    }

    #[test]
    fn precedence_and_associativity() {
        let f = parse_names("G F a & b U c U d").unwrap();
        let expected = Formula::And(
            Box::new(Formula::Always(Box::new(Formula::Eventually(atom("a"))))),
            Box::new(Formula::Until(atom("b"), Box::new(Formula::Until(atom("c"), atom("d"))))),
        );
        assert_eq!(f, expected);
        let f = parse_names("a -> b -> c").unwrap();
        assert_eq!(f, Formula::Implies(atom("a"), Box::new(Formula::Implies(atom("b"), atom("c")))));
    }

    #[test]
    fn errors_point_at_the_offending_token() {
        assert_eq!(parse_names("G (a").unwrap_err().offset, 4);
        assert_eq!(parse_names("a & & b").unwrap_err().offset, 4);
        assert_eq!(parse_names("a $ b").unwrap_err().offset, 2);
        let deep = "(".repeat(300) + "a" + &")".repeat(300);
        assert!(parse_names(&deep).unwrap_err().message.contains("deeply"));
        let long = "a".to_string() + &" & a".repeat(5000);
        assert!(parse_names(&long).unwrap_err().message.contains("limit"));
    }
}
