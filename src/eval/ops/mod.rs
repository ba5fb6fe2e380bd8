//! The operations, one file per family, over a narrow context ([`Ctx`]): an operation
//! sees its arguments, the shape's [`State`], the block bindings ([`Frame`]) and what
//! [`Ctx`] offers — evaluating an argument, adding a polygon, a profile, an asset, a
//! look or a label, a print or a warning, and running a block entry's body on a piece.
//! It knows nothing of the work stack, the threads or the budgets' sharing; the
//! interpreter (`super::interp`) implements [`Ctx`] and calls [`run`].
//!
//! - [`create`]: new footprints and inserted shapes (`rect`, `ngon`, `circle`, `i`);
//! - [`transform`]: the scope (`t`, `s`, `r`, `center`) and a reflection in it (`mirror`);
//! - [`grow`]: masses raised on a footprint (`extrude`, `taper`, `roof_pyramid`, `dome`,
//!   `revolve`, `arch`);
//! - [`footprint`]: reshaping a footprint (`subtract`, `offset`, `setback`, `inner_rect`);
//! - [`split`]: cutting a scope into pieces (`split`, `repeat`, `radial`);
//! - [`comp`]: faces, edges and vertices as shapes (`comp`);
//! - [`look`]: what a shape looks like and says (`color`, `material`, `uv`, `label`, `print`).

use crate::lang::codes::Code;
pub(crate) mod comp;
pub(crate) mod create;
pub(crate) mod footprint;
pub(crate) mod grow;
pub(crate) mod look;
pub(crate) mod split;
pub(crate) mod transform;

use super::compile::Ruleset;
use super::ir::*;
use super::tree::*;
use super::Value;
use crate::diag::Diagnostic;
use crate::geom::Polygon;
use crate::lang::names::Cutter;
use crate::lang::words::Word;
use crate::span::Span;
use glam::{Vec2, Vec3};

pub use create::{CIRCLE_SEGMENTS, MAX_SIDES};

/// The state of the shape a rule is working on.
#[derive(Debug, Clone, Copy)]
pub struct State {
    /// Its scope.
    pub scope: Scope,
    /// Its geometry.
    pub geom: Geom,
    /// Its look.
    pub look: u32,
    /// Its label.
    pub label: u32,
}

/// Bindings visible while a body runs.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    /// The rule's arguments.
    pub args: &'a [Value],
    /// `index` inside a block.
    pub index: f64,
    /// `count` inside a block.
    pub count: f64,
    /// `angle` inside a block.
    pub angle: f64,
    /// The scope when the rule (or the innermost `[ ]`) began, for `center`.
    pub prev: Scope,
    /// The enclosing rule's name, for pieces left without a successor.
    pub rule_sym: u32,
    /// True while the rule's own shape is the current shape (not a block piece or a
    /// `[ ]` copy), so `NIL` deletes the node itself.
    pub own: bool,
}

/// What an operation may ask of the derivation. Every method that adds to the tree
/// counts what it adds against the budgets; an operation never touches the tree but
/// through these.
pub trait Ctx<'r> {
    /// The ruleset being derived (sources, base directory).
    fn ruleset(&self) -> &'r Ruleset;
    /// The tree so far, to read polygons and looks.
    fn tree(&self) -> &ShapeTree;
    /// Evaluates an expression in the context of a shape.
    fn eval(&mut self, e: &Expr, st: &State, fr: &Frame) -> Result<Value, Diagnostic>;
    /// Evaluates to a number.
    fn num(&mut self, e: &Expr, st: &State, fr: &Frame) -> Result<f64, Diagnostic>;
    /// Stores a (normalized) polygon.
    fn add_poly(&mut self, p: Polygon) -> PolyId;
    /// Stores a normalized `revolve` profile.
    fn add_profile(&mut self, profile: Vec<(f32, f32)>) -> u32;
    /// The id of an asset file (stored once).
    fn asset_id(&mut self, full: std::path::PathBuf) -> u32;
    /// Interns a look.
    fn look_id(&mut self, look: Look) -> u32;
    /// Interns a label.
    fn intern_label(&mut self, name: &str, span: Span) -> Result<u32, Diagnostic>;
    /// Buffers a `print` line.
    fn print(&mut self, line: String, span: Span) -> Result<(), Diagnostic>;
    /// Records `report(name, value)` on the shape whose rule is running.
    fn report(&mut self, name: std::sync::Arc<str>, value: f64, span: Span) -> Result<(), Diagnostic>;
    /// Records a warning (once per place).
    fn warn(&mut self, d: Diagnostic);
    /// Runs a block entry's body on a piece; a piece no successor took becomes a
    /// terminal named after the enclosing rule.
    fn piece(&mut self, body: &'r Body, st: State, fr: Frame, span: Span) -> Result<(), Diagnostic>;
    /// Counts `n` pieces of work against the work budget (see
    /// [`crate::eval::Budget::max_work`]): a piece laid out, a polygon's corners cut.
    fn work(&mut self, _n: u64, _span: Span) -> Result<(), Diagnostic> {
        Ok(())
    }
    /// Buffers for a split to lay itself out in (kept from an earlier split if there is one).
    fn scratch(&mut self) -> split::Scratch<'r> {
        split::Scratch::default()
    }
    /// Gives a split's buffers back for the next split.
    fn recycle(&mut self, _sc: split::Scratch<'r>) {}
    /// The look a look operation with literal arguments made of look `from` before, if it
    /// was run on it (see `memo_look`).
    fn look_memo(&mut self, _from: u32, _op: &'r Op) -> Option<u32> {
        None
    }
    /// Remembers the look a look operation with literal arguments made of look `from`.
    fn set_look_memo(&mut self, _from: u32, _op: &'r Op, _to: u32) {}
}

/// Runs one operation; returns whether it consumed the shape.
pub fn run<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<bool, Diagnostic> {
    match op.kind {
        OpKind::Rect => create::rect(cx, op, st, fr)?,
        OpKind::Ngon | OpKind::Circle => create::ngon(cx, op, st, fr)?,
        OpKind::Polygon => create::polygon(cx, op, st, fr)?,
        OpKind::Insert => create::insert(cx, op, st, fr)?,
        OpKind::Translate => transform::translate(cx, op, st, fr)?,
        OpKind::Scale => transform::scale(cx, op, st, fr)?,
        OpKind::Rotate => transform::rotate(cx, op, st, fr)?,
        OpKind::Center => transform::center(cx, op, st, fr)?,
        OpKind::Mirror => transform::mirror(cx, op, st)?,
        OpKind::Extrude | OpKind::Taper => grow::extrude(cx, op, st, fr)?,
        OpKind::RoofPyramid => grow::roof_pyramid(cx, op, st, fr)?,
        OpKind::RoofHip | OpKind::RoofGable | OpKind::RoofShed => grow::roof(cx, op, st, fr)?,
        OpKind::Dome => grow::dome(cx, op, st, fr)?,
        OpKind::Revolve => grow::revolve(cx, op, st, fr)?,
        OpKind::Arch => grow::arch(cx, op, st, fr)?,
        OpKind::Subtract => footprint::subtract(cx, op, st, fr)?,
        OpKind::Color => memo_look(cx, op, st, |cx, st| {
            look::color(cx, op, st, fr)?;
            create::paint_over(cx, st, asset_look::OWN);
            Ok(())
        })?,
        OpKind::Material => memo_look(cx, op, st, |cx, st| {
            look::material(cx, op, st, fr)?;
            create::paint_over(cx, st, asset_look::OWN);
            Ok(())
        })?,
        OpKind::Uv => memo_look(cx, op, st, |cx, st| look::uv(cx, op, st, fr))?,
        OpKind::UvProject => look::uv_project(cx, op, st, fr)?,
        OpKind::Texture => {
            look::texture(cx, op, st, fr)?;
            create::paint_over(cx, st, asset_look::OWN)
        }
        OpKind::Roughness => {
            look::factor(cx, op, st, fr)?;
            create::paint_over(cx, st, asset_look::ROUGHNESS)
        }
        OpKind::Metallic => {
            look::factor(cx, op, st, fr)?;
            create::paint_over(cx, st, asset_look::METALLIC)
        }
        OpKind::Emissive => {
            look::emissive(cx, op, st, fr)?;
            create::paint_over(cx, st, asset_look::EMISSIVE)
        }
        OpKind::Label => look::label(cx, op, st, fr)?,
        OpKind::Print => look::print(cx, op, st, fr)?,
        OpKind::Report => look::report(cx, op, st, fr)?,
        OpKind::Split | OpKind::Repeat => return split::split(cx, op, st, fr).map(|_| true),
        OpKind::Radial => return split::radial(cx, op, st, fr).map(|_| true),
        OpKind::Comp => return comp::comp(cx, op, st, fr).map(|_| true),
        OpKind::Offset => return footprint::offset(cx, op, st, fr),
        OpKind::Setback => return footprint::setback(cx, op, st, fr).map(|_| true),
        OpKind::InnerRect => footprint::inner_rect(cx, op, st)?,
    }
    Ok(false)
}

/// Runs a look operation that depends on nothing but the shape's look and its arguments
/// (`color`, `material`, `uv`): when those are all literals, the look it makes of a look
/// is the same every time, so it is asked of the context before the work is done (the
/// city paints 26 880 windows with one `color("#33475b")`).
fn memo_look<'r, C: Ctx<'r>>(
    cx: &mut C,
    op: &'r Op,
    st: &mut State,
    run: impl FnOnce(&mut C, &mut State) -> Result<(), Diagnostic>,
) -> Result<(), Diagnostic> {
    if !op.args.iter().all(|a| matches!(a.kind, ExprKind::Const(_))) {
        return run(cx, st);
    }
    let from = st.look;
    if let Some(to) = cx.look_memo(from, op) {
        st.look = to;
        return Ok(());
    }
    run(cx, st)?;
    cx.set_look_memo(from, op, st.look);
    Ok(())
}

/// An operation's argument or shape is wrong (`fnt::operation`).
pub(super) fn bad(span: Span, msg: impl Into<String>) -> Diagnostic {
    Diagnostic::error(Code::Operation, span, msg)
}

/// A number as the model's f32, refused when not finite there.
pub(super) fn finite(v: f64, span: Span, what: &str) -> Result<f32, Diagnostic> {
    if !v.is_finite() {
        return Err(Diagnostic::error(Code::NonFinite, span, format!("{what} is not a finite number")));
    }
    // The model holds f32: a value finite here but infinite there would be dropped.
    let x = v as f32;
    if !x.is_finite() {
        return Err(Diagnostic::error(
            Code::NonFinite,
            span,
            format!("{what} is {}, beyond what a model can hold (±3.4e38)", super::value::fmt_num(v)),
        ));
    }
    Ok(x)
}

/// A size: finite and ≥ 0.
pub(super) fn non_negative(v: f64, span: Span, what: &str) -> Result<f32, Diagnostic> {
    let v = finite(v, span, what)?;
    if v < 0.0 {
        return Err(Diagnostic::error(Code::NegativeSize, span, format!("{what} is negative ({v})"))
            .with_help("sizes are lengths in metres and must be ≥ 0"));
    }
    Ok(v)
}

/// The bare first argument, which the compiler made a [`Word`] of the operation's kind.
pub(super) fn word(e: &Expr) -> Result<Word, Diagnostic> {
    match &e.kind {
        ExprKind::Word(w) => Ok(*w),
        _ => Err(Diagnostic::error(Code::Operation, e.span, "expected a bare word here")),
    }
}

/// `subtract`'s first argument, which the compiler made a [`Cutter`].
pub(super) fn cutter(e: &Expr) -> Result<Cutter, Diagnostic> {
    match &e.kind {
        ExprKind::Cutter(c) => Ok(*c),
        _ => Err(Diagnostic::error(Code::Operation, e.span, "expected the shape to cut here")),
    }
}

/// Evaluates a string argument.
pub(super) fn string<'r>(cx: &mut impl Ctx<'r>, e: &Expr, st: &State, fr: &Frame) -> Result<String, Diagnostic> {
    match cx.eval(e, st, fr)? {
        Value::Str(s) => Ok(s.to_string()),
        other => Err(Diagnostic::error(Code::Type, e.span, format!("expected a string, found {other}"))),
    }
}

/// Evaluates an argument that may be relative (`'x` = x × `of`).
pub(super) fn arg_rel<'r>(cx: &mut impl Ctx<'r>, e: &Expr, of: f32, st: &State, fr: &Frame) -> Result<f64, Diagnostic> {
    match &e.kind {
        ExprKind::Rel(inner) => Ok(cx.num(inner, st, fr)? * of as f64),
        _ => cx.num(e, st, fr),
    }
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

/// The metric footprint of a flat or prism geometry, with its plane.
pub(super) fn footprint(tree: &ShapeTree, st: &State) -> Option<(Polygon, Plane, bool)> {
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
    Some((denormalize(&tree.poly(poly), w, h), plane, round))
}

/// For the operations that are lenient as CGA is (`taper`, `dome`, the roofs): a mass,
/// a primitive or a filled scope stands on the floor of its scope, and the operation
/// builds on that footprint instead of refusing the shape. The shape becomes its
/// footprint (the base of its scope; an extruded mass keeps its polygon, a cylinder or
/// sphere gives a circle, anything else the scope's rectangle). Flat shapes and empty
/// flat scopes are left as they are, so a vertical face is still refused.
pub(super) fn onto_floor<'r>(cx: &mut impl Ctx<'r>, st: &mut State) {
    let s = st.scope.size;
    let (poly, round) = match st.geom {
        Geom::Poly { .. } => return,
        Geom::None if s.y == 0.0 || s.z == 0.0 => return,
        Geom::Prism { poly, plane: Plane::Xz, round, .. } => (poly, round),
        Geom::Roof { poly, .. } | Geom::Dome { poly, .. } => (poly, false),
        Geom::Cylinder | Geom::Sphere => {
            let circle = Polygon::regular(create::CIRCLE_SEGMENTS as usize, 1.0);
            (cx.add_poly(normalize(&circle, Vec2::splat(-1.0), 2.0, 2.0)), true)
        }
        _ => (FULL, false),
    };
    st.scope.size.y = 0.0;
    st.geom = Geom::Poly { poly, plane: Plane::Xz, round };
}

/// [`footprint`], or an error naming the operation that needs one.
pub(super) fn need_footprint(
    tree: &ShapeTree,
    st: &State,
    op: &Op,
    what: &str,
) -> Result<(Polygon, Plane, bool), Diagnostic> {
    footprint(tree, st).ok_or_else(|| {
        bad(
            op.span,
            format!("{what} needs a flat shape (a footprint or a face), but this shape is {}", describe(&st.geom)),
        )
        .with_help("make a footprint first (rect, ngon, circle) or take a face with comp(f)")
    })
}

/// A state whose scope is the bounding box of a metric polygon lying in the
/// current scope's plane, holding that polygon.
pub(super) fn fit_flat<'r>(cx: &mut impl Ctx<'r>, st: &State, poly: &Polygon, plane: Plane, round: bool) -> State {
    let (lo, hi) = poly.bounds();
    let size2 = (hi - lo).max(Vec2::ZERO);
    let (shift, size) = match plane {
        Plane::Xz => (Vec3::new(lo.x, 0.0, lo.y), Vec3::new(size2.x, 0.0, size2.y)),
        Plane::Xy => (Vec3::new(lo.x, lo.y, 0.0), Vec3::new(size2.x, size2.y, 0.0)),
    };
    let rect = poly.outer.len() == 4
        && poly.holes.is_empty()
        && (poly.area() - size2.x * size2.y).abs() <= 1e-5 * (size2.x * size2.y).max(1e-12);
    let id = if rect { FULL } else { cx.add_poly(normalize(poly, lo, size2.x, size2.y)) };
    let mut scope = st.scope;
    scope.origin = st.scope.to_world(shift);
    scope.size = size;
    State { scope, geom: Geom::Poly { poly: id, plane, round }, ..*st }
}

/// The current flat geometry's polygon id (FULL for an empty flat scope).
pub(super) fn flat_poly_id(st: &State) -> PolyId {
    match st.geom {
        Geom::Poly { poly, .. } => poly,
        _ => FULL,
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
        Geom::Roof { .. } => "a roof",
        Geom::Dome { .. } => "a dome",
        Geom::Revolve { .. } => "a surface of revolution",
        Geom::Arch { .. } => "an arch panel",
        Geom::Asset(..) => "an inserted asset",
    }
}
