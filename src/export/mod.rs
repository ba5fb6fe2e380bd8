//! Writing a [`Scene`] as glTF 2.0: the options, the two containers (`.glb`, and `.gltf`
//! with a `.bin` beside it) and the atomic file writes. The document itself (nodes,
//! instanced meshes, accessors, materials, textures) is built in the private `gltf`
//! module; the pixels of the textures come from [`crate::geom::texture`].
//!
//! Textures ([`TextureMode`]):
//! - `Embedded`: PNGs go into the binary buffer — the BIN chunk of a `.glb`, or the `.bin`
//!   file of a `.gltf` (images referenced by bufferView). A `.glb` is then one
//!   self-contained file.
//! - `External`: PNGs are files `NAME_<kind><variant>.png` beside the output (for `.glb`
//!   too, which the Khronos validator accepts with an informational `URI_GLB` note),
//!   referenced by relative, percent-encoded URI.
//! - `None`: no images; each textured material gets the average colour of its texture as
//!   its base colour factor.
//!
//! Writes are atomic: every file goes to a temporary file in the output directory first and
//! is renamed into place only when all of them were written, side files before the main
//! file; on failure the temporary files are removed and existing files are left as they
//! were.

// `Diagnostic` is the crate's one error type and is returned as is; errors are cold here.
#![allow(clippy::result_large_err)]

mod gltf;

use crate::diag::Diagnostic;
use crate::scene::Scene;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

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
    /// `asset.generator` of the file (default `fnt <version>`); empty to leave it out.
    pub generator: String,
}

impl Default for ExportOptions {
    fn default() -> ExportOptions {
        ExportOptions {
            textures: TextureMode::Embedded,
            texture_size: 512,
            merge: false,
            generator: concat!("fnt ", env!("CARGO_PKG_VERSION")).to_string(),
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

fn format_of(path: &Path) -> Result<Format, Diagnostic> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("glb") => Ok(Format::Glb),
        Some("gltf") => Ok(Format::Gltf),
        _ => Err(Diagnostic::global("fnt::io", format!("cannot tell the output format of `{}`", path.display()))
            .with_help("name the output `….glb` (one binary file) or `….gltf` (JSON with a .bin beside it)")),
    }
}

/// Writes `scene` to `path`, a `.glb` or `.gltf` file.
///
/// A `.glb` holds the JSON and the binary buffer (and, with [`TextureMode::Embedded`], the
/// PNGs). A `.gltf` is JSON (pretty-printed) with its buffer in `NAME.bin` beside it; with
/// `Embedded` its PNGs are inside `NAME.bin`, with `External` they are `NAME_<kind><variant>.png`
/// files (as for a `.glb` with `External`). Existing files of those names are replaced.
///
/// One glTF node is written per scene node reachable from `scene.roots` (in index order, so
/// when every node is reachable glTF node `i` is scene node `i`); unreachable nodes are left
/// out. Nodes whose mesh is empty are kept, without a mesh.
///
/// Atomic: everything is written to temporary files in the same directory and renamed into
/// place only when all writes succeeded; on any failure no partial file is left and an
/// existing file is untouched. A scene that cannot be written (an index out of range, a
/// non-finite coordinate, a node with two parents) is a `fnt::export` diagnostic, file
/// system problems are `fnt::io`.
pub fn write(scene: &Scene, path: &Path, opts: &ExportOptions) -> Result<WriteStats, Diagnostic> {
    let format = format_of(path)?;
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let images = match opts.textures {
        TextureMode::External => gltf::Images::Files { stem: &stem },
        TextureMode::Embedded | TextureMode::None => gltf::Images::InBuffer,
    };
    let mut doc = gltf::build(scene, opts, images)?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };

    // Each file is a list of parts, so the .glb's JSON and BIN are not copied together.
    let mut files: Vec<(PathBuf, Vec<Vec<u8>>)> = Vec::with_capacity(doc.image_files.len() + 2);
    for (name, png) in std::mem::take(&mut doc.image_files) {
        files.push((dir.join(name), vec![png]));
    }
    match format {
        Format::Glb => {
            let head = glb_head(&doc.root, doc.bin.len())?;
            files.push((path.to_path_buf(), vec![head, doc.bin]));
        }
        Format::Gltf => {
            let bin = std::mem::take(&mut doc.bin);
            if let Some(buffer) = doc.root.buffers.first_mut() {
                let name = format!("{stem}.bin");
                buffer.uri = Some(gltf::uri_for(&name));
                files.push((dir.join(name), vec![bin]));
            }
            let json = json_bytes(&doc.root, true, 0)?;
            files.push((path.to_path_buf(), vec![json]));
        }
    }
    let mut stats = doc.stats;
    stats.bytes = files.iter().flat_map(|(_, parts)| parts).map(Vec::len).sum();
    write_atomically(&files)?;
    Ok(stats)
}

/// The `.glb` bytes of `scene`: what [`write`] would write to a `.glb` file, with the
/// textures embedded even for [`TextureMode::External`] (there is no directory to put
/// them in).
pub fn to_glb_bytes(scene: &Scene, opts: &ExportOptions) -> Result<Vec<u8>, Diagnostic> {
    let doc = gltf::build(scene, opts, gltf::Images::InBuffer)?;
    let mut out = glb_head(&doc.root, doc.bin.len())?;
    out.extend_from_slice(&doc.bin);
    Ok(out)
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
    Diagnostic::global("fnt::io", format!("cannot write `{}`: {e}", path.display()))
}

/// Writes one file atomically (a temporary sibling renamed over it), for `fnt fmt`.
pub(crate) fn write_file_atomically(path: &Path, bytes: &[u8]) -> Result<(), Diagnostic> {
    write_atomically(&[(path.to_path_buf(), vec![bytes.to_vec()])])
}

/// Writes every file to a temporary sibling, then renames them in order (the main file,
/// last in `files`, last of all).
fn write_atomically(files: &[(PathBuf, Vec<Vec<u8>>)]) -> Result<(), Diagnostic> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let mut temps = Temps(Vec::with_capacity(files.len()));
    for (path, parts) in files {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let temp = path.with_file_name(format!(".{name}.{}-{n}.tmp", std::process::id()));
        let mut file =
            fs::OpenOptions::new().write(true).create_new(true).open(&temp).map_err(|e| io_error(path, e))?;
        temps.0.push(temp);
        parts
            .iter()
            .try_for_each(|part| file.write_all(part))
            .and_then(|()| file.sync_all())
            .map_err(|e| io_error(path, e))?;
    }
    for (i, (path, _)) in files.iter().enumerate() {
        fs::rename(&temps.0[i], path).map_err(|e| io_error(path, e))?;
    }
    temps.0.clear();
    Ok(())
}
