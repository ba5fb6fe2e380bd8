//! `roughness(r)`, `metallic(m)` and `emissive(…)` through the CLI: the glTF materials
//! carry the factors a rule set (and the procedural material's own where it set none),
//! each combination is its own material, and bad values are diagnostics at their span.

use crate::common;
use common::{fnt, temp};

/// A node's name, metallic, roughness, emissive (linear) and base colour factors.
type Mat = (String, f32, f32, [f32; 3], [f32; 4]);

/// Builds `src` into a temporary .glb and returns its materials by the shape they are on.
fn materials(name: &str, src: &str) -> Vec<Mat> {
    let dir = temp(name);
    let rules = dir.join("pbr.fnt");
    let out = dir.join("pbr.glb");
    std::fs::write(&rules, src).unwrap();
    let r = fnt(&["build", rules.to_str().unwrap(), "-o", out.to_str().unwrap(), "--instancing", "never", "-q"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let g = gltf::Gltf::open(&out).unwrap();
    let mut v = Vec::new();
    for node in g.nodes() {
        let Some(mesh) = node.mesh() else { continue };
        let m = mesh.primitives().next().unwrap().material();
        let pbr = m.pbr_metallic_roughness();
        v.push((
            node.name().unwrap_or("").to_string(),
            pbr.metallic_factor(),
            pbr.roughness_factor(),
            m.emissive_factor(),
            pbr.base_color_factor(),
        ));
    }
    v
}

fn of<'a>(mats: &'a [Mat], name: &str) -> &'a Mat {
    mats.iter().find(|m| m.0 == name).unwrap_or_else(|| panic!("no node {name} in {mats:?}"))
}

#[test]
fn the_factors_a_rule_sets_reach_the_gltf_material() {
    let mats = materials(
        "factors",
        "@StartRule\n\
         Lot --> rect(16, 4) extrude(3) split(x) { ~1: A | ~1: B | ~1: C | ~1: D | ~1: E }\n\
         A --> i(\"sphere\") color(\"#b08d57\") metallic(1) roughness(0.25) Gold\n\
         B --> i(\"sphere\") color(\"#b08d57\") roughness(1) Matte\n\
         C --> i(\"sphere\") color(\"#202020\") emissive(\"#ffcc55\") Lamp\n\
         D --> i(\"sphere\") material(\"lead\", 1) roughness(0.1) Polished\n\
         E --> i(\"sphere\") color(\"#b08d57\") Plain\n",
    );
    let gold = of(&mats, "Gold");
    assert_eq!((gold.1, gold.2), (1.0, 0.25));
    let matte = of(&mats, "Matte");
    assert_eq!((matte.1, matte.2), (0.0, 1.0));
    // The same colour as Gold: the factors alone make it another material.
    assert_eq!(gold.4, matte.4);
    let lamp = of(&mats, "Lamp");
    assert_eq!(lamp.3[0], 1.0, "emissive red, linear");
    assert!((lamp.3[1] - 0.6038).abs() < 1e-3 && (lamp.3[2] - 0.0908).abs() < 1e-3, "{:?}", lamp.3);
    assert_eq!(lamp.2, 0.8, "a colour's own roughness where none was set");
    // lead keeps its own metallic factor when only its roughness is set.
    let polished = of(&mats, "Polished");
    assert_eq!(polished.2, 0.1);
    assert!(polished.1 > 0.0, "lead is a metal: {}", polished.1);
    let plain = of(&mats, "Plain");
    assert_eq!((plain.1, plain.2, plain.3), (0.0, 0.8, [0.0; 3]), "untouched");
}

#[test]
fn a_later_factor_replaces_an_earlier_one_and_children_inherit_it() {
    let mats = materials(
        "later",
        "@StartRule\n\
         Lot --> rect(4, 4) extrude(2) roughness(0.9) roughness(0.3) split(x) { ~1: i(\"box\") A | ~1: i(\"box\") metallic(0.5) B }\n",
    );
    assert_eq!((of(&mats, "A").1, of(&mats, "A").2), (0.0, 0.3));
    assert_eq!((of(&mats, "B").1, of(&mats, "B").2), (0.5, 0.3));
}

#[test]
fn bad_factors_are_diagnostics_at_their_span() {
    let dir = temp("bad");
    for (src, words) in [
        ("roughness(1.5)", &["roughness is a factor from 0 to 1, got 1.5", "fully rough"][..]),
        ("metallic(-1)", &["metallic is a factor from 0 to 1, got -1", "bare metal"]),
        ("emissive(\"#zzz\")", &["`#zzz` is not a colour", "emissive(r, g, b)"]),
        ("emissive(1, 0)", &["emissive"]),
    ] {
        let rules = dir.join("bad.fnt");
        std::fs::write(&rules, format!("@StartRule\nLot --> rect(4, 4) {src} X\n")).unwrap();
        let out = dir.join("bad.glb");
        let r = fnt(&["build", rules.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        assert_ne!(r.code, 0, "{src}: {}", r.stderr);
        for w in words {
            assert!(r.stderr.contains(w), "{src}: {w} not in {}", r.stderr);
        }
        assert!(r.stderr.contains("bad.fnt:2:"), "{src}: the span: {}", r.stderr);
        assert!(!out.exists(), "{src}: no output written");
    }
}
