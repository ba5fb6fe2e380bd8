//! Property tests of the interpreter: split pieces tile their parent exactly,
//! radial copies are congruent under rotation, and the same seed gives the same
//! tree byte for byte.

use fnt::eval::{report, DeriveOptions};
use glam::{Quat, Vec3};
use proptest::prelude::*;
use std::path::Path;

fn derive(src: &str, seed: u64) -> fnt::eval::ShapeTree {
    let c = match fnt::driver::compile_str("<prop>", src, Path::new(".")) {
        Ok(c) => c,
        Err(f) => panic!("{src}\n{:?}", f.diagnostics),
    };
    let p = c.params(&Default::default()).unwrap_or_else(|f| panic!("{:?}", f.diagnostics));
    c.derive(&p, &DeriveOptions { seed, ..Default::default() })
        .unwrap_or_else(|f| panic!("{src}\n{:?}", f.diagnostics))
        .tree
}

fn terminals(tree: &fnt::eval::ShapeTree, name: &str) -> Vec<fnt::eval::Node> {
    tree.terminals().into_iter().filter(|&id| tree.name(id) == name).map(|id| tree.nodes[id as usize]).collect()
}

#[derive(Debug, Clone)]
enum S {
    Abs(f64),
    Rel(f64),
    Float(f64),
}

fn size_strategy() -> impl Strategy<Value = S> {
    prop_oneof![(0.1f64..3.0).prop_map(S::Abs), (0.01f64..0.3).prop_map(S::Rel), (0.1f64..4.0).prop_map(S::Float),]
}

fn write(s: &S) -> String {
    match s {
        S::Abs(v) => format!("{v:.3}"),
        S::Rel(v) => format!("'{v:.3}"),
        S::Float(v) => format!("~{v:.3}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// With a floating size the pieces cover [0, L] without gaps or overlaps.
    #[test]
    fn split_pieces_tile_the_parent(len in 1.0f64..60.0, sizes in prop::collection::vec(size_strategy(), 1..6), rep in prop::option::of((0.2f64..3.0, 0.1f64..2.0))) {
        let mut entries: Vec<String> = sizes.iter().map(|s| format!("{}: P", write(s))).collect();
        entries.push("~1: P".into());
        if let Some((a, f)) = rep {
            entries.push(format!("{{ {a:.3}: P | ~{f:.3}: P }}*"));
        }
        let fixed: f64 = sizes.iter().map(|s| match s { S::Abs(v) => (v * 1000.0).round() / 1000.0, S::Rel(r) => (r * 1000.0).round() / 1000.0 * len, S::Float(_) => 0.0 }).sum::<f64>()
            + rep.map(|(a, _)| (a * 1000.0).round() / 1000.0).unwrap_or(0.0);
        prop_assume!(fixed < len * 0.95);
        let src = format!("@StartRule\nA --> rect({len:.3}, 1) extrude(1) split(x) {{ {} }}\n", entries.join(" | "));
        let tree = derive(&src, 0);
        let mut pieces: Vec<(f32, f32)> = terminals(&tree, "P").iter().map(|n| (n.scope.origin.x, n.scope.size.x)).collect();
        pieces.sort_by(|a, b| a.0.total_cmp(&b.0));
        let l = (len * 1000.0).round() as f32 / 1000.0;
        let mut at = -l / 2.0;
        for (x, w) in &pieces {
            prop_assert!((x - at).abs() < 1e-3, "gap or overlap at {at}: piece starts at {x}\n{src}");
            prop_assert!(*w >= 0.0);
            at = x + w;
        }
        prop_assert!((at - l / 2.0).abs() < 1e-3, "pieces end at {at}, not {}\n{src}", l / 2.0);
    }

    /// Copy i of a radial is copy 0 turned by i·360/n degrees about the centre axis.
    #[test]
    fn radial_copies_are_congruent(n in 1usize..24, start in -180.0f64..180.0, tx in -3.0f64..3.0, tz in 0.0f64..5.0, w in 0.1f64..2.0) {
        let src = format!("@StartRule\nA --> radial({n}, {start:.3}) {{ t({tx:.3}, 0.5, {tz:.3}) s({w:.3}, 2, 0.5) P }}\n");
        let tree = derive(&src, 0);
        let ps = terminals(&tree, "P");
        prop_assert_eq!(ps.len(), n);
        for (i, p) in ps.iter().enumerate() {
            let q = Quat::from_rotation_y(((i as f32) * 360.0 / n as f32).to_radians());
            let want_origin = q * ps[0].scope.origin;
            prop_assert!((p.scope.origin - want_origin).length() < 1e-3, "copy {i}: {:?} vs {:?}", p.scope.origin, want_origin);
            let want_x = q * (ps[0].scope.rot * Vec3::X);
            prop_assert!((p.scope.rot * Vec3::X - want_x).length() < 1e-4);
            prop_assert!((p.scope.size - ps[0].scope.size).length() < 1e-5);
        }
    }
}

#[test]
fn same_seed_same_tree_and_different_seeds_differ() {
    let src = "@StartRule\nLot --> rect(40, 1) split(x) { { 1: Cell }* }\nCell --> 30%: Red  50%: Green  else: Blue\n";
    let a = serde_json::to_string(&report::to_json(&derive(src, 7))).unwrap();
    let b = serde_json::to_string(&report::to_json(&derive(src, 7))).unwrap();
    let c = serde_json::to_string(&report::to_json(&derive(src, 8))).unwrap();
    assert_eq!(a, b, "the same seed must give the same tree");
    assert_ne!(a, c, "40 draws under two seeds should not all agree");
    for colour in ["Red", "Green", "Blue"] {
        assert!(a.contains(colour), "{colour} never drawn in 40 cells");
    }
}

#[test]
fn editing_one_branch_does_not_reshuffle_another() {
    let base = "@StartRule\nA --> [ rect(20, 1) split(x) { { 1: Cell }* } ] [ Other ]\nCell --> 50%: Red else: Blue\nOther --> rect(1,1) X\n";
    let edited = "@StartRule\nA --> [ rect(20, 1) split(x) { { 1: Cell }* } ] [ Other ]\nCell --> 50%: Red else: Blue\nOther --> rect(1,1) split(x) { ~1: X | ~1: Y }\n";
    let pick = |t: &fnt::eval::ShapeTree| -> Vec<String> {
        t.terminals().into_iter().map(|id| t.name(id).to_string()).filter(|n| n == "Red" || n == "Blue").collect()
    };
    assert_eq!(pick(&derive(base, 3)), pick(&derive(edited, 3)));
}
