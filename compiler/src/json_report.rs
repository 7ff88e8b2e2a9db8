//! The JSON form of diagnostics: the document of `dexterc check --format
//! json` (a public contract, described in the README), and the one
//! conversion of a [`Diagnostic`] to it, which the editor server reuses so
//! that both say the same thing at the same place.

use serde::Serialize;

use crate::diagnostic::Diagnostic;
use crate::source::{FileId, SourceMap, Span};
use crate::workspace::RootError;

#[derive(Serialize)]
pub struct JsonDocument {
    pub version: u32,
    pub files: Vec<String>,
    /// Files named on the command line that could not be read at all.
    pub unreadable: Vec<JsonUnreadable>,
    pub summary: JsonSummary,
    pub diagnostics: Vec<JsonDiagnostic>,
}

#[derive(Serialize)]
pub struct JsonUnreadable {
    pub file: String,
    pub reason: String,
}

#[derive(Serialize)]
pub struct JsonSummary {
    pub errors: usize,
    pub warnings: usize,
}

#[derive(Serialize)]
pub struct JsonDiagnostic {
    pub code: &'static str,
    pub severity: &'static str,
    pub message: String,
    #[serde(flatten)]
    pub location: JsonLocation,
    pub label: String,
    pub labels: Vec<JsonLabel>,
    pub help: Option<String>,
}

#[derive(Serialize)]
pub struct JsonLocation {
    pub file: String,
    /// Byte offsets into the file, end exclusive.
    pub range: JsonRange,
    pub start: JsonPosition,
    pub end: JsonPosition,
}

#[derive(Serialize)]
pub struct JsonRange {
    pub start: usize,
    pub end: usize,
}

#[derive(Serialize)]
pub struct JsonPosition {
    pub line: usize,
    pub column: usize,
}

#[derive(Serialize)]
pub struct JsonLabel {
    #[serde(flatten)]
    pub location: JsonLocation,
    pub message: String,
}

pub fn location(sources: &SourceMap, span: Span) -> JsonLocation {
    let file = sources.get(span.file);
    let (start, end) = (file.line_column(span.start), file.line_column(span.end));
    JsonLocation {
        file: file.path.display().to_string(),
        range: JsonRange { start: span.start, end: span.end },
        start: JsonPosition { line: start.line, column: start.column },
        end: JsonPosition { line: end.line, column: end.column },
    }
}

/// The whole `check --format json` document.
pub fn document(sources: &SourceMap, diagnostics: &[Diagnostic], unreadable: &[RootError]) -> JsonDocument {
    let files = (0..sources.len()).map(|i| sources.path(FileId(i as u32)).display().to_string()).collect();
    let errors = diagnostics.iter().filter(|d| d.is_error()).count();
    JsonDocument {
        version: 1,
        files,
        unreadable: unreadable
            .iter()
            .map(|u| JsonUnreadable { file: u.path.display().to_string(), reason: u.reason.clone() })
            .collect(),
        summary: JsonSummary { errors, warnings: diagnostics.len() - errors },
        diagnostics: diagnostics.iter().map(|d| diagnostic(sources, d)).collect(),
    }
}

/// One diagnostic as the JSON document (and the editor server) gives it.
pub fn diagnostic(sources: &SourceMap, d: &Diagnostic) -> JsonDiagnostic {
    JsonDiagnostic {
        code: d.code.as_str(),
        severity: d.severity().as_str(),
        message: d.message.clone(),
        location: location(sources, d.primary.span),
        label: d.primary.message.clone(),
        labels: d
            .secondary
            .iter()
            .map(|l| JsonLabel { location: location(sources, l.span), message: l.message.clone() })
            .collect(),
        help: d.help.clone(),
    }
}
