//! Planar polygons with holes (the footprints of shapes) and the 2D operations on them:
//! construction (`rect`, `regular`), measures, clean-up, triangulation, the cuts behind
//! `split` (axis slabs with [`Polygon::clip_range`], angular wedges with
//! [`Polygon::clip_wedge`]), mitred insets ([`Polygon::offset`], [`Polygon::border`]) and
//! booleans ([`Polygon::subtract`], [`Polygon::union`], [`Polygon::intersect`], done by
//! `i_overlay`). This module makes no meshes: [`crate::geom::prism`] and
//! [`crate::geom::roof`] turn polygons into triangles.
//!
//! Conventions:
//! - Coordinates are the scope-local `(x, z)` of a footprint (or `(x, y)` of a face).
//!   Every "counter-clockwise" below means positive shoelace area in those 2D
//!   coordinates. Seen from above (+Y) such a footprint ring runs clockwise, which is why
//!   a top cap needs reversed winding.
//! - A clean polygon has a counter-clockwise outer ring and clockwise holes, no repeated
//!   last point, no duplicate or collinear points. Operations that build polygons return
//!   clean ones; [`Polygon::normalized`] cleans any input.
//! - Degenerate input (empty, fewer than three points, zero area, NaN) never panics: the
//!   result is empty.
//! - Lengths are compared with a tolerance of `1e-6` × the polygon's extent.

use std::borrow::Cow;

use glam::{DVec2, Vec2};
use i_overlay::core::fill_rule::FillRule;
use i_overlay::core::overlay_rule::OverlayRule;
use i_overlay::float::overlay::FloatOverlay;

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

/// Relative length tolerance: points closer than this times the polygon's extent are
/// the same point.
const REL_EPS: f32 = 1e-6;

/// Signed shoelace area of a ring: positive when counter-clockwise in its own 2D
/// coordinates. Zero for fewer than three points.
pub fn ring_signed_area(ring: &[Vec2]) -> f32 {
    ring_moments(ring, ring.first().copied().unwrap_or(Vec2::ZERO).as_dvec2()).0 as f32
}

/// Area centroid of a ring (either orientation). Falls back to the mean of the points
/// when the ring has (almost) no area, and to the origin when it has no points.
pub fn ring_centroid(ring: &[Vec2]) -> Vec2 {
    let Some(first) = ring.first() else {
        return Vec2::ZERO;
    };
    let o = first.as_dvec2();
    let (a, m) = ring_moments(ring, o);
    let (lo, hi) = ring_bounds(ring);
    let ext = (hi - lo).max_element() as f64;
    if a.abs() > (ext * ext * 1e-12).max(f64::MIN_POSITIVE) {
        (o + m / a).as_vec2()
    } else {
        mean(ring)
    }
}

/// Signed area and first moment (relative to `o`) of a ring, in f64.
fn ring_moments(ring: &[Vec2], o: DVec2) -> (f64, DVec2) {
    let n = ring.len();
    if n < 3 {
        return (0.0, DVec2::ZERO);
    }
    let mut area = 0.0;
    let mut moment = DVec2::ZERO;
    let mut prev = ring[n - 1].as_dvec2() - o;
    for p in ring {
        let cur = p.as_dvec2() - o;
        let c = prev.perp_dot(cur);
        area += c;
        moment += (prev + cur) * c;
        prev = cur;
    }
    (area * 0.5, moment / 6.0)
}

fn mean(ring: &[Vec2]) -> Vec2 {
    if ring.is_empty() {
        return Vec2::ZERO;
    }
    let s: DVec2 = ring.iter().map(|p| p.as_dvec2()).sum();
    (s / ring.len() as f64).as_vec2()
}

pub(crate) fn ring_bounds(ring: &[Vec2]) -> (Vec2, Vec2) {
    let mut lo = Vec2::splat(f32::INFINITY);
    let mut hi = Vec2::splat(f32::NEG_INFINITY);
    for p in ring.iter().filter(|p| p.is_finite()) {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    if lo.x > hi.x {
        (Vec2::ZERO, Vec2::ZERO)
    } else {
        (lo, hi)
    }
}

/// Length tolerance for a ring of this extent (never zero, so exact duplicates go).
fn eps_for(ring: &[Vec2]) -> f32 {
    let (lo, hi) = ring_bounds(ring);
    REL_EPS * (hi - lo).max_element() + f32::MIN_POSITIVE
}

/// True when `cur` adds nothing to the ring between `prev` and `next`: it repeats a
/// neighbour, or lies on the line through them (which also catches zero-width spikes).
fn is_redundant(prev: Vec2, cur: Vec2, next: Vec2, eps: f32) -> bool {
    if cur.distance(prev) <= eps {
        return true;
    }
    let ac = next - prev;
    let len = ac.length();
    if len <= eps {
        return true;
    }
    (ac.perp_dot(cur - prev) / len).abs() <= eps
}

/// Cleans a ring in place: drops non-finite, duplicate and collinear points. Returns
/// whether a ring with area above the tolerance is left. Orientation is kept.
pub(crate) fn clean_ring(ring: &mut Vec<Vec2>, eps: f32, area_eps: f32) -> bool {
    ring.retain(|p| p.is_finite());
    if ring.len() >= 2 && ring[0].distance(ring[ring.len() - 1]) <= eps {
        ring.pop();
    }
    let mut i = 0;
    // One pass keeps a clean ring untouched; after a removal the previous point is
    // checked again, since its neighbour changed.
    while ring.len() >= 3 && i < ring.len() {
        let n = ring.len();
        let prev = ring[(i + n - 1) % n];
        let next = ring[(i + 1) % n];
        if is_redundant(prev, ring[i], next, eps) {
            ring.remove(i);
            i = i.saturating_sub(1);
        } else {
            i += 1;
        }
    }
    // The wrap-around neighbour of the first point may have changed after it was checked.
    while ring.len() >= 3 {
        let n = ring.len();
        if is_redundant(ring[n - 1], ring[0], ring[1], eps) {
            ring.remove(0);
        } else if is_redundant(ring[n - 2], ring[n - 1], ring[0], eps) {
            ring.pop();
        } else {
            break;
        }
    }
    ring.len() >= 3 && ring_signed_area(ring).abs() > area_eps
}

/// True when the ring is strictly convex and counter-clockwise with no duplicate or
/// collinear points and finite coordinates: a ring the fast paths may use as it is.
fn clean_convex_ccw(ring: &[Vec2]) -> bool {
    convex_ccw(ring, true)
}

/// Convexity test for a counter-clockwise ring. `strict` refuses collinear and
/// duplicate points; otherwise they are allowed (turns of zero).
pub(crate) fn convex_ccw(ring: &[Vec2], strict: bool) -> bool {
    let n = ring.len();
    if n < 3 {
        return false;
    }
    let mut sign_changes = 0;
    let mut last_sign = 0.0f32;
    let mut e0 = ring[0] - ring[n - 1];
    for i in 0..n {
        let e1 = ring[(i + 1) % n] - ring[i];
        let c = e0.perp_dot(e1);
        let tol = 1e-6 * e0.length() * e1.length();
        if !c.is_finite() || c < -tol || (strict && c <= tol) {
            return false;
        }
        if e1.x != 0.0 {
            let s = e1.x.signum();
            if last_sign != 0.0 && s != last_sign {
                sign_changes += 1;
            }
            last_sign = s;
        }
        e0 = e1;
    }
    // Close the cycle of direction signs (first edge against the last one seen).
    let first = ring.iter().zip(ring.iter().cycle().skip(1)).find_map(|(a, b)| {
        let dx = b.x - a.x;
        (dx != 0.0).then(|| dx.signum())
    });
    if let Some(f) = first {
        if f != last_sign {
            sign_changes += 1;
        }
    }
    sign_changes <= 2 && ring_signed_area(ring) > 0.0
}

/// True when two non-adjacent edges of a closed ring cross properly (O(n²); a footprint is
/// a handful of points, and callers bound the count).
pub fn ring_self_intersects(r: &[Vec2]) -> bool {
    let n = r.len();
    let cross = |a: Vec2, b: Vec2, c: Vec2| (b - a).perp_dot(c - a);
    for i in 0..n {
        let (a, b) = (r[i], r[(i + 1) % n]);
        for j in i + 2..n {
            if (j + 1) % n == i {
                continue;
            }
            let (c, d) = (r[j], r[(j + 1) % n]);
            let (d1, d2) = (cross(a, b, c), cross(a, b, d));
            let (d3, d4) = (cross(c, d, a), cross(c, d, b));
            if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
                return true;
            }
        }
    }
    false
}

impl Polygon {
    /// A polygon without holes. The ring is taken as given; see [`Polygon::normalized`].
    pub fn new(outer: Vec<Vec2>) -> Polygon {
        Polygon { outer, holes: Vec::new() }
    }

    /// A polygon with holes. The rings are taken as given; see [`Polygon::normalized`].
    pub fn with_holes(outer: Vec<Vec2>, holes: Vec<Vec<Vec2>>) -> Polygon {
        Polygon { outer, holes }
    }

    /// The rectangle `[0, w] × [0, d]`, counter-clockwise from the origin: the first
    /// edge runs along +x at the second coordinate 0. Empty unless `w` and `d` are
    /// positive and finite.
    pub fn rect(w: f32, d: f32) -> Polygon {
        if !(w > 0.0 && d > 0.0 && w.is_finite() && d.is_finite()) {
            return Polygon::default();
        }
        Polygon::new(vec![Vec2::new(0.0, 0.0), Vec2::new(w, 0.0), Vec2::new(w, d), Vec2::new(0.0, d)])
    }

    /// The regular `n`-gon of circumradius `r` centred at the origin, counter-clockwise.
    /// Edge 0 (from point 0 to point 1) is the "front" edge: it runs along +x on the
    /// −z side (its midpoint is at `(0, -r·cos(π/n))`), so the polygon is symmetric
    /// about the z axis and `n = 4` gives an axis-aligned square of side `r·√2`.
    /// Empty when `n < 3` or `r` is not positive and finite.
    pub fn regular(n: usize, r: f32) -> Polygon {
        if n < 3 || !(r > 0.0 && r.is_finite()) {
            return Polygon::default();
        }
        let step = std::f64::consts::TAU / n as f64;
        let start = -std::f64::consts::FRAC_PI_2 - step / 2.0;
        let r = r as f64;
        let outer = (0..n)
            .map(|k| {
                let a = start + step * k as f64;
                Vec2::new((r * a.cos()) as f32, (r * a.sin()) as f32)
            })
            .collect();
        Polygon::new(outer)
    }

    /// Signed area: the shoelace sum over all rings with their own orientation. For a
    /// clean polygon this equals [`Polygon::area`]; a clockwise outer ring makes it negative.
    pub fn signed_area(&self) -> f32 {
        let o = self.origin();
        let total: f64 = std::iter::once(&self.outer).chain(&self.holes).map(|r| ring_moments(r, o).0).sum();
        total as f32
    }

    /// Area enclosed: the outer ring's area minus the holes' areas, whatever their
    /// orientation; never negative.
    pub fn area(&self) -> f32 {
        let o = self.origin();
        let outer = ring_moments(&self.outer, o).0.abs();
        let holes: f64 = self.holes.iter().map(|h| ring_moments(h, o).0.abs()).sum();
        (outer - holes).max(0.0) as f32
    }

    /// Axis-aligned bounds `(min, max)` of the outer ring (finite points only);
    /// `(0, 0)` twice when there are none.
    pub fn bounds(&self) -> (Vec2, Vec2) {
        ring_bounds(&self.outer)
    }

    /// Area centroid, holes taken out. Falls back to the mean of the outer points for a
    /// polygon without area, and to the origin for an empty one.
    pub fn centroid(&self) -> Vec2 {
        if self.outer.is_empty() {
            return Vec2::ZERO;
        }
        let o = self.origin();
        let (mut a, mut m) = ring_moments(&self.outer, o);
        let sign = a.signum();
        for h in &self.holes {
            let (ha, hm) = ring_moments(h, o);
            // A hole removes area whatever the orientation it was given in.
            let s = if ha.signum() == sign { -1.0 } else { 1.0 };
            a += s * ha;
            m += s * hm;
        }
        let ext = (self.bounds().1 - self.bounds().0).max_element() as f64;
        if a.abs() > (ext * ext * 1e-12).max(f64::MIN_POSITIVE) {
            (o + m / a).as_vec2()
        } else {
            mean(&self.outer)
        }
    }

    /// The polygon moved by `t`.
    pub fn translated(&self, t: Vec2) -> Polygon {
        self.map_points(|p| p + t)
    }

    /// The polygon scaled about the origin by `s` per axis. A mirroring scale (one
    /// negative factor) reverses the rings so the orientation convention still holds.
    pub fn scaled(&self, s: Vec2) -> Polygon {
        let mut p = self.map_points(|p| p * s);
        if s.x * s.y < 0.0 {
            p.outer.reverse();
            for h in &mut p.holes {
                h.reverse();
            }
        }
        p
    }

    /// True when the polygon encloses (almost) no area: fewer than three outer points,
    /// non-finite coordinates, or an area within the tolerance of zero.
    pub fn is_empty(&self) -> bool {
        if self.outer.len() < 3 {
            return true;
        }
        let eps = eps_for(&self.outer);
        let (lo, hi) = self.bounds();
        let a = self.area();
        a.is_nan() || a <= eps * (hi - lo).max_element()
    }

    /// A clean copy: non-finite, duplicate consecutive and collinear points dropped,
    /// rings with (almost) no area dropped, the outer ring made counter-clockwise and
    /// holes clockwise. An empty polygon when the outer ring does not survive.
    /// Self-intersections are not resolved (the booleans do that).
    pub fn normalized(&self) -> Polygon {
        let eps = eps_for(&self.outer);
        let (lo, hi) = self.bounds();
        let area_eps = eps * (hi - lo).max_element();
        let mut outer = self.outer.clone();
        if !clean_ring(&mut outer, eps, area_eps) {
            return Polygon::default();
        }
        if ring_signed_area(&outer) < 0.0 {
            outer.reverse();
        }
        let mut holes = Vec::with_capacity(self.holes.len());
        for h in &self.holes {
            let mut h = h.clone();
            if clean_ring(&mut h, eps, area_eps) {
                if ring_signed_area(&h) > 0.0 {
                    h.reverse();
                }
                holes.push(h);
            }
        }
        Polygon { outer, holes }
    }

    /// The polygon itself when it is already clean and convex (the hot path), else a
    /// normalized copy.
    pub(crate) fn clean(&self) -> Cow<'_, Polygon> {
        if self.holes.is_empty() && clean_convex_ccw(&self.outer) {
            Cow::Borrowed(self)
        } else {
            Cow::Owned(self.normalized())
        }
    }

    /// True when the polygon has no holes and its outer ring, in either orientation, is
    /// convex (collinear points allowed).
    pub fn is_convex(&self) -> bool {
        if !self.holes.is_empty() || self.outer.len() < 3 {
            return false;
        }
        if ring_signed_area(&self.outer) >= 0.0 {
            convex_ccw(&self.outer, false)
        } else {
            let rev: Vec<Vec2> = self.outer.iter().rev().copied().collect();
            convex_ccw(&rev, false)
        }
    }

    /// True when `p` lies inside the outer ring and outside every hole (even-odd rule;
    /// points exactly on an edge may go either way).
    pub fn contains(&self, p: Vec2) -> bool {
        let mut inside = false;
        for ring in std::iter::once(&self.outer).chain(&self.holes) {
            let n = ring.len();
            if n < 3 {
                continue;
            }
            let mut j = n - 1;
            for i in 0..n {
                let (a, b) = (ring[i], ring[j]);
                if (a.y > p.y) != (b.y > p.y) {
                    let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                    if p.x < x {
                        inside = !inside;
                    }
                }
                j = i;
            }
        }
        inside
    }

    /// The edges `(start, end)` of the outer ring in ring order, the closing edge last.
    /// Nothing for fewer than three points.
    pub fn edges(&self) -> impl Iterator<Item = (Vec2, Vec2)> + '_ {
        let n = if self.outer.len() >= 3 { self.outer.len() } else { 0 };
        (0..n).map(move |i| (self.outer[i], self.outer[(i + 1) % n]))
    }

    /// Triangulates the normalized polygon. Returns its points (outer ring, then each
    /// hole in order) and triangle indices into them, each triangle counter-clockwise
    /// in the polygon's 2D coordinates. Empty for a degenerate polygon.
    pub fn triangulate(&self) -> (Vec<Vec2>, Vec<u32>) {
        let p = self.clean();
        let mut idx = Vec::new();
        p.triangulate_clean_into(&mut idx);
        if idx.is_empty() {
            return (Vec::new(), Vec::new());
        }
        let mut pts = Vec::with_capacity(p.point_count());
        pts.extend_from_slice(&p.outer);
        for h in &p.holes {
            pts.extend_from_slice(h);
        }
        (pts, idx)
    }

    /// Number of points over all rings.
    pub(crate) fn point_count(&self) -> usize {
        self.outer.len() + self.holes.iter().map(Vec::len).sum::<usize>()
    }

    /// Appends the triangulation of an already clean polygon to `out` (indices into
    /// outer-then-holes order, counter-clockwise in 2D). A convex hole-free polygon is
    /// fanned without allocating; others go through earcut.
    pub(crate) fn triangulate_clean_into(&self, out: &mut Vec<u32>) {
        let n = self.outer.len();
        if n < 3 {
            return;
        }
        if self.holes.is_empty() && convex_ccw(&self.outer, false) {
            out.reserve(3 * (n - 2));
            for i in 1..n - 1 {
                out.extend_from_slice(&[0, i as u32, i as u32 + 1]);
            }
            return;
        }
        let total = self.point_count();
        let mut data = Vec::with_capacity(2 * total);
        let mut pts = Vec::with_capacity(total);
        let mut hole_starts = Vec::with_capacity(self.holes.len());
        for p in &self.outer {
            data.extend_from_slice(&[p.x as f64, p.y as f64]);
            pts.push(*p);
        }
        for h in &self.holes {
            hole_starts.push(pts.len());
            for p in h {
                data.extend_from_slice(&[p.x as f64, p.y as f64]);
                pts.push(*p);
            }
        }
        let Ok(tris) = earcutr::earcut(&data, &hole_starts, 2) else {
            return;
        };
        let eps = eps_for(&self.outer);
        let area_eps = eps * eps;
        for t in tris.chunks_exact(3) {
            let (a, b, c) = (pts[t[0]], pts[t[1]], pts[t[2]]);
            let cross = (b - a).perp_dot(c - a);
            if cross.abs() <= area_eps {
                continue;
            }
            if cross > 0.0 {
                out.extend_from_slice(&[t[0] as u32, t[1] as u32, t[2] as u32]);
            } else {
                out.extend_from_slice(&[t[0] as u32, t[2] as u32, t[1] as u32]);
            }
        }
    }

    /// The part of the polygon where coordinate `axis` (0 = first, 1 = second) lies in
    /// `[lo, hi]`: the cut behind `split(x)` / `split(z)`. A concave polygon or one with
    /// holes may fall apart into several pieces. Cut edges lie exactly at `lo` and `hi`.
    /// Empty for `axis > 1`, `hi <= lo`, NaN bounds or a range missing the polygon.
    pub fn clip_range(&self, axis: usize, lo: f32, hi: f32) -> Vec<Polygon> {
        if axis > 1 || lo.is_nan() || hi.is_nan() || hi <= lo || self.outer.len() < 3 {
            return Vec::new();
        }
        let (bmin, bmax) = self.bounds();
        let (mn, mx) = (bmin[axis], bmax[axis]);
        if hi <= mn || lo >= mx {
            return Vec::new();
        }
        if self.holes.is_empty() && clean_convex_ccw(&self.outer) {
            if lo <= mn && hi >= mx {
                return vec![self.clone()];
            }
            let mut out = Vec::with_capacity(self.outer.len() + 2);
            slab_clip(&self.outer, axis, lo, hi, &mut out);
            let eps = eps_for(&self.outer);
            let area_eps = eps * (mx - mn).max(bmax[1 - axis] - bmin[1 - axis]);
            return if clean_ring(&mut out, eps, area_eps) { vec![Polygon::new(out)] } else { Vec::new() };
        }
        let p = self.normalized();
        if p.outer.is_empty() {
            return Vec::new();
        }
        if lo <= mn && hi >= mx {
            return vec![p];
        }
        let other = 1 - axis;
        let pad = (bmax - bmin).max_element() + 1.0;
        let (olo, ohi) = (bmin[other] - pad, bmax[other] + pad);
        let (lo, hi) = (lo.max(mn - pad), hi.min(mx + pad));
        let pt = |a: f32, o: f32| {
            let mut v = Vec2::ZERO;
            v[axis] = a;
            v[other] = o;
            v
        };
        let mut slab = vec![pt(lo, olo), pt(hi, olo), pt(hi, ohi), pt(lo, ohi)];
        if ring_signed_area(&slab) < 0.0 {
            slab.reverse();
        }
        overlay(&[&p], &[&Polygon::new(slab)], OverlayRule::Intersect)
    }

    /// The part of the polygon inside the angular wedge around `center` from `from_deg`
    /// to `to_deg`: the cut behind `split(angle)`. Angles follow rotation about +Y as
    /// `r(0, a, 0)` does: 0° points along +z, 90° along +x, i.e. direction
    /// `(sin a, cos a)` in `(x, z)`, increasing clockwise in the polygon's 2D coordinates
    /// (counter-clockwise seen from above). So the wedge of `radial(n)` copy `i` is
    /// `from = i·360/n - 180/n`, `to = from + 360/n`. The wedge sweeps from `from_deg`
    /// up to `to_deg`; a span of 360° or more gives the whole polygon, a span of zero or
    /// less (or NaN) nothing.
    pub fn clip_wedge(&self, center: Vec2, from_deg: f32, to_deg: f32) -> Vec<Polygon> {
        let span = to_deg - from_deg;
        if span.is_nan() || span <= 0.0 || !center.is_finite() || !from_deg.is_finite() {
            return Vec::new();
        }
        let p = self.clean();
        if p.outer.len() < 3 {
            return Vec::new();
        }
        if span >= 360.0 - 1e-4 {
            return vec![p.into_owned()];
        }
        // In the polygon's own counter-clockwise angles the wedge runs from a0 to a1.
        let a0 = (90.0 - to_deg as f64).to_radians();
        let a1 = (90.0 - from_deg as f64).to_radians();
        let dir = |a: f64| DVec2::new(a.cos(), a.sin()).as_vec2();
        if span <= 180.0 && p.holes.is_empty() && convex_ccw(&p.outer, false) {
            let (d0, d1) = (dir(a0), dir(a1));
            let mut tmp = Vec::with_capacity(p.outer.len() + 2);
            let mut out = Vec::with_capacity(p.outer.len() + 3);
            half_plane_clip(&p.outer, &mut tmp, |q| d0.perp_dot(q - center));
            half_plane_clip(&tmp, &mut out, |q| (q - center).perp_dot(d1));
            let eps = eps_for(&p.outer);
            let (lo, hi) = p.bounds();
            return if clean_ring(&mut out, eps, eps * (hi - lo).max_element()) {
                vec![Polygon::new(out)]
            } else {
                Vec::new()
            };
        }
        let reach = p.outer.iter().map(|q| q.distance(center)).fold(0.0f32, f32::max);
        // Chords of at most 45° at this radius stay outside every point of the polygon.
        let radius = 2.0 * reach + 1.0;
        let steps = (span as f64 / 45.0).ceil().max(1.0) as usize;
        let mut wedge = Vec::with_capacity(steps + 2);
        wedge.push(center);
        for k in 0..=steps {
            let a = a0 + (a1 - a0) * k as f64 / steps as f64;
            wedge.push(center + dir(a) * radius);
        }
        overlay(&[&p], &[&Polygon::new(wedge)], OverlayRule::Intersect)
    }

    /// The polygon inset by `d` (`d > 0` shrinks, `d < 0` grows) with mitred corners:
    /// every edge moves `d` along its normal and neighbouring edges meet at the
    /// intersection of their lines, so an inset regular n-gon is again a regular n-gon.
    /// An inset may split the polygon or make it vanish (no pieces). Holes grow as the
    /// polygon shrinks, and the other way round.
    pub fn offset(&self, d: f32) -> Vec<Polygon> {
        if !d.is_finite() {
            return Vec::new();
        }
        let p = self.clean();
        if p.outer.len() < 3 {
            return Vec::new();
        }
        if d == 0.0 {
            return vec![p.into_owned()];
        }
        if p.holes.is_empty() && convex_ccw(&p.outer, false) {
            convex_offset(&p.outer, d)
        } else {
            general_offset(&p, d)
        }
    }

    /// The band between the polygon and its inset by `d` (`d > 0`): the polygon minus
    /// [`Polygon::offset`]`(d)`, i.e. a ring with the inset as its hole, or the whole
    /// polygon when the inset vanishes. For `d < 0` it is the band outside: the grown
    /// polygon minus this one. Nothing for `d == 0`.
    pub fn border(&self, d: f32) -> Vec<Polygon> {
        if !d.is_finite() || d == 0.0 {
            return Vec::new();
        }
        let p = self.clean();
        if p.outer.len() < 3 {
            return Vec::new();
        }
        let moved = p.offset(d);
        if d > 0.0 {
            if moved.is_empty() {
                return vec![p.into_owned()];
            }
            if moved.len() == 1 && moved[0].holes.is_empty() && p.is_convex() {
                // A convex polygon's inset lies strictly inside: it becomes the hole.
                let mut hole = moved[0].outer.clone();
                hole.reverse();
                return vec![Polygon::with_holes(p.outer.clone(), vec![hole])];
            }
            let clip: Vec<&Polygon> = moved.iter().collect();
            overlay(&[&p], &clip, OverlayRule::Difference)
        } else {
            let subj: Vec<&Polygon> = moved.iter().collect();
            overlay(&subj, &[&p], OverlayRule::Difference)
        }
    }

    /// This polygon minus `other`. Results are clean (outer counter-clockwise, holes
    /// clockwise); e.g. an octagon minus a smaller 16-gon is one polygon with one hole.
    pub fn subtract(&self, other: &Polygon) -> Vec<Polygon> {
        self.subtract_all(std::slice::from_ref(other))
    }

    /// This polygon minus every polygon in `others`.
    pub fn subtract_all(&self, others: &[Polygon]) -> Vec<Polygon> {
        let a = self.normalized();
        if a.outer.is_empty() {
            return Vec::new();
        }
        let bs: Vec<Polygon> = others
            .iter()
            .filter(|b| boxes_overlap(&a, b))
            .map(Polygon::normalized)
            .filter(|b| !b.outer.is_empty())
            .collect();
        if bs.is_empty() {
            return vec![a];
        }
        let clip: Vec<&Polygon> = bs.iter().collect();
        overlay(&[&a], &clip, OverlayRule::Difference)
    }

    /// The union of this polygon and `other` (one polygon when they overlap or touch
    /// along an edge, else two).
    pub fn union(&self, other: &Polygon) -> Vec<Polygon> {
        let (a, b) = (self.normalized(), other.normalized());
        overlay(&[&a], &[&b], OverlayRule::Union)
    }

    /// The part this polygon shares with `other`.
    pub fn intersect(&self, other: &Polygon) -> Vec<Polygon> {
        let (a, b) = (self.normalized(), other.normalized());
        if a.outer.is_empty() || b.outer.is_empty() || !boxes_overlap(&a, &b) {
            return Vec::new();
        }
        overlay(&[&a], &[&b], OverlayRule::Intersect)
    }

    fn map_points(&self, f: impl Fn(Vec2) -> Vec2) -> Polygon {
        Polygon {
            outer: self.outer.iter().map(|p| f(*p)).collect(),
            holes: self.holes.iter().map(|h| h.iter().map(|p| f(*p)).collect()).collect(),
        }
    }

    /// A common origin for the f64 sums, near the polygon so precision is kept.
    fn origin(&self) -> DVec2 {
        self.outer.first().filter(|p| p.is_finite()).copied().unwrap_or(Vec2::ZERO).as_dvec2()
    }
}

/// The union of all `polys` (clean pieces): the tests' reference for the area of a union.
pub fn union_all(polys: &[Polygon]) -> Vec<Polygon> {
    let ps: Vec<Polygon> = polys.iter().map(Polygon::normalized).filter(|p| !p.outer.is_empty()).collect();
    let subj: Vec<&Polygon> = ps.iter().collect();
    overlay(&subj, &[], OverlayRule::Union)
}

/// True when the bounding boxes of the outer rings share interior (touching does not
/// count: it changes no area).
fn boxes_overlap(a: &Polygon, b: &Polygon) -> bool {
    let (alo, ahi) = a.bounds();
    let (blo, bhi) = b.bounds();
    alo.x < bhi.x && blo.x < ahi.x && alo.y < bhi.y && blo.y < ahi.y
}

/// Clips a convex ring to the slab `lo <= p[axis] <= hi` in one pass, so each cut point
/// is computed from the original edge alone (neighbouring slabs get identical points).
fn slab_clip(ring: &[Vec2], axis: usize, lo: f32, hi: f32, out: &mut Vec<Vec2>) {
    let n = ring.len();
    for i in 0..n {
        let a = ring[i];
        let b = ring[(i + 1) % n];
        let (ca, cb) = (a[axis], b[axis]);
        if ca >= lo && ca <= hi {
            out.push(a);
        }
        let cut = |c: f32| {
            let t = (c - ca) / (cb - ca);
            let mut p = a + (b - a) * t;
            p[axis] = c;
            (t, p)
        };
        let crosses = |c: f32| (ca < c && cb > c) || (ca > c && cb < c);
        let x_lo = crosses(lo).then(|| cut(lo));
        let x_hi = crosses(hi).then(|| cut(hi));
        match (x_lo, x_hi) {
            (Some((t0, p0)), Some((t1, p1))) => {
                if t0 <= t1 {
                    out.extend_from_slice(&[p0, p1]);
                } else {
                    out.extend_from_slice(&[p1, p0]);
                }
            }
            (Some((_, p)), None) | (None, Some((_, p))) => out.push(p),
            (None, None) => {}
        }
    }
}

/// Sutherland–Hodgman against one half-plane: keeps the points with `f(p) >= 0`
/// (`f` affine). `out` is cleared first.
pub(crate) fn half_plane_clip(ring: &[Vec2], out: &mut Vec<Vec2>, f: impl Fn(Vec2) -> f32) {
    out.clear();
    let n = ring.len();
    if n == 0 {
        return;
    }
    let mut a = ring[n - 1];
    let mut fa = f(a);
    for &b in ring {
        let fb = f(b);
        if (fa >= 0.0) != (fb >= 0.0) {
            let t = fa / (fa - fb);
            out.push(a + (b - a) * t);
        }
        if fb >= 0.0 {
            out.push(b);
        }
        a = b;
        fa = fb;
    }
}

/// Unit inward normal (left of the direction) of each edge `i → i+1`; `None` for an
/// edge too short to have one.
fn inward_normal(a: Vec2, b: Vec2) -> Option<Vec2> {
    let e = (b - a).try_normalize()?;
    Some(e.perp())
}

/// Mitred offset of a clean convex counter-clockwise ring.
fn convex_offset(ring: &[Vec2], d: f32) -> Vec<Polygon> {
    let n = ring.len();
    let eps = eps_for(ring);
    let (lo, hi) = ring_bounds(ring);
    let mut out = Vec::with_capacity(2 * n);
    if d > 0.0 {
        // Intersection of the inward-shifted half-planes of every edge.
        let mut tmp = Vec::with_capacity(2 * n);
        out.extend_from_slice(ring);
        for i in 0..n {
            let a = ring[i];
            let Some(nrm) = inward_normal(a, ring[(i + 1) % n]) else {
                continue;
            };
            half_plane_clip(&out, &mut tmp, |q| (q - a).dot(nrm) - d);
            std::mem::swap(&mut out, &mut tmp);
            if out.is_empty() {
                return Vec::new();
            }
        }
    } else {
        let g = -d;
        for i in 0..n {
            let prev = ring[(i + n - 1) % n];
            let v = ring[i];
            let next = ring[(i + 1) % n];
            let (Some(n0), Some(n1)) = (inward_normal(prev, v), inward_normal(v, next)) else {
                continue;
            };
            let k = 1.0 + n0.dot(n1);
            if k < 1e-3 {
                // A near-reversal: bevel instead of a mitre point far away.
                out.extend_from_slice(&[v - n0 * g, v - n1 * g]);
            } else {
                out.push(v - (n0 + n1) * (g / k));
            }
        }
    }
    let grown = (hi - lo).max_element() + 2.0 * d.min(0.0).abs();
    if clean_ring(&mut out, eps, eps * grown) && ring_signed_area(&out) > 0.0 {
        vec![Polygon::new(out)]
    } else {
        Vec::new()
    }
}

/// Mitred offset of any clean polygon: the polygon minus (for an inset) or plus (for a
/// growth) the band swept by each edge moved by `|d|`, with mitre kites filling the
/// corners where neighbouring bands open a gap.
fn general_offset(p: &Polygon, d: f32) -> Vec<Polygon> {
    let g = d.abs();
    // Inward normals point into the material for every ring (outer CCW, holes CW).
    let side = if d > 0.0 { 1.0 } else { -1.0 };
    let mut bands: Vec<Polygon> = Vec::new();
    for ring in std::iter::once(&p.outer).chain(&p.holes) {
        let n = ring.len();
        for i in 0..n {
            let a = ring[i];
            let b = ring[(i + 1) % n];
            let Some(nb) = inward_normal(a, b) else {
                continue;
            };
            let s = nb * (g * side);
            bands.push(ccw(vec![a, b, b + s, a + s]));
            // Corner at b: a gap opens where the ring turns away from the band side.
            let c = ring[(i + 2) % n];
            let Some(nc) = inward_normal(b, c) else {
                continue;
            };
            let turn = (b - a).perp_dot(c - b) * side;
            if turn < 0.0 {
                let k = 1.0 + nb.dot(nc);
                let sc = nc * (g * side);
                let kite = if k < 1e-3 {
                    vec![b, b + sc, b + s]
                } else {
                    let m = b + (nb + nc) * (g * side / k);
                    vec![b, b + sc, m, b + s]
                };
                bands.push(ccw(kite));
            }
        }
    }
    let bands: Vec<&Polygon> = bands.iter().filter(|b| b.outer.len() >= 3).collect();
    if d > 0.0 {
        overlay(&[p], &bands, OverlayRule::Difference)
    } else {
        overlay(&[p], &bands, OverlayRule::Union)
    }
}

/// The ring as a counter-clockwise polygon (empty when it has no area).
fn ccw(mut ring: Vec<Vec2>) -> Polygon {
    let a = ring_signed_area(&ring);
    if a == 0.0 || a.is_nan() {
        return Polygon::default();
    }
    if a < 0.0 {
        ring.reverse();
    }
    Polygon::new(ring)
}

type Pt = [f64; 2];

fn contours(polys: &[&Polygon]) -> Vec<Vec<Pt>> {
    let conv = |r: &Vec<Vec2>| r.iter().map(|p| [p.x as f64, p.y as f64]).collect();
    polys.iter().flat_map(|p| std::iter::once(&p.outer).chain(&p.holes)).filter(|r| r.len() >= 3).map(conv).collect()
}

/// Runs an `i_overlay` boolean on clean, finite polygons (counter-clockwise outers, so
/// the positive fill rule is the polygon's interior) and returns clean pieces.
pub(crate) fn overlay(subj: &[&Polygon], clip: &[&Polygon], rule: OverlayRule) -> Vec<Polygon> {
    let s = contours(subj);
    let c = contours(clip);
    // i_overlay panics on non-finite bounds (huge inputs can overflow to infinity).
    let finite = |rs: &Vec<Vec<Pt>>| rs.iter().flatten().all(|p| p[0].is_finite() && p[1].is_finite());
    if (s.is_empty() && c.is_empty()) || !finite(&s) || !finite(&c) {
        return Vec::new();
    }
    let shapes = FloatOverlay::with_subj_and_clip(&s, &c).overlay(rule, FillRule::Positive);
    shapes
        .into_iter()
        .filter_map(|shape| {
            let mut rings = shape.into_iter().map(|r| r.into_iter().map(|[x, y]| Vec2::new(x as f32, y as f32)));
            let outer: Vec<Vec2> = rings.next()?.collect();
            let holes = rings.map(|r| r.collect()).collect();
            let p = Polygon::with_holes(outer, holes).normalized();
            (!p.outer.is_empty()).then_some(p)
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::f32::consts::PI;

    pub(crate) fn v(x: f32, y: f32) -> Vec2 {
        Vec2::new(x, y)
    }

    pub(crate) fn close(a: f32, b: f32, tol: f32) -> bool {
        (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
    }

    pub(crate) fn l_shape() -> Polygon {
        // 4 × 4 minus the 2 × 2 corner at top right: area 12.
        Polygon::new(vec![v(0.0, 0.0), v(4.0, 0.0), v(4.0, 2.0), v(2.0, 2.0), v(2.0, 4.0), v(0.0, 4.0)])
    }

    /// Checks the conventions every returned polygon must keep.
    fn assert_clean(p: &Polygon) {
        assert!(p.outer.len() >= 3, "outer too short: {p:?}");
        assert!(ring_signed_area(&p.outer) > 0.0, "outer not CCW: {p:?}");
        for h in &p.holes {
            assert!(h.len() >= 3);
            assert!(ring_signed_area(h) < 0.0, "hole not CW: {p:?}");
        }
        for r in std::iter::once(&p.outer).chain(&p.holes) {
            assert!(r.iter().all(|q| q.is_finite()));
            for i in 0..r.len() {
                assert!(r[i].distance(r[(i + 1) % r.len()]) > 1e-6, "duplicate point");
            }
        }
    }

    fn total_area(ps: &[Polygon]) -> f32 {
        ps.iter().map(Polygon::area).sum()
    }

    /// Minimal LCG so the random tests need no dependency and never change.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f32 {
            self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((self.0 >> 40) as f32) / (1u64 << 24) as f32
        }
        fn range(&mut self, a: f32, b: f32) -> f32 {
            a + (b - a) * self.next()
        }
    }

    fn random_convex(rng: &mut Lcg) -> Polygon {
        let n = 3 + (rng.next() * 10.0) as usize;
        let mut angles: Vec<f32> = (0..n).map(|_| rng.range(0.0, 2.0 * PI)).collect();
        angles.sort_by(f32::total_cmp);
        let (rx, rz) = (rng.range(0.5, 10.0), rng.range(0.5, 10.0));
        let c = v(rng.range(-5.0, 5.0), rng.range(-5.0, 5.0));
        Polygon::new(angles.iter().map(|a| c + v(rx * a.cos(), rz * a.sin())).collect()).normalized()
    }

    fn random_star(rng: &mut Lcg) -> Polygon {
        let n = 5 + (rng.next() * 12.0) as usize;
        Polygon::new(
            (0..n)
                .map(|k| {
                    let a = 2.0 * PI * k as f32 / n as f32;
                    let r = rng.range(1.0, 6.0);
                    v(r * a.cos(), r * a.sin())
                })
                .collect(),
        )
        .normalized()
    }

    #[test]
    fn rect_and_regular_areas() {
        let r = Polygon::rect(3.0, 2.0);
        assert_eq!(r.area(), 6.0);
        assert_eq!(r.bounds(), (v(0.0, 0.0), v(3.0, 2.0)));
        assert_eq!(r.centroid(), v(1.5, 1.0));
        for n in [3usize, 5, 8, 16, 64] {
            let p = Polygon::regular(n, 2.0);
            assert_eq!(p.outer.len(), n);
            let exact = 0.5 * n as f32 * 4.0 * (2.0 * PI / n as f32).sin();
            assert!(close(p.area(), exact, 1e-5), "n={n}: {} vs {exact}", p.area());
            assert!(p.centroid().length() < 1e-5);
            assert_clean(&p);
        }
    }

    #[test]
    fn regular_orientation_front_edge() {
        // n = 4 is an axis-aligned square of side r·√2; edge 0 runs along +x at −z.
        let sq = Polygon::regular(4, 2f32.sqrt());
        let (lo, hi) = sq.bounds();
        assert!(lo.distance(v(-1.0, -1.0)) < 1e-6 && hi.distance(v(1.0, 1.0)) < 1e-6);
        let (a, b) = sq.edges().next().unwrap();
        assert!(a.distance(v(-1.0, -1.0)) < 1e-6 && b.distance(v(1.0, -1.0)) < 1e-6);
        // For any n the first edge's midpoint is straight ahead on −z.
        let oct = Polygon::regular(8, 1.0);
        let (a, b) = oct.edges().next().unwrap();
        let mid = (a + b) / 2.0;
        assert!(mid.x.abs() < 1e-6 && mid.y < 0.0);
        assert!(close(-mid.y, (PI / 8.0).cos(), 1e-6));
    }

    #[test]
    fn measures_with_holes() {
        let mut p = Polygon::rect(4.0, 4.0);
        p.holes.push(vec![v(1.0, 1.0), v(1.0, 2.0), v(2.0, 2.0), v(2.0, 1.0)]);
        assert_eq!(p.area(), 15.0);
        assert_eq!(p.signed_area(), 15.0);
        assert!(p.contains(v(3.0, 3.0)));
        assert!(!p.contains(v(1.5, 1.5)));
        assert!(!p.contains(v(5.0, 1.0)));
        // Centroid moves away from the hole.
        let c = p.centroid();
        assert!(c.x > 2.0 && c.y > 2.0);
        let expect = (v(2.0, 2.0) * 16.0 - v(1.5, 1.5)) / 15.0;
        assert!(c.distance(expect) < 1e-5);
        // A clockwise copy measures the same but with negative signed area.
        let cw = p.scaled(v(-1.0, 1.0)).scaled(v(-1.0, 1.0));
        assert_eq!(cw, p);
        let mut rev = p.clone();
        rev.outer.reverse();
        rev.holes[0].reverse();
        assert_eq!(rev.signed_area(), -15.0);
        assert_eq!(rev.area(), 15.0);
        assert_eq!(rev.normalized().signed_area(), 15.0);
    }

    #[test]
    fn translate_scale_keep_orientation() {
        let p = l_shape().translated(v(10.0, -3.0));
        assert_eq!(p.bounds(), (v(10.0, -3.0), v(14.0, 1.0)));
        let m = l_shape().scaled(v(-2.0, 1.0));
        assert!(ring_signed_area(&m.outer) > 0.0);
        assert_eq!(m.area(), 24.0);
    }

    #[test]
    fn normalized_cleans_rings() {
        let messy = Polygon::with_holes(
            vec![
                v(0.0, 0.0),
                v(0.0, 4.0), // clockwise
                v(0.0, 4.0), // duplicate
                v(2.0, 4.0), // collinear
                v(4.0, 4.0),
                v(4.0, 0.0),
                v(0.0, 0.0), // closed ring
            ],
            vec![
                vec![v(1.0, 1.0), v(2.0, 1.0), v(2.0, 2.0), v(1.0, 2.0)], // CCW hole
                vec![v(3.0, 3.0), v(3.5, 3.0), v(3.0, 3.0)],              // degenerate
            ],
        );
        let n = messy.normalized();
        assert_clean(&n);
        assert_eq!(n.outer.len(), 4);
        assert_eq!(n.holes.len(), 1);
        assert_eq!(n.area(), 15.0);
        // Already clean: unchanged.
        assert_eq!(n.normalized(), n);
        // A spike is dropped.
        let spike = Polygon::new(vec![
            v(0.0, 0.0),
            v(2.0, 0.0),
            v(2.0, 1.0),
            v(3.0, 1.0),
            v(2.0, 1.0),
            v(2.0, 2.0),
            v(0.0, 2.0),
        ]);
        assert_eq!(spike.normalized().outer.len(), 4);
    }

    #[test]
    fn degenerate_inputs_give_empty_results() {
        let nan = Polygon::new(vec![v(f32::NAN, 0.0), v(1.0, 0.0), v(1.0, 1.0)]);
        let cases = [
            Polygon::default(),
            Polygon::new(vec![v(0.0, 0.0), v(1.0, 1.0)]),
            Polygon::new(vec![v(0.0, 0.0), v(1.0, 1.0), v(2.0, 2.0)]),
            Polygon::new(vec![v(1.0, 1.0); 5]),
            nan,
            Polygon::rect(0.0, 3.0),
            Polygon::rect(-1.0, 3.0),
            Polygon::regular(2, 1.0),
            Polygon::regular(6, f32::NAN),
        ];
        for p in &cases {
            assert!(p.is_empty(), "{p:?}");
            assert!(p.normalized().outer.is_empty());
            assert!(p.triangulate().1.is_empty());
            assert!(p.clip_range(0, -10.0, 10.0).is_empty());
            assert!(p.clip_wedge(Vec2::ZERO, 0.0, 90.0).is_empty());
            assert!(p.offset(0.1).is_empty() && p.offset(-0.1).is_empty());
            assert!(p.border(0.1).is_empty());
            assert!(p.subtract(&Polygon::rect(1.0, 1.0)).is_empty());
            assert!(p.intersect(&Polygon::rect(1.0, 1.0)).is_empty());
            assert_eq!(p.union(&Polygon::rect(1.0, 1.0)).len(), 1);
            let _ = (p.centroid(), p.bounds(), p.contains(Vec2::ZERO), p.area());
            assert_eq!(p.edges().count(), p.outer.len() * usize::from(p.outer.len() >= 3));
        }
        let r = Polygon::rect(1.0, 1.0);
        assert!(r.clip_range(2, 0.0, 1.0).is_empty());
        assert!(r.clip_range(0, 0.5, 0.5).is_empty());
        assert!(r.clip_range(0, f32::NAN, 0.5).is_empty());
        assert!(r.clip_range(0, 2.0, 3.0).is_empty());
        assert!(r.clip_wedge(v(0.5, 0.5), 10.0, 10.0).is_empty());
        assert!(r.clip_wedge(v(f32::NAN, 0.5), 0.0, 10.0).is_empty());
        assert!(r.offset(f32::INFINITY).is_empty());
        assert!(r.offset(0.6).is_empty());
        assert!(r.border(0.0).is_empty());
    }

    #[test]
    fn triangulation_covers_area_ccw() {
        let mut holed = Polygon::rect(6.0, 6.0);
        holed.holes.push(Polygon::regular(8, 1.5).translated(v(3.0, 3.0)).outer);
        for p in [Polygon::rect(2.0, 3.0), l_shape(), holed, Polygon::regular(64, 3.0)] {
            let (pts, idx) = p.triangulate();
            assert_eq!(idx.len() % 3, 0);
            let mut sum = 0.0;
            for t in idx.chunks(3) {
                let (a, b, c) = (pts[t[0] as usize], pts[t[1] as usize], pts[t[2] as usize]);
                let cr = (b - a).perp_dot(c - a);
                assert!(cr > 0.0, "triangle not CCW");
                sum += cr / 2.0;
            }
            assert!(close(sum, p.normalized().area(), 1e-5), "{sum} vs {}", p.area());
        }
    }

    fn check_tiling(p: &Polygon, axis: usize, cuts: &[f32]) {
        let whole = p.normalized().area();
        let mut sum = 0.0;
        for w in cuts.windows(2) {
            let pieces = p.clip_range(axis, w[0], w[1]);
            for q in &pieces {
                assert_clean(q);
                let (lo, hi) = q.bounds();
                assert!(lo[axis] >= w[0] - 1e-5 && hi[axis] <= w[1] + 1e-5);
            }
            sum += total_area(&pieces);
        }
        assert!(close(sum, whole, 1e-4), "pieces {sum} vs whole {whole}");
    }

    #[test]
    fn clip_range_tiles_rect() {
        let r = Polygon::rect(10.0, 4.0);
        check_tiling(&r, 0, &[0.0, 2.5, 5.0, 7.5, 10.0]);
        check_tiling(&r, 1, &[-1.0, 1.0, 3.0, 5.0]);
        let piece = r.clip_range(0, 2.5, 5.0);
        assert_eq!(piece.len(), 1);
        assert_eq!(piece[0].outer.len(), 4);
        assert_eq!(piece[0].bounds(), (v(2.5, 0.0), v(5.0, 4.0)));
        // A range covering everything returns the polygon itself.
        assert_eq!(r.clip_range(0, -1.0, 11.0), vec![r.clone()]);
        // Infinite bounds are fine.
        assert_eq!(r.clip_range(0, f32::NEG_INFINITY, 5.0)[0].area(), 20.0);
    }

    #[test]
    fn clip_range_tiles_l_shape_into_pieces() {
        let l = l_shape();
        check_tiling(&l, 0, &[0.0, 1.0, 3.0, 4.0]);
        check_tiling(&l, 1, &[0.0, 1.5, 2.0, 3.3, 4.0]);
        // Cutting a U across its arms gives two pieces.
        let u = Polygon::new(vec![
            v(0.0, 0.0),
            v(3.0, 0.0),
            v(3.0, 3.0),
            v(2.0, 3.0),
            v(2.0, 1.0),
            v(1.0, 1.0),
            v(1.0, 3.0),
            v(0.0, 3.0),
        ]);
        let top = u.clip_range(1, 2.0, 3.0);
        assert_eq!(top.len(), 2);
        assert!(close(total_area(&top), 2.0, 1e-5));
        // A hole is kept where the slab contains it.
        let mut holed = Polygon::rect(6.0, 6.0);
        holed.holes.push(vec![v(2.0, 2.0), v(2.0, 4.0), v(4.0, 4.0), v(4.0, 2.0)]);
        let mid = holed.clip_range(1, 1.0, 5.0);
        assert_eq!(mid.len(), 1);
        assert_eq!(mid[0].holes.len(), 1);
        assert!(close(mid[0].area(), 20.0, 1e-5));
        check_tiling(&holed, 0, &[0.0, 1.0, 3.0, 3.5, 6.0]);
    }

    #[test]
    fn clip_range_random_polygons_sum_to_whole() {
        let mut rng = Lcg(7);
        for _ in 0..300 {
            let p = random_convex(&mut rng);
            if p.is_empty() {
                continue;
            }
            let axis = (rng.next() * 2.0) as usize;
            let (lo, hi) = p.bounds();
            let mut cuts: Vec<f32> = (0..4).map(|_| rng.range(lo[axis], hi[axis])).collect();
            cuts.push(lo[axis] - 0.5);
            cuts.push(hi[axis] + 0.5);
            cuts.sort_by(f32::total_cmp);
            check_tiling(&p, axis, &cuts);
        }
        for _ in 0..100 {
            let p = random_star(&mut rng);
            let axis = (rng.next() * 2.0) as usize;
            let cuts = [-7.0, rng.range(-6.0, -1.0), rng.range(-1.0, 1.0), rng.range(1.0, 6.0), 7.0];
            check_tiling(&p, axis, &cuts);
        }
    }

    #[test]
    fn clip_wedge_splits_circle_evenly() {
        let c = Polygon::regular(64, 5.0);
        let whole = c.area();
        let mut sum = 0.0;
        for i in 0..8 {
            let from = i as f32 * 45.0 - 22.5;
            let pieces = c.clip_wedge(Vec2::ZERO, from, from + 45.0);
            assert_eq!(pieces.len(), 1);
            assert_clean(&pieces[0]);
            let a = pieces[0].area();
            assert!(close(a, whole / 8.0, 1e-4), "wedge {i}: {a} vs {}", whole / 8.0);
            sum += a;
        }
        assert!(close(sum, whole, 1e-5));
        // Wedge 0 is centred on +z, wedge 2 on +x (rotation sense of r(0, a, 0)).
        let w0 = &c.clip_wedge(Vec2::ZERO, -22.5, 22.5)[0];
        assert!(w0.centroid().y > 2.0 && w0.centroid().x.abs() < 1e-4);
        let w2 = &c.clip_wedge(Vec2::ZERO, 67.5, 112.5)[0];
        assert!(w2.centroid().x > 2.0 && w2.centroid().y.abs() < 1e-4);
        // Spans beyond 180° and the full turn.
        let big = c.clip_wedge(Vec2::ZERO, 0.0, 270.0);
        assert!(close(total_area(&big), whole * 0.75, 1e-4));
        assert_eq!(c.clip_wedge(Vec2::ZERO, 10.0, 370.0)[0].area(), whole);
    }

    #[test]
    fn clip_wedge_concave_and_off_centre() {
        let l = l_shape();
        let c = l.centroid();
        let mut sum = 0.0;
        for i in 0..6 {
            let from = i as f32 * 60.0;
            let pieces = l.clip_wedge(c, from, from + 60.0);
            pieces.iter().for_each(assert_clean);
            sum += total_area(&pieces);
        }
        assert!(close(sum, 12.0, 1e-4), "{sum}");
        // The convex fast path agrees with a boolean against the wedge as a triangle.
        let r = Polygon::rect(4.0, 4.0);
        let c = v(1.0, 1.0);
        let fast = r.clip_wedge(c, 30.0, 100.0);
        assert_eq!(fast.len(), 1);
        let dir = |a: f32| v(a.to_radians().sin(), a.to_radians().cos());
        let tri = Polygon::new(vec![c, c + dir(30.0) * 100.0, c + dir(100.0) * 100.0]);
        let slow = r.intersect(&tri);
        assert!(close(fast[0].area(), total_area(&slow), 1e-5));
        assert!(fast[0].contains(v(3.0, 2.0)) && !fast[0].contains(v(1.5, 3.0)));
    }

    #[test]
    fn offset_regular_octagon_stays_regular() {
        let r = 5.0f32;
        let oct = Polygon::regular(8, r);
        let apothem = r * (PI / 8.0).cos();
        let area_at = |a: f32| 8.0 * a * a * (PI / 8.0).tan();
        for d in [0.5f32, 1.0, 2.5, -1.0] {
            let inset = oct.offset(d);
            assert_eq!(inset.len(), 1, "d = {d}");
            let p = &inset[0];
            assert_clean(p);
            assert_eq!(p.outer.len(), 8);
            assert!(close(p.area(), area_at(apothem - d), 1e-4), "d = {d}");
            // Regular: every vertex at the same distance from the centre.
            let radius = (apothem - d) / (PI / 8.0).cos();
            for q in &p.outer {
                assert!(close(q.length(), radius, 1e-4));
            }
        }
        assert!(oct.offset(apothem + 0.01).is_empty());
        // The general (band) algorithm gives the same inset.
        let general = general_offset(&oct, 1.0);
        assert_eq!(general.len(), 1);
        assert!(close(general[0].area(), area_at(apothem - 1.0), 1e-4));
        assert_eq!(general[0].outer.len(), 8);
    }

    #[test]
    fn offset_concave_and_holes() {
        let l = l_shape();
        // Mitred inset of the L by 0.5: arms 1 wide → 3.5×1 + 1×2.5 overlap... exact:
        // the inset is the L with outer corners (0.5,0.5),(3.5,0.5),(3.5,1.5),(1.5,1.5),
        // (1.5,3.5),(0.5,3.5): area 3·1 + 1·2 = 5.
        let inset = l.offset(0.5);
        assert_eq!(inset.len(), 1);
        assert_clean(&inset[0]);
        assert!(close(inset[0].area(), 5.0, 1e-4), "{}", inset[0].area());
        assert_eq!(inset[0].outer.len(), 6);
        // Growing by 1: corners mitred, the reflex corner stays sharp: 6×6 minus 2×2 = 32.
        let grown = l.offset(-1.0);
        assert_eq!(grown.len(), 1);
        assert!(close(grown[0].area(), 32.0, 1e-4), "{}", grown[0].area());
        // An inset wider than the arms vanishes.
        assert!(l.offset(1.01).is_empty());
        // A square ring: the hole grows as the polygon shrinks.
        let ring = Polygon::with_holes(
            Polygon::rect(6.0, 6.0).outer,
            vec![vec![v(2.0, 2.0), v(2.0, 4.0), v(4.0, 4.0), v(4.0, 2.0)]],
        );
        let thin = ring.offset(0.5);
        assert_eq!(thin.len(), 1);
        assert_eq!(thin[0].holes.len(), 1);
        assert!(close(thin[0].area(), 25.0 - 9.0, 1e-4));
    }

    #[test]
    fn border_is_ring_around_inset() {
        let oct = Polygon::regular(8, 5.0);
        let b = oct.border(1.0);
        assert_eq!(b.len(), 1);
        assert_clean(&b[0]);
        assert_eq!(b[0].holes.len(), 1);
        let inset_area = oct.offset(1.0)[0].area();
        assert!(close(b[0].area(), oct.area() - inset_area, 1e-4));
        // Concave: general path.
        let lb = l_shape().border(0.5);
        assert!(close(total_area(&lb), 12.0 - 5.0, 1e-4));
        // A border wider than the polygon is the whole polygon.
        assert!(close(total_area(&Polygon::rect(1.0, 1.0).border(2.0)), 1.0, 1e-6));
        // Outward border: a frame 1 wide around a 2 × 2 square (mitred): 16 − 4.
        assert!(close(total_area(&Polygon::rect(2.0, 2.0).border(-1.0)), 12.0, 1e-4));
    }

    #[test]
    fn subtract_pool_from_ground_gives_gutter() {
        let ground = Polygon::regular(8, 5.0);
        let pool = Polygon::regular(16, 3.0);
        let gutter = ground.subtract(&pool);
        assert_eq!(gutter.len(), 1);
        assert_clean(&gutter[0]);
        assert_eq!(gutter[0].holes.len(), 1);
        assert_eq!(gutter[0].outer.len(), 8);
        assert_eq!(gutter[0].holes[0].len(), 16);
        assert!(close(gutter[0].area(), ground.area() - pool.area(), 1e-4));
        assert!(!gutter[0].contains(Vec2::ZERO));
        assert!(gutter[0].contains(v(0.0, 4.0)));
    }

    #[test]
    fn union_and_intersect() {
        let a = Polygon::rect(2.0, 2.0);
        let b = Polygon::rect(2.0, 2.0).translated(v(1.0, 1.0));
        let u = a.union(&b);
        assert_eq!(u.len(), 1);
        assert_clean(&u[0]);
        assert!(close(u[0].area(), 7.0, 1e-5));
        let i = a.intersect(&b);
        assert_eq!(i.len(), 1);
        assert!(close(i[0].area(), 1.0, 1e-5));
        let far = Polygon::rect(1.0, 1.0).translated(v(10.0, 0.0));
        assert_eq!(a.union(&far).len(), 2);
        assert!(a.intersect(&far).is_empty());
        assert_eq!(a.subtract(&far), vec![a.clone()]);
        let all = union_all(&[a.clone(), b.clone(), far.clone()]);
        assert!(close(total_area(&all), 8.0, 1e-5));
        assert!(a.subtract_all(std::slice::from_ref(&a)).is_empty());
    }

    /// Distance from `p` to the segment `a`–`b`.
    fn seg_dist(p: Vec2, a: Vec2, b: Vec2) -> f32 {
        let e = b - a;
        let t = ((p - a).dot(e) / e.length_squared()).clamp(0.0, 1.0);
        p.distance(a + e * t)
    }

    fn boundary_dist(poly: &Polygon, p: Vec2) -> f32 {
        std::iter::once(&poly.outer)
            .chain(&poly.holes)
            .flat_map(|r| (0..r.len()).map(move |i| (r[i], r[(i + 1) % r.len()])))
            .map(|(a, b)| seg_dist(p, a, b))
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn offset_random_concave_keeps_distance() {
        let mut rng = Lcg(11);
        for _ in 0..150 {
            let p = random_star(&mut rng);
            let d = rng.range(0.05, 1.0);
            let inset = p.offset(d);
            let a: f32 = total_area(&inset);
            assert!(a < p.area());
            for q in &inset {
                assert_clean(q);
                // Inside the polygon, and every corner at least d from its boundary.
                assert!(close(total_area(&q.intersect(&p)), q.area(), 1e-4));
                for c in q.outer.iter().chain(q.holes.iter().flatten()) {
                    assert!(boundary_dist(&p, *c) > d * (1.0 - 1e-3), "corner too close");
                }
            }
            let grown = p.offset(-d);
            assert_eq!(grown.len(), 1);
            assert_clean(&grown[0]);
            assert!(total_area(&p.subtract(&grown[0])) < 1e-4 * p.area());
            for c in &grown[0].outer {
                assert!(boundary_dist(&p, *c) > d * (1.0 - 1e-3), "corner too close");
            }
            // Inset and border tile the polygon.
            let border = p.border(d);
            assert!(close(total_area(&border) + a, p.area(), 1e-4));
        }
    }

    #[test]
    fn subtract_can_split() {
        let r = Polygon::rect(5.0, 2.0);
        let bar = Polygon::rect(1.0, 4.0).translated(v(2.0, -1.0));
        let parts = r.subtract(&bar);
        assert_eq!(parts.len(), 2);
        parts.iter().for_each(assert_clean);
        assert!(close(total_area(&parts), 8.0, 1e-5));
    }

    #[test]
    fn garbage_never_panics_and_results_stay_clean() {
        let mut rng = Lcg(3);
        let ring = |rng: &mut Lcg, scale: f32| -> Vec<Vec2> {
            let n = (rng.next() * 9.0) as usize;
            let mut r: Vec<Vec2> = (0..n).map(|_| v(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * scale).collect();
            if n > 2 && rng.next() < 0.3 {
                r[1] = r[0]; // duplicate
            }
            r
        };
        let ok = |ps: &[Polygon]| {
            for p in ps {
                assert!(p.outer.len() >= 3 && ring_signed_area(&p.outer) > 0.0);
                assert!(p.holes.iter().all(|h| ring_signed_area(h) < 0.0));
                assert!(p.outer.iter().chain(p.holes.iter().flatten()).all(|q| q.is_finite()));
            }
        };
        for k in 0..400 {
            let scale = [1e-3f32, 1.0, 50.0, 1e4][k % 4];
            let mut p = Polygon::new(ring(&mut rng, scale));
            if rng.next() < 0.3 {
                p.holes.push(ring(&mut rng, scale * 0.3));
            }
            let other = Polygon::new(ring(&mut rng, scale));
            let (lo, hi) = (rng.range(-1.0, 1.0) * scale, rng.range(-1.0, 1.0) * scale);
            // Self-intersections count as the booleans resolve them.
            // (or, for a range covering all, as the unresolved shoelace area).
            let whole = total_area(&union_all(std::slice::from_ref(&p))).max(p.normalized().area());
            let pieces = p.clip_range(k % 2, lo, hi);
            ok(&pieces);
            assert!(
                total_area(&pieces) <= whole * 1.001 + 1e-6 * scale * scale,
                "{p:?} axis {} [{lo}, {hi}]: {pieces:?} {} > {whole}",
                k % 2,
                total_area(&pieces)
            );
            ok(&p.clip_wedge(v(lo, hi), lo * 100.0, hi * 100.0));
            ok(&p.offset(lo * 0.1));
            ok(&p.border(hi * 0.1));
            ok(&p.subtract(&other));
            ok(&p.union(&other));
            ok(&p.intersect(&other));
            let n = p.normalized();
            ok(std::slice::from_ref(&n).split_at(usize::from(!n.outer.is_empty())).0);
            let (pts, idx) = p.triangulate();
            assert!(idx.iter().all(|&i| (i as usize) < pts.len()));
            let _ = (p.centroid(), p.contains(v(lo, hi)), p.is_empty(), p.is_convex());
        }
    }

    #[test]
    fn huge_coordinates_do_not_panic() {
        let big = Polygon::new(vec![v(-3e38, -3e38), v(3e38, -3e38), v(3e38, 3e38), v(-3e38, 3e38)]);
        let l = l_shape().scaled(Vec2::splat(1e37));
        for p in [big, l] {
            let _ = p.clip_range(0, -1.0, 1.0);
            let _ = p.clip_wedge(v(1e38, 0.0), 0.0, 200.0);
            let _ = p.offset(1e38);
            let _ = p.offset(-1e38);
            let _ = p.border(1e37);
            let _ = p.subtract(&Polygon::rect(1.0, 1.0));
            let _ = p.union(&Polygon::rect(1e38, 1.0));
            let _ = (p.triangulate(), p.centroid(), p.area(), p.normalized());
        }
    }

    #[test]
    fn contains_and_edges() {
        let l = l_shape();
        assert!(l.contains(v(1.0, 3.0)));
        assert!(!l.contains(v(3.0, 3.0)));
        let edges: Vec<_> = l.edges().collect();
        assert_eq!(edges.len(), 6);
        assert_eq!(edges[5], (v(0.0, 4.0), v(0.0, 0.0)));
        let perimeter: f32 = l.edges().map(|(a, b)| a.distance(b)).sum();
        assert_eq!(perimeter, 16.0);
        assert!(!l.is_convex() && Polygon::rect(1.0, 2.0).is_convex());
        let mut cw = Polygon::rect(1.0, 2.0);
        cw.outer.reverse();
        assert!(cw.is_convex());
    }
}
