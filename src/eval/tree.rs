//! The derived shape tree: an arena of compact nodes with `u32` ids, the
//! interpreter's output and the mesher's input. Children of a node are contiguous
//! (they are created together when the node's rule runs).

use glam::{Quat, Vec3};

/// An oriented box: origin (a corner), rotation (local → world), size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scope {
    /// World position of the local origin corner.
    pub origin: Vec3,
    /// Rotation from local axes to world axes.
    pub rot: Quat,
    /// Extent along the local x, y, z axes (metres).
    pub size: Vec3,
}

impl Default for Scope {
    fn default() -> Scope {
        Scope { origin: Vec3::ZERO, rot: Quat::IDENTITY, size: Vec3::ZERO }
    }
}

impl Scope {
    /// The world point of a local point.
    pub fn to_world(&self, local: Vec3) -> Vec3 {
        self.origin + self.rot * local
    }
    /// The world centre of the box.
    pub fn center(&self) -> Vec3 {
        self.to_world(self.size * 0.5)
    }
    /// The three world axes.
    pub fn axes(&self) -> [Vec3; 3] {
        [self.rot * Vec3::X, self.rot * Vec3::Y, self.rot * Vec3::Z]
    }
    /// World axis-aligned bounds of the box.
    pub fn world_bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for i in 0..8 {
            let c = Vec3::new(
                if i & 1 == 0 { 0.0 } else { self.size.x },
                if i & 2 == 0 { 0.0 } else { self.size.y },
                if i & 4 == 0 { 0.0 } else { self.size.z },
            );
            let p = self.to_world(c);
            lo = lo.min(p);
            hi = hi.max(p);
        }
        (lo, hi)
    }
}

/// The plane a flat polygon lies in, in its scope's frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Plane {
    /// Horizontal footprint: coordinates are local (x, z), normal +y.
    Xz,
    /// Façade face: coordinates are local (x, y), normal +z.
    Xy,
}

/// Id of a polygon in [`ShapeTree::polys`]; [`FULL`] means "the whole rectangle of the scope".
pub type PolyId = u32;
/// The polygon that fills its scope's rectangle exactly (no storage needed).
pub const FULL: PolyId = u32::MAX;

/// A roof without overhangs or edge index.
pub const NO_PARAMS: u32 = u32::MAX;

/// What geometry a shape holds. Polygons are stored normalized to the unit square of
/// their plane, so scaling the scope scales the geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Geom {
    /// An empty scope (no geometry yet).
    None,
    /// A flat polygon.
    Poly {
        /// The polygon (normalized).
        poly: PolyId,
        /// Its plane.
        plane: Plane,
        /// Drawn with smooth sides when extruded (made by `circle`).
        round: bool,
    },
    /// A footprint or face extruded along its normal (y for Xz, z for Xy), with a taper.
    Prism {
        /// The polygon (normalized).
        poly: PolyId,
        /// The plane of the base polygon.
        plane: Plane,
        /// Scale of the top ring relative to the base (1 = straight prism).
        top: f32,
        /// Smooth sides.
        round: bool,
    },
    /// A box filling the scope (`i("box")`, or a split of one).
    Cuboid,
    /// A cylinder fitted to the scope.
    Cylinder,
    /// A sphere fitted to the scope.
    Sphere,
    /// A roof over a footprint; angle in degrees.
    Roof {
        /// The footprint (normalized).
        poly: PolyId,
        /// Roof angle.
        angle: f32,
        /// Pyramid, hip, gable or shed.
        kind: crate::geom::roof::RoofKind,
        /// Index into [`ShapeTree::profiles`] of `[(overhang_x, overhang_y), (edge, 0)]`,
        /// or `NO_PARAMS` (no overhang, edge 0). Kept out of line so a node stays small.
        params: u32,
    },
    /// A dome over a footprint.
    Dome {
        /// The footprint (normalized).
        poly: PolyId,
        /// The meridian profile.
        profile: crate::geom::dome::DomeProfile,
    },
    /// A surface of revolution; profile in [`ShapeTree::profiles`], normalized to the scope.
    Revolve {
        /// Index into `profiles`.
        profile: u32,
    },
    /// An arch panel; rise as a fraction of the scope height.
    Arch {
        /// The opening's shape.
        kind: crate::geom::arch::ArchKind,
        /// Rise / sy.
        rise: f32,
    },
    /// An inserted asset (index into `assets`), fitted to the scope as the fit says.
    Asset(u32, crate::geom::asset::Fit),
}

impl Geom {
    /// The same geometry with its polygon, profile and asset ids mapped (`FULL` stays).
    pub fn map_refs(
        mut self,
        mut poly: impl FnMut(PolyId) -> PolyId,
        profile: impl FnOnce(u32) -> u32,
        asset: impl FnOnce(u32) -> u32,
    ) -> Geom {
        self.refs_mut(|p| *p = poly(*p), |q| *q = profile(*q), |a| *a = asset(*a));
        self
    }

    /// Rewrites the polygon, profile and asset ids the geometry holds, in place (`FULL` and
    /// `NO_PARAMS` stay): the one place that knows which geometry holds which ids.
    #[inline(always)]
    pub fn refs_mut(
        &mut self,
        mut poly: impl FnMut(&mut PolyId),
        profile: impl FnOnce(&mut u32),
        asset: impl FnOnce(&mut u32),
    ) {
        let mut p = |id: &mut PolyId| {
            if *id != FULL {
                poly(id)
            }
        };
        match self {
            Geom::Poly { poly: id, .. } | Geom::Prism { poly: id, .. } | Geom::Dome { poly: id, .. } => p(id),
            Geom::Roof { poly: id, params, .. } => {
                p(id);
                if *params != NO_PARAMS {
                    profile(params);
                }
            }
            Geom::Revolve { profile: id } => profile(id),
            Geom::Asset(id, _) => asset(id),
            Geom::None | Geom::Cuboid | Geom::Cylinder | Geom::Sphere | Geom::Arch { .. } => {}
        }
    }
}

/// Node flags.
pub mod flags {
    /// No rule applied: the node becomes geometry.
    pub const TERMINAL: u16 = 1;
    /// Removed by `NIL`.
    pub const DELETED: u16 = 2;
    /// The node is named by a rule (otherwise by a terminal successor name).
    pub const RULE: u16 = 4;
}

/// One node of the shape tree.
#[derive(Debug, Clone, Copy)]
pub struct Node {
    /// Symbol of the rule (or terminal successor) name.
    pub name: u32,
    /// Symbol of the label (0 = none).
    pub label: u32,
    /// Index into [`ShapeTree::looks`].
    pub look: u32,
    /// Parent id (`u32::MAX` for the root).
    pub parent: u32,
    /// First child id.
    pub first_child: u32,
    /// Number of children.
    pub child_count: u32,
    /// Span of the statement that created the node (the successor, or the rule for the root).
    pub span: crate::span::Span,
    /// Depth in the tree (root = 0).
    pub depth: u16,
    /// `flags`.
    pub flags: u16,
    /// The scope once the node's own operations ran.
    pub scope: Scope,
    /// The geometry it holds.
    pub geom: Geom,
}

impl Node {
    /// True for terminals (leaves that become geometry).
    pub fn is_terminal(&self) -> bool {
        self.flags & flags::TERMINAL != 0
    }
    /// The ids of its children.
    pub fn children(&self) -> std::ops::Range<u32> {
        self.first_child..self.first_child + self.child_count
    }
}

/// A material look: colour, texture, UV scale and the PBR factors set by rules.
#[derive(Debug, Clone, PartialEq)]
pub struct Look {
    /// sRGB colour 0..1.
    pub color: [f32; 3],
    /// Texture kind and variant.
    pub texture: Option<(crate::geom::texture::TextureKind, u32)>,
    /// `texture("bricks.jpg")`: the image (with its content hash, the look's identity for
    /// it); when set, `texture` is `None`.
    pub image: Option<(u64, std::sync::Arc<crate::geom::image_file::ImageData>)>,
    /// `uv_project(…)`: the plane the UVs of this shape and everything below it are
    /// projected from, in world coordinates; `None`: each mesh's own UVs, scaled by `uv_scale`.
    pub projection: Option<UvProjection>,
    /// Metres per texture tile.
    pub uv_scale: f32,
    /// `roughness(r)`, 0..1; `None`: the material's own.
    pub roughness: Option<f32>,
    /// `metallic(m)`, 0..1; `None`: the material's own.
    pub metallic: Option<f32>,
    /// `emissive(…)`, sRGB 0..1 (black: none).
    pub emissive: [f32; 3],
    /// What of an inserted asset's own materials is kept ([`asset_look`] bits): set by
    /// `i("file")`, cleared by `color`/`material`/`texture` written after it; 0 otherwise.
    pub asset: u8,
}

/// The bits of [`Look::asset`]: which parts of an inserted asset's own materials the rules
/// wrote over after the insert.
pub mod asset_look {
    /// The asset keeps its own materials (`i("file")` and no `color`/`material`/`texture`
    /// after it).
    pub const OWN: u8 = 1;
    /// `roughness(…)` was written after the insert: it overrides the asset's.
    pub const ROUGHNESS: u8 = 2;
    /// `metallic(…)` was written after the insert.
    pub const METALLIC: u8 = 4;
    /// `emissive(…)` was written after the insert.
    pub const EMISSIVE: u8 = 8;
}

/// What makes two looks the same look (the bits of every field).
pub type LookKey = [u32; 25];

impl Look {
    /// The look's identity, for interning.
    pub fn key(&self) -> LookKey {
        let mut k = self.material_key();
        if let Some(p) = &self.projection {
            k[12] = 1;
            let bits = [p.origin.to_array(), p.u.to_array(), p.v.to_array()].concat();
            for (slot, b) in k[13..22].iter_mut().zip(bits) {
                *slot = b.to_bits();
            }
            k[22] = p.offset[0].to_bits();
            k[23] = p.offset[1].to_bits();
        }
        // Which of an inserted asset's own materials are kept: not part of the material
        // (the look's own material is the same either way), but of how the shape is drawn.
        k[24] = u32::from(self.asset);
        k
    }

    /// The look's identity without its projection: looks equal in this are drawn with one
    /// material (a facade projected on its own plane needs no material of its own).
    pub fn material_key(&self) -> LookKey {
        let opt = |v: Option<f32>| v.map_or(u32::MAX, f32::to_bits);
        let [r, g, b] = self.color.map(f32::to_bits);
        let [er, eg, eb] = self.emissive.map(f32::to_bits);
        let texture = self.texture.map(|(k, v)| (k as u32) << 16 | v).unwrap_or(u32::MAX);
        let image = self.image.as_ref().map_or(u64::MAX, |(h, _)| *h);
        let mut k = [0; 25];
        k[..12].copy_from_slice(&[
            r,
            g,
            b,
            texture,
            self.uv_scale.to_bits(),
            opt(self.roughness),
            opt(self.metallic),
            er,
            eg,
            eb,
            image as u32,
            (image >> 32) as u32,
        ]);
        k
    }
}

/// `uv_project(xy, tile_u, tile_v, offset_u, offset_v)` resolved on the shape that wrote it:
/// u = (p − origin)·u − offset.0 for a world point p (and v alike), so every piece of a
/// split reads its UVs off the same plane and the texture runs on across them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UvProjection {
    /// The scope origin of the shape that wrote it (world).
    pub origin: Vec3,
    /// Its u axis (world), divided by the tile width: one tile per unit of u.
    pub u: Vec3,
    /// Its v axis (world), divided by the tile height.
    pub v: Vec3,
    /// The offsets, in tiles.
    pub offset: [f32; 2],
}

impl UvProjection {
    /// The affine map from a terminal's local coordinates (its scope frame) to its UVs:
    /// `(a_u, a_v, c)` with `uv = (a_u·p + c.0, a_v·p + c.1)`. The constant is reduced to
    /// `[0, 1)` tiles (textures repeat, so this changes no pixel) so that equal pieces at
    /// whole tiles apart can share one mesh; it is rounded to 1/65536 of a tile for that.
    pub fn local(&self, scope: &Scope) -> (Vec3, Vec3, [f32; 2]) {
        let inv = scope.rot.inverse();
        let rel = scope.origin.as_dvec3() - self.origin.as_dvec3();
        let c = |axis: Vec3, off: f32| {
            let c = rel.dot(axis.as_dvec3()) - off as f64;
            let q = (c * 65536.0).round() / 65536.0;
            q.rem_euclid(1.0) as f32
        };
        (inv * self.u, inv * self.v, [c(self.u, self.offset[0]), c(self.v, self.offset[1])])
    }
}

impl Default for Look {
    fn default() -> Look {
        Look {
            color: [0.8, 0.8, 0.8],
            texture: None,
            image: None,
            projection: None,
            uv_scale: 1.0,
            roughness: None,
            metallic: None,
            emissive: [0.0; 3],
            asset: 0,
        }
    }
}

/// Nodes per chunk of [`Nodes`]: 2^14 nodes of 112 bytes, 1.8 MB.
const CHUNK_BITS: u32 = 14;
/// The capacity of every chunk of [`Nodes`] but the first (which grows up to it).
const CHUNK: usize = 1 << CHUNK_BITS;

/// The node arena: indexed like a `Vec<Node>`, but held in chunks of [`CHUNK`] nodes that
/// never move, so growing it copies nothing (a `Vec` of 2.9 M nodes copied 330 MB on its
/// last growth and held old and new block together, 700 MB). Node `i` is entry
/// `i % CHUNK` of chunk `i / CHUNK`; the first chunk grows like a `Vec` up to [`CHUNK`],
/// so a small tree takes little memory.
#[derive(Debug, Clone, Default)]
pub struct Nodes {
    /// The chunks; all but the last hold exactly [`CHUNK`] nodes.
    chunks: Vec<Vec<Node>>,
    /// Nodes in all chunks together.
    len: usize,
}

impl Nodes {
    /// An empty arena.
    pub fn new() -> Nodes {
        Nodes::default()
    }
    /// An empty arena whose first chunk has room for `n` nodes (at most [`CHUNK`]) before
    /// it grows.
    pub fn with_capacity(n: usize) -> Nodes {
        Nodes { chunks: vec![Vec::with_capacity(n.min(CHUNK))], len: 0 }
    }
    /// The number of nodes.
    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }
    /// True when there is no node.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// The chunk the next node goes into (a new one when the last is full).
    #[inline]
    fn open_chunk(&mut self) -> &mut Vec<Node> {
        if self.len & (CHUNK - 1) == 0 && self.len == self.chunks.len() * CHUNK {
            self.new_chunk();
        }
        let last = self.chunks.len() - 1;
        &mut self.chunks[last]
    }
    #[cold]
    fn new_chunk(&mut self) {
        let cap = if self.chunks.is_empty() { 0 } else { CHUNK };
        self.chunks.push(Vec::with_capacity(cap));
    }
    /// Appends a node.
    #[inline]
    pub fn push(&mut self, n: Node) {
        self.open_chunk().push(n);
        self.len += 1;
    }
    /// Appends the nodes of `src`, each changed by `f`, filling chunk after chunk (one
    /// pass: each node is copied once, with its changes).
    #[inline]
    pub fn extend_mapped(&mut self, mut src: &[Node], f: impl Fn(&mut Node)) {
        while !src.is_empty() {
            let chunk = self.open_chunk();
            let room = (CHUNK - chunk.len()).min(src.len());
            chunk.extend(src[..room].iter().map(|n| {
                let mut n = *n;
                f(&mut n);
                n
            }));
            self.len += room;
            src = &src[room..];
        }
    }
    /// The node `i`, if there is one.
    #[inline]
    pub fn get(&self, i: usize) -> Option<&Node> {
        self.chunks.get(i >> CHUNK_BITS)?.get(i & (CHUNK - 1))
    }
    /// The nodes in id order.
    pub fn iter(&self) -> std::iter::Flatten<std::slice::Iter<'_, Vec<Node>>> {
        self.chunks.iter().flatten()
    }
    /// The nodes in id order, as consecutive slices (the chunks).
    pub fn slices(&self) -> impl Iterator<Item = &[Node]> + '_ {
        self.chunks.iter().map(Vec::as_slice)
    }
    /// The chunks, in id order, each freed when the consumer drops it.
    pub fn into_chunks(self) -> impl Iterator<Item = Vec<Node>> {
        self.chunks.into_iter()
    }
}

impl std::ops::Index<usize> for Nodes {
    type Output = Node;
    #[inline]
    fn index(&self, i: usize) -> &Node {
        &self.chunks[i >> CHUNK_BITS][i & (CHUNK - 1)]
    }
}

impl std::ops::IndexMut<usize> for Nodes {
    #[inline]
    fn index_mut(&mut self, i: usize) -> &mut Node {
        &mut self.chunks[i >> CHUNK_BITS][i & (CHUNK - 1)]
    }
}

impl<'a> IntoIterator for &'a Nodes {
    type Item = &'a Node;
    type IntoIter = std::iter::Flatten<std::slice::Iter<'a, Vec<Node>>>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl FromIterator<Node> for Nodes {
    fn from_iter<I: IntoIterator<Item = Node>>(iter: I) -> Nodes {
        let mut nodes = Nodes::new();
        iter.into_iter().for_each(|n| nodes.push(n));
        nodes
    }
}

/// The derived tree.
#[derive(Debug, Clone, Default)]
pub struct ShapeTree {
    /// All nodes; node 0 is the root.
    pub nodes: Nodes,
    /// Polygons referenced by geometry (normalized to the unit square).
    pub polys: Vec<crate::geom::Polygon>,
    /// Revolve profiles (normalized (r, y) pairs: r in [0, 0.5] of sx, y in [0, 1] of sy).
    pub profiles: Vec<Vec<(f32, f32)>>,
    /// Asset paths for `i("file.glb")`.
    pub assets: Vec<std::path::PathBuf>,
    /// Distinct looks.
    pub looks: Vec<Look>,
    /// Names (rules, terminals, labels).
    pub symbols: super::ir::Symbols,
    /// What `print(…)` printed, when the derivation had no printer to stream it to: the
    /// first, breadth-first phase of the derivation, then each shared-out subtree in turn
    /// (the same order on any number of threads).
    pub printed: Vec<String>,
    /// The sources, for `file:line` of nodes.
    pub sources: Option<std::sync::Arc<crate::span::SourceMap>>,
    /// What `report(name, value)` recorded, each on the node whose rule ran it; in
    /// derivation order, which [`super::reporting::collect`] does not rely on.
    pub reports: Vec<Reported>,
}

/// One value recorded by `report(name, value)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Reported {
    /// The node whose rule ran the `report`.
    pub node: u32,
    /// The report's name.
    pub name: std::sync::Arc<str>,
    /// The value.
    pub value: f64,
}

impl ShapeTree {
    /// The name of a node (its rule or terminal successor).
    pub fn name(&self, id: u32) -> &str {
        self.symbols.name(self.nodes[id as usize].name)
    }
    /// The label of a node, if any.
    pub fn label(&self, id: u32) -> Option<&str> {
        let l = self.nodes[id as usize].label;
        (l != 0).then(|| self.symbols.name(l))
    }
    /// Ids of all terminal nodes, in depth-first order.
    pub fn terminals(&self) -> Vec<u32> {
        let mut out = Vec::new();
        self.walk(|id, n| {
            if n.is_terminal() {
                out.push(id)
            }
        });
        out
    }
    /// Visits every node depth-first in child order (without recursion).
    pub fn walk(&self, mut f: impl FnMut(u32, &Node)) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = vec![0u32];
        while let Some(id) = stack.pop() {
            let n = &self.nodes[id as usize];
            f(id, n);
            stack.extend(n.children().rev());
        }
    }
    /// A roof's parameters, its overhangs and edge read from `profiles`.
    pub fn roof_spec(&self, angle: f32, kind: crate::geom::roof::RoofKind, params: u32) -> crate::geom::roof::RoofSpec {
        let p = self.profiles.get(params as usize);
        let overhang = p.and_then(|p| p.first()).map_or([0.0; 2], |o| [o.0, o.1]);
        let edge = p.and_then(|p| p.get(1)).map_or(0, |e| e.0 as usize);
        crate::geom::roof::RoofSpec { kind, angle, overhang, edge }
    }
    /// The polygon a geometry refers to (the unit square for `FULL`).
    pub fn poly(&self, id: PolyId) -> std::borrow::Cow<'_, crate::geom::Polygon> {
        if id == FULL {
            std::borrow::Cow::Owned(unit_square())
        } else {
            std::borrow::Cow::Borrowed(&self.polys[id as usize])
        }
    }
    /// The chain of names from the root to a node, repeats folded (`A → B → C ×40`).
    pub fn chain(&self, mut id: u32) -> String {
        let mut names = Vec::new();
        loop {
            let n = &self.nodes[id as usize];
            names.push(self.symbols.name(n.name).to_string());
            if n.parent == u32::MAX {
                break;
            }
            id = n.parent;
        }
        names.reverse();
        fold_chain(&names)
    }
}

/// The unit square as a polygon.
pub fn unit_square() -> crate::geom::Polygon {
    use glam::Vec2;
    crate::geom::Polygon {
        outer: vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)],
        holes: Vec::new(),
    }
}

/// Folds repeated names: `[A, B, B, B]` → `A → B ×3`.
pub fn fold_chain(names: &[String]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < names.len() {
        let mut j = i;
        while j < names.len() && names[j] == names[i] {
            j += 1;
        }
        if j - i > 1 {
            parts.push(format!("{} ×{}", names[i], j - i));
        } else {
            parts.push(names[i].clone());
        }
        i = j;
    }
    parts.join(" → ")
}

impl ShapeTree {
    /// `file:line` of the statement that made a node, when the sources are known.
    pub fn source_of(&self, id: u32) -> Option<String> {
        let span = self.nodes[id as usize].span;
        let f = self.sources.as_ref()?.get(span.file)?;
        let (line, _) = f.line_col(span.start);
        Some(format!("{}:{line}", f.rel_name))
    }
}
