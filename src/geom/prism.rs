//! Flat faces and prisms from polygons: the footprint as a floor or roof plate
//! ([`flat`]), `extrude` / `taper` ([`prism`]), and façade faces and slabs in the
//! scope's xy-plane ([`face_xy`], [`slab_xy`]). Output is faceted: every face has its
//! own vertices and a flat normal, and where faces meet their positions are bit-identical,
//! so a solid is closed edge by edge. Polygon clean-up and triangulation live in
//! [`crate::geom::polygon`]; the pyramid roof is in [`crate::geom::roof`].
//!
//! UVs are metres: caps take the polygon's own 2D coordinates, side walls take
//! `u` = distance along the ring (from its first point, counter-clockwise for the outer
//! ring) and `v` = the extrusion coordinate (height for a prism, depth for a slab).

use glam::{Vec2, Vec3};

use super::mesh::Mesh;
use super::polygon::{convex_ccw, ring_centroid, Polygon};

/// Which 3D plane a polygon's 2D coordinates `(a, b)` live in, and the axis `w` it is
/// extruded along.
#[derive(Clone, Copy)]
pub(crate) enum Plane {
    /// `(a, b) = (x, z)`, extruded along +Y: footprints.
    Xz,
    /// `(a, b) = (x, y)`, extruded along +Z: faces.
    Xy,
}

impl Plane {
    pub(crate) fn point(self, p: Vec2, w: f32) -> Vec3 {
        match self {
            Plane::Xz => Vec3::new(p.x, w, p.y),
            Plane::Xy => Vec3::new(p.x, p.y, w),
        }
    }
    /// A 2D direction as a 3D vector in the plane.
    pub(crate) fn dir(self, d: Vec2) -> Vec3 {
        self.point(d, 0.0)
    }
    /// The extrusion axis.
    pub(crate) fn axis(self) -> Vec3 {
        match self {
            Plane::Xz => Vec3::Y,
            Plane::Xy => Vec3::Z,
        }
    }
    /// The right-handed normal of a triangle that is counter-clockwise in 2D.
    fn ccw_normal(self) -> Vec3 {
        match self {
            // x × z = −y: positive 2D area faces down.
            Plane::Xz => Vec3::NEG_Y,
            Plane::Xy => Vec3::Z,
        }
    }
}

/// Appends one vertex.
fn vertex(m: &mut Mesh, p: Vec3, n: Vec3, uv: Vec2) -> u32 {
    m.positions.push(p);
    m.normals.push(n);
    m.uvs.push(uv);
    (m.positions.len() - 1) as u32
}

/// A clean polygon's triangles, counter-clockwise in 2D, indexing its points in
/// outer-then-holes order. A convex hole-free polygon is a fan and costs no allocation.
pub(crate) enum Tris {
    /// Triangles `(0, i, i + 1)` over this many points.
    Fan(u32),
    /// An explicit index list (earcut).
    List(Vec<u32>),
}

impl Tris {
    pub(crate) fn of(poly: &Polygon) -> Tris {
        let n = poly.outer.len();
        if n >= 3 && poly.holes.is_empty() && convex_ccw(&poly.outer, false) {
            return Tris::Fan(n as u32);
        }
        let mut list = Vec::new();
        poly.triangulate_clean_into(&mut list);
        Tris::List(list)
    }
    pub(crate) fn index_count(&self) -> usize {
        match self {
            Tris::Fan(n) => 3 * (*n as usize).saturating_sub(2),
            Tris::List(l) => l.len(),
        }
    }
    pub(crate) fn is_empty(&self) -> bool {
        self.index_count() == 0
    }
    fn for_each(&self, mut f: impl FnMut(u32, u32, u32)) {
        match self {
            Tris::Fan(n) => (1..n.saturating_sub(1)).for_each(|i| f(0, i, i + 1)),
            Tris::List(l) => l.chunks_exact(3).for_each(|t| f(t[0], t[1], t[2])),
        }
    }
}

/// Appends a cap: the clean polygon's triangulation `tris`, its points mapped by `at`
/// onto the plane at `w`, facing `facing` (±axis). UVs are the mapped 2D points.
pub(crate) fn push_cap(
    m: &mut Mesh,
    poly: &Polygon,
    tris: &Tris,
    plane: Plane,
    w: f32,
    facing: Vec3,
    at: impl Fn(Vec2) -> Vec2,
) {
    let base = m.positions.len() as u32;
    for p in std::iter::once(&poly.outer).chain(&poly.holes).flatten() {
        let q = at(*p);
        vertex(m, plane.point(q, w), facing, q);
    }
    let keep = plane.ccw_normal().dot(facing) > 0.0;
    tris.for_each(|a, b, c| {
        let t = if keep { [a, b, c] } else { [a, c, b] };
        m.indices.extend(t.map(|i| base + i));
    });
}

/// The extruder behind [`prism`] and [`slab_xy`]: `poly` (clean) at `w = 0` moved to
/// `w = depth`, the top ring scaled by `scale` about the outer ring's centroid (an apex
/// when `apex`).
fn extrude(poly: &Polygon, plane: Plane, depth: f32, scale: f32, apex: bool) -> Mesh {
    let mut m = Mesh::new();
    if poly.outer.len() < 3 || depth == 0.0 || !depth.is_finite() {
        return m;
    }
    let tris = Tris::of(poly);
    if tris.is_empty() {
        return m;
    }
    let center = ring_centroid(&poly.outer);
    let top = |p: Vec2| center + (p - center) * scale;
    let n_pts = poly.point_count();
    let (cap_v, side_v) = if apex { (n_pts, 3) } else { (2 * n_pts, 4) };
    let side_i = if apex { 3 } else { 6 };
    let caps = if apex { 1 } else { 2 };
    m.positions.reserve(cap_v + side_v * n_pts);
    m.normals.reserve(cap_v + side_v * n_pts);
    m.uvs.reserve(cap_v + side_v * n_pts);
    m.indices.reserve(caps * tris.index_count() + side_i * n_pts);

    let up = plane.axis() * depth.signum();
    push_cap(&mut m, poly, &tris, plane, 0.0, -up, |p| p);
    if !apex {
        push_cap(&mut m, poly, &tris, plane, depth, up, top);
    }
    let apex_pt = plane.point(center, depth);
    for ring in std::iter::once(&poly.outer).chain(&poly.holes) {
        let n = ring.len();
        let mut u = 0.0f32;
        for i in 0..n {
            let (a, b) = (ring[i], ring[(i + 1) % n]);
            let len = a.distance(b);
            let (u0, u1) = (u, u + len);
            u = u1;
            let a0 = plane.point(a, 0.0);
            let b0 = plane.point(b, 0.0);
            let (a1, b1) =
                if apex { (apex_pt, apex_pt) } else { (plane.point(top(a), depth), plane.point(top(b), depth)) };
            // Twice the vector area of the quad a0 b0 b1 a1 (also right for a triangle).
            let mut nrm = (b1 - a0).cross(a1 - b0);
            // Material lies left of every ring's direction, so outward is to the right.
            let e = b - a;
            let outward = plane.dir(Vec2::new(e.y, -e.x));
            let flip = nrm.dot(outward) < 0.0;
            if flip {
                nrm = -nrm;
            }
            let Some(nrm) = nrm.try_normalize() else {
                continue;
            };
            let mid = (u0 + u1) * 0.5;
            let top_u = |u: f32| mid + (u - mid) * scale;
            // v runs up the side face: the slant length on a taper, so a texture is not
            // stretched down a sloping eave.
            let v_top = if apex || scale != 1.0 { (a0 + b0).distance(a1 + b1) * 0.5 * depth.signum() } else { depth };
            let ia0 = vertex(&mut m, a0, nrm, Vec2::new(u0, 0.0));
            let ib0 = vertex(&mut m, b0, nrm, Vec2::new(u1, 0.0));
            if apex {
                let ic = vertex(&mut m, apex_pt, nrm, Vec2::new(mid, v_top));
                if flip {
                    m.indices.extend_from_slice(&[ia0, ic, ib0]);
                } else {
                    m.indices.extend_from_slice(&[ia0, ib0, ic]);
                }
            } else {
                let ib1 = vertex(&mut m, b1, nrm, Vec2::new(top_u(u1), v_top));
                let ia1 = vertex(&mut m, a1, nrm, Vec2::new(top_u(u0), v_top));
                if flip {
                    m.indices.extend_from_slice(&[ia0, ib1, ib0, ia0, ia1, ib1]);
                } else {
                    m.indices.extend_from_slice(&[ia0, ib0, ib1, ia0, ib1, ia1]);
                }
            }
        }
    }
    m
}

/// The polygon as a flat face in the `y = 0` plane (2D `(x, z)`), facing +Y when `up`,
/// else −Y. UVs are `(x, z)` in metres. Empty for a degenerate polygon.
pub fn flat(poly: &Polygon, up: bool) -> Mesh {
    let facing = if up { Vec3::Y } else { Vec3::NEG_Y };
    face(poly, Plane::Xz, facing)
}

/// The polygon as a face in the `z = 0` plane, its 2D coordinates being `(x, y)`,
/// facing +Z (a façade face from `comp(f)`). UVs are `(x, y)` in metres.
pub fn face_xy(poly: &Polygon) -> Mesh {
    face(poly, Plane::Xy, Vec3::Z)
}

fn face(poly: &Polygon, plane: Plane, facing: Vec3) -> Mesh {
    let p = poly.clean();
    let tris = Tris::of(&p);
    let mut m = Mesh::new();
    if !tris.is_empty() {
        push_cap(&mut m, &p, &tris, plane, 0.0, facing, |q| q);
    }
    m
}

/// `extrude(h)` / `taper(h, top_scale)`: the footprint (2D `(x, z)`) at `y = 0` swept to
/// `y = height`, a closed solid with outward normals. A negative height extrudes
/// downward. `top_scale` scales the top ring (holes included) about the outer ring's
/// centroid: 1 is a straight prism, 0 an apex over the centroid with no top cap, and
/// values in between a frustum (negative values count as 0). Holes get inner walls
/// facing into the hole. Empty for a degenerate polygon, a zero or non-finite height, or
/// a non-finite scale.
pub fn prism(poly: &Polygon, height: f32, top_scale: f32) -> Mesh {
    if !top_scale.is_finite() {
        return Mesh::new();
    }
    let scale = top_scale.max(0.0);
    let p = poly.clean();
    extrude(&p, Plane::Xz, height, scale, scale <= 1e-6)
}

/// A face in the `z = 0` plane (2D `(x, y)`, as for [`face_xy`]) extruded along +Z to
/// `z = depth`: a closed slab (a wall panel, a window pane) with outward normals. A
/// negative depth extrudes towards −Z. Side UVs: `u` along the outline, `v` = depth.
pub fn slab_xy(poly: &Polygon, depth: f32) -> Mesh {
    let p = poly.clean();
    extrude(&p, Plane::Xy, depth, 1.0, false)
}

/// Mesh invariant checks shared by the geometry tests.
#[cfg(test)]
pub(crate) mod checks {
    use super::Mesh;
    use glam::Vec3;
    use std::collections::HashMap;

    /// Panics unless the mesh is well formed: matching attribute counts, finite values,
    /// unit normals, indices in range, no zero-area triangles, and every triangle's
    /// winding agreeing with its vertices' (flat) normals.
    pub(crate) fn assert_valid(m: &Mesh) {
        assert!(!m.is_empty(), "mesh is empty");
        assert_eq!(m.positions.len(), m.normals.len());
        assert_eq!(m.positions.len(), m.uvs.len());
        assert_eq!(m.indices.len() % 3, 0);
        for (p, n) in m.positions.iter().zip(&m.normals) {
            assert!(p.is_finite() && n.is_finite());
            assert!((n.length() - 1.0).abs() < 1e-4, "normal not unit: {n}");
        }
        assert!(m.uvs.iter().all(|uv| uv.is_finite()));
        let scale = extent(m).max(1e-6);
        for t in m.indices.chunks(3) {
            assert!(t.iter().all(|&i| (i as usize) < m.positions.len()));
            let [a, b, c] = [0, 1, 2].map(|k| m.positions[t[k] as usize]);
            let cr = (b - a).cross(c - a);
            assert!(cr.length() > 1e-9 * scale * scale, "zero-area triangle {a} {b} {c}");
            let g = cr.normalize();
            for &i in t {
                let n = m.normals[i as usize];
                assert!(g.dot(n) > 0.999, "winding disagrees with normal: {g} vs {n}");
            }
        }
    }

    fn extent(m: &Mesh) -> f32 {
        let lo = m.positions.iter().fold(Vec3::splat(f32::MAX), |a, p| a.min(*p));
        let hi = m.positions.iter().fold(Vec3::splat(f32::MIN), |a, p| a.max(*p));
        (hi - lo).max_element()
    }

    /// Panics unless every edge (by position, quantized to 1e-5 of the extent) is used
    /// by exactly two triangles, once in each direction.
    pub(crate) fn assert_watertight(m: &Mesh) {
        let q = 1e5 / extent(m).max(1e-6);
        let key = |i: u32| {
            let p = m.positions[i as usize] * q;
            (p.x.round() as i64, p.y.round() as i64, p.z.round() as i64)
        };
        let mut edges: HashMap<_, i32> = HashMap::new();
        for t in m.indices.chunks(3) {
            for k in 0..3 {
                let (a, b) = (key(t[k]), key(t[(k + 1) % 3]));
                assert_ne!(a, b, "degenerate edge");
                *edges.entry((a, b)).or_default() += 1;
            }
        }
        for (&(a, b), &count) in &edges {
            assert_eq!(count, 1, "edge {a:?}->{b:?} used {count} times one way");
            assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a:?}->{b:?} has no opposite");
        }
    }

    /// For a convex solid: every face normal points away from the vertex mean (an
    /// interior point).
    pub(crate) fn assert_outward_convex(m: &Mesh) {
        let c = m.positions.iter().copied().sum::<Vec3>() / m.positions.len() as f32;
        for t in m.indices.chunks(3) {
            let [a, b, d] = [0, 1, 2].map(|k| m.positions[t[k] as usize]);
            let mid = (a + b + d) / 3.0;
            let n = m.normals[t[0] as usize];
            assert!((mid - c).dot(n) > 0.0, "face at {mid} points inward ({n})");
        }
    }

    /// All checks for a closed solid, returning its volume.
    pub(crate) fn assert_solid(m: &Mesh) -> f32 {
        assert_valid(m);
        assert_watertight(m);
        let v = m.volume();
        assert!(v > 0.0, "volume {v} not positive: normals inward");
        v
    }
}

#[cfg(test)]
mod tests {
    use super::checks::*;
    use super::*;
    use crate::geom::polygon::tests::{close, l_shape, v};

    fn holed() -> Polygon {
        Polygon::with_holes(
            Polygon::rect(6.0, 6.0).outer,
            vec![vec![v(2.0, 2.0), v(2.0, 4.0), v(4.0, 4.0), v(4.0, 2.0)]],
        )
    }

    #[test]
    fn square_prism_is_a_closed_box() {
        let m = prism(&Polygon::rect(2.0, 3.0), 4.0, 1.0);
        assert_eq!(m.triangle_count(), 12);
        assert_eq!(m.vertex_count(), 24);
        assert!(close(assert_solid(&m), 24.0, 1e-5));
        assert_outward_convex(&m);
        let top = m.normals.iter().filter(|n| **n == Vec3::Y).count();
        let bottom = m.normals.iter().filter(|n| **n == Vec3::NEG_Y).count();
        assert_eq!((top, bottom), (4, 4));
        // Side UVs run along the perimeter and up the height, in metres.
        let max_u = m.uvs.iter().map(|uv| uv.x).fold(0.0, f32::max);
        assert_eq!(max_u, 10.0);
        let max_v = m.uvs.iter().map(|uv| uv.y).fold(0.0, f32::max);
        assert_eq!(max_v, 4.0);
    }

    #[test]
    fn downward_prism_keeps_outward_normals() {
        let m = prism(&Polygon::rect(2.0, 2.0), -3.0, 1.0);
        assert!(close(assert_solid(&m), 12.0, 1e-5));
        assert_outward_convex(&m);
        let (lo, hi) = bounds(&m);
        assert_eq!((lo.y, hi.y), (-3.0, 0.0));
    }

    fn bounds(m: &Mesh) -> (Vec3, Vec3) {
        let lo = m.positions.iter().fold(Vec3::splat(f32::MAX), |a, p| a.min(*p));
        let hi = m.positions.iter().fold(Vec3::splat(f32::MIN), |a, p| a.max(*p));
        (lo, hi)
    }

    #[test]
    fn l_shape_prism() {
        let m = prism(&l_shape(), 2.5, 1.0);
        assert!(close(assert_solid(&m), 12.0 * 2.5, 1e-5));
        // 6 walls and two caps of 4 triangles.
        assert_eq!(m.triangle_count(), 6 * 2 + 2 * 4);
    }

    #[test]
    fn prism_with_hole_has_inner_walls() {
        let m = prism(&holed(), 1.0, 1.0);
        assert!(close(assert_solid(&m), 32.0, 1e-5));
        // The inner walls face the hole's centre.
        let c = Vec3::new(3.0, 0.5, 3.0);
        let inner: Vec<_> = m
            .indices
            .chunks(3)
            .filter(|t| {
                let p = m.positions[t[0] as usize];
                let n = m.normals[t[0] as usize];
                n.y == 0.0 && (p.x - 3.0).abs() <= 1.0 && (p.z - 3.0).abs() <= 1.0
            })
            .map(|t| (m.positions[t[0] as usize], m.normals[t[0] as usize]))
            .collect();
        assert_eq!(inner.len(), 8);
        for (p, n) in inner {
            let to_centre = Vec3::new(c.x - p.x, 0.0, c.z - p.z);
            assert!(n.dot(to_centre) > 0.0);
        }
    }

    #[test]
    fn tapered_octagon_frustum_and_apex() {
        let oct = Polygon::regular(8, 3.0);
        let a = oct.area();
        let h = 2.0;
        for s in [1.0f32, 0.5, 0.0] {
            let m = prism(&oct, h, s);
            let vol = assert_solid(&m);
            assert_outward_convex(&m);
            let exact = h * a * (1.0 + s + s * s) / 3.0;
            assert!(close(vol, exact, 1e-5), "s = {s}: {vol} vs {exact}");
        }
        let cone = prism(&oct, h, 0.0);
        // 8 side triangles meeting at the apex plus a 6-triangle bottom cap.
        assert_eq!(cone.triangle_count(), 8 + 6);
        assert!(cone.normals.iter().all(|n| *n == Vec3::NEG_Y || n.y > 0.0));
        let top = cone.positions.iter().filter(|p| p.y == h).count();
        assert_eq!(top, 8);
        // A tapered box with a hole stays closed.
        let m = prism(&holed(), 2.0, 0.5);
        let exact = 2.0 * 32.0 * (1.0 + 0.5 + 0.25) / 3.0;
        assert!(close(assert_solid(&m), exact, 1e-5));
        let m = prism(&holed(), 2.0, 0.0);
        assert!(close(assert_solid(&m), 2.0 * 32.0 / 3.0, 1e-5));
    }

    #[test]
    fn flat_faces_point_the_right_way() {
        for up in [true, false] {
            let m = flat(&holed(), up);
            assert_valid(&m);
            let want = if up { Vec3::Y } else { Vec3::NEG_Y };
            assert!(m.normals.iter().all(|n| *n == want));
            let area: f32 = m
                .indices
                .chunks(3)
                .map(|t| {
                    let [a, b, c] = [0, 1, 2].map(|k| m.positions[t[k] as usize]);
                    (b - a).cross(c - a).length() / 2.0
                })
                .sum();
            assert!(close(area, 32.0, 1e-5));
            assert!(m.positions.iter().zip(&m.uvs).all(|(p, uv)| p.y == 0.0 && uv.x == p.x && uv.y == p.z));
        }
        let f = face_xy(&l_shape());
        assert_valid(&f);
        assert!(f.normals.iter().all(|n| *n == Vec3::Z));
        assert!(f.positions.iter().all(|p| p.z == 0.0));
    }

    #[test]
    fn slab_is_closed_both_ways() {
        for depth in [0.3f32, -0.3] {
            let m = slab_xy(&l_shape(), depth);
            assert!(close(assert_solid(&m), 12.0 * 0.3, 1e-5));
            let (lo, hi) = bounds(&m);
            assert_eq!((lo.z, hi.z), (depth.min(0.0), depth.max(0.0)));
        }
        let m = slab_xy(&Polygon::rect(1.0, 2.0), 0.5);
        assert_outward_convex(&m);
        assert_eq!(m.normals.iter().filter(|n| **n == Vec3::Z).count(), 4);
    }

    #[test]
    fn random_footprints_give_closed_solids() {
        // Star-shaped rings with a smaller copy as a hole, plus cut and boolean results.
        let mut seed = 99u64;
        let mut rnd = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 40) as f32) / (1u64 << 24) as f32
        };
        for k in 0..60 {
            let n = 5 + (rnd() * 12.0) as usize;
            let outer: Vec<Vec2> = (0..n)
                .map(|i| {
                    let a = std::f32::consts::TAU * i as f32 / n as f32;
                    let r = 1.0 + 5.0 * rnd();
                    v(r * a.cos(), r * a.sin())
                })
                .collect();
            let mut poly = Polygon::new(outer.clone());
            if k % 2 == 0 {
                poly.holes.push(outer.iter().rev().map(|p| *p * 0.15).collect());
            }
            let area = poly.area();
            let h = 0.5 + 3.0 * rnd();
            let s = [1.0, 0.5, 0.0][k % 3];
            let vol = assert_solid(&prism(&poly, h, s));
            let exact = h * area * (1.0 + s + s * s) / 3.0;
            assert!(close(vol, exact, 1e-4), "{vol} vs {exact}");
            for piece in poly.clip_range(0, -1.0, 2.0) {
                let vol = assert_solid(&prism(&piece, h, 1.0));
                assert!(close(vol, piece.area() * h, 1e-4));
            }
        }
        let gutter = Polygon::regular(8, 5.0).subtract(&Polygon::regular(16, 3.0));
        let vol = assert_solid(&prism(&gutter[0], 0.4, 1.0));
        assert!(close(vol, gutter[0].area() * 0.4, 1e-5));
    }

    #[test]
    fn degenerate_inputs_give_empty_meshes() {
        let cases = [
            Polygon::default(),
            Polygon::new(vec![v(0.0, 0.0), v(1.0, 1.0)]),
            Polygon::new(vec![v(0.0, 0.0), v(1.0, 0.0), v(2.0, 0.0)]),
            Polygon::new(vec![v(f32::NAN, 0.0), v(1.0, 0.0), v(1.0, 1.0)]),
        ];
        for p in &cases {
            assert!(flat(p, true).is_empty());
            assert!(face_xy(p).is_empty());
            assert!(prism(p, 1.0, 1.0).is_empty());
            assert!(prism(p, 1.0, 0.0).is_empty());
            assert!(slab_xy(p, 1.0).is_empty());
        }
        let sq = Polygon::rect(1.0, 1.0);
        assert!(prism(&sq, 0.0, 1.0).is_empty());
        assert!(prism(&sq, f32::NAN, 1.0).is_empty());
        assert!(prism(&sq, 1.0, f32::INFINITY).is_empty());
        assert!(slab_xy(&sq, 0.0).is_empty());
        // A negative taper counts as an apex; a messy ring is cleaned first.
        assert!(close(assert_solid(&prism(&sq, 3.0, -1.0)), 1.0, 1e-5));
        let mut messy = sq.clone();
        messy.outer.insert(1, v(0.5, 0.0));
        messy.outer.push(v(0.0, 0.0));
        messy.outer.reverse();
        let m = prism(&messy, 1.0, 1.0);
        assert_eq!(m.triangle_count(), 12);
        assert!(close(assert_solid(&m), 1.0, 1e-5));
    }
}
