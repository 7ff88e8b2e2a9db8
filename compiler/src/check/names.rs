//! Top-level declarations of a unit, their visibility from each file, and
//! lookups that explain every failure (unknown, wrong kind, not imported).

use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};

use crate::diagnostic::{Code, Diagnostic};
use crate::source::{FileId, Span};
use crate::syntax::{Ident, Item};
use crate::workspace::Workspace;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    World,
    Feature,
    Skill,
    Robot,
    Task,
}

impl Kind {
    pub fn noun(self) -> &'static str {
        match self {
            Kind::World => "world",
            Kind::Feature => "feature",
            Kind::Skill => "skill",
            Kind::Robot => "robot type",
            Kind::Task => "task",
        }
    }

    fn article(self) -> &'static str {
        match self {
            Kind::World => "a world",
            Kind::Feature => "a feature",
            Kind::Skill => "a skill",
            Kind::Robot => "a robot type",
            Kind::Task => "a task",
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct Decl {
    pub kind: Kind,
    pub span: Span,
}

pub struct Names<'w> {
    ws: &'w Workspace,
    /// The first declaration of each name.
    decls: HashMap<&'w str, Decl>,
    /// Per file of the workspace, which files it sees (lazily filled).
    visible: std::cell::RefCell<HashMap<FileId, Vec<bool>>>,
    pub diagnostics: Vec<Diagnostic>,
}

impl<'w> Names<'w> {
    pub fn collect(ws: &'w Workspace, unit: &[bool]) -> Self {
        let mut names = Names { ws, decls: HashMap::new(), visible: Default::default(), diagnostics: vec![] };
        for (index, file) in ws.files.iter().enumerate() {
            if !unit[index] {
                continue;
            }
            for item in &file.items {
                let (kind, name) = match item {
                    Item::World(w) => (Kind::World, &w.name),
                    Item::Feature(f) => (Kind::Feature, &f.name),
                    Item::Skill(s) => (Kind::Skill, &s.name),
                    Item::Robot(r) => (Kind::Robot, &r.name),
                    Item::Task(t) => (Kind::Task, &t.name),
                    _ => continue,
                };
                names.declare(kind, name);
            }
        }
        names
    }

    fn declare(&mut self, kind: Kind, name: &'w Ident) {
        match self.decls.get(name.text.as_str()) {
            Some(first) => {
                let diagnostic =
                    duplicate(name, first.span, &format!("{} `{}`", first.kind.noun(), name.text));
                self.diagnostics.push(diagnostic);
            }
            None => {
                self.decls.insert(&name.text, Decl { kind, span: name.span });
            }
        }
    }

    /// The span of the declaration's name, if `name` is declared.
    pub fn name_span(&self, name: &str) -> Option<Span> {
        self.decls.get(name).map(|d| d.span)
    }

    pub fn kind_of(&self, name: &str) -> Option<Kind> {
        self.decls.get(name).map(|d| d.kind)
    }

    /// Names of `kind` visible from `file`, for suggestions.
    pub fn visible_names(&self, kind: Kind, file: FileId) -> Vec<&'w str> {
        let mut names: Vec<&str> = self
            .decls
            .iter()
            .filter(|(_, d)| d.kind == kind && self.sees(file, d.span.file))
            .map(|(n, _)| *n)
            .collect();
        names.sort_unstable();
        names
    }

    fn sees(&self, from: FileId, to: FileId) -> bool {
        let mut visible = self.visible.borrow_mut();
        visible.entry(from).or_insert_with(|| self.ws.closure(from))[to.0 as usize]
    }

    /// Looks `name` up as a `kind`; reports why it cannot be used if so.
    /// `missing` is the code for an unknown name (tasks have their own).
    pub fn lookup(&self, name: &Ident, kind: Kind, diagnostics: &mut Vec<Diagnostic>) -> Option<Decl> {
        match self.find(name, kind) {
            Ok(decl) => Some(decl),
            Err(diagnostic) => {
                diagnostics.push(diagnostic);
                None
            }
        }
    }

    /// Like [`Names::lookup`], but gives the diagnostic back to the caller.
    #[allow(clippy::result_large_err)] // the error is the diagnostic itself, made once
    pub fn find(&self, name: &Ident, kind: Kind) -> Result<Decl, Diagnostic> {
        let Some(&decl) = self.decls.get(name.text.as_str()) else {
            let code = if kind == Kind::Task { Code::UndefinedTask } else { Code::UnknownName };
            let message = if kind == Kind::Task {
                format!("task `{}` is used but never defined", name.text)
            } else {
                format!("unknown {} `{}`", kind.noun(), name.text)
            };
            let mut diagnostic = Diagnostic::new(code, name.span, message, format!("not {}", kind.article()));
            let candidates = self.visible_names(kind, name.span.file);
            diagnostic = match crate::suggest::closest(&name.text, candidates.iter().copied()) {
                Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
                None if kind == Kind::Task => {
                    diagnostic.with_help(format!("declare it: `task {}`", name.text))
                }
                None => diagnostic.with_help(format!("declare {} named `{}`", kind.article(), name.text)),
            };
            return Err(diagnostic);
        };
        if decl.kind != kind {
            return Err(Diagnostic::new(
                Code::WrongKind,
                name.span,
                format!("`{}` is {}, not {}", name.text, decl.kind.article(), kind.article()),
                format!("expected {}", kind.article()),
            )
            .with_label(decl.span, format!("`{}` is declared here as {}", name.text, decl.kind.article())));
        }
        if !self.sees(name.span.file, decl.span.file) {
            let from = self.ws.sources.path(name.span.file);
            let to = self.ws.sources.path(decl.span.file);
            let import = relative_path(from.parent().unwrap_or(Path::new("")), to);
            return Err(Diagnostic::new(
                Code::NotImported,
                name.span,
                format!("{} `{}` is declared in a file this one does not import", kind.noun(), name.text),
                "not imported here",
            )
            .with_label(decl.span, "declared here")
            .with_help(format!("add `import \"{}\"` to this file", import.display())));
        }
        Ok(decl)
    }
}

/// The diagnostic for a second declaration of something.
pub fn duplicate(second: &Ident, first: Span, what: &str) -> Diagnostic {
    Diagnostic::new(Code::Duplicate, second.span, format!("{what} is declared twice"), "declared again here")
        .with_label(first, "first declared here")
        .with_help("rename one of them, or remove the second")
}

/// The diagnostic for something said twice that must be said once (the
/// world, a robot's count, an event of the policy).
pub fn said_twice(second: Span, first: Span, what: &str) -> Diagnostic {
    Diagnostic::new(Code::Duplicate, second, format!("{what} is given twice"), "given again here")
        .with_label(first, "first given here")
        .with_help("keep only one")
}

/// `to` as seen from directory `from` (both as the user named them).
fn relative_path(from: &Path, to: &Path) -> PathBuf {
    let from_norm = crate::workspace::normalize(from);
    let from: Vec<Component> = from_norm.components().collect();
    let to_norm = crate::workspace::normalize(to);
    let to: Vec<Component> = to_norm.components().collect();
    let common = from.iter().zip(&to).take_while(|(a, b)| a == b).count();
    let mut path = PathBuf::new();
    for _ in common..from.len() {
        path.push("..");
    }
    for component in &to[common..] {
        path.push(component);
    }
    path
}
