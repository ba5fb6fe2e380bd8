//! A byte scan run before pest: it finds what a recursive-descent parser handles badly or
//! reports vaguely. Nesting deeper than [`MAX_DEPTH`] brackets is refused here, so pest and
//! the lowering never recurse further than that on brackets; an unterminated string or block
//! comment gets its own message; unbalanced brackets are remembered so that a later syntax
//! error can say which bracket was left open.
//!
//! The scan lexes strings and comments exactly as the grammar does: `#` and `//` to the end
//! of the line, `/* … */` without nesting, `"…"` on one line with `\` escapes.

use crate::diag::Diagnostic;
use crate::lang::codes::Code;
use crate::span::Span;

/// The deepest bracket nesting, and the deepest expression tree, that is accepted.
pub const MAX_DEPTH: usize = 256;

/// A bracket: its byte offset and the bracket byte.
pub(crate) type Bracket = (usize, u8);

/// What the scan learnt about brackets, for the help line of a later syntax error.
#[derive(Debug, Default, Clone)]
pub(crate) struct Brackets {
    /// The first closing bracket that does not match the open one: (its offset, the byte,
    /// the offset and byte of the bracket it should have closed, if any).
    pub mismatch: Option<(usize, u8, Option<Bracket>)>,
    /// The outermost bracket still open at the end of the file (offset, byte).
    pub unclosed: Option<Bracket>,
    /// The deepest bracket nesting seen.
    pub max_depth: usize,
    /// How many `case` words and `%` signs there are: nesting that brackets do not show.
    pub unbracketed: usize,
    /// The text as pest should see it, when it differs from the source: comments and every
    /// whitespace character outside strings replaced by spaces, byte for byte, so offsets
    /// (and so spans) are unchanged. The grammar then needs no comment rule and skips only
    /// spaces, which makes parsing markedly faster.
    pub clean: Option<String>,
    /// Places where the text may be cut into pieces parsed apart (see `parallel` in
    /// mod.rs): the first line start at or after every [`SPLIT_EVERY`] bytes that is outside
    /// brackets, strings and comments and begins with a letter, `_` or `@`.
    pub splits: Vec<usize>,
}

/// How far apart the candidate cut points are.
pub(crate) const SPLIT_EVERY: usize = 128 << 10;

/// Scans `text`; an error is a diagnostic that makes parsing pointless.
pub(crate) fn scan(file: u32, text: &str) -> Result<Brackets, Box<Diagnostic>> {
    let b = text.as_bytes();
    let mut stack: Vec<(usize, u8)> = Vec::new();
    let mut out = Brackets::default();
    let mut clean: Option<Vec<u8>> = None;
    let mut blank = |from: usize, to: usize| {
        let c = clean.get_or_insert_with(|| b.to_vec());
        c[from..to].fill(b' ');
    };
    let mut i = 0;
    if text.starts_with('\u{FEFF}') {
        blank(0, 3);
        i = 3;
    }
    while i < b.len() {
        match b[i] {
            b'\n' => {
                blank(i, i + 1);
                i += 1;
                let next_split = (out.splits.len() + 1) * SPLIT_EVERY;
                if i >= next_split
                    && stack.is_empty()
                    && matches!(b.get(i), Some(c) if c.is_ascii_alphabetic() || *c == b'_' || *c == b'@')
                    && !starts_word(&b[i..], b"case")
                    && !starts_word(&b[i..], b"else")
                {
                    out.splits.push(i);
                }
            }
            b'\t' | 0x0b | 0x0c | b'\r' => {
                blank(i, i + 1);
                i += 1;
            }
            b'#' => {
                let end = line_end(b, i);
                blank(i, end);
                i = end;
            }
            b'/' if b.get(i + 1) == Some(&b'/') => {
                let end = line_end(b, i);
                blank(i, end);
                i = end;
            }
            b'/' if b.get(i + 1) == Some(&b'*') => match find(b, i + 2, b"*/") {
                Some(end) => {
                    blank(i, end + 2);
                    i = end + 2;
                }
                None => {
                    return Err(Box::new(
                        Diagnostic::error(Code::Parse, Span::new(file, i, i + 2), "unterminated block comment")
                            .with_label("this comment is never closed")
                            .with_help("close it with `*/` (block comments do not nest)"),
                    ));
                }
            },
            b'"' => {
                let start = i;
                i += 1;
                loop {
                    match b.get(i) {
                        Some(b'"') => {
                            i += 1;
                            break;
                        }
                        Some(b'\\') if !matches!(b.get(i + 1), None | Some(b'\n')) => i += 2,
                        None | Some(b'\n') | Some(b'\\') => {
                            let mut end = i.min(b.len());
                            if end > start + 1 && b[end - 1] == b'\r' {
                                end -= 1;
                            }
                            let end = floor_boundary(text, end).max(start + 1);
                            return Err(Box::new(Diagnostic::error(Code::Parse, Span::new(file, start, end), "unterminated string")
                                .with_label("this string is never closed")
                                .with_help(
                                    "end it with `\"` on the same line; a string cannot span lines (write `\\n` for a line break)",
                                )));
                        }
                        Some(_) => i += 1,
                    }
                }
            }
            open @ (b'(' | b'[' | b'{') => {
                stack.push((i, open));
                out.max_depth = out.max_depth.max(stack.len());
                if stack.len() > MAX_DEPTH {
                    return Err(Box::new(
                        Diagnostic::error(
                            Code::TooDeep,
                            Span::new(file, i, i + 1),
                            format!("nesting deeper than {MAX_DEPTH} levels"),
                        )
                        .with_label(format!("this bracket is {} levels deep", stack.len()))
                        .with_help("give parts of it a name of their own: a `const`, a function or a rule"),
                    ));
                }
                i += 1;
            }
            close @ (b')' | b']' | b'}') => {
                let want = match close {
                    b')' => b'(',
                    b']' => b'[',
                    _ => b'{',
                };
                match stack.last() {
                    Some(&(_, open)) if open == want => {
                        stack.pop();
                    }
                    top => {
                        if out.mismatch.is_none() {
                            out.mismatch = Some((i, close, top.copied()));
                        }
                        // Resynchronise on a matching bracket further down, if there is one.
                        if let Some(k) = stack.iter().rposition(|&(_, o)| o == want) {
                            stack.truncate(k);
                        }
                    }
                }
                i += 1;
            }
            b'%' => {
                out.unbracketed += 1;
                i += 1;
            }
            b'c' if b[i..].starts_with(b"case") && (i == 0 || !is_word(b[i - 1])) => {
                out.unbracketed += 1;
                i += 4;
            }
            _ => i += 1,
        }
    }
    out.unclosed = stack.first().copied();
    out.clean = clean.map(|c| String::from_utf8(c).expect("only whole comments and ASCII bytes are blanked"));
    Ok(out)
}

fn starts_word(b: &[u8], word: &[u8]) -> bool {
    b.starts_with(word) && !b.get(word.len()).is_some_and(|&c| is_word(c))
}

fn is_word(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

fn line_end(b: &[u8], from: usize) -> usize {
    b[from..].iter().position(|&c| c == b'\n').map_or(b.len(), |k| from + k)
}

fn find(b: &[u8], from: usize, pat: &[u8]) -> Option<usize> {
    if from > b.len() {
        return None;
    }
    b[from..].windows(pat.len()).position(|w| w == pat).map(|k| from + k)
}

fn floor_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brackets_in_strings_and_comments_do_not_count() {
        let s = scan(0, "A --> B(\"(\") # (\n /* [ */ C").unwrap();
        assert!(s.mismatch.is_none() && s.unclosed.is_none());
    }

    #[test]
    fn finds_unclosed_and_mismatched() {
        let s = scan(0, "A --> split(x) { 2: B ").unwrap();
        assert_eq!(s.unclosed, Some((15, b'{')));
        let s = scan(0, "A --> f(]").unwrap();
        assert_eq!(s.mismatch, Some((8, b']', Some((7, b'(')))));
    }

    #[test]
    fn refuses_deep_nesting_and_open_strings() {
        let deep = "(".repeat(MAX_DEPTH + 1);
        assert_eq!(scan(0, &deep).unwrap_err().code, Code::TooDeep);
        assert!(scan(0, &"(".repeat(MAX_DEPTH)).is_ok());
        let e = scan(0, "A --> color(\"red) B\n").unwrap_err();
        assert_eq!((e.message.as_str(), e.span.unwrap().start), ("unterminated string", 12));
        assert!(scan(0, "/* x").is_err());
        assert!(scan(0, "\"a\\").is_err());
    }
}
