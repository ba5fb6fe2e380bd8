//! Inserted assets keep their own materials (issue 13): `i("kiosk.glb")` draws the asset's
//! parts with its materials (factors and base colour images), a `color`/`material` written
//! after the insert paints over them, a factor after it overrides that factor; OBJ + MTL
//! assets; and the fits `keep_proportions`, `keep_size`, `z_up`. The assets are
//! examples/assets/, made by examples/assets/make_assets.py.

use crate::common;
use common::{fnt, temp};
use fnt::scene::Scene;
use std::path::Path;

fn examples() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples")
}

/// The scene of `src`, compiled as if it were a file in examples/.
fn scene(src: &str) -> Scene {
    let msgs = |f: fnt::driver::Failure| f.diagnostics.iter().map(|d| d.message.clone()).collect::<Vec<_>>();
    let c = fnt::driver::compile_str("snippet.fnt", src, &examples()).map_err(msgs).unwrap();
    let p = c.params(&fnt::eval::Overrides::default()).map_err(msgs).unwrap();
    let tree = c.derive(&p, &fnt::eval::DeriveOptions::default()).map_err(msgs).unwrap().tree;
    fnt::mesher::mesh(&tree, &fnt::mesher::MeshOptions::default()).map_err(|d| d.message).unwrap().0
}

/// The (mesh, material) pairs drawn under the node named `name`, and the node's children.
fn drawn<'a>(s: &'a Scene, name: &str) -> Vec<(&'a fnt::geom::Mesh, &'a fnt::scene::MaterialDef)> {
    let root = s.nodes.iter().position(|n| s.name(n) == name).unwrap_or_else(|| panic!("no node {name}"));
    let mut out = Vec::new();
    let mut stack = vec![root];
    while let Some(i) = stack.pop() {
        let n = &s.nodes[i];
        if let Some((m, mat)) = n.mesh {
            out.push((&s.meshes[m as usize], &s.materials[mat as usize]));
        }
        stack.extend(s.children(n).iter().rev().map(|&c| c as usize));
    }
    out
}

fn bounds(parts: &[(&fnt::geom::Mesh, &fnt::scene::MaterialDef)]) -> (glam::Vec3, glam::Vec3) {
    let mut lo = glam::Vec3::splat(f32::INFINITY);
    let mut hi = -lo;
    for (m, _) in parts {
        let (a, b) = m.bounds().unwrap();
        (lo, hi) = (lo.min(a), hi.max(b));
    }
    (lo, hi)
}

const KIOSK: &str = "@StartRule\nA --> s(2, 3, 2) ";

#[test]
fn a_glb_asset_keeps_its_two_materials_and_its_texture() {
    let s = scene(&format!("{KIOSK}color(\"#ff0000\") i(\"assets/kiosk.glb\") Kiosk\n"));
    let parts = drawn(&s, "Kiosk");
    let names: Vec<&str> = parts.iter().map(|(_, m)| m.name.as_str()).collect();
    assert_eq!(names, ["plaster", "copper"], "one part per material, in the file's order");
    let (plaster, copper) = (parts[0].1, parts[1].1);
    // The plaster's base colour is its checker PNG (from a bufferView), 16 × 16.
    let img = plaster.image.as_ref().expect("the plaster keeps its image");
    assert_eq!((img.width, img.height, img.format), (16, 16, fnt::geom::image_file::ImageFormat::Png));
    assert_eq!(plaster.base_color, [1.0; 4], "the red written before the insert does not paint over it");
    assert_eq!((plaster.metallic, plaster.roughness), (0.0, 0.9));
    assert!(copper.image.is_none());
    assert_eq!(copper.base_color, [0.2, 0.6, 0.45, 1.0]);
    assert_eq!((copper.metallic, copper.roughness, copper.emissive), (0.8, 0.35, [0.05, 0.1, 0.08]));
    // UVs come through: the box's run over [0, 1].
    let (m, _) = parts[0];
    assert!(m.uvs.iter().any(|u| u.x == 1.0) && m.uvs.iter().any(|u| u.x == 0.0));
    // Fitted to the scope, both parts together.
    let (lo, hi) = bounds(&parts);
    assert!(
        (lo - glam::Vec3::ZERO).length() < 1e-5 && (hi - glam::Vec3::new(2.0, 3.0, 2.0)).length() < 1e-5,
        "{lo} {hi}"
    );
}

#[test]
fn a_colour_or_material_after_the_insert_paints_the_asset_over() {
    for (op, name) in [("color(\"#3366cc\")", "color_3366cc"), ("material(\"stone\", 1)", "stone1")] {
        let s = scene(&format!("{KIOSK}i(\"assets/kiosk.glb\") {op} Kiosk\n"));
        let parts = drawn(&s, "Kiosk");
        assert_eq!(parts.len(), 1, "{op}: the whole asset is one mesh of the shape's look");
        assert_eq!(parts[0].1.name, name);
        assert!(parts[0].1.image.is_none());
        assert_eq!(parts[0].0.triangle_count(), 16);
    }
}

#[test]
fn a_factor_after_the_insert_overrides_that_factor_only() {
    let s = scene(&format!("{KIOSK}metallic(1) i(\"assets/kiosk.glb\") roughness(0.05) Kiosk\n"));
    let parts = drawn(&s, "Kiosk");
    assert_eq!(parts.len(), 2);
    for (_, m) in &parts {
        assert_eq!(m.roughness, 0.05, "{}", m.name);
    }
    assert_eq!((parts[0].1.metallic, parts[1].1.metallic), (0.0, 0.8), "metallic came before the insert");
    assert!(parts[0].1.image.is_some());
}

#[test]
fn an_obj_asset_reads_its_mtl_and_map_kd() {
    let s = scene(&format!("{KIOSK}i(\"assets/kiosk.obj\", \"z_up\") Kiosk\n"));
    let parts = drawn(&s, "Kiosk");
    let names: Vec<&str> = parts.iter().map(|(_, m)| m.name.as_str()).collect();
    assert_eq!(names, ["plaster", "copper"]);
    let (plaster, copper) = (parts[0].1, parts[1].1);
    let img = plaster.image.as_ref().expect("map_Kd");
    assert_eq!((img.width, img.height, img.name.as_str()), (16, 16, "checker"));
    // Kd 1 1 1, Ns 10 → roughness 1 − √0.01; Pm 0.8, Ns 420 → 1 − √0.42; Ke.
    assert_eq!(plaster.base_color, [1.0; 4]);
    assert!((plaster.roughness - 0.9).abs() < 1e-6 && plaster.metallic == 0.0);
    assert_eq!(copper.metallic, 0.8);
    assert!((copper.roughness - (1.0 - 0.42f32.sqrt())).abs() < 1e-6);
    assert_eq!(copper.emissive, [0.05, 0.1, 0.08]);
    // z up turned to y up: the roof (the copper part) is on top.
    let (_, roof_top) = parts[1].0.bounds().unwrap();
    let (box_lo, box_hi) = parts[0].0.bounds().unwrap();
    assert!((roof_top.y - 3.0).abs() < 1e-5 && box_lo.y.abs() < 1e-5 && box_hi.y < 2.0, "{roof_top} {box_hi}");
    // Without z_up the same file stands on its side: its tallest extent is along z.
    let side = scene(&format!("{KIOSK}i(\"assets/kiosk.obj\") Kiosk\n"));
    let side = drawn(&side, "Kiosk");
    let ((roof_lo, _), (_, box_hi)) = (side[1].0.bounds().unwrap(), side[0].0.bounds().unwrap());
    assert!(roof_lo.y.abs() < 1e-5 && (roof_lo.z - box_hi.z).abs() < 1e-5, "{roof_lo} {box_hi}");
}

#[test]
fn keep_proportions_fits_uniformly_inside_and_keep_size_does_not_scale() {
    // The kiosk is 1.2 × 1.6 × 1.2: in a 6 × 0.8 × 6 scope its height limits it to 0.5×.
    let s = scene("@StartRule\nA --> s(6, 0.8, 6) i(\"assets/kiosk.glb\", \"keep_proportions\") Kiosk\n");
    let (lo, hi) = bounds(&drawn(&s, "Kiosk"));
    let e = hi - lo;
    assert!((e - glam::Vec3::new(0.6, 0.8, 0.6)).length() < 1e-5, "{e}");
    assert!((lo - glam::Vec3::new(2.7, 0.0, 2.7)).length() < 1e-5, "centred in x and z: {lo}");
    // A flat scope axis does not limit it: on a 2 × 0 × 4 footprint it is 2 wide, 8/3 tall.
    let s = scene("@StartRule\nA --> rect(2, 4) i(\"assets/kiosk.glb\", \"keep_proportions\") Kiosk\n");
    let (lo, hi) = bounds(&drawn(&s, "Kiosk"));
    assert!((hi - lo - glam::Vec3::new(2.0, 2.0 / 1.2 * 1.6, 2.0)).length() < 1e-4, "{lo} {hi}");
    // keep_size: the file's own metres and origin.
    let s = scene("@StartRule\nA --> s(6, 0.8, 6) i(\"assets/kiosk.glb\", \"keep_size\", \"y_up\") Kiosk\n");
    let (lo, hi) = bounds(&drawn(&s, "Kiosk"));
    assert!((lo - glam::Vec3::new(-0.6, 0.0, -0.6)).length() < 1e-5 && (hi.y - 1.6).abs() < 1e-5, "{lo} {hi}");
}

#[test]
fn the_asset_yard_example_builds_with_its_materials_and_is_valid() {
    let dir = temp("asset-yard");
    let out = dir.join("yard.glb");
    let rules = examples().join("asset_yard.fnt");
    let r = fnt(&["build", rules.to_str().unwrap(), "-o", out.to_str().unwrap(), "--instancing", "never", "-q"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let g = gltf::Gltf::open(&out).unwrap();
    let on = |name: &str| -> Vec<(String, f32, f32, [f32; 4])> {
        let node = g.nodes().find(|n| n.name() == Some(name)).unwrap_or_else(|| panic!("no node {name}"));
        let mut v: Vec<(String, f32, f32, [f32; 4])> = Vec::new();
        let mut stack = vec![node];
        while let Some(n) = stack.pop() {
            if let Some(mesh) = n.mesh() {
                let m = mesh.primitives().next().unwrap().material();
                let pbr = m.pbr_metallic_roughness();
                v.push((
                    m.name().unwrap_or("").to_string(),
                    pbr.metallic_factor(),
                    pbr.roughness_factor(),
                    pbr.base_color_factor(),
                ));
            }
            stack.extend(n.children());
        }
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    };
    let own = on("Own");
    assert_eq!(own.iter().map(|m| m.0.as_str()).collect::<Vec<_>>(), ["copper", "plaster"]);
    assert_eq!((own[0].1, own[0].2), (0.8, 0.35), "the asset's factors reach the file");
    assert_eq!(on("Painted").iter().map(|m| m.0.as_str()).collect::<Vec<_>>(), ["color_3366cc"]);
    assert_eq!(on("FromObj").len(), 2);
    assert!(on("Glossy").iter().all(|m| m.2 == 0.05));
    assert!(g.materials().all(|m| m.name() != Some("color_ff0000")), "a colour before the insert is not drawn");
}

#[test]
fn fit_words_are_checked() {
    let dir = temp("asset-fit-words");
    std::fs::create_dir_all(dir.join("assets")).unwrap();
    std::fs::copy(examples().join("assets/kiosk.glb"), dir.join("assets/kiosk.glb")).unwrap();
    for (call, says) in [
        ("i(\"assets/kiosk.glb\", \"keep_proportion\")", "does not know"),
        ("i(\"box\", \"z_up\")", "takes no fit"),
        ("i(\"assets/kiosk.glb\", \"keep_size\", \"fit_scope\")", "second fit"),
    ] {
        let rules = dir.join("a.fnt");
        std::fs::write(&rules, format!("@StartRule\nA --> s(1, 1, 1) {call} X\n")).unwrap();
        let r = fnt(&["build", rules.to_str().unwrap(), "-o", dir.join("a.glb").to_str().unwrap(), "-q"]);
        assert_eq!(r.code, 1, "{call}");
        assert!(r.stderr.contains(says), "{call}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    }
}
