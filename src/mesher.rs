//! The mesher: walks a [`ShapeTree`] (without copying it) and makes the [`Scene`]:
//! one scene node per shape, in a hierarchy that mirrors the tree, a mesh for every
//! terminal built in the terminal's scope frame, and identical meshes shared between
//! nodes (instancing by node transforms). Interior nodes only group; terminal nodes
//! carry their scope's world transform.

use crate::diag::Diagnostic;
use crate::eval::charge::{simple_key, unique_charge, CUBOID_BYTES};
use crate::eval::tree::{flags, Geom, ShapeTree};
use crate::geom::{self, Mesh};
use crate::lang::codes::Code;
use crate::scene::{MaterialDef, Scene, SceneNode};
use glam::Vec3;
use rayon::prelude::*;
use std::collections::HashMap;

/// The mesher's tables are keyed by every terminal (a city has 141 540): foldhash, not
/// SipHash, which took half the mesher's time. Randomly seeded per process, so a rule file
/// cannot aim collisions at it; the tables are only looked up, never iterated, so the
/// output does not depend on the seed.
type Map<K, V> = HashMap<K, V, foldhash::fast::RandomState>;
use std::sync::Arc;

/// Mesher settings.
#[derive(Debug, Clone, Copy)]
pub struct MeshOptions {
    /// Segments around a cylinder, sphere, dome or revolve.
    pub segments: u32,
    /// Rings up a dome.
    pub rings: u32,
    /// Most vertices the scene may hold (counting every instance).
    pub max_vertices: usize,
    /// Normals are smooth across edges flatter than this (degrees).
    pub crease_deg: f32,
    /// Most bytes the shape tree, the unique meshes and the scene nodes may take
    /// together (the derivation's `--max-memory`).
    pub max_memory: usize,
    /// Threads making the scene nodes: 0 = the current rayon pool, 1 = only the calling
    /// thread, any other count a pool of its own for the call. The scene is the same for
    /// every value.
    pub threads: usize,
}

impl Default for MeshOptions {
    fn default() -> MeshOptions {
        MeshOptions {
            segments: 32,
            rings: 12,
            max_vertices: 50_000_000,
            crease_deg: 20.0,
            max_memory: crate::eval::exec::DEFAULT_MAX_MEMORY,
            threads: 0,
        }
    }
}

/// Counts of what the mesher made.
#[derive(Debug, Clone, Copy, Default)]
pub struct MeshStats {
    /// Terminals that became geometry.
    pub terminals: usize,
    /// Distinct meshes built.
    pub unique_meshes: usize,
    /// Triangles counting every instance.
    pub triangles: usize,
    /// Vertices counting every instance.
    pub vertices: usize,
}

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Builds the mesh of one terminal's geometry in its scope frame (metres): the one
/// [`crate::eval::query::geometry_mesh`], which the geometry queries measure too.
pub fn geometry_mesh(tree: &ShapeTree, geom: &Geom, size: Vec3, opts: &MeshOptions) -> Result<Mesh, String> {
    crate::eval::query::geometry_mesh(tree, geom, size, opts.segments, opts.rings, opts.crease_deg)
}

/// Writes the identity of a terminal's mesh into `k` (cleared first): two terminals
/// with equal keys get the same mesh.
fn key(k: &mut Vec<u32>, tree: &ShapeTree, geom: &Geom, size: Vec3, uv: f32, proj: Option<&LocalUv>) {
    k.clear();
    if let Some((head, n)) = simple_key(geom) {
        k.extend_from_slice(&head[..n]);
        k.extend([size.x.to_bits(), size.y.to_bits(), size.z.to_bits(), uv.to_bits()]);
        projection_bits(k, proj);
        return;
    }
    let poly_bits = |k: &mut Vec<u32>, id: u32| {
        if id == crate::eval::tree::FULL {
            k.push(u32::MAX);
        } else {
            let p = &tree.polys[id as usize];
            k.push(p.outer.len() as u32);
            for v in &p.outer {
                k.extend([v.x.to_bits(), v.y.to_bits()]);
            }
            for h in &p.holes {
                k.push(h.len() as u32);
                for v in h {
                    k.extend([v.x.to_bits(), v.y.to_bits()]);
                }
            }
        }
    };
    match *geom {
        Geom::None => k.push(0),
        Geom::Poly { poly, plane, .. } => {
            k.extend([1, plane as u32]);
            poly_bits(k, poly);
        }
        Geom::Prism { poly, plane, top, round } => {
            k.extend([2, plane as u32, top.to_bits(), round as u32]);
            poly_bits(k, poly);
        }
        // Keyed by `simple_key` above.
        Geom::Cuboid | Geom::Cylinder | Geom::Sphere | Geom::Arch { .. } => {}
        Geom::Roof { poly, angle, kind, params } => {
            k.extend([6, angle.to_bits(), kind as u32]);
            if let Some(p) = tree.profiles.get(params as usize) {
                k.extend(p.iter().flat_map(|(a, b)| [a.to_bits(), b.to_bits()]));
            }
            poly_bits(k, poly);
        }
        Geom::Dome { poly, profile } => {
            k.extend([7, profile as u32]);
            poly_bits(k, poly);
        }
        Geom::Revolve { profile } => {
            k.push(8);
            for (r, y) in &tree.profiles[profile as usize] {
                k.extend([r.to_bits(), y.to_bits()]);
            }
        }
        Geom::Asset(i, fit) => k.extend([10, i, fit.bits()]),
    }
    k.extend([size.x.to_bits(), size.y.to_bits(), size.z.to_bits(), uv.to_bits()]);
    projection_bits(k, proj);
}

/// A terminal's `uv_project` in its own frame: `uv = (a_u·p + c.0, a_v·p + c.1)`.
type LocalUv = (Vec3, Vec3, [f32; 2]);

/// The projection's part of a mesh key: its UVs depend on where the piece lies in the
/// plane (nothing is added without one, so such keys are what they always were).
fn projection_bits(k: &mut Vec<u32>, proj: Option<&LocalUv>) {
    if let Some((a_u, a_v, c)) = proj {
        k.push(u32::MAX - 1);
        k.extend(a_u.to_array().into_iter().chain(a_v.to_array()).chain(*c).map(f32::to_bits));
    }
}

/// The UVs of a projected terminal, read off the projection's plane.
fn project_uvs(m: &mut Mesh, (a_u, a_v, c): &LocalUv) {
    m.uvs.clear();
    m.uvs.extend(m.positions.iter().map(|p| glam::Vec2::new(a_u.dot(*p) + c[0], a_v.dot(*p) + c[1])));
}

/// The projection of terminal `n`, in its frame, if its look has one.
fn local_uv(tree: &ShapeTree, n: &crate::eval::Node) -> Option<LocalUv> {
    tree.looks[n.look as usize].projection.as_ref().map(|p| p.local(&n.scope))
}

fn material(tree: &ShapeTree, look: u32) -> MaterialDef {
    let l = &tree.looks[look as usize];
    let lin = [srgb_to_linear(l.color[0]), srgb_to_linear(l.color[1]), srgb_to_linear(l.color[2]), 1.0];
    let hex = |c: [f32; 3]| {
        let c = c.map(|c| (c * 255.0).round() as u8);
        format!("{:02x}{:02x}{:02x}", c[0], c[1], c[2])
    };
    // A textured material's name, with the tint when it is not white.
    let tinted = |name: String| if l.color == [1.0; 3] { name } else { format!("{name}_{}", hex(l.color)) };
    let mut def = match (&l.image, l.texture) {
        (Some((_, image)), _) => MaterialDef {
            name: tinted(format!("image_{}", image.name)),
            base_color: lin,
            metallic: 0.0,
            roughness: 0.8,
            texture: None,
            emissive: [0.0; 3],
            image: Some(image.clone()),
        },
        (None, Some((kind, variant))) => {
            let pbr = geom::texture::pbr(kind, variant);
            MaterialDef {
                name: tinted(format!("{}{variant}", kind.name())),
                base_color: lin,
                metallic: pbr.metallic,
                roughness: pbr.roughness,
                texture: Some((kind, variant)),
                emissive: [0.0; 3],
                image: None,
            }
        }
        (None, None) => MaterialDef {
            name: format!("color_{}", hex(l.color)),
            base_color: lin,
            metallic: 0.0,
            roughness: 0.8,
            texture: None,
            emissive: [0.0; 3],
            image: None,
        },
    };
    // The factors a rule set, in the name too, so equal names mean equal materials.
    if let Some(r) = l.roughness {
        def.roughness = r;
        def.name.push_str(&format!("_r{:02}", (r * 100.0).round() as u32));
    }
    if let Some(m) = l.metallic {
        def.metallic = m;
        def.name.push_str(&format!("_m{:02}", (m * 100.0).round() as u32));
    }
    if l.emissive != [0.0; 3] {
        def.emissive = l.emissive.map(srgb_to_linear);
        def.name.push_str("_e");
        def.name.push_str(&hex(l.emissive));
    }
    def
}

/// Bytes one mesh holds: positions, normals, uvs and indices.
pub(crate) fn mesh_bytes(m: &Mesh) -> usize {
    m.positions.len() * 32 + m.indices.len() * 4 + std::mem::size_of::<Mesh>()
}

/// Bytes a terminal's mesh takes at least, known before it is built: exact for a box, a
/// revolve's predicted rings, the bare mesh otherwise.
fn least_mesh_bytes(tree: &ShapeTree, geom: &Geom, size: Vec3, opts: &MeshOptions) -> usize {
    let empty = std::mem::size_of::<Mesh>();
    match *geom {
        Geom::Cuboid if size.is_finite() && size.min_element() > 0.0 => CUBOID_BYTES,
        Geom::Revolve { .. } => empty + predicted_vertices(tree, geom, opts) * 32,
        _ => empty,
    }
}

/// The vertices a terminal's mesh will have, when that can be known before building it
/// and may be large: a revolve has a ring of vertices per profile point.
fn predicted_vertices(tree: &ShapeTree, geom: &Geom, opts: &MeshOptions) -> usize {
    match *geom {
        Geom::Revolve { profile } => {
            (tree.profiles[profile as usize].len() + 2) * (opts.segments.max(3) as usize + 1) * 2
        }
        _ => 0,
    }
}

/// The vertex budget's error: the model `has` (or `would have`) more than the limit;
/// names the rule chain of the shape being meshed.
fn too_many_vertices(tree: &ShapeTree, id: u32, opts: &MeshOptions, has: &str) -> Diagnostic {
    Diagnostic::error(
        Code::BudgetVertices,
        tree.nodes[id as usize].span,
        format!("the model {has} more than {} vertices", opts.max_vertices),
    )
    .with_help(format!("rule chain: {}; raise the limit with --max-vertices if this is intended", tree.chain(id)))
}

/// The memory budget's error: names the rule chain of the shape being meshed.
fn memory_spent(tree: &ShapeTree, id: u32, opts: &MeshOptions, what: &str) -> Diagnostic {
    Diagnostic::error(
        Code::BudgetMemory,
        tree.nodes[id as usize].span,
        format!("the model needs more than {} of memory ({what})", crate::eval::exec::fmt_bytes(opts.max_memory)),
    )
    .with_label("while meshing this shape")
    .with_help(format!(
        "rule chain: {}; shapes of many different sizes each need a mesh of their own; \
         raise the limit with --max-memory if this is intended",
        tree.chain(id)
    ))
}

/// Makes the scene of a derived tree.
pub fn mesh(tree: &ShapeTree, opts: &MeshOptions) -> Result<(Scene, MeshStats), Diagnostic> {
    crate::threads::in_pool(opts.threads, || mesh_in_pool(tree, opts))
}

fn mesh_in_pool(tree: &ShapeTree, opts: &MeshOptions) -> Result<(Scene, MeshStats), Diagnostic> {
    let mut scene = Scene::default();
    let mut stats = MeshStats::default();
    if tree.nodes.is_empty() {
        return Ok((scene, stats));
    }
    // The tree is held while the scene is made, so it counts against the same budget.
    let mut bytes = tree.nodes.len() * std::mem::size_of::<crate::eval::Node>()
        + tree.polys.iter().map(|p| 8 * p.outer.len() + std::mem::size_of_val(p)).sum::<usize>();
    // Looks that differ only in their projection share a material.
    let mut mat_ids: Map<crate::eval::tree::LookKey, u32> = Map::default();
    let mut mat_of_look = vec![u32::MAX; tree.looks.len()];
    // Which nodes have any geometry below them (children come after parents in the arena).
    let mut has_geom = vec![false; tree.nodes.len()];
    // The mesh each drawn terminal draws (`u32::MAX`: none); its material is its look's.
    let mut mesh_of: Vec<u32> = vec![u32::MAX; tree.nodes.len()];
    let mut own = OwnAssets::default();
    let order = {
        let mut v = Vec::with_capacity(tree.nodes.len());
        tree.walk(|id, _| v.push(id));
        v
    };
    // First, which terminals share a mesh, charging each distinct mesh what it takes at
    // least: a model of too many different meshes stops here, in one cheap pass, before
    // any of them is built (building them first took 15 s to reach the budget).
    // The keys are made a chunk of `order` per task, each chunk numbering its own keys;
    // then the chunks' keys are numbered in chunk order, which numbers them as one pass
    // over `order` would, and the budget stops at the same shape for any number of threads.
    // `mesh_index` follows `order`: the mesh of each node of the walk.
    let mut mesh_index = vec![u32::MAX; order.len()];
    let chunk_keys: Vec<Vec<(Vec<u32>, u32)>> = mesh_index
        .par_chunks_mut(KEY_CHUNK)
        .zip(order.par_chunks(KEY_CHUNK))
        .map(|(local, ids)| chunk_keys(tree, ids, local))
        .collect();
    let mut least = Vec::new();
    {
        let mut mesh_ids: Map<Vec<u32>, u32> = Map::default();
        let mut global = Vec::new();
        for (local, keys) in mesh_index.chunks_mut(KEY_CHUNK).zip(chunk_keys) {
            global.clear();
            for (k, id) in keys {
                let m = match mesh_ids.get(k.as_slice()) {
                    Some(&m) => m,
                    None => {
                        let n = &tree.nodes[id as usize];
                        let m = least.len() as u32;
                        let at_least = least_mesh_bytes(tree, &n.geom, n.scope.size, opts);
                        bytes += unique_charge(at_least, k.len());
                        if bytes > opts.max_memory {
                            return Err(memory_spent(tree, id, opts, "unique meshes"));
                        }
                        least.push(at_least);
                        mesh_ids.insert(k, m);
                        m
                    }
                };
                global.push(m);
            }
            for l in local.iter_mut().filter(|l| **l != u32::MAX) {
                *l = global[*l as usize];
            }
        }
    }
    for (&id, &mi) in order.iter().zip(&mesh_index) {
        let n = &tree.nodes[id as usize];
        if !drawn(n) {
            continue;
        }
        if let Some((asset, fit)) = own_asset(tree, n) {
            let mut cx = PartsCx { scene: &mut scene, mat_ids: &mut mat_ids, stats: &mut stats, bytes: &mut bytes };
            if own.draw(tree, id, asset, fit, opts, &mut cx)? {
                mark_drawn(tree, &mut has_geom, id);
            }
            continue;
        }
        let uv = tree.looks[n.look as usize].uv_scale;
        if mi as usize >= scene.meshes.len() {
            if stats.vertices + predicted_vertices(tree, &n.geom, opts) > opts.max_vertices {
                return Err(too_many_vertices(tree, id, opts, "would have"));
            }
            let mut m = geometry_mesh(tree, &n.geom, n.scope.size, opts)
                .map_err(|e| Diagnostic::error(Code::Asset, n.span, format!("cannot read the asset: {e}")))?;
            if let Some(p) = local_uv(tree, n) {
                project_uvs(&mut m, &p);
            } else if uv != 1.0 {
                m.scale_uvs(1.0 / uv);
            }
            // Now what it really takes (the least was counted already); meshes are
            // made in the order the first pass numbered them.
            bytes = bytes - 2 * least[mi as usize] + 2 * mesh_bytes(&m);
            if bytes > opts.max_memory {
                return Err(memory_spent(tree, id, opts, "unique meshes"));
            }
            debug_assert_eq!(mi as usize, scene.meshes.len());
            scene.meshes.push(m);
        }
        let mesh = &scene.meshes[mi as usize];
        if mesh.is_empty() {
            continue;
        }
        stats.terminals += 1;
        stats.triangles += mesh.triangle_count();
        stats.vertices += mesh.vertex_count();
        if stats.vertices > opts.max_vertices {
            return Err(too_many_vertices(tree, id, opts, "has"));
        }
        let mat = match mat_of_look[n.look as usize] {
            u32::MAX => {
                let m = look_material(tree, n.look, &mut scene, &mut mat_ids);
                mat_of_look[n.look as usize] = m;
                m
            }
            m => m,
        };
        debug_assert_eq!(mat_of_look[n.look as usize], mat);
        mesh_of[id as usize] = mi;
        mark_drawn(tree, &mut has_geom, id);
    }
    let part_base = scene.meshes.len() as u32;
    scene.meshes.append(&mut own.meshes);
    stats.unique_meshes = scene.meshes.len();
    drop(mesh_index);
    let layout =
        Layout { tree, has_geom: &has_geom, mesh_of: &mesh_of, mat_of_look: &mat_of_look, parts: &own.of, part_base };
    // How many scene nodes each tree node makes and what they cost, on the pool's threads;
    // then, in order, where each node's first scene node goes and the budget (the error
    // names the same shape on any number of threads).
    let counted: Vec<(u32, u32)> =
        order.par_iter().with_min_len(CHUNK).map_init(Names::default, |names, &id| layout.count(names, id)).collect();
    let mut scene_id = vec![u32::MAX; tree.nodes.len()];
    let mut total = 0usize;
    for (at, (&id, &(block, charge))) in order.iter().zip(&counted).enumerate() {
        if block == 0 {
            continue;
        }
        bytes += charge as usize;
        if bytes > opts.max_memory {
            return Err(memory_spent(tree, id, opts, "scene nodes"));
        }
        scene_id[id as usize] = total as u32;
        // The walk starts at the root and reaches every other node from its parent, so
        // only its first node can be a root (not reading every node's parent here saves
        // a cache miss a node on this serial pass).
        if at == 0 && tree.nodes[id as usize].parent == u32::MAX {
            scene.roots.push(total as u32);
        }
        total += block as usize;
    }
    // Which tree node (its place in `order`) each scene node comes from.
    let mut owner = Vec::with_capacity(total);
    for (at, &(block, _)) in counted.iter().enumerate() {
        owner.extend(std::iter::repeat_n(at as u32, block as usize));
    }
    drop(counted);
    // The nodes themselves, each written in its place (children are known from the tree),
    // so they are the same for any number of threads.
    let Scene { nodes, materials, .. } = &mut scene;
    let materials = &*materials;
    (0..total as u32)
        .into_par_iter()
        .with_min_len(CHUNK)
        .map_init(Names::default, |names, s| {
            let id = order[owner[s as usize] as usize];
            layout.node(names, materials, &scene_id, id, s - scene_id[id as usize])
        })
        .collect_into_vec(nodes);
    Ok((scene, stats))
}

/// Nodes of the walk one task of the first pass keys at least.
const KEY_CHUNK: usize = 8192;

/// The symbol a tree node's scene node is named by: its label, or its rule's name.
fn name_symbol(n: &crate::eval::Node) -> u32 {
    if n.label != 0 {
        n.label
    } else {
        n.name
    }
}

/// Whether a tree node becomes geometry.
fn drawn(n: &crate::eval::Node) -> bool {
    n.is_terminal() && n.flags & flags::DELETED == 0 && !matches!(n.geom, Geom::None)
}

/// The mesh keys of the nodes `ids` (a chunk of the walk): writes into `local` the number,
/// in this chunk, of each node's key (left `u32::MAX` for a node meshed otherwise) and
/// returns the chunk's distinct keys in order of first use, each with its first node.
fn chunk_keys(tree: &ShapeTree, ids: &[u32], local: &mut [u32]) -> Vec<(Vec<u32>, u32)> {
    let mut k = Vec::with_capacity(16);
    let mut numbers: Map<Vec<u32>, u32> = Map::default();
    let mut keys: Vec<(Vec<u32>, u32)> = Vec::new();
    // Neighbours often share a mesh: the last key is compared before any hashing.
    let mut last = u32::MAX;
    for (&id, out) in ids.iter().zip(local) {
        let n = &tree.nodes[id as usize];
        if !drawn(n) || own_asset(tree, n).is_some() {
            continue;
        }
        let proj = local_uv(tree, n);
        key(&mut k, tree, &n.geom, n.scope.size, tree.looks[n.look as usize].uv_scale, proj.as_ref());
        if last != u32::MAX && keys[last as usize].0 == k {
            *out = last;
            continue;
        }
        let m = match numbers.get(k.as_slice()) {
            Some(&m) => m,
            None => {
                let m = keys.len() as u32;
                numbers.insert(k.clone(), m);
                keys.push((k.clone(), id));
                m
            }
        };
        *out = m;
        last = m;
    }
    keys
}

/// Scene nodes a parallel loop makes at least per task: a node costs tens of nanoseconds,
/// a task switch more.
const CHUNK: usize = 2048;

/// The names and sources of scene nodes, made once per thread (they are shared `Arc`s: a
/// city has millions of nodes and a few dozen names). Names are looked up by symbol; a
/// source in a small table by its place first (a rule file has a few dozen), then in a map.
/// Slots of [`Names`]' table of recent sources.
const RECENT_SOURCES: usize = 64;

/// A scene node's `source`, shared.
type Source = Option<Arc<str>>;

#[derive(Default)]
struct Names {
    by_symbol: Vec<Option<Arc<str>>>,
    recent: Vec<Option<((u32, u32), Source)>>,
    sources: Map<(u32, u32), Option<Arc<str>>>,
}

impl Names {
    /// The label of node `id`, or its rule's name.
    #[inline]
    fn name(&mut self, tree: &ShapeTree, id: u32) -> &Arc<str> {
        let n = &tree.nodes[id as usize];
        let symbol = name_symbol(n) as usize;
        if self.by_symbol.len() <= symbol {
            self.by_symbol.resize(symbol + 1, None);
        }
        self.by_symbol[symbol].get_or_insert_with(|| Arc::from(tree.symbols.name(symbol as u32)))
    }

    /// The `file:line` of the rule that made node `id`.
    #[inline]
    fn source(&mut self, tree: &ShapeTree, id: u32) -> &Option<Arc<str>> {
        let n = &tree.nodes[id as usize];
        let place = (n.span.file, n.span.start);
        if self.recent.is_empty() {
            self.recent.resize(RECENT_SOURCES, None);
        }
        let mix = (place.0.rotate_left(16) ^ place.1).wrapping_mul(0x9E37_79B9) >> 26;
        let slot = &mut self.recent[mix as usize % RECENT_SOURCES];
        if slot.as_ref().is_none_or(|(p, _)| *p != place) {
            let source = self.sources.entry(place).or_insert_with(|| tree.source_of(id).map(Arc::from)).clone();
            *slot = Some((place, source));
        }
        &slot.as_ref().expect("just filled").1
    }
}

/// What the scene nodes of a tree node are made from, once every terminal is meshed.
struct Layout<'a> {
    tree: &'a ShapeTree,
    /// Which tree nodes have geometry at or below them.
    has_geom: &'a [bool],
    /// The (mesh, material) each drawn terminal draws.
    mesh_of: &'a [u32],
    /// The material of each look that a terminal's mesh is drawn with.
    mat_of_look: &'a [u32],
    /// Assets drawn with their own materials: node id → (part mesh, material).
    parts: &'a HashMap<u32, Vec<(u32, u32)>>,
    /// Index of the first part mesh in the scene's meshes.
    part_base: u32,
}

impl Layout<'_> {
    /// Whether `id` has drawn children: a shape that is drawn and also has drawn children
    /// (`A --> [ … B ]` leaves A as geometry) becomes a group at the identity with its own
    /// mesh as a child, so the children's world transforms are not composed with A's.
    fn grouped(&self, id: u32) -> bool {
        self.tree.nodes[id as usize].children().any(|c| self.has_geom[c as usize])
    }

    /// The (mesh, material) terminal `id` draws itself, if any.
    fn mesh_of(&self, id: u32) -> Option<(u32, u32)> {
        let m = self.mesh_of[id as usize];
        (m != u32::MAX).then(|| (m, self.mat_of_look[self.tree.nodes[id as usize].look as usize]))
    }

    fn parts_of(&self, id: u32) -> Option<&[(u32, u32)]> {
        if self.parts.is_empty() {
            return None;
        }
        self.parts.get(&id).map(Vec::as_slice)
    }

    /// The scene nodes of tree node `id` (0 without geometry), and what its node and its
    /// object in the written JSON cost: the node; with asset parts, a node at the scope
    /// when grouped and a node per part when there are several; its own mesh's node when
    /// grouped, last.
    fn count(&self, names: &mut Names, id: u32) -> (u32, u32) {
        if !self.has_geom[id as usize] {
            return (0, 0);
        }
        let grouped = self.grouped(id);
        let mut block = 1;
        if let Some(parts) = self.parts_of(id) {
            block += u32::from(grouped) + if parts.len() >= 2 { parts.len() as u32 } else { 0 };
        }
        block += u32::from(grouped && self.mesh_of[id as usize] != u32::MAX);
        // Only the lengths: the name's straight from the symbols, no shared string made.
        let n = &self.tree.nodes[id as usize];
        let name = self.tree.symbols.name(name_symbol(n)).len();
        let source = names.source(self.tree, id).as_ref().map_or(0, |s| s.len());
        let charge = std::mem::size_of::<SceneNode>() + 2 * (name + source) + 256;
        (block, u32::try_from(charge).unwrap_or(u32::MAX))
    }

    /// Scene node `sub` of tree node `id` (see [`Layout::count`]); `scene_id` is where each
    /// tree node's first scene node goes.
    fn node(&self, names: &mut Names, materials: &[MaterialDef], scene_id: &[u32], id: u32, sub: u32) -> SceneNode {
        let tree = self.tree;
        let n = &tree.nodes[id as usize];
        let sid = scene_id[id as usize];
        let grouped = self.grouped(id);
        let parts = self.parts_of(id);
        let name = names.name(tree, id).clone();
        let source = names.source(tree, id).clone();
        let labelled = n.label != 0;
        // Called once on every path, so the source is moved in, not cloned again.
        let node = move |name: Arc<str>, translation, rotation, mesh, children, labelled| SceneNode {
            name,
            translation,
            rotation,
            scale: Vec3::ONE,
            mesh,
            children,
            source,
            labelled,
        };
        let several = parts.filter(|p| p.len() >= 2);
        let part_nodes = |first: u32| several.map_or(Vec::new(), |p| (first..first + p.len() as u32).collect());
        let mesh_of = self.mesh_of(id);
        let own_mesh = mesh_of.filter(|_| grouped);
        if sub == 0 {
            let (translation, rotation, mesh) = match (mesh_of, parts) {
                (Some(m), _) if !grouped => (n.scope.origin, n.scope.rot, Some(m)),
                (_, Some(p)) if !grouped => (n.scope.origin, n.scope.rot, single_part(p, self.part_base)),
                _ => (Vec3::ZERO, glam::Quat::IDENTITY, None),
            };
            let drawn_children = n.children().filter(|&c| self.has_geom[c as usize]);
            let mut children = match parts {
                Some(_) if grouped => vec![sid + 1],
                Some(_) => part_nodes(sid + 1),
                // Allocated once at its size (a city has millions of these lists).
                None => Vec::with_capacity(usize::from(own_mesh.is_some()) + drawn_children.clone().count()),
            };
            if own_mesh.is_some() {
                let block = 1 + parts.map_or(0, |p| u32::from(grouped) + several.map_or(0, |_| p.len() as u32));
                children.push(sid + block);
            }
            children.extend(drawn_children.map(|c| scene_id[c as usize]));
            return node(name, translation, rotation, mesh, children, labelled);
        }
        let Some(p) = parts else {
            // The only other node of a terminal without parts: its own mesh's.
            return node(name, n.scope.origin, n.scope.rot, own_mesh, Vec::new(), labelled);
        };
        if grouped && sub == 1 {
            let one = single_part(p, self.part_base);
            return node(name, n.scope.origin, n.scope.rot, one, part_nodes(sid + 2), labelled);
        }
        let first = if grouped { 2 } else { 1 };
        let (m, mat) = p[(sub - first) as usize];
        let part_name: Arc<str> = Arc::from(materials[mat as usize].name.as_str());
        node(part_name, Vec3::ZERO, glam::Quat::IDENTITY, Some((self.part_base + m, mat)), Vec::new(), false)
    }
}

/// The scene material of a look: one per material key (looks that differ only in their
/// projection share it), made on first use.
fn look_material(
    tree: &ShapeTree,
    look: u32,
    scene: &mut Scene,
    ids: &mut Map<crate::eval::tree::LookKey, u32>,
) -> u32 {
    *ids.entry(tree.looks[look as usize].material_key()).or_insert_with(|| {
        scene.materials.push(material(tree, look));
        (scene.materials.len() - 1) as u32
    })
}

/// An inserted asset that keeps its own materials ([`crate::eval::tree::asset_look::OWN`]):
/// its asset id and fit.
fn own_asset(tree: &ShapeTree, n: &crate::eval::Node) -> Option<(u32, crate::geom::asset::Fit)> {
    match n.geom {
        Geom::Asset(a, fit) if tree.looks[n.look as usize].asset & crate::eval::tree::asset_look::OWN != 0 => {
            Some((a, fit))
        }
        _ => None,
    }
}

/// Marks a drawn node and its ancestors as having geometry.
fn mark_drawn(tree: &ShapeTree, has_geom: &mut [bool], mut up: u32) {
    while !has_geom[up as usize] {
        has_geom[up as usize] = true;
        up = tree.nodes[up as usize].parent;
        if up == u32::MAX {
            break;
        }
    }
}

/// What drawing an asset's parts adds to.
struct PartsCx<'a> {
    scene: &'a mut Scene,
    mat_ids: &'a mut Map<crate::eval::tree::LookKey, u32>,
    stats: &'a mut MeshStats,
    bytes: &'a mut usize,
}

/// Assets drawn with their own materials: a scene node of one (mesh, material) per material
/// of the asset. Each file is read once and each fit of it meshed once; the meshes go after
/// the terminals' meshes (`part_base`), since those are numbered before they are built.
#[derive(Default)]
struct OwnAssets {
    files: HashMap<u32, std::sync::Arc<geom::asset::LoadedAsset>>,
    /// (asset, fit, size) → the part meshes, indices into `meshes`.
    fitted: HashMap<[u32; 5], Vec<u32>>,
    /// (asset, the part's material or `u32::MAX` for none, look) → a scene material.
    mats: HashMap<(u32, u32, u32), u32>,
    meshes: Vec<Mesh>,
    /// Node id → its parts: (index into `meshes`, material).
    of: HashMap<u32, Vec<(u32, u32)>>,
}

impl OwnAssets {
    /// Meshes the asset of node `id` by its parts; false when it has no triangles.
    fn draw(
        &mut self,
        tree: &ShapeTree,
        id: u32,
        asset: u32,
        fit: geom::asset::Fit,
        opts: &MeshOptions,
        cx: &mut PartsCx,
    ) -> Result<bool, Diagnostic> {
        let n = &tree.nodes[id as usize];
        let unreadable = |e: String| Diagnostic::error(Code::Asset, n.span, format!("cannot read the asset: {e}"));
        let file = match self.files.get(&asset) {
            Some(f) => f.clone(),
            None => {
                let policy = tree.sources.as_ref().and_then(|s| s.read_policy());
                let f = geom::asset::load_asset_in(&tree.assets[asset as usize], policy, true).map_err(unreadable)?;
                let f = std::sync::Arc::new(f);
                self.files.insert(asset, f.clone());
                f
            }
        };
        let size = n.scope.size;
        let key = [asset, fit.bits(), size.x.to_bits(), size.y.to_bits(), size.z.to_bits()];
        if !self.fitted.contains_key(&key) {
            let mut meshes: Vec<Mesh> = file.parts.iter().map(|p| p.mesh.clone()).collect();
            geom::asset::fit_parts(&mut meshes, size, fit);
            *cx.bytes += meshes.iter().map(|m| 2 * mesh_bytes(m)).sum::<usize>();
            if *cx.bytes > opts.max_memory {
                return Err(memory_spent(tree, id, opts, "unique meshes"));
            }
            let first = self.meshes.len() as u32;
            self.meshes.append(&mut meshes);
            self.fitted.insert(key, (first..self.meshes.len() as u32).collect());
        }
        let mut parts = Vec::with_capacity(file.parts.len());
        for (part, &mi) in file.parts.iter().zip(&self.fitted[&key]) {
            let m = &self.meshes[mi as usize];
            cx.stats.triangles += m.triangle_count();
            cx.stats.vertices += m.vertex_count();
            let mat = match part.material {
                None => look_material(tree, n.look, cx.scene, cx.mat_ids),
                Some(k) => *self.mats.entry((asset, k as u32, n.look)).or_insert_with(|| {
                    cx.scene.materials.push(asset_material(tree, n.look, &file.materials[k]));
                    (cx.scene.materials.len() - 1) as u32
                }),
            };
            parts.push((mi, mat));
        }
        if cx.stats.vertices > opts.max_vertices {
            return Err(too_many_vertices(tree, id, opts, "has"));
        }
        if parts.is_empty() {
            return Ok(false);
        }
        cx.stats.terminals += 1;
        *cx.bytes += parts.len() * (std::mem::size_of::<SceneNode>() + 256);
        self.of.insert(id, parts);
        Ok(true)
    }
}

/// An asset's material, with the factors the rules wrote after the insert.
fn asset_material(tree: &ShapeTree, look: u32, m: &geom::asset::AssetMaterial) -> MaterialDef {
    use crate::eval::tree::asset_look as bit;
    let l = &tree.looks[look as usize];
    let mut def = MaterialDef {
        name: m.name.clone(),
        base_color: m.base_color,
        metallic: m.metallic,
        roughness: m.roughness,
        texture: None,
        emissive: m.emissive,
        image: m.image.clone(),
    };
    if let (true, Some(r)) = (l.asset & bit::ROUGHNESS != 0, l.roughness) {
        def.roughness = r;
        def.name.push_str(&format!("_r{:02}", (r * 100.0).round() as u32));
    }
    if let (true, Some(v)) = (l.asset & bit::METALLIC != 0, l.metallic) {
        def.metallic = v;
        def.name.push_str(&format!("_m{:02}", (v * 100.0).round() as u32));
    }
    if l.asset & bit::EMISSIVE != 0 {
        def.emissive = l.emissive.map(srgb_to_linear);
        def.name.push_str("_e");
    }
    def
}

/// The one part of an asset of one material, which its node draws itself.
fn single_part(parts: &[(u32, u32)], base: u32) -> Option<(u32, u32)> {
    match parts {
        [(m, mat)] => Some((base + m, *mat)),
        _ => None,
    }
}
