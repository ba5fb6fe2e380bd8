//! Arches: the intrados curves of round, pointed (two-centred Ottoman), ogee and
//! horseshoe openings, and `arch(kind, rise)`'s wall panel, the spandrel solid above
//! such an opening. The columns the arch stands on are separate shapes (at x < 0 and
//! x > sx of the panel's scope); placing them is the rules' business.

use super::mesh::Mesh;
use glam::{DVec2, Vec2, Vec3};
use std::f64::consts::{FRAC_PI_2, PI};

/// Segments of the intrados curve in [`arch_panel`] (an even number, so the crown is a
/// vertex; 16 a side).
pub const ARCH_SEGMENTS: u32 = 32;

/// A panel's arch rise is clamped to this fraction of the panel height; at that rise
/// the arch springs from the panel's bottom and the crown is 0.15 of the height.
pub const MAX_RISE_FRACTION: f64 = 0.85;

/// The bluntest pointed arch drawn with true circles has a centre gap of 1/11 of the
/// span (the bluntest used at the Süleymaniye), a rise of 0.544 span. Lower rises use
/// that arch squashed vertically.
pub const MIN_POINTED_GAP: f64 = 1.0 / 11.0;

/// Angle from the vertical of each side's tangent where an ogee's halves meet, degrees.
pub const OGEE_APEX_DEG: f64 = 30.0;

/// Ogee arches below this rise (as a fraction of the span) are the ogee of this rise
/// squashed vertically (lower ones would dip between their two arcs).
pub const OGEE_MIN_RISE: f64 = 0.45;

/// How far a horseshoe's circle continues below its centre, as a fraction of its
/// radius (the classic third).
pub const HORSESHOE_RETURN: f64 = 1.0 / 3.0;

/// In [`arch_panel`], the wall left at each end beside a horseshoe opening's widest
/// point, as a fraction of the panel width.
pub const HORSESHOE_MARGIN: f64 = 0.05;

/// Segments turning by more than this many degrees are shaded with a crease.
const CURVE_CREASE_DEG: f64 = 30.0;

/// The shape of an arched opening.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ArchKind {
    /// A half ellipse of the given rise (a semicircle when rise = span / 2).
    Round,
    /// Two equal circular arcs with centres on the springing line placed symmetrically
    /// about the midline, meeting at the apex. The rise picks the centre gap: 0.59 ×
    /// span is the Ottoman pencî (gap 1 : 5), 0.866 the equilateral (radius = span).
    /// Rises below 0.544 span (gap 1 : 11) squash that arch vertically.
    Pointed,
    /// Each half an S-curve of two tangent arcs of equal radius, concave then convex
    /// seen from the wall: the lower one curves toward the middle like a round arch,
    /// the upper one curves back, and the halves meet at a point with tangents
    /// [`OGEE_APEX_DEG`] from the vertical.
    Ogee,
    /// A circle continued below its centre by [`HORSESHOE_RETURN`] of its radius, so
    /// just above the springing line the opening is wider than the span (6 % wider at
    /// its widest); scaled vertically to the rise (a true circle at rise ≈ 0.707 span).
    Horseshoe,
}

impl ArchKind {
    /// Every kind, in the order their names are listed to users.
    pub const ALL: [ArchKind; 4] = [ArchKind::Round, ArchKind::Pointed, ArchKind::Ogee, ArchKind::Horseshoe];

    /// The kind called `name` in a rule file (`"round"`, `"pointed"`, `"ogee"`,
    /// `"horseshoe"`).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The name rule files use for this kind.
    pub fn name(self) -> &'static str {
        match self {
            ArchKind::Round => "round",
            ArchKind::Pointed => "pointed",
            ArchKind::Ogee => "ogee",
            ArchKind::Horseshoe => "horseshoe",
        }
    }

    /// Whether the two halves meet at an angle (a crease on the intrados).
    fn pointed_apex(self) -> bool {
        matches!(self, ArchKind::Pointed | ArchKind::Ogee)
    }
}

/// The left half of the intrados: `n + 1` points from the springing point (0, 0) to
/// the apex (span / 2, rise), both exact.
fn half_curve(kind: ArchKind, span: f64, rise: f64, n: usize) -> Vec<DVec2> {
    let a = span / 2.0;
    let steps = |f: &dyn Fn(f64) -> DVec2| -> Vec<DVec2> {
        let mut pts: Vec<DVec2> = (0..=n).map(|i| f(i as f64 / n as f64)).collect();
        pts[0] = DVec2::ZERO;
        pts[n] = DVec2::new(a, rise);
        pts
    };
    match kind {
        ArchKind::Round => steps(&|t| {
            let psi = PI - t * FRAC_PI_2;
            DVec2::new(a + a * psi.cos(), rise * psi.sin())
        }),
        ArchKind::Pointed => {
            let min_rise = span * (1.0 + 2.0 * MIN_POINTED_GAP).sqrt() / 2.0;
            let (h, squash) = if rise >= min_rise { (rise, 1.0) } else { (min_rise, rise / min_rise) };
            // centre gap d from h² = r² − d²/4 with r = (S + d) / 2
            let d = (4.0 * h * h - span * span) / (2.0 * span);
            let r = (span + d) / 2.0;
            let xc = a + d / 2.0;
            let top = (-d / (2.0 * r)).acos();
            steps(&|t| {
                let phi = PI - t * (PI - top);
                DVec2::new(xc + r * phi.cos(), r * phi.sin() * squash)
            })
        }
        ArchKind::Ogee => {
            let h = rise.max(OGEE_MIN_RISE * span);
            let squash = rise / h;
            let (sb, cb) = OGEE_APEX_DEG.to_radians().sin_cos();
            // equal radii r: lower centre (r, 0), upper centre on the apex normal,
            // |c1 − c2| = 2r
            let b = h * sb - a * (1.0 + cb);
            let r = (2.0 * b + (4.0 * b * b + 8.0 * (1.0 - cb) * (a * a + h * h)).sqrt()) / (4.0 * (1.0 - cb));
            let c1 = DVec2::new(r, 0.0);
            let c2 = DVec2::new(a - r * cb, h + r * sb);
            let joint = (c1 + c2) / 2.0;
            let a1 = (joint - c1).to_angle();
            let a2 = (joint - c2).to_angle();
            let (l1, l2) = (r * (PI - a1), r * (-OGEE_APEX_DEG.to_radians() - a2));
            steps(&|t| {
                let s = t * (l1 + l2);
                let p = if s <= l1 {
                    c1 + DVec2::from_angle(PI - s / r) * r
                } else {
                    c2 + DVec2::from_angle(a2 + (s - l1) / r) * r
                };
                DVec2::new(p.x, p.y * squash)
            })
        }
        ArchKind::Horseshoe => {
            let q = HORSESHOE_RETURN;
            let semi_x = a / (1.0 - q * q).sqrt();
            let semi_y = rise / (1.0 + q);
            let centre_y = q * semi_y;
            let start = PI + q.asin();
            steps(&|t| {
                let psi = start - t * (start - FRAC_PI_2);
                DVec2::new(a + semi_x * psi.cos(), centre_y + semi_y * psi.sin())
            })
        }
    }
}

/// The whole intrados in f64: `2 * ceil(segments / 2) + 1` points, mirrored exactly.
fn curve(kind: ArchKind, span: f64, rise: f64, segments: u32) -> Vec<DVec2> {
    let n = segments.div_ceil(2) as usize;
    let mut pts = half_curve(kind, span, rise, n);
    let right: Vec<DVec2> = pts[..n].iter().rev().map(|p| DVec2::new(span - p.x, p.y)).collect();
    pts.extend(right);
    pts
}

/// Points of an opening's intrados from the left springing point (0, 0) over the apex
/// (span / 2, rise) to (span, 0), `segments` segments (rounded up to even, so the apex
/// is a point of the list), symmetric about x = span / 2. See [`ArchKind`] for each
/// shape; a horseshoe's points reach x < 0 and x > span. Empty when `span` or `rise` is
/// not positive or `segments` is 0.
#[cfg(test)] // what the tests measure the arch meshes against
pub fn opening_profile(kind: ArchKind, span: f32, rise: f32, segments: u32) -> Vec<Vec2> {
    if !(span > 0.0 && rise > 0.0 && span.is_finite() && rise.is_finite()) || segments == 0 {
        return Vec::new();
    }
    curve(kind, span as f64, rise as f64, segments).into_iter().map(|p| p.as_vec2()).collect()
}

/// A wall panel filling the scope box `size`, pierced across its full width by an
/// arched opening: the rectangle `[0, sx] × [0, spring]` plus the arch from `spring` up
/// to `spring + rise`, where `crown = min(0.15 sy, 0.25 rise)` is the wall left above
/// the apex and `spring = sy − rise − crown`. What remains is the spandrel: a closed
/// solid with front and back faces at z = 0 and z = sz, the curved intrados, the top,
/// and the two narrow ends from `spring` to `sy`.
///
/// - `rise` is clamped to [`MAX_RISE_FRACTION`] of `sy` (then the arch springs at
///   y = 0).
/// - A horseshoe opening's widest point stops [`HORSESHOE_MARGIN`] of `sx` short of
///   each end, so its springs are set in and the panel has two small soffits at
///   `spring` between the ends and the springs (the imposts' undersides).
/// - The intrados has [`ARCH_SEGMENTS`] segments, smooth except at a pointed or ogee
///   apex and the springs.
/// - UVs are metres: `(x, y)` on the faces (mirrored on the z = 0 face so neither reads
///   backwards from outside); on the intrados, top and ends, u runs along the outline
///   and v = z.
///
/// With a depth of 0 (the scope of a face) the panel is the one face at z = 0 facing
/// +z, the opening cut out of it, as the faces of `comp(f)` face.
///
/// Empty when the width, the height or `rise` is not positive, or the depth is negative.
pub fn arch_panel(kind: ArchKind, rise: f32, size: Vec3) -> Mesh {
    let mut m = Mesh::new();
    if !(size.is_finite() && size.x > 0.0 && size.y > 0.0 && size.z >= 0.0 && rise > 0.0 && rise.is_finite()) {
        return m;
    }
    let (sx, sy, sz) = (size.x as f64, size.y as f64, size.z);
    let rise = (rise as f64).min(MAX_RISE_FRACTION * sy);
    let crown = (0.15 * sy).min(0.25 * rise);
    let spring = (sy - rise - crown).max(0.0);
    let (span, x0) = if kind == ArchKind::Horseshoe {
        let widest = sx * (1.0 - 2.0 * HORSESHOE_MARGIN);
        let span = widest * (1.0 - HORSESHOE_RETURN * HORSESHOE_RETURN).sqrt();
        (span, (sx - span) / 2.0)
    } else {
        (sx, 0.0)
    };
    let arc = curve(kind, span, rise, ARCH_SEGMENTS);
    let apex = arc.len() / 2;

    // The outline, counter-clockwise in (x, y): along the intrados left to right, up
    // the right end, along the top, down the left end. Flag: smooth at this point.
    let mut outline: Vec<(DVec2, bool)> = Vec::new();
    if kind == ArchKind::Horseshoe {
        outline.push((DVec2::new(0.0, spring), false));
    }
    let last = arc.len() - 1;
    let cos_crease = CURVE_CREASE_DEG.to_radians().cos();
    for (i, p) in arc.iter().enumerate() {
        let mut q = DVec2::new(x0 + p.x, spring + p.y);
        if i == last && kind != ArchKind::Horseshoe {
            q.x = sx; // exactly, not x0 + span computed
        }
        let smooth = i > 0
            && i < last
            && !(i == apex && kind.pointed_apex())
            && (arc[i] - arc[i - 1]).normalize().dot((arc[i + 1] - arc[i]).normalize()) >= cos_crease;
        outline.push((q, smooth));
    }
    if kind == ArchKind::Horseshoe {
        outline.push((DVec2::new(sx, spring), false));
    }
    outline.push((DVec2::new(sx, sy), false));
    outline.push((DVec2::new(0.0, sy), false));
    let pts: Vec<Vec2> = outline.iter().map(|(p, _)| p.as_vec2()).collect();
    let np = pts.len();

    // Front (z = 0, facing -z) and back (z = sz, facing +z).
    let flat: Vec<f64> = pts.iter().flat_map(|p| [p.x as f64, p.y as f64]).collect();
    let Ok(tris) = earcutr::earcut(&flat, &[], 2) else {
        return m;
    };
    let face_only = sz == 0.0;
    for (z, normal) in [(0.0, Vec3::NEG_Z), (sz, Vec3::Z)] {
        if face_only && normal == Vec3::NEG_Z {
            continue;
        }
        let facing_z = normal == Vec3::Z;
        let base = m.vertex_count() as u32;
        for p in &pts {
            let u = if facing_z { p.x } else { size.x - p.x };
            m.push_vertex(Vec3::new(p.x, p.y, z), normal, Vec2::new(u, p.y));
        }
        for t in tris.chunks_exact(3) {
            let [a, b, c] = [t[0], t[1], t[2]];
            let ccw = (pts[b] - pts[a]).perp_dot(pts[c] - pts[a]) > 0.0;
            let [a, b, c] = [a, b, c].map(|i| base + i as u32);
            if ccw == facing_z {
                m.push_triangle(a, b, c);
            } else {
                m.push_triangle(a, c, b);
            }
        }
    }
    if face_only {
        m.dedup_vertices();
        return m;
    }
    // The strips around the outline.
    let edge_normal: Vec<Vec3> = (0..np)
        .map(|i| {
            let d = (pts[(i + 1) % np] - pts[i]).normalize();
            Vec3::new(d.y, -d.x, 0.0)
        })
        .collect();
    let point_normal = |i: usize, edge: usize| {
        if outline[i].1 {
            (edge_normal[(i + np - 1) % np] + edge_normal[i]).normalize()
        } else {
            edge_normal[edge]
        }
    };
    let mut along = vec![0.0f32];
    for i in 0..np {
        along.push(along[i] + pts[i].distance(pts[(i + 1) % np]));
    }
    for i in 0..np {
        let j = (i + 1) % np;
        let (ni, nj) = (point_normal(i, i), point_normal(j, i));
        let (ui, uj) = (along[i], along[i + 1]);
        let at = |p: Vec2, z: f32| Vec3::new(p.x, p.y, z);
        let a0 = m.push_vertex(at(pts[i], 0.0), ni, Vec2::new(ui, 0.0));
        let b0 = m.push_vertex(at(pts[j], 0.0), nj, Vec2::new(uj, 0.0));
        let b1 = m.push_vertex(at(pts[j], sz), nj, Vec2::new(uj, sz));
        let a1 = m.push_vertex(at(pts[i], sz), ni, Vec2::new(ui, sz));
        m.push_triangle(a0, b0, b1);
        m.push_triangle(a0, b1, a1);
    }
    m.dedup_vertices();
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::mesh::testing::*;

    fn turn_deg(a: Vec2, b: Vec2, c: Vec2) -> f32 {
        (b - a).normalize().angle_to((c - b).normalize()).abs().to_degrees()
    }

    #[test]
    fn names_round_trip() {
        for k in ArchKind::ALL {
            assert_eq!(ArchKind::from_name(k.name()), Some(k));
        }
        assert_eq!(ArchKind::from_name("gothic"), None);
    }

    #[test]
    fn profiles_run_from_spring_to_spring_symmetric_with_the_apex_at_the_rise() {
        for kind in ArchKind::ALL {
            for (span, rise) in [(2.0f32, 1.0f32), (3.0, 1.77), (1.0, 0.3), (0.8, 1.6)] {
                for segments in [1, 2, 7, 32, 64] {
                    let p = opening_profile(kind, span, rise, segments);
                    let n = segments.div_ceil(2) as usize;
                    assert_eq!(p.len(), 2 * n + 1);
                    assert_eq!(p[0], Vec2::ZERO);
                    assert_eq!(p[2 * n], Vec2::new(span, 0.0));
                    assert_eq!(p[n], Vec2::new(span / 2.0, rise), "{} apex", kind.name());
                    for i in 0..=2 * n {
                        let (l, r) = (p[i], p[2 * n - i]);
                        assert!((l.x + r.x - span).abs() < 1e-5 && l.y == r.y);
                    }
                    // rises monotonically to the apex, never below the springing line
                    for i in 0..n {
                        assert!(p[i + 1].y > p[i].y, "{} {span} {rise} at {i}", kind.name());
                    }
                }
            }
        }
    }

    #[test]
    fn pointed_arch_is_two_circles_centred_on_the_springing_line() {
        // pencî: gap 1/5 of the span, radius 0.6 span, rise ≈ 0.59 span
        let span = 5.0f32;
        let rise = (3.0f32 * 3.0 - 0.5 * 0.5).sqrt();
        let p = opening_profile(ArchKind::Pointed, span, rise, 64);
        for q in &p[..=32] {
            // the left half's centre is right of the midline by half the gap
            let d = q.distance(Vec2::new(3.0, 0.0));
            assert!((d - 3.0).abs() < 1e-4, "{q}: {d}");
        }
        // a point: the tangent turns by ~19° at the apex, and smoothly elsewhere
        let apex_turn = turn_deg(p[31], p[32], p[33]);
        assert!(apex_turn > 15.0, "apex turn {apex_turn}");
        assert!(turn_deg(p[30], p[31], p[32]) < 3.0);
        // a round arch has no such point
        let r = opening_profile(ArchKind::Round, span, 2.5, 64);
        assert!(turn_deg(r[31], r[32], r[33]) < 3.0);
        // lower than 1:11 still gives a pointed apex
        let low = opening_profile(ArchKind::Pointed, 2.0, 0.6, 64);
        assert!(turn_deg(low[31], low[32], low[33]) > 5.0);
    }

    #[test]
    fn horseshoe_is_wider_than_its_span_above_the_springs() {
        for rise in [0.6f32, 1.0, 1.41, 2.5] {
            let p = opening_profile(ArchKind::Horseshoe, 2.0, rise, 32);
            let widest = p.iter().cloned().fold(p[0], |a, q| if q.x < a.x { q } else { a });
            assert!(widest.x < -0.05, "reaches past the left spring: {widest}");
            assert!(widest.y > 0.0, "above the springing line: {widest}");
        }
        // at rise = 0.707 span it is a true circle
        let span = 2.0f32;
        let rise = span / 2.0 * 2.0f32.sqrt();
        let p = opening_profile(ArchKind::Horseshoe, span, rise, 32);
        let centre = Vec2::new(1.0, rise / 4.0);
        for q in &p {
            assert!((q.distance(centre) - 0.75 * rise).abs() < 1e-4, "{q}");
        }
    }

    #[test]
    fn ogee_halves_are_s_curves_meeting_at_a_point() {
        for rise in [0.5f32, 1.0, 2.0, 3.0] {
            let p = opening_profile(ArchKind::Ogee, 2.0, rise, 64);
            let bends: Vec<f32> = (1..32).map(|i| (p[i] - p[i - 1]).perp_dot(p[i + 1] - p[i])).collect();
            let flips = bends.windows(2).filter(|w| w[0] * w[1] < 0.0).count();
            assert_eq!(flips, 1, "one inflection per half at rise {rise}");
            assert!(bends[0] < 0.0, "lower part turns toward the middle");
            assert!(turn_deg(p[31], p[32], p[33]) > 40.0, "apex is a point");
        }
    }

    #[test]
    fn degenerate_profiles_are_empty() {
        for k in ArchKind::ALL {
            assert!(opening_profile(k, 0.0, 1.0, 16).is_empty());
            assert!(opening_profile(k, 1.0, 0.0, 16).is_empty());
            assert!(opening_profile(k, 1.0, 1.0, 0).is_empty());
            assert!(opening_profile(k, f32::NAN, 1.0, 8).is_empty());
        }
    }

    fn shoelace(p: &[Vec2]) -> f64 {
        (0..p.len()).map(|i| p[i].as_dvec2().perp_dot(p[(i + 1) % p.len()].as_dvec2())).sum::<f64>() / 2.0
    }

    #[test]
    fn panels_are_closed_solids_of_the_spandrel() {
        let sizes =
            [Vec3::new(3.0, 3.0, 0.4), Vec3::new(2.0, 4.0, 0.3), Vec3::new(6.0, 2.5, 1.0), Vec3::new(0.05, 0.1, 0.02)];
        for kind in ArchKind::ALL {
            for size in sizes {
                for rise_frac in [0.05f32, 0.3, 0.5, 0.7, 1.0, 2.0] {
                    let rise = rise_frac * size.y;
                    let m = arch_panel(kind, rise, size);
                    let what = format!("{} panel {size} rise {rise}", kind.name());
                    assert_closed(&m, &what);
                    let (lo, hi) = m.bounds().unwrap();
                    let r = rise.min(0.85 * size.y);
                    let spring = size.y - r - (0.15 * size.y).min(0.25 * r);
                    assert!((lo - Vec3::new(0.0, spring, 0.0)).abs().max_element() < 1e-5, "{what}");
                    assert_eq!(hi, size, "{what}");
                    // the volume is the spandrel's area times the depth
                    let face: Vec<Vec2> = m
                        .positions
                        .iter()
                        .zip(&m.normals)
                        .filter(|(_, n)| n.z == 1.0)
                        .map(|(p, _)| p.truncate())
                        .collect();
                    let area = shoelace(&face);
                    let expect = area * size.z as f64;
                    assert!((m.volume() as f64 / expect - 1.0).abs() < 1e-4, "{what}");
                    let span_area = (size.y - spring) as f64 * size.x as f64;
                    assert!(area > 0.0 && area < span_area, "{what}");
                }
            }
        }
    }

    #[test]
    fn intrados_faces_into_the_opening() {
        for kind in ArchKind::ALL {
            let size = Vec3::new(3.0, 3.0, 0.5);
            let m = arch_panel(kind, 1.6, size);
            let spring = 3.0 - 1.6 - 0.4;
            for (p, n) in m.positions.iter().zip(&m.normals) {
                let on_curve = p.y > spring + 1e-4 && p.y < 3.0 - 1e-4 && n.z == 0.0;
                if on_curve && p.x > 1e-4 && p.x < 3.0 - 1e-4 {
                    let to_mid = Vec3::new(1.5, spring, p.z) - *p;
                    assert!(n.dot(to_mid) > 0.0, "{}: {p} {n}", kind.name());
                }
            }
        }
    }

    #[test]
    fn intrados_is_smooth_except_at_a_pointed_apex() {
        for kind in ArchKind::ALL {
            let m = arch_panel(kind, 1.5, Vec3::new(3.0, 3.0, 0.5));
            let top = m.bounds().unwrap().1.y;
            let crown_y = m
                .positions
                .iter()
                .filter(|p| (p.x - 1.5).abs() < 1e-5 && p.y < top - 1e-3)
                .map(|p| p.y)
                .fold(0.0, f32::max);
            let apex_normals = (0..m.vertex_count())
                .filter(|&i| {
                    let p = m.positions[i];
                    (p.x - 1.5).abs() < 1e-5 && p.y == crown_y && p.z == 0.0 && m.normals[i].z == 0.0
                })
                .count();
            let expect = if kind.pointed_apex() { 2 } else { 1 };
            assert_eq!(apex_normals, expect, "{}", kind.name());
        }
    }

    #[test]
    fn horseshoe_panel_keeps_wall_at_its_widest_point() {
        let m = arch_panel(ArchKind::Horseshoe, 2.0, Vec3::new(3.0, 3.0, 0.3));
        let spring = 3.0 - 2.0 - 0.45;
        // the opening's widest point (on the intrados, facing +x on the left side)
        let left = m
            .positions
            .iter()
            .zip(&m.normals)
            .filter(|(p, n)| n.x > 0.5 && p.y > spring + 1e-4)
            .map(|(p, _)| p.x)
            .fold(f32::MAX, f32::min);
        assert!((left - 0.15).abs() < 0.01, "widest at {left}");
        let soffits = (0..m.vertex_count()).filter(|&i| m.normals[i].y == -1.0 && m.positions[i].y == spring).count();
        assert_eq!(soffits, 8, "two soffits of four vertices");
    }

    #[test]
    fn degenerate_panels_are_empty() {
        let s = Vec3::new(3.0, 3.0, 0.3);
        for k in ArchKind::ALL {
            assert!(arch_panel(k, 0.0, s).is_empty());
            assert!(arch_panel(k, -1.0, s).is_empty());
            assert!(arch_panel(k, f32::NAN, s).is_empty());
            assert!(arch_panel(k, 1.0, Vec3::new(3.0, 0.0, 0.3)).is_empty());
            assert!(arch_panel(k, 1.0, Vec3::new(0.0, 3.0, 0.3)).is_empty());
            assert!(arch_panel(k, 1.0, Vec3::new(3.0, 3.0, -0.1)).is_empty());
            assert!(arch_panel(k, 1.0, Vec3::ZERO).is_empty());
        }
    }

    #[test]
    fn a_panel_of_no_depth_is_its_front_face() {
        for k in ArchKind::ALL {
            let solid = arch_panel(k, 1.2, Vec3::new(3.0, 3.0, 0.3));
            let flat = arch_panel(k, 1.2, Vec3::new(3.0, 3.0, 0.0));
            assert!(!flat.is_empty(), "{k:?}");
            assert!(flat.normals.iter().all(|n| *n == Vec3::Z), "{k:?}: one face facing +z");
            // The flat panel is the solid's +z face: the same outline, the same triangles.
            let back: Vec<Vec3> = (0..solid.vertex_count())
                .filter(|&i| solid.normals[i] == Vec3::Z)
                .map(|i| solid.positions[i] * Vec3::new(1.0, 1.0, 0.0))
                .collect();
            assert_eq!(flat.vertex_count(), back.len(), "{k:?}");
            assert!(flat.positions.iter().all(|p| back.contains(p)), "{k:?}");
            let area = |m: &Mesh, keep: &dyn Fn(u32) -> bool| -> f32 {
                m.indices
                    .chunks(3)
                    .filter(|t| t.iter().all(|&i| keep(i)))
                    .map(|t| {
                        let [a, b, c] = [0, 1, 2].map(|j| m.positions[t[j] as usize]);
                        (b - a).cross(c - a).z / 2.0
                    })
                    .sum()
            };
            let a_flat = area(&flat, &|_| true);
            let a_back = area(&solid, &|i| solid.normals[i as usize] == Vec3::Z);
            assert!(a_flat > 0.0 && (a_flat - a_back).abs() < 1e-4, "{k:?}: {a_flat} vs {a_back}");
        }
    }
}
