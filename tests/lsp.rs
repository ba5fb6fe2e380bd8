//! `fnt lsp` driven over stdio as an editor drives it: initialize → didOpen → diagnostics →
//! hover → definition → references → completion → symbols → formatting → rename → change →
//! shutdown, and hostile input (text that does not parse, a 10 MB file, deep nesting,
//! positions past the end, unknown methods).

use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

struct Client {
    child: Child,
    stdin: ChildStdin,
    rx: Receiver<Value>,
    next_id: i64,
    /// Notifications that arrived while waiting for a response.
    pending: Vec<Value>,
}

const TIMEOUT: Duration = Duration::from_secs(120);

impl Client {
    fn start() -> Client {
        Client::start_in(Path::new(env!("CARGO_MANIFEST_DIR")))
    }

    /// A server whose working folder is `dir`.
    fn start_in(dir: &Path) -> Client {
        let mut child = Command::new(env!("CARGO_BIN_EXE_fnt"))
            .arg("lsp")
            .current_dir(dir)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("starts fnt lsp");
        let stdout = child.stdout.take().expect("stdout");
        let stdin = child.stdin.take().expect("stdin");
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            let mut r = BufReader::new(stdout);
            loop {
                let mut len = None;
                loop {
                    let mut line = String::new();
                    if r.read_line(&mut line).unwrap_or(0) == 0 {
                        return;
                    }
                    let line = line.trim_end();
                    if line.is_empty() {
                        break;
                    }
                    if let Some(v) = line.strip_prefix("Content-Length: ") {
                        len = v.parse::<usize>().ok();
                    }
                }
                let mut body = vec![0; len.expect("a Content-Length header")];
                if r.read_exact(&mut body).is_err() {
                    return;
                }
                let v: Value = serde_json::from_slice(&body).expect("the server sends JSON");
                if tx.send(v).is_err() {
                    return;
                }
            }
        });
        let mut c = Client { child, stdin, rx, next_id: 0, pending: Vec::new() };
        let caps = c.request("initialize", json!({"processId": null, "rootUri": null, "capabilities": {}}));
        let caps = &caps["result"]["capabilities"];
        for cap in [
            "hoverProvider",
            "definitionProvider",
            "referencesProvider",
            "completionProvider",
            "documentSymbolProvider",
            "documentFormattingProvider",
            "renameProvider",
        ] {
            assert!(!caps[cap].is_null(), "the server does not announce {cap}: {caps}");
        }
        c.notify("initialized", json!({}));
        c
    }

    fn send(&mut self, v: Value) {
        let body = serde_json::to_vec(&v).unwrap();
        write!(self.stdin, "Content-Length: {}\r\n\r\n", body.len()).unwrap();
        self.stdin.write_all(&body).unwrap();
        self.stdin.flush().unwrap();
    }

    fn notify(&mut self, method: &str, params: Value) {
        self.send(json!({"jsonrpc": "2.0", "method": method, "params": params}));
    }

    /// Sends a request and waits for its response (the whole message: `result` or `error`).
    fn request(&mut self, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        self.send(json!({"jsonrpc": "2.0", "id": id, "method": method, "params": params}));
        let deadline = Instant::now() + TIMEOUT;
        loop {
            let v = self
                .rx
                .recv_timeout(deadline.saturating_duration_since(Instant::now()))
                .unwrap_or_else(|_| panic!("no answer to {method}"));
            if v["id"] == json!(id) {
                return v;
            }
            self.pending.push(v);
        }
    }

    /// The next notification `method`.
    fn notification(&mut self, method: &str) -> Value {
        if let Some(i) = self.pending.iter().position(|v| v["method"] == method) {
            return self.pending.remove(i)["params"].take();
        }
        let deadline = Instant::now() + TIMEOUT;
        loop {
            let v = self
                .rx
                .recv_timeout(deadline.saturating_duration_since(Instant::now()))
                .unwrap_or_else(|_| panic!("no {method}"));
            if v["method"] == method {
                return v["params"].clone();
            }
            self.pending.push(v);
        }
    }

    fn open(&mut self, uri: &str, text: &str) -> Value {
        self.notify(
            "textDocument/didOpen",
            json!({"textDocument": {"uri": uri, "languageId": "fnt", "version": 1, "text": text}}),
        );
        self.notification("textDocument/publishDiagnostics")
    }

    fn change(&mut self, uri: &str, version: i64, text: &str) -> Value {
        self.notify(
            "textDocument/didChange",
            json!({"textDocument": {"uri": uri, "version": version}, "contentChanges": [{"text": text}]}),
        );
        self.notification("textDocument/publishDiagnostics")
    }

    fn at(&mut self, method: &str, uri: &str, (line, character): (usize, usize), extra: Value) -> Value {
        let mut params = json!({"textDocument": {"uri": uri}, "position": {"line": line, "character": character}});
        if let (Some(p), Some(e)) = (params.as_object_mut(), extra.as_object()) {
            p.extend(e.clone());
        }
        self.request(method, params)
    }

    fn shutdown(mut self) {
        let r = self.request("shutdown", Value::Null);
        assert!(r["error"].is_null(), "{r}");
        self.notify("exit", Value::Null);
        let status = self.child.wait().expect("the server exits");
        assert!(status.success(), "exit status {status}");
    }
}

/// The 0-based (line, column) of the `nth` occurrence of `needle` in `text`, plus `offset`
/// characters.
fn pos(text: &str, needle: &str, nth: usize, offset: usize) -> (usize, usize) {
    let at = text.match_indices(needle).nth(nth).unwrap_or_else(|| panic!("`{needle}` #{nth} not in the text")).0;
    let line = text[..at].matches('\n').count();
    let col = text[..at].rfind('\n').map_or(at, |n| at - n - 1);
    (line, col + offset)
}

fn shadirvan() -> (String, String) {
    // A fixed copy of the ruleset, so that the positions and texts this test's LSP exchange
    // asserts on do not move when rules/shadirvan.fnt is edited.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/lsp/shadirvan.fnt");
    (format!("file://{}", path.display()), std::fs::read_to_string(path).unwrap())
}

fn hover_text(v: &Value) -> String {
    v["result"]["contents"]["value"].as_str().unwrap_or_default().to_string()
}

fn labels(v: &Value) -> Vec<String> {
    let items = if v["result"].is_array() { &v["result"] } else { &v["result"]["items"] };
    items
        .as_array()
        .map(|a| a.iter().map(|i| i["label"].as_str().unwrap_or("").to_string()).collect())
        .unwrap_or_default()
}

#[test]
fn a_session_on_the_shadirvan() {
    let (uri, text) = shadirvan();
    let mut c = Client::start();
    let d = c.open(&uri, &text);
    assert_eq!(d["diagnostics"], json!([]), "the şadırvan checks clean");

    // Hover: an operation, an attr, a rule.
    let h = hover_text(&c.at("textDocument/hover", &uri, pos(&text, "Ground --> extrude", 0, 12), json!({})));
    assert!(h.contains("extrude(h)") && h.contains("a footprint becomes a mass"), "{h}");
    let h = hover_text(&c.at("textDocument/hover", &uri, pos(&text, "size / 2", 0, 1), json!({})));
    assert!(h.contains("attr size = 9") && h.contains("ground width across flats"), "{h}");
    assert!(h.contains("range: 3 … 30") && h.contains("group: Size"), "{h}");
    let h = hover_text(&c.at("textDocument/hover", &uri, pos(&text, "Basin ]", 0, 2), json!({})));
    assert!(h.contains("Basin -->") && h.contains("The gutter is the ground minus the pool"), "{h}");
    let h = hover_text(&c.at("textDocument/hover", &uri, pos(&text, "cos(bay", 0, 1), json!({})));
    assert!(h.contains("Angles in degrees"), "{h}");

    // Definition and references.
    let d = c.at("textDocument/definition", &uri, pos(&text, "Basin ]", 0, 1), json!({}));
    let (line, col) = pos(&text, "Basin -->", 0, 0);
    assert_eq!(d["result"]["uri"], json!(uri));
    assert_eq!(d["result"]["range"]["start"], json!({"line": line, "character": col}), "{d}");
    let d = c.at("textDocument/definition", &uri, pos(&text, "circum(size", 0, 2), json!({}));
    assert_eq!(d["result"]["range"]["start"]["line"], json!(pos(&text, "circum(apothem, n) =", 0, 0).0), "{d}");
    let r = c.at(
        "textDocument/references",
        &uri,
        pos(&text, "Finial -->", 0, 1),
        json!({"context": {"includeDeclaration": true}}),
    );
    let refs = r["result"].as_array().expect("references").len();
    assert_eq!(refs, text.matches("Finial").count(), "{r}");

    // Completion: anywhere, in a comp block, in dome's profile.
    let all = labels(&c.at("textDocument/completion", &uri, pos(&text, "Ground --> ", 0, 11), json!({})));
    for want in ["extrude", "split", "Fountain", "pool_shape", "circum", "NIL"] {
        assert!(all.iter().any(|l| l == want), "no {want} in {all:?}");
    }
    let mut edited = text.clone();
    edited.push_str("\nProbe --> comp(f) { top: A | \nProbe2 --> dome(1, \"\n");
    c.change(&uri, 2, &edited);
    let sel = labels(&c.at("textDocument/completion", &uri, pos(&edited, "top: A | ", 0, 9), json!({})));
    assert!(
        sel.contains(&"side".to_string())
            && sel.contains(&"bottom".to_string())
            && !sel.contains(&"extrude".to_string()),
        "{sel:?}"
    );
    let prof = labels(&c.at("textDocument/completion", &uri, pos(&edited, "dome(1, \"", 0, 9), json!({})));
    assert_eq!(prof, ["hemisphere", "pointed", "onion", "cone"]);
    c.change(&uri, 3, &text);

    // Symbols, formatting, rename.
    let s = c.request("textDocument/documentSymbol", json!({"textDocument": {"uri": uri}}));
    let syms = s["result"].as_array().expect("symbols");
    assert!(syms.iter().any(|s| s["name"] == "Fountain" && s["kind"] == 12), "{s}");
    assert!(syms.iter().any(|s| s["name"] == "size" && s["kind"] == 7), "{s}");
    assert!(syms.iter().any(|s| s["name"] == "ayasofya"), "{s}");
    let f = c.request(
        "textDocument/formatting",
        json!({"textDocument": {"uri": uri}, "options": {"tabSize": 2, "insertSpaces": true}}),
    );
    let want = fnt::fmt::format_text(&text).unwrap();
    match f["result"].as_array().expect("edits").as_slice() {
        [] => assert_eq!(want, text),
        [e] => assert_eq!(e["newText"].as_str(), Some(want.as_str())),
        more => panic!("{} edits", more.len()),
    }
    let r = c.at("textDocument/rename", &uri, pos(&text, "Finial ]", 0, 1), json!({"newName": "Alem"}));
    let edits = r["result"]["changes"][&uri].as_array().expect("edits");
    assert_eq!(edits.len(), refs);
    assert!(edits.iter().all(|e| e["newText"] == "Alem"));
    let r = c.at("textDocument/rename", &uri, pos(&text, "Finial ]", 0, 1), json!({"newName": "extrude"}));
    assert!(!r["error"].is_null(), "renaming to an operation's name is refused: {r}");

    // A keystroke that breaks a rule: the error comes back with its code and help.
    let broken = text.replacen("Ground --> extrude(plinth_h)", "Ground --> extrude(plinth_h, 2)", 1);
    let t0 = Instant::now();
    let d = c.change(&uri, 4, &broken);
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    eprintln!("keystroke → diagnostics in rules/shadirvan.fnt: {ms:.1} ms");
    let diags = d["diagnostics"].as_array().expect("diagnostics");
    let e = diags.iter().find(|d| d["severity"] == 1).unwrap_or_else(|| panic!("no error: {d}"));
    assert!(e["code"].as_str().is_some_and(|c| c.starts_with("fnt::")), "{e}");
    assert_eq!(e["range"]["start"]["line"], json!(pos(&broken, "Ground --> extrude", 0, 0).0), "{e}");
    assert_eq!(d["version"], json!(4));
    // Timing over several keystrokes, for the report (not an assertion).
    let t0 = Instant::now();
    for v in 0..10 {
        c.change(&uri, 5 + v, if v % 2 == 0 { &text } else { &broken });
    }
    eprintln!("mean keystroke → diagnostics: {:.1} ms", t0.elapsed().as_secs_f64() * 1e3 / 10.0);
    let h = c.at("textDocument/hover", &uri, pos(&text, "Ground --> extrude", 0, 12), json!({}));
    assert!(hover_text(&h).contains("extrude(h)"));
    c.shutdown();
}

#[test]
fn a_file_that_does_not_parse_still_gets_hover_and_completion() {
    let (uri, text) = shadirvan();
    let mut c = Client::start();
    // Never parsed: answers come from the words of the text.
    let broken = format!("{text}\nBroken --> extrude(\n");
    let d = c.open(&uri, &broken);
    assert!(d["diagnostics"].as_array().unwrap().iter().any(|d| d["code"] == "fnt::parse"), "{d}");
    let h = hover_text(&c.at("textDocument/hover", &uri, pos(&broken, "Broken --> extrude", 0, 12), json!({})));
    assert!(h.contains("extrude(h)"), "{h}");
    let all = labels(&c.at("textDocument/completion", &uri, pos(&broken, "Broken --> ", 0, 11), json!({})));
    for want in ["extrude", "Fountain", "Basin", "pool_shape", "circum"] {
        assert!(all.iter().any(|l| l == want), "no {want} in {all:?}");
    }
    // Parsed once, then broken: the last good tree still answers about names.
    c.change(&uri, 2, &text);
    c.change(&uri, 3, &broken);
    let h = hover_text(&c.at("textDocument/hover", &uri, pos(&broken, "size / 2", 0, 1), json!({})));
    assert!(h.contains("ground width across flats"), "{h}");
    let d = c.at("textDocument/definition", &uri, pos(&broken, "Basin ]", 0, 1), json!({}));
    assert_eq!(d["result"]["range"]["start"]["line"], json!(pos(&text, "Basin -->", 0, 0).0), "{d}");
    c.shutdown();
}

#[test]
fn hostile_input_gets_answers_not_crashes() {
    let mut c = Client::start();
    let uri = "file:///nowhere/big.fnt";
    // 10 MB.
    let big = fnt::syntax::synthetic_source(10 << 20);
    let t0 = Instant::now();
    let d = c.open(uri, &big);
    eprintln!("10 MB file: diagnostics in {:.2} s", t0.elapsed().as_secs_f64());
    assert!(d["diagnostics"].is_array());
    let h = c.at("textDocument/hover", uri, (3, 2), json!({}));
    assert!(h["error"].is_null(), "{h}");
    // Deep nesting, and a tree too deep to keep.
    let deep = format!("@StartRule\nA --> extrude({}1{})\n", "(".repeat(200), ")".repeat(200));
    let d = c.change(uri, 2, &deep);
    assert!(!d["diagnostics"].as_array().unwrap().iter().any(|d| d["severity"] == 1), "{d}");
    let h = hover_text(&c.at("textDocument/hover", uri, (1, 8), json!({})));
    assert!(h.contains("extrude(h)"), "{h}");
    let deeper = format!("A --> extrude({}1{})\n", "(".repeat(100_000), ")".repeat(100_000));
    let d = c.change(uri, 3, &deeper);
    assert!(d["diagnostics"].as_array().unwrap().iter().any(|d| d["code"] == "fnt::too_deep"), "{d}");
    let all = labels(&c.at("textDocument/completion", uri, (0, 50_000), json!({})));
    assert!(all.contains(&"extrude".to_string()));
    // Positions past the end: empty answers.
    for method in
        ["textDocument/hover", "textDocument/definition", "textDocument/completion", "textDocument/references"]
    {
        for p in [(9_999, 0), (0, 1_000_000)] {
            let extra = if method.ends_with("references") {
                json!({"context": {"includeDeclaration": true}})
            } else {
                json!({})
            };
            let r = c.at(method, uri, p, extra);
            assert!(r["error"].is_null() && r["result"].is_null(), "{method} at {p:?}: {r}");
        }
    }
    // A document never opened, an unknown method, nonsense parameters.
    let r = c.at("textDocument/hover", "file:///never/opened.fnt", (0, 0), json!({}));
    assert!(r["result"].is_null(), "{r}");
    let r = c.request("fnt/unknown", json!({}));
    assert_eq!(r["error"]["code"], json!(-32601), "{r}");
    let r = c.request("textDocument/hover", json!({"nonsense": true}));
    assert!(!r["error"].is_null(), "{r}");
    // Not UTF-16 aware clients' columns inside a multi-byte character still answer.
    let d = c.change(uri, 4, "attr ş = 1 # ≈\nA --> extrude(ş)\n");
    assert!(d["diagnostics"].is_array());
    let r = c.at("textDocument/hover", uri, (1, 15), json!({}));
    assert!(r["error"].is_null(), "{r}");
    c.shutdown();
}

/// A library imported by a rule file: references and rename reach from the file that uses
/// `lib.Arch` into the library that defines `Arch`, and from the library into every open
/// file that imports it, with each file's own (unsaved) text.
#[test]
fn references_and_rename_cross_imports() {
    let dir = std::env::temp_dir().join(format!("fnt-lsp-imports-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("lib")).unwrap();
    let lib = "attr arch_h = 2\n\nArch --> extrude(arch_h) Stone\n\nPier --> Arch\n";
    let main = "import \"lib/arches.fnt\" as lib\n\n@StartRule\nLot --> split(x) { ~1: lib.Arch | ~1: Gap | ~1: lib.Arch | ~1: lib.Pier }\n\nGap --> extrude(lib.arch_h / 2) Stone\n";
    let other = "import \"lib/arches.fnt\" as a\n\n@StartRule\nStart --> a.Arch\n";
    std::fs::write(dir.join("lib/arches.fnt"), lib).unwrap();
    std::fs::write(dir.join("main.fnt"), main).unwrap();
    std::fs::write(dir.join("other.fnt"), other).unwrap();
    let canon = std::fs::canonicalize(&dir).unwrap();
    let uri = |f: &str| format!("file://{}/{f}", canon.display());
    let (main_uri, lib_uri, other_uri) = (uri("main.fnt"), uri("lib/arches.fnt"), uri("other.fnt"));

    let mut c = Client::start();
    let d = c.open(&main_uri, main);
    assert_eq!(d["diagnostics"], json!([]), "{d}");

    // From a qualified use in main.fnt: the definition and the other use in the library,
    // and both uses in main.fnt.
    let r = c.at(
        "textDocument/references",
        &main_uri,
        pos(main, "lib.Arch", 0, 5),
        json!({"context": {"includeDeclaration": true}}),
    );
    let locs = r["result"].as_array().unwrap_or_else(|| panic!("references: {r}"));
    let count = |u: &str| locs.iter().filter(|l| l["uri"] == json!(u)).count();
    assert_eq!((count(&main_uri), count(&lib_uri)), (2, 2), "{r}");
    let def = locs.iter().find(|l| l["uri"] == json!(lib_uri) && l["range"]["start"]["line"] == 2);
    assert!(def.is_some_and(|l| l["range"]["start"]["character"] == 0), "the definition in the library: {r}");

    // An attr read through the alias.
    let r = c.at(
        "textDocument/references",
        &main_uri,
        pos(main, "lib.arch_h", 0, 5),
        json!({"context": {"includeDeclaration": false}}),
    );
    let locs = r["result"].as_array().expect("references");
    assert_eq!(locs.len(), 2, "one use in each file: {r}");

    // Rename from the library, with other.fnt open too (and edited, unsaved): every file
    // gets its edits, at the positions of its own text.
    let other_edited = format!("# unsaved edit\n{other}");
    c.open(&other_uri, &other_edited);
    c.open(&lib_uri, lib);
    let r = c.at("textDocument/rename", &lib_uri, pos(lib, "Arch -->", 0, 1), json!({"newName": "Vault"}));
    let changes = &r["result"]["changes"];
    assert_eq!(changes[&lib_uri].as_array().map(Vec::len), Some(2), "{r}");
    assert_eq!(changes[&main_uri].as_array().map(Vec::len), Some(2), "{r}");
    let o = changes[&other_uri].as_array().unwrap_or_else(|| panic!("no edit in other.fnt: {r}"));
    assert_eq!(o.len(), 1);
    assert_eq!(o[0]["range"]["start"], json!({"line": 4, "character": 12}), "the unsaved text's position: {r}");

    // Applying the edits gives files that still check clean.
    let apply = |text: &str, edits: &Value| {
        let mut out = text.to_string();
        let mut es: Vec<&Value> = edits.as_array().unwrap().iter().collect();
        es.sort_by_key(|e| {
            std::cmp::Reverse((e["range"]["start"]["line"].as_u64(), e["range"]["start"]["character"].as_u64()))
        });
        for e in es {
            let (l, ch) = (
                e["range"]["start"]["line"].as_u64().unwrap() as usize,
                e["range"]["start"]["character"].as_u64().unwrap() as usize,
            );
            let (l2, ch2) = (
                e["range"]["end"]["line"].as_u64().unwrap() as usize,
                e["range"]["end"]["character"].as_u64().unwrap() as usize,
            );
            let off = |l: usize, c: usize| out.split_inclusive('\n').take(l).map(str::len).sum::<usize>() + c;
            let (a, b) = (off(l, ch), off(l2, ch2));
            out.replace_range(a..b, e["newText"].as_str().unwrap());
        }
        out
    };
    let (lib2, main2) = (apply(lib, &changes[&lib_uri]), apply(main, &changes[&main_uri]));
    assert!(lib2.contains("Vault --> extrude") && lib2.contains("Pier --> Vault"), "{lib2}");
    assert!(main2.contains("lib.Vault | ~1: Gap | ~1: lib.Vault | ~1: lib.Pier"), "{main2}");
    std::fs::write(dir.join("lib/arches.fnt"), &lib2).unwrap();
    let d = c.change(&main_uri, 2, &main2);
    assert_eq!(d["diagnostics"], json!([]), "main.fnt checks clean after the rename: {d}");
    let d = c.change(&main_uri, 3, main);
    let unknown = d["diagnostics"].as_array().expect("diagnostics");
    assert!(unknown.iter().any(|d| d["severity"] == 1), "and the old name is gone from the library: {d}");

    // A name defined nowhere cannot be renamed.
    let r = c.at("textDocument/rename", &main_uri, pos(main, "Stone", 0, 1), json!({"newName": "Rock"}));
    assert!(!r["error"].is_null(), "{r}");
    c.shutdown();
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs `fnt lsp` on `input` (stdin closed after it); its exit code and stderr, or `None`
/// if it did not finish within `secs` seconds.
fn lsp_on(input: &[u8], secs: u64) -> Option<(Option<i32>, String)> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fnt"))
        .arg("lsp")
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts fnt lsp");
    let mut stdin = child.stdin.take().expect("stdin");
    // The server may stop reading early; a broken pipe is its answer, not a failure.
    let _ = stdin.write_all(input);
    drop(stdin);
    let deadline = Instant::now() + Duration::from_secs(secs);
    while Instant::now() < deadline {
        if let Some(status) = child.try_wait().expect("waits") {
            let mut err = String::new();
            child.stderr.take().expect("stderr").read_to_string(&mut err).expect("reads stderr");
            return Some((status.code(), err));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}

#[test]
fn a_huge_content_length_is_refused_before_it_is_allocated() {
    // Before the cap, 4 000 000 000 grew the server to 3.9 GB before failing, and
    // 99 999 999 999 aborted it (SIGABRT) or grew it without end.
    for claimed in ["4000000000", "99999999999", "18446744073709551615"] {
        let input = format!("Content-Length: {claimed}\r\n\r\n{{}}");
        let (code, err) = lsp_on(input.as_bytes(), 20).unwrap_or_else(|| panic!("{claimed}: no exit within 20 s"));
        assert_eq!(code, Some(1), "{claimed}: {err}");
        assert!(err.contains("error: fnt lsp:") && err.contains("over the limit of 64 MiB"), "{claimed}: {err}");
    }
    // A header line with no end, and no header at all.
    let (code, err) = lsp_on(&vec![b'A'; 1 << 20], 20).expect("exits");
    assert_eq!(code, Some(1));
    assert!(err.contains("longer than 8192 bytes"), "{err}");
}

/// The review's example: `k` is used inside a `split` entry, where `index` is the entry's
/// position; renaming `k` to `index` would turn 7,7,7,7 into 0,1,2,3.
#[test]
fn rename_refuses_a_name_that_a_use_would_be_captured_by() {
    let text = "const k = 7\nconst w = 2\nf(a) = a * 2\n@StartRule\nA --> s(4,1,1) i(\"box\") split(x) { ~1: B(k) }* C(w)\nB(v) --> report(\"v\", v) X\nC(h) --> extrude(w + h + f(1)) X\nD --> X\n";
    let uri = "file:///nowhere/r2.fnt";
    let mut c = Client::start();
    let d = c.open(uri, text);
    assert!(!d["diagnostics"].as_array().expect("diagnostics").iter().any(|d| d["severity"] == 1), "{d}");
    let at_k = pos(text, "B(k)", 0, 2);
    for captured in ["index", "count"] {
        let r = c.at("textDocument/rename", uri, at_k, json!({"newName": captured}));
        let msg = r["error"]["message"].as_str().unwrap_or_else(|| panic!("k -> {captured} accepted: {r}"));
        assert!(msg.contains("would change what the model means") && msg.contains("block name"), "{msg}");
    }
    // `v` is a parameter of B, not of A where `k` is used: the meaning is kept.
    let r = c.at("textDocument/rename", uri, at_k, json!({"newName": "v"}));
    assert!(r["error"].is_null() && r["result"]["changes"][uri].as_array().map(Vec::len) == Some(2), "{r}");
    // A rule parameter where the const is read.
    let r = c.at("textDocument/rename", uri, pos(text, "w + h", 0, 0), json!({"newName": "h"}));
    let msg = r["error"]["message"].as_str().unwrap_or_else(|| panic!("w -> h accepted: {r}"));
    assert!(msg.contains("`h` is a parameter"), "{msg}");
    // A built-in function's name for a function; a terminal's name for a rule.
    let r = c.at("textDocument/rename", uri, pos(text, "f(a)", 0, 0), json!({"newName": "sin"}));
    assert!(r["error"]["message"].as_str().is_some_and(|m| m.contains("built-in function")), "{r}");
    let r = c.at("textDocument/rename", uri, pos(text, "D -->", 0, 0), json!({"newName": "X"}));
    assert!(r["error"]["message"].as_str().is_some_and(|m| m.contains("already used")), "{r}");
    c.shutdown();
}

/// A document whose URI is not a file path imports nothing: before, its imports were read
/// from the server's working folder.
#[test]
fn a_document_that_is_not_a_file_imports_nothing() {
    let dir = std::env::temp_dir().join(format!("fnt-lsp-cwd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("x.fnt"), "attr secret_h = 3\n").unwrap();
    let text = "import \"x.fnt\" as lib\n@StartRule\nA --> extrude(lib.secret_h) X\n";
    let mut c = Client::start_in(&dir);
    for uri in ["http://evil/x.fnt", "file:", "file://%ff%fe/x.fnt", "file://relative/x.fnt"] {
        let d = c.open(uri, text);
        let diags = d["diagnostics"].as_array().unwrap_or_else(|| panic!("{uri}: {d}"));
        assert!(
            diags
                .iter()
                .any(|d| d["code"] == "fnt::import" && d["message"].as_str().is_some_and(|m| m.contains("no folder"))),
            "{uri}: the import was resolved: {d}"
        );
    }
    c.shutdown();
    let _ = std::fs::remove_dir_all(&dir);
}
