//! `setback` and `inner_rect` through the whole pipeline: strips and remainder tile the
//! footprint (areas sum to it, nothing overlaps, every piece a clean polygon that
//! extrudes without degenerate triangles) for convex, concave and holed footprints and
//! every selector; `inner_rect` finds the rectangle itself, the best rectangle of an L and
//! a triangle, and on random polygons a rectangle inside that beats a brute-force grid;
//! bad arguments are diagnostics.

use crate::common;
use common::{derive, refused};

use fnt::eval::denormalize;
use fnt::eval::{Geom, ShapeTree};
use fnt::geom::Polygon;
use fnt::geom::{ring_self_intersects, union_all};
use glam::{Vec2, Vec3};

/// The footprint of every terminal named `name` (or any name when `None`), in world (x, z).
fn world_polys(tree: &ShapeTree, name: Option<&str>) -> Vec<Polygon> {
    let mut out = Vec::new();
    for id in tree.terminals() {
        if name.is_some_and(|n| tree.name(id) != n) {
            continue;
        }
        let n = &tree.nodes[id as usize];
        let Geom::Poly { poly, .. } = n.geom else { continue };
        let s = n.scope.size;
        let p = denormalize(&tree.poly(poly), s.x, s.z);
        let to = |v: &Vec2| {
            let w = n.scope.to_world(Vec3::new(v.x, 0.0, v.y));
            assert!(w.y.abs() < 1e-4, "a piece left the footprint's plane: {w}");
            Vec2::new(w.x, w.z)
        };
        out.push(Polygon {
            outer: p.outer.iter().map(to).collect(),
            holes: p.holes.iter().map(|h| h.iter().map(to).collect()).collect(),
        });
    }
    out
}

fn count(tree: &ShapeTree, name: &str) -> usize {
    tree.terminals().into_iter().filter(|&id| tree.name(id) == name).count()
}

const FOOTPRINTS: &[(&str, &str, f32)] = &[
    ("rect", "rect(10, 6)", 60.0),
    ("square", "rect(6, 6)", 36.0),
    ("octagon", "ngon(8, 4)", 45.254834),
    ("circle", "circle(4)", 0.0),
    ("triangle", "polygon(0, 0, 9, 0, 2, 7)", 31.5),
    ("L", "polygon(0, 0, 24, 0, 24, 9, 10, 9, 10, 20, 0, 20)", 326.0),
    ("T", "polygon(0, 0, 3, 0, 3, 6, 8, 6, 8, 9, -5, 9, -5, 6, 0, 6)", 57.0),
    ("U", "polygon(0, 0, 9, 0, 9, 7, 6, 7, 6, 3, 3, 3, 3, 7, 0, 7)", 51.0),
    ("notched", "polygon(0, 0, 12, 0, 12, 5, 6.5, 5, 6, 1.5, 5.5, 5, 0, 5)", 58.25),
    ("courtyard", "rect(12, 10) subtract(\"rect\", 4, 3)", 108.0),
];

const SELECTIONS: &[&str] =
    &["front: S", "back: S", "left: S", "side: S", "all: S", "front: S | left: S", "0: S | 2: S"];

/// Strips plus remainder are the footprint: the same area, no overlap, clean pieces.
#[test]
fn strips_and_remainder_tile_every_footprint() {
    for (name, fp, area) in FOOTPRINTS {
        for sel in SELECTIONS {
            for d in [0.5, 1.5, 4.0, 100.0] {
                let src = format!("@StartRule\nA --> {fp} F\nF --> setback({d}) {{ {sel} | remainder: R }}\n");
                let what = format!("{name} setback({d}) {{ {sel} }}");
                let tree = derive(&src).unwrap_or_else(|e| panic!("{what}: {e:?}"));
                let pieces = world_polys(&tree, None);
                let footprint: f32 = if *area > 0.0 {
                    *area
                } else {
                    let t = derive(&format!("@StartRule\nA --> {fp} F\n")).unwrap();
                    world_polys(&t, Some("F"))[0].area()
                };
                let sum: f32 = pieces.iter().map(Polygon::area).sum();
                assert!(
                    (sum - footprint).abs() <= 1e-3 * footprint.max(1.0),
                    "{what}: pieces {sum}, footprint {footprint}"
                );
                let union: f32 = union_all(&pieces).iter().map(Polygon::area).sum();
                assert!((union - sum).abs() <= 1e-3 * footprint.max(1.0), "{what}: overlap (union {union}, sum {sum})");
                for p in &pieces {
                    let clean = p.normalized();
                    assert!(!clean.is_empty(), "{what}: an empty piece {p:?}");
                    assert!(!ring_self_intersects(&clean.outer), "{what}: a piece crosses itself {p:?}");
                }
                if d >= 100.0 && *sel == "all: S" {
                    assert_eq!(count(&tree, "R"), 0, "{what}: a remainder after setting back every edge by {d}");
                }
            }
        }
    }
}

/// Every piece extrudes to a valid closed mass without degenerate triangles.
#[test]
fn pieces_extrude_to_clean_solids() {
    for (name, fp, _) in FOOTPRINTS {
        let src = format!("@StartRule\nA --> {fp} setback(1.2) {{ front: M | side: M | all: M | remainder: M }}\nM --> extrude(2) X\n");
        let tree = derive(&src).unwrap_or_else(|e| panic!("{name}: {e:?}"));
        let mut solids = 0;
        for id in tree.terminals() {
            let n = &tree.nodes[id as usize];
            let m = fnt::mesher::geometry_mesh(&tree, &n.geom, n.scope.size, &Default::default()).expect("mesh");
            m.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(m.open_edges(), 0, "{name}: not watertight");
            assert!(m.volume() > 0.0, "{name}: inside out");
            for t in m.indices.chunks(3) {
                let [a, b, c] = [0, 1, 2].map(|k| m.positions[t[k] as usize]);
                let g = (b - a).cross(c - a);
                let longest = (b - a).length().max((c - a).length()).max((c - b).length());
                assert!(g.length() > 1e-6 * longest * longest, "{name}: degenerate triangle {a} {b} {c}");
            }
            solids += 1;
        }
        assert!(solids >= 2, "{name}: {solids} solids");
    }
}

#[test]
fn selectors_take_the_edges_cga_names() {
    let n = |sel: &str| {
        let tree = derive(&format!("@StartRule\nA --> rect(10, 6) setback(1) {{ {sel} }}\n")).unwrap();
        (count(&tree, "S"), count(&tree, "R"))
    };
    assert_eq!(n("front: S | remainder: R"), (1, 1));
    assert_eq!(n("side: S | remainder: R"), (2, 1));
    assert_eq!(n("all: S | remainder: R"), (4, 1));
    assert_eq!(n("remainder: R | all: S"), (4, 1), "remainder's place does not matter");
    assert_eq!(n("front: S | back: S | left: S | right: S"), (4, 0));
    assert_eq!(n("all: S | front: R"), (4, 0), "a later entry never re-takes an edge");
    assert_eq!(n("4: S | remainder: R"), (0, 1), "a rect has edges 0 to 3");
    // Front faces +z, as comp(f)'s front face of the mass: the strip is at the far side,
    // its scope runs along the edge with z pointing inward.
    let tree = derive("@StartRule\nA --> rect(10, 6) setback(2) { front: S | remainder: R }\n").unwrap();
    let s = world_polys(&tree, Some("S"))[0].bounds();
    assert!((s.0 - Vec2::new(-5.0, 1.0)).length() < 1e-4 && (s.1 - Vec2::new(5.0, 3.0)).length() < 1e-4, "{s:?}");
    let id = tree.terminals().into_iter().find(|&id| tree.name(id) == "S").unwrap();
    let sc = tree.nodes[id as usize].scope;
    assert!((sc.size - Vec3::new(10.0, 0.0, 2.0)).length() < 1e-4, "{sc:?}");
    assert!((sc.rot * Vec3::Z - Vec3::NEG_Z).length() < 1e-4, "z points inward: {sc:?}");
    let mass = derive("@StartRule\nA --> rect(10, 6) extrude(3) comp(f) { front: S }\n").unwrap();
    let id = mass.terminals()[0];
    assert!((mass.nodes[id as usize].scope.center().z - 3.0).abs() < 1e-4, "comp(f)'s front is the +z face too");
    // On a concave footprint both edges facing +z are the front.
    let tree = derive(
        "@StartRule\nA --> polygon(0, 0, 24, 0, 24, 9, 10, 9, 10, 20, 0, 20) setback(3) { front: S | remainder: R }\n",
    )
    .unwrap();
    assert_eq!(count(&tree, "S"), 2);
    assert!((world_polys(&tree, Some("R"))[0].area() - (326.0 - 3.0 * 24.0)).abs() < 1e-3);
    // On a face (a façade), top and bottom are the edges facing ±y.
    let tree = derive("@StartRule\nA --> rect(10, 6) extrude(8) comp(f) { front: F }\nF --> setback(1) { top: T | bottom: B | side: S | remainder: R }\n").unwrap();
    assert_eq!((count(&tree, "T"), count(&tree, "B"), count(&tree, "S"), count(&tree, "R")), (1, 1, 2, 1));
}

#[test]
fn a_setback_deeper_than_the_footprint_leaves_no_remainder() {
    let tree = derive("@StartRule\nA --> rect(4, 4) setback(3) { all: S | remainder: R }\n").unwrap();
    assert_eq!(count(&tree, "R"), 0);
    let sum: f32 = world_polys(&tree, Some("S")).iter().map(Polygon::area).sum();
    assert!((sum - 16.0).abs() < 1e-3, "{sum}");
    // Corners part on the bisector: a square's four strips are equal triangles.
    for p in world_polys(&tree, Some("S")) {
        assert!((p.area() - 4.0).abs() < 1e-3, "{p:?}");
    }
    let tree = derive("@StartRule\nA --> rect(4, 4) setback(1e30) { front: S | remainder: R }\n").unwrap();
    assert_eq!((count(&tree, "S"), count(&tree, "R")), (1, 0));
}

#[test]
fn bad_setbacks_are_diagnostics() {
    refused("@StartRule\nA --> rect(4, 4) setback(-1) { all: S }\n", &["the setback is negative"]);
    refused("@StartRule\nA --> rect(4, 4) setback(1e39) { all: S }\n", &["beyond what a model can hold"]);
    refused("@StartRule\nA --> rect(4, 4) setback(1e308 * 10) { all: S }\n", &["not a finite number"]);
    refused("@StartRule\nA --> rect(4, 4) extrude(2) setback(1) { all: S }\n", &["setback needs a flat shape"]);
    refused("@StartRule\nA --> rect(4, 4) setback(1) { inside: S }\n", &["no selector `inside`"]);
    refused("@StartRule\nA --> rect(4, 4) setback(1) S\n", &["block"]);
    refused("@StartRule\nA --> i(\"box\") inner_rect S\n", &["inner_rect needs a flat shape"]);
    refused("@StartRule\nA --> rect(4, 4) inner_rect(1) S\n", &["no arguments"]);
}

fn inner(src: &str) -> (Vec2, Vec2) {
    let tree = derive(&format!("@StartRule\nA --> {src} inner_rect X\n")).unwrap_or_else(|e| panic!("{src}: {e:?}"));
    let id = tree.terminals().into_iter().find(|&id| tree.name(id) == "X").unwrap();
    let n = &tree.nodes[id as usize];
    assert!(matches!(n.geom, Geom::Poly { poly: fnt::eval::FULL, .. }), "{src}: not a rectangle");
    let lo = n.scope.to_world(Vec3::ZERO);
    let hi = n.scope.to_world(n.scope.size);
    (Vec2::new(lo.x, lo.z), Vec2::new(hi.x, hi.z))
}

#[test]
fn inner_rect_of_known_shapes() {
    let (lo, hi) = inner("rect(10, 6)");
    assert!((lo - Vec2::new(-5.0, -3.0)).length() < 1e-4 && (hi - Vec2::new(5.0, 3.0)).length() < 1e-4);
    // The L of examples/cga_building.fnt: the 24 × 9 wing beats the 10 × 20 one.
    let (lo, hi) = inner("polygon(0, 0, 24, 0, 24, 9, 10, 9, 10, 20, 0, 20)");
    assert!((lo - Vec2::ZERO).length() < 1e-4 && (hi - Vec2::new(24.0, 9.0)).length() < 1e-4, "{lo} {hi}");
    // A right triangle's best rectangle is half of it (legs 10: 5 × 5 = 25).
    let (lo, hi) = inner("polygon(0, 0, 10, 0, 0, 10)");
    let a = (hi - lo).x * (hi - lo).y;
    assert!((24.0..=25.0 + 1e-3).contains(&a), "{a}");
    // A courtyard: the rectangle keeps out of the hole.
    let (lo, hi) = inner("rect(12, 10) subtract(\"rect\", 4, 6)");
    let a = (hi - lo).x * (hi - lo).y;
    assert!((a - 40.0).abs() < 1e-3, "{lo} {hi} {a}");
}

/// On random star-shaped polygons the rectangle lies inside and is at least as large as
/// the best rectangle on an 8 × 8 grid over the polygon's bounds (checked by booleans).
#[test]
fn inner_rect_on_random_polygons_is_inside_and_beats_a_grid() {
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f32 / (1u64 << 53) as f32
    };
    for case in 0..25 {
        let n = 3 + (rnd() * 12.0) as usize;
        let outer: Vec<Vec2> = (0..n)
            .map(|k| {
                let a = std::f32::consts::TAU * (k as f32 + 0.8 * rnd()) / n as f32;
                let r = 3.0 + 6.0 * rnd();
                Vec2::new(r * a.cos(), r * a.sin())
            })
            .collect();
        let p = Polygon::new(outer).normalized();
        if p.is_empty() {
            continue;
        }
        let (lo, hi) = fnt::geom::setback::inner_rect(&p).unwrap_or_else(|| panic!("case {case}: none"));
        let rect = |lo: Vec2, hi: Vec2| Polygon::rect(hi.x - lo.x, hi.y - lo.y).translated(lo);
        let r = rect(lo, hi);
        let outside: f32 = r.subtract(&p).iter().map(Polygon::area).sum();
        assert!(outside <= 1e-4 * p.area(), "case {case}: {outside} of the rectangle outside {p:?}");
        let (blo, bhi) = p.bounds();
        let step = (bhi - blo) / 8.0;
        let g = |i: usize, j: usize| blo + step * Vec2::new(i as f32, j as f32);
        let mut brute = 0.0f32;
        for i0 in 0..8 {
            for i1 in i0 + 1..=8 {
                for j0 in 0..8 {
                    for j1 in j0 + 1..=8 {
                        let (a, b) = (g(i0, j0), g(i1, j1));
                        let area = (b - a).x * (b - a).y;
                        if area <= brute {
                            continue;
                        }
                        let out: f32 = rect(a, b).subtract(&p).iter().map(Polygon::area).sum();
                        if out <= 1e-6 * area {
                            brute = area;
                        }
                    }
                }
            }
        }
        let found = (hi - lo).x * (hi - lo).y;
        assert!(found >= brute - 1e-3 * p.area(), "case {case}: {found} < grid's {brute}");
    }
}

/// Random star-shaped (mostly concave) polygons, random edges and depths: strips and
/// remainder always tile the polygon, and nothing panics.
#[test]
fn setback_on_random_polygons_tiles_them() {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f32 / (1u64 << 53) as f32
    };
    for case in 0..150 {
        let n = 3 + (rnd() * 14.0) as usize;
        let outer: Vec<Vec2> = (0..n)
            .map(|k| {
                let a = std::f32::consts::TAU * (k as f32 + 0.8 * rnd()) / n as f32;
                let r = 2.0 + 8.0 * rnd();
                Vec2::new(r * a.cos(), r * a.sin())
            })
            .collect();
        let p = Polygon::new(outer).normalized();
        if p.is_empty() {
            continue;
        }
        let edges = fnt::geom::setback::edges(&p);
        let chosen: Vec<bool> = edges.iter().map(|_| rnd() < 0.6).collect();
        let d = 0.1 + 6.0 * rnd() * rnd();
        let cut = fnt::geom::setback::setback(&p, &chosen, d);
        let mut pieces: Vec<Polygon> = cut.strips.iter().flatten().cloned().collect();
        for (i, s) in cut.strips.iter().enumerate() {
            assert!(chosen[i] || s.is_empty(), "case {case}: a strip on edge {i}, which was not chosen");
        }
        pieces.extend(cut.remainder.iter().cloned());
        let sum: f32 = pieces.iter().map(Polygon::area).sum();
        let union: f32 = union_all(&pieces).iter().map(Polygon::area).sum();
        let a = p.area();
        assert!((sum - a).abs() <= 1e-3 * a.max(1.0), "case {case}: pieces {sum} of {a} (d {d}) {p:?}");
        assert!((union - sum).abs() <= 1e-3 * a.max(1.0), "case {case}: overlap, union {union} sum {sum}");
    }
}
