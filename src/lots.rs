//! Lots from GIS (`--lots lots.geojson`): every polygon of a GeoJSON FeatureCollection
//! (RFC 7946) is a start shape for the start rule, as CityEngine's initial shapes are, and
//! a feature's properties whose names are attrs set those attrs for its lot (CityEngine's
//! object attributes).
//!
//! Longitude and latitude (WGS84) are projected onto the plane tangent to the ellipsoid at
//! the collection's centre (east-north-up): model `x` is east and `-z` is north, in metres,
//! with the origin at the centre of the collection's bounding box. Directions from the
//! centre are kept; a distance `d` from it comes out short by about `d³ / (6 R²)` (4 mm
//! at 10 km, 0.5 m at 50 km), and the ground's fall below the plane (`d² / 2R`: 7.8 m at
//! 10 km) is dropped, since lots are flat. docs/lots.md has the figures.
//! With [`Crs::Metres`] the coordinates are already metres east and north in a projected
//! CRS (UTM, a national grid) and are only moved to the centre.
//!
//! A feature that cannot be a lot (no geometry, a point, a ring that crosses itself, a
//! property of the wrong type) fails alone: the other lots still build, and the failure
//! names the feature by its place in the file and its `id`.

use crate::diag::Diagnostic;
use crate::eval::{Derivation, DeriveOptions, Overrides, Value};
use crate::geom::Polygon;
use crate::lang::codes::Code;
use crate::scene::Scene;
use glam::{DVec2, Vec2};
use rstar::primitives::{GeomWithData, Rectangle};
use rstar::{RTree, AABB};
use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::path::Path;
use std::sync::Arc;

/// Most points of one lot (all its rings): a building footprint is tens of points, a
/// parcel hundreds; past this the crossing check would be slow for no gain.
pub const MAX_LOT_POINTS: usize = 10_000;

/// Most lots in one file.
pub const MAX_LOTS: usize = 200_000;

/// How a lots file's coordinates are to be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Crs {
    /// Longitude and latitude in degrees (RFC 7946).
    #[default]
    Wgs84,
    /// Metres east and north in a projected coordinate system.
    Metres,
}

/// One lot: a polygon of a feature.
#[derive(Debug, Clone)]
pub struct Lot {
    /// The feature's place in the collection, from 0.
    pub feature: usize,
    /// The polygon's place in a MultiPolygon (0 for a Polygon).
    pub part: usize,
    /// Whether the feature is a MultiPolygon (so its name says which part).
    pub multi: bool,
    /// The feature's `id`, as text.
    pub id: Option<String>,
    /// The footprint in the model's `(x, z)` plane, metres from the collection's centre.
    pub footprint: Polygon,
    /// The feature's properties.
    pub properties: std::sync::Arc<serde_json::Map<String, serde_json::Value>>,
}

impl Lot {
    /// How messages name the lot: `feature 3 (id "A12")`, `feature 4, polygon 2`.
    pub fn name(&self) -> String {
        let mut s = format!("feature {}", self.feature);
        if self.multi {
            s += &format!(", polygon {}", self.part);
        }
        if let Some(id) = &self.id {
            s += &format!(" (id {id})");
        }
        s
    }
    /// The name of the lot's node in the model: its `id`, else `lot_<feature>`.
    pub fn node_name(&self) -> String {
        let base = match &self.id {
            Some(id) => id.trim_matches('"').to_string(),
            None => format!("lot_{}", self.feature),
        };
        if self.multi {
            format!("{base}_{}", self.part)
        } else {
            base
        }
    }
}

/// A lots file, read.
#[derive(Debug, Clone)]
pub struct Lots {
    /// The file's name, for messages.
    pub file: String,
    /// The lots that can be built, in the file's order.
    pub lots: Vec<Lot>,
    /// Features (or polygons of one) that cannot be lots: the feature's place in the file,
    /// how messages name it, and its error.
    pub failed: Vec<(usize, String, Diagnostic)>,
    /// The model's origin: the centre of the collection's bounding box, in the file's
    /// coordinates (longitude and latitude, or metres).
    pub origin: DVec2,
    /// How the coordinates were read.
    pub crs: Crs,
}

fn lots_error(message: impl Into<String>) -> Diagnostic {
    Diagnostic::global(Code::Lots, message)
}

/// Reads a lots file of at most `max_bytes` bytes.
pub fn read(path: &Path, crs: Crs, max_bytes: u64) -> Result<Lots, Diagnostic> {
    let name = path.display().to_string();
    let bytes = crate::fs::read_capped(path, max_bytes).map_err(|e| {
        lots_error(format!("cannot read the lots file `{name}`: {e}")).with_help_opt(e.help().map(str::to_string))
    })?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| lots_error(format!("the lots file `{name}` is not UTF-8 text: {e}")))?;
    parse(text, &name, crs)
}

/// Reads lots from GeoJSON text.
pub fn parse(text: &str, name: &str, crs: Crs) -> Result<Lots, Diagnostic> {
    let gj: geojson::GeoJson = text.parse().map_err(|e: geojson::Error| {
        lots_error(format!("`{name}` is not GeoJSON: {e}"))
            .with_help("a lots file is a GeoJSON FeatureCollection of Polygon and MultiPolygon features (RFC 7946)")
    })?;
    let fc = match gj {
        geojson::GeoJson::FeatureCollection(fc) => fc,
        other => {
            let what = match other {
                geojson::GeoJson::Feature(_) => "a single Feature",
                _ => "a bare Geometry",
            };
            return Err(lots_error(format!("`{name}` is {what}, not a FeatureCollection"))
                .with_help("wrap the features in {\"type\": \"FeatureCollection\", \"features\": [...]}"));
        }
    };
    if fc.features.len() > MAX_LOTS {
        return Err(lots_error(format!(
            "`{name}` has {} features; at most {MAX_LOTS} lots are built from one file",
            fc.features.len()
        )));
    }
    // Rings of every feature, in the file's coordinates, and the features that are not lots.
    let mut raw: Vec<(usize, usize, bool, Vec<Vec<DVec2>>)> = Vec::new();
    let mut failed = Vec::new();
    let mut meta = Vec::with_capacity(fc.features.len());
    for (i, f) in fc.features.iter().enumerate() {
        let id = f.id.as_ref().map(|id| match id {
            geojson::feature::Id::String(s) => format!("{s:?}"),
            geojson::feature::Id::Number(n) => n.to_string(),
        });
        let who = match &id {
            Some(id) => format!("feature {i} (id {id})"),
            None => format!("feature {i}"),
        };
        meta.push((id, std::sync::Arc::new(f.properties.clone().unwrap_or_default())));
        match polygons(f.geometry.as_ref()) {
            Ok(polys) => {
                let multi = polys.len() != 1
                    || matches!(
                        f.geometry.as_ref().map(|g| &g.value),
                        Some(geojson::GeometryValue::MultiPolygon { .. })
                    );
                for (part, rings) in polys.into_iter().enumerate() {
                    match rings_of(&rings, crs) {
                        Ok(r) => raw.push((i, part, multi, r)),
                        Err(msg) => {
                            let who = if multi { format!("{who}, polygon {part}") } else { who.clone() };
                            failed.push((i, who.clone(), lots_error(format!("{name}: {who}: {msg}"))))
                        }
                    }
                }
            }
            Err(msg) => failed.push((i, who.clone(), lots_error(format!("{name}: {who}: {msg}")))),
        }
    }
    let origin = centre(&raw);
    if crs == Crs::Wgs84 {
        let lon: Vec<f64> = raw.iter().flat_map(|r| r.3.iter().flatten().map(|p| p.x)).collect();
        let span =
            lon.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - lon.iter().cloned().fold(f64::INFINITY, f64::min);
        if span > 90.0 {
            return Err(lots_error(format!(
                "the lots of `{name}` span {span:.0}° of longitude: a district, not half the globe"
            ))
            .with_help("lots are projected onto one plane about their centre; build one region at a time"));
        }
    }
    let mut lots = Vec::with_capacity(raw.len());
    for (feature, part, multi, rings) in raw {
        let (id, properties) = meta[feature].clone();
        let lot = |footprint| Lot { feature, part, multi, id: id.clone(), footprint, properties: properties.clone() };
        match footprint(&rings, origin, crs) {
            Ok(fp) => lots.push(lot(fp)),
            Err(msg) => {
                let who = lot(Polygon::default()).name();
                failed.push((feature, who.clone(), lots_error(format!("{name}: {who}: {msg}"))))
            }
        }
    }
    Ok(Lots { file: name.to_string(), lots, failed, origin, crs })
}

/// The polygons (rings of positions) of a feature's geometry.
fn polygons(g: Option<&geojson::Geometry>) -> Result<Vec<Vec<Vec<geojson::Position>>>, String> {
    use geojson::GeometryValue as G;
    let Some(g) = g else { return Err("has no geometry (null)".into()) };
    let polys = match &g.value {
        G::Polygon { coordinates } => vec![coordinates.clone()],
        G::MultiPolygon { coordinates } => coordinates.clone(),
        other => return Err(format!("is a {}, not a Polygon or MultiPolygon: a lot is an area", other.type_name())),
    };
    if polys.is_empty() || polys.iter().all(|p| p.is_empty()) {
        return Err("has an empty geometry".into());
    }
    Ok(polys)
}

/// The rings of one polygon as 2D points, checked for their coordinates and size.
fn rings_of(rings: &[Vec<geojson::Position>], crs: Crs) -> Result<Vec<Vec<DVec2>>, String> {
    let total: usize = rings.iter().map(Vec::len).sum();
    if total > MAX_LOT_POINTS {
        return Err(format!("has {total} points; a lot may have at most {MAX_LOT_POINTS}"));
    }
    let mut out = Vec::with_capacity(rings.len());
    for (r, ring) in rings.iter().enumerate() {
        let mut pts = Vec::with_capacity(ring.len());
        for p in ring {
            let c = p.as_slice();
            if c.len() < 2 || !c[0].is_finite() || !c[1].is_finite() {
                return Err("has a position that is not two finite numbers".into());
            }
            if crs == Crs::Wgs84 && (c[0].abs() > 180.0 || c[1].abs() > 90.0) {
                return Err(format!("has the position [{}, {}], which is not a longitude and latitude", c[0], c[1])
                    + " (for a file in metres, pass --lots-crs metres)");
            }
            pts.push(DVec2::new(c[0], c[1]));
        }
        // RFC 7946 closes rings by repeating the first position; a ring that does not is
        // taken as closed.
        if pts.len() > 1 && pts.first() == pts.last() {
            pts.pop();
        }
        pts.dedup();
        if pts.len() < 3 {
            let which = if r == 0 { "its outer ring".to_string() } else { format!("hole {r}") };
            return Err(format!("{which} has fewer than three distinct points"));
        }
        out.push(pts);
    }
    if out.is_empty() {
        return Err("has an empty geometry".into());
    }
    Ok(out)
}

/// The centre of the bounding box of every lot's points.
fn centre(raw: &[(usize, usize, bool, Vec<Vec<DVec2>>)]) -> DVec2 {
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    for p in raw.iter().flat_map(|r| r.3.iter().flatten()) {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    if lo.x.is_finite() {
        (lo + hi) * 0.5
    } else {
        DVec2::ZERO
    }
}

/// WGS84's semi-major axis (metres) and first eccentricity squared.
const WGS84_A: f64 = 6_378_137.0;
const WGS84_E2: f64 = 6.694_379_990_141_316e-3;

/// Earth-centred, earth-fixed coordinates of a point on the WGS84 ellipsoid.
fn ecef(lon_deg: f64, lat_deg: f64) -> [f64; 3] {
    let (lon, lat) = (lon_deg.to_radians(), lat_deg.to_radians());
    let n = WGS84_A / (1.0 - WGS84_E2 * lat.sin().powi(2)).sqrt();
    [n * lat.cos() * lon.cos(), n * lat.cos() * lon.sin(), n * (1.0 - WGS84_E2) * lat.sin()]
}

/// Metres east and north of `origin` of a point, both in the file's coordinates.
pub fn project(p: DVec2, origin: DVec2, crs: Crs) -> DVec2 {
    match crs {
        Crs::Metres => p - origin,
        Crs::Wgs84 => {
            let (a, o) = (ecef(p.x, p.y), ecef(origin.x, origin.y));
            let d = [a[0] - o[0], a[1] - o[1], a[2] - o[2]];
            let (lon, lat) = (origin.x.to_radians(), origin.y.to_radians());
            let east = -lon.sin() * d[0] + lon.cos() * d[1];
            let north = -lat.sin() * lon.cos() * d[0] - lat.sin() * lon.sin() * d[1] + lat.cos() * d[2];
            DVec2::new(east, north)
        }
    }
}

/// The lot's footprint in the model's `(x, z)` plane (x east, z south), checked to be a
/// simple polygon whose holes lie inside it.
fn footprint(rings: &[Vec<DVec2>], origin: DVec2, crs: Crs) -> Result<Polygon, String> {
    let model: Vec<Vec<Vec2>> = rings
        .iter()
        .map(|r| {
            r.iter()
                .map(|p| {
                    let m = project(*p, origin, crs);
                    Vec2::new(m.x as f32, -m.y as f32)
                })
                .collect()
        })
        .collect();
    if let Some((a, b)) = first_crossing(&model) {
        let what = |i: usize| if i == 0 { "the outer ring".to_string() } else { format!("hole {i}") };
        return Err(if a == b {
            format!("{} crosses itself", what(a))
        } else {
            format!("{} and {} cross", what(a), what(b))
        });
    }
    let mut rings = model.into_iter();
    let outer = rings.next().unwrap_or_default();
    let holes: Vec<Vec<Vec2>> = rings.collect();
    let poly = Polygon::with_holes(outer, holes.clone());
    let shell = Polygon::new(poly.outer.clone());
    for (i, h) in holes.iter().enumerate() {
        if !shell.contains(h[0]) {
            return Err(format!("hole {} lies outside the outer ring", i + 1));
        }
    }
    let clean = poly.normalized();
    if clean.is_empty() {
        return Err("has no area".into());
    }
    Ok(clean)
}

/// The first pair of rings (by index; a ring with itself when it crosses itself) with two
/// edges that cross or overlap, other than neighbours meeting at their shared point.
///
/// Edges are numbered ring by ring; the answer is that of the first edge (by number) that
/// meets a later one, and of the first such later edge. Only edges whose bounding boxes
/// touch can meet, so each edge is compared with those an R-tree of the edges' boxes
/// finds: O(n log n) for a lot's ring, not every pair of its 10 000 edges.
fn first_crossing(rings: &[Vec<Vec2>]) -> Option<(usize, usize)> {
    let edges: Vec<Edge> = rings
        .iter()
        .enumerate()
        .flat_map(|(r, ring)| (0..ring.len()).map(move |i| (r, i, ring[i], ring[(i + 1) % ring.len()])))
        .collect();
    let meet = |k: usize, j: usize| {
        let ((ra, ia, a0, a1), (rb, ib, b0, b1)) = (edges[k], edges[j]);
        let n = rings[ra].len();
        let neighbours = ra == rb && (ib == (ia + 1) % n || ia == (ib + 1) % n);
        segments_meet(a0, a1, b0, b1, neighbours).then_some((ra.min(rb), ra.max(rb)))
    };
    if !rings.iter().flatten().all(|p| p.is_finite()) {
        // A point past f32's range (a lot 10^38 m from the others): no box holds it, so
        // every pair is compared, as the boxes would be for such a lot anyway.
        return (0..edges.len()).find_map(|k| (k + 1..edges.len()).find_map(|j| meet(k, j)));
    }
    type Boxed = GeomWithData<Rectangle<[f32; 2]>, usize>;
    let boxes = edges.iter().enumerate().map(|(k, e)| Boxed::new(Rectangle::from_corners(e.2.into(), e.3.into()), k));
    let index = RTree::bulk_load(boxes.collect());
    edges.iter().enumerate().find_map(|(k, e)| {
        let around = AABB::from_corners(e.2.min(e.3).into(), e.2.max(e.3).into());
        let later = index.locate_in_envelope_intersecting(around).map(|b| b.data).filter(|&j| j > k);
        later.filter_map(|j| meet(k, j).map(|pair| (j, pair))).min().map(|(_, pair)| pair)
    })
}

/// An edge of a lot's rings: its ring, its number in the ring and its two ends.
type Edge = (usize, usize, Vec2, Vec2);

fn orient(a: Vec2, b: Vec2, c: Vec2) -> f64 {
    let (a, b, c) = (a.as_dvec2(), b.as_dvec2(), c.as_dvec2());
    (b - a).perp_dot(c - a)
}

/// Whether two segments share a point; for neighbouring edges, whether they share more
/// than their common end (fold back over each other).
fn segments_meet(a0: Vec2, a1: Vec2, b0: Vec2, b1: Vec2, neighbours: bool) -> bool {
    let (d1, d2) = (orient(b0, b1, a0), orient(b0, b1, a1));
    let (d3, d4) = (orient(a0, a1, b0), orient(a0, a1, b1));
    if neighbours {
        // Sharing one end, they meet elsewhere only when collinear and pointing back.
        let collinear = d1 == 0.0 && d2 == 0.0;
        let (u, v) = if a1 == b0 { (a0 - a1, b1 - b0) } else { (a1 - a0, b0 - b1) };
        return collinear && u.dot(v) > 0.0;
    }
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
        return true;
    }
    let on = |p: Vec2, q0: Vec2, q1: Vec2, d: f64| d == 0.0 && p.cmpge(q0.min(q1)).all() && p.cmple(q0.max(q1)).all();
    on(a0, b0, b1, d1) || on(a1, b0, b1, d2) || on(b0, a0, a1, d3) || on(b1, a0, a1, d4)
}

/// The attr values a lot's properties set: each property named like an attr of the root
/// file, of the attr's type (`null` leaves the attr as it is). Range and enum checks
/// come later, with the other overrides.
pub fn attr_values(
    lot: &Lot,
    rs: &crate::eval::Ruleset,
    defaults: &crate::eval::Params,
) -> Result<Vec<(u32, Value)>, Diagnostic> {
    let mut out = Vec::new();
    for (i, attr) in rs.attrs.iter().enumerate() {
        let Some(v) = lot.properties.get(&attr.name) else { continue };
        let want = &defaults.attrs[i];
        let value = match (v, want) {
            (serde_json::Value::Null, _) => continue,
            (serde_json::Value::Number(n), Value::Num(_)) => n.as_f64().map(Value::Num),
            (serde_json::Value::String(s), Value::Str(_)) => Some(Value::Str(s.as_str().into())),
            (serde_json::Value::Bool(b), Value::Bool(_)) => Some(Value::Bool(*b)),
            _ => None,
        };
        let Some(value) = value else {
            let got = match v {
                serde_json::Value::Number(_) => "a number",
                serde_json::Value::String(_) => "a string",
                serde_json::Value::Bool(_) => "a boolean",
                serde_json::Value::Array(_) => "an array",
                _ => "an object",
            };
            return Err(lots_error(format!(
                "{}: the property `{}` is {got} ({v}), but the attr `{}` is a {}",
                lot.name(),
                attr.name,
                attr.name,
                want.type_name()
            ))
            .with_help(format!(
                "give `{}` a {} in the lots file, or null to keep the attr's default",
                attr.name,
                want.type_name()
            )));
        };
        out.push((i as u32, value));
    }
    Ok(out)
}

/// Each lot's seed: the run's seed mixed with the lot's place in the file, so that a lot's
/// random choices do not change when other lots are added or fail.
pub fn lot_seed(seed: u64, lot: &Lot) -> u64 {
    splitmix(splitmix(seed ^ splitmix(lot.feature as u64)) ^ lot.part as u64)
}

/// SplitMix64's finaliser: a fixed mix, the same on every platform and Rust version.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Derives every lot: the start rule on each footprint, with the attr values its
/// properties set over `ov`. Lots are derived in the file's order; the shape and memory
/// budgets of `opts` are shared by all of them (a lot gets what the lots before it left).
pub fn derive(
    c: &crate::driver::Compiled,
    lots: &[Lot],
    ov: &Overrides,
    opts: &DeriveOptions,
) -> Vec<Result<Derivation, Vec<Diagnostic>>> {
    let defaults = match c.params(ov) {
        Ok(p) => p,
        Err(f) => return lots.iter().map(|_| Err(f.diagnostics.clone())).collect(),
    };
    let mut budget = opts.budget;
    let mut out = Vec::with_capacity(lots.len());
    for lot in lots {
        let run = || -> Result<Derivation, Vec<Diagnostic>> {
            let mut ov = ov.clone();
            ov.values.extend(attr_values(lot, &c.ruleset, &defaults).map_err(|d| vec![d])?);
            let params = crate::eval::resolve(&c.ruleset, &ov)?;
            let o = DeriveOptions {
                seed: lot_seed(opts.seed, lot),
                budget,
                start_shape: Some(crate::eval::exec::StartShape::Polygon(lot.footprint.clone())),
                ..opts.clone()
            };
            crate::eval::derive(&c.ruleset, &params, &o)
        };
        let r = run().map_err(|ds| named(lot, ds));
        if let Ok(d) = &r {
            let nodes = d.tree.nodes.len();
            budget.max_shapes = budget.max_shapes.saturating_sub(nodes);
            budget.max_memory = budget.max_memory.saturating_sub(nodes * std::mem::size_of::<crate::eval::Node>());
        }
        out.push(r);
    }
    out
}

/// A lot's errors, each naming the lot (unless it already does).
pub fn named(lot: &Lot, ds: Vec<Diagnostic>) -> Vec<Diagnostic> {
    let name = lot.name();
    ds.into_iter()
        .map(|mut d| {
            if !d.message.contains(&name) {
                d.message = format!("{name}: {}", d.message);
            }
            d
        })
        .collect()
}

/// Meshes each derived lot (`(index into lots, derivation)`) and hangs it under a root
/// node named after the lot, sharing the meshes and materials the lots have in common.
/// The vertex and memory budgets of `opts` are the whole model's: what one lot took, the
/// next cannot. Returns the scene, its counts and the trees (to be freed by the caller).
pub fn mesh(
    lots: &[Lot],
    built: Vec<(usize, Derivation)>,
    opts: &crate::mesher::MeshOptions,
) -> Result<(Scene, crate::mesher::MeshStats, Vec<Derivation>), Diagnostic> {
    let mut opts = *opts;
    let (mut scene, mut stats) = (Scene::default(), crate::mesher::MeshStats::default());
    let mut shared = Shared::default();
    let mut trees = Vec::with_capacity(built.len());
    for (i, d) in built {
        let (part, st) = crate::mesher::mesh(&d.tree, &opts)?;
        opts.max_vertices = opts.max_vertices.saturating_sub(st.vertices);
        let held = part.meshes.iter().map(crate::mesher::mesh_bytes).sum::<usize>()
            + part.nodes.len() * std::mem::size_of::<crate::scene::SceneNode>()
            + part.child_ids.len() * 4;
        opts.max_memory = opts.max_memory.saturating_sub(held);
        stats.terminals += st.terminals;
        stats.triangles += st.triangles;
        stats.vertices += st.vertices;
        append(&mut scene, part, lots[i].node_name(), &mut shared);
        trees.push(d);
    }
    stats.unique_meshes = scene.meshes.len();
    Ok((scene, stats, trees))
}

/// What the lots' scenes have in common, found as they are appended.
#[derive(Default)]
struct Shared {
    /// The scene's meshes by fingerprint ([`mesh_key`]).
    meshes: HashMap<u64, Vec<u32>>,
    /// The scene's names by text.
    names: HashMap<Arc<str>, u32>,
    /// The scene's sources by text.
    sources: HashMap<Arc<str>, u32>,
}

/// The index of `s` in `table`, added if new (`ids` knows the table's strings).
fn intern(table: &mut Vec<Arc<str>>, ids: &mut HashMap<Arc<str>, u32>, s: &Arc<str>) -> u32 {
    *ids.entry(s.clone()).or_insert_with(|| {
        table.push(s.clone());
        (table.len() - 1) as u32
    })
}

/// Appends `part` to `scene` under a new root node named `name`, sharing the meshes,
/// materials, names and sources the two have in common.
fn append(scene: &mut Scene, part: Scene, name: String, shared: &mut Shared) {
    let meshes = &mut shared.meshes;
    let mesh_ids: Vec<u32> = part
        .meshes
        .into_iter()
        .map(|m| {
            let key = mesh_key(&m);
            let same = meshes.get(&key).and_then(|ids| ids.iter().copied().find(|&i| scene.meshes[i as usize] == m));
            same.unwrap_or_else(|| {
                scene.meshes.push(m);
                let id = scene.meshes.len() as u32 - 1;
                meshes.entry(key).or_default().push(id);
                id
            })
        })
        .collect();
    let mat_ids: Vec<u32> = part
        .materials
        .into_iter()
        .map(|m| match scene.materials.iter().position(|x| *x == m) {
            Some(i) => i as u32,
            None => {
                scene.materials.push(m);
                scene.materials.len() as u32 - 1
            }
        })
        .collect();
    let name_ids: Vec<u32> = part.names.iter().map(|s| intern(&mut scene.names, &mut shared.names, s)).collect();
    let source_ids: Vec<u32> =
        part.sources.iter().map(|s| intern(&mut scene.sources, &mut shared.sources, s)).collect();
    let base = scene.nodes.len() as u32 + 1;
    let root = scene.nodes.len() as u32;
    let roots: Vec<u32> = part.roots.iter().map(|r| r + base).collect();
    let lot = crate::scene::SceneNode {
        name: intern(&mut scene.names, &mut shared.names, &Arc::from(name)),
        scale: glam::Vec3::ONE,
        // A lot keeps a node of its own, like a labelled shape: instancing groups within it.
        labelled: true,
        ..Default::default()
    };
    scene.nodes.push(lot);
    scene.set_children(root, &roots);
    let child_base = scene.child_ids.len() as u32;
    scene.child_ids.extend(part.child_ids.iter().map(|c| c + base));
    for mut n in part.nodes {
        n.children.start = n.children.start.saturating_add(child_base);
        // An index outside the part's tables stays outside the scene's: no name, no source.
        n.name = name_ids.get(n.name as usize).copied().unwrap_or(u32::MAX);
        n.source = n.source.and_then(|s| source_ids.get(s as usize).copied());
        n.mesh = n.mesh.map(|(m, k)| (mesh_ids[m as usize], mat_ids[k as usize]));
        scene.nodes.push(n);
    }
    scene.roots.push(root);
}

/// A fingerprint of a mesh's bytes (used within one run only).
fn mesh_key(m: &crate::geom::Mesh) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    m.indices.hash(&mut h);
    for p in m.positions.iter().chain(&m.normals) {
        p.to_array().map(f32::to_bits).hash(&mut h);
    }
    for t in &m.uvs {
        t.to_array().map(f32::to_bits).hash(&mut h);
    }
    h.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hundredth of a degree of latitude at 41°N is the meridian arc
    /// `M = a (1 − e²) / (1 − e² sin²φ)^1.5` times the angle: 1 110.55 m; east is +x,
    /// north is −z, and points either side of the centre land either side of it.
    #[test]
    fn the_projection_keeps_metres() {
        let o = DVec2::new(29.0, 41.0);
        let phi = 41f64.to_radians();
        let m = WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * phi.sin().powi(2)).powf(1.5);
        let north = project(DVec2::new(29.0, 41.01), o, Crs::Wgs84);
        assert!((north.y - m * 0.01f64.to_radians()).abs() < 0.01, "{north}");
        assert!(north.x.abs() < 1e-6);
        // A parallel's radius is N cos φ: a hundredth of a degree east is 840.7 m.
        let n = WGS84_A / (1.0 - WGS84_E2 * phi.sin().powi(2)).sqrt();
        let east = project(DVec2::new(29.01, 41.0), o, Crs::Wgs84);
        assert!((east.x - n * phi.cos() * 0.01f64.to_radians()).abs() < 0.01, "{east}");
        let west = project(DVec2::new(28.99, 41.0), o, Crs::Wgs84);
        assert!((east.x + west.x).abs() < 1e-6 && (east.y - west.y).abs() < 1e-6);
        assert_eq!(
            project(DVec2::new(500_010.0, 20.0), DVec2::new(500_000.0, 0.0), Crs::Metres),
            DVec2::new(10.0, 20.0)
        );
    }

    #[test]
    fn rings_that_cross_are_found_and_simple_ones_pass() {
        let sq = vec![Vec2::ZERO, Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)];
        assert_eq!(first_crossing(std::slice::from_ref(&sq)), None);
        let bow = vec![Vec2::ZERO, Vec2::new(1.0, 1.0), Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0)];
        assert_eq!(first_crossing(&[bow]), Some((0, 0)));
        // A spike that folds back on its own edge.
        let spike = vec![Vec2::ZERO, Vec2::new(2.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0)];
        assert_eq!(first_crossing(&[spike]), Some((0, 0)));
        let l = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 2.0), (0.0, 2.0)];
        let l: Vec<Vec2> = l.iter().map(|&(x, y)| Vec2::new(x, y)).collect();
        assert_eq!(first_crossing(&[l]), None);
        let hole = vec![Vec2::new(0.5, 0.5), Vec2::new(1.5, 0.5), Vec2::new(1.5, 1.5)];
        assert_eq!(first_crossing(&[sq.clone(), hole]), Some((0, 1)));
        let v = |p: &[(f32, f32)]| p.iter().map(|&(x, y)| Vec2::new(x, y)).collect::<Vec<_>>();
        // Touching itself at a vertex (a figure eight pinched at (1, 1)).
        let pinch = v(&[(0.0, 0.0), (1.0, 1.0), (2.0, 0.0), (2.0, 2.0), (1.0, 1.0), (0.0, 2.0)]);
        assert_eq!(first_crossing(&[pinch]), Some((0, 0)));
        // Collinear points along an edge are fine; an edge running back along another is not.
        let straight = v(&[(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)]);
        assert_eq!(first_crossing(&[straight]), None);
        let overlap = v(&[(0.0, 0.0), (3.0, 0.0), (3.0, 1.0), (2.0, 0.0), (1.0, 0.0), (0.0, 1.0)]);
        assert_eq!(first_crossing(&[overlap]), Some((0, 0)));
        // A hole touching the outer ring at a point, and two holes that cross each other
        // (the first crossing by edge number is the holes', the outer ring being simple).
        let touch = v(&[(0.0, 0.5), (0.5, 0.2), (0.5, 0.8)]);
        assert_eq!(first_crossing(&[sq.clone(), touch]), Some((0, 1)));
        let (h1, h2) = (v(&[(0.2, 0.2), (0.6, 0.2), (0.6, 0.6)]), v(&[(0.4, 0.1), (0.5, 0.5), (0.3, 0.5)]));
        assert_eq!(first_crossing(&[sq, h1, h2]), Some((1, 2)));
        // A point past f32's range is compared pair by pair, with the same answer.
        let far = v(&[(0.0, 0.0), (f32::INFINITY, 0.0), (1.0, 1.0), (0.0, 1.0)]);
        assert_eq!(first_crossing(std::slice::from_ref(&far)), pairwise(&[far]));
    }

    /// Every pair of edges, in order: what the R-tree must answer alike.
    fn pairwise(rings: &[Vec<Vec2>]) -> Option<(usize, usize)> {
        let edges: Vec<Edge> = rings
            .iter()
            .enumerate()
            .flat_map(|(r, ring)| (0..ring.len()).map(move |i| (r, i, ring[i], ring[(i + 1) % ring.len()])))
            .collect();
        for (k, &(ra, ia, a0, a1)) in edges.iter().enumerate() {
            for &(rb, ib, b0, b1) in &edges[k + 1..] {
                let n = rings[ra].len();
                let neighbours = ra == rb && (ib == (ia + 1) % n || ia == (ib + 1) % n);
                if segments_meet(a0, a1, b0, b1, neighbours) {
                    return Some((ra.min(rb), ra.max(rb)));
                }
            }
        }
        None
    }

    #[test]
    fn the_index_answers_as_every_pair_does() {
        // Rings on a 5 × 5 grid of points: shared vertices, collinear and overlapping edges
        // and crossings in every mix; some with holes.
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = |m: u64| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x % m
        };
        let (mut crossed, mut simple) = (0, 0);
        for _ in 0..4000 {
            let rings: Vec<Vec<Vec2>> = (0..1 + next(3))
                .map(|_| (0..3 + next(6)).map(|_| Vec2::new(next(5) as f32, next(5) as f32)).collect())
                .collect();
            let got = first_crossing(&rings);
            assert_eq!(got, pairwise(&rings), "{rings:?}");
            if got.is_some() {
                crossed += 1;
            } else {
                simple += 1;
            }
        }
        assert!(crossed > 100 && simple > 100, "{crossed} crossed, {simple} simple");
    }

    #[test]
    fn seeds_differ_by_lot_and_not_by_run() {
        let lot = |feature, part| Lot {
            feature,
            part,
            multi: false,
            id: None,
            footprint: Polygon::default(),
            properties: Default::default(),
        };
        assert_eq!(lot_seed(0, &lot(3, 0)), lot_seed(0, &lot(3, 0)));
        assert_ne!(lot_seed(0, &lot(3, 0)), lot_seed(0, &lot(4, 0)));
        assert_ne!(lot_seed(0, &lot(3, 0)), lot_seed(0, &lot(3, 1)));
        assert_ne!(lot_seed(0, &lot(3, 0)), lot_seed(1, &lot(3, 0)));
    }
}
