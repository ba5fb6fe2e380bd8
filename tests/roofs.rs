//! Roofs (`roof_hip`, `roof_gable`, `roof_shed`, `roof_pyramid`) and `polygon` through the
//! whole pipeline: every roof over convex and concave footprints meshes as a closed,
//! outward-facing solid without degenerate triangles; `comp(f)` hands on its planes as
//! `top`, its gable ends as sides and its underside as `bottom`; bad arguments are
//! diagnostics at their span; random footprints never panic.

use crate::common;
use common::{derive, refused};

use fnt::eval::{Geom, ShapeTree};

/// Every roof terminal meshes watertight, valid, with positive volume; returns how many.
fn check_roofs(tree: &ShapeTree, what: &str) -> usize {
    let mut roofs = 0;
    for id in tree.terminals() {
        let n = &tree.nodes[id as usize];
        if !matches!(n.geom, Geom::Roof { .. }) {
            continue;
        }
        let m = fnt::mesher::geometry_mesh(tree, &n.geom, n.scope.size, &Default::default()).expect("mesh");
        assert!(!m.is_empty(), "{what}: empty roof");
        m.validate().unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(m.open_edges(), 0, "{what}: not watertight");
        assert!(m.volume() > 0.0, "{what}: volume {} (inside out?)", m.volume());
        for t in m.indices.chunks(3) {
            let [a, b, c] = [0, 1, 2].map(|k| m.positions[t[k] as usize]);
            let g = (b - a).cross(c - a);
            let longest = (b - a).length().max((c - a).length()).max((c - b).length());
            assert!(g.length() > 1e-6 * longest * longest, "{what}: degenerate triangle {a} {b} {c}");
            assert!(g.normalize().dot(m.normals[t[0] as usize]) > 0.999, "{what}: winding and normal disagree");
        }
        // The mesh stands in its scope: nothing above the scope's height.
        let (_, hi) = m.bounds().unwrap();
        assert!(hi.y <= n.scope.size.y * (1.0 + 1e-4) + 1e-5, "{what}: {} above the scope's {}", hi.y, n.scope.size.y);
        roofs += 1;
    }
    roofs
}

const FOOTPRINTS: &[(&str, &str)] = &[
    ("rect", "rect(8, 5)"),
    ("square", "rect(6, 6)"),
    ("octagon", "ngon(8, 4)"),
    ("circle", "circle(4)"),
    ("L", "polygon(0, 0, 10, 0, 10, 4, 4, 4, 4, 9, 0, 9)"),
    ("T", "polygon(0, 0, 3, 0, 3, 6, 8, 6, 8, 9, -5, 9, -5, 6, 0, 6)"),
    ("U", "polygon(0, 0, 9, 0, 9, 7, 6, 7, 6, 3, 3, 3, 3, 7, 0, 7)"),
    ("notched", "polygon(0, 0, 12, 0, 12, 5, 6.5, 5, 6, 1.5, 5.5, 5, 0, 5)"),
];

const ROOFS: &[&str] = &[
    "roof_pyramid(30)",
    "roof_hip(30)",
    "roof_hip(40, 0.5)",
    "roof_gable(35)",
    "roof_gable(35, 0.4)",
    "roof_gable(35, 0.3, 0.6)",
    "roof_shed(20)",
    "roof_shed(20, 2)",
];

#[test]
fn every_roof_on_every_footprint_is_a_closed_solid() {
    for (name, fp) in FOOTPRINTS {
        for roof in ROOFS {
            if roof.starts_with("roof_pyramid") && !["rect", "square", "octagon", "circle"].contains(name) {
                continue; // a pyramid stands on convex footprints (its apex is the centroid)
            }
            let src = format!("@StartRule\nA --> {fp} extrude(3) comp(f) {{ top: R | all: W }}\nR --> {roof} Roof\n");
            let what = format!("{roof} on {name}");
            let tree = derive(&src).unwrap_or_else(|e| panic!("{what}: {e:?}"));
            assert_eq!(check_roofs(&tree, &what), 1, "{what}");
        }
    }
}

fn count(tree: &ShapeTree, name: &str) -> usize {
    tree.terminals().into_iter().filter(|&id| tree.name(id) == name).count()
}

#[test]
fn comp_f_on_roofs_selects_planes_gable_ends_and_underside() {
    let cases = [
        ("rect(8, 5) roof_hip(30)", 4, 0),
        ("rect(8, 5) roof_gable(30)", 2, 2),
        ("rect(6, 6) roof_gable(30)", 2, 2),
        ("rect(8, 5) roof_pyramid(30)", 4, 0),
        ("rect(8, 5) roof_shed(30)", 1, 3),
        ("polygon(0, 0, 10, 0, 10, 4, 4, 4, 4, 9, 0, 9) roof_hip(30)", 6, 0),
        ("polygon(0, 0, 10, 0, 10, 4, 4, 4, 4, 9, 0, 9) roof_gable(30)", 4, 2),
    ];
    for (roof, tops, sides) in cases {
        let src =
            format!("@StartRule\nA --> {roof} comp(f) {{ top: T | side: S | bottom: B }}\nT --> extrude(0.1) X\n");
        let tree = derive(&src).unwrap_or_else(|e| panic!("{roof}: {e:?}"));
        assert_eq!(count(&tree, "X"), tops, "{roof}: top");
        assert_eq!(count(&tree, "S"), sides, "{roof}: side");
        assert_eq!(count(&tree, "B"), 1, "{roof}: bottom");
    }
    // A roof plane's scope runs along its eave and lies in the plane: a 45° hip over a 6 × 2
    // rectangle has long planes 6 wide and √2 deep.
    let tree = derive("@StartRule\nA --> rect(6, 2) roof_hip(45) comp(f) { top: T }\n").unwrap();
    let mut sizes: Vec<(f32, f32)> = tree
        .terminals()
        .into_iter()
        .filter(|&id| tree.name(id) == "T")
        .map(|id| tree.nodes[id as usize].scope.size)
        .map(|s| (s.x, s.z))
        .collect();
    sizes.sort_by(|a, b| b.0.total_cmp(&a.0));
    assert!((sizes[0].0 - 6.0).abs() < 1e-4 && (sizes[0].1 - 2f32.sqrt()).abs() < 1e-4, "{sizes:?}");
}

#[test]
fn bad_roof_and_polygon_arguments_are_diagnostics() {
    let r = |op: &str| format!("@StartRule\nA --> rect(4, 4) {op} X\n");
    refused(&r("roof_hip(90)"), &["between 0 and 90"]);
    refused(&r("roof_gable(0)"), &["between 0 and 90"]);
    refused(&r("roof_hip(30, -1)"), &["overhang is negative"]);
    refused(&r("roof_gable(30, 1, -2)"), &["overhang is negative"]);
    refused(&r("roof_shed(30, 4)"), &["4 edges (0 to 3), not edge 4"]);
    refused(&r("roof_shed(30, 1.5)"), &["whole number"]);
    refused(&r("roof_hip(30, 1e39)"), &["beyond what a model can hold"]);
    refused(
        "@StartRule\nA --> polygon(0, 0, 9, 0, 9, 7, 6, 7, 6, 3, 3, 3, 3, 7, 0, 7) roof_hip(30, 2) X\n",
        &["folds"],
    );
    refused(
        "@StartRule\nA --> rect(4, 4) extrude(3) comp(f) { front: roof_hip(30) X }\n",
        &["roof_hip needs a horizontal footprint"],
    );
    refused("@StartRule\nA --> polygon(0, 0, 2, 2, 2, 0, 0, 2) X\n", &["crosses itself"]);
    refused("@StartRule\nA --> polygon(0, 0, 1, 1, 2, 2) X\n", &["no area"]);
    refused("@StartRule\nA --> polygon(0, 0, 1, 0, 1, 1, 0) X\n", &["even number"]);
    refused("@StartRule\nA --> polygon(0, 0, 1) X\n", &["polygon"]);
    let huge: Vec<String> = (0..4097).flat_map(|k| [format!("{k}"), format!("{}", k % 2)]).collect();
    refused(&format!("@StartRule\nA --> polygon({}) X\n", huge.join(", ")), &["at most 4096 points"]);
}

#[test]
fn polygon_places_its_corners_in_the_scope() {
    let tree = derive("@StartRule\nA --> t(10, 0, 0) polygon(2, 1, 6, 1, 6, 4, 2, 4) X\n").unwrap();
    let id = tree.terminals().into_iter().find(|&id| tree.name(id) == "X").unwrap();
    let s = tree.nodes[id as usize].scope;
    assert!((s.origin - glam::Vec3::new(12.0, 0.0, 1.0)).length() < 1e-5, "{s:?}");
    assert!((s.size - glam::Vec3::new(4.0, 0.0, 3.0)).length() < 1e-5, "{s:?}");
}

/// Random star-shaped and grid-walk footprints: each hip and gable roof either builds as
/// a closed solid or is refused with a diagnostic, never a panic or a torn mesh.
#[test]
fn random_footprints_never_panic_and_never_tear() {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut built, mut total) = (0, 0);
    for case in 0..120 {
        let n = 3 + (rnd() * 14.0) as usize;
        let pts: Vec<String> = (0..n)
            .flat_map(|k| {
                let a = std::f64::consts::TAU * (k as f64 + 0.8 * rnd()) / n as f64;
                let r = 3.0 + 6.0 * rnd();
                [format!("{:.3}", r * a.cos()), format!("{:.3}", r * a.sin())]
            })
            .collect();
        for roof in ["roof_hip(35)", "roof_gable(35, 0.3)", "roof_hip(30, 0.4)"] {
            let src = format!("@StartRule\nA --> polygon({}) {roof} Roof\n", pts.join(", "));
            total += 1;
            match derive(&src) {
                Ok(tree) => built += check_roofs(&tree, &format!("case {case} {roof}: {src}")),
                Err(e) => assert!(!e.is_empty(), "case {case}: failure without a diagnostic"),
            }
        }
    }
    // Nearly all of them build; a refusal is the exception.
    assert!(built * 10 >= total * 9, "built {built} of {total}");
}

/// `roof_pyramid` on concave footprints: over the L, the T and the notched lot it is a
/// closed solid (apex over the kernel, the points that see every edge); a U has no such
/// point and is refused with a diagnostic.
#[test]
fn roof_pyramid_on_concave_footprints() {
    for (name, fp) in FOOTPRINTS.iter().filter(|f| ["L", "T", "notched"].contains(&f.0)) {
        let src = format!("@StartRule\nA --> {fp} roof_pyramid(30) Roof\n");
        let tree = derive(&src).unwrap_or_else(|e| panic!("{name}: {e:?}"));
        assert_eq!(check_roofs(&tree, name), 1, "{name}");
    }
    let (_, u) = FOOTPRINTS.iter().find(|f| f.0 == "U").unwrap();
    refused(&format!("@StartRule\nA --> {u} roof_pyramid(30) Roof\n"), &["sees every edge"]);
}
