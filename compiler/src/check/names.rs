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
    fn from_keyword(keyword: &str) -> Kind {
        match keyword {
            "world" => Kind::World,
            "feature" => Kind::Feature,
            "skill" => Kind::Skill,
            "robot" => Kind::Robot,
            _ => Kind::Task,
        }
    }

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
    /// Later declarations of the same names (reported as duplicates, but
    /// still what their own file's uses refer to).
    again: HashMap<&'w str, Vec<Decl>>,
    /// How many more "did you mean" searches this unit may run; each
    /// compares against every visible name, so a file of thousands of
    /// unknown names must not take quadratic time.
    suggestions_left: std::cell::Cell<usize>,
    /// Per file of the workspace, which files it sees (lazily filled).
    visible: std::cell::RefCell<HashMap<FileId, Vec<bool>>>,
    pub diagnostics: Vec<Diagnostic>,
}

impl<'w> Names<'w> {
    pub fn collect(ws: &'w Workspace, unit: &[bool]) -> Self {
        let mut names = Names {
            ws,
            decls: HashMap::new(),
            again: HashMap::new(),
            suggestions_left: std::cell::Cell::new(200),
            visible: Default::default(),
            diagnostics: vec![],
        };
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
                    Item::Broken(b) => (Kind::from_keyword(&b.keyword), &b.name),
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
                let what = if first.kind == kind {
                    format!("{} `{}`", kind.noun(), name.text)
                } else {
                    format!("`{}` (as {} and as {})", name.text, first.kind.article(), kind.article())
                };
                self.diagnostics.push(duplicate(name, first.span, &what));
                self.again.entry(&name.text).or_default().push(Decl { kind, span: name.span });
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
                if !self.is_cascade(&diagnostic, name) {
                    diagnostics.push(diagnostic);
                }
                None
            }
        }
    }

    /// Whether a failed lookup only follows from an earlier mistake: a
    /// reserved word (the parser reported it) or an unknown name in a file
    /// whose import failed (the missing file may declare it).
    pub fn is_cascade(&self, diagnostic: &Diagnostic, name: &Ident) -> bool {
        let unknown = matches!(diagnostic.code, Code::UnknownName | Code::UndefinedTask);
        dexter_grammar::RESERVED.contains(&name.text.as_str())
            || (unknown && self.ws.files[name.span.file.0 as usize].failed_import)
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
            let left = self.suggestions_left.get();
            self.suggestions_left.set(left.saturating_sub(1));
            let candidates = if left > 0 { self.visible_names(kind, name.span.file) } else { Vec::new() };
            diagnostic = match crate::suggest::closest(&name.text, candidates.iter().copied()) {
                Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
                None if kind == Kind::Task => {
                    diagnostic.with_help(format!("declare it: `task {}`", name.text))
                }
                None => diagnostic.with_help(format!("declare {} named `{}`", kind.article(), name.text)),
            };
            return Err(diagnostic);
        };
        // A duplicate visible from here is what this file means.
        let decl = if self.sees(name.span.file, decl.span.file) {
            decl
        } else {
            let again = self.again.get(name.text.as_str()).into_iter().flatten();
            again.copied().find(|d| self.sees(name.span.file, d.span.file)).unwrap_or(decl)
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
            // Importing a file that imports this one would be a cycle.
            let help = if self.sees(decl.span.file, name.span.file) {
                format!(
                    "`{}` imports this file; move the declaration here, or into a file both import",
                    to.display()
                )
            } else {
                format!("add `import \"{}\"` to this file", import.display())
            };
            return Err(Diagnostic::new(
                Code::NotImported,
                name.span,
                format!("{} `{}` is declared in a file this one does not import", kind.noun(), name.text),
                "not imported here",
            )
            .with_label(decl.span, "declared here")
            .with_help(help));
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
