//! The language front end: text → [`crate::ast`]. It owns the grammar
//! (`grammar/fnt.pest`), the lowering of pest pairs to AST values, syntax diagnostics, file
//! loading with `import`, and the pretty-printer. Name resolution, arity and types are the
//! checker's business ([`crate::check`]); this module only knows what is well-formed.
//!
//! In pipeline order: [`load`] (or [`load_str`]) reads a file and everything it imports,
//! calling [`parse`] on each; [`print()`] writes a module back as canonical source.
//!
//! Parsing never panics and never overflows the stack: nesting deeper than
//! [`MAX_DEPTH`] brackets, and expression trees or rule bodies nested deeper than that, are
//! refused with a `fnt::too_deep` diagnostic before anything recurses that far. Consumers
//! of the AST may therefore recurse over it.
//!
//! # Decisions the language brief leaves open
//!
//! - Whitespace and comments (`#`, `//`, `/* */`, not nesting) are insignificant, except
//!   that the `(` of a call in a sequence, and of a rule's or function's parameters, follows
//!   the name without a space: `30%: A (x)%: B` is the successor `A`, then a branch weighted
//!   `(x)`. The same goes for the `.` of `alias.Rule` in a sequence.
//! - A body may be parenthesised. The printer uses it to end a nested `case` or choice that
//!   has no `else`; without it `case a: case b: X else: Y` gives the `else` to the inner
//!   case, like C's dangling `else`.
//! - `Name() --> …` is a rule without parameters; `name() = …` or `name = …` is refused
//!   with a hint to write `const`. `Name()` as a successor has empty arguments, `Name` none.
//! - In `comp` and `offset` blocks a bare word before `:` is a selector; `(top):` is a size
//!   expression. Elsewhere every head is a size.
//! - Numbers are `3`, `0.25`, `.5`, `1e3`, `1.5E-3`; `2x`, `1e` and `1.2.3` are errors, and so
//!   is a number too large for an `f64`. Strings stay on one line and know the escapes `\"`,
//!   `\\`, `\n`, `\t`; any other escape is an error.
//! - A preset's assignments may be separated by `,` or `;`. `[ ]` may be empty. A
//!   byte-order mark at the start is ignored. Annotations stand only before `attr`, `const`,
//!   a rule or a function.

mod errors;
mod grammar;
mod load;
mod lower;
mod prescan;
mod print;
mod synth;

pub use load::{load, load_str, ModuleUnit, Program};
pub use prescan::MAX_DEPTH;
pub use print::print;
#[doc(hidden)]
pub use synth::synthetic_source;

use crate::ast;
use crate::diag::Diagnostic;
use crate::span::Span;
use grammar::{FntParser, Rule};
use pest::Parser;

/// The names that the lowering treats as operations; any other name called in a sequence
/// is a successor (a rule, or a terminal of that name). The checker and the interpreter
/// use this list too, so that there is one place to add an operation.
///
/// | group | operations |
/// |---|---|
/// | create | `rect`, `ngon`, `circle`, `i` (= `insert`) |
/// | transform | `t` (= `translate`), `s`, `r` (= `rotate`), `center` |
/// | grow | `extrude`, `taper`, `roof_pyramid`, `dome`, `revolve`, `arch` |
/// | divide (take a block) | `split`, `repeat`, `radial`, `comp`, `offset` |
/// | footprint | `subtract` |
/// | look | `color`, `material`, `uv`, `label` |
/// | misc | `print` |
///
/// In a `comp` or `offset` block a bare word before `:` is a selector (`top:`, `inside:`);
/// in any other block it is a size expression.
pub const OPERATIONS: &[&str] = &[
    "rect",
    "ngon",
    "circle",
    "i",
    "insert",
    "t",
    "translate",
    "s",
    "r",
    "rotate",
    "center",
    "extrude",
    "taper",
    "roof_pyramid",
    "dome",
    "revolve",
    "arch",
    "split",
    "repeat",
    "radial",
    "comp",
    "offset",
    "subtract",
    "color",
    "material",
    "uv",
    "label",
    "print",
];

/// Parses one file's text. `file` is its index in the [`crate::span::SourceMap`]; it goes
/// into every [`Span`]. On failure the diagnostics say why: the first syntax error (pest
/// stops there), or every problem the lowering found (a block after a successor, a function
/// without parameters, an unknown string escape, a tree nested too deeply, …).
pub fn parse(file: u32, text: &str) -> Result<ast::Module, Vec<Diagnostic>> {
    if text.len() > u32::MAX as usize {
        return Err(vec![Diagnostic::error(
            "fnt::io",
            Span::new(file, 0, 0),
            "the file is larger than 4 GiB",
        )]);
    }
    let brackets = prescan::scan(file, text).map_err(|d| vec![*d])?;
    // Deep nesting is parsed recursively; give it room (256 levels of nested expressions
    // take a few megabytes in a debug build). Shallow text, nearly all of it, stays here.
    if brackets.max_depth > SHALLOW || brackets.unbracketed > SHALLOW {
        let run = || parse_scanned(file, text, &brackets);
        let outcome = std::thread::scope(|s| {
            std::thread::Builder::new()
                .stack_size(DEEP_STACK)
                .spawn_scoped(s, run)
                .map(|h| h.join())
        });
        return match outcome {
            Ok(Ok(result)) => result,
            Ok(Err(panic)) => std::panic::resume_unwind(panic),
            Err(_) => parse_scanned(file, text, &brackets),
        };
    }
    parse_scanned(file, text, &brackets)
}

/// Nesting up to this depth is parsed on the caller's stack.
const SHALLOW: usize = 24;
/// The stack for parsing deeper text.
const DEEP_STACK: usize = 256 << 20;

fn parse_scanned(
    file: u32,
    source: &str,
    brackets: &prescan::Brackets,
) -> Result<ast::Module, Vec<Diagnostic>> {
    let text = brackets.clean.as_deref().unwrap_or(source);
    match lower::lower_items(file, text) {
        Ok(result) => result,
        // Parse the whole file again: its error knows everything that could have come next.
        Err(()) => match FntParser::parse(Rule::file, text) {
            Err(e) => Err(vec![errors::syntax_error(file, source, text, brackets, e)]),
            Ok(_) => Err(vec![Diagnostic::error(
                "fnt::parse",
                Span::new(file, 0, 0),
                "internal error: the file parses whole but not item by item",
            )]),
        },
    }
}
