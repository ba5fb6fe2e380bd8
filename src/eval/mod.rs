//! The interpreter: a checked program is compiled into a [`Ruleset`]
//! ([`compile`]), attribute values are fixed (`params`), and [`derive()`] expands
//! the rules into a [`ShapeTree`]. Semantics follow CityEngine's CGA where the
//! language brief is silent; `docs/language.md` writes every choice down.

pub mod budget;
pub(crate) mod charge;
pub(crate) mod compile;
pub mod exec;
pub(crate) mod expr;
mod interp;
pub(crate) mod ir;
pub(crate) mod layout;
pub(crate) mod occlusion;
pub(crate) mod ops;
pub(crate) mod params;
pub(crate) mod query;
pub mod report;
pub mod reporting;
pub(crate) mod tree;
pub mod value;

pub use compile::{compile, Ruleset};
pub use exec::{derive, Budget, Derivation, DeriveOptions};
pub use ops::denormalize;
pub use params::{resolve, Overrides, Params};
pub use tree::{Geom, Node, Nodes, Scope, ShapeTree, FULL};
pub use value::Value;
