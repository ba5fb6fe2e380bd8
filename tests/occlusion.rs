//! Occlusion queries end to end: the snippets of `tests/snippets/queries/occlusion.fnt`
//! (touching houses, an L of wings, a label filter, nested boxes), the hidden-window
//! example, the city with a query on every window tile, the same `.glb` on any thread
//! count, and what the checker says of a query where it cannot be answered.

use crate::common;

use common::{fnt, temp, write};

#[test]
fn the_occlusion_snippets_pass() {
    let r = fnt(&["test", "tests/snippets/queries/occlusion.fnt"]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("test result: ok. 7 passed"), "{}", r.stdout);
}

#[test]
fn the_hidden_window_example_passes_its_tests() {
    let r = fnt(&["test", "examples/hidden_windows.fnt"]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("test result: ok. 2 passed"), "{}", r.stdout);
}

/// The city with `touches()` asked on every window tile: a variant of examples/city.fnt.
fn city_with_queries(query: &str) -> String {
    let city = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/city.fnt")).unwrap();
    let tile = "Tile --> split(x)";
    assert!(city.contains(tile), "the city's Tile rule changed");
    city.replace(tile, &format!("Tile --> case {query}: Hidden\n         else: split(x)"))
}

fn count(tree_stats: &str, rule: &str) -> Option<u64> {
    let line = tree_stats.lines().find(|l| l.split_whitespace().next() == Some(rule))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[test]
fn the_city_with_a_query_on_every_tile_is_the_same_on_any_thread_count() {
    let d = temp("city");
    let f = write(&d, "city.fnt", &city_with_queries("touches()"));
    let mut glbs = Vec::new();
    for t in ["1", "2", "4"] {
        let out = d.join(format!("c{t}.glb"));
        let r = fnt(&["build", &f, "-o", out.to_str().unwrap(), "--threads", t]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        glbs.push(std::fs::read(&out).unwrap());
    }
    assert!(glbs[0] == glbs[1] && glbs[1] == glbs[2], "the .glb differs between thread counts");
    // The houses stand apart (each on three quarters of its lot) and a tile only meets its
    // own house's roof along an edge: no tile is hidden.
    let r = fnt(&["tree", "--stats", &f]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(count(&r.stdout, "Window"), Some(26_880), "{}", r.stdout);
    assert_eq!(count(&r.stdout, "Hidden"), None, "{}", r.stdout);
}

#[test]
fn touching_houses_in_a_row_hide_their_shared_walls_on_any_thread_count() {
    // 30 x 30 lots, each house on its whole lot: every wall between two lots touches its
    // neighbour, the walls on the border of the grid do not. Enough lots to be shared out.
    let src = "@StartRule
City --> rect(300, 300) split(x) { { ~10: Row }* }
Row --> split(z) { { ~10: Lot }* }
Lot --> extrude(6) comp(f) { side: Wall | top: X | bottom: NIL }
Wall --> case touches(): Shared else: Outer
";
    let d = temp("row");
    let f = write(&d, "row.fnt", src);
    let mut outs = Vec::new();
    for t in ["1", "2", "4"] {
        let r = fnt(&["tree", "--stats", &f, "--threads", t]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        // 30 x 30 houses of 4 walls; on the border 4 x 30 walls face outwards.
        assert_eq!(count(&r.stdout, "Outer"), Some(120), "{}", r.stdout);
        assert_eq!(count(&r.stdout, "Shared"), Some(30 * 30 * 4 - 120), "{}", r.stdout);
        let out = d.join(format!("r{t}.glb"));
        let r = fnt(&["build", &f, "-o", out.to_str().unwrap(), "--threads", t]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        outs.push(std::fs::read(&out).unwrap());
    }
    assert!(outs[0] == outs[1] && outs[1] == outs[2], "the .glb differs between thread counts");
}

#[test]
fn a_label_picks_the_occluders() {
    // A house with a shed against its side: the wall behind the shed touches it, and
    // touches("Shed") finds only that one; touches("House") none (a house's own mass is
    // its ancestor, never its occluder).
    let src = "@StartRule
Site --> rect(20, 10) split(x) { 10: House | 4: split(z) { 4: Shed | ~1: NIL } | ~1: NIL }
House --> extrude(6) label(\"House\") comp(f) { side: Wall | top: X | bottom: NIL }
Shed --> extrude(3) label(\"Shed\") X
Wall --> case touches(\"Shed\"): ByShed
         case touches(\"House\"): ByHouse
         else: Free
";
    let d = temp("label");
    let f = write(&d, "label.fnt", src);
    let r = fnt(&["tree", "--stats", &f]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(count(&r.stdout, "ByShed"), Some(1), "{}", r.stdout);
    assert_eq!(count(&r.stdout, "ByHouse"), None, "{}", r.stdout);
    assert_eq!(count(&r.stdout, "Free"), Some(3), "{}", r.stdout);
}

#[test]
fn a_query_where_there_is_no_shape_is_an_error() {
    let d = temp("check");
    let cases = [
        ("const k = inside()\n@StartRule\nA --> X\n", "attrs and consts cannot read the shape"),
        ("attr a = touches(\"Mass\")\n@StartRule\nA --> X\n", "attrs and consts cannot read the shape"),
        ("@StartRule\nA --> X\ntest \"t\" { expect overlaps() }\n", "`overlaps` asks about the current shape"),
        ("@StartRule\nA --> case touches(1): X else: Y\n", "`touches` expects a label: a string"),
        ("@StartRule\nA --> case touches(\"a\", \"b\"): X else: Y\n", "touches"),
        ("@StartRule\nA --> s(inside(), 1, 1) X\n", "a boolean"),
        ("f(x) = overlaps()\nconst k = f(1)\n@StartRule\nA --> X\n", "`f` reads the shape"),
    ];
    for (i, (src, wanted)) in cases.iter().enumerate() {
        let f = write(&d, &format!("c{i}.fnt"), src);
        let r = fnt(&["check", &f]);
        assert_eq!(r.code, 1, "accepted: {src}");
        assert!(r.stderr.contains(wanted), "wanted {wanted:?} for {src:?} in\n{}", r.stderr);
        // `fnt build` refuses it too, with a diagnostic rather than a panic.
        let r = fnt(&["build", &f, "-o", d.join(format!("c{i}.glb")).to_str().unwrap()]);
        assert_eq!(r.code, 1, "{}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    }
    // In a rule and in a function it calls, a query is fine.
    let f = write(
        &d,
        "ok.fnt",
        "hidden(l) = inside() || overlaps(l)\n@StartRule\nA --> case hidden(\"Mass\"): X else: Y\n",
    );
    let r = fnt(&["check", &f]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

#[test]
fn an_occlusion_model_beyond_the_memory_budget_is_a_diagnostic() {
    // 40 000 closed boxes: under 8 MiB the first pass already stops (its tree does not
    // fit; the occluders' triangles, 72 bytes each, would not either), with a diagnostic.
    let src = "@StartRule
Lot --> rect(400, 400) split(x) { { ~2: Row }* }
Row --> split(z) { { ~2: Cell }* }
Cell --> s('0.5, 1, '0.5) i(\"box\") Box
Box --> case touches(): X else: Y
";
    let d = temp("memory");
    let f = write(&d, "m.fnt", src);
    let r = fnt(&["tree", "--stats", &f, "--max-memory", "8M"]);
    assert_eq!(r.code, 1, "{}{}", r.stdout, r.stderr);
    assert!(r.stderr.contains("fnt::budget_memory"), "{}", r.stderr);
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    let r = fnt(&["tree", "--stats", &f]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(count(&r.stdout, "Y"), Some(40_000), "{}", r.stdout);
}
