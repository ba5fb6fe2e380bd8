//! The shipped models: every ruleset, example and preset builds to a .glb that
//! re-imports with the `gltf` crate and holds the invariants a viewer relies on; the
//! same input gives the same bytes; every combination of the şadırvan's enumerated
//! structural parameters builds and passes geometric sanity checks.

use fnt::driver::{self, Compiled};
use fnt::eval::{DeriveOptions, Overrides, ShapeTree};
use fnt::export::{ExportOptions, TextureMode};
use fnt::testing::bbox;
use glam::Vec3;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn compile(rel: &str) -> Compiled {
    match driver::compile_file(&root().join(rel)) {
        Ok(c) => c,
        Err(f) => panic!("{rel}: {:?}", f.diagnostics.iter().map(|d| &d.message).collect::<Vec<_>>()),
    }
}

fn derive(c: &Compiled, ov: &Overrides) -> ShapeTree {
    let p =
        c.params(ov).unwrap_or_else(|f| panic!("{:?}", f.diagnostics.iter().map(|d| &d.message).collect::<Vec<_>>()));
    c.derive(&p, &DeriveOptions::default())
        .unwrap_or_else(|f| panic!("{:?}", f.diagnostics.iter().map(|d| &d.message).collect::<Vec<_>>()))
        .tree
}

fn glb(tree: &ShapeTree, textures: TextureMode) -> Vec<u8> {
    let (scene, _) = fnt::mesher::mesh(tree, &Default::default()).expect("meshes");
    fnt::export::to_glb_bytes(&scene, &ExportOptions::default().with_textures(textures)).expect("exports")
}

/// World bounds of a glTF scene: every node's mesh POSITION min/max box, through the
/// node's composed transform.
fn scene_bounds(g: &gltf::Gltf) -> (Vec3, Vec3) {
    let mut lo = Vec3::INFINITY;
    let mut hi = Vec3::NEG_INFINITY;
    let mut stack: Vec<(gltf::Node, glam::Mat4)> =
        g.scenes().next().unwrap().nodes().map(|n| (n, glam::Mat4::IDENTITY)).collect();
    while let Some((n, parent)) = stack.pop() {
        let m = parent * glam::Mat4::from_cols_array_2d(&n.transform().matrix());
        if let Some(mesh) = n.mesh() {
            for p in mesh.primitives() {
                let b = p.bounding_box();
                for i in 0..8 {
                    let c = Vec3::new(
                        if i & 1 == 0 { b.min[0] } else { b.max[0] },
                        if i & 2 == 0 { b.min[1] } else { b.max[1] },
                        if i & 4 == 0 { b.min[2] } else { b.max[2] },
                    );
                    let w = m.transform_point3(c);
                    lo = lo.min(w);
                    hi = hi.max(w);
                }
            }
        }
        stack.extend(n.children().map(|c| (c, m)));
    }
    (lo, hi)
}

/// Re-imports a .glb and checks finite positions, unit normals, indices in range,
/// no degenerate triangles, and that every embedded PNG decodes.
fn check_glb(bytes: &[u8], what: &str) -> usize {
    let g = gltf::Gltf::from_slice(bytes).unwrap_or_else(|e| panic!("{what}: {e}"));
    let blob = g.blob.clone().unwrap_or_default();
    let mut triangles = 0;
    for mesh in g.meshes() {
        for p in mesh.primitives() {
            let r = p.reader(|_| Some(&blob[..]));
            let pos: Vec<Vec3> = r.read_positions().expect("positions").map(Vec3::from).collect();
            assert!(pos.iter().all(|v| v.is_finite()), "{what}: non-finite position");
            for n in r.read_normals().expect("normals") {
                assert!((Vec3::from(n).length() - 1.0).abs() < 1e-4, "{what}: normal {n:?} is not unit");
            }
            let idx: Vec<u32> = r.read_indices().expect("indices").into_u32().collect();
            assert_eq!(idx.len() % 3, 0);
            for t in idx.chunks(3) {
                assert!(t.iter().all(|&i| (i as usize) < pos.len()), "{what}: index out of range");
                let (a, b, c) = (pos[t[0] as usize], pos[t[1] as usize], pos[t[2] as usize]);
                let area2 = (b - a).cross(c - a).length();
                let longest = (b - a).length().max((c - a).length()).max((c - b).length());
                assert!(area2 > 1e-7 * longest * longest, "{what}: degenerate triangle {a} {b} {c}");
                triangles += 1;
            }
        }
    }
    for image in g.images() {
        if let gltf::image::Source::View { view, .. } = image.source() {
            let png = &blob[view.offset()..view.offset() + view.length()];
            image::load_from_memory(png).unwrap_or_else(|e| panic!("{what}: embedded PNG does not decode: {e}"));
        }
    }
    triangles
}

/// Closed solids are watertight: every terminal whose geometry is a solid meshes with no open edge.
fn check_watertight(tree: &ShapeTree, what: &str) {
    use fnt::eval::Geom;
    for id in tree.terminals() {
        let n = &tree.nodes[id as usize];
        let closed = matches!(
            n.geom,
            Geom::Prism { .. }
                | Geom::Cuboid
                | Geom::Cylinder
                | Geom::Sphere
                | Geom::Roof { .. }
                | Geom::Dome { .. }
                | Geom::Revolve { .. }
                | Geom::Arch { .. }
        );
        if !closed {
            continue;
        }
        let m = fnt::mesher::geometry_mesh(tree, &n.geom, n.scope.size, &Default::default()).expect("mesh");
        if m.is_empty() {
            continue;
        }
        assert_eq!(m.open_edges(), 0, "{what}: `{}` ({:?}) is not watertight", tree.name(id), n.geom);
        m.validate().unwrap_or_else(|e| panic!("{what}: `{}`: {e}", tree.name(id)));
    }
}

#[test]
fn every_ruleset_example_and_preset_builds_valid_geometry() {
    let mut files: Vec<String> = Vec::new();
    for dir in ["rules", "examples"] {
        for e in std::fs::read_dir(root().join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "fnt") {
                files.push(p.strip_prefix(root()).unwrap().to_string_lossy().into_owned());
            }
        }
    }
    files.sort();
    assert!(files.len() >= 4, "rules/ and examples/ hold the shipped files");
    for f in &files {
        let c = compile(f);
        let mut runs = vec![Overrides::default()];
        for p in &c.ruleset.presets {
            runs.push(Overrides { preset: Some(p.name.clone()), ..Overrides::default() });
        }
        for ov in runs {
            let what = format!("{f} {}", ov.preset.as_deref().unwrap_or("(defaults)"));
            let tree = derive(&c, &ov);
            let textures = if f.contains("city") { TextureMode::None } else { TextureMode::Embedded };
            let bytes = glb(&tree, textures);
            let t = check_glb(&bytes, &what);
            assert!(t > 0, "{what}: no triangles");
            // The model stands where the shape tree says it does.
            let (lo, hi) = scene_bounds(&gltf::Gltf::from_slice(&bytes).unwrap());
            let (tlo, thi) = fnt::eval::exec::subtree_bounds(&tree, 0);
            assert!(
                (lo - tlo).abs().max_element() < 0.02 && (hi - thi).abs().max_element() < 0.02,
                "{what}: model bounds {lo}..{hi}, tree bounds {tlo}..{thi}"
            );
            check_watertight(&tree, &what);
        }
    }
}

#[test]
fn same_input_same_bytes() {
    let c = compile("rules/shadirvan.fnt");
    let ov = Overrides { preset: Some("ayasofya".into()), ..Overrides::default() };
    let a = glb(&derive(&c, &ov), TextureMode::Embedded);
    let b = glb(&derive(&c, &ov), TextureMode::Embedded);
    assert!(a == b, "two builds of the same preset differ");
    let other =
        glb(&derive(&c, &Overrides { preset: Some("fatih".into()), ..Overrides::default() }), TextureMode::Embedded);
    assert!(a != other);
}

fn bb(tree: &ShapeTree, name: &str, what: &str) -> (Vec3, Vec3) {
    bbox(tree, name).unwrap_or_else(|| panic!("{what}: no `{name}`"))
}

/// Every combination of arch number × column number × column shape × pool shape ×
/// dome shape × ground shape builds, and the parts stand where they should.
#[test]
fn every_structural_combination_builds_and_stands_up() {
    let c = compile("rules/shadirvan.fnt");
    let out = std::env::var_os("FNT_COMBOS_DIR").map(PathBuf::from);
    let mut n = 0;
    for arches in ["0", "4", "6", "8"] {
        for columns in ["4", "6", "8"] {
            for shape in ["cubic", "cylinder"] {
                for pool in ["square", "hexagon", "octagon", "circle", "polygon"] {
                    for dome in ["circle", "pyramid4", "pyramid6", "pyramid8", "pointed_cone", "onion"] {
                        for ground in ["square", "hexagon", "octagon"] {
                            let sets = [
                                ("arch_count", arches),
                                ("column_count", columns),
                                ("column_shape", shape),
                                ("pool_shape", pool),
                                ("dome_shape", dome),
                                ("ground_shape", ground),
                            ];
                            let what = format!("{sets:?}");
                            let ov = Overrides {
                                sets: sets.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect(),
                                ..Overrides::default()
                            };
                            let tree = derive(&c, &ov);
                            sanity(&tree, &what, arches.parse().unwrap(), columns.parse().unwrap());
                            let bytes = glb(&tree, TextureMode::None);
                            check_glb(&bytes, &what);
                            if let Some(dir) = &out {
                                let name = format!("{arches}a-{columns}c-{shape}-{pool}-{dome}-{ground}.glb");
                                std::fs::write(dir.join(name), &bytes).unwrap();
                            }
                            n += 1;
                        }
                    }
                }
            }
        }
    }
    assert_eq!(n, 4 * 3 * 2 * 5 * 6 * 3);
}

fn sanity(tree: &ShapeTree, what: &str, arches: usize, columns: usize) {
    let eps = 1e-3;
    let ground = bb(tree, "Ground", what);
    let gutter = bb(tree, "Gutter", what);
    let pool = bb(tree, "Pool", what);
    // The pool lies inside the ground and stands on it.
    assert!(
        pool.0.x > ground.0.x && pool.1.x < ground.1.x && pool.0.z > ground.0.z && pool.1.z < ground.1.z,
        "{what}: pool outside ground"
    );
    assert!((pool.0.y - ground.1.y).abs() < eps, "{what}: the pool does not stand on the ground");
    assert!((gutter.0.y - ground.1.y).abs() < eps, "{what}: the gutter does not lie on the ground");
    // Counts.
    assert_eq!(fnt::testing::select(tree, "Column").len(), columns, "{what}");
    assert_eq!(fnt::testing::select(tree, "Arch").len(), arches.min(columns), "{what}");
    let taps = fnt::testing::select(tree, "Tap");
    let seats = fnt::testing::select(tree, "Seat");
    assert!(!taps.is_empty() && taps.len() == seats.len(), "{what}: a seat for every tap");
    // Taps sit on the pool wall, above the gutter; each has a seat in front of it.
    let pool_r = pool.1.x.max(-pool.0.x);
    for (&t, &s) in taps.iter().zip(&seats) {
        let tb = fnt::eval::exec::subtree_bounds(tree, t);
        let sb = fnt::eval::exec::subtree_bounds(tree, s);
        assert!(tb.0.y > gutter.1.y && tb.1.y < pool.1.y, "{what}: tap not on the pool wall");
        let tc = (tb.0 + tb.1) * 0.5;
        let sc = (sb.0 + sb.1) * 0.5;
        let (tr, sr) = (Vec3::new(tc.x, 0.0, tc.z), Vec3::new(sc.x, 0.0, sc.z));
        assert!(
            tr.length() > 0.5 * pool_r && tr.length() < pool_r * 1.15 + 0.25,
            "{what}: tap at r={} not on the wall (pool r {pool_r})",
            tr.length()
        );
        assert!(sr.length() > tr.length() + 0.2, "{what}: seat not in front of its tap");
        assert!(tr.normalize().dot(sr.normalize()) > 0.999, "{what}: seat and tap at different angles");
        assert!((sb.0.y - gutter.1.y).abs() < eps, "{what}: seat does not stand on the gutter");
    }
    // Columns stand on the gutter paving inside the ground; the roof rests on them.
    let cols = bb(tree, "Column", what);
    assert!((cols.0.y - gutter.1.y).abs() < 0.01, "{what}: columns float or sink ({} vs {})", cols.0.y, gutter.1.y);
    assert!(cols.0.x >= ground.0.x - 0.1 && cols.1.x <= ground.1.x + 0.1, "{what}: columns off the ground");
    let sub = bb(tree, "SubDome", what);
    let dome = bb(tree, "Dome", what);
    assert!((sub.0.y - cols.1.y).abs() < 0.01, "{what}: the sub-dome does not rest on the columns");
    assert!(dome.0.y >= sub.1.y - 0.01 && dome.0.y <= sub.1.y + 0.01, "{what}: the dome does not rest on the sub-dome");
    assert!(dome.1.x - dome.0.x >= cols.1.x - cols.0.x - 0.01, "{what}: the dome does not cover the columns");
    if arches > 0 {
        let a = bb(tree, "Arch", what);
        assert!((a.1.y - cols.1.y).abs() < 0.01, "{what}: arches do not reach the column tops");
    }
}
