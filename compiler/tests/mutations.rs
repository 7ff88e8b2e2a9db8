//! Property: random byte mutations of the shipped missions never make the
//! compiler panic; the outcome is always "clean" or "errors, each shown",
//! and a model exists exactly when there is no error.

use std::path::{Path, PathBuf};

use dexter_compiler::workspace::MemoryFileSystem;
use proptest::prelude::*;

fn missions_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions")
}

fn load(dir: &Path, base: &Path, out: &mut Vec<(PathBuf, Vec<u8>)>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            load(&path, base, out);
        } else if path.extension().is_some_and(|e| e == "dx") {
            out.push((path.strip_prefix(base).unwrap().to_path_buf(), std::fs::read(&path).unwrap()));
        }
    }
}

fn shipped() -> Vec<(PathBuf, Vec<u8>)> {
    let mut files = Vec::new();
    load(&missions_dir(), &missions_dir(), &mut files);
    files.sort();
    files
}

#[derive(Clone, Debug)]
enum Mutation {
    Replace(usize, u8),
    Insert(usize, u8),
    Delete(usize, usize),
    /// Copy a slice elsewhere: duplicates declarations, braces, words.
    Splice(usize, usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let interesting = prop_oneof![
        any::<u8>(),
        Just(b'{'),
        Just(b'}'),
        Just(b'('),
        Just(b'"'),
        Just(b'\n'),
        Just(b'/'),
        Just(b'\\'),
        Just(0xff),
    ];
    prop_oneof![
        (any::<usize>(), interesting.clone()).prop_map(|(i, b)| Mutation::Replace(i, b)),
        (any::<usize>(), interesting).prop_map(|(i, b)| Mutation::Insert(i, b)),
        (any::<usize>(), 1..40usize).prop_map(|(i, n)| Mutation::Delete(i, n)),
        (any::<usize>(), 1..200usize, any::<usize>()).prop_map(|(i, n, j)| Mutation::Splice(i, n, j)),
    ]
}

fn apply(bytes: &mut Vec<u8>, mutation: &Mutation) {
    let len = bytes.len().max(1);
    match *mutation {
        Mutation::Replace(i, b) => {
            if !bytes.is_empty() {
                bytes[i % len] = b;
            }
        }
        Mutation::Insert(i, b) => bytes.insert(i % (bytes.len() + 1), b),
        Mutation::Delete(i, n) => {
            let start = i % len;
            let end = (start + n).min(bytes.len());
            bytes.drain(start.min(end)..end);
        }
        Mutation::Splice(i, n, j) => {
            let start = i % len;
            let end = (start + n).min(bytes.len());
            let piece: Vec<u8> = bytes[start.min(end)..end].to_vec();
            let at = j % (bytes.len() + 1);
            bytes.splice(at..at, piece);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn mutated_missions_never_panic(
        which in any::<usize>(),
        mutations in proptest::collection::vec(mutation(), 1..6),
    ) {
        let files = shipped();
        let (target, original) = &files[which % files.len()];
        let mut bytes = original.clone();
        for m in &mutations {
            apply(&mut bytes, m);
        }
        let mut fs = MemoryFileSystem::new();
        for (path, contents) in &files {
            fs.insert(path, contents.clone());
        }
        fs.insert(target, bytes);

        let outcome = dexter_compiler::check_files(&fs, std::slice::from_ref(target));
        prop_assert!(outcome.unreadable.is_empty());
        let has_error = outcome.diagnostics.iter().any(|d| d.is_error());
        let (_, model) = &outcome.models[0];
        prop_assert_eq!(model.is_none(), has_error, "a model exists exactly when there is no error");
        for d in &outcome.diagnostics {
            let file = outcome.workspace.sources.get(d.primary.span.file);
            prop_assert!(d.primary.span.start <= d.primary.span.end && d.primary.span.end <= file.text.len(),
                "span inside its file: {:?}", d);
            prop_assert!(!d.message.is_empty() && !d.primary.message.is_empty());
            prop_assert!(!d.message.contains("Rule::") && !d.message.contains("_item"), "no grammar words: {}", d.message);
        }
    }
}

#[test]
fn unmutated_missions_have_models() {
    let files = shipped();
    let mut fs = MemoryFileSystem::new();
    for (path, contents) in &files {
        fs.insert(path, contents.clone());
    }
    for (path, _) in &files {
        let outcome = dexter_compiler::check_files(&fs, std::slice::from_ref(path));
        assert!(outcome.diagnostics.is_empty(), "{}: {:?}", path.display(), outcome.diagnostics);
        assert!(outcome.models[0].1.is_some());
    }
}
