//! A fuzz campaign against `fnt serve`'s HTTP layer: seeded, generated requests (methods,
//! paths, query strings, `Host`, `Origin`, `X-Fnt`, `If-Match`, `Content-Length` lies and
//! bodies) driven in-process through the server's router for volume, and over loopback
//! sockets for what only a connection can do (partial and slow clients, garbage, pipelining).
//!
//! Every request must be answered within a bound, never with a 5xx other than 503, the
//! guards must hold for every one (a foreign Host is 421, a foreign Origin 403), no request
//! may panic, and the process's memory must level off. The full campaign (10^6 requests in
//! process, 20 000 over sockets) is `#[ignore]`d:
//! `cargo test --release --test integration serve_fuzz:: -- --ignored --nocapture`; a small one runs with
//! the suite. `docs/security.md` ("Fuzzing") gives its figures.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::body::Body;
use axum::http::Request;
use tower::ServiceExt;

/// The served file: every kind of attr the panel reads, and a preset.
const RULES: &str = r#"@Range(1, 10)
attr width = 4.0
@Enum(2, 3, 4)
attr count = 3
@Enum("box", "cylinder")
attr kind = "box"

@StartRule
Lot --> s(width, 1, 1) split(x) { ~1: Part }*
Part --> case kind == "box": i("box") Block
         else: i("cylinder") Block

preset wide {
  width = 9.0
}
"#;

/// The address the in-process router answers for.
const SERVED: &str = "127.0.0.1:8123";

/// splitmix64: a small seeded generator, the same sequence on every machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn pick<'a>(&mut self, items: &[&'a str]) -> &'a str {
        items[self.below(items.len())]
    }
    fn chance(&mut self, percent: usize) -> bool {
        self.below(100) < percent
    }
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

/// What the guards must answer a request, whatever else it holds.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Expect {
    /// A Host that does not name the server: 421.
    ForeignHost,
    /// A named Host with a foreign Origin: 403.
    ForeignOrigin,
    /// Anything but 421 and a 5xx other than 503.
    Passes,
}

/// One generated request, as parts the in-process and socket drivers both send.
struct Case {
    method: String,
    target: String,
    headers: Vec<(String, Vec<u8>)>,
    body: Vec<u8>,
    /// The `Content-Length` the in-process request declares (the socket driver writes its
    /// own): mostly the truth, sometimes a lie, sometimes none.
    length: Option<usize>,
    expect: Expect,
}

fn query(rng: &mut Rng) -> String {
    let keys =
        ["seed", "preset", "textures", "texture_size", "width", "count", "kind", "client", "t", "name", "zz", ""];
    let values = [
        "0",
        "1",
        "7",
        "77",
        "-1",
        "1e23",
        "18446744073709551616",
        "%ZZ",
        "wide",
        "none",
        "embedded",
        "256",
        "17",
        "box",
        "cylinder",
        "3",
        "9.5",
        "NaN",
        "x}\nattr evil = 1",
        "%00",
        "%E2%80%A8",
        "\"",
        "",
    ];
    let n = match rng.below(10) {
        0 => 300,
        1..=4 => 0,
        _ => 1 + rng.below(4),
    };
    let mut q: Vec<String> = (0..n).map(|_| format!("{}={}", rng.pick(&keys), rng.pick(&values))).collect();
    if rng.chance(2) {
        q.push(format!("width={}", "9".repeat(300)));
    }
    q.join("&")
}

fn target(rng: &mut Rng) -> String {
    let paths = [
        "/",
        "/index.html",
        "/app.js",
        "/style.css",
        "/api/params",
        "/api/source",
        "/api/diagnostics",
        "/api/model.glb",
        "/api/model.glb",
        "/api/tree",
        "/api/preset",
        "/api/preset.fnt",
        "/api/events",
        "/../../etc/passwd",
        "/%2e%2e/%2e%2e/etc/passwd",
        "//etc/passwd",
        "/vendor/../../x",
        "/api/",
        "/api/model.glb/x",
        "/vendor/three.module.js",
        "/%ff%fe",
        "/a%00b",
    ];
    let path = rng.pick(&paths).to_string();
    let q = query(rng);
    if q.is_empty() && rng.chance(70) {
        path
    } else {
        format!("{path}?{q}")
    }
}

/// The Host and Origin headers, and what the guards must make of them.
fn names(rng: &mut Rng, headers: &mut Vec<(String, Vec<u8>)>, served: &str, port: u16) -> Expect {
    let good = [served.to_string(), format!("localhost:{port}"), format!("[::1]:{port}"), format!("LocalHost:{port}")];
    let bad = [
        format!("attacker.example:{port}"),
        "localhost".to_string(),
        format!("127.0.0.1:{}", port.wrapping_add(1)),
        format!("127.0.0.1.evil.example:{port}"),
        String::new(),
        format!("[::1:{port}"),
        "\u{7f}".to_string(),
    ];
    let host_ok = match rng.below(10) {
        0 => false,
        1 => {
            headers.push(("host".into(), bad[rng.below(bad.len())].clone().into_bytes()));
            false
        }
        _ => {
            headers.push(("host".into(), good[rng.below(good.len())].clone().into_bytes()));
            true
        }
    };
    let origin_ok = match rng.below(10) {
        0 => {
            let bad = ["http://evil.example", "null", "https://127.0.0.1", &format!("http://evil.example:{port}")];
            headers.push(("origin".into(), rng.pick(&bad).as_bytes().to_vec()));
            false
        }
        1 => {
            headers.push(("origin".into(), format!("http://{}", good[rng.below(good.len())]).into_bytes()));
            true
        }
        _ => true,
    };
    match (host_ok, origin_ok) {
        (false, _) => Expect::ForeignHost,
        (true, false) => Expect::ForeignOrigin,
        (true, true) => Expect::Passes,
    }
}

fn body(rng: &mut Rng) -> Vec<u8> {
    match rng.below(12) {
        0..=4 => Vec::new(),
        5 => {
            let n = 1 + rng.below(64);
            rng.bytes(n)
        }
        6 => RULES.replace("4.0", "5.0").into_bytes(),
        7 => {
            // A few bytes of the rules changed: mostly a syntax or check error.
            let mut b = RULES.as_bytes().to_vec();
            for _ in 0..1 + rng.below(4) {
                let i = rng.below(b.len());
                b[i] = rng.next() as u8;
            }
            b
        }
        8 => b"import \"/etc/passwd\" as p\n@StartRule\nA --> rect(1, 1) p.X\n".to_vec(),
        9 => vec![b'#'; (1 << 20) + 1 + rng.below(100)],
        10 => b"@StartRule\nA --> rect(1e9, 1e9) split(x) { ~0.001: B }*\n".to_vec(),
        _ => "\u{2028}\0\u{feff}".as_bytes().to_vec(),
    }
}

fn case(rng: &mut Rng, served: &str, port: u16) -> Case {
    let method =
        rng.pick(&["GET", "GET", "GET", "GET", "PUT", "POST", "HEAD", "OPTIONS", "DELETE", "PATCH"]).to_string();
    let target = target(rng);
    let mut headers = Vec::new();
    let expect = names(rng, &mut headers, served, port);
    if rng.chance(50) {
        headers.push(("x-fnt".into(), b"1".to_vec()));
    }
    if rng.chance(20) {
        let v = rng.pick(&["1", "2", "*", "\"1\"", "99999999999999999999", "x"]);
        headers.push(("if-match".into(), v.as_bytes().to_vec()));
    }
    if rng.chance(3) {
        headers.push(("x-junk".into(), rng.bytes(8).into_iter().map(|b| b'a' + b % 26).collect()));
    }
    let body = if method == "GET" && !rng.chance(5) { Vec::new() } else { body(rng) };
    let length = match rng.below(10) {
        0 => None,
        1 => Some(rng.below(3 << 20)),
        _ => Some(body.len()),
    };
    Case { method, target, headers, body, length, expect }
}

/// Whether `status` is what the guards and the server's rules allow for `expect`.
fn allowed(status: u16, expect: Expect) -> bool {
    match expect {
        Expect::ForeignHost => status == 421,
        Expect::ForeignOrigin => status == 403,
        Expect::Passes => status != 421 && (status < 500 || status == 503),
    }
}

fn temp_file() -> PathBuf {
    static N: AtomicU64 = AtomicU64::new(0);
    let dir =
        std::env::temp_dir().join(format!("fnt-fuzz-{}-{}", std::process::id(), N.fetch_add(1, Ordering::Relaxed)));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("fuzz.fnt");
    std::fs::write(&file, RULES).unwrap();
    file
}

/// Makes the resident set follow the memory in use: glibc's malloc raises its threshold for
/// serving a block with its own mapping each time such a block is freed, after which the
/// request bodies of 1-3 MiB come from its arenas and stay resident, freed or not (about
/// 360 MiB after 10^6 requests, level from the first half on). With the threshold fixed
/// they are mapped and unmapped, and growth of the resident set means memory kept.
fn exact_rss() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets a parameter of the allocator; any value is valid.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 << 10);
    }
}

/// Sends one case to the router and reads at most 4 MiB of the answer (the event stream
/// only to its first event): the status, or none for a request the HTTP types refuse to
/// make (a byte no header value may hold), which no server ever receives.
async fn one(app: axum::Router, c: Case) -> Option<u16> {
    use futures_util::StreamExt;
    let mut req = Request::builder().method(c.method.as_str()).uri(c.target.as_str());
    for (k, v) in &c.headers {
        req = req.header(k.as_str(), v.as_slice());
    }
    if let Some(n) = c.length {
        req = req.header("content-length", n);
    }
    let req = match req.body(Body::from(c.body)) {
        Ok(r) => r,
        Err(_) => return None,
    };
    let res = app.oneshot(req).await.expect("the router is infallible");
    let status = res.status().as_u16();
    let sse = res.headers().get("content-type").is_some_and(|v| v.as_bytes().starts_with(b"text/event-stream"));
    let mut stream = res.into_body().into_data_stream();
    let mut got = 0;
    while let Some(chunk) = stream.next().await {
        got += chunk.map(|b| b.len()).unwrap_or(0);
        if sse || got > 4 << 20 {
            break;
        }
    }
    Some(status)
}

/// `n` generated requests through the router, `parallel` at a time: the failures found.
fn in_process(seed: u64, n: usize, parallel: usize) -> Vec<String> {
    exact_rss();
    let file = temp_file();
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let served: SocketAddr = SERVED.parse().unwrap();
    let failures = Arc::new(std::sync::Mutex::new(Vec::new()));
    let done = Arc::new(AtomicUsize::new(0));
    let statuses = Arc::new(std::sync::Mutex::new(std::collections::BTreeMap::<u16, usize>::new()));
    let (first_rss, mut last_rss) = (std::cell::Cell::new(0), 0);
    runtime.block_on(async {
        let app = fnt::serve::app(&file, served).expect("the router builds");
        let mut rng = Rng(seed);
        let gate = Arc::new(tokio::sync::Semaphore::new(parallel));
        let mut tasks = tokio::task::JoinSet::new();
        for i in 0..n {
            let c = case(&mut rng, SERVED, served.port());
            let (what, expect) = (format!("{} {} {:?}", c.method, c.target, c.headers), c.expect);
            let permit = gate.clone().acquire_owned().await.unwrap();
            let (app, found, done, seen) = (app.clone(), failures.clone(), done.clone(), statuses.clone());
            tasks.spawn(async move {
                let _permit = permit;
                let answer = tokio::time::timeout(Duration::from_secs(60), one(app, c)).await;
                if let Ok(Some(status)) = answer {
                    *seen.lock().unwrap().entry(status).or_default() += 1;
                }
                match answer {
                    Ok(None) => {}
                    Ok(Some(status)) if allowed(status, expect) => {}
                    Ok(Some(status)) => found.lock().unwrap().push(format!("{status} for {expect:?}: {what}")),
                    Err(_) => found.lock().unwrap().push(format!("no answer within 60 s: {what}")),
                }
                done.fetch_add(1, Ordering::Relaxed);
            });
            while let Some(r) = tasks.try_join_next() {
                if let Err(e) = r {
                    failures.lock().unwrap().push(format!("a request task failed: {e}"));
                }
            }
            if i == n / 10 {
                first_rss.set(crate::common::rss_mib(std::process::id()));
            }
            if i % (n / 20).max(1) == 0 {
                eprint!(" {}", crate::common::rss_mib(std::process::id()));
            }
        }
        while let Some(r) = tasks.join_next().await {
            if let Err(e) = r {
                failures.lock().unwrap().push(format!("a request task failed: {e}"));
            }
        }
        last_rss = crate::common::rss_mib(std::process::id());
    });
    drop(runtime);
    let _ = std::fs::remove_dir_all(file.parent().unwrap());
    eprintln!("in process: statuses {:?}", statuses.lock().unwrap());
    eprintln!(
        "in process: {} requests, RSS {} MiB at 10%, {last_rss} MiB at the end",
        done.load(Ordering::Relaxed),
        first_rss.get()
    );
    let mut failures = Arc::try_unwrap(failures).unwrap().into_inner().unwrap();
    assert_eq!(done.load(Ordering::Relaxed), n);
    if last_rss > first_rss.get() + 64 {
        failures.push(format!("memory grew from {} MiB to {last_rss} MiB", first_rss.get()));
    }
    failures
}

/// The bytes of `c` as a client sends them, with the connection-level damage `rng` picks:
/// a Content-Length that lies, a header cut short, a garbage line, a pipelined second
/// request. Also whether the client then stops sending without closing (a slow client).
fn wire(rng: &mut Rng, c: &Case, holds: bool) -> (Vec<u8>, bool) {
    let mut out = format!("{} {} HTTP/1.1\r\n", c.method, c.target).into_bytes();
    for (k, v) in &c.headers {
        out.extend_from_slice(k.as_bytes());
        out.extend_from_slice(b": ");
        out.extend_from_slice(v);
        out.extend_from_slice(b"\r\n");
    }
    let lie = rng.chance(10);
    let length = if lie { c.body.len() + 1 + rng.below(1000) } else { c.body.len() };
    out.extend_from_slice(format!("content-length: {length}\r\n\r\n").as_bytes());
    out.extend_from_slice(&c.body);
    match rng.below(20) {
        0 => out.truncate(rng.below(out.len())),
        1 => {
            let n = 1 + rng.below(200);
            out = rng.bytes(n)
        }
        2 if !lie => out.extend_from_slice(b"GET /api/params HTTP/1.1\r\nhost: localhost\r\n\r\n"),
        _ => {}
    }
    (out, holds && lie && rng.chance(10))
}

/// One socket client: sends, then reads until the server closes (or `bound` passes). The
/// failure, if any.
fn socket_client(addr: SocketAddr, bytes: &[u8], hold: bool, expect: Expect, bound: Duration) -> Option<String> {
    let mut s = TcpStream::connect(addr).ok()?;
    s.set_read_timeout(Some(bound)).unwrap();
    s.set_nodelay(true).unwrap();
    let _ = s.write_all(bytes);
    if !hold {
        let _ = s.shutdown(std::net::Shutdown::Write);
    }
    let start = Instant::now();
    let mut raw = Vec::new();
    let mut buf = [0u8; 16384];
    loop {
        match s.read(&mut buf) {
            Ok(0) => break,
            Ok(n) if raw.len() < 1 << 20 => raw.extend_from_slice(&buf[..n]),
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => break,
            Err(_) => {
                return Some(format!(
                    "still open after {bound:?}: {:?}",
                    String::from_utf8_lossy(&bytes[..bytes.len().min(200)])
                ))
            }
        }
        // The event stream does not end by design: its first event is the answer.
        if raw.windows(17).any(|w| w.eq_ignore_ascii_case(b"text/event-stream"))
            && raw.windows(7).any(|w| w == b"\ndata: ")
        {
            break;
        }
        if start.elapsed() > bound {
            return Some(format!(
                "an answer that does not end: {:?}",
                String::from_utf8_lossy(&raw[..raw.len().min(300)])
            ));
        }
    }
    let status = raw.get(9..12).and_then(|s| std::str::from_utf8(s).ok()).and_then(|s| s.parse::<u16>().ok());
    match status {
        // Closed without an answer (a header cut short, garbage): fine.
        None => None,
        Some(s) if s >= 500 && s != 503 => {
            Some(format!("{s} for {:?}", String::from_utf8_lossy(&bytes[..bytes.len().min(200)])))
        }
        Some(s) if matches!(expect, Expect::ForeignHost) && s != 421 && s != 400 && s != 413 && s != 431 => {
            Some(format!("{s} for a foreign Host: {:?}", String::from_utf8_lossy(&bytes[..bytes.len().min(200)])))
        }
        Some(_) => None,
    }
}

/// `n` generated requests over loopback sockets to a real server, `parallel` clients at a
/// time, some of them slow (they stop sending without closing) when `holds`: the failures
/// found. The server must still answer afterwards.
fn over_sockets(seed: u64, n: usize, parallel: usize, holds: bool) -> Vec<String> {
    let file = temp_file();
    let handle = fnt::serve::spawn(&file, "127.0.0.1:0".parse().unwrap()).expect("server starts");
    let addr = handle.addr();
    let served = addr.to_string();
    let mut rng = Rng(seed);
    let cases: Vec<(Vec<u8>, bool, Expect)> = (0..n)
        .map(|_| {
            let c = case(&mut rng, &served, addr.port());
            let (bytes, hold) = wire(&mut rng, &c, holds);
            (bytes, hold, c.expect)
        })
        .collect();
    let next = AtomicUsize::new(0);
    let failures = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..parallel {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some((bytes, hold, expect)) = cases.get(i) else { break };
                // A held body times out after 30 s, a held header after 10 s.
                if let Some(f) = socket_client(addr, bytes, *hold, *expect, Duration::from_secs(60)) {
                    failures.lock().unwrap().push(f);
                }
            });
        }
    });
    let mut failures = failures.into_inner().unwrap();
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(s, "GET /api/params HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").unwrap();
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw);
    if !raw.starts_with(b"HTTP/1.1 200") {
        failures.push("the server does not answer after the campaign".to_string());
    }
    drop(handle);
    let _ = std::fs::remove_dir_all(file.parent().unwrap());
    failures
}

fn report(failures: Vec<String>) {
    assert!(
        failures.is_empty(),
        "{} failures, first ones:\n{}",
        failures.len(),
        failures[..failures.len().min(20)].join("\n")
    );
}

#[test]
fn fuzz_http_small() {
    report(in_process(1, 3000, 8));
    report(over_sockets(2, 500, 8, false));
}

#[test]
#[ignore = "the full campaign: minutes; run with --ignored"]
fn fuzz_http_full() {
    let t = Instant::now();
    report(in_process(0x5EED_F00D, 1_000_000, 16));
    eprintln!("in process: {:.0} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    report(over_sockets(0x5EED_50C7, 20_000, 32, true));
    eprintln!("over sockets: 20000 requests, {:.0} s", t.elapsed().as_secs_f64());
}
