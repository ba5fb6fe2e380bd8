//! Planar polygons with holes: the footprints of shapes.

use glam::Vec2;

/// A polygon with holes in a 2D plane. For a footprint the coordinates are the
/// scope-local `(x, z)`; for a face from `comp(f)` they are the scope-local `(x, y)`.
/// The outer ring is counter-clockwise (positive shoelace area in its own coordinates),
/// holes are clockwise; rings are not closed (the last point is not repeated).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Polygon {
    /// The outer boundary.
    pub outer: Vec<Vec2>,
    /// Holes inside it.
    pub holes: Vec<Vec<Vec2>>,
}
