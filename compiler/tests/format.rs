//! `format`: snapshots of the shipped missions formatted; formatting is
//! idempotent, keeps every comment, keeps the syntax tree (spans aside) and
//! the check's diagnostics and model; and the layout does not depend on
//! the spacing the author used (random respacing formats the same).

use std::path::{Path, PathBuf};

use dexter_compiler::format::{FormatError, format_source, strip_spans, without_spans};
use dexter_compiler::parse::parse_file;
use dexter_compiler::source::FileId;
use dexter_compiler::workspace::MemoryFileSystem;
use proptest::prelude::*;

fn missions_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions")
}

/// The shipped `.dx` files, relative to `missions/`, with their text.
fn shipped() -> Vec<(PathBuf, String)> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "dx") {
                out.push(path);
            }
        }
    }
    let mut paths = Vec::new();
    walk(&missions_dir(), &mut paths);
    paths.sort();
    paths
        .into_iter()
        .map(|p| {
            (p.strip_prefix(missions_dir()).unwrap().to_path_buf(), std::fs::read_to_string(&p).unwrap())
        })
        .collect()
}

fn formatted(text: &str) -> String {
    match format_source(text) {
        Ok(out) => out,
        Err(error) => panic!("not formatted: {error:?}"),
    }
}

#[test]
fn spacing_and_indentation_are_canonical() {
    let input = "skill  s{takes 4 s   at depot}\nrobot r \"d\" {\n count 1\n\n\n   flies at 3 m/s\n  can s\n starts at(0,0),(1 , 2)\n}\n";
    assert_eq!(
        formatted(input),
        "skill s { takes 4 s at depot }\nrobot r \"d\" {\n    count 1\n\n    flies at 3 m/s\n    can s\n    starts at (0, 0), (1, 2)\n}\n"
    );
}

#[test]
fn comments_are_kept_and_trailing_ones_spaced() {
    let input = "// head   \n\n\n/* block\n   kept */\ntask t   // why\ntask u(x:fire)\"d\"\n";
    assert_eq!(formatted(input), "// head\n\n/* block\n   kept */\ntask t  // why\ntask u(x: fire) \"d\"\n");
}

#[test]
fn formulas_and_conditions() {
    let input = "mission {\n  on fire f where f.size==large=>eventually extinguish (f)\n always(a or b)\n}\n";
    assert_eq!(
        formatted(input),
        "mission {\n    on fire f where f.size == large => eventually extinguish(f)\n    always (a or b)\n}\n"
    );
}

#[test]
fn a_file_of_comments_only_is_formatted() {
    assert_eq!(formatted("\n\n// nothing yet   \n\n\n/* later */\n"), "// nothing yet\n\n/* later */\n");
    assert_eq!(formatted(""), "");
}

#[test]
fn blank_lines_at_block_edges_and_file_ends_go() {
    assert_eq!(
        formatted("\n\nworld w {\n\n   area 1 m x 1 m\n\n}\n\n\n"),
        "world w {\n    area 1 m x 1 m\n}\n"
    );
}

#[test]
fn shipped_missions_format_to_their_snapshots() {
    let files = shipped();
    assert!(files.len() >= 8);
    for (path, text) in files {
        let name = path.display().to_string().replace(['/', '.'], "_");
        insta::assert_snapshot!(name, formatted(&text));
    }
}

/// Codes, messages and the model (spans aside) of checking every root with
/// `replaced` standing in for one file.
fn check_all(replaced: Option<(&Path, &str)>) -> Vec<String> {
    let mut fs = MemoryFileSystem::new();
    let files = shipped();
    for (path, text) in &files {
        let text = match replaced {
            Some((p, new)) if p == path => new,
            _ => text.as_str(),
        };
        fs.insert(path, text.as_bytes());
    }
    let roots: Vec<PathBuf> =
        files.iter().map(|(p, _)| p.clone()).filter(|p| !p.starts_with("fleets")).collect();
    let mut out = Vec::new();
    for root in roots {
        let outcome = dexter_compiler::check_files(&fs, std::slice::from_ref(&root));
        out.extend(
            outcome.diagnostics.iter().map(|d| format!("{root:?} {}: {}", d.code.as_str(), d.message)),
        );
        for (_, model) in &outcome.models {
            out.push(without_spans(&format!("{model:?}")));
        }
    }
    out
}

#[test]
fn formatting_is_idempotent_and_keeps_comments_syntax_and_meaning() {
    let before = check_all(None);
    for (path, text) in shipped() {
        let once = formatted(&text);
        assert_eq!(formatted(&once), once, "{path:?} is not stable");
        let tree = |t: &str| strip_spans(&parse_file(FileId(0), t).items);
        assert_eq!(tree(&once), tree(&text), "{path:?} changed meaning");
        let comments = |t: &str| -> Vec<String> {
            t.lines().filter_map(|l| l.find("//").map(|i| l[i..].trim_end().to_string())).collect()
        };
        assert_eq!(comments(&once), comments(&text), "{path:?} lost a comment");
        assert_eq!(check_all(Some((&path, &once))), before, "{path:?} checks differently");
    }
}

#[test]
fn files_with_syntax_errors_are_not_formatted() {
    for broken in ["robot r {", "task t(", "mission { eventually }", "\"unterminated", "/* open"] {
        assert!(matches!(format_source(broken), Err(FormatError::Syntax(_))), "{broken}");
    }
}

/// Respaces `text` outside strings and comments: each run of spaces
/// becomes 1 to 3 spaces or tabs, or nothing next to punctuation.
fn respace(text: &str, choices: &[u8]) -> String {
    let mut out = String::new();
    let mut chars = text.chars().peekable();
    let mut n = 0;
    let (mut in_string, mut in_comment) = (false, false);
    let mut previous = '\n';
    while let Some(c) = chars.next() {
        if in_comment {
            in_comment = c != '\n';
        } else if in_string {
            if c == '\\' {
                out.push(c);
                if let Some(next) = chars.next() {
                    out.push(next);
                }
                continue;
            }
            in_string = c != '"';
        } else if c == '"' {
            in_string = true;
        } else if c == '/' && chars.peek() == Some(&'/') {
            in_comment = true;
        } else if c == ' ' {
            while chars.peek() == Some(&' ') {
                chars.next();
            }
            let next = chars.peek().copied().unwrap_or('\n');
            let choice = choices[n % choices.len()];
            n += 1;
            let punct = |c: char| ",(){}:|".contains(c);
            let glue_ok = (punct(previous) || punct(next)) && next != '/';
            match choice % 4 {
                0 if glue_ok => {}
                1 => out.push_str("  "),
                2 => out.push('\t'),
                _ => out.push(' '),
            }
            continue;
        }
        out.push(c);
        previous = c;
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn layout_does_not_depend_on_spacing(file in 0..100usize, choices in proptest::collection::vec(any::<u8>(), 1..64)) {
        let files = shipped();
        let (path, text) = &files[file % files.len()];
        let canonical = formatted(text);
        let respaced = respace(text, &choices);
        prop_assert_eq!(formatted(&respaced), canonical, "{:?}", path);
    }
}
