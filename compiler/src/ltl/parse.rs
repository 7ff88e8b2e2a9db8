//! Spot's LTL syntax to a spanned [`Expr`] tree.
//!
//! Operators, loosest first (Spot's own precedence): `->` `<->` (right),
//! `|`, `xor`, `&`, then `U R W M` (right), then the prefix operators
//! `! X F G`. Aliases: `||` `\/` for `|`, `&&` `/\` for `&`, `=>` `-->` for
//! `->`, `<=>` `<-->` for `<->`, `^` for `xor`, `[]` for `G`, `<>` for `F`,
//! `V` for `R`, `1`/`0` for `true`/`false`, `~` for `!`. Propositions are
//! words (`fire`, `p1`, `ext_sf`) or double-quoted strings (with `\"` and
//! `\\` escapes). As in Spot, `F`, `G` and `X` letters glued in front of a
//! word are operators (`GFp1` is `G F p1`, `FOO` is `F OO`), except the one
//! right before a digit, which starts a proposition (`X1`, `FG0` is
//! `F G0`); `true`/`false` are constants in any case.

use crate::diagnostic::{Code, Diagnostic};
use crate::parse::MAX_NESTING;
use crate::source::Span;

/// Most tokens one formula may have; it bounds the depth of the tree.
pub const MAX_TOKENS: usize = 4000;

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    /// Byte range in the formula text.
    pub start: usize,
    pub end: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    Bool(bool),
    Prop(String),
    Unary(UnaryOp, Box<Expr>),
    Binary(BinaryOp, Box<Expr>, Box<Expr>),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UnaryOp {
    Not,
    Next,
    Finally,
    Globally,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinaryOp {
    And,
    Or,
    Xor,
    Implies,
    Equiv,
    Until,
    Release,
    WeakUntil,
    StrongRelease,
}

/// A syntax error at a byte offset of the formula text.
#[derive(Debug, PartialEq)]
pub struct LtlError {
    pub offset: usize,
    pub message: String,
    /// Over the size or nesting limits, rather than malformed.
    pub too_large: bool,
}

impl LtlError {
    /// The diagnostic for this error in formula `text`; `span` maps a byte
    /// range of the text to the source (the range is one character, or one
    /// byte past the end). `propositions` says what propositions are here.
    pub fn to_diagnostic(
        &self,
        text: &str,
        span: impl Fn(usize, usize) -> Span,
        propositions: &str,
    ) -> Diagnostic {
        let at = self.offset.min(text.len());
        let len = text[at..].chars().next().map_or(1, char::len_utf8);
        let span = span(at, at + len);
        if self.too_large {
            Diagnostic::new(Code::TooDeep, span, self.message.clone(), "this formula is too large")
                .with_help("split it into several formulas")
        } else {
            Diagnostic::new(Code::LtlSyntax, span, format!("invalid LTL: {}", self.message), "here")
                .with_help(format!(
                    "LTL uses G F X U R W M, ! & | -> <-> xor, true, false and {propositions}"
                ))
        }
    }

    fn syntax(offset: usize, message: String) -> Self {
        LtlError { offset, message, too_large: false }
    }

    fn too_large(offset: usize, message: String) -> Self {
        LtlError { offset, message, too_large: true }
    }
}

#[derive(Clone, Debug, PartialEq)]
enum Token {
    Word(String),
    Quoted(String),
    Symbol(&'static str),
}

pub fn parse(text: &str) -> Result<Expr, LtlError> {
    let tokens = lex(text)?;
    if tokens.len() > MAX_TOKENS {
        let message = format!("formula of {} tokens; the limit is {MAX_TOKENS}", tokens.len());
        return Err(LtlError::too_large(0, message));
    }
    let mut parser = Parser { tokens, pos: 0, depth: 0, end: text.len() };
    let expr = parser.implication()?;
    match parser.tokens.get(parser.pos) {
        None => Ok(expr),
        Some((start, _, token)) => Err(LtlError::syntax(*start, format!("unexpected {}", describe(token)))),
    }
}

fn describe(token: &Token) -> String {
    match token {
        Token::Word(w) => format!("`{w}`"),
        Token::Quoted(q) => format!("`\"{q}\"`"),
        Token::Symbol(s) => format!("`{s}`"),
    }
}

const SYMBOLS: &[&str] = &[
    "<-->", "-->", "<->", "<=>", "->", "=>", "&&", "||", "/\\", "\\/", "[]", "<>", "!", "~", "&", "|", "^",
    "(", ")",
];

/// The Unicode operators Spot reads and prints, with their ASCII forms.
const UNICODE: &[(&str, &str)] = &[
    ("¬", "!"),
    ("∧", "&"),
    ("∨", "|"),
    ("→", "->"),
    ("↔", "<->"),
    ("⊕", "^"),
    ("□", "[]"),
    ("◇", "<>"),
    ("○", "X"),
    ("⊤", "true"),
    ("⊥", "false"),
];

/// Tokens with their byte ranges. Words that glue `F`/`G`/`X` in front of a
/// proposition are split here.
fn lex(text: &str) -> Result<Vec<(usize, usize, Token)>, LtlError> {
    let mut tokens = Vec::new();
    let bytes = text.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        if c.is_ascii_whitespace() {
            i += 1;
        } else if c == b'"' {
            let mut name = String::new();
            let mut j = i + 1;
            loop {
                match bytes.get(j) {
                    None => return Err(LtlError::syntax(i, "unterminated quoted proposition".into())),
                    Some(b'"') => break,
                    Some(b'\\') if matches!(bytes.get(j + 1), Some(b'"' | b'\\')) => {
                        name.push(bytes[j + 1] as char);
                        j += 2;
                    }
                    Some(_) => {
                        let ch = text[j..].chars().next().unwrap_or('?');
                        name.push(ch);
                        j += ch.len_utf8();
                    }
                }
            }
            tokens.push((i, j + 1, Token::Quoted(name)));
            i = j + 1;
        } else if c.is_ascii_alphanumeric() || c == b'_' {
            let len = text[i..]
                .find(|ch: char| !(ch.is_ascii_alphanumeric() || ch == '_' || ch == '.'))
                .unwrap_or(text.len() - i);
            let word = &text[i..i + len];
            // `GFp` is `G F p`: operator letters glued in front of a word,
            // but the one right before a digit starts a proposition (`X1`).
            let wb = word.as_bytes();
            let mut ops = 0;
            while ops < wb.len()
                && matches!(wb[ops], b'F' | b'G' | b'X')
                && !wb.get(ops + 1).is_some_and(|b| b.is_ascii_digit())
            {
                ops += 1;
            }
            let rest = &word[ops..];
            let constant = word.eq_ignore_ascii_case("true") || word.eq_ignore_ascii_case("false");
            let glued = ops > 0 && !constant;
            if glued {
                for k in 0..ops {
                    tokens.push((i + k, i + k + 1, Token::Word(word[k..k + 1].to_string())));
                }
                if !rest.is_empty() {
                    tokens.push((i + ops, i + len, Token::Word(rest.to_string())));
                }
            } else {
                tokens.push((i, i + len, Token::Word(word.to_string())));
            }
            i += len;
        } else if let Some((unicode, token)) = UNICODE.iter().find(|(u, _)| text[i..].starts_with(*u)) {
            let token = match *token {
                "X" | "true" | "false" => Token::Word(token.to_string()),
                symbol => Token::Symbol(symbol),
            };
            tokens.push((i, i + unicode.len(), token));
            i += unicode.len();
        } else {
            let symbol = SYMBOLS.iter().find(|s| text[i..].starts_with(**s)).ok_or_else(|| {
                let ch = text[i..].chars().next().unwrap_or('?');
                LtlError::syntax(i, format!("unexpected character `{ch}`"))
            })?;
            tokens.push((i, i + symbol.len(), Token::Symbol(symbol)));
            i += symbol.len();
        }
    }
    Ok(tokens)
}

struct Parser {
    tokens: Vec<(usize, usize, Token)>,
    pos: usize,
    depth: usize,
    end: usize,
}

fn node(kind: ExprKind, start: usize, end: usize) -> Expr {
    Expr { kind, start, end }
}

fn binary(op: BinaryOp, left: Expr, right: Expr) -> Expr {
    let (start, end) = (left.start, right.end);
    node(ExprKind::Binary(op, Box::new(left), Box::new(right)), start, end)
}

impl Parser {
    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.pos).map(|(_, _, t)| t)
    }

    fn is_symbol(&self, options: &[&str]) -> bool {
        matches!(self.peek(), Some(Token::Symbol(s)) if options.contains(s))
    }

    fn is_word(&self, options: &[&str]) -> bool {
        matches!(self.peek(), Some(Token::Word(w)) if options.contains(&w.as_str()))
    }

    fn offset(&self) -> usize {
        self.tokens.get(self.pos).map_or(self.end, |(start, ..)| *start)
    }

    fn nested(&mut self, rule: fn(&mut Self) -> Result<Expr, LtlError>) -> Result<Expr, LtlError> {
        self.depth += 1;
        if self.depth > MAX_NESTING * 4 {
            return Err(LtlError::too_large(self.offset(), "formula nested too deeply".into()));
        }
        let result = rule(self);
        self.depth -= 1;
        result
    }

    /// `->` and `<->`: one level, grouping to the right.
    fn implication(&mut self) -> Result<Expr, LtlError> {
        let left = self.or()?;
        let op = if self.is_symbol(&["->", "=>", "-->"]) {
            BinaryOp::Implies
        } else if self.is_symbol(&["<->", "<=>", "<-->"]) {
            BinaryOp::Equiv
        } else {
            return Ok(left);
        };
        self.pos += 1;
        let right = self.nested(Self::implication)?;
        Ok(binary(op, left, right))
    }

    fn or(&mut self) -> Result<Expr, LtlError> {
        self.left_assoc(BinaryOp::Or, &["|", "||", "\\/"], &[], Self::xor)
    }

    fn xor(&mut self) -> Result<Expr, LtlError> {
        self.left_assoc(BinaryOp::Xor, &["^"], &["xor"], Self::and)
    }

    fn and(&mut self) -> Result<Expr, LtlError> {
        self.left_assoc(BinaryOp::And, &["&", "&&", "/\\"], &[], Self::temporal)
    }

    /// `operand (op operand)*`, grouping to the left; `op` is one of the
    /// symbols or words given.
    fn left_assoc(
        &mut self,
        op: BinaryOp,
        symbols: &[&str],
        words: &[&str],
        operand: fn(&mut Self) -> Result<Expr, LtlError>,
    ) -> Result<Expr, LtlError> {
        let mut left = operand(self)?;
        while self.is_symbol(symbols) || self.is_word(words) {
            self.pos += 1;
            let right = operand(self)?;
            left = binary(op, left, right);
        }
        Ok(left)
    }

    /// `U R W M`, grouping to the right.
    fn temporal(&mut self) -> Result<Expr, LtlError> {
        let left = self.prefix()?;
        let op = match self.peek() {
            Some(Token::Word(w)) => match w.as_str() {
                "U" => BinaryOp::Until,
                "R" | "V" => BinaryOp::Release,
                "W" => BinaryOp::WeakUntil,
                "M" => BinaryOp::StrongRelease,
                _ => return Ok(left),
            },
            _ => return Ok(left),
        };
        self.pos += 1;
        let right = self.nested(Self::temporal)?;
        Ok(binary(op, left, right))
    }

    fn prefix(&mut self) -> Result<Expr, LtlError> {
        let start = self.offset();
        let op = match self.peek() {
            Some(Token::Symbol("!" | "~")) => UnaryOp::Not,
            Some(Token::Symbol("[]")) => UnaryOp::Globally,
            Some(Token::Symbol("<>")) => UnaryOp::Finally,
            Some(Token::Word(w)) if w == "X" => UnaryOp::Next,
            Some(Token::Word(w)) if w == "F" => UnaryOp::Finally,
            Some(Token::Word(w)) if w == "G" => UnaryOp::Globally,
            _ => return self.primary(),
        };
        self.pos += 1;
        let operand = self.nested(Self::prefix)?;
        let end = operand.end;
        Ok(node(ExprKind::Unary(op, Box::new(operand)), start, end))
    }

    fn primary(&mut self) -> Result<Expr, LtlError> {
        let Some((start, end, token)) = self.tokens.get(self.pos).cloned() else {
            return Err(LtlError::syntax(self.end, "expected a formula, found the end".into()));
        };
        self.pos += 1;
        match token {
            Token::Symbol("(") => {
                let inner = self.nested(Self::implication)?;
                if !self.is_symbol(&[")"]) {
                    return Err(LtlError::syntax(self.offset(), "expected `)`".into()));
                }
                let close = self.tokens[self.pos].1;
                self.pos += 1;
                Ok(Expr { start, end: close, ..inner })
            }
            Token::Word(w) if w.eq_ignore_ascii_case("true") || w == "1" => {
                Ok(node(ExprKind::Bool(true), start, end))
            }
            Token::Word(w) if w.eq_ignore_ascii_case("false") || w == "0" => {
                Ok(node(ExprKind::Bool(false), start, end))
            }
            Token::Word(w) if matches!(w.as_str(), "U" | "R" | "V" | "W" | "M" | "xor") => {
                Err(LtlError::syntax(start, format!("expected a formula before `{w}`")))
            }
            Token::Word(w) if w.starts_with(|c: char| c.is_ascii_digit()) => {
                Err(LtlError::syntax(start, format!("`{w}` is not a proposition; quote it: `\"{w}\"`")))
            }
            Token::Word(w) | Token::Quoted(w) => Ok(node(ExprKind::Prop(w), start, end)),
            other => Err(LtlError::syntax(start, format!("expected a formula, found {}", describe(&other)))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fully parenthesised, to show the tree.
    fn show(e: &Expr) -> String {
        match &e.kind {
            ExprKind::Bool(b) => b.to_string(),
            ExprKind::Prop(p) => p.clone(),
            ExprKind::Unary(op, x) => format!("{op:?}({})", show(x)),
            ExprKind::Binary(op, a, b) => format!("{op:?}({}, {})", show(a), show(b)),
        }
    }

    fn tree(text: &str) -> String {
        show(&parse(text).unwrap())
    }

    #[test]
    fn spot_precedence() {
        assert_eq!(tree("a -> b <-> c"), "Implies(a, Equiv(b, c))");
        assert_eq!(tree("a | b xor c & d"), "Or(a, Xor(b, And(c, d)))");
        assert_eq!(tree("a & b U c"), "And(a, Until(b, c))");
        assert_eq!(tree("a U b R c"), "Until(a, Release(b, c))");
        assert_eq!(tree("F a U b"), "Until(Finally(a), b)");
        assert_eq!(tree("!a W X b"), "WeakUntil(Not(a), Next(b))");
    }

    #[test]
    fn glued_operators_and_aliases() {
        assert_eq!(tree("GFp1"), "Globally(Finally(p1))");
        assert_eq!(tree("G(p0 -> Fp1)"), "Globally(Implies(p0, Finally(p1)))");
        assert_eq!(tree("[]<> a && b"), "And(Globally(Finally(a)), b)");
        assert_eq!(tree("\"F oo\" V 1"), "Release(F oo, true)");
        assert_eq!(tree("Fire"), "Finally(ire)");
        assert_eq!(tree("FOO & Go"), "And(Finally(OO), Globally(o))");
        assert_eq!(tree("X1 | FG0"), "Or(X1, Finally(G0))");
        assert_eq!(tree("TRUE U False"), "Until(true, false)");
        assert_eq!(tree(r#""a\"b" & "c\\d""#), r#"And(a"b, c\d)"#);
        assert_eq!(tree("ext_sf & ext.lf"), "And(ext_sf, ext.lf)");
    }

    #[test]
    fn spots_unicode_operators() {
        assert_eq!(tree("□◇a ∧ ¬b"), "And(Globally(Finally(a)), Not(b))");
        assert_eq!(tree("a → ○b ↔ c ∨ ⊤"), "Implies(a, Equiv(Next(b), Or(c, true)))");
        assert_eq!(tree("a ⊕ ⊥"), "Xor(a, false)");
        let e = parse("¬a").unwrap();
        assert_eq!((e.start, e.end), (0, 3), "spans are byte ranges");
    }

    #[test]
    fn errors_point_at_the_offending_token() {
        assert_eq!(parse("G (a").unwrap_err().offset, 4);
        assert_eq!(parse("a & & b").unwrap_err().offset, 4);
        assert_eq!(parse("a $ b").unwrap_err().offset, 2);
        assert_eq!(parse("U a").unwrap_err().offset, 0);
        assert!(parse(&("(".repeat(300) + "a" + &")".repeat(300))).unwrap_err().too_large);
        assert!(parse(&("a".to_string() + &" & a".repeat(5000))).unwrap_err().too_large);
    }

    #[test]
    fn spans_cover_their_text() {
        let e = parse("G (a U b)").unwrap();
        assert_eq!((e.start, e.end), (0, 9));
        let ExprKind::Unary(_, inner) = e.kind else { panic!() };
        assert_eq!((inner.start, inner.end), (2, 9));
    }
}
