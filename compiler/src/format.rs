//! `dexterc fmt`: the one canonical layout of a `.dx` file.
//!
//! The formatter owns spacing and indentation; line breaks stay the author's
//! (where a statement is split is a choice of meaning the grammar cannot
//! see), except that runs of blank lines become one, and blank lines after
//! `{`, before `}` and at the ends of the file go. Concretely:
//!
//! - indentation is four spaces per open `{` or `(` at the start of a line;
//! - one space between words and around operators (`=>`, `==`, `|`, `x`),
//!   none before `,` `:` `)` `.`, none after `(` `.`, none between a task
//!   name and its arguments (`extinguish(f)`), one after a keyword before
//!   `(` (`at (3, 4)`), `{}` for an empty block;
//! - a comment after code is two spaces away; comments and strings are kept
//!   byte for byte; lines end in `\n` with no trailing white space.
//!
//! It works on tokens of the source text (so every comment survives), and
//! only on a file that parses without a syntax error. As a last guard the
//! result is parsed again and must give the same syntax tree (spans aside);
//! otherwise the file is left alone. Formatting its own output changes
//! nothing (tested on the shipped missions and generated ones).

use dexter_grammar::RESERVED;

use crate::diagnostic::{Code, Diagnostic};
use crate::parse::parse_file;
use crate::source::FileId;

/// Why a file was not formatted.
#[derive(Debug)]
pub enum FormatError {
    /// The file has syntax errors (the parser's diagnostics).
    Syntax(Vec<Diagnostic>),
    /// The formatted text would not mean the same; a bug in the formatter.
    Changed,
}

/// The canonical layout of `text`, or why it cannot be given.
pub fn format_source(text: &str) -> Result<String, FormatError> {
    let file = FileId(0);
    // A file of comments only declares nothing (E0005), but lays out fine.
    let syntax_errors = |parsed: crate::parse::Parsed| {
        let errors: Vec<Diagnostic> =
            parsed.diagnostics.into_iter().filter(|d| d.code != Code::EmptyFile).collect();
        (parsed.items, errors)
    };
    let (before, errors) = syntax_errors(parse_file(file, text));
    if !errors.is_empty() {
        return Err(FormatError::Syntax(errors));
    }
    let formatted = layout(&tokens(text));
    let (after, errors) = syntax_errors(parse_file(file, &formatted));
    if !errors.is_empty() || strip_spans(&before) != strip_spans(&after) {
        return Err(FormatError::Changed);
    }
    Ok(formatted)
}

/// The syntax tree printed with every span left out, to compare two trees
/// for meaning only.
pub fn strip_spans(items: &[crate::syntax::Item]) -> String {
    without_spans(&format!("{items:?}"))
}

/// Any `Debug` output with the spans it prints left out.
pub fn without_spans(printed: &str) -> String {
    let mut out = String::with_capacity(printed.len());
    let mut rest = printed;
    while let Some(at) = rest.find("Span { file: ") {
        out.push_str(&rest[..at]);
        // A span prints as `Span { file: FileId(0), start: 1, end: 2 }`: no
        // nested braces, so the first `}` closes it.
        rest = rest[at..].split_once('}').map_or("", |(_, after)| after);
    }
    out.push_str(rest);
    out
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Word,
    Number,
    Str,
    LineComment,
    BlockComment,
    Open,
    Close,
    /// `,` `:` `.` and the operators; the text tells which.
    Punct,
}

#[derive(Debug)]
struct Token<'t> {
    kind: Kind,
    text: &'t str,
    /// Line breaks between the previous token and this one.
    breaks: usize,
}

fn is_ident_start(c: char) -> bool {
    c.is_ascii_alphabetic() || c == '_'
}

fn is_ident_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The tokens of a file that parses (so every string and comment is closed).
fn tokens(text: &str) -> Vec<Token<'_>> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut pos = 0;
    let mut breaks = 0;
    while pos < text.len() {
        let rest = &text[pos..];
        let Some(c) = rest.chars().next() else { break };
        let start = pos;
        let kind = match c {
            '\n' => {
                breaks += 1;
                pos += 1;
                continue;
            }
            '\r' => {
                // `\r\n` is one break, a lone `\r` too.
                if bytes.get(pos + 1) != Some(&b'\n') {
                    breaks += 1;
                }
                pos += 1;
                continue;
            }
            ' ' | '\t' | '\u{FEFF}' => {
                pos += c.len_utf8();
                continue;
            }
            '/' if rest.starts_with("//") => {
                pos += rest.find(['\n', '\r']).unwrap_or(rest.len());
                Kind::LineComment
            }
            '/' if rest.starts_with("/*") => {
                pos += rest[2..].find("*/").map_or(rest.len(), |end| end + 4);
                Kind::BlockComment
            }
            '"' => {
                let mut escaped = false;
                let mut end = rest.len();
                for (i, ch) in rest.char_indices().skip(1) {
                    if escaped {
                        escaped = false;
                    } else if ch == '\\' {
                        escaped = true;
                    } else if ch == '"' {
                        end = i + 1;
                        break;
                    }
                }
                pos += end;
                Kind::Str
            }
            '-' | '0'..='9' => {
                pos += 1;
                let digits = |p: &mut usize| {
                    while bytes.get(*p).is_some_and(u8::is_ascii_digit) {
                        *p += 1;
                    }
                };
                digits(&mut pos);
                if bytes.get(pos) == Some(&b'.') && bytes.get(pos + 1).is_some_and(u8::is_ascii_digit) {
                    pos += 1;
                    digits(&mut pos);
                }
                Kind::Number
            }
            c if is_ident_start(c) => {
                let word_end = |from: usize| {
                    text[from..].find(|ch: char| !is_ident_char(ch)).map_or(text.len(), |e| from + e)
                };
                pos = word_end(pos);
                // A unit like `m/s` is one word.
                if bytes.get(pos) == Some(&b'/') && text[pos + 1..].chars().next().is_some_and(is_ident_start)
                {
                    pos = word_end(pos + 1);
                }
                Kind::Word
            }
            '{' | '(' => {
                pos += 1;
                Kind::Open
            }
            '}' | ')' => {
                pos += 1;
                Kind::Close
            }
            _ => {
                let two = ["==", "!=", "<=", ">=", "=>"];
                pos += if two.iter().any(|op| rest.starts_with(op)) { 2 } else { c.len_utf8() };
                Kind::Punct
            }
        };
        out.push(Token { kind, text: &text[start..pos], breaks });
        breaks = 0;
    }
    out
}

/// Whether `next` follows `prev` on one line with no space between them.
fn glued(prev: &Token<'_>, next: &Token<'_>) -> bool {
    match (prev.kind, next.kind) {
        (Kind::Open, Kind::Close) => true,
        (_, Kind::LineComment | Kind::BlockComment) | (Kind::LineComment | Kind::BlockComment, _) => false,
        _ if matches!(next.text, "," | ":" | "." | ")") => true,
        _ if matches!(prev.text, "(" | ".") => true,
        (Kind::Word, Kind::Open) if next.text == "(" => !RESERVED.contains(&prev.text),
        _ => false,
    }
}

fn layout(tokens: &[Token<'_>]) -> String {
    let mut out = String::new();
    let mut depth: usize = 0;
    let mut prev: Option<&Token<'_>> = None;
    for token in tokens {
        if token.kind == Kind::Close {
            depth = depth.saturating_sub(1);
        }
        match prev {
            None => {}
            Some(prev) if token.breaks > 0 => {
                // A blank line is kept unless it only pads a block's edge.
                let blank = token.breaks > 1 && !(prev.kind == Kind::Open || token.kind == Kind::Close);
                out.push('\n');
                if blank {
                    out.push('\n');
                }
            }
            Some(prev) => {
                if matches!(token.kind, Kind::LineComment | Kind::BlockComment) {
                    out.push_str("  ");
                } else if !glued(prev, token) {
                    out.push(' ');
                }
            }
        }
        if prev.is_none() || token.breaks > 0 {
            for _ in 0..depth {
                out.push_str("    ");
            }
        }
        // Line comments lose trailing white space; nothing else has any.
        if token.kind == Kind::LineComment {
            out.push_str(token.text.trim_end());
        } else {
            out.push_str(token.text);
        }
        if token.kind == Kind::Open {
            depth += 1;
        }
        prev = Some(token);
    }
    if !out.is_empty() {
        out.push('\n');
    }
    out
}
