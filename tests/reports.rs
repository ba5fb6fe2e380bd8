//! `report(name, value)` end to end: the `--report` file of `fnt build` and `fnt tree`
//! (its shape, its bytes for any thread count, summed over lots), `report(…)` read in
//! test blocks, and bad input (a non-string name, a wrong file name, a missing folder).

use crate::common;

use common::{fnt, temp, write};
use std::path::Path;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

/// 40 × 40 cells, so the derivation is shared out (past 128 pending shapes), each
/// reporting a random value: a sum that depends on the order of addition would show.
const GRID: &str = "@StartRule
Lot --> rect(40, 40) split(x) { ~1: Row }*
Row --> split(z) { ~1: Cell }*
Cell --> report(\"cells\", 1) report(\"noise\", rand(0, 1) / 3) report(\"area\", scope.sx * scope.sz) Fate
Fate --> case rand() < 0.5: [ report(\"kept\", 1) ] NIL
         else: X
";

#[test]
fn the_report_file_has_count_sum_mean_min_max_per_name() {
    let d = temp("shape");
    let f = write(&d, "grid.fnt", GRID);
    let out = d.join("r.json");
    let r = fnt(&["build", &f, "-o", s(&d.join("g.glb")), "--report", s(&out)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let j = read_json(&out);
    let names: Vec<&String> = j.as_object().unwrap().keys().collect();
    assert_eq!(names, ["area", "cells", "kept", "noise"]);
    let cells = &j["cells"];
    assert_eq!(cells["count"], 1600);
    assert_eq!(cells["sum"], 1600.0);
    assert_eq!(
        (cells["mean"].as_f64(), cells["min"].as_f64(), cells["max"].as_f64()),
        (Some(1.0), Some(1.0), Some(1.0))
    );
    // Shapes removed by NIL keep their reports (as in CGA): every cell reported its area.
    assert!((j["area"]["sum"].as_f64().unwrap() - 1600.0).abs() < 1e-3, "{j}");
    // … and a `[ ]` branch reports too: about half the cells took it.
    let kept = j["kept"]["count"].as_u64().unwrap();
    assert!((500..1100).contains(&kept), "{kept}");
    let noise = &j["noise"];
    let mean = noise["sum"].as_f64().unwrap() / 1600.0;
    assert_eq!(noise["mean"].as_f64().unwrap(), mean);
    assert!(noise["min"].as_f64().unwrap() >= 0.0 && noise["max"].as_f64().unwrap() <= 1.0 / 3.0);
}

#[test]
fn the_report_is_the_same_bytes_for_any_thread_count_and_from_tree() {
    let d = temp("threads");
    let f = write(&d, "grid.fnt", GRID);
    let mut files = Vec::new();
    for t in ["1", "2", "4"] {
        let out = d.join(format!("b{t}.json"));
        let r = fnt(&["build", &f, "-o", s(&d.join("g.glb")), "--threads", t, "--seed", "3", "--report", s(&out)]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        files.push(std::fs::read(&out).unwrap());
        let out = d.join(format!("t{t}.json"));
        let r = fnt(&["tree", &f, "--threads", t, "--seed", "3", "--report", s(&out)]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        files.push(std::fs::read(&out).unwrap());
    }
    assert!(files.iter().all(|b| *b == files[0]), "reports differ between thread counts or commands");
    let other = d.join("seed4.json");
    fnt(&["tree", &f, "--seed", "4", "--report", s(&other)]);
    assert_ne!(std::fs::read(&other).unwrap(), files[0], "the seed changes the random values reported");
}

#[test]
fn with_lots_the_reports_are_summed_over_the_lots() {
    let d = temp("lots");
    let f = write(&d, "lot.fnt", "@StartRule\nLot --> report(\"lots\", 1) report(\"area\", scope.sx * scope.sz) X\n");
    let square = |x: f64, w: f64| {
        format!(
        "{{\"type\":\"Feature\",\"properties\":{{}},\"geometry\":{{\"type\":\"Polygon\",\"coordinates\":[[[{x},0],[{},0],[{},{w}],[{x},{w}],[{x},0]]]}}}}",
        x + w,
        x + w
    )
    };
    let lots = format!("{{\"type\":\"FeatureCollection\",\"features\":[{},{}]}}", square(0.0, 10.0), square(20.0, 5.0));
    let g = write(&d, "lots.geojson", &lots);
    let out = d.join("r.json");
    let r = fnt(&["tree", &f, "--lots", &g, "--lots-crs", "metres", "--report", s(&out)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let j = read_json(&out);
    assert_eq!(j["lots"]["count"], 2);
    assert!((j["area"]["sum"].as_f64().unwrap() - 125.0).abs() < 1e-3, "{j}");
    assert!((j["area"]["max"].as_f64().unwrap() - 100.0).abs() < 1e-3, "{j}");
}

#[test]
fn a_wrong_report_name_fails_before_any_work_and_writes_nothing() {
    let d = temp("name");
    let f = write(&d, "grid.fnt", GRID);
    let glb = d.join("g.glb");
    for bad in ["r.glb", "report", ".json"] {
        let r = fnt(&["build", &f, "-o", s(&glb), "--report", s(&d.join(bad))]);
        assert_eq!(r.code, 1, "{bad}: {}", r.stderr);
        assert!(r.stderr.contains("fnt::output") && r.stderr.contains("must end in .json"), "{}", r.stderr);
        assert!(!glb.exists(), "the name is checked before the build");
    }
    let r = fnt(&["tree", &f, "--report", s(&d.join("r.txt"))]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("must end in .json"), "{}", r.stderr);
}

#[test]
fn a_report_into_a_missing_folder_is_an_io_error_and_no_file() {
    let d = temp("missing");
    let f = write(&d, "grid.fnt", GRID);
    let out = d.join("no/such/dir/r.json");
    let r = fnt(&["tree", &f, "--report", s(&out)]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("fnt::io") && r.stderr.contains("cannot write"), "{}", r.stderr);
    assert!(!out.exists());
    // A failed write keeps the file that was there, and leaves no temporary file.
    let keep = d.join("keep.json");
    std::fs::write(&keep, b"earlier").unwrap();
    let broken = write(&d, "broken.fnt", "@StartRule\nA --> report(\"a\", 1 / 0) X\n");
    let r = fnt(&["tree", &broken, "--report", s(&keep)]);
    assert_eq!(r.code, 1);
    assert_eq!(std::fs::read(&keep).unwrap(), b"earlier");
    let names: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 3, "no temporary files: {names:?}");
}

#[test]
fn a_report_needs_a_string_name_and_a_number() {
    let d = temp("types");
    let f = write(&d, "bad.fnt", "@StartRule\nA --> rect(1, 1) report(3, 1) report(\"b\", \"x\") X\n");
    let r = fnt(&["check", &f]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("`report` expects a string, but this is a number"), "{}", r.stderr);
    assert!(r.stderr.contains("`report` expects a number, but this is a string"), "{}", r.stderr);
    // A name computed at run time is checked when it runs.
    let f = write(&d, "late.fnt", "attr n = 2\n@StartRule\nA --> rect(1, 1) report(case n > 1: 5 else: \"a\", 1) X\n");
    let r = fnt(&["tree", &f]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("report") && r.stderr.contains("string"), "{}", r.stderr);
}

#[test]
fn tests_read_reports() {
    let d = temp("tests");
    let f = write(
        &d,
        "t.fnt",
        "@StartRule\nFacade --> split(x) { ~2: Window }*\nWindow --> report(\"windows\", 1) X\n\
         test \"five\" { start Facade on face(10, 3)  expect report(\"windows\").count == 5  \
         expect report(\"windows\").sum == 5  expect report(\"none\").count == 0 }\n",
    );
    let r = fnt(&["test", &f]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    // Outside a test, and without a statistic, `report(…)` cannot be read.
    let f = write(&d, "outside.fnt", "const k = report(\"w\").count\n@StartRule\nA --> s(k, 1, 1) X\n");
    let r = fnt(&["check", &f]);
    assert!(r.stderr.contains("can only be used inside a `test` block"), "{}", r.stderr);
    let f = write(&d, "bare.fnt", "@StartRule\nA --> X\ntest \"t\" { expect report(\"w\") == 1 }\n");
    let r = fnt(&["check", &f]);
    assert!(r.stderr.contains("compares a report with a number"), "{}", r.stderr);
}

/// `geometry.*` and `scope.rx/ry/rz/elevation` on every kind of geometry: the test
/// blocks of `tests/snippets/queries/geometry.fnt`, which read the values through reports.
#[test]
fn geometry_queries_on_every_kind_of_geometry() {
    let r = fnt(&["test", "tests/snippets/queries/geometry.fnt"]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("test result: ok. 15 passed"), "{}", r.stdout);
}

#[test]
fn geometry_queries_are_checked() {
    let d = temp("geometry");
    let f = write(
        &d,
        "bad.fnt",
        "@StartRule\nA --> rect(1, 1) s(geometry.nFaces, geometry.volume, geometry.area(roof)) \
         s(geometry.n_faces(top), 1, 1) X\nconst k = geometry.height\n",
    );
    let r = fnt(&["check", &f]);
    assert_eq!(r.code, 1);
    for wanted in [
        "CGA's `geometry.nFaces` is `geometry.n_faces` in fnt",
        "`geometry` has no query `volume`",
        "`geometry.area` takes one face selector",
        "`geometry.n_faces` takes no argument",
        "`geometry.height` reads the current shape",
    ] {
        assert!(r.stderr.contains(wanted), "wanted {wanted:?} in\n{}", r.stderr);
    }
    // A parameter or an import named `geometry` is that, not the query.
    let f = write(&d, "own.fnt", "@StartRule\nA --> B(2)\nB(geometry) --> s(geometry, 1, 1) X\n");
    let r = fnt(&["check", &f]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    // `is_closed` is a boolean; the others are numbers.
    let f = write(&d, "types.fnt", "@StartRule\nA --> rect(1, 1) s(geometry.is_closed, 1, 1) X\n");
    let r = fnt(&["check", &f]);
    assert!(r.stderr.contains("a boolean"), "{}", r.stderr);
}

#[test]
fn a_query_in_a_split_piece_reads_the_piece_and_threads_agree() {
    let d = temp("pieces");
    let f = write(
        &d,
        "p.fnt",
        "@StartRule\nLot --> rect(40, 40) split(x) { ~1: Row }*\nRow --> split(z) { ~1: Cell }*\n\
         Cell --> extrude(rand(1, 3)) r(0, rand(0, 90), 0) report(\"area\", geometry.area(side)) \
         report(\"ry\", scope.ry) X\n",
    );
    let mut files = Vec::new();
    for t in ["1", "2"] {
        let out = d.join(format!("r{t}.json"));
        let r = fnt(&["tree", &f, "--threads", t, "--report", s(&out)]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        files.push(std::fs::read(&out).unwrap());
    }
    assert_eq!(files[0], files[1]);
    let j: serde_json::Value = serde_json::from_slice(&files[0]).unwrap();
    // 1600 cells of 1 x 1, 1 to 3 high: side area 4 h.
    let mean = j["area"]["mean"].as_f64().unwrap();
    assert!((7.0..9.0).contains(&mean), "{j}");
    assert!(j["ry"]["min"].as_f64().unwrap() >= 0.0 && j["ry"]["max"].as_f64().unwrap() <= 90.0, "{j}");
}
