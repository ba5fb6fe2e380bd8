//! Where fnt is lenient as CGA is (docs/language.md, *Lenient where CGA is*): `taper`,
//! `dome` and the roofs on a mass or a primitive build on the floor of its scope, and
//! `arch` on a face is the flat panel with the opening. Each result meshes as it should:
//! roofs and tapered masses closed and outward, the dome standing on the right outline,
//! the flat arch one face facing out with the opening's area missing. Vertical faces,
//! re-extruded masses and scopes without height are still refused.

use crate::common;
use common::derive;

use fnt::eval::{Geom, ShapeTree};
use fnt::geom::Mesh;
use glam::Vec3;

/// The one terminal named `name`: its geometry, scope size and mesh.
fn terminal(tree: &ShapeTree, name: &str) -> (Geom, Vec3, Mesh) {
    let ids: Vec<u32> = tree.terminals().into_iter().filter(|&id| tree.name(id) == name).collect();
    assert_eq!(ids.len(), 1, "one {name}");
    let n = &tree.nodes[ids[0] as usize];
    let m = fnt::mesher::geometry_mesh(tree, &n.geom, n.scope.size, &Default::default()).expect("mesh");
    (n.geom, n.scope.size, m)
}

fn no_degenerate_triangles(m: &Mesh, what: &str) {
    m.validate().unwrap_or_else(|e| panic!("{what}: {e}"));
    for t in m.indices.chunks(3) {
        let [a, b, c] = [0, 1, 2].map(|k| m.positions[t[k] as usize]);
        let g = (b - a).cross(c - a);
        let longest = (b - a).length().max((c - a).length()).max((c - b).length());
        assert!(g.length() > 1e-6 * longest * longest, "{what}: degenerate triangle {a} {b} {c}");
    }
}

fn closed_and_outward(m: &Mesh, what: &str) {
    assert!(!m.is_empty(), "{what}: empty");
    no_degenerate_triangles(m, what);
    assert_eq!(m.open_edges(), 0, "{what}: not watertight");
    assert!(m.volume() > 0.0, "{what}: volume {} (inside out?)", m.volume());
}

const BASES: &[(&str, &str)] = &[
    ("mass", "rect(8, 5) extrude(4)"),
    ("L mass", "polygon(0, 0, 10, 0, 10, 4, 4, 4, 4, 9, 0, 9) extrude(3)"),
    ("box", "s(8, 4, 5) i(\"box\")"),
    ("cylinder", "s(6, 4, 6) i(\"cylinder\")"),
    ("sphere", "s(6, 6, 6) i(\"sphere\")"),
    ("filled scope", "s(8, 4, 5)"),
];

#[test]
fn roofs_and_tapers_on_masses_and_primitives_stand_on_the_scope_floor() {
    for (base, make) in BASES {
        for op in ["roof_pyramid(30)", "roof_hip(30, 0.5)", "roof_gable(35)", "roof_shed(20)", "taper(5, 0.3)"] {
            let what = format!("{op} on a {base}");
            let tree =
                derive(&format!("@StartRule\nLot --> {make} {op} X\n")).unwrap_or_else(|e| panic!("{what}: {e:?}"));
            let (geom, size, m) = terminal(&tree, "X");
            closed_and_outward(&m, &what);
            let (lo, hi) = m.bounds().unwrap();
            // It stands on the floor of the old scope (eaves hang below by overhang ·
            // tan(angle)) and has its own height.
            let eaves = if op == "roof_hip(30, 0.5)" { 0.5 * 30f32.to_radians().tan() } else { 0.0 };
            assert!((lo.y + eaves).abs() < 1e-4, "{what}: bottom at {}", lo.y);
            assert!((hi.y - size.y).abs() <= 1e-3 * size.y.max(1.0), "{what}: top {} in a scope {}", hi.y, size.y);
            if op.starts_with("taper") {
                assert!(matches!(geom, Geom::Prism { .. }), "{what}: {geom:?}");
                assert_eq!(size.y, 5.0, "{what}");
            } else {
                assert!(matches!(geom, Geom::Roof { .. }), "{what}: {geom:?}");
            }
        }
    }
}

#[test]
fn a_mass_keeps_its_polygon_and_a_cylinder_gives_a_circle() {
    // A tapered L mass: its base is the L (area 10·4 + 4·5 = 60), not the bounding box.
    let tree =
        derive("@StartRule\nLot --> polygon(0, 0, 10, 0, 10, 4, 4, 4, 4, 9, 0, 9) extrude(3) taper(2, 1) X\n").unwrap();
    let (_, _, m) = terminal(&tree, "X");
    assert!((m.volume() - 60.0 * 2.0).abs() < 1e-2, "L prism volume {}", m.volume());

    // A dome on a cylinder stands on the cylinder's circle: every base vertex is on it.
    let tree = derive("@StartRule\nLot --> s(6, 4, 6) i(\"cylinder\") dome(3) X\n").unwrap();
    let (geom, size, m) = terminal(&tree, "X");
    assert!(matches!(geom, Geom::Dome { .. }), "{geom:?}");
    assert_eq!(size, Vec3::new(6.0, 3.0, 6.0));
    no_degenerate_triangles(&m, "dome on a cylinder");
    let base: Vec<Vec3> = m.positions.iter().copied().filter(|p| p.y.abs() < 1e-5).collect();
    assert!(base.len() >= 16, "a ring of base vertices, got {}", base.len());
    for p in &base {
        let r = ((p.x - 3.0).powi(2) + (p.z - 3.0).powi(2)).sqrt();
        assert!(r <= 3.0 + 1e-3, "a base vertex {p} outside the circle (r = {r})");
    }
    assert!(base.iter().any(|p| ((p.x - 3.0).powi(2) + (p.z - 3.0).powi(2)).sqrt() > 2.99), "reaches the circle");
    // Not the square: no vertex near a corner of the scope.
    assert!(base.iter().all(|p| (p.x - 6.0).abs() + (p.z - 6.0).abs() > 1.0), "a corner of the square");
}

#[test]
fn arch_on_a_face_is_the_flat_panel_with_the_opening() {
    let tree =
        derive("@StartRule\nLot --> rect(6, 6) extrude(6) comp(f) { front: arch(\"round\", 2) Panel | all: Wall }\n")
            .unwrap();
    let (geom, size, m) = terminal(&tree, "Panel");
    assert!(matches!(geom, Geom::Arch { .. }), "{geom:?}");
    assert_eq!(size, Vec3::new(6.0, 6.0, 0.0));
    assert!(!m.is_empty(), "a flat arch panel");
    no_degenerate_triangles(&m, "flat arch");
    // One face at z = 0, every normal and every triangle facing +z (out of the facade).
    assert!(m.positions.iter().all(|p| p.z == 0.0));
    assert!(m.normals.iter().all(|n| *n == Vec3::Z));
    let mut area = 0.0;
    for t in m.indices.chunks(3) {
        let [a, b, c] = [0, 1, 2].map(|k| m.positions[t[k] as usize]);
        let g = (b - a).cross(c - a);
        assert!(g.z > 0.0, "a triangle facing -z");
        area += g.z / 2.0;
    }
    // The panel: the wall above the springing line (crown = min(0.15·6, 0.25·2) = 0.5,
    // spring = 6 − 2 − 0.5 = 3.5) less the half ellipse of span 6 and rise 2.
    let expected = 6.0 * 2.5 - std::f32::consts::PI * 3.0 * 2.0 / 2.0;
    assert!((area - expected).abs() < 0.05, "area {area}, expected {expected}");
    // With depth it is still the closed spandrel.
    let tree = derive("@StartRule\nLot --> s(6, 6, 0.4) arch(\"pointed\", 2) Panel\n").unwrap();
    let (_, _, m) = terminal(&tree, "Panel");
    closed_and_outward(&m, "arch with depth");
}

#[test]
fn where_the_intent_is_not_plain_fnt_still_refuses() {
    let refused = |src: &str, words: &[&str]| {
        let e = derive(src).expect_err(src).join("\n");
        for w in words {
            assert!(e.contains(w), "{src}: {e}");
        }
    };
    refused(
        "@StartRule\nLot --> rect(6, 6) extrude(6) comp(f) { front: roof_hip(30) Roof }\n",
        &["roof_hip needs a horizontal footprint"],
    );
    refused("@StartRule\nLot --> rect(6, 6) extrude(6) comp(f) { front: dome(2) D }\n", &["a dome needs a horizontal"]);
    refused("@StartRule\nLot --> rect(6, 6) extrude(6) extrude(3) M\n", &["extrude needs a flat shape"]);
    refused("@StartRule\nLot --> rect(6, 6) arch(\"round\", 1) P\n", &["must have a width and a height"]);
    refused("@StartRule\nLot --> s(0, 3, 0) arch(\"round\", 1) P\n", &["must have a width and a height"]);
}
