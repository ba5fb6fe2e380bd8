//! The operations: what each built-in does to the current shape's state, and the
//! block operations (`split`, `repeat`, `radial`, `comp`, `offset`) that cut a shape
//! into pieces and run each block entry on its piece.

use super::exec::{Deriver, Frame, State};
use super::ir::*;
use super::layout::{self, Item, Size};
use super::tree::*;
use super::Value;
use crate::ast::SizeKind;
use crate::diag::Diagnostic;
use crate::geom::arch::ArchKind;
use crate::geom::dome::DomeProfile;
use crate::geom::Polygon;
use crate::lang::words::{Selector, Word};
use crate::span::Span;
use glam::{Quat, Vec2, Vec3};

/// Segments of a `circle` footprint when none are given.
pub const CIRCLE_SEGMENTS: u32 = 48;

/// Most sides of an `ngon`, segments of a `circle` (in rules, in `comp`/`offset`
/// cutters and in a test's start shape): a footprint is a handful of points, and this
/// bounds what one shape may allocate.
pub const MAX_SIDES: usize = 4096;

/// Most (radius, height) pairs in one `revolve` profile. Its mesh has a ring of
/// vertices per point, so this bounds one mesh before it is built.
pub const MAX_PROFILE_POINTS: usize = 4096;

fn bad(span: Span, msg: impl Into<String>) -> Diagnostic {
    Diagnostic::error("fnt::operation", span, msg)
}

fn finite(v: f64, span: Span, what: &str) -> Result<f32, Diagnostic> {
    if !v.is_finite() {
        return Err(Diagnostic::error("fnt::non_finite", span, format!("{what} is not a finite number")));
    }
    // The model holds f32: a value finite here but infinite there would be dropped.
    let x = v as f32;
    if !x.is_finite() {
        return Err(Diagnostic::error(
            "fnt::non_finite",
            span,
            format!("{what} is {}, beyond what a model can hold (±3.4e38)", super::value::fmt_num(v)),
        ));
    }
    Ok(x)
}

fn non_negative(v: f64, span: Span, what: &str) -> Result<f32, Diagnostic> {
    let v = finite(v, span, what)?;
    if v < 0.0 {
        return Err(Diagnostic::error("fnt::negative_size", span, format!("{what} is negative ({v})"))
            .with_help("sizes are lengths in metres and must be ≥ 0"));
    }
    Ok(v)
}

/// The metric polygon of a normalized one in a plane of the given extent.
pub fn denormalize(p: &Polygon, w: f32, h: f32) -> Polygon {
    let s = Vec2::new(w, h);
    Polygon {
        outer: p.outer.iter().map(|v| *v * s).collect(),
        holes: p.holes.iter().map(|r| r.iter().map(|v| *v * s).collect()).collect(),
    }
}

/// A metric polygon normalized to extent (w, h), with `off` subtracted first.
pub fn normalize(p: &Polygon, off: Vec2, w: f32, h: f32) -> Polygon {
    let inv = Vec2::new(if w > 0.0 { 1.0 / w } else { 0.0 }, if h > 0.0 { 1.0 / h } else { 0.0 });
    Polygon {
        outer: p.outer.iter().map(|v| (*v - off) * inv).collect(),
        holes: p.holes.iter().map(|r| r.iter().map(|v| (*v - off) * inv).collect()).collect(),
    }
}

impl<'r> Deriver<'r> {
    /// The bare first argument, which the compiler made a [`Word`] of the operation's kind.
    pub(super) fn word(e: &Expr) -> Result<Word, Diagnostic> {
        match &e.kind {
            ExprKind::Word(w) => Ok(*w),
            _ => Err(Diagnostic::error("fnt::operation", e.span, "expected a bare word here")),
        }
    }

    fn string(&mut self, e: &Expr, st: &State, fr: &Frame) -> Result<String, Diagnostic> {
        match self.eval(e, st, fr)? {
            Value::Str(s) => Ok(s.to_string()),
            other => Err(Diagnostic::error("fnt::type", e.span, format!("expected a string, found {other}"))),
        }
    }

    /// Evaluates an argument that may be relative (`'x` = x × `of`).
    fn arg_rel(&mut self, e: &Expr, of: f32, st: &State, fr: &Frame) -> Result<f64, Diagnostic> {
        match &e.kind {
            ExprKind::Rel(inner) => Ok(self.num(inner, st, fr)? * of as f64),
            _ => self.num(e, st, fr),
        }
    }

    pub(super) fn add_poly(&mut self, p: Polygon) -> PolyId {
        self.extra_bytes += 8 * (p.outer.len() + p.holes.iter().map(Vec::len).sum::<usize>());
        self.tree.polys.push(p);
        (self.tree.polys.len() - 1) as u32
    }

    /// The metric footprint of a flat or prism geometry, with its plane.
    pub(super) fn footprint(&self, st: &State) -> Option<(Polygon, Plane, bool)> {
        let s = st.scope.size;
        let (poly, plane, round) = match st.geom {
            Geom::Poly { poly, plane, round } => (poly, plane, round),
            Geom::None if s.y == 0.0 => (FULL, Plane::Xz, false),
            Geom::None if s.z == 0.0 => (FULL, Plane::Xy, false),
            _ => return None,
        };
        let (w, h) = match plane {
            Plane::Xz => (s.x, s.z),
            Plane::Xy => (s.x, s.y),
        };
        Some((denormalize(&self.tree.poly(poly), w, h), plane, round))
    }

    fn need_footprint(&self, st: &State, op: &Op, what: &str) -> Result<(Polygon, Plane, bool), Diagnostic> {
        self.footprint(st).ok_or_else(|| {
            bad(
                op.span,
                format!("{what} needs a flat shape (a footprint or a face), but this shape is {}", describe(&st.geom)),
            )
            .with_help("make a footprint first (rect, ngon, circle) or take a face with comp(f)")
        })
    }

    /// Runs one operation; returns whether it consumed the shape.
    pub(super) fn op(&mut self, op: &'r Op, st: &mut State, fr: Frame) -> Result<bool, Diagnostic> {
        let a = &op.args;
        match op.kind {
            OpKind::Rect => {
                let w = non_negative(self.num(&a[0], st, &fr)?, a[0].span, "the width")?;
                let d = non_negative(self.num(&a[1], st, &fr)?, a[1].span, "the depth")?;
                let c = Vec3::new(st.scope.size.x * 0.5, 0.0, st.scope.size.z * 0.5);
                st.scope.origin = st.scope.to_world(c - Vec3::new(w * 0.5, 0.0, d * 0.5));
                st.scope.size = Vec3::new(w, 0.0, d);
                st.geom = Geom::Poly { poly: FULL, plane: Plane::Xz, round: false };
            }
            OpKind::Ngon | OpKind::Circle => {
                let (n, r, round) = if op.kind == OpKind::Ngon {
                    let n = self.num(&a[0], st, &fr)?;
                    if !(3.0..=MAX_SIDES as f64).contains(&n) || n.fract() != 0.0 {
                        return Err(bad(
                            a[0].span,
                            format!(
                                "an ngon needs a whole number of sides from 3 to {MAX_SIDES}, got {}",
                                super::value::fmt_num(n)
                            ),
                        ));
                    }
                    (n as usize, self.num(&a[1], st, &fr)?, false)
                } else {
                    let n = match a.get(1) {
                        Some(e) => self.num(e, st, &fr)?,
                        None => CIRCLE_SEGMENTS as f64,
                    };
                    if !(3.0..=MAX_SIDES as f64).contains(&n) {
                        return Err(bad(op.span, format!("a circle needs 3 to {MAX_SIDES} segments")));
                    }
                    (n as usize, self.num(&a[0], st, &fr)?, true)
                };
                let r = non_negative(r, op.span, "the radius")?;
                let poly = Polygon::regular(n, r);
                self.create(st, poly, round);
            }
            OpKind::Insert => {
                let what = self.string(&a[0], st, &fr)?;
                use crate::lang::names::{asset, Asset, BuiltinAsset};
                st.geom = match (asset(&what), what.as_str()) {
                    (Some(Asset::Builtin(BuiltinAsset::Box)), _) => Geom::Cuboid,
                    (Some(Asset::Builtin(BuiltinAsset::Cylinder)), _) => Geom::Cylinder,
                    (Some(Asset::Builtin(BuiltinAsset::Sphere)), _) => Geom::Sphere,
                    (Some(Asset::File), path) => {
                        let full = match crate::fs::asset_path(&self.rs.sources, &self.rs.base_dir, path) {
                            Ok(full) => full,
                            Err(e) => return Err(crate::geom::asset::refused(path, &self.rs.base_dir, &e, a[0].span)),
                        };
                        let id = match self.tree.assets.iter().position(|p| *p == full) {
                            Some(i) => i,
                            None => {
                                self.tree.assets.push(full);
                                self.tree.assets.len() - 1
                            }
                        };
                        Geom::Asset(id as u32)
                    }
                    (None, other) => {
                        return Err(Diagnostic::error("fnt::asset", a[0].span, format!("cannot insert `{other}`"))
                            .with_help("insert \"box\", \"cylinder\", \"sphere\" or a path to a .glb/.gltf file"))
                    }
                };
            }
            OpKind::Translate => {
                let s = st.scope.size;
                let v = Vec3::new(
                    finite(self.arg_rel(&a[0], s.x, st, &fr)?, a[0].span, "x")?,
                    finite(self.arg_rel(&a[1], s.y, st, &fr)?, a[1].span, "y")?,
                    finite(self.arg_rel(&a[2], s.z, st, &fr)?, a[2].span, "z")?,
                );
                st.scope.origin += st.scope.rot * v;
            }
            OpKind::Scale => {
                let s = st.scope.size;
                st.scope.size = Vec3::new(
                    non_negative(self.arg_rel(&a[0], s.x, st, &fr)?, a[0].span, "the x size")?,
                    non_negative(self.arg_rel(&a[1], s.y, st, &fr)?, a[1].span, "the y size")?,
                    non_negative(self.arg_rel(&a[2], s.z, st, &fr)?, a[2].span, "the z size")?,
                );
            }
            OpKind::Rotate => {
                let x = finite(self.num(&a[0], st, &fr)?, a[0].span, "the angle")?;
                let y = finite(self.num(&a[1], st, &fr)?, a[1].span, "the angle")?;
                let z = finite(self.num(&a[2], st, &fr)?, a[2].span, "the angle")?;
                let q = Quat::from_euler(glam::EulerRot::XYZ, x.to_radians(), y.to_radians(), z.to_radians());
                st.scope.rot = (st.scope.rot * q).normalize();
            }
            OpKind::Center => {
                let Word::Center(axes) = Self::word(&a[0])? else {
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
            }
            OpKind::Extrude | OpKind::Taper => {
                let h = finite(self.num(&a[0], st, &fr)?, a[0].span, "the height")?;
                let top = if op.kind == OpKind::Taper {
                    let t = finite(self.num(&a[1], st, &fr)?, a[1].span, "the top scale")?;
                    if !(0.0..=1.0).contains(&t) {
                        return Err(bad(a[1].span, format!("taper's top scale must be within 0 to 1, got {t}")));
                    }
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
                            format!("extrude needs a flat shape, but this shape is {}", describe(&other)),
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
            }
            OpKind::RoofPyramid => {
                let angle = finite(self.num(&a[0], st, &fr)?, a[0].span, "the angle")?;
                if !(0.0..90.0).contains(&angle) {
                    return Err(bad(a[0].span, format!("a roof angle must be within 0 to 90 degrees, got {angle}")));
                }
                let (poly, plane, _) = self.need_footprint(st, op, "roof_pyramid")?;
                if plane != Plane::Xz {
                    return Err(bad(op.span, "roof_pyramid needs a horizontal footprint"));
                }
                let h = crate::geom::roof::pyramid_height(&poly, angle);
                st.scope.size.y = h;
                let id = self.flat_poly_id(st);
                st.geom = Geom::Roof { poly: id, angle };
            }
            OpKind::Dome => {
                let h = non_negative(self.num(&a[0], st, &fr)?, a[0].span, "the dome height")?;
                let profile = match a.get(1) {
                    Some(e) => {
                        let p = self.string(e, st, &fr)?;
                        DomeProfile::from_name(&p).ok_or_else(|| {
                            bad(e.span, format!("unknown dome profile `{p}`"))
                                .with_help(format!("profiles: {}", crate::lang::ops::DOME_PROFILES.join(", ")))
                        })?
                    }
                    None => DomeProfile::Hemisphere,
                };
                let (_, plane, _) = self.need_footprint(st, op, "dome")?;
                if plane != Plane::Xz {
                    return Err(bad(op.span, "a dome needs a horizontal footprint"));
                }
                st.scope.size.y = h;
                let id = self.flat_poly_id(st);
                st.geom = Geom::Dome { poly: id, profile };
            }
            OpKind::Revolve => {
                if a.len() % 2 != 0 {
                    return Err(bad(op.span, "revolve takes (radius, height) pairs: an even number of arguments"));
                }
                if a.len() / 2 > MAX_PROFILE_POINTS {
                    return Err(bad(
                        a[2 * MAX_PROFILE_POINTS].span,
                        format!(
                            "revolve takes at most {MAX_PROFILE_POINTS} (radius, height) pairs, got {}",
                            a.len() / 2
                        ),
                    ));
                }
                let mut pts = Vec::with_capacity(a.len() / 2);
                for pair in a.chunks(2) {
                    let r = non_negative(self.num(&pair[0], st, &fr)?, pair[0].span, "a radius")?;
                    let y = finite(self.num(&pair[1], st, &fr)?, pair[1].span, "a height")?;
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
                self.tree.profiles.push(norm);
                st.geom = Geom::Revolve { profile: (self.tree.profiles.len() - 1) as u32 };
            }
            OpKind::Arch => {
                let kind = self.string(&a[0], st, &fr)?;
                let k = ArchKind::from_name(&kind).ok_or_else(|| {
                    bad(a[0].span, format!("unknown arch kind `{kind}`"))
                        .with_help(format!("kinds: {}", crate::lang::ops::ARCH_KINDS.join(", ")))
                })?;
                let rise = non_negative(self.num(&a[1], st, &fr)?, a[1].span, "the rise")?;
                let s = st.scope.size;
                if s.x <= 0.0 || s.y <= 0.0 || s.z <= 0.0 {
                    return Err(bad(op.span, format!(
                        "an arch fills its scope, which must have width, height and depth (this one is {:.3} × {:.3} × {:.3})",
                        s.x, s.y, s.z
                    ))
                    .with_help("give the scope a depth first, e.g. s('1, '1, 0.4)"));
                }
                st.geom = Geom::Arch { kind: k, rise: (rise / s.y).min(1.0) };
            }
            OpKind::Subtract => {
                let (poly, plane, round) = self.need_footprint(st, op, "subtract")?;
                let kind = self.string(&a[0], st, &fr)?;
                let s = st.scope.size;
                let (w, h) = match plane {
                    Plane::Xz => (s.x, s.z),
                    Plane::Xy => (s.x, s.y),
                };
                let c = Vec2::new(w * 0.5, h * 0.5);
                let cutter = match kind.as_str() {
                    "ngon" if a.len() == 3 => {
                        let n = self.num(&a[1], st, &fr)?;
                        if !(3.0..=MAX_SIDES as f64).contains(&n) {
                            return Err(bad(a[1].span, format!("an ngon needs 3 to {MAX_SIDES} sides")));
                        }
                        Polygon::regular(n as usize, non_negative(self.num(&a[2], st, &fr)?, a[2].span, "the radius")?)
                    }
                    "circle" if a.len() == 2 => Polygon::regular(
                        CIRCLE_SEGMENTS as usize,
                        non_negative(self.num(&a[1], st, &fr)?, a[1].span, "the radius")?,
                    ),
                    "rect" if a.len() == 3 => {
                        let rw = non_negative(self.num(&a[1], st, &fr)?, a[1].span, "the width")?;
                        let rd = non_negative(self.num(&a[2], st, &fr)?, a[2].span, "the depth")?;
                        Polygon::rect(rw, rd).translated(Vec2::new(-rw * 0.5, -rd * 0.5))
                    }
                    _ => {
                        return Err(bad(op.span, format!("cannot subtract `{kind}` with {} numbers", a.len() - 1))
                            .with_help(
                                "write subtract(\"ngon\", n, r), subtract(\"circle\", r) or subtract(\"rect\", w, d)",
                            ))
                    }
                };
                let cutter = cutter.translated(c);
                let mut pieces = poly.subtract(&cutter);
                pieces.sort_by(|p, q| q.area().total_cmp(&p.area()));
                let Some(first) = pieces.into_iter().next() else {
                    return Err(bad(op.span, "subtract removed the whole footprint"));
                };
                let id = self.add_poly(normalize(&first, Vec2::ZERO, w, h));
                st.geom = Geom::Poly { poly: id, plane, round };
            }
            OpKind::Color => {
                let mut look = self.tree.looks[st.look as usize].clone();
                look.color = if a.len() == 3 {
                    let mut c = [0.0; 3];
                    for i in 0..3 {
                        c[i] = self.num(&a[i], st, &fr)?.clamp(0.0, 1.0) as f32;
                    }
                    c
                } else if a.len() == 1 {
                    let s = self.string(&a[0], st, &fr)?;
                    parse_hex(&s).ok_or_else(|| {
                        Diagnostic::error("fnt::color", a[0].span, format!("`{s}` is not a colour"))
                            .with_help("write a colour as \"#rrggbb\" or as color(r, g, b) with 0..1 components")
                    })?
                } else {
                    return Err(bad(op.span, "color takes \"#rrggbb\" or three numbers"));
                };
                st.look = self.look_id(look);
            }
            OpKind::Material => {
                let full = self.string(&a[0], st, &fr)?;
                // "marble2" is material("marble", 2).
                let digits = full.len() - full.trim_end_matches(|c: char| c.is_ascii_digit()).len();
                let (name, suffix) = full.split_at(full.len() - digits);
                let kind = crate::scene::TextureKind::from_name(name).ok_or_else(|| {
                    Diagnostic::error("fnt::material", a[0].span, format!("unknown material `{full}`")).with_help(
                        "materials: stone, marble, wood, lead, bronze, with an optional variant (\"marble2\")",
                    )
                })?;
                let variant = match a.get(1) {
                    None if !suffix.is_empty() => suffix.parse::<u32>().unwrap_or(1).max(1),
                    Some(e) => {
                        let v = self.num(e, st, &fr)?;
                        if v < 1.0 || v.fract() != 0.0 || v > 64.0 {
                            return Err(Diagnostic::error(
                                "fnt::material",
                                e.span,
                                format!(
                                    "a material variant is a whole number from 1, got {}",
                                    super::value::fmt_num(v)
                                ),
                            ));
                        }
                        v as u32
                    }
                    None => 1,
                };
                let mut look = self.tree.looks[st.look as usize].clone();
                look.texture = Some((kind, variant));
                look.color = [1.0, 1.0, 1.0];
                st.look = self.look_id(look);
            }
            OpKind::Uv => {
                let s = self.num(&a[0], st, &fr)?;
                if !(s > 0.0 && s.is_finite()) {
                    return Err(bad(a[0].span, "uv scale must be a positive number of metres per texture tile"));
                }
                let mut look = self.tree.looks[st.look as usize].clone();
                look.uv_scale = s as f32;
                st.look = self.look_id(look);
            }
            OpKind::Label => {
                let s = self.string(&a[0], st, &fr)?;
                st.label = self.intern_label(&s, op.span)?;
            }
            OpKind::Print => {
                let v = self.eval(&a[0], st, &fr)?;
                let place = match self.rs.sources.get(op.span.file) {
                    Some(f) => {
                        let (l, c) = f.line_col(op.span.start);
                        format!("{}:{l}:{c}", f.name)
                    }
                    None => String::new(),
                };
                let text = match &v {
                    Value::Str(s) => s.to_string(),
                    other => other.to_string(),
                };
                self.print_line(format!("{place}: {text}"), op.span)?;
            }
            OpKind::Split | OpKind::Repeat => return self.split(op, st, fr).map(|_| true),
            OpKind::Radial => return self.radial(op, st, fr).map(|_| true),
            OpKind::Comp => return self.comp(op, st, fr).map(|_| true),
            OpKind::Offset => return self.offset(op, st, fr),
        }
        Ok(false)
    }

    /// A state whose scope is the bounding box of a metric polygon lying in the
    /// current scope's plane, holding that polygon.
    pub(super) fn fit_flat(&mut self, st: &State, poly: &Polygon, plane: Plane, round: bool) -> State {
        let (lo, hi) = poly.bounds();
        let size2 = (hi - lo).max(Vec2::ZERO);
        let (shift, size) = match plane {
            Plane::Xz => (Vec3::new(lo.x, 0.0, lo.y), Vec3::new(size2.x, 0.0, size2.y)),
            Plane::Xy => (Vec3::new(lo.x, lo.y, 0.0), Vec3::new(size2.x, size2.y, 0.0)),
        };
        let rect = poly.outer.len() == 4
            && poly.holes.is_empty()
            && (poly.area() - size2.x * size2.y).abs() <= 1e-5 * (size2.x * size2.y).max(1e-12);
        let id = if rect { FULL } else { self.add_poly(normalize(poly, lo, size2.x, size2.y)) };
        let mut scope = st.scope;
        scope.origin = st.scope.to_world(shift);
        scope.size = size;
        State { scope, geom: Geom::Poly { poly: id, plane, round }, ..*st }
    }

    /// The current flat geometry's polygon id (FULL for an empty flat scope).
    fn flat_poly_id(&self, st: &State) -> PolyId {
        match st.geom {
            Geom::Poly { poly, .. } => poly,
            _ => FULL,
        }
    }

    /// Replaces the shape by a new footprint centred on the scope's centre (at its floor).
    pub(super) fn create(&mut self, st: &mut State, poly: Polygon, round: bool) {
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
            let id = self.add_poly(normalize(&poly, lo, size.x, size.y));
            Geom::Poly { poly: id, plane: Plane::Xz, round }
        };
    }

    /// Runs a block entry's body on a piece; a piece no successor took becomes a
    /// terminal named after the enclosing rule.
    pub(super) fn piece(&mut self, body: &'r Body, mut st: State, fr: Frame, span: Span) -> Result<(), Diagnostic> {
        let fr2 = Frame { prev: st.scope, own: false, ..fr };
        if !self.body(body, &mut st, fr2)? {
            self.emit(&st, Target::Terminal(fr.rule_sym), Vec::new(), span)?;
        }
        Ok(())
    }

    fn split(&mut self, op: &'r Op, st: &State, fr: Frame) -> Result<(), Diagnostic> {
        let Word::Axis(axis) = Self::word(&op.args[0])? else {
            return Err(bad(op.args[0].span, "split takes x, y, z or angle"));
        };
        let entries = op.block.as_deref().unwrap_or(&[]);
        let Some(axis) = axis.index() else {
            return self.split_angle(op, st, fr, entries);
        };
        let len = st.scope.size[axis];
        // repeat(axis, w) { A } is split(axis) { { ~w: A }* }
        let (items, flat) = if op.kind == OpKind::Repeat {
            let w = self.num(&op.args[1], st, &fr)?;
            if !(w > 0.0 && w.is_finite()) {
                return Err(bad(op.args[1].span, "repeat needs a positive tile size"));
            }
            let flat: Vec<(&'r Body, Span)> = entries
                .iter()
                .filter_map(|e| match e {
                    Entry::Item { body, span, .. } => Some((body, *span)),
                    Entry::Repeat(..) => None,
                })
                .collect();
            let items =
                vec![Item::Group(flat.iter().enumerate().map(|(i, _)| Item::Leaf(i, Size::Float(w))).collect())];
            (items, flat)
        } else {
            let mut flat = Vec::new();
            let items = self.items(entries, len, st, &fr, &mut flat)?;
            (items, flat)
        };
        let lay = layout::layout(len as f64, &items);
        if lay.overflow {
            self.warn(
                Diagnostic::warning(
                    "fnt::split_overflow",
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
            let geoms = self.cut(st, axis, lo, hi, op.span)?;
            let mut scope = st.scope;
            scope.origin += scope.axes()[axis] * p.start as f32;
            scope.size[axis] = p.len as f32;
            let frame = Frame { index: i as f64, count, ..fr };
            for g in geoms {
                let piece = State { scope, geom: g, ..*st };
                self.piece(body, piece, frame, span)?;
            }
        }
        Ok(())
    }

    fn items(
        &mut self,
        entries: &'r [Entry],
        len: f32,
        st: &State,
        fr: &Frame,
        flat: &mut Vec<(&'r Body, Span)>,
    ) -> Result<Vec<Item>, Diagnostic> {
        let mut out = Vec::with_capacity(entries.len());
        for e in entries {
            match e {
                Entry::Repeat(inner, _) => {
                    let group = self.items(inner, len, st, fr, flat)?;
                    out.push(Item::Group(group));
                }
                Entry::Item { head, body, span } => {
                    let size = match head {
                        Head::Size(kind, ex) => {
                            let v = self.num(ex, st, fr)?;
                            if !v.is_finite() || v < 0.0 {
                                return Err(Diagnostic::error(
                                    "fnt::negative_size",
                                    ex.span,
                                    format!("a split size must be a number ≥ 0, got {}", super::value::fmt_num(v)),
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
                            return Err(bad(
                                *s,
                                "a split entry needs a size such as `2`, `'0.5` or `~1`, not a selector",
                            ))
                        }
                    };
                    out.push(Item::Leaf(flat.len(), size));
                    flat.push((body, *span));
                }
            }
        }
        Ok(out)
    }

    /// The geometry of the slab [lo, hi] (fractions) of a shape along an axis.
    fn cut(&mut self, st: &State, axis: usize, lo: f32, hi: f32, span: Span) -> Result<Vec<Geom>, Diagnostic> {
        let clip = |d: &mut Self, poly: PolyId, a2: usize| -> Vec<PolyId> {
            if poly == FULL {
                return vec![FULL];
            }
            let p = d.tree.polys[poly as usize].clone();
            let w = (hi - lo).max(1e-12);
            p.clip_range(a2, lo, hi)
                .into_iter()
                .map(|piece| {
                    let (o, s) = if a2 == 0 {
                        (Vec2::new(lo, 0.0), Vec2::new(w, 1.0))
                    } else {
                        (Vec2::new(0.0, lo), Vec2::new(1.0, w))
                    };
                    d.add_poly(normalize(&piece, o, s.x, s.y))
                })
                .collect()
        };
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
                        clip(self, poly, a2).into_iter().map(|p| Geom::Poly { poly: p, plane, round }).collect()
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
                    return Err(bad(span, "a tapered shape cannot be split")
                        .with_help("split the footprint before tapering it"));
                }
                if along {
                    vec![st.geom]
                } else {
                    clip(self, poly, a2.unwrap_or(0))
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

    fn split_angle(&mut self, op: &'r Op, st: &State, fr: Frame, entries: &'r [Entry]) -> Result<(), Diagnostic> {
        let (poly, plane, round) = self.need_footprint(st, op, "split(angle)")?;
        if plane != Plane::Xz {
            return Err(bad(op.span, "split(angle) needs a horizontal footprint"));
        }
        let mut flat = Vec::new();
        let items = self.items(entries, 360.0, st, &fr, &mut flat)?;
        let lay = layout::layout(360.0, &items);
        if lay.overflow {
            self.warn(Diagnostic::warning(
                "fnt::split_overflow",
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
                let piece = self.fit_flat(st, &wedge, plane, round);
                self.piece(body, piece, frame, span)?;
            }
        }
        Ok(())
    }

    fn radial(&mut self, op: &'r Op, st: &State, fr: Frame) -> Result<(), Diagnostic> {
        let n = self.num(&op.args[0], st, &fr)?;
        if !(1.0..=100_000.0).contains(&n) || n.fract() != 0.0 {
            return Err(bad(
                op.args[0].span,
                format!("radial needs a whole number of copies from 1, got {}", super::value::fmt_num(n)),
            ));
        }
        let start = match op.args.get(1) {
            Some(e) => self.num(e, st, &fr)?,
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
                    self.piece(body, piece, frame, *span)?;
                }
            }
        }
        Ok(())
    }

    fn offset(&mut self, op: &'r Op, st: &mut State, fr: Frame) -> Result<bool, Diagnostic> {
        let d = finite(self.num(&op.args[0], st, &fr)?, op.args[0].span, "the offset")?;
        let (poly, plane, round) = self.need_footprint(st, op, "offset")?;
        let Some(entries) = op.block.as_deref() else {
            let inside = poly.offset(d);
            let Some(first) = inside.into_iter().max_by(|a, b| a.area().total_cmp(&b.area())) else {
                return Err(bad(op.span, format!("offset({d}) leaves nothing of this footprint")));
            };
            *st = self.fit_flat(st, &first, plane, round);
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
                        "fnt::selector",
                        *span,
                        format!("`offset` has no part `{}`", other.name()),
                    )
                    .with_help("offset's parts are inside, border and all"))
                }
            };
            let count = pieces.len() as f64;
            for (i, p) in pieces.into_iter().enumerate() {
                let piece = self.fit_flat(st, &p, plane, round);
                self.piece(body, piece, Frame { index: i as f64, count, ..fr }, *span)?;
            }
        }
        Ok(true)
    }
}

/// A few words for a geometry, in messages.
pub fn describe(g: &Geom) -> &'static str {
    match g {
        Geom::None => "an empty scope",
        Geom::Poly { .. } => "a flat polygon",
        Geom::Prism { .. } => "an extruded mass",
        Geom::Cuboid => "a box",
        Geom::Cylinder => "a cylinder",
        Geom::Sphere => "a sphere",
        Geom::Roof { .. } => "a pyramid roof",
        Geom::Dome { .. } => "a dome",
        Geom::Revolve { .. } => "a surface of revolution",
        Geom::Arch { .. } => "an arch panel",
        Geom::Asset(_) => "an inserted asset",
    }
}

/// Parses `#rgb` / `#rrggbb` into sRGB components.
pub fn parse_hex(s: &str) -> Option<[f32; 3]> {
    let h = s.strip_prefix('#')?;
    let digits: Vec<u32> = h.chars().map(|c| c.to_digit(16)).collect::<Option<_>>()?;
    let (r, g, b) = match digits.len() {
        3 => (digits[0] * 17, digits[1] * 17, digits[2] * 17),
        6 => (digits[0] * 16 + digits[1], digits[2] * 16 + digits[3], digits[4] * 16 + digits[5]),
        _ => return None,
    };
    Some([r as f32 / 255.0, g as f32 / 255.0, b as f32 / 255.0])
}
