//! "Did you mean" suggestions: the closest known name to a misspelt one.

/// Names longer than this are not compared (edit distance is quadratic).
const MAX_LEN: usize = 64;

/// The candidate closest to `wrong` by edit distance, if close enough to be
/// a plausible typo: at most a third of the longer name's length, so names
/// of one or two letters get no suggestion.
pub fn closest<'a>(wrong: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    if wrong.len() > MAX_LEN {
        return None;
    }
    candidates
        .into_iter()
        .filter(|c| *c != wrong && c.len() <= MAX_LEN)
        // The distance is at least the difference in length: skip the
        // hopeless ones before computing it.
        .filter(|c| c.len().abs_diff(wrong.len()) <= wrong.len().max(c.len()) / 3)
        .map(|c| (strsim::damerau_levenshtein(wrong, c), c))
        .filter(|(distance, c)| *distance <= wrong.len().max(c.len()) / 3)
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
        assert_eq!(closest("x", ["t", "y"]), None);
    }
}
