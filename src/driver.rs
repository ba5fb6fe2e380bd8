//! The whole pipeline in one place, for the command line and for tests:
//! load → check → compile → fix attr values → derive → mesh → export. Each step
//! returns diagnostics instead of printing them.

use crate::diag::Diagnostic;
use crate::eval::{self, Derivation, DeriveOptions, Overrides, Params, Ruleset};
use crate::fs::ReadOptions;
use crate::syntax::{self, Program};
use std::path::Path;

/// A checked, compiled rule file.
pub struct Compiled {
    /// The loaded program (sources and ASTs).
    pub program: Program,
    /// The compiled ruleset.
    pub ruleset: Ruleset,
    /// Warnings from loading and checking.
    pub warnings: Vec<Diagnostic>,
}

/// Diagnostics together with the sources they point into.
pub struct Failure {
    /// The sources (for rendering).
    pub sources: crate::span::SourceMap,
    /// Errors first, then warnings.
    pub diagnostics: Vec<Diagnostic>,
}

/// Loads, checks and compiles a rule file.
pub fn compile_file(path: &Path) -> Result<Compiled, Failure> {
    compile_file_with(path, &ReadOptions::default())
}

/// [`compile_file`] with a chosen read root and limits (what the file, its imports and its
/// assets may read, see [`crate::fs`]).
pub fn compile_file_with(path: &Path, read: &ReadOptions) -> Result<Compiled, Failure> {
    let (program, diags) = syntax::load_with(path, read);
    finish(program, diags)
}

/// Loads, checks and compiles rule text (imports resolve relative to `base_dir`).
pub fn compile_str(name: &str, text: &str, base_dir: &Path) -> Result<Compiled, Failure> {
    let (program, diags) = syntax::load_str(name, text, base_dir);
    let mut c = finish(program, diags)?;
    // Assets resolve like imports: relative to the given directory.
    c.ruleset.base_dir = base_dir.to_path_buf();
    Ok(c)
}

fn finish(program: Program, mut diags: Vec<Diagnostic>) -> Result<Compiled, Failure> {
    if !diags.iter().any(|d| d.is_error()) {
        diags.extend(crate::check::check(&program));
    }
    if diags.iter().any(|d| d.is_error()) {
        diags.sort_by_key(|d| std::cmp::Reverse(d.is_error()));
        return Err(Failure { sources: program.sources, diagnostics: diags });
    }
    match eval::compile(&program) {
        Ok(ruleset) => Ok(Compiled { program, ruleset, warnings: diags }),
        Err(mut errs) => {
            errs.extend(diags);
            Err(Failure { sources: program.sources, diagnostics: errs })
        }
    }
}

impl Compiled {
    /// Attr values for a preset and `--set` overrides.
    pub fn params(&self, ov: &Overrides) -> Result<Params, Failure> {
        eval::resolve(&self.ruleset, ov).map_err(|d| self.fail(d))
    }
    /// Derives the tree.
    pub fn derive(&self, params: &Params, opts: &DeriveOptions) -> Result<Derivation, Failure> {
        eval::derive(&self.ruleset, params, opts).map_err(|d| self.fail(d))
    }
    /// The warning for a build whose model has no triangles (`fnt::empty_model`): such a
    /// model is written, but never silently. The help says what the tree shows: a start
    /// rule that never made a shape (most often), shapes that were all deleted or
    /// dropped, or terminals that have no geometry.
    pub fn empty_model_warning(&self, trees: &[&crate::eval::ShapeTree]) -> Diagnostic {
        let (mut terminals, mut sized) = (0usize, 0usize);
        for t in trees {
            for id in t.terminals() {
                terminals += 1;
                // The start shape is a point; an extrude of it a line: neither has area.
                let s = t.nodes[id as usize].scope.size;
                sized += usize::from([s.x, s.y, s.z].iter().filter(|&&v| v > 0.0).count() >= 2);
            }
        }
        let help = if terminals > 0 && sized == 0 {
            "the start rule begins on an empty scope at the origin: make a footprint or a shape first \
             (`Lot --> rect(20, 30) extrude(10) …`, `i(\"box\")`), or build the rules on GIS lots with \
             `--lots lots.geojson`"
                .to_string()
        } else if terminals == 0 {
            "every shape was deleted (`NIL`) or dropped by a `comp` or `split` that took none of it: \
             `fnt tree` shows where the branches end"
                .to_string()
        } else {
            format!(
                "{terminals} terminal shape{} but none has geometry (an empty scope, or a flat shape of no area): \
                 make a footprint or insert a shape before the rule ends (`fnt tree` lists them)",
                if terminals == 1 { "" } else { "s" }
            )
        };
        let w = Diagnostic::warning(
            crate::lang::codes::Code::EmptyModel,
            Default::default(),
            "the model has no geometry (0 triangles)",
        )
        .with_help(help);
        match self.ruleset.start.map(|r| &self.ruleset.rules[r as usize]) {
            Some(r) => Diagnostic { span: Some(r.span), ..w }.with_label("the start rule"),
            None => Diagnostic { span: None, ..w },
        }
    }
    /// Wraps diagnostics with this program's sources.
    pub fn fail(&self, diagnostics: Vec<Diagnostic>) -> Failure {
        Failure { sources: self.program.sources.clone(), diagnostics }
    }
}

impl Failure {
    /// A failure with one diagnostic that points into no source (a bad flag, an output name).
    pub fn global(diagnostic: Diagnostic) -> Failure {
        Failure { sources: crate::span::SourceMap::new(), diagnostics: vec![diagnostic] }
    }
}
