//! CGA parity as a CityEngine user meets it: CGA's spellings get help that shows fnt's,
//! silent surprises are warnings, façade rules can be tested on a face, and a shape
//! deleted after making children still counts.

use crate::common;
use common::fnt;
use std::path::PathBuf;

fn file(name: &str, text: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fnt-cga-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// `fnt check` on a start rule with `body`: (exit code, diagnostics on one line each).
fn check(name: &str, body: &str) -> (i32, String) {
    check_file(name, &format!("@StartRule\nLot --> {body}\n\nA(i) --> X\n"))
}

#[test]
fn cga_spellings_get_fnt_spellings() {
    for (body, wanted) in [
        ("rect(10, 10) roofHip(30)", "CGA's `roofHip` is `roof_hip(angle [, overhang])` in fnt"),
        ("rect(10, 10) roofGable(30)", "`roof_gable(angle [, overhang_x, overhang_y])`"),
        ("rect(10, 10) roofShed(30)", "`roof_shed(angle [, edge_index])`"),
        ("rect(10, 10) roofPyramid(30)", "`roof_pyramid(angle)`"),
        ("rect(10, 10) innerRectangle(scope) X", "is `inner_rect()` in fnt"),
        ("rect(10, 10) split(x) { ~2: A(split.index) }", "CGA's `split.index` is `index` in fnt"),
        ("rect(10, 10) extrude(3) comp(f) { side: A(comp.total) }", "CGA's `comp.total` is `count` in fnt"),
        ("rect(10, 10) s(geometry.nFaces, 1, 1) X", "CGA's `geometry.nFaces` is `geometry.n_faces` in fnt"),
        ("rect(10, 10) s(geometry.volume(), 1, 1) X", "fnt's geometry queries are `geometry.area(["),
        ("primitiveCube() X", "is `i(\"box\")` in fnt"),
    ] {
        let (code, err) = check("spelling.fnt", body);
        assert_eq!(code, 1, "{body}: {err}");
        assert!(err.contains(wanted), "{body}: wanted {wanted:?} in\n{err}");
    }
    // CGA's `geometry.area()`, `scope.ry` and `scope.elevation` are fnt's too.
    let (code, err) = check("geometry.fnt", "rect(10, 10) s(geometry.area() + scope.ry + scope.elevation, 1, 1) X");
    assert_eq!(code, 0, "{err}");
    // CGA's `report` is fnt's too (not a misspelt `repeat`).
    let (code, err) = check("report.fnt", "rect(10, 10) report(\"area\", 3) X");
    assert!(code == 0 && !err.contains("repeat"), "{err}");
    // A rule file's own names win over the CGA table.
    let p = file("own.fnt", "attr split = 3\n\n@StartRule\nLot --> roofHip\n\nroofHip --> rect(split, 1) X\n");
    let r = fnt(&["check", p.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

#[test]
fn a_center_that_moves_nothing_is_a_warning() {
    let p = file("center.fnt", "@StartRule\nLot --> rect(10, 10) A\n\nA --> center(xz) extrude(2) X\n");
    let out = p.with_extension("glb");
    let r = fnt(&["build", p.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stderr.contains("fnt::no_effect") && r.stderr.contains("center(xz) moves nothing here"), "{}", r.stderr);
    // After a size change it does move the shape: no warning.
    let p = file("center2.fnt", "@StartRule\nLot --> rect(10, 10) s('0.5, '1, '0.5) center(xz) extrude(2) X\n");
    let r = fnt(&["build", p.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(!r.stderr.contains("no_effect"), "{}", r.stderr);
}

#[test]
fn facades_are_tested_on_a_face_and_deleted_parents_count() {
    let p = file(
        "facade.fnt",
        r#"@StartRule
Lot --> rect(10, 10) extrude(9) comp(f) { side: Facade | top: Entrance }

Facade --> split(y) { { ~3: Floor }* }

Floor --> split(x) { { ~2.5: Tile }* }

Tile --> split(x) { ~1: Wall | 1.2: Window | ~1: Wall }

Entrance --> [ t(0, 0, 1) Door ] NIL

test "a facade alone" {
  start Facade on face(10, 9)
  expect count(Floor) == 3
  expect count(Window) == 12
  expect bbox(Window).max.y <= 9
  expect bbox(Window).min.z >= 0
  expect bbox(Window).max.z <= 0
  expect all(Window, geometry == "polygon")
}

test "a deleted shape that made children counts" {
  expect count(Entrance) == 1
  expect count(Door) == 1
}
"#,
    );
    let r = fnt(&["test", p.to_str().unwrap()]);
    assert!(r.stdout.contains("a facade alone ... ok"), "{}{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("a deleted shape that made children counts ... ok"), "{}{}", r.stdout, r.stderr);
    assert_eq!(r.code, 0);
    let bad = file("face1.fnt", "@StartRule\nLot --> X\n\ntest \"one size\" {\n  start Lot on face(10)\n}\n");
    let r = fnt(&["check", bad.to_str().unwrap()]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("write it as `face(w, h)`"), "{}", r.stderr);
}

/// `fnt check` on a whole file: (exit code, diagnostics on one line each).
fn check_file(name: &str, text: &str) -> (i32, String) {
    let p = file(name, text);
    let r = fnt(&["check", p.to_str().unwrap()]);
    (r.code, r.stderr.replace("\n  │ ", " ").replace("\n        ", " "))
}

#[test]
fn cga_syntax_gets_help_or_works() {
    for (text, wanted) in [
        ("@Range(min=1, max=10)\nattr a = 3\n@StartRule\nLot --> rect(a, a) X\n", "`@Range(1, 10)`"),
        ("attr p = 30\n@StartRule\nLot --> p%: A else: B\n", "`(p)%: A  else: B`"),
        ("attr a = [1, 2, 3]\n@StartRule\nLot --> rect(1, 1) X\n", "`@Enum(1, 2, 3) attr a = 1`"),
        ("@StartRule\nLot --> rect(9, 9) extrude(5) comp(f) { side = Wall }\n", "CGA's merge form"),
    ] {
        let (code, err) = check_file("syntax.fnt", text);
        assert_eq!(code, 1, "{text}: {err}");
        assert!(err.contains(wanted), "{text}: wanted {wanted:?} in\n{err}");
    }
    // CGA's repeat spelling: a block followed by `*` repeats all its entries.
    let p = file("repeat.fnt", "@StartRule\nLot --> rect(10, 10) split(x) { ~2: Tile | 1: Gap }*\n\ntest \"cga\" {\n  expect count(Tile) == 3\n  expect count(Gap) == 3\n}\n");
    let r = fnt(&["test", p.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    let q = file("repeat2.fnt", "@StartRule\nLot --> rect(10, 10) split(x) { { ~2: Tile | 1: Gap }* }\n");
    let a = fnt(&["tree", p.to_str().unwrap()]);
    let b = fnt(&["tree", q.to_str().unwrap()]);
    assert_eq!(a.stdout, b.stdout);
    // `fnt fmt` writes it the fnt way; comp cannot repeat.
    let r = fnt(&["fmt", "--check", p.to_str().unwrap()]);
    assert!(r.stdout.contains("{ { ~2: Tile | 1: Gap }* }"), "{}", r.stdout);
    let (code, err) = check_file("comp.fnt", "@StartRule\nLot --> rect(9, 9) extrude(3) comp(f) { side: Wall }*\n");
    assert_eq!(code, 1);
    assert!(err.contains("`comp` cannot repeat entries"), "{err}");
}

#[test]
fn a_hip_roof_over_a_courtyard_is_refused_not_drawn_over_it() {
    let (code, _) = check_file("hip.fnt", "@StartRule\nLot --> rect(20, 20) subtract(\"rect\", 8, 8) roof_hip(30) X\n");
    assert_eq!(code, 0, "check cannot know the holes");
    let p = file("hip.fnt", "@StartRule\nLot --> rect(20, 20) subtract(\"rect\", 8, 8) roof_hip(30) X\n");
    let out = p.with_extension("glb");
    let r = fnt(&["build", p.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("cannot roof a footprint with holes"), "{}", r.stderr);
}

#[test]
fn a_branch_that_makes_nothing_and_a_selector_that_selects_nothing_are_warnings() {
    let (code, err) = check_file(
        "branch.fnt",
        "@StartRule\nLot --> rect(9, 9) [ t(0, 3, 0) i(\"sphere\") ] [ print(1) ] [ extrude(1) Mass ] Base\n",
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(err.matches("this branch makes nothing").count(), 1, "{err}");
    assert!(err.contains("fnt::no_effect") && err.contains("end it with a successor"), "{err}");
    let (code, err) = check_file(
        "selectors.fnt",
        "@StartRule\nLot --> rect(9, 9) extrude(3) comp(f) { side: Wall | front: Door | top: Roof | top: Roof2 | all: Rest | bottom: NIL }\n",
    );
    assert_eq!(code, 0, "{err}");
    for dead in ["`front` selects nothing here", "`top` selects nothing here", "`bottom` selects nothing here"] {
        assert!(err.contains(dead), "{dead} missing in\n{err}");
    }
    assert!(!err.contains("`side` selects nothing") && !err.contains("`all` selects nothing"), "{err}");
    // The narrower selector first is fine.
    let (_, err) = check_file(
        "ok.fnt",
        "@StartRule\nLot --> rect(9, 9) extrude(3) comp(f) { front: Door | side: Wall | all: Rest }\n",
    );
    assert!(!err.contains("selects nothing"), "{err}");
}
