//! Source positions: every AST node and every derived shape carries a [`Span`],
//! so a diagnostic (parse, check or runtime) points at the `.fnt` text that caused it.
//! [`SourceMap`] owns the loaded files; a span names its file by index.

use crate::fs::ReadPolicy;
use std::path::PathBuf;
use std::sync::Arc;

/// A byte range in one source file.
///
/// Equality is equality: two spans are equal when they cover the same bytes of the same
/// file, so two AST trees that differ only in where they were written are unequal. To
/// compare trees by their structure alone (the parse → print → parse round trip, the
/// formatter's check that it kept the meaning), erase the spans first with
/// [`crate::ast::EraseSpans::without_spans`].
#[derive(Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct Span {
    /// Index of the file in the [`SourceMap`].
    pub file: u32,
    /// Byte offset of the first character.
    pub start: u32,
    /// Byte offset one past the last character.
    pub end: u32,
}

impl std::fmt::Debug for Span {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}..{}", self.file, self.start, self.end)
    }
}

impl Span {
    /// A span in `file` from `start` to `end` (byte offsets).
    pub fn new(file: u32, start: usize, end: usize) -> Span {
        Span { file, start: start as u32, end: end as u32 }
    }
    /// The smallest span covering both (they must be in the same file).
    pub fn to(self, other: Span) -> Span {
        Span { file: self.file, start: self.start.min(other.start), end: self.end.max(other.end) }
    }
    /// Length in bytes.
    pub fn len(&self) -> usize {
        (self.end - self.start) as usize
    }
    /// True for an empty span.
    pub fn is_empty(&self) -> bool {
        self.end == self.start
    }
}

/// One loaded source file.
#[derive(Debug, Clone)]
pub struct SourceFile {
    /// The path as the user gave it (or a made-up name such as `<snippet>`).
    pub name: String,
    /// The canonical path on disk, when the file came from disk.
    pub path: Option<PathBuf>,
    /// The path relative to the read root (`/`-separated), for what the output records: it
    /// names the file the same way however the command line spelled it. `name` when the file
    /// did not come from disk.
    pub rel_name: String,
    /// The whole text.
    pub text: Arc<str>,
    lines: Arc<LineIndex>,
}

/// Where lines start and where multi-byte characters are, built once per file so that
/// a position lookup is a binary search instead of a scan from the top (a file with
/// 100 000 diagnostics or node sources would otherwise take quadratic time).
#[derive(Debug, Default)]
struct LineIndex {
    /// Byte offset of the start of every line after the first (one past each `\n`).
    starts: Vec<u32>,
    /// Byte offsets of UTF-8 continuation bytes, to count characters without scanning.
    continuation: Vec<u32>,
    /// A `\r` not followed by `\n`: miette counts it as a line break, this index does not,
    /// so rendering falls back to handing miette the whole text.
    lone_cr: bool,
}

impl LineIndex {
    fn new(text: &str) -> LineIndex {
        let bytes = text.as_bytes();
        let mut index = LineIndex::default();
        for (i, &b) in bytes.iter().enumerate() {
            match b {
                b'\n' => index.starts.push(i as u32 + 1),
                b'\r' if bytes.get(i + 1) != Some(&b'\n') => index.lone_cr = true,
                0x80..=0xBF => index.continuation.push(i as u32),
                _ => {}
            }
        }
        index
    }
    /// 0-based line of a byte offset.
    fn line(&self, offset: usize) -> usize {
        self.starts.partition_point(|&s| s as usize <= offset)
    }
    /// Byte offset where 0-based `line` starts (the text length past the last line).
    fn start(&self, line: usize, len: usize) -> usize {
        match line {
            0 => 0,
            l => self.starts.get(l - 1).map_or(len, |&s| s as usize),
        }
    }
}

impl SourceFile {
    /// A file with its line index built.
    pub fn new(name: impl Into<String>, path: Option<PathBuf>, text: impl Into<Arc<str>>) -> SourceFile {
        let name = name.into();
        let text = text.into();
        let lines = Arc::new(LineIndex::new(&text));
        SourceFile { rel_name: name.clone(), name, path, text, lines }
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, offset: u32) -> (usize, usize) {
        let offset = floor_char_boundary(&self.text, (offset as usize).min(self.text.len()));
        let line = self.lines.line(offset);
        let line_start = self.lines.start(line, self.text.len());
        let cont = &self.lines.continuation;
        let multi =
            cont.partition_point(|&c| (c as usize) < offset) - cont.partition_point(|&c| (c as usize) < line_start);
        (line + 1, offset - line_start - multi + 1)
    }
}

/// Rendering reads only the lines around a span. miette's own `str` source scans from the
/// top of the file for every label; here the scan runs over a window of whole lines, a few
/// more than the context asked for, and its positions are shifted back, which gives the
/// same result.
impl miette::SourceCode for SourceFile {
    fn read_span<'a>(
        &'a self,
        span: &miette::SourceSpan,
        context_lines_before: usize,
        context_lines_after: usize,
    ) -> Result<Box<dyn miette::SpanContents<'a> + 'a>, miette::MietteError> {
        let text: &str = &self.text;
        if self.lines.lone_cr {
            return text.read_span(span, context_lines_before, context_lines_after);
        }
        let end = span.offset().saturating_add(span.len()).min(text.len());
        let first = self.lines.line(span.offset().min(text.len())).saturating_sub(context_lines_before + 1);
        let last = self.lines.line(end) + context_lines_after + 2;
        let (from, to) = (self.lines.start(first, text.len()), self.lines.start(last, text.len()));
        let window = &text[from..to];
        let shifted = miette::SourceSpan::new((span.offset().saturating_sub(from)).into(), span.len());
        let inner = window.read_span(&shifted, context_lines_before, context_lines_after)?;
        Ok(Box::new(miette::MietteSpanContents::new(
            inner.data(),
            miette::SourceSpan::new((inner.span().offset() + from).into(), inner.span().len()),
            inner.line() + first,
            inner.column(),
            inner.line_count() + first,
        )))
    }
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// All files loaded for one compilation; spans index into it.
#[derive(Debug, Clone, Default)]
pub struct SourceMap {
    files: Vec<SourceFile>,
    /// What the files of this compilation may read (imports, assets); `None` for sources
    /// not loaded from disk by [`crate::syntax::load`].
    policy: Option<Arc<ReadPolicy>>,
}

impl SourceMap {
    /// An empty map.
    pub fn new() -> SourceMap {
        SourceMap::default()
    }
    /// Adds a file and returns its index.
    pub fn add(&mut self, name: impl Into<String>, path: Option<PathBuf>, text: impl Into<Arc<str>>) -> u32 {
        self.files.push(SourceFile::new(name, path, text));
        (self.files.len() - 1) as u32
    }
    /// Sets what the files of this compilation may read.
    pub fn set_read_policy(&mut self, policy: Arc<ReadPolicy>) {
        self.policy = Some(policy);
    }
    /// What the files of this compilation may read, when that was set.
    pub fn read_policy(&self) -> Option<&ReadPolicy> {
        self.policy.as_deref()
    }
    /// The last file added, for setting its [`SourceFile::rel_name`].
    pub fn last_mut(&mut self) -> Option<&mut SourceFile> {
        self.files.last_mut()
    }
    /// The file with index `id`.
    pub fn file(&self, id: u32) -> &SourceFile {
        &self.files[id as usize]
    }
    /// The file with index `id`, if there is one.
    pub fn get(&self, id: u32) -> Option<&SourceFile> {
        self.files.get(id as usize)
    }
    /// All files, in load order.
    pub fn files(&self) -> &[SourceFile] {
        &self.files
    }
    /// Finds a file already loaded from this canonical path.
    pub fn find_path(&self, path: &std::path::Path) -> Option<u32> {
        self.files.iter().position(|f| f.path.as_deref() == Some(path)).map(|i| i as u32)
    }
    /// The text a span covers.
    pub fn snippet(&self, span: Span) -> &str {
        let text = &self.file(span.file).text;
        text.get(span.start as usize..span.end as usize).unwrap_or("")
    }
}
