//! Cutting a scope into pieces that each run a block entry: `split(x|y|z)` and
//! `repeat` along an axis (the sizes laid out by [`crate::eval::layout`]),
//! `split(angle)` into wedges of a footprint, and `radial(n)` copies about the up axis.

use super::{bad, describe, fit_flat, need_footprint, normalize, word, Ctx, Frame, State};
use crate::ast::SizeKind;
use crate::diag::Diagnostic;
use crate::eval::ir::*;
use crate::eval::layout::{self, Leaf, Piece, Size};
use crate::eval::tree::*;
use crate::lang::codes::Code;
use crate::lang::words::Word;
use crate::span::Span;
use glam::{Quat, Vec2};

/// The buffers a split lays itself out in, reused from one split to the next (see
/// [`Ctx::scratch`]); a split in a piece of a split takes a set of its own.
#[derive(Default)]
pub struct Scratch<'r> {
    leaves: Vec<Leaf>,
    flat: Flat<'r>,
    seq: Vec<(usize, Size)>,
    pieces: Vec<Piece>,
    geoms: Vec<Geom>,
}

impl Scratch<'_> {
    /// Whether the buffers are small enough to keep for the next split (a split into a
    /// million pieces should not hold their room for the rest of the derivation).
    pub fn worth_keeping(&self) -> bool {
        self.seq.capacity().max(self.pieces.capacity()) <= 4096 && self.leaves.capacity() <= 256
    }
}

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
    let mut sc = cx.scratch();
    let groups = if op.kind == OpKind::Repeat {
        repeat_items(cx, op, st, &fr, entries, &mut sc)?
    } else {
        let mut groups = 0;
        items(cx, entries, len, st, &fr, &mut sc, 0, &mut groups)?;
        groups as usize
    };
    if layout::layout_into(len as f64, &sc.leaves, groups, &mut sc.seq, &mut sc.pieces) {
        cx.warn(
            Diagnostic::warning(
                Code::SplitOverflow,
                op.span,
                format!("the fixed sizes of this split overflow its {len:.3} m"),
            )
            .with_help("pieces past the end are cut off; use floating sizes (~) to fit any scope"),
        );
    }
    let count = sc.pieces.len() as f64;
    let step = st.scope.axes()[axis];
    let cost = 1 + corners(&*cx, st);
    for (i, p) in sc.pieces.iter().enumerate() {
        let (body, span) = sc.flat[p.entry];
        cx.work(cost, op.span)?;
        let lo = if len > 0.0 { p.start as f32 / len } else { 0.0 };
        let hi = if len > 0.0 { (p.start + p.len) as f32 / len } else { 0.0 };
        sc.geoms.clear();
        cut(cx, st, axis, lo, hi, op.span, &mut sc.geoms)?;
        let mut scope = st.scope;
        scope.origin += step * p.start as f32;
        scope.size[axis] = p.len as f32;
        let frame = Frame { index: i as f64, count, ..fr };
        for &g in &sc.geoms {
            let piece = State { scope, geom: g, ..*st };
            cx.piece(body, piece, frame, span)?;
        }
    }
    cx.recycle(sc);
    Ok(())
}

/// The entry bodies of a block, in order, with where each is written.
type Flat<'r> = Vec<(&'r Body, Span)>;

/// `repeat(axis, w) { A }` is `split(axis) { { ~w: A }* }`; returns the number of groups.
fn repeat_items<'r>(
    cx: &mut impl Ctx<'r>,
    op: &'r Op,
    st: &State,
    fr: &Frame,
    entries: &'r [Entry],
    sc: &mut Scratch<'r>,
) -> Result<usize, Diagnostic> {
    let w = cx.num(&op.args[1], st, fr)?;
    if !(w > 0.0 && w.is_finite()) {
        return Err(bad(op.args[1].span, "repeat needs a positive tile size"));
    }
    sc.flat.clear();
    sc.flat.extend(entries.iter().filter_map(|e| match e {
        Entry::Item { body, span, .. } => Some((body, *span)),
        Entry::Repeat(..) => None,
    }));
    sc.leaves.clear();
    sc.leaves.extend((0..sc.flat.len()).map(|entry| Leaf { entry, size: Size::Float(w), group: 1 }));
    Ok(1)
}

/// The layout leaves of a split block into `sc.leaves`, the bodies into `sc.flat` in
/// order; `group` is the repeat group being read (0: none), `groups` counts the
/// top-level ones.
#[allow(clippy::too_many_arguments)]
fn items<'r>(
    cx: &mut impl Ctx<'r>,
    entries: &'r [Entry],
    len: f32,
    st: &State,
    fr: &Frame,
    sc: &mut Scratch<'r>,
    group: u32,
    groups: &mut u32,
) -> Result<(), Diagnostic> {
    if group == 0 {
        sc.leaves.clear();
        sc.flat.clear();
    }
    for e in entries {
        match e {
            Entry::Repeat(inner, _) => {
                let g = if group == 0 {
                    *groups += 1;
                    *groups
                } else {
                    group
                };
                items(cx, inner, len, st, fr, sc, g, groups)?;
            }
            Entry::Item { head, body, span } => {
                let size = size(cx, head, len, st, fr)?;
                sc.leaves.push(Leaf { entry: sc.flat.len(), size, group });
                sc.flat.push((body, *span));
            }
        }
    }
    Ok(())
}

/// The size of a split entry.
fn size<'r>(cx: &mut impl Ctx<'r>, head: &Head, len: f32, st: &State, fr: &Frame) -> Result<Size, Diagnostic> {
    Ok(match head {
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
    })
}

/// The corners a split cuts for each of its pieces: those of the shape's stored polygon
/// (none for a box, a whole face or a footprint kept as the unit square).
fn corners<'r>(cx: &impl Ctx<'r>, st: &State) -> u64 {
    match st.geom {
        Geom::Poly { poly, .. } | Geom::Prism { poly, .. } if poly != FULL => {
            let p = &cx.tree().polys[poly as usize];
            (p.outer.len() + p.holes.iter().map(Vec::len).sum::<usize>()) as u64
        }
        _ => 0,
    }
}

/// The polygons of the slab [lo, hi] (fractions) of a stored polygon along a plane axis,
/// each made into a geometry and added to `out`.
fn clip<'r>(
    cx: &mut impl Ctx<'r>,
    poly: PolyId,
    a2: usize,
    lo: f32,
    hi: f32,
    out: &mut Vec<Geom>,
    g: impl Fn(PolyId) -> Geom,
) {
    if poly == FULL {
        out.push(g(FULL));
        return;
    }
    let w = (hi - lo).max(1e-12);
    let (o, s) =
        if a2 == 0 { (Vec2::new(lo, 0.0), Vec2::new(w, 1.0)) } else { (Vec2::new(0.0, lo), Vec2::new(1.0, w)) };
    let pieces = cx.tree().polys[poly as usize].clip_range(a2, lo, hi);
    for piece in pieces {
        let id = cx.add_poly(normalize(&piece, o, s.x, s.y));
        out.push(g(id));
    }
}

/// The geometry of the slab [lo, hi] (fractions) of a shape along an axis, added to `out`.
fn cut<'r>(
    cx: &mut impl Ctx<'r>,
    st: &State,
    axis: usize,
    lo: f32,
    hi: f32,
    span: Span,
    out: &mut Vec<Geom>,
) -> Result<(), Diagnostic> {
    match st.geom {
        Geom::None | Geom::Cuboid => out.push(st.geom),
        Geom::Poly { poly, plane, round } => {
            let a2 = match (plane, axis) {
                (Plane::Xz, 0) | (Plane::Xy, 0) => Some(0),
                (Plane::Xz, 2) | (Plane::Xy, 1) => Some(1),
                _ => None,
            };
            match a2 {
                Some(a2) => clip(cx, poly, a2, lo, hi, out, |p| Geom::Poly { poly: p, plane, round }),
                None => out.push(st.geom),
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
                out.push(st.geom)
            } else {
                clip(cx, poly, a2.unwrap_or(0), lo, hi, out, |p| Geom::Prism { poly: p, plane, top, round })
            }
        }
        other => {
            return Err(bad(span, format!("cannot split {}", describe(&other)))
                .with_help("split the footprint or the mass before making it round"))
        }
    }
    Ok(())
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
    let mut sc = cx.scratch();
    let mut groups = 0;
    items(cx, entries, 360.0, st, &fr, &mut sc, 0, &mut groups)?;
    if layout::layout_into(360.0, &sc.leaves, groups as usize, &mut sc.seq, &mut sc.pieces) {
        cx.warn(Diagnostic::warning(
            Code::SplitOverflow,
            op.span,
            "the fixed angles of this split add up to more than 360°",
        ));
    }
    let s = st.scope.size;
    let c = Vec2::new(s.x * 0.5, s.z * 0.5);
    let count = sc.pieces.len() as f64;
    // Each wedge is cut from the whole footprint, kept or not (most of a million wedges
    // too thin to keep took as long as the rest).
    let cost = 1 + (poly.outer.len() + poly.holes.iter().map(Vec::len).sum::<usize>()) as u64;
    for (i, p) in sc.pieces.iter().enumerate() {
        let (body, span) = sc.flat[p.entry];
        cx.work(cost, op.span)?;
        let frame = Frame { index: i as f64, count, angle: p.start, ..fr };
        for wedge in poly.clip_wedge(c, p.start as f32, (p.start + p.len) as f32) {
            let piece = fit_flat(cx, st, &wedge, plane, round);
            cx.piece(body, piece, frame, span)?;
        }
    }
    cx.recycle(sc);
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
