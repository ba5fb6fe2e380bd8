//! The one error type of the compiler. Parse, check and runtime problems are all a
//! [`Diagnostic`]: a code (`fnt::parse`, `fnt::unknown_rule`, …), a severity, a message,
//! a primary span with labels and an optional help line. Rendering (graphical, plain
//! or JSON) goes through miette here; the stages only build diagnostics.

use crate::lang::codes::Code;
use crate::span::{SourceMap, Span};
use miette::{GraphicalReportHandler, GraphicalTheme, LabeledSpan, NamedSource, SourceSpan};
use std::fmt;

/// How bad a diagnostic is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    /// Worth knowing; the build goes on.
    Warning,
    /// The input is wrong; the command fails.
    Error,
}

/// A problem found in the user's input, with the source span that caused it.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostic {
    /// Stable machine-readable code, e.g. `fnt::unknown_rule`.
    pub code: Code,
    /// Error or warning.
    pub severity: Severity,
    /// One sentence, lower case, no trailing full stop.
    pub message: String,
    /// Where it happened; `None` for problems with no place in a file (a bad `--set`).
    pub span: Option<Span>,
    /// The text under the primary span's caret.
    pub label: Option<String>,
    /// Further labelled spans (e.g. the first definition of a duplicate).
    pub labels: Vec<(Span, String)>,
    /// What to do about it.
    pub help: Option<String>,
}

impl Diagnostic {
    /// An error at `span`.
    pub fn error(code: Code, span: Span, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            code,
            severity: Severity::Error,
            message: message.into(),
            span: Some(span),
            label: None,
            labels: Vec::new(),
            help: None,
        }
    }
    /// A warning at `span`.
    pub fn warning(code: Code, span: Span, message: impl Into<String>) -> Diagnostic {
        Diagnostic { severity: Severity::Warning, ..Diagnostic::error(code, span, message) }
    }
    /// An error with no place in a source file (command-line input, I/O).
    pub fn global(code: Code, message: impl Into<String>) -> Diagnostic {
        Diagnostic { span: None, ..Diagnostic::error(code, Span::default(), message) }
    }
    /// Sets the label shown under the primary span.
    pub fn with_label(mut self, label: impl Into<String>) -> Diagnostic {
        self.label = Some(label.into());
        self
    }
    /// Adds a secondary labelled span.
    pub fn with_secondary(mut self, span: Span, label: impl Into<String>) -> Diagnostic {
        self.labels.push((span, label.into()));
        self
    }
    /// Sets the help line.
    pub fn with_help(mut self, help: impl Into<String>) -> Diagnostic {
        self.help = Some(help.into());
        self
    }
    /// Sets the help line if there is one.
    pub fn with_help_opt(mut self, help: Option<String>) -> Diagnostic {
        if help.is_some() {
            self.help = help;
        }
        self
    }
    /// True for errors.
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Diagnostic {}

/// A diagnostic bound to its source text, so miette can render it.
struct Bound<'a> {
    diag: &'a Diagnostic,
    source: Option<NamedSource<crate::span::SourceFile>>,
}

impl fmt::Debug for Bound<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.diag, f)
    }
}
impl fmt::Display for Bound<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.diag.message)
    }
}
impl std::error::Error for Bound<'_> {}

fn source_span(span: Span) -> SourceSpan {
    SourceSpan::new((span.start as usize).into(), span.len())
}

impl miette::Diagnostic for Bound<'_> {
    fn code<'b>(&'b self) -> Option<Box<dyn fmt::Display + 'b>> {
        Some(Box::new(self.diag.code.name()))
    }
    fn severity(&self) -> Option<miette::Severity> {
        Some(match self.diag.severity {
            Severity::Error => miette::Severity::Error,
            Severity::Warning => miette::Severity::Warning,
        })
    }
    fn help<'b>(&'b self) -> Option<Box<dyn fmt::Display + 'b>> {
        self.diag.help.as_ref().map(|h| Box::new(h.clone()) as Box<dyn fmt::Display>)
    }
    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        self.source.as_ref().map(|s| s as &dyn miette::SourceCode)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        let span = self.diag.span?;
        self.source.as_ref()?;
        let mut labels = vec![LabeledSpan::new_primary_with_span(self.diag.label.clone(), source_span(span))];
        for (s, text) in &self.diag.labels {
            if s.file == span.file {
                labels.push(LabeledSpan::new_with_span(Some(text.clone()), source_span(*s)));
            }
        }
        Some(Box::new(labels.into_iter()))
    }
}

/// How to render diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// miette's graphical report with colour (for a terminal).
    Colour,
    /// The graphical report without colour or unicode (for files, pipes, golden tests).
    Plain,
}

/// Renders one diagnostic as miette would print it.
pub fn render(diag: &Diagnostic, sources: &SourceMap, style: Style) -> String {
    let source = diag
        .span
        .and_then(|s| sources.get(s.file))
        .map(|f| NamedSource::new(f.name.clone(), f.clone()).with_language("fnt"));
    let bound = Bound { diag, source };
    let theme = match style {
        Style::Colour => GraphicalTheme::unicode(),
        Style::Plain => GraphicalTheme::unicode_nocolor(),
    };
    let handler = GraphicalReportHandler::new_themed(theme).with_width(100).with_links(false);
    let mut out = String::new();
    let _ = handler.render_report(&mut out, &bound);
    out
}

/// One diagnostic as a JSON object for editors: file, line, column, code, severity, message.
pub fn to_json(diag: &Diagnostic, sources: &SourceMap) -> serde_json::Value {
    let (file, line, column, end_line, end_column) = match diag.span.and_then(|s| sources.get(s.file).map(|f| (s, f))) {
        Some((s, f)) => {
            let (l, c) = f.line_col(s.start);
            let (el, ec) = f.line_col(s.end);
            (Some(f.name.clone()), Some(l), Some(c), Some(el), Some(ec))
        }
        None => (None, None, None, None, None),
    };
    serde_json::json!({
        "file": file,
        "line": line,
        "column": column,
        "end_line": end_line,
        "end_column": end_column,
        "code": diag.code.name(),
        "severity": match diag.severity { Severity::Error => "error", Severity::Warning => "warning" },
        "message": diag.message,
        "label": diag.label,
        "help": diag.help,
    })
}

/// Levenshtein distance, for "did you mean" suggestions.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cost = usize::from(ca != cb);
            cur[j + 1] = (prev[j] + cost).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The candidate nearest to `name`, if it is close enough to be a plausible typo
/// (at most a third of the name's length, and at most `max` edits).
pub fn nearest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>, max: usize) -> Option<&'a str> {
    let limit = max.min((name.chars().count() / 3).max(1));
    candidates
        .into_iter()
        .filter(|c| *c != name)
        .map(|c| (edit_distance(&name.to_lowercase(), &c.to_lowercase()), c))
        .filter(|(d, _)| *d <= limit)
        .min_by(|a, b| a.0.cmp(&b.0).then(a.1.cmp(b.1)))
        .map(|(_, c)| c)
}
