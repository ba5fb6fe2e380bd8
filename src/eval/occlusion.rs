//! Occlusion queries — CGA's `inside()`, `overlaps()`, `touches()` — answered against the
//! closed shapes of a first derivation (docs/language.md, "Occlusion queries").
//!
//! The first pass derives the model with every query false; its tree is kept, and each of
//! its shapes whose geometry is a closed surface (as its rule left it, not removed by
//! `NIL`) becomes an occluder: its world-space triangles, indexed by their bounds in an
//! R-tree (`rstar`). The second pass asks the queries. A query samples the current
//! shape's geometry at fixed points inside each of its triangles and classifies each
//! sample against a candidate occluder: on its surface (within [`TOLERANCE`]), inside it
//! (winding number) or outside. Every answer is a function of the first pass's tree and
//! the current shape, never of the order shapes are derived in, so it is the same on any
//! thread count.

use super::query::{geometry_mesh, QUERY_CREASE_DEG, QUERY_RINGS, QUERY_SEGMENTS};
use super::tree::{flags, Geom, Scope, ShapeTree};
use crate::diag::Diagnostic;
use crate::geom::Mesh;
use crate::lang::codes::Code;
use crate::lang::ops::Occlusion;
use crate::span::Span;
use glam::DVec3;
use rstar::primitives::{GeomWithData, Rectangle};
use rstar::{RTree, AABB};

/// How far from an occluder's surface a point still lies on it: 1 mm.
pub const TOLERANCE: f64 = 1e-3;

/// Each triangle of the current shape is cut into `LATTICE`² equal triangles; their
/// centres are the samples (none on the triangle's edges, so shapes that meet only along
/// an edge do not touch).
const LATTICE: usize = 4;

/// A pass-1 node marking a current shape that pass 1 did not make: its nearest ancestor
/// that pass 1 made, with this bit set.
pub const DIVERGED: u32 = 1 << 31;

/// No pass-1 node: the derivation has no occluders.
pub const NO_TWIN: u32 = u32::MAX;

type Entry = GeomWithData<Rectangle<[f64; 3]>, u32>;

/// One closed occluder: the pass-1 node and its world triangles.
struct Solid {
    node: u32,
    tris: Vec<[DVec3; 3]>,
    /// The triangles' bounds grown by the tolerance: a sample outside is outside.
    lo: DVec3,
    hi: DVec3,
}

impl Solid {
    fn new(node: u32, tris: Vec<[DVec3; 3]>) -> Solid {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in tris.iter().flatten() {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let t = DVec3::splat(TOLERANCE);
        Solid { node, tris, lo: lo - t, hi: hi + t }
    }

    /// Where `p` lies against it.
    fn side(&self, p: DVec3) -> Side {
        if p.cmplt(self.lo).any() || p.cmpgt(self.hi).any() {
            return Side::Outside;
        }
        side(p, &self.tris)
    }
}

/// Where a sample lies against a solid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Outside,
    Surface,
    Inside,
}

/// The occluders of a derivation: the first pass's tree, its closed shapes and their index.
pub struct Occluders {
    tree: ShapeTree,
    solids: Vec<Solid>,
    index: RTree<Entry>,
}

/// A shape's geometry as world-space triangles, in f64; an asset counts as its scope box
/// (the derivation does not read assets).
fn world_mesh(tree: &ShapeTree, geom: &Geom, scope: &Scope) -> Result<(Mesh, Vec<[DVec3; 3]>), String> {
    let g = match geom {
        Geom::Asset(..) => Geom::Cuboid,
        g => *g,
    };
    let m = geometry_mesh(tree, &g, scope.size, QUERY_SEGMENTS, QUERY_RINGS, QUERY_CREASE_DEG)?;
    let w: Vec<DVec3> = m.positions.iter().map(|&p| scope.to_world(p).as_dvec3()).collect();
    let tris = m.indices.chunks_exact(3).map(|t| [w[t[0] as usize], w[t[1] as usize], w[t[2] as usize]]).collect();
    Ok((m, tris))
}

fn is_closed(m: &Mesh) -> bool {
    !m.is_empty() && m.open_edges() == 0
}

/// The bounds of triangles, grown by the tolerance.
fn bounds(tris: &[[DVec3; 3]]) -> Option<AABB<[f64; 3]>> {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for p in tris.iter().flatten() {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let t = DVec3::splat(TOLERANCE);
    (lo.x <= hi.x).then(|| AABB::from_corners((lo - t).to_array(), (hi + t).to_array()))
}

impl Occluders {
    /// The occluders of a first-pass tree: every shape not removed by `NIL` whose geometry
    /// is closed. Fails when their triangles would hold more than `max_memory` bytes.
    pub fn new(tree: ShapeTree, max_memory: usize) -> Result<Occluders, String> {
        use rayon::prelude::*;
        use std::sync::atomic::{AtomicUsize, Ordering};
        // Counted as they are made, so that too many stop the making, not only its result.
        let held = AtomicUsize::new(0);
        let solids: Vec<Solid> = (0..tree.nodes.len() as u32)
            .into_par_iter()
            .with_min_len(1024)
            .filter_map(|id| {
                let n = &tree.nodes[id as usize];
                let flat = matches!(n.geom, Geom::None | Geom::Poly { .. });
                if flat || n.flags & flags::DELETED != 0 || held.load(Ordering::Relaxed) > max_memory {
                    return None;
                }
                let (m, tris) = world_mesh(&tree, &n.geom, &n.scope).ok()?;
                held.fetch_add(tris.len() * std::mem::size_of::<[DVec3; 3]>(), Ordering::Relaxed);
                is_closed(&m).then(|| Solid::new(id, tris))
            })
            .collect();
        if held.load(Ordering::Relaxed) > max_memory {
            return Err(format!(
                "the occluders of the occlusion queries need more than {} of memory",
                super::budget::fmt_bytes(max_memory)
            ));
        }
        let entries = solids
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.tris.is_empty())
            .map(|(i, s)| Entry::new(Rectangle::from_corners(s.lo.to_array(), s.hi.to_array()), i as u32))
            .collect();
        Ok(Occluders { tree, solids, index: RTree::bulk_load(entries) })
    }

    /// The pass-1 node that a child of `parent` (a pass-1 node, maybe [`DIVERGED`]) made
    /// as its `ordinal`-th child, named `name`, stands for: the same child of the same
    /// node when pass 1 made one of that name there, else `parent` marked diverged.
    pub fn child_twin(&self, parent: u32, ordinal: u32, name: u32) -> u32 {
        if parent & DIVERGED != 0 {
            return parent;
        }
        let p = &self.tree.nodes[parent as usize];
        let id = p.first_child + ordinal;
        if ordinal < p.child_count && self.tree.nodes[id as usize].name == name {
            id
        } else {
            parent | DIVERGED
        }
    }

    /// True when pass-1 nodes `a` and `b` are one, or one is an ancestor of the other.
    fn related(&self, mut a: u32, mut b: u32) -> bool {
        let depth = |n: u32| self.tree.nodes[n as usize].depth;
        while depth(a) > depth(b) {
            a = self.tree.nodes[a as usize].parent;
        }
        while depth(b) > depth(a) {
            b = self.tree.nodes[b as usize].parent;
        }
        a == b
    }

    /// The answer to `q` (with `label`, if not empty) for a shape of `geom` in `scope`
    /// whose pass-1 node is `twin`, measured in the current tree `tree`. `charge` is
    /// called with the work of each occluder tested (samples × triangles), so the step
    /// budget bounds what queries cost; a geometry that cannot be measured is an error
    /// at `span`.
    pub fn query(
        &self,
        tree: &ShapeTree,
        (geom, scope): (&Geom, &Scope),
        twin: u32,
        (q, label): (Occlusion, Option<&str>),
        span: Span,
        charge: &mut dyn FnMut(u64) -> Result<(), Diagnostic>,
    ) -> Result<bool, Diagnostic> {
        let (mesh, tris) = world_mesh(tree, geom, scope).map_err(|m| Diagnostic::error(Code::Operation, span, m))?;
        let samples = samples(&tris);
        let Some(envelope) = bounds(&tris) else { return Ok(false) };
        if samples.is_empty() {
            return Ok(false);
        }
        let flat = matches!(geom, Geom::None | Geom::Poly { .. });
        let own = (q != Occlusion::Inside && !flat && is_closed(&mesh)).then_some(&tris);
        let key = twin & !DIVERGED;
        let label = label.filter(|l| !l.is_empty());
        for e in self.index.locate_in_envelope_intersecting(envelope) {
            let s = &self.solids[e.data as usize];
            let n = &self.tree.nodes[s.node as usize];
            if twin != NO_TWIN && self.related(key, s.node) {
                continue;
            }
            if label.is_some_and(|l| n.label == 0 || self.tree.symbols.name(n.label) != l) {
                continue;
            }
            charge(1 + (samples.len() * s.tris.len()) as u64 / 256)?;
            if meets(q, &samples, s, own) {
                return Ok(true);
            }
        }
        Ok(false)
    }
}

/// Whether the samples of a shape (and its own triangles when it is closed, for
/// "or vice versa") meet solid `s` as `q` asks.
fn meets(q: Occlusion, pts: &[DVec3], s: &Solid, own: Option<&Vec<[DVec3; 3]>>) -> bool {
    let mut surface = false;
    let mut inside = false;
    let mut outside = false;
    for &p in pts {
        match s.side(p) {
            Side::Inside => inside = true,
            Side::Surface => surface = true,
            Side::Outside => outside = true,
        }
        match q {
            Occlusion::Inside if outside => return false,
            Occlusion::Overlaps if inside => return true,
            Occlusion::Touches if inside || surface => return true,
            _ => {}
        }
    }
    match q {
        Occlusion::Inside => true,
        // The occluder partly inside the current (closed) shape.
        _ => own.is_some_and(|own| {
            let own = Solid::new(0, own.clone());
            samples(&s.tris).into_iter().any(|p| own.side(p) == Side::Inside)
        }),
    }
}

/// The sample points of triangles: the centres of the `LATTICE`² triangles each is cut
/// into; degenerate triangles have none.
fn samples(tris: &[[DVec3; 3]]) -> Vec<DVec3> {
    let n = LATTICE as f64;
    let mut out = Vec::with_capacity(tris.len() * LATTICE * LATTICE);
    for &[a, b, c] in tris {
        if (b - a).cross(c - a).length() <= 1e-12 {
            continue;
        }
        let at = |u: f64, v: f64| a + (b - a) * (u / n) + (c - a) * (v / n);
        for i in 0..LATTICE {
            for j in 0..LATTICE - i {
                let (u, v) = (i as f64, j as f64);
                out.push(at(u + 1.0 / 3.0, v + 1.0 / 3.0));
                if i + j + 1 < LATTICE {
                    out.push(at(u + 2.0 / 3.0, v + 2.0 / 3.0));
                }
            }
        }
    }
    out
}

/// Where `p` lies against the closed triangles `tris`: within [`TOLERANCE`] of one of
/// them is the surface; else inside when the winding number is not 0.
fn side(p: DVec3, tris: &[[DVec3; 3]]) -> Side {
    let mut solid_angle = 0.0;
    for t in tris {
        if closest_distance_sq(p, t) <= TOLERANCE * TOLERANCE {
            return Side::Surface;
        }
        solid_angle += signed_solid_angle(p, t);
    }
    // A closed surface subtends ±4π from inside and 0 from outside.
    if solid_angle.abs() > 2.0 * std::f64::consts::PI {
        Side::Inside
    } else {
        Side::Outside
    }
}

/// The solid angle triangle `t` subtends at `p`, signed by its winding (Van Oosterom and
/// Strackee's formula).
fn signed_solid_angle(p: DVec3, [a, b, c]: &[DVec3; 3]) -> f64 {
    let (a, b, c) = (*a - p, *b - p, *c - p);
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let num = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
    2.0 * num.atan2(den)
}

/// The squared distance from `p` to triangle `t` (Ericson, Real-Time Collision
/// Detection, 5.1.5: the closest point by the Voronoi region `p` is in).
fn closest_distance_sq(p: DVec3, [a, b, c]: &[DVec3; 3]) -> f64 {
    let (a, b, c) = (*a, *b, *c);
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    let closest = if d1 <= 0.0 && d2 <= 0.0 {
        a
    } else {
        let bp = p - b;
        let (d3, d4) = (ab.dot(bp), ac.dot(bp));
        let cp = p - c;
        let (d5, d6) = (ab.dot(cp), ac.dot(cp));
        let (vc, vb, va) = (d1 * d4 - d3 * d2, d5 * d2 - d1 * d6, d3 * d6 - d5 * d4);
        if d3 >= 0.0 && d4 <= d3 {
            b
        } else if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            a + ab * (d1 / (d1 - d3))
        } else if d6 >= 0.0 && d5 <= d6 {
            c
        } else if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            a + ac * (d2 / (d2 - d6))
        } else if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
            b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))
        } else {
            let denom = 1.0 / (va + vb + vc);
            a + ab * (vb * denom) + ac * (vc * denom)
        }
    };
    (p - closest).length_squared()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn cube(lo: DVec3, size: f64) -> Vec<[DVec3; 3]> {
        let m = crate::geom::prims::cuboid(Vec3::splat(size as f32));
        let w: Vec<DVec3> = m.positions.iter().map(|p| p.as_dvec3() + lo).collect();
        m.indices.chunks_exact(3).map(|t| [w[t[0] as usize], w[t[1] as usize], w[t[2] as usize]]).collect()
    }

    #[test]
    fn points_are_inside_on_or_outside_a_cube() {
        let c = cube(DVec3::ZERO, 2.0);
        assert_eq!(side(DVec3::splat(1.0), &c), Side::Inside);
        assert_eq!(side(DVec3::new(1.0, 2.0, 1.0), &c), Side::Surface);
        assert_eq!(side(DVec3::new(1.0, 2.0005, 1.0), &c), Side::Surface);
        assert_eq!(side(DVec3::new(1.0, 2.01, 1.0), &c), Side::Outside);
        assert_eq!(side(DVec3::new(5.0, 1.0, 1.0), &c), Side::Outside);
    }

    #[test]
    fn samples_lie_strictly_inside_their_triangle() {
        let t = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let s = samples(&[t]);
        assert_eq!(s.len(), LATTICE * LATTICE);
        assert!(s.iter().all(|p| p.x > 0.0 && p.y > 0.0 && p.x + p.y < 1.0 && p.z == 0.0));
        assert!(samples(&[[DVec3::ZERO, DVec3::X, DVec3::X * 2.0]]).is_empty());
    }

    #[test]
    fn a_cube_in_a_cube_overlaps_both_ways() {
        let big = Solid::new(0, cube(DVec3::ZERO, 4.0));
        let small = cube(DVec3::ONE, 1.0);
        let s = samples(&small);
        assert!(meets(Occlusion::Inside, &s, &big, Some(&small)));
        assert!(meets(Occlusion::Overlaps, &s, &big, Some(&small)));
        // The big one's surface is not inside the small one, but the small one is inside it.
        let small_solid = Solid::new(0, small.clone());
        let bs = samples(&big.tris);
        assert!(!meets(Occlusion::Inside, &bs, &small_solid, Some(&big.tris)));
        assert!(meets(Occlusion::Overlaps, &bs, &small_solid, Some(&big.tris)));
        assert!(!meets(Occlusion::Overlaps, &bs, &small_solid, None));
    }
}
