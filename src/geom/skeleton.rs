//! The straight skeleton of a simple polygon (its outer ring), the geometry under hip and
//! gable roofs on any footprint, convex or concave. Every edge moves inward at unit speed,
//! staying parallel to itself; corners slide along the bisectors of their edges; an edge
//! whose corners meet disappears (an *edge event*) and a reflex corner that reaches another
//! edge cuts the wavefront in two (a *split event*). The trace of the corners is the
//! skeleton, and the region each input edge sweeps is its face: a roof plane whose height
//! at a point is the time the wavefront took to reach it.
//!
//! The simulation is kinetic and global: it finds the earliest event over the whole
//! wavefront, advances every corner to it, applies it, and repeats. That is O(n²) per
//! split search but robust and simple, which suits building footprints (tens of corners);
//! callers bound the corner count ([`MAX_CONCAVE_POINTS`]). Events within a tolerance of
//! one another at the same place share one node, so a square meets in one apex and the
//! faces of a regular polygon in one centre. No crate was used: the only Rust straight
//! skeleton on crates.io works on an `i16` lattice and is GPL-licensed.
//!
//! Holes are not part of the skeleton (a roof covers them, as `roof_pyramid` does).

use glam::{DVec2, Vec2};

/// Most corners of a concave footprint a skeleton is computed for: the split search is
/// O(reflex × corners) per event, so this bounds one roof's work (about 10⁸ steps).
/// Convex footprints have no split events and may have up to `ngon`'s limit.
pub const MAX_CONCAVE_POINTS: usize = 512;

/// A straight skeleton: its nodes and the face of every input edge.
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    /// Node positions (2D) and times (the inward distance travelled). Nodes `0..n` are the
    /// input corners, at time 0.
    pub nodes: Vec<(Vec2, f32)>,
    /// For input edge `i` (corner `i` to corner `i + 1`), its face as node ids,
    /// counter-clockwise, starting with `i` and `i + 1`.
    pub faces: Vec<Vec<u32>>,
}

impl Skeleton {
    /// The latest time of any node: the roof's height at 45°.
    #[cfg(test)] // what the tests check the roof height with
    pub fn max_time(&self) -> f32 {
        self.nodes.iter().map(|n| n.1).fold(0.0, f32::max)
    }
}

#[derive(Debug, Clone, Copy)]
struct Corner {
    pos: DVec2,
    vel: DVec2,
    /// The input edge before the corner (arriving) and after it (leaving).
    l: usize,
    r: usize,
    /// The node the corner started from.
    origin: u32,
}

enum Event {
    Edge { lp: usize, i: usize },
    Split { lp: usize, i: usize, j: usize },
}

struct Wave {
    /// Unit direction and inward unit normal of each input edge, and its line's offset
    /// (`n · x = c + t` at time `t`).
    dir: Vec<DVec2>,
    nrm: Vec<DVec2>,
    c: Vec<f64>,
    loops: Vec<Vec<Corner>>,
    nodes: Vec<(DVec2, f64)>,
    /// (node, node, the input edges on either side).
    arcs: Vec<(u32, u32, usize, usize)>,
    t: f64,
    eps: f64,
}

impl Wave {
    fn velocity(&self, l: usize, r: usize) -> DVec2 {
        let (a, b) = (self.nrm[l], self.nrm[r]);
        let d = 1.0 + a.dot(b);
        if d < 1e-9 {
            // Edges facing each other at zero width: the corner is a spike tip that its
            // neighbours collapse onto at once.
            return DVec2::ZERO;
        }
        (a + b) / d
    }

    fn node(&mut self, p: DVec2) -> u32 {
        let (t, eps) = (self.t, self.eps);
        if let Some(k) = self.nodes.iter().rposition(|(q, s)| (s - t).abs() <= eps && q.distance(p) <= eps) {
            return k as u32;
        }
        self.nodes.push((p, t));
        (self.nodes.len() - 1) as u32
    }

    fn arc(&mut self, a: u32, b: u32, l: usize, r: usize) {
        if a != b {
            self.arcs.push((a, b, l, r));
        }
    }

    fn corner(&self, pos: DVec2, l: usize, r: usize, origin: u32) -> Corner {
        Corner { pos, vel: self.velocity(l, r), l, r, origin }
    }

    fn is_reflex(&self, v: &Corner) -> bool {
        self.dir[v.l].perp_dot(self.dir[v.r]) < -1e-12
    }

    /// The earliest event after now, as (delay, event).
    fn next_event(&self) -> Option<(f64, Event)> {
        let mut best: Option<(f64, Event)> = None;
        let better = |tau: f64, best: &Option<(f64, Event)>| best.as_ref().is_none_or(|b| tau < b.0);
        for (lp, ring) in self.loops.iter().enumerate() {
            let m = ring.len();
            for i in 0..m {
                let (a, b) = (&ring[i], &ring[(i + 1) % m]);
                let d = self.dir[a.r];
                let closing = d.dot(a.vel - b.vel);
                if closing > 1e-12 {
                    let tau = (d.dot(b.pos - a.pos) / closing).max(0.0);
                    if better(tau, &best) {
                        best = Some((tau, Event::Edge { lp, i }));
                    }
                }
            }
            for i in 0..m {
                let v = &ring[i];
                if !self.is_reflex(v) {
                    continue;
                }
                for j in 0..m {
                    if j == i || (j + 1) % m == i {
                        continue;
                    }
                    let (a, b) = (&ring[j], &ring[(j + 1) % m]);
                    let e = a.r;
                    let rate = 1.0 - self.nrm[e].dot(v.vel);
                    let gap = self.nrm[e].dot(v.pos) - (self.c[e] + self.t);
                    if rate <= 1e-12 || gap < -self.eps {
                        continue;
                    }
                    let tau = gap.max(0.0) / rate;
                    if !better(tau, &best) {
                        continue;
                    }
                    let x = v.pos + v.vel * tau;
                    let (pa, pb) = (a.pos + a.vel * tau, b.pos + b.vel * tau);
                    let s = self.dir[e].dot(x - pa);
                    let len = self.dir[e].dot(pb - pa);
                    if s >= -self.eps && s <= len + self.eps {
                        best = Some((tau, Event::Split { lp, i, j }));
                    }
                }
            }
        }
        best
    }

    fn advance(&mut self, tau: f64) {
        self.t += tau;
        for ring in &mut self.loops {
            for v in ring.iter_mut() {
                v.pos += v.vel * tau;
            }
        }
    }

    fn edge_event(&mut self, lp: usize, i: usize) {
        let mut ring = std::mem::take(&mut self.loops[lp]);
        let j = (i + 1) % ring.len();
        let (a, b) = (ring[i], ring[j]);
        let q = self.node((a.pos + b.pos) * 0.5);
        self.arc(a.origin, q, a.l, a.r);
        self.arc(b.origin, q, b.l, b.r);
        let qp = self.nodes[q as usize].0;
        ring[i] = self.corner(qp, a.l, b.r, q);
        ring.remove(j);
        self.settle(lp, ring);
    }

    fn split_event(&mut self, lp: usize, i: usize, j: usize) {
        let ring = std::mem::take(&mut self.loops[lp]);
        let m = ring.len();
        let v = ring[i];
        let e = ring[j].r;
        let q = self.node(v.pos);
        self.arc(v.origin, q, v.l, v.r);
        let qp = self.nodes[q as usize].0;
        // One side: v (now between its left edge and e), then the corners after the hit
        // edge up to the one before v; the other: v (between e and its right edge), then
        // the corners after v up to the hit edge's start.
        let mut a = vec![self.corner(qp, v.l, e, q)];
        let mut k = (j + 1) % m;
        while k != i {
            a.push(ring[k]);
            k = (k + 1) % m;
        }
        let mut b = vec![self.corner(qp, e, v.r, q)];
        let mut k = (i + 1) % m;
        while k != (j + 1) % m {
            b.push(ring[k]);
            k = (k + 1) % m;
        }
        self.settle(lp, a);
        self.loops.push(Vec::new());
        let last = self.loops.len() - 1;
        self.settle(last, b);
    }

    /// Puts a loop back, or closes it when fewer than three corners are left: two corners
    /// are the ends of a ridge between two parallel edges.
    fn settle(&mut self, lp: usize, ring: Vec<Corner>) {
        if ring.len() >= 3 {
            self.loops[lp] = ring;
            return;
        }
        let ends: Vec<u32> = ring.iter().map(|v| self.node(v.pos)).collect();
        for (v, &n) in ring.iter().zip(&ends) {
            self.arc(v.origin, n, v.l, v.r);
        }
        if let [a, b] = ends[..] {
            self.arc(a, b, ring[0].l, ring[0].r);
        }
    }
}

/// The straight skeleton of a simple counter-clockwise ring (positive signed area in its
/// own 2D coordinates, without repeated or collinear points), or `None` when the ring is
/// degenerate or the simulation does not come out as a partition of the polygon.
pub fn skeleton(ring: &[Vec2]) -> Option<Skeleton> {
    let n = ring.len();
    if n < 3 || crate::geom::polygon::ring_signed_area(ring) <= 0.0 {
        return None;
    }
    let pts: Vec<DVec2> = ring.iter().map(|p| p.as_dvec2()).collect();
    let (lo, hi) = pts.iter().fold((pts[0], pts[0]), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let scale = (hi - lo).max_element();
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    let mut dir = Vec::with_capacity(n);
    for i in 0..n {
        dir.push((pts[(i + 1) % n] - pts[i]).try_normalize()?);
    }
    let nrm: Vec<DVec2> = dir.iter().map(|d| d.perp()).collect();
    let c = (0..n).map(|i| nrm[i].dot(pts[i])).collect();
    let mut w = Wave {
        dir,
        nrm,
        c,
        loops: Vec::new(),
        nodes: pts.iter().map(|p| (*p, 0.0)).collect(),
        arcs: Vec::new(),
        t: 0.0,
        eps: 1e-5 * scale,
    };
    let first: Vec<Corner> = (0..n).map(|i| w.corner(pts[i], (i + n - 1) % n, i, i as u32)).collect();
    w.loops.push(first);
    // Each event removes a corner or a reflex corner; a few more for the ties.
    for _ in 0..4 * n + 16 {
        w.loops.retain(|l| !l.is_empty());
        if w.loops.is_empty() {
            break;
        }
        let (tau, ev) = w.next_event()?;
        w.advance(tau);
        match ev {
            Event::Edge { lp, i } => w.edge_event(lp, i),
            Event::Split { lp, i, j } => w.split_event(lp, i, j),
        }
    }
    w.loops.retain(|l| !l.is_empty());
    if !w.loops.is_empty() {
        return None;
    }
    let mut faces = (0..n).map(|e| face(&w.arcs, e, n)).collect::<Option<Vec<_>>>()?;
    snap(&w.nodes, &mut faces, 1e-4 * scale);
    let sk = Skeleton { nodes: w.nodes.iter().map(|(p, t)| (p.as_vec2(), *t as f32)).collect(), faces };
    // The faces must tile the polygon: a failed simulation shows here, not as a torn roof.
    let total: f64 = sk.faces.iter().map(|f| ring_area(&sk, f)).sum();
    let want = crate::geom::polygon::ring_signed_area(ring) as f64;
    ((total - want).abs() <= 1e-4 * want).then_some(sk)
}

/// Nodes within `tol` of an earlier node (in position and time) become that node in every
/// face, and a face drops the repeats that leaves: near-simultaneous events would
/// otherwise leave slivers too thin to triangulate. Faces share node ids, so they stay
/// matched edge for edge.
fn snap(nodes: &[(DVec2, f64)], faces: &mut [Vec<u32>], tol: f64) {
    let mut to: Vec<u32> = (0..nodes.len() as u32).collect();
    for i in 0..nodes.len() {
        let (p, t) = nodes[i];
        if let Some(j) =
            (0..i).find(|&j| to[j] == j as u32 && nodes[j].0.distance(p) <= tol && (nodes[j].1 - t).abs() <= tol)
        {
            to[i] = j as u32;
        }
    }
    for f in faces.iter_mut() {
        for k in f.iter_mut() {
            *k = to[*k as usize];
        }
        f.dedup();
        while f.len() > 1 && f.first() == f.last() {
            f.pop();
        }
    }
}

fn ring_area(sk: &Skeleton, f: &[u32]) -> f64 {
    let pts: Vec<Vec2> = f.iter().map(|&k| sk.nodes[k as usize].0).collect();
    crate::geom::polygon::ring_signed_area(&pts) as f64
}

/// Walks the arcs bordering edge `e`'s face from its end corner back to its start.
fn face(arcs: &[(u32, u32, usize, usize)], e: usize, n: usize) -> Option<Vec<u32>> {
    let (start, end) = (e as u32, ((e + 1) % n) as u32);
    let mine: Vec<(u32, u32)> = arcs.iter().filter(|a| a.2 == e || a.3 == e).map(|a| (a.0, a.1)).collect();
    let mut out = vec![start, end];
    let mut cur = end;
    let mut used = vec![false; mine.len()];
    while cur != start {
        let k = (0..mine.len()).find(|&k| !used[k] && (mine[k].0 == cur || mine[k].1 == cur))?;
        used[k] = true;
        let next = if mine[k].0 == cur { mine[k].1 } else { mine[k].0 };
        cur = next;
        if cur != start {
            if out.len() > mine.len() + 2 {
                return None;
            }
            out.push(cur);
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(pts: &[(f32, f32)]) -> Vec<Vec2> {
        pts.iter().map(|&(x, z)| Vec2::new(x, z)).collect()
    }

    fn check(sk: &Skeleton, r: &[Vec2]) {
        assert_eq!(sk.faces.len(), r.len());
        for (e, f) in sk.faces.iter().enumerate() {
            assert!(f.len() >= 3, "face {e} has {} nodes", f.len());
            assert!(ring_area(sk, f) > 0.0, "face {e} is not counter-clockwise: {f:?}");
            // Every node of a face lies at its time's distance from the face's edge line.
            let (a, b) = (r[e], r[(e + 1) % r.len()]);
            let n = (b - a).normalize().perp();
            for &k in f {
                let (p, t) = sk.nodes[k as usize];
                assert!((n.dot(p - a) - t).abs() < 1e-4, "face {e} node {k}: {p} at time {t}");
            }
        }
    }

    #[test]
    fn rectangle_has_a_ridge_of_length_w_minus_l() {
        let r = ring(&[(0.0, 0.0), (6.0, 0.0), (6.0, 2.0), (0.0, 2.0)]);
        let sk = skeleton(&r).unwrap();
        check(&sk, &r);
        assert_eq!(sk.nodes.len(), 6);
        assert!((sk.max_time() - 1.0).abs() < 1e-6);
        assert_eq!(sk.faces[0].len(), 4);
        assert_eq!(sk.faces[1].len(), 3);
        let ridge: Vec<Vec2> = sk.nodes[4..].iter().map(|n| n.0).collect();
        assert!((ridge[0].distance(ridge[1]) - 4.0).abs() < 1e-5, "{ridge:?}");
    }

    #[test]
    fn square_and_regular_polygon_meet_in_one_apex() {
        let r = ring(&[(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)]);
        let sk = skeleton(&r).unwrap();
        check(&sk, &r);
        assert_eq!(sk.nodes.len(), 5);
        assert!(sk.faces.iter().all(|f| f.len() == 3));
        assert!(sk.nodes[4].0.distance(Vec2::splat(2.0)) < 1e-5);
        let oct = crate::geom::Polygon::regular(8, 5.0).outer;
        let sk = skeleton(&oct).unwrap();
        check(&sk, &oct);
        assert_eq!(sk.nodes.len(), 9);
    }

    #[test]
    fn l_t_and_u_shapes() {
        let l = ring(&[(0.0, 0.0), (6.0, 0.0), (6.0, 2.0), (2.0, 2.0), (2.0, 6.0), (0.0, 6.0)]);
        let sk = skeleton(&l).unwrap();
        check(&sk, &l);
        assert!((sk.max_time() - 1.0).abs() < 1e-5);
        // The reflex corner's arc runs to (1, 1), where the two wings' ridges meet.
        assert!(sk.nodes.iter().any(|n| n.0.distance(Vec2::new(1.0, 1.0)) < 1e-5));
        let t =
            ring(&[(0.0, 0.0), (2.0, 0.0), (2.0, 4.0), (5.0, 4.0), (5.0, 6.0), (-3.0, 6.0), (-3.0, 4.0), (0.0, 4.0)]);
        check(&skeleton(&t).unwrap(), &t);
        let u = ring(&[(0.0, 0.0), (6.0, 0.0), (6.0, 5.0), (4.0, 5.0), (4.0, 2.0), (2.0, 2.0), (2.0, 5.0), (0.0, 5.0)]);
        let sk = skeleton(&u).unwrap();
        check(&sk, &u);
        assert!((sk.max_time() - 1.0).abs() < 1e-5);
    }

    #[test]
    fn a_notched_rectangle_splits_its_wavefront() {
        // A deep V notch in a long side: the notch's corner hits the far edge.
        let r = ring(&[(0.0, 0.0), (10.0, 0.0), (10.0, 4.0), (5.5, 4.0), (5.0, 1.0), (4.5, 4.0), (0.0, 4.0)]);
        let sk = skeleton(&r).unwrap();
        check(&sk, &r);
    }

    #[test]
    fn degenerate_rings_have_no_skeleton() {
        assert!(skeleton(&[]).is_none());
        assert!(skeleton(&ring(&[(0.0, 0.0), (1.0, 0.0)])).is_none());
        // Clockwise.
        assert!(skeleton(&ring(&[(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0)])).is_none());
        assert!(skeleton(&ring(&[(0.0, 0.0), (f32::NAN, 0.0), (1.0, 1.0)])).is_none());
    }
}
