//! `fnt fmt`: rewrites rule files in the canonical layout of [`crate::syntax::format_source`],
//! comments kept. Before anything is written the result is parsed again and must give the
//! same tree and the same comments; a file that does not parse is reported, never touched.
//! `--check` writes nothing and shows a unified diff of what would change. A rewrite keeps
//! the file's mode and never goes through a symbolic link met below a folder, nor out of
//! the folders given (see [`files_to_format`]).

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
        let mut v: Vec<String> =
            syntax::comment_texts(s).into_iter().map(|c| c.trim_end().replace("\r\n", "\n")).collect();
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
        crate::fs::replace_file(path, out.as_bytes()).map_err(|e| {
            (sources, vec![Diagnostic::global(Code::Io, format!("cannot write `{}`: {e}", path.display()))])
        })?;
    }
    Ok(Outcome::Changed(diff))
}

/// The `.fnt` files at `path`: the file itself, or every `.fnt` below a directory, sorted
/// (the walk of [`crate::fs::walk_files`]; symbolic links are not among them).
pub fn fnt_files(path: &Path) -> Vec<PathBuf> {
    files_with_extension(path, "fnt")
}

/// The files at `path` whose extension is `ext`: the file itself, or every such regular
/// file below a directory (unreadable folders are skipped), sorted.
pub fn files_with_extension(path: &Path, ext: &str) -> Vec<PathBuf> {
    crate::fs::walk_files(path, ext).files
}

/// The files `fnt fmt` rewrites for the paths it was given: a file named is taken as it
/// is (a symbolic link named is followed, and the file it leads to rewritten, the link
/// kept); below a folder, every regular `.fnt` file, each once. Symbolic links met below a
/// folder are left alone, and a note on stderr says so: a link to a file is not rewritten
/// (its target is formatted where it lies when that is inside the folder), and a link to a
/// folder outside is not entered, so nothing outside the folders given is written.
pub fn files_to_format(paths: &[PathBuf]) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for p in paths {
        let walk = crate::fs::walk_files(p, "fnt");
        for l in &walk.links {
            eprintln!("note: `{}` is a symbolic link: left alone", l.display());
        }
        for (s, why) in &walk.skipped {
            eprintln!("note: `{}` is {why}", s.display());
        }
        for f in walk.files {
            if seen.insert(std::fs::canonicalize(&f).unwrap_or_else(|_| f.clone())) {
                out.push(f);
            }
        }
    }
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
