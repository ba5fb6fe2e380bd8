//! The interpreter: a checked program is compiled into a [`Ruleset`]
//! ([`compile`]), attribute values are fixed ([`params`]), and [`derive`] expands
//! the rules into a [`ShapeTree`]. Semantics follow CityEngine's CGA where the
//! language brief is silent; `docs/language.md` writes every choice down.

pub mod charge;
pub mod compile;
pub mod exec;
pub mod expr;
mod interp;
pub mod ir;
pub mod layout;
pub mod ops;
pub mod params;
pub mod query;
pub mod report;
pub mod reporting;
pub mod tree;
pub mod value;

pub use compile::{compile, Ruleset};
pub use exec::{derive, Budget, Derivation, DeriveOptions};
pub use params::{resolve, Overrides, Params};
pub use tree::{Geom, Node, Scope, ShapeTree};
pub use value::Value;
