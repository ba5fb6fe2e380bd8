//! Geometry: meshes, footprint polygons and the generators that turn a terminal
//! shape's description into triangles. Everything here is plain functions over plain
//! data; it knows nothing of rules or the shape tree.

pub(crate) mod arch;
pub mod asset;
pub(crate) mod dome;
pub mod image_file;
pub(crate) mod mesh;
pub(crate) mod polygon;
pub(crate) mod prims;
pub(crate) mod prism;
pub(crate) mod revolve;
pub(crate) mod roof;
pub mod setback;
pub(crate) mod skeleton;
pub mod texture;

pub use mesh::Mesh;
pub use polygon::{ring_self_intersects, union_all, Polygon};
