//! The scene: what the mesher makes from a shape tree and the exporter writes as glTF.
//! Nodes form a hierarchy that mirrors the shape tree; meshes are shared between nodes
//! (instancing by node transforms); materials are PBR metallic-roughness.

/// The kinds of procedural texture, which [`crate::geom::texture`] draws.
pub use crate::geom::texture::TextureKind;
use crate::geom::Mesh;
use glam::{Quat, Vec3};
use std::sync::Arc;

/// A whole scene ready for export.
///
/// Nodes are plain data without heap allocations of their own (a 16x city has 3 M): a
/// node's name and source are indices into [`Scene::names`] and [`Scene::sources`], its
/// children a range of [`Scene::child_ids`]. Read them through [`Scene::name`],
/// [`Scene::source`] and [`Scene::children`]; build a scene by hand with
/// [`Scene::push_node`] and [`Scene::set_children`].
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// All nodes; `roots` and `child_ids` index into this.
    pub nodes: Vec<SceneNode>,
    /// The top-level nodes.
    pub roots: Vec<u32>,
    /// Distinct meshes, shared by index.
    pub meshes: Vec<Mesh>,
    /// Distinct materials, shared by index.
    pub materials: Vec<MaterialDef>,
    /// The nodes' names, each string once (a city has millions of nodes and a few dozen
    /// names); [`SceneNode::name`] indexes this.
    pub names: Vec<Arc<str>>,
    /// The nodes' `file:line` sources, each string once; [`SceneNode::source`] indexes this.
    pub sources: Vec<Arc<str>>,
    /// Every node's children, one node's list after another; [`SceneNode::children`] is a
    /// range of this.
    pub child_ids: Vec<u32>,
}

/// One node of the scene (80 bytes: no heap allocation of its own; see [`Scene`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SceneNode {
    /// The shape's label, or its rule name: an index into [`Scene::names`].
    pub name: u32,
    /// Translation relative to the parent node.
    pub translation: Vec3,
    /// Rotation relative to the parent node.
    pub rotation: Quat,
    /// Scale relative to the parent node (usually one).
    pub scale: Vec3,
    /// What the node draws: (index into `meshes`, index into `materials`).
    pub mesh: Option<(u32, u32)>,
    /// Child nodes: a range of [`Scene::child_ids`].
    pub children: ChildRange,
    /// `file:line` of the rule that made the shape, kept in the node's `extras`: an index
    /// into [`Scene::sources`].
    pub source: Option<u32>,
    /// The shape was labelled: it keeps a glTF node of its own (users pick it by name) and
    /// is never folded into an instanced node.
    pub labelled: bool,
}

/// Where a node's children are in [`Scene::child_ids`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ChildRange {
    /// The first child's place.
    pub start: u32,
    /// How many children.
    pub len: u32,
}

impl Scene {
    /// The children of `node`, in order (none when its range lies outside
    /// [`Scene::child_ids`]).
    pub fn children(&self, node: &SceneNode) -> &[u32] {
        let start = node.children.start as usize;
        self.child_ids.get(start..start + node.children.len as usize).unwrap_or(&[])
    }

    /// The name of `node` (empty when its index is not in [`Scene::names`]).
    pub fn name(&self, node: &SceneNode) -> &str {
        self.names.get(node.name as usize).map_or("", |s| s)
    }

    /// The `file:line` source of `node`, if it has one.
    pub fn source(&self, node: &SceneNode) -> Option<&str> {
        node.source.and_then(|s| self.sources.get(s as usize)).map(|s| &**s)
    }

    /// The index of `name` in [`Scene::names`], added if new (a linear search: for scenes
    /// made by hand, which have a few names).
    pub fn name_id(&mut self, name: &str) -> u32 {
        intern(&mut self.names, name)
    }

    /// The index of `source` in [`Scene::sources`], added if new (a linear search, as
    /// [`Scene::name_id`]).
    pub fn source_id(&mut self, source: &str) -> u32 {
        intern(&mut self.sources, source)
    }

    /// Sets the children of node `node` (if it exists) to `children`: the list is added at
    /// the end of [`Scene::child_ids`] (the old one stays there, unread).
    pub fn set_children(&mut self, node: u32, children: &[u32]) {
        let range = self.push_children(children);
        if let Some(n) = self.nodes.get_mut(node as usize) {
            n.children = range;
        }
    }

    /// Adds a node made by hand: `node`'s transform, mesh and `labelled`, with this name,
    /// source and children. Returns its index.
    pub fn push_node(&mut self, name: &str, source: Option<&str>, children: &[u32], node: SceneNode) -> u32 {
        let name = self.name_id(name);
        let source = source.map(|s| self.source_id(s));
        let children = self.push_children(children);
        self.nodes.push(SceneNode { name, source, children, ..node });
        (self.nodes.len() - 1) as u32
    }

    /// Adds a list of children to [`Scene::child_ids`]; returns its range.
    fn push_children(&mut self, children: &[u32]) -> ChildRange {
        let start = self.child_ids.len() as u32;
        self.child_ids.extend_from_slice(children);
        ChildRange { start, len: children.len() as u32 }
    }
}

/// The index of `s` in `table`, added if new.
fn intern(table: &mut Vec<Arc<str>>, s: &str) -> u32 {
    match table.iter().position(|t| &**t == s) {
        Some(i) => i as u32,
        None => {
            table.push(Arc::from(s));
            (table.len() - 1) as u32
        }
    }
}

/// A PBR metallic-roughness material.
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialDef {
    /// Name in the glTF file (`marble2`, `color_eeeeee`).
    pub name: String,
    /// Linear RGBA multiplier.
    pub base_color: [f32; 4],
    /// 0 for dielectrics, 1 for metals.
    pub metallic: f32,
    /// 0 smooth … 1 rough.
    pub roughness: f32,
    /// The procedural texture, if any: kind and variant number (1-based).
    pub texture: Option<(TextureKind, u32)>,
    /// Linear RGB light given off (glTF's emissiveFactor); black for none.
    pub emissive: [f32; 3],
    /// An image used as it is for the base colour (a rule's `texture("bricks.jpg")` or an
    /// inserted asset's own texture), multiplied by `base_color`; when set, `texture` is
    /// `None`. Written into the file as its original PNG/JPEG bytes.
    pub image: Option<std::sync::Arc<crate::geom::image_file::ImageData>>,
}

// The mesher makes millions of nodes: keep them small.
const _: () = assert!(std::mem::size_of::<SceneNode>() <= 80);
