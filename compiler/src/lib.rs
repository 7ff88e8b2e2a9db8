//! The dexter compiler: from `.dx` text to a checked mission model.
//!
//! Stages, each a function returning its output with its diagnostics:
//! [`parse`] (one file to a [`syntax`] tree), [`workspace`] (the import
//! closure of the files to check), [`check`] (names, types, units and the
//! rules of the language, producing the [`model`]).

pub mod automata;
pub mod check;
pub mod dag;
pub mod diagnostic;
pub mod format;
pub mod json_report;
pub mod ltl;
pub mod model;
pub mod parse;
pub mod poset;
pub mod relocate;
pub mod source;
pub mod suggest;
pub mod syntax;
pub mod trace;
pub mod units;
pub mod workspace;

use std::collections::HashSet;
use std::path::PathBuf;

use diagnostic::Diagnostic;
use model::Model;
use source::FileId;
use workspace::{FileSystem, RootError, Workspace};

/// Everything one `check` of some root files produced.
#[derive(Debug)]
pub struct Outcome {
    pub workspace: Workspace,
    /// Every diagnostic once, sorted by file and position.
    pub diagnostics: Vec<Diagnostic>,
    /// The model of each readable root, when it has no error.
    pub models: Vec<(FileId, Option<Model>)>,
    /// Roots that could not be read at all.
    pub unreadable: Vec<RootError>,
}

/// Loads `roots` with their imports and checks each root as its own unit.
/// Files shared by several roots are parsed once and reported once.
pub fn check_files(fs: &dyn FileSystem, roots: &[PathBuf]) -> Outcome {
    let (workspace, unreadable) = Workspace::load(fs, roots);
    let mut seen = HashSet::new();
    let mut diagnostics: Vec<Diagnostic> =
        workspace.diagnostics.iter().filter(|d| seen.insert((*d).clone())).cloned().collect();
    let mut models = Vec::new();
    for &root in &workspace.roots {
        let checked = check::check(&workspace, root);
        diagnostics.extend(checked.diagnostics.into_iter().filter(|d| seen.insert(d.clone())));
        models.push((root, checked.model));
    }
    diagnostics.sort_by(|a, b| {
        (a.primary.span.file, a.primary.span.start, a.code).cmp(&(
            b.primary.span.file,
            b.primary.span.start,
            b.code,
        ))
    });
    Outcome { workspace, diagnostics, models, unreadable }
}
