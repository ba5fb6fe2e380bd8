//! Footprint operations that cut a polygon by its edges: [`setback`] (CGA's `setback`: a
//! strip of depth d along each chosen edge, and the remainder inside them) and
//! [`inner_rect`] (CGA's `innerRectangle(scope)`: the largest axis-aligned rectangle
//! inside the polygon). Plain 2D geometry in the polygon's own coordinates; the
//! interpreter (`eval::ops::footprint`) picks the edges and fits the scopes.
//!
//! Conventions are those of [`crate::geom::polygon`]: a clean polygon has a
//! counter-clockwise outer ring and clockwise holes, so the material lies to the left of
//! every edge (its inward normal is the edge direction's `perp`).

use glam::Vec2;
use i_overlay::core::overlay_rule::OverlayRule;

use super::polygon::{clean_ring, convex_ccw, half_plane_clip, overlay, ring_bounds};
use super::Polygon;

/// One edge of a clean polygon: outer ring first, then each hole, each in ring order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// Where it starts.
    pub a: Vec2,
    /// Where it ends.
    pub b: Vec2,
}

impl Edge {
    /// The unit direction `a → b`.
    pub fn dir(&self) -> Vec2 {
        (self.b - self.a).normalize_or_zero()
    }

    /// The unit normal pointing into the material (left of the direction).
    pub fn inward(&self) -> Vec2 {
        self.dir().perp()
    }
}

/// Which side of its scope an edge faces, by its outward normal's nearest scope axis in
/// the polygon's plane: `(+second, −second, −first, +first)` are `Far, Near, Left,
/// Right` — for a footprint in (x, z): front (+z), back (−z), left (−x), right (+x), as
/// `comp(f)` names the faces of a mass; for a face in (x, y): top, bottom, left, right.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Facing {
    /// Outward normal nearest +second axis (+z: `front`; on a face, +y: `top`).
    Far,
    /// Nearest −second axis (−z: `back`; on a face, −y: `bottom`).
    Near,
    /// Nearest −x.
    Left,
    /// Nearest +x.
    Right,
}

/// The facing of an edge (ties between axes go to the second axis, as in `comp(f)`).
pub fn facing(e: &Edge) -> Facing {
    let n = -e.inward();
    if n.y.abs() >= n.x.abs() {
        if n.y >= 0.0 {
            Facing::Far
        } else {
            Facing::Near
        }
    } else if n.x >= 0.0 {
        Facing::Right
    } else {
        Facing::Left
    }
}

/// The edges of `p` once cleaned ([`Polygon::normalized`]): outer ring, then holes.
/// [`setback`] numbers edges the same way.
pub fn edges(p: &Polygon) -> Vec<Edge> {
    let p = p.normalized();
    ring_edges(&p).map(|(_, e)| e).collect()
}

fn ring_edges(p: &Polygon) -> impl Iterator<Item = (usize, Edge)> + '_ {
    std::iter::once(&p.outer).chain(&p.holes).enumerate().flat_map(|(ri, r)| {
        let n = r.len();
        (0..n).map(move |i| (ri, Edge { a: r[i], b: r[(i + 1) % n] }))
    })
}

/// What [`setback`] makes: for every edge (numbered as [`edges`]) its strip's pieces
/// (none for an edge not set back), and the remainder's pieces.
#[derive(Debug, Clone, Default)]
pub struct Setback {
    /// The strips, one list of pieces per edge.
    pub strips: Vec<Vec<Polygon>>,
    /// What is left inside the strips (empty when the strips take everything).
    pub remainder: Vec<Polygon>,
}

/// How far (in setback depths) the corner of a strip may run along a neighbouring edge
/// that is not set back before the strip is cut square instead (about 166°).
const MITER_LIMIT: f32 = 4.0;

/// Sets back the edges of `p` with `chosen[i]` by `d` (≥ 0): the remainder is `p` with
/// each chosen edge moved inward by `d` and every other edge kept on its line (a mitred
/// offset of the chosen edges only); each chosen edge's strip is the band between the
/// edge and its moved line, ending where the band meets the neighbour's band (on the
/// corner's bisector) or the neighbour's line (a neighbour not set back). Strips are
/// clipped to `p`, keep only the pieces that touch their edge, and never overlap: where
/// two strips of a deep setback would, the edge earlier in the numbering keeps the
/// overlap. Strips and remainder tile `p` exactly.
pub fn setback(p: &Polygon, chosen: &[bool], d: f32) -> Setback {
    let p = p.normalized();
    let n_edges = ring_edges(&p).count();
    let mut out = Setback { strips: vec![Vec::new(); n_edges], remainder: Vec::new() };
    if p.outer.is_empty() {
        return out;
    }
    let (lo, hi) = p.bounds();
    let ext = (hi - lo).max_element();
    // Deeper than the polygon is wide takes the same pieces; keeps the corners finite.
    let d = if d.is_finite() { d.clamp(0.0, 2.0 * ext) } else { 0.0 };
    let eps = 1e-5 * ext.max(f32::MIN_POSITIVE);
    let area_eps = eps * ext;
    let pick = |i: usize| chosen.get(i).copied().unwrap_or(false);
    if p.holes.is_empty() && convex_ccw(&p.outer, false) {
        let picked: Vec<usize> = (0..n_edges).filter(|i| pick(*i)).collect();
        return convex_setback(&p, &picked, d, eps, area_eps);
    }
    let mut taken: Vec<Polygon> = Vec::new();
    if d > 0.0 {
        let mut base = 0;
        for ring in std::iter::once(&p.outer).chain(&p.holes) {
            let m = ring.len();
            for i in 0..m {
                if !pick(base + i) {
                    continue;
                }
                let prev = (base + (i + m - 1) % m, ring[(i + m - 1) % m], ring[i]);
                let this = (ring[i], ring[(i + 1) % m]);
                let next = (base + (i + 1) % m, ring[(i + 1) % m], ring[(i + 2) % m]);
                let quad = strip_quad(this, (prev.1, prev.2, pick(prev.0)), (next.1, next.2, pick(next.0)), d);
                let pieces = strip_pieces(&p, quad, this, &taken, eps, area_eps);
                taken.extend(pieces.iter().cloned());
                out.strips[base + i] = pieces;
            }
            base += m;
        }
    }
    out.remainder = if taken.is_empty() {
        vec![p.clone()]
    } else {
        let clip: Vec<&Polygon> = taken.iter().collect();
        overlay(&[&p], &clip, OverlayRule::Difference).into_iter().filter(|q| q.area() > area_eps).collect()
    };
    out
}

/// [`setback`] on a convex polygon: each strip is the part of the band next to its edge
/// that is nearer that edge's line than any other chosen edge's (the straight skeleton's
/// split, so corners part on the bisector), and the remainder is the intersection of the
/// moved edges' half-planes; all by half-plane clipping.
fn convex_setback(p: &Polygon, picked: &[usize], d: f32, eps: f32, area_eps: f32) -> Setback {
    let ring = &p.outer;
    let m = ring.len();
    let line = |i: usize| (ring[i], (ring[(i + 1) % m] - ring[i]).normalize_or_zero().perp());
    let mut out = Setback { strips: vec![Vec::new(); m], remainder: Vec::new() };
    let mut tmp = Vec::with_capacity(m + 4);
    let keep = |mut r: Vec<Vec2>| (clean_ring(&mut r, eps, area_eps)).then(|| Polygon::new(r));
    if d > 0.0 {
        for &i in picked {
            let (a, n) = line(i);
            let mut cur = ring.clone();
            half_plane_clip(&cur, &mut tmp, |q| d - (q - a).dot(n));
            std::mem::swap(&mut cur, &mut tmp);
            // The neighbours first: they cut the band down to a few corners at once.
            let order = picked.iter().filter(|&&j| j != i);
            let (near, far): (Vec<usize>, Vec<usize>) = order.partition(|&&j| j == (i + 1) % m || (j + 1) % m == i);
            for j in near.into_iter().chain(far) {
                let (b, nb) = line(j);
                half_plane_clip(&cur, &mut tmp, |q| (q - b).dot(nb) - (q - a).dot(n));
                std::mem::swap(&mut cur, &mut tmp);
                if cur.len() < 3 {
                    break;
                }
            }
            out.strips[i].extend(keep(cur));
        }
    }
    let mut cur = ring.clone();
    for &i in picked {
        let (a, n) = line(i);
        half_plane_clip(&cur, &mut tmp, |q| (q - a).dot(n) - d);
        std::mem::swap(&mut cur, &mut tmp);
    }
    out.remainder.extend(keep(cur));
    out
}

/// The band of edge `this` at depth `d`, as a ring `[a, b, end, start]` that may cross
/// itself when the edge is shorter than its corners (the booleans' positive fill rule
/// then keeps the part next to the edge).
fn strip_quad(this: (Vec2, Vec2), prev: (Vec2, Vec2, bool), next: (Vec2, Vec2, bool), d: f32) -> Polygon {
    let (a, b) = this;
    let n = (b - a).normalize_or_zero().perp();
    let corner = |v: Vec2, other: (Vec2, Vec2, bool), other_first: bool, cap: Vec2| {
        let on = (other.1 - other.0).normalize_or_zero().perp();
        let od = if other.2 { d } else { 0.0 };
        let (n1, o1, n2, o2) = if other_first { (on, od, n, d) } else { (n, d, on, od) };
        match meet(n1, o1, n2, o2) {
            Some(q) if other.2 || q.length() <= MITER_LIMIT * d => v + q,
            _ => cap,
        }
    };
    let start = corner(a, prev, true, a + n * d);
    let end = corner(b, next, false, b + n * d);
    Polygon { outer: vec![a, b, end, start], holes: Vec::new() }
}

/// The point `q` (relative to a vertex on both lines) with `n1·q = o1` and `n2·q = o2`:
/// where two edge lines through the vertex meet once moved inward by `o1` and `o2`.
/// `None` when the lines are (nearly) parallel.
fn meet(n1: Vec2, o1: f32, n2: Vec2, o2: f32) -> Option<Vec2> {
    let det = n1.perp_dot(n2);
    if det.abs() < 1e-3 {
        return None;
    }
    Some(Vec2::new((o1 * n2.y - o2 * n1.y) / det, (n1.x * o2 - n2.x * o1) / det))
}

/// The band clipped to the polygon: the pieces that touch the edge, minus what earlier
/// strips took.
fn strip_pieces(
    p: &Polygon,
    quad: Polygon,
    (a, b): (Vec2, Vec2),
    taken: &[Polygon],
    eps: f32,
    area_eps: f32,
) -> Vec<Polygon> {
    let touches = |q: &Polygon| q.outer.iter().any(|v| dist_to_segment(*v, a, b) <= eps * 10.0);
    let (qlo, qhi) = ring_bounds(&quad.outer);
    // The boolean sees only the part of the polygon around the band (a box clip is
    // linear), so a footprint of n edges costs n small booleans, not n large ones.
    let margin = Vec2::splat(0.01 * (qhi - qlo).max_element() + eps);
    let local = clip_to_box(p, qlo - margin, qhi + margin);
    // And to the band's own oriented box: a slanted edge's axis box can hold most of a
    // spiky footprint (a 4096-corner star took 20 s of booleans over the whole star).
    let local = clip_to_band(&local, &quad, (a, b), margin.x);
    let mut pieces: Vec<Polygon> =
        overlay(&[&local], &[&quad], OverlayRule::Intersect).into_iter().filter(touches).collect();
    let before: Vec<&Polygon> = taken
        .iter()
        .filter(|t| {
            let (tlo, thi) = t.bounds();
            tlo.x < qhi.x && qlo.x < thi.x && tlo.y < qhi.y && qlo.y < thi.y
        })
        .collect();
    if !before.is_empty() {
        let subj: Vec<&Polygon> = pieces.iter().collect();
        pieces = overlay(&subj, &before, OverlayRule::Difference);
    }
    pieces.retain(|q| q.area() > area_eps);
    pieces
}

/// The polygon's rings clipped to a box (Sutherland–Hodgman, ring by ring): a concave
/// ring may come out with zero-width bridges along the box, which the booleans' fill rule
/// ignores.
fn clip_to_box(p: &Polygon, lo: Vec2, hi: Vec2) -> Polygon {
    let mut out = Polygon::default();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for (k, ring) in std::iter::once(&p.outer).chain(&p.holes).enumerate() {
        half_plane_clip(ring, &mut a, |q| q.x - lo.x);
        half_plane_clip(&a, &mut b, |q| hi.x - q.x);
        half_plane_clip(&b, &mut a, |q| q.y - lo.y);
        half_plane_clip(&a, &mut b, |q| hi.y - q.y);
        if b.len() >= 3 {
            if k == 0 {
                out.outer = b.clone();
            } else {
                out.holes.push(b.clone());
            }
        }
    }
    out
}

/// The polygon's rings clipped to the quad's box oriented along the edge `a → b` (its
/// extent along the edge and across it, grown by `margin`), as [`clip_to_box`] does.
fn clip_to_band(p: &Polygon, quad: &Polygon, (a, b): (Vec2, Vec2), margin: f32) -> Polygon {
    let u = (b - a).normalize_or_zero();
    if u == Vec2::ZERO {
        return p.clone();
    }
    let n = u.perp();
    let along = |q: Vec2| (q - a).dot(u);
    let across = |q: Vec2| (q - a).dot(n);
    let range = |f: &dyn Fn(Vec2) -> f32| {
        quad.outer.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &q| (lo.min(f(q)), hi.max(f(q))))
    };
    let ((u0, u1), (n0, n1)) = (range(&along), range(&across));
    let (u0, u1, n0, n1) = (u0 - margin, u1 + margin, n0 - margin, n1 + margin);
    let mut out = Polygon::default();
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for (k, ring) in std::iter::once(&p.outer).chain(&p.holes).enumerate() {
        half_plane_clip(ring, &mut x, |q| along(q) - u0);
        half_plane_clip(&x, &mut y, |q| u1 - along(q));
        half_plane_clip(&y, &mut x, |q| across(q) - n0);
        half_plane_clip(&x, &mut y, |q| n1 - across(q));
        if y.len() >= 3 {
            if k == 0 {
                out.outer = y.clone();
            } else {
                out.holes.push(y.clone());
            }
        }
    }
    out
}

fn dist_to_segment(v: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 { ((v - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    v.distance(a + ab * t)
}

/// At most this many strips are cut along x for [`inner_rect`] when the polygon's own
/// corners give more (then the strips are even, not at the corners).
const MAX_CORNER_STRIPS: usize = 256;
/// Even strips added to the corners' for a polygon with slanted edges.
const EXTRA_STRIPS: usize = 128;
/// At most this many bands across z; beyond, even bands (each kept only if wholly inside).
const MAX_BANDS: usize = 1024;

/// The largest rectangle with sides parallel to the axes that lies inside `p` (holes
/// kept out), as `(min, max)`; `None` when `p` has no area.
///
/// The polygon is cut into strips along x — at every corner's x, plus 128 even strips
/// when an edge is slanted — and in each strip the z intervals that hold no boundary and
/// are inside are found exactly; the best rectangle over whole strips and those
/// intervals' ends is then the largest rectangle in a histogram (stack method). For a
/// rectilinear polygon (every edge parallel to an axis) with at most 256 distinct corner
/// x's this is the exact answer; otherwise the rectangle is still wholly inside and its
/// x sides fall on the strip boundaries, so it is within about a strip's width (1/128 of
/// the polygon's extent) of the best. Work is bounded: at most 384 strips × 1024 bands.
pub fn inner_rect(p: &Polygon) -> Option<(Vec2, Vec2)> {
    let p = p.normalized();
    if p.is_empty() {
        return None;
    }
    let (lo, hi) = p.bounds();
    let all_edges: Vec<Edge> = ring_edges(&p).map(|(_, e)| e).collect();
    let xs = strip_xs(&p, &all_edges, lo, hi);
    let safe: Vec<Vec<(f32, f32)>> = xs.windows(2).map(|w| safe_intervals(&all_edges, w[0], w[1])).collect();
    let mut zs: Vec<f32> = safe.iter().flatten().flat_map(|&(a, b)| [a, b]).collect();
    zs.sort_by(f32::total_cmp);
    zs.dedup();
    if zs.len() > MAX_BANDS + 1 {
        zs = (0..=MAX_BANDS).map(|k| lo.y + (hi.y - lo.y) * k as f32 / MAX_BANDS as f32).collect();
    }
    if zs.len() < 2 {
        return None;
    }
    let best = largest_in_grid(&xs, &zs, &safe)?;
    (best.1.x > best.0.x && best.1.y > best.0.y).then_some(best)
}

/// The strip boundaries along x: the corners' x (or even steps when there are too
/// many), plus even steps when an edge is slanted.
fn strip_xs(p: &Polygon, edges: &[Edge], lo: Vec2, hi: Vec2) -> Vec<f32> {
    let even = |n: usize| (0..=n).map(move |k| lo.x + (hi.x - lo.x) * k as f32 / n as f32);
    let mut xs: Vec<f32> = std::iter::once(&p.outer).chain(&p.holes).flatten().map(|v| v.x).collect();
    xs.sort_by(f32::total_cmp);
    xs.dedup();
    if xs.len() > MAX_CORNER_STRIPS + 1 {
        xs = even(MAX_CORNER_STRIPS).collect();
    }
    let eps = 1e-6 * (hi - lo).max_element();
    let slanted = edges.iter().any(|e| (e.a.x - e.b.x).abs() > eps && (e.a.y - e.b.y).abs() > eps);
    if slanted {
        xs.extend(even(EXTRA_STRIPS));
        xs.sort_by(f32::total_cmp);
        xs.dedup_by(|a, b| (*a - *b).abs() <= eps);
    }
    xs
}

/// The z intervals over which the whole strip `x0..x1` is inside: the inside intervals
/// at the strip's middle (even–odd crossings) minus the z span of every piece of
/// boundary within the strip.
fn safe_intervals(edges: &[Edge], x0: f32, x1: f32) -> Vec<(f32, f32)> {
    let xm = 0.5 * (x0 + x1);
    let z_at = |e: &Edge, x: f32| {
        let t = ((x - e.a.x) / (e.b.x - e.a.x)).clamp(0.0, 1.0);
        e.a.y + (e.b.y - e.a.y) * t
    };
    let mut cross: Vec<f32> = edges.iter().filter(|e| (e.a.x > xm) != (e.b.x > xm)).map(|e| z_at(e, xm)).collect();
    cross.sort_by(f32::total_cmp);
    let mut blocks: Vec<(f32, f32)> = edges
        .iter()
        .filter(|e| e.a.x.max(e.b.x) > x0 && e.a.x.min(e.b.x) < x1)
        .map(|e| {
            if e.a.x == e.b.x {
                return (e.a.y.min(e.b.y), e.a.y.max(e.b.y));
            }
            let (za, zb) = (z_at(e, x0.max(e.a.x.min(e.b.x))), z_at(e, x1.min(e.a.x.max(e.b.x))));
            (za.min(zb), za.max(zb))
        })
        .collect();
    blocks.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = Vec::new();
    for pair in cross.chunks_exact(2) {
        let (mut z, top) = (pair[0], pair[1]);
        for &(b0, b1) in &blocks {
            if b1 <= z {
                continue;
            }
            if b0 >= top {
                break;
            }
            if b0 > z {
                out.push((z, b0));
            }
            z = z.max(b1);
        }
        if top > z {
            out.push((z, top));
        }
    }
    out
}

/// The largest rectangle over whole strips `xs[i]..xs[j]` and bands `zs[k]..zs[l]` whose
/// every cell lies in a safe interval of its strip.
fn largest_in_grid(xs: &[f32], zs: &[f32], safe: &[Vec<(f32, f32)>]) -> Option<(Vec2, Vec2)> {
    let bands = zs.len() - 1;
    // start[k]: the first strip of the run of inside cells ending at the current strip.
    let mut start: Vec<Option<usize>> = vec![None; bands];
    let mut best: Option<(f32, Vec2, Vec2)> = None;
    let mut stack: Vec<(usize, usize)> = Vec::with_capacity(bands);
    for (i, intervals) in safe.iter().enumerate() {
        let mut iv = intervals.iter().peekable();
        for k in 0..bands {
            let (z0, z1) = (zs[k], zs[k + 1]);
            while iv.peek().is_some_and(|&&(_, b)| b < z1) {
                iv.next();
            }
            let inside = iv.peek().is_some_and(|&&(a, b)| a <= z0 && b >= z1);
            start[k] = if inside { start[k].or(Some(i)) } else { None };
        }
        let right = xs[i + 1];
        stack.clear();
        for k in 0..=bands {
            let here = if k < bands { start[k] } else { None };
            let mut left = k;
            // Pop every bar at least as tall as this one (taller = earlier start).
            while let Some(&(l, s)) = stack.last() {
                if here.is_some_and(|h| s > h) {
                    break;
                }
                stack.pop();
                let (min, max) = (Vec2::new(xs[s], zs[l]), Vec2::new(right, zs[k]));
                let area = (max.x - min.x) * (max.y - min.y);
                if best.is_none_or(|b| area > b.0) {
                    best = Some((area, min, max));
                }
                left = l;
            }
            if let Some(h) = here {
                stack.push((left, h));
            }
        }
    }
    best.map(|b| (b.1, b.2))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f32, y: f32) -> Vec2 {
        Vec2::new(x, y)
    }

    fn l_shape() -> Polygon {
        Polygon::new(vec![v(0.0, 0.0), v(4.0, 0.0), v(4.0, 2.0), v(2.0, 2.0), v(2.0, 4.0), v(0.0, 4.0)])
    }

    fn total(ps: &[Polygon]) -> f32 {
        ps.iter().map(Polygon::area).sum()
    }

    #[test]
    fn rect_front_strip() {
        let p = Polygon::rect(10.0, 6.0);
        let es = edges(&p);
        let chosen: Vec<bool> = es.iter().map(|e| facing(e) == Facing::Far).collect();
        assert_eq!(chosen.iter().filter(|c| **c).count(), 1);
        let s = setback(&p, &chosen, 2.0);
        let strip: Vec<&Polygon> = s.strips.iter().flatten().collect();
        assert_eq!(strip.len(), 1);
        assert!((strip[0].area() - 20.0).abs() < 1e-3);
        assert!((total(&s.remainder) - 40.0).abs() < 1e-3);
        let (lo, hi) = s.remainder[0].bounds();
        assert!(lo.abs_diff_eq(v(0.0, 0.0), 1e-4) && hi.abs_diff_eq(v(10.0, 4.0), 1e-4), "{lo} {hi}");
    }

    #[test]
    fn all_edges_is_the_inset() {
        let p = l_shape();
        let s = setback(&p, &[true; 6], 0.5);
        let inset = p.offset(0.5);
        assert!((total(&s.remainder) - total(&inset)).abs() < 1e-3, "{} {}", total(&s.remainder), total(&inset));
        assert!((total(&s.remainder) + s.strips.iter().map(|x| total(x)).sum::<f32>() - 12.0).abs() < 1e-3);
    }

    #[test]
    fn too_deep_leaves_no_remainder() {
        let p = Polygon::rect(4.0, 4.0);
        let s = setback(&p, &[true; 4], 3.0);
        assert!(s.remainder.is_empty());
        assert!((s.strips.iter().map(|x| total(x)).sum::<f32>() - 16.0).abs() < 1e-3);
    }

    #[test]
    fn inner_rect_of_shapes() {
        let (lo, hi) = inner_rect(&Polygon::rect(5.0, 3.0)).unwrap();
        assert!(lo.abs_diff_eq(v(0.0, 0.0), 1e-6) && hi.abs_diff_eq(v(5.0, 3.0), 1e-6));
        let (lo, hi) = inner_rect(&l_shape()).unwrap();
        assert!(((hi - lo).x * (hi - lo).y - 8.0).abs() < 1e-5, "{lo} {hi}");
        let tri = Polygon::new(vec![v(0.0, 0.0), v(10.0, 0.0), v(0.0, 10.0)]);
        let (lo, hi) = inner_rect(&tri).unwrap();
        let a = (hi - lo).x * (hi - lo).y;
        assert!((24.5..=25.0 + 1e-3).contains(&a), "{a}");
        assert!(inner_rect(&Polygon::default()).is_none());
    }
}
