//! The pipeline behind the server's API, without HTTP: the state of the served file (its
//! text, the last rule set that compiled, the current diagnostics), checked builds of a
//! model or a tree for a query, and a small cache of built models.

use crate::diag::{self, Diagnostic};
use crate::driver::{self, Compiled, Failure};
use crate::eval::{Budget, DeriveOptions, Overrides};
use crate::export::{ExportOptions, TextureCache, TextureMode, DEFAULT_MEMORY_BYTES};
use crate::fs::{ReadError, ReadPolicy};
use crate::lang::codes::Code;
use crate::mesher::MeshOptions;
use serde_json::Value;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The server's limits for one build: lower than the command line's, because a page
/// rebuilds on every slider step and many clients share the machine.
pub const SERVE_BUDGET: Budget = Budget {
    max_depth: 256,
    max_shapes: 500_000,
    max_steps: crate::eval::expr::DEFAULT_MAX_STEPS,
    max_memory: SERVE_MAX_MEMORY,
};
/// Longest one derivation of the server may run: a save of a rule that makes millions of
/// pieces gets `fnt::budget_time` on the page instead of holding a core for minutes. The
/// work budget (eight pieces per shape of [`SERVE_BUDGET`]) bounds it too; this bounds
/// what that still allows on a slow or busy machine.
pub const SERVE_DERIVE_TIME: std::time::Duration = std::time::Duration::from_secs(10);
/// Most bytes one build of the server may hold (derivation and meshes): a quarter of the
/// command line's default, since many clients share one process.
pub const SERVE_MAX_MEMORY: usize = 256 << 20;
/// Most vertices a model built by the server may have.
pub const SERVE_MAX_VERTICES: usize = 5_000_000;
/// Largest `.fnt` source the server accepts (a PUT body, or the file on disk).
pub const MAX_SOURCE_BYTES: usize = 1 << 20;

/// The served file as the server last read or saved it.
pub struct Snapshot {
    /// Bumped on every change of the text (a save, or an edit seen on disk).
    pub version: u64,
    /// The file's text.
    pub text: String,
    /// Diagnostics of `text` (errors, then warnings), as `fnt check --format json` objects.
    pub diagnostics: Vec<Value>,
    /// The last text that compiled, and the version it had: builds use it, so a broken
    /// edit keeps the last good model on the page.
    pub good: Option<(u64, Arc<Compiled>)>,
}

/// Where the server may read and write: the served file and the folder it is in, both
/// canonical. Reads go through a [`ReadPolicy`] rooted at that folder (regular files only,
/// inside the folder after symlinks, at most [`MAX_SOURCE_BYTES`]), as the loader's do.
#[derive(Debug, Clone)]
pub struct Confined {
    /// The served file.
    pub file: PathBuf,
    /// Its folder; nothing outside it is read.
    pub root: PathBuf,
}

impl Confined {
    /// Resolves `file`, which must be a regular `.fnt`-sized file; its folder becomes the
    /// root (of the file as resolved, so `fnt serve link.fnt` serves the link's target).
    pub fn new(file: &Path) -> Result<Confined, Diagnostic> {
        let real = file.canonicalize().map_err(|e| {
            let e = match e.kind() {
                std::io::ErrorKind::NotFound => ReadError::NotFound(file.to_path_buf()),
                _ => ReadError::Io { path: file.to_path_buf(), message: e.to_string() },
            };
            refused(file, &e)
        })?;
        let root = real.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("/"));
        let place = Confined { file: real, root };
        place.policy()?.check(&place.file).map_err(|e| refused(file, &e))?;
        Ok(place)
    }

    /// The file's name as diagnostics show it.
    pub fn name(&self) -> String {
        self.file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
    }

    /// A policy made for each read: a [`ReadPolicy`] remembers its answers, and the served
    /// file may since have been replaced by a FIFO, a huge file or a link out of the folder.
    fn policy(&self) -> Result<ReadPolicy, Diagnostic> {
        ReadPolicy::new(&self.root, MAX_SOURCE_BYTES as u64).map_err(|e| refused(&self.root, &e))
    }

    /// Reads the served file — the one file the server reads by itself (imports and assets
    /// are read by the loader, relative to the root) — through the policy.
    pub fn read(&self) -> Result<String, Diagnostic> {
        let (_, bytes) = self.policy()?.read(&self.file).map_err(|e| refused(&self.file, &e))?;
        String::from_utf8(bytes)
            .map_err(|_| Diagnostic::global(Code::Io, format!("`{}` is not UTF-8 text", self.file.display())))
    }

    /// Replaces the served file's contents atomically: a temporary sibling is written and
    /// synced, then renamed over the file, so a reader sees the old text or the new one.
    pub fn write(&self, text: &str) -> Result<(), Diagnostic> {
        use std::io::Write;
        use std::sync::atomic::{AtomicU64, Ordering};
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let temp = self.root.join(format!(".{}.{}-{n}.tmp", self.name(), std::process::id()));
        let result = (|| {
            let mut f = std::fs::OpenOptions::new().write(true).create_new(true).open(&temp)?;
            f.write_all(text.as_bytes())?;
            f.sync_all()?;
            if let Ok(meta) = std::fs::metadata(&self.file) {
                let _ = std::fs::set_permissions(&temp, meta.permissions());
            }
            std::fs::rename(&temp, &self.file)
        })();
        if result.is_err() {
            let _ = std::fs::remove_file(&temp);
        }
        result.map_err(|e| self.io("write", e))
    }

    fn io(&self, what: &str, e: std::io::Error) -> Diagnostic {
        Diagnostic::global(Code::Io, format!("cannot {what} `{}`: {e}", self.file.display()))
    }
}

fn refused(path: &Path, e: &ReadError) -> Diagnostic {
    Diagnostic::global(Code::Io, format!("cannot read `{}`: {e}", path.display())).with_help_opt(match e {
        // The command line's --root/--allow-read do not apply to the server.
        ReadError::Outside { .. } => Some("the server reads only inside the served file's folder".to_string()),
        ReadError::TooLarge { .. } => {
            Some(format!("a rule file the server edits may have at most {MAX_SOURCE_BYTES} bytes"))
        }
        _ => None,
    })
}

/// Compiles `text` as the served file; the diagnostics come back as JSON either way.
pub fn compile(place: &Confined, text: &str) -> (Option<Arc<Compiled>>, Vec<Value>) {
    match driver::compile_str(&place.name(), text, &place.root) {
        Ok(c) => {
            let d = c.warnings.iter().map(|d| diag::to_json(d, &c.program.sources)).collect();
            (Some(Arc::new(c)), d)
        }
        Err(f) => (None, failure_json(&f)),
    }
}

/// A failure's diagnostics as JSON objects.
pub fn failure_json(f: &Failure) -> Vec<Value> {
    f.diagnostics.iter().map(|d| diag::to_json(d, &f.sources)).collect()
}

/// What a build is asked for: the query of `/api/model.glb` and `/api/tree`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash)]
pub struct Query {
    /// `preset=NAME`
    pub preset: Option<String>,
    /// `seed=N`
    pub seed: u64,
    /// `textures=embedded|none`
    pub textures_none: bool,
    /// `texture_size=N`
    pub texture_size: u32,
    /// Every other `name=value`, in the order given.
    pub sets: Vec<(String, String)>,
}

/// Longest accepted value of one query parameter.
const MAX_VALUE_LEN: usize = 256;
/// Most query parameters accepted.
const MAX_PARAMS: usize = 256;

impl Query {
    /// Reads a query string's pairs. Errors are for the client (400): an unknown attr is
    /// found later, by the rule set.
    pub fn parse(pairs: &[(String, String)]) -> Result<Query, String> {
        if pairs.len() > MAX_PARAMS {
            return Err(format!("more than {MAX_PARAMS} query parameters"));
        }
        let mut q = Query { texture_size: 256, ..Query::default() };
        for (k, v) in pairs {
            if v.len() > MAX_VALUE_LEN || k.len() > MAX_VALUE_LEN {
                return Err(format!("the value of `{}` is longer than {MAX_VALUE_LEN} bytes", trunc(k)));
            }
            match k.as_str() {
                "preset" if !v.is_empty() => q.preset = Some(v.clone()),
                "preset" => {}
                "seed" => {
                    q.seed = v.parse().map_err(|_| format!("seed `{v}` is not a whole number from 0 to 2^64-1"))?
                }
                "textures" => {
                    q.textures_none = match v.as_str() {
                        "none" => true,
                        "embedded" => false,
                        _ => return Err(format!("textures `{v}` is not `embedded` or `none`")),
                    }
                }
                "texture_size" => {
                    q.texture_size = v
                        .parse()
                        .ok()
                        .filter(|n: &u32| n.is_power_of_two() && (16..=1024).contains(n))
                        .ok_or_else(|| format!("texture_size `{v}` is not a power of two from 16 to 1024"))?
                }
                // Ignored: lets a page defeat caches or name itself without being an attr.
                "client" | "t" => {}
                _ => {
                    if q.sets.iter().any(|(n, _)| n == k) {
                        return Err(format!("`{}` is given twice", trunc(k)));
                    }
                    q.sets.push((k.clone(), v.clone()))
                }
            }
        }
        Ok(q)
    }

    fn overrides(&self) -> Overrides {
        Overrides { preset: self.preset.clone(), sets: self.sets.clone(), values: Vec::new() }
    }
}

fn trunc(s: &str) -> &str {
    let mut end = s.len().min(40);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

/// Why a build gave no model.
#[derive(Debug)]
pub enum BuildError {
    /// The query names an unknown attr or preset, or a value out of its range (400).
    Params(Vec<Value>),
    /// The rules fail for these values: a budget, an asset, a runtime error (422).
    Build(Vec<Value>),
}

/// A built model.
pub struct Built {
    /// The `.glb` bytes.
    pub glb: Vec<u8>,
    /// glTF nodes.
    pub nodes: usize,
    /// Triangles drawn.
    pub triangles: usize,
    /// Milliseconds spent in derive + mesh + export.
    pub ms: f64,
    /// Warnings of this build (the derivation's, and `fnt::empty_model`), as `fnt check
    /// --format json` objects: they depend on the parameters, so the page shows them beside
    /// the checker's diagnostics of the text.
    pub warnings: Vec<Value>,
}

/// Most build warnings sent with a model (each place warns once; the header stays small).
pub const MAX_BUILD_WARNINGS: usize = 20;

fn derive(c: &Compiled, q: &Query) -> Result<crate::eval::Derivation, BuildError> {
    let params = c.params(&q.overrides()).map_err(|f| BuildError::Params(failure_json(&f)))?;
    let opts = DeriveOptions {
        seed: q.seed,
        budget: SERVE_BUDGET,
        threads: 1,
        deadline: Some(std::time::Instant::now() + SERVE_DERIVE_TIME),
        ..DeriveOptions::default()
    };
    c.derive(&params, &opts).map_err(|f| BuildError::Build(failure_json(&f)))
}

/// Derives, meshes and exports the model for `q`. Runs on the calling thread (one thread
/// per build, so concurrent clients share the cores instead of each taking all of them).
pub fn build_glb(c: &Compiled, q: &Query) -> Result<Built, BuildError> {
    let t0 = std::time::Instant::now();
    let d = derive(c, q)?;
    let fail = |e: Diagnostic| BuildError::Build(vec![diag::to_json(&e, &c.program.sources)]);
    let (scene, stats) = crate::mesher::mesh(
        &d.tree,
        &MeshOptions {
            max_vertices: SERVE_MAX_VERTICES,
            max_memory: SERVE_MAX_MEMORY,
            // Written with a node per shape (below).
            per_node_json: true,
            ..Default::default()
        },
    )
    .map_err(fail)?;
    // One node per shape: the page picks, highlights and counts shapes one by one (an
    // instanced node would be picked as all its shapes at once).
    let opts = ExportOptions::default()
        .with_instancing(crate::export::Instancing::Never)
        .with_textures(if q.textures_none { TextureMode::None } else { TextureMode::Embedded })
        .with_texture_size(q.texture_size)
        .with_cache(Some(textures()));
    let glb = crate::export::to_glb_bytes(&scene, &opts).map_err(fail)?;
    let empty = (stats.triangles == 0).then(|| c.empty_model_warning(&[&d.tree]));
    let warnings = d
        .warnings
        .iter()
        .chain(empty.as_ref())
        .take(MAX_BUILD_WARNINGS)
        .map(|w| diag::to_json(w, &c.program.sources))
        .collect();
    Ok(Built {
        glb,
        nodes: scene.nodes.len(),
        triangles: stats.triangles,
        ms: t0.elapsed().as_secs_f64() * 1e3,
        warnings,
    })
}

/// The texture cache of `fnt serve` and `fnt watch`: in memory (a page asks for the same few
/// textures on every slider step, a save for the same ones again), in front of the disk
/// cache the command line uses.
pub(crate) fn textures() -> Arc<TextureCache> {
    static CACHE: std::sync::OnceLock<Arc<TextureCache>> = std::sync::OnceLock::new();
    CACHE.get_or_init(|| Arc::new(TextureCache::from_env().with_memory(DEFAULT_MEMORY_BYTES))).clone()
}

/// The shape tree for `q` as JSON (what `fnt tree --json` prints).
pub fn build_tree(c: &Compiled, q: &Query) -> Result<Value, BuildError> {
    Ok(crate::eval::report::to_json(&derive(c, q)?.tree))
}

/// Built models by (source version, query), newest last; bounded by count and bytes so a
/// client stepping through every value cannot grow the server.
#[derive(Default)]
pub struct Cache {
    entries: VecDeque<((u64, Query), Arc<Built>)>,
    bytes: usize,
}

/// Most models kept.
const CACHE_ENTRIES: usize = 64;
/// Most bytes of models kept.
const CACHE_BYTES: usize = 256 << 20;

impl Cache {
    /// The model for `key`, moved to the newest place.
    pub fn get(&mut self, key: &(u64, Query)) -> Option<Arc<Built>> {
        let i = self.entries.iter().position(|(k, _)| k == key)?;
        let e = self.entries.remove(i)?;
        let b = e.1.clone();
        self.entries.push_back(e);
        Some(b)
    }
    /// Keeps `built` for `key`, dropping the oldest entries past the bounds.
    pub fn put(&mut self, key: (u64, Query), built: Arc<Built>) {
        if built.glb.len() > CACHE_BYTES / 4 || self.entries.iter().any(|(k, _)| *k == key) {
            return;
        }
        self.bytes += built.glb.len();
        self.entries.push_back((key, built));
        while self.entries.len() > CACHE_ENTRIES || self.bytes > CACHE_BYTES {
            match self.entries.pop_front() {
                Some((_, b)) => self.bytes -= b.glb.len(),
                None => break,
            }
        }
    }
}

/// The `preset NAME { … }` block for these values, as the page's "save as preset" writes
/// it. `sets` must already have been checked against the rule set (values are written as
/// the rule set typed them: strings quoted, numbers and booleans bare).
pub fn preset_block(c: &Compiled, name: &str, q: &Query) -> Result<String, BuildError> {
    let params = c.params(&q.overrides()).map_err(|f| BuildError::Params(failure_json(&f)))?;
    let rs = &c.ruleset;
    // The attrs the preset started from and the ones set on top, in declaration order.
    let mut chosen = vec![false; rs.attrs.len()];
    if let Some(p) = q.preset.as_ref().and_then(|n| rs.presets.iter().find(|p| &p.name == n)) {
        p.assigns.iter().for_each(|(i, _)| chosen[*i as usize] = true);
    }
    for (n, _) in &q.sets {
        if let Some(i) = rs.attr_index(n) {
            chosen[i] = true;
        }
    }
    let mut out = format!("preset {name} {{\n");
    for (i, a) in rs.attrs.iter().enumerate().filter(|(i, a)| a.module == 0 && chosen[*i]) {
        // As a user writes it: `6`, not `6.0`; other numbers in full so that the preset
        // reads back as the same value.
        let value = match &params.attrs[i] {
            crate::eval::Value::Num(n) if n.fract() == 0.0 && n.abs() < 1e15 => format!("{}", *n as i64),
            crate::eval::Value::Num(n) => format!("{n}"),
            v => v.to_json().to_string(),
        };
        out.push_str(&format!("  {} = {value}\n", a.name));
    }
    out.push_str("}\n");
    Ok(out)
}

/// Whether `name` can name a preset: an identifier not already used by one.
pub fn check_preset_name(c: &Compiled, name: &str) -> Result<(), String> {
    let mut chars = name.chars();
    let ok = matches!(chars.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_')
        && chars.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
        && name.len() <= 64;
    if !ok {
        return Err(format!("`{}` is not a preset name (letters, digits and _, at most 64)", trunc(name)));
    }
    if c.ruleset.presets.iter().any(|p| p.name == name) {
        return Err(format!("the file already has a preset `{name}`"));
    }
    Ok(())
}
