//! Masses raised on a footprint or filling the scope: `extrude`, `taper`,
//! `roof_pyramid`, `dome`, `revolve` and `arch`. Each sets the scope's height and a
//! geometry the mesher builds later.

use super::MAX_SIDES;
use super::{bad, finite, flat_poly_id, need_footprint, non_negative, onto_floor, string, Ctx, Frame, State};
use crate::diag::Diagnostic;
use crate::eval::ir::*;
use crate::eval::tree::*;
use crate::eval::value::fmt_num;
use crate::geom::arch::ArchKind;
use crate::geom::dome::DomeProfile;
use crate::geom::roof::{faces_height, roof_faces, RoofKind, RoofSpec};
use glam::Vec3;

/// Most (radius, height) pairs in one `revolve` profile. Its mesh has a ring of
/// vertices per point, so this bounds one mesh before it is built.
pub const MAX_PROFILE_POINTS: usize = 4096;

/// `extrude(h)` and `taper(h, top)`: a prism along the footprint's normal.
pub(super) fn extrude<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let h = finite(cx.num(&a[0], st, &fr)?, a[0].span, "the height")?;
    let top = if op.kind == OpKind::Taper {
        let t = finite(cx.num(&a[1], st, &fr)?, a[1].span, "the top scale")?;
        if !(0.0..=1.0).contains(&t) {
            return Err(bad(a[1].span, format!("taper's top scale must be within 0 to 1, got {t}")));
        }
        onto_floor(cx, st);
        t
    } else {
        1.0
    };
    let (poly, plane, round) = match st.geom {
        Geom::Poly { poly, plane, round } => (poly, plane, round),
        Geom::None if st.scope.size.y == 0.0 => (FULL, Plane::Xz, false),
        Geom::None if st.scope.size.z == 0.0 => (FULL, Plane::Xy, false),
        other => {
            return Err(bad(
                op.span,
                format!("extrude needs a flat shape, but this shape is {}", super::describe(&other)),
            )
            .with_help("extrude a footprint (rect, ngon, circle) or a face from comp(f)"))
        }
    };
    let axis = match plane {
        Plane::Xz => 1,
        Plane::Xy => 2,
    };
    let ax = st.scope.axes()[axis];
    if h < 0.0 {
        st.scope.origin += ax * h;
    }
    st.scope.size[axis] = h.abs();
    st.geom = Geom::Prism { poly, plane, top, round };
    Ok(())
}

/// Help for a roof or dome asked to stand on a vertical face.
const HORIZONTAL_HELP: &str =
    "this is a vertical face; roofs and domes stand on a floor: a footprint, a mass's top face (comp(f) { top: … }) or a mass";

/// `roof_pyramid(angle)`
pub(super) fn roof_pyramid<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let angle = finite(cx.num(&a[0], st, &fr)?, a[0].span, "the angle")?;
    if !(0.0..90.0).contains(&angle) {
        return Err(bad(a[0].span, format!("a roof angle must be within 0 to 90 degrees, got {angle}")));
    }
    onto_floor(cx, st);
    let (poly, plane, _) = need_footprint(cx.tree(), st, op, "roof_pyramid")?;
    if plane != Plane::Xz {
        return Err(bad(op.span, "roof_pyramid needs a horizontal footprint").with_help(HORIZONTAL_HELP));
    }
    let h = crate::geom::roof::pyramid_height(&poly, angle);
    if h == 0.0 && angle > 0.0 && !poly.is_empty() {
        return Err(bad(
            op.span,
            "roof_pyramid needs a footprint with a point that sees every edge, and this one has none",
        )
        .with_help("a pyramid's faces run from every edge to one apex; on a U they would cross: use roof_hip"));
    }
    st.scope.size.y = h;
    st.geom = Geom::Roof { poly: flat_poly_id(st), angle, kind: RoofKind::Pyramid, params: NO_PARAMS };
    Ok(())
}

/// `roof_hip(angle [, overhang])`, `roof_gable(angle [, overhang_x, overhang_y])` and
/// `roof_shed(angle [, edge_index])`: the faces are built here once to refuse a footprint
/// they cannot cover and to give the scope the roof's height; the mesher builds them again.
pub(super) fn roof<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let (kind, name) = match op.kind {
        OpKind::RoofHip => (RoofKind::Hip, "roof_hip"),
        OpKind::RoofGable => (RoofKind::Gable, "roof_gable"),
        _ => (RoofKind::Shed, "roof_shed"),
    };
    let angle = finite(cx.num(&a[0], st, &fr)?, a[0].span, "the angle")?;
    if !(angle > 0.0 && angle < 90.0) {
        return Err(bad(a[0].span, format!("a roof angle must be between 0 and 90 degrees, got {angle}"))
            .with_help("the angle is the slope of the roof planes from the horizontal, e.g. 30"));
    }
    let mut overhang = [0.0f32; 2];
    let mut edge = 0usize;
    if kind == RoofKind::Shed {
        if let Some(e) = a.get(1) {
            let v = cx.num(e, st, &fr)?;
            if !(v >= 0.0 && v.fract() == 0.0 && v < MAX_SIDES as f64) {
                return Err(bad(e.span, format!("an edge index is a whole number from 0, got {}", fmt_num(v))));
            }
            edge = v as usize;
        }
    } else {
        for (k, e) in a.iter().enumerate().skip(1) {
            overhang[k - 1] = non_negative(cx.num(e, st, &fr)?, e.span, "the overhang")?;
        }
        if a.len() == 2 {
            overhang[1] = overhang[0];
        }
    }
    onto_floor(cx, st);
    let (poly, plane, _) = need_footprint(cx.tree(), st, op, name)?;
    if plane != Plane::Xz {
        return Err(bad(op.span, format!("{name} needs a horizontal footprint")).with_help(HORIZONTAL_HELP));
    }
    if !poly.holes.is_empty() {
        // The roof planes rise from the outer ring only; over a courtyard they would
        // cover it.
        return Err(bad(op.span, format!("{name} cannot roof a footprint with holes (a courtyard)")).with_help(
            "roof the ring around the courtyard as a flat roof (`offset`), or split the footprint into wings first",
        ));
    }
    let edges = crate::geom::roof::ccw_ring(&poly).len();
    if kind == RoofKind::Shed && edges >= 3 && edge >= edges {
        return Err(bad(a[1].span, format!("this footprint has {edges} edges (0 to {}), not edge {edge}", edges - 1)));
    }
    let spec = RoofSpec { kind, angle, overhang, edge };
    let faces = roof_faces(&poly, &spec).map_err(|m| bad(op.span, format!("{name}: {m}")))?;
    st.scope.size.y = faces_height(&faces);
    let params = if overhang == [0.0; 2] && edge == 0 {
        NO_PARAMS
    } else {
        cx.add_profile(vec![(overhang[0], overhang[1]), (edge as f32, 0.0)])
    };
    st.geom = Geom::Roof { poly: flat_poly_id(st), angle, kind, params };
    Ok(())
}

/// `dome(h[, profile])`
pub(super) fn dome<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let h = non_negative(cx.num(&a[0], st, &fr)?, a[0].span, "the dome height")?;
    let profile = match a.get(1) {
        Some(e) => {
            let p = string(cx, e, st, &fr)?;
            DomeProfile::from_name(&p).ok_or_else(|| {
                bad(e.span, format!("unknown dome profile `{p}`"))
                    .with_help(format!("profiles: {}", crate::lang::ops::DOME_PROFILES.join(", ")))
            })?
        }
        None => DomeProfile::Hemisphere,
    };
    onto_floor(cx, st);
    let (_, plane, _) = need_footprint(cx.tree(), st, op, "dome")?;
    if plane != Plane::Xz {
        return Err(bad(op.span, "a dome needs a horizontal footprint").with_help(HORIZONTAL_HELP));
    }
    st.scope.size.y = h;
    st.geom = Geom::Dome { poly: flat_poly_id(st), profile };
    Ok(())
}

/// `revolve(r0, y0, r1, y1, …)`: a meridian profile turned about the scope's up axis.
pub(super) fn revolve<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    if a.len() % 2 != 0 {
        return Err(bad(op.span, "revolve takes (radius, height) pairs: an even number of arguments"));
    }
    if a.len() / 2 > MAX_PROFILE_POINTS {
        return Err(bad(
            a[2 * MAX_PROFILE_POINTS].span,
            format!("revolve takes at most {MAX_PROFILE_POINTS} (radius, height) pairs, got {}", a.len() / 2),
        ));
    }
    let mut pts = Vec::with_capacity(a.len() / 2);
    for pair in a.chunks(2) {
        let r = non_negative(cx.num(&pair[0], st, &fr)?, pair[0].span, "a radius")?;
        let y = finite(cx.num(&pair[1], st, &fr)?, pair[1].span, "a height")?;
        pts.push((r, y));
    }
    let rmax = pts.iter().map(|p| p.0).fold(0.0, f32::max);
    let ymin = pts.iter().map(|p| p.1).fold(f32::INFINITY, f32::min);
    let ymax = pts.iter().map(|p| p.1).fold(f32::NEG_INFINITY, f32::max);
    let h = ymax - ymin;
    if rmax <= 0.0 || h <= 0.0 {
        return Err(bad(op.span, "revolve needs a profile with some radius and some height"));
    }
    let c = Vec3::new(st.scope.size.x * 0.5, ymin, st.scope.size.z * 0.5);
    st.scope.origin = st.scope.to_world(c - Vec3::new(rmax, 0.0, rmax));
    st.scope.size = Vec3::new(2.0 * rmax, h, 2.0 * rmax);
    let norm = pts.iter().map(|(r, y)| (r / (2.0 * rmax), (y - ymin) / h)).collect();
    st.geom = Geom::Revolve { profile: cx.add_profile(norm) };
    Ok(())
}

/// `arch(kind, rise)`: an arched panel filling the scope.
pub(super) fn arch<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let kind = string(cx, &a[0], st, &fr)?;
    let k = ArchKind::from_name(&kind).ok_or_else(|| {
        bad(a[0].span, format!("unknown arch kind `{kind}`"))
            .with_help(format!("kinds: {}", crate::lang::ops::ARCH_KINDS.join(", ")))
    })?;
    let rise = non_negative(cx.num(&a[1], st, &fr)?, a[1].span, "the rise")?;
    let s = st.scope.size;
    // A scope of no depth (a face from comp(f)) gets a flat panel with the opening, as
    // CGA is lenient there; a scope of no width or height has no room for an opening.
    if s.x <= 0.0 || s.y <= 0.0 || s.z < 0.0 {
        return Err(bad(
            op.span,
            format!(
                "an arch fills its scope, which must have a width and a height (this one is {:.3} × {:.3} × {:.3})",
                s.x, s.y, s.z
            ),
        )
        .with_help("an arch stands in a vertical face or box: take a facade with comp(f), or size the scope, e.g. s(2, 3, 0.4)"));
    }
    st.geom = Geom::Arch { kind: k, rise: (rise / s.y).min(1.0) };
    Ok(())
}
