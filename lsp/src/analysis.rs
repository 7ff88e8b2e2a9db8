//! One analysis of the open documents: load, check, and diagnostics in LSP
//! form, doing only the work an edit calls for.
//!
//! Every refresh loads the open documents (as roots, sorted) and the `.dx`
//! files of the workspace folder (so references and rename reach files
//! that are not open) into one compiler `Workspace`, with a `ParseCache`:
//! a file whose text is unchanged is not parsed again. Each open document
//! is then checked as its own unit, as `dexterc check` checks each FILE;
//! a unit whose files are all unchanged is not checked again, its converted
//! diagnostics are reused. Diagnostics go through the same conversion as
//! `dexterc check --format json` (`json_report::diagnostic`), so code,
//! message and range are the same; only columns become UTF-16.

use std::collections::hash_map::DefaultHasher;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};

use dexter_compiler::check;
use dexter_compiler::diagnostic::Diagnostic;
use dexter_compiler::json_report;
use dexter_compiler::source::FileId;
use dexter_compiler::workspace::{ParseCache, Workspace};
use lsp_types::{DiagnosticRelatedInformation, DiagnosticSeverity, Location, NumberOrString, Range, Uri};

use crate::index::Index;
use crate::overlay::Overlay;
use crate::position::LineIndex;
use crate::uri;

/// The most `.dx` files of the workspace folder loaded besides the open ones.
const MAX_FOLDER_FILES: usize = 2000;
/// The most folders looked into for them (a home folder opened as the
/// workspace must not stall the server).
const MAX_FOLDERS: usize = 5000;

/// The latest load: what navigation requests answer from.
pub struct Snapshot {
    pub ws: Workspace,
    index: Option<Index>,
    lines: HashMap<FileId, LineIndex>,
    /// Loaded files by absolute, normalized path.
    by_path: HashMap<PathBuf, FileId>,
}

impl Snapshot {
    /// The symbol index, built on first use after each refresh (diagnostics
    /// do not need it, so typing does not pay for it).
    pub fn index(&mut self) -> &Index {
        self.index.get_or_insert_with(|| Index::build(&self.ws))
    }

    /// The line index of a loaded file, built on first use.
    fn lines(&mut self, file: FileId) -> (&LineIndex, &str) {
        let text = &self.ws.sources.get(file).text;
        (self.lines.entry(file).or_insert_with(|| LineIndex::new(text)), text)
    }

    pub fn range(&mut self, span: dexter_compiler::source::Span) -> Range {
        let (lines, text) = self.lines(span.file);
        Range::new(lines.position(text, span.start), lines.position(text, span.end))
    }

    /// The byte offset of a position in a loaded file.
    pub fn offset(&mut self, file: FileId, position: lsp_types::Position) -> usize {
        let (lines, text) = self.lines(file);
        lines.offset(text, position)
    }

    /// The file with this absolute path, if loaded.
    pub fn file_of(&self, overlay: &Overlay, path: &Path) -> Option<FileId> {
        self.by_path.get(&overlay.absolute(path)).copied()
    }

    pub fn uri(&self, overlay: &Overlay, file: FileId) -> Option<Uri> {
        uri::from_path(&overlay.absolute(self.ws.sources.path(file)))
    }
}

struct CachedUnit {
    key: u64,
    diagnostics: Vec<FileDiagnostic>,
}

/// A diagnostic in LSP form, with what orders it in its file.
#[derive(Clone, PartialEq)]
struct FileDiagnostic {
    path: PathBuf,
    start: usize,
    code: &'static str,
    diagnostic: lsp_types::Diagnostic,
}

/// What the last refresh did, for tests and the benchmark.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Work {
    pub parsed: usize,
    pub reused_parses: usize,
    pub checked: usize,
    pub reused_checks: usize,
}

pub struct Analysis {
    parses: ParseCache,
    units: HashMap<PathBuf, CachedUnit>,
    folder_files: Vec<PathBuf>,
    published: HashMap<PathBuf, Vec<lsp_types::Diagnostic>>,
    pub snapshot: Option<Snapshot>,
    pub work: Work,
}

impl Default for Analysis {
    fn default() -> Self {
        Analysis {
            parses: ParseCache::for_editing(),
            units: HashMap::new(),
            folder_files: Vec::new(),
            published: HashMap::new(),
            snapshot: None,
            work: Work::default(),
        }
    }
}

impl Analysis {
    /// Finds the `.dx` files of the workspace folder (bounded, skipping
    /// hidden folders and build output).
    pub fn scan_folder(&mut self, overlay: &Overlay) {
        self.folder_files.clear();
        let Some(root) = &overlay.root else { return };
        let mut stack = vec![root.clone()];
        let mut folders = 0;
        while let Some(dir) = stack.pop() {
            folders += 1;
            if folders > MAX_FOLDERS {
                break;
            }
            let Ok(entries) = std::fs::read_dir(&dir) else { continue };
            let mut entries: Vec<_> = entries.filter_map(Result::ok).map(|e| e.path()).collect();
            entries.sort();
            for path in entries {
                let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                if path.is_dir() {
                    if !name.starts_with('.') && name != "target" && name != "node_modules" {
                        stack.push(path);
                    }
                } else if name.ends_with(".dx") && self.folder_files.len() < MAX_FOLDER_FILES {
                    self.folder_files.push(overlay.relative(&path));
                }
            }
        }
    }

    /// Loads and checks what changed; returns the diagnostics to publish
    /// (absolute path, diagnostics) for every file whose set changed.
    pub fn refresh(&mut self, overlay: &Overlay) -> Vec<(PathBuf, Vec<lsp_types::Diagnostic>)> {
        let open_absolute: HashSet<PathBuf> = overlay.open_paths().into_iter().collect();
        let open: Vec<PathBuf> = overlay.open_paths().iter().map(|p| overlay.relative(p)).collect();
        let mut roots = open.clone();
        let opened: HashSet<&PathBuf> = open.iter().collect();
        roots.extend(self.folder_files.iter().filter(|p| !opened.contains(p)).cloned());
        let (ws, _unreadable) = Workspace::load_cached(overlay, &roots, &mut self.parses);
        let mut work =
            Work { parsed: self.parses.misses, reused_parses: self.parses.hits, ..Work::default() };

        let by_path = (0..ws.sources.len())
            .map(|i| (overlay.absolute(ws.sources.path(FileId(i as u32))), FileId(i as u32)))
            .collect();
        let mut snapshot = Snapshot { ws, index: None, lines: HashMap::new(), by_path };
        let open_roots: Vec<FileId> = snapshot.ws.roots.iter().take(open.len()).copied().collect();
        let mut shown = vec![false; snapshot.ws.files.len()];
        let mut all: Vec<FileDiagnostic> = Vec::new();
        let mut units = HashMap::new();
        for &root in &open_roots {
            let unit = snapshot.ws.closure(root);
            for (i, seen) in unit.iter().enumerate() {
                shown[i] |= *seen;
            }
            let key = unit_key(&snapshot.ws, &unit);
            let path = overlay.absolute(snapshot.ws.sources.path(root));
            let diagnostics = match self.units.remove(&path) {
                Some(cached) if cached.key == key => {
                    work.reused_checks += 1;
                    cached.diagnostics
                }
                _ => {
                    work.checked += 1;
                    let checked = check::check(&snapshot.ws, root);
                    checked.diagnostics.iter().map(|d| convert(&mut snapshot, overlay, d)).collect()
                }
            };
            all.extend(diagnostics.iter().cloned());
            units.insert(path, CachedUnit { key, diagnostics });
        }
        self.units = units;
        let parse_diagnostics: Vec<Diagnostic> = snapshot
            .ws
            .diagnostics
            .iter()
            .filter(|d| shown[d.primary.span.file.0 as usize])
            .cloned()
            .collect();
        all.extend(parse_diagnostics.iter().map(|d| convert(&mut snapshot, overlay, d)));

        // Every file shown gets a list, empty ones too, so fixed mistakes clear.
        let mut by_file: BTreeMap<PathBuf, Vec<FileDiagnostic>> = BTreeMap::new();
        for (i, seen) in shown.iter().enumerate() {
            if *seen {
                by_file.entry(overlay.absolute(snapshot.ws.sources.path(FileId(i as u32)))).or_default();
            }
        }
        for d in all {
            by_file.entry(d.path.clone()).or_default().push(d);
        }
        let mut changes = Vec::new();
        let mut published = HashMap::new();
        for (path, mut list) in by_file {
            list.sort_by(|a, b| (a.start, a.code).cmp(&(b.start, b.code)));
            list.dedup();
            let list: Vec<lsp_types::Diagnostic> = list.into_iter().map(|d| d.diagnostic).collect();
            // Open documents always hear back (their version moved on);
            // other files only when their list changed.
            if self.published.remove(&path).as_ref() != Some(&list) || open_absolute.contains(&path) {
                changes.push((path.clone(), list.clone()));
            }
            published.insert(path, list);
        }
        // Files no longer shown (closed, or no longer imported) are cleared.
        for (path, old) in self.published.drain() {
            if !old.is_empty() {
                changes.push((path, Vec::new()));
            }
        }
        self.published = published;
        self.snapshot = Some(snapshot);
        self.work = work;
        changes
    }
}

/// What a unit's check depends on: its files' paths and texts, and whether
/// parsing or importing found an error in it (which silences W0002).
fn unit_key(ws: &Workspace, unit: &[bool]) -> u64 {
    let mut hasher = DefaultHasher::new();
    for (i, _) in unit.iter().enumerate().filter(|(_, seen)| **seen) {
        let file = ws.sources.get(FileId(i as u32));
        file.path.hash(&mut hasher);
        file.text.hash(&mut hasher);
    }
    ws.diagnostics
        .iter()
        .filter(|d| d.is_error() && unit[d.primary.span.file.0 as usize])
        .count()
        .hash(&mut hasher);
    hasher.finish()
}

fn convert(snapshot: &mut Snapshot, overlay: &Overlay, d: &Diagnostic) -> FileDiagnostic {
    let json = json_report::diagnostic(&snapshot.ws.sources, d);
    let file = d.primary.span.file;
    let range = snapshot.range(dexter_compiler::source::Span::new(
        file,
        json.location.range.start,
        json.location.range.end,
    ));
    let mut related: Vec<DiagnosticRelatedInformation> = Vec::new();
    for (label, secondary) in json.labels.iter().zip(&d.secondary) {
        let range = snapshot.range(secondary.span);
        if let Some(uri) = uri::from_path(&overlay.absolute(Path::new(&label.location.file))) {
            related.push(DiagnosticRelatedInformation {
                location: Location::new(uri, range),
                message: label.message.clone(),
            });
        }
    }
    // The primary label and the help line have no field of their own in
    // LSP; they travel as related information at the primary place.
    let here = uri::from_path(&overlay.absolute(Path::new(&json.location.file)));
    if let Some(uri) = &here {
        if !json.label.is_empty() {
            related.insert(
                0,
                DiagnosticRelatedInformation {
                    location: Location::new(uri.clone(), range),
                    message: json.label.clone(),
                },
            );
        }
        if let Some(help) = &json.help {
            related.push(DiagnosticRelatedInformation {
                location: Location::new(uri.clone(), range),
                message: format!("help: {help}"),
            });
        }
    }
    FileDiagnostic {
        path: overlay.absolute(Path::new(&json.location.file)),
        start: json.location.range.start,
        code: json.code,
        diagnostic: lsp_types::Diagnostic {
            range,
            severity: Some(if json.severity == "error" {
                DiagnosticSeverity::ERROR
            } else {
                DiagnosticSeverity::WARNING
            }),
            code: Some(NumberOrString::String(json.code.to_string())),
            source: Some("dexter".into()),
            message: json.message,
            related_information: (!related.is_empty()).then_some(related),
            ..Default::default()
        },
    }
}
