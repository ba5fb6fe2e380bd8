//! Moving, sizing and turning the scope (`t`, `s`, `r`, `center`); the geometry goes
//! along, since it is stored relative to the scope. `mirror` reflects the geometry in
//! the scope instead, as CGA's does: the scope stays where it is (a right-handed frame),
//! its content is flipped across the scope's centre planes.

use super::{arg_rel, bad, describe, finite, non_negative, word, Ctx, Frame, State};
use crate::diag::Diagnostic;
use crate::eval::ir::*;
use crate::eval::tree::*;
use crate::geom::roof::{mirrored_edge, RoofKind};
use crate::geom::Polygon;
use crate::lang::words::Word;
use glam::{Quat, Vec2, Vec3};

/// `t(x, y, z)`: along the scope's own axes; `'x` is relative to its size.
pub(super) fn translate<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let s = st.scope.size;
    let v = Vec3::new(
        finite(arg_rel(cx, &a[0], s.x, st, &fr)?, a[0].span, "x")?,
        finite(arg_rel(cx, &a[1], s.y, st, &fr)?, a[1].span, "y")?,
        finite(arg_rel(cx, &a[2], s.z, st, &fr)?, a[2].span, "z")?,
    );
    st.scope.origin += st.scope.rot * v;
    Ok(())
}

/// `s(x, y, z)`: the scope's size, from its origin.
pub(super) fn scale<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let s = st.scope.size;
    st.scope.size = Vec3::new(
        non_negative(arg_rel(cx, &a[0], s.x, st, &fr)?, a[0].span, "the x size")?,
        non_negative(arg_rel(cx, &a[1], s.y, st, &fr)?, a[1].span, "the y size")?,
        non_negative(arg_rel(cx, &a[2], s.z, st, &fr)?, a[2].span, "the z size")?,
    );
    Ok(())
}

/// `r(x, y, z)`: degrees about the scope's axes, applied x, then y, then z.
pub(super) fn rotate<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let x = finite(cx.num(&a[0], st, &fr)?, a[0].span, "the angle")?;
    let y = finite(cx.num(&a[1], st, &fr)?, a[1].span, "the angle")?;
    let z = finite(cx.num(&a[2], st, &fr)?, a[2].span, "the angle")?;
    let q = Quat::from_euler(glam::EulerRot::XYZ, x.to_radians(), y.to_radians(), z.to_radians());
    st.scope.rot = (st.scope.rot * q).normalize();
    Ok(())
}

/// `center(axes)`: onto the centre of the scope the rule (or `[ ]`) began with.
pub(super) fn center<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let Word::Axes(axes) = word(&a[0])? else {
        return Err(bad(a[0].span, "center takes x, y, z, xy, xz, yz or xyz"));
    };
    let prev = fr.prev;
    if prev == st.scope {
        // Centred on itself: the reference is the scope as the rule (or `[`, or entry)
        // began, and nothing has changed it yet.
        cx.warn(
            Diagnostic::warning(
                crate::lang::codes::Code::NoEffect,
                op.span,
                format!("center({}) moves nothing here", Word::Axes(axes).name()),
            )
            .with_label("the scope is still the one it would centre on")
            .with_help(
                "center(…) centres on the scope the rule, the innermost `[ ]` or the block entry began with; \
                     change the size first (`s('0.5, '1, '0.5) center(xz)`), or centre in the parent's rule",
            ),
        );
    }
    let offset = prev.center() - st.scope.center();
    let pa = prev.axes();
    for (i, on) in axes.iter().enumerate() {
        if *on {
            st.scope.origin += pa[i] * offset.dot(pa[i]);
        }
    }
    Ok(())
}

/// `mirror(axes)`: reflects the shape's geometry across the scope's centre plane normal
/// to each axis named. Polygons are stored normalized to their scope, so a reflection
/// is `u → 1 − u` on their points, with the rings turned back to their winding (outer
/// counter-clockwise); everything made from them afterwards — meshes and their normals,
/// `comp(f)` faces and their sides, splits — follows from the reflected points.
pub(super) fn mirror<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State) -> Result<(), Diagnostic> {
    let Word::Axes(axes) = word(&op.args[0])? else {
        return Err(bad(op.args[0].span, "mirror takes x, y, z, xy, xz, yz or xyz"));
    };
    let refused = |why: &str| {
        bad(op.span, format!("cannot mirror {} along {}: {why}", describe(&st.geom), Word::Axes(axes).name()))
    };
    st.geom = match st.geom {
        // Symmetric about every centre plane of their scope.
        g @ (Geom::None | Geom::Cuboid | Geom::Cylinder | Geom::Sphere) => g,
        // Across its own plane a flat shape is the same points (a face keeps its side).
        Geom::Poly { poly, plane, round } => Geom::Poly { poly: flip(cx, poly, plane, axes), plane, round },
        Geom::Prism { poly, plane, top, round } => {
            let along = match plane {
                Plane::Xz => axes[1],
                Plane::Xy => axes[2],
            };
            if along && top != 1.0 {
                return Err(refused("a tapered mass would stand on its top"));
            }
            Geom::Prism { poly: flip(cx, poly, plane, axes), plane, top, round }
        }
        Geom::Roof { .. } | Geom::Dome { .. } if axes[1] => return Err(refused("it would hang upside down")),
        Geom::Roof { poly, angle, kind, params } => {
            let flipped = flip(cx, poly, Plane::Xz, axes);
            let params = match kind {
                RoofKind::Shed => shed_edge(cx, poly, flipped, angle, params, axes),
                _ => params,
            };
            Geom::Roof { poly: flipped, angle, kind, params }
        }
        Geom::Dome { poly, profile } => Geom::Dome { poly: flip(cx, poly, Plane::Xz, axes), profile },
        // Symmetric about their vertical centre axis (revolve) or across width and depth.
        Geom::Revolve { .. } | Geom::Arch { .. } if axes[1] => return Err(refused("it would hang upside down")),
        g @ (Geom::Revolve { .. } | Geom::Arch { .. }) => g,
        Geom::Asset(..) => return Err(refused("an inserted asset keeps its own orientation")),
    };
    Ok(())
}

/// A shed roof's low edge after a reflection: the edge of the reflected footprint it became.
fn shed_edge<'r>(
    cx: &mut impl Ctx<'r>,
    before: PolyId,
    after: PolyId,
    angle: f32,
    params: u32,
    axes: [bool; 3],
) -> u32 {
    let spec = cx.tree().roof_spec(angle, RoofKind::Shed, params);
    let at = |q: Vec2| Vec2::new(if axes[0] { 1.0 - q.x } else { q.x }, if axes[2] { 1.0 - q.y } else { q.y });
    let edge = mirrored_edge(&cx.tree().poly(before), &cx.tree().poly(after), spec.edge, at);
    if edge == spec.edge {
        return params;
    }
    cx.add_profile(vec![(spec.overhang[0], spec.overhang[1]), (edge as f32, 0.0)])
}

/// A stored polygon reflected across the centre lines of its plane that `axes` names.
fn flip<'r>(cx: &mut impl Ctx<'r>, poly: PolyId, plane: Plane, axes: [bool; 3]) -> PolyId {
    let (u, v) = match plane {
        Plane::Xz => (axes[0], axes[2]),
        Plane::Xy => (axes[0], axes[1]),
    };
    if poly == FULL || !(u || v) {
        return poly; // the full rectangle is its own reflection
    }
    let p = &cx.tree().polys[poly as usize];
    let at = |q: &Vec2| Vec2::new(if u { 1.0 - q.x } else { q.x }, if v { 1.0 - q.y } else { q.y });
    let ring = |r: &[Vec2]| {
        let mut out: Vec<Vec2> = r.iter().map(at).collect();
        if u != v {
            out.reverse(); // one reflection turns the winding; two are a half turn
        }
        out
    };
    let flipped = Polygon { outer: ring(&p.outer), holes: p.holes.iter().map(|h| ring(h)).collect() };
    cx.add_poly(flipped)
}
