//! The language front end: text → [`crate::ast`]. It owns the grammar
//! (`grammar/fnt.pest`), the lowering of pest pairs to AST values, syntax diagnostics, file
//! loading with `import`, and the pretty-printer. Name resolution, arity and types are the
//! checker's business ([`crate::check`]); this module only knows what is well-formed.
//!
//! In pipeline order: [`load`] (or [`load_str`]) reads a file and everything it imports,
//! calling [`parse`] on each; [`print()`] writes a module back as canonical source, and
//! [`format_source`] does so keeping the comments of the text it was parsed from.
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

use crate::lang::codes::Code;
mod errors;
mod grammar;
mod load;
mod lower;
mod prescan;
mod print;
mod synth;
mod trivia;

pub use load::{load, load_str, load_with, ModuleUnit, Program};
pub use prescan::MAX_DEPTH;
pub use print::{format_source, print, print_expr};
#[doc(hidden)]
pub use synth::synthetic_source;

use crate::ast;
use crate::diag::Diagnostic;
use crate::span::Span;
use grammar::{FntParser, Rule};
use pest::Parser;

/// The names that the lowering treats as operations; any other name called in a sequence
/// is a successor (a rule, or a terminal of that name). They are the names of the
/// operation table, [`crate::lang::ops::OPS`], which the checker and the compiler read too.
///
/// In a `comp` or `offset` block a bare word before `:` is a selector (`top:`, `inside:`);
/// in any other block it is a size expression.
pub const OPERATIONS: &[&str] = &crate::lang::ops::OP_NAMES;

/// The comments of `text`, in order, as the parser skips them.
pub fn comment_texts(text: &str) -> Vec<&str> {
    trivia::comments(text).iter().map(|c| c.text(text)).collect()
}

/// Parses one file's text. `file` is its index in the [`crate::span::SourceMap`]; it goes
/// into every [`Span`]. On failure the diagnostics say why: the first syntax error (pest
/// stops there), or every problem the lowering found (a block after a successor, a function
/// without parameters, an unknown string escape, a tree nested too deeply, …).
pub fn parse(file: u32, text: &str) -> Result<ast::Module, Vec<Diagnostic>> {
    if text.len() > u32::MAX as usize {
        return Err(vec![Diagnostic::error(Code::Io, Span::new(file, 0, 0), "the file is larger than 4 GiB")]);
    }
    let brackets = prescan::scan(file, text).map_err(|d| vec![*d])?;
    if let Some(result) = parse_parallel(file, text, &brackets) {
        return result;
    }
    // Deep nesting is parsed recursively; give it room (256 levels of nested expressions
    // take a few megabytes in a debug build). Shallow text, nearly all of it, stays here.
    if brackets.max_depth > SHALLOW || brackets.unbracketed > SHALLOW {
        let run = || parse_scanned(file, text, &brackets);
        let outcome = std::thread::scope(|s| {
            std::thread::Builder::new().stack_size(DEEP_STACK).spawn_scoped(s, run).map(|h| h.join())
        });
        return match outcome {
            Ok(Ok(result)) => result,
            Ok(Err(panic)) => std::panic::resume_unwind(panic),
            Err(_) => parse_scanned(file, text, &brackets),
        };
    }
    parse_scanned(file, text, &brackets)
}

/// Parses a large file in pieces on several threads, cut where a new item starts at the
/// beginning of a line. Sound because items are read greedily and none can run on into a
/// text that itself begins with an item (a sequence stops before `Name -->`, `name(…) =`,
/// `@` and keywords; an expression cannot continue with a name): so when every piece reads
/// as whole items, they are the items the whole file reads as. `None` when the file is
/// small, there is one core, or a piece does not read whole (the caller then parses the
/// file in one go, for the same result or a proper error message).
fn parse_parallel(
    file: u32,
    source: &str,
    brackets: &prescan::Brackets,
) -> Option<Result<ast::Module, Vec<Diagnostic>>> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(8);
    if threads < 2 || brackets.splits.is_empty() {
        return None;
    }
    let text = brackets.clean.as_deref().unwrap_or(source);
    // Cut points nearest to equal shares.
    let mut cuts = vec![0];
    for k in 1..threads {
        let target = k * text.len() / threads;
        let best = brackets.splits.iter().copied().min_by_key(|&c| c.abs_diff(target))?;
        if best > *cuts.last().expect("non-empty") {
            cuts.push(best);
        }
    }
    cuts.push(text.len());
    let pieces = std::thread::scope(|s| {
        let handles: Vec<_> = cuts
            .windows(2)
            .map(|w| {
                let (start, end) = (w[0], w[1]);
                std::thread::Builder::new()
                    .stack_size(DEEP_STACK)
                    .spawn_scoped(s, move || lower::lower_range(file, text, start, end))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| match h {
                Ok(h) => match h.join() {
                    Ok(r) => r,
                    Err(panic) => std::panic::resume_unwind(panic),
                },
                Err(_) => Err(()),
            })
            .collect::<Vec<_>>()
    });
    let mut items = Vec::new();
    let mut diags = Vec::new();
    for piece in pieces {
        let (i, d) = piece.ok()?;
        items.extend(i);
        diags.extend(d);
    }
    Some(if diags.is_empty() { Ok(ast::Module { items, span: Span::new(file, 0, source.len()) }) } else { Err(diags) })
}

/// Nesting up to this depth is parsed on the caller's stack.
const SHALLOW: usize = 24;
/// The stack for parsing deeper text.
const DEEP_STACK: usize = 256 << 20;

fn parse_scanned(file: u32, source: &str, brackets: &prescan::Brackets) -> Result<ast::Module, Vec<Diagnostic>> {
    let text = brackets.clean.as_deref().unwrap_or(source);
    match lower::lower_items(file, text) {
        Ok(result) => result,
        // Parse the whole file again: its error knows everything that could have come next.
        Err(()) => match FntParser::parse(Rule::file, text) {
            Err(e) => Err(vec![errors::syntax_error(file, source, text, brackets, e)]),
            Ok(_) => Err(vec![Diagnostic::error(
                Code::Parse,
                Span::new(file, 0, 0),
                "internal error: the file parses whole but not item by item",
            )]),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parallel parse gives exactly the sequential one, spans included.
    #[test]
    fn parallel_and_sequential_parses_agree() {
        let mut text = synthetic_source(1 << 20);
        // Lines that begin with a name but continue the item before them.
        text.push_str("\nTail --> A\nB C\ncase_x --> D\n");
        let brackets = prescan::scan(0, &text).unwrap();
        assert!(brackets.splits.len() >= 4);
        let seq = parse_scanned(0, &text, &brackets);
        if std::thread::available_parallelism().map_or(1, |n| n.get()) > 1 {
            let par = parse_parallel(0, &text, &brackets).expect("the parallel parse applies");
            assert_eq!(format!("{seq:?}"), format!("{par:?}"));
        }
        // A piece that does not read whole (here it begins with statements that continue
        // the rule before the cut) makes the parallel parse step aside.
        if std::thread::available_parallelism().map_or(1, |n| n.get()) == 2 {
            let target = text.len() / 2;
            let cut = brackets.splits.iter().copied().min_by_key(|c| c.abs_diff(target)).unwrap();
            let mut broken = text.clone();
            broken.insert_str(cut, "B C\n");
            let brackets = prescan::scan(0, &broken).unwrap();
            assert!(parse_parallel(0, &broken, &brackets).is_none());
            let whole = parse(0, &broken);
            assert!(whole.is_ok(), "B C continue the rule before them");
            assert_eq!(format!("{whole:?}"), format!("{:?}", parse_scanned(0, &broken, &brackets)));
        }
    }

    /// Random one-character edits of a large file: the parallel parse (whatever it decides)
    /// and the sequential one agree, errors included. Long; run with
    /// `cargo test --release --lib -- --ignored parallel_parse_under_mutation`.
    #[test]
    #[ignore]
    fn parallel_parse_under_mutation() {
        let base = synthetic_source(600 << 10);
        let mut seed = 0x1234_5678_u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 33) as usize
        };
        let chars = ['\n', ' ', '{', '}', '(', ')', '|', ':', 'a', 'C', '@', '"', '#', '-', '>', '%'];
        for _ in 0..300 {
            let mut text = base.clone();
            let mut at = next() % text.len();
            while !text.is_char_boundary(at) {
                at -= 1;
            }
            if next() % 2 == 0 {
                text.insert(at, chars[next() % chars.len()]);
            } else if at < text.len() {
                text.remove(at);
            }
            let whole = parse(0, &text);
            let seq = match prescan::scan(0, &text) {
                Ok(b) => parse_scanned(0, &text, &b),
                Err(d) => Err(vec![*d]),
            };
            assert_eq!(format!("{whole:?}"), format!("{seq:?}"), "edit at {at}");
        }
    }
}
