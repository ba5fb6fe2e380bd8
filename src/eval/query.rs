//! What a rule may ask of its shape's own geometry — CGA's `geometry.*`
//! (`geometry.area(top)`, `geometry.n_faces`, …) and the scope's rotation — and the one
//! mesh of a shape's geometry, which the mesher builds terminals from and the queries
//! measure, so a query and the written model cannot disagree.
//!
//! A query looks at the current shape only, never its subtree: a footprint, a face and a
//! box are answered from their polygon; everything else builds the shape's own mesh
//! (bounded by its polygon and the fixed segment counts), once per query.

use super::ops::denormalize;
use super::tree::{Geom, Plane, Scope, ShapeTree};
use crate::geom::{self, Mesh};
use crate::lang::names::{GeometryQuery, ScopeField};
use crate::lang::words::Selector;
use glam::{Vec2, Vec3};

/// Segments around a cylinder, sphere, dome or revolve that a query measures: the
/// mesher's default.
pub const QUERY_SEGMENTS: u32 = 32;
/// Rings up a dome that a query measures: the mesher's default.
pub const QUERY_RINGS: u32 = 12;
/// The crease angle of smooth normals a query's mesh is welded with: the mesher's default.
pub const QUERY_CREASE_DEG: f32 = 20.0;

/// Builds the mesh of one shape's geometry in its scope frame (metres): `seg` segments
/// around round things, `rings` up a dome, normals smooth across edges flatter than
/// `crease_deg` on round masses.
pub fn geometry_mesh(
    tree: &ShapeTree,
    geom: &Geom,
    size: Vec3,
    seg: u32,
    rings: u32,
    crease_deg: f32,
) -> Result<Mesh, String> {
    let seg = seg.max(3);
    Ok(match *geom {
        Geom::None => Mesh::new(),
        Geom::Poly { poly, plane, .. } => {
            let p = tree.poly(poly);
            match plane {
                Plane::Xz => geom::prism::flat(&denormalize(&p, size.x, size.z), true),
                Plane::Xy => geom::prism::face_xy(&denormalize(&p, size.x, size.y)),
            }
        }
        Geom::Prism { poly, plane, top, round } => {
            let p = tree.poly(poly);
            let mut m = match plane {
                Plane::Xz => geom::prism::prism(&denormalize(&p, size.x, size.z), size.y, top),
                Plane::Xy => geom::prism::slab_xy(&denormalize(&p, size.x, size.y), size.z),
            };
            if round {
                m.weld_smooth(crease_deg);
            }
            m
        }
        Geom::Cuboid => geom::prims::cuboid(size),
        Geom::Cylinder => geom::prims::cylinder(size, seg),
        Geom::Sphere => geom::prims::sphere(size, seg),
        Geom::Roof { poly, angle, kind, params } => {
            let p = denormalize(&tree.poly(poly), size.x, size.z);
            match kind {
                geom::roof::RoofKind::Pyramid => geom::roof::roof_pyramid(&p, angle),
                _ => geom::roof::roof_faces(&p, &tree.roof_spec(angle, kind, params))
                    .map_or_else(|_| Mesh::new(), |f| geom::roof::roof_mesh(&f)),
            }
        }
        Geom::Dome { poly, profile } => {
            let p = denormalize(&tree.poly(poly), size.x, size.z);
            geom::dome::dome(&p.outer, size.y, profile, rings.max(2))
        }
        Geom::Revolve { profile } => {
            let pts: Vec<(f32, f32)> =
                tree.profiles[profile as usize].iter().map(|(r, y)| (r * size.x, y * size.y)).collect();
            geom::revolve::revolve(&pts, Vec2::new(size.x * 0.5, size.z * 0.5), seg)
        }
        Geom::Arch { kind, rise } => geom::arch::arch_panel(kind, rise * size.y, size),
        Geom::Asset(i, fit) => {
            let m = geom::asset::load_glb_in(
                &tree.assets[i as usize],
                tree.sources.as_ref().and_then(|s| s.read_policy()),
                geom::asset::AssetBudget::DEFAULT,
            )?;
            geom::asset::fit_mesh(&m, size, fit)
        }
    })
}

/// The value of `scope.<field>`: size, origin, rotation (degrees) or elevation.
///
/// `rx ry rz` are the angles that `r(rx, ry, rz)` turns an unrotated scope by to give
/// this one (x, then y, then z, each about the scope's own axes, as `r` turns), each in
/// (−180, 180]; `elevation` is the origin's world y (the same as `ty`: fnt's world has
/// no terrain).
pub fn scope_field(s: &Scope, f: ScopeField) -> f64 {
    let euler = || {
        let (x, y, z) = s.rot.to_euler(glam::EulerRot::XYZ);
        let clean = |a: f32| {
            let d = (a as f64).to_degrees();
            // −180 and 180 are one angle; 1e-9 of a degree is float noise.
            let d = if d <= -180.0 + 1e-9 { 180.0 } else { d };
            if d.abs() < 1e-9 {
                0.0
            } else {
                d
            }
        };
        [clean(x), clean(y), clean(z)]
    };
    match f {
        ScopeField::Sx => s.size.x as f64,
        ScopeField::Sy => s.size.y as f64,
        ScopeField::Sz => s.size.z as f64,
        ScopeField::Tx => s.origin.x as f64,
        ScopeField::Ty | ScopeField::Elevation => s.origin.y as f64,
        ScopeField::Tz => s.origin.z as f64,
        ScopeField::Rx => euler()[0],
        ScopeField::Ry => euler()[1],
        ScopeField::Rz => euler()[2],
    }
}

/// Whether a face of normal `n` (in the scope frame) is one `sel` names, as `comp(f)`
/// sorts faces: top and bottom within 45° of ±y, the sides by their largest horizontal
/// component (front +z, back −z, right +x, left −x).
fn selects(sel: Selector, n: Vec3) -> bool {
    let top = n.y > 0.707;
    let bottom = n.y < -0.707;
    let side = !top && !bottom;
    let zmost = n.z.abs() >= n.x.abs();
    match sel {
        Selector::All => true,
        Selector::Top => top,
        Selector::Bottom => bottom,
        Selector::Side => side,
        Selector::Front => side && zmost && n.z >= 0.0,
        Selector::Back => side && zmost && n.z < 0.0,
        Selector::Right => side && !zmost && n.x >= 0.0,
        Selector::Left => side && !zmost && n.x < 0.0,
        Selector::Inside | Selector::Border | Selector::Remainder => false,
    }
}

/// The number of distinct corners of a mesh (vertices at one position counted once, so
/// the seams of normals and UVs do not count).
fn corners(m: &Mesh) -> usize {
    let mut seen: Vec<[u32; 3]> = m.positions.iter().map(|p| [p.x, p.y, p.z].map(|c| (c + 0.0).to_bits())).collect();
    seen.sort_unstable();
    seen.dedup();
    seen.len()
}

/// The area of the mesh's triangles that `sel` names (by each triangle's own normal).
fn mesh_area(m: &Mesh, sel: Selector) -> f64 {
    m.indices
        .chunks_exact(3)
        .map(|t| {
            let [a, b, c] = [0, 1, 2].map(|k| m.positions[t[k] as usize].as_dvec3());
            let cross = (b - a).cross(c - a);
            let len = cross.length();
            if len > 0.0 && selects(sel, (cross / len).as_vec3()) {
                len * 0.5
            } else {
                0.0
            }
        })
        .sum()
}

/// The answer to a `geometry.*` query on a shape's geometry, a number (`is_closed` is 0
/// or 1, made a boolean by the caller).
///
/// Footprints, faces, masses (`extrude`, `taper`) and boxes are exact: their faces are
/// polygons, counted as such (a box has 6 faces and 8 vertices). Cylinders, spheres,
/// roofs, domes, revolves and arches are measured on the mesh fnt writes for them (32
/// segments, 12 dome rings), so a round area is that of the polygonal approximation and
/// their faces are its triangles. An inserted asset is not read by the derivation: it
/// answers for its scope box.
pub fn geometry(tree: &ShapeTree, g: &Geom, size: Vec3, q: GeometryQuery, sel: Selector) -> Result<f64, String> {
    match *g {
        Geom::None => return Ok(0.0),
        Geom::Asset(..) => return geometry(tree, &Geom::Cuboid, size, q, sel),
        _ => {}
    }
    let m = geometry_mesh(tree, g, size, QUERY_SEGMENTS, QUERY_RINGS, QUERY_CREASE_DEG)?;
    Ok(match q {
        GeometryQuery::Area => mesh_area(&m, sel),
        GeometryQuery::NVertices => corners(&m) as f64,
        GeometryQuery::Height => m.bounds().map_or(0.0, |(lo, hi)| (hi.y - lo.y) as f64),
        GeometryQuery::IsClosed => f64::from(!m.is_empty() && m.open_edges() == 0),
        GeometryQuery::NFaces => match *g {
            Geom::Poly { .. } => f64::from(!m.is_empty()),
            Geom::Cuboid => 6.0 * f64::from(!m.is_empty()),
            Geom::Prism { poly, plane, top, .. } => {
                let p = tree.poly(poly);
                let edges = p.outer.len() + p.holes.iter().map(Vec::len).sum::<usize>();
                let caps = if plane == Plane::Xz && top <= 1e-6 { 1 } else { 2 };
                if m.is_empty() {
                    0.0
                } else {
                    (edges + caps) as f64
                }
            }
            _ => m.triangle_count() as f64,
        },
    })
}
