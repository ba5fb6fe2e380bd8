//! `fnt serve`: a local web server with the fountain editor page (parameter panel, 3D
//! view, rule source, diagnostics) and the HTTP API behind it; and `fnt watch`.
//!
//! This module owns the HTTP side: routes, the embedded page, limits on requests, the
//! build queue, live reload over server-sent events and the file watcher. `build` owns
//! the pipeline calls and the state of the served file; [`panel`] the parameter panel
//! (also `fnt params`'s writer); [`watch`] the terminal rebuild loop. `docs/serve.md` documents the API.
//!
//! What the server touches: it reads the served file (and the loader reads what that file
//! imports, relative to its folder); it writes only the served file, atomically, and only
//! on `PUT /api/source` or `POST /api/preset`. Mutating requests must carry an `X-Fnt`
//! header, which a cross-site page cannot send without a CORS preflight the server never
//! grants; and every request must name this server in its `Host` (and `Origin`, when it
//! has one), which a page of another site cannot do even after re-pointing its own name at
//! this machine (see [`net`], which also owns the connection limits).

use crate::lang::codes::Code;
pub(crate) mod build;
mod net;
mod page;
pub mod panel;
pub mod watch;

use crate::diag::Diagnostic;
use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Query as AxQuery, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode, Uri};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use build::{BuildError, Built, Cache, Confined, Query, Snapshot};
use serde_json::{json, Value};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::Path;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, RwLock};
use std::time::Duration;
use tokio::sync::{broadcast, Semaphore};

/// Builds waiting for a core past which new ones are refused with 503: a bound on the
/// memory a flood of requests can hold.
const MAX_QUEUED: usize = 128;

struct Shared {
    place: Confined,
    snap: RwLock<Arc<Snapshot>>,
    cache: Mutex<Cache>,
    /// One permit per core; a build holds one until it ends, whether or not its client
    /// is still there.
    builds: Arc<Semaphore>,
    queued: AtomicUsize,
    saves: tokio::sync::Mutex<()>,
    events: broadcast::Sender<u64>,
    /// The newest build request of each `client=` id: an older one still queued is
    /// dropped, so one client has one build at a time.
    clients: Mutex<HashMap<String, u64>>,
    ticket: AtomicU64,
}

type App = Arc<Shared>;

impl Shared {
    fn snapshot(&self) -> Arc<Snapshot> {
        self.snap.read().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// Takes `text` as the file's new contents: compiles it and publishes a new version
    /// (keeping the last good rule set when it does not compile).
    fn publish(&self, text: String) -> Arc<Snapshot> {
        let (compiled, diagnostics) = build::compile(&self.place, &text);
        let diagnostics = for_serve(diagnostics);
        let mut guard = self.snap.write().unwrap_or_else(|e| e.into_inner());
        let version = guard.version + 1;
        let good = match compiled {
            Some(c) => Some((version, c)),
            None => guard.good.clone(),
        };
        let snap = Arc::new(Snapshot { version, text, diagnostics, good });
        *guard = snap.clone();
        drop(guard);
        let _ = self.events.send(version);
        snap
    }

    /// Re-reads the file after a change on disk; nothing happens when the text is the same
    /// (the server's own saves come back this way).
    fn reload_from_disk(&self) {
        match self.place.read() {
            Ok(text) if text != self.snapshot().text => {
                self.publish(text);
            }
            Ok(_) => {}
            Err(e) => eprintln!("fnt serve: {}", e.message),
        }
    }
}

/// A running server (for tests and `fnt serve`): stops when dropped.
pub struct Handle {
    addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Handle {
    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
    /// Blocks until the server stops (it does not by itself).
    pub fn wait(mut self) {
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Handle {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The state of a server for `file`, its first version published.
fn shared_for(file: &Path) -> Result<App, Diagnostic> {
    let place = Confined::new(file)?;
    let text = place.read()?;
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(2);
    let (events, _) = broadcast::channel(16);
    let shared = Arc::new(Shared {
        place,
        snap: RwLock::new(Arc::new(Snapshot { version: 0, text: String::new(), diagnostics: vec![], good: None })),
        cache: Mutex::new(Cache::default()),
        builds: Arc::new(Semaphore::new(cores)),
        queued: AtomicUsize::new(0),
        saves: tokio::sync::Mutex::new(()),
        events,
        clients: Mutex::new(HashMap::new()),
        ticket: AtomicU64::new(0),
    });
    shared.publish(text);
    Ok(shared)
}

/// The routes of a server for `file` as it would answer on `served`, every check in front
/// of them, without listening or watching the file: for driving requests in-process (the
/// HTTP fuzz test). Its requests must be driven inside a Tokio runtime, which then runs the
/// builds on its blocking threads.
pub fn app(file: &Path, served: SocketAddr) -> Result<Router, Diagnostic> {
    Ok(router(shared_for(file)?, net::Hosts::new(served)))
}

/// Starts serving `file` on `addr` (port 0: any free port) on a thread of its own, with the
/// file watcher running. Errors: the file cannot be read, the address cannot be bound.
pub fn spawn(file: &Path, addr: SocketAddr) -> Result<Handle, Diagnostic> {
    let shared = shared_for(file)?;
    let listener = std::net::TcpListener::bind(addr)
        .map_err(|e| Diagnostic::global(Code::Serve, format!("cannot listen on {addr}: {e}")))?;
    let addr = listener.local_addr().map_err(|e| Diagnostic::global(Code::Serve, e.to_string()))?;
    listener.set_nonblocking(true).map_err(|e| Diagnostic::global(Code::Serve, e.to_string()))?;
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(2);
    let watcher = watch::watch_folder(&shared.place, {
        let shared = shared.clone();
        move || shared.reload_from_disk()
    });
    if let Err(e) = &watcher {
        eprintln!("fnt serve: live reload is off: {}", e.message);
    }
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        // The builds (one per core, each holding its permit to the end) and the writes of
        // saves.
        .max_blocking_threads(cores + 2)
        .enable_all()
        .build()
        .map_err(|e| Diagnostic::global(Code::Serve, format!("cannot start the server: {e}")))?;
    let thread = std::thread::Builder::new()
        .name("fnt-serve".into())
        .spawn(move || {
            let _watcher = watcher;
            runtime.block_on(async move {
                let Ok(listener) = tokio::net::TcpListener::from_std(listener) else { return };
                net::accept_loop(listener, router(shared, net::Hosts::new(addr)), stopped).await;
            });
            runtime.shutdown_timeout(Duration::from_secs(1));
        })
        .map_err(|e| Diagnostic::global(Code::Serve, format!("cannot start the server: {e}")))?;
    Ok(Handle { addr, stop: Some(stop), thread: Some(thread) })
}

/// `fnt serve FILE`: serves until the process is stopped, printing the address first.
pub fn run(file: &Path, addr: SocketAddr, open: bool) -> Result<(), Diagnostic> {
    let handle = spawn(file, addr)?;
    let url = format!("http://{}/", handle.addr());
    println!("fnt serve: {} on {url}  (Ctrl-C stops)", file.display());
    if open {
        // Best effort: a machine without a desktop still gets a working server.
        if let Err(e) = std::process::Command::new("xdg-open")
            .arg(&url)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
        {
            eprintln!("fnt serve: could not open a browser ({e}); open {url} yourself");
        }
    }
    handle.wait();
    Ok(())
}

fn router(app: App, hosts: net::Hosts) -> Router {
    Router::new()
        .route("/api/params", get(params))
        .route("/api/source", get(source).put(put_source))
        .route("/api/diagnostics", get(diagnostics))
        .route("/api/model.glb", get(model))
        .route("/api/tree", get(tree))
        .route("/api/preset", axum::routing::post(save_preset))
        .route("/api/preset.fnt", get(preset_text))
        .route("/api/events", get(events))
        .fallback(get(page::asset))
        .layer(DefaultBodyLimit::max(build::MAX_SOURCE_BYTES))
        .with_state(app)
        .layer(axum::middleware::from_fn_with_state(Arc::new(hosts), net::guard))
}

/// A JSON error answer: `{"error": …, "diagnostics": […]}`.
fn error(status: StatusCode, msg: impl Into<String>, diagnostics: Vec<Value>) -> Response {
    (status, axum::Json(json!({"error": msg.into(), "diagnostics": diagnostics}))).into_response()
}

fn no_rules(snap: &Snapshot) -> Response {
    error(StatusCode::CONFLICT, "the file has not compiled yet; fix it first", snap.diagnostics.clone())
}

async fn params(State(app): State<App>) -> Response {
    let snap = app.snapshot();
    let Some((good, c)) = &snap.good else { return no_rules(&snap) };
    let mut v = panel::to_json(c);
    v["version"] = json!(good);
    v["file"] = json!(app.place.name());
    axum::Json(v).into_response()
}

async fn source(State(app): State<App>) -> Response {
    let snap = app.snapshot();
    axum::Json(json!({"file": app.place.name(), "version": snap.version, "text": snap.text})).into_response()
}

async fn diagnostics(State(app): State<App>) -> Response {
    let snap = app.snapshot();
    let good = snap.good.as_ref().map(|g| g.0);
    axum::Json(json!({
        "version": snap.version,
        "ok": good == Some(snap.version),
        "good_version": good,
        "diagnostics": snap.diagnostics,
    }))
    .into_response()
}

/// A request counted among those waiting for a core while it lives (also when its client
/// goes away while it waits).
struct Waiting<'a>(&'a AtomicUsize);

impl Drop for Waiting<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Waits for a core (refusing when too many wait), then runs `f` on a blocking thread. The
/// core stays taken until `f` returns, even when the request is dropped first (its client
/// went away): a build cannot be stopped halfway, so the slot is not given to another
/// while it runs.
async fn run_build<T: Send + 'static>(
    app: &App,
    client: Option<(String, u64)>,
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, Response> {
    let waiting = Waiting(&app.queued);
    if app.queued.fetch_add(1, Ordering::SeqCst) >= MAX_QUEUED {
        drop(waiting);
        let mut r = error(StatusCode::SERVICE_UNAVAILABLE, "too many builds are waiting; try again", vec![]);
        r.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
        return Err(r);
    }
    let permit = app.builds.clone().acquire_owned().await;
    drop(waiting);
    let Ok(permit) = permit else {
        return Err(error(StatusCode::SERVICE_UNAVAILABLE, "the server is stopping", vec![]));
    };
    if let Some((id, ticket)) = client {
        let newest = app.clients.lock().unwrap_or_else(|e| e.into_inner()).get(&id).copied();
        if newest != Some(ticket) {
            return Err(error(StatusCode::CONFLICT, "superseded by a newer request of the same client", vec![]));
        }
    }
    tokio::task::spawn_blocking(move || {
        let _core = permit;
        f()
    })
    .await
    .map_err(|_| error(StatusCode::INTERNAL_SERVER_ERROR, "the build stopped unexpectedly", vec![]))
}

fn client_ticket(app: &App, pairs: &[(String, String)]) -> Option<(String, u64)> {
    let id = pairs.iter().find(|(k, _)| k == "client")?.1.clone();
    if id.len() > 64 {
        return None;
    }
    let ticket = app.ticket.fetch_add(1, Ordering::Relaxed);
    let mut clients = app.clients.lock().unwrap_or_else(|e| e.into_inner());
    // Bounded: ids are the page's random per-tab names; forget them all past a limit.
    if clients.len() > 4096 {
        clients.clear();
    }
    clients.insert(id.clone(), ticket);
    Some((id, ticket))
}

fn build_error(e: BuildError) -> Response {
    match e {
        BuildError::Params(d) => error(StatusCode::BAD_REQUEST, first_message(&d, "bad parameters"), for_serve(d)),
        BuildError::Build(d) => {
            error(StatusCode::UNPROCESSABLE_ENTITY, first_message(&d, "the build failed"), for_serve(d))
        }
    }
}

/// `diagnostics` with the command line's advice on reading files (its `--root`,
/// `--allow-read` and `--max-read-bytes`, which `fnt serve` refuses) put as the server's.
fn for_serve(mut diagnostics: Vec<Value>) -> Vec<Value> {
    use crate::fs::ReadError;
    let outside = ReadError::Outside { shown: Default::default(), via_link: false, root: Default::default() };
    let too_large = ReadError::TooLarge { path: Default::default(), max: 0 };
    let replace = [
        (
            outside.help(),
            "`fnt serve` reads only inside the served file's folder: move the file in (or the served \
             file out to a folder that holds both), or build it with `fnt build --allow-read DIR`",
        ),
        (
            too_large.help(),
            "`fnt serve` keeps the command line's default read limit; build it with `fnt build \
             --max-read-bytes N`",
        ),
    ];
    for d in &mut diagnostics {
        for (cli, serve) in replace {
            if cli.is_some() && d["help"].as_str() == cli {
                d["help"] = json!(serve);
            }
        }
    }
    diagnostics
}

fn first_message(d: &[Value], fallback: &str) -> String {
    d.first().and_then(|v| v["message"].as_str()).unwrap_or(fallback).to_string()
}

async fn model(State(app): State<App>, pairs: AxQuery<Vec<(String, String)>>) -> Response {
    let q = match Query::parse(&pairs) {
        Ok(q) => q,
        Err(msg) => return error(StatusCode::BAD_REQUEST, msg, vec![]),
    };
    let snap = app.snapshot();
    let Some((good, c)) = snap.good.clone() else { return no_rules(&snap) };
    let key = (good, q.clone());
    let cached = app.cache.lock().unwrap_or_else(|e| e.into_inner()).get(&key);
    let built = match cached {
        Some(b) => b,
        None => {
            let client = client_ticket(&app, &pairs);
            // Cached by the build itself: a model whose client left is there for its retry.
            let keeper = app.clone();
            let build = move || -> Result<Arc<Built>, BuildError> {
                let built = Arc::new(build::build_glb(&c, &q)?);
                keeper.cache.lock().unwrap_or_else(|e| e.into_inner()).put(key, built.clone());
                Ok(built)
            };
            match run_build(&app, client, build).await {
                Ok(Ok(b)) => b,
                Ok(Err(e)) => return build_error(e),
                Err(r) => return r,
            }
        }
    };
    glb_response(&built, good)
}

/// `text` with every byte outside unreserved ASCII written `%XX`, as JavaScript's
/// `decodeURIComponent` reads it.
fn percent_encode(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for b in text.bytes() {
        if b.is_ascii_alphanumeric() || b"-_.~".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

fn glb_response(b: &Built, version: u64) -> Response {
    let mut r = b.glb.clone().into_response();
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static("model/gltf-binary"));
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    for (name, value) in [
        ("x-fnt-nodes", b.nodes.to_string()),
        ("x-fnt-triangles", b.triangles.to_string()),
        ("x-fnt-build-ms", format!("{:.1}", b.ms)),
        ("x-fnt-version", version.to_string()),
        // JSON, percent-encoded: a header value is visible ASCII, and messages are not.
        ("x-fnt-warnings", percent_encode(&serde_json::Value::Array(b.warnings.clone()).to_string())),
    ] {
        if let Ok(v) = HeaderValue::from_str(&value) {
            h.insert(name, v);
        }
    }
    r
}

async fn tree(State(app): State<App>, pairs: AxQuery<Vec<(String, String)>>) -> Response {
    let q = match Query::parse(&pairs) {
        Ok(q) => q,
        Err(msg) => return error(StatusCode::BAD_REQUEST, msg, vec![]),
    };
    let snap = app.snapshot();
    let Some((_, c)) = snap.good.clone() else { return no_rules(&snap) };
    let client = client_ticket(&app, &pairs);
    match run_build(&app, client, move || build::build_tree(&c, &q)).await {
        Ok(Ok(v)) => axum::Json(v).into_response(),
        Ok(Err(e)) => build_error(e),
        Err(r) => r,
    }
}

/// Refuses a mutating request without the `X-Fnt` header (see the module docs), or whose
/// `If-Match` names a version other than the current one.
fn check_write(headers: &HeaderMap, snap: &Snapshot) -> Result<(), Response> {
    if !headers.contains_key("x-fnt") {
        return Err(error(
            StatusCode::FORBIDDEN,
            "a request that changes the file must carry an `X-Fnt: 1` header",
            vec![],
        ));
    }
    if let Some(v) = headers.get(header::IF_MATCH) {
        let want = v.to_str().unwrap_or("").trim().trim_matches('"');
        if want != "*" && want != snap.version.to_string() {
            return Err(error(
                StatusCode::CONFLICT,
                format!("the file changed (version {} now, {want} expected); reload it first", snap.version),
                vec![],
            ));
        }
    }
    Ok(())
}

/// Checks `text` (it compiles, and the default model derives within the budgets), writes
/// it, and publishes it. The caller holds the save lock.
async fn save(app: &App, text: String) -> Result<Arc<Snapshot>, Response> {
    let (compiled, diags) = build::compile(&app.place, &text);
    let diags = for_serve(diags);
    let Some(c) = compiled else {
        return Err(error(StatusCode::UNPROCESSABLE_ENTITY, "the source has errors; the file was not changed", diags));
    };
    let check = run_build(app, None, move || build::build_tree(&c, &Query::default()).map(|_| ())).await?;
    if let Err(BuildError::Build(d) | BuildError::Params(d)) = check {
        return Err(error(
            StatusCode::UNPROCESSABLE_ENTITY,
            format!("the default model does not build ({}); the file was not changed", first_message(&d, "error")),
            d,
        ));
    }
    let place = app.place.clone();
    let written = text.clone();
    match tokio::task::spawn_blocking(move || place.write(&written)).await {
        Ok(Ok(())) => {}
        Ok(Err(d)) => return Err(error(StatusCode::INTERNAL_SERVER_ERROR, d.message, vec![])),
        Err(_) => return Err(error(StatusCode::INTERNAL_SERVER_ERROR, "the write stopped unexpectedly", vec![])),
    }
    Ok(app.publish(text))
}

fn saved(snap: &Snapshot) -> Response {
    axum::Json(json!({"version": snap.version, "diagnostics": snap.diagnostics})).into_response()
}

async fn put_source(State(app): State<App>, headers: HeaderMap, body: Bytes) -> Response {
    let _lock = app.saves.lock().await;
    if let Err(r) = check_write(&headers, &app.snapshot()) {
        return r;
    }
    let Ok(text) = String::from_utf8(body.to_vec()) else {
        return error(StatusCode::BAD_REQUEST, "the source is not UTF-8 text", vec![]);
    };
    match save(&app, text).await {
        Ok(snap) => saved(&snap),
        Err(r) => r,
    }
}

/// The `preset` block for `name=NAME` and the rest of the query, checked.
fn preset_for(app: &App, pairs: &[(String, String)]) -> Result<(Arc<Snapshot>, String), Response> {
    let name = pairs.iter().find(|(k, _)| k == "name").map(|p| p.1.clone()).unwrap_or_default();
    let rest: Vec<(String, String)> = pairs.iter().filter(|(k, _)| k != "name").cloned().collect();
    let q = Query::parse(&rest).map_err(|m| error(StatusCode::BAD_REQUEST, m, vec![]))?;
    let snap = app.snapshot();
    let Some((_, c)) = &snap.good else { return Err(no_rules(&snap)) };
    build::check_preset_name(c, &name).map_err(|m| error(StatusCode::BAD_REQUEST, m, vec![]))?;
    let block = build::preset_block(c, &name, &q).map_err(build_error)?;
    Ok((snap, block))
}

async fn preset_text(State(app): State<App>, pairs: AxQuery<Vec<(String, String)>>) -> Response {
    match preset_for(&app, &pairs) {
        Ok((_, block)) => ([(header::CONTENT_TYPE, "text/plain; charset=utf-8")], block).into_response(),
        Err(r) => r,
    }
}

async fn save_preset(State(app): State<App>, headers: HeaderMap, pairs: AxQuery<Vec<(String, String)>>) -> Response {
    let _lock = app.saves.lock().await;
    let (snap, block) = match preset_for(&app, &pairs) {
        Ok(x) => x,
        Err(r) => return r,
    };
    if let Err(r) = check_write(&headers, &snap) {
        return r;
    }
    if snap.good.as_ref().map(|g| g.0) != Some(snap.version) {
        return error(StatusCode::CONFLICT, "the file has errors now; fix them before adding a preset", vec![]);
    }
    let text = format!("{}\n\n{block}", snap.text.trim_end());
    match save(&app, text).await {
        Ok(snap) => {
            let mut v = json!({"version": snap.version, "diagnostics": snap.diagnostics});
            v["block"] = json!(block);
            axum::Json(v).into_response()
        }
        Err(r) => r,
    }
}

async fn events(
    State(app): State<App>,
) -> Sse<impl futures_util::Stream<Item = Result<Event, std::convert::Infallible>>> {
    let rx = app.events.subscribe();
    let first = app.snapshot().version;
    let stream = futures_util::stream::unfold((rx, Some(first)), |(mut rx, first)| async move {
        if let Some(v) = first {
            return Some((Ok(Event::default().event("source").data(v.to_string())), (rx, None)));
        }
        loop {
            match rx.recv().await {
                Ok(v) => return Some((Ok(Event::default().event("source").data(v.to_string())), (rx, None))),
                Err(broadcast::error::RecvError::Lagged(_)) => continue,
                Err(broadcast::error::RecvError::Closed) => return None,
            }
        }
    });
    Sse::new(stream).keep_alive(KeepAlive::new().interval(Duration::from_secs(15)))
}

/// The URI's path, for the page's assets.
fn path_of(uri: &Uri) -> &str {
    uri.path()
}
