//! Comments and blank lines: what the parser throws away and the formatter must put back.
//! [`comments`] lexes them exactly as the pre-scan does (`#` and `//` to the end of the line,
//! `/* … */` without nesting, nothing inside a `"…"` string).

/// One comment of a source text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Comment {
    /// Byte offset of its first character.
    pub start: usize,
    /// Byte offset just past it (a line comment ends before the line break and a `\r`).
    pub end: usize,
    /// Nothing but whitespace stands before it on its line.
    pub own_line: bool,
    /// The text before it, back to the previous code or comment, holds an empty line.
    pub blank_before: bool,
    /// A `#` or `//` comment: whatever follows it must start a new line.
    pub line: bool,
}

impl Comment {
    /// The comment's text in `src`.
    pub fn text<'a>(&self, src: &'a str) -> &'a str {
        &src[self.start..self.end]
    }
}

/// Every comment of `src`, in order. Text that does not lex (an unterminated string or
/// block comment) ends the list; the formatter only runs on text that parsed.
pub fn comments(src: &str) -> Vec<Comment> {
    let b = src.as_bytes();
    let mut out = Vec::new();
    let mut i = if src.starts_with('\u{FEFF}') { 3 } else { 0 };
    // End of the last code token or comment, for `blank_before`.
    let mut last = i;
    let mut push = |start: usize, end: usize, line: bool, last: &mut usize| {
        let line_start = src[..start].rfind('\n').map_or(0, |n| n + 1);
        let before = &src[line_start..start];
        let own_line = before.trim_start_matches('\u{FEFF}').chars().all(char::is_whitespace);
        let blank_before = src[*last..start].matches('\n').count() >= 2;
        out.push(Comment { start, end, own_line, blank_before, line });
        *last = end;
    };
    while i < b.len() {
        match b[i] {
            b'#' => {
                let end = line_end(b, i);
                push(i, end, true, &mut last);
                i = end;
            }
            b'/' if b.get(i + 1) == Some(&b'/') => {
                let end = line_end(b, i);
                push(i, end, true, &mut last);
                i = end;
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                let Some(close) = src[i + 2..].find("*/") else { break };
                let end = i + 2 + close + 2;
                push(i, end, false, &mut last);
                i = end;
            }
            b'"' => {
                i += 1;
                loop {
                    match b.get(i) {
                        Some(b'"') => {
                            i += 1;
                            break;
                        }
                        Some(b'\\') if !matches!(b.get(i + 1), None | Some(b'\n')) => i += 2,
                        None | Some(b'\n') => return out,
                        Some(_) => i += 1,
                    }
                }
                last = i;
            }
            c if c.is_ascii_whitespace() => i += 1,
            _ => {
                i += 1;
                last = i;
            }
        }
    }
    out
}

/// The end of the line comment starting at `from`: the line break, or a `\r` before it.
fn line_end(b: &[u8], from: usize) -> usize {
    let mut end = b[from..].iter().position(|&c| c == b'\n').map_or(b.len(), |n| from + n);
    while end > from && b[end - 1] == b'\r' {
        end -= 1;
    }
    end
}

/// Whether `src[from..to]` is blank and on one line: a comment at `to` then trails the
/// code that ends at `from`.
pub fn same_line(src: &str, from: usize, to: usize) -> bool {
    // A span from another text (an AST printed without its source) is not blank.
    src.get(from..to).is_some_and(|t| t.chars().all(|c| c == ' ' || c == '\t'))
}

/// Whether `src[from..to]` holds an empty line.
pub fn blank_between(src: &str, from: usize, to: usize) -> bool {
    src.get(from..to).is_some_and(|t| t.matches('\n').count() >= 2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lexes_comments_and_skips_strings() {
        let src = "a # one\n\n// two\nb(\"#no\", \"/*no*/\") /* three\n */ c #\r\n";
        let c = comments(src);
        let texts: Vec<&str> = c.iter().map(|c| c.text(src)).collect();
        assert_eq!(texts, ["# one", "// two", "/* three\n */", "#"]);
        assert_eq!(c.iter().map(|c| c.own_line).collect::<Vec<_>>(), [false, true, false, false]);
        assert_eq!(c.iter().map(|c| c.blank_before).collect::<Vec<_>>(), [false, true, false, false]);
        assert_eq!(c.iter().map(|c| c.line).collect::<Vec<_>>(), [true, true, false, true]);
    }
}
