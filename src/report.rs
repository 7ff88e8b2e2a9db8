//! Showing diagnostics to people (miette) and to tools (JSON).
//!
//! The JSON document is a public contract, described in the README; its
//! `version` changes when a field changes meaning or goes away. Its types and
//! the conversion live in `dexter_compiler::json_report`, which the editor
//! server shares.

use std::fmt;

use dexter_compiler::diagnostic::{Diagnostic, Label, Severity};
pub use dexter_compiler::json_report::document as json;
use dexter_compiler::source::{SourceFile, SourceMap, Span};
use miette::{
    GraphicalReportHandler, GraphicalTheme, LabeledSpan, MietteError, MietteSpanContents, SourceCode,
    SourceSpan, SpanContents,
};

/// Renders each diagnostic as miette draws it, sources and labels included.
pub fn render(sources: &SourceMap, diagnostics: &[Diagnostic], colour: bool) -> String {
    let theme = if colour { GraphicalTheme::unicode() } else { GraphicalTheme::unicode_nocolor() };
    let handler = GraphicalReportHandler::new_themed(theme).with_width(100).with_links(false);
    let mut out = String::new();
    for diagnostic in diagnostics {
        let report = Report::new(sources, diagnostic);
        if handler.render_report(&mut out, &report).is_err() {
            out.push_str(&format!("{}: {}\n", diagnostic.code.as_str(), diagnostic.message));
        }
    }
    out
}

/// One diagnostic as miette sees it. Labels in other files than the primary
/// one become related reports, since a miette report has one source.
struct Report<'s> {
    code: &'static str,
    /// `None` for a related report, shown as a note.
    severity: Option<Severity>,
    message: String,
    help: Option<String>,
    labels: Vec<(Span, String, bool)>,
    source: Window<'s>,
    related: Vec<Report<'s>>,
}

impl<'s> Report<'s> {
    fn new(sources: &'s SourceMap, diagnostic: &Diagnostic) -> Self {
        let file = diagnostic.primary.span.file;
        let (here, elsewhere): (Vec<&Label>, Vec<&Label>) =
            diagnostic.secondary.iter().partition(|label| label.span.file == file);
        let mut labels = vec![(diagnostic.primary.span, diagnostic.primary.message.clone(), true)];
        labels.extend(here.iter().map(|l| (l.span, l.message.clone(), false)));
        let related = elsewhere
            .iter()
            .map(|label| Report {
                code: "",
                severity: None,
                message: label.message.clone(),
                help: None,
                labels: vec![(label.span, label.message.clone(), true)],
                source: Window(sources.get(label.span.file)),
                related: vec![],
            })
            .collect();
        Report {
            code: diagnostic.code.as_str(),
            severity: Some(diagnostic.severity()),
            message: diagnostic.message.clone(),
            help: diagnostic.help.clone(),
            labels,
            source: Window(sources.get(diagnostic.primary.span.file)),
            related,
        }
    }
}

/// A source file as miette reads it: only the lines around a span, found
/// through the file's line index, so that rendering many diagnostics of a
/// large file stays linear (miette's own reading scans from the start).
struct Window<'s>(&'s SourceFile);

impl SourceCode for Window<'_> {
    fn read_span<'a>(
        &'a self,
        span: &SourceSpan,
        context_lines_before: usize,
        context_lines_after: usize,
    ) -> Result<Box<dyn SpanContents<'a> + 'a>, MietteError> {
        let file = self.0;
        let first_line = file.line_index(span.offset()).saturating_sub(context_lines_before);
        let last_line = file.line_index(span.offset() + span.len());
        let start = file.line_start(first_line);
        let end = file.line_start(last_line + context_lines_after + 1);
        let window = &file.text.as_bytes()[start..end];
        let local = SourceSpan::new((span.offset() - start).into(), span.len());
        let contents = window.read_span(&local, context_lines_before, context_lines_after)?;
        Ok(Box::new(MietteSpanContents::new_named(
            file.path.display().to_string(),
            contents.data(),
            SourceSpan::new((contents.span().offset() + start).into(), contents.span().len()),
            contents.line() + first_line,
            contents.column(),
            contents.line_count(),
        )))
    }
}

impl fmt::Debug for Report<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl fmt::Display for Report<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Report<'_> {}

impl miette::Diagnostic for Report<'_> {
    fn code<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        (!self.code.is_empty()).then(|| Box::new(self.code) as Box<dyn fmt::Display>)
    }

    fn severity(&self) -> Option<miette::Severity> {
        Some(match self.severity {
            Some(Severity::Error) => miette::Severity::Error,
            Some(Severity::Warning) => miette::Severity::Warning,
            None => miette::Severity::Advice,
        })
    }

    fn help<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        self.help.as_ref().map(|h| Box::new(h) as Box<dyn fmt::Display>)
    }

    fn source_code(&self) -> Option<&dyn SourceCode> {
        Some(&self.source)
    }

    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        Some(Box::new(self.labels.iter().map(|(span, message, primary)| {
            let label = Some(message.clone());
            if *primary {
                LabeledSpan::new_primary_with_span(label, (span.start, span.len()))
            } else {
                LabeledSpan::new_with_span(label, (span.start, span.len()))
            }
        })))
    }

    fn related<'a>(&'a self) -> Option<Box<dyn Iterator<Item = &'a dyn miette::Diagnostic> + 'a>> {
        if self.related.is_empty() {
            return None;
        }
        Some(Box::new(self.related.iter().map(|r| r as &dyn miette::Diagnostic)))
    }
}

/// "checked 3 files: 2 errors, 1 warning"
pub fn summary(diagnostics: &[Diagnostic], files: usize, unreadable: usize) -> String {
    let errors = diagnostics.iter().filter(|d| d.is_error()).count();
    let warnings = diagnostics.len() - errors;
    let plural = |n: usize, word: &str| format!("{n} {word}{}", if n == 1 { "" } else { "s" });
    let checked = plural(files, "file");
    let mut line = match (errors, warnings) {
        (0, 0) => format!("checked {checked}: no problems"),
        _ => format!("checked {checked}: {}, {}", plural(errors, "error"), plural(warnings, "warning")),
    };
    if unreadable > 0 {
        line.push_str(&format!("; {} could not be read", plural(unreadable, "file")));
    }
    line
}
