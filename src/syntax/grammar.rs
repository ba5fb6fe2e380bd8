//! The pest parser generated from `grammar/fnt.pest`. Nothing outside `syntax` sees its
//! `Rule` or `Pair` types: [`super::lower`] turns pairs into [`crate::ast`] values.

use pest_derive::Parser;

/// The generated parser; `Rule` has one variant per grammar rule.
#[derive(Parser)]
#[grammar = "grammar/fnt.pest"]
pub(crate) struct FntParser;
