//! Writing a [`Scene`] as glTF 2.0: the options, the two containers (`.glb`, and `.gltf`
//! with a `.bin` beside it) and the atomic file writes. The document itself (nodes,
//! instanced meshes, accessors, materials, textures) is built in the private `gltf`
//! module; the pixels of the textures come from [`crate::geom::texture`].
//!
//! Textures ([`TextureMode`]):
//! - `Embedded`: PNGs go into the binary buffer — the BIN chunk of a `.glb`, or the `.bin`
//!   file of a `.gltf` (images referenced by bufferView). A `.glb` is then one
//!   self-contained file.
//! - `External`: PNGs are files `FILE.<kind><variant>.<tag>.png` beside the output (for
//!   `.glb` too, which the Khronos validator accepts with an informational `URI_GLB` note),
//!   referenced by relative, percent-encoded URI.
//! - `None`: no images; each textured material gets the average colour of its texture as
//!   its base colour factor.
//!
//! Generated PNGs may come from a [`TextureCache`] (in memory, on disk): the bytes are the
//! same either way, so the cache never changes a model.
//!
//! The binary buffer is never held whole while a `.glb` is written (the private `buffer`
//! module): images are shared with the cache and the scene, and the instance attributes of
//! `EXT_mesh_gpu_instancing` (nearly all of a city's buffer) are made from the scene's nodes
//! a window at a time while the window before is written. A `.gltf`'s `.bin` is made whole,
//! since its name is a hash of its content.
//!
//! Writes are atomic, and so is a `.gltf` with its side files as a set: every file goes to a
//! temporary file in the output directory first; side files (`.bin`, `.png`) get new names
//! derived from their content and from the output's whole file name, extension included
//! (`FILE.<tag>.bin`, `FILE.<kind><variant>.<tag>.png`, where `FILE` is `k.gltf` or `k.glb`),
//! so they never overwrite a file the model being replaced still refers to, and `k.glb` and
//! `k.gltf` in one folder never share (and never remove) each other's; the main file is renamed
//! into place last, which switches from the old model to the new one in one step. Only then
//! are the old model's side files removed. On failure the temporary files and the new side
//! files are removed and the old model is left whole. Temporary files of a build that was
//! killed are removed by the next build to the same path.

// `Diagnostic` is the crate's one error type and is returned as is; errors are cold here.
#![allow(clippy::result_large_err)]

use crate::lang::codes::Code;
mod buffer;
mod gltf;
mod instancing;
mod texcache;

pub use texcache::{CacheStats, TextureCache, DEFAULT_MEMORY_BYTES, DIR_ENV, MAX_DISK_BYTES};

use crate::diag::Diagnostic;
use crate::scene::Scene;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// What to do with the procedural textures of materials.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TextureMode {
    /// PNGs inside the binary buffer (the `.glb` BIN chunk, or the `.gltf`'s `.bin` file).
    #[default]
    Embedded,
    /// PNG files beside the output, referenced by relative URI.
    External,
    /// No images: textured materials get their texture's average colour as a factor.
    None,
}

/// Whether shapes that draw the same mesh are written as one node with
/// `EXT_mesh_gpu_instancing` (a TRANSLATION/ROTATION/SCALE accessor per instanced node, in
/// the binary buffer) instead of one JSON node each.
///
/// A shape is *instanceable* when it is a leaf that draws a mesh, is not labelled (a labelled
/// shape keeps its own node: users pick it by name), and every node above it sits at the
/// identity (its own transform is then its world transform; the mesher makes every group so).
/// Instanceable shapes are grouped by their nearest labelled ancestor (or the scene), their
/// (mesh, material) pair, their name and their source line: each group that is instanced
/// becomes one node, a child of that ancestor (or a root), named like its shapes and with
/// their `source`, so nothing a user can query is lost but the unlabelled groups between
/// (which are dropped when nothing is left under them).
///
/// The extension is listed in `extensionsUsed` but not `extensionsRequired`, so every viewer
/// loads the file; one that does not know it draws each instanced mesh once, at the node.
/// three.js (GLTFLoader, r136+: `InstancedMesh`), Babylon.js (5.0+), Blender's importer
/// (3.6+) and f3d 2.x (VTK 9.3+) know it; Debian 12's f3d 1.3.1 does not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Instancing {
    /// Instance a group of at least [`AUTO_MIN_USES`] shapes; smaller groups stay nodes
    /// (below that, the accessors cost more bytes than the nodes they replace).
    #[default]
    Auto,
    /// Instance every instanceable shape, even a group of one.
    Always,
    /// One glTF node per scene node, as before the extension was written.
    Never,
}

/// The fewest shapes [`Instancing::Auto`] writes as one instanced node.
pub const AUTO_MIN_USES: usize = 4;

impl Instancing {
    /// The fewest shapes a group needs to be instanced; `None` for [`Instancing::Never`].
    pub(crate) fn min_uses(self) -> Option<usize> {
        match self {
            Instancing::Auto => Some(AUTO_MIN_USES),
            Instancing::Always => Some(1),
            Instancing::Never => None,
        }
    }
}

/// How to write a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportOptions {
    /// Where the textures go.
    pub textures: TextureMode,
    /// Width and height of each texture in pixels (default 512).
    pub texture_size: u32,
    /// Bake every node's world transform into its mesh and write one mesh per material
    /// under a single root node, instead of one node per scene node (for very large scenes).
    pub merge: bool,
    /// Whether shared meshes are written with `EXT_mesh_gpu_instancing` (not with `merge`,
    /// which bakes every transform in).
    pub instancing: Instancing,
    /// `asset.generator` of the file (default `fnt <version>`); empty to leave it out.
    pub generator: String,
    /// Where generated texture PNGs are looked up and kept (default: nowhere, every texture
    /// is drawn). The output is the same bytes with any cache or none.
    pub cache: Option<Arc<TextureCache>>,
    /// Threads writing the buffer: 0 = the current rayon pool, 1 = only the calling thread,
    /// any other count a pool of its own for the call. The bytes are the same for every value.
    pub threads: usize,
}

impl Default for ExportOptions {
    fn default() -> ExportOptions {
        ExportOptions {
            textures: TextureMode::Embedded,
            texture_size: 512,
            merge: false,
            instancing: Instancing::Auto,
            generator: concat!("fnt ", env!("CARGO_PKG_VERSION")).to_string(),
            cache: None,
            threads: 0,
        }
    }
}

impl ExportOptions {
    /// Sets where the textures go.
    pub fn with_textures(mut self, textures: TextureMode) -> ExportOptions {
        self.textures = textures;
        self
    }
    /// Sets the texture size in pixels.
    pub fn with_texture_size(mut self, size: u32) -> ExportOptions {
        self.texture_size = size;
        self
    }
    /// Sets whether to merge all geometry per material.
    pub fn with_merge(mut self, merge: bool) -> ExportOptions {
        self.merge = merge;
        self
    }
    /// Sets whether shared meshes are instanced.
    pub fn with_instancing(mut self, instancing: Instancing) -> ExportOptions {
        self.instancing = instancing;
        self
    }
    /// Sets the texture cache.
    pub fn with_cache(mut self, cache: Option<Arc<TextureCache>>) -> ExportOptions {
        self.cache = cache;
        self
    }
    /// Sets `asset.generator`.
    pub fn with_generator(mut self, generator: impl Into<String>) -> ExportOptions {
        self.generator = generator.into();
        self
    }
}

/// What was written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WriteStats {
    /// glTF nodes.
    pub nodes: usize,
    /// glTF meshes (one per distinct (mesh, material) pair, or one per material when merged).
    pub meshes: usize,
    /// Triangles drawn, counting each instance.
    pub triangles: usize,
    /// Triangles stored, counting each glTF mesh once.
    pub unique_triangles: usize,
    /// Bytes written, all files together (for [`to_glb_bytes`], the length of the result).
    pub bytes: usize,
}

/// The two containers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Glb,
    Gltf,
}

/// The code of every problem with the output's name or options (found before any work).
pub const OUTPUT_CODE: Code = Code::Output;

fn format_of(path: &Path) -> Result<Format, Diagnostic> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let has_stem = path.file_stem().is_some_and(|s| !s.is_empty());
    match ext.as_deref() {
        Some("glb") if has_stem => Ok(Format::Glb),
        Some("gltf") if has_stem => Ok(Format::Gltf),
        _ => Err(Diagnostic::global(OUTPUT_CODE, format!("the output `{}` must end in .glb or .gltf", path.display()))
            .with_help("name the output `….glb` (one binary file) or `….gltf` (JSON with a .bin beside it)")),
    }
}

pub(crate) fn check_texture_size(opts: &ExportOptions) -> Result<(), Diagnostic> {
    let size = opts.texture_size;
    if size.is_power_of_two() && (16..=4096).contains(&size) {
        return Ok(());
    }
    Err(Diagnostic::global(OUTPUT_CODE, format!("the texture size must be a power of two from 16 to 4096, got {size}"))
        .with_help("512 is the default; 1024 or 2048 for close-ups"))
}

/// Checks the output's name and the options before any work is done (so a wrong extension
/// fails at once, not after a long derive): the same checks [`write()`] makes.
pub fn check_output(path: &Path, opts: &ExportOptions) -> Result<(), Diagnostic> {
    format_of(path)?;
    check_texture_size(opts)
}

/// A short tag naming bytes by their content (64-bit FNV-1a, in hex): equal content, equal
/// name, so a rebuild of the same model writes the same file names.
pub(crate) fn content_tag(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Writes `scene` to `path`, a `.glb` or `.gltf` file.
///
/// A `.glb` holds the JSON and the binary buffer (and, with [`TextureMode::Embedded`], the
/// PNGs). A `.gltf` is JSON (pretty-printed) with its buffer in `FILE.<tag>.bin` beside it
/// (`FILE` being the output's file name, extension included); with `Embedded` its PNGs are
/// inside that buffer, with `External` they are `FILE.<kind><variant>.<tag>.png` files (as for
/// a `.glb` with `External`). Existing files of those names are replaced.
///
/// With [`Instancing::Never`], one glTF node is written per scene node reachable from
/// `scene.roots` (in index order, so when every node is reachable glTF node `i` is scene node
/// `i`); unreachable nodes are left out. Nodes whose mesh is empty are kept, without a mesh.
/// Otherwise the instanced shapes' nodes are replaced as [`Instancing`] says; the other
/// nodes keep their order, and the instanced nodes come after them.
///
/// Atomic: everything is written to temporary files in the same directory and renamed into
/// place only when all writes succeeded; on any failure no partial file is left and an
/// existing file is untouched. A scene that cannot be written (an index out of range, a
/// non-finite coordinate, a node with two parents) is a `fnt::export` diagnostic, file
/// system problems are `fnt::io`.
pub fn write(scene: &Scene, path: &Path, opts: &ExportOptions) -> Result<WriteStats, Diagnostic> {
    let format = format_of(path)?;
    check_texture_size(opts)?;
    let file_name = path.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let images = match opts.textures {
        TextureMode::External => gltf::Images::Files { prefix: &file_name },
        TextureMode::Embedded | TextureMode::None => gltf::Images::InBuffer,
    };
    // The build and the writing on one pool: the buffer's instance attributes are made as
    // they are written.
    crate::threads::in_pool(opts.threads, || {
        let doc = gltf::build(scene, opts, images)?;
        write_document(doc, path, format, &file_name)
    })
}

/// Writes a built document as `path` (and its side files).
fn write_document(
    mut doc: gltf::Document,
    path: &Path,
    format: Format,
    file_name: &str,
) -> Result<WriteStats, Diagnostic> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };

    // Each file is a list of pieces, so the .glb's JSON and BIN are not copied together
    // and its BIN is made as it is written.
    let mut files: Vec<(PathBuf, Vec<Piece>)> = Vec::with_capacity(doc.image_files.len() + 2);
    for (name, png) in std::mem::take(&mut doc.image_files) {
        files.push((dir.join(name), vec![Piece::Shared(png)]));
    }
    match format {
        Format::Glb => {
            let head = glb_head(&doc.root, doc.bin.len())?;
            files.push((path.to_path_buf(), vec![Piece::Bytes(head), Piece::Buffer(doc.bin)]));
        }
        Format::Gltf => {
            // Named by a hash of its content, so made whole first.
            let bin = doc.bin.to_vec();
            if let Some(buffer) = doc.root.buffers.first_mut() {
                let name = format!("{file_name}.{}.bin", content_tag(&bin));
                buffer.uri = Some(gltf::uri_for(&name));
                files.push((dir.join(name), vec![Piece::Bytes(bin)]));
            }
            let json = json_bytes(&doc.root, true, 0)?;
            files.push((path.to_path_buf(), vec![Piece::Bytes(json)]));
        }
    }
    let mut stats = doc.stats;
    stats.bytes = files.iter().flat_map(|(_, pieces)| pieces).map(Piece::len).sum();
    write_atomically(&files)?;
    Ok(stats)
}

/// A piece of a file being written.
enum Piece<'s> {
    /// Bytes made already.
    Bytes(Vec<u8>),
    /// Bytes shared with a cache or the scene (a PNG).
    Shared(Arc<[u8]>),
    /// A glTF buffer, made as it is written.
    Buffer(buffer::Buffer<'s>),
}

impl Piece<'_> {
    fn len(&self) -> usize {
        match self {
            Piece::Bytes(b) => b.len(),
            Piece::Shared(b) => b.len(),
            Piece::Buffer(b) => b.len(),
        }
    }

    fn write_to(&self, file: &mut fs::File) -> std::io::Result<()> {
        match self {
            Piece::Bytes(b) => file.write_all(b),
            Piece::Shared(b) => file.write_all(b),
            Piece::Buffer(b) => b.write_to(file),
        }
    }
}

/// The `.glb` bytes of `scene`: what [`write()`] would write to a `.glb` file, with the
/// textures embedded even for [`TextureMode::External`] (there is no directory to put
/// them in).
pub fn to_glb_bytes(scene: &Scene, opts: &ExportOptions) -> Result<Vec<u8>, Diagnostic> {
    crate::threads::in_pool(opts.threads, || {
        let doc = gltf::build(scene, opts, gltf::Images::InBuffer)?;
        let mut out = glb_head(&doc.root, doc.bin.len())?;
        out.reserve_exact(doc.bin.len());
        doc.bin
            .write_to(&mut out)
            .map_err(|e| Diagnostic::global(gltf::CODE, format!("cannot write the buffer: {e}")))?;
        Ok(out)
    })
}

/// The JSON text of `root`, after `prefix` zero bytes (room for a container header).
fn json_bytes(root: &gltf_json::Root, pretty: bool, prefix: usize) -> Result<Vec<u8>, Diagnostic> {
    // About 100 bytes per node, accessor or view; reserving avoids most regrowth.
    let estimate = 1024 + 100 * (root.nodes.len() + root.accessors.len() + root.buffer_views.len());
    let mut out = Vec::with_capacity(prefix + estimate);
    out.resize(prefix, 0);
    let result =
        if pretty { serde_json::to_writer_pretty(&mut out, root) } else { serde_json::to_writer(&mut out, root) };
    result.map_err(|e| Diagnostic::global(gltf::CODE, format!("cannot encode the glTF JSON: {e}")))?;
    Ok(out)
}

/// Everything of a `.glb` before the BIN chunk's data: the 12-byte header, the JSON chunk
/// (padded with spaces) and, when `bin_len > 0`, the BIN chunk header. `bin_len` must be a
/// multiple of 4 (the buffer is built aligned), so the BIN chunk needs no padding.
fn glb_head(root: &gltf_json::Root, bin_len: usize) -> Result<Vec<u8>, Diagnostic> {
    debug_assert_eq!(bin_len % 4, 0);
    let mut out = json_bytes(root, false, 20)?;
    let json_len = (out.len() - 20).next_multiple_of(4);
    out.resize(20 + json_len, b' ');
    let total = 20 + json_len + if bin_len == 0 { 0 } else { 8 + bin_len };
    let too_big = || Diagnostic::global(gltf::CODE, "the scene is too large for a .glb file (4 GiB)");
    let total32 = u32::try_from(total).map_err(|_| too_big())?;
    out[0..4].copy_from_slice(b"glTF");
    out[4..8].copy_from_slice(&2u32.to_le_bytes());
    out[8..12].copy_from_slice(&total32.to_le_bytes());
    out[12..16].copy_from_slice(&(json_len as u32).to_le_bytes());
    out[16..20].copy_from_slice(b"JSON");
    if bin_len > 0 {
        out.extend_from_slice(&(bin_len as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
    }
    Ok(out)
}

/// Temporary files created so far; removed on drop unless renamed into place.
struct Temps(Vec<PathBuf>);

impl Drop for Temps {
    fn drop(&mut self) {
        for t in &self.0 {
            let _ = fs::remove_file(t);
        }
    }
}

fn io_error(path: &Path, e: std::io::Error) -> Diagnostic {
    Diagnostic::global(Code::Io, format!("cannot write `{}`: {e}", path.display()))
}

/// Checks the name of a JSON side output (`--report FILE`) before any work is done: it
/// must end in `.json`, so a slip such as `--report model.glb` cannot replace a model.
pub fn check_json_output(path: &Path, flag: &str) -> Result<(), Diagnostic> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let has_stem = path.file_stem().is_some_and(|s| !s.is_empty());
    if ext.as_deref() == Some("json") && has_stem {
        return Ok(());
    }
    Err(Diagnostic::global(OUTPUT_CODE, format!("the {flag} file `{}` must end in .json", path.display()))
        .with_help(format!("name it e.g. `{flag} report.json`")))
}

/// Writes a JSON side output (`--report FILE`) atomically, as a model is written: a
/// temporary sibling renamed into place, so a failed write leaves no half-written file
/// and an existing one untouched.
pub fn write_json_output(path: &Path, bytes: &[u8]) -> Result<(), Diagnostic> {
    check_json_output(path, "output")?;
    write_atomically(&[(path.to_path_buf(), vec![Piece::Bytes(bytes.to_vec())])])
}

/// The prefix of this output's temporary files: short and fixed in length whatever the
/// output's name (a 250-byte name must still leave room), and the same for every build to
/// the same path, so the next build finds what a killed one left.
fn temp_prefix(main: &Path) -> String {
    let name = main.file_name().map(|n| n.as_encoded_bytes().to_vec()).unwrap_or_default();
    format!(".fnt-{}-", content_tag(&name))
}

/// Whether process `pid` still runs (its temporary files may still be in use).
fn alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        // Signal 0 checks only; EPERM means it exists under another user.
        let Ok(pid) = libc::pid_t::try_from(pid) else { return false };
        // SAFETY: kill with signal 0 sends nothing and touches no memory.
        let r = unsafe { libc::kill(pid, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// Removes temporary files that builds to `main`, killed before they finished, left in `dir`.
fn clean_stale_temps(dir: &Path, main: &Path) {
    let prefix = temp_prefix(main);
    let Ok(entries) = fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(rest) = name.to_str().and_then(|n| n.strip_prefix(&prefix)).and_then(|r| r.strip_suffix(".tmp"))
        else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else { continue };
        if pid != std::process::id() && !alive(pid) {
            let _ = fs::remove_file(e.path());
        }
    }
}

/// Whether `name` is a side file this module names for the output named `main_name`
/// (`FILE.<tag>.bin`, `FILE.<kind><variant>.<tag>.png`, `FILE.<name>.<tag>.jpg`, `FILE` being
/// the output's whole file name): only those may be removed when the model is replaced,
/// never the side files of a sibling output such as `k.glb` beside `k.gltf`.
fn is_own_side_file(main_name: &str, name: &str) -> bool {
    let is_tag = |t: &str| t.len() == 16 && t.bytes().all(|b| b.is_ascii_hexdigit());
    if main_name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
        return false;
    }
    let Some(rest) = name.strip_prefix(main_name).and_then(|r| r.strip_prefix('.')) else { return false };
    if let Some(tag) = rest.strip_suffix(".bin") {
        return is_tag(tag);
    }
    // `<kind><variant>.<tag>.png`: the part has no dot, so `k.gltf` does not claim the files
    // of an output named `k.gltf.x.glb`.
    // An image a rule reads keeps its extension: `<name>.<tag>.jpg`.
    let image = rest.strip_suffix(".png").or_else(|| rest.strip_suffix(".jpg"));
    let Some((part, tag)) = image.and_then(|r| r.split_once('.')) else { return false };
    !part.is_empty() && part.bytes().all(|b| b.is_ascii_alphanumeric()) && is_tag(tag)
}

/// Writes every file to a temporary sibling, renames the side files (all but the last of
/// `files`) to their new names, then the main file (the last), and finally removes the side
/// files of the model it replaced. On failure, nothing of the new model is left.
fn write_atomically(files: &[(PathBuf, Vec<Piece>)]) -> Result<(), Diagnostic> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let Some((main, _)) = files.last() else { return Ok(()) };
    let dir = match main.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    clean_stale_temps(&dir, main);
    let prefix = temp_prefix(main);
    let mut temps = Temps(Vec::with_capacity(files.len()));
    for (path, parts) in files {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let temp = dir.join(format!("{prefix}{}-{n}.tmp", std::process::id()));
        let mut file =
            fs::OpenOptions::new().write(true).create_new(true).open(&temp).map_err(|e| io_error(path, e))?;
        temps.0.push(temp);
        parts
            .iter()
            .try_for_each(|part| part.write_to(&mut file))
            .and_then(|()| file.sync_all())
            .map_err(|e| io_error(path, e))?;
    }
    // New side files that did not exist before: removed again if the switch fails. One that
    // existed has the same content (its name says so) and may belong to the old model.
    let mut placed: Vec<&Path> = Vec::new();
    let undo = |placed: &[&Path]| {
        for p in placed {
            let _ = fs::remove_file(p);
        }
    };
    for (i, (path, _)) in files.iter().enumerate() {
        let existed = fs::symlink_metadata(path).is_ok();
        if let Err(e) = fs::rename(&temps.0[i], path) {
            undo(&placed);
            return Err(io_error(path, e));
        }
        if !existed && i + 1 < files.len() {
            placed.push(path);
        }
    }
    temps.0.clear();
    if let Ok(d) = fs::File::open(&dir) {
        let _ = d.sync_all(); // make the renames durable; not all systems allow it
    }
    // Every file named as a side file of this very output that the new model does not
    // use: the old model's (all of them are so named), and those a build killed after its
    // main file was renamed, before it removed the side files of the model it replaced,
    // left listed by no model. The old model itself is not read: its JSON is tens of MB
    // for a model with a node per shape, and parsing it took a quarter of such a build.
    for old in side_files_named_for(&dir, main) {
        // Same folder, so the names decide (`./x` and `x` are one file).
        if !files.iter().any(|(p, _)| p.file_name() == old.file_name()) {
            let _ = fs::remove_file(old);
        }
    }
    Ok(())
}

/// The files in `dir` named as side files of the output `main` ([`is_own_side_file`]).
fn side_files_named_for(dir: &Path, main: &Path) -> Vec<PathBuf> {
    let Some(main_name) = main.file_name().and_then(|n| n.to_str()) else { return Vec::new() };
    let Ok(entries) = fs::read_dir(dir) else { return Vec::new() };
    entries
        .flatten()
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .filter(|e| e.file_name().to_str().is_some_and(|n| is_own_side_file(main_name, n)))
        .map(|e| e.path())
        .collect()
}
