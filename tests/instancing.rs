//! `EXT_mesh_gpu_instancing` (`--instancing auto|always|never`): an instanced file draws
//! the same triangles in the same places with the same materials as one node per shape, in
//! far fewer nodes; labelled shapes keep their nodes; `fnt render`'s reader expands the
//! instances; a broken instancing object is a diagnostic, not a panic.

use fnt::driver;
use fnt::export::{ExportOptions, Instancing, TextureMode};
use glam::{Mat4, Quat, Vec3};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scene_of(c: &driver::Compiled) -> fnt::scene::Scene {
    let p = c.params(&Default::default()).unwrap_or_else(|_| panic!("params"));
    let d = c.derive(&p, &Default::default()).unwrap_or_else(|_| panic!("derives"));
    fnt::mesher::mesh(&d.tree, &Default::default()).expect("meshes").0
}

fn city() -> fnt::scene::Scene {
    let c = driver::compile_file(&root().join("examples/city.fnt")).unwrap_or_else(|_| panic!("compiles"));
    scene_of(&c)
}

fn glb(scene: &fnt::scene::Scene, instancing: Instancing) -> Vec<u8> {
    let opts = ExportOptions::default().with_textures(TextureMode::None).with_instancing(instancing);
    fnt::export::to_glb_bytes(scene, &opts).expect("exports")
}

/// What a file draws, read back with the `gltf` crate and every instance expanded: the
/// triangles per material name, the world bounds, and the node count.
struct Drawn {
    triangles: std::collections::BTreeMap<String, usize>,
    min: Vec3,
    max: Vec3,
    nodes: usize,
    instanced_nodes: usize,
}

fn floats(doc: &gltf::Document, blob: &[u8], accessor: usize, n: usize) -> Vec<Vec<f32>> {
    let acc = doc.accessors().nth(accessor).expect("accessor exists");
    assert_eq!(acc.data_type(), gltf::accessor::DataType::F32);
    let view = acc.view().expect("a view");
    let stride = view.stride().unwrap_or(4 * n);
    let start = view.offset() + acc.offset();
    (0..acc.count())
        .map(|i| {
            let e = &blob[start + i * stride..];
            (0..n).map(|k| f32::from_le_bytes(e[4 * k..4 * k + 4].try_into().unwrap())).collect()
        })
        .collect()
}

fn drawn(bytes: &[u8]) -> Drawn {
    let g = gltf::Gltf::from_slice(bytes).expect("a valid glTF");
    let blob = g.blob.as_deref().unwrap_or(&[]);
    let doc = &g.document;
    let mut out = Drawn {
        triangles: Default::default(),
        min: Vec3::INFINITY,
        max: Vec3::NEG_INFINITY,
        nodes: doc.nodes().count(),
        instanced_nodes: 0,
    };
    let scene = doc.default_scene().expect("a scene");
    let mut stack: Vec<(gltf::Node, Mat4)> = scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
    while let Some((node, parent)) = stack.pop() {
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(mesh) = node.mesh() {
            let mut worlds = vec![world];
            if let Some(ext) = node.extension_value("EXT_mesh_gpu_instancing") {
                out.instanced_nodes += 1;
                let attr = |name: &str| ext["attributes"].get(name).map(|v| v.as_u64().unwrap() as usize);
                let t = floats(doc, blob, attr("TRANSLATION").expect("TRANSLATION"), 3);
                let r = attr("ROTATION").map(|a| floats(doc, blob, a, 4));
                let s = attr("SCALE").map(|a| floats(doc, blob, a, 3));
                worlds = (0..t.len())
                    .map(|i| {
                        let q = r.as_ref().map_or(Quat::IDENTITY, |r| Quat::from_slice(&r[i]));
                        let sc = s.as_ref().map_or(Vec3::ONE, |s| Vec3::from_slice(&s[i]));
                        world * Mat4::from_scale_rotation_translation(sc, q, Vec3::from_slice(&t[i]))
                    })
                    .collect();
            }
            for p in mesh.primitives() {
                let name = p.material().name().unwrap_or("").to_string();
                let tris = p.indices().expect("indexed").count() / 3;
                *out.triangles.entry(name).or_default() += tris * worlds.len();
                let pos = p.get(&gltf::Semantic::Positions).expect("positions");
                let points = floats(doc, blob, pos.index(), 3);
                for w in &worlds {
                    for v in &points {
                        let v = w.transform_point3(Vec3::from_slice(v));
                        out.min = out.min.min(v);
                        out.max = out.max.max(v);
                    }
                }
            }
        }
        stack.extend(node.children().map(|c| (c, world)));
    }
    out
}

#[test]
fn the_instanced_city_draws_what_one_node_per_shape_draws() {
    let scene = city();
    let never = drawn(&glb(&scene, Instancing::Never));
    for mode in [Instancing::Auto, Instancing::Always] {
        let inst = drawn(&glb(&scene, mode));
        assert_eq!(inst.triangles, never.triangles, "{mode:?}: triangles per material");
        assert!(inst.min.abs_diff_eq(never.min, 1e-3) && inst.max.abs_diff_eq(never.max, 1e-3), "{mode:?}: bounds");
        assert!(inst.instanced_nodes > 0, "{mode:?}: no node uses the extension");
        assert!(inst.nodes * 1000 < never.nodes, "{mode:?}: {} nodes against {}", inst.nodes, never.nodes);
    }
    assert_eq!(never.instanced_nodes, 0);
    assert!(never.nodes > 100_000);
}

#[test]
fn extension_is_used_not_required_and_never_leaves_it_out() {
    let scene = city();
    let json_of = |b: &[u8]| {
        let len = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
        serde_json::from_slice::<serde_json::Value>(&b[20..20 + len]).unwrap()
    };
    let auto = json_of(&glb(&scene, Instancing::Auto));
    assert_eq!(auto["extensionsUsed"], serde_json::json!(["EXT_mesh_gpu_instancing"]));
    assert!(auto.get("extensionsRequired").is_none());
    let never = json_of(&glb(&scene, Instancing::Never));
    assert!(never.get("extensionsUsed").is_none());
    // The default is `auto`.
    let default = fnt::export::to_glb_bytes(&scene, &ExportOptions::default().with_textures(TextureMode::None));
    assert_eq!(default.unwrap(), glb(&scene, Instancing::Auto));
}

#[test]
fn labelled_shapes_keep_their_nodes_and_small_groups_stay_nodes_under_auto() {
    let src = "@StartRule\nSite --> rect(40, 6) split(z) { 2: Row | 2: Named | 2: Few }\n\
               Row --> split(x) { { ~2: Box }* }\n\
               Named --> label(\"Tower\") split(x) { { ~2: Box }* }\n\
               Few --> split(x) { 2: Box | 2: Box | 2: Box | ~1: NIL }\n\
               Box --> extrude(2)\n";
    let c = driver::compile_str("<instancing>", src, Path::new(".")).unwrap_or_else(|_| panic!("compiles"));
    let scene = scene_of(&c);
    let json_of = |b: &[u8]| {
        let len = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
        serde_json::from_slice::<serde_json::Value>(&b[20..20 + len]).unwrap()
    };
    let count = |j: &serde_json::Value, name: &str, instanced: bool| {
        j["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|n| n["name"] == name && n.get("mesh").is_some() && n.get("extensions").is_some() == instanced)
            .count()
    };
    let auto = json_of(&glb(&scene, Instancing::Auto));
    assert_eq!(count(&auto, "Tower", false), 20, "the labelled boxes are nodes");
    assert_eq!(count(&auto, "Tower", true), 0);
    // The row's 20 boxes are one instanced node; the three of `Few` stay nodes under auto.
    assert_eq!(count(&auto, "Box", true), 1);
    assert_eq!(count(&auto, "Box", false), 3);
    let always = json_of(&glb(&scene, Instancing::Always));
    assert_eq!(count(&always, "Box", true), 2);
    assert_eq!(count(&always, "Box", false), 0);
    assert_eq!(count(&always, "Tower", false), 20);
    for bytes in [glb(&scene, Instancing::Auto), glb(&scene, Instancing::Always)] {
        assert_eq!(drawn(&bytes).triangles, drawn(&glb(&scene, Instancing::Never)).triangles);
    }
}

#[test]
fn the_renderer_expands_instances() {
    let scene = city();
    let never = fnt::render::gltf::from_bytes(&glb(&scene, Instancing::Never), None).expect("reads");
    let auto = fnt::render::gltf::from_bytes(&glb(&scene, Instancing::Auto), None).expect("reads");
    assert_eq!(auto.tris.len(), never.tris.len());
    let bounds = |m: &fnt::render::Model| {
        m.positions.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)))
    };
    let (a, b) = (bounds(&auto), bounds(&never));
    assert!(a.0.abs_diff_eq(b.0, 1e-3) && a.1.abs_diff_eq(b.1, 1e-3));
}

/// A broken instancing object (a missing accessor, counts that differ, a matrix accessor)
/// is refused with a message naming the extension.
#[test]
fn broken_instancing_objects_are_diagnostics() {
    let src = "@StartRule\nRow --> rect(20, 2) split(x) { { ~2: Box }* }\nBox --> extrude(2)\n";
    let c = driver::compile_str("<instancing>", src, Path::new(".")).unwrap_or_else(|_| panic!("compiles"));
    let bytes = glb(&scene_of(&c), Instancing::Auto);
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let json: serde_json::Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    let (i, _) = json["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .find(|(_, n)| n.get("extensions").is_some())
        .expect("an instanced node");
    let translation = json["nodes"][i]["extensions"]["EXT_mesh_gpu_instancing"]["attributes"]["TRANSLATION"].clone();
    let cases = [
        serde_json::json!({ "attributes": { "TRANSLATION": 9999 } }),
        serde_json::json!({ "attributes": { "TRANSLATION": translation, "SCALE": 0 } }),
        serde_json::json!({ "attributes": { "ROTATION": translation } }),
        serde_json::json!({ "attributes": {} }),
        serde_json::json!({ "attributes": "x" }),
    ];
    for ext in cases {
        let mut j = json.clone();
        j["nodes"][i]["extensions"]["EXT_mesh_gpu_instancing"] = ext.clone();
        let mut text = serde_json::to_vec(&j).unwrap();
        text.resize(text.len().next_multiple_of(4), b' ');
        let bin = &bytes[20 + json_len..];
        let mut out = Vec::new();
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&((20 + text.len() + bin.len()) as u32).to_le_bytes());
        out.extend_from_slice(&(text.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&text);
        out.extend_from_slice(bin);
        let Err(e) = fnt::render::gltf::from_bytes(&out, None) else { panic!("{ext} is read") };
        assert!(e.message.contains("EXT_mesh_gpu_instancing"), "{ext}: {}", e.message);
    }
}
