//! Reshaping a footprint in its plane: `subtract` cuts a centred hole shape out of it,
//! `offset` shrinks (or grows) it, or with a block hands its inside and border on.

use super::{bad, cutter, finite, fit_flat, need_footprint, non_negative, normalize, Ctx, Frame, State};
use super::{CIRCLE_SEGMENTS, MAX_SIDES};
use crate::diag::Diagnostic;
use crate::eval::ir::*;
use crate::eval::tree::*;
use crate::geom::Polygon;
use crate::lang::codes::Code;
use crate::lang::names::Cutter;
use crate::lang::words::Selector;
use glam::Vec2;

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
