//! The insertable primitives `i("box")`, `i("cylinder")` and `i("sphere")`, each
//! filling a scope box `[0, sx] × [0, sy] × [0, sz]`. Also the small round-surface
//! helpers (angle tables, ellipse arc lengths) the other curved generators share.
//! Placing the box in the world is the mesher's job.
//!
//! UVs are metres: flat faces project onto their own plane; round surfaces use
//! u = arc length around (0 on the meridian opposite the seam, which is at +x) and
//! v = arc length up the surface.

use super::mesh::Mesh;
use glam::{DVec2, Vec2, Vec3};
use std::f64::consts::{PI, TAU};

/// Round primitives with fewer segments than this are drawn faceted (a 5-segment
/// "cylinder" is a pentagonal prism): smooth normals on so coarse a polygon would
/// disagree with the faces they shade.
pub const SMOOTH_MIN_SEGMENTS: u32 = 6;

fn valid_size(size: Vec3) -> bool {
    size.is_finite() && size.min_element() > 0.0
}

/// `(cos θ, sin θ)` for `θ = 2π j / n`, `j = 0..=n`; entry `n` repeats entry 0 exactly
/// so seam vertices weld bit-for-bit.
pub(crate) fn angle_table(n: u32) -> Vec<DVec2> {
    let mut t: Vec<DVec2> = (0..n)
        .map(|j| {
            let a = TAU * j as f64 / n as f64;
            DVec2::new(a.cos(), a.sin())
        })
        .collect();
    t.push(t[0]);
    t
}

/// Cumulative arc length of the ellipse `(a cos θ, c sin θ)` at `θ = 2π j / n`,
/// `j = 0..=n` (Simpson's rule, eight panels a segment).
pub(crate) fn ellipse_arc_lengths(a: f64, c: f64, n: u32) -> Vec<f64> {
    let speed = |t: f64| (a * a * t.sin().powi(2) + c * c * t.cos().powi(2)).sqrt();
    let step = TAU / n as f64;
    let mut out = Vec::with_capacity(n as usize + 1);
    let mut acc = 0.0;
    out.push(0.0);
    for j in 0..n {
        let t0 = step * j as f64;
        let panels = 8;
        let hstep = step / panels as f64;
        let mut s = speed(t0) + speed(t0 + step);
        for k in 1..panels {
            s += speed(t0 + hstep * k as f64) * if k % 2 == 1 { 4.0 } else { 2.0 };
        }
        acc += s * hstep / 3.0;
        out.push(acc);
    }
    out
}

/// A box filling the scope: 24 vertices (four per face, flat normals), 12 triangles.
/// Empty if any side is not positive.
pub fn cuboid(size: Vec3) -> Mesh {
    let mut m = Mesh::new();
    if !valid_size(size) {
        return m;
    }
    let s = size;
    // Each face: outward normal, corner, and the two in-plane axes (u, v) with
    // u × v = normal, so corner, +u, +u+v, +v runs counter-clockwise from outside.
    let faces: [(Vec3, Vec3, Vec3, Vec3); 6] = [
        (Vec3::X, Vec3::new(s.x, 0.0, s.z), Vec3::NEG_Z * s.z, Vec3::Y * s.y),
        (Vec3::NEG_X, Vec3::ZERO, Vec3::Z * s.z, Vec3::Y * s.y),
        (Vec3::Y, Vec3::new(0.0, s.y, s.z), Vec3::X * s.x, Vec3::NEG_Z * s.z),
        (Vec3::NEG_Y, Vec3::ZERO, Vec3::X * s.x, Vec3::Z * s.z),
        (Vec3::Z, Vec3::new(0.0, 0.0, s.z), Vec3::X * s.x, Vec3::Y * s.y),
        (Vec3::NEG_Z, Vec3::new(s.x, 0.0, 0.0), Vec3::NEG_X * s.x, Vec3::Y * s.y),
    ];
    for (normal, corner, u, v) in faces {
        let (lu, lv) = (u.length(), v.length());
        let i = m.push_vertex(corner, normal, Vec2::ZERO);
        m.push_vertex(corner + u, normal, Vec2::new(lu, 0.0));
        m.push_vertex(corner + u + v, normal, Vec2::new(lu, lv));
        m.push_vertex(corner + v, normal, Vec2::new(0.0, lv));
        m.push_triangle(i, i + 1, i + 2);
        m.push_triangle(i, i + 2, i + 3);
    }
    m
}

/// A capped cylinder filling the scope: axis along y from 0 to `sy`, elliptic section
/// inscribed in the x/z extent, `segments` around (at least 3, else empty). Sides are
/// smooth (from [`SMOOTH_MIN_SEGMENTS`] on), caps flat with planar `(x, z)` UVs. On the
/// side u is y and v is arc length around (a radius-1 cylinder's v spans 2π m): textures
/// whose grain runs along u (wood, marble veins) then run along a shaft, as they do in a
/// turned post or a marble monolith, not round it.
pub fn cylinder(size: Vec3, segments: u32) -> Mesh {
    let mut m = Mesh::new();
    if !valid_size(size) || segments < 3 {
        return m;
    }
    let (a, c) = (size.x as f64 / 2.0, size.z as f64 / 2.0);
    let h = size.y;
    let dirs = angle_table(segments);
    let arc = ellipse_arc_lengths(a, c, segments);
    let half = arc[segments as usize] / 2.0;
    let at = |d: DVec2, y: f32| Vec3::new((a + a * d.x) as f32, y, (c + c * d.y) as f32);
    let n = segments as usize;
    // Side: one quad per segment. Vertex normals average the two neighbouring facets'
    // normals (exactly radial on a circle, and never disagreeing with either facet on
    // a flat ellipse); below SMOOTH_MIN_SEGMENTS the facets stay flat.
    let ring: Vec<Vec3> = dirs.iter().map(|&d| at(d, 0.0)).collect();
    let facet: Vec<Vec3> = (0..n)
        .map(|j| {
            let e = ring[j + 1] - ring[j];
            Vec3::new(e.z, 0.0, -e.x).normalize()
        })
        .collect();
    let smooth = segments >= SMOOTH_MIN_SEGMENTS;
    let vertex_normal = |j: usize, f: usize| {
        if smooth {
            (facet[(j + n - 1) % n] + facet[j % n]).normalize()
        } else {
            facet[f]
        }
    };
    for f in 0..n {
        let mut ids = [0u32; 4];
        for (k, (j, y)) in [(f, 0.0), (f + 1, 0.0), (f + 1, h), (f, h)].into_iter().enumerate() {
            let p = at(dirs[j], y);
            ids[k] = m.push_vertex(p, vertex_normal(j, f), Vec2::new(y, (arc[j] - half) as f32));
        }
        let [a0, b0, c0, d0] = ids;
        m.push_triangle(a0, d0, c0);
        m.push_triangle(a0, c0, b0);
    }
    // Caps: a fan from the centre.
    for (y, normal) in [(0.0, Vec3::NEG_Y), (h, Vec3::Y)] {
        let centre = Vec3::new(a as f32, y, c as f32);
        let ci = m.push_vertex(centre, normal, Vec2::new(centre.x, centre.z));
        for d in &dirs[..n] {
            let p = at(*d, y);
            m.push_vertex(p, normal, Vec2::new(p.x, p.z));
        }
        for j in 0..n as u32 {
            let (p, q) = (ci + 1 + j, ci + 1 + (j + 1) % n as u32);
            if normal.y < 0.0 {
                m.push_triangle(ci, p, q);
            } else {
                m.push_triangle(ci, q, p);
            }
        }
    }
    m.dedup_vertices();
    m
}

/// An ellipsoid inscribed in the scope box, `segments` around (at least 3, else
/// empty) and `max(segments / 2, 2)` bands from pole to pole. Smooth normals of the
/// true ellipsoid (faceted below [`SMOOTH_MIN_SEGMENTS`]). Each pole has one vertex per segment, so the pole bands are fans of
/// real triangles. u is arc length around each latitude ring, v arc length up the
/// meridian from the lower pole.
pub fn sphere(size: Vec3, segments: u32) -> Mesh {
    let mut m = Mesh::new();
    if !valid_size(size) || segments < 3 {
        return m;
    }
    let semi = size.as_dvec3() / 2.0;
    let (a, b, c) = (semi.x, semi.y, semi.z);
    let n = segments as usize;
    let bands = (segments / 2).max(2) as usize;
    let dirs = angle_table(segments);
    let ring_arc = ellipse_arc_lengths(a, c, segments);
    let ring_half = ring_arc[n] / 2.0;
    let lat = |k: usize| -PI / 2.0 + PI * k as f64 / bands as f64;
    // Meridian arc length per column: the meridian of column j is an ellipse with
    // semi-axes (rho_j, b); integrate from the lower pole with Simpson's rule.
    let meridian_v = |rho: f64| -> Vec<f64> {
        let speed = |p: f64| (rho * rho * p.sin().powi(2) + b * b * p.cos().powi(2)).sqrt();
        let mut out = vec![0.0];
        let mut acc = 0.0;
        for k in 0..bands {
            let (p0, p1) = (lat(k), lat(k + 1));
            let panels = 8;
            let hs = (p1 - p0) / panels as f64;
            let mut s = speed(p0) + speed(p1);
            for q in 1..panels {
                s += speed(p0 + hs * q as f64) * if q % 2 == 1 { 4.0 } else { 2.0 };
            }
            acc += s * hs / 3.0;
            out.push(acc);
        }
        out
    };
    let vs: Vec<Vec<f64>> = dirs.iter().map(|d| meridian_v((a * a * d.x * d.x + c * c * d.y * d.y).sqrt())).collect();
    let vertex = |m: &mut Mesh, k: usize, j: usize, dir: DVec2, u: f64| -> u32 {
        let phi = lat(k);
        let (cp, sp) = if k == 0 {
            (0.0, -1.0)
        } else if k == bands {
            (0.0, 1.0)
        } else {
            (phi.cos(), phi.sin())
        };
        let unit = glam::DVec3::new(cp * dir.x, sp, cp * dir.y);
        let p = semi + unit * semi;
        let normal = (unit / semi).normalize();
        m.push_vertex(p.as_vec3(), normal.as_vec3(), Vec2::new(u as f32, vs[j][k] as f32))
    };
    // Rings 1..bands-1, n + 1 vertices each.
    let mut ring_start = vec![0u32; bands + 1];
    for (k, start) in ring_start.iter_mut().enumerate().take(bands).skip(1) {
        *start = m.positions.len() as u32;
        let cp = lat(k).cos();
        for j in 0..=n {
            vertex(&mut m, k, j, dirs[j], cp * (ring_arc[j] - ring_half));
        }
    }
    for k in 1..bands - 1 {
        let (lo, hi) = (ring_start[k], ring_start[k + 1]);
        for j in 0..n as u32 {
            m.push_triangle(lo + j, hi + j, hi + j + 1);
            m.push_triangle(lo + j, hi + j + 1, lo + j + 1);
        }
    }
    // Pole fans, one pole vertex per segment with u between its neighbours'.
    for (pole_k, ring_k) in [(0, 1), (bands, bands - 1)] {
        let ring = ring_start[ring_k];
        let cp = lat(ring_k).cos();
        for j in 0..n {
            let u = cp * (ring_arc[j] + ring_arc[j + 1] - 2.0 * ring_half) / 2.0;
            let mid = (dirs[j] + dirs[j + 1]).normalize_or_zero();
            let pole = vertex(&mut m, pole_k, j, mid, u);
            let (p, q) = (ring + j as u32, ring + j as u32 + 1);
            if pole_k == 0 {
                m.push_triangle(pole, p, q);
            } else {
                m.push_triangle(p, pole, q);
            }
        }
    }
    if segments < SMOOTH_MIN_SEGMENTS {
        m.weld_smooth(0.0);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::mesh::testing::*;

    const SIZES: [Vec3; 4] =
        [Vec3::ONE, Vec3::new(0.4, 3.0, 0.4), Vec3::new(5.0, 0.2, 2.0), Vec3::new(0.01, 0.02, 0.03)];

    #[test]
    fn cuboid_is_a_closed_flat_box() {
        for s in SIZES {
            let m = cuboid(s);
            assert_eq!((m.vertex_count(), m.triangle_count()), (24, 12));
            assert_star_solid(&m, s / 2.0, "cuboid");
            assert!((m.volume() / (s.x * s.y * s.z) - 1.0).abs() < 1e-5);
            assert_eq!(m.bounds(), Some((Vec3::ZERO, s)));
        }
    }

    #[test]
    fn cylinder_is_closed_with_near_analytic_volume() {
        for s in SIZES {
            for seg in [3, 5, 6, 7, 16, 64] {
                let m = cylinder(s, seg);
                assert_star_solid(&m, s / 2.0, &format!("cylinder {s} {seg}"));
                let (lo, hi) = m.bounds().unwrap();
                assert!(lo.min_element() >= -1e-6 && (hi - s).max_element() <= 1e-6);
            }
            let exact = std::f32::consts::PI * s.x * s.z / 4.0 * s.y;
            assert!((cylinder(s, 64).volume() / exact - 1.0).abs() < 0.01);
            assert!((cylinder(s, 32).volume() / exact - 1.0).abs() < 0.02);
        }
    }

    #[test]
    fn cylinder_side_normals_are_smooth_and_caps_flat() {
        let m = cylinder(Vec3::new(2.0, 1.0, 2.0), 24);
        for (p, n) in m.positions.iter().zip(&m.normals) {
            if n.y == 0.0 {
                let radial = Vec3::new(p.x - 1.0, 0.0, p.z - 1.0).normalize();
                assert!(n.dot(radial) > 0.99999);
            } else {
                assert_eq!(n.y.abs(), 1.0);
            }
        }
    }

    #[test]
    fn cylinder_grain_runs_along_the_axis_and_v_spans_two_pi_metres_at_radius_one() {
        let m = cylinder(Vec3::new(2.0, 3.0, 2.0), 32);
        let side: Vec<_> = (0..m.vertex_count()).filter(|&i| m.normals[i].y == 0.0).collect();
        let v = |f: fn(f32, f32) -> f32| side.iter().map(|&i| m.uvs[i].y).reduce(f).unwrap();
        let span = v(f32::max) - v(f32::min);
        assert!((span - std::f32::consts::TAU).abs() < 1e-4, "span {span}");
        assert!(side.iter().all(|&i| m.uvs[i].x == m.positions[i].y), "u is the height up the side");
    }

    #[test]
    fn sphere_is_closed_smooth_and_near_analytic() {
        for s in SIZES {
            for seg in [3, 4, 5, 6, 9, 32] {
                let m = sphere(s, seg);
                assert_star_solid(&m, s / 2.0, &format!("sphere {s} {seg}"));
            }
            let exact = std::f32::consts::PI / 6.0 * s.x * s.y * s.z;
            assert!((sphere(s, 64).volume() / exact - 1.0).abs() < 0.01);
            assert!((sphere(s, 32).volume() / exact - 1.0).abs() < 0.02);
        }
        let m = sphere(Vec3::splat(2.0), 16);
        for (p, n) in m.positions.iter().zip(&m.normals) {
            assert!(n.dot(*p - Vec3::ONE) > 0.9999);
        }
    }

    #[test]
    fn sphere_uvs_are_metres() {
        let m = sphere(Vec3::splat(2.0), 48);
        let vmax = m.uvs.iter().map(|t| t.y).fold(0.0, f32::max);
        assert!((vmax - std::f32::consts::PI).abs() < 1e-4, "meridian {vmax}");
        let equator: Vec<_> = (0..m.vertex_count()).filter(|&i| m.positions[i].y == 1.0).map(|i| m.uvs[i].x).collect();
        let span = equator.iter().cloned().fold(f32::MIN, f32::max) - equator.iter().cloned().fold(f32::MAX, f32::min);
        assert!((span - std::f32::consts::TAU).abs() < 1e-3, "equator {span}");
    }

    #[test]
    fn ellipse_arc_length_matches_known_values() {
        let circle = ellipse_arc_lengths(1.0, 1.0, 8);
        assert!((circle[8] - TAU).abs() < 1e-12);
        // Ramanujan's approximation for a = 2, b = 1 (error far below 1e-6 here)
        let (a, b) = (2.0f64, 1.0f64);
        let h = ((a - b) / (a + b)).powi(2);
        let ramanujan = PI * (a + b) * (1.0 + 3.0 * h / (10.0 + (4.0 - 3.0 * h).sqrt()));
        assert!((ellipse_arc_lengths(a, b, 32)[32] - ramanujan).abs() < 1e-5);
    }

    #[test]
    fn degenerate_inputs_give_empty_meshes() {
        for s in [Vec3::ZERO, Vec3::new(1.0, 0.0, 1.0), Vec3::new(-1.0, 1.0, 1.0), Vec3::NAN] {
            assert!(cuboid(s).is_empty());
            assert!(cylinder(s, 16).is_empty());
            assert!(sphere(s, 16).is_empty());
        }
        for seg in [0, 1, 2] {
            assert!(cylinder(Vec3::ONE, seg).is_empty());
            assert!(sphere(Vec3::ONE, seg).is_empty());
        }
    }
}
