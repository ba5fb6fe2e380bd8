//! `fnt lsp` under generated traffic, in process (the server's loop on a byte stream, as
//! stdin and stdout carry it): framing lies, bad JSON, odd URIs, absurd positions, edits,
//! renames, formatting and every request the server answers, from a fixed seed. No panic
//! may escape, no session may hang, every request gets its answer, and the allocator's
//! peak stays under a budget. The full campaign (10^6 messages) is `#[ignore]`d:
//! `cargo test --release --test integration lsp_fuzz:: -- --ignored`; a small one runs with the suite.

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Cursor;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The system allocator, counting the bytes live and their peak.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is passed on to the system allocator unchanged; only counters are kept.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            let now = LIVE.fetch_add(l.size(), Ordering::Relaxed) + l.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) };
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, l, new) };
        if !q.is_null() {
            LIVE.fetch_sub(l.size(), Ordering::Relaxed);
            let now = LIVE.fetch_add(new, Ordering::Relaxed) + new;
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        q
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// The most memory a session may hold at once: a 64 MiB message is refused before it is
/// read, so nothing here comes near.
const BUDGET: usize = 512 << 20;

/// A small deterministic generator (SplitMix64).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

const URIS: &[&str] = &[
    "file:///nowhere/a.fnt",
    "file:///nowhere/b.fnt",
    "http://evil/x.fnt",
    "file:",
    "file://%ff%fe/x.fnt",
    "file:///%00/x.fnt",
    "file:///proc/self/fd/0",
    "file:///dev/stdin",
    "file://relative/x.fnt",
    "untitled:Untitled-1",
    "file:///nowhere/../../etc/x.fnt",
];

const TEXTS: &[&str] = &[
    "const k = 7\n@StartRule\nA --> s(4,1,1) i(\"box\") split(x) { ~1: B(k) }*\nB(v) --> report(\"v\", v) X\n",
    "attr h = 3 # height\nLot-->extrude( h )   House\nHouse --> comp(f) { top: Roof | side: Wall }\n",
    "import \"x.fnt\" as lib\n@StartRule\nA --> extrude(lib.h) X\n",
    "import \"../../../etc/hostname\" as e\nA --> X\n",
    "f(a) = a * 2 + sin(a)\n@StartRule\nA(n) --> extrude(f(n)) split(y) { 1: B | ~1: C }\n",
    "A --> extrude(\n",
    "# comment only\n",
    "",
    "attr ş = 1 # ≈\nA --> extrude(ş)\n",
    "@StartRule\nA --> case h > 2: B else: C\nB --> X\n",
    "test \"t\" {\n  expect count(B) == 1\n}\nA --> B\n",
    "/* block\r\n comment */\r\nA --> f(a, /* c2 */ b)\r\n",
];

const METHODS: &[&str] = &[
    "textDocument/hover",
    "textDocument/definition",
    "textDocument/references",
    "textDocument/completion",
    "textDocument/documentSymbol",
    "textDocument/formatting",
    "textDocument/rename",
    "fnt/unknown",
    "initialize",
];

const NAMES: &[&str] = &["index", "count", "v", "k2", "X", "sin", "", "a b", "NIL", "é", "Z9", "h"];

/// A text mutated at a few places: bytes taken out, characters put in.
fn mutate(rng: &mut Rng, text: &str) -> String {
    let mut s: Vec<char> = text.chars().collect();
    for _ in 0..rng.below(4) {
        let at = rng.below(s.len() + 1);
        match rng.below(3) {
            0 if at < s.len() => {
                s.remove(at);
            }
            _ => s.insert(at, *rng.pick(&['(', ')', '{', '}', '|', ':', '\n', '"', '#', 'x', ' ', '\r', '.'])),
        }
    }
    s.into_iter().collect()
}

/// A position: mostly near the text, sometimes absurd.
fn position(rng: &mut Rng) -> serde_json::Value {
    let big = [u32::MAX as u64, 1 << 31, 1_000_000];
    let (l, c) = match rng.below(10) {
        0 => (*rng.pick(&big), rng.below(5) as u64),
        1 => (rng.below(5) as u64, *rng.pick(&big)),
        _ => (rng.below(6) as u64, rng.below(40) as u64),
    };
    serde_json::json!({"line": l, "character": c})
}

fn frame(out: &mut Vec<u8>, v: &serde_json::Value) {
    let body = serde_json::to_vec(v).expect("serialises");
    out.extend_from_slice(format!("Content-Length: {}\r\n\r\n", body.len()).as_bytes());
    out.extend_from_slice(&body);
}

/// One generated message (framed into `out`); whether it is a request that must get an
/// answer.
fn message(rng: &mut Rng, out: &mut Vec<u8>, id: u64, version: &mut i64) -> bool {
    let uri = *rng.pick(URIS);
    let doc = serde_json::json!({"uri": uri});
    match rng.below(12) {
        0 | 1 => {
            let t = *rng.pick(TEXTS);
            let text = mutate(rng, t);
            let td = serde_json::json!({"uri": uri, "languageId": "fnt", "version": 1, "text": text});
            frame(
                out,
                &serde_json::json!({"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {"textDocument": td}}),
            );
            false
        }
        2 | 3 => {
            *version += 1;
            let t = *rng.pick(TEXTS);
            let text = mutate(rng, t);
            let params = serde_json::json!({"textDocument": {"uri": uri, "version": *version}, "contentChanges": [{"text": text}]});
            frame(out, &serde_json::json!({"jsonrpc": "2.0", "method": "textDocument/didChange", "params": params}));
            false
        }
        4 => {
            let method =
                *rng.pick(&["textDocument/didClose", "$/cancelRequest", "workspace/unknown", "textDocument/didOpen"]);
            let params = match rng.below(3) {
                0 => serde_json::json!({"textDocument": doc}),
                1 => serde_json::json!([1, 2, {"x": null}]),
                _ => serde_json::json!(null),
            };
            frame(out, &serde_json::json!({"jsonrpc": "2.0", "method": method, "params": params}));
            false
        }
        5 => {
            // A request whose parameters are nonsense.
            let method = *rng.pick(METHODS);
            frame(
                out,
                &serde_json::json!({"jsonrpc": "2.0", "id": id, "method": method, "params": {"nonsense": [id]}}),
            );
            true
        }
        _ => {
            let method = *rng.pick(METHODS);
            let mut params = serde_json::json!({"textDocument": doc, "position": position(rng)});
            params["context"] = serde_json::json!({"includeDeclaration": rng.below(2) == 0});
            params["newName"] = serde_json::json!(*rng.pick(NAMES));
            params["options"] = serde_json::json!({"tabSize": 2, "insertSpaces": true});
            frame(out, &serde_json::json!({"jsonrpc": "2.0", "id": id, "method": method, "params": params}));
            true
        }
    }
}

/// A lie in the framing or the JSON, which ends the session with an error.
fn lie(rng: &mut Rng, out: &mut Vec<u8>) {
    let lies: &[&[u8]] = &[
        b"Content-Length: 4000000000\r\n\r\n{}",
        b"Content-Length: 99999999999\r\n\r\n{}",
        b"Content-Length: -5\r\n\r\n{}",
        b"Content-Length: 50\r\n\r\n{}",
        b"Content-Type: x\r\n\r\n{}",
        b"Content-Length: 5\r\n\r\n{]}}}",
        b"Content-Length: 4\r\n\r\n\xff\xfe\xfd\xfc",
        b"Content-Length: 2\n\n{}",
        b"Content-Length: 2\r\n",
        b"garbage\r\n\r\n",
    ];
    match rng.below(lies.len() + 2) {
        i if i < lies.len() => out.extend_from_slice(lies[i]),
        i if i == lies.len() => {
            let depth = 200 + rng.below(2000);
            let body = format!("{}{}", "[".repeat(depth), "]".repeat(depth));
            out.extend_from_slice(format!("Content-Length: {}\r\n\r\n{body}", body.len()).as_bytes());
        }
        _ => out.extend(std::iter::repeat_n(b'A', 10_000 + rng.below(20_000))),
    }
}

/// What a campaign did.
#[derive(Debug, Default)]
struct Figures {
    sessions: usize,
    messages: usize,
    requests: usize,
    lies: usize,
    slowest: Duration,
}

/// Runs sessions until `messages` messages have been sent, on a thread of its own, with a
/// watchdog: a session that does not end within a minute fails the test as a hang.
fn run(seed: u64, messages: usize) -> Figures {
    let (tx, rx) = std::sync::mpsc::channel();
    let worker = std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(move || campaign(seed, messages, &tx))
        .expect("spawns the campaign");
    loop {
        match rx.recv_timeout(Duration::from_secs(60)) {
            Ok(()) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => panic!("a session ran for a minute: a hang"),
        }
    }
    worker.join().unwrap_or_else(|e| std::panic::resume_unwind(e))
}

fn campaign(seed: u64, messages: usize, progress: &std::sync::mpsc::Sender<()>) -> Figures {
    let mut rng = Rng(seed);
    let mut f = Figures::default();
    while f.messages < messages {
        let mut input = Vec::new();
        let init = serde_json::json!({"processId": null, "rootUri": null, "capabilities": {}});
        frame(&mut input, &serde_json::json!({"jsonrpc": "2.0", "id": 0, "method": "initialize", "params": init}));
        frame(&mut input, &serde_json::json!({"jsonrpc": "2.0", "method": "initialized", "params": {}}));
        let (mut requests, mut version) = (1usize, 1i64);
        let n = 20 + rng.below(80);
        for i in 0..n {
            requests += usize::from(message(&mut rng, &mut input, i as u64 + 1, &mut version));
        }
        let lied = rng.below(4) == 0;
        if lied {
            lie(&mut rng, &mut input);
        } else if rng.below(2) == 0 {
            frame(&mut input, &serde_json::json!({"jsonrpc": "2.0", "id": n + 1, "method": "shutdown"}));
            frame(&mut input, &serde_json::json!({"jsonrpc": "2.0", "method": "exit"}));
            requests += 1;
        }
        let before = LIVE.load(Ordering::Relaxed);
        PEAK.store(before, Ordering::Relaxed);
        let mut output = Vec::new();
        let t0 = Instant::now();
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            fnt::lsp::serve_on(&mut Cursor::new(input), &mut output)
        }));
        let took = t0.elapsed();
        let peak = PEAK.load(Ordering::Relaxed).saturating_sub(before);
        let session = f.sessions;
        let result = result.unwrap_or_else(|_| panic!("session {session} (seed {seed}): the server panicked"));
        assert!(took < Duration::from_secs(20), "session {session}: {took:?}, a hang");
        assert!(peak < BUDGET, "session {session}: {} MiB at the peak", peak >> 20);
        if lied {
            assert!(result.is_err(), "session {session}: a lie in the framing was accepted");
        } else {
            assert_eq!(result, Ok(()), "session {session}");
            let answers = answers(&output);
            assert_eq!(answers, requests, "session {session}: {answers} answers to {requests} requests");
        }
        f.sessions += 1;
        f.messages += n + 2 + usize::from(lied);
        f.requests += requests;
        f.lies += usize::from(lied);
        f.slowest = f.slowest.max(took);
        let _ = progress.send(());
    }
    f
}

/// The responses among the server's messages, which must all be well framed.
fn answers(output: &[u8]) -> usize {
    let mut r = Cursor::new(output);
    let mut n = 0;
    while let Some(m) = fnt::lsp::transport::read_message(&mut r).expect("the server frames what it sends") {
        n += usize::from(matches!(m, lsp_server::Message::Response(_)));
    }
    n
}

#[test]
fn generated_traffic_gets_answers() {
    let t0 = Instant::now();
    let f = run(0x5eed_0001, 3_000);
    eprintln!("{f:?} in {:.1} s", t0.elapsed().as_secs_f64());
    assert!(f.lies > 5 && f.requests > 1_000, "{f:?}");
}

#[test]
#[ignore = "a campaign of 10^6 messages: cargo test --release --test integration lsp_fuzz:: -- --ignored"]
fn a_million_generated_messages() {
    let t0 = Instant::now();
    let f = run(0x5eed_f00d, 1_000_000);
    eprintln!("{f:?} in {:.1} s", t0.elapsed().as_secs_f64());
    assert!(f.messages >= 1_000_000);
}
