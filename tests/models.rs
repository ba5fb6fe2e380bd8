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

/// The local matrices of a node's `EXT_mesh_gpu_instancing` instances (float accessors, as
/// fnt writes them), or the identity alone for a node without the extension.
fn instances(g: &gltf::Gltf, n: &gltf::Node) -> Vec<glam::Mat4> {
    let Some(ext) = n.extension_value("EXT_mesh_gpu_instancing") else { return vec![glam::Mat4::IDENTITY] };
    let blob = g.blob.as_deref().unwrap_or(&[]);
    let read = |name: &str, k: usize| -> Option<Vec<Vec<f32>>> {
        let acc = g.accessors().nth(ext["attributes"].get(name)?.as_u64()? as usize)?;
        let view = acc.view()?;
        let start = view.offset() + acc.offset();
        let stride = view.stride().unwrap_or(4 * k);
        Some(
            (0..acc.count())
                .map(|i| {
                    let e = &blob[start + i * stride..];
                    (0..k).map(|c| f32::from_le_bytes(e[4 * c..4 * c + 4].try_into().unwrap())).collect()
                })
                .collect(),
        )
    };
    let (t, r, sc) = (read("TRANSLATION", 3), read("ROTATION", 4), read("SCALE", 3));
    let count = [&t, &r, &sc].iter().find_map(|a| a.as_ref().map(Vec::len)).expect("an instance attribute");
    (0..count)
        .map(|i| {
            glam::Mat4::from_scale_rotation_translation(
                sc.as_ref().map_or(Vec3::ONE, |s| Vec3::from_slice(&s[i])),
                r.as_ref().map_or(glam::Quat::IDENTITY, |r| glam::Quat::from_slice(&r[i])),
                t.as_ref().map_or(Vec3::ZERO, |t| Vec3::from_slice(&t[i])),
            )
        })
        .collect()
}

/// World bounds of a glTF scene: every node's mesh POSITION min/max box, through the
/// node's composed transform (and each of its instances').
fn scene_bounds(g: &gltf::Gltf) -> (Vec3, Vec3) {
    let mut lo = Vec3::INFINITY;
    let mut hi = Vec3::NEG_INFINITY;
    let mut stack: Vec<(gltf::Node, glam::Mat4)> =
        g.scenes().next().unwrap().nodes().map(|n| (n, glam::Mat4::IDENTITY)).collect();
    while let Some((n, parent)) = stack.pop() {
        let m = parent * glam::Mat4::from_cols_array_2d(&n.transform().matrix());
        if let Some(mesh) = n.mesh() {
            for inst in instances(g, &n) {
                let m = m * inst;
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

/// Closed solids are watertight: every terminal whose geometry is a solid meshes with no
/// open edge. An arch in a face (a scope of no depth) is the flat panel, not a solid.
fn check_watertight(tree: &ShapeTree, what: &str) {
    use fnt::eval::Geom;
    for id in tree.terminals() {
        let n = &tree.nodes[id as usize];
        let flat_arch = matches!(n.geom, Geom::Arch { .. }) && n.scope.size.z == 0.0;
        let closed = !flat_arch
            && matches!(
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
        if flat_arch {
            let m = fnt::mesher::geometry_mesh(tree, &n.geom, n.scope.size, &Default::default()).expect("mesh");
            assert!(!m.is_empty(), "{what}: `{}`: an empty arch panel", tree.name(id));
            m.validate().unwrap_or_else(|e| panic!("{what}: `{}`: {e}", tree.name(id)));
        }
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
        if f.ends_with("district.fnt") {
            // Built on its GIS lots (`--lots examples/lots.geojson`): tests/lots.rs.
            continue;
        }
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

/// Triangles drawn by a scene: every node's mesh counted once per node that draws it
/// (instances included), as a viewer draws them.
fn drawn_triangles(tree: &ShapeTree) -> usize {
    let (scene, _) = fnt::mesher::mesh(tree, &Default::default()).expect("meshes");
    scene.nodes.iter().filter_map(|n| n.mesh).map(|(m, _)| scene.meshes[m as usize].triangle_count()).sum()
}

/// The triangle budgets of docs/shadirvan.md: every preset at every level of detail
/// stays within its level's budget, and each level draws fewer triangles than the next.
#[test]
fn every_preset_keeps_its_level_of_detail_budget() {
    let c = compile("rules/shadirvan.fnt");
    for p in &c.ruleset.presets {
        let mut last = 0;
        for (detail, budget) in [("low", 10_000), ("medium", 40_000), ("high", 120_000)] {
            let ov = Overrides {
                preset: Some(p.name.clone()),
                sets: vec![("detail".to_string(), detail.to_string())],
                ..Overrides::default()
            };
            let t = drawn_triangles(&derive(&c, &ov));
            assert!(t <= budget, "{} at detail {detail}: {t} triangles, over the budget of {budget}", p.name);
            assert!(t > last, "{} at detail {detail}: {t} triangles, not more than the level below ({last})", p.name);
            last = t;
        }
    }
}

/// Every combination of arch number × column number × column shape × pool shape ×
/// dome shape × ground shape builds, and the parts stand where they should.
///
/// The newer dimensions (capital kind, grille style, level of detail, tap style, göbek) do not
/// multiply the product: each is rotated through it, its value picked by a weighted sum
/// of the old dimensions' indices modulo its number of values. Holding any one old
/// dimension fixed, another old dimension with at least as many values as the new one
/// (dome shape has 6, pool shape 5) still runs through every residue, so every value of
/// every new dimension meets every value of every old one; the weights differ between
/// the new dimensions (and are prime to their moduli) so that they do not move in step.
#[test]
fn every_structural_combination_builds_and_stands_up() {
    let c = compile("rules/shadirvan.fnt");
    let out = std::env::var_os("FNT_COMBOS_DIR").map(PathBuf::from);
    let capitals = ["slab", "baklava", "muqarnas"];
    let grilles = ["none", "bars", "lattice", "cage"];
    let details = ["low", "medium", "high"];
    let taps = ["burma", "lule"];
    let gobeks = ["none", "jet", "pillar", "tiers"];
    let mut n = 0;
    // (old dimension, value) pairs each new value was built with.
    let mut met: std::collections::BTreeSet<(&str, &str, usize, usize)> = Default::default();
    for (ia, arches) in ["0", "4", "6", "8"].into_iter().enumerate() {
        for (ic, columns) in ["4", "6", "8"].into_iter().enumerate() {
            for (is, shape) in ["cubic", "cylinder", "octagonal"].into_iter().enumerate() {
                for (ip, pool) in ["square", "hexagon", "octagon", "circle", "polygon", "lobed"].into_iter().enumerate()
                {
                    for (id, dome) in
                        ["circle", "pyramid4", "pyramid6", "pyramid8", "pointed_cone", "onion"].into_iter().enumerate()
                    {
                        for (ig, ground) in ["square", "hexagon", "octagon"].into_iter().enumerate() {
                            let old = [ia, ic, is, ip, id, ig];
                            let pick = |weights: [usize; 6], m: usize| {
                                old.iter().zip(weights).map(|(i, w)| i * w).sum::<usize>() % m
                            };
                            let capital = capitals[pick([1, 1, 1, 1, 1, 1], 3)];
                            let grille = grilles[pick([1, 3, 1, 3, 1, 3], 4)];
                            let detail = details[pick([2, 1, 2, 1, 2, 1], 3)];
                            let tap = taps[pick([1, 1, 1, 1, 1, 1], 2)];
                            let gobek = gobeks[pick([3, 1, 3, 1, 3, 1], 4)];
                            for (d, &i) in old.iter().enumerate() {
                                met.insert(("capital", capital, d, i));
                                met.insert(("grille", grille, d, i));
                                met.insert(("detail", detail, d, i));
                                met.insert(("tap", tap, d, i));
                                met.insert(("gobek", gobek, d, i));
                            }
                            let sets = [
                                ("arch_count", arches.to_string()),
                                ("column_count", columns.to_string()),
                                ("column_shape", shape.to_string()),
                                ("pool_shape", pool.to_string()),
                                ("dome_shape", dome.to_string()),
                                ("ground_shape", ground.to_string()),
                                ("capital_kind", capital.to_string()),
                                ("grille_style", grille.to_string()),
                                ("detail", detail.to_string()),
                                ("tap_style", tap.to_string()),
                                ("gobek", gobek.to_string()),
                            ];
                            let what = format!("{sets:?}");
                            let ov = Overrides {
                                sets: sets.iter().map(|(k, v)| (k.to_string(), v.clone())).collect(),
                                ..Overrides::default()
                            };
                            let tree = derive(&c, &ov);
                            sanity(&tree, &what, Some((arches.parse().unwrap(), columns.parse().unwrap())), grille);
                            let bytes = glb(&tree, TextureMode::None);
                            check_glb(&bytes, &what);
                            if let Some(dir) = &out {
                                let name = format!(
                                    "{arches}a-{columns}c-{shape}-{pool}-{dome}-{ground}-{capital}-{grille}-{detail}-{tap}-{gobek}.glb"
                                );
                                std::fs::write(dir.join(name), &bytes).unwrap();
                            }
                            n += 1;
                        }
                    }
                }
            }
        }
    }
    assert_eq!(n, 4 * 3 * 3 * 6 * 6 * 3);
    // The covering: every value of each new dimension met every value of each old one.
    let sizes = [4, 3, 3, 6, 6, 3];
    for (dim, values) in [
        ("capital", &capitals[..]),
        ("grille", &grilles[..]),
        ("detail", &details[..]),
        ("tap", &taps[..]),
        ("gobek", &gobeks[..]),
    ] {
        for v in values {
            for (d, &k) in sizes.iter().enumerate() {
                for i in 0..k {
                    assert!(met.contains(&(dim, *v, d, i)), "{dim} = {v} never met value {i} of old dimension {d}");
                }
            }
        }
    }
}

/// A basin standing alone (no pavilion: indoors as at Bursa, open as at Selimiye) builds
/// and stands up for every pool shape, grille style and göbek.
#[test]
fn every_basin_stands_alone_without_its_pavilion() {
    let c = compile("rules/shadirvan.fnt");
    for pool in ["square", "hexagon", "octagon", "circle", "polygon", "lobed"] {
        for (i, grille) in ["none", "bars", "lattice", "cage"].into_iter().enumerate() {
            for (j, gobek) in ["none", "jet", "pillar", "tiers"].into_iter().enumerate() {
                let material = ["bronze", "marble"][(i + j) % 2];
                let sets = [
                    ("pavilion", "false"),
                    ("pool_shape", pool),
                    ("grille_style", grille),
                    ("grille_material", material),
                    ("gobek", gobek),
                ];
                let what = format!("{sets:?}");
                let ov = Overrides {
                    sets: sets.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect(),
                    ..Overrides::default()
                };
                let tree = derive(&c, &ov);
                for part in ["Column", "Arch", "SubDome", "Eave", "Dome", "Finial"] {
                    assert!(fnt::testing::select(&tree, part).is_empty(), "{what}: a `{part}` without a pavilion");
                }
                sanity(&tree, &what, None, grille);
                check_glb(&glb(&tree, TextureMode::None), &what);
            }
        }
    }
}

fn overlaps_xz(a: (Vec3, Vec3), b: (Vec3, Vec3), margin: f32) -> bool {
    a.0.x < b.1.x - margin && b.0.x < a.1.x - margin && a.0.z < b.1.z - margin && b.0.z < a.1.z - margin
}

/// `pavilion` is (arch count, column count), or None for a basin standing alone.
fn sanity(tree: &ShapeTree, what: &str, pavilion: Option<(usize, usize)>, grille: &str) {
    let eps = 1e-3;
    let ground = bb(tree, "Ground", what);
    let paving = bb(tree, "Paving", what);
    let gutter = bb(tree, "Gutter", what);
    let pool = bb(tree, "Pool", what);
    let rim = bb(tree, "Rim", what);
    // The pool lies inside the ground and stands on it; the channel round it is sunk
    // below the paving, which lies on the ground.
    assert!(
        pool.0.x > ground.0.x && pool.1.x < ground.1.x && pool.0.z > ground.0.z && pool.1.z < ground.1.z,
        "{what}: pool outside ground"
    );
    assert!((pool.0.y - ground.1.y).abs() < eps, "{what}: the pool does not stand on the ground");
    assert!((gutter.0.y - ground.1.y).abs() < eps, "{what}: the channel does not lie on the ground");
    assert!((paving.0.y - ground.1.y).abs() < eps, "{what}: the paving does not lie on the ground");
    assert!(gutter.1.y < paving.1.y - 0.05, "{what}: the channel is not sunk below the paving");
    assert!((rim.0.y - pool.1.y).abs() < eps, "{what}: the rim does not sit on the pool wall");
    let water = bb(tree, "Water", what);
    assert!(water.1.y < pool.1.y - 0.1 && water.0.y > pool.0.y, "{what}: the water is not inside the basin");
    // The göbek rises from the pool floor, inside the basin, above the water.
    for part in ["Jet", "GobekShaft"] {
        if let Some(g) = bbox(tree, part) {
            assert!((g.0.y - ground.1.y).abs() < eps, "{what}: the göbek does not stand on the pool floor");
            assert!(g.1.y > water.1.y && g.0.x > pool.0.x && g.1.x < pool.1.x, "{what}: the göbek is not in the basin");
        }
    }
    if let Some(t) = bbox(tree, "GobekTier") {
        assert!(t.0.y > water.1.y && t.0.x > pool.0.x && t.1.x < pool.1.x, "{what}: the tiers are not over the water");
    }
    // Counts.
    if let Some((arches, columns)) = pavilion {
        assert_eq!(fnt::testing::select(tree, "Column").len(), columns, "{what}");
        assert_eq!(fnt::testing::select(tree, "Arch").len(), arches.min(columns), "{what}");
    }
    let taps = fnt::testing::select(tree, "Tap");
    let seats = fnt::testing::select(tree, "Seat");
    assert!(!taps.is_empty() && taps.len() == seats.len(), "{what}: a seat for every tap");
    // The grille stands on the rim, inside its outer edge.
    if grille == "none" {
        assert!(fnt::testing::select(tree, "Bar").is_empty(), "{what}: bars without a grille");
    } else {
        let bars = bb(tree, "Bar", what);
        assert!(
            bars.0.y >= rim.1.y - 0.03 && bars.0.y <= rim.1.y + eps,
            "{what}: the grille does not stand on the rim"
        );
        assert!(bars.1.x < rim.1.x && bars.0.x > rim.0.x, "{what}: the grille overhangs the rim");
    }
    // Taps sit on the pool wall, below the rim and above the channel; each has a seat in
    // front of it, behind the channel, standing on the paving.
    let pool_r = pool.1.x.max(-pool.0.x);
    let column_boxes: Vec<(Vec3, Vec3)> =
        fnt::testing::select(tree, "Column").into_iter().map(|c| fnt::eval::exec::subtree_bounds(tree, c)).collect();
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
        assert!((sb.0.y - paving.1.y).abs() < eps, "{what}: seat does not stand on the paving");
        assert!(!overlaps_xz(sb, gutter, 0.0) || sr.length() > pool_r + 0.3, "{what}: seat over the channel");
        for cb in &column_boxes {
            assert!(!overlaps_xz(sb, *cb, 0.0), "{what}: a seat runs into a column");
        }
    }
    let Some((arches, _)) = pavilion else { return };
    let cols = bb(tree, "Column", what);
    // Columns stand on the paving inside the ground; arches spring from their capitals;
    // the frieze rests on the arcade (or the columns), the eave slab on the frieze, the
    // eave on the slab, the roof on the eave and the finial on the roof.
    assert!((cols.0.y - paving.1.y).abs() < 0.01, "{what}: columns float or sink ({} vs {})", cols.0.y, paving.1.y);
    assert!(cols.0.x >= ground.0.x - 0.1 && cols.1.x <= ground.1.x + 0.1, "{what}: columns off the ground");
    let sub = bb(tree, "SubDome", what);
    let fascia = bb(tree, "Fascia", what);
    let eave = bb(tree, "Eave", what);
    let dome = bb(tree, "Dome", what);
    let finial = bb(tree, "Finial", what);
    if arches > 0 {
        let a = bb(tree, "Arch", what);
        let piers = bb(tree, "Pier", what);
        assert!((a.0.y - cols.1.y).abs() < 0.01, "{what}: arches do not spring from the capitals");
        assert!((piers.0.y - cols.1.y).abs() < 0.01, "{what}: piers do not stand on the capitals");
        assert!((sub.0.y - a.1.y).abs() < 0.01, "{what}: the frieze does not rest on the arcade");
        assert!((piers.1.y - a.1.y).abs() < 0.01, "{what}: piers do not reach the frieze");
    } else {
        assert!((sub.0.y - cols.1.y).abs() < 0.01, "{what}: the frieze does not rest on the columns");
        let rods = bb(tree, "TieRod", what);
        assert!(rods.1.y < cols.1.y && rods.0.y > cols.0.y, "{what}: tie rods not between the columns");
    }
    assert!((fascia.0.y - sub.1.y).abs() < 0.01, "{what}: the eave slab does not rest on the frieze");
    assert!((eave.0.y - fascia.1.y).abs() < 0.01, "{what}: the eave does not rest on its slab");
    let dome_base = fnt::testing::select(tree, "Drum").first().map_or(dome.0.y, |&d| {
        let db = fnt::eval::exec::subtree_bounds(tree, d);
        assert!((dome.0.y - db.1.y).abs() < 0.01, "{what}: the dome does not rest on its drum");
        db.0.y
    });
    assert!((dome_base - eave.1.y).abs() < 0.01, "{what}: the roof does not stand on the eave");
    assert!((finial.0.y - dome.1.y).abs() < 0.01, "{what}: the finial does not stand on the roof");
    assert!(fascia.1.x - fascia.0.x > cols.1.x - cols.0.x + 0.3, "{what}: the eave does not cover the columns");
    assert!(dome.1.x - dome.0.x < eave.1.x - eave.0.x, "{what}: the roof is wider than its eave");
}

/// The mesher makes the same scene on one thread and on two, down to where each node's
/// children are kept; every node but the root is listed once as a child, and the list of
/// children holds nothing else.
#[test]
fn the_scene_is_the_same_on_one_and_two_threads() {
    let ayasofya = Overrides { preset: Some("ayasofya".into()), ..Overrides::default() };
    for (rel, ov) in [("examples/city.fnt", Overrides::default()), ("rules/shadirvan.fnt", ayasofya)] {
        let tree = derive(&compile(rel), &ov);
        let mesh = |threads| {
            let opts = fnt::mesher::MeshOptions { threads, ..Default::default() };
            fnt::mesher::mesh(&tree, &opts).expect("meshes").0
        };
        let (one, two) = (mesh(1), mesh(2));
        assert!(one.nodes == two.nodes, "{rel}: the nodes differ");
        assert_eq!(one.roots, two.roots, "{rel}");
        assert_eq!(one.child_ids, two.child_ids, "{rel}");
        assert_eq!(one.names, two.names, "{rel}");
        assert_eq!(one.sources, two.sources, "{rel}");
        let listed: usize = one.nodes.iter().map(|n| one.children(n).len()).sum();
        assert_eq!(listed, one.child_ids.len(), "{rel}: children outside every node's list");
        let mut parents = vec![0u32; one.nodes.len()];
        one.child_ids.iter().for_each(|&c| parents[c as usize] += 1);
        assert_eq!(one.roots, [0], "{rel}");
        assert!(parents[0] == 0 && parents[1..].iter().all(|&p| p == 1), "{rel}: a node is not listed once");
    }
}
