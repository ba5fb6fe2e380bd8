//! Watching the served file's folder for edits (for the page's live reload) and `fnt watch`,
//! which rebuilds a model on every save and stays alive through errors.

use super::build::Confined;
use crate::diag::{self, Diagnostic, Style};
use crate::driver;
use crate::eval::{DeriveOptions, Overrides};
use crate::lang::codes::Code;
use notify::{EventKind, RecursiveMode, Watcher};
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Editors save in bursts (truncate, write, rename, chmod): changes this close together are
/// one change.
const SETTLE: Duration = Duration::from_millis(80);

/// A running folder watcher; stops when dropped.
pub struct FolderWatch {
    _watcher: notify::RecommendedWatcher,
}

/// Calls `changed` (on a thread of its own) after each burst of changes to a `.fnt` file in
/// the served file's folder — the file itself, replaced or edited in place, or a file it
/// may import.
pub fn watch_folder(place: &Confined, changed: impl Fn() + Send + 'static) -> Result<FolderWatch, Diagnostic> {
    let rx_changes = changes(place)?;
    let (watcher, rx) = rx_changes;
    std::thread::Builder::new()
        .name("fnt-watch".into())
        .spawn(move || {
            while wait_burst(&rx) {
                changed();
            }
        })
        .map_err(|e| Diagnostic::global(Code::Watch, format!("cannot start the file watcher: {e}")))?;
    Ok(FolderWatch { _watcher: watcher })
}

fn changes(place: &Confined) -> Result<(notify::RecommendedWatcher, mpsc::Receiver<()>), Diagnostic> {
    let (tx, rx) = mpsc::channel();
    let name = place.file.file_name().map(|n| n.to_os_string());
    let mut watcher = notify::recommended_watcher(move |res: notify::Result<notify::Event>| {
        let Ok(ev) = res else { return };
        if matches!(ev.kind, EventKind::Access(_)) {
            return;
        }
        let relevant = ev
            .paths
            .iter()
            .any(|p| p.file_name().map(|n| n.to_os_string()) == name || p.extension().is_some_and(|e| e == "fnt"));
        if relevant {
            let _ = tx.send(());
        }
    })
    .map_err(|e| Diagnostic::global(Code::Watch, format!("cannot watch files: {e}")))?;
    watcher
        .watch(&place.root, RecursiveMode::NonRecursive)
        .map_err(|e| Diagnostic::global(Code::Watch, format!("cannot watch `{}`: {e}", place.root.display())))?;
    Ok((watcher, rx))
}

/// Blocks for the next change, then until no change came for [`SETTLE`]. False when the
/// watcher is gone.
fn wait_burst(rx: &mpsc::Receiver<()>) -> bool {
    if rx.recv().is_err() {
        return false;
    }
    loop {
        match rx.recv_timeout(SETTLE) {
            Ok(()) => continue,
            Err(mpsc::RecvTimeoutError::Timeout) => return true,
            Err(mpsc::RecvTimeoutError::Disconnected) => return false,
        }
    }
}

/// What `fnt watch` builds.
pub struct WatchOptions {
    /// The rule file.
    pub file: PathBuf,
    /// The model written after each good build.
    pub output: PathBuf,
    /// `--preset`
    pub preset: Option<String>,
    /// `--set name=value`
    pub sets: Vec<(String, String)>,
    /// `--seed`
    pub seed: u64,
    /// How diagnostics are printed.
    pub style: Style,
}

/// `fnt watch`: builds now and after every change until the process is stopped. A build
/// that fails prints its diagnostics and leaves the last model in place.
pub fn run(opts: &WatchOptions) -> Result<(), Diagnostic> {
    let place = Confined::new(&opts.file)?;
    let (_watcher, rx) = changes(&place)?;
    loop {
        build_once(opts);
        eprintln!("watch: waiting for changes to {} (Ctrl-C stops)", opts.file.display());
        if !wait_burst(&rx) {
            return Ok(());
        }
    }
}

fn build_once(opts: &WatchOptions) {
    let t0 = Instant::now();
    let result = (|| {
        let c = driver::compile_file(&opts.file)?;
        print(&c.program.sources, &c.warnings, opts.style);
        let ov = Overrides { preset: opts.preset.clone(), sets: opts.sets.clone(), values: Vec::new() };
        let params = c.params(&ov)?;
        let d = c.derive(&params, &DeriveOptions { seed: opts.seed, ..DeriveOptions::default() })?;
        print(&c.program.sources, &d.warnings, opts.style);
        let (scene, stats) = crate::mesher::mesh(&d.tree, &Default::default()).map_err(|e| c.fail(vec![e]))?;
        if stats.triangles == 0 {
            print(&c.program.sources, &[c.empty_model_warning(&[&d.tree])], opts.style);
        }
        // The server's texture cache: a rebuild on save needs the same textures again.
        let eopts = crate::export::ExportOptions::default().with_cache(Some(super::build::textures()));
        let ws = crate::export::write(&scene, &opts.output, &eopts).map_err(|e| c.fail(vec![e]))?;
        Ok::<_, driver::Failure>(ws)
    })();
    match result {
        Ok(ws) => eprintln!(
            "watch: wrote {} ({} nodes, {} bytes) in {:.0} ms",
            opts.output.display(),
            ws.nodes,
            ws.bytes,
            t0.elapsed().as_secs_f64() * 1e3
        ),
        Err(f) => {
            print(&f.sources, &f.diagnostics, opts.style);
            let n = f.diagnostics.iter().filter(|d| d.is_error()).count();
            eprintln!("watch: {n} error{} — {} kept as it was", if n == 1 { "" } else { "s" }, opts.output.display());
        }
    }
}

fn print(sources: &crate::span::SourceMap, diags: &[Diagnostic], style: Style) {
    for d in diags {
        eprint!("{}", diag::render(d, sources, style));
    }
}
