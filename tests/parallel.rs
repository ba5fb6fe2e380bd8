//! Deriving on several threads gives the same output as on one: the shape-tree JSON,
//! the text tree, warnings, prints and the .glb bytes, for the shipped models, every
//! preset and snippets built to reach the parallel phase (labels, looks, revolve
//! profiles, warnings, prints, pieces grouped past the group limit). Runaways still stop
//! with their budget diagnostics when subtrees derive in parallel.

use fnt::driver::{self, Compiled};
use fnt::eval::{report, Budget, Derivation, DeriveOptions, Overrides};
use fnt::export::{ExportOptions, TextureMode};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn messages(f: &driver::Failure) -> Vec<String> {
    f.diagnostics.iter().map(|d| format!("{}: {}", d.code, d.message)).collect()
}

fn compile_file(rel: &str) -> Compiled {
    driver::compile_file(&root().join(rel)).unwrap_or_else(|f| panic!("{rel}: {:?}", messages(&f)))
}

fn compile(src: &str) -> Compiled {
    driver::compile_str("<parallel>", src, Path::new(".")).unwrap_or_else(|f| panic!("{src}\n{:?}", messages(&f)))
}

/// Runs `f` inside a rayon pool of `n` threads.
fn in_pool<T: Send>(n: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(n).build().expect("a thread pool").install(f)
}

fn derive(c: &Compiled, ov: &Overrides, seed: u64, threads: usize) -> Result<Derivation, Vec<String>> {
    let p = c.params(ov).map_err(|f| messages(&f))?;
    let opts = DeriveOptions { seed, threads, ..Default::default() };
    c.derive(&p, &opts).map_err(|f| messages(&f))
}

/// Everything a derivation puts out, as bytes.
fn outputs(d: &Derivation) -> (String, String, Vec<String>, Vec<String>, Vec<u8>) {
    let json = serde_json::to_string(&report::to_json(&d.tree)).expect("json");
    let text = report::to_text(&d.tree);
    let warnings = d.warnings.iter().map(|w| format!("{}: {}", w.code, w.message)).collect();
    let (scene, _) = fnt::mesher::mesh(&d.tree, &Default::default()).expect("meshes");
    let glb =
        fnt::export::to_glb_bytes(&scene, &ExportOptions::default().with_textures(TextureMode::None)).expect("exports");
    (json, text, warnings, d.tree.printed.clone(), glb)
}

/// Derives on one thread and on two (in a two-thread pool, and by asking for two
/// threads from the global pool) and asserts every output is the same.
fn assert_same(c: &Compiled, ov: &Overrides, seed: u64, what: &str) {
    let one = derive(c, ov, seed, 1).unwrap_or_else(|e| panic!("{what}: {e:?}"));
    let two = in_pool(2, || derive(c, ov, seed, 0)).unwrap_or_else(|e| panic!("{what}: {e:?}"));
    let asked = derive(c, ov, seed, 2).unwrap_or_else(|e| panic!("{what}: {e:?}"));
    let (a, b, b2) = (outputs(&one), outputs(&two), outputs(&asked));
    assert!(a.0 == b.0 && a.0 == b2.0, "{what}: the tree JSON differs between 1 and 2 threads");
    assert!(a.1 == b.1 && a.1 == b2.1, "{what}: the text tree differs between 1 and 2 threads");
    assert_eq!(a.2, b.2, "{what}: warnings differ between 1 and 2 threads");
    assert_eq!(a.2, b2.2, "{what}: warnings differ between 1 and 2 threads");
    assert_eq!(a.3, b.3, "{what}: prints differ between 1 and 2 threads");
    assert_eq!(a.3, b2.3, "{what}: prints differ between 1 and 2 threads");
    assert!(a.4 == b.4 && a.4 == b2.4, "{what}: the .glb bytes differ between 1 and 2 threads");
    // The arena itself is laid out the same way.
    assert_eq!(one.tree.nodes.len(), two.tree.nodes.len(), "{what}: node count");
    assert_eq!(one.tree.polys, two.tree.polys, "{what}: polygons");
    assert_eq!(one.tree.looks, two.tree.looks, "{what}: looks");
    assert_eq!(one.tree.profiles, two.tree.profiles, "{what}: profiles");
    assert_eq!(one.tree.assets, two.tree.assets, "{what}: assets");
    for (i, (x, y)) in one.tree.nodes.iter().zip(&two.tree.nodes).enumerate() {
        let same = x.name == y.name
            && x.label == y.label
            && x.look == y.look
            && x.parent == y.parent
            && x.first_child == y.first_child
            && x.child_count == y.child_count
            && x.flags == y.flags
            && x.depth == y.depth
            && x.scope == y.scope
            && x.geom == y.geom;
        assert!(same, "{what}: node {i} differs: {x:?} vs {y:?}");
    }
}

#[test]
fn city_is_the_same_on_one_and_two_threads() {
    let c = compile_file("examples/city.fnt");
    assert_same(&c, &Overrides::default(), 0, "city");
}

#[test]
fn shadirvan_and_every_preset_are_the_same_on_one_and_two_threads() {
    let c = compile_file("rules/shadirvan.fnt");
    assert_same(&c, &Overrides::default(), 0, "shadirvan");
    for p in &c.ruleset.presets {
        let ov = Overrides { preset: Some(p.name.clone()), ..Default::default() };
        assert_same(&c, &ov, 0, &format!("shadirvan --preset {}", p.name));
    }
}

#[test]
fn examples_are_the_same_on_one_and_two_threads() {
    for rel in ["examples/kiosk.fnt", "examples/minaret.fnt", "examples/temple.fnt"] {
        let c = compile_file(rel);
        assert_same(&c, &Overrides::default(), 0, rel);
    }
}

const STOCHASTIC: &str = "@StartRule
Lot --> rect(60, 60) split(x) { { 1: Row }* }
Row --> split(z) { { 1: Cell }* }
Cell --> 30%: extrude(rand(1, 5)) Red
         50%: Green
         else: NIL
";

#[test]
fn stochastic_rules_are_the_same_on_one_and_two_threads() {
    let c = compile(STOCHASTIC);
    for seed in [0, 1, 7, 12345] {
        assert_same(&c, &Overrides::default(), seed, &format!("stochastic, seed {seed}"));
    }
}

/// Labels, looks, profiles, warnings and prints made below the first phase.
const MIXED: &str = "@StartRule
Lot --> rect(40, 40) split(x) { { 1: Row }* }
Row --> label(\"row\") split(z) { { 1: Cell }* }
Cell --> 25%: extrude(rand(1, 5)) color(\"#aa3322\") label(\"tall\") Tall
         25%: revolve(0.5, 0, 0.3, 0.5, 0.2, 1) material(\"stone\", 2) Urn
         25%: split(x) { 0.75: Left | ~1: Mid | 0.75: Right }
         else: print(\"cell\") label(\"odd\") color(\"#112233\") Odd
Left --> color(\"#00ff00\") extrude(1) Block
";

#[test]
fn labels_looks_warnings_and_prints_are_the_same_on_one_and_two_threads() {
    let c = compile(MIXED);
    for seed in [0, 3] {
        assert_same(&c, &Overrides::default(), seed, &format!("mixed, seed {seed}"));
    }
    let d = derive(&c, &Overrides::default(), 0, 2).expect("derives");
    assert!(!d.warnings.is_empty(), "the overflowing split warns");
    assert!(d.tree.printed.len() > 1, "cells print");
    let labels: std::collections::BTreeSet<_> =
        d.tree.terminals().into_iter().filter_map(|t| d.tree.label(t)).collect();
    assert!(labels.contains("tall") && labels.contains("odd"), "labels made in subtrees survive: {labels:?}");
}

#[test]
fn a_wide_fan_is_the_same_on_one_and_two_threads() {
    // 3000 pieces at once: more pending items than groups.
    let c = compile(
        "@StartRule
Lot --> rect(3000, 1) split(x) { { 1: Piece }* }
Piece --> 50%: extrude(rand(1, 2)) label(\"up\") Up
          else: color(\"#334455\") Flat
",
    );
    assert_same(&c, &Overrides::default(), 5, "wide fan");
}

#[test]
fn a_runaway_chain_still_hits_the_depth_budget() {
    let c = compile("@StartRule\nA --> t(0, 1, 0) A\n");
    let e = derive(&c, &Overrides::default(), 0, 2).expect_err("fails");
    assert!(e.iter().any(|m| m.starts_with("fnt::budget_depth")), "{e:?}");
}

#[test]
fn runaways_below_the_first_phase_hit_the_depth_budget_with_the_whole_chain() {
    let c = compile("@StartRule\nLot --> rect(400, 1) split(x) { { 1: A }* }\nA --> t(0, 1, 0) A\n");
    let one = derive(&c, &Overrides::default(), 0, 1).expect_err("fails");
    let two = in_pool(2, || derive(&c, &Overrides::default(), 0, 0)).expect_err("fails");
    assert!(one[0].starts_with("fnt::budget_depth"), "{one:?}");
    assert_eq!(one, two, "the depth diagnostic is the same on one and two threads");
    let p = c.params(&Default::default()).ok().expect("params");
    let f = c.derive(&p, &DeriveOptions { threads: 2, ..Default::default() }).expect_err("fails");
    let help = f.diagnostics[0].help.clone().unwrap_or_default();
    assert!(help.contains("Lot → A ×256"), "the rule chain starts at the root: {help}");
}

#[test]
fn a_shape_explosion_hits_the_shape_budget() {
    // 10^10 cells two levels down: the shape budget stops it, on every thread count.
    let c = compile(
        "@StartRule
Lot --> rect(1000, 1000) split(x) { { 0.01: Row }* }
Row --> split(z) { { 0.01: Cell }* }
",
    );
    for threads in [1, 2] {
        let e = derive(&c, &Overrides::default(), 0, threads).expect_err("fails");
        assert!(e[0].starts_with("fnt::budget_shapes"), "{threads} threads: {e:?}");
    }
    // A doubling recursion dives depth first, so the depth budget stops it (as it does
    // on one thread).
    let c = compile("@StartRule\nA --> A A\n");
    let e = derive(&c, &Overrides::default(), 0, 2).expect_err("fails");
    assert!(e[0].starts_with("fnt::budget_depth"), "{e:?}");
}

#[test]
fn the_shape_budget_is_exact_on_one_thread() {
    // 1 root, 3000 pieces, 1500 with a child: 4501 nodes.
    let src = "@StartRule
Lot --> rect(3000, 1) split(x) { { 1: Piece }* }
Piece --> 50%: extrude(1) Up
          else: Flat
";
    let c = compile(src);
    let p = c.params(&Default::default()).ok().expect("params");
    let nodes =
        c.derive(&p, &DeriveOptions { threads: 1, ..Default::default() }).ok().expect("derives").tree.nodes.len();
    let at = |threads, max_shapes| DeriveOptions {
        threads,
        budget: Budget { max_shapes, ..Budget::default() },
        ..Default::default()
    };
    assert!(c.derive(&p, &at(1, nodes)).is_ok(), "{nodes} shapes fit a budget of {nodes}");
    let f = c.derive(&p, &at(1, nodes - 1)).expect_err("one too many");
    assert_eq!(f.diagnostics[0].code.name(), "fnt::budget_shapes");
    // On two threads the answer is the same: a run that runs out of the shared budget is
    // derived again on one thread, so the limit is exact and the error the same bytes.
    assert!(c.derive(&p, &at(2, nodes)).is_ok(), "{nodes} shapes fit a budget of {nodes} on two threads");
    let g = c.derive(&p, &at(2, nodes - 1)).expect_err("one too many on two threads");
    assert_eq!(f.diagnostics, g.diagnostics);
}
