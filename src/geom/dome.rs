//! Domes over a convex base ring: `dome(h, profile)` turns a footprint (square,
//! hexagon, octagon, … or a many-sided "circle") into a closed vault whose every base
//! vertex climbs toward the centroid along a meridian profile. It owns the profiles
//! (hemisphere, Ottoman pointed, onion, cone), the crease rule around the base, and the
//! dome's UVs. Footprints themselves come from [`crate::geom::polygon`].

use super::mesh::Mesh;
use glam::{DVec2, DVec3, Vec2, Vec3};
use std::f64::consts::FRAC_PI_2;

/// Base corners turning by more than this many degrees stay sharp creases up the dome
/// (so an octagon's or a 16-gon's dome shows its facets), gentler ones are smooth (a
/// 24-gon or finer "circle" shades as round).
pub const DOME_CREASE_DEG: f64 = 20.0;

/// The pointed profile's centre gap as a fraction of the span: 1 : 5, the Ottoman
/// fifth-point (pencî) arch.
pub const PENCI_GAP: f64 = 1.0 / 5.0;

/// Height fraction at which the onion profile is widest (there it is ~15.5 % wider
/// than the base).
pub const ONION_WIDEST_AT: f64 = 0.3;

/// The meridian shape of a dome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum DomeProfile {
    /// A quarter ellipse: vertical at the base, level at the top.
    #[default]
    Hemisphere,
    /// The two-centred Ottoman profile: each meridian is a circular arc whose centre
    /// lies on the springing line beyond the axis, at a centre gap of [`PENCI_GAP`] of
    /// the span, so the top meets in a point. The arc is scaled vertically to the
    /// requested height (true circles when height ≈ 0.59 × the base width).
    Pointed,
    /// Bulges out past the base (widest at [`ONION_WIDEST_AT`] of the height), then
    /// narrows through a reverse curve to a needle point: `s = (1 − t)² e^{kt}`.
    Onion,
    /// Straight lines to the apex (a pyramid over a polygon).
    Cone,
}

impl DomeProfile {
    /// Every profile, in the order their names are listed to users.
    pub const ALL: [DomeProfile; 4] =
        [DomeProfile::Hemisphere, DomeProfile::Pointed, DomeProfile::Onion, DomeProfile::Cone];

    /// The profile called `name` in a rule file (`"hemisphere"`, `"pointed"`,
    /// `"onion"`, `"cone"`).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The name rule files use for this profile.
    pub fn name(self) -> &'static str {
        match self {
            DomeProfile::Hemisphere => "hemisphere",
            DomeProfile::Pointed => "pointed",
            DomeProfile::Onion => "onion",
            DomeProfile::Cone => "cone",
        }
    }

    /// At parameter `t` (0 = base, 1 = apex): the scale `s` toward the centroid
    /// (1 at the base, 0 at the apex), the height fraction `g`, and their derivatives.
    fn eval(self, t: f64) -> [f64; 4] {
        match self {
            DomeProfile::Hemisphere => {
                let a = t * FRAC_PI_2;
                [a.cos(), a.sin(), -a.sin() * FRAC_PI_2, a.cos() * FRAC_PI_2]
            }
            DomeProfile::Pointed => {
                // radius-1 base, span 2: centre at -gap (beyond the axis), radius 1 + gap
                let gap = PENCI_GAP;
                let r = 1.0 + gap;
                let top = (gap / r).acos();
                let a = t * top;
                [r * a.cos() - gap, a.sin() / top.sin(), -r * a.sin() * top, a.cos() * top / top.sin()]
            }
            DomeProfile::Onion => {
                let k = 2.0 / (1.0 - ONION_WIDEST_AT);
                let e = (k * t).exp();
                let w = 1.0 - t;
                [w * w * e, t, e * w * (k * w - 2.0), 1.0]
            }
            DomeProfile::Cone => [1.0 - t, t, -1.0, 1.0],
        }
    }
}

fn shoelace(r: &[DVec2]) -> f64 {
    (0..r.len()).map(|i| r[i].perp_dot(r[(i + 1) % r.len()])).sum::<f64>() / 2.0
}

/// The ring without repeated points, counter-clockwise, or `None` if it is not a
/// polygon with area.
fn clean_ring(base: &[Vec2]) -> Option<Vec<DVec2>> {
    if base.iter().any(|p| !p.is_finite()) {
        return None;
    }
    let mut r: Vec<DVec2> = base.iter().map(|p| p.as_dvec2()).collect();
    r.dedup();
    while r.len() > 1 && r[0] == r[r.len() - 1] {
        r.pop();
    }
    if r.len() < 3 {
        return None;
    }
    let area = shoelace(&r);
    let lo = r.iter().fold(r[0], |a, &p| a.min(p));
    let hi = r.iter().fold(r[0], |a, &p| a.max(p));
    if area.abs() <= 1e-9 * (hi - lo).length_squared() {
        return None;
    }
    if area < 0.0 {
        r.reverse();
    }
    Some(r)
}

fn centroid(r: &[DVec2]) -> DVec2 {
    let origin = r[0];
    let (mut sum, mut twice_area) = (DVec2::ZERO, 0.0);
    for i in 1..r.len() - 1 {
        let (a, b) = (r[i] - origin, r[i + 1] - origin);
        let w = a.perp_dot(b);
        sum += (a + b) * w / 3.0;
        twice_area += w;
    }
    origin + sum / twice_area
}

/// A closed dome over `base`, a convex ring in the y = 0 plane given as `(x, z)` points
/// (either orientation; repeated points are dropped), rising to `height` with `rings`
/// bands of the `profile`.
///
/// Each base vertex moves toward the centroid as the profile climbs, so every level is
/// the base scaled about its centroid and each base edge sweeps one facet. Meridians
/// end at a single apex point at exactly `height` (one apex vertex per facet, so there
/// are no degenerate triangles); the base ring is kept exactly and closed by a flat
/// cap facing down.
///
/// Normals are smooth along the meridians; around, they are smooth across base
/// corners turning less than [`DOME_CREASE_DEG`] and creased across sharper ones.
/// UVs are metres; v = arc length up the facet's centre line (so a texture keeps its
/// scale down the slope) and the cap is planar `(x, z)`. Around a dome with creases
/// (a pyramid-like base), u = arc length around each level, measured from the middle of
/// each run of smoothly joined facets, so each face maps like a wall. Around a smooth
/// (round) dome, u is fixed along each meridian: the base's arc length from a seam at
/// the back (the base vertex of largest z), stretched so the circumference is a whole
/// number of metres. A texture's vertical lines then run up the meridians and converge
/// at the apex, as a roof's sheets are laid in gores, and the seam, where u jumps, is
/// out of sight of a viewer standing at the front (−z).
///
/// Empty when the base has fewer than three distinct points or no area, when its
/// centroid is not inside every edge (not convex enough), or when `height` or `rings`
/// is not positive.
pub fn dome(base: &[Vec2], height: f32, profile: DomeProfile, rings: u32) -> Mesh {
    let mut m = Mesh::new();
    if rings == 0 || !(height > 0.0 && height.is_finite()) {
        return m;
    }
    let Some(ring) = clean_ring(base) else {
        return m;
    };
    let nv = ring.len();
    let c = centroid(&ring);
    let h = height as f64;
    let rings = rings as usize;

    // Facet f sweeps edge f (ring[f] -> ring[f + 1]).
    let mut edge_len = Vec::with_capacity(nv);
    let mut out_dir = Vec::with_capacity(nv);
    let mut apothem = Vec::with_capacity(nv);
    for f in 0..nv {
        let e = ring[(f + 1) % nv] - ring[f];
        let len = e.length();
        let dir = DVec2::new(e.y, -e.x) / len;
        let a = (ring[f] - c).dot(dir);
        if a <= 1e-9 * len {
            return m;
        }
        edge_len.push(len);
        out_dir.push(dir);
        apothem.push(a);
    }
    let cos_crease = DOME_CREASE_DEG.to_radians().cos();
    let crease: Vec<bool> = (0..nv).map(|i| out_dir[(i + nv - 1) % nv].dot(out_dir[i]) < cos_crease).collect();
    let any_crease = crease.iter().any(|&x| x);
    // u restarts at creases; without any, the seam is at the back.
    let back = (0..nv).fold(0, |b, i| if ring[i].y > ring[b].y { i } else { b });
    let split: Vec<bool> = (0..nv).map(|i| crease[i] || (!any_crease && i == back)).collect();

    // Ring parameters t_k spaced evenly by arc length along a mean meridian, located
    // in a dense table that also yields each facet's v.
    const DENSE: usize = 1024;
    let mean_a = apothem.iter().sum::<f64>() / nv as f64;
    let table: Vec<[f64; 4]> = (0..=DENSE).map(|d| profile.eval(d as f64 / DENSE as f64)).collect();
    let cumulative = |a: f64| -> Vec<f64> {
        let mut acc = vec![0.0];
        for d in 0..DENSE {
            let ds = (table[d + 1][0] - table[d][0]) * a;
            let dg = (table[d + 1][1] - table[d][1]) * h;
            acc.push(acc[d] + ds.hypot(dg));
        }
        acc
    };
    let mean_len = cumulative(mean_a);
    let total = mean_len[DENSE];
    // (dense index, fraction) for each ring k
    let spots: Vec<(usize, f64)> = (0..=rings)
        .map(|k| {
            if k == rings {
                return (DENSE - 1, 1.0);
            }
            let target = total * k as f64 / rings as f64;
            let d = mean_len.partition_point(|&l| l <= target).clamp(1, DENSE) - 1;
            let span = mean_len[d + 1] - mean_len[d];
            (d, if span > 0.0 { (target - mean_len[d]) / span } else { 0.0 })
        })
        .collect();
    let t: Vec<f64> = spots.iter().map(|&(d, fr)| (d as f64 + fr) / DENSE as f64).collect();
    let at: Vec<[f64; 4]> = t.iter().map(|&t| profile.eval(t)).collect();
    let v_facet: Vec<Vec<f64>> = apothem
        .iter()
        .map(|&a| {
            let acc = cumulative(a);
            spots.iter().map(|&(d, fr)| acc[d] + (acc[d + 1] - acc[d]) * fr).collect()
        })
        .collect();

    let facet_normal = |f: usize, k: usize| {
        let [_, _, ds, dg] = at[k];
        let d = out_dir[f];
        DVec3::new(dg * h * d.x, -ds * apothem[f], dg * h * d.y).normalize()
    };
    // u positions along each run of smooth facets, relative to the run's middle.
    let start = (0..nv).find(|&i| split[i]).unwrap_or(0);
    let mut u_ends = vec![(0.0, 0.0); nv]; // (left, right) per facet
    let mut run_of = vec![0usize; nv];
    let mut run_len = Vec::new();
    let mut acc = 0.0;
    for step in 0..nv {
        let f = (start + step) % nv;
        if split[f] {
            if step > 0 {
                run_len.push(acc);
            }
            acc = 0.0;
        }
        run_of[f] = run_len.len();
        u_ends[f] = (acc, acc + edge_len[f]);
        acc += edge_len[f];
    }
    run_len.push(acc);
    // Gores: the whole circumference becomes a whole number of metres.
    let gore_scale = if any_crease { 1.0 } else { acc.round().max(1.0) / acc };

    let position = |k: usize, i: usize| -> Vec3 {
        let b = ring[i];
        if k == 0 {
            return Vec3::new(b.x as f32, 0.0, b.y as f32);
        }
        let [s, g, _, _] = at[k];
        let p = c + (b - c) * s;
        Vec3::new(p.x as f32, (g * h) as f32, p.y as f32)
    };
    // Vertex of facet f at meridian i (its left end i == f, or its right end).
    let vertex = |m: &mut Mesh, k: usize, i: usize, f: usize| -> u32 {
        let prev = (i + nv - 1) % nv;
        let (normal, v) = if crease[i] {
            (facet_normal(f, k), v_facet[f][k])
        } else {
            ((facet_normal(prev, k) + facet_normal(i, k)).normalize(), (v_facet[prev][k] + v_facet[i][k]) / 2.0)
        };
        let along = if i == f { u_ends[f].0 } else { u_ends[f].1 };
        let u = if any_crease { at[k][0] * (along - run_len[run_of[f]] / 2.0) } else { along * gore_scale };
        m.push_vertex(position(k, i), normal.as_vec3(), Vec2::new(u as f32, v as f32))
    };
    let apex = Vec3::new(c.x as f32, height, c.y as f32);
    for (f, v_top) in v_facet.iter().map(|v| v[rings]).enumerate() {
        let right = (f + 1) % nv;
        for k in 0..rings {
            let a = vertex(&mut m, k, f, f);
            let b = vertex(&mut m, k, right, f);
            if k + 1 < rings {
                let cc = vertex(&mut m, k + 1, right, f);
                let d = vertex(&mut m, k + 1, f, f);
                m.push_triangle(a, d, cc);
                m.push_triangle(a, cc, b);
            } else {
                let u_top = if any_crease { 0.0 } else { (u_ends[f].0 + u_ends[f].1) / 2.0 * gore_scale };
                let top = m.push_vertex(apex, facet_normal(f, rings).as_vec3(), Vec2::new(u_top as f32, v_top as f32));
                m.push_triangle(a, top, b);
            }
        }
    }
    // Bottom cap, a fan from the centroid (the ring is counter-clockwise in (x, z),
    // which faces down).
    let centre = Vec3::new(c.x as f32, 0.0, c.y as f32);
    let ci = m.push_vertex(centre, Vec3::NEG_Y, Vec2::new(centre.x, centre.z));
    for i in 0..nv {
        let p = position(0, i);
        m.push_vertex(p, Vec3::NEG_Y, Vec2::new(p.x, p.z));
    }
    for i in 0..nv as u32 {
        m.push_triangle(ci, ci + 1 + i, ci + 1 + (i + 1) % nv as u32);
    }
    m.dedup_vertices();
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::mesh::testing::*;
    use std::collections::HashSet;
    use std::f64::consts::TAU;

    fn ngon(n: usize, r: f32, centre: Vec2) -> Vec<Vec2> {
        (0..n)
            .map(|i| {
                let a = TAU * i as f64 / n as f64;
                centre + Vec2::new(a.cos() as f32, a.sin() as f32) * r
            })
            .collect()
    }

    fn area(r: &[Vec2]) -> f64 {
        shoelace(&r.iter().map(|p| p.as_dvec2()).collect::<Vec<_>>())
    }

    /// A ∫ s² dg: the volume of the smooth dome over a base of area A and height h is
    /// A h times this.
    fn volume_factor(p: DomeProfile) -> f64 {
        let n = 20000;
        (0..n)
            .map(|i| {
                let [s, _, _, dg] = p.eval((i as f64 + 0.5) / n as f64);
                s * s * dg / n as f64
            })
            .sum()
    }

    fn bases() -> Vec<(String, Vec<Vec2>)> {
        let c = Vec2::new(2.0, 2.0);
        let mut out: Vec<(String, Vec<Vec2>)> =
            [4, 6, 8, 16, 48, 64].into_iter().map(|n| (format!("{n}-gon"), ngon(n, 1.5, c))).collect();
        out.push(("rectangle".into(), vec![Vec2::ZERO, Vec2::new(3.0, 0.0), Vec2::new(3.0, 1.0), Vec2::new(0.0, 1.0)]));
        out.push((
            "skewed pentagon".into(),
            vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(2.0, -0.5),
                Vec2::new(3.0, 1.0),
                Vec2::new(1.5, 2.5),
                Vec2::new(-0.5, 1.5),
            ],
        ));
        let mut cw = ngon(8, 1.0, c);
        cw.reverse();
        out.push(("clockwise octagon".into(), cw));
        out
    }

    #[test]
    fn names_round_trip() {
        for p in DomeProfile::ALL {
            assert_eq!(DomeProfile::from_name(p.name()), Some(p));
        }
        assert_eq!(DomeProfile::from_name("Onion"), None);
        assert_eq!(DomeProfile::default(), DomeProfile::Hemisphere);
    }

    #[test]
    fn every_profile_over_every_base_is_a_closed_outward_solid() {
        for (name, base) in bases() {
            let c = centroid(&clean_ring(&base).unwrap()).as_vec2();
            for p in DomeProfile::ALL {
                for (h, rings) in [(1.5, 1), (1.5, 3), (0.7, 16), (4.0, 40)] {
                    let m = dome(&base, h, p, rings);
                    let what = format!("{} dome over {name}, h {h}, {rings} rings", p.name());
                    assert_star_solid(&m, Vec3::new(c.x, h * 0.3, c.y), &what);
                }
            }
        }
    }

    #[test]
    fn volume_is_near_analytic() {
        for (name, base) in bases() {
            for p in DomeProfile::ALL {
                let h = 2.0;
                let exact = area(&base).abs() * h * volume_factor(p);
                let got = dome(&base, h as f32, p, 32).volume() as f64;
                // the facets are exact in plan, so only the meridians are polygonal
                assert!((got / exact - 1.0).abs() < 0.01, "{} over {name}: {got} vs {exact}", p.name());
            }
        }
        // cone over a square is a pyramid, exactly
        let sq = ngon(4, 1.0, Vec2::ZERO);
        assert!((dome(&sq, 3.0, DomeProfile::Cone, 1).volume() - 2.0).abs() < 1e-5);
    }

    #[test]
    fn apex_is_at_height_and_base_ring_is_the_input() {
        for (name, base) in bases() {
            for p in DomeProfile::ALL {
                let m = dome(&base, 2.5, p, 12);
                let (_, hi) = m.bounds().unwrap();
                assert_eq!(hi.y, 2.5, "{name}");
                let ring: HashSet<[u32; 2]> =
                    m.positions.iter().filter(|q| q.y == 0.0).map(|q| [q.x.to_bits(), q.z.to_bits()]).collect();
                let c = centroid(&clean_ring(&base).unwrap()).as_vec2();
                let mut expect: HashSet<[u32; 2]> = base.iter().map(|q| [q.x.to_bits(), q.y.to_bits()]).collect();
                expect.insert([c.x.to_bits(), c.y.to_bits()]); // the cap's fan centre
                assert_eq!(ring, expect, "{} over {name}", p.name());
            }
        }
    }

    #[test]
    fn onion_bulges_past_the_base_and_others_do_not() {
        let base = ngon(48, 1.0, Vec2::ZERO);
        let widest = |p| dome(&base, 2.0, p, 24).positions.iter().map(|q| q.x.hypot(q.z)).fold(0.0, f32::max);
        let onion = widest(DomeProfile::Onion);
        assert!(onion > 1.12 && onion < 1.2, "onion widest {onion}");
        for p in [DomeProfile::Hemisphere, DomeProfile::Pointed, DomeProfile::Cone] {
            assert!(widest(p) <= 1.0 + 1e-6);
        }
    }

    #[test]
    fn pointed_meridian_is_a_penci_arc() {
        // with height = pencî rise (0.59 of the span), every meridian point lies on the
        // circle of radius 1.2 R centred 0.2 R beyond the axis
        let r = 1.0f32;
        let h = (1.2f32 * 1.2 - 0.2 * 0.2).sqrt() * r;
        let m = dome(&ngon(64, r, Vec2::ZERO), h, DomeProfile::Pointed, 20);
        for q in &m.positions {
            let rad = q.x.hypot(q.z);
            if q.y > 0.0 && rad > 1e-4 {
                let d = Vec2::new(rad + 0.2 * r, q.y).length();
                assert!((d - 1.2 * r).abs() < 2e-3 * r, "{q}: {d}");
            }
        }
        // and the two sides meet at an angle: the apex normals lean outward
        let lean = m.positions.iter().zip(&m.normals).filter(|(q, _)| q.y == h).map(|(_, n)| n.y).fold(1.0, f32::min);
        assert!(lean < 0.99, "apex normals {lean}");
    }

    #[test]
    fn circle_bases_are_smooth_and_few_sided_bases_creased() {
        let distinct_normals_at_base_corner = |n: usize| {
            let base = ngon(n, 2.0, Vec2::ZERO);
            let m = dome(&base, 2.0, DomeProfile::Hemisphere, 8);
            let corner = Vec3::new(base[1].x, 0.0, base[1].y);
            let normals: HashSet<[u32; 3]> = m
                .positions
                .iter()
                .zip(&m.normals)
                .filter(|(q, nrm)| **q == corner && nrm.y > -0.5)
                .map(|(_, nrm)| nrm.to_array().map(f32::to_bits))
                .collect();
            normals.len()
        };
        assert_eq!(distinct_normals_at_base_corner(4), 2);
        assert_eq!(distinct_normals_at_base_corner(8), 2);
        assert_eq!(distinct_normals_at_base_corner(16), 2);
        assert_eq!(distinct_normals_at_base_corner(24), 1);
        assert_eq!(distinct_normals_at_base_corner(48), 1);
        // a smooth hemisphere over a circle has nearly radial normals
        let m = dome(&ngon(48, 1.0, Vec2::ZERO), 1.0, DomeProfile::Hemisphere, 16);
        for (q, n) in m.positions.iter().zip(&m.normals) {
            if n.y > -0.5 && q.y < 0.99 {
                assert!(n.dot(q.normalize()) > 0.995, "{q}: {n}");
            }
        }
    }

    #[test]
    fn uvs_are_metres() {
        // a square hemisphere-profile dome: the base row of each face spans its edge
        let base = ngon(4, 2.0f32.sqrt(), Vec2::ZERO); // side 2
        let m = dome(&base, 1.0, DomeProfile::Cone, 4);
        let base_u: Vec<f32> = (0..m.vertex_count())
            .filter(|&i| m.positions[i].y == 0.0 && m.normals[i].y > -0.5)
            .map(|i| m.uvs[i].x)
            .collect();
        assert!(base_u.iter().all(|u| (u.abs() - 1.0).abs() < 1e-5), "{base_u:?}");
        // v along a face's centre line of a cone reaches the slant height
        let vmax = m.uvs.iter().map(|t| t.y).fold(0.0, f32::max);
        assert!((vmax - 2.0f32.sqrt()).abs() < 1e-4, "{vmax}");
        // around a circle, u spans the circumference at the base, rounded to whole metres
        let m = dome(&ngon(64, 1.0, Vec2::ZERO), 1.0, DomeProfile::Hemisphere, 8);
        let us: Vec<f32> = (0..m.vertex_count())
            .filter(|&i| m.positions[i].y == 0.0 && m.normals[i].y > -0.5)
            .map(|i| m.uvs[i].x)
            .collect();
        let span = us.iter().cloned().fold(f32::MIN, f32::max) - us.iter().cloned().fold(f32::MAX, f32::min);
        let perimeter = 64.0 * 2.0 * (std::f32::consts::PI / 64.0).sin();
        assert_eq!(span, perimeter.round(), "{span} for a perimeter of {perimeter}");
        let vmax = m.uvs.iter().map(|t| t.y).fold(0.0, f32::max);
        assert!((vmax - std::f32::consts::FRAC_PI_2).abs() < 0.01, "quarter meridian {vmax}");
    }

    #[test]
    fn round_domes_map_gores_along_the_meridians_with_the_seam_at_the_back() {
        for profile in [DomeProfile::Cone, DomeProfile::Hemisphere, DomeProfile::Onion] {
            let m = dome(&ngon(48, 2.0, Vec2::ZERO), 3.0, profile, 8);
            // Every vertex above the base has a vertex on the base ring straight below it
            // (same direction from the axis) with the same u: u is constant up a meridian.
            let base: Vec<usize> =
                (0..m.vertex_count()).filter(|&i| m.positions[i].y == 0.0 && m.normals[i].y > -0.5).collect();
            for i in (0..m.vertex_count()).filter(|&i| m.positions[i].y > 0.0 && m.positions[i].y < 3.0) {
                let p = m.positions[i];
                let dir = Vec2::new(p.x, p.z).normalize();
                let same = base.iter().any(|&j| {
                    let q = m.positions[j];
                    Vec2::new(q.x, q.z).normalize().dot(dir) > 0.99999 && (m.uvs[j].x - m.uvs[i].x).abs() < 1e-4
                });
                assert!(same, "{profile:?}: vertex {p} has u {} found on no base vertex below it", m.uvs[i].x);
            }
            // The seam (where u wraps from its largest value to 0) is at the back: the vertices
            // with u = 0 and with the largest u sit at the ring's largest z.
            let umax = m.uvs.iter().map(|t| t.x).fold(0.0, f32::max);
            for &j in &base {
                let (u, z) = (m.uvs[j].x, m.positions[j].z);
                if u == 0.0 || u == umax {
                    assert!(z > 1.99, "{profile:?}: seam vertex at z = {z}");
                }
            }
            assert_eq!(umax, umax.round(), "{profile:?}: the circumference is a whole number of tiles");
        }
    }

    #[test]
    fn degenerate_inputs_give_empty_meshes() {
        let sq = ngon(4, 1.0, Vec2::ZERO);
        let p = DomeProfile::Hemisphere;
        assert!(dome(&[], 1.0, p, 8).is_empty());
        assert!(dome(&sq[..2], 1.0, p, 8).is_empty());
        assert!(dome(&[sq[0], sq[1], sq[1], sq[0]], 1.0, p, 8).is_empty());
        assert!(dome(&[Vec2::ZERO, Vec2::X, Vec2::X * 2.0], 1.0, p, 8).is_empty());
        assert!(dome(&sq, 0.0, p, 8).is_empty());
        assert!(dome(&sq, -1.0, p, 8).is_empty());
        assert!(dome(&sq, f32::NAN, p, 8).is_empty());
        assert!(dome(&sq, 1.0, p, 0).is_empty());
        assert!(dome(&[Vec2::ZERO, Vec2::NAN, Vec2::X], 1.0, p, 8).is_empty());
        // a closing repeat of the first point is fine
        let mut closed = sq.clone();
        closed.push(sq[0]);
        assert_eq!(dome(&closed, 1.0, p, 8), dome(&sq, 1.0, p, 8));
    }
}
