//! The renderer's own glTF 2.0 reader: a `.glb` or `.gltf` (from fnt or from elsewhere)
//! flattened into one world-space [`Model`]. The JSON is parsed and its references checked
//! by the `gltf` crate; every byte range, count and image is checked here before it is
//! used, because the file is untrusted.
//!
//! Supported: triangle lists, strips and fans; node matrices and TRS; shared meshes
//! (instancing by nodes, and `EXT_mesh_gpu_instancing`: TRANSLATION, ROTATION, SCALE
//! accessors, float or normalized integer); POSITION, NORMAL (computed flat when missing), TEXCOORD_0,
//! COLOR_0; float and normalized integer accessors; base colour factor and texture,
//! metallic/roughness factors and texture, emissive factor, alpha modes, double-sided.
//! Not supported: sparse accessors, morph targets, skins, cameras and lights of the file,
//! other extensions (a file that *requires* one is refused).

use super::{Material, Model, Texture};
use crate::diag::Diagnostic;
use crate::fs::{ReadError, ReadOptions, ReadPolicy};
use crate::lang::codes::Code;
use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};
use gltf::accessor::{DataType, Dimensions};
use std::path::{Path, PathBuf};

const CODE: Code = Code::RenderInput;

/// Most triangles drawn (counting every instance) and vertices kept.
const MAX_TRIANGLES: usize = 40_000_000;
/// Deepest node hierarchy.
const MAX_DEPTH: usize = 256;

/// What reading one model may take. Both are checked from the file's own counts (accessor
/// counts over the node hierarchy, image headers) before anything is expanded or decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Bytes the flattened model (every instance's triangles and vertices, at
    /// [`super::TRIANGLE_BYTES`] and [`super::VERTEX_BYTES`] each, which include what
    /// drawing them takes) and its decoded textures may need.
    pub max_memory: usize,
    /// Longest texture side kept, in texels: a larger texture is halved (as its own mip
    /// chain is made) until it fits, which is what a frame with no more samples on a side
    /// than this can show of it.
    pub texture_side: u32,
    /// Bytes of `max_memory` the frame's own buffers take ([`super::Options::frame_bytes`]).
    pub frame_bytes: u64,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            max_memory: crate::eval::budget::DEFAULT_MAX_MEMORY,
            texture_side: crate::geom::image_file::MAX_SIDE,
            frame_bytes: 0,
        }
    }
}

fn err(message: impl Into<String>) -> Diagnostic {
    Diagnostic::global(CODE, message)
}

/// A file the read policy refused, with what the user can do about it.
fn refused(path: &Path, e: &ReadError) -> Diagnostic {
    let d = err(format!("cannot read `{}`: {e}", path.display()));
    match e.help() {
        Some(h) => d.with_help(h),
        None => d,
    }
}

/// Reads a `.glb` or `.gltf` file with the default read policy: the model, and the buffers
/// and images it names, must be regular files inside the model's own folder.
pub fn read_file(path: &Path) -> Result<Model, Diagnostic> {
    read_file_with(path, &ReadOptions::default())
}

/// [`read_file`] with a chosen read root, extra folders and size cap (`fnt render`'s
/// `--root`, `--allow-read` and `--max-read-bytes`); every file goes through [`ReadPolicy`].
pub fn read_file_with(path: &Path, read: &ReadOptions) -> Result<Model, Diagnostic> {
    read_file_limited(path, read, &Limits::default())
}

/// [`read_file_with`] within `limits`.
pub fn read_file_limited(path: &Path, read: &ReadOptions, limits: &Limits) -> Result<Model, Diagnostic> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let policy = read.policy_for(&dir).map_err(|e| {
        let shown = read.root.as_deref().unwrap_or(&dir);
        err(format!("cannot use `{}` as the read root: {e}", shown.display()))
    })?;
    let (_, bytes) = policy.read(path).map_err(|e| refused(path, &e))?;
    parse(&bytes, Some((&dir, &policy)), limits).map_err(|d| {
        let msg = format!("`{}`: {}", path.display(), d.message);
        Diagnostic { message: msg, ..d }
    })
}

/// Reads a model from `.glb` or `.gltf` bytes; `dir` is where relative URIs point, and the
/// read root for them (none: only embedded data is allowed).
pub fn from_bytes(bytes: &[u8], dir: Option<&Path>) -> Result<Model, Diagnostic> {
    from_bytes_limited(bytes, dir, &Limits::default())
}

/// [`from_bytes`] within `limits`.
pub fn from_bytes_limited(bytes: &[u8], dir: Option<&Path>, limits: &Limits) -> Result<Model, Diagnostic> {
    let Some(dir) = dir else { return parse(bytes, None, limits) };
    let policy = ReadOptions::default()
        .policy_for(dir)
        .map_err(|e| err(format!("cannot use `{}` as the read root: {e}", dir.display())))?;
    parse(bytes, Some((dir, &policy)), limits)
}

/// The model in `bytes`; `files` is the folder relative URIs start from and the policy that
/// every file they name is read through.
fn parse(bytes: &[u8], files: Option<(&Path, &ReadPolicy)>, limits: &Limits) -> Result<Model, Diagnostic> {
    let gltf = crate::geom::asset::parse_gltf(bytes).map_err(|e| err(format!("not a valid glTF file: {e}")))?;
    let doc = &gltf.document;
    let roots = scene_roots(doc);
    // From the accessors' counts, before a buffer is read or anything is expanded: nodes
    // that share children multiply their triangles without making the file any larger.
    let (tris, verts) = scene_counts(doc, &roots)?;
    let mut memory = MemoryUse::of_geometry(tris, verts, limits)?;
    let buffers = load_buffers(&gltf, files)?;
    let reader = Reader { buffers: &buffers };
    let (materials, textures) = read_materials(doc, &reader, files, limits.texture_side, &mut memory)?;
    let mut model = Model { materials, textures, ..Model::default() };
    walk(doc, &reader, roots, &mut model)?;
    Ok(model)
}

/// The nodes drawn: the default scene's (or the first scene's), or with no scene every
/// node that is nobody's child.
fn scene_roots(doc: &gltf::Document) -> Vec<gltf::Node<'_>> {
    match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(s) => s.nodes().collect(),
        None => {
            let mut is_child = vec![false; doc.nodes().count()];
            doc.nodes().flat_map(|n| n.children()).for_each(|c| is_child[c.index()] = true);
            doc.nodes().filter(|n| !is_child[n.index()]).collect()
        }
    }
}

fn load_buffers(gltf: &gltf::Gltf, files: Option<(&Path, &ReadPolicy)>) -> Result<Vec<Vec<u8>>, Diagnostic> {
    gltf.document
        .buffers()
        .map(|b| {
            let data = match b.source() {
                gltf::buffer::Source::Bin => {
                    gltf.blob.clone().ok_or_else(|| err("a buffer refers to the BIN chunk but the file has none"))?
                }
                gltf::buffer::Source::Uri(uri) => load_uri(uri, files)?,
            };
            if (data.len() as u64) < b.length() as u64 {
                return Err(err(format!(
                    "buffer {} is {} bytes long, shorter than its byteLength {}",
                    b.index(),
                    data.len(),
                    b.length()
                )));
            }
            Ok(data)
        })
        .collect()
}

/// The memory a read is charged, against `--max-memory`: the geometry first (from the
/// counts), then each texture as it is kept (from its header, before it is decoded).
struct MemoryUse {
    tris: u64,
    verts: u64,
    geometry: u64,
    textures: u64,
    frame: u64,
    max: u64,
}

impl MemoryUse {
    fn of_geometry(tris: u64, verts: u64, limits: &Limits) -> Result<MemoryUse, Diagnostic> {
        if tris > MAX_TRIANGLES as u64 || verts > 3 * MAX_TRIANGLES as u64 {
            return Err(err(format!("the model has more than {MAX_TRIANGLES} triangles, too many to render")));
        }
        let geometry = tris * super::TRIANGLE_BYTES + verts * super::VERTEX_BYTES;
        let (frame, max) = (limits.frame_bytes, limits.max_memory as u64);
        let m = MemoryUse { tris, verts, geometry, textures: 0, frame, max };
        m.check()?;
        Ok(m)
    }

    fn charge_texture(&mut self, bytes: u64) -> Result<(), Diagnostic> {
        self.textures = self.textures.saturating_add(bytes);
        self.check()
    }

    fn check(&self) -> Result<(), Diagnostic> {
        let total = self.geometry.saturating_add(self.textures).saturating_add(self.frame);
        if total <= self.max {
            return Ok(());
        }
        // Estimates in tenths of their unit; the limit as the user wrote it.
        let fmt = |n: u64| match n as f64 / (1u64 << 20) as f64 {
            mib if mib >= 1024.0 => format!("{:.1} GiB", mib / 1024.0),
            mib => format!("{mib:.1} MiB"),
        };
        let max = crate::eval::budget::fmt_bytes(usize::try_from(self.max).unwrap_or(usize::MAX));
        let mut also = String::new();
        if self.textures > 0 {
            also += &format!(", {} of textures", fmt(self.textures));
        }
        if self.frame > 0 {
            also += &format!(", {} for the frame's buffers", fmt(self.frame));
        }
        Err(Diagnostic::global(
            Code::BudgetMemory,
            format!(
                "drawing the model needs about {} ({} triangles and {} vertices counting every instance{also}), \
                 more than --max-memory {max}",
                fmt(total),
                self.tris,
                self.verts,
            ),
        )
        .with_help(if self.textures > 0 {
            "raise --max-memory if the machine has the memory; a smaller --size keeps less of each texture"
        } else {
            "raise --max-memory if the machine has the memory"
        }))
    }
}

/// Triangles and vertices the scene draws, counting every instance, from the accessors'
/// counts alone. Memoised per node, so a node shared by many parents is counted once and
/// multiplied, never walked once per path to it.
fn scene_counts(doc: &gltf::Document, roots: &[gltf::Node]) -> Result<(u64, u64), Diagnostic> {
    let mut memo = vec![None; doc.nodes().count()];
    let accessors: Vec<u64> = doc.accessors().map(|a| a.count() as u64).collect();
    let mut total = (0u64, 0u64);
    for r in roots {
        let (t, v) = node_counts(&accessors, r, 0, &mut memo)?;
        total = (total.0.saturating_add(t), total.1.saturating_add(v));
    }
    Ok(total)
}

fn node_counts(
    accessors: &[u64],
    node: &gltf::Node,
    depth: usize,
    memo: &mut [Option<(u64, u64)>],
) -> Result<(u64, u64), Diagnostic> {
    if depth > MAX_DEPTH {
        return Err(err(format!("the node hierarchy is deeper than {MAX_DEPTH} (a cycle?)")));
    }
    if let Some(c) = memo[node.index()] {
        return Ok(c);
    }
    let copies = match node.extension_value(INSTANCING) {
        Some(ext) => instance_count(accessors, ext),
        None => 1,
    };
    let (mut tris, mut verts) = (0u64, 0u64);
    for p in node.mesh().iter().flat_map(|m| m.primitives()) {
        let (t, v) = primitive_counts(&p);
        tris = tris.saturating_add(t.saturating_mul(copies));
        verts = verts.saturating_add(v.saturating_mul(copies));
    }
    for c in node.children() {
        let (t, v) = node_counts(accessors, &c, depth + 1, memo)?;
        (tris, verts) = (tris.saturating_add(t), verts.saturating_add(v));
    }
    memo[node.index()] = Some((tris, verts));
    Ok((tris, verts))
}

/// The number of instances an `EXT_mesh_gpu_instancing` object draws: the largest count of
/// its attributes' accessors (`accessors` holds every accessor's count; that they agree is
/// checked when they are read).
fn instance_count(accessors: &[u64], ext: &serde_json::Value) -> u64 {
    let Some(attributes) = ext.get("attributes").and_then(|a| a.as_object()) else { return 0 };
    attributes
        .values()
        .filter_map(|v| v.as_u64().and_then(|i| usize::try_from(i).ok()).and_then(|i| accessors.get(i).copied()))
        .max()
        .unwrap_or(0)
}

/// Triangles and vertices one copy of a primitive adds.
fn primitive_counts(p: &gltf::Primitive) -> (u64, u64) {
    use gltf::mesh::Mode;
    let Some(pos) = p.get(&gltf::Semantic::Positions) else { return (0, 0) };
    let corners = p.indices().map_or(pos.count(), |a| a.count()) as u64;
    let tris = match p.mode() {
        Mode::Triangles => corners / 3,
        Mode::TriangleStrip | Mode::TriangleFan => corners.saturating_sub(2),
        _ => return (0, 0),
    };
    (tris, pos.count() as u64)
}

/// The file's materials (and the glTF default material last) and the textures they use,
/// each decoded once.
fn read_materials(
    doc: &gltf::Document,
    reader: &Reader,
    files: Option<(&Path, &ReadPolicy)>,
    texture_side: u32,
    memory: &mut MemoryUse,
) -> Result<(Vec<Material>, Vec<Texture>), Diagnostic> {
    let mut textures = Vec::new();
    let mut image_slot = vec![None; doc.images().count()];
    let mut texture_of = |info_texture: gltf::Texture| -> Result<u32, Diagnostic> {
        let image = info_texture.source();
        if let Some(t) = image_slot[image.index()] {
            return Ok(t);
        }
        let bytes = match image.source() {
            gltf::image::Source::View { view, .. } => reader.view(&view)?.to_vec(),
            gltf::image::Source::Uri { uri, .. } => load_uri(uri, files)?,
        };
        textures.push(decode_texture(bytes, image.index(), texture_side, memory)?);
        let slot = (textures.len() - 1) as u32;
        image_slot[image.index()] = Some(slot);
        Ok(slot)
    };
    let mut materials = Vec::with_capacity(doc.materials().count() + 1);
    for m in doc.materials() {
        let pbr = m.pbr_metallic_roughness();
        let base_texture = pbr.base_color_texture().map(|i| texture_of(i.texture())).transpose()?;
        let mr_texture = pbr.metallic_roughness_texture().map(|i| texture_of(i.texture())).transpose()?;
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        let base = pbr.base_color_factor();
        let emissive = m.emissive_factor();
        if !finite(&base)
            || !finite(&emissive)
            || !pbr.metallic_factor().is_finite()
            || !pbr.roughness_factor().is_finite()
        {
            return Err(err(format!("material {} has a non-finite factor", m.index().unwrap_or(0))));
        }
        materials.push(Material {
            name: m.name().unwrap_or("").to_string(),
            base_color: Vec4::from(base).clamp(Vec4::ZERO, Vec4::ONE),
            base_texture,
            metallic: pbr.metallic_factor().clamp(0.0, 1.0),
            roughness: pbr.roughness_factor().clamp(0.0, 1.0),
            mr_texture,
            emissive: Vec3::from(emissive).clamp(Vec3::ZERO, Vec3::splat(16.0)),
            blend: matches!(m.alpha_mode(), gltf::material::AlphaMode::Blend),
            cutoff: match m.alpha_mode() {
                gltf::material::AlphaMode::Mask => Some(m.alpha_cutoff().unwrap_or(0.5)),
                _ => None,
            },
            double_sided: m.double_sided(),
        });
    }
    // The glTF default material, for primitives without one.
    materials.push(Material::default());
    Ok((materials, textures))
}

/// Expands the node hierarchy from `roots` into `model`: every instance's triangles in
/// world space, each with its material and its part (the name of the nearest named node
/// above it, with that node's `extras.source`).
fn walk<'a>(
    doc: &'a gltf::Document,
    reader: &Reader,
    roots: Vec<gltf::Node<'a>>,
    model: &mut Model,
) -> Result<(), Diagnostic> {
    let default_material = (model.materials.len() - 1) as u32;
    let mut part_ids: std::collections::HashMap<super::Part, u32> = std::collections::HashMap::new();
    let mut stack: Vec<(gltf::Node, Mat4, usize, Option<u32>)> =
        roots.into_iter().rev().map(|n| (n, Mat4::IDENTITY, 0, None)).collect();
    while let Some((node, parent, depth, inherited)) = stack.pop() {
        if depth > MAX_DEPTH {
            return Err(err(format!("the node hierarchy is deeper than {MAX_DEPTH} (a cycle?)")));
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if !world.is_finite() {
            return Err(err(format!("node {} has a non-finite transform", node.index())));
        }
        let part = match node_part(&node) {
            Some(p) => Some(*part_ids.entry(p.clone()).or_insert_with(|| {
                model.parts.push(p);
                (model.parts.len() - 1) as u32
            })),
            None => inherited,
        };
        if let Some(mesh) = node.mesh() {
            let worlds = match node.extension_value(INSTANCING) {
                Some(ext) => instances(doc, reader, node.index(), ext)?.into_iter().map(|m| world * m).collect(),
                None => vec![world],
            };
            if worlds.iter().any(|w| !w.is_finite()) {
                return Err(err(format!("node {} has a non-finite instance transform", node.index())));
            }
            let part = part.unwrap_or_else(|| {
                model.parts.push(super::Part { name: format!("node {}", node.index()), source: None });
                (model.parts.len() - 1) as u32
            });
            for p in mesh.primitives() {
                let material = p.material().index().map_or(default_material, |i| i as u32);
                add_primitive(model, reader, &p, &worlds, (material, part))?;
            }
        }
        for c in node.children().collect::<Vec<_>>().into_iter().rev() {
            stack.push((c, world, depth + 1, part));
        }
    }
    Ok(())
}

/// The part a named node stands for: its name (fnt writes the label, or the rule's name)
/// and the `source` of its `extras` (fnt writes `file:line` of the rule).
fn node_part(node: &gltf::Node) -> Option<super::Part> {
    let name = node.name().filter(|n| !n.is_empty())?;
    let source = node.extras().as_ref().and_then(|raw| {
        let v: serde_json::Value = serde_json::from_str(raw.get()).ok()?;
        v.get("source")?.as_str().map(str::to_string)
    });
    Some(super::Part { name: name.to_string(), source })
}

/// The extension whose instances are drawn.
const INSTANCING: &str = "EXT_mesh_gpu_instancing";

/// The local matrices of the instances of node `node`, from its `EXT_mesh_gpu_instancing`
/// object `ext`: every attribute an accessor of one count, TRANSLATION and SCALE of three
/// components, ROTATION of four (a quaternion, made unit).
fn instances(
    doc: &gltf::Document,
    reader: &Reader,
    node: usize,
    ext: &serde_json::Value,
) -> Result<Vec<Mat4>, Diagnostic> {
    let bad = |what: &str| err(format!("node {node}'s {INSTANCING} {what}"));
    let attributes = ext.get("attributes").and_then(|a| a.as_object()).ok_or_else(|| bad("has no attributes"))?;
    let read = |name: &str, dims: usize| -> Result<Option<Vec<[f32; 4]>>, Diagnostic> {
        let Some(v) = attributes.get(name) else { return Ok(None) };
        let acc = v
            .as_u64()
            .and_then(|i| usize::try_from(i).ok())
            .and_then(|i| doc.accessors().nth(i))
            .ok_or_else(|| bad(&format!("{name} is not an accessor of the file")))?;
        let n = match acc.dimensions() {
            Dimensions::Vec3 => 3,
            Dimensions::Vec4 => 4,
            _ => 0,
        };
        if n != dims {
            return Err(bad(&format!("{name} is not a VEC{dims} accessor")));
        }
        if acc.count() > MAX_TRIANGLES {
            return Err(bad(&format!("{name} has more than {MAX_TRIANGLES} instances")));
        }
        reader.floats(&acc).map(Some)
    };
    let t = read("TRANSLATION", 3)?;
    let r = read("ROTATION", 4)?;
    let s = read("SCALE", 3)?;
    let counts: Vec<usize> = [&t, &r, &s].iter().filter_map(|a| a.as_ref().map(Vec::len)).collect();
    let Some(&count) = counts.first() else { return Err(bad("has none of TRANSLATION, ROTATION, SCALE")) };
    if counts.iter().any(|&c| c != count) {
        return Err(bad("has attributes of different counts"));
    }
    let mut out = Vec::with_capacity(count);
    for i in 0..count {
        let translation = t.as_ref().map_or(Vec3::ZERO, |t| Vec3::new(t[i][0], t[i][1], t[i][2]));
        let rotation = match &r {
            Some(r) => {
                let q = Vec4::from(r[i]).try_normalize();
                glam::Quat::from_vec4(q.ok_or_else(|| bad(&format!("has a zero rotation at instance {i}")))?)
            }
            None => glam::Quat::IDENTITY,
        };
        let scale = s.as_ref().map_or(Vec3::ONE, |s| Vec3::new(s[i][0], s[i][1], s[i][2]));
        out.push(Mat4::from_scale_rotation_translation(scale, rotation, translation));
    }
    Ok(out)
}

struct Reader<'a> {
    buffers: &'a [Vec<u8>],
}

impl Reader<'_> {
    fn view(&self, view: &gltf::buffer::View) -> Result<&[u8], Diagnostic> {
        let data = &self.buffers[view.buffer().index()];
        let (start, len) = (view.offset(), view.length());
        start
            .checked_add(len)
            .and_then(|end| data.get(start..end))
            .ok_or_else(|| err(format!("bufferView {} lies outside its buffer", view.index())))
    }

    /// The elements of `acc` as up to four floats each (normalized integers are mapped to
    /// 0..1 or -1..1 as the spec says).
    fn floats(&self, acc: &gltf::Accessor) -> Result<Vec<[f32; 4]>, Diagnostic> {
        let n = match acc.dimensions() {
            Dimensions::Scalar => 1,
            Dimensions::Vec2 => 2,
            Dimensions::Vec3 => 3,
            Dimensions::Vec4 => 4,
            _ => return Err(err(format!("accessor {} is a matrix, not a vertex attribute", acc.index()))),
        };
        let ty = acc.data_type();
        let (bytes, stride) = self.elements(acc, n * ty.size())?;
        let norm = acc.normalized();
        let mut out = Vec::with_capacity(acc.count());
        for i in 0..acc.count() {
            let e = &bytes[i * stride..];
            let mut v = [0.0, 0.0, 0.0, 1.0];
            for (k, slot) in v.iter_mut().enumerate().take(n) {
                let c = &e[k * ty.size()..];
                *slot = match ty {
                    DataType::F32 => f32::from_le_bytes([c[0], c[1], c[2], c[3]]),
                    DataType::U8 if norm => c[0] as f32 / 255.0,
                    DataType::U8 => c[0] as f32,
                    DataType::I8 if norm => (c[0] as i8 as f32 / 127.0).max(-1.0),
                    DataType::I8 => c[0] as i8 as f32,
                    DataType::U16 if norm => u16::from_le_bytes([c[0], c[1]]) as f32 / 65535.0,
                    DataType::U16 => u16::from_le_bytes([c[0], c[1]]) as f32,
                    DataType::I16 if norm => (i16::from_le_bytes([c[0], c[1]]) as f32 / 32767.0).max(-1.0),
                    DataType::I16 => i16::from_le_bytes([c[0], c[1]]) as f32,
                    DataType::U32 => u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f32,
                };
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(err(format!("accessor {} holds a non-finite number", acc.index())));
            }
            out.push(v);
        }
        Ok(out)
    }

    fn indices(&self, acc: &gltf::Accessor, vertices: usize) -> Result<Vec<u32>, Diagnostic> {
        if acc.dimensions() != Dimensions::Scalar {
            return Err(err(format!("index accessor {} is not scalar", acc.index())));
        }
        let ty = acc.data_type();
        let (bytes, stride) = self.elements(acc, ty.size())?;
        let mut out = Vec::with_capacity(acc.count());
        for i in 0..acc.count() {
            let c = &bytes[i * stride..];
            let v = match ty {
                DataType::U8 => c[0] as u32,
                DataType::U16 => u16::from_le_bytes([c[0], c[1]]) as u32,
                DataType::U32 => u32::from_le_bytes([c[0], c[1], c[2], c[3]]),
                _ => return Err(err(format!("index accessor {} is not of an unsigned integer type", acc.index()))),
            };
            if v as usize >= vertices {
                return Err(err(format!("index {v} in accessor {} is past the {vertices} vertices", acc.index())));
            }
            out.push(v);
        }
        Ok(out)
    }

    /// The bytes from the accessor's first element on and the stride, after checking that
    /// all `count` elements of `size` bytes lie inside the view.
    fn elements(&self, acc: &gltf::Accessor, size: usize) -> Result<(&[u8], usize), Diagnostic> {
        if acc.sparse().is_some() {
            return Err(err(format!("accessor {} is sparse (not supported)", acc.index())));
        }
        let Some(view) = acc.view() else {
            return Err(err(format!("accessor {} has no bufferView (not supported)", acc.index())));
        };
        let data = self.view(&view)?;
        let stride = view.stride().unwrap_or(size);
        if stride < size {
            return Err(err(format!("bufferView {} has a stride smaller than its elements", view.index())));
        }
        let count = acc.count();
        let fits = count == 0
            || (count - 1)
                .checked_mul(stride)
                .and_then(|x| x.checked_add(size))
                .and_then(|x| x.checked_add(acc.offset()))
                .is_some_and(|end| end <= data.len());
        if !fits {
            return Err(err(format!("accessor {} reads past the end of bufferView {}", acc.index(), view.index())));
        }
        // With no elements nothing above bounds the offset.
        let rest = data.get(acc.offset()..).ok_or_else(|| {
            err(format!("accessor {} starts past the end of bufferView {}", acc.index(), view.index()))
        })?;
        Ok((rest, stride))
    }
}

fn add_primitive(
    model: &mut Model,
    reader: &Reader,
    p: &gltf::Primitive,
    worlds: &[Mat4],
    (material, part): (u32, u32),
) -> Result<(), Diagnostic> {
    use gltf::mesh::Mode;
    let Some(pos_acc) = p.get(&gltf::Semantic::Positions) else { return Ok(()) };
    let mode = p.mode();
    if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
        return Ok(()); // points and lines have no surface to shade
    }
    let count = pos_acc.count();
    let corners = p.indices().map_or(count, |a| a.count());
    let tris_here = match mode {
        Mode::Triangles => corners / 3,
        _ => corners.saturating_sub(2),
    };
    let copies = worlds.len();
    let too_many = tris_here.checked_mul(copies).is_none_or(|t| model.tris.len() + t > MAX_TRIANGLES)
        || count.checked_mul(copies).is_none_or(|v| model.positions.len() + v > 3 * MAX_TRIANGLES);
    if too_many {
        return Err(err(format!("the model has more than {MAX_TRIANGLES} triangles, too many to render")));
    }
    let positions = reader.floats(&pos_acc)?;
    let normals = p.get(&gltf::Semantic::Normals).map(|a| reader.floats(&a)).transpose()?;
    let uvs = p.get(&gltf::Semantic::TexCoords(0)).map(|a| reader.floats(&a)).transpose()?;
    let colours = p.get(&gltf::Semantic::Colors(0)).map(|a| reader.floats(&a)).transpose()?;
    for (name, len) in [("NORMAL", normals.as_ref()), ("TEXCOORD_0", uvs.as_ref()), ("COLOR_0", colours.as_ref())]
        .iter()
        .filter_map(|(n, v)| v.map(|v| (n, v.len())))
    {
        if len != count {
            return Err(err(format!("a primitive's {name} has {len} elements but POSITION has {count}")));
        }
    }
    let indices = match p.indices() {
        Some(a) => reader.indices(&a, count)?,
        None => (0..count as u32).collect(),
    };
    let mut tris: Vec<[u32; 3]> = Vec::with_capacity(tris_here);
    match mode {
        Mode::Triangles => tris.extend(indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]])),
        Mode::TriangleStrip => {
            for i in 0..indices.len().saturating_sub(2) {
                let t = [indices[i], indices[i + 1], indices[i + 2]];
                tris.push(if i % 2 == 0 { t } else { [t[1], t[0], t[2]] });
            }
        }
        _ => {
            for i in 1..indices.len().saturating_sub(1) {
                tris.push([indices[0], indices[i], indices[i + 1]]);
            }
        }
    }
    for &world in worlds {
        place(model, &positions, normals.as_deref(), uvs.as_deref(), colours.as_deref(), &tris, world, material);
    }
    model.tri_part.resize(model.tris.len(), part);
    Ok(())
}

/// Appends one copy of a decoded primitive under `world`.
#[allow(clippy::too_many_arguments)]
fn place(
    model: &mut Model,
    positions: &[[f32; 4]],
    normals: Option<&[[f32; 4]]>,
    uvs: Option<&[[f32; 4]]>,
    colours: Option<&[[f32; 4]]>,
    tris: &[[u32; 3]],
    world: Mat4,
    material: u32,
) {
    let count = positions.len();
    // A mirroring transform turns the front faces clockwise (glTF 3.7.2.1): swap so that
    // counter-clockwise in world space is always the front.
    let mirror = world.determinant() < 0.0;
    let normal_matrix = Mat3::from_mat4(world).inverse().transpose();
    let base = model.positions.len() as u32;
    for v in positions {
        model.positions.push(world.transform_point3(Vec3::new(v[0], v[1], v[2])));
    }
    match normals {
        Some(ns) => {
            for n in ns {
                let n = normal_matrix * Vec3::new(n[0], n[1], n[2]);
                model.normals.push(n.try_normalize().unwrap_or(Vec3::ZERO));
            }
        }
        // Zero normals make the shader use the face normal.
        None => model.normals.extend(std::iter::repeat_n(Vec3::ZERO, count)),
    }
    match uvs {
        Some(uv) => model.uvs.extend(uv.iter().map(|u| Vec2::new(u[0], u[1]))),
        None => model.uvs.extend(std::iter::repeat_n(Vec2::ZERO, count)),
    }
    match colours {
        Some(c) => model.colours.extend(c.iter().map(|c| Vec4::from(*c))),
        None => model.colours.extend(std::iter::repeat_n(Vec4::ONE, count)),
    }
    for t in tris {
        let t = if mirror { [t[0], t[2], t[1]] } else { *t };
        model.tris.push([base + t[0], base + t[1], base + t[2]]);
        model.tri_material.push(material);
    }
}

/// Decodes image `index` (`bytes`, a PNG or JPEG) as `fnt build` checks images
/// ([`crate::geom::image_file`]), after charging `memory` for what is kept of it: at most
/// `side` texels on a side (see [`Texture::with_max_side`]), and its mip chain.
fn decode_texture(bytes: Vec<u8>, index: usize, side: u32, memory: &mut MemoryUse) -> Result<Texture, Diagnostic> {
    use crate::geom::image_file;
    let bad = |e: String| err(format!("image {index} {e}"));
    let img = image_file::probe(&format!("image {index}"), bytes.into()).map_err(bad)?;
    let (w, h) = Texture::kept_size(img.width, img.height, side);
    // A mip chain is a third more than its top level.
    memory.charge_texture(w as u64 * h as u64 * 4 * 4 / 3)?;
    let rgba = image_file::decode_rgba(&img).map_err(bad)?;
    Ok(Texture::with_max_side(rgba.width(), rgba.height(), rgba.into_raw(), side))
}

/// The bytes a buffer or image URI names: a `data:` URI, or a path relative to the model's
/// folder that the read policy allows (so `../x` or a symlink is judged by where it leads,
/// as for `fnt build`'s assets).
fn load_uri(uri: &str, files: Option<(&Path, &ReadPolicy)>) -> Result<Vec<u8>, Diagnostic> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (head, data) = rest.split_once(',').ok_or_else(|| err("a data: URI has no comma"))?;
        if !head.ends_with(";base64") {
            return Err(err("only base64 data: URIs are supported"));
        }
        return base64(data).ok_or_else(|| err("a data: URI is not valid base64"));
    }
    let Some((dir, policy)) = files else {
        return Err(err(format!("the file refers to `{uri}`, but embedded data has no folder to read it from")));
    };
    let rel = uri_path(uri).map_err(|why| err(format!("refusing the URI `{uri}`: {why}")))?;
    let path = dir.join(rel);
    policy.read(&path).map(|(_, bytes)| bytes).map_err(|e| refused(&path, &e))
}

/// A URI as a file path: percent-decoded (before the policy sees it, so `%2e%2e/` is the
/// `../` it stands for), with no scheme, backslash or NUL. Where it leads is for the read
/// policy to judge.
fn uri_path(uri: &str) -> Result<PathBuf, &'static str> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes.get(i + 1..i + 3).and_then(|h| std::str::from_utf8(h).ok());
            let b = hex.and_then(|h| u8::from_str_radix(h, 16).ok()).ok_or("a bad percent escape")?;
            out.push(b);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    let s = String::from_utf8(out).map_err(|_| "not UTF-8 after decoding")?;
    if s.is_empty() || s.contains('\0') || s.contains('\\') {
        return Err("an empty name, a NUL or a backslash");
    }
    if s.split('/').next().is_some_and(|first| first.contains(':')) {
        return Err("only files are read, not URLs");
    }
    Ok(PathBuf::from(s))
}

fn base64(s: &str) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(s.len() / 4 * 3);
    let (mut acc, mut bits) = (0u32, 0u32);
    for c in s.bytes() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            b'=' | b'\n' | b'\r' | b' ' => continue,
            _ => return None,
        } as u32;
        acc = (acc << 6) | v;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uris_are_decoded_and_urls_refused() {
        assert_eq!(uri_path("tex%20a.png").unwrap(), PathBuf::from("tex a.png"));
        assert_eq!(uri_path("a/%2E%2E/b").unwrap(), PathBuf::from("a/../b"));
        assert!(uri_path("sub/a.bin").is_ok());
        for bad in ["http://x/a.png", "file:///a", "C:/a", "a\\b", "%zz", "a%00b", ""] {
            assert!(uri_path(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn uris_stay_inside_the_read_root() {
        let d = std::env::temp_dir().join(format!("fnt-render-uris-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("model/sub")).unwrap();
        std::fs::write(d.join("secret.bin"), [7u8; 4]).unwrap();
        std::fs::write(d.join("model/sub/ok.bin"), [7u8; 4]).unwrap();
        let policy = ReadPolicy::new(&d.join("model"), 1 << 20).unwrap();
        let files = Some((d.join("model"), &policy));
        let files = files.as_ref().map(|(p, pol)| (p.as_path(), *pol));
        assert_eq!(load_uri("sub/ok.bin", files).unwrap(), [7u8; 4]);
        assert_eq!(load_uri("sub/%2e%2e/sub/ok.bin", files).unwrap(), [7u8; 4]);
        let abs = d.join("secret.bin").to_string_lossy().into_owned();
        for bad in ["../secret.bin", "%2e%2e/secret.bin", "sub/../../secret.bin", abs.as_str(), "/etc/passwd"] {
            let e = load_uri(bad, files).unwrap_err();
            assert!(e.message.contains("outside the folder fnt may read"), "{bad}: {}", e.message);
        }
        let mut wide = ReadPolicy::new(&d.join("model"), 1 << 20).unwrap();
        wide.allow(&d).unwrap();
        assert!(load_uri("../secret.bin", Some((&d.join("model"), &wide))).is_ok());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn base64_decodes() {
        assert_eq!(base64("aGVsbG8=").unwrap(), b"hello");
        assert!(base64("a$").is_none());
    }

    #[test]
    fn garbage_is_an_error() {
        assert!(from_bytes(b"not a gltf", None).is_err());
        assert!(from_bytes(b"glTF\x02\0\0\0\xff\xff\xff\xff", None).is_err());
    }
}
