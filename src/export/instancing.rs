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
//! Everything is keyed and iterated in order (`BTreeMap`, node index order), so the plan
//! depends only on the scene.

use crate::scene::{Scene, SceneNode};
use glam::{Quat, Vec3};
use std::collections::BTreeMap;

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

/// The plan for the reachable nodes `order` (index order, a checked forest): `drawn(pair)`
/// says whether a pair's mesh has triangles to write; groups of fewer than `min_uses` shapes
/// stay nodes.
pub(crate) fn plan(scene: &Scene, order: &[u32], min_uses: usize, drawn: impl Fn((u32, u32)) -> bool) -> Plan {
    let n = scene.nodes.len();
    // Walk from the roots, parents before children: whether everything above is at the
    // identity, and the nearest labelled ancestor.
    let mut clear_above = vec![false; n];
    let mut scope: Vec<Option<u32>> = vec![None; n];
    let mut stack: Vec<u32> = scene.roots.iter().rev().copied().collect();
    for &r in &scene.roots {
        clear_above[r as usize] = true;
    }
    while let Some(i) = stack.pop() {
        let node = &scene.nodes[i as usize];
        let clear = clear_above[i as usize] && identity(node);
        let inner = if node.labelled { Some(i) } else { scope[i as usize] };
        for &c in node.children.iter().rev() {
            clear_above[c as usize] = clear;
            scope[c as usize] = inner;
            stack.push(c);
        }
    }

    type Key<'s> = (Option<u32>, (u32, u32), &'s str, Option<&'s str>);
    let mut candidates: BTreeMap<Key, Vec<u32>> = BTreeMap::new();
    for &i in order {
        let node = &scene.nodes[i as usize];
        let Some(pair) = node.mesh else { continue };
        if node.labelled || !node.children.is_empty() || !clear_above[i as usize] || !drawn(pair) {
            continue;
        }
        let key = (scope[i as usize], pair, &*node.name, node.source.as_deref());
        candidates.entry(key).or_default().push(i);
    }

    let mut gone = vec![false; n];
    let mut groups = Vec::new();
    let min_uses = min_uses.max(1);
    for ((parent, pair, _, _), members) in candidates {
        if members.len() < min_uses {
            continue;
        }
        // Shapes that share a rotation (façades facing one way) are a group of their own with
        // it on the node: 12 bytes an instance instead of 28. The rest share one group, with
        // a ROTATION accessor.
        let mut by_rotation: BTreeMap<[u32; 4], Vec<u32>> = BTreeMap::new();
        for &m in &members {
            let q = scene.nodes[m as usize].rotation.normalize();
            by_rotation.entry(q.to_array().map(f32::to_bits)).or_default().push(m);
        }
        // A class of its own only when it is big enough to be worth a node under `auto`
        // too: `always` would otherwise split a group into a node per rotation.
        let class_min = min_uses.max(super::AUTO_MIN_USES);
        let mut rest = Vec::new();
        for (bits, class) in by_rotation {
            if class.len() < class_min {
                rest.extend(class);
                continue;
            }
            let q = Quat::from_array(bits.map(f32::from_bits));
            let rotation = (q.xyz() != Vec3::ZERO).then_some(q);
            groups.push(Group { parent, pair, rotation, members: class });
        }
        if rest.len() >= min_uses {
            rest.sort_unstable();
            groups.push(Group { parent, pair, rotation: None, members: rest });
        }
    }
    for g in &groups {
        for &m in &g.members {
            gone[m as usize] = true;
        }
    }

    // Prune unlabelled nodes without a mesh whose children are all gone, deepest first (a
    // node's index may be below or above its parent's, so go by the walk's order reversed).
    let mut walk = Vec::with_capacity(order.len());
    let mut stack: Vec<u32> = scene.roots.iter().rev().copied().collect();
    while let Some(i) = stack.pop() {
        walk.push(i);
        stack.extend(scene.nodes[i as usize].children.iter().rev());
    }
    for &i in walk.iter().rev() {
        let node = &scene.nodes[i as usize];
        let emptied = !node.children.is_empty() && node.children.iter().all(|&c| gone[c as usize]);
        if emptied && node.mesh.is_none() && !node.labelled {
            gone[i as usize] = true;
        }
    }
    Plan { gone, groups }
}
