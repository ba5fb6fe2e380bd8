//! The checker's view of the names: the one resolver lives in [`crate::lang::symbols`]
//! (the compiler uses it too); this file only applies it to a loaded program.

use crate::syntax::Program;

pub use crate::lang::symbols::{FastHash, FuncSym, FxHasher, ModuleSymbols, NameMap, RuleSym};

/// The symbols of every module of the program, indexed like `program.modules`.
pub fn symbols(program: &Program) -> Vec<ModuleSymbols> {
    program.modules.iter().map(|m| ModuleSymbols::of(&m.ast, &m.imports)).collect()
}
