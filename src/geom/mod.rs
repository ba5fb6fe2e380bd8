//! Geometry: meshes, footprint polygons and the generators that turn a terminal
//! shape's description into triangles. Everything here is plain functions over plain
//! data; it knows nothing of rules or the shape tree.

pub mod arch;
pub mod asset;
pub mod dome;
pub mod mesh;
pub mod polygon;
pub mod prims;
pub mod prism;
pub mod revolve;
pub mod roof;
pub mod setback;
pub mod skeleton;
pub mod texture;

pub use mesh::Mesh;
pub use polygon::Polygon;
