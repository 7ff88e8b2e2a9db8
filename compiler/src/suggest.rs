//! "Did you mean" suggestions: the closest known name to a misspelt one.

/// The candidate closest to `wrong` by edit distance, if close enough to be
/// a plausible typo (at most a third of the longer name's length, at least 1).
pub fn closest<'a>(wrong: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .into_iter()
        .filter(|c| *c != wrong)
        .map(|c| (strsim::damerau_levenshtein(wrong, c), c))
        .filter(|(distance, c)| *distance <= (wrong.len().max(c.len()) / 3).max(1))
        .min_by_key(|(distance, c)| (*distance, *c))
        .map(|(_, c)| c)
}

#[cfg(test)]
mod tests {
    use super::closest;

    #[test]
    fn finds_typos_but_not_strangers() {
        let names = ["extinguish", "explore", "rescue"];
        assert_eq!(closest("extinguich", names), Some("extinguish"));
        assert_eq!(closest("resuce", names), Some("rescue"));
        assert_eq!(closest("fly", names), None);
    }
}
