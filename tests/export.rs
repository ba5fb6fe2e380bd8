//! The glTF writer and the asset reader, end to end: small scenes built by hand are written
//! as .glb and .gltf, re-imported with the `gltf` crate and checked (hierarchy, instancing,
//! accessors, images), written twice for determinism, made to fail for atomicity, and —
//! when `npm ci --prefix tools` has been run — passed through the Khronos validator.

use fnt::diag::Diagnostic;
use fnt::export::{self, ExportOptions, TextureMode, WriteStats};
use fnt::geom::asset::{fit_to_scope, load_glb};
use fnt::geom::Mesh;
use fnt::scene::{MaterialDef, Scene, SceneNode, TextureKind};
use glam::{Affine3A, Quat, Vec2, Vec3};
use std::path::{Path, PathBuf};
use std::process::Command;

/// An axis-aligned box `[0, s]`, 24 vertices, UVs in metres with v up the faces.
fn cuboid(s: Vec3) -> Mesh {
    let mut m = Mesh::new();
    // (origin, u axis, v axis) per face of the unit cube; the normal is u × v (so the
    // triangles are counter-clockwise seen from outside).
    let faces = [
        (Vec3::new(1.0, 0.0, 1.0), Vec3::NEG_Z, Vec3::Y),
        (Vec3::ZERO, Vec3::Z, Vec3::Y),
        (Vec3::new(0.0, 1.0, 1.0), Vec3::X, Vec3::NEG_Z),
        (Vec3::ZERO, Vec3::X, Vec3::Z),
        (Vec3::new(0.0, 0.0, 1.0), Vec3::X, Vec3::Y),
        (Vec3::new(1.0, 0.0, 0.0), Vec3::NEG_X, Vec3::Y),
    ];
    for (origin, u, v) in faces {
        let n = u.cross(v);
        let base = m.positions.len() as u32;
        for (a, b) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
            let p = (origin + u * a + v * b) * s;
            m.positions.push(p);
            m.normals.push(n);
            m.uvs.push(Vec2::new(a * (u * s).length(), b * (v * s).length()));
        }
        m.indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    m
}

/// A node made by hand: its transform and mesh, name, source and children.
struct Hand {
    node: SceneNode,
    name: String,
    source: Option<String>,
    children: Vec<u32>,
}

fn node(name: &str, t: Vec3, mesh: Option<(u32, u32)>, children: Vec<u32>) -> Hand {
    Hand {
        node: SceneNode { translation: t, rotation: Quat::IDENTITY, scale: Vec3::ONE, mesh, ..Default::default() },
        name: name.to_string(),
        source: Some(format!("test.fnt:{}", name.len())),
        children,
    }
}

/// The scene of these nodes (numbered in order), roots, meshes and materials.
fn scene_of(nodes: Vec<Hand>, roots: Vec<u32>, meshes: Vec<Mesh>, materials: Vec<MaterialDef>) -> Scene {
    let mut scene = Scene { roots, meshes, materials, ..Default::default() };
    for h in nodes {
        scene.push_node(&h.name, h.source.as_deref(), &h.children, h.node);
    }
    scene
}

fn material(name: &str, texture: Option<(TextureKind, u32)>) -> MaterialDef {
    MaterialDef {
        name: name.to_string(),
        base_color: [1.0, 1.0, 1.0, 1.0],
        metallic: if matches!(texture, Some((TextureKind::Lead | TextureKind::Bronze, _))) { 1.0 } else { 0.0 },
        roughness: 0.7,
        texture,
        emissive: [0.0; 3],
        image: None,
    }
}

/// Two cube meshes shared between nodes, nesting, one empty mesh, a material per texture
/// kind (two with the same texture) and an untextured one.
fn sample() -> Scene {
    let mut materials: Vec<MaterialDef> =
        TextureKind::ALL[..5].iter().map(|&k| material(&format!("{}1", k.name()), Some((k, 1)))).collect();
    materials.push(MaterialDef { base_color: [0.8, 0.2, 0.2, 1.0], ..material("color_cc3333", None) });
    materials.push(material("stone1_again", Some((TextureKind::Stone, 1))));
    materials.push(material("unused", Some((TextureKind::Marble, 7))));
    let colour = 5;
    let mut nodes = vec![
        node("city", Vec3::ZERO, None, vec![1, 3, 4, 5, 6, 7, 8, 9]), // 0
        node("a", Vec3::new(0.0, 0.0, 0.0), Some((0, 0)), vec![2]),   // 1
        node("a.door", Vec3::new(0.25, 0.0, 1.0), Some((1, colour)), vec![]), // 2
        node("b", Vec3::new(2.0, 0.0, 0.0), Some((0, 0)), vec![]),    // 3: shares a's mesh
        node("c", Vec3::new(4.0, 0.0, 0.0), Some((0, 1)), vec![]),    // 4: same mesh, other material
        node("d", Vec3::new(6.0, 0.0, 0.0), Some((0, 2)), vec![]),
        node("e", Vec3::new(8.0, 0.0, 0.0), Some((0, 3)), vec![]),
        node("f", Vec3::new(10.0, 0.0, 0.0), Some((0, 4)), vec![]),
        node("g", Vec3::new(12.0, 0.0, 0.0), Some((0, 6)), vec![]), // same texture as a
        node("empty", Vec3::new(0.0, 5.0, 0.0), Some((2, 0)), vec![]), // 9: empty mesh
    ];
    nodes[4].node.rotation = Quat::from_rotation_y(0.5);
    nodes[5].node.scale = Vec3::new(1.0, 2.0, 1.0);
    nodes[6].node.rotation = Quat::from_rotation_z(0.3) * 2.0; // not unit: the writer normalises
    nodes[7].source = None;
    let meshes = vec![cuboid(Vec3::ONE), cuboid(Vec3::new(0.5, 0.8, 0.05)), Mesh::new()];
    scene_of(nodes, vec![0], meshes, materials)
}

/// A fresh, empty directory for one test.
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fnt-export-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A side file's name without its content tag (`k.gltf.<16 hex digits>.bin` → `k.gltf.bin`).
fn untagged(name: &str) -> String {
    let parts: Vec<&str> = name.split('.').collect();
    match parts.as_slice() {
        [stem @ .., tag, ext] if tag.len() == 16 && tag.bytes().all(|b| b.is_ascii_hexdigit()) && !stem.is_empty() => {
            format!("{}.{ext}", stem.join("."))
        }
        _ => name.to_string(),
    }
}

/// The file in `dir` whose untagged name is `name`.
fn tagged(dir: &Path, name: &str) -> PathBuf {
    let found: Vec<String> = list(dir).into_iter().filter(|n| untagged(n) == name && n != name).collect();
    assert_eq!(found.len(), 1, "one tagged file for {name} in {found:?}");
    dir.join(&found[0])
}

fn list(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    names
}

/// A re-imported file: the document and its buffers' bytes.
struct Loaded {
    gltf: gltf::Gltf,
    buffers: Vec<Vec<u8>>,
    dir: PathBuf,
}

fn load(path: &Path) -> Loaded {
    let gltf = gltf::Gltf::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let dir = path.parent().unwrap().to_path_buf();
    let buffers = gltf
        .buffers()
        .map(|b| match b.source() {
            gltf::buffer::Source::Bin => gltf.blob.clone().expect("BIN chunk"),
            gltf::buffer::Source::Uri(uri) => std::fs::read(dir.join(uri)).unwrap(),
        })
        .collect();
    Loaded { gltf, buffers, dir }
}

/// Checks everything that does not depend on the particular scene.
fn check_document(l: &Loaded) {
    let doc = &l.gltf;
    assert_eq!(doc.as_json().asset.version, "2.0");
    assert!(doc.as_json().asset.generator.as_deref().unwrap().starts_with("fnt "));
    for view in doc.views() {
        assert_eq!(view.offset() % 4, 0, "view {} is not 4-byte aligned", view.index());
        assert!(view.offset() + view.length() <= l.buffers[view.buffer().index()].len());
    }
    for mesh in doc.meshes() {
        assert_eq!(mesh.primitives().len(), 1);
        for p in mesh.primitives() {
            let r = p.reader(|b| Some(&l.buffers[b.index()]));
            let positions: Vec<Vec3> = r.read_positions().unwrap().map(Vec3::from).collect();
            assert!(positions.iter().all(|p| p.is_finite()));
            let acc = p.get(&gltf::Semantic::Positions).unwrap();
            let min = acc.min().unwrap();
            let max = acc.max().unwrap();
            let lo = positions.iter().fold(Vec3::INFINITY, |a, p| a.min(*p));
            let hi = positions.iter().fold(Vec3::NEG_INFINITY, |a, p| a.max(*p));
            let as_vec = |v: &serde_json::Value| {
                let a: Vec<f32> = v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect();
                Vec3::new(a[0], a[1], a[2])
            };
            assert_eq!(as_vec(&min), lo, "POSITION min of mesh {}", mesh.index());
            assert_eq!(as_vec(&max), hi, "POSITION max of mesh {}", mesh.index());
            for n in r.read_normals().unwrap() {
                assert!((Vec3::from(n).length() - 1.0).abs() < 1e-5, "non-unit normal {n:?}");
            }
            let indices: Vec<u32> = r.read_indices().unwrap().into_u32().collect();
            assert_eq!(indices.len() % 3, 0);
            assert!(indices.iter().all(|&i| (i as usize) < positions.len()));
            let index_type = p.indices().unwrap().data_type();
            let expected =
                if positions.len() < 65536 { gltf::accessor::DataType::U16 } else { gltf::accessor::DataType::U32 };
            assert_eq!(index_type, expected);
            let textured = p.material().pbr_metallic_roughness().base_color_texture().is_some();
            assert_eq!(r.read_tex_coords(0).is_some(), textured, "TEXCOORD_0 exactly when textured");
        }
    }
    for image in doc.images() {
        let bytes = match image.source() {
            gltf::image::Source::View { view, mime_type } => {
                assert_eq!(mime_type, "image/png");
                let b = &l.buffers[view.buffer().index()];
                b[view.offset()..view.offset() + view.length()].to_vec()
            }
            gltf::image::Source::Uri { uri, .. } => std::fs::read(l.dir.join(uri)).unwrap(),
        };
        let img = image::load_from_memory(&bytes).expect("every image decodes");
        assert_eq!(img.width(), img.height());
    }
    for t in doc.textures() {
        let s = t.sampler();
        assert_eq!(s.wrap_s(), gltf::texture::WrappingMode::Repeat);
        assert_eq!(s.wrap_t(), gltf::texture::WrappingMode::Repeat);
        assert_eq!(s.min_filter(), Some(gltf::texture::MinFilter::LinearMipmapLinear));
        assert_eq!(s.mag_filter(), Some(gltf::texture::MagFilter::Linear));
    }
}

/// Checks the sample scene written in the instanced (default) mode.
fn check_sample(l: &Loaded, scene: &Scene, stats: &WriteStats, textures: bool) {
    check_document(l);
    let doc = &l.gltf;
    let nodes: Vec<gltf::Node> = doc.nodes().collect();
    assert_eq!(nodes.len(), scene.nodes.len());
    assert_eq!(stats.nodes, scene.nodes.len());
    for (n, s) in nodes.iter().zip(&scene.nodes) {
        assert_eq!(n.name(), Some(scene.name(s)));
        let children: Vec<u32> = n.children().map(|c| c.index() as u32).collect();
        assert_eq!(children, scene.children(s));
        let (t, r, sc) = n.transform().decomposed();
        assert_eq!(Vec3::from(t), s.translation);
        assert!(Quat::from_array(r).abs_diff_eq(s.rotation.normalize(), 1e-6));
        assert_eq!(Vec3::from(sc), s.scale);
        let extras = n.extras().as_ref().map(|e| e.get().to_string());
        let expected = scene.source(s).map(|src| format!("{{\"source\":\"{src}\"}}"));
        assert_eq!(extras, expected);
    }
    let default_scene = doc.default_scene().unwrap();
    assert_eq!(default_scene.nodes().map(|n| n.index()).collect::<Vec<_>>(), vec![0]);
    // Instancing: a and b draw the same (mesh, material) pair, c the same mesh otherwise.
    let mesh_of = |i: usize| nodes[i].mesh().map(|m| m.index());
    assert_eq!(mesh_of(1), mesh_of(3));
    assert_ne!(mesh_of(1), mesh_of(4));
    assert_eq!(mesh_of(0), None);
    assert_eq!(mesh_of(9), None, "the empty mesh is skipped, its node kept");
    // Pairs: (0,0) (0,1) (0,2) (0,3) (0,4) (0,6) (1,5).
    assert_eq!(doc.meshes().len(), 7);
    assert_eq!(stats.meshes, 7);
    assert_eq!(stats.unique_triangles, 7 * 12);
    assert_eq!(stats.triangles, 8 * 12);
    // Same scene mesh, other material: the accessors are shared.
    let pos = |i: usize| nodes[i].mesh().unwrap().primitives().next().unwrap().get(&gltf::Semantic::Positions);
    assert_eq!(pos(1).unwrap().index(), pos(4).unwrap().index());
    // Materials: only those in use, textures deduplicated by (kind, variant).
    let names: Vec<&str> = doc.materials().map(|m| m.name().unwrap()).collect();
    assert_eq!(names, ["stone1", "marble1", "wood1", "lead1", "bronze1", "color_cc3333", "stone1_again"]);
    let images = if textures { 5 } else { 0 };
    assert_eq!(doc.images().len(), images);
    assert_eq!(doc.textures().len(), images);
    let colour = doc.materials().nth(5).unwrap();
    assert_eq!(colour.pbr_metallic_roughness().base_color_factor(), [0.8, 0.2, 0.2, 1.0]);
    assert!(colour.pbr_metallic_roughness().base_color_texture().is_none());
    let lead = doc.materials().nth(3).unwrap();
    assert_eq!(lead.pbr_metallic_roughness().metallic_factor(), 1.0);
    assert_eq!(lead.pbr_metallic_roughness().roughness_factor(), 0.7);
    let stone = |i: usize| doc.materials().nth(i).unwrap().pbr_metallic_roughness().base_color_texture();
    if textures {
        assert_eq!(stone(0).unwrap().texture().index(), stone(6).unwrap().texture().index());
    } else {
        // The tint stands in for the texture: not white, not black.
        let f = doc.materials().next().unwrap().pbr_metallic_roughness().base_color_factor();
        assert!(f[..3].iter().all(|&c| c > 0.01 && c < 0.99), "{f:?}");
        assert!(stone(0).is_none());
    }
    // UVs: v flipped, u kept.
    let p = nodes[1].mesh().unwrap().primitives().next().unwrap();
    if textures {
        let r = p.reader(|b| Some(&l.buffers[b.index()]));
        let uvs: Vec<[f32; 2]> = r.read_tex_coords(0).unwrap().into_f32().collect();
        let original = &scene.meshes[0].uvs;
        assert_eq!(uvs.len(), original.len());
        for (a, b) in uvs.iter().zip(original) {
            assert_eq!(a[0], b.x);
            assert_eq!(a[1], -b.y);
        }
    }
}

/// Runs the Khronos validator on `files` when it is installed; returns its output.
fn khronos(files: &[PathBuf]) -> Option<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    if !root.join("tools/node_modules/gltf-validator").exists() {
        println!("note: Khronos validator not installed (run `npm ci --prefix tools`); skipped");
        return None;
    }
    let out = Command::new("node").arg(root.join("tools/validate.mjs")).args(files).output().expect("node runs");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    println!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "the validator found errors or warnings:\n{stdout}");
    Some(stdout)
}

/// The issue codes (infos, hints) the validator printed.
fn issue_codes(output: &str) -> Vec<String> {
    output
        .lines()
        .filter(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().nth(1))
        .map(String::from)
        .collect()
}

#[test]
fn glb_reimports_with_instancing_and_embedded_pngs() {
    let dir = temp_dir("glb");
    let scene = sample();
    let path = dir.join("sample.glb");
    let stats = export::write(&scene, &path, &ExportOptions::default()).unwrap();
    assert_eq!(list(&dir), ["sample.glb"]);
    assert_eq!(stats.bytes as u64, std::fs::metadata(&path).unwrap().len());
    let l = load(&path);
    check_sample(&l, &scene, &stats, true);
    assert!(l.gltf.images().all(|i| matches!(i.source(), gltf::image::Source::View { .. })));
    // The bytes in memory are the file.
    assert_eq!(export::to_glb_bytes(&scene, &ExportOptions::default()).unwrap(), std::fs::read(&path).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn gltf_writes_bin_and_pngs_beside_it() {
    let dir = temp_dir("gltf");
    let scene = sample();
    // Embedded: images inside the .bin.
    let path = dir.join("embedded.gltf");
    let stats = export::write(&scene, &path, &ExportOptions::default()).unwrap();
    // Side files carry a content tag, so an old `.gltf` never meets a new `.bin`.
    assert_eq!(list(&dir).iter().map(|n| untagged(n)).collect::<Vec<_>>(), ["embedded.gltf", "embedded.gltf.bin"]);
    tagged(&dir, "embedded.gltf.bin");
    let l = load(&path);
    check_sample(&l, &scene, &stats, true);
    // External: one PNG per texture.
    let ext = ExportOptions::default().with_textures(TextureMode::External);
    let path = dir.join("my model.gltf");
    let stats = export::write(&scene, &path, &ext).unwrap();
    let total: u64 = list(&dir)
        .iter()
        .filter(|n| n.starts_with("my model"))
        .map(|n| std::fs::metadata(dir.join(n)).unwrap().len())
        .sum();
    assert_eq!(stats.bytes as u64, total);
    let json = std::fs::read_to_string(&path).unwrap();
    assert!(json.contains("\"uri\": \"my%20model."), "URIs are percent-encoded");
    let gltf = gltf::Gltf::open(&path).unwrap();
    let uris: Vec<String> = gltf
        .images()
        .map(|i| match i.source() {
            gltf::image::Source::Uri { uri, .. } => uri.to_string(),
            _ => panic!("external images have URIs"),
        })
        .collect();
    assert_eq!(
        uris.iter().map(|u| untagged(u)).collect::<Vec<_>>(),
        [
            "my%20model.gltf.stone1.png",
            "my%20model.gltf.marble1.png",
            "my%20model.gltf.wood1.png",
            "my%20model.gltf.lead1.png",
            "my%20model.gltf.bronze1.png"
        ]
    );
    for name in ["stone1", "marble1", "wood1", "lead1", "bronze1"] {
        let png = std::fs::read(tagged(&dir, &format!("my model.gltf.{name}.png"))).unwrap();
        image::load_from_memory(&png).unwrap();
    }
    // A .glb with external textures.
    let path = dir.join("ext.glb");
    export::write(&scene, &path, &ext).unwrap();
    assert!(tagged(&dir, "ext.glb.wood1.png").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn no_textures_gives_tinted_factors() {
    let dir = temp_dir("none");
    let scene = sample();
    let path = dir.join("plain.glb");
    let opts = ExportOptions::default().with_textures(TextureMode::None);
    let stats = export::write(&scene, &path, &opts).unwrap();
    check_sample(&load(&path), &scene, &stats, false);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn output_is_deterministic() {
    let dir = temp_dir("det");
    let scene = sample();
    for opts in [
        ExportOptions::default(),
        ExportOptions::default().with_merge(true),
        ExportOptions::default().with_textures(TextureMode::External),
    ] {
        let a = export::to_glb_bytes(&scene, &opts).unwrap();
        let b = export::to_glb_bytes(&scene, &opts).unwrap();
        assert!(a == b, "to_glb_bytes differs between runs");
        let one = dir.join("one.gltf");
        let two = dir.join("two.gltf");
        export::write(&scene, &one, &opts).unwrap();
        export::write(&scene, &two, &opts).unwrap();
        let text = |p: &Path| std::fs::read_to_string(p).unwrap().replace("two", "one");
        assert_eq!(text(&one), text(&two));
        assert_eq!(
            std::fs::read(tagged(&dir, "one.gltf.bin")).unwrap(),
            std::fs::read(tagged(&dir, "two.gltf.bin")).unwrap()
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// World-space bounding box of what the scene draws.
fn world_bounds(scene: &Scene) -> (Vec3, Vec3) {
    let mut lo = Vec3::INFINITY;
    let mut hi = Vec3::NEG_INFINITY;
    let mut stack: Vec<(u32, Affine3A)> = scene.roots.iter().map(|&r| (r, Affine3A::IDENTITY)).collect();
    while let Some((i, parent)) = stack.pop() {
        let n = &scene.nodes[i as usize];
        let w = parent * Affine3A::from_scale_rotation_translation(n.scale, n.rotation.normalize(), n.translation);
        if let Some((m, _)) = n.mesh {
            for p in &scene.meshes[m as usize].positions {
                let q = w.transform_point3(*p);
                lo = lo.min(q);
                hi = hi.max(q);
            }
        }
        stack.extend(scene.children(n).iter().map(|&c| (c, w)));
    }
    (lo, hi)
}

#[test]
fn merge_bakes_transforms_into_one_mesh_per_material() {
    let dir = temp_dir("merge");
    let mut scene = sample();
    scene.nodes[8].scale = Vec3::new(-1.0, 1.0, 0.5); // a mirror: the winding must flip
    let path = dir.join("merged.glb");
    let stats = export::write(&scene, &path, &ExportOptions::default().with_merge(true)).unwrap();
    let l = load(&path);
    check_document(&l);
    let doc = &l.gltf;
    // One root with one child per material in use.
    assert_eq!(doc.default_scene().unwrap().nodes().count(), 1);
    let root = doc.default_scene().unwrap().nodes().next().unwrap();
    assert_eq!(root.name(), Some("city"));
    assert_eq!(root.children().count(), 7);
    assert_eq!(doc.meshes().len(), 7);
    assert_eq!(stats.triangles, 8 * 12);
    assert_eq!(stats.unique_triangles, 8 * 12);
    assert_eq!(stats.nodes, 8);
    // The merged geometry covers the same space as the instanced one.
    let mut lo = Vec3::INFINITY;
    let mut hi = Vec3::NEG_INFINITY;
    for mesh in doc.meshes() {
        let acc = mesh.primitives().next().unwrap().get(&gltf::Semantic::Positions).unwrap();
        let v = |x: serde_json::Value| {
            let a: Vec<f32> = x.as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect();
            Vec3::new(a[0], a[1], a[2])
        };
        lo = lo.min(v(acc.min().unwrap()));
        hi = hi.max(v(acc.max().unwrap()));
    }
    let (elo, ehi) = world_bounds(&scene);
    assert!(lo.abs_diff_eq(elo, 1e-5) && hi.abs_diff_eq(ehi, 1e-5), "{lo} {hi} vs {elo} {ehi}");
    // And the reader sees the same triangles as from the instanced file.
    let instanced = dir.join("instanced.glb");
    export::write(&scene, &instanced, &ExportOptions::default()).unwrap();
    let a = load_glb(&path).unwrap();
    let b = load_glb(&instanced).unwrap();
    assert_eq!(a.triangle_count(), b.triangle_count());
    assert_outward(&a);
    assert_outward(&b);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every triangle's winding agrees with its vertex normals (counter-clockwise from outside).
fn assert_outward(mesh: &Mesh) {
    for t in mesh.indices.chunks_exact(3) {
        let [a, b, c] = [t[0], t[1], t[2]].map(|i| mesh.positions[i as usize]);
        let face = (b - a).cross(c - a);
        for &i in t {
            assert!(face.dot(mesh.normals[i as usize]) > 0.0, "triangle {t:?} faces inwards");
        }
    }
}

#[test]
fn large_meshes_use_u32_indices() {
    // A strip of quads with 70 000 vertices.
    let mut m = Mesh::new();
    for i in 0..35_000u32 {
        for y in [0.0, 1.0] {
            m.positions.push(Vec3::new(i as f32 * 0.01, y, 0.0));
            m.normals.push(Vec3::Z);
            m.uvs.push(Vec2::new(i as f32 * 0.01, y));
        }
        if i > 0 {
            let (a, b, c, d) = (2 * i - 2, 2 * i - 1, 2 * i, 2 * i + 1);
            m.indices.extend([a, c, d, a, d, b]);
        }
    }
    // A mesh with exactly 65 535 vertices still fits u16 without the restart value.
    let mut small = m.clone();
    small.positions.truncate(65_535);
    small.normals.truncate(65_535);
    small.uvs.truncate(65_535);
    small.indices = small.indices.chunks(3).filter(|t| t.iter().all(|&i| i < 65_535)).flatten().copied().collect();
    let scene = scene_of(
        vec![node("big", Vec3::ZERO, Some((0, 0)), vec![]), node("small", Vec3::Y * 2.0, Some((1, 0)), vec![])],
        vec![0, 1],
        vec![m, small],
        vec![material("wood3", Some((TextureKind::Wood, 3)))],
    );
    let dir = temp_dir("u32");
    let path = dir.join("big.glb");
    export::write(&scene, &path, &ExportOptions::default().with_texture_size(64)).unwrap();
    let l = load(&path);
    check_document(&l); // asserts the index type per vertex count
    let types: Vec<gltf::accessor::DataType> =
        l.gltf.meshes().map(|m| m.primitives().next().unwrap().indices().unwrap().data_type()).collect();
    assert_eq!(types, [gltf::accessor::DataType::U32, gltf::accessor::DataType::U16]);
    if let Some(out) = khronos(&[path]) {
        assert!(issue_codes(&out).is_empty(), "{out}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

fn assert_export_error(result: Result<WriteStats, Diagnostic>, code: &str, needle: &str) -> Diagnostic {
    let d = result.expect_err("the write should fail");
    assert_eq!(d.code.name(), code, "{d:?}");
    assert!(d.message.contains(needle), "`{}` should mention `{needle}`", d.message);
    d
}

#[test]
fn failed_writes_leave_nothing_behind() {
    let dir = temp_dir("atomic");
    let scene = sample();
    // A directory that does not exist.
    let missing = dir.join("no/such/dir/out.glb");
    assert_export_error(export::write(&scene, &missing, &ExportOptions::default()), "fnt::io", "cannot write");
    assert!(!dir.join("no").exists());
    // An unknown extension.
    assert_export_error(
        export::write(&scene, &dir.join("out.obj"), &ExportOptions::default()),
        "fnt::output",
        ".glb or .gltf",
    );

    // An existing file survives a scene that cannot be written.
    let path = dir.join("keep.gltf");
    export::write(&scene, &path, &ExportOptions::default().with_textures(TextureMode::External)).unwrap();
    let before: Vec<(String, Vec<u8>)> =
        list(&dir).into_iter().map(|n| (n.clone(), std::fs::read(dir.join(&n)).unwrap())).collect();
    let mut bad = sample();
    bad.nodes[3].mesh = Some((17, 0));
    let ext = ExportOptions::default().with_textures(TextureMode::External);
    assert_export_error(export::write(&bad, &path, &ext), "fnt::export", "mesh 17");
    let mut bad = sample();
    bad.nodes[3].mesh = Some((0, 99));
    assert_export_error(export::write(&bad, &path, &ext), "fnt::export", "material 99");
    let mut bad = sample();
    bad.set_children(3, &[2]); // a.door now has two parents
    assert_export_error(export::write(&bad, &path, &ext), "fnt::export", "more than one parent");
    let mut bad = sample();
    bad.set_children(2, &[0]); // a cycle
    assert_export_error(export::write(&bad, &path, &ext), "fnt::export", "cycle");
    let mut bad = sample();
    let children = [bad.children(&bad.nodes[0]), &[40]].concat();
    bad.set_children(0, &children);
    assert_export_error(export::write(&bad, &path, &ext), "fnt::export", "child 40");
    let mut bad = sample();
    bad.nodes[0].children.len += 100; // a range past the end of the child list
    assert_export_error(export::write(&bad, &path, &ext), "fnt::export", "child list of");
    let mut bad = sample();
    bad.nodes[2].source = Some(77);
    assert_export_error(export::write(&bad, &path, &ext), "fnt::export", "source 77");
    let mut bad = sample();
    bad.meshes[0].indices[5] = 24;
    assert_export_error(export::write(&bad, &path, &ext), "fnt::export", "index 24");
    let mut bad = sample();
    bad.meshes[1].positions[3].x = f32::NAN;
    assert_export_error(export::write(&bad, &path, &ext), "fnt::export", "non-finite position");
    let mut bad = sample();
    bad.meshes[1].uvs.pop();
    assert_export_error(export::write(&bad, &path, &ext), "fnt::export", "UVs");
    let mut bad = sample();
    bad.nodes[4].translation.y = f32::INFINITY;
    assert_export_error(export::write(&bad, &path, &ext), "fnt::export", "non-finite transform");
    let opts = ExportOptions::default().with_texture_size(0);
    assert_export_error(export::write(&scene, &path, &opts), "fnt::output", "texture size");
    let after: Vec<(String, Vec<u8>)> =
        list(&dir).into_iter().map(|n| (n.clone(), std::fs::read(dir.join(&n)).unwrap())).collect();
    assert!(before == after, "files changed or temporary files left: {:?}", list(&dir));

    // A file system failure part-way: the .bin's name is taken by a directory, so its
    // temporary file is written but the rename fails; the old .gltf must stay and no
    // temporary file may remain.
    // The same scene gets the same content-derived .bin name.
    let bin = list(&dir).into_iter().find(|n| n.ends_with(".bin")).unwrap();
    std::fs::remove_file(dir.join(&bin)).unwrap();
    std::fs::create_dir(dir.join(&bin)).unwrap();
    let old = std::fs::read(&path).unwrap();
    assert_export_error(export::write(&scene, &path, &ext), "fnt::io", &bin);
    assert_eq!(std::fs::read(&path).unwrap(), old);
    assert!(list(&dir).iter().all(|n| !n.ends_with(".tmp")), "{:?}", list(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn khronos_validator_passes_every_variant() {
    let dir = temp_dir("khronos");
    let scene = sample();
    let mut files = Vec::new();
    let variants = [
        ("embedded.glb", ExportOptions::default()),
        ("external.glb", ExportOptions::default().with_textures(TextureMode::External)),
        ("embedded.gltf", ExportOptions::default()),
        ("external.gltf", ExportOptions::default().with_textures(TextureMode::External)),
        ("plain.glb", ExportOptions::default().with_textures(TextureMode::None)),
        ("merged.glb", ExportOptions::default().with_merge(true)),
    ];
    for (name, opts) in &variants {
        let path = dir.join(name);
        export::write(&scene, &path, opts).unwrap();
        files.push(path);
    }
    // An empty scene, and a scene whose only node draws nothing.
    let path = dir.join("empty.glb");
    export::write(&Scene::default(), &path, &ExportOptions::default()).unwrap();
    files.push(path);
    if let Some(out) = khronos(&files) {
        assert_eq!(out.lines().filter(|l| l.starts_with("OK  ")).count(), files.len(), "{out}");
        // The only remarks: the node whose mesh is empty, and URIs in a .glb on request.
        for code in issue_codes(&out) {
            assert!(code == "NODE_EMPTY" || code == "URI_GLB", "unexpected validator remark {code}:\n{out}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn load_glb_flattens_nodes_and_round_trips_uvs() {
    let dir = temp_dir("load");
    // One cube, rotated and moved: the loaded mesh is in world space.
    let mut n = node("cube", Vec3::new(1.0, 2.0, 3.0), Some((0, 0)), vec![]);
    n.node.rotation = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
    let scene = scene_of(
        vec![n],
        vec![0],
        vec![cuboid(Vec3::new(2.0, 1.0, 1.0))],
        vec![material("stone2", Some((TextureKind::Stone, 2)))],
    );
    for name in ["one.glb", "one.gltf", "with space.gltf"] {
        let path = dir.join(name);
        export::write(&scene, &path, &ExportOptions::default().with_texture_size(32)).unwrap();
        let mesh = load_glb(&path).unwrap();
        assert_eq!(mesh.triangle_count(), 12);
        assert_eq!(mesh.uvs, scene.meshes[0].uvs, "v is flipped back");
        let (lo, hi) = world_bounds(&scene);
        let mlo = mesh.positions.iter().fold(Vec3::INFINITY, |a, p| a.min(*p));
        let mhi = mesh.positions.iter().fold(Vec3::NEG_INFINITY, |a, p| a.max(*p));
        assert!(mlo.abs_diff_eq(lo, 1e-5) && mhi.abs_diff_eq(hi, 1e-5));
        for (n, orig) in mesh.normals.iter().zip(&scene.meshes[0].normals) {
            let expected = scene.nodes[0].rotation * *orig;
            assert!(n.abs_diff_eq(expected, 1e-5));
        }
        let fit = fit_to_scope(&mesh, Vec3::new(4.0, 5.0, 6.0));
        let flo = fit.positions.iter().fold(Vec3::INFINITY, |a, p| a.min(*p));
        let fhi = fit.positions.iter().fold(Vec3::NEG_INFINITY, |a, p| a.max(*p));
        assert!(flo.abs_diff_eq(Vec3::ZERO, 1e-5) && fhi.abs_diff_eq(Vec3::new(4.0, 5.0, 6.0), 1e-5), "{flo} {fhi}");
        assert!(fit.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-5));
    }
    // The sample: every instance, in world space.
    let scene = sample();
    let path = dir.join("sample.glb");
    export::write(&scene, &path, &ExportOptions::default().with_textures(TextureMode::None)).unwrap();
    let mesh = load_glb(&path).unwrap();
    assert_eq!(mesh.triangle_count(), 8 * 12);
    assert_outward(&mesh);
    assert_eq!(mesh.normals.len(), mesh.positions.len());
    // A missing file and a broken one are errors, not panics.
    assert!(load_glb(&dir.join("nope.glb")).unwrap_err().contains("nope.glb"));
    let mut bytes = std::fs::read(&path).unwrap();
    bytes.truncate(bytes.len() / 2);
    std::fs::write(dir.join("broken.glb"), &bytes).unwrap();
    assert!(load_glb(&dir.join("broken.glb")).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn fit_to_scope_keeps_a_flat_asset_flat() {
    let mut quad = cuboid(Vec3::ONE);
    for p in &mut quad.positions {
        p.z = 0.5; // squash to a plane
    }
    let fit = fit_to_scope(&quad, Vec3::new(3.0, 3.0, 3.0));
    assert!(fit.positions.iter().all(|p| p.z == 0.0));
    assert!(fit.positions.iter().any(|p| p.x == 3.0 && p.y == 3.0));
    assert_eq!(fit_to_scope(&Mesh::new(), Vec3::ONE), Mesh::new());
}

/// The city-scale timing (not a check; run it by hand):
/// `cargo test --release --test integration export::city_scale -- --ignored --nocapture`.
/// 140 000 nodes (2 800 blocks of 50) sharing 50 meshes and 10 materials.
#[test]
#[ignore = "timing, run by hand"]
fn city_scale_timing() {
    let meshes: Vec<Mesh> = (0..50).map(|i| cuboid(Vec3::new(1.0 + i as f32 * 0.1, 3.0, 0.5))).collect();
    let materials: Vec<MaterialDef> = (0..10)
        .map(|i| {
            let kind = TextureKind::ALL[i % 5];
            material(&format!("{}{}", kind.name(), i / 5 + 1), Some((kind, i as u32 / 5 + 1)))
        })
        .collect();
    let mut nodes = vec![node("city", Vec3::ZERO, None, Vec::new())];
    for b in 0..2_800u32 {
        let block = nodes.len() as u32;
        nodes[0].children.push(block);
        let mut n =
            node(&format!("block{b}"), Vec3::new((b % 53) as f32 * 30.0, 0.0, (b / 53) as f32 * 30.0), None, vec![]);
        n.node.rotation = Quat::from_rotation_y(b as f32 * 0.1);
        nodes.push(n);
        for k in 0..49u32 {
            let id = nodes.len() as u32;
            nodes[block as usize].children.push(id);
            let mut n =
                node(&format!("window.{k}"), Vec3::new(k as f32 % 7.0, (k / 7) as f32 * 3.0, 0.0), None, vec![]);
            let serial = b * 49 + k;
            n.node.mesh = Some((serial % 50, serial % 10));
            n.source = Some(format!("city.fnt:{}", 10 + k));
            nodes.push(n);
        }
    }
    let scene = scene_of(nodes, vec![0], meshes, materials);
    println!("{} nodes", scene.nodes.len());
    let dir = temp_dir("city");
    let path = dir.join("city.glb");
    for (label, opts) in [
        ("instanced, no textures", ExportOptions::default().with_textures(TextureMode::None)),
        ("instanced, 10 textures", ExportOptions::default()),
        ("merged, no textures", ExportOptions::default().with_textures(TextureMode::None).with_merge(true)),
    ] {
        let mut times = Vec::new();
        let mut stats = WriteStats::default();
        for _ in 0..5 {
            let t = std::time::Instant::now();
            stats = export::write(&scene, &path, &opts).unwrap();
            times.push(t.elapsed().as_secs_f64() * 1000.0);
        }
        times.sort_by(f64::total_cmp);
        println!("{label}: median {:.0} ms (min {:.0}, max {:.0}); {stats:?}", times[2], times[0], times[4]);
    }
    for merge in [false, true] {
        let opts = ExportOptions::default().with_textures(TextureMode::None).with_merge(merge);
        let t = std::time::Instant::now();
        let bytes = export::to_glb_bytes(&scene, &opts).unwrap();
        let ms = t.elapsed().as_secs_f64() * 1000.0;
        println!("to_glb_bytes (in memory), no textures, merge {merge}: {ms:.0} ms, {} bytes", bytes.len());
    }
    if std::env::var_os("FNT_KEEP_CITY").is_some() {
        export::write(&scene, &path, &ExportOptions::default()).unwrap();
        println!("kept {}", path.display());
    } else {
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// Writes a few textured boxes for looking at (not a check):
/// `FNT_SAMPLE=/tmp/cubes.glb cargo test --test integration export::sample_for_viewing -- --ignored`,
/// then e.g. `xvfb-run -a f3d --output=/tmp/cubes.png --resolution=640,480 /tmp/cubes.glb`.
/// Each box is 1 m deep and 1–3 m tall, so a 1 m tile repeats up the tall ones.
#[test]
#[ignore = "writes a file for viewing"]
fn sample_for_viewing() {
    let path =
        std::env::var_os("FNT_SAMPLE").map(PathBuf::from).unwrap_or_else(|| std::env::temp_dir().join("fnt-cubes.glb"));
    let mut scene = Scene::default();
    for (i, kind) in TextureKind::ALL.into_iter().enumerate() {
        let height = 1.0 + (i % 3) as f32;
        scene.meshes.push(cuboid(Vec3::new(1.0, height, 1.0)));
        scene.materials.push(material(&format!("{}1", kind.name()), Some((kind, 1))));
        let id = scene.nodes.len() as u32;
        let h = node(kind.name(), Vec3::new(i as f32 * 1.5, 0.0, 0.0), Some((id, id)), vec![]);
        scene.push_node(&h.name, h.source.as_deref(), &h.children, h.node);
        scene.roots.push(id);
    }
    let stats = export::write(&scene, &path, &ExportOptions::default()).unwrap();
    println!("wrote {} ({stats:?})", path.display());
}

/// A build killed after its new main file was renamed and before it removed the old
/// model's side files leaves files no model lists: the next build of that output removes
/// every file named as one of its side files that the new model does not use, and
/// nothing else (tests/kill.rs meets this by chance; here it is made on purpose).
#[test]
fn a_rebuild_removes_side_files_left_by_a_killed_build() {
    let dir = temp_dir("orphans");
    let scene = sample();
    let ext = ExportOptions::default().with_textures(TextureMode::External);
    let path = dir.join("t.gltf");
    export::write(&scene, &path, &ext).unwrap();
    let first = list(&dir);
    // What a killed build of another model to the same output would leave behind, and
    // files that only look alike.
    let orphans = ["t.gltf.marble9.0123456789abcdef.png", "t.gltf.fedcba9876543210.bin"];
    let keep = ["t.gltf.notes.txt", "t.gltf.marble9.png", "u.gltf.marble9.0123456789abcdef.png", "t.gltf.x.0123.png"];
    for n in orphans.iter().chain(&keep) {
        std::fs::write(dir.join(n), b"x").unwrap();
    }
    export::write(&scene, &path, &ext).unwrap();
    let mut expected: Vec<String> = first.into_iter().chain(keep.iter().map(|s| s.to_string())).collect();
    expected.sort();
    assert_eq!(list(&dir), expected);
    let _ = load(&path); // the model still loads: its own side files are all there
    std::fs::remove_dir_all(&dir).unwrap();
}
