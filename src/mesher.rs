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
use crate::scene::{ChildRange, MaterialDef, Scene, SceneNode};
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
    /// The scene is to be written with a glTF node for every scene node (`--instancing
    /// never`, and the server's models): the JSON of every node counts against the memory
    /// budget. Otherwise only that of the nodes instancing cannot fold (those with
    /// children, or a label) does; a leaf left on its own because its mesh has few uses is
    /// covered by what its mesh is charged.
    pub per_node_json: bool,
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
            max_memory: crate::eval::budget::DEFAULT_MAX_MEMORY,
            per_node_json: false,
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

/// What overflowed the memory budget in the mesher.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Overflow {
    /// The distinct meshes (with the tree they are made from), which need `at_least`
    /// bytes when that is known.
    Meshes { at_least: Option<usize> },
    /// The scene's nodes (with the tree and the meshes): the model needs `needs` bytes.
    Nodes { needs: usize, nodes: usize },
}

/// The memory budget's error: says what overflowed and names the rule chain of the shape
/// being meshed.
fn memory_spent(tree: &ShapeTree, id: u32, opts: &MeshOptions, what: Overflow) -> Diagnostic {
    let limit = crate::eval::budget::fmt_bytes(opts.max_memory);
    let (message, why) = match what {
        Overflow::Meshes { at_least } => (
            match at_least {
                Some(n) => format!(
                    "the model needs at least {} of memory, more than {limit} (unique meshes)",
                    crate::eval::budget::fmt_bytes(n)
                ),
                None => format!("the model needs more than {limit} of memory (unique meshes)"),
            },
            "shapes of many different sizes each need a mesh of their own".to_string(),
        ),
        Overflow::Nodes { needs, nodes } => (
            format!(
                "the model needs about {} of memory, more than {limit} (scene nodes)",
                crate::eval::budget::fmt_bytes(needs)
            ),
            format!(
                "the shape tree and its {nodes} scene nodes (one for each drawn shape and each shape above one) \
                 are held together while the model is written"
            ),
        ),
    };
    Diagnostic::error(Code::BudgetMemory, tree.nodes[id as usize].span, message)
        .with_label("while meshing this shape")
        .with_help(format!(
            "rule chain: {}; {why}; raise the limit with --max-memory if this is intended",
            tree.chain(id)
        ))
}

/// Bytes of the mesher's own lists per tree node, held while the scene nodes are made:
/// the walk, each node's mesh and scene node, which have geometry, and their counts.
const WALK_BYTES: usize = 4 + 4 + 4 + 1 + 12;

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
    let mut bytes = tree.nodes.len() * (std::mem::size_of::<crate::eval::Node>() + WALK_BYTES)
        + tree.polys.iter().map(|p| 8 * p.outer.len() + std::mem::size_of_val(p)).sum::<usize>();
    // Looks that differ only in their projection share a material.
    let mut mat_ids: Map<crate::eval::tree::LookKey, u32> = Map::default();
    let mut mat_of_look = vec![u32::MAX; tree.looks.len()];
    // Which nodes have any geometry below them (children come after parents in the arena).
    let mut has_geom = vec![false; tree.nodes.len()];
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
    // `mesh_index` follows `order`: the mesh of each node of the walk (once the meshes are
    // built, only of a terminal that draws it; its material is its look's).
    let mut mesh_index = vec![u32::MAX; order.len()];
    let chunk_keys: Vec<Vec<(Vec<u32>, u32)>> = mesh_index
        .par_chunks_mut(KEY_CHUNK)
        .zip(order.par_chunks(KEY_CHUNK))
        .map(|(local, ids)| chunk_keys(tree, ids, local))
        .collect();
    let mut least = Vec::new();
    // The first shape whose mesh overflows the budget: the pass goes on to the end, to say
    // how much the distinct meshes need at least.
    let mut over = None;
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
                        if bytes > opts.max_memory && over.is_none() {
                            over = Some(id);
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
    if let Some(id) = over {
        return Err(memory_spent(tree, id, opts, Overflow::Meshes { at_least: Some(bytes) }));
    }
    for (&id, at_mesh) in order.iter().zip(mesh_index.iter_mut()) {
        let mi = *at_mesh;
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
                return Err(memory_spent(tree, id, opts, Overflow::Meshes { at_least: None }));
            }
            debug_assert_eq!(mi as usize, scene.meshes.len());
            scene.meshes.push(m);
        }
        let mesh = &scene.meshes[mi as usize];
        if mesh.is_empty() {
            *at_mesh = u32::MAX;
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
        mark_drawn(tree, &mut has_geom, id);
    }
    let part_base = scene.meshes.len() as u32;
    scene.meshes.append(&mut own.meshes);
    stats.unique_meshes = scene.meshes.len();
    scene.names = (0..tree.symbols.len() as u32).map(|s| Arc::from(tree.symbols.name(s))).collect();
    let part_names: Vec<u32> = match own.of.is_empty() {
        true => Vec::new(),
        false => {
            let names: Vec<String> = scene.materials.iter().map(|m| m.name.clone()).collect();
            names.iter().map(|m| scene.name_id(m)).collect()
        }
    };
    let layout = Layout {
        tree,
        mesh_at: &mesh_index,
        mat_of_look: &mat_of_look,
        parts: &own.of,
        part_base,
        part_names: &part_names,
        per_node_json: opts.per_node_json,
    };
    let plan = plan_nodes(&layout, &order, &has_geom, &mut scene, &mut bytes, opts)?;
    drop(has_geom);
    fill_nodes(&layout, &order, &plan, &mut scene);
    Ok((scene, stats))
}

/// Where the scene nodes go, found before any is made: the first scene node of each tree
/// node, and where each chunk of the walk puts its nodes and its children's ids.
struct NodePlan {
    /// The first scene node of each tree node (`u32::MAX`: none, it has no geometry).
    scene_id: Vec<u32>,
    /// Per chunk of the walk ([`CHUNK`] nodes), and one past the last: its first scene
    /// node and its first place in the scene's `child_ids`.
    starts: Vec<(usize, usize)>,
    /// The index in the scene's sources of each place (file, offset) a node comes from.
    sources: Map<(u32, u32), Option<u32>>,
}

/// Counts the scene nodes of every tree node and their children on the pool's threads, a
/// chunk of the walk per task; then, in order, numbers the nodes and their sources and
/// charges the budget (the error names the same shape on any number of threads).
fn plan_nodes(
    layout: &Layout,
    order: &[u32],
    has_geom: &[bool],
    scene: &mut Scene,
    bytes: &mut usize,
    opts: &MeshOptions,
) -> Result<NodePlan, Diagnostic> {
    let tree = layout.tree;
    // One list for the whole walk, not one a chunk: freed, it goes back to the system
    // before the nodes are made, where the memory peaks.
    let mut blocks = vec![(0u32, 0u32); order.len()];
    let counted: Vec<Counted> = blocks
        .par_chunks_mut(CHUNK)
        .zip(order.par_chunks(CHUNK))
        .enumerate()
        .map_init(SourceLens::default, |lens, (chunk, (out, ids))| layout.count(lens, has_geom, chunk, ids, out))
        .collect();
    let mut plan = NodePlan {
        scene_id: vec![u32::MAX; tree.nodes.len()],
        starts: Vec::with_capacity(counted.len() + 1),
        sources: Map::default(),
    };
    let mut by_text: Map<String, u32> = Map::default();
    let (mut total, mut kids) = (0usize, 0usize);
    for (chunk, c) in counted.iter().enumerate() {
        for &(place, id) in &c.places {
            plan.sources.entry(place).or_insert_with(|| {
                let text = tree.source_of(id)?;
                Some(*by_text.entry(text).or_insert_with_key(|t| {
                    scene.sources.push(Arc::from(t.as_str()));
                    (scene.sources.len() - 1) as u32
                }))
            });
        }
        plan.starts.push((total, kids));
        let at = chunk * CHUNK;
        let these = &blocks[at..order.len().min(at + CHUNK)];
        for (j, (&id, &(block, charge))) in order[at..].iter().zip(these).enumerate() {
            if block == 0 {
                continue;
            }
            *bytes += charge as usize;
            if *bytes > opts.max_memory {
                // What the whole scene would need: the rest of the walk's charges too.
                let rest = blocks[at + j + 1..].iter().map(|&(_, c)| c as usize).sum::<usize>();
                let nodes = total + blocks[at + j..].iter().map(|&(b, _)| b as usize).sum::<usize>();
                return Err(memory_spent(tree, id, opts, Overflow::Nodes { needs: *bytes + rest, nodes }));
            }
            plan.scene_id[id as usize] = total as u32;
            // The walk starts at the root and reaches every other node from its parent, so
            // only its first node can be a root (not reading every node's parent here saves
            // a cache miss a node on this serial pass).
            if chunk == 0 && j == 0 && tree.nodes[id as usize].parent == u32::MAX {
                scene.roots.push(0);
            }
            total += block as usize;
        }
        kids += c.kids;
    }
    plan.starts.push((total, kids));
    Ok(plan)
}

/// Makes the scene nodes and their lists of children, a chunk of the walk per task on the
/// pool's threads, each in its own slices of `nodes` and `child_ids` (planned before), so
/// they are the same for any number of threads.
fn fill_nodes(layout: &Layout, order: &[u32], plan: &NodePlan, scene: &mut Scene) {
    let (total, kids) = plan.starts.last().copied().unwrap_or((0, 0));
    scene.nodes.par_extend(rayon::iter::repeat_n(SceneNode::default(), total));
    scene.child_ids = vec![0; kids];
    let mut jobs = Vec::with_capacity(plan.starts.len());
    let (mut nodes, mut child_ids) = (&mut scene.nodes[..], &mut scene.child_ids[..]);
    for (chunk, w) in plan.starts.windows(2).enumerate() {
        let (these, rest) = std::mem::take(&mut nodes).split_at_mut(w[1].0 - w[0].0);
        let (their_kids, kids_rest) = std::mem::take(&mut child_ids).split_at_mut(w[1].1 - w[0].1);
        (nodes, child_ids) = (rest, kids_rest);
        let ids = &order[chunk * CHUNK..order.len().min((chunk + 1) * CHUNK)];
        jobs.push((chunk * CHUNK, ids, Fill { nodes: these.iter_mut(), kids: their_kids, at: 0, base: w[0].1 as u32 }));
    }
    jobs.into_par_iter().for_each_init(SourceIds::default, |sources, (first, ids, mut out)| {
        for (at, &id) in (first..).zip(ids) {
            let sid = plan.scene_id[id as usize];
            if sid == u32::MAX {
                continue;
            }
            let n = &layout.tree.nodes[id as usize];
            let source = sources.get((n.span.file, n.span.start), &plan.sources);
            let drawn = |c: u32| plan.scene_id[c as usize] != u32::MAX;
            let first_node = |c: u32| plan.scene_id[c as usize];
            layout.block(at, id, sid, (name_symbol(n), source), drawn, first_node, &mut out);
        }
        debug_assert!(out.nodes.next().is_none() && out.at == out.kids.len(), "every planned node is made");
    });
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

/// Tree nodes (of the walk) a task of the scene's passes takes: a node costs tens of
/// nanoseconds, a task switch more.
const CHUNK: usize = 2048;

/// Slots of the tables of recent sources ([`SourceLens`], [`SourceIds`]): a rule file has
/// a few dozen places nodes come from.
const RECENT_SOURCES: usize = 64;

/// The place a node comes from: its span's (file, start).
type Place = (u32, u32);

/// The slot of a place in a table of [`RECENT_SOURCES`].
fn recent_slot(place: Place) -> usize {
    ((place.0.rotate_left(16) ^ place.1).wrapping_mul(0x9E37_79B9) >> 26) as usize % RECENT_SOURCES
}

/// The lengths of the nodes' sources, one table per thread of the count: looked up in a
/// small table by place first, then in a map; each remembers the last chunk that met it
/// (its number plus one), so a chunk lists each of its places once.
#[derive(Default)]
struct SourceLens {
    recent: Vec<Option<(Place, usize, usize)>>,
    all: Map<Place, (usize, usize)>,
}

impl SourceLens {
    /// The length of node `id`'s source, and whether chunk `chunk` meets its place first.
    #[inline]
    fn get(&mut self, tree: &ShapeTree, id: u32, chunk: usize) -> (usize, bool) {
        let n = &tree.nodes[id as usize];
        let place = (n.span.file, n.span.start);
        if self.recent.is_empty() {
            self.recent.resize(RECENT_SOURCES, None);
        }
        let slot = &mut self.recent[recent_slot(place)];
        match slot {
            Some((p, len, seen)) if *p == place && *seen == chunk + 1 => (*len, false),
            _ => {
                let entry = self.all.entry(place).or_insert_with(|| (tree.source_of(id).map_or(0, |s| s.len()), 0));
                let first = entry.1 != chunk + 1;
                entry.1 = chunk + 1;
                *slot = Some((place, entry.0, chunk + 1));
                (entry.0, first)
            }
        }
    }
}

/// The nodes' sources as indices into the scene's, one table per thread of the fill: a
/// small table by place in front of the plan's map.
#[derive(Default)]
struct SourceIds {
    recent: Vec<Option<(Place, Option<u32>)>>,
}

impl SourceIds {
    #[inline]
    fn get(&mut self, place: Place, all: &Map<Place, Option<u32>>) -> Option<u32> {
        if self.recent.is_empty() {
            self.recent.resize(RECENT_SOURCES, None);
        }
        let slot = &mut self.recent[recent_slot(place)];
        match slot {
            Some((p, id)) if *p == place => *id,
            _ => {
                let id = all.get(&place).copied().flatten();
                *slot = Some((place, id));
                id
            }
        }
    }
}

/// What a chunk of the walk counted (besides each tree node's scene nodes and what they
/// cost): the ids its nodes' children lists hold; and the places its nodes come from, each
/// once (with a node from there), in order.
struct Counted {
    kids: usize,
    places: Vec<(Place, u32)>,
}

/// Where [`Layout::block`] puts scene nodes: counted ([`Tally`]) or written ([`Fill`]).
trait Sink {
    /// The next scene node, with these children.
    fn node(&mut self, node: SceneNode, children: impl Iterator<Item = u32>);
}

/// Counts scene nodes and their children.
#[derive(Default)]
struct Tally {
    nodes: u32,
    kids: u32,
}

impl Sink for Tally {
    fn node(&mut self, _: SceneNode, children: impl Iterator<Item = u32>) {
        self.nodes += 1;
        self.kids += children.count() as u32;
    }
}

/// Writes scene nodes into a chunk's slice of the scene's nodes and their children into
/// its slice of `child_ids`, which starts at `base`.
struct Fill<'o> {
    nodes: std::slice::IterMut<'o, SceneNode>,
    kids: &'o mut [u32],
    /// The next child's place in `kids`.
    at: usize,
    base: u32,
}

impl Sink for Fill<'_> {
    fn node(&mut self, node: SceneNode, children: impl Iterator<Item = u32>) {
        let start = self.at;
        for c in children {
            // The plan counted these very lists: the slice has room.
            if let Some(k) = self.kids.get_mut(self.at) {
                *k = c;
            }
            self.at += 1;
        }
        let children = ChildRange { start: self.base + start as u32, len: (self.at - start) as u32 };
        if let Some(slot) = self.nodes.next() {
            *slot = SceneNode { children, ..node };
        }
    }
}

/// What the scene nodes of a tree node are made from, once every terminal is meshed.
struct Layout<'a> {
    tree: &'a ShapeTree,
    /// The mesh each node of the walk draws itself, by its place in the walk (`u32::MAX`:
    /// none).
    mesh_at: &'a [u32],
    /// The material of each look that a terminal's mesh is drawn with.
    mat_of_look: &'a [u32],
    /// Assets drawn with their own materials: node id → (part mesh, material).
    parts: &'a HashMap<u32, Vec<(u32, u32)>>,
    /// See [`MeshOptions::per_node_json`].
    per_node_json: bool,
    /// Index of the first part mesh in the scene's meshes.
    part_base: u32,
    /// The name (in the scene's names) of each material's part nodes.
    part_names: &'a [u32],
}

impl Layout<'_> {
    /// The (mesh, material) the node `at` of the walk, tree node `n`, draws itself, if any.
    fn mesh_of(&self, at: usize, n: &crate::eval::Node) -> Option<(u32, u32)> {
        let m = self.mesh_at[at];
        (m != u32::MAX).then(|| (m, self.mat_of_look[n.look as usize]))
    }

    fn parts_of(&self, id: u32) -> Option<&[(u32, u32)]> {
        if self.parts.is_empty() {
            return None;
        }
        self.parts.get(&id).map(Vec::as_slice)
    }

    /// Counts the scene nodes of the chunk `ids` (number `chunk`) of the walk and their
    /// children, and writes into `blocks` each tree node's scene nodes and what its node
    /// and its object in the written JSON cost: the node, its children's ids, its name and
    /// source.
    fn count(
        &self,
        lens: &mut SourceLens,
        has_geom: &[bool],
        chunk: usize,
        ids: &[u32],
        blocks: &mut [(u32, u32)],
    ) -> Counted {
        let mut out = Counted { kids: 0, places: Vec::new() };
        for ((at, &id), block) in (chunk * CHUNK..).zip(ids).zip(blocks) {
            if !has_geom[id as usize] {
                continue;
            }
            let mut tally = Tally::default();
            self.block(at, id, 0, (0, None), |c| has_geom[c as usize], |_| 0, &mut tally);
            // Only the lengths: the name's straight from the symbols.
            let n = &self.tree.nodes[id as usize];
            let name = self.tree.symbols.name(name_symbol(n)).len();
            let (source, first) = lens.get(self.tree, id, chunk);
            if first {
                out.places.push(((n.span.file, n.span.start), id));
            }
            // The nodes and their lists of children; the JSON of those that are written
            // as nodes of their own (see [`MeshOptions::per_node_json`]).
            let json = self.per_node_json || tally.kids > 0 || n.label != 0;
            let charge = tally.nodes as usize * std::mem::size_of::<SceneNode>()
                + 4 * tally.kids as usize
                + if json { 2 * (name + source) + 256 } else { 0 };
            *block = (tally.nodes, u32::try_from(charge).unwrap_or(u32::MAX));
            out.kids += tally.kids as usize;
        }
        out
    }

    /// The scene nodes of tree node `id` (the `at`th of the walk, which has geometry), into
    /// `out` in order: its node, first at `sid`, named `name` with `source`; with asset
    /// parts, a node at the scope when grouped and a node per part when there are several;
    /// its own mesh's node when grouped, last. A shape that is drawn and also has drawn
    /// children (`A --> [ … B ]` leaves A as geometry) is grouped: a group at the identity
    /// with its own mesh as a child, so the children's world transforms are not composed
    /// with A's. `drawn(c)` says whether tree node `c` has geometry, `first_node(c)` where
    /// its first scene node goes.
    #[allow(clippy::too_many_arguments)]
    fn block(
        &self,
        at: usize,
        id: u32,
        sid: u32,
        (name, source): (u32, Option<u32>),
        drawn: impl Fn(u32) -> bool,
        first_node: impl Fn(u32) -> u32,
        out: &mut impl Sink,
    ) {
        let n = &self.tree.nodes[id as usize];
        let grouped = n.children().any(&drawn);
        let parts = self.parts_of(id);
        let labelled = n.label != 0;
        let node = |translation, rotation, mesh| SceneNode {
            name,
            translation,
            rotation,
            scale: Vec3::ONE,
            mesh,
            children: ChildRange::default(),
            source,
            labelled,
        };
        let several = parts.filter(|p| p.len() >= 2).unwrap_or(&[]);
        let n_parts = several.len() as u32;
        let mesh_of = self.mesh_of(at, n);
        let own_mesh = mesh_of.filter(|_| grouped);
        let (translation, rotation, mesh) = match (mesh_of, parts) {
            (Some(m), _) if !grouped => (n.scope.origin, n.scope.rot, Some(m)),
            (_, Some(p)) if !grouped => (n.scope.origin, n.scope.rot, single_part(p, self.part_base)),
            _ => (Vec3::ZERO, glam::Quat::IDENTITY, None),
        };
        let lead = match parts {
            Some(_) if grouped => sid + 1..sid + 2,
            Some(_) => sid + 1..sid + 1 + n_parts,
            None => 0..0,
        };
        let own_at = sid + 1 + parts.map_or(0, |_| u32::from(grouped) + n_parts);
        let drawn_children = n.children().filter(|&c| drawn(c)).map(first_node);
        out.node(node(translation, rotation, mesh), lead.chain(own_mesh.map(|_| own_at)).chain(drawn_children));
        if let Some(p) = parts {
            if grouped {
                out.node(node(n.scope.origin, n.scope.rot, single_part(p, self.part_base)), sid + 2..sid + 2 + n_parts);
            }
            for &(m, mat) in several {
                let name = self.part_names.get(mat as usize).copied().unwrap_or(0);
                let part = SceneNode { name, labelled: false, ..node(Vec3::ZERO, glam::Quat::IDENTITY, None) };
                out.node(SceneNode { mesh: Some((self.part_base + m, mat)), ..part }, std::iter::empty());
            }
        }
        if own_mesh.is_some() {
            out.node(node(n.scope.origin, n.scope.rot, own_mesh), std::iter::empty());
        }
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
                // Half of what is left: a fitted copy, charged twice, follows the file.
                let budget = geom::asset::AssetBudget {
                    max_bytes: opts.max_memory.saturating_sub(*cx.bytes) / 2,
                    max_vertices: opts.max_vertices.saturating_sub(cx.stats.vertices),
                };
                let f = geom::asset::load_asset_in(&tree.assets[asset as usize], policy, true, budget)
                    .map_err(unreadable)?;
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
                return Err(memory_spent(tree, id, opts, Overflow::Meshes { at_least: None }));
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
