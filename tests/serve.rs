//! `fnt serve`'s HTTP API, spoken to over loopback as a script or the page would: the
//! endpoints, hostile requests (each gets a 4xx and changes nothing), live reload, saves,
//! presets, and `fnt watch`. The load test is `#[ignore]`d; `docs/serve.md` gives its
//! command.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// A small rule file with every kind of annotation the panel reads.
const SMALL: &str = r#"@Group("Size") @Order(2) @Range(1, 10) @Description("width, metres")
attr width = 4.0
@Group("Size") @Order(1) @Enum(2, 3, 4)
attr count = 3
@Group("Look") @Enum("box", "cylinder")
attr kind = "box"
@Hidden
attr secret = 1

@StartRule
Lot --> s(width, 1, 1) repeat(x, 1) { Part }
Part --> case kind == "box": i("box") Block
         else: i("cylinder") Block

preset wide {
  width = 9.0
}
"#;

struct Server {
    handle: Option<fnt::serve::Handle>,
    dir: PathBuf,
    file: PathBuf,
}

impl Drop for Server {
    fn drop(&mut self) {
        self.handle.take();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

impl Server {
    fn addr(&self) -> SocketAddr {
        self.handle.as_ref().unwrap().addr()
    }
    fn get(&self, path: &str) -> Reply {
        request(self.addr(), "GET", path, &[], b"")
    }
    fn text(&self) -> String {
        std::fs::read_to_string(&self.file).unwrap()
    }
}

/// The server's event stream (`/api/events`), read a version at a time.
struct Events(std::io::Lines<BufReader<TcpStream>>);

impl Events {
    /// The version number of the next `data:` line (a new model or source).
    fn next_version(&mut self) -> u64 {
        for line in self.0.by_ref() {
            if let Some(v) = line.unwrap().strip_prefix("data: ") {
                return v.trim().parse().unwrap();
            }
        }
        panic!("the event stream ended")
    }
}

impl Server {
    /// Opens `/api/events` (a read waits up to 20 s for the next event).
    fn events(&self) -> Events {
        let mut events = TcpStream::connect(self.addr()).unwrap();
        events.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
        write!(events, "GET /api/events HTTP/1.1\r\nHost: {}\r\n\r\n", self.addr()).unwrap();
        Events(BufReader::new(events).lines())
    }
}

fn temp_dir(tag: &str) -> PathBuf {
    static N: AtomicU64 = AtomicU64::new(0);
    let d = std::env::temp_dir().join(format!(
        "fnt-serve-{tag}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn serve(tag: &str, name: &str, text: &str) -> Server {
    let dir = temp_dir(tag);
    let file = dir.join(name);
    std::fs::write(&file, text).unwrap();
    let handle = fnt::serve::spawn(&file, "127.0.0.1:0".parse().unwrap()).expect("server starts");
    Server { handle: Some(handle), dir, file }
}

fn shadirvan(tag: &str) -> Server {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("rules/shadirvan.fnt")).unwrap();
    serve(tag, "shadirvan.fnt", &text)
}

struct Reply {
    status: u16,
    headers: HashMap<String, String>,
    body: Vec<u8>,
}

impl Reply {
    fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }
    fn header(&self, name: &str) -> &str {
        self.headers.get(name).map(String::as_str).unwrap_or("")
    }
    fn error(&self) -> String {
        self.json()["error"].as_str().unwrap_or("").to_string()
    }
}

/// One HTTP/1.1 request on its own connection.
fn request(addr: SocketAddr, method: &str, path: &str, headers: &[(&str, &str)], body: &[u8]) -> Reply {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let mut head = format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n");
    for (k, v) in headers {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    head.push_str(&format!("Content-Length: {}\r\n\r\n", body.len()));
    s.write_all(head.as_bytes()).unwrap();
    // The server may answer (413) and close before a big body is all sent.
    let _ = s.write_all(body);
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw);
    parse(&raw)
}

fn parse(raw: &[u8]) -> Reply {
    let end = raw.windows(4).position(|w| w == b"\r\n\r\n").expect("a complete response head");
    let head = String::from_utf8_lossy(&raw[..end]).to_string();
    let mut lines = head.split("\r\n");
    let status = lines.next().unwrap().split(' ').nth(1).unwrap().parse().unwrap();
    let headers: HashMap<String, String> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string()))
        .collect();
    let mut body = raw[end + 4..].to_vec();
    if headers.get("transfer-encoding").is_some_and(|v| v == "chunked") {
        body = dechunk(&body);
    }
    Reply { status, headers, body }
}

fn dechunk(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    while let Some(i) = b.windows(2).position(|w| w == b"\r\n") {
        let n = usize::from_str_radix(String::from_utf8_lossy(&b[..i]).trim(), 16).unwrap_or(0);
        if n == 0 || b.len() < i + 2 + n {
            break;
        }
        out.extend_from_slice(&b[i + 2..i + 2 + n]);
        b = &b[i + 2 + n + 2..];
    }
    out
}

const WRITE: &[(&str, &str)] = &[("X-Fnt", "1")];

#[test]
fn params_follow_the_annotations() {
    let s = serve("params", "small.fnt", SMALL);
    let r = s.get("/api/params");
    assert_eq!(r.status, 200);
    let v = r.json();
    assert_eq!(v["file"], "small.fnt");
    let attrs = v["attrs"].as_array().unwrap();
    let names: Vec<&str> = attrs.iter().map(|a| a["name"].as_str().unwrap()).collect();
    // In display order: by @Order, then the rest in file order; hidden ones marked.
    assert_eq!(names, ["count", "width", "kind", "secret"]);
    assert_eq!(v["groups"], serde_json::json!(["Size", "Look"]));
    assert_eq!(attrs[1]["range"], serde_json::json!([1.0, 10.0]));
    assert_eq!(attrs[1]["order"], 2.0);
    assert_eq!(attrs[1]["description"], "width, metres");
    let values: Vec<f64> = attrs[0]["enum"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(values, [2.0, 3.0, 4.0]);
    assert_eq!(attrs[2]["group"], "Look");
    assert_eq!(attrs[3]["hidden"], true);
    assert_eq!(attrs[1]["hidden"], false);
    assert_eq!(v["presets"][0]["name"], "wide");
    assert_eq!(v["presets"][0]["set"]["width"], 9.0);
    let rules: Vec<(&str, u64)> = v["rules"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["name"].as_str().unwrap(), r["line"].as_u64().unwrap()))
        .collect();
    // A rule's lines start at its annotations: `Lot` is `@StartRule` (line 10) and `Lot -->`.
    assert_eq!(rules, [("Lot", 10), ("Part", 12)]);
    assert_eq!(v["rules"][1]["end_line"], 13);
}

#[test]
fn the_model_follows_the_parameters() {
    let s = shadirvan("model");
    let eight = s.get("/api/model.glb?column_count=8");
    let six = s.get("/api/model.glb?column_count=6&pool_shape=circle");
    for r in [&eight, &six] {
        assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
        assert_eq!(&r.body[..4], b"glTF");
        assert_eq!(r.header("content-type"), "model/gltf-binary");
    }
    let nodes = |r: &Reply| r.header("x-fnt-nodes").parse::<usize>().unwrap();
    assert!(nodes(&six) < nodes(&eight), "{} vs {}", nodes(&six), nodes(&eight));
    // The column nodes carry their rule's source line.
    let glb = gltf::Gltf::from_slice(&six.body).unwrap();
    let columns: Vec<_> = glb.nodes().filter(|n| n.name() == Some("Column")).collect();
    assert_eq!(columns.len(), 6);
    let extras = columns[0].extras().as_ref().unwrap().get();
    assert!(extras.contains("shadirvan.fnt:"), "{extras}");
    // The same query again is the same model.
    assert_eq!(s.get("/api/model.glb?column_count=6&pool_shape=circle").body, six.body);
    // A preset, and the tree.
    assert_eq!(s.get("/api/model.glb?preset=ayasofya&textures=none").status, 200);
    let tree = s.get("/api/tree?column_count=4");
    assert_eq!(tree.status, 200);
    assert!(String::from_utf8_lossy(&tree.body).contains("Column"));
}

#[test]
fn bad_parameters_are_400_and_change_nothing() {
    let s = serve("badparams", "small.fnt", SMALL);
    for (q, want) in [
        ("widht=3", "unknown attr `widht`"),
        ("width=11", "width"),
        ("width=1e400", "width"),
        ("width=NaN", "width"),
        ("width=abc", "width"),
        ("count=5", "count"),
        ("kind=sphere", "kind"),
        ("preset=nope", "unknown preset"),
        ("seed=-1", "seed"),
        ("seed=99999999999999999999999", "seed"),
        ("texture_size=3", "texture_size"),
        ("width=2&width=3", "twice"),
    ] {
        let r = s.get(&format!("/api/model.glb?{q}"));
        assert_eq!(r.status, 400, "{q}: {}", String::from_utf8_lossy(&r.body));
        assert!(r.error().contains(want), "{q}: {}", r.error());
        assert_eq!(s.get(&format!("/api/tree?{q}")).status, 400, "{q}");
    }
    let long = format!("/api/model.glb?width={}", "9".repeat(5000));
    assert_eq!(s.get(&long).status, 400);
    assert_eq!(s.text(), SMALL);
    assert_eq!(s.get("/api/model.glb?width=5").status, 200);
}

#[test]
fn paths_outside_the_page_are_404() {
    let s = serve("paths", "small.fnt", SMALL);
    std::fs::write(s.dir.join("secret.txt"), "top secret").unwrap();
    for p in [
        "/../Cargo.toml",
        "/vendor/../../../etc/passwd",
        "/%2e%2e/%2e%2e/etc/passwd",
        "/vendor/..%2f..%2fsecret.txt",
        "/secret.txt",
        "/small.fnt",
        "/api/../secret.txt",
        "//etc/passwd",
    ] {
        let r = s.get(p);
        assert_eq!(r.status, 404, "{p}");
        let body = String::from_utf8_lossy(&r.body);
        assert!(!body.contains("top secret") && !body.contains("root:"), "{p}: {body}");
    }
    let page = s.get("/");
    assert_eq!(page.status, 200);
    assert!(String::from_utf8_lossy(&page.body).contains("<canvas"));
    assert_eq!(s.get("/vendor/three.module.js").status, 200);
}

#[test]
fn saving_checks_first_and_writes_only_the_file() {
    let s = serve("save", "small.fnt", SMALL);
    let before: Vec<_> = std::fs::read_dir(&s.dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    // No X-Fnt header: refused (a cross-site form could send this).
    let r = request(s.addr(), "PUT", "/api/source", &[], SMALL.replace("4.0", "5.0").as_bytes());
    assert_eq!(r.status, 403);
    // A broken source: 422 with the diagnostic at its line; the file and model stay.
    let broken = SMALL.replace("Part --> case", "Part --> cse");
    let r = request(s.addr(), "PUT", "/api/source", WRITE, broken.as_bytes());
    assert_eq!(r.status, 422, "{}", String::from_utf8_lossy(&r.body));
    let d = &r.json()["diagnostics"][0];
    assert_eq!(d["line"], 12, "{d}");
    assert_eq!(d["severity"], "error");
    assert_eq!(s.text(), SMALL);
    assert_eq!(s.get("/api/model.glb").status, 200);
    // Not UTF-8.
    let r = request(s.addr(), "PUT", "/api/source", WRITE, &[0xff, 0xfe, 0x00]);
    assert_eq!(r.status, 400);
    // 10 MB.
    let big = vec![b'#'; 10 << 20];
    let r = request(s.addr(), "PUT", "/api/source", WRITE, &big);
    assert_eq!(r.status, 413);
    assert_eq!(s.text(), SMALL);
    // A good save.
    let wider = SMALL.replace("attr width = 4.0", "attr width = 6.0");
    let r = request(s.addr(), "PUT", "/api/source", WRITE, wider.as_bytes());
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(s.text(), wider);
    let version = r.json()["version"].as_u64().unwrap();
    assert_eq!(s.get("/api/params").json()["attrs"][1]["default"], 6.0);
    // A stale If-Match: someone else saved in between.
    let stale = (version - 1).to_string();
    let r = request(s.addr(), "PUT", "/api/source", &[("X-Fnt", "1"), ("If-Match", &stale)], SMALL.as_bytes());
    assert_eq!(r.status, 409);
    assert_eq!(s.text(), wider);
    // Nothing but the served file was created or left behind.
    let after: Vec<_> = std::fs::read_dir(&s.dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(before, after);
}

#[test]
fn a_source_past_the_budgets_is_refused_and_the_server_stays_responsive() {
    let s = serve("budget", "small.fnt", SMALL);
    // A million shapes: past the server's shape budget (the command line's allows it).
    let bomb = "@StartRule\nA --> s(1000, 1, 1) repeat(x, 0.001) { B }\n";
    let addr = s.addr();
    let t = std::thread::spawn(move || request(addr, "PUT", "/api/source", WRITE, bomb.as_bytes()));
    // Meanwhile the server answers other requests.
    let t0 = Instant::now();
    assert_eq!(s.get("/api/params").status, 200);
    assert!(t0.elapsed() < Duration::from_secs(10));
    let r = t.join().unwrap();
    assert_eq!(r.status, 422, "{}", String::from_utf8_lossy(&r.body));
    assert!(r.error().contains("does not build"), "{}", r.error());
    assert!(r.json()["diagnostics"][0]["code"].as_str().unwrap().starts_with("fnt::budget"), "{}", r.json());
    assert_eq!(s.text(), SMALL);
    assert_eq!(s.get("/api/model.glb").status, 200);
}

#[test]
fn concurrent_saves_leave_one_whole_file() {
    let s = serve("concurrent", "small.fnt", SMALL);
    let addr = s.addr();
    let texts: Vec<String> =
        (0..8).map(|i| SMALL.replace("attr width = 4.0", &format!("attr width = {}.5", i + 1))).collect();
    let threads: Vec<_> = texts
        .iter()
        .cloned()
        .map(|t| std::thread::spawn(move || request(addr, "PUT", "/api/source", WRITE, t.as_bytes())))
        .collect();
    let mut versions: Vec<u64> = threads
        .into_iter()
        .map(|t| {
            let r = t.join().unwrap();
            assert_eq!(r.status, 200);
            r.json()["version"].as_u64().unwrap()
        })
        .collect();
    versions.sort();
    versions.dedup();
    assert_eq!(versions.len(), 8, "every save is its own version");
    let on_disk = s.text();
    assert!(texts.contains(&on_disk), "the file is one of the saves, whole");
    assert_eq!(s.get("/api/source").json()["text"], on_disk.as_str());
}

#[test]
fn a_saved_preset_builds_from_the_cli() {
    let s = shadirvan("preset");
    let q = "/api/preset?name=six_round&column_count=6&pool_shape=circle&preset=fatih";
    assert_eq!(request(s.addr(), "POST", q, &[], b"").status, 403);
    let r = request(s.addr(), "POST", q, WRITE, b"");
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let text = s.text();
    assert!(text.contains("preset six_round {\n"), "{}", &text[text.len().saturating_sub(600)..]);
    let block = &text[text.find("preset six_round {").unwrap_or(0)..];
    assert!(block.contains("  column_count = 6\n") && block.contains("  pool_shape = \"circle\"\n"), "{block}");
    // fatih's own values come along.
    assert!(text.contains("  dome_shape = \"pointed_cone\"\n"));
    // Taken twice, or a bad name: refused, file unchanged.
    assert_eq!(request(s.addr(), "POST", q, WRITE, b"").status, 400);
    assert_eq!(request(s.addr(), "POST", "/api/preset?name=1x", WRITE, b"").status, 400);
    assert_eq!(request(s.addr(), "POST", "/api/preset?name=ok&column_count=5", WRITE, b"").status, 400);
    assert_eq!(s.text(), text);
    let out = s.dir.join("six.glb");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_fnt"))
        // One node per shape, so that the columns are nodes to count (instancing folds the
        // nodes of unlabelled shapes into their meshes' instances).
        .args(["build", s.file.to_str().unwrap(), "--preset", "six_round", "--instancing", "never", "-o"])
        .arg(&out)
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(gltf::Gltf::open(&out).unwrap().nodes().filter(|n| n.name() == Some("Column")).count(), 6);
    // The block alone, for pasting.
    let r = s.get("/api/preset.fnt?name=other&column_count=4");
    assert_eq!(r.status, 200);
    assert_eq!(String::from_utf8_lossy(&r.body), "preset other {\n  column_count = 4\n}\n");
}

#[test]
fn edits_on_disk_reach_the_page() {
    let s = serve("reload", "small.fnt", SMALL);
    let mut events = s.events();
    let mut next_version = || events.next_version();
    let first = next_version();
    let edited = SMALL.replace("attr width = 4.0", "attr width = 7.0");
    std::fs::write(&s.file, &edited).unwrap();
    let second = next_version();
    assert!(second > first);
    assert_eq!(s.get("/api/source").json()["text"], edited.as_str());
    assert_eq!(s.get("/api/params").json()["attrs"][1]["default"], 7.0);
    // A broken edit: the diagnostics say so, the last good rules still build.
    std::fs::write(&s.file, SMALL.replace("Part --> case", "Part --> cse")).unwrap();
    assert!(next_version() > second);
    let d = s.get("/api/diagnostics").json();
    assert_eq!(d["ok"], false);
    assert_eq!(d["diagnostics"][0]["line"], 12);
    assert_eq!(s.get("/api/model.glb").status, 200);
    assert_eq!(s.get("/api/params").json()["attrs"][1]["default"], 7.0);
}

#[test]
fn watch_rebuilds_on_save_and_survives_errors() {
    let dir = temp_dir("watch");
    let file = dir.join("small.fnt");
    let out = dir.join("small.glb");
    std::fs::write(&file, SMALL).unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_fnt"))
        .args(["watch", file.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .env("NO_COLOR", "1")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let stderr = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let wait_for = |what: &str| -> Vec<String> {
        let mut seen = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(30);
        while Instant::now() < deadline {
            if let Ok(l) = rx.recv_timeout(Duration::from_millis(200)) {
                let done = l.contains(what);
                seen.push(l);
                if done {
                    return seen;
                }
            }
        }
        panic!("no `{what}` in {seen:?}")
    };
    wait_for("waiting for changes");
    let nodes = |p: &Path| shapes_named(p, "Block");
    assert_eq!(nodes(&out), 4);
    std::fs::write(&file, SMALL.replace("attr width = 4.0", "attr width = 9.0")).unwrap();
    wait_for("wrote");
    assert_eq!(nodes(&out), 9);
    std::fs::write(&file, SMALL.replace("Part --> case", "Part --> cse")).unwrap();
    let seen = wait_for("kept as it was");
    assert!(seen.iter().any(|l| l.contains("small.fnt:12")), "{seen:?}");
    assert_eq!(nodes(&out), 9, "the last good model stays");
    std::fs::write(&file, SMALL).unwrap();
    wait_for("wrote");
    assert_eq!(nodes(&out), 4);
    assert!(child.try_wait().unwrap().is_none(), "still running");
    let _ = child.kill();
    let _ = child.wait();
    let _ = std::fs::remove_dir_all(&dir);
}

/// The load test: `cargo test --release --test integration serve::load -- --ignored --nocapture`.
/// A `fnt serve` process of the şadırvan; 50 clients for 30 s (FNT_LOAD_SECS to change),
/// each looping over a parameter change (a new model: a build, as the page asks for it,
/// without textures) and a fetch of a model already built (the cache). No request may
/// fail; the server's resident memory must stay within its budget (one build's memory cap
/// per core, plus the model cache, plus 128 MiB for the process) and must not grow in a
/// second round. Prints p50/p95/max latency of each kind and the server's RSS.
#[test]
#[ignore]
fn load_fifty_clients() {
    let dir = temp_dir("load");
    let file = dir.join("shadirvan.fnt");
    std::fs::copy(Path::new(env!("CARGO_MANIFEST_DIR")).join("rules/shadirvan.fnt"), &file).unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_fnt"))
        .args(["serve", file.to_str().unwrap(), "--port", "0"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let mut first_line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut first_line).unwrap();
    let addr: SocketAddr = first_line
        .split("http://")
        .nth(1)
        .and_then(|r| r.split('/').next())
        .and_then(|a| a.parse().ok())
        .unwrap_or_else(|| panic!("no address in {first_line:?}"));
    let secs: u64 = std::env::var("FNT_LOAD_SECS").ok().and_then(|v| v.parse().ok()).unwrap_or(30);
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(2) as u64;
    let budget_mib = cores * 256 + 256 + 128;
    // Warm: the first build of each kind of query, and the cached model.
    assert_eq!(request(addr, "GET", "/api/model.glb?textures=none", &[], b"").status, 200);
    let round = |label: &str| -> (u64, u64) {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let sampler = {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut peak = 0;
                while !stop.load(Ordering::Relaxed) {
                    peak = peak.max(crate::common::rss_mib(pid));
                    std::thread::sleep(Duration::from_millis(100));
                }
                peak
            })
        };
        let deadline = Instant::now() + Duration::from_secs(secs);
        let threads: Vec<_> = (0..50u64)
            .map(|c| {
                std::thread::spawn(move || {
                    let (mut builds, mut fetches, mut errors) = (Vec::new(), Vec::new(), Vec::new());
                    let mut i = c.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                    while Instant::now() < deadline {
                        i = i.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                        let change = format!(
                            "/api/model.glb?client=c{c}&textures=none&column_count={}&size={:.2}&pool_shape={}",
                            [4, 6, 8][(i >> 33) as usize % 3],
                            3.0 + ((i >> 20) % 2700) as f64 / 100.0,
                            ["square", "circle", "octagon"][(i >> 40) as usize % 3]
                        );
                        for (q, lat) in [(change.as_str(), &mut builds), ("/api/model.glb?textures=none", &mut fetches)]
                        {
                            let t0 = Instant::now();
                            let r = request(addr, "GET", q, &[], b"");
                            lat.push(t0.elapsed().as_secs_f64() * 1e3);
                            if r.status != 200 || &r.body[..4.min(r.body.len())] != b"glTF" {
                                errors.push(format!("{q}: {} {}", r.status, String::from_utf8_lossy(&r.body)));
                            }
                        }
                    }
                    (builds, fetches, errors)
                })
            })
            .collect();
        let (mut builds, mut fetches, mut errors) = (Vec::new(), Vec::new(), Vec::new());
        for t in threads {
            let (b, f, e) = t.join().unwrap();
            builds.extend(b);
            fetches.extend(f);
            errors.extend(e);
        }
        stop.store(true, Ordering::Relaxed);
        let peak = sampler.join().unwrap();
        let after = crate::common::rss_mib(pid);
        let stats = |lat: &mut Vec<f64>| {
            lat.sort_by(f64::total_cmp);
            let p = |q: f64| lat[((lat.len() as f64 * q) as usize).min(lat.len() - 1)];
            format!(
                "{} requests, p50 {:.0} ms, p95 {:.0} ms, max {:.0} ms",
                lat.len(),
                p(0.5),
                p(0.95),
                lat[lat.len() - 1]
            )
        };
        println!(
            "{label} ({secs} s, 50 clients): parameter changes {}; cached fetches {}; {} errors; server RSS peak {peak} MiB, {after} MiB after (budget {budget_mib} MiB)",
            stats(&mut builds),
            stats(&mut fetches),
            errors.len()
        );
        assert!(errors.is_empty(), "{} failed requests, the first: {}", errors.len(), errors[0]);
        assert!(peak <= budget_mib, "the server took {peak} MiB, over its {budget_mib} MiB budget");
        (peak, after)
    };
    let (_, first) = round("round 1");
    let (_, second) = round("round 2");
    let _ = child.kill();
    let _ = child.wait();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(second <= first + 64, "memory grew from {first} MiB to {second} MiB after a second round");
}

/// The served file replaced on disk by a link out of its folder, a FIFO or a file past the
/// size cap: the server reads none of them (it keeps the last text it read), and the next
/// ordinary edit is the next version.
#[cfg(unix)]
#[test]
fn a_served_file_swapped_for_something_hostile_is_not_read() {
    let s = serve("hostile", "small.fnt", SMALL);
    let outside = temp_dir("hostile-outside");
    let secret = outside.join("secret.fnt");
    std::fs::write(&secret, SMALL.replace("attr width = 4.0", "attr width = 3.0 # top secret")).unwrap();
    let mut events = s.events();
    let mut next_version = || events.next_version();
    let mut version = next_version();
    // What replaces the file, and how.
    type Swap<'a> = (&'a str, &'a dyn Fn(&Path));
    let swaps: [Swap; 3] = [
        ("a link out of the folder", &|f| std::os::unix::fs::symlink(&secret, f).unwrap()),
        ("a FIFO", &|f| {
            assert!(std::process::Command::new("mkfifo").arg(f).status().unwrap().success());
        }),
        ("a file past the cap", &|f| std::fs::write(f, format!("{SMALL}{}", "#".repeat(2 << 20))).unwrap()),
    ];
    for (i, (what, swap)) in swaps.iter().enumerate() {
        std::fs::remove_file(&s.file).unwrap();
        swap(&s.file);
        // Longer than the watcher's settling time: the swap is seen on its own.
        std::thread::sleep(Duration::from_millis(600));
        let text = s.get("/api/source").json()["text"].as_str().unwrap().to_string();
        assert!(!text.contains("top secret") && text.len() < 1 << 20, "{what} was read");
        assert_eq!(s.get("/api/model.glb").status, 200, "{what}");
        let edit = SMALL.replace("attr width = 4.0", &format!("attr width = {}.0", 5 + i));
        std::fs::remove_file(&s.file).unwrap();
        std::fs::write(&s.file, &edit).unwrap();
        let next = next_version();
        assert_eq!(next, version + 1, "after {what}: only the ordinary edit is a new version");
        version = next;
        assert_eq!(s.get("/api/source").json()["text"], edit.as_str());
    }
    let _ = std::fs::remove_dir_all(&outside);
}

#[cfg(unix)]
#[test]
fn serving_something_that_is_not_a_rule_file_is_an_error() {
    let dir = temp_dir("notafile");
    let fifo = dir.join("pipe.fnt");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    std::fs::write(dir.join("big.fnt"), "#".repeat(2 << 20)).unwrap();
    for (path, want) in [
        (dir.clone(), "not a regular file"),
        (fifo, "a FIFO"),
        (dir.join("big.fnt"), "larger than the read limit"),
        (dir.join("missing.fnt"), "no such file"),
    ] {
        let e = match fnt::serve::spawn(&path, "127.0.0.1:0".parse().unwrap()) {
            Ok(_) => panic!("{} was served", path.display()),
            Err(e) => e,
        };
        assert!(e.message.contains(want), "{}: {}", path.display(), e.message);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The read flags are global (so `--help` lists them under every command), but the server
/// has its own fixed policy: it refuses them instead of ignoring them.
#[test]
fn serve_refuses_read_flags_it_would_ignore() {
    let dir = std::env::temp_dir().join(format!("fnt-serve-flags-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("a.fnt");
    std::fs::write(&f, "@StartRule\nA --> rect(1, 1) X\n").unwrap();
    for flags in [&["--root", "/"][..], &["--allow-read", "/tmp"], &["--max-read-bytes", "10"]] {
        let mut args = vec!["serve", f.to_str().unwrap(), "--port", "0"];
        args.extend_from_slice(flags);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_fnt")).args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(1), "{flags:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("do not apply to fnt serve"), "{flags:?}: {err}");
    }
}

/// How many shapes of this name a model draws: a node each, or the instances of an
/// instanced node (`EXT_mesh_gpu_instancing`, which `fnt build` and `fnt watch` write).
fn shapes_named(path: &Path, name: &str) -> usize {
    let g = gltf::Gltf::open(path).unwrap();
    g.nodes()
        .filter(|n| n.name() == Some(name))
        .map(|n| match n.extension_value("EXT_mesh_gpu_instancing") {
            Some(ext) => {
                let t = ext["attributes"]["TRANSLATION"].as_u64().expect("TRANSLATION") as usize;
                g.accessors().nth(t).expect("the accessor").count()
            }
            None => 1,
        })
        .sum()
}

/// `%XX` decoding, as the page's `decodeURIComponent`.
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            out.push(u8::from_str_radix(&s[i + 1..i + 3], 16).unwrap());
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).unwrap()
}

#[test]
fn a_build_sends_its_own_warnings_with_the_model() {
    // The overflow depends on the parameter: the checker cannot see it, the build can.
    let text = "@Range(1, 4)\nattr w = 1\n\n@StartRule\nLot --> rect(4, 4) extrude(3) split(x) { w: A | w: A }\n";
    let s = serve("warnings", "warn.fnt", text);
    let warnings = |q: &str| {
        let r = s.get(&format!("/api/model.glb?{q}"));
        assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
        let v: serde_json::Value = serde_json::from_str(&percent_decode(r.header("x-fnt-warnings"))).unwrap();
        v.as_array().unwrap().clone()
    };
    assert!(warnings("w=1").is_empty());
    let w = warnings("w=3");
    assert_eq!(w.len(), 1, "{w:?}");
    assert_eq!(w[0]["code"], "fnt::split_overflow");
    assert_eq!(w[0]["severity"], "warning");
    assert_eq!(w[0]["line"], 5);
    assert!(w[0]["message"].as_str().unwrap().contains("overflow"), "{w:?}");
    // A model with no geometry says so, as `fnt build` does.
    let s = serve("empty", "empty.fnt", "@StartRule\nLot --> A\n");
    let r = s.get("/api/model.glb");
    assert_eq!(r.status, 200);
    let v: serde_json::Value = serde_json::from_str(&percent_decode(r.header("x-fnt-warnings"))).unwrap();
    assert_eq!(v[0]["code"], "fnt::empty_model", "{v}");
}

/// The raw bytes of a request, sent as they are on a connection of their own, and the
/// answer (`None` when the server closed without one).
fn send_raw(addr: SocketAddr, raw: &[u8]) -> Option<Reply> {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let _ = s.write_all(raw);
    let mut got = Vec::new();
    let _ = s.read_to_end(&mut got);
    (!got.is_empty()).then(|| parse(&got))
}

/// DNS rebinding: a page of another site whose name now points at 127.0.0.1 sends its own
/// name as the Host (and as the Origin, with the page's header, being same-origin then).
/// Every route refuses it before doing anything, and the file is not written.
#[test]
fn a_foreign_host_is_refused_on_every_route() {
    let s = serve("rebind", "small.fnt", SMALL);
    let port = s.addr().port();
    let evil = format!("attacker.example:{port}");
    let put = |host: &str| {
        let body = "@StartRule\nLot --> rect(1, 1) Pwned\n";
        format!(
            "PUT /api/source HTTP/1.1\r\nHost: {host}\r\nOrigin: http://{host}\r\nX-Fnt: 1\r\nConnection: close\r\n\
             Content-Length: {}\r\n\r\n{body}",
            body.len()
        )
    };
    let get = |path: &str, host: &str| format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n");
    let mut attempts = vec![put(&evil), put(&format!("localhost:{}", port.wrapping_add(1)))];
    for path in ["/", "/app.js", "/api/source", "/api/params", "/api/events", "/api/model.glb", "/api/tree", "/nope"] {
        attempts.push(get(path, &evil));
    }
    for host in ["localhost", "127.0.0.1", "127.0.0.1.attacker.example", "evil", ""] {
        attempts.push(get("/api/source", host));
    }
    attempts.push("GET /api/source HTTP/1.1\r\nConnection: close\r\n\r\n".to_string());
    attempts.push(format!("GET http://attacker.example:{port}/api/source HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n"));
    for raw in &attempts {
        let r = send_raw(s.addr(), raw.as_bytes()).unwrap_or_else(|| panic!("no answer to {raw:?}"));
        let body = String::from_utf8_lossy(&r.body).to_string();
        assert_eq!(r.status, 421, "{raw:?}: {body}");
        assert!(body.contains("answers only requests for host") && !body.contains("Lot -->"), "{raw:?}: {body}");
    }
    assert_eq!(s.text(), SMALL, "the file was written");
    // The names of this server, with its port, are served.
    for host in [format!("127.0.0.1:{port}"), format!("localhost:{port}"), format!("LOCALHOST:{port}")] {
        let r = send_raw(s.addr(), get("/api/source", &host).as_bytes()).unwrap();
        assert_eq!(r.status, 200, "{host}");
    }
}

/// A page of another site may send requests (without reading the answers): one that writes
/// is refused 403 by its Origin, even with the page's header and a valid Host; the page's
/// own Origin may write.
#[test]
fn a_foreign_origin_cannot_write() {
    let s = serve("origin", "small.fnt", SMALL);
    let port = s.addr().port();
    let body = SMALL.replace("attr width = 4.0", "attr width = 5.0");
    for origin in
        ["http://evil.example", &format!("http://evil.example:{port}"), "null", &format!("https://127.0.0.1:{port}")]
    {
        let r = request(s.addr(), "PUT", "/api/source", &[("X-Fnt", "1"), ("Origin", origin)], body.as_bytes());
        assert_eq!(r.status, 403, "{origin}");
        assert!(String::from_utf8_lossy(&r.body).contains("another site"), "{origin}");
        let r = request(s.addr(), "POST", "/api/preset?name=evil&width=7", &[("X-Fnt", "1"), ("Origin", origin)], b"");
        assert_eq!(r.status, 403, "{origin}");
    }
    assert_eq!(s.text(), SMALL, "the file was written");
    let own = format!("http://localhost:{port}");
    let r = request(s.addr(), "PUT", "/api/source", &[("X-Fnt", "1"), ("Origin", &own)], body.as_bytes());
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(s.text(), body);
}

/// A cross-origin `fetch` of a model cannot read the answer: it is refused before the
/// build, so it costs no CPU either.
#[test]
fn a_cross_origin_model_request_is_refused_before_building() {
    let s = serve("xmodel", "small.fnt", SMALL);
    let r = request(s.addr(), "GET", "/api/model.glb?seed=77", &[("Origin", "http://evil.example")], b"");
    assert_eq!(r.status, 403);
    assert!(r.header("x-fnt-build-ms").is_empty() && !r.body.starts_with(b"glTF"));
    let r = request(s.addr(), "GET", "/api/tree?seed=77", &[("Origin", "http://evil.example")], b"");
    assert_eq!(r.status, 403);
    // Without an Origin (a same-origin GET) it builds.
    assert_eq!(s.get("/api/model.glb?seed=77").status, 200);
}

/// An import outside the served folder is refused with the server's own advice, not the
/// command line's flags, which `fnt serve` refuses.
#[test]
fn an_import_outside_the_folder_gets_the_servers_advice() {
    let outer = temp_dir("outside-import");
    std::fs::write(outer.join("lib.fnt"), "Part --> rect(1, 1) X\n").unwrap();
    let inner = outer.join("proj");
    std::fs::create_dir_all(&inner).unwrap();
    let text = "import \"../lib.fnt\" as lib\n@StartRule\nLot --> rect(1, 1) lib.Part\n";
    std::fs::write(inner.join("a.fnt"), text).unwrap();
    let handle = fnt::serve::spawn(&inner.join("a.fnt"), "127.0.0.1:0".parse().unwrap()).expect("server starts");
    let r = request(handle.addr(), "GET", "/api/diagnostics", &[], b"");
    let diags = r.json()["diagnostics"].clone();
    let help: Vec<String> =
        diags.as_array().unwrap().iter().filter_map(|d| d["help"].as_str().map(String::from)).collect();
    assert!(help.iter().any(|h| h.contains("`fnt serve` reads only inside")), "{diags}");
    assert!(help.iter().all(|h| !h.contains("--root")), "{diags}");
    drop(handle);
    let _ = std::fs::remove_dir_all(&outer);
}

/// Reads on `s` until the server closes it; false when it is still open after 30 s.
fn closed_by_server(s: &mut TcpStream) -> bool {
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let mut buf = [0u8; 4096];
    loop {
        match s.read(&mut buf) {
            Ok(0) => return true,
            Ok(_) => continue,
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => return true,
            Err(_) => return false,
        }
    }
}

/// A client that sends half a request header, or stays connected after its answer, is
/// disconnected (the header timeout is 10 s; 30 s detects one that never comes).
#[test]
fn half_headers_and_idle_connections_are_closed() {
    let s = serve("timeouts", "small.fnt", SMALL);
    let mut half = TcpStream::connect(s.addr()).unwrap();
    write!(half, "GET /api/params HTTP/1.1\r\nHost: {}\r\nX-Slow: ", s.addr()).unwrap();
    let mut idle = TcpStream::connect(s.addr()).unwrap();
    write!(idle, "GET /api/diagnostics HTTP/1.1\r\nHost: {}\r\n\r\n", s.addr()).unwrap();
    let mut head = [0u8; 12];
    idle.read_exact(&mut head).unwrap();
    assert_eq!(&head, b"HTTP/1.1 200");
    assert!(closed_by_server(&mut half), "a half-sent header is still connected after 30 s");
    assert!(closed_by_server(&mut idle), "an idle keep-alive connection is still open after 30 s");
}

/// The first line printed by `fnt serve` names its address.
fn served_addr(child: &mut std::process::Child) -> SocketAddr {
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let url = line.split("http://").nth(1).unwrap_or_else(|| panic!("no address in {line:?}"));
    url.trim().trim_end_matches('/').split(' ').next().unwrap().trim_end_matches('/').parse().unwrap()
}

/// `fnt serve FILE` in a process of its own whose open-file limit is `nofile`.
fn serve_process(file: &Path, nofile: u32) -> (std::process::Child, SocketAddr) {
    let mut child = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -n {nofile} && exec \"$0\" serve \"$1\" --port 0"))
        .arg(env!("CARGO_BIN_EXE_fnt"))
        .arg(file)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let addr = served_addr(&mut child);
    (child, addr)
}

/// More half-header connections than the process has file descriptors (1 100 under a
/// limit of 1 024 in the report; 300 under 128 here) lock nobody out for long: past the
/// connection cap, connections are closed at once, and the held ones time out.
#[cfg(unix)]
#[test]
fn half_header_sockets_do_not_lock_other_clients_out() {
    let dir = temp_dir("slowloris");
    let file = dir.join("small.fnt");
    std::fs::write(&file, SMALL).unwrap();
    let (mut child, addr) = serve_process(&file, 128);
    let mut held = Vec::new();
    for _ in 0..300 {
        if let Ok(mut c) = TcpStream::connect_timeout(&addr, Duration::from_secs(2)) {
            let _ = write!(c, "GET /api/params HTTP/1.1\r\nHost: {addr}\r\nX-Slow: ");
            held.push(c);
        }
    }
    let start = Instant::now();
    let mut answered = None;
    while answered.is_none() && start.elapsed() < Duration::from_secs(40) {
        let try_once = || -> Option<u16> {
            let mut c = TcpStream::connect_timeout(&addr, Duration::from_secs(2)).ok()?;
            c.set_read_timeout(Some(Duration::from_secs(2))).ok()?;
            write!(c, "GET /api/params HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").ok()?;
            let mut raw = Vec::new();
            let _ = c.read_to_end(&mut raw);
            raw.windows(4).any(|w| w == b"\r\n\r\n").then(|| parse(&raw).status)
        };
        match try_once() {
            Some(200) => answered = Some(start.elapsed()),
            Some(503) | None => std::thread::sleep(Duration::from_millis(200)),
            Some(other) => panic!("status {other}"),
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    drop(held);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(answered.is_some(), "no answer within 40 s while 300 half-header connections were open");
}

/// CPU ticks (user + system) each thread of process `pid` has used so far.
#[cfg(target_os = "linux")]
fn thread_ticks(pid: u32) -> HashMap<String, u64> {
    let mut out = HashMap::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap().flatten() {
        let Ok(stat) = std::fs::read_to_string(task.path().join("stat")) else { continue };
        // The fields after the name (which is in parentheses and may hold spaces).
        let Some(rest) = stat.rsplit_once(')').map(|r| r.1) else { continue };
        let f: Vec<u64> = rest.split_whitespace().filter_map(|v| v.parse().ok()).collect();
        // utime and stime are fields 14 and 15 of the line; 11 and 12 of these (state is
        // not a number).
        if f.len() > 12 {
            out.insert(task.file_name().to_string_lossy().into_owned(), f[10] + f[11]);
        }
    }
    out
}

/// Clients that ask for a heavy model and leave after half a second, one after another:
/// each build keeps its core until it ends, so no more builds run than there are cores
/// (the documented limit), and a fresh request is answered.
#[cfg(target_os = "linux")]
#[test]
fn abandoned_builds_keep_their_core_until_they_end() {
    let dir = temp_dir("abandon");
    let file = dir.join("heavy.fnt");
    // 160 000 boxes: a few seconds per build.
    let heavy = "@Range(1, 100)\nattr n = 1\n@StartRule\n\
                 Lot --> s(n, 1, n) split(x) { ~0.25: split(z) { ~0.25: Cell }* }*\nCell --> i(\"box\") Block\n";
    std::fs::write(&file, heavy).unwrap();
    let (mut child, addr) = serve_process(&file, 1024);
    for seed in 0..8 {
        let mut c = TcpStream::connect(addr).unwrap();
        write!(c, "GET /api/model.glb?n=100&textures=none&seed={seed} HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
        std::thread::sleep(Duration::from_millis(500));
        drop(c);
    }
    let before = thread_ticks(child.id());
    std::thread::sleep(Duration::from_secs(2));
    let after = thread_ticks(child.id());
    let busy = after.iter().filter(|(t, n)| **n >= before.get(*t).copied().unwrap_or(0) + 3).count();
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(2);
    let fresh = request(addr, "GET", "/api/model.glb?n=2", &[], b"");
    let _ = child.kill();
    let _ = child.wait();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(busy <= cores, "{busy} threads were busy after every client left; one build per core is {cores}");
    assert_eq!(fresh.status, 200);
}
