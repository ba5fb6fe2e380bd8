//! fnt: a shape-grammar compiler. `.fnt` rule files (a CGA-style language) are parsed,
//! checked, derived into a shape tree, meshed and written as glTF 2.0.
//!
//! The public API reads in pipeline order: [`syntax::parse`] → [`check::check`] →
//! [`eval::derive`] → [`mesher::mesh`] → [`export::write`].
#![warn(missing_docs)]
// Diagnostics are large (spans, labels, help) but travel only on the cold error path.
#![allow(clippy::result_large_err)]

pub mod api;
pub mod ast;
pub mod check;
pub mod diag;
pub mod driver;
pub mod eval;
pub mod export;
pub mod fmt;
pub mod fs;
pub mod geom;
pub mod lang;
pub mod lots;
pub mod lsp;
pub mod mesher;
pub mod progress;
pub mod render;
pub mod scene;
pub mod serve;
pub mod span;
pub mod syntax;
pub mod testing;
pub mod threads;
