//! Property: parsing an edited file with the items of its last parse
//! (`parse_file_reusing`) gives exactly what parsing it afresh gives,
//! spans and diagnostics included, for random edits of the shipped
//! missions, one after another.

use std::path::Path;

use dexter_compiler::parse::{ItemCache, parse_file, parse_file_reusing};
use dexter_compiler::source::FileId;
use proptest::prelude::*;

fn shipped() -> Vec<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions");
    let mut texts = Vec::new();
    for sub in ["", "fleets", "examples"] {
        let mut paths: Vec<_> =
            std::fs::read_dir(dir.join(sub)).unwrap().map(|e| e.unwrap().path()).collect();
        paths.sort();
        for path in paths.into_iter().filter(|p| p.extension().is_some_and(|e| e == "dx")) {
            texts.push(std::fs::read_to_string(path).unwrap());
        }
    }
    texts
}

/// An edit: replace `len` characters at a place with a piece of text.
fn apply(text: &str, at: usize, len: usize, insert: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let at = at % (chars.len() + 1);
    let end = (at + len).min(chars.len());
    chars[..at].iter().chain(insert.chars().collect::<Vec<_>>().iter()).chain(&chars[end..]).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn reusing_items_parses_like_parsing_afresh(
        file in 0..100usize,
        edits in proptest::collection::vec(
            (any::<usize>(), 0..30usize, prop_oneof![
                Just(""), Just("x"), Just("}"), Just("{"), Just("\n"), Just("\"é"), Just("task t\n"),
                Just("// 𝄞\n"), Just("robot r {\n"), Just(" "),
            ]),
            1..6,
        ),
    ) {
        let texts = shipped();
        let mut text = texts[file % texts.len()].clone();
        let mut cache = ItemCache::default();
        let first = parse_file_reusing(FileId(3), &text, &mut cache);
        prop_assert_eq!(format!("{first:?}"), format!("{:?}", parse_file(FileId(3), &text)));
        for (n, (at, len, insert)) in edits.into_iter().enumerate() {
            text = apply(&text, at, len, insert);
            // The id may change between parses too.
            let id = FileId(n as u32 % 2);
            let reused = parse_file_reusing(id, &text, &mut cache);
            let fresh = parse_file(id, &text);
            prop_assert_eq!(format!("{reused:?}"), format!("{fresh:?}"), "after edit {}", n);
        }
    }
}
