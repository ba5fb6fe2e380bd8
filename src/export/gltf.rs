//! The glTF 2.0 document: turns a [`Scene`] into a `gltf_json::Root` plus one binary buffer.
//!
//! This module owns the layout and the mapping from scene to glTF: one glTF node per
//! reachable scene node, one glTF mesh (with one primitive) per distinct (mesh, material)
//! pair so that nodes drawing the same thing share it, accessors shared between the pairs of
//! one scene mesh, one bufferView per accessor (so no `byteStride`), every view 4-byte
//! aligned, materials, and one image + texture per distinct procedural texture. It also
//! does the `merge` mode (world transforms baked in, one mesh per material). Containers
//! (.glb / .gltf) and files are left to [`super`].
//!
//! Everything is iterated in index order or through `BTreeMap`s, so the output depends only
//! on the scene and the options.

use super::buffer::{Buffer, Fill};
use super::{ExportOptions, TextureMode, WriteStats};
use crate::diag::Diagnostic;
use crate::geom::image_file::ImageData;
use crate::geom::{texture, Mesh};
use crate::lang::codes::Code;
use crate::scene::{MaterialDef, Scene, SceneNode, TextureKind};
use glam::{Affine3A, Mat3A, Vec2, Vec3, Vec3A};
use gltf_json as json;
use json::validation::{Checked::Valid, USize64};
use rayon::prelude::*;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

/// Instances one task of a parallel loop handles at least: the loop costs a few
/// nanoseconds an instance, a task switch more.
const CHUNK: usize = 4096;

/// Code of diagnostics about a scene that cannot be written (a bug upstream, not the user's).
pub(crate) const CODE: Code = Code::Export;

/// The extension instanced nodes use.
pub(crate) const INSTANCING: &str = "EXT_mesh_gpu_instancing";

/// Where the texture PNGs go.
#[derive(Clone, Copy)]
pub(crate) enum Images<'a> {
    /// Into the binary buffer, referenced by bufferView.
    InBuffer,
    /// Into files `{prefix}.{kind}{variant}.{tag}.png` beside the main file, referenced by URI.
    Files {
        /// The main file's name, extension included.
        prefix: &'a str,
    },
}

/// A built document, not yet in a container.
pub(crate) struct Document<'s> {
    /// The JSON part. Its buffer (if any) has no URI yet.
    pub root: json::Root,
    /// The binary buffer, 4-byte aligned; empty when there is nothing binary. Its instance
    /// attributes are made from the scene as it is written.
    pub bin: Buffer<'s>,
    /// PNG files to write beside the main file (file name, bytes), for [`Images::Files`].
    pub image_files: Vec<(String, Arc<[u8]>)>,
    /// Counts; `bytes` is left 0 for the caller.
    pub stats: WriteStats,
}

fn err(message: String) -> Diagnostic {
    Diagnostic::global(CODE, message)
}

/// Builds the document for `scene`.
pub(crate) fn build<'s>(scene: &'s Scene, opts: &'s ExportOptions, images: Images) -> Result<Document<'s>, Diagnostic> {
    super::check_texture_size(opts)?;
    let (order, walk) = reachable(scene)?;
    // The nodes checked, and the pairs they draw, on the pool's threads.
    let pairs = checked_pairs(scene, &order)?;

    // The textures that can be used (a material whose meshes turn out to be all degenerate
    // is dropped later), encoded while the geometry is written.
    let keys: BTreeSet<(TextureKind, u32)> = pairs
        .iter()
        .copied()
        .filter(|&(m, _)| !scene.meshes[m as usize].is_empty())
        .filter_map(|(_, mat)| texture_key(&scene.materials[mat as usize], opts.textures))
        .collect();
    let keys: Vec<(TextureKind, u32)> = keys.into_iter().collect();
    let mut b = Builder::new(scene, opts);
    let size = opts.texture_size;
    let (pngs, built) = rayon::join(
        || match opts.cache.as_deref() {
            Some(cache) => cache.pngs(&keys, size),
            None => super::TextureCache::disabled().pngs(&keys, size),
        },
        || {
            if opts.merge {
                b.merged(&order)
            } else {
                b.instanced(&order, &walk, &pairs)
            }
        },
    );
    built?;
    b.finish(images, &keys, pngs)
}

/// Nodes of `order` one task checks at least.
const CHECK_CHUNK: usize = 16 * 1024;

/// The nodes reachable from the roots, in index order and in the order of a walk from the
/// roots (each node before its children, children in order), after checking that the
/// hierarchy is a forest (every index and child range in range, no node reached twice).
fn reachable(scene: &Scene) -> Result<(Vec<u32>, Vec<u32>), Diagnostic> {
    let n = scene.nodes.len();
    let mut seen = vec![false; n];
    let mut walk = Vec::with_capacity(n);
    let mut stack: Vec<(u32, Option<u32>)> = scene.roots.iter().rev().map(|&r| (r, None)).collect();
    while let Some((i, parent)) = stack.pop() {
        let Some(node) = scene.nodes.get(i as usize) else {
            return Err(match parent {
                None => err(format!("root node {i} does not exist (the scene has {n} nodes)")),
                Some(p) => err(format!("node {p} has a child {i} that does not exist (the scene has {n} nodes)")),
            });
        };
        if std::mem::replace(&mut seen[i as usize], true) {
            return Err(err(format!(
                "node {i} (`{}`) is reached twice: it has more than one parent, or is in a cycle",
                scene.name(node)
            )));
        }
        let range = node.children;
        if (range.start as usize).saturating_add(range.len as usize) > scene.child_ids.len() {
            return Err(err(format!(
                "node {i} (`{}`) has children at {}..+{} of a child list of {} ids",
                scene.name(node),
                range.start,
                range.len,
                scene.child_ids.len()
            )));
        }
        walk.push(i);
        stack.extend(scene.children(node).iter().rev().map(|&c| (c, Some(i))));
    }
    let order =
        if walk.len() == n { (0..n as u32).collect() } else { (0..n as u32).filter(|&i| seen[i as usize]).collect() };
    Ok((order, walk))
}

/// Checks transforms and mesh/material indices of the nodes that will be written, a chunk
/// of `order` per task (the error is the first bad node's, for any number of threads), and
/// returns the distinct (mesh, material) pairs they draw, sorted.
fn checked_pairs(scene: &Scene, order: &[u32]) -> Result<Vec<(u32, u32)>, Diagnostic> {
    let chunks: Vec<Result<Vec<(u32, u32)>, Diagnostic>> = order
        .par_chunks(CHECK_CHUNK)
        .map(|chunk| {
            check_nodes(scene, chunk)?;
            // Runs of one pair are common: only a new pair is hashed.
            let mut seen: std::collections::HashSet<(u32, u32), foldhash::fast::RandomState> = Default::default();
            let mut last = None;
            let mut pairs = Vec::new();
            for &i in chunk {
                let Some(p) = scene.nodes[i as usize].mesh else { continue };
                if last != Some(p) && seen.insert(p) {
                    pairs.push(p);
                }
                last = Some(p);
            }
            Ok(pairs)
        })
        .collect();
    let mut pairs = Vec::new();
    for chunk in chunks {
        pairs.extend(chunk?);
    }
    pairs.sort_unstable();
    pairs.dedup();
    Ok(pairs)
}

/// Checks transforms and mesh/material indices of the nodes `order`.
fn check_nodes(scene: &Scene, order: &[u32]) -> Result<(), Diagnostic> {
    for &i in order {
        let node = &scene.nodes[i as usize];
        let finite = node.translation.is_finite() && node.rotation.is_finite() && node.scale.is_finite();
        if !finite {
            return Err(err(format!("node {i} (`{}`) has a non-finite transform", scene.name(node))));
        }
        if node.rotation.length_squared() < 1e-12 {
            return Err(err(format!("node {i} (`{}`) has a zero rotation quaternion", scene.name(node))));
        }
        if let Some(s) = node.source.filter(|&s| s as usize >= scene.sources.len()) {
            return Err(err(format!(
                "node {i} (`{}`) names source {s}, but the scene has {} sources",
                scene.name(node),
                scene.sources.len()
            )));
        }
        if let Some((m, mat)) = node.mesh {
            if m as usize >= scene.meshes.len() {
                return Err(err(format!(
                    "node {i} (`{}`) uses mesh {m}, but the scene has {} meshes",
                    scene.name(node),
                    scene.meshes.len()
                )));
            }
            if mat as usize >= scene.materials.len() {
                return Err(err(format!(
                    "node {i} (`{}`) uses material {mat}, but the scene has {} materials",
                    scene.name(node),
                    scene.materials.len()
                )));
            }
        }
    }
    Ok(())
}

/// Checks one mesh's invariants: one normal and one UV per vertex, whole triangles, indices
/// in range, finite numbers.
fn check_mesh(index: u32, mesh: &Mesh) -> Result<(), Diagnostic> {
    let n = mesh.positions.len();
    let bad = |what: String| Err(err(format!("mesh {index} {what}")));
    if mesh.normals.len() != n {
        return bad(format!("has {n} positions but {} normals", mesh.normals.len()));
    }
    if mesh.uvs.len() != n {
        return bad(format!("has {n} positions but {} UVs", mesh.uvs.len()));
    }
    if mesh.indices.len() % 3 != 0 {
        return bad(format!("has {} indices, which is not a whole number of triangles", mesh.indices.len()));
    }
    if let Some(&i) = mesh.indices.iter().find(|&&i| i as usize >= n) {
        return bad(format!("has index {i}, out of range for {n} vertices"));
    }
    if let Some(v) = mesh.positions.iter().position(|p| !p.is_finite()) {
        return bad(format!("has a non-finite position at vertex {v}"));
    }
    if let Some(v) = mesh.normals.iter().position(|p| !p.is_finite()) {
        return bad(format!("has a non-finite normal at vertex {v}"));
    }
    if let Some(v) = mesh.uvs.iter().position(|p| !p.is_finite()) {
        return bad(format!("has a non-finite UV at vertex {v}"));
    }
    Ok(())
}

fn degenerate(t: &[u32]) -> bool {
    t[0] == t[1] || t[1] == t[2] || t[0] == t[2]
}

/// Triangles that will be written: those whose three indices differ (the validator reports
/// the others, and they draw nothing).
fn drawn_triangles(mesh: &Mesh) -> usize {
    mesh.indices.chunks_exact(3).filter(|t| !degenerate(t)).count()
}

/// The accessors written for one scene mesh (or one merged mesh).
#[derive(Clone, Copy)]
struct Geometry {
    positions: json::Index<json::Accessor>,
    normals: json::Index<json::Accessor>,
    uvs: Option<json::Index<json::Accessor>>,
    indices: json::Index<json::Accessor>,
    triangles: usize,
}

fn accessor(
    view: json::Index<json::buffer::View>,
    count: usize,
    component: json::accessor::ComponentType,
    type_: json::accessor::Type,
) -> json::Accessor {
    json::Accessor {
        buffer_view: Some(view),
        byte_offset: None,
        count: USize64(count as u64),
        component_type: Valid(json::accessor::GenericComponentType(component)),
        extensions: None,
        extras: None,
        type_: Valid(type_),
        min: None,
        max: None,
        name: None,
        normalized: false,
        sparse: None,
    }
}

const F32: json::accessor::ComponentType = json::accessor::ComponentType::F32;

fn put_vec3(out: &mut [u8], v: Vec3) {
    out[0..4].copy_from_slice(&v.x.to_le_bytes());
    out[4..8].copy_from_slice(&v.y.to_le_bytes());
    out[8..12].copy_from_slice(&v.z.to_le_bytes());
}

/// A texture: its kind and (1-based) variant.
type TextureKey = (TextureKind, u32);

/// Which (kind, variant) a material's texture is, when textures are written.
fn texture_key(def: &MaterialDef, mode: TextureMode) -> Option<(TextureKind, u32)> {
    match mode {
        TextureMode::None => None,
        TextureMode::Embedded | TextureMode::External => def.texture,
    }
}

/// The image a material's base colour is, when textures are written.
fn image_of(def: &MaterialDef, mode: TextureMode) -> Option<&Arc<ImageData>> {
    match mode {
        TextureMode::None => None,
        TextureMode::Embedded | TextureMode::External => def.image.as_ref(),
    }
}

/// The identity of an image in the file: its name, then its content, so equal files are
/// written once and the order is the same on every run.
type ImageKey = (String, u64, usize);

fn image_key(img: &ImageData) -> ImageKey {
    (img.name.clone(), crate::geom::image_file::content_hash(&img.bytes), img.bytes.len())
}

/// The part of a side file's name an image gets: its name's letters and digits (the side
/// file rules want no dot or other sign there), `image` if none are left.
fn image_part(name: &str) -> String {
    let part: String = name.chars().filter(char::is_ascii_alphanumeric).take(40).collect();
    if part.is_empty() {
        "image".into()
    } else {
        part
    }
}

/// The average linear colour of an image: the tint used in [`TextureMode::None`]. An image
/// that does not decode (it was checked when the rule read it) tints nothing.
fn image_average(img: &ImageData) -> [f32; 3] {
    let Ok(rgba) = crate::geom::image_file::decode_rgba(img) else { return [1.0; 3] };
    let lut: Vec<f32> = (0..=255u8).map(srgb_to_linear).collect();
    let mut sum = [0.0f64; 3];
    for p in rgba.pixels() {
        for (s, &c) in sum.iter_mut().zip(&p.0[..3]) {
            *s += lut[c as usize] as f64;
        }
    }
    let n = (rgba.width() as f64 * rgba.height() as f64).max(1.0);
    sum.map(|s| (s / n) as f32)
}

/// Converts one sRGB-encoded channel to linear.
fn srgb_to_linear(c: u8) -> f32 {
    let c = c as f32 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The average linear colour of a texture, from a 16-pixel tile: the tint used in
/// [`TextureMode::None`].
fn average_colour(kind: TextureKind, variant: u32) -> [f32; 3] {
    let img = texture::base_color(kind, variant, 16);
    let mut sum = [0.0f64; 3];
    for p in img.pixels() {
        for (s, &c) in sum.iter_mut().zip(&p.0[..3]) {
            *s += srgb_to_linear(c) as f64;
        }
    }
    let n = (img.width() as f64 * img.height() as f64).max(1.0);
    sum.map(|s| (s / n) as f32)
}

fn percent_encode(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    for &b in name.as_bytes() {
        if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

/// Percent-encodes a file name for use as a relative URI.
pub(crate) fn uri_for(name: &str) -> String {
    percent_encode(name)
}

/// The file name of a texture written beside the main file `prefix` (its whole file name):
/// named by its content too, so that a new model never overwrites a side file an older
/// `.gltf` still refers to, and by the extension, so `k.glb` and `k.gltf` never share one.
pub(crate) fn image_file_name(prefix: &str, kind: TextureKind, variant: u32, png: &[u8]) -> String {
    format!("{prefix}.{}{variant}.{}.png", kind.name(), super::content_tag(png))
}

/// The nodes drawing with one material, for merging: (node, mesh) pairs, and the totals.
#[derive(Default)]
struct Group {
    nodes: Vec<(u32, u32)>,
    vertices: usize,
    triangles: usize,
}

struct Builder<'s> {
    scene: &'s Scene,
    opts: &'s ExportOptions,
    bin: Buffer<'s>,
    accessors: Vec<json::Accessor>,
    meshes: Vec<json::Mesh>,
    nodes: Vec<json::Node>,
    roots: Vec<json::Index<json::Node>>,
    /// Scene material index → glTF material index, for the materials in use.
    materials: BTreeMap<u32, u32>,
    stats: WriteStats,
    /// `extensionsUsed`.
    extensions_used: Vec<String>,
    /// The `extras` of each of the scene's sources met, by its index, made once (a model
    /// has a few dozen sources and can have millions of nodes).
    sources: Vec<Option<Box<serde_json::value::RawValue>>>,
}

impl<'s> Builder<'s> {
    fn new(scene: &'s Scene, opts: &'s ExportOptions) -> Builder<'s> {
        Builder {
            scene,
            opts,
            bin: Buffer::new(scene),
            accessors: Vec::new(),
            meshes: Vec::new(),
            nodes: Vec::new(),
            roots: Vec::new(),
            materials: BTreeMap::new(),
            stats: WriteStats::default(),
            extensions_used: Vec::new(),
            sources: vec![None; scene.sources.len()],
        }
    }

    /// The `extras` of a (checked) node: the rule that made it (`file:line`), if known.
    fn extras(&mut self, node: &SceneNode) -> Result<Option<Box<serde_json::value::RawValue>>, Diagnostic> {
        let (Some(i), Some(source)) = (node.source, self.scene.source(node)) else { return Ok(None) };
        let slot = &mut self.sources[i as usize];
        if slot.is_none() {
            *slot = Some(source_extras(source)?);
        }
        Ok(slot.clone())
    }

    fn textured(&self, material: u32) -> bool {
        let def = &self.scene.materials[material as usize];
        texture_key(def, self.opts.textures).is_some() || image_of(def, self.opts.textures).is_some()
    }

    /// Bytes the accessors of a mesh of `vertices` vertices and `triangles` drawn triangles
    /// take in the buffer.
    fn geometry_size(vertices: usize, triangles: usize, uvs: bool) -> usize {
        let index_size = if vertices < 65536 { 2 } else { 4 };
        vertices * if uvs { 32 } else { 24 } + (triangles * 3 * index_size).next_multiple_of(4)
    }

    /// Appends `count` fixed-size elements written by `fill` as one view, without a
    /// capacity check per element.
    fn elements<T>(
        &mut self,
        count: usize,
        size: usize,
        items: impl Iterator<Item = T>,
        target: Option<json::buffer::Target>,
        mut fill: impl FnMut(&mut [u8], T),
    ) -> json::Index<json::buffer::View> {
        let start = self.bin.len();
        let data = self.bin.data();
        let at = data.len();
        data.resize(at + count * size, 0);
        let mut written = 0;
        for (chunk, item) in data[at..].chunks_exact_mut(size).zip(items) {
            fill(chunk, item);
            written += 1;
        }
        debug_assert_eq!(written, count, "the iterator yields `count` items");
        self.bin.view(start, target)
    }

    /// POSITION: `count` points, with the min/max the validator requires.
    fn positions(&mut self, count: usize, points: impl Iterator<Item = Vec3>) -> json::Index<json::Accessor> {
        let mut min = Vec3::splat(f32::INFINITY);
        let mut max = Vec3::splat(f32::NEG_INFINITY);
        let view = self.elements(count, 12, points, Some(json::buffer::Target::ArrayBuffer), |out, p| {
            min = min.min(p);
            max = max.max(p);
            put_vec3(out, p);
        });
        let mut acc = accessor(view, count, F32, json::accessor::Type::Vec3);
        acc.min = Some(serde_json::json!([min.x, min.y, min.z]));
        acc.max = Some(serde_json::json!([max.x, max.y, max.z]));
        json::Index::push(&mut self.accessors, acc)
    }

    /// NORMAL: `count` normals, made unit.
    fn normals(&mut self, count: usize, normals: impl Iterator<Item = Vec3>) -> json::Index<json::Accessor> {
        let view = self.elements(count, 12, normals, Some(json::buffer::Target::ArrayBuffer), |out, n| {
            // Renormalise only what the validator would call non-unit, so good data passes
            // through bit for bit; a zero normal (degenerate face) becomes +Y.
            let n = if (n.length_squared() - 1.0).abs() > 1e-5 { n.try_normalize().unwrap_or(Vec3::Y) } else { n };
            put_vec3(out, n);
        });
        json::Index::push(&mut self.accessors, accessor(view, count, F32, json::accessor::Type::Vec3))
    }

    /// TEXCOORD_0: `count` UVs, v flipped (glTF's v axis points down the image, ours up).
    fn uvs(&mut self, count: usize, uvs: impl Iterator<Item = Vec2>) -> json::Index<json::Accessor> {
        let view = self.elements(count, 8, uvs, Some(json::buffer::Target::ArrayBuffer), |out, uv| {
            out[0..4].copy_from_slice(&uv.x.to_le_bytes());
            out[4..8].copy_from_slice(&(0.0 - uv.y).to_le_bytes());
        });
        json::Index::push(&mut self.accessors, accessor(view, count, F32, json::accessor::Type::Vec2))
    }

    /// Indices of `triangles` triangles over `vertices` vertices: u16 when they fit (below
    /// the primitive-restart value 65535), else u32.
    fn indices(
        &mut self,
        vertices: usize,
        triangles: usize,
        items: impl Iterator<Item = [u32; 3]>,
    ) -> json::Index<json::Accessor> {
        let target = Some(json::buffer::Target::ElementArrayBuffer);
        let (view, component) = if vertices < 65536 {
            let view = self.elements(triangles, 6, items, target, |out, t| {
                for (o, i) in out.chunks_exact_mut(2).zip(t) {
                    o.copy_from_slice(&(i as u16).to_le_bytes());
                }
            });
            (view, json::accessor::ComponentType::U16)
        } else {
            let view = self.elements(triangles, 12, items, target, |out, t| {
                for (o, i) in out.chunks_exact_mut(4).zip(t) {
                    o.copy_from_slice(&i.to_le_bytes());
                }
            });
            (view, json::accessor::ComponentType::U32)
        };
        json::Index::push(&mut self.accessors, accessor(view, triangles * 3, component, json::accessor::Type::Scalar))
    }

    /// The accessors of one checked scene mesh with `triangles` drawn triangles.
    fn geometry(&mut self, mesh: &Mesh, uvs: bool, triangles: usize) -> Geometry {
        let n = mesh.positions.len();
        let positions = self.positions(n, mesh.positions.iter().copied());
        let normals = self.normals(n, mesh.normals.iter().copied());
        let uvs = uvs.then(|| self.uvs(n, mesh.uvs.iter().copied()));
        let tris = mesh.indices.chunks_exact(3).filter(|t| !degenerate(t)).map(|t| [t[0], t[1], t[2]]);
        let indices = self.indices(n, triangles, tris);
        Geometry { positions, normals, uvs, indices, triangles }
    }

    /// The glTF material index of scene material `m`: provisional, in first-use order;
    /// [`Builder::finish`] renumbers the materials into scene order.
    fn material(&mut self, m: u32) -> json::Index<json::Material> {
        let next = self.materials.len() as u32;
        json::Index::new(*self.materials.entry(m).or_insert(next))
    }

    fn mesh(&mut self, name: String, geometry: Geometry, material: u32) -> json::Index<json::Mesh> {
        let mut attributes = BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), geometry.positions);
        attributes.insert(Valid(json::mesh::Semantic::Normals), geometry.normals);
        if let Some(uvs) = geometry.uvs {
            attributes.insert(Valid(json::mesh::Semantic::TexCoords(0)), uvs);
        }
        let material = self.material(material);
        self.stats.unique_triangles += geometry.triangles;
        json::Index::push(
            &mut self.meshes,
            json::Mesh {
                extensions: None,
                extras: None,
                name: Some(name),
                primitives: vec![json::mesh::Primitive {
                    attributes,
                    extensions: None,
                    extras: None,
                    indices: Some(geometry.indices),
                    material: Some(material),
                    mode: Valid(json::mesh::Mode::Triangles),
                    targets: None,
                }],
                weights: None,
            },
        )
    }

    /// One glTF node per scene node, meshes shared by (mesh, material) pair.
    fn instanced(&mut self, order: &[u32], walk: &[u32], used_pairs: &[(u32, u32)]) -> Result<(), Diagnostic> {
        let scene = self.scene;
        // The pairs in use, sorted, and which of their meshes need UVs.
        let mut pairs: BTreeMap<(u32, u32), Option<json::Index<json::Mesh>>> =
            used_pairs.iter().map(|&p| (p, None)).collect();
        let mut used: BTreeMap<u32, (bool, usize)> = BTreeMap::new(); // mesh → (needs UVs, drawn triangles)
        for &(m, mat) in pairs.keys() {
            let textured = self.textured(mat);
            let entry = used.entry(m).or_insert((false, 0));
            entry.0 |= textured;
        }
        let mut size = 0;
        for (&m, entry) in used.iter_mut() {
            let mesh = &scene.meshes[m as usize];
            check_mesh(m, mesh)?;
            entry.1 = drawn_triangles(mesh);
            if entry.1 > 0 {
                size += Self::geometry_size(mesh.vertex_count(), entry.1, entry.0);
            }
        }
        self.bin.data().reserve_exact(size);

        let mut geometry: BTreeMap<u32, Geometry> = BTreeMap::new();
        for (&m, &(uvs, triangles)) in &used {
            if triangles > 0 {
                geometry.insert(m, self.geometry(&scene.meshes[m as usize], uvs, triangles));
            }
        }
        for (&(m, mat), slot) in pairs.iter_mut() {
            if let Some(&g) = geometry.get(&m) {
                let name = format!("mesh{m}_{}", scene.materials[mat as usize].name);
                // Meshes drawn without texture have no UVs, so the primitive has none either.
                let g = Geometry { uvs: g.uvs.filter(|_| self.textured(mat)), ..g };
                *slot = Some(self.mesh(name, g, mat));
            }
        }

        // A pair has a glTF mesh when its scene mesh has triangles to write.
        let mut drawn = vec![false; scene.meshes.len()];
        for &m in geometry.keys() {
            drawn[m as usize] = true;
        }
        let plan = self
            .opts
            .instancing
            .min_uses()
            .map(|min| super::instancing::plan(scene, order, walk, min, |(m, _)| drawn[m as usize]));
        let kept: Vec<u32> = match &plan {
            Some(plan) => order.par_iter().with_min_len(CHUNK).copied().filter(|&i| !plan.gone[i as usize]).collect(),
            None => order.to_vec(),
        };
        let mut remap = vec![u32::MAX; scene.nodes.len()];
        for (new, &old) in kept.iter().enumerate() {
            remap[old as usize] = new as u32;
        }
        self.nodes.reserve_exact(kept.len() + plan.as_ref().map_or(0, |p| p.groups.len()));
        for &i in &kept {
            let node = &scene.nodes[i as usize];
            let mesh = node.mesh.and_then(|pair| pairs[&pair]);
            if let Some(mesh) = mesh {
                self.stats.triangles += self.meshes_triangles(mesh);
            }
            let rotation = node.rotation.normalize();
            let identity = rotation.xyz() == Vec3::ZERO;
            let children: Vec<json::Index<json::Node>> = scene
                .children(node)
                .iter()
                .filter(|&&c| remap[c as usize] != u32::MAX)
                .map(|&c| json::Index::new(remap[c as usize]))
                .collect();
            let extras = self.extras(node)?;
            self.nodes.push(json::Node {
                children: (!children.is_empty()).then_some(children),
                extras,
                mesh,
                name: (!scene.name(node).is_empty()).then(|| scene.name(node).to_string()),
                rotation: (!identity).then_some(json::scene::UnitQuaternion(rotation.to_array())),
                scale: (node.scale != Vec3::ONE).then_some(node.scale.to_array()),
                translation: (node.translation != Vec3::ZERO).then_some(node.translation.to_array()),
                ..Default::default()
            });
        }
        self.roots = scene
            .roots
            .iter()
            .filter(|&&r| remap[r as usize] != u32::MAX)
            .map(|&r| json::Index::new(remap[r as usize]))
            .collect();
        if let Some(plan) = plan {
            self.instancing_nodes(plan.groups, &pairs, &remap)?;
        }
        Ok(())
    }

    /// One node per instanced group, with `EXT_mesh_gpu_instancing`: the shapes' transforms
    /// in three views (all TRANSLATIONs, then the ROTATIONs and SCALEs of the groups that
    /// need them), one accessor per group and attribute, made from the scene when the
    /// buffer is written. Each node is named like its shapes, carries their source and
    /// hangs under their labelled ancestor (or is a root).
    fn instancing_nodes(
        &mut self,
        mut groups: Vec<super::instancing::Group>,
        pairs: &BTreeMap<(u32, u32), Option<json::Index<json::Mesh>>>,
        remap: &[u32],
    ) -> Result<(), Diagnostic> {
        if groups.is_empty() {
            return Ok(());
        }
        let scene = self.scene;
        let node_of = |i: &u32| &scene.nodes[*i as usize];
        // With the rotation on the node, every member has exactly it: no ROTATION accessor.
        let rotates: Vec<bool> = groups
            .iter()
            .map(|g| {
                g.rotation.is_none()
                    && g.members
                        .par_iter()
                        .with_min_len(CHUNK)
                        .any(|i| node_of(i).rotation.normalize().xyz() != Vec3::ZERO)
            })
            .collect();
        let scales: Vec<bool> = groups
            .iter()
            .map(|g| g.members.par_iter().with_min_len(CHUNK).any(|i| node_of(i).scale != Vec3::ONE))
            .collect();
        // The groups' members, kept by the buffer: the views are made from them as it is
        // written.
        let lists: Vec<usize> = groups.iter_mut().map(|g| self.bin.list(std::mem::take(&mut g.members))).collect();
        let all = vec![true; groups.len()];
        // Translations in the node's frame: rotated back (in f64, one rounding) when the
        // rotation is on the node.
        let t_view = self.member_view(&groups, &lists, &all, 12, |g| {
            let back = g.rotation.map(|q| glam::DQuat::from_array(q.to_array().map(f64::from)).inverse());
            Box::new(move |out: &mut [u8], n: &SceneNode| {
                let t = match back {
                    Some(b) => (b * n.translation.as_dvec3()).as_vec3(),
                    None => n.translation,
                };
                put_vec3(out, t)
            })
        });
        let r_view = rotates.contains(&true).then(|| {
            self.member_view(&groups, &lists, &rotates, 16, |_| {
                Box::new(|out: &mut [u8], n: &SceneNode| {
                    for (o, c) in out.chunks_exact_mut(4).zip(n.rotation.normalize().to_array()) {
                        o.copy_from_slice(&c.to_le_bytes());
                    }
                })
            })
        });
        let s_view = scales.contains(&true).then(|| {
            self.member_view(&groups, &lists, &scales, 12, |_| {
                Box::new(|out: &mut [u8], n: &SceneNode| put_vec3(out, n.scale))
            })
        });

        let (mut t_at, mut r_at, mut s_at) = (0usize, 0usize, 0usize);
        for ((g, &list), (&rotate, &scale)) in groups.iter().zip(&lists).zip(rotates.iter().zip(&scales)) {
            let len = self.bin.nodes(list).len();
            let mut attributes = serde_json::Map::new();
            let mut add = |name: &str, view, at: &mut usize, size: usize, type_| {
                let mut acc = accessor(view, len, F32, type_);
                acc.byte_offset = (*at > 0).then_some(USize64((*at * size) as u64));
                *at += len;
                let index = json::Index::push(&mut self.accessors, acc);
                attributes.insert(name.to_string(), serde_json::Value::from(index.value()));
            };
            add("TRANSLATION", t_view, &mut t_at, 12, json::accessor::Type::Vec3);
            if let (true, Some(view)) = (rotate, r_view) {
                add("ROTATION", view, &mut r_at, 16, json::accessor::Type::Vec4);
            }
            if let (true, Some(view)) = (scale, s_view) {
                add("SCALE", view, &mut s_at, 12, json::accessor::Type::Vec3);
            }
            let mesh = pairs[&g.pair].expect("only pairs with a mesh are instanced");
            self.stats.triangles += self.meshes_triangles(mesh) * len;
            let first = node_of(&self.bin.nodes(list)[0]);
            let extras = self.extras(first)?;
            let mut others = serde_json::Map::new();
            others.insert(INSTANCING.to_string(), serde_json::json!({ "attributes": attributes }));
            let index = json::Index::push(
                &mut self.nodes,
                json::Node {
                    extensions: Some(json::extensions::scene::Node { others }),
                    extras,
                    mesh: Some(mesh),
                    name: (!scene.name(first).is_empty()).then(|| scene.name(first).to_string()),
                    rotation: g.rotation.map(|q| json::scene::UnitQuaternion(q.to_array())),
                    ..Default::default()
                },
            );
            match g.parent {
                Some(p) => self.nodes[remap[p as usize] as usize].children.get_or_insert_with(Vec::new).push(index),
                None => self.roots.push(index),
            }
        }
        self.extensions_used.push(INSTANCING.to_string());
        Ok(())
    }

    /// One instance attribute of `size` bytes per member of the groups `need` selects, in
    /// a view of their own (no target: they are not vertex attributes), written by
    /// `fill_of(group)` when the buffer is written (see [`Buffer::members`]). `lists` are the
    /// groups' member lists in the buffer.
    fn member_view(
        &mut self,
        groups: &[super::instancing::Group],
        lists: &[usize],
        need: &[bool],
        size: usize,
        fill_of: impl Fn(&super::instancing::Group) -> Fill,
    ) -> json::Index<json::buffer::View> {
        let runs = groups.iter().zip(lists).zip(need).filter(|(_, &n)| n).map(|((g, &l), _)| (l, fill_of(g))).collect();
        self.bin.members(size, runs)
    }

    fn meshes_triangles(&self, mesh: json::Index<json::Mesh>) -> usize {
        let primitive = &self.meshes[mesh.value()].primitives[0];
        let indices = primitive.indices.expect("every primitive is indexed");
        self.accessors[indices.value()].count.0 as usize / 3
    }

    /// World transforms baked in; one mesh per material under a single root node. The
    /// transformed vertices are written straight into the buffer, attribute by attribute.
    fn merged(&mut self, order: &[u32]) -> Result<(), Diagnostic> {
        let scene = self.scene;
        // World transforms of the reachable nodes, parents before children.
        let mut world = vec![Affine3A::IDENTITY; scene.nodes.len()];
        let mut stack: Vec<(u32, Affine3A)> = scene.roots.iter().rev().map(|&r| (r, Affine3A::IDENTITY)).collect();
        while let Some((i, parent)) = stack.pop() {
            let node = &scene.nodes[i as usize];
            let local =
                Affine3A::from_scale_rotation_translation(node.scale, node.rotation.normalize(), node.translation);
            let w = parent * local;
            world[i as usize] = w;
            stack.extend(scene.children(node).iter().rev().map(|&c| (c, w)));
        }

        // Per material: the drawing nodes in index order, their vertices and triangles.
        let mut drawn: Vec<Option<usize>> = vec![None; scene.meshes.len()];
        let mut groups: BTreeMap<u32, Group> = BTreeMap::new();
        for &i in order {
            let Some((m, mat)) = scene.nodes[i as usize].mesh else {
                continue;
            };
            let mesh = &scene.meshes[m as usize];
            let triangles = match drawn[m as usize] {
                Some(t) => t,
                None => {
                    check_mesh(m, mesh)?;
                    *drawn[m as usize].insert(drawn_triangles(mesh))
                }
            };
            if triangles == 0 {
                continue;
            }
            let g = groups.entry(mat).or_default();
            g.nodes.push((i, m));
            g.vertices += mesh.vertex_count();
            g.triangles += triangles;
        }
        let size: usize =
            groups.iter().map(|(&mat, g)| Self::geometry_size(g.vertices, g.triangles, self.textured(mat))).sum();
        self.bin.data().reserve_exact(size);

        let mut children = Vec::with_capacity(groups.len());
        for (&mat, group) in &groups {
            let Group { nodes, vertices, triangles } = group;
            let (vertices, triangles) = (*vertices, *triangles);
            let world = &world;
            let mesh_of = |m: u32| &scene.meshes[m as usize];
            let positions = self.positions(
                vertices,
                nodes.iter().flat_map(|&(i, m)| {
                    let w = world[i as usize];
                    mesh_of(m).positions.iter().map(move |p| w.transform_point3(*p))
                }),
            );
            let normals = self.normals(
                vertices,
                nodes.iter().flat_map(|&(i, m)| {
                    let (nm, _) = normal_matrix(&world[i as usize]);
                    mesh_of(m).normals.iter().map(move |n| Vec3::from(nm * Vec3A::from(*n)))
                }),
            );
            let uvs = self
                .textured(mat)
                .then(|| self.uvs(vertices, nodes.iter().flat_map(|&(_, m)| mesh_of(m).uvs.iter().copied())));
            let mut base = 0u32;
            let tris = nodes.iter().flat_map(|&(i, m)| {
                let (_, flip) = normal_matrix(&world[i as usize]);
                let b = base;
                base += mesh_of(m).vertex_count() as u32;
                mesh_of(m).indices.chunks_exact(3).filter(|t| !degenerate(t)).map(move |t| {
                    if flip {
                        [b + t[0], b + t[2], b + t[1]]
                    } else {
                        [b + t[0], b + t[1], b + t[2]]
                    }
                })
            });
            let indices = self.indices(vertices, triangles, tris);
            let g = Geometry { positions, normals, uvs, indices, triangles };
            let name = scene.materials[mat as usize].name.clone();
            let mesh = self.mesh(name.clone(), g, mat);
            self.stats.triangles += triangles;
            children.push(json::Index::push(
                &mut self.nodes,
                json::Node { mesh: Some(mesh), name: Some(name), ..Default::default() },
            ));
        }
        let name = match scene.roots.as_slice() {
            [only] if !scene.name(&scene.nodes[*only as usize]).is_empty() => {
                scene.name(&scene.nodes[*only as usize]).to_string()
            }
            _ => "scene".to_string(),
        };
        let root = json::Index::push(
            &mut self.nodes,
            json::Node { children: (!children.is_empty()).then_some(children), name: Some(name), ..Default::default() },
        );
        self.roots = vec![root];
        Ok(())
    }

    /// Materials, textures and the root object.
    /// `candidates` are the textures that may be used, sorted, and `pngs` their files.
    fn finish(
        mut self,
        images: Images,
        candidates: &[(TextureKind, u32)],
        pngs: Vec<Arc<[u8]>>,
    ) -> Result<Document<'s>, Diagnostic> {
        let scene = self.scene;
        let mode = self.opts.textures;
        // Distinct textures of the materials in use, sorted.
        let used: BTreeSet<(TextureKind, u32)> =
            self.materials.keys().filter_map(|&m| texture_key(&scene.materials[m as usize], mode)).collect();
        let (keys, pngs): (Vec<TextureKey>, Vec<Arc<[u8]>>) =
            candidates.iter().copied().zip(pngs).filter(|(k, _)| used.contains(k)).unzip();

        let mut json_images = Vec::with_capacity(keys.len());
        let mut image_files = Vec::new();
        for (&(kind, variant), png) in keys.iter().zip(pngs) {
            let name = Some(format!("{}{variant}", kind.name()));
            let image = match images {
                Images::InBuffer => {
                    let view = self.bin.shared(png);
                    json::Image {
                        buffer_view: Some(view),
                        mime_type: Some(json::image::MimeType("image/png".to_string())),
                        name,
                        uri: None,
                        extensions: None,
                        extras: None,
                    }
                }
                Images::Files { prefix } => {
                    let file = image_file_name(prefix, kind, variant, &png);
                    let uri = Some(uri_for(&file));
                    image_files.push((file, png));
                    json::Image { buffer_view: None, mime_type: None, name, uri, extensions: None, extras: None }
                }
            };
            json_images.push(image);
        }
        // The images of the materials in use, each once, after the procedural textures.
        let mut image_index: BTreeMap<ImageKey, Arc<ImageData>> = BTreeMap::new();
        for &m in self.materials.keys() {
            if let Some(img) = image_of(&scene.materials[m as usize], mode) {
                image_index.entry(image_key(img)).or_insert_with(|| img.clone());
            }
        }
        for img in image_index.values() {
            let name = Some(img.name.clone());
            let mime = Some(json::image::MimeType(img.format.mime().to_string()));
            let image = match images {
                Images::InBuffer => {
                    let view = self.bin.shared(img.bytes.clone());
                    json::Image {
                        buffer_view: Some(view),
                        mime_type: mime,
                        name,
                        uri: None,
                        extensions: None,
                        extras: None,
                    }
                }
                Images::Files { prefix } => {
                    let file = format!(
                        "{prefix}.{}.{}.{}",
                        image_part(&img.name),
                        super::content_tag(&img.bytes),
                        img.format.extension()
                    );
                    let uri = Some(uri_for(&file));
                    image_files.push((file, img.bytes.clone()));
                    json::Image { buffer_view: None, mime_type: mime, name, uri, extensions: None, extras: None }
                }
            };
            json_images.push(image);
        }
        let image_keys: Vec<ImageKey> = image_index.into_keys().collect();
        let samplers = if keys.is_empty() && image_keys.is_empty() {
            Vec::new()
        } else {
            vec![json::texture::Sampler {
                mag_filter: Some(Valid(json::texture::MagFilter::Linear)),
                min_filter: Some(Valid(json::texture::MinFilter::LinearMipmapLinear)),
                name: None,
                wrap_s: Valid(json::texture::WrappingMode::Repeat),
                wrap_t: Valid(json::texture::WrappingMode::Repeat),
                extensions: None,
                extras: None,
            }]
        };
        let textures: Vec<json::Texture> = keys
            .iter()
            .enumerate()
            .map(|(i, &(kind, variant))| json::Texture {
                name: Some(format!("{}{variant}", kind.name())),
                sampler: Some(json::Index::new(0)),
                source: json::Index::new(i as u32),
                extensions: None,
                extras: None,
            })
            .chain(image_keys.iter().enumerate().map(|(i, k)| json::Texture {
                name: Some(k.0.clone()),
                sampler: Some(json::Index::new(0)),
                source: json::Index::new((keys.len() + i) as u32),
                extensions: None,
                extras: None,
            }))
            .collect();

        // Materials in scene order: renumber the provisional indices of the primitives.
        let mut final_index = vec![0u32; self.materials.len()];
        for (rank, &provisional) in self.materials.values().enumerate() {
            final_index[provisional as usize] = rank as u32;
        }
        for mesh in &mut self.meshes {
            for p in &mut mesh.primitives {
                p.material = p.material.map(|m| json::Index::new(final_index[m.value()]));
            }
        }
        let mut materials = Vec::with_capacity(self.materials.len());
        let mut tints: BTreeMap<*const ImageData, [f32; 3]> = BTreeMap::new();
        for &m in self.materials.keys() {
            let def = &scene.materials[m as usize];
            let procedural =
                texture_key(def, mode).map(|key| keys.binary_search(&key).expect("every texture key was collected"));
            let image = image_of(def, mode)
                .map(|img| keys.len() + image_keys.binary_search(&image_key(img)).expect("every image was collected"));
            let texture = procedural.or(image).map(|i| json::texture::Info {
                index: json::Index::new(i as u32),
                tex_coord: 0,
                extensions: None,
                extras: None,
            });
            let mut colour = def.base_color;
            let tint = match (mode, def.texture, &def.image) {
                (TextureMode::None, _, Some(img)) => {
                    Some(*tints.entry(Arc::as_ptr(img)).or_insert_with(|| image_average(img)))
                }
                (TextureMode::None, Some((kind, variant)), None) => Some(average_colour(kind, variant)),
                _ => None,
            };
            for (c, t) in colour.iter_mut().zip(tint.unwrap_or([1.0; 3])) {
                *c *= t;
            }
            let finite = colour.iter().chain(&def.emissive).all(|c| c.is_finite())
                && def.metallic.is_finite()
                && def.roughness.is_finite();
            if !finite {
                return Err(err(format!("material {m} (`{}`) has a non-finite factor", def.name)));
            }
            let colour = colour.map(|c| c.clamp(0.0, 1.0));
            let alpha =
                if colour[3] < 1.0 { json::material::AlphaMode::Blend } else { json::material::AlphaMode::Opaque };
            materials.push(json::Material {
                alpha_mode: Valid(alpha),
                name: Some(def.name.clone()),
                pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                    base_color_factor: json::material::PbrBaseColorFactor(colour),
                    base_color_texture: texture,
                    metallic_factor: json::material::StrengthFactor(def.metallic.clamp(0.0, 1.0)),
                    roughness_factor: json::material::StrengthFactor(def.roughness.clamp(0.0, 1.0)),
                    ..Default::default()
                },
                emissive_factor: json::material::EmissiveFactor(def.emissive.map(|c| c.clamp(0.0, 1.0))),
                ..Default::default()
            });
        }

        let buffers = if self.bin.is_empty() {
            Vec::new()
        } else {
            vec![json::Buffer {
                byte_length: USize64(self.bin.len() as u64),
                name: None,
                uri: None,
                extensions: None,
                extras: None,
            }]
        };
        let (scenes, scene_index) = if self.roots.is_empty() {
            (Vec::new(), None)
        } else {
            (
                vec![json::Scene { extensions: None, extras: None, name: None, nodes: self.roots }],
                Some(json::Index::new(0)),
            )
        };
        self.stats.nodes = self.nodes.len();
        self.stats.meshes = self.meshes.len();
        let root = json::Root {
            accessors: self.accessors,
            asset: json::Asset {
                generator: (!self.opts.generator.is_empty()).then(|| self.opts.generator.clone()),
                version: "2.0".to_string(),
                ..Default::default()
            },
            buffers,
            buffer_views: std::mem::take(&mut self.bin.views),
            extensions_used: self.extensions_used,
            scene: scene_index,
            images: json_images,
            materials,
            meshes: self.meshes,
            nodes: self.nodes,
            samplers,
            scenes,
            textures,
            ..Default::default()
        };
        Ok(Document { root, bin: self.bin, image_files, stats: self.stats })
    }
}

/// `{"source": "…"}` as a raw JSON value.
fn source_extras(source: &str) -> Result<Box<serde_json::value::RawValue>, Diagnostic> {
    #[derive(serde::Serialize)]
    struct Extras<'a> {
        source: &'a str,
    }
    serde_json::value::to_raw_value(&Extras { source }).map_err(|e| err(format!("cannot encode a node's source: {e}")))
}

/// The matrix that transforms normals under `world`: its cofactor matrix (`det · M⁻ᵀ`),
/// which is right for non-uniform and mirroring scales and still defined for flattening
/// ones, with the sign of the determinant taken out so normals keep pointing outwards; and
/// whether `world` mirrors (then the winding must be reversed).
fn normal_matrix(world: &Affine3A) -> (Mat3A, bool) {
    let m = world.matrix3;
    let flip = m.determinant() < 0.0;
    let sign = if flip { -1.0 } else { 1.0 };
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    (Mat3A::from_cols(b.cross(c) * sign, c.cross(a) * sign, a.cross(b) * sign), flip)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    #[test]
    fn normal_matrix_follows_mirrors_and_flattening() {
        let apply = |w: Affine3A| {
            let (m, flip) = normal_matrix(&w);
            ((m * Vec3A::Z).normalize(), flip)
        };
        let (n, flip) = apply(Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0)));
        assert!(flip && (n - Vec3A::Z).length() < 1e-6);
        let (n, flip) = apply(Affine3A::from_scale(Vec3::new(1.0, 1.0, -1.0)));
        assert!(flip && (n - Vec3A::NEG_Z).length() < 1e-6);
        let (n, flip) = apply(Affine3A::from_scale(Vec3::new(2.0, 3.0, 0.0)));
        assert!(!flip && (n - Vec3A::Z).length() < 1e-6);
        let (n, _) = apply(Affine3A::from_quat(Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)));
        assert!((n - Vec3A::NEG_Y).length() < 1e-6);
        // Shear-free non-uniform scale: the normal of the plane x + y = 1 under (2, 1, 1).
        let (m, _) = normal_matrix(&Affine3A::from_scale(Vec3::new(2.0, 1.0, 1.0)));
        let n = (m * Vec3A::new(1.0, 1.0, 0.0)).normalize();
        assert!((n - Vec3A::new(0.5, 1.0, 0.0).normalize()).length() < 1e-6);
    }

    #[test]
    fn uris_are_percent_encoded() {
        assert_eq!(uri_for("a b_ü.png"), "a%20b_%C3%BC.png");
    }
}
