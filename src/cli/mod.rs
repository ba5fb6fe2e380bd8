//! The subcommands of the `fnt` command line, one module each, called by `main.rs` once it
//! has parsed the arguments. Each module holds its subcommand's flags and what it does with
//! them; what several share is in [`output`] (writing to stdout and stderr, reporting
//! diagnostics) and [`run`] (the flags of a derive, the derive itself, lots, reports).
//!
//! This is the binary's code: it reaches the library only through its public API (`fnt::…`).

#[macro_use]
pub mod output;
pub mod build;
pub mod check;
pub mod fmt;
pub mod lsp;
pub mod params;
pub mod run;
pub mod serve;
pub mod test;
pub mod tree;
pub mod watch;
