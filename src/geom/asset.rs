//! Imported assets: a `.glb` / `.gltf` / `.obj` file read into parts of one material each
//! ([`load_asset_in`]), and those fitted onto a shape's scope box ([`Fit`], [`fit_parts`]).
//!
//! Every triangle primitive of the default scene is read, with its node's world transform
//! baked in, and grouped by its material: base colour, metallic, roughness and emissive
//! factors, and the base colour texture's image (a bufferView, a `data:` URI or a file beside
//! the asset). Buffers may be the GLB BIN chunk, files beside the asset or base64 `data:`
//! URIs. Every file an asset names is read through the [`ReadPolicy`]. OBJ files (and the
//! `.mtl` and `map_Kd` images they name) are read by [`super::obj`].

use super::image_file::ImageData;
use super::Mesh;
use crate::diag::Diagnostic;
use crate::fs::{ReadError, ReadPolicy, DEFAULT_MAX_READ_BYTES};
use crate::lang::codes::Code;
use crate::span::Span;
use glam::{Mat3, Mat4, Vec2, Vec3};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// A material as the asset's file gives it: linear factors (glTF's metallic-roughness).
#[derive(Debug, Clone, PartialEq)]
pub struct AssetMaterial {
    /// The material's name in the file (or `material<i>`).
    pub name: String,
    /// Linear RGBA base colour, multiplied by the image.
    pub base_color: [f32; 4],
    /// 0 for dielectrics, 1 for metals.
    pub metallic: f32,
    /// 0 smooth … 1 rough.
    pub roughness: f32,
    /// Linear RGB light given off.
    pub emissive: [f32; 3],
    /// The base colour image, checked by [`super::image_file::probe`].
    pub image: Option<Arc<ImageData>>,
}

/// The triangles of an asset that share one material.
#[derive(Debug, Clone, Default)]
pub struct AssetPart {
    /// Index into [`LoadedAsset::materials`]; `None`: the file gives these no material, so
    /// the shape's own look draws them.
    pub material: Option<usize>,
    /// The triangles, in the file's coordinates (y up, as glTF).
    pub mesh: Mesh,
}

/// An asset file, read: its parts (one per material, in the file's order of materials, the
/// part without a material first) and its materials.
#[derive(Debug, Clone, Default)]
pub struct LoadedAsset {
    /// Non-empty parts.
    pub parts: Vec<AssetPart>,
    /// The materials the parts use (empty when read without materials).
    pub materials: Vec<AssetMaterial>,
}

impl LoadedAsset {
    /// Every part in one mesh (what the geometry queries and a painted-over asset use).
    pub fn merged(&self) -> Mesh {
        let mut out = Mesh::new();
        for p in &self.parts {
            out.append(&p.mesh);
        }
        out
    }

    /// Groups meshes by material into parts, dropping empty ones.
    pub(crate) fn from_groups(groups: BTreeMap<Option<usize>, Mesh>, materials: Vec<AssetMaterial>) -> LoadedAsset {
        let parts = groups
            .into_iter()
            .filter(|(_, m)| !m.is_empty())
            .map(|(material, mesh)| AssetPart { material, mesh })
            .collect();
        LoadedAsset { parts, materials }
    }
}

/// Reads every triangle of the default scene (or the first scene; or, with no scene, every
/// root node) of a `.glb` or `.gltf` file into one mesh, in the file's coordinates.
///
/// Normals are transformed with their node and renormalised; a primitive without normals
/// gets flat ones (its vertices are then unshared). Missing `TEXCOORD_0` becomes zeros,
/// and v is flipped back (`v = -v_gltf`) to this crate's convention of v pointing up, which
/// is the inverse of what the exporter writes. Triangle strips and fans are converted;
/// points and lines are skipped.
pub fn load_glb(path: &Path) -> Result<Mesh, String> {
    load_glb_in(path, None)
}

/// [`load_glb`] under a read policy: the asset itself and every buffer file it names must be
/// regular files inside the policy's folders and under its size cap (see [`crate::fs`]).
/// Without a policy, the asset's own folder is the root and the default cap applies. An
/// `.obj` file is read as [`super::obj`] reads it.
pub fn load_glb_in(path: &Path, policy: Option<&ReadPolicy>) -> Result<Mesh, String> {
    load_asset_in(path, policy, false).map(|a| a.merged())
}

/// Reads an asset (`.glb`, `.gltf` or `.obj`) into its parts, with its materials and their
/// images when `materials` is set (otherwise every triangle is in one part without a
/// material, and no image is read). Reads go through `policy` as in [`load_glb_in`].
pub fn load_asset_in(path: &Path, policy: Option<&ReadPolicy>, materials: bool) -> Result<LoadedAsset, String> {
    let fail = |what: String| format!("cannot load `{}`: {what}", path.display());
    let dir = path.parent().unwrap_or(Path::new(""));
    let own;
    let policy = match policy {
        Some(p) => p,
        None => {
            own = ReadPolicy::new(dir, DEFAULT_MAX_READ_BYTES).map_err(|e| fail(e.to_string()))?;
            &own
        }
    };
    let (_, bytes) = policy.read(path).map_err(|e| fail(e.to_string()))?;
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj")) {
        return super::obj::load_obj(&bytes, dir, policy, materials).map_err(fail);
    }
    let gltf::Gltf { document: gltf, mut blob } = parse_gltf(&bytes).map_err(|e| fail(e.to_string()))?;

    let mut buffers: Vec<Vec<u8>> = Vec::new();
    for buffer in gltf.buffers() {
        // A declared length is only a claim; refuse a huge one before reading anything for it.
        if buffer.length() as u64 > policy.max_bytes() {
            return Err(fail(format!(
                "buffer {} declares {} bytes, more than the read limit of {} bytes",
                buffer.index(),
                buffer.length(),
                policy.max_bytes()
            )));
        }
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => blob.take().ok_or_else(|| fail("the BIN chunk is missing".into()))?,
            gltf::buffer::Source::Uri(uri) => read_uri(dir, uri, policy, "buffer").map_err(fail)?,
        };
        if data.len() < buffer.length() {
            return Err(fail(format!(
                "buffer {} has {} bytes, expected {}",
                buffer.index(),
                data.len(),
                buffer.length()
            )));
        }
        buffers.push(data);
    }
    let mats = match materials {
        true => gltf_materials(&gltf, &buffers, dir, policy).map_err(fail)?,
        false => Vec::new(),
    };

    let mut groups: BTreeMap<Option<usize>, Mesh> = BTreeMap::new();
    let roots: Vec<gltf::Node> = match gltf.default_scene().or_else(|| gltf.scenes().next()) {
        Some(scene) => scene.nodes().collect(),
        None => {
            let mut child = vec![false; gltf.nodes().len()];
            for node in gltf.nodes() {
                for c in node.children() {
                    child[c.index()] = true;
                }
            }
            gltf.nodes().filter(|n| !child[n.index()]).collect()
        }
    };
    let mut stack: Vec<(gltf::Node, Mat4)> = roots.into_iter().rev().map(|n| (n, Mat4::IDENTITY)).collect();
    let mut visits = 0usize;
    while let Some((node, parent)) = stack.pop() {
        visits += 1;
        if visits > gltf.nodes().len() {
            return Err(fail("the node hierarchy has a cycle or shared children".into()));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(mesh) = node.mesh() {
            for primitive in mesh.primitives() {
                let material = if materials { primitive.material().index() } else { None };
                let out = groups.entry(material).or_default();
                append_primitive(out, &primitive, &buffers, &world)
                    .map_err(|e| fail(format!("mesh {} primitive {}: {e}", mesh.index(), primitive.index())))?;
            }
        }
        let children: Vec<gltf::Node> = node.children().collect();
        stack.extend(children.into_iter().rev().map(|c| (c, world)));
    }
    Ok(LoadedAsset::from_groups(groups, mats))
}

/// The file's materials, each image read once (through the policy) and checked by its header.
fn gltf_materials(
    gltf: &gltf::Document,
    buffers: &[Vec<u8>],
    dir: &Path,
    policy: &ReadPolicy,
) -> Result<Vec<AssetMaterial>, String> {
    let mut images: Vec<Option<Arc<ImageData>>> = vec![None; gltf.images().len()];
    let mut out = Vec::with_capacity(gltf.materials().len());
    for m in gltf.materials() {
        let i = m.index().unwrap_or(0);
        let pbr = m.pbr_metallic_roughness();
        let image = match pbr.base_color_texture() {
            Some(info) => {
                let img = info.texture().source();
                let k = img.index();
                if images[k].is_none() {
                    images[k] = Some(Arc::new(read_image(&img, buffers, dir, policy)?));
                }
                images[k].clone()
            }
            None => None,
        };
        out.push(AssetMaterial {
            name: m.name().map_or_else(|| format!("material{i}"), str::to_string),
            base_color: pbr.base_color_factor(),
            metallic: pbr.metallic_factor().clamp(0.0, 1.0),
            roughness: pbr.roughness_factor().clamp(0.0, 1.0),
            emissive: m.emissive_factor(),
            image,
        });
    }
    Ok(out)
}

/// One image of a glTF file: from a bufferView, a `data:` URI or a file beside the asset.
fn read_image(img: &gltf::Image, buffers: &[Vec<u8>], dir: &Path, policy: &ReadPolicy) -> Result<ImageData, String> {
    let k = img.index();
    let (bytes, name) = match img.source() {
        gltf::image::Source::View { view, .. } => {
            let buffer = buffers.get(view.buffer().index()).ok_or_else(|| format!("image {k} has no buffer"))?;
            let end = view.offset().checked_add(view.length()).filter(|&e| e <= buffer.len());
            let Some(end) = end else {
                return Err(format!("image {k}: buffer view {} runs past its buffer", view.index()));
            };
            (buffer[view.offset()..end].to_vec(), None)
        }
        gltf::image::Source::Uri { uri, .. } => {
            let stem = (!uri.starts_with("data:"))
                .then(|| Path::new(&percent_decode(uri)).file_stem().map(|s| s.to_string_lossy().into_owned()))
                .flatten();
            (read_uri(dir, uri, policy, "image")?, stem)
        }
    };
    let name = img.name().map(str::to_string).or(name).unwrap_or_else(|| format!("image{k}"));
    super::image_file::probe(&name, Arc::from(bytes)).map_err(|e| format!("image {k} (`{name}`) {e}"))
}

/// `gltf::Gltf::from_slice` without its panics: gltf-json 1.4's validation indexes a
/// primitive's POSITION accessor unchecked, so an index past the accessors panics instead of
/// failing, and `Image::source` unwraps an image's `uri` (or a view's `mimeType`) that
/// validation does not require. Those are checked first, then the crate validates.
pub(crate) fn parse_gltf(bytes: &[u8]) -> Result<gltf::Gltf, String> {
    let gltf::Gltf { document, blob } = gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| e.to_string())?;
    let root = document.into_json();
    let accessors = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            if let Some(bad) = primitive.attributes.values().find(|a| a.value() >= accessors) {
                return Err(format!(
                    "mesh {m} primitive {p} uses accessor {}, but the file has {accessors}",
                    bad.value()
                ));
            }
        }
    }
    // `Image::source` unwraps these two, which validation leaves unchecked as well.
    for (i, image) in root.images.iter().enumerate() {
        let ok = match image.buffer_view {
            Some(_) => image.mime_type.is_some(),
            None => image.uri.is_some(),
        };
        if !ok {
            return Err(format!("image {i} needs a uri, or a bufferView with a mimeType"));
        }
    }
    let document = gltf::Document::from_json(root).map_err(|e| e.to_string())?;
    Ok(gltf::Gltf { document, blob })
}

/// Reads a buffer or image URI (`what`): a base64 `data:` URI or a (percent-encoded) path
/// relative to `dir`. The path is decoded before it is checked, so `%2e%2e/` is judged as the
/// `../` it is; a URI with a scheme (`file:`, `http:`) is refused, never fetched.
fn read_uri(dir: &Path, uri: &str, policy: &ReadPolicy, what: &str) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (header, data) = rest.split_once(',').ok_or("a data: URI without a comma")?;
        if !header.ends_with(";base64") {
            return Err("a data: URI that is not base64".into());
        }
        return base64_decode(data).ok_or_else(|| "a data: URI with invalid base64".into());
    }
    if uri.contains(':') {
        return Err(format!("{what} URI `{uri}` is not a relative file name"));
    }
    let file = dir.join(percent_decode(uri));
    policy.read(&file).map(|(_, bytes)| bytes).map_err(|e| format!("cannot read the {what} `{uri}`: {e}"))
}

/// The diagnostic for an `i("…")` asset that may not be read.
pub fn refused(name: &str, base_dir: &Path, e: &ReadError, span: Span) -> Diagnostic {
    let d = match e {
        ReadError::NotFound(_) => Diagnostic::error(Code::Asset, span, format!("asset `{name}` not found"))
            .with_label(format!("looked for {}", base_dir.join(name).display()))
            .with_help("asset paths are relative to the rule file"),
        _ => Diagnostic::error(Code::Asset, span, format!("cannot use the asset `{name}`: {e}")),
    };
    match e.help() {
        Some(h) => d.with_help(h),
        None => d,
    }
}

/// Decodes `%XX` escapes (a malformed escape is kept as written).
pub(crate) fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            if let (Some(h), Some(l)) = (hex(bytes[i + 1]), hex(bytes[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let value = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            _ => return None,
        } as u32)
    };
    let digits: Vec<u8> = s.bytes().filter(|c| !c.is_ascii_whitespace() && *c != b'=').collect();
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for chunk in digits.chunks(4) {
        if chunk.len() == 1 {
            return None;
        }
        let mut n = 0u32;
        for (k, &c) in chunk.iter().enumerate() {
            n |= value(c)? << (18 - 6 * k);
        }
        out.extend_from_slice(&n.to_be_bytes()[1..chunk.len()]);
    }
    Some(out)
}

/// What the reader will read an accessor as; anything else would make the gltf crate
/// panic (an `unreachable!` on an index type, an element longer than the stride).
#[derive(Clone, Copy)]
enum Expect {
    /// POSITION or NORMAL.
    Vec3F32,
    /// TEXCOORD_0.
    Vec2,
    /// The index accessor.
    Index,
}

/// Checks that an accessor the primitive reads has the type the reader expects, that its
/// stride holds one element and that it lies inside its buffer (all with checked
/// arithmetic), so the reader cannot panic or run off the end of a short or malicious file.
fn check_accessor(accessor: &gltf::Accessor, expect: Expect, buffers: &[Vec<u8>]) -> Result<(), String> {
    use gltf::accessor::{DataType as T, Dimensions as D};
    let i = accessor.index();
    if accessor.sparse().is_some() {
        return Err(format!("accessor {i} is sparse, which is not supported"));
    }
    let ok = match expect {
        Expect::Vec3F32 => accessor.dimensions() == D::Vec3 && accessor.data_type() == T::F32,
        Expect::Vec2 => accessor.dimensions() == D::Vec2 && matches!(accessor.data_type(), T::F32 | T::U8 | T::U16),
        Expect::Index => accessor.dimensions() == D::Scalar && matches!(accessor.data_type(), T::U8 | T::U16 | T::U32),
    };
    if !ok {
        return Err(format!(
            "accessor {i} is {:?} {:?}, which glTF does not allow for this attribute",
            accessor.data_type(),
            accessor.dimensions()
        ));
    }
    let Some(view) = accessor.view() else {
        return Ok(()); // all zeros: nothing to read
    };
    let buffer =
        buffers.get(view.buffer().index()).ok_or_else(|| format!("buffer view {} has no buffer", view.index()))?;
    let view_end = view.offset().checked_add(view.length()).filter(|&e| e <= buffer.len());
    let Some(view_end) = view_end else {
        return Err(format!("buffer view {} runs past its buffer", view.index()));
    };
    let size = accessor.size();
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return Err(format!(
            "buffer view {} has a byteStride of {stride}, less than its {size}-byte elements",
            view.index()
        ));
    }
    if accessor.count() > 0 {
        let last = (accessor.count() - 1)
            .checked_mul(stride)
            .and_then(|l| l.checked_add(accessor.offset()))
            .and_then(|l| l.checked_add(size))
            .and_then(|l| l.checked_add(view.offset()));
        if last.is_none_or(|l| l > view_end) {
            return Err(format!("accessor {i} runs past its buffer view"));
        }
    }
    Ok(())
}

fn append_primitive(
    out: &mut Mesh,
    primitive: &gltf::Primitive,
    buffers: &[Vec<u8>],
    world: &Mat4,
) -> Result<(), String> {
    use gltf::mesh::Mode;
    let mode = primitive.mode();
    if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
        return Ok(());
    }
    let mut read = Vec::new();
    for (semantic, accessor) in primitive.attributes() {
        match semantic {
            gltf::Semantic::Positions | gltf::Semantic::Normals => read.push((accessor, Expect::Vec3F32)),
            gltf::Semantic::TexCoords(0) => read.push((accessor, Expect::Vec2)),
            _ => {} // never read
        }
    }
    if let Some(indices) = primitive.indices() {
        read.push((indices, Expect::Index));
    }
    for (accessor, expect) in &read {
        check_accessor(accessor, *expect, buffers)?;
        if accessor.count() == 0 {
            return Ok(()); // nothing to draw
        }
    }
    let reader = primitive.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
    let Some(positions) = reader.read_positions() else {
        return Ok(());
    };
    let positions: Vec<Vec3> = positions.map(Vec3::from).collect();
    let n = positions.len();
    let normals: Option<Vec<Vec3>> = reader.read_normals().map(|it| it.map(Vec3::from).collect());
    let uvs: Vec<Vec2> = match reader.read_tex_coords(0) {
        Some(it) => it.into_f32().map(|[u, v]| Vec2::new(u, 0.0 - v)).collect(),
        None => vec![Vec2::ZERO; n],
    };
    let indices: Vec<u32> = match reader.read_indices() {
        Some(it) => it.into_u32().collect(),
        None => (0..n as u32).collect(),
    };
    if let Some(&i) = indices.iter().find(|&&i| i as usize >= n) {
        return Err(format!("index {i} is out of range for {n} vertices"));
    }
    if normals.as_ref().is_some_and(|v| v.len() != n) || uvs.len() != n {
        return Err("attributes have different counts".into());
    }
    let triangles: Vec<[u32; 3]> = match mode {
        Mode::TriangleStrip => (2..indices.len())
            .map(|k| {
                let t = [indices[k - 2], indices[k - 1], indices[k]];
                if k % 2 == 0 {
                    t
                } else {
                    [t[1], t[0], t[2]]
                }
            })
            .collect(),
        Mode::TriangleFan => (2..indices.len()).map(|k| [indices[0], indices[k - 1], indices[k]]).collect(),
        _ => indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
    };

    let linear = Mat3::from_mat4(*world);
    let flip = linear.determinant() < 0.0;
    let normal_matrix = cofactor(linear) * if flip { -1.0 } else { 1.0 };
    let p: Vec<Vec3> = positions.iter().map(|&p| world.transform_point3(p)).collect();
    let order = |t: [u32; 3]| if flip { [t[0], t[2], t[1]] } else { t };
    match normals {
        Some(normals) => {
            let base = out.positions.len() as u32;
            out.positions.extend_from_slice(&p);
            out.normals.extend(normals.iter().map(|&n| (normal_matrix * n).try_normalize().unwrap_or(Vec3::Y)));
            out.uvs.extend_from_slice(&uvs);
            for t in triangles {
                out.indices.extend(order(t).map(|i| base + i));
            }
        }
        None => {
            // Flat normals need their own vertices per triangle.
            for t in triangles {
                let t = order(t);
                let [a, b, c] = t.map(|i| p[i as usize]);
                let normal = (b - a).cross(c - a).try_normalize().unwrap_or(Vec3::Y);
                let base = out.positions.len() as u32;
                for i in t {
                    out.positions.push(p[i as usize]);
                    out.normals.push(normal);
                    out.uvs.push(uvs[i as usize]);
                }
                out.indices.extend([base, base + 1, base + 2]);
            }
        }
    }
    Ok(())
}

/// `det(m) · m⁻ᵀ`, defined even when `m` is singular: transforms normals.
fn cofactor(m: Mat3) -> Mat3 {
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    Mat3::from_cols(b.cross(c), c.cross(a), a.cross(b))
}

/// How an asset is fitted into its scope: `i(path [, mode] [, up])`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Fit {
    /// How it is scaled.
    pub mode: FitMode,
    /// The file's up axis is z (Blender-style OBJ exports, CAD): it is turned to y first.
    pub z_up: bool,
}

/// How an asset is scaled into its scope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum FitMode {
    /// `"fit_scope"` (the default, CGA's `fitScope`): each axis on its own, so its bounding box
    /// becomes the scope.
    #[default]
    Scope,
    /// `"keep_proportions"`: one scale for all axes, the largest that fits inside the scope
    /// (axes where the scope is flat do not limit it), centred in x and z, standing on the
    /// scope's floor.
    Proportions,
    /// `"keep_size"` (CGA's `keepSizeAndPosition`): the file's metres and origin, unscaled,
    /// at the scope's origin.
    Size,
}

/// The words `i(…)` takes after the path, each setting a part of a [`Fit`].
pub const FIT_WORDS: &[&str] = &["fit_scope", "keep_proportions", "keep_size", "y_up", "z_up"];

impl Fit {
    /// Sets the part `word` (one of [`FIT_WORDS`]) names; `None` for another word. Returns
    /// whether the word set the mode (rather than the up axis).
    pub fn set(&mut self, word: &str) -> Option<bool> {
        match word {
            "fit_scope" => self.mode = FitMode::Scope,
            "keep_proportions" => self.mode = FitMode::Proportions,
            "keep_size" => self.mode = FitMode::Size,
            "y_up" => self.z_up = false,
            "z_up" => self.z_up = true,
            _ => return None,
        }
        Some(!word.ends_with("_up"))
    }

    /// A number that tells fits apart (for mesh keys).
    pub fn bits(self) -> u32 {
        self.mode as u32 | (self.z_up as u32) << 4
    }
}

/// Scales and translates `mesh` so that its bounding box becomes `[0, sx] × [0, sy] × [0, sz]`.
///
/// Each axis is scaled on its own (so the fit is not proportional); an axis along which
/// the asset has no extent stays flat at 0. Normals follow the scale (and stay unit);
/// UVs are kept. An empty mesh is returned unchanged.
pub fn fit_to_scope(mesh: &Mesh, size: Vec3) -> Mesh {
    fit_mesh(mesh, size, Fit::default())
}

/// [`fit_to_scope`] with a [`Fit`].
pub fn fit_mesh(mesh: &Mesh, size: Vec3, fit: Fit) -> Mesh {
    let mut one = [mesh.clone()];
    fit_parts(&mut one, size, fit);
    let [out] = one;
    out
}

/// Fits meshes that make one asset into the scope together, by the bounds of them all.
pub fn fit_parts(meshes: &mut [Mesh], size: Vec3, fit: Fit) {
    // z up → y up: (x, y, z) → (x, z, −y), a rotation, so normals turn alike.
    let turn = match fit.z_up {
        true => Mat3::from_cols(Vec3::X, -Vec3::Z, Vec3::Y),
        false => Mat3::IDENTITY,
    };
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for m in meshes.iter_mut() {
        if fit.z_up {
            m.positions.iter_mut().for_each(|p| *p = turn * *p);
            m.normals.iter_mut().for_each(|n| *n = turn * *n);
        }
        if !m.positions.is_empty() {
            let (a, b) = bounds(&m.positions);
            (lo, hi) = (lo.min(a), hi.max(b));
        }
    }
    if !lo.is_finite() || !hi.is_finite() {
        return;
    }
    let extent = hi - lo;
    let (scale, offset) = match fit.mode {
        FitMode::Scope => (Vec3::select(extent.cmpgt(Vec3::ZERO), size / extent, Vec3::ONE), -lo),
        FitMode::Proportions => {
            let k = (0..3)
                .filter(|&i| size[i] > 0.0 && extent[i] > 0.0)
                .map(|i| size[i] / extent[i])
                .fold(f32::INFINITY, f32::min);
            let k = if k.is_finite() { k } else { 1.0 };
            // Centred in x and z within the scope, on its floor.
            let centre = (size - extent * k) * 0.5 / k;
            (Vec3::splat(k), -lo + Vec3::new(centre.x, 0.0, centre.z))
        }
        FitMode::Size => (Vec3::ONE, Vec3::ZERO),
    };
    let linear = Mat3::from_diagonal(scale);
    let det = linear.determinant();
    let normal_matrix = cofactor(linear) * if det < 0.0 { -1.0 } else { 1.0 };
    for m in meshes.iter_mut() {
        for p in &mut m.positions {
            *p = (*p + offset) * scale;
        }
        for n in &mut m.normals {
            *n = (normal_matrix * *n).try_normalize().unwrap_or(*n);
        }
        if det < 0.0 {
            for t in m.indices.chunks_exact_mut(3) {
                t.swap(1, 2);
            }
        }
    }
}

fn bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    points
        .iter()
        .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_and_percent_decoding() {
        assert_eq!(base64_decode("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(base64_decode("aGVsbA==").unwrap(), b"hell");
        assert_eq!(base64_decode("aGVs").unwrap(), b"hel");
        assert!(base64_decode("a").is_none());
        assert_eq!(percent_decode("a%20b_%C3%BC.bin"), "a b_ü.bin");
        assert_eq!(percent_decode("100%"), "100%");
    }

    #[test]
    fn fit_scales_each_axis_and_keeps_flat_axes_flat() {
        let mesh = Mesh {
            positions: vec![Vec3::new(-1.0, 2.0, 5.0), Vec3::new(1.0, 6.0, 5.0), Vec3::new(0.0, 2.0, 5.0)],
            normals: vec![Vec3::new(1.0, 1.0, 0.0).normalize(); 3],
            uvs: vec![Vec2::ZERO; 3],
            indices: vec![0, 1, 2],
        };
        let fit = fit_to_scope(&mesh, Vec3::new(4.0, 2.0, 3.0));
        assert_eq!(fit.positions[0], Vec3::new(0.0, 0.0, 0.0));
        assert_eq!(fit.positions[1], Vec3::new(4.0, 2.0, 0.0));
        assert_eq!(fit.positions[2], Vec3::new(2.0, 0.0, 0.0));
        // x scaled by 2, y by 0.5: the normal (1, 1) becomes (1/2, 2) direction.
        let n = fit.normals[0];
        assert!((n - Vec3::new(0.5, 2.0, 0.0).normalize()).length() < 1e-6, "{n}");
        assert_eq!(fit.indices, mesh.indices);
    }
}
