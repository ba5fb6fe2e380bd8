//! The command line as a user runs it: exit codes, diagnostics for bad input of
//! every kind, atomic output, JSON for tools.

use crate::common;

use common::{fnt, temp, write};

use std::path::Path;

#[test]
fn build_writes_a_glb_and_says_so() {
    let d = temp("build");
    let out = d.join("s.glb");
    let r = fnt(&["build", "rules/shadirvan.fnt", "--preset", "fatih", "-o", out.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stderr.contains("wrote"), "{}", r.stderr);
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(&bytes[..4], b"glTF");
}

#[test]
fn a_broken_rule_file_is_a_diagnostic_and_no_file() {
    let d = temp("broken");
    let f = write(&d, "broken.fnt", "@StartRule\nA --> extrude(3 B\n");
    let out = d.join("a.glb");
    let r = fnt(&["build", &f, "-o", out.to_str().unwrap()]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("fnt::parse") && r.stderr.contains("broken.fnt:2"), "{}", r.stderr);
    assert!(!out.exists(), "a failed build must not write a file");
}

#[test]
fn a_failed_build_keeps_the_earlier_file() {
    let d = temp("keep");
    let out = d.join("a.glb");
    std::fs::write(&out, b"earlier").unwrap();
    let f = write(&d, "runaway.fnt", "@StartRule\nA --> rect(1, 1) Tower\nTower --> t(0, 1, 0) Tower\n");
    let r = fnt(&["build", &f, "-o", out.to_str().unwrap()]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("deeper than 256 levels"), "{}", r.stderr);
    assert!(r.stderr.contains("Tower ×"), "the rule chain is named: {}", r.stderr);
    assert_eq!(std::fs::read(&out).unwrap(), b"earlier");
    let leftovers: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(leftovers.len(), 2, "no temporary files left: {leftovers:?}");
}

#[test]
fn a_shape_explosion_stops_at_the_budget() {
    let d = temp("explode");
    let f = write(&d, "boom.fnt", "@StartRule\nA --> rect(1000, 1) split(x) { { 0.001: B }* }\nB --> C D\n");
    let r = fnt(&["tree", &f, "--max-shapes", "10000"]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("more than 10000 shapes"), "{}", r.stderr);
}

#[test]
fn a_thread_count_past_the_most_is_refused_at_once() {
    // It used to start threads until the system ran out (minutes on the city).
    let d = temp("threads");
    let out = d.join("c.glb");
    for args in [
        vec!["build", "examples/city.fnt", "--threads", "1000000", "-o", out.to_str().unwrap()],
        vec!["tree", "examples/city.fnt", "--threads", "257", "--stats"],
        vec!["render", "examples/kiosk.fnt", "--threads", "99999", "-o", "/nonexistent/k.png"],
    ] {
        let r = fnt(&args);
        assert_eq!(r.code, 2, "{args:?}: {}", r.stderr);
        assert!(r.stderr.contains("at most 256 threads"), "{args:?}: {}", r.stderr);
    }
    assert!(!out.exists());
    let r = fnt(&["build", "examples/kiosk.fnt", "--threads", "256", "-o", out.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

#[test]
fn wrong_sets_are_refused_with_the_allowed_values() {
    let r = fnt(&["build", "rules/shadirvan.fnt", "--set", "pool_shape=hexagonn", "-o", "/nonexistent/x.glb"]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("allowed values") && r.stderr.contains("\"hexagon\""), "{}", r.stderr);
    let r = fnt(&["tree", "rules/shadirvan.fnt", "--set", "size=100"]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("within 3 to 30"), "{}", r.stderr);
    let r = fnt(&["tree", "rules/shadirvan.fnt", "--set", "colum_count=6"]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("did you mean `column_count`"), "{}", r.stderr);
    let r = fnt(&["tree", "rules/shadirvan.fnt", "--set", "size"]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("name=value"), "{}", r.stderr);
    let r = fnt(&["tree", "rules/shadirvan.fnt", "--preset", "fatihh"]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("did you mean `fatih`"), "{}", r.stderr);
}

#[test]
fn a_missing_asset_is_a_diagnostic() {
    let d = temp("asset");
    let f = write(&d, "a.fnt", "@StartRule\nA --> s(1, 1, 1) i(\"missing.glb\")\n");
    let r = fnt(&["build", &f, "-o", d.join("a.glb").to_str().unwrap()]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("asset `missing.glb` not found"), "{}", r.stderr);
}

#[test]
fn runtime_errors_point_at_their_span() {
    let d = temp("runtime");
    let f = write(&d, "div.fnt", "attr w = 0\n@StartRule\nA --> rect(4 / w, 1) B\n");
    let r = fnt(&["tree", &f]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("division by zero") && r.stderr.contains("div.fnt:3"), "{}", r.stderr);
    let f = write(&d, "neg.fnt", "@StartRule\nA --> rect(4, 1) s(-1, 1, 1) B\n");
    let r = fnt(&["tree", &f]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("negative"), "{}", r.stderr);
}

#[test]
fn check_reports_json_for_editors() {
    let d = temp("json");
    let f = write(&d, "j.fnt", "@StartRule\nA --> extrud(3) Colum\nColumn --> X\n");
    let r = fnt(&["check", &f, "--format", "json"]);
    assert_eq!(r.code, 1);
    let lines: Vec<serde_json::Value> = r.stdout.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert!(!lines.is_empty());
    for l in &lines {
        for key in ["file", "line", "column", "code", "severity", "message"] {
            assert!(l.get(key).is_some(), "{key} missing in {l}");
        }
    }
    assert!(lines.iter().any(|l| l["line"] == 2 && l["severity"] == "error"), "{}", r.stdout);
}

#[test]
fn tree_json_has_world_scopes() {
    let r = fnt(&["tree", "tests/snippets/eval/split_sizes.fnt", "--json"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(v["rule"], "Lot");
    let c = &v["children"][0];
    for key in ["rule", "label", "terminal", "scope", "children"] {
        assert!(c.get(key).is_some(), "{key}");
    }
    assert_eq!(c["scope"]["origin"], serde_json::json!([-5.0, 0.0, -2.0]));
    assert_eq!(c["scope"]["size"], serde_json::json!([2.0, 3.0, 4.0]));
    assert_eq!(c["scope"]["axes"][1], serde_json::json!([0.0, 1.0, 0.0]));
}

#[test]
fn params_lists_the_panel_and_presets() {
    let r = fnt(&["params", "rules/shadirvan.fnt", "--json"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    let attrs = v["attrs"].as_array().unwrap();
    let names: Vec<&str> = attrs.iter().map(|a| a["name"].as_str().unwrap()).collect();
    for want in [
        "arch_texture",
        "column_texture",
        "dome_texture",
        "sub_dome_texture",
        "pool_texture",
        "ground_texture",
        "seat_texture",
        "tap_texture",
        "arch_count",
        "column_count",
        "column_shape",
        "pool_shape",
        "dome_shape",
        "ground_shape",
        "pos_x",
        "size",
        "column_thickness",
        "pool_height",
    ] {
        assert!(names.contains(&want), "{want} missing from the panel");
    }
    let cc = attrs.iter().find(|a| a["name"] == "column_count").unwrap();
    assert_eq!(cc["enum"], serde_json::json!([4.0, 6.0, 8.0]));
    let presets: Vec<&str> = v["presets"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    for want in ["fatih", "ayasofya", "kursunlu", "merzifon", "user1_kursunlu", "user1_ayasofya", "user1_merzifon"] {
        assert!(presets.contains(&want), "{want}");
    }
    let text = fnt(&["params", "rules/shadirvan.fnt"]);
    assert!(text.stdout.contains("column_count") && text.stdout.contains("4 | 6 | 8"), "{}", text.stdout);
}

#[test]
fn params_follow_order_and_hidden() {
    let d = temp("params-order");
    let f = write(
        &d,
        "p.fnt",
        r#"attr loose = 1
@Group("Look") @Enum("a", "b")
attr look = "a"
@Group("Size") @Order(2) @Range(1, 10)
attr width = 4
@Group("Size") @Order(-1) @Description("how many")
attr count = 3
@Hidden
attr secret = 7

@StartRule
Lot --> s(width, 1, count) X
"#,
    );
    let r = fnt(&["params", &f, "--json"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    let names: Vec<&str> = v["attrs"].as_array().unwrap().iter().map(|a| a["name"].as_str().unwrap()).collect();
    // @Order first (lowest first), the rest in file order; a section sits where its first
    // attr falls, so Size (count, width) comes before General and Look.
    assert_eq!(names, ["count", "width", "loose", "secret", "look"]);
    assert_eq!(v["groups"], serde_json::json!(["Size", "General", "Look"]));
    let secret = &v["attrs"][3];
    assert_eq!((secret["hidden"].as_bool(), secret["default"].as_f64()), (Some(true), Some(7.0)));
    assert_eq!(v["attrs"][0]["order"], -1.0);
    assert_eq!(v["attrs"][0]["hidden"], false);
    // The text: the same order, the hidden attr left out (and counted).
    let t = fnt(&["params", &f]);
    assert_eq!(t.code, 0, "{}", t.stderr);
    let lines: Vec<&str> = t.stdout.lines().collect();
    let first_word = |l: &str| l.split_whitespace().next().unwrap_or("").to_string();
    let shown: Vec<String> =
        lines.iter().filter(|l| l.starts_with("  ") && !l.starts_with("   ")).map(|l| first_word(l)).collect();
    assert_eq!(shown, ["count", "width", "loose", "look"], "{}", t.stdout);
    let sections: Vec<&str> = lines.iter().copied().filter(|l| !l.is_empty() && !l.starts_with(' ')).collect();
    assert_eq!(sections[..3], ["Size", "General", "Look"], "{}", t.stdout);
    assert!(!t.stdout.contains("secret = ") && !t.stdout.contains("  secret"), "{}", t.stdout);
    assert!(t.stdout.contains("1 @Hidden attr not shown"), "{}", t.stdout);
    assert!(t.stdout.contains("how many"), "{}", t.stdout);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn garbage_input_never_panics() {
    let d = temp("garbage");
    let mut seed = 0x2545_F491_4F6C_DD1Du64;
    let shipped = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("rules/shadirvan.fnt")).unwrap();
    for i in 0..24 {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        let text: String = if i % 2 == 0 {
            (0..200).map(|k| (((seed >> (k % 56)) as u8) % 95 + 32) as char).collect()
        } else {
            let cut = (seed as usize) % shipped.len();
            let cut = (0..=cut).rev().find(|&c| shipped.is_char_boundary(c)).unwrap_or(0);
            shipped[..cut].to_string()
        };
        let f = write(&d, &format!("g{i}.fnt"), &text);
        for cmd in [vec!["check", f.as_str()], vec!["build", f.as_str(), "-o", d.join("g.glb").to_str().unwrap()]] {
            let r = fnt(&cmd);
            assert!(r.code == 0 || r.code == 1, "exit {} (a panic?) on {f}:\n{}", r.code, r.stderr);
            assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
        }
    }
}

#[test]
fn an_inserted_glb_asset_is_fitted_to_its_scope() {
    let d = temp("insert");
    let kiosk = d.join("kiosk.glb");
    let r = fnt(&["build", "examples/kiosk.fnt", "--textures", "none", "-o", kiosk.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let f =
        write(&d, "garden.fnt", "@StartRule\nGarden --> [ s(2, 3, 4) i(\"kiosk.glb\") color(\"#aa8866\") Kiosk ]\n");
    let out = d.join("garden.glb");
    let r = fnt(&["build", &f, "-o", out.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let g = gltf::Gltf::open(&out).unwrap();
    let node = g.nodes().find(|n| n.mesh().is_some()).expect("a node with the asset's mesh");
    assert_eq!(node.name(), Some("Kiosk"));
    let b = node.mesh().unwrap().primitives().next().unwrap().bounding_box();
    let size = [b.max[0] - b.min[0], b.max[1] - b.min[1], b.max[2] - b.min[2]];
    for (got, want) in size.iter().zip([2.0, 3.0, 4.0]) {
        assert!((got - want).abs() < 1e-3, "asset fitted to {size:?}, not 2 × 3 × 4");
    }
}
