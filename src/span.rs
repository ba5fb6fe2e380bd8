//! Source positions: every AST node and every derived shape carries a [`Span`],
//! so a diagnostic (parse, check or runtime) points at the `.fnt` text that caused it.
//! [`SourceMap`] owns the loaded files; a span names its file by index.

use std::path::PathBuf;
use std::sync::Arc;

/// A byte range in one source file.
///
/// Equality deliberately ignores the position: two AST trees compare equal
/// when their *structure* is equal, which is what the parse → print → parse
/// round-trip checks. Use [`Span::same_place`] to compare positions.
#[derive(Clone, Copy, Default, Eq)]
pub struct Span {
    /// Index of the file in the [`SourceMap`].
    pub file: u32,
    /// Byte offset of the first character.
    pub start: u32,
    /// Byte offset one past the last character.
    pub end: u32,
}

impl PartialEq for Span {
    fn eq(&self, _other: &Span) -> bool {
        true
    }
}

impl std::hash::Hash for Span {
    fn hash<H: std::hash::Hasher>(&self, _state: &mut H) {}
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
    /// True when both spans cover the same bytes of the same file.
    pub fn same_place(&self, other: &Span) -> bool {
        self.file == other.file && self.start == other.start && self.end == other.end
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
    /// The whole text.
    pub text: Arc<str>,
}

impl SourceFile {
    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, offset: u32) -> (usize, usize) {
        let offset = (offset as usize).min(self.text.len());
        let before = &self.text[..floor_char_boundary(&self.text, offset)];
        let line = before.bytes().filter(|&b| b == b'\n').count() + 1;
        let line_start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
        let col = before[line_start..].chars().count() + 1;
        (line, col)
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
}

impl SourceMap {
    /// An empty map.
    pub fn new() -> SourceMap {
        SourceMap::default()
    }
    /// Adds a file and returns its index.
    pub fn add(&mut self, name: impl Into<String>, path: Option<PathBuf>, text: impl Into<Arc<str>>) -> u32 {
        self.files.push(SourceFile { name: name.into(), path, text: text.into() });
        (self.files.len() - 1) as u32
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
