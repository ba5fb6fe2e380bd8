//! Plain-data triangle meshes. Generators in [`crate::geom`] write them; the exporter
//! only reads them. Coordinates are metres in the local frame of one shape's scope
//! (the scope box spans `[0, sx] × [0, sy] × [0, sz]`), UVs are in metres too
//! (world-scaled projection) until the mesher applies `uv(scale)`.

use glam::{Vec2, Vec3};

/// An indexed triangle list with per-vertex normals and UVs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Unit normals, one per vertex.
    pub normals: Vec<Vec3>,
    /// Texture coordinates, one per vertex.
    pub uvs: Vec<Vec2>,
    /// Triangles, three indices each, counter-clockwise seen from outside.
    pub indices: Vec<u32>,
}

impl Mesh {
    /// An empty mesh.
    pub fn new() -> Mesh {
        Mesh::default()
    }
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }
    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }
    /// True when there is nothing to draw.
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }
}
