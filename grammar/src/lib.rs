//! The pest grammar of the `.dx` language (`dexter.pest`) and its generated
//! parser. Nothing else lives here: the compiler lowers the pairs this crate
//! produces into its own spanned syntax tree, so pest never leaks further.

use pest_derive::Parser;

pub use pest;

/// The generated parser; `Rule` names every grammar rule.
#[derive(Parser)]
#[grammar = "dexter.pest"]
pub struct DexterParser;

impl Rule {
    /// Whether this rule is a reserved or context word (`kw_*`), which the
    /// syntax tree does not need: its presence is implied by the parent rule.
    pub fn is_keyword(self) -> bool {
        self.keyword_text().is_some()
    }

    /// The word a keyword rule matches, as a user writes it.
    pub fn keyword_text(self) -> Option<&'static str> {
        KEYWORDS.iter().find(|(rule, _)| *rule == self).map(|(_, text)| *text)
    }
}

/// The words that can never be names (the `keyword` rule of the grammar).
pub const RESERVED: &[&str] = &[
    "import",
    "world",
    "feature",
    "skill",
    "robot",
    "task",
    "mission",
    "strategy",
    "policy",
    "prioritize",
    "over",
    "where",
    "always",
    "eventually",
    "next",
    "never",
    "together",
    "until",
    "before",
    "on",
    "and",
    "or",
    "not",
    "implies",
    "true",
    "false",
    "ltl",
    "at",
    "to",
    "can",
    "does",
    "after",
    "when",
    "nearest",
];

macro_rules! keyword_table {
    ($($rule:ident => $text:literal),* $(,)?) => {
        /// Every keyword rule and its word, reserved and context words alike.
        pub const KEYWORDS: &[(Rule, &str)] = &[$((Rule::$rule, $text)),*];
    };
}

keyword_table! {
    kw_import => "import", kw_world => "world", kw_feature => "feature",
    kw_skill => "skill", kw_robot => "robot", kw_task => "task",
    kw_mission => "mission", kw_strategy => "strategy", kw_policy => "policy",
    kw_prioritize => "prioritize", kw_over => "over", kw_where => "where",
    kw_always => "always", kw_eventually => "eventually", kw_next => "next",
    kw_never => "never", kw_together => "together", kw_until => "until",
    kw_before => "before", kw_on => "on", kw_and => "and", kw_or => "or",
    kw_not => "not", kw_implies => "implies", kw_true => "true",
    kw_false => "false", kw_ltl => "ltl", kw_at => "at", kw_to => "to",
    kw_can => "can", kw_does => "does", kw_after => "after", kw_when => "when",
    kw_nearest => "nearest", kw_area => "area", kw_map => "map",
    kw_takes => "takes", kw_count => "count", kw_flies => "flies",
    kw_drives => "drives", kw_starts => "starts", kw_same => "same", kw_as => "as",
    kw_delay => "delay", kw_verify => "verify", kw_llm => "llm",
    kw_budget => "budget", kw_queries => "queries",
}

#[cfg(test)]
mod tests {
    use super::*;
    use pest::Parser;

    #[test]
    fn keywords_need_a_word_boundary() {
        let pairs = DexterParser::parse(Rule::file, "task taskforce").unwrap();
        let names: Vec<_> =
            pairs.flatten().filter(|p| p.as_rule() == Rule::name).map(|p| p.as_str()).collect();
        assert_eq!(names, ["taskforce"]);
    }

    #[test]
    fn reserved_words_are_exactly_the_keyword_rule() {
        let grammar = include_str!("dexter.pest");
        let rule = grammar.split("keyword = @{").nth(1).unwrap().split("~ !ident_char").next().unwrap();
        let words: Vec<_> = rule.split('"').skip(1).step_by(2).collect();
        assert_eq!(words, RESERVED);
    }

    #[test]
    fn every_keyword_rule_is_in_the_table() {
        let grammar = include_str!("dexter.pest");
        for line in grammar.lines().filter(|l| l.starts_with("kw_")) {
            let word = line.split('"').nth(1).unwrap();
            assert!(KEYWORDS.iter().any(|(_, text)| *text == word), "{word} missing");
        }
    }
}
