//! Surfaces of revolution: `revolve(r0, y0, r1, y1, …)` turns a profile of
//! `(radius, height)` pairs about a vertical axis (column bases, shafts, capitals,
//! finials). It owns the profile clean-up and the crease rule along the profile; the
//! rule language's argument parsing is not here.

use super::mesh::Mesh;
use super::prims::{angle_table, SMOOTH_MIN_SEGMENTS};
use glam::{DVec2, Vec2, Vec3};
use std::f64::consts::PI;

/// Profile corners turning by more than this many degrees are shaded flat (a base
/// moulding meeting a shaft); gentler ones are smooth.
pub const PROFILE_CREASE_DEG: f64 = 30.0;

/// Turns `profile` (pairs of radius, height in metres) about the vertical axis through
/// `(center.x, ·, center.y)` (scope-local x and z) with `segments` around (at least 3).
///
/// - The profile may run either way: it is oriented so the surface faces away from
///   the axis. Negative radii are clamped to 0; repeated points are dropped.
/// - An end not on the axis is closed by a flat disc (as if the profile went
///   horizontally to the axis), so the result is always a closed solid.
/// - Points on the axis become a fan of real triangles (one apex vertex per segment),
///   never degenerate quads.
/// - Normals are smooth around (faceted below [`SMOOTH_MIN_SEGMENTS`]) and along the
///   profile, and flat across profile corners sharper than [`PROFILE_CREASE_DEG`].
/// - UVs: on sloped and vertical parts u = arc length around (0 opposite the seam at
///   +x), v = arc length along the profile; flat discs and rings use planar `(x, z)`.
///
/// Empty when fewer than two distinct points remain, the profile encloses no area, or
/// any number is not finite.
pub fn revolve(profile: &[(f32, f32)], center: Vec2, segments: u32) -> Mesh {
    let mut m = Mesh::new();
    if segments < 3 || !center.is_finite() || profile.iter().any(|&(r, y)| !r.is_finite() || !y.is_finite()) {
        return m;
    }
    let mut pts: Vec<DVec2> = profile.iter().map(|&(r, y)| DVec2::new(r.max(0.0) as f64, y as f64)).collect();
    pts.dedup_by(|a, b| a.distance(*b) < 1e-9);
    if pts.len() < 2 {
        return m;
    }
    // Orient by the signed area of the profile closed along the axis: positive means
    // the profile climbs on the outside, so (dy, -dr) points outward.
    let closed_area = |p: &[DVec2]| {
        let first = DVec2::new(0.0, p[0].y);
        let last = DVec2::new(0.0, p[p.len() - 1].y);
        let ring: Vec<DVec2> = std::iter::once(first).chain(p.iter().copied()).chain(std::iter::once(last)).collect();
        (0..ring.len()).map(|i| ring[i].perp_dot(ring[(i + 1) % ring.len()])).sum::<f64>() / 2.0
    };
    let area = closed_area(&pts);
    let scale = pts.iter().map(|p| p.abs().max_element()).fold(0.0, f64::max);
    if area.abs() <= 1e-12 * scale * scale {
        return m;
    }
    if area < 0.0 {
        pts.reverse();
    }
    if pts[0].x > 0.0 {
        pts.insert(0, DVec2::new(0.0, pts[0].y));
    }
    if pts[pts.len() - 1].x > 0.0 {
        pts.push(DVec2::new(0.0, pts[pts.len() - 1].y));
    }
    pts.dedup_by(|a, b| a.distance(*b) < 1e-9);

    let n = segments as usize;
    let dirs = angle_table(segments);
    let mids: Vec<DVec2> = (0..n)
        .map(|j| {
            let a = 2.0 * PI * (j as f64 + 0.5) / n as f64;
            DVec2::new(a.cos(), a.sin())
        })
        .collect();
    let seg_count = pts.len() - 1;
    let dir: Vec<DVec2> = (0..seg_count).map(|i| (pts[i + 1] - pts[i]).normalize()).collect();
    let seg_normal: Vec<DVec2> = dir.iter().map(|d| DVec2::new(d.y, -d.x)).collect();
    let cos_crease = PROFILE_CREASE_DEG.to_radians().cos();
    // The shared normal of interior point i when the profile is smooth there.
    let point_normal: Vec<Option<DVec2>> = (0..pts.len())
        .map(|i| {
            let smooth = i > 0 && i < seg_count && pts[i].x > 0.0 && dir[i - 1].dot(dir[i]) >= cos_crease;
            smooth.then(|| (seg_normal[i - 1] + seg_normal[i]).normalize())
        })
        .collect();
    let mut arc = vec![0.0];
    for i in 0..seg_count {
        arc.push(arc[i] + pts[i].distance(pts[i + 1]));
    }
    let centre = center.as_dvec2();
    let place =
        |r: f64, y: f64, d: DVec2| Vec3::new((centre.x + r * d.x) as f32, y as f32, (centre.y + r * d.y) as f32);
    let turn = |nrm: DVec2, d: DVec2| Vec3::new((nrm.x * d.x) as f32, nrm.y as f32, (nrm.x * d.y) as f32);

    for s in 0..seg_count {
        let (lo, hi) = (pts[s], pts[s + 1]);
        if lo.x == 0.0 && hi.x == 0.0 {
            continue; // runs along the axis: no surface
        }
        let planar = seg_normal[s].y.abs() > 1.0 - 1e-9;
        // One row of vertices per end: a ring of n + 1 (seam repeated), or n apex
        // vertices (one per segment) where the end is on the axis.
        let mut row = |i: usize| -> (bool, u32) {
            let p = pts[i];
            let nrm = point_normal[i].unwrap_or(seg_normal[s]);
            let start = m.vertex_count() as u32;
            let on_axis = p.x == 0.0;
            let list = if on_axis { &mids[..] } else { &dirs[..] };
            for (j, &d) in list.iter().enumerate() {
                let pos = place(p.x, p.y, d);
                let uv = if planar {
                    Vec2::new(pos.x, pos.z)
                } else {
                    let theta = 2.0 * PI * j as f64 / n as f64;
                    Vec2::new((p.x * (theta - PI)) as f32, arc[i] as f32)
                };
                m.push_vertex(pos, turn(nrm, d), uv);
            }
            (on_axis, start)
        };
        let (lo_axis, a) = row(s);
        let (hi_axis, d) = row(s + 1);
        for j in 0..n as u32 {
            let (aj, bj) = (a + j, a + j + 1);
            let (dj, cj) = (d + j, d + j + 1);
            if !hi_axis {
                m.push_triangle(aj, dj, cj); // lower-left, upper-left, upper-right
            }
            if !lo_axis {
                m.push_triangle(aj, if hi_axis { dj } else { cj }, bj);
            }
        }
    }
    if segments < SMOOTH_MIN_SEGMENTS {
        // too coarse to shade as round: facet around, keep the profile rule
        m.weld_smooth(PROFILE_CREASE_DEG as f32);
    } else {
        m.dedup_vertices();
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::mesh::testing::*;
    use crate::geom::prims::cylinder;

    /// A column: plinth, torus-like base moulding, tapering shaft, bell capital, abacus.
    fn column() -> Vec<(f32, f32)> {
        let mut p = vec![(0.0, 0.0), (0.32, 0.0), (0.32, 0.12)];
        for k in 0..=8 {
            let a = std::f32::consts::PI * k as f32 / 8.0;
            p.push((0.26 + 0.04 * a.sin(), 0.12 + 0.04 * (1.0 - a.cos())));
        }
        p.extend([(0.22, 0.24), (0.2, 2.6)]);
        for k in 1..=6 {
            let t = k as f32 / 6.0;
            p.push((0.2 + 0.1 * t * t, 2.6 + 0.3 * t));
        }
        p.extend([(0.34, 2.9), (0.34, 3.0), (0.0, 3.0)]);
        p
    }

    #[test]
    fn column_profile_is_a_closed_outward_solid() {
        for seg in [3, 8, 24, 64] {
            // ledges face up below the middle: closed and consistent, not star-shaped
            let m = revolve(&column(), Vec2::new(0.5, 0.5), seg);
            assert_closed(&m, &format!("column {seg}"));
            let (lo, hi) = m.bounds().unwrap();
            assert!(lo.y == 0.0 && hi.y == 3.0 && (hi.x - 0.84).abs() < 1e-6);
        }
    }

    #[test]
    fn either_direction_and_open_ends_give_the_same_solid() {
        let up = revolve(&[(0.5, 0.0), (0.4, 2.0)], Vec2::ZERO, 16);
        let down = revolve(&[(0.4, 2.0), (0.5, 0.0)], Vec2::ZERO, 16);
        let closed = revolve(&[(0.0, 0.0), (0.5, 0.0), (0.4, 2.0), (0.0, 2.0)], Vec2::ZERO, 16);
        for m in [&up, &down, &closed] {
            assert_star_solid(m, Vec3::new(0.0, 1.0, 0.0), "frustum");
        }
        assert!((up.volume() - closed.volume()).abs() < 1e-6);
        assert!((down.volume() - closed.volume()).abs() < 1e-6);
    }

    #[test]
    fn cylinder_profile_matches_cylinder_volume_and_uvs() {
        let m = revolve(&[(1.0, 0.0), (1.0, 2.0)], Vec2::new(1.0, 1.0), 32);
        let c = cylinder(Vec3::new(2.0, 2.0, 2.0), 32);
        assert!((m.volume() - c.volume()).abs() < 1e-4);
        let side_u: Vec<f32> =
            (0..m.vertex_count()).filter(|&i| m.normals[i].y.abs() < 1e-6).map(|i| m.uvs[i].x).collect();
        let span = side_u.iter().cloned().fold(f32::MIN, f32::max) - side_u.iter().cloned().fold(f32::MAX, f32::min);
        assert!((span - std::f32::consts::TAU).abs() < 1e-5);
    }

    #[test]
    fn frustum_volume_is_near_analytic() {
        let (r0, r1, h) = (0.5f32, 0.3, 2.0);
        let exact = std::f32::consts::PI * h * (r0 * r0 + r0 * r1 + r1 * r1) / 3.0;
        let m = revolve(&[(r0, 0.0), (r1, h)], Vec2::ZERO, 64);
        assert!((m.volume() / exact - 1.0).abs() < 0.01);
    }

    #[test]
    fn sharp_profile_corners_are_flat_and_gentle_ones_smooth() {
        let m = revolve(&column(), Vec2::ZERO, 32);
        // at the plinth's top edge (0.32, 0.12): only horizontal and vertical normals
        for (p, n) in m.positions.iter().zip(&m.normals) {
            let r = (p.x * p.x + p.z * p.z).sqrt();
            if (r - 0.32).abs() < 1e-5 && (p.y - 0.12).abs() < 1e-6 {
                assert!(n.y.abs() < 1e-6 || (n.y - 1.0).abs() < 1e-6, "{p}: {n}");
            }
        }
        // along the gently curved capital, one normal per position (smooth)
        let at_capital = |y: f32| {
            m.positions
                .iter()
                .zip(&m.normals)
                .filter(|(p, _)| (p.y - y).abs() < 1e-4 && p.x > 0.1 && p.z.abs() < 1e-6)
                .map(|(_, n)| *n)
                .collect::<Vec<_>>()
        };
        let normals = at_capital(2.75);
        assert!(!normals.is_empty());
        assert!(normals.iter().all(|n| n.distance(normals[0]) < 1e-6));
        assert!(normals[0].y < 0.0 && normals[0].x > 0.0, "capital flares: {}", normals[0]);
    }

    #[test]
    fn points_on_the_axis_close_without_degenerate_triangles() {
        // a finial: pointed top, and a profile touching the axis in the middle
        let p = [(0.0, 0.0), (0.3, 0.1), (0.0, 0.4), (0.2, 0.6), (0.0, 1.0)];
        for seg in [3, 5, 16] {
            let m = revolve(&p, Vec2::ZERO, seg);
            assert_closed(&m, "finial");
        }
    }

    #[test]
    fn degenerate_profiles_give_empty_meshes() {
        let c = Vec2::ZERO;
        assert!(revolve(&[], c, 16).is_empty());
        assert!(revolve(&[(1.0, 1.0)], c, 16).is_empty());
        assert!(revolve(&[(1.0, 1.0), (1.0, 1.0)], c, 16).is_empty());
        assert!(revolve(&[(0.0, 0.0), (0.0, 2.0)], c, 16).is_empty());
        assert!(revolve(&[(1.0, 0.0), (2.0, 0.0)], c, 16).is_empty(), "flat annulus");
        assert!(revolve(&[(1.0, 0.0), (1.0, 1.0)], c, 0).is_empty());
        assert!(revolve(&[(1.0, 0.0), (f32::NAN, 1.0)], c, 8).is_empty());
        assert!(revolve(&[(-1.0, 0.0), (-1.0, 1.0)], c, 8).is_empty(), "clamped to axis");
    }
}
