//! Cutting a scope into pieces that each run a block entry: `split(x|y|z)` and
//! `repeat` along an axis (the sizes laid out by [`crate::eval::layout`]),
//! `split(angle)` into wedges of a footprint, and `radial(n)` copies about the up axis.

use super::{bad, describe, fit_flat, need_footprint, normalize, word, Ctx, Frame, State};
use crate::ast::SizeKind;
use crate::diag::Diagnostic;
use crate::eval::ir::*;
use crate::eval::layout::{self, Item, Size};
use crate::eval::tree::*;
use crate::lang::codes::Code;
use crate::lang::words::Word;
use crate::span::Span;
use glam::{Quat, Vec2};

/// `split(axis) { … }` and `repeat(axis, w) { … }`.
pub(super) fn split<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &State, fr: Frame) -> Result<(), Diagnostic> {
    let Word::Axis(axis) = word(&op.args[0])? else {
        return Err(bad(op.args[0].span, "split takes x, y, z or angle"));
    };
    let entries = op.block.as_deref().unwrap_or(&[]);
    let Some(axis) = axis.index() else {
        return split_angle(cx, op, st, fr, entries);
    };
    let len = st.scope.size[axis];
    let (items, flat) = if op.kind == OpKind::Repeat {
        repeat_items(cx, op, st, &fr, entries)?
    } else {
        let mut flat = Vec::new();
        let items = self::items(cx, entries, len, st, &fr, &mut flat)?;
        (items, flat)
    };
    let lay = layout::layout(len as f64, &items);
    if lay.overflow {
        cx.warn(
            Diagnostic::warning(
                Code::SplitOverflow,
                op.span,
                format!("the fixed sizes of this split overflow its {len:.3} m"),
            )
            .with_help("pieces past the end are cut off; use floating sizes (~) to fit any scope"),
        );
    }
    let count = lay.pieces.len() as f64;
    for (i, p) in lay.pieces.iter().enumerate() {
        let (body, span) = flat[p.entry];
        let lo = if len > 0.0 { p.start as f32 / len } else { 0.0 };
        let hi = if len > 0.0 { (p.start + p.len) as f32 / len } else { 0.0 };
        let geoms = cut(cx, st, axis, lo, hi, op.span)?;
        let mut scope = st.scope;
        scope.origin += scope.axes()[axis] * p.start as f32;
        scope.size[axis] = p.len as f32;
        let frame = Frame { index: i as f64, count, ..fr };
        for g in geoms {
            let piece = State { scope, geom: g, ..*st };
            cx.piece(body, piece, frame, span)?;
        }
    }
    Ok(())
}

/// The entry bodies of a block, in order, with where each is written.
type Flat<'r> = Vec<(&'r Body, Span)>;

/// `repeat(axis, w) { A }` is `split(axis) { { ~w: A }* }`.
fn repeat_items<'r>(
    cx: &mut impl Ctx<'r>,
    op: &'r Op,
    st: &State,
    fr: &Frame,
    entries: &'r [Entry],
) -> Result<(Vec<Item>, Flat<'r>), Diagnostic> {
    let w = cx.num(&op.args[1], st, fr)?;
    if !(w > 0.0 && w.is_finite()) {
        return Err(bad(op.args[1].span, "repeat needs a positive tile size"));
    }
    let flat: Flat<'r> = entries
        .iter()
        .filter_map(|e| match e {
            Entry::Item { body, span, .. } => Some((body, *span)),
            Entry::Repeat(..) => None,
        })
        .collect();
    let items = vec![Item::Group(flat.iter().enumerate().map(|(i, _)| Item::Leaf(i, Size::Float(w))).collect())];
    Ok((items, flat))
}

/// The layout items of a split block; the bodies go to `flat` in order.
fn items<'r>(
    cx: &mut impl Ctx<'r>,
    entries: &'r [Entry],
    len: f32,
    st: &State,
    fr: &Frame,
    flat: &mut Flat<'r>,
) -> Result<Vec<Item>, Diagnostic> {
    let mut out = Vec::with_capacity(entries.len());
    for e in entries {
        match e {
            Entry::Repeat(inner, _) => {
                let group = items(cx, inner, len, st, fr, flat)?;
                out.push(Item::Group(group));
            }
            Entry::Item { head, body, span } => {
                let size = match head {
                    Head::Size(kind, ex) => {
                        let v = cx.num(ex, st, fr)?;
                        if !v.is_finite() || v < 0.0 {
                            return Err(Diagnostic::error(
                                Code::NegativeSize,
                                ex.span,
                                format!("a split size must be a number ≥ 0, got {}", crate::eval::value::fmt_num(v)),
                            ));
                        }
                        match kind {
                            SizeKind::Absolute => Size::Fixed(v),
                            SizeKind::Relative => Size::Fixed(v * len as f64),
                            SizeKind::Floating => Size::Float(v),
                        }
                    }
                    Head::None => Size::Float(1.0),
                    Head::Selector(_, s) => {
                        return Err(bad(*s, "a split entry needs a size such as `2`, `'0.5` or `~1`, not a selector"))
                    }
                };
                out.push(Item::Leaf(flat.len(), size));
                flat.push((body, *span));
            }
        }
    }
    Ok(out)
}

/// The polygons of the slab [lo, hi] (fractions) of a stored polygon along a plane axis.
fn clip<'r>(cx: &mut impl Ctx<'r>, poly: PolyId, a2: usize, lo: f32, hi: f32) -> Vec<PolyId> {
    if poly == FULL {
        return vec![FULL];
    }
    let p = cx.tree().polys[poly as usize].clone();
    let w = (hi - lo).max(1e-12);
    p.clip_range(a2, lo, hi)
        .into_iter()
        .map(|piece| {
            let (o, s) =
                if a2 == 0 { (Vec2::new(lo, 0.0), Vec2::new(w, 1.0)) } else { (Vec2::new(0.0, lo), Vec2::new(1.0, w)) };
            cx.add_poly(normalize(&piece, o, s.x, s.y))
        })
        .collect()
}

/// The geometry of the slab [lo, hi] (fractions) of a shape along an axis.
fn cut<'r>(
    cx: &mut impl Ctx<'r>,
    st: &State,
    axis: usize,
    lo: f32,
    hi: f32,
    span: Span,
) -> Result<Vec<Geom>, Diagnostic> {
    Ok(match st.geom {
        Geom::None | Geom::Cuboid => vec![st.geom],
        Geom::Poly { poly, plane, round } => {
            let a2 = match (plane, axis) {
                (Plane::Xz, 0) | (Plane::Xy, 0) => Some(0),
                (Plane::Xz, 2) | (Plane::Xy, 1) => Some(1),
                _ => None,
            };
            match a2 {
                Some(a2) => {
                    clip(cx, poly, a2, lo, hi).into_iter().map(|p| Geom::Poly { poly: p, plane, round }).collect()
                }
                None => vec![st.geom],
            }
        }
        Geom::Prism { poly, plane, top, round } => {
            let (a2, along) = match (plane, axis) {
                (Plane::Xz, 0) | (Plane::Xy, 0) => (Some(0), false),
                (Plane::Xz, 2) | (Plane::Xy, 1) => (Some(1), false),
                _ => (None, true),
            };
            if top != 1.0 {
                return Err(
                    bad(span, "a tapered shape cannot be split").with_help("split the footprint before tapering it")
                );
            }
            if along {
                vec![st.geom]
            } else {
                clip(cx, poly, a2.unwrap_or(0), lo, hi)
                    .into_iter()
                    .map(|p| Geom::Prism { poly: p, plane, top, round })
                    .collect()
            }
        }
        other => {
            return Err(bad(span, format!("cannot split {}", describe(&other)))
                .with_help("split the footprint or the mass before making it round"))
        }
    })
}

/// `split(angle) { … }`: wedges of a horizontal footprint about its centre.
fn split_angle<'r>(
    cx: &mut impl Ctx<'r>,
    op: &'r Op,
    st: &State,
    fr: Frame,
    entries: &'r [Entry],
) -> Result<(), Diagnostic> {
    let (poly, plane, round) = need_footprint(cx.tree(), st, op, "split(angle)")?;
    if plane != Plane::Xz {
        return Err(bad(op.span, "split(angle) needs a horizontal footprint"));
    }
    let mut flat = Vec::new();
    let items = items(cx, entries, 360.0, st, &fr, &mut flat)?;
    let lay = layout::layout(360.0, &items);
    if lay.overflow {
        cx.warn(Diagnostic::warning(
            Code::SplitOverflow,
            op.span,
            "the fixed angles of this split add up to more than 360°",
        ));
    }
    let s = st.scope.size;
    let c = Vec2::new(s.x * 0.5, s.z * 0.5);
    let count = lay.pieces.len() as f64;
    for (i, p) in lay.pieces.iter().enumerate() {
        let (body, span) = flat[p.entry];
        let frame = Frame { index: i as f64, count, angle: p.start, ..fr };
        for wedge in poly.clip_wedge(c, p.start as f32, (p.start + p.len) as f32) {
            let piece = fit_flat(cx, st, &wedge, plane, round);
            cx.piece(body, piece, frame, span)?;
        }
    }
    Ok(())
}

/// `radial(n[, start]) { … }`: `n` copies turned about the scope's centre and up axis.
pub(super) fn radial<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &State, fr: Frame) -> Result<(), Diagnostic> {
    let n = cx.num(&op.args[0], st, &fr)?;
    if !(1.0..=100_000.0).contains(&n) || n.fract() != 0.0 {
        return Err(bad(
            op.args[0].span,
            format!("radial needs a whole number of copies from 1, got {}", crate::eval::value::fmt_num(n)),
        ));
    }
    let start = match op.args.get(1) {
        Some(e) => cx.num(e, st, &fr)?,
        None => 0.0,
    };
    let n = n as usize;
    let centre = st.scope.center();
    let up = st.scope.axes()[1];
    for i in 0..n {
        let angle = start + i as f64 * 360.0 / n as f64;
        let q = Quat::from_axis_angle(up, (angle as f32).to_radians());
        let mut scope = st.scope;
        scope.origin = centre + q * (scope.origin - centre);
        scope.rot = (q * scope.rot).normalize();
        let frame = Frame { index: i as f64, count: n as f64, angle, ..fr };
        for e in op.block.as_deref().unwrap_or(&[]) {
            if let Entry::Item { body, span, .. } = e {
                let piece = State { scope, ..*st };
                cx.piece(body, piece, frame, *span)?;
            }
        }
    }
    Ok(())
}
