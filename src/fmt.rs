//! `fnt fmt`: rewrites rule files in the canonical layout of [`crate::syntax::format_source`],
//! comments kept. Before anything is written the result is parsed again and must give the
//! same tree and the same comments; a file that does not parse is reported, never touched.
//! `--check` writes nothing and shows a unified diff of what would change.

use crate::ast::EraseSpans;
use crate::diag::Diagnostic;
use crate::lang::codes::Code;
use crate::span::{SourceMap, Span};
use crate::syntax;
use std::path::{Path, PathBuf};

/// The canonical form of rule text, or the diagnostics that stop it (a syntax error, or
/// the internal check that formatting kept the tree and the comments).
pub fn format_text(text: &str) -> Result<String, Vec<Diagnostic>> {
    let module = syntax::parse(0, text)?;
    let out = syntax::format_source(&module, text);
    let again = syntax::parse(0, &out).map_err(|_| vec![internal("the formatted text does not parse")])?;
    if again.without_spans() != module.without_spans() {
        return Err(vec![internal("formatting would change what the file means")]);
    }
    let texts = |s: &str| -> Vec<String> {
        let mut v: Vec<String> = syntax::comment_texts(s).into_iter().map(|c| c.trim_end().to_string()).collect();
        v.sort();
        v
    };
    if texts(text) != texts(&out) {
        return Err(vec![internal("formatting would lose or change a comment")]);
    }
    Ok(out)
}

fn internal(what: &str) -> Diagnostic {
    Diagnostic::error(Code::Fmt, Span::new(0, 0, 0), format!("internal error: {what}"))
        .with_help("the file is left as it is; please report it with the file attached")
}

/// One file's outcome.
pub enum Outcome {
    /// Already in canonical form.
    Unchanged,
    /// Rewritten (or, with `--check`, would be): the unified diff.
    Changed(String),
}

/// Formats one file: rewrites it atomically unless `check`. On failure the diagnostics come
/// with the source map to render them.
pub fn format_file(path: &Path, check: bool) -> Result<Outcome, (SourceMap, Vec<Diagnostic>)> {
    let mut sources = SourceMap::new();
    let text = match std::fs::read(path) {
        Ok(bytes) => match String::from_utf8(bytes) {
            Ok(t) => t,
            Err(_) => {
                return Err((
                    sources,
                    vec![Diagnostic::global(Code::Io, format!("`{}` is not UTF-8 text", path.display()))],
                ))
            }
        },
        Err(e) => {
            return Err((sources, vec![Diagnostic::global(Code::Io, format!("cannot read `{}`: {e}", path.display()))]))
        }
    };
    // The only file of the map: index 0, the file `format_text` parses as.
    sources.add(path.display().to_string(), Some(path.to_path_buf()), text.as_str());
    let out = format_text(&text).map_err(|ds| (sources.clone(), ds))?;
    if out == text {
        return Ok(Outcome::Unchanged);
    }
    let name = path.display().to_string();
    let diff = similar::TextDiff::from_lines(&text, &out).unified_diff().header(&name, &name).to_string();
    if !check {
        crate::export::write_file_atomically(path, out.as_bytes()).map_err(|d| (sources, vec![d]))?;
    }
    Ok(Outcome::Changed(diff))
}

/// The `.fnt` files at `path`: the file itself, or every `.fnt` below a directory, sorted.
pub fn fnt_files(path: &Path) -> Vec<PathBuf> {
    files_with_extension(path, "fnt")
}

/// The files at `path` whose extension is `ext`: the file itself, or every such file below
/// a directory (unreadable folders are skipped), sorted.
pub fn files_with_extension(path: &Path, ext: &str) -> Vec<PathBuf> {
    if path.is_file() {
        return vec![path.to_path_buf()];
    }
    let mut out = Vec::new();
    let mut stack = vec![path.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&dir) else { continue };
        for p in rd.filter_map(|e| e.ok().map(|e| e.path())) {
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == ext) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_every_comment_and_is_idempotent() {
        let src = "# head\n\nattr /* in */ h = 3 # after\nA --> extrude(h) // one\n  split(y) { # open\n    1: B /* mid */ | ~1: C\n    # last\n  }\n# tail\n";
        let once = format_text(src).unwrap();
        assert_eq!(format_text(&once).unwrap(), once);
        for c in ["# head", "/* in */", "# after", "// one", "# open", "/* mid */", "# last", "# tail"] {
            assert!(once.contains(c), "{c} lost:\n{once}");
        }
        assert!(once.starts_with("# head\n\nattr h = 3"), "{once}");
    }
}
