//! Where `fnt check` and `fnt build`/`fnt test` once disagreed (issue 11): each case runs
//! both on the same file, as a user would, and asserts that they agree with the
//! documented behaviour (docs/language.md).

use crate::common;

use common::{fnt, temp, write, Run};

/// `fnt check` and `fnt test` on `text`: (check, test).
fn check_and_test(name: &str, text: &str) -> (Run, Run) {
    let d = temp(name);
    let f = write(&d, &format!("{name}.fnt"), text);
    (fnt(&["check", &f]), fnt(&["test", &f]))
}

/// `fnt check` and `fnt build` on `text`: (check, build).
fn check_and_build(name: &str, text: &str, extra: &[&str]) -> (Run, Run) {
    let d = temp(name);
    let f = write(&d, &format!("{name}.fnt"), text);
    let out = d.join("out.glb");
    let mut args = vec!["build", f.as_str(), "-o", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    (fnt(&["check", &f]), fnt(&args))
}

#[test]
fn scope_position_fields_pass_check_and_are_the_world_origin() {
    let (check, test) = check_and_test(
        "scope_t",
        "@StartRule\nLot --> rect(10, 10) t(3, 0, 2) A\n\
         A --> extrude(scope.tx + scope.tz + scope.ty) Mass\n\
         test \"origin\" { expect bbox(Mass).size.y ≈ 5 within 1e-6 }\n",
    );
    assert_eq!(check.code, 0, "{}", check.stderr);
    assert_eq!(test.code, 0, "{}{}", test.stdout, test.stderr);
    assert!(test.stdout.contains("scope_t::origin ... ok"), "{}", test.stdout);
}

#[test]
fn the_checker_folds_remainder_as_the_runtime_does() {
    // -1 % 3 is 2 (Euclidean), inside the range; the truncated remainder, -1, is not.
    let (check, test) = check_and_test(
        "rem",
        "const k = -1 % 3\n@Range(0, 2) attr a = k\n\
         @StartRule\nLot --> rect(1, 1) extrude(a) Mass\n\
         test \"k\" { expect bbox(Mass).size.y ≈ 2 within 1e-9 }\n",
    );
    assert_eq!(check.code, 0, "{}", check.stderr);
    assert_eq!(test.code, 0, "{}{}", test.stdout, test.stderr);
}

#[test]
fn enum_membership_is_exact_in_check_and_build() {
    let text = "@Enum(0.3, 0.5) attr e = 0.3\npreset sum { e = 0.1 + 0.2 }\n\
                @StartRule\nLot --> rect(1, 1) extrude(e) Mass\n";
    let (check, build) = check_and_build("enum", text, &["--preset", "sum"]);
    assert_eq!(check.code, 1, "check must refuse 0.1 + 0.2 against @Enum(0.3):\n{}", check.stderr);
    assert!(check.stderr.contains("fnt::enum"), "{}", check.stderr);
    // The build refuses it too; a file `check` refuses never builds, so ask the
    // interpreter directly through a --set with the same value.
    assert_eq!(build.code, 1, "{}", build.stderr);
    let d = temp("enum-set");
    let f = write(&d, "e.fnt", "@Enum(0.3, 0.5) attr e = 0.3\n@StartRule\nLot --> rect(1, 1) extrude(e) Mass\n");
    let out = d.join("o.glb");
    let set = fnt(&["build", &f, "-o", out.to_str().unwrap(), "--set", "e=0.30000000000000004"]);
    assert_eq!(set.code, 1, "{}", set.stderr);
    assert!(set.stderr.contains("got 0.30000000000000004"), "the message must not read `got 0.3`:\n{}", set.stderr);
}

#[test]
fn block_names_shadow_attrs_in_check_and_build() {
    // `count` inside a split entry is the block's count (4), not the string attr.
    let (check, test) = check_and_test(
        "names",
        "attr count = \"many\"\n@StartRule\nLot --> rect(4, 1) Strip\n\
         Strip --> split(x) { { ~1: extrude(count) Mass }* }\n\
         test \"count\" { expect count(Mass) == 4  expect all(Mass, scope.sy == 4) }\n\
         test \"attr\" { expect count == \"many\" }\n",
    );
    assert_eq!(check.code, 0, "{}", check.stderr);
    assert_eq!(test.code, 0, "{}{}", test.stdout, test.stderr);
}

#[test]
fn only_the_documented_assets_are_inserted() {
    let (check, build) = check_and_build("cube", "@StartRule\nLot --> s(1, 1, 1) i(\"cube\") Mass\n", &[]);
    assert_eq!((check.code, build.code), (1, 1), "{}\n{}", check.stderr, build.stderr);
    assert!(check.stderr.contains("cannot insert"), "{}", check.stderr);
    // An upper-case extension is a file to both: the build looks for it.
    let (check, build) = check_and_build("upper", "@StartRule\nLot --> s(1, 1, 1) i(\"missing.GLB\") Mass\n", &[]);
    assert_eq!(check.code, 0, "{}", check.stderr);
    assert_eq!(build.code, 1);
    assert!(!build.stderr.contains("cannot insert"), "{}", build.stderr);
    assert!(build.stderr.contains("missing.GLB"), "{}", build.stderr);
}

#[test]
fn random_attrs_are_refused_by_check_as_by_build() {
    for (name, text) in [
        ("rand", "attr h = rand(10, 20)\n@StartRule\nLot --> rect(1, 1) extrude(h) Mass\n"),
        ("fn", "f(x) = scope.sx * x\nconst k = f(1)\n@StartRule\nLot --> rect(1, 1) extrude(k) Mass\n"),
        ("deep", "g(x) = x + rand()\nf(y) = g(y)\nattr h = f(1)\n@StartRule\nLot --> rect(1, 1) extrude(h) Mass\n"),
        ("preset", "attr h = 1\npreset p { h = rand(2) }\n@StartRule\nLot --> rect(1, 1) extrude(h) Mass\n"),
    ] {
        let (check, _) = check_and_build(name, text, &[]);
        assert_eq!(check.code, 1, "{name}: {}", check.stderr);
        assert!(check.stderr.contains("fnt::not_global"), "{name}: {}", check.stderr);
    }
    // A function that reads the shape is fine where a shape exists.
    let (check, build) =
        check_and_build("ok", "f(x) = scope.sx + rand(x)\n@StartRule\nLot --> rect(1, 1) extrude(f(1)) Mass\n", &[]);
    assert_eq!((check.code, build.code), (0, 0), "{}\n{}", check.stderr, build.stderr);
}

#[test]
fn a_tests_bad_set_is_that_tests_error() {
    let text = "@Range(1, 30) attr floors = 3\n@StartRule\nLot --> rect(1, 1) extrude(floors) Mass\n\
                test \"too many floors\" { set floors = 40  expect error \"must be within 1 to 30\" }\n\
                test \"defaults\" { expect count(Mass) == 1 }\n\
                test \"unexpected\" { set floors = 40  expect count(Mass) == 1 }\n";
    let (check, test) = check_and_test("sets", text);
    assert_eq!(check.code, 0, "a test's bad value is not the file's error:\n{}", check.stderr);
    assert!(check.stderr.contains("fnt::range"), "but check warns about the test that does not expect it");
    assert_eq!(test.code, 1, "{}", test.stdout);
    assert!(test.stdout.contains("sets::too many floors ... ok"), "{}", test.stdout);
    assert!(test.stdout.contains("sets::defaults ... ok"), "{}", test.stdout);
    assert!(test.stdout.contains("sets::unexpected ... FAILED"), "{}", test.stdout);
    assert!(test.stdout.contains("`floors` must be within 1 to 30, got 40"), "{}", test.stdout);
}

#[test]
fn output_name_and_texture_size_are_refused_once_before_the_derive() {
    let d = temp("out");
    // A rule that would run out of budget: the refusal must come first.
    let f = write(&d, "big.fnt", "@StartRule\nA --> rect(1, 1) A A\n");
    for (out, extra, want) in [
        ("m.obj", vec![], "must end in .glb or .gltf"),
        ("m.glb", vec!["--texture-size", "100"], "power of two from 16 to 4096"),
        ("m.glb", vec!["--texture-size", "8192"], "power of two from 16 to 4096"),
    ] {
        let path = d.join(out);
        let mut args = vec!["build", f.as_str(), "-o", path.to_str().unwrap()];
        args.extend(extra);
        let r = fnt(&args);
        assert_eq!(r.code, 1, "{}", r.stderr);
        assert!(r.stderr.contains("fnt::output") && r.stderr.contains(want), "{}", r.stderr);
        assert!(!r.stderr.contains("fnt::budget"), "refused after the derive:\n{}", r.stderr);
    }
}

#[test]
fn expect_error_matches_a_code() {
    let text = "@Range(1, 30) attr floors = 3\n@StartRule\nLot --> rect(1, 1) extrude(floors) Mass\n\
                Forever --> t(0, 1, 0) Forever\n\
                test \"code\" { set floors = 40  expect error fnt::bad_value }\n\
                test \"depth\" { start Forever on rect(1, 1)  expect error fnt::budget_depth }\n\
                test \"wrong\" { set floors = 40  expect error fnt::range }\n";
    let (check, test) = check_and_test("codes", text);
    assert_eq!(check.code, 0, "{}", check.stderr);
    assert!(test.stdout.contains("codes::code ... ok"), "{}", test.stdout);
    assert!(test.stdout.contains("codes::depth ... ok"), "{}", test.stdout);
    assert!(test.stdout.contains("codes::wrong ... FAILED"), "{}", test.stdout);
    // A code no diagnostic has is a mistake in the test, found by check.
    let (check, _) = check_and_test(
        "badcode",
        "@StartRule\nLot --> rect(1, 1) Mass\ntest \"t\" { expect error fnt::budget_dept }\n",
    );
    assert_eq!(check.code, 1, "{}", check.stderr);
    assert!(
        check.stderr.contains("fnt::unknown_code") && check.stderr.contains("fnt::budget_depth"),
        "{}",
        check.stderr
    );
}

#[test]
fn an_alias_field_is_an_attr_or_const_of_that_module_only() {
    // One resolver: `lib.index` inside a block entry once compiled to the block's index
    // while `fnt check` refused it; `lib.w` reaches the module's const in both.
    let d = temp("alias");
    write(&d, "lib.fnt", "const w = 3\n");
    let good = write(
        &d,
        "good.fnt",
        "import \"lib.fnt\" as lib\n@StartRule\nLot --> rect(1, 1) extrude(lib.w) Mass\n\
         test \"w\" { expect bbox(Mass).size.y ≈ 3 within 1e-9 }\n",
    );
    assert_eq!(fnt(&["check", &good]).code, 0);
    let t = fnt(&["test", &good]);
    assert_eq!(t.code, 0, "{}{}", t.stdout, t.stderr);
    let bad = write(
        &d,
        "bad.fnt",
        "import \"lib.fnt\" as lib\n@StartRule\nLot --> rect(4, 1) split(x) { { ~1: extrude(lib.index + 1) Mass }* }\n",
    );
    let check = fnt(&["check", &bad]);
    let out = d.join("bad.glb");
    let build = fnt(&["build", &bad, "-o", out.to_str().unwrap()]);
    assert_ne!(check.code, 0, "check accepted `lib.index`");
    assert_ne!(build.code, 0, "build accepted `lib.index`");
    assert!(build.stderr.contains("index"), "{}", build.stderr);
    assert!(!out.exists());
}
