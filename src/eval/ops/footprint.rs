//! Reshaping a footprint in its plane: `subtract` cuts a centred hole shape out of it,
//! `offset` shrinks (or grows) it, or with a block hands its inside and border on;
//! `setback` cuts strips along chosen edges, `inner_rect` keeps the largest rectangle.

use super::{bad, cutter, finite, fit_flat, need_footprint, non_negative, normalize, Ctx, Frame, State};
use super::{CIRCLE_SEGMENTS, MAX_SIDES};
use crate::diag::Diagnostic;
use crate::eval::ir::*;
use crate::eval::tree::*;
use crate::geom::setback::{self as setback_geom, Edge, Facing};
use crate::geom::Polygon;
use crate::lang::codes::Code;
use crate::lang::names::Cutter;
use crate::lang::words::Selector;
use glam::{Mat3, Quat, Vec2, Vec3};

/// `subtract("ngon", n, r)`, `subtract("circle", r)`, `subtract("rect", w, d)`: the
/// largest piece of the footprint left after cutting the shape out of its centre.
pub(super) fn subtract<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let (poly, plane, round) = need_footprint(cx.tree(), st, op, "subtract")?;
    let kind = cutter(&a[0])?;
    let s = st.scope.size;
    let (w, h) = match plane {
        Plane::Xz => (s.x, s.z),
        Plane::Xy => (s.x, s.y),
    };
    let c = Vec2::new(w * 0.5, h * 0.5);
    // The compiler checked that as many numbers follow the shape as it takes.
    let cutter = match kind {
        Cutter::Ngon => {
            let n = cx.num(&a[1], st, &fr)?;
            if !(3.0..=MAX_SIDES as f64).contains(&n) {
                return Err(bad(a[1].span, format!("an ngon needs 3 to {MAX_SIDES} sides")));
            }
            Polygon::regular(n as usize, non_negative(cx.num(&a[2], st, &fr)?, a[2].span, "the radius")?)
        }
        Cutter::Circle => {
            Polygon::regular(CIRCLE_SEGMENTS as usize, non_negative(cx.num(&a[1], st, &fr)?, a[1].span, "the radius")?)
        }
        Cutter::Rect => {
            let rw = non_negative(cx.num(&a[1], st, &fr)?, a[1].span, "the width")?;
            let rd = non_negative(cx.num(&a[2], st, &fr)?, a[2].span, "the depth")?;
            Polygon::rect(rw, rd).translated(Vec2::new(-rw * 0.5, -rd * 0.5))
        }
    };
    let cutter = cutter.translated(c);
    let mut pieces = poly.subtract(&cutter);
    pieces.sort_by(|p, q| q.area().total_cmp(&p.area()));
    let Some(first) = pieces.into_iter().next() else {
        return Err(bad(op.span, "subtract removed the whole footprint"));
    };
    let id = cx.add_poly(normalize(&first, Vec2::ZERO, w, h));
    st.geom = Geom::Poly { poly: id, plane, round };
    Ok(())
}

/// `offset(d)` (the largest inset piece replaces the footprint) and
/// `offset(d) { inside: … | border: … }` (the pieces go to the block; consumes the shape).
pub(super) fn offset<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<bool, Diagnostic> {
    let d = finite(cx.num(&op.args[0], st, &fr)?, op.args[0].span, "the offset")?;
    let (poly, plane, round) = need_footprint(cx.tree(), st, op, "offset")?;
    let Some(entries) = op.block.as_deref() else {
        let inside = poly.offset(d);
        let Some(first) = inside.into_iter().max_by(|a, b| a.area().total_cmp(&b.area())) else {
            return Err(bad(op.span, format!("offset({d}) leaves nothing of this footprint")));
        };
        *st = fit_flat(cx, st, &first, plane, round);
        return Ok(false);
    };
    for e in entries {
        let Entry::Item { head, body, span } = e else { continue };
        let sel = match head {
            Head::Selector(s, _) => *s,
            _ => Selector::All,
        };
        let pieces = match sel {
            Selector::Inside => poly.offset(d),
            Selector::Border => poly.border(d),
            Selector::All => {
                let mut all = poly.offset(d);
                all.extend(poly.border(d));
                all
            }
            other => {
                return Err(Diagnostic::error(
                    Code::Selector,
                    *span,
                    format!("`offset` has no part `{}`", other.name()),
                )
                .with_help("offset's parts are inside, border and all"))
            }
        };
        let count = pieces.len() as f64;
        for (i, p) in pieces.into_iter().enumerate() {
            let piece = fit_flat(cx, st, &p, plane, round);
            cx.piece(body, piece, Frame { index: i as f64, count, ..fr }, *span)?;
        }
    }
    Ok(true)
}

/// Which edges a `setback` selector takes, by the edge's facing in the shape's plane
/// (front/back on a footprint, top/bottom on a face); `None` for a selector that is not
/// an edge's.
fn takes_edge(sel: Selector, f: Facing, plane: Plane) -> Option<bool> {
    let xz = plane == Plane::Xz;
    Some(match sel {
        Selector::All => true,
        Selector::Side => matches!(f, Facing::Left | Facing::Right),
        Selector::Left => f == Facing::Left,
        Selector::Right => f == Facing::Right,
        Selector::Front => xz && f == Facing::Far,
        Selector::Back => xz && f == Facing::Near,
        Selector::Top => !xz && f == Facing::Far,
        Selector::Bottom => !xz && f == Facing::Near,
        Selector::Remainder => false,
        Selector::Inside | Selector::Border => return None,
    })
}

/// `setback(d) { front: A | side: B | remainder: C }`: each entry takes the edges its
/// selector (or index) picks that no earlier entry took; every taken edge gets a strip of
/// depth d (x along the edge, z inward), and `remainder` is what lies inside the strips.
pub(super) fn setback<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &State, fr: Frame) -> Result<(), Diagnostic> {
    let d = non_negative(cx.num(&op.args[0], st, &fr)?, op.args[0].span, "the setback")?;
    let (poly, plane, round) = need_footprint(cx.tree(), st, op, "setback")?;
    let poly = poly.normalized();
    let edges = setback_geom::edges(&poly);
    let entries = op.block.as_deref().unwrap_or(&[]);
    let mut owner: Vec<Option<usize>> = vec![None; edges.len()];
    for (ei, e) in entries.iter().enumerate() {
        let Entry::Item { head, .. } = e else { continue };
        for (i, edge) in edges.iter().enumerate() {
            if owner[i].is_some() {
                continue;
            }
            let hit = match head {
                Head::None => true,
                Head::Selector(s, sspan) => takes_edge(*s, setback_geom::facing(edge), plane).ok_or_else(|| {
                    Diagnostic::error(Code::Selector, *sspan, format!("`setback` has no part `{}`", s.name()))
                        .with_help("setback's parts are front, back, left, right, side, top, bottom, all and remainder")
                })?,
                Head::Size(_, ex) => cx.num(ex, st, &fr)? == i as f64,
            };
            if hit {
                owner[i] = Some(ei);
            }
        }
    }
    let chosen: Vec<bool> = owner.iter().map(Option::is_some).collect();
    let cut = setback_geom::setback(&poly, &chosen, d);
    let mut remainder_taken = false;
    for (ei, e) in entries.iter().enumerate() {
        let Entry::Item { head, body, span } = e else { continue };
        let pieces: Vec<State> = if matches!(head, Head::Selector(Selector::Remainder, _)) {
            if std::mem::replace(&mut remainder_taken, true) {
                continue;
            }
            cut.remainder.iter().map(|p| fit_flat(cx, st, p, plane, round)).collect()
        } else {
            let mut v = Vec::new();
            for (i, edge) in edges.iter().enumerate().filter(|(i, _)| owner[*i] == Some(ei)) {
                for p in &cut.strips[i] {
                    v.push(fit_edge(cx, st, p, plane, edge));
                }
            }
            v
        };
        let count = pieces.len() as f64;
        for (k, piece) in pieces.into_iter().enumerate() {
            cx.piece(body, piece, Frame { index: k as f64, count, ..fr }, *span)?;
        }
    }
    Ok(())
}

/// A state holding a metric polygon of the shape's plane in a scope whose x axis runs
/// along `edge` and whose in-plane second axis points inward from it (z on a footprint,
/// y on a face); the scope is the polygon's bounding box in that frame.
fn fit_edge<'r>(cx: &mut impl Ctx<'r>, st: &State, poly: &Polygon, plane: Plane, edge: &Edge) -> State {
    let (u, n) = (edge.dir(), edge.inward());
    let local = Polygon {
        outer: poly.outer.iter().map(|q| Vec2::new(q.dot(u), q.dot(n))).collect(),
        holes: poly.holes.iter().map(|h| h.iter().map(|q| Vec2::new(q.dot(u), q.dot(n))).collect()).collect(),
    };
    let (lo, hi) = local.bounds();
    let size2 = (hi - lo).max(Vec2::ZERO);
    let o = u * lo.x + n * lo.y;
    let (origin, axes, size) = match plane {
        Plane::Xz => (
            Vec3::new(o.x, 0.0, o.y),
            [Vec3::new(u.x, 0.0, u.y), Vec3::Y, Vec3::new(n.x, 0.0, n.y)],
            Vec3::new(size2.x, 0.0, size2.y),
        ),
        Plane::Xy => (
            Vec3::new(o.x, o.y, 0.0),
            [Vec3::new(u.x, u.y, 0.0), Vec3::new(n.x, n.y, 0.0), Vec3::Z],
            Vec3::new(size2.x, size2.y, 0.0),
        ),
    };
    let rect = local.outer.len() == 4
        && local.holes.is_empty()
        && (local.area() - size2.x * size2.y).abs() <= 1e-5 * (size2.x * size2.y).max(1e-12);
    let id = if rect { FULL } else { cx.add_poly(normalize(&local, lo, size2.x, size2.y)) };
    let rot = (st.scope.rot * Quat::from_mat3(&Mat3::from_cols(axes[0], axes[1], axes[2]))).normalize();
    let scope = Scope { origin: st.scope.to_world(origin), rot, size };
    State { scope, geom: Geom::Poly { poly: id, plane, round: false }, ..*st }
}

/// `inner_rect` (CGA's `innerRectangle(scope)`): the footprint becomes the largest
/// rectangle with sides along the scope's axes inside it, and the scope fits it.
pub(super) fn inner_rect<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State) -> Result<(), Diagnostic> {
    let (poly, plane, _) = need_footprint(cx.tree(), st, op, "inner_rect")?;
    let Some((lo, hi)) = setback_geom::inner_rect(&poly) else {
        return Err(bad(op.span, "inner_rect finds no rectangle: this footprint has no area"));
    };
    let rect = Polygon::rect(hi.x - lo.x, hi.y - lo.y).translated(lo);
    *st = fit_flat(cx, st, &rect, plane, false);
    Ok(())
}
