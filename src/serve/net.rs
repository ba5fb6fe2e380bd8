//! The server's connections and the checks every request passes before a route sees it.
//!
//! Connections: an accept loop of our own over hyper's HTTP/1 connection builder, because
//! `axum::serve` offers no timeouts. A connection must send a whole request header within
//! [`HEADER_TIMEOUT`] of being opened or of its previous answer (so an idle keep-alive
//! connection is closed after that long too); at most [`max_connections`] are open at once,
//! and one past that is answered 503 and closed at once, so half-sent headers cannot hold
//! every file descriptor of the process.
//!
//! Requests: the `Host` must name this server by a loopback name or address (or the
//! address given with `--bind`), at the port it listens on, so a page of another site whose
//! name was re-pointed at 127.0.0.1 (DNS rebinding) gets nothing (421); an `Origin` header,
//! when present, must name this server the same way (403, before any work); a body must
//! arrive whole within [`BODY_TIMEOUT`] and fit [`MAX_BODY_BYTES`] (408, 413).

use super::build::MAX_SOURCE_BYTES;
use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::Router;
use futures_util::StreamExt;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::Semaphore;

/// Longest a connection may take to send a request header, counted from its opening or
/// from the end of its previous answer (the keep-alive idle timeout as well).
pub const HEADER_TIMEOUT: Duration = Duration::from_secs(10);
/// Longest a request body may take to arrive in full once its header has.
pub const BODY_TIMEOUT: Duration = Duration::from_secs(30);
/// Largest request body (the largest source the server accepts).
pub const MAX_BODY_BYTES: usize = MAX_SOURCE_BYTES;
/// Most connections open at once, when the process may open enough files (see
/// [`max_connections`]).
pub const MAX_CONNECTIONS: usize = 256;

/// The connection cap: [`MAX_CONNECTIONS`], or half the process's open-file limit when
/// that is lower, so the cap is reached before `accept` fails for want of descriptors
/// (the other half is for the files a build reads and for the watcher).
pub fn max_connections() -> usize {
    MAX_CONNECTIONS.min(open_file_limit() / 2).max(4)
}

#[cfg(unix)]
fn open_file_limit() -> usize {
    let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit writes one rlimit into the struct it is given, which lives here.
    let ok = unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit) } == 0;
    if ok {
        usize::try_from(limit.rlim_cur).unwrap_or(usize::MAX)
    } else {
        1024
    }
}

#[cfg(not(unix))]
fn open_file_limit() -> usize {
    usize::MAX
}

/// What a connection past the cap is told before it is closed.
const TOO_MANY: &[u8] = b"HTTP/1.1 503 Service Unavailable\r\ncontent-type: text/plain; charset=utf-8\r\n\
retry-after: 1\r\nconnection: close\r\ncontent-length: 48\r\n\r\nfnt serve: too many open connections; try again\n";

/// Accepts connections on `listener` and serves `app` on each until `stop` fires.
pub async fn accept_loop(listener: tokio::net::TcpListener, app: Router, stop: tokio::sync::oneshot::Receiver<()>) {
    let slots = Arc::new(Semaphore::new(max_connections()));
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new()).header_read_timeout(HEADER_TIMEOUT).keep_alive(true);
    tokio::pin!(stop);
    loop {
        let stream = tokio::select! {
            _ = &mut stop => return,
            accepted = listener.accept() => match accepted {
                Ok((stream, _)) => stream,
                // Out of descriptors, or a connection reset before it was accepted: wait a
                // little rather than spin, then go on.
                Err(_) => {
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
        };
        let Ok(slot) = slots.clone().try_acquire_owned() else {
            // The socket's send buffer is empty, so this short answer does not block.
            let _ = stream.try_write(TOO_MANY);
            continue;
        };
        let _ = stream.set_nodelay(true);
        let conn = http.serve_connection(TokioIo::new(stream), TowerToHyperService::new(app.clone()));
        tokio::spawn(async move {
            let _slot = slot;
            let _ = conn.await;
        });
    }
}

/// The names a request may give for this server.
#[derive(Debug, Clone)]
pub struct Hosts {
    /// The port the server listens on.
    pub port: u16,
    /// The address it was bound to (`--bind`).
    pub bind: IpAddr,
}

impl Hosts {
    /// For a server listening on `addr`.
    pub fn new(addr: SocketAddr) -> Hosts {
        Hosts { port: addr.port(), bind: addr.ip() }
    }

    /// Whether `authority` (`name[:port]`, as in a `Host` header) names this server:
    /// `localhost` or an address literal that is loopback or the bound address (any
    /// address when bound to all of them: a name of the attacker's can never pass), with
    /// the served port (80 when none is given, as a browser leaves it out).
    pub fn allows(&self, authority: &str) -> bool {
        let (name, port) = match authority.strip_prefix('[') {
            Some(rest) => match rest.split_once(']') {
                Some((v6, tail)) => (v6, tail),
                None => return false,
            },
            None => match authority.rfind(':') {
                Some(i) => (&authority[..i], &authority[i..]),
                None => (authority, ""),
            },
        };
        let port = match port {
            "" => 80,
            p => match p
                .strip_prefix(':')
                .filter(|p| p.bytes().all(|b| b.is_ascii_digit()))
                .and_then(|p| p.parse::<u16>().ok())
            {
                Some(p) => p,
                None => return false,
            },
        };
        if port != self.port {
            return false;
        }
        if name.eq_ignore_ascii_case("localhost") {
            return true;
        }
        match name.parse::<IpAddr>() {
            Ok(ip) => ip.is_loopback() || ip == self.bind || self.bind.is_unspecified(),
            Err(_) => false,
        }
    }

    /// Whether an `Origin` header value is this server's own page.
    fn allows_origin(&self, origin: &str) -> bool {
        origin.strip_prefix("http://").is_some_and(|authority| !authority.contains('/') && self.allows(authority))
    }

    fn shown(&self) -> String {
        let p = self.port;
        let mut names = format!("`127.0.0.1:{p}`, `localhost:{p}` or `[::1]:{p}`");
        if self.bind.is_unspecified() {
            names.push_str(&format!(" (or any address of this machine, port {p})"));
        } else if !self.bind.is_loopback() {
            names.push_str(&format!(" (or `{}`)", SocketAddr::new(self.bind, p)));
        }
        names
    }
}

fn refuse(status: StatusCode, message: String) -> Response {
    let mut r = (status, format!("fnt serve: {message}\n")).into_response();
    r.headers_mut().insert(header::CONTENT_TYPE, HeaderValue::from_static("text/plain; charset=utf-8"));
    r.headers_mut().insert(header::CONNECTION, HeaderValue::from_static("close"));
    r
}

/// A header's value for a message: at most 80 characters of it, or a note that it is
/// not text.
fn shown_value(v: &HeaderValue) -> String {
    match v.to_str() {
        Ok(s) => format!("`{}`", s.chars().take(80).collect::<String>()),
        Err(_) => "a value that is not text".to_string(),
    }
}

/// The `Host` and `Origin` checks (see the module docs).
fn check_names(hosts: &Hosts, req: &Request) -> Result<(), Response> {
    let host = req.headers().get(header::HOST);
    let host_ok = host.and_then(|h| h.to_str().ok()).is_some_and(|h| hosts.allows(h.trim()));
    // A request line in absolute form (`GET http://name/ HTTP/1.1`) names a host too.
    let uri_ok = req.uri().authority().is_none_or(|a| hosts.allows(a.as_str()));
    if !host_ok || !uri_ok {
        let got = match (host, uri_ok) {
            (_, false) => format!("`{}`", req.uri().authority().map(|a| a.as_str()).unwrap_or("")),
            (Some(h), true) => shown_value(h),
            (None, true) => "none".to_string(),
        };
        return Err(refuse(
            StatusCode::MISDIRECTED_REQUEST,
            format!("this server answers only requests for host {} (the request named {got})", hosts.shown()),
        ));
    }
    if let Some(origin) = req.headers().get(header::ORIGIN) {
        if !origin.to_str().is_ok_and(|o| hosts.allows_origin(o.trim())) {
            return Err(refuse(
                StatusCode::FORBIDDEN,
                format!(
                    "requests from another site's page are refused (Origin {}); open the editor at http://127.0.0.1:{}/",
                    shown_value(origin),
                    hosts.port
                ),
            ));
        }
    }
    Ok(())
}

/// Whether the request says it carries a body.
fn has_body(headers: &HeaderMap) -> bool {
    headers.contains_key(header::TRANSFER_ENCODING)
        || headers
            .get(header::CONTENT_LENGTH)
            .is_some_and(|v| v.to_str().ok().and_then(|s| s.trim().parse::<u64>().ok()) != Some(0))
}

/// Reads a request's whole body within [`BODY_TIMEOUT`] and [`MAX_BODY_BYTES`].
async fn read_body(body: Body) -> Result<Vec<u8>, Response> {
    let too_large =
        || refuse(StatusCode::PAYLOAD_TOO_LARGE, format!("a request body may have at most {MAX_BODY_BYTES} bytes"));
    let read = async {
        let mut stream = body.into_data_stream();
        let mut bytes = Vec::new();
        while let Some(chunk) = stream.next().await {
            let chunk =
                chunk.map_err(|e| refuse(StatusCode::BAD_REQUEST, format!("the request body is broken: {e}")))?;
            if bytes.len() + chunk.len() > MAX_BODY_BYTES {
                return Err(too_large());
            }
            bytes.extend_from_slice(&chunk);
        }
        Ok(bytes)
    };
    match tokio::time::timeout(BODY_TIMEOUT, read).await {
        Ok(r) => r,
        Err(_) => Err(refuse(
            StatusCode::REQUEST_TIMEOUT,
            format!("the request body did not arrive within {} s", BODY_TIMEOUT.as_secs()),
        )),
    }
}

/// The layer in front of every route: names first, then the body, read in full.
pub async fn guard(State(hosts): State<Arc<Hosts>>, req: Request, next: Next) -> Response {
    if let Err(r) = check_names(&hosts, &req) {
        return r;
    }
    if !has_body(req.headers()) {
        return next.run(req).await;
    }
    let declared = req.headers().get(header::CONTENT_LENGTH).and_then(|v| v.to_str().ok()?.trim().parse::<u64>().ok());
    if declared.is_some_and(|n| n > MAX_BODY_BYTES as u64) {
        return refuse(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!("a request body may have at most {MAX_BODY_BYTES} bytes"),
        );
    }
    let (parts, body) = req.into_parts();
    match read_body(body).await {
        Ok(bytes) => next.run(Request::from_parts(parts, Body::from(bytes))).await,
        Err(r) => r,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn host_names_of_this_server_only() {
        let h = Hosts::new("127.0.0.1:8080".parse().expect("an address"));
        for ok in ["127.0.0.1:8080", "localhost:8080", "LocalHost:8080", "[::1]:8080", "127.0.0.2:8080"] {
            assert!(h.allows(ok), "{ok}");
        }
        for bad in [
            "evil.example:8080",
            "127.0.0.1:8081",
            "127.0.0.1",
            "localhost",
            "127.0.0.1.evil.example:8080",
            "[::1:8080",
            "10.0.0.1:8080",
            "",
            ":8080",
            "127.0.0.1:+8080",
            "127.0.0.1:99999",
        ] {
            assert!(!h.allows(bad), "{bad}");
        }
        let all = Hosts::new("0.0.0.0:80".parse().expect("an address"));
        assert!(all.allows("192.168.1.5") && all.allows("[fe80::1]:80") && !all.allows("my-laptop:80"));
        assert!(h.allows_origin("http://localhost:8080") && !h.allows_origin("https://localhost:8080"));
        assert!(!h.allows_origin("null") && !h.allows_origin("http://localhost:8080/x"));
    }
}
