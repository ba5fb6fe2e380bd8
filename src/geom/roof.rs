//! Roofs over footprints: CGA's `roofPyramid` ([`roof_pyramid`], with its height from
//! [`pyramid_height`]). The result is a closed faceted solid like the prisms of
//! [`crate::geom::prism`], whose cap and plane helpers it shares. Hip and gable roofs
//! are not here.

use glam::{Vec2, Vec3};

use super::mesh::Mesh;
use super::polygon::{ring_centroid, Polygon};
use super::prism::{push_cap, Plane, Tris};

/// The apex position (2D) and height of the pyramid over a clean outer ring, or `None`
/// when the angle is outside `(0°, 90°)` or the ring is degenerate.
fn apex(outer: &[Vec2], angle_deg: f32) -> Option<(Vec2, f32)> {
    if outer.len() < 3 || !(angle_deg > 0.0 && angle_deg < 90.0) {
        return None;
    }
    let c = ring_centroid(outer);
    let n = outer.len();
    let dist = (0..n)
        .filter_map(|i| {
            let (a, b) = (outer[i], outer[(i + 1) % n]);
            let dir = (b - a).try_normalize()?;
            Some(dir.perp_dot(c - a).abs())
        })
        .fold(f32::INFINITY, f32::min);
    let h = dist * angle_deg.to_radians().tan();
    (h.is_finite() && h > 0.0).then_some((c, h))
}

/// Height of [`roof_pyramid`]'s apex: the distance from the outer ring's centroid to the
/// nearest line through an outer edge, times `tan(angle_deg)`. 0 for a degenerate
/// polygon or an angle outside `(0°, 90°)`.
pub fn pyramid_height(poly: &Polygon, angle_deg: f32) -> f32 {
    let p = poly.clean();
    apex(&p.outer, angle_deg).map_or(0.0, |(_, h)| h)
}

/// CGA's `roofPyramid(angle)`: one triangle from each outer edge of the footprint
/// (2D `(x, z)` at `y = 0`) to an apex above the outer ring's centroid at
/// [`pyramid_height`], plus the bottom cap facing −Y so the solid is closed. Holes are
/// ignored (the roof covers them). Flat normals; side UVs in metres in the slope's
/// plane: `u` along the eave (continuing around the ring), `v` up the slope; cap UVs
/// `(x, z)`. Empty for a degenerate polygon or an angle outside `(0°, 90°)`.
pub fn roof_pyramid(poly: &Polygon, angle_deg: f32) -> Mesh {
    let mut m = Mesh::new();
    let p = poly.clean();
    let Some((c, h)) = apex(&p.outer, angle_deg) else {
        return m;
    };
    let base = Polygon::new(p.outer.clone());
    let tris = Tris::of(&base);
    if tris.is_empty() {
        return m;
    }
    let n = base.outer.len();
    m.positions.reserve(4 * n);
    m.normals.reserve(4 * n);
    m.uvs.reserve(4 * n);
    m.indices.reserve(tris.index_count() + 3 * n);
    push_cap(&mut m, &base, &tris, Plane::Xz, 0.0, Vec3::NEG_Y, |q| q);
    let top = Plane::Xz.point(c, h);
    let mut u = 0.0f32;
    for i in 0..n {
        let (a, b) = (base.outer[i], base.outer[(i + 1) % n]);
        let e = b - a;
        let len = e.length();
        let Some(dir) = e.try_normalize() else {
            continue;
        };
        let (a3, b3) = (Plane::Xz.point(a, 0.0), Plane::Xz.point(b, 0.0));
        let Some(mut nrm) = (b3 - a3).cross(top - a3).try_normalize() else {
            continue;
        };
        let outward = Plane::Xz.dir(Vec2::new(e.y, -e.x));
        let flip = nrm.dot(outward) < 0.0;
        if flip {
            nrm = -nrm;
        }
        // The apex in the slope's own coordinates: along the eave, and up the slope.
        let along = dir.dot(c - a);
        let inset = dir.perp_dot(c - a).abs();
        let slope = (inset * inset + h * h).sqrt();
        let ia = m.positions.len() as u32;
        m.positions.extend_from_slice(&[a3, b3, top]);
        m.normals.extend_from_slice(&[nrm; 3]);
        m.uvs.extend_from_slice(&[Vec2::new(u, 0.0), Vec2::new(u + len, 0.0), Vec2::new(u + along, slope)]);
        if flip {
            m.indices.extend_from_slice(&[ia, ia + 2, ia + 1]);
        } else {
            m.indices.extend_from_slice(&[ia, ia + 1, ia + 2]);
        }
        u += len;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::prism::checks::*;

    fn close(a: f32, b: f32, tol: f32) -> bool {
        (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
    }

    #[test]
    fn square_pyramid_at_45_degrees() {
        let sq = Polygon::rect(4.0, 4.0);
        let h = pyramid_height(&sq, 45.0);
        assert!(close(h, 2.0, 1e-6), "{h}");
        let m = roof_pyramid(&sq, 45.0);
        let vol = assert_solid(&m);
        assert_outward_convex(&m);
        assert!(close(vol, 16.0 * 2.0 / 3.0, 1e-5));
        assert_eq!(m.triangle_count(), 4 + 2);
        let top = m.positions.iter().map(|p| p.y).fold(0.0, f32::max);
        assert!(close(top, 2.0, 1e-6));
        // Slopes at 45°: the side normals lean out by 45°.
        for n in m.normals.iter().filter(|n| n.y > 0.0) {
            assert!(close(n.y, std::f32::consts::FRAC_1_SQRT_2, 1e-5));
        }
        // v reaches the slope length at the apex: √(2² + 2²).
        let max_v = (m.uvs.iter().zip(&m.normals)).filter(|(_, n)| n.y > 0.0).map(|(uv, _)| uv.y).fold(0.0, f32::max);
        assert!(close(max_v, 8f32.sqrt(), 1e-5));
    }

    #[test]
    fn pyramid_over_rectangle_and_octagon() {
        // The nearest edge decides: a 6 × 2 rectangle at 30° rises 1·tan 30°.
        let r = Polygon::rect(6.0, 2.0);
        let h = pyramid_height(&r, 30.0);
        assert!(close(h, 30f32.to_radians().tan(), 1e-5));
        assert!(close(assert_solid(&roof_pyramid(&r, 30.0)), 12.0 * h / 3.0, 1e-5));
        let oct = Polygon::regular(8, 5.0).translated(Vec2::new(10.0, -4.0));
        let m = roof_pyramid(&oct, 30.0);
        let apothem = 5.0 * (std::f32::consts::PI / 8.0).cos();
        let h = apothem * 30f32.to_radians().tan();
        assert!(close(pyramid_height(&oct, 30.0), h, 1e-5));
        assert!(close(assert_solid(&m), oct.area() * h / 3.0, 1e-5));
        assert_outward_convex(&m);
    }

    #[test]
    fn pyramid_over_concave_and_holed_footprints_is_closed() {
        let l = Polygon::new(
            [(0.0, 0.0), (4.0, 0.0), (4.0, 2.0), (2.0, 2.0), (2.0, 4.0), (0.0, 4.0)]
                .map(|(x, z)| Vec2::new(x, z))
                .to_vec(),
        );
        let h = pyramid_height(&l, 40.0);
        assert!(close(assert_solid(&roof_pyramid(&l, 40.0)), 12.0 * h / 3.0, 1e-5));
        let mut holed = Polygon::rect(4.0, 4.0);
        holed.holes.push(Polygon::regular(6, 1.0).translated(Vec2::splat(2.0)).outer);
        holed.holes[0].reverse();
        assert_eq!(roof_pyramid(&holed, 45.0).triangle_count(), 6);
    }

    #[test]
    fn degenerate_inputs_give_empty_roofs() {
        let sq = Polygon::rect(2.0, 2.0);
        for a in [0.0, -10.0, 90.0, 120.0, f32::NAN] {
            assert!(roof_pyramid(&sq, a).is_empty());
            assert_eq!(pyramid_height(&sq, a), 0.0);
        }
        for p in [
            Polygon::default(),
            Polygon::new(vec![Vec2::ZERO, Vec2::ONE]),
            Polygon::new(vec![Vec2::ZERO, Vec2::ONE, Vec2::splat(2.0)]),
        ] {
            assert!(roof_pyramid(&p, 30.0).is_empty());
            assert_eq!(pyramid_height(&p, 30.0), 0.0);
        }
    }
}
