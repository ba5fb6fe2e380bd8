//! The scene: what the mesher makes from a shape tree and the exporter writes as glTF.
//! Nodes form a hierarchy that mirrors the shape tree; meshes are shared between nodes
//! (instancing by node transforms); materials are PBR metallic-roughness.

use crate::geom::Mesh;
use glam::{Quat, Vec3};
use std::sync::Arc;

/// A whole scene ready for export.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// All nodes; `roots` and `children` index into this.
    pub nodes: Vec<SceneNode>,
    /// The top-level nodes.
    pub roots: Vec<u32>,
    /// Distinct meshes, shared by index.
    pub meshes: Vec<Mesh>,
    /// Distinct materials, shared by index.
    pub materials: Vec<MaterialDef>,
}

/// One node of the scene.
#[derive(Debug, Clone, Default)]
pub struct SceneNode {
    /// The shape's label, or its rule name (shared: a city has millions of nodes and a few
    /// dozen names).
    pub name: Arc<str>,
    /// Translation relative to the parent node.
    pub translation: Vec3,
    /// Rotation relative to the parent node.
    pub rotation: Quat,
    /// Scale relative to the parent node (usually one).
    pub scale: Vec3,
    /// What the node draws: (index into `meshes`, index into `materials`).
    pub mesh: Option<(u32, u32)>,
    /// Child nodes.
    pub children: Vec<u32>,
    /// `file:line` of the rule that made the shape, kept in the node's `extras`.
    pub source: Option<Arc<str>>,
    /// The shape was labelled: it keeps a glTF node of its own (users pick it by name) and
    /// is never folded into an instanced node.
    pub labelled: bool,
}

/// The kinds of procedural texture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TextureKind {
    /// Limestone / sandstone ashlar.
    Stone,
    /// Veined marble.
    Marble,
    /// Wood grain.
    Wood,
    /// Lead sheet (metal).
    Lead,
    /// Bronze with patina (metal).
    Bronze,
    /// Copper sheathing with verdigris (metal).
    Copper,
}

impl TextureKind {
    /// Every kind, in a stable order.
    pub const ALL: [TextureKind; 6] = [
        TextureKind::Stone,
        TextureKind::Marble,
        TextureKind::Wood,
        TextureKind::Lead,
        TextureKind::Bronze,
        TextureKind::Copper,
    ];
    /// The name used in rule files (`material("marble", 2)`).
    pub fn name(self) -> &'static str {
        match self {
            TextureKind::Stone => "stone",
            TextureKind::Marble => "marble",
            TextureKind::Wood => "wood",
            TextureKind::Lead => "lead",
            TextureKind::Bronze => "bronze",
            TextureKind::Copper => "copper",
        }
    }
    /// Parses a name used in rule files.
    pub fn from_name(name: &str) -> Option<TextureKind> {
        TextureKind::ALL.into_iter().find(|k| k.name() == name)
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
