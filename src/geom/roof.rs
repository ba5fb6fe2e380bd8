//! Roofs over footprints: CGA's `roofPyramid` ([`roof_pyramid`], with its height from
//! [`pyramid_height`]), and `roofHip`, `roofGable` and `roofShed` ([`roof_faces`] and
//! [`roof_mesh`]). The result is a closed faceted solid like the prisms of
//! [`crate::geom::prism`], whose cap and plane helpers it shares. Hip and gable roofs
//! stand on the straight skeleton of [`crate::geom::skeleton`], so concave footprints get
//! valleys; the same faces feed the mesh and `comp(f)`.

use glam::{DVec2, Vec2, Vec3};

use super::mesh::Mesh;
use super::polygon::{ring_centroid, Polygon};
use super::prism::{push_cap, Plane, Tris};
use super::skeleton::{skeleton, Skeleton, MAX_CONCAVE_POINTS};

/// The apex position (2D) and height of the pyramid over a clean outer ring, or `None`
/// when the angle is outside `(0°, 90°)`, the ring is degenerate, or (concave) no point
/// inside sees every edge. The apex stands over the centroid of the ring's kernel — the
/// points from which every edge is seen, where a fan of triangles to the edges cannot
/// fold — which for a convex ring is the ring itself, so its centroid.
fn apex(outer: &[Vec2], angle_deg: f32) -> Option<(Vec2, f32)> {
    if outer.len() < 3 || !(angle_deg > 0.0 && angle_deg < 90.0) {
        return None;
    }
    let c = if crate::geom::polygon::convex_ccw(outer, false) { ring_centroid(outer) } else { kernel_centroid(outer)? };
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

/// The centroid of a counter-clockwise ring's kernel (the intersection of its edges'
/// inner half-planes, clipped out of its bounding box), or `None` when the kernel has no
/// area.
fn kernel_centroid(outer: &[Vec2]) -> Option<Vec2> {
    let (lo, hi) = crate::geom::polygon::ring_bounds(outer);
    let mut k = vec![lo, Vec2::new(hi.x, lo.y), hi, Vec2::new(lo.x, hi.y)];
    let mut tmp = Vec::with_capacity(outer.len() + 4);
    let n = outer.len();
    for i in 0..n {
        let a = outer[i];
        let Some(dir) = (outer[(i + 1) % n] - a).try_normalize() else { continue };
        let nrm = dir.perp();
        crate::geom::polygon::half_plane_clip(&k, &mut tmp, |q| (q - a).dot(nrm));
        std::mem::swap(&mut k, &mut tmp);
        if k.len() < 3 {
            return None;
        }
    }
    let ext = (hi - lo).max_element();
    (crate::geom::polygon::ring_signed_area(&k) > 1e-6 * ext * ext).then(|| ring_centroid(&k))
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

/// The kind of a roof.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RoofKind {
    /// `roof_pyramid(angle)`: one apex over the centroid.
    Pyramid,
    /// `roof_hip(angle [, overhang])`: a plane rising from every edge.
    Hip,
    /// `roof_gable(angle [, overhang_x, overhang_y])`: a hip roof whose end triangles
    /// stand up as vertical gables.
    Gable,
    /// `roof_shed(angle [, edge_index])`: one plane rising from one edge.
    Shed,
}

impl RoofKind {
    /// The operation that makes it.
    pub fn name(self) -> &'static str {
        match self {
            RoofKind::Pyramid => "roof_pyramid",
            RoofKind::Hip => "roof_hip",
            RoofKind::Gable => "roof_gable",
            RoofKind::Shed => "roof_shed",
        }
    }
}

/// The edge of `after` (a reflection of `before` by `at`) that edge `edge` of `before`
/// became, edges counted as [`RoofSpec::edge`] counts them.
pub fn mirrored_edge(before: &Polygon, after: &Polygon, edge: usize, at: impl Fn(Vec2) -> Vec2) -> usize {
    let (b, a) = (ccw_ring(before), ccw_ring(after));
    if b.len() < 3 || a.len() < 3 || edge >= b.len() {
        return edge;
    }
    let mid = at((b[edge] + b[(edge + 1) % b.len()]) * 0.5);
    (0..a.len())
        .min_by(|&i, &j| {
            let d = |k: usize| ((a[k] + a[(k + 1) % a.len()]) * 0.5).distance_squared(mid);
            d(i).total_cmp(&d(j))
        })
        .unwrap_or(edge)
}

/// What a roof face is, for `comp(f)`: slopes are `top`, gables and shed walls are
/// sides (by their normal), the underside is `bottom`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RoofPart {
    /// A roof plane.
    Slope,
    /// A vertical face: a gable end or a shed roof's wall.
    End,
    /// The closing face underneath, facing down.
    Bottom,
}

/// One planar face of a roof: its ring (local metres, y up), wound counter-clockwise
/// seen from outside, and what it is.
#[derive(Debug, Clone, PartialEq)]
pub struct RoofFace {
    /// The ring.
    pub ring: Vec<Vec3>,
    /// The part.
    pub part: RoofPart,
}

/// A roof's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoofSpec {
    /// The kind.
    pub kind: RoofKind,
    /// Slope in degrees, in (0, 90).
    pub angle: f32,
    /// Overhangs in metres: hip uses `[0]` all round; gable uses `[0]` at the eaves and
    /// `[1]` past the gable ends.
    pub overhang: [f32; 2],
    /// A shed roof's low edge (counted counter-clockwise from the footprint's first corner).
    pub edge: usize,
}

/// The footprint's outer ring, clean and counter-clockwise, keeping its first corner.
pub fn ccw_ring(poly: &Polygon) -> Vec<Vec2> {
    let mut r = poly.clean().into_owned().outer;
    if crate::geom::polygon::ring_signed_area(&r) < 0.0 {
        r[1..].reverse();
    }
    r
}

/// The faces of a roof over a footprint (2D `(x, z)`, its eaves at the footprint's edges,
/// at `y = 0`), or why there is none. Holes are ignored, as for [`roof_pyramid`].
pub fn roof_faces(poly: &Polygon, s: &RoofSpec) -> Result<Vec<RoofFace>, String> {
    if !(s.angle > 0.0 && s.angle < 90.0) {
        return Err(format!("a roof angle must be within 0 to 90 degrees, got {}", s.angle));
    }
    if !s.overhang.iter().all(|o| o.is_finite() && *o >= 0.0) {
        return Err("an overhang must be a finite length ≥ 0".into());
    }
    let ring = ccw_ring(poly);
    if ring.len() < 3 {
        return Err("the footprint has no area".into());
    }
    let tan = (s.angle as f64).to_radians().tan();
    let faces = match s.kind {
        RoofKind::Pyramid => pyramid_faces(poly, s.angle),
        RoofKind::Hip | RoofKind::Gable => skeleton_faces(&ring, s, tan),
        RoofKind::Shed => shed_faces(&ring, s.edge, tan),
    }?;
    // Built counter-clockwise in plan (eave first); turned to face outward, eave first.
    Ok(faces
        .into_iter()
        .map(|mut f| {
            f.ring.reverse();
            f.ring.rotate_right(2);
            f
        })
        .collect())
}

fn pyramid_faces(poly: &Polygon, angle: f32) -> Result<Vec<RoofFace>, String> {
    let p = poly.clean();
    let (c, h) = apex(&p.outer, angle).ok_or("the footprint has no area")?;
    let ring = ccw_ring(poly);
    let top = Vec3::new(c.x, h, c.y);
    let at = |q: Vec2| Vec3::new(q.x, 0.0, q.y);
    let n = ring.len();
    let mut out: Vec<RoofFace> = (0..n)
        .map(|i| RoofFace { ring: vec![at(ring[i]), at(ring[(i + 1) % n]), top], part: RoofPart::Slope })
        .collect();
    out.push(RoofFace { ring: ring.iter().rev().map(|q| at(*q)).collect(), part: RoofPart::Bottom });
    Ok(out)
}

/// Inward unit normals and line offsets (`n · x = c`) of a ring's edges.
fn lines(ring: &[Vec2]) -> Vec<(DVec2, f64)> {
    let n = ring.len();
    (0..n)
        .map(|i| {
            let (a, b) = (ring[i].as_dvec2(), ring[(i + 1) % n].as_dvec2());
            let nrm = (b - a).normalize_or_zero().perp();
            (nrm, nrm.dot(a))
        })
        .collect()
}

/// The point on both lines `n · x = c`, if they cross.
fn meet(a: (DVec2, f64), b: (DVec2, f64)) -> Option<DVec2> {
    let det = a.0.perp_dot(b.0);
    if det.abs() < 1e-12 {
        return None;
    }
    Some(DVec2::new(a.1 * b.0.y - b.1 * a.0.y, a.0.x * b.1 - b.0.x * a.1) / det)
}

/// The ring with every edge moved outward by `o` (mitred corners), if it stays simple.
fn grow(ring: &[Vec2], o: f32) -> Result<Vec<Vec2>, String> {
    if o == 0.0 {
        return Ok(ring.to_vec());
    }
    let ls = lines(ring);
    let n = ring.len();
    let out: Vec<Vec2> = (0..n)
        .map(|i| {
            let (a, b) = (ls[(i + n - 1) % n], ls[i]);
            let off = |l: (DVec2, f64)| (l.0, l.1 - o as f64);
            meet(off(a), off(b)).map_or(ring[i] - (b.0 * o as f64).as_vec2(), |p| p.as_vec2())
        })
        .collect();
    let convex = crate::geom::polygon::convex_ccw(ring, false);
    let turned = (0..n).any(|i| (out[(i + 1) % n] - out[i]).dot(ring[(i + 1) % n] - ring[i]) <= 0.0);
    if !out.iter().all(|p| p.is_finite())
        || turned
        || (!convex
            && (crate::geom::polygon::ring_self_intersects(&out)
                || crate::geom::polygon::ring_signed_area(&out) <= 0.0))
    {
        return Err(format!("an overhang of {o} folds this footprint's eaves over themselves"));
    }
    Ok(out)
}

/// Hip and gable faces from the straight skeleton of the eave ring.
fn skeleton_faces(ring: &[Vec2], s: &RoofSpec, tan: f64) -> Result<Vec<RoofFace>, String> {
    let concave = !crate::geom::polygon::convex_ccw(ring, false);
    if concave && ring.len() > MAX_CONCAVE_POINTS {
        return Err(format!(
            "a hip or gable roof over a concave footprint takes at most {MAX_CONCAVE_POINTS} corners, this one has {}",
            ring.len()
        ));
    }
    let ox = s.overhang[0];
    let eave = grow(ring, ox)?;
    let sk =
        skeleton(&eave).ok_or("this footprint's straight skeleton could not be built (is it self-intersecting?)")?;
    let base = if ox > 0.0 { -(ox as f64) * tan } else { 0.0 };
    let mut pts: Vec<Vec3> =
        sk.nodes.iter().map(|(p, t)| Vec3::new(p.x, (*t as f64 * tan + base) as f32, p.y)).collect();
    let n = ring.len();
    let hip = sk.faces.clone();
    let mut faces: Vec<Vec<u32>> = sk.faces.clone();
    let mut ends = Vec::new();
    let corners: Vec<Vec3> = pts[..n].to_vec();
    if s.kind == RoofKind::Gable {
        gables(ring, &sk, s.overhang, tan, &mut pts, &mut faces, &mut ends);
        let out = assemble(&faces, ends, &pts, n);
        // Where standing a gable up would not close the roof (an apex shared oddly on an
        // irregular footprint), the roof keeps its hips rather than tear.
        if roof_mesh(&out).open_edges() == 0 {
            return Ok(out);
        }
        pts[..n].copy_from_slice(&corners);
        return Ok(assemble(&hip, Vec::new(), &pts, n));
    }
    Ok(assemble(&faces, ends, &pts, n))
}

fn assemble(faces: &[Vec<u32>], ends: Vec<RoofFace>, pts: &[Vec3], n: usize) -> Vec<RoofFace> {
    let mut out: Vec<RoofFace> = faces
        .iter()
        .filter(|f| !f.is_empty())
        .map(|f| RoofFace { ring: f.iter().map(|&k| pts[k as usize]).collect(), part: RoofPart::Slope })
        .collect();
    out.extend(ends);
    out.push(RoofFace { ring: (0..n).rev().map(|k| pts[k]).collect(), part: RoofPart::Bottom });
    out
}

/// Turns the skeleton's end triangles into vertical gables: each chosen triangle's apex
/// slides along the ridge (where its two neighbours' planes meet) to the gable wall, and
/// its corners move to where the wall meets the neighbours' eaves. Triangles are chosen
/// shortest edge first, never two side by side (a square gets two gables, not four).
fn gables(
    ring: &[Vec2],
    sk: &Skeleton,
    overhang: [f32; 2],
    tan: f64,
    pts: &mut Vec<Vec3>,
    faces: &mut [Vec<u32>],
    ends: &mut Vec<RoofFace>,
) {
    let n = ring.len();
    let ls = lines(ring);
    let (ox, oy) = (overhang[0] as f64, overhang[1] as f64);
    let len = |e: usize| ring[e].distance(ring[(e + 1) % n]);
    let mut order: Vec<usize> = (0..n).filter(|&e| sk.faces[e].len() == 3).collect();
    order.sort_by(|a, b| len(*a).total_cmp(&len(*b)).then(a.cmp(b)));
    let mut chosen = vec![false; n];
    // (apex node, corner a, corner b, new apex id)
    let mut moved: Vec<(u32, u32, u32, u32)> = Vec::new();
    let mut corner_to = vec![u32::MAX; n];
    let base = if ox > 0.0 { -ox * tan } else { 0.0 };
    let mut faces_at = vec![0u32; pts.len()];
    for f in &sk.faces {
        for &k in f {
            faces_at[k as usize] += 1;
        }
    }
    for e in order {
        let (p, q) = ((e + n - 1) % n, (e + 1) % n);
        // Only where the apex is the end of a ridge between the two neighbours (or the
        // one apex of a four-sided roof): elsewhere moving it would tear a third face.
        let apex = sk.faces[e][2] as usize;
        if chosen[p] || chosen[q] || !(faces_at[apex] == 3 || (n == 4 && faces_at[apex] == 4)) {
            continue;
        }
        let wall = (ls[e].0, ls[e].1 - oy);
        let eave = |l: (DVec2, f64)| (l.0, l.1 - ox);
        let (Some(a), Some(b)) = (meet(wall, eave(ls[p])), meet(wall, eave(ls[q]))) else { continue };
        let ridge = (ls[p].0 - ls[q].0, ls[p].1 - ls[q].1);
        let Some(top) = meet(wall, ridge) else { continue };
        let h = (ls[p].0.dot(top) - ls[p].1) * tan;
        if !h.is_finite() || h <= base + 1e-6 {
            continue;
        }
        chosen[e] = true;
        let id = pts.len() as u32;
        pts.push(Vec3::new(a.x as f32, base as f32, a.y as f32));
        pts.push(Vec3::new(b.x as f32, base as f32, b.y as f32));
        pts.push(Vec3::new(top.x as f32, h as f32, top.y as f32));
        corner_to[e] = id;
        corner_to[q] = id + 1;
        moved.push((sk.faces[e][2], e as u32, q as u32, id + 2));
        ends.push(RoofFace {
            ring: vec![pts[id as usize], pts[id as usize + 1], pts[id as usize + 2]],
            part: RoofPart::End,
        });
    }
    for (f, face) in faces.iter_mut().enumerate() {
        if chosen[f] {
            face.clear();
            continue;
        }
        let m = face.len();
        let mut out = Vec::with_capacity(m + 2);
        for k in 0..m {
            let (prev, cur, next) = (face[(k + m - 1) % m], face[k], face[(k + 1) % m]);
            if (cur as usize) < n {
                out.push(if corner_to[cur as usize] != u32::MAX { corner_to[cur as usize] } else { cur });
                continue;
            }
            let touching = |x: u32| moved.iter().find(|g| g.0 == cur && (g.1 == x || g.2 == x)).map(|g| g.3);
            match (touching(prev), touching(next)) {
                (None, None) => out.push(cur),
                (a, b) => {
                    out.extend(a);
                    out.extend(b.filter(|b| Some(*b) != a));
                }
            }
        }
        *face = out;
    }
    for (k, t) in corner_to.iter().enumerate() {
        if *t != u32::MAX {
            pts[k] = pts[*t as usize];
        }
    }
}

/// A shed roof: the footprint lifted onto one plane that rises from edge `edge`, walls
/// down from it to the footprint, and the bottom.
fn shed_faces(ring: &[Vec2], edge: usize, tan: f64) -> Result<Vec<RoofFace>, String> {
    let n = ring.len();
    if edge >= n {
        return Err(format!("this footprint has {n} edges (0 to {}), not edge {edge}", n - 1));
    }
    let (nrm, _) = lines(ring)[edge];
    let low = ring.iter().map(|p| nrm.dot(p.as_dvec2())).fold(f64::INFINITY, f64::min);
    let (lo, hi) = Polygon::new(ring.to_vec()).bounds();
    let eps = 1e-5 * (hi - lo).max_element() as f64;
    let h: Vec<f32> = ring
        .iter()
        .map(|p| {
            let d = nrm.dot(p.as_dvec2()) - low;
            if d <= eps {
                0.0
            } else {
                (d * tan) as f32
            }
        })
        .collect();
    let at = |k: usize, y: f32| Vec3::new(ring[k].x, y, ring[k].y);
    let mut out = vec![RoofFace { ring: (0..n).map(|k| at(k, h[k])).collect(), part: RoofPart::Slope }];
    for i in 0..n {
        let j = (i + 1) % n;
        let mut w = vec![at(i, 0.0), at(j, 0.0)];
        if h[j] > 0.0 {
            w.push(at(j, h[j]));
        }
        if h[i] > 0.0 {
            w.push(at(i, h[i]));
        }
        if w.len() >= 3 {
            out.push(RoofFace { ring: w, part: RoofPart::End });
        }
    }
    out.push(RoofFace { ring: (0..n).rev().map(|k| at(k, 0.0)).collect(), part: RoofPart::Bottom });
    Ok(out)
}

/// The outward normal of a face ring (Newell's method), or `None` for a degenerate one.
pub fn face_normal(ring: &[Vec3]) -> Option<Vec3> {
    let mut n = Vec3::ZERO;
    for i in 0..ring.len() {
        let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
        n += Vec3::new((a.y - b.y) * (a.z + b.z), (a.z - b.z) * (a.x + b.x), (a.x - b.x) * (a.y + b.y));
    }
    n.try_normalize()
}

/// Triangles of a planar ring counter-clockwise about `n`, keeping every point (a point
/// on a straight stretch of the boundary is a corner of the face beside it, so dropping
/// it would open a crack). Ear clipping for small faces; earcut for large ones.
fn face_triangles(ring: &[Vec3], n: Vec3) -> Vec<[u32; 3]> {
    let u = (ring[1] - ring[0]).reject_from(n).normalize_or(n.any_orthonormal_vector());
    let v = n.cross(u);
    let p2: Vec<Vec2> = ring.iter().map(|p| Vec2::new(p.dot(u), p.dot(v))).collect();
    if p2.len() <= 64 {
        if let Some(t) = ear_clip(&p2) {
            return t;
        }
    }
    let mut idx = Vec::new();
    Polygon::new(p2).triangulate_clean_into(&mut idx);
    idx.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect()
}

fn ear_clip(p: &[Vec2]) -> Option<Vec<[u32; 3]>> {
    let scale = p.iter().fold(0.0f32, |m, q| m.max(q.abs().max_element())).max(1e-6);
    let eps = 1e-7 * scale * scale;
    let mut idx: Vec<usize> = (0..p.len()).collect();
    let mut out = Vec::with_capacity(p.len().saturating_sub(2));
    let cross = |a: Vec2, b: Vec2, c: Vec2| (b - a).perp_dot(c - a);
    while idx.len() > 3 {
        let m = idx.len();
        let ear = (0..m).find(|&k| {
            let (a, b, c) = (p[idx[(k + m - 1) % m]], p[idx[k]], p[idx[(k + 1) % m]]);
            if cross(a, b, c) <= eps {
                return false;
            }
            idx.iter().all(|&j| {
                let q = p[j];
                q == a || q == b || q == c || cross(a, b, q) < -eps || cross(b, c, q) < -eps || cross(c, a, q) < -eps
            })
        })?;
        out.push([idx[(ear + m - 1) % m] as u32, idx[ear] as u32, idx[(ear + 1) % m] as u32]);
        idx.remove(ear);
    }
    let (a, b, c) = (p[idx[0]], p[idx[1]], p[idx[2]]);
    if cross(a, b, c) <= eps {
        return None;
    }
    out.push([idx[0] as u32, idx[1] as u32, idx[2] as u32]);
    Some(out)
}

/// The mesh of a roof's faces: each face flat-shaded with its own vertices; UVs in metres
/// in the face's plane, `u` along its first edge (the eave, for a slope), `v` across it.
pub fn roof_mesh(faces: &[RoofFace]) -> Mesh {
    let mut m = Mesh::new();
    for f in faces {
        if f.ring.len() < 3 {
            continue;
        }
        let Some(n) = face_normal(&f.ring) else { continue };
        let u = (f.ring[1] - f.ring[0]).reject_from(n).normalize_or(n.any_orthonormal_vector());
        let v = n.cross(u);
        let base = m.positions.len() as u32;
        for p in &f.ring {
            let d = *p - f.ring[0];
            m.push_vertex(*p, n, Vec2::new(d.dot(u), d.dot(v)));
        }
        for t in face_triangles(&f.ring, n) {
            m.push_triangle(base + t[0], base + t[1], base + t[2]);
        }
    }
    m
}

/// The highest point of a roof's faces (0 for none).
pub fn faces_height(faces: &[RoofFace]) -> f32 {
    faces.iter().flat_map(|f| f.ring.iter()).map(|p| p.y).fold(0.0, f32::max)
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
    fn pyramid_over_a_concave_footprint_stands_over_its_kernel() {
        // The L of a 10 × 9 lot: every edge is seen from the 4 × 4 square at its corner, so
        // the apex stands over (2, 2), 2 from the nearest edge line (the centroid, (4, 3.5),
        // lies on the line of an inner edge, which made an empty roof).
        let l = Polygon::new(
            [(0.0, 0.0), (10.0, 0.0), (10.0, 4.0), (4.0, 4.0), (4.0, 9.0), (0.0, 9.0)]
                .map(|(x, z)| Vec2::new(x, z))
                .to_vec(),
        );
        let h = pyramid_height(&l, 45.0);
        assert!(close(h, 2.0, 1e-5), "{h}");
        let m = roof_pyramid(&l, 45.0);
        assert!(close(assert_solid(&m), 60.0 * h / 3.0, 1e-5));
        let top = m.positions.iter().copied().max_by(|a, b| a.y.total_cmp(&b.y)).unwrap();
        assert!((top - Vec3::new(2.0, 2.0, 2.0)).length() < 1e-4, "{top}");
        // A U sees no point from every edge: no pyramid (the interpreter says so).
        let u = Polygon::new(
            [(0.0, 0.0), (9.0, 0.0), (9.0, 7.0), (6.0, 7.0), (6.0, 3.0), (3.0, 3.0), (3.0, 7.0), (0.0, 7.0)]
                .map(|(x, z)| Vec2::new(x, z))
                .to_vec(),
        );
        assert_eq!(pyramid_height(&u, 45.0), 0.0);
        assert!(roof_pyramid(&u, 45.0).is_empty());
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

    fn spec(kind: RoofKind, angle: f32, overhang: [f32; 2], edge: usize) -> RoofSpec {
        RoofSpec { kind, angle, overhang, edge }
    }

    fn solid_of(p: &Polygon, s: RoofSpec) -> (Mesh, Vec<RoofFace>) {
        let faces = roof_faces(p, &s).unwrap();
        let m = roof_mesh(&faces);
        assert_valid(&m);
        assert_watertight(&m);
        (m, faces)
    }

    fn l_shape() -> Polygon {
        Polygon::new(
            [(0.0, 0.0), (6.0, 0.0), (6.0, 2.0), (2.0, 2.0), (2.0, 6.0), (0.0, 6.0)]
                .map(|(x, z)| Vec2::new(x, z))
                .to_vec(),
        )
    }

    #[test]
    fn hip_over_a_rectangle_is_a_ridge_roof() {
        let (m, faces) = solid_of(&Polygon::rect(6.0, 2.0), spec(RoofKind::Hip, 45.0, [0.0; 2], 0));
        // Two trapezoids and two triangles under a ridge 1 m up, plus the bottom.
        assert_eq!(faces.len(), 5);
        assert!(close(faces_height(&faces), 1.0, 1e-5));
        // Volume: the 6 × 2 × 1 prism of the ridge section minus its two end pyramids' cut.
        let want = 2.0 * 1.0 / 2.0 * 4.0 + 2.0 * 2.0 * 1.0 / 3.0;
        assert!(close(m.volume(), want, 1e-4), "{}", m.volume());
        for f in faces.iter().filter(|f| f.part == RoofPart::Slope) {
            let n = face_normal(&f.ring).unwrap();
            assert!(close(n.y, std::f32::consts::FRAC_1_SQRT_2, 1e-4), "{n}");
        }
    }

    #[test]
    fn hip_over_a_square_is_the_pyramid() {
        let sq = Polygon::rect(4.0, 4.0);
        let (m, _) = solid_of(&sq, spec(RoofKind::Hip, 45.0, [0.0; 2], 0));
        assert!(close(m.volume(), assert_solid(&roof_pyramid(&sq, 45.0)), 1e-4));
    }

    #[test]
    fn hip_over_concave_footprints_is_closed_and_rises_evenly() {
        for p in [
            l_shape(),
            Polygon::new(
                [(0.0, 0.0), (6.0, 0.0), (6.0, 5.0), (4.0, 5.0), (4.0, 2.0), (2.0, 2.0), (2.0, 5.0), (0.0, 5.0)]
                    .map(|(x, z)| Vec2::new(x, z))
                    .to_vec(),
            ),
        ] {
            let (m, faces) = solid_of(&p, spec(RoofKind::Hip, 30.0, [0.0; 2], 0));
            assert!(m.volume() > 0.0);
            assert!(close(faces_height(&faces), 30f32.to_radians().tan(), 1e-4));
            for f in faces.iter().filter(|f| f.part == RoofPart::Slope) {
                assert!(face_normal(&f.ring).unwrap().y > 0.8);
            }
        }
    }

    #[test]
    fn overhang_lowers_the_eaves_outside_the_footprint() {
        let (m, faces) = solid_of(&l_shape(), spec(RoofKind::Hip, 45.0, [0.5, 0.0], 0));
        let (lo, hi) = m.bounds().unwrap();
        assert!(close(lo.y, -0.5, 1e-4) && close(lo.x, -0.5, 1e-4) && close(hi.x, 6.5, 1e-4), "{lo} {hi}");
        // The ridge is where it was without the overhang.
        assert!(close(faces_height(&faces), 1.0, 1e-4));
    }

    #[test]
    fn gable_over_rectangle_square_and_l() {
        let (m, faces) = solid_of(&Polygon::rect(6.0, 2.0), spec(RoofKind::Gable, 45.0, [0.0; 2], 0));
        let ends: Vec<_> = faces.iter().filter(|f| f.part == RoofPart::End).collect();
        assert_eq!(ends.len(), 2);
        for e in &ends {
            assert!(face_normal(&e.ring).unwrap().x.abs() > 0.999, "gables face ±x");
        }
        assert!(close(m.volume(), 6.0 * 1.0, 1e-4), "a prism of triangles 2 wide, 1 high: {}", m.volume());
        let (_, faces) = solid_of(&Polygon::rect(4.0, 4.0), spec(RoofKind::Gable, 45.0, [0.0; 2], 0));
        assert_eq!(faces.iter().filter(|f| f.part == RoofPart::End).count(), 2);
        let (_, faces) = solid_of(&l_shape(), spec(RoofKind::Gable, 45.0, [0.0; 2], 0));
        assert_eq!(faces.iter().filter(|f| f.part == RoofPart::End).count(), 2);
        // Overhangs: eaves out 0.3 and down, gables out 0.5.
        let (m, _) = solid_of(&Polygon::rect(6.0, 2.0), spec(RoofKind::Gable, 45.0, [0.3, 0.5], 0));
        let (lo, hi) = m.bounds().unwrap();
        assert!(
            close(lo.x, -0.5, 1e-4) && close(hi.x, 6.5, 1e-4) && close(lo.z, -0.3, 1e-4) && close(lo.y, -0.3, 1e-4)
        );
    }

    #[test]
    fn shed_rises_from_its_edge() {
        let (m, faces) = solid_of(&Polygon::rect(4.0, 2.0), spec(RoofKind::Shed, 45.0, [0.0; 2], 0));
        assert!(close(faces_height(&faces), 2.0, 1e-5));
        assert!(close(m.volume(), 4.0 * 2.0 * 2.0 / 2.0, 1e-4));
        let (_, faces) = solid_of(&l_shape(), spec(RoofKind::Shed, 30.0, [0.0; 2], 1));
        assert!(close(faces_height(&faces), 6.0 * 30f32.to_radians().tan(), 1e-4));
        assert!(roof_faces(&l_shape(), &spec(RoofKind::Shed, 30.0, [0.0; 2], 6)).is_err());
    }

    #[test]
    fn bad_roofs_are_errors_not_panics() {
        let sq = Polygon::rect(2.0, 2.0);
        for a in [0.0, 90.0, -1.0, f32::NAN] {
            assert!(roof_faces(&sq, &spec(RoofKind::Hip, a, [0.0; 2], 0)).is_err());
        }
        assert!(roof_faces(&sq, &spec(RoofKind::Hip, 30.0, [-1.0, 0.0], 0)).is_err());
        assert!(roof_faces(&Polygon::default(), &spec(RoofKind::Gable, 30.0, [0.0; 2], 0)).is_err());
        // A bow tie is not a footprint.
        let bow = Polygon::new([(0.0, 0.0), (2.0, 2.0), (2.0, 0.0), (0.0, 2.0)].map(|(x, z)| Vec2::new(x, z)).to_vec());
        let _ = roof_faces(&bow, &spec(RoofKind::Hip, 30.0, [0.0; 2], 0));
        // A huge overhang on a concave footprint folds its eaves.
        let u = Polygon::new(
            [(0.0, 0.0), (6.0, 0.0), (6.0, 5.0), (4.0, 5.0), (4.0, 2.0), (2.0, 2.0), (2.0, 5.0), (0.0, 5.0)]
                .map(|(x, z)| Vec2::new(x, z))
                .to_vec(),
        );
        assert!(roof_faces(&u, &spec(RoofKind::Hip, 30.0, [1.5, 0.0], 0)).is_err());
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
