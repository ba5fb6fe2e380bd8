//! placeholder until the parser lands (types only)
use crate::ast;
use crate::span::SourceMap;
/// A loaded program.
pub struct Program {
    /// Sources.
    pub sources: SourceMap,
    /// Modules; 0 is the root.
    pub modules: Vec<ModuleUnit>,
}
/// One module.
pub struct ModuleUnit {
    /// File index.
    pub file: u32,
    /// Its AST.
    pub ast: ast::Module,
    /// Imports: alias and module index.
    pub imports: Vec<(String, usize)>,
}
