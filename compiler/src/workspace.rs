//! The files of one check: the roots the user named and everything they
//! import, each parsed once.
//!
//! All reading goes through [`FileSystem`], so the compiler itself does no
//! IO and tests run on in-memory files. Import paths are relative to the
//! importing file's directory.

use std::collections::HashMap;
use std::io;
use std::path::{Component, Path, PathBuf};

use crate::diagnostic::{Code, Diagnostic};
use crate::parse::{ItemCache, parse_file, parse_file_reusing};
use crate::source::{FileId, SourceMap, Span};
use crate::syntax::Item;

/// Where the compiler reads files from.
pub trait FileSystem {
    fn read(&self, path: &Path) -> io::Result<Vec<u8>>;
    fn is_dir(&self, path: &Path) -> bool;
    fn is_file(&self, path: &Path) -> bool;
    /// A name that is the same for every path to the same file.
    fn identity(&self, path: &Path) -> PathBuf {
        normalize(path)
    }
}

/// The largest `.dx` file the compiler reads.
pub const MAX_FILE_SIZE: u64 = 64 << 20;

/// The real file system.
pub struct DiskFileSystem;

impl FileSystem for DiskFileSystem {
    fn read(&self, path: &Path) -> io::Result<Vec<u8>> {
        // Devices and pipes (`/dev/zero`) never end; huge files are no
        // missions. Both are refused before reading.
        let metadata = std::fs::metadata(path)?;
        if !metadata.is_file() {
            return Err(io::Error::other("not a regular file"));
        }
        if metadata.len() > MAX_FILE_SIZE {
            return Err(io::Error::other(format!("larger than {} MiB", MAX_FILE_SIZE >> 20)));
        }
        std::fs::read(path)
    }

    fn is_dir(&self, path: &Path) -> bool {
        path.is_dir()
    }

    fn is_file(&self, path: &Path) -> bool {
        path.is_file()
    }

    fn identity(&self, path: &Path) -> PathBuf {
        std::fs::canonicalize(path).unwrap_or_else(|_| normalize(path))
    }
}

/// Files held in memory, for tests and the editor server's open buffers.
#[derive(Default)]
pub struct MemoryFileSystem {
    files: HashMap<PathBuf, Vec<u8>>,
}

impl MemoryFileSystem {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn insert(&mut self, path: impl AsRef<Path>, contents: impl Into<Vec<u8>>) {
        self.files.insert(normalize(path.as_ref()), contents.into());
    }
}

impl FileSystem for MemoryFileSystem {
    fn read(&self, path: &Path) -> io::Result<Vec<u8>> {
        if self.is_dir(path) {
            return Err(io::Error::other("is a directory"));
        }
        self.files.get(&normalize(path)).cloned().ok_or_else(|| io::ErrorKind::NotFound.into())
    }

    fn is_file(&self, path: &Path) -> bool {
        self.files.contains_key(&normalize(path))
    }

    fn is_dir(&self, path: &Path) -> bool {
        let dir = normalize(path);
        !self.files.contains_key(&dir) && self.files.keys().any(|p| p.starts_with(&dir) && p != &dir)
    }
}

/// `a/./b/../c` to `a/c`, without touching the disk.
pub fn normalize(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for component in path.components() {
        match component {
            Component::CurDir => {}
            // `..` cancels a name before it, never another `..` (nor the root).
            Component::ParentDir => match out.components().next_back() {
                Some(Component::Normal(_)) => {
                    out.pop();
                }
                Some(Component::RootDir) => {}
                _ => out.push(".."),
            },
            other => out.push(other),
        }
    }
    out
}

/// One parsed file and its resolved imports.
#[derive(Debug, Default)]
pub struct ParsedFile {
    pub items: Vec<Item>,
    /// The files this one imports that could be loaded, with the span of
    /// each import's path.
    pub imports: Vec<(FileId, Span)>,
    /// Whether an import of this file failed: then names it uses may be
    /// declared in the missing file, and are not reported as unknown.
    pub failed_import: bool,
}

/// The loaded files of one check.
#[derive(Debug, Default)]
pub struct Workspace {
    pub sources: SourceMap,
    pub files: Vec<ParsedFile>,
    /// The files named on the command line, in order.
    pub roots: Vec<FileId>,
    /// Diagnostics of parsing and importing, once per file.
    pub diagnostics: Vec<Diagnostic>,
}

/// A root file that could not be read at all (usage error, not a diagnostic).
#[derive(Debug)]
pub struct RootError {
    pub path: PathBuf,
    pub reason: String,
}

impl Workspace {
    /// Loads `roots` and, transitively, what they import. Roots that cannot
    /// be read are returned as errors; the rest is loaded anyway.
    pub fn load(fs: &dyn FileSystem, roots: &[PathBuf]) -> (Workspace, Vec<RootError>) {
        Self::load_cached(fs, roots, &mut ParseCache::default())
    }

    /// [`Workspace::load`], reusing from `cache` the parsed items of the
    /// last load whose text is unchanged (so an unchanged file is not
    /// parsed again, and an edited one only where it changed). Afterwards
    /// the cache holds exactly the files of this load.
    pub fn load_cached(
        fs: &dyn FileSystem,
        roots: &[PathBuf],
        cache: &mut ParseCache,
    ) -> (Workspace, Vec<RootError>) {
        cache.hits = 0;
        cache.misses = 0;
        let mut loader = Loader { fs, ws: Workspace::default(), by_identity: HashMap::new(), cache };
        let mut errors = Vec::new();
        for root in roots {
            if fs.is_dir(root) {
                errors.push(RootError { path: root.clone(), reason: "is a directory".into() });
                continue;
            }
            match fs.read(root) {
                Ok(bytes) => {
                    let id = loader.add(root, bytes);
                    loader.ws.roots.push(id);
                }
                Err(error) => errors.push(RootError { path: root.clone(), reason: io_reason(&error) }),
            }
        }
        loader.ws.report_cycles();
        let Loader { ws, by_identity, cache, .. } = loader;
        cache.entries.retain(|identity, _| by_identity.contains_key(identity));
        (ws, errors)
    }

    /// Every file reachable from `file` through imports, `file` included.
    pub fn closure(&self, file: FileId) -> Vec<bool> {
        let mut seen = vec![false; self.files.len()];
        let mut stack = vec![file];
        while let Some(next) = stack.pop() {
            if std::mem::replace(&mut seen[next.0 as usize], true) {
                continue;
            }
            stack.extend(self.files[next.0 as usize].imports.iter().map(|(id, _)| *id));
        }
        seen
    }

    fn report_cycles(&mut self) {
        // Iterative depth-first search; an import to a file on the current
        // path closes a cycle.
        #[derive(Clone, Copy, PartialEq)]
        enum State {
            New,
            OnPath,
            Done,
        }
        let mut state = vec![State::New; self.files.len()];
        for start in 0..self.files.len() {
            if state[start] != State::New {
                continue;
            }
            let mut path: Vec<(usize, usize)> = vec![(start, 0)];
            state[start] = State::OnPath;
            while let Some(&mut (file, ref mut next)) = path.last_mut() {
                let Some(&(target, span)) = self.files[file].imports.get(*next) else {
                    state[file] = State::Done;
                    path.pop();
                    continue;
                };
                *next += 1;
                match state[target.0 as usize] {
                    State::New => {
                        state[target.0 as usize] = State::OnPath;
                        path.push((target.0 as usize, 0));
                    }
                    State::OnPath => {
                        let from = path.iter().position(|(f, _)| *f == target.0 as usize).unwrap_or(0);
                        let mut names: Vec<String> =
                            path[from..].iter().map(|(f, _)| self.display_name(FileId(*f as u32))).collect();
                        names.push(self.display_name(target));
                        let message = if names.len() == 2 {
                            format!("`{}` imports itself", names[0])
                        } else {
                            format!("import cycle: {}", names.join(" → "))
                        };
                        self.diagnostics.push(
                            Diagnostic::new(Code::ImportCycle, span, message, "this import closes the cycle")
                                .with_help("move what both files need into a third file that each imports"),
                        );
                    }
                    State::Done => {}
                }
            }
        }
    }

    fn display_name(&self, file: FileId) -> String {
        self.sources.path(file).display().to_string()
    }
}

/// The parses of the files of the last load, for [`Workspace::load_cached`]:
/// an editor reloads after every edit, and only the edited file changed.
#[derive(Debug, Default)]
pub struct ParseCache {
    entries: HashMap<PathBuf, CachedParse>,
    /// Files of the last load that were unchanged, and those that changed
    /// (or are new).
    pub hits: usize,
    pub misses: usize,
    /// Whether to keep anything: a one-off load (`Workspace::load`, the
    /// CLI) parses plainly instead of storing each item.
    reuse_items: bool,
}

impl ParseCache {
    /// A cache kept from one load to the next, as an editor does.
    pub fn for_editing() -> Self {
        ParseCache { reuse_items: true, ..ParseCache::default() }
    }
}

#[derive(Debug)]
struct CachedParse {
    text: String,
    items: ItemCache,
}

struct Loader<'fs> {
    fs: &'fs dyn FileSystem,
    ws: Workspace,
    by_identity: HashMap<PathBuf, FileId>,
    cache: &'fs mut ParseCache,
}

impl Loader<'_> {
    /// Adds a file (or returns the id it already has) and loads its imports.
    fn add(&mut self, path: &Path, bytes: Vec<u8>) -> FileId {
        let identity = self.fs.identity(path);
        if let Some(&id) = self.by_identity.get(&identity) {
            return id;
        }
        let (text, bad_byte) = match String::from_utf8(bytes) {
            Ok(text) => (text, None),
            Err(error) => {
                let at = error.utf8_error().valid_up_to();
                (String::from_utf8_lossy(error.as_bytes()).into_owned(), Some(at))
            }
        };
        let id = self.ws.sources.add(path.to_path_buf(), text);
        self.ws.files.push(ParsedFile::default());
        self.by_identity.insert(identity.clone(), id);

        if let Some(at) = bad_byte {
            self.ws.diagnostics.push(
                Diagnostic::new(
                    Code::NotUtf8,
                    Span::new(id, at, at + 1),
                    "file is not valid UTF-8",
                    "first invalid byte",
                )
                .with_help("save the file as UTF-8; binary files cannot be checked"),
            );
            return id;
        }

        let text = &self.ws.sources.get(id).text;
        let parsed = if self.cache.reuse_items {
            let entry = self.cache.entries.remove(&identity);
            if entry.as_ref().is_some_and(|e| e.text == *text) {
                self.cache.hits += 1;
            } else {
                self.cache.misses += 1;
            }
            let mut items = entry.map(|e| e.items).unwrap_or_default();
            // Every item of an unchanged file is reused; of a changed one,
            // all but those the edit touched.
            let parsed = parse_file_reusing(id, text, &mut items);
            self.cache.entries.insert(identity, CachedParse { text: text.clone(), items });
            parsed
        } else {
            parse_file(id, text)
        };
        self.ws.diagnostics.extend(parsed.diagnostics);
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut imports = Vec::new();
        let mut failed_import = false;
        for item in &parsed.items {
            match item {
                Item::Import(import) => {
                    let target = normalize(&base.join(&import.path.value));
                    match self.import(&target, import.path.span) {
                        Some(imported) => imports.push((imported, import.path.span)),
                        None => failed_import = true,
                    }
                }
                // The world's map is read by the runtime; a missing one is
                // a mistake in the file that names it.
                Item::World(world) => {
                    for map in &world.maps {
                        let target = normalize(&base.join(&map.value));
                        if !self.fs.is_file(&target) {
                            self.ws.diagnostics.push(
                                Diagnostic::new(
                                    Code::MapNotFound,
                                    map.span,
                                    format!("map file `{}` not found", target.display()),
                                    "no such file",
                                )
                                .with_help("map paths are relative to the directory of this file"),
                            );
                        }
                    }
                }
                _ => {}
            }
        }
        self.ws.files[id.0 as usize] = ParsedFile { items: parsed.items, imports, failed_import };
        id
    }

    fn import(&mut self, target: &Path, span: Span) -> Option<FileId> {
        if let Some(&id) = self.by_identity.get(&self.fs.identity(target)) {
            return Some(id);
        }
        if self.fs.is_dir(target) {
            self.ws.diagnostics.push(
                Diagnostic::new(
                    Code::ImportDirectory,
                    span,
                    format!("`{}` is a directory", target.display()),
                    "not a file",
                )
                .with_help("import a .dx file inside it"),
            );
            return None;
        }
        match self.fs.read(target) {
            Ok(bytes) => Some(self.add(target, bytes)),
            Err(error) => {
                self.ws.diagnostics.push(
                    Diagnostic::new(
                        Code::ImportNotFound,
                        span,
                        format!("cannot import `{}`: {}", target.display(), io_reason(&error)),
                        "imported here",
                    )
                    .with_help("import paths are relative to the directory of the importing file"),
                );
                None
            }
        }
    }
}

fn io_reason(error: &io::Error) -> String {
    match error.kind() {
        io::ErrorKind::NotFound => "no such file".into(),
        io::ErrorKind::PermissionDenied => "permission denied".into(),
        _ => error.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalize_keeps_leading_parent_directories() {
        assert_eq!(normalize(Path::new("a/./b/../c")), PathBuf::from("a/c"));
        assert_eq!(normalize(Path::new("../../m/x.dx")), PathBuf::from("../../m/x.dx"));
        assert_eq!(normalize(Path::new("../a/../../b")), PathBuf::from("../../b"));
        assert_eq!(normalize(Path::new("/../a")), PathBuf::from("/a"));
        assert_eq!(normalize(Path::new("./x.dx")), PathBuf::from("x.dx"));
    }
}
