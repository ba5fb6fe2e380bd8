//! Which scene nodes `EXT_mesh_gpu_instancing` replaces: the plan only, from the scene and
//! the [`Instancing`](super::Instancing) threshold. The accessors and nodes are written by
//! the private `gltf` module, which also decides nothing else about them.
//!
//! A node is instanceable when it is a leaf drawing a mesh (of drawn triangles), is not
//! labelled, and every node above it sits at the identity, so its own transform is its world
//! transform and moving it elsewhere in the hierarchy moves nothing. Instanceable nodes are
//! grouped by (nearest labelled ancestor, mesh and material, name, source); a group of at
//! least the threshold becomes one node under that ancestor (or a root). Unlabelled nodes
//! left with nothing under them are dropped (pruned); other nodes stay.
//!
//! Groups are numbered through hash maps but ordered by their keys (and their members by
//! node index), so the plan depends only on the scene.

use crate::scene::{Scene, SceneNode};
use glam::{Quat, Vec3};
use rayon::prelude::*;
use std::collections::HashMap;

/// Hash maps keyed by integers, looked up only (never iterated), so their seed changes
/// nothing written.
type Map<K, V> = HashMap<K, V, foldhash::fast::RandomState>;

/// What to write instead of the instanced nodes.
pub(crate) struct Plan {
    /// Per scene node: it is folded into a group or pruned, so it gets no glTF node.
    pub gone: Vec<bool>,
    /// The groups, in key order.
    pub groups: Vec<Group>,
}

/// One instanced node to write.
pub(crate) struct Group {
    /// The labelled ancestor it is a child of; `None` for a root.
    pub parent: Option<u32>,
    /// The (mesh, material) pair its shapes draw.
    pub pair: (u32, u32),
    /// The rotation every shape of the group has (not the identity), written on the node
    /// with the translations rotated back into its frame, so the group needs no ROTATION
    /// accessor; `None`: each instance has its own rotation, if any.
    pub rotation: Option<Quat>,
    /// Its shapes, in index order: each one's translation, rotation and scale is an instance.
    pub members: Vec<u32>,
}

/// Whether a node's transform is the identity, as the writer decides it (a rotation whose
/// vector part is zero is written as none).
fn identity(n: &SceneNode) -> bool {
    n.translation == Vec3::ZERO && n.scale == Vec3::ONE && n.rotation.normalize().xyz() == Vec3::ZERO
}

/// A (mesh, material) pair.
type Pair = (u32, u32);

/// A shape's group key: the labelled ancestor, the (mesh, material) pair, and its name and
/// source numbered by their text ([`Texts`]).
type GroupKey = (Option<u32>, Pair, u32, Option<u32>);

/// What one chunk of `order` found: its keys in order of first use, and each key's shapes
/// in index order.
#[derive(Default)]
struct Found {
    keys: Vec<GroupKey>,
    members: Vec<Vec<u32>>,
}

/// Nodes of `order` one task of the plan groups at least.
const PLAN_CHUNK: usize = 16 * 1024;

/// The plan for the reachable nodes `order` (index order, a checked forest) and `walk` (the
/// same nodes from the roots, each before its children, children in order): `drawn(pair)`
/// says whether a pair's mesh has triangles to write; groups of fewer than `min_uses` shapes
/// stay nodes.
pub(crate) fn plan(
    scene: &Scene,
    order: &[u32],
    walk: &[u32],
    min_uses: usize,
    drawn: impl Fn((u32, u32)) -> bool + Sync,
) -> Plan {
    let n = scene.nodes.len();
    // Parents before children: whether everything above is at the identity, and the
    // nearest labelled ancestor.
    let mut clear_above = vec![false; n];
    let mut scope: Vec<Option<u32>> = vec![None; n];
    for &r in &scene.roots {
        clear_above[r as usize] = true;
    }
    for &i in walk {
        let node = &scene.nodes[i as usize];
        let clear = clear_above[i as usize] && identity(node);
        let inner = if node.labelled { Some(i) } else { scope[i as usize] };
        for &c in scene.children(node) {
            clear_above[c as usize] = clear;
            scope[c as usize] = inner;
        }
    }

    // Instanceable shapes by group key, a chunk of `order` per task: most shapes have the
    // key of a shape just before them, found by the addresses of their strings without
    // hashing, the others by one hash lookup of integers.
    let (names, sources) = (Texts::new(&scene.names), Texts::new(&scene.sources));
    let found: Vec<Found> = order
        .par_chunks(PLAN_CHUNK)
        .map(|chunk| {
            let mut recent = Recent::default();
            let mut ids: Map<GroupKey, u32> = Map::default();
            let mut out = Found::default();
            for &i in chunk {
                let node = &scene.nodes[i as usize];
                let Some(pair) = node.mesh else { continue };
                if node.labelled || !scene.children(node).is_empty() || !clear_above[i as usize] || !drawn(pair) {
                    continue;
                }
                let name = names.id(node.name).unwrap_or(0);
                let source = node.source.and_then(|s| sources.id(s));
                let key = (scope[i as usize], pair, name, source);
                let slot = mix(u64::from(pair.0)
                    ^ (u64::from(pair.1) << 32)
                    ^ u64::from(name).rotate_left(17)
                    ^ source.map_or(u64::MAX, u64::from).rotate_left(41)
                    ^ key.0.map_or(u64::MAX, u64::from).rotate_left(7));
                let g = recent.get_or(slot, key, || {
                    let next = out.keys.len() as u32;
                    let g = *ids.entry(key).or_insert(next);
                    if g == next {
                        out.keys.push(key);
                        out.members.push(Vec::new());
                    }
                    g
                });
                out.members[g as usize].push(i);
            }
            out
        })
        .collect();
    // Not needed further (a city's are 32 MB).
    drop((clear_above, scope));

    // The chunks' keys merged in chunk order: a group's members stay in index order, and
    // the groups are numbered as one pass over `order` would number them.
    let mut group_ids: Map<GroupKey, u32> = Map::default();
    let mut keys = Vec::new();
    let mut members: Vec<Vec<u32>> = Vec::new();
    for chunk in found {
        for (key, list) in chunk.keys.into_iter().zip(chunk.members) {
            let next = keys.len() as u32;
            let g = *group_ids.entry(key).or_insert(next);
            if g == next {
                keys.push(key);
                members.push(list);
            } else {
                members[g as usize].extend_from_slice(&list);
            }
        }
    }
    drop(group_ids);
    // The groups in the order of their keys, the strings compared as strings.
    let mut ranked: Vec<u32> = (0..keys.len() as u32).collect();
    ranked.sort_unstable_by(|&a, &b| {
        let (ka, kb) = (&keys[a as usize], &keys[b as usize]);
        (ka.0, ka.1, names.get(ka.2), ka.3.map(|s| sources.get(s))).cmp(&(
            kb.0,
            kb.1,
            names.get(kb.2),
            kb.3.map(|s| sources.get(s)),
        ))
    });

    let min_uses = min_uses.max(1);
    let mut big: Vec<(Option<u32>, Pair, Vec<u32>)> = Vec::new();
    for g in ranked {
        let list = std::mem::take(&mut members[g as usize]);
        if list.len() >= min_uses {
            big.push((keys[g as usize].0, keys[g as usize].1, list));
        }
    }
    drop(members);
    // Each group split by rotation on the pool's threads, the pieces kept in key order.
    let split: Vec<Vec<Group>> = big
        .into_par_iter()
        .map(|(parent, pair, members)| {
            let mut groups = Vec::new();
            split_by_rotation(scene, parent, pair, members, min_uses, &mut groups);
            groups
        })
        .collect();
    let groups: Vec<Group> = split.into_iter().flatten().collect();
    let mut gone = vec![false; n];
    for g in &groups {
        for &m in &g.members {
            gone[m as usize] = true;
        }
    }

    // Prune unlabelled nodes without a mesh whose children are all gone, deepest first (a
    // node's index may be below or above its parent's, so go by the walk's order reversed).
    for &i in walk.iter().rev() {
        let node = &scene.nodes[i as usize];
        let children = scene.children(node);
        let emptied = !children.is_empty() && children.iter().all(|&c| gone[c as usize]);
        if emptied && node.mesh.is_none() && !node.labelled {
            gone[i as usize] = true;
        }
    }
    Plan { gone, groups }
}

/// Members of a group whose rotations' bits are held at once.
const BITS_CHUNK: usize = 64 * 1024;

/// Shapes that share a rotation (façades facing one way) are a group of their own with it on
/// the node: 12 bytes an instance instead of 28. The rest share one group, with a ROTATION
/// accessor. Classes are ordered by the bits of their rotation, members by index.
fn split_by_rotation(
    scene: &Scene,
    parent: Option<u32>,
    pair: (u32, u32),
    members: Vec<u32>,
    min_uses: usize,
    groups: &mut Vec<Group>,
) {
    let bits_of = |m: u32| scene.nodes[m as usize].rotation.normalize().to_array().map(f32::to_bits);
    let mut class_ids: Map<[u32; 4], u32> = Map::default();
    let mut classes: Vec<([u32; 4], usize)> = Vec::new();
    let mut recent = Recent::default();
    // The rotations' bits on the pool's threads (a normalisation each), then classed in
    // order; a piece of the members at a time (a city's 3 M rotations are 47 MB of bits).
    let mut class: Vec<u32> = Vec::with_capacity(members.len());
    let mut bits: Vec<[u32; 4]> = Vec::new();
    for piece in members.chunks(BITS_CHUNK) {
        piece.par_iter().with_min_len(4096).map(|&m| bits_of(m)).collect_into_vec(&mut bits);
        class.extend(bits.iter().map(|&bits| {
            let c = recent.get_or(mix(wide(bits[0], bits[1]) ^ wide(bits[2], bits[3]).rotate_left(29)), bits, || {
                let next = classes.len() as u32;
                let c = *class_ids.entry(bits).or_insert(next);
                if c == next {
                    classes.push((bits, 0));
                }
                c
            });
            classes[c as usize].1 += 1;
            c
        }));
    }
    drop(bits);
    // A class of its own only when it is big enough to be worth a node under `auto` too:
    // `always` would otherwise split a group into a node per rotation.
    let class_min = min_uses.max(super::AUTO_MIN_USES);
    let mut ranked: Vec<u32> = (0..classes.len() as u32).collect();
    ranked.sort_unstable_by_key(|&c| classes[c as usize].0);
    let own = |c: u32| classes[c as usize].1 >= class_min;
    let mut lists: Vec<Vec<u32>> =
        classes.iter().map(|&(_, len)| if len >= class_min { Vec::with_capacity(len) } else { Vec::new() }).collect();
    let mut rest = Vec::new();
    for (&m, &c) in members.iter().zip(&class) {
        if own(c) {
            lists[c as usize].push(m);
        } else {
            rest.push(m);
        }
    }
    for c in ranked {
        if !own(c) {
            continue;
        }
        let q = Quat::from_array(classes[c as usize].0.map(f32::from_bits));
        let rotation = (q.xyz() != Vec3::ZERO).then_some(q);
        groups.push(Group { parent, pair, rotation, members: std::mem::take(&mut lists[c as usize]) });
    }
    if rest.len() >= min_uses {
        groups.push(Group { parent, pair, rotation: None, members: rest });
    }
}

/// A scene's table of names (or sources) numbered by text: a table may hold a string
/// twice (scenes made by hand), and such nodes are one group. Id 0 is the empty string.
struct Texts<'s> {
    /// The id of each entry of the table.
    ids: Vec<u32>,
    /// The text of each id.
    texts: Vec<&'s str>,
}

impl<'s> Texts<'s> {
    fn new(table: &'s [std::sync::Arc<str>]) -> Texts<'s> {
        let mut by_text: Map<&'s str, u32> = Map::default();
        by_text.insert("", 0);
        let mut texts = vec![""];
        let ids = table
            .iter()
            .map(|s| {
                *by_text.entry(s).or_insert_with(|| {
                    texts.push(s);
                    (texts.len() - 1) as u32
                })
            })
            .collect();
        Texts { ids, texts }
    }

    /// The id of entry `i` of the table (none outside it).
    fn id(&self, i: u32) -> Option<u32> {
        self.ids.get(i as usize).copied()
    }

    fn get(&self, id: u32) -> &'s str {
        self.texts[id as usize]
    }
}

/// A slot of [`Recent`] from a key's bits (Fibonacci hashing: the top bits of the product).
fn mix(bits: u64) -> usize {
    (bits.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - RECENT_BITS)) as usize
}

/// Two words as one.
fn wide(lo: u32, hi: u32) -> u64 {
    u64::from(lo) | (u64::from(hi) << 32)
}

/// [`Recent`] has `1 << RECENT_BITS` slots: enough that a few dozen keys in turn rarely
/// share one (with 16, two of a city's eight keys did and pushed each other out).
const RECENT_BITS: u32 = 6;

/// A few keys seen last and their ids, one per slot (the caller picks the slot from the
/// key): a cache in front of a hash map, for keys that come in runs.
struct Recent<K> {
    slots: [Option<(K, u32)>; 1 << RECENT_BITS],
}

impl<K: Copy> Default for Recent<K> {
    fn default() -> Recent<K> {
        Recent { slots: [None; 1 << RECENT_BITS] }
    }
}

impl<K: Copy + Eq> Recent<K> {
    /// The id of `key`: from slot `slot` (modulo the slots) when it holds that key, else
    /// from `miss`, which the slot then keeps.
    fn get_or(&mut self, slot: usize, key: K, miss: impl FnOnce() -> u32) -> u32 {
        let entry = &mut self.slots[slot % (1 << RECENT_BITS)];
        match entry {
            Some((k, id)) if *k == key => *id,
            _ => {
                let id = miss();
                *entry = Some((key, id));
                id
            }
        }
    }
}
