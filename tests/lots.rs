//! `--lots`: GIS lots from GeoJSON, as a user runs them: the shipped district builds, a
//! lot's properties set its attrs, bad files and bad features get diagnostics that name
//! the feature, and the lots that can build still do.

use crate::common;
use common::fnt;
use std::path::{Path, PathBuf};

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fnt-lots-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A FeatureCollection of the given features (JSON text each).
fn collection(features: &[String]) -> String {
    format!(r#"{{"type": "FeatureCollection", "features": [{}]}}"#, features.join(","))
}

/// A Polygon feature from metre offsets about 41°N 29°E (about 1.11 × 10⁻⁵ ° a metre).
fn feature(id: &str, ring: &[(f64, f64)], props: &str) -> String {
    let mut pts: Vec<String> =
        ring.iter().map(|(x, y)| format!("[{}, {}]", 29.0 + x / 84_000.0, 41.0 + y / 111_000.0)).collect();
    pts.push(pts[0].clone());
    format!(
        r#"{{"type": "Feature", "id": "{id}", "properties": {props}, "geometry": {{"type": "Polygon", "coordinates": [[{}]]}}}}"#,
        pts.join(", ")
    )
}

const SQUARE: &[(f64, f64)] = &[(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)];

fn rules(dir: &Path) -> PathBuf {
    let p = dir.join("house.fnt");
    std::fs::write(&p, "@Range(1, 10)\nattr floors = 2\n\n@StartRule\nLot --> extrude(floors * 3) Mass\n").unwrap();
    p
}

/// Diagnostics as one line each (miette wraps long messages).
fn flat(stderr: &str) -> String {
    stderr.replace("\n  │ ", " ")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn the_district_builds_with_a_node_per_lot() {
    let dir = temp("district");
    let out = dir.join("district.glb");
    let r = fnt(&["build", "examples/district.fnt", "--lots", "examples/lots.geojson", "-o", s(&out)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let g = gltf::Gltf::open(&out).unwrap();
    let roots: Vec<String> =
        g.scenes().next().unwrap().nodes().map(|n| n.name().unwrap_or_default().to_string()).collect();
    assert_eq!(roots, ["A1", "A2", "A3", "A4", "B1", "B2", "B3", "B4", "G1", "C1"]);
    // The same model for any thread count.
    let again = dir.join("again.glb");
    let r =
        fnt(&["build", "examples/district.fnt", "--lots", "examples/lots.geojson", "--threads", "1", "-o", s(&again)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&again).unwrap());
}

/// The tree of each lot, from `fnt tree --lots --json`.
fn lot_trees(rules: &str, lots: &str, extra: &[&str]) -> Vec<(String, serde_json::Value)> {
    let mut args = vec!["tree", rules, "--lots", lots, "--json"];
    args.extend(extra);
    let r = fnt(&args);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    v["lots"].as_array().unwrap().iter().map(|l| (l["lot"].as_str().unwrap().to_string(), l["tree"].clone())).collect()
}

#[test]
fn properties_set_attrs_and_lots_stand_where_the_file_puts_them() {
    let trees = lot_trees("examples/district.fnt", "examples/lots.geojson", &[]);
    // A3 has `floors: 4`, A1 `floors: 2`, C1 no properties (the default, 2); storeys 3.1 m.
    let height = |name: &str| {
        let t = &trees.iter().find(|(n, _)| n.contains(name)).unwrap().1;
        t["scope"]["size"][1].as_f64().unwrap()
    };
    assert!((height("\"A3\"") - 12.4).abs() < 1e-3, "{}", height("\"A3\""));
    assert!((height("\"A1\"") - 6.2).abs() < 1e-3);
    assert!((height("\"C1\"") - 6.2).abs() < 1e-3);
    // The B block lies 64 m east of the A block (+x), and B3 34 m north
    // (-z) of B1.
    let origin = |name: &str| {
        let t = &trees.iter().find(|(n, _)| n.contains(name)).unwrap().1;
        let o = &t["scope"]["origin"];
        (o[0].as_f64().unwrap(), o[2].as_f64().unwrap())
    };
    assert!(origin("\"B1\"").0 > origin("\"A1\"").0 + 60.0);
    assert!(origin("\"B3\"").1 < origin("\"B1\"").1 - 20.0);
}

#[test]
fn params_lists_what_each_lot_sets() {
    let r = fnt(&["params", "examples/district.fnt", "--lots", "examples/lots.geojson"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("feature 2 (id \"A3\"): floors = 4, use = \"house\""), "{}", r.stdout);
    assert!(r.stdout.contains("feature 9 (id \"C1\"): the defaults"), "{}", r.stdout);
    let r = fnt(&["params", "examples/district.fnt", "--lots", "examples/lots.geojson", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(v["lots"][8]["attrs"]["use"], "garden");
    assert!(v["attrs"].as_array().unwrap().iter().any(|a| a["name"] == "floors"));
}

#[test]
fn a_bad_lot_fails_alone_and_is_named() {
    let dir = temp("bad-lot");
    let rules = rules(&dir);
    let bowtie = [(0.0, 0.0), (10.0, 10.0), (10.0, 0.0), (0.0, 10.0)];
    let fc = collection(&[
        feature("ok1", SQUARE, r#"{"floors": 3}"#),
        feature("bowtie", &bowtie, "{}"),
        feature("words", SQUARE, r#"{"floors": "four"}"#),
        feature("tall", SQUARE, r#"{"floors": 40}"#),
        r#"{"type": "Feature", "id": "pt", "properties": {}, "geometry": {"type": "Point", "coordinates": [29, 41]}}"#
            .to_string(),
        r#"{"type": "Feature", "properties": {}, "geometry": null}"#.to_string(),
        r#"{"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": []}}"#.to_string(),
        feature("ok2", SQUARE, r#"{"floors": null, "colour": "red"}"#),
    ]);
    let lots = dir.join("lots.geojson");
    std::fs::write(&lots, fc).unwrap();
    let out = dir.join("m.glb");
    let r = fnt(&["build", s(&rules), "--lots", s(&lots), "-o", s(&out)]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    for expected in [
        "feature 1 (id \"bowtie\"): the outer ring crosses itself",
        "feature 2 (id \"words\"): the property `floors` is a string (\"four\"), but the attr `floors` is a number",
        "feature 3 (id \"tall\"): `floors` must be within 1 to 10, got 40",
        "feature 4 (id \"pt\"): is a Point, not a Polygon or MultiPolygon",
        "feature 5: has no geometry",
        "feature 6: has an empty geometry",
        "6 of 8 lots",
    ] {
        assert!(flat(&r.stderr).contains(expected), "missing {expected:?} in\n{}", r.stderr);
    }
    // The two good lots were built, each as a node.
    let g = gltf::Gltf::open(&out).unwrap();
    let roots: Vec<String> =
        g.scenes().next().unwrap().nodes().map(|n| n.name().unwrap_or_default().to_string()).collect();
    assert_eq!(roots, ["ok1", "ok2"]);
}

#[test]
fn files_that_are_not_lots_are_refused_and_nothing_is_written() {
    let dir = temp("bad-file");
    let rules = rules(&dir);
    let out = dir.join("m.glb");
    let cases: &[(&str, &str)] = &[
        (
            "{\"type\": \"Feature\", \"properties\": {}, \"geometry\": null}",
            "is a single Feature, not a FeatureCollection",
        ),
        ("{\"type\": \"FeatureCollection\", \"features\": [", "is not GeoJSON"),
        ("[1, 2, 3]", "is not GeoJSON"),
        ("\u{0}\u{1}binary", "is not GeoJSON"),
        ("{\"type\": \"FeatureCollection\", \"features\": []}", "no lot of"),
        (&collection(&[feature("bad", &[(0.0, 0.0), (1.0, 0.0)], "{}")]), "fewer than three distinct points"),
    ];
    for (i, (text, expected)) in cases.iter().enumerate() {
        let lots = dir.join(format!("lots{i}.geojson"));
        std::fs::write(&lots, text).unwrap();
        let r = fnt(&["build", s(&rules), "--lots", s(&lots), "-o", s(&out)]);
        assert_eq!(r.code, 1, "case {i}: {}", r.stderr);
        assert!(flat(&r.stderr).contains(expected), "case {i}: missing {expected:?} in\n{}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
        assert!(!out.exists(), "case {i} wrote a model");
    }
    // A missing file, and one over --max-read-bytes.
    let r = fnt(&["build", s(&rules), "--lots", s(&dir.join("nope.geojson")), "-o", s(&out)]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("cannot read the lots file"), "{}", r.stderr);
    let big = dir.join("big.geojson");
    std::fs::write(&big, collection(&vec![feature("x", SQUARE, "{}"); 200])).unwrap();
    let r = fnt(&["build", s(&rules), "--lots", s(&big), "--max-read-bytes", "4096", "-o", s(&out)]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("cannot read the lots file") && r.stderr.contains("4096"), "{}", r.stderr);
    assert!(!out.exists());
}

#[test]
fn projected_coordinates_need_the_flag_and_then_build() {
    let dir = temp("metres");
    let rules = rules(&dir);
    // UTM-like metres: 500 km east, 4 500 km north.
    let ring = "[[500000, 4500000], [500020, 4500000], [500020, 4500010], [500000, 4500010], [500000, 4500000]]";
    let fc = collection(&[format!(
        r#"{{"type": "Feature", "properties": {{}}, "geometry": {{"type": "Polygon", "coordinates": [{ring}]}}}}"#
    )]);
    let lots = dir.join("utm.geojson");
    std::fs::write(&lots, fc).unwrap();
    let r = fnt(&["tree", s(&rules), "--lots", s(&lots)]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("--lots-crs metres"), "{}", r.stderr);
    let trees = lot_trees(s(&rules), s(&lots), &["--lots-crs", "metres"]);
    let scope = &trees[0].1["scope"];
    // 20 × 10 m, centred on the origin (x east, z south).
    assert!((scope["size"][0].as_f64().unwrap() - 20.0).abs() < 1e-4);
    assert!((scope["size"][2].as_f64().unwrap() - 10.0).abs() < 1e-4);
    assert!((scope["origin"][0].as_f64().unwrap() + 10.0).abs() < 1e-4);
    assert!((scope["origin"][2].as_f64().unwrap() + 5.0).abs() < 1e-4);
}

#[test]
fn holes_and_multipolygons_are_lots() {
    let dir = temp("holes");
    let rules = rules(&dir);
    let deg = |x: f64, y: f64| format!("[{}, {}]", 29.0 + x / 84_000.0, 41.0 + y / 111_000.0);
    let ring = |pts: &[(f64, f64)]| {
        let mut v: Vec<String> = pts.iter().map(|&(x, y)| deg(x, y)).collect();
        v.push(v[0].clone());
        format!("[{}]", v.join(", "))
    };
    let outer = ring(&[(0.0, 0.0), (30.0, 0.0), (30.0, 30.0), (0.0, 30.0)]);
    let hole = ring(&[(10.0, 10.0), (10.0, 20.0), (20.0, 20.0), (20.0, 10.0)]);
    let far = ring(&[(100.0, 0.0), (110.0, 0.0), (110.0, 10.0), (100.0, 10.0)]);
    let fc = collection(&[
        format!(
            r#"{{"type": "Feature", "id": 7, "properties": {{}}, "geometry": {{"type": "Polygon", "coordinates": [{outer}, {hole}]}}}}"#
        ),
        format!(
            r#"{{"type": "Feature", "properties": {{"floors": 1}}, "geometry": {{"type": "MultiPolygon", "coordinates": [[{outer}], [{far}]]}}}}"#
        ),
    ]);
    let lots = dir.join("lots.geojson");
    std::fs::write(&lots, fc).unwrap();
    let out = dir.join("m.glb");
    let r = fnt(&["build", s(&rules), "--lots", s(&lots), "-o", s(&out)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let g = gltf::Gltf::open(&out).unwrap();
    let roots: Vec<String> =
        g.scenes().next().unwrap().nodes().map(|n| n.name().unwrap_or_default().to_string()).collect();
    assert_eq!(roots, ["7", "lot_1_0", "lot_1_1"]);
    let r = fnt(&["tree", s(&rules), "--lots", s(&lots)]);
    assert!(r.stdout.contains("# feature 1, polygon 1"), "{}", r.stdout);
    // A hole outside its polygon is refused.
    let stray = ring(&[(50.0, 50.0), (50.0, 60.0), (60.0, 60.0), (60.0, 50.0)]);
    let fc = collection(&[format!(
        r#"{{"type": "Feature", "properties": {{}}, "geometry": {{"type": "Polygon", "coordinates": [{outer}, {stray}]}}}}"#
    )]);
    std::fs::write(&lots, fc).unwrap();
    let r = fnt(&["build", s(&rules), "--lots", s(&lots), "-o", s(&out)]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("hole 1 lies outside the outer ring"), "{}", r.stderr);
}

#[test]
fn the_lots_flags_are_explained() {
    let r = fnt(&["build", "--help"]);
    assert!(r.stdout.contains("--lots <FILE>") && r.stdout.contains("--lots-crs <CRS>"), "{}", r.stdout);
    // --lots-crs alone is a usage error.
    let r = fnt(&["build", "examples/kiosk.fnt", "--lots-crs", "metres"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
}

#[test]
fn a_model_with_nothing_in_it_is_written_with_a_warning() {
    let dir = temp("empty");
    let rules = dir.join("empty.fnt");
    std::fs::write(&rules, "@StartRule\nLot --> extrude(10) Mass\n").unwrap();
    let out = dir.join("m.glb");
    let r = fnt(&["build", s(&rules), "-o", s(&out)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stderr.contains("fnt::empty_model") && flat(&r.stderr).contains("--lots"), "{}", r.stderr);
    assert!(out.exists());
    // With a footprint there is no warning.
    std::fs::write(&rules, "@StartRule\nLot --> rect(10, 10) extrude(10) Mass\n").unwrap();
    let r = fnt(&["build", s(&rules), "-o", s(&out)]);
    assert!(!r.stderr.contains("empty_model"), "{}", r.stderr);
}
