//! `comp(f|e|v)`: the faces, edges or vertices of a shape as shapes of their own.
//! Horizontal faces (top, bottom) get a footprint scope (y along the outward normal);
//! other faces a façade scope (x along the bottom edge, y up the face, z along the
//! outward normal); edges and vertices a scope with y along the polygon's normal and z
//! pointing outward.

use super::{describe, footprint, normalize, word, Ctx, Frame, State};
use crate::diag::Diagnostic;
use crate::eval::ir::*;
use crate::eval::tree::*;
use crate::geom::roof::RoofPart;
use crate::geom::Polygon;
use crate::lang::codes::Code;
use crate::lang::words::{CompKind, Selector, Word, SELECTORS};
use glam::{Mat3, Quat, Vec2, Vec3};

/// Which way a face points, relative to its shape's scope.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Facing {
    Top,
    Bottom,
    Front,
    Back,
    Left,
    Right,
}

/// The base rings (3D, local metric), the up vector, the height and the taper of a solid.
type Solid = (Vec<Vec3>, Vec<Vec<Vec3>>, Vec3, f32, f32);

struct Comp {
    scope: Scope,
    geom: Geom,
    facing: Option<Facing>,
}

impl Facing {
    fn name(self) -> &'static str {
        match self {
            Facing::Top => "top",
            Facing::Bottom => "bottom",
            Facing::Front => "front",
            Facing::Back => "back",
            Facing::Left => "left",
            Facing::Right => "right",
        }
    }
}

fn classify(n: Vec3) -> Facing {
    if n.y > 0.707 {
        Facing::Top
    } else if n.y < -0.707 {
        Facing::Bottom
    } else if n.z.abs() >= n.x.abs() {
        if n.z >= 0.0 {
            Facing::Front
        } else {
            Facing::Back
        }
    } else if n.x >= 0.0 {
        Facing::Right
    } else {
        Facing::Left
    }
}

fn selects(sel: Selector, f: Option<Facing>) -> bool {
    use Facing::*;
    matches!(
        (sel, f),
        (Selector::All, _)
            | (Selector::Top, Some(Top))
            | (Selector::Bottom, Some(Bottom))
            | (Selector::Front, Some(Front))
            | (Selector::Back, Some(Back))
            | (Selector::Left, Some(Left))
            | (Selector::Right, Some(Right))
            | (Selector::Side, Some(Front | Back | Left | Right))
    )
}

/// Signed area of a 3D ring around the axis `n`.
fn area_around(ring: &[Vec3], n: Vec3) -> f32 {
    let mut a = Vec3::ZERO;
    for i in 0..ring.len() {
        a += ring[i].cross(ring[(i + 1) % ring.len()]);
    }
    0.5 * a.dot(n)
}

/// `comp(f|e|v) { selector: … }`: each part goes to the first entry that selects it.
pub(super) fn comp<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &State, fr: Frame) -> Result<(), Diagnostic> {
    let Word::Comp(kind) = word(&op.args[0])? else {
        return Err(Diagnostic::error(Code::Operation, op.args[0].span, "comp takes f, e or v"));
    };
    let comps = match kind {
        CompKind::Faces => faces(cx, st, op)?,
        CompKind::Edges => edges(cx, st, op, false)?,
        CompKind::Vertices => edges(cx, st, op, true)?,
    };
    let entries = op.block.as_deref().unwrap_or(&[]);
    let mut taken = vec![false; comps.len()];
    for e in entries {
        let Entry::Item { head, body, span } = e else { continue };
        let mut chosen = Vec::new();
        for (i, c) in comps.iter().enumerate() {
            if taken[i] {
                continue;
            }
            let hit = match head {
                Head::None => true,
                Head::Selector(s, sspan) => {
                    if !s.is_face() {
                        let known: Vec<&str> = SELECTORS.iter().filter(|(_, s)| s.is_face()).map(|(n, _)| *n).collect();
                        return Err(Diagnostic::error(
                            Code::Selector,
                            *sspan,
                            format!("`comp` has no part `{}`", s.name()),
                        )
                        .with_help(format!("selectors: {}", known.join(", "))));
                    }
                    selects(*s, c.facing)
                }
                Head::Size(_, ex) => {
                    let v = cx.num(ex, st, &fr)?;
                    v == i as f64
                }
            };
            if hit {
                chosen.push(i);
            }
        }
        let count = chosen.len() as f64;
        for (k, &i) in chosen.iter().enumerate() {
            taken[i] = true;
            let piece = State { scope: comps[i].scope, geom: comps[i].geom, ..*st };
            cx.piece(body, piece, Frame { index: k as f64, count, ..fr }, *span)?;
        }
    }
    if !taken.contains(&true) && entries.iter().any(|e| matches!(e, Entry::Item { .. })) {
        cx.warn(nothing_selected(op, kind, st, &comps));
    }
    Ok(())
}

/// The warning for a `comp` whose entries take none of the shape's components: the
/// shape is dropped without a word otherwise (a footprint has no sides to select).
fn nothing_selected(op: &Op, kind: CompKind, st: &State, comps: &[Comp]) -> Diagnostic {
    let (one, many) = match kind {
        CompKind::Faces => ("face", "faces"),
        CompKind::Edges => ("edge", "edges"),
        CompKind::Vertices => ("vertex", "vertices"),
    };
    let mut facings: Vec<&str> = Vec::new();
    for f in comps.iter().filter_map(|c| c.facing) {
        let name = f.name();
        if !facings.contains(&name) {
            facings.push(name);
        }
    }
    let n = comps.len();
    let what = match n {
        0 => format!("no {many}"),
        1 => format!("1 {one}"),
        _ => format!("{n} {many}"),
    };
    let parts = if facings.is_empty() { String::new() } else { format!(" ({})", facings.join(", ")) };
    let help = match (kind, st.geom) {
        (CompKind::Faces, Geom::Poly { .. }) => {
            "a flat shape is one face, `top` (or `all`); extrude it first for sides: `extrude(h) comp(f) { side: … }`"
                .to_string()
        }
        (CompKind::Faces, _) => "select what the shape has, or `all`".to_string(),
        _ => format!("select `all` or an index from 0 to {}", n.saturating_sub(1)),
    };
    Diagnostic::warning(
        Code::NothingSelected,
        op.span,
        format!("comp on {} gives {what}{parts}, and no entry selects any: the shape is dropped", describe(&st.geom)),
    )
    .with_help(help)
}

fn world(st: &State, origin: Vec3, axes: [Vec3; 3]) -> (Vec3, Quat) {
    let m = Mat3::from_cols(axes[0], axes[1], axes[2]);
    (st.scope.to_world(origin), (st.scope.rot * Quat::from_mat3(&m)).normalize())
}

/// A face from a 3D ring (local metric coordinates) with outward normal `n`.
fn face<'r>(cx: &mut impl Ctx<'r>, st: &State, ring: &[Vec3], holes: &[Vec<Vec3>], n: Vec3) -> Option<Comp> {
    face_as(cx, st, ring, holes, n, classify(n), Vec3::X)
}

/// [`face`] with its facing given, and the direction its scope's x axis should follow
/// when it gets a footprint scope (`along`, made perpendicular to `n`).
fn face_as<'r>(
    cx: &mut impl Ctx<'r>,
    st: &State,
    ring: &[Vec3],
    holes: &[Vec<Vec3>],
    n: Vec3,
    facing: Facing,
    along: Vec3,
) -> Option<Comp> {
    let (x, y, z, plane) = match facing {
        Facing::Top | Facing::Bottom => {
            let y = n;
            let mut x = along - y * along.dot(y);
            if x.length_squared() < 1e-8 {
                x = Vec3::Z - y * Vec3::Z.dot(y);
            }
            let x = x.normalize();
            (x, y, x.cross(y), Plane::Xz)
        }
        _ => {
            let z = n;
            let x = Vec3::Y.cross(z).normalize();
            (x, z.cross(x), z, Plane::Xy)
        }
    };
    let to2 = |p: Vec3| match plane {
        Plane::Xz => Vec2::new(p.dot(x), p.dot(z)),
        Plane::Xy => Vec2::new(p.dot(x), p.dot(y)),
    };
    let poly = Polygon {
        outer: ring.iter().map(|p| to2(*p)).collect(),
        holes: holes.iter().map(|h| h.iter().map(|p| to2(*p)).collect()).collect(),
    }
    .normalized();
    if poly.outer.len() < 3 {
        return None;
    }
    let (lo, hi) = poly.bounds();
    let size2 = hi - lo;
    let origin = match plane {
        Plane::Xz => x * lo.x + z * lo.y + y * ring[0].dot(y),
        Plane::Xy => x * lo.x + y * lo.y + z * ring[0].dot(z),
    };
    let size = match plane {
        Plane::Xz => Vec3::new(size2.x, 0.0, size2.y),
        Plane::Xy => Vec3::new(size2.x, size2.y, 0.0),
    };
    let rect = poly.outer.len() == 4
        && poly.holes.is_empty()
        && (poly.area() - size2.x * size2.y).abs() <= 1e-5 * (size2.x * size2.y).max(1e-12);
    let id = if rect { FULL } else { cx.add_poly(normalize(&poly, lo, size2.x, size2.y)) };
    let (o, rot) = world(st, origin, [x, y, z]);
    Some(Comp {
        scope: Scope { origin: o, rot, size },
        geom: Geom::Poly { poly: id, plane, round: false },
        facing: Some(facing),
    })
}

/// Base rings (3D, local metric), the up vector and the height of a solid shape.
fn solid(tree: &ShapeTree, st: &State) -> Option<Solid> {
    let s = st.scope.size;
    let (poly, plane, top) = match st.geom {
        Geom::Prism { poly, plane, top, .. } => (poly, plane, top),
        Geom::Cuboid => (FULL, Plane::Xz, 1.0),
        _ => return None,
    };
    let p = tree.poly(poly);
    let (to3, up, h): (Box<dyn Fn(Vec2) -> Vec3>, Vec3, f32) = match plane {
        Plane::Xz => (Box::new(move |v: Vec2| Vec3::new(v.x * s.x, 0.0, v.y * s.z)), Vec3::Y, s.y),
        Plane::Xy => (Box::new(move |v: Vec2| Vec3::new(v.x * s.x, v.y * s.y, 0.0)), Vec3::Z, s.z),
    };
    let mut outer: Vec<Vec3> = p.outer.iter().map(|v| to3(*v)).collect();
    if area_around(&outer, up) < 0.0 {
        outer.reverse();
    }
    let holes = p
        .holes
        .iter()
        .map(|h| {
            let mut r: Vec<Vec3> = h.iter().map(|v| to3(*v)).collect();
            if area_around(&r, up) > 0.0 {
                r.reverse();
            }
            r
        })
        .collect();
    Some((outer, holes, up, h, top))
}

/// A roof's faces: its planes are `top` (whatever their slope, as in CGA), with the scope's
/// x axis along the eave; gable ends and shed walls are sides by their normal; the
/// underside is `bottom`.
fn roof_faces<'r>(cx: &mut impl Ctx<'r>, st: &State, op: &Op) -> Result<Vec<Comp>, Diagnostic> {
    let Geom::Roof { poly, angle, kind, params } = st.geom else { return Ok(Vec::new()) };
    let s = st.scope.size;
    let p = super::denormalize(&cx.tree().poly(poly), s.x, s.z);
    let spec = cx.tree().roof_spec(angle, kind, params);
    let faces = crate::geom::roof::roof_faces(&p, &spec).map_err(|m| super::bad(op.span, m))?;
    let mut out = Vec::with_capacity(faces.len());
    for f in &faces {
        let Some(n) = crate::geom::roof::face_normal(&f.ring) else { continue };
        let facing = match f.part {
            RoofPart::Slope => Facing::Top,
            RoofPart::End => classify(n),
            RoofPart::Bottom => Facing::Bottom,
        };
        out.extend(face_as(cx, st, &f.ring, &[], n, facing, f.ring[1] - f.ring[0]));
    }
    Ok(out)
}

fn faces<'r>(cx: &mut impl Ctx<'r>, st: &State, op: &Op) -> Result<Vec<Comp>, Diagnostic> {
    if let Geom::Roof { .. } = st.geom {
        return roof_faces(cx, st, op);
    }
    if let Geom::Poly { .. } | Geom::None = st.geom {
        if let Some((poly, plane, _)) = footprint(cx.tree(), st) {
            let n = if plane == Plane::Xz { Vec3::Y } else { Vec3::Z };
            let facing = Some(classify(n));
            let _ = poly;
            return Ok(vec![Comp { scope: st.scope, geom: st.geom, facing }]);
        }
    }
    let Some((outer, holes, up, h, top)) = solid(cx.tree(), st) else {
        return Err(Diagnostic::error(
            Code::Operation,
            op.span,
            format!("comp(f) needs a mass or a flat shape, but this shape is {}", describe(&st.geom)),
        )
        .with_help("comp(f) works on extruded footprints, roofs, boxes and flat polygons"));
    };
    let centroid = outer.iter().copied().sum::<Vec3>() / outer.len().max(1) as f32;
    let lift = |p: Vec3| centroid + (p - centroid) * top + up * h;
    let mut out = Vec::new();
    let bottom_ring: Vec<Vec3> = outer.iter().rev().copied().collect();
    let bottom_holes: Vec<Vec<Vec3>> = holes.iter().map(|r| r.iter().rev().copied().collect()).collect();
    out.extend(face(cx, st, &bottom_ring, &bottom_holes, -up));
    for ring in std::iter::once(&outer).chain(holes.iter()) {
        for i in 0..ring.len() {
            let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
            let (ta, tb) = (lift(a), lift(b));
            let n = (b - a).cross(ta - a);
            if n.length_squared() < 1e-12 {
                continue;
            }
            let quad = if top > 0.0 { vec![a, b, tb, ta] } else { vec![a, b, ta] };
            out.extend(face(cx, st, &quad, &[], n.normalize()));
        }
    }
    if top > 0.0 {
        let tr: Vec<Vec3> = outer.iter().map(|p| lift(*p)).collect();
        let th: Vec<Vec<Vec3>> = holes.iter().map(|r| r.iter().map(|p| lift(*p)).collect()).collect();
        out.extend(face(cx, st, &tr, &th, up));
    }
    Ok(out)
}

fn edges<'r>(cx: &mut impl Ctx<'r>, st: &State, op: &Op, vertices: bool) -> Result<Vec<Comp>, Diagnostic> {
    let (rings, n) = if let Some((poly, plane, _)) = footprint(cx.tree(), st) {
        let (to3, n): (fn(Vec2) -> Vec3, Vec3) = match plane {
            Plane::Xz => (|v| Vec3::new(v.x, 0.0, v.y), Vec3::Y),
            Plane::Xy => (|v| Vec3::new(v.x, v.y, 0.0), Vec3::Z),
        };
        let mut rings = vec![poly.outer.iter().map(|v| to3(*v)).collect::<Vec<_>>()];
        rings.extend(poly.holes.iter().map(|h| h.iter().map(|v| to3(*v)).collect::<Vec<_>>()));
        (rings, n)
    } else if let Some((outer, holes, up, _, _)) = solid(cx.tree(), st) {
        let mut rings = vec![outer];
        rings.extend(holes);
        (rings, up)
    } else {
        return Err(Diagnostic::error(
            Code::Operation,
            op.span,
            format!("comp(e) and comp(v) need a footprint or a mass, but this shape is {}", describe(&st.geom)),
        ));
    };
    let mut out = Vec::new();
    for (ri, mut ring) in rings.into_iter().enumerate() {
        let a = area_around(&ring, n);
        if (ri == 0 && a < 0.0) || (ri > 0 && a > 0.0) {
            ring.reverse();
        }
        let m = ring.len();
        for i in 0..m {
            let (p, q) = (ring[i], ring[(i + 1) % m]);
            let d = q - p;
            if d.length_squared() < 1e-12 {
                continue;
            }
            if vertices {
                let prev = ring[(i + m - 1) % m];
                let out_prev = (p - prev).cross(n).normalize_or_zero();
                let out_next = d.cross(n).normalize_or_zero();
                let z = (out_prev + out_next).normalize_or(out_next);
                let x = n.cross(z);
                let (o, rot) = world(st, p, [x, n, z]);
                out.push(Comp { scope: Scope { origin: o, rot, size: Vec3::ZERO }, geom: Geom::None, facing: None });
            } else {
                let x = d.normalize();
                let (o, rot) = world(st, p, [x, n, x.cross(n)]);
                out.push(Comp {
                    scope: Scope { origin: o, rot, size: Vec3::new(d.length(), 0.0, 0.0) },
                    geom: Geom::None,
                    facing: None,
                });
            }
        }
    }
    Ok(out)
}
