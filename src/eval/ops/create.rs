//! New shapes in the scope: footprints (`rect`, `ngon`, `circle`), centred on the
//! scope's floor, and inserted shapes (`i("box")`, `i("model.glb")`) fitted to it.
//!
//! [`FIT_WORDS`]: crate::geom::asset::FIT_WORDS

use super::{bad, finite, non_negative, normalize, string, Ctx, Frame, State};
use crate::diag::Diagnostic;
use crate::eval::ir::*;
use crate::eval::tree::*;
use crate::geom::asset::Fit;
use crate::geom::Polygon;
use crate::lang::codes::Code;
use crate::lang::names::{asset, Asset, BuiltinAsset};
use glam::{Vec2, Vec3};

/// Segments of a `circle` footprint when none are given.
pub const CIRCLE_SEGMENTS: u32 = 48;

/// Most sides of an `ngon`, segments of a `circle` (in rules, in `comp`/`offset`
/// cutters and in a test's start shape): a footprint is a handful of points, and this
/// bounds what one shape may allocate.
pub const MAX_SIDES: usize = 4096;

/// `rect(w, d)`
pub(super) fn rect<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let w = non_negative(cx.num(&a[0], st, &fr)?, a[0].span, "the width")?;
    let d = non_negative(cx.num(&a[1], st, &fr)?, a[1].span, "the depth")?;
    let c = Vec3::new(st.scope.size.x * 0.5, 0.0, st.scope.size.z * 0.5);
    st.scope.origin = st.scope.to_world(c - Vec3::new(w * 0.5, 0.0, d * 0.5));
    st.scope.size = Vec3::new(w, 0.0, d);
    st.geom = Geom::Poly { poly: FULL, plane: Plane::Xz, round: false };
    Ok(())
}

/// `ngon(n, r)` and `circle(r[, segments])`
pub(super) fn ngon<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let (n, r, round) = if op.kind == OpKind::Ngon {
        let n = cx.num(&a[0], st, &fr)?;
        if !(3.0..=MAX_SIDES as f64).contains(&n) || n.fract() != 0.0 {
            return Err(bad(
                a[0].span,
                format!(
                    "an ngon needs a whole number of sides from 3 to {MAX_SIDES}, got {}",
                    crate::eval::value::fmt_num(n)
                ),
            ));
        }
        (n as usize, cx.num(&a[1], st, &fr)?, false)
    } else {
        let n = match a.get(1) {
            Some(e) => cx.num(e, st, &fr)?,
            None => CIRCLE_SEGMENTS as f64,
        };
        if !(3.0..=MAX_SIDES as f64).contains(&n) {
            return Err(bad(op.span, format!("a circle needs 3 to {MAX_SIDES} segments")));
        }
        (n as usize, cx.num(&a[0], st, &fr)?, true)
    };
    let r = non_negative(r, op.span, "the radius")?;
    let poly = Polygon::regular(n, r);
    create(cx, st, poly, round);
    Ok(())
}

/// `polygon(x0, z0, x1, z1, …)`: a footprint through the given points, in metres from the
/// scope's origin corner on its floor (CGA's polygon creation). Concave is allowed; a ring
/// that crosses itself or has no area is refused.
pub(super) fn polygon<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    if a.len() % 2 != 0 {
        return Err(bad(op.span, format!("polygon takes (x, z) pairs: an even number of arguments, got {}", a.len())));
    }
    if a.len() / 2 > MAX_SIDES {
        return Err(bad(
            a[2 * MAX_SIDES].span,
            format!("polygon takes at most {MAX_SIDES} points, got {}", a.len() / 2),
        ));
    }
    let mut ring = Vec::with_capacity(a.len() / 2);
    for pair in a.chunks(2) {
        let x = finite(cx.num(&pair[0], st, &fr)?, pair[0].span, "an x coordinate")?;
        let z = finite(cx.num(&pair[1], st, &fr)?, pair[1].span, "a z coordinate")?;
        ring.push(Vec2::new(x, z));
    }
    if crate::geom::polygon::ring_self_intersects(&ring) {
        return Err(
            bad(op.span, "this polygon crosses itself").with_help("list the corners in order around the outline")
        );
    }
    let mut poly = Polygon::new(ring).clean().into_owned();
    if poly.outer.len() < 3 || poly.area() <= 0.0 {
        return Err(
            bad(op.span, "this polygon has no area").with_help("give at least three corners that are not in a line")
        );
    }
    if poly.signed_area() < 0.0 {
        poly.outer[1..].reverse();
    }
    let (lo, hi) = poly.bounds();
    let size = hi - lo;
    st.scope.origin = st.scope.to_world(Vec3::new(lo.x, 0.0, lo.y));
    st.scope.size = Vec3::new(size.x, 0.0, size.y);
    let rect = poly.outer.len() == 4 && (poly.area() - size.x * size.y).abs() <= 1e-6 * (size.x * size.y).max(1e-12);
    let id = if rect { FULL } else { cx.add_poly(normalize(&poly, lo, size.x, size.y)) };
    st.geom = Geom::Poly { poly: id, plane: Plane::Xz, round: false };
    Ok(())
}

/// `i("box" | "cylinder" | "sphere" | path [, fit] [, up])`: `fit` and `up` are words of
/// [`FIT_WORDS`], for asset files only. An asset file keeps its own materials until a
/// `color`/`material`/`texture` after the insert paints over them ([`paint_over`]).
pub(super) fn insert<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let what = string(cx, &a[0], st, &fr)?;
    let fit = fit(cx, op, st, &fr)?;
    let file = matches!(asset(&what), Some(Asset::File));
    if !file && a.len() > 1 {
        return Err(Diagnostic::error(Code::Asset, a[1].span, format!("`{what}` takes no fit"))
            .with_help("fit_scope, keep_proportions, keep_size, y_up and z_up fit asset files (.glb, .gltf, .obj)"));
    }
    st.geom = match (asset(&what), what.as_str()) {
        (Some(Asset::Builtin(BuiltinAsset::Box)), _) => Geom::Cuboid,
        (Some(Asset::Builtin(BuiltinAsset::Cylinder)), _) => Geom::Cylinder,
        (Some(Asset::Builtin(BuiltinAsset::Sphere)), _) => Geom::Sphere,
        (Some(Asset::File), path) => {
            let rs = cx.ruleset();
            let full = match crate::fs::asset_path(rs.sources.read_policy(), &rs.base_dir, path) {
                Ok(full) => full,
                Err(e) => return Err(crate::geom::asset::refused(path, &rs.base_dir, &e, a[0].span)),
            };
            Geom::Asset(cx.asset_id(full), fit)
        }
        (None, other) => {
            return Err(Diagnostic::error(Code::Asset, a[0].span, format!("cannot insert `{other}`"))
                .with_help("insert \"box\", \"cylinder\", \"sphere\" or a path to a .glb, .gltf or .obj file"))
        }
    };
    set_asset_look(cx, st, if file { asset_look::OWN } else { 0 });
    Ok(())
}

/// The fit words after `i`'s path: at most one mode and one up axis.
fn fit<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &State, fr: &Frame) -> Result<Fit, Diagnostic> {
    let mut fit = Fit::default();
    let (mut mode, mut up) = (false, false);
    for e in &op.args[1..] {
        let word = string(cx, e, st, fr)?;
        let seen = match fit.set(&word) {
            Some(true) => std::mem::replace(&mut mode, true),
            Some(false) => std::mem::replace(&mut up, true),
            None => {
                return Err(bad(e.span, format!("`i` does not know the fit {word:?}")).with_help(
                    "write \"fit_scope\" (the default: each axis to the scope), \"keep_proportions\" \
                     (scaled alike on every axis to fit inside), \"keep_size\" (unscaled), \
                     and \"y_up\" (the default) or \"z_up\"",
                ))
            }
        };
        if seen {
            return Err(bad(
                e.span,
                format!("`i` is given a second {}", if word.ends_with("_up") { "up axis" } else { "fit" }),
            )
            .with_help("give at most one of fit_scope, keep_proportions, keep_size and one of y_up, z_up"));
        }
    }
    Ok(fit)
}

/// Sets [`Look::asset`] of the shape's look.
fn set_asset_look<'r>(cx: &mut impl Ctx<'r>, st: &mut State, bits: u8) {
    let look = &cx.tree().looks[st.look as usize];
    if look.asset != bits {
        let mut look = look.clone();
        look.asset = bits;
        st.look = cx.look_id(look);
    }
}

/// After a look operation on a shape whose asset keeps its own materials: `what`
/// says what it wrote. [`asset_look::OWN`] (a colour, material or texture) paints the asset
/// over with the shape's look; a factor bit makes that factor override the asset's.
pub(super) fn paint_over<'r>(cx: &mut impl Ctx<'r>, st: &mut State, what: u8) {
    let bits = cx.tree().looks[st.look as usize].asset;
    if bits & asset_look::OWN != 0 {
        set_asset_look(cx, st, if what == asset_look::OWN { 0 } else { bits | what });
    }
}

/// Replaces the shape by a new footprint centred on the scope's centre (at its floor).
pub fn create<'r>(cx: &mut impl Ctx<'r>, st: &mut State, poly: Polygon, round: bool) {
    let (lo, hi) = poly.bounds();
    let size = hi - lo;
    let c = Vec3::new(st.scope.size.x * 0.5, 0.0, st.scope.size.z * 0.5);
    st.scope.origin = st.scope.to_world(c + Vec3::new(lo.x, 0.0, lo.y));
    st.scope.size = Vec3::new(size.x, 0.0, size.y);
    let is_rect = poly.outer.len() == 4
        && poly.holes.is_empty()
        && (poly.area() - size.x * size.y).abs() <= 1e-6 * (size.x * size.y).max(1e-12);
    st.geom = if is_rect {
        Geom::Poly { poly: FULL, plane: Plane::Xz, round }
    } else {
        let id = cx.add_poly(normalize(&poly, lo, size.x, size.y));
        Geom::Poly { poly: id, plane: Plane::Xz, round }
    };
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_checker_and_the_fit_know_the_same_words() {
        assert_eq!(crate::lang::ops::FIT_WORDS, crate::geom::asset::FIT_WORDS);
        for w in crate::geom::asset::FIT_WORDS {
            assert!(crate::geom::asset::Fit::default().set(w).is_some(), "{w}");
        }
    }
}
