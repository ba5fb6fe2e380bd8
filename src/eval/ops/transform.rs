//! Moving, sizing and turning the scope (`t`, `s`, `r`, `center`); the geometry goes
//! along, since it is stored relative to the scope.

use super::{arg_rel, bad, finite, non_negative, word, Ctx, Frame, State};
use crate::diag::Diagnostic;
use crate::eval::ir::*;
use crate::lang::words::Word;
use glam::{Quat, Vec3};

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
pub(super) fn center(op: &Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let Word::Center(axes) = word(&a[0])? else {
        return Err(bad(a[0].span, "center takes x, y, z, xy, xz, yz or xyz"));
    };
    let prev = fr.prev;
    let offset = prev.center() - st.scope.center();
    let pa = prev.axes();
    for (i, on) in axes.iter().enumerate() {
        if *on {
            st.scope.origin += pa[i] * offset.dot(pa[i]);
        }
    }
    Ok(())
}
