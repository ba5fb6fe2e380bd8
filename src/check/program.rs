//! A stand-in for `crate::syntax::{Program, ModuleUnit}` until the parser lands; same shape.

use crate::ast;
use crate::span::SourceMap;

/// A loaded program: the root module and everything it imports.
pub struct Program {
    /// The source files.
    pub sources: SourceMap,
    /// `modules[0]` is the root.
    pub modules: Vec<ModuleUnit>,
}

/// One parsed module.
pub struct ModuleUnit {
    /// Its file in `sources`.
    pub file: u32,
    /// The syntax tree.
    pub ast: ast::Module,
    /// Its imports: alias and module index.
    pub imports: Vec<(String, usize)>,
}
