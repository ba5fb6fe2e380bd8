//! The framing of LSP messages on a byte stream (`Content-Length: N`, a blank line, N bytes
//! of JSON), read with limits before anything is allocated: a header line of at most
//! [`MAX_HEADER_LINE`] bytes, at most [`MAX_HEADERS`] of them, a body of at most
//! [`MAX_MESSAGE_BYTES`], and at most [`MAX_JSON_VALUES`] JSON values in it. lsp-server's
//! own reader trusts the length it is told (a `Content-Length: 99999999999` allocates
//! 93 GiB and aborts), so the server reads through this one and hands lsp-server only the
//! decoded [`Message`].

use lsp_server::Message;
use std::io::{BufRead, Read};

/// The largest message body a client may send: far above any rule file (the server's own
/// limit on a file it reads is 256 MiB; a document is sent whole, as JSON text).
pub const MAX_MESSAGE_BYTES: u64 = 64 << 20;

/// The longest header line, `\r\n` included.
pub const MAX_HEADER_LINE: u64 = 8 << 10;

/// The most header lines before the blank line.
pub const MAX_HEADERS: usize = 32;

/// The most JSON values (numbers, strings, arrays, objects...) in one message: a document
/// is one string, so real messages hold a few hundred; `[0,0,0,...]` in 64 MiB would
/// otherwise become 32 million values, 1 GiB of memory.
pub const MAX_JSON_VALUES: usize = 1 << 20;

/// Reads the next message; `Ok(None)` at the end of the stream between messages. An error
/// is a sentence for the user: the connection cannot go on after it.
pub fn read_message(r: &mut impl BufRead) -> Result<Option<Message>, String> {
    let Some(len) = read_headers(r)? else { return Ok(None) };
    if len > MAX_MESSAGE_BYTES {
        return Err(format!(
            "a message of {len} bytes (its Content-Length) is over the limit of {} MiB",
            MAX_MESSAGE_BYTES >> 20
        ));
    }
    // Bounded above: at most 64 MiB, and only read as far as the stream goes.
    let mut body = Vec::with_capacity((len as usize).min(1 << 20));
    r.by_ref().take(len).read_to_end(&mut body).map_err(|e| format!("cannot read a message: {e}"))?;
    if body.len() as u64 != len {
        return Err(format!("the stream ended {} bytes into a message of {len}", body.len()));
    }
    let values = json_values(&body);
    if values > MAX_JSON_VALUES {
        return Err(format!("a message with more than {MAX_JSON_VALUES} JSON values"));
    }
    serde_json::from_slice(&body).map_err(|e| format!("malformed message: {e}"))
}

/// The headers of a message up to the blank line: the Content-Length they give, or `None`
/// at the end of the stream before any header.
fn read_headers(r: &mut impl BufRead) -> Result<Option<u64>, String> {
    let mut len = None;
    let mut line = Vec::new();
    for n in 0..=MAX_HEADERS {
        line.clear();
        r.by_ref()
            .take(MAX_HEADER_LINE)
            .read_until(b'\n', &mut line)
            .map_err(|e| format!("cannot read a header: {e}"))?;
        if line.is_empty() {
            if n == 0 {
                return Ok(None);
            }
            return Err("the stream ended inside a message's headers".into());
        }
        let Some(text) = line.strip_suffix(b"\r\n") else {
            if line.len() as u64 >= MAX_HEADER_LINE {
                return Err(format!("a header line longer than {MAX_HEADER_LINE} bytes"));
            }
            return Err(format!("malformed header {:?}: a header line ends in \\r\\n", String::from_utf8_lossy(&line)));
        };
        if text.is_empty() {
            return len.map(Some).ok_or_else(|| "a message without a Content-Length header".to_string());
        }
        let text = std::str::from_utf8(text).map_err(|_| "a header that is not UTF-8 text".to_string())?;
        let Some((name, value)) = text.split_once(':') else {
            return Err(format!("malformed header {text:?}"));
        };
        if name.trim().eq_ignore_ascii_case("Content-Length") {
            let v = value.trim();
            let n: u64 = v.parse().map_err(|_| format!("a Content-Length that is not a byte count: {v:?}"))?;
            len = Some(n);
        }
    }
    Err(format!("more than {MAX_HEADERS} header lines"))
}

/// An upper bound on the number of JSON values in `body`: one for the text, plus one per
/// `[`, `{`, `,` and `:` outside strings (each starts or separates values).
fn json_values(body: &[u8]) -> usize {
    let (mut n, mut in_string, mut escaped) = (1usize, false, false);
    for &b in body {
        if in_string {
            match b {
                _ if escaped => escaped = false,
                b'\\' => escaped = true,
                b'"' => in_string = false,
                _ => {}
            }
        } else {
            match b {
                b'"' => in_string = true,
                b'[' | b'{' | b',' | b':' => n += 1,
                _ => {}
            }
        }
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn read(bytes: &[u8]) -> Result<Option<Message>, String> {
        read_message(&mut Cursor::new(bytes.to_vec()))
    }

    #[test]
    fn reads_a_message_and_the_end() {
        let body = r#"{"jsonrpc":"2.0","method":"initialized","params":{}}"#;
        let text = format!("Content-Length: {}\r\nContent-Type: x\r\n\r\n{body}", body.len());
        let mut c = Cursor::new(text.into_bytes());
        assert!(matches!(read_message(&mut c), Ok(Some(Message::Notification(_)))));
        assert!(matches!(read_message(&mut c), Ok(None)));
    }

    #[test]
    fn refuses_what_the_limits_do_not_allow() {
        let cases: &[(&[u8], &str)] = &[
            (b"Content-Length: 4000000000\r\n\r\n{}", "over the limit of 64 MiB"),
            (b"Content-Length: 99999999999\r\n\r\n{}", "over the limit of 64 MiB"),
            (b"Content-Length: 99999999999999999999999\r\n\r\n{}", "not a byte count"),
            (b"Content-Length: -1\r\n\r\n{}", "not a byte count"),
            (b"Content-Length: 10\r\n\r\n{}", "the stream ended 2 bytes into a message of 10"),
            (b"Content-Type: x\r\n\r\n{}", "without a Content-Length"),
            (b"Content-Length: 2\n\n{}", "ends in \\r\\n"),
            (b"Content-Length: 2\r\n", "inside a message's headers"),
            (b"Content-Length: 2\r\n\r\n{]", "malformed message"),
        ];
        for (bytes, want) in cases {
            let e = read(bytes).expect_err("refused");
            assert!(e.contains(want), "{:?}: {e}", String::from_utf8_lossy(bytes));
        }
        let long = format!("X-{}: y\r\n", "a".repeat(10_000));
        assert!(read(long.as_bytes()).unwrap_err().contains("longer than 8192"));
        let many = "X: y\r\n".repeat(40);
        assert!(read(many.as_bytes()).unwrap_err().contains("more than 32 header lines"));
        let body = format!("[{}0]", "0,".repeat(MAX_JSON_VALUES));
        let bomb = format!("Content-Length: {}\r\n\r\n{body}", body.len());
        assert!(read(bomb.as_bytes()).unwrap_err().contains("JSON values"));
    }
}
