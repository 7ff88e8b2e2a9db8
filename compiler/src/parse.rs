//! Parsing one file: pest pairs lowered into the spanned [`crate::syntax`] tree.
//!
//! Parsing never fails: it returns the items it could read and a diagnostic
//! for each one it could not. Items are parsed one at a time; after a broken
//! item, parsing resumes at the next line that starts with an item keyword,
//! so one mistake does not hide the others. Syntax errors speak of words a
//! user knows ("expected a name"), never of grammar rules.

use dexter_grammar::pest::Parser;
use dexter_grammar::pest::error::{ErrorVariant, InputLocation};
use dexter_grammar::pest::iterators::Pair;
use dexter_grammar::{DexterParser, Rule};

use crate::diagnostic::{Code, Diagnostic};
use crate::relocate::Relocate;
use crate::source::{FileId, Span};
use crate::syntax::*;

/// Deepest nesting of parentheses and braces accepted; it bounds the
/// recursion of every later stage too.
pub const MAX_NESTING: usize = 64;

/// Most operators one formula may have; it bounds the depth of formula
/// trees, which later stages walk recursively.
pub const MAX_FORMULA_OPERATORS: usize = 1000;

/// Most pest calls one item may take, against pathological backtracking.
const CALL_LIMIT: usize = 50_000_000;

const AN_ITEM: &str =
    "an item (`import`, `world`, `feature`, `skill`, `robot`, `task`, `mission`, `strategy` or `policy`)";

const ITEM_KEYWORDS: &[&str] =
    &["import", "world", "feature", "skill", "robot", "task", "mission", "strategy", "policy"];

#[derive(Clone, Debug, Default)]
pub struct Parsed {
    pub items: Vec<Item>,
    pub diagnostics: Vec<Diagnostic>,
}

pub fn parse_file(file: FileId, text: &str) -> Parsed {
    parse_items(file, text, None)
}

/// The items of the last parse of a file that parsed cleanly, by their
/// text, for [`parse_file_reusing`].
#[derive(Clone, Debug, Default)]
pub struct ItemCache {
    items: rustc_hash::FxHashMap<String, CachedItem>,
}

#[derive(Clone, Debug)]
struct CachedItem {
    file: FileId,
    start: usize,
    /// Where the item ended, from its start.
    len: usize,
    item: Option<Item>,
    diagnostics: Vec<Diagnostic>,
}

/// [`parse_file`], reusing from `cache` every item whose text (up to the
/// next item) is unchanged; the cache then holds this parse's items. An
/// item's parse depends only on that text, so the result is the same as
/// `parse_file`'s: an edit costs the items it touches, not the file.
pub fn parse_file_reusing(file: FileId, text: &str, cache: &mut ItemCache) -> Parsed {
    parse_items(file, text, Some(cache))
}

fn parse_items(file: FileId, text: &str, mut cache: Option<&mut ItemCache>) -> Parsed {
    let mut previous = cache.as_deref_mut().map(|c| std::mem::take(&mut c.items));
    static LIMITS: std::sync::Once = std::sync::Once::new();
    LIMITS.call_once(|| {
        dexter_grammar::pest::set_call_limit(std::num::NonZeroUsize::new(CALL_LIMIT));
    });

    let mut parsed = Parsed::default();
    let mut pos = 0;
    loop {
        pos = match skip_trivia(text, pos) {
            Ok(pos) => pos,
            Err(start) => {
                parsed.diagnostics.push(
                    Diagnostic::new(
                        Code::Syntax,
                        Span::new(file, start, start + 2),
                        "unterminated block comment",
                        "this comment is never closed",
                    )
                    .with_help("close it with `*/`"),
                );
                break;
            }
        };
        if pos >= text.len() {
            break;
        }
        // Each item is parsed on its own slice of text, up to where the
        // next item starts (see `item_boundary`), so that work, pest's
        // error reporting among it, stays linear in the file, and so that a
        // broken item never swallows the next one.
        let scan = scan_item(text, pos);
        let end = scan.end;
        if let Some(offset) = scan.too_deep {
            parsed.diagnostics.push(too_deep_diagnostic(file, offset));
            pos = end;
            continue;
        }
        let slice = &text[pos..end];
        // An item's text seen last time: moved, not parsed. (Taken out, so a
        // text that occurs twice is parsed the second time.)
        if let Some((key, mut cached)) = previous.as_mut().and_then(|p| p.remove_entry(slice)) {
            let delta = pos as isize - cached.start as isize;
            // Items before the edit stay where they were.
            if delta != 0 || cached.file != file {
                cached.item.relocate(file, delta);
                cached.diagnostics.relocate(file, delta);
                (cached.file, cached.start) = (file, pos);
            }
            parsed.items.extend(cached.item.clone());
            parsed.diagnostics.extend(cached.diagnostics.iter().cloned());
            pos += cached.len;
            if let Some(cache) = cache.as_deref_mut() {
                cache.items.insert(key, cached);
            }
            continue;
        }
        let result = DexterParser::parse(Rule::item, slice);
        match result {
            Ok(mut pairs) => {
                let Some(pair) = pairs.next() else { break };
                let item_end = pos + pair.as_span().end();
                let first_diagnostic = parsed.diagnostics.len();
                let mut lower = Lower { file, text, offset: pos, diagnostics: &mut parsed.diagnostics };
                let item = lower.item(pair);
                if let Some(cache) = cache.as_deref_mut() {
                    let diagnostics = parsed.diagnostics[first_diagnostic..].to_vec();
                    // A zero-length item cannot happen (every item starts
                    // with a keyword), but never loop forever on one.
                    let len = (item_end - pos).max(1);
                    cache.items.insert(
                        slice.to_string(),
                        CachedItem { file, start: pos, len, item: item.clone(), diagnostics },
                    );
                }
                parsed.items.extend(item);
                pos = item_end.max(pos + 1);
            }
            Err(_) => {
                // Pest's detailed error tracking halves its speed, so it is
                // only switched on to parse a broken item a second time.
                dexter_grammar::pest::set_error_detail(true);
                let detailed = DexterParser::parse(Rule::item, &text[pos..end]);
                dexter_grammar::pest::set_error_detail(false);
                let Err(error) = detailed else { break };
                let diagnostic = syntax_error(file, text, pos, &scan, &error);
                parsed.diagnostics.push(diagnostic);
                if let Some(broken) = broken_item(file, text, pos) {
                    parsed.items.push(Item::Broken(broken));
                }
                // The next item starts at the slice's end.
                pos = end.max(pos + 1);
            }
        }
    }
    if parsed.items.is_empty() && parsed.diagnostics.is_empty() {
        parsed.diagnostics.push(
            Diagnostic::new(
                Code::EmptyFile,
                Span::new(file, 0, 0),
                "the file declares nothing",
                "empty file",
            )
            .with_help("declare a world, feature, skill, robot, task, mission, strategy or policy"),
        );
    }
    parsed
}

/// The keyword and name of a declaration that failed to parse, read
/// lexically: `skill fly { takes 1 }` still declares `fly`.
fn broken_item(file: FileId, text: &str, start: usize) -> Option<BrokenItem> {
    let word = |at: usize| {
        let rest = &text[at..];
        let len = rest.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(rest.len());
        (len > 0 && !rest.starts_with(|c: char| c.is_ascii_digit())).then(|| &rest[..len])
    };
    let written = word(start)?;
    let keyword = written.to_ascii_lowercase();
    if !matches!(keyword.as_str(), "world" | "feature" | "skill" | "robot" | "task") {
        return None;
    }
    let name_at = skip_trivia(text, start + written.len()).ok()?;
    let name = word(name_at)?;
    if dexter_grammar::RESERVED.contains(&name) {
        return None;
    }
    let span = Span::new(file, name_at, name_at + name.len());
    Some(BrokenItem { keyword, name: Ident { text: name.to_string(), span } })
}

/// Skips white space and comments from `pos`; `Err` holds the start of a
/// block comment that never ends.
fn skip_trivia(text: &str, mut pos: usize) -> Result<usize, usize> {
    let bytes = text.as_bytes();
    loop {
        while pos < bytes.len() && matches!(bytes[pos], b' ' | b'\t' | b'\r' | b'\n') {
            pos += 1;
        }
        if text[pos..].starts_with('\u{FEFF}') {
            pos += '\u{FEFF}'.len_utf8();
        } else if text[pos..].starts_with("//") {
            pos = text[pos..].find(['\n', '\r']).map_or(text.len(), |i| pos + i);
        } else if text[pos..].starts_with("/*") {
            match text[pos + 2..].find("*/") {
                Some(i) => pos += i + 4,
                None => return Err(pos),
            }
        } else {
            return Ok(pos);
        }
    }
}

fn too_deep_diagnostic(file: FileId, offset: usize) -> Diagnostic {
    Diagnostic::new(
        Code::TooDeep,
        Span::new(file, offset, offset + 1),
        format!("nesting deeper than {MAX_NESTING} levels"),
        "this bracket is one level too deep",
    )
    .with_help("split the formula into several statements")
}

fn error_offset(error: &dexter_grammar::pest::error::Error<Rule>) -> usize {
    match error.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    }
}

/// What one lexical pass over an item's text finds: where the item ends at
/// the latest, and the state there (what is left open), and the first
/// bracket nested too deeply.
struct ItemScan {
    /// The start of the first later line that begins (after indentation)
    /// with an item keyword, or, outside brackets, with any word in the
    /// first column (a misspelt keyword such as `mision` starts an item
    /// too); else the end of the text.
    end: usize,
    /// Brackets still open at `end`, innermost last.
    open: Vec<(usize, char)>,
    /// A string or block comment still open at `end`, by its start.
    open_string: Option<usize>,
    open_comment: Option<usize>,
    /// The first bracket nested deeper than [`MAX_NESTING`].
    too_deep: Option<usize>,
}

/// Scans the item starting at `start`. Strings, comments and brackets are
/// followed lexically, so a commented-out item or a multi-line string is no
/// boundary; a line starting with an item keyword ends even an unterminated
/// string, so that one missing quote costs one item. Lines end at `\n`,
/// `\r\n` or a lone `\r`.
fn scan_item(text: &str, start: usize) -> ItemScan {
    let bytes = text.as_bytes();
    let mut scan =
        ItemScan { end: text.len(), open: Vec::new(), open_string: None, open_comment: None, too_deep: None };
    let mut i = start;
    while i < bytes.len() {
        let b = bytes[i];
        if scan.open_comment.is_some() {
            if b == b'*' && bytes.get(i + 1) == Some(&b'/') {
                scan.open_comment = None;
                i += 2;
                continue;
            }
        } else if scan.open_string.is_some() {
            match b {
                b'\\' => i += 1,
                b'"' => scan.open_string = None,
                _ => {}
            }
        } else {
            match b {
                b'"' => scan.open_string = Some(i),
                b'/' if bytes.get(i + 1) == Some(&b'/') => {
                    while i < bytes.len() && !matches!(bytes[i], b'\n' | b'\r') {
                        i += 1;
                    }
                    continue;
                }
                b'/' if bytes.get(i + 1) == Some(&b'*') => {
                    scan.open_comment = Some(i);
                    i += 2;
                    continue;
                }
                b'{' | b'(' => {
                    scan.open.push((i, b as char));
                    if scan.open.len() > MAX_NESTING && scan.too_deep.is_none() {
                        scan.too_deep = Some(i);
                    }
                }
                b'}' | b')' => {
                    scan.open.pop();
                }
                _ => {}
            }
        }
        let line_break = b == b'\n' || (b == b'\r' && bytes.get(i + 1) != Some(&b'\n'));
        i += 1;
        let in_code = scan.open.is_empty() && scan.open_string.is_none();
        if line_break && scan.open_comment.is_none() && starts_item(text, i, in_code) {
            scan.end = i;
            return scan;
        }
    }
    scan
}

/// Whether the line starting at `line` starts an item: its first word is
/// an item keyword, or (when `any_word`) it starts with a word.
fn starts_item(text: &str, line: usize, any_word: bool) -> bool {
    let rest = &text[line..];
    if any_word && rest.starts_with(|c: char| c.is_ascii_alphabetic()) {
        return true;
    }
    let word = rest.trim_start_matches([' ', '\t']);
    ITEM_KEYWORDS.iter().any(|kw| {
        word.starts_with(kw) && !word[kw.len()..].starts_with(|c: char| c.is_ascii_alphanumeric() || c == '_')
    })
}

/// Turns a pest error for the item from `item_start` (scanned as `scan`)
/// into a diagnostic in the user's words.
fn syntax_error(
    file: FileId,
    text: &str,
    item_start: usize,
    scan: &ItemScan,
    error: &dexter_grammar::pest::error::Error<Rule>,
) -> Diagnostic {
    let mut at = item_start + error_offset(error);
    let mut expected = match &error.variant {
        ErrorVariant::ParsingError { positives, .. } => expected_words(positives),
        ErrorVariant::CustomError { message } => {
            // pest's call and stack limits: the item is pathological.
            let span = Span::new(file, item_start, (item_start + 1).min(text.len()));
            let diagnostic = if message.contains("limit") {
                Diagnostic::new(
                    Code::TooDeep,
                    span,
                    "this item is too large or too deeply nested to parse",
                    "in this item",
                )
                .with_help("split it into smaller items")
            } else {
                Diagnostic::new(Code::Syntax, span, message.clone(), "in this item")
            };
            return diagnostic;
        }
    };
    if let Some(attempts) = error.parse_attempts() {
        // Literal tokens (`}`, `=>`) are tracked apart from rules and may
        // have got further than any rule; then they tell the story. Only
        // punctuation counts: words come from keyword rules already, and
        // white space, comments and character ranges help nobody.
        let tokens: Vec<String> = attempts
            .expected_tokens()
            .iter()
            .map(|token| token.to_string())
            .filter(|token| {
                token.chars().next().is_some_and(|c| c.is_ascii_punctuation() && c != '_')
                    && !matches!(token.as_str(), "//" | "/*")
            })
            .map(|token| format!("`{token}`"))
            .collect();
        let token_at = item_start + attempts.max_position;
        if token_at > at && !tokens.is_empty() {
            at = token_at;
            expected.clear();
            for stack in &attempts.call_stacks {
                if let Some(rule) = stack.parent.filter(|r| is_leaf_rule(*r)) {
                    push_unique(&mut expected, rule_words(rule));
                }
            }
        }
        if token_at == at {
            // Skip tokens a rule's words already show (`==` in "a comparison
            // operator (`==`, ...)").
            for token in tokens {
                if !expected.iter().any(|e| e.contains(&token)) {
                    push_unique(&mut expected, token);
                }
            }
        }
    }
    let found = found_at(text, at);
    let span = if found.is_empty() {
        // At the end: point just after the last thing written, not past
        // trailing blank lines.
        let last = item_start + text[item_start..at.min(text.len())].trim_end().len();
        Span::new(file, last, last)
    } else {
        Span::new(file, at, at + found.len())
    };
    let found_words = if found.is_empty() {
        "the end of the file".to_string()
    } else if found.chars().any(char::is_control) {
        format!("`{}`", found.escape_default())
    } else {
        format!("`{found}`")
    };
    let message = if expected.is_empty() {
        format!("unexpected {found_words}")
    } else {
        format!("expected {}, found {found_words}", join_or(&expected))
    };
    let label = match expected.as_slice() {
        [only] if only == AN_ITEM => "expected an item keyword".to_string(),
        [only] => format!("expected {only}"),
        _ if found.is_empty() => "the text ends here".to_string(),
        _ => format!("unexpected {found_words}"),
    };
    let mut diagnostic = Diagnostic::new(Code::Syntax, span, message, label);
    // Ran off the end of the item: point at what was left open.
    if at >= scan.end {
        if let Some(quote) = scan.open_string {
            return Diagnostic::new(
                Code::Syntax,
                Span::new(file, quote, quote + 1),
                "unterminated string",
                "this string is never closed",
            )
            .with_help("close it with `\"`");
        }
        if let Some(start) = scan.open_comment {
            return Diagnostic::new(
                Code::Syntax,
                Span::new(file, start, start + 2),
                "unterminated block comment",
                "this comment is never closed",
            )
            .with_help("close it with `*/`");
        }
        if let Some(&(bracket, open)) = scan.open.last() {
            let close = if open == '{' { '}' } else { ')' };
            diagnostic = diagnostic
                .with_label(Span::new(file, bracket, bracket + 1), format!("this `{open}` is never closed"))
                .with_help(format!("close it with `{close}`"));
        }
    }
    let after_digit =
        text[..at].trim_end_matches([' ', '\t', '\r', '\n']).ends_with(|c: char| c.is_ascii_digit());
    if let Some(help) = syntax_help(&expected, found, after_digit) {
        diagnostic.help = Some(help);
    }
    diagnostic
}

/// The token at `at`, as the user sees it: a word, a number, or one symbol.
fn found_at(text: &str, at: usize) -> &str {
    let rest = &text[at.min(text.len())..];
    let Some(first) = rest.chars().next() else {
        return "";
    };
    let len = if first.is_alphanumeric() || first == '_' {
        rest.find(|c: char| !(c.is_alphanumeric() || c == '_' || c == '.')).unwrap_or(rest.len())
    } else {
        ["=>", "==", "!=", "<=", ">=", "->", "//", "/*"]
            .iter()
            .find(|sym| rest.starts_with(*sym))
            .map_or(first.len_utf8(), |sym| sym.len())
    };
    // At most 40 bytes, never cut inside a character.
    let mut end = len.min(40);
    while !rest.is_char_boundary(end) {
        end -= 1;
    }
    &rest[..end]
}

fn expected_words(rules: &[Rule]) -> Vec<String> {
    let item_starts = [Rule::kw_import, Rule::kw_world, Rule::kw_feature, Rule::kw_skill];
    if item_starts.iter().all(|rule| rules.contains(rule)) {
        return vec![AN_ITEM.into()];
    }
    let mut words: Vec<String> = Vec::new();
    for &rule in rules {
        let word = rule_words(rule);
        if !words.contains(&word) {
            words.push(word);
        }
    }
    words
}

fn push_unique(words: &mut Vec<String>, word: String) {
    if !words.contains(&word) {
        words.push(word);
    }
}

/// Rules that stand for one token, whose name is worth showing even when a
/// literal got further.
fn is_leaf_rule(rule: Rule) -> bool {
    rule.is_keyword()
        || matches!(
            rule,
            Rule::name | Rule::string | Rule::number | Rule::quantity | Rule::position | Rule::unit_word
        )
}

fn rule_words(rule: Rule) -> String {
    if let Some(text) = rule.keyword_text() {
        return format!("`{text}`");
    }
    let words = match rule {
        Rule::name | Rule::event_word => "a name",
        Rule::task_name => "a task name",
        Rule::string | Rule::string_content => "a string",
        Rule::number | Rule::quantity => "a number",
        Rule::unit_word => "a unit",
        Rule::position => "a position like `(3, 4)`",
        Rule::by => "`x`",
        Rule::item => AN_ITEM,
        Rule::import_item
        | Rule::world_item
        | Rule::feature_item
        | Rule::skill_item
        | Rule::robot_item
        | Rule::task_item
        | Rule::mission_item
        | Rule::strategy_item
        | Rule::policy_item => "an item",
        Rule::world_area => "`area`",
        Rule::world_map => "`map`",
        Rule::known_feature => "a known feature like `depot at (3, 4)`",
        Rule::attribute_values | Rule::attribute_types => "`{`",
        Rule::attribute_value => "an attribute value like `size: large`",
        Rule::attribute_type => "an attribute like `size: small | large`",
        Rule::enum_type | Rule::named_type => "a type",
        Rule::skill_takes | Rule::skill_at | Rule::skill_to => "a skill entry (`takes`, `at`, `to`)",
        Rule::robot_count | Rule::robot_motion | Rule::robot_skills | Rule::robot_starts => {
            "a robot entry (`count`, `flies`, `drives`, `can`, `starts`)"
        }
        Rule::motion_kind => "`flies` or `drives`",
        Rule::task_params => "`(`",
        Rule::task_param => "a parameter like `f: fire`",
        Rule::goal
        | Rule::formula
        | Rule::disjunction
        | Rule::conjunction
        | Rule::binary
        | Rule::unary
        | Rule::task_ref => "a formula",
        Rule::reactive_rule => "`on`",
        Rule::observation => "an observation like `fire f`",
        Rule::priority | Rule::priority_side => "a priority",
        Rule::never_together => "`never together`",
        Rule::raw_ltl => "`ltl`",
        Rule::condition => "`where`",
        Rule::comparison => "a comparison like `f.size == large`",
        Rule::comparison_op => "a comparison operator (`==`, `!=`, `<`, `<=`, `>`, `>=`)",
        Rule::value | Rule::boolean => "a value",
        Rule::implies_op => "`implies`",
        Rule::or_op => "`or`",
        Rule::and_op => "`and`",
        Rule::binary_op => "`until` or `before`",
        Rule::unary_op | Rule::never_op => "a temporal word (`always`, `eventually`, `next`, `never`, `not`)",
        Rule::task_args => "`(`",
        Rule::strategy_needs => "`when`",
        Rule::subtask => "a subtask like `fill: drone does refill at f`",
        Rule::subtask_robot | Rule::same_robot => "a robot type or `same robot as`",
        Rule::subtask_target | Rule::nearest => "`at`",
        Rule::subtask_after => "`after`",
        Rule::policy_on | Rule::policy_verify | Rule::policy_budget => {
            "a policy entry (`on`, `verify`, `llm budget`)"
        }
        Rule::event_kind | Rule::event_words | Rule::event_delay => "an event kind",
        Rule::module => "a module name",
        _ => "something else",
    };
    words.to_string()
}

fn syntax_help(expected: &[String], found: &str, after_digit: bool) -> Option<String> {
    if expected.iter().any(|e| e == "a name") && dexter_grammar::RESERVED.contains(&found) {
        return Some(format!("`{found}` is a reserved word and cannot be a name"));
    }
    if after_digit && crate::units::lookup(found).is_some() {
        return Some("write the unit after its number, on the same line, with a space: `4 s`".into());
    }
    // A misspelt keyword: the expected words (and, at the start of an item,
    // the item keywords) are the candidates.
    if found.starts_with(|c: char| c.is_ascii_alphabetic()) {
        let mut keywords: Vec<&str> = expected
            .iter()
            .filter_map(|e| e.strip_prefix('`')?.strip_suffix('`'))
            .filter(|w| w.chars().all(|c| c.is_ascii_lowercase()))
            .collect();
        if expected.iter().any(|e| e.starts_with("an item")) {
            keywords.extend(ITEM_KEYWORDS);
        }
        if let Some(close) = crate::suggest::closest(&found.to_ascii_lowercase(), keywords.iter().copied())
            .or_else(|| keywords.iter().copied().find(|k| *k == found.to_ascii_lowercase()))
        {
            return Some(format!("did you mean `{close}`?"));
        }
    }
    if found.starts_with(|c: char| !c.is_ascii() && c.is_alphabetic()) {
        return Some("names use ASCII letters, digits and `_`, and start with a letter or `_`".into());
    }
    if found == "=" && expected.iter().any(|e| e.contains("==")) {
        return Some("compare with `==`".into());
    }
    None
}

fn join_or(words: &[String]) -> String {
    match words {
        [] => String::new(),
        [one] => one.clone(),
        [rest @ .., last] => format!("{} or {last}", rest.join(", ")),
    }
}

/// Lowering of the pairs of one successfully parsed item. The grammar
/// guarantees each pair's shape, so a missing child is a bug in this file.
struct Lower<'d> {
    file: FileId,
    /// The whole file's text; spans are offsets into it.
    text: &'d str,
    offset: usize,
    diagnostics: &'d mut Vec<Diagnostic>,
}

type P<'i> = Pair<'i, Rule>;

fn children(pair: P<'_>) -> impl Iterator<Item = P<'_>> {
    pair.into_inner().filter(|p| !p.as_rule().is_keyword())
}

/// The end of a pair without the white space and comments pest keeps at
/// its end when an optional or repeated last part matched nothing.
fn tight_end(pair: &P<'_>) -> usize {
    // Walk down the chain of last children (iteratively: chains can be
    // long), then back up: a pair ends where its last child ends when only
    // trivia follows that child.
    let input = pair.as_span().get_input();
    let mut chain = vec![pair.as_span().end()];
    let mut current = pair.clone();
    while let Some(last) = current.clone().into_inner().last() {
        chain.push(last.as_span().end());
        current = last;
    }
    let mut end = chain.pop().unwrap_or(0);
    while let Some(outer) = chain.pop() {
        if skip_trivia(&input[..outer], end) != Ok(outer) {
            end = outer;
        }
    }
    end
}

fn first(pair: P<'_>) -> P<'_> {
    children(pair).next().expect("grammar guarantees a child")
}

impl Lower<'_> {
    fn span(&self, pair: &P<'_>) -> Span {
        let start = pair.as_span().start();
        Span::new(self.file, self.offset + start, self.offset + tight_end(pair))
    }

    fn ident(&mut self, pair: P<'_>) -> Ident {
        let ident = Ident { text: pair.as_str().to_string(), span: self.span(&pair) };
        if pair.as_rule() == Rule::name && dexter_grammar::RESERVED.contains(&ident.text.as_str()) {
            self.diagnostics.push(
                Diagnostic::new(
                    Code::Syntax,
                    ident.span,
                    format!("expected a name, found the reserved word `{}`", ident.text),
                    "reserved word",
                )
                .with_help(format!(
                    "`{}` cannot be a name; choose another, like `{}_1`",
                    ident.text, ident.text
                )),
            );
        }
        ident
    }

    fn item(&mut self, pair: P<'_>) -> Option<Item> {
        let inner = first(pair);
        let span = self.span(&inner);
        Some(match inner.as_rule() {
            Rule::import_item => Item::Import(Import { path: self.string(first(inner)), span }),
            Rule::world_item => Item::World(self.world(inner, span)),
            Rule::feature_item => Item::Feature(self.feature(inner, span)),
            Rule::skill_item => Item::Skill(self.skill(inner, span)),
            Rule::robot_item => Item::Robot(self.robot(inner, span)),
            Rule::task_item => Item::Task(self.task(inner, span)),
            Rule::mission_item => Item::Mission(self.mission(inner, span)),
            Rule::strategy_item => Item::Strategy(self.strategy(inner, span)),
            Rule::policy_item => Item::Policy(self.policy(inner, span)),
            _ => return None,
        })
    }

    fn string(&mut self, pair: P<'_>) -> Str {
        let span = self.span(&pair);
        let content = first(pair);
        let raw = content.as_str();
        let base = self.offset + content.as_span().start();
        let mut value = String::with_capacity(raw.len());
        let mut chars = raw.char_indices();
        while let Some((i, c)) = chars.next() {
            if c != '\\' {
                value.push(c);
                continue;
            }
            let rest = &raw[i + 1..];
            let (resolved, len) = match rest.chars().next() {
                Some('"') => (Some('"'), 1),
                Some('\\') => (Some('\\'), 1),
                Some('n') => (Some('\n'), 1),
                Some('t') => (Some('\t'), 1),
                Some('r') => (Some('\r'), 1),
                Some('0') => (Some('\0'), 1),
                Some('u') if rest.starts_with("u{") => match rest.find('}') {
                    Some(close) => {
                        let code = u32::from_str_radix(&rest[2..close], 16).ok();
                        (code.and_then(char::from_u32), close + 1)
                    }
                    None => (None, 1),
                },
                Some(other) => (None, other.len_utf8()),
                None => (None, 0),
            };
            match resolved {
                Some(c) => value.push(c),
                None => self.diagnostics.push(
                    Diagnostic::new(
                        Code::BadEscape,
                        Span::new(self.file, base + i, base + i + 1 + len),
                        "invalid escape in a string",
                        "unknown escape",
                    )
                    .with_help("use \\\" \\\\ \\n \\t \\r \\0 or \\u{XXXX}; write \\\\ for a backslash"),
                ),
            }
            for _ in 0..rest[..len].chars().count() {
                chars.next();
            }
        }
        Str { value, span }
    }

    fn number(&mut self, pair: P<'_>) -> f64 {
        let value: f64 = pair.as_str().parse().unwrap_or(f64::INFINITY);
        if !value.is_finite() {
            let span = self.span(&pair);
            self.diagnostics.push(
                Diagnostic::new(Code::Syntax, span, "number too large", "this number does not fit")
                    .with_help("write a number of at most 300 digits"),
            );
            // A harmless stand-in, so that no check reports this number again.
            return 1.0;
        }
        value
    }

    fn quantity(&mut self, pair: P<'_>) -> Quantity {
        let span = self.span(&pair);
        if pair.as_rule() == Rule::number {
            return Quantity { value: self.number(pair), unit: None, span };
        }
        let mut inner = children(pair);
        let value = self.number(inner.next().expect("quantity has a number"));
        let unit = inner.next().map(|u| self.ident(u));
        Quantity { value, unit, span }
    }

    fn position(&mut self, pair: P<'_>) -> Position {
        let span = self.span(&pair);
        let mut inner = children(pair);
        let x = self.quantity(inner.next().expect("x"));
        let y = self.quantity(inner.next().expect("y"));
        Position { x, y, span }
    }

    fn value(&mut self, pair: P<'_>) -> Value {
        let inner = first(pair);
        match inner.as_rule() {
            Rule::boolean => {
                let span = self.span(&inner);
                Value::Bool(inner.as_str() == "true", span)
            }
            Rule::quantity => Value::Quantity(self.quantity(inner)),
            _ => Value::Name(self.ident(inner)),
        }
    }

    fn world(&mut self, pair: P<'_>, span: Span) -> World {
        let mut inner = children(pair);
        let name = self.ident(inner.next().expect("world name"));
        let mut world = World { name, areas: vec![], maps: vec![], known: vec![], span };
        for entry in inner {
            let entry_span = self.span(&entry);
            match entry.as_rule() {
                Rule::world_area => {
                    let mut parts = children(entry).filter(|p| p.as_rule() == Rule::quantity);
                    let width = self.quantity(parts.next().expect("width"));
                    let height = self.quantity(parts.next().expect("height"));
                    world.areas.push((width, height, entry_span));
                }
                Rule::world_map => {
                    let path = self.string(first(entry));
                    world.maps.push(path);
                }
                Rule::known_feature => {
                    let mut parts = children(entry);
                    let kind = self.ident(parts.next().expect("kind"));
                    let position = self.position(parts.next().expect("position"));
                    let attributes = match parts.next() {
                        Some(values) => children(values)
                            .map(|value| {
                                let mut kv = children(value);
                                let key = self.ident(kv.next().expect("key"));
                                let value = self.value(kv.next().expect("value"));
                                (key, value)
                            })
                            .collect(),
                        None => vec![],
                    };
                    world.known.push(KnownFeature { kind, position, attributes, span: entry_span });
                }
                _ => {}
            }
        }
        world
    }

    fn feature(&mut self, pair: P<'_>, span: Span) -> Feature {
        let mut feature = Feature {
            name: Ident { text: String::new(), span },
            description: None,
            attributes: vec![],
            span,
        };
        for part in children(pair) {
            match part.as_rule() {
                Rule::name => feature.name = self.ident(part),
                Rule::string => feature.description = Some(self.string(part)),
                Rule::attribute_types => {
                    for attribute in children(part) {
                        let attribute_span = self.span(&attribute);
                        let mut kv = children(attribute);
                        let name = self.ident(kv.next().expect("name"));
                        let ty = kv.next().expect("type");
                        let ty = match ty.as_rule() {
                            Rule::enum_type => TypeExpr::Enum(children(ty).map(|v| self.ident(v)).collect()),
                            _ => TypeExpr::Named(self.ident(first(ty))),
                        };
                        feature.attributes.push(AttributeType { name, ty, span: attribute_span });
                    }
                }
                _ => {}
            }
        }
        feature
    }

    fn skill(&mut self, pair: P<'_>, span: Span) -> Skill {
        let mut skill = Skill {
            name: Ident { text: String::new(), span },
            description: None,
            takes: vec![],
            at: vec![],
            to: vec![],
            span,
        };
        for part in children(pair) {
            match part.as_rule() {
                Rule::name => skill.name = self.ident(part),
                Rule::string => skill.description = Some(self.string(part)),
                Rule::skill_takes => skill.takes.push(self.quantity(first(part))),
                Rule::skill_at => skill.at.push(self.ident(first(part))),
                Rule::skill_to => skill.to.push(self.ident(first(part))),
                _ => {}
            }
        }
        skill
    }

    fn robot(&mut self, pair: P<'_>, span: Span) -> Robot {
        let mut robot = Robot {
            name: Ident { text: String::new(), span },
            description: None,
            counts: vec![],
            motions: vec![],
            skills: vec![],
            starts: vec![],
            span,
        };
        for part in children(pair) {
            let part_span = self.span(&part);
            match part.as_rule() {
                Rule::name => robot.name = self.ident(part),
                Rule::string => robot.description = Some(self.string(part)),
                Rule::robot_count => robot.counts.push(self.quantity(first(part))),
                Rule::robot_motion => {
                    let mut inner = children(part);
                    let kind = match inner.next().expect("motion").as_str() {
                        "flies" => MotionKind::Flies,
                        _ => MotionKind::Drives,
                    };
                    let speed = self.quantity(inner.next().expect("speed"));
                    robot.motions.push((kind, speed, part_span));
                }
                Rule::robot_skills => robot.skills.extend(children(part).map(|s| self.ident(s))),
                Rule::robot_starts => {
                    let positions = children(part).map(|p| self.position(p)).collect();
                    robot.starts.push((positions, part_span));
                }
                _ => {}
            }
        }
        robot
    }

    fn task(&mut self, pair: P<'_>, span: Span) -> Task {
        let mut task =
            Task { name: Ident { text: String::new(), span }, params: vec![], description: None, span };
        for part in children(pair) {
            match part.as_rule() {
                Rule::name => task.name = self.ident(part),
                Rule::string => task.description = Some(self.string(part)),
                Rule::task_params => {
                    for param in children(part) {
                        let mut kv = children(param);
                        let name = self.ident(kv.next().expect("name"));
                        let kind = self.ident(kv.next().expect("kind"));
                        task.params.push(Param { name, kind });
                    }
                }
                _ => {}
            }
        }
        task
    }

    fn mission(&mut self, pair: P<'_>, span: Span) -> Mission {
        let head = Span::new(self.file, span.start, span.start + "mission".len());
        let mut mission = Mission { description: None, statements: vec![], head, span };
        for part in children(pair) {
            let part_span = self.span(&part);
            let statement = match part.as_rule() {
                Rule::string => {
                    mission.description = Some(self.string(part));
                    continue;
                }
                // A formula too large to keep leaves a placeholder, so that
                // the mission does not also look empty.
                Rule::goal => {
                    if !self.small_enough(&part) {
                        mission.statements.push(Statement::Goal(Formula {
                            kind: FormulaKind::Bool(true),
                            span: part_span,
                        }));
                        continue;
                    }
                    Statement::Goal(self.formula(first(part)))
                }
                Rule::reactive_rule => {
                    if !self.small_enough(&part) {
                        mission.statements.push(Statement::Goal(Formula {
                            kind: FormulaKind::Bool(true),
                            span: part_span,
                        }));
                        continue;
                    }
                    let mut observations = vec![];
                    let mut condition = vec![];
                    let mut body = None;
                    for piece in children(part) {
                        match piece.as_rule() {
                            Rule::observation => {
                                let mut kv = children(piece);
                                let kind = self.ident(kv.next().expect("kind"));
                                let var = self.ident(kv.next().expect("var"));
                                observations.push(Observation { kind, var });
                            }
                            Rule::condition => condition = self.condition(piece),
                            Rule::formula => body = Some(self.formula(piece)),
                            _ => {}
                        }
                    }
                    let body = body.expect("rule has a body");
                    Statement::Rule(ReactiveRule { observations, condition, body, span: part_span })
                }
                Rule::priority => {
                    let mut sides = children(part).map(|side| {
                        let side_span = self.span(&side);
                        let mut inner = children(side);
                        let task = self.task_ref(inner.next().expect("task"));
                        let condition = inner.next().map(|c| self.condition(c)).unwrap_or_default();
                        PrioritySide { task, condition, span: side_span }
                    });
                    let high = sides.next().expect("high");
                    let low = sides.next().expect("low");
                    Statement::Priority(Priority { high, low, span: part_span })
                }
                Rule::never_together => {
                    Statement::NeverTogether(children(part).map(|t| self.task_ref(t)).collect(), part_span)
                }
                Rule::raw_ltl => Statement::RawLtl(self.string(first(part))),
                _ => continue,
            };
            mission.statements.push(statement);
        }
        self.one_statement_per_line(&mut mission.statements);
        mission
    }

    /// Whether a statement's formula is within [`MAX_FORMULA_OPERATORS`];
    /// reports it if not.
    fn small_enough(&mut self, statement: &P<'_>) -> bool {
        let operators = statement
            .clone()
            .into_inner()
            .flatten()
            .filter(|p| {
                matches!(
                    p.as_rule(),
                    Rule::unary_op | Rule::and_op | Rule::or_op | Rule::binary_op | Rule::implies_op
                )
            })
            .count();
        if operators <= MAX_FORMULA_OPERATORS {
            return true;
        }
        let span = self.span(statement);
        let span = Span::new(span.file, span.start, span.start + 1);
        self.diagnostics.push(
            Diagnostic::new(
                Code::TooDeep,
                span,
                format!("formula with {operators} operators; the limit is {MAX_FORMULA_OPERATORS}"),
                "this formula is too large",
            )
            .with_help("split it into several statements"),
        );
        false
    }

    /// Statements are not separated by any token, so `eventually explore
    /// inspect` would silently be two goals. A statement must start on a
    /// new line; a run of them on one line is reported once, and lone words
    /// in it that look like misspelt keywords or LTL letters are dropped so
    /// they are not also reported as unknown tasks.
    fn one_statement_per_line(&mut self, statements: &mut [Statement]) {
        let mut index = 1;
        while index < statements.len() {
            let previous = statement_span(&statements[index - 1]);
            let current = statement_span(&statements[index]);
            if self.text[previous.end..current.start].contains(['\n', '\r']) {
                index += 1;
                continue;
            }
            let mut run_end = index + 1;
            while run_end < statements.len() {
                let (a, b) = (statement_span(&statements[run_end - 1]), statement_span(&statements[run_end]));
                if self.text[a.end..b.start].contains(['\n', '\r']) {
                    break;
                }
                run_end += 1;
            }
            let mut help = None;
            for statement in &mut statements[index - 1..run_end] {
                let Statement::Goal(Formula { kind: FormulaKind::Task(task), span }) = statement else {
                    continue;
                };
                if !task.args.is_empty() {
                    continue;
                }
                let word = task.name.text.as_str();
                let meaning = match word {
                    "G" => Some("always"),
                    "F" => Some("eventually"),
                    "X" => Some("next"),
                    _ => crate::suggest::closest(word, ["always", "eventually", "next", "never", "not"]),
                };
                if let Some(meaning) = meaning {
                    help.get_or_insert(if word.len() == 1 {
                        format!("`{word}` is LTL; in words write `{meaning}`, or put LTL in `ltl \"...\"`")
                    } else {
                        format!("did you mean `{meaning}`?")
                    });
                    *statement = Statement::Goal(Formula { kind: FormulaKind::Bool(true), span: *span });
                }
            }
            let help = help.unwrap_or_else(|| {
                "join them with `and`, `or`, `implies`, `until` or `before`, or start a new line".into()
            });
            self.diagnostics.push(
                Diagnostic::new(
                    Code::Syntax,
                    Span::new(current.file, current.start, current.start),
                    "two statements on one line",
                    "a second statement starts here",
                )
                .with_help(help),
            );
            index = run_end + 1;
        }
    }

    fn condition(&mut self, pair: P<'_>) -> Vec<Comparison> {
        children(pair)
            .map(|comparison| {
                let span = self.span(&comparison);
                let mut inner = children(comparison);
                let var = self.ident(inner.next().expect("var"));
                let attribute = self.ident(inner.next().expect("attribute"));
                let op = match inner.next().expect("op").as_str() {
                    "==" => CompareOp::Eq,
                    "!=" => CompareOp::Ne,
                    "<=" => CompareOp::Le,
                    ">=" => CompareOp::Ge,
                    "<" => CompareOp::Lt,
                    _ => CompareOp::Gt,
                };
                let value = self.value(inner.next().expect("value"));
                Comparison { var, attribute, op, value, span }
            })
            .collect()
    }

    fn task_ref(&mut self, pair: P<'_>) -> TaskRef {
        let span = self.span(&pair);
        let mut inner = children(pair);
        let name = self.ident(inner.next().expect("name"));
        let args = inner.next().map(|args| children(args).map(|a| self.ident(a)).collect());
        TaskRef { name, args: args.unwrap_or_default(), span }
    }

    /// Lowers the precedence chain of formula rules. Each level is
    /// iterative; recursion depth is bounded by [`MAX_NESTING`].
    fn formula(&mut self, pair: P<'_>) -> Formula {
        let span = self.span(&pair);
        match pair.as_rule() {
            Rule::disjunction | Rule::conjunction => {
                let op = if pair.as_rule() == Rule::disjunction { BinaryOp::Or } else { BinaryOp::And };
                let mut operands =
                    children(pair).filter(|p| !matches!(p.as_rule(), Rule::or_op | Rule::and_op));
                let mut acc = self.formula(operands.next().expect("operand"));
                for next in operands {
                    let right = self.formula(next);
                    let span = acc.span.to(right.span);
                    acc = binary(op, acc, right, span);
                }
                acc
            }
            // Right-associative chains: `a until b until c` is `a until (b until c)`.
            Rule::formula | Rule::binary => {
                let mut operands = Vec::new();
                let mut ops = Vec::new();
                for part in children(pair) {
                    match part.as_rule() {
                        Rule::implies_op => ops.push(BinaryOp::Implies),
                        Rule::binary_op if part.as_str().starts_with("until") => ops.push(BinaryOp::Until),
                        Rule::binary_op => ops.push(BinaryOp::Before),
                        _ => operands.push(self.formula(part)),
                    }
                }
                let mut acc = operands.pop().expect("operand");
                while let (Some(left), Some(op)) = (operands.pop(), ops.pop()) {
                    let span = left.span.to(acc.span);
                    acc = binary(op, left, acc, span);
                }
                acc
            }
            Rule::unary => {
                let parts: Vec<_> = children(pair).collect();
                let (ops, operand) = parts.split_at(parts.len() - 1);
                let mut acc = self.formula(operand[0].clone());
                for op in ops.iter().rev() {
                    let op_kind = match op.as_str().split_whitespace().next() {
                        Some("always") => UnaryOp::Always,
                        Some("eventually") => UnaryOp::Eventually,
                        Some("next") => UnaryOp::Next,
                        Some("never") => UnaryOp::Never,
                        _ => UnaryOp::Not,
                    };
                    let op_span = self.span(op);
                    let span = op_span.to(acc.span);
                    acc = Formula { kind: FormulaKind::Unary(op_kind, Box::new(acc)), span };
                }
                acc
            }
            Rule::boolean => Formula { kind: FormulaKind::Bool(pair.as_str() == "true"), span },
            Rule::task_ref => Formula { kind: FormulaKind::Task(self.task_ref(pair)), span },
            _ => Formula { kind: FormulaKind::Bool(true), span },
        }
    }

    fn strategy(&mut self, pair: P<'_>, span: Span) -> Strategy {
        let mut inner = children(pair);
        let task = self.task_ref(inner.next().expect("task"));
        let mut strategy = Strategy { task, needs: vec![], description: None, subtasks: vec![], span };
        for part in inner {
            match part.as_rule() {
                Rule::strategy_needs => strategy.needs = children(part).map(|n| self.ident(n)).collect(),
                Rule::string => strategy.description = Some(self.string(part)),
                Rule::subtask => {
                    let subtask = self.subtask(part);
                    strategy.subtasks.push(subtask);
                }
                _ => {}
            }
        }
        strategy
    }

    fn subtask(&mut self, pair: P<'_>) -> Subtask {
        let span = self.span(&pair);
        let mut inner = children(pair);
        let label = self.ident(inner.next().expect("label"));
        let robot = first(inner.next().expect("robot"));
        let robot = match robot.as_rule() {
            Rule::same_robot => SubtaskRobot::SameAs(self.ident(first(robot))),
            _ => SubtaskRobot::Type(self.ident(robot)),
        };
        let skill = self.ident(inner.next().expect("skill"));
        let mut subtask = Subtask { label, robot, skill, target: None, after: vec![], span };
        for part in inner {
            match part.as_rule() {
                Rule::subtask_target => {
                    let target = first(part);
                    subtask.target = Some(match target.as_rule() {
                        Rule::nearest => Target::Nearest(self.ident(first(target))),
                        Rule::position => Target::Position(self.position(target)),
                        _ => Target::Name(self.ident(target)),
                    });
                }
                Rule::subtask_after => subtask.after = children(part).map(|n| self.ident(n)).collect(),
                _ => {}
            }
        }
        subtask
    }

    fn policy(&mut self, pair: P<'_>, span: Span) -> Policy {
        let mut policy = Policy { entries: vec![], span };
        for entry in children(pair) {
            let entry_span = self.span(&entry);
            let lowered = match entry.as_rule() {
                Rule::policy_on => {
                    let mut inner = children(entry);
                    let event = first(inner.next().expect("event"));
                    let event_span = self.span(&event);
                    let event = match event.as_rule() {
                        Rule::event_delay => EventPhrase::Delay(self.quantity(first(event)), event_span),
                        _ => EventPhrase::Words(children(event).map(|w| self.ident(w)).collect(), event_span),
                    };
                    let modules = inner.map(|m| self.ident(m)).collect();
                    PolicyEntry::On { event, modules, span: entry_span }
                }
                Rule::policy_verify => PolicyEntry::Verify {
                    gates: children(entry).map(|m| self.ident(m)).collect(),
                    span: entry_span,
                },
                Rule::policy_budget => {
                    PolicyEntry::Budget { queries: self.quantity(first(entry)), span: entry_span }
                }
                _ => continue,
            };
            policy.entries.push(lowered);
        }
        policy
    }
}

fn statement_span(statement: &Statement) -> Span {
    match statement {
        Statement::Goal(formula) => formula.span,
        Statement::Rule(rule) => rule.span,
        Statement::Priority(priority) => priority.span,
        Statement::NeverTogether(_, span) => *span,
        Statement::RawLtl(text) => text.span,
    }
}

fn binary(op: BinaryOp, left: Formula, right: Formula, span: Span) -> Formula {
    Formula { kind: FormulaKind::Binary(op, Box::new(left), Box::new(right)), span }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Parsed {
        parse_file(FileId(0), text)
    }

    #[test]
    fn long_multibyte_tokens_are_cut_at_character_boundaries() {
        let text = format!("task {}", "é".repeat(30));
        // `é` is not ASCII, so the name is a syntax error; its token is cut.
        let parsed = parse(&text);
        assert_eq!(parsed.diagnostics.len(), 1);
        assert!(parsed.diagnostics[0].message.len() < 200);
    }

    #[test]
    fn recovery_keeps_the_items_after_a_broken_one() {
        let parsed = parse("skill a { takes }\nskill b { takes 1 s }\ntask c(\ntask d\n");
        let names: Vec<String> = parsed
            .items
            .iter()
            .filter_map(|item| match item {
                Item::Skill(s) => Some(s.name.text.clone()),
                Item::Task(t) => Some(t.name.text.clone()),
                _ => None,
            })
            .collect();
        assert_eq!(names, ["b", "d"]);
        assert_eq!(parsed.diagnostics.len(), 2);
    }

    #[test]
    fn spans_do_not_cover_trailing_comments() {
        let parsed = parse("task a // a comment\n\ntask b");
        let Item::Task(task) = &parsed.items[0] else { panic!("a task") };
        assert_eq!(task.span, Span::new(FileId(0), 0, 6));
    }

    #[test]
    fn escapes_are_resolved() {
        let parsed = parse(r#"task a "tab\there \u{e9} \"q\"""#);
        let Item::Task(task) = &parsed.items[0] else { panic!("a task") };
        assert_eq!(task.description.as_ref().unwrap().value, "tab\there é \"q\"");
    }
}
