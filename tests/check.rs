//! Tests of the checker.
//!
//! Golden files: every `tests/snippets/check/NAME.fnt` is loaded and checked; the
//! diagnostics, rendered as plain text and separated by blank lines (or the words
//! `no diagnostics`), must equal `NAME.expected` beside it. Regenerate them with
//! `FNT_BLESS=1 cargo test --test integration check::`, then review the diff before committing.

use fnt::check::{self, ops};
use fnt::diag::{self, Diagnostic, Style};
use fnt::syntax;
use std::path::{Path, PathBuf};

const DIR: &str = "tests/snippets/check";

/// Load diagnostics (parse, imports) followed by the checker's.
fn diagnose(path: &Path) -> (syntax::Program, Vec<Diagnostic>) {
    let (program, mut diags) = syntax::load(path);
    diags.extend(check::check(&program));
    (program, diags)
}

fn render(program: &syntax::Program, diags: &[Diagnostic]) -> String {
    if diags.is_empty() {
        return "no diagnostics\n".to_string();
    }
    let parts: Vec<String> =
        diags.iter().map(|d| diag::render(d, &program.sources, Style::Plain).trim_end().to_string()).collect();
    parts.join("\n\n") + "\n"
}

fn snippets() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(DIR)
        .expect("snippet directory")
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "fnt"))
        .collect();
    files.sort();
    files
}

#[test]
fn snippets_match_their_expected_diagnostics() {
    let bless = std::env::var_os("FNT_BLESS").is_some_and(|v| v == "1");
    let mut failures = Vec::new();
    let files = snippets();
    assert!(files.len() >= 40, "expected the whole set of snippets, found {}", files.len());
    for path in &files {
        let (program, diags) = diagnose(path);
        let got = render(&program, &diags);
        let expected_path = path.with_extension("expected");
        if bless {
            std::fs::write(&expected_path, &got).expect("write expectation");
            continue;
        }
        match std::fs::read_to_string(&expected_path) {
            Ok(want) if want == got => {}
            Ok(want) => failures.push(format!("{}:\n--- expected\n{want}\n--- got\n{got}", path.display())),
            Err(_) => {
                failures.push(format!("{}: no {} (run with FNT_BLESS=1)", path.display(), expected_path.display()))
            }
        }
    }
    assert!(failures.is_empty(), "{} of {} snippets differ:\n\n{}", failures.len(), files.len(), failures.join("\n\n"));
}

fn codes_of(text: &str) -> Vec<&'static str> {
    let (program, mut diags) = syntax::load_str("<test>", text, Path::new(DIR));
    diags.extend(check::check(&program));
    diags.iter().map(|d| d.code.name()).collect()
}

#[test]
fn every_mistake_is_reported_not_just_the_first() {
    let (_, diags) = diagnose(&Path::new(DIR).join("five_mistakes.fnt"));
    let codes: Vec<&str> = diags.iter().map(|d| d.code.name()).collect();
    for code in
        ["fnt::unknown_operation", "fnt::bad_word", "fnt::unknown_name", "fnt::near_rule", "fnt::weight", "fnt::arity"]
    {
        assert!(codes.contains(&code), "{code} missing from {codes:?}");
    }
}

#[test]
fn diagnostics_are_sorted_by_position() {
    let (_, diags) = diagnose(&Path::new(DIR).join("five_mistakes.fnt"));
    let starts: Vec<u32> = diags.iter().map(|d| d.span.expect("span").start).collect();
    let mut sorted = starts.clone();
    sorted.sort();
    assert_eq!(starts, sorted);
}

#[test]
fn codes() {
    let cases: &[(&str, &str)] = &[
        ("@StartRule\nA --> extrud(3)", "fnt::unknown_operation"),
        ("@StartRule\nA --> extrude(sqr(3))", "fnt::unknown_function"),
        ("@StartRule\nA --> extrude(h)", "fnt::unknown_name"),
        ("@StartRule\nA --> extrude(1, 2)", "fnt::arity"),
        ("@StartRule\nA --> split(w) { ~1: B }", "fnt::bad_word"),
        ("@StartRule\nA --> split(x)", "fnt::missing_block"),
        ("@StartRule\nA --> extrude(1) { B }", "fnt::unexpected_block"),
        ("@StartRule\nA --> comp(f) { tpo: B }", "fnt::unknown_selector"),
        ("@StartRule\nA --> B\nA --> C", "fnt::duplicate"),
        ("@Enum(1, 2)\nattr x = 3\n@StartRule\nA --> extrude(x)", "fnt::enum"),
        ("@Range(2, 1)\nattr x = 1\n@StartRule\nA --> extrude(x)", "fnt::range"),
        ("@Rnage(1, 2)\nattr x = 1\n@StartRule\nA --> extrude(x)", "fnt::unknown_annotation"),
        ("@Range(1)\nattr x = 1\n@StartRule\nA --> extrude(x)", "fnt::annotation"),
        ("attr x = 1\npreset p { y = 2 }\n@StartRule\nA --> extrude(x)", "fnt::unknown_attr"),
        ("@StartRule\nA --> 60%: B 50%: C", "fnt::weight"),
        ("A --> B", "fnt::no_start_rule"),
        ("@StartRule\nA --> B\n@StartRule\nB --> C", "fnt::start_rule"),
        ("@StartRule\nA --> extrude(count(B))", "fnt::test_only"),
        ("@StartRule\nA --> extrude('1)", "fnt::relative"),
        ("@StartRule\nA --> case 1: B else: C", "fnt::type"),
        ("@StartRule\nA --> dome(1, \"pointy\")", "fnt::bad_value"),
        ("@StartRule\nA --> x.B", "fnt::unknown_import"),
        ("import \"lib/arches.fnt\" as arches\n@StartRule\nA --> arches.Pointd", "fnt::unknown_rule"),
        ("const a = a\n@StartRule\nA --> extrude(a)", "fnt::cycle"),
        ("@StartRule\nA --> split(x) { B }", "fnt::entry"),
        ("@StartRule\nA --> B\nC --> D", "fnt::unused_rule"),
        ("attr x = 1\n@StartRule\nA --> B", "fnt::unused_attr"),
        ("const x = 1\n@StartRule\nA --> B", "fnt::unused_const"),
        ("f(x) = x\n@StartRule\nA --> B", "fnt::unused_function"),
        ("@StartRule\nA --> Colum\nColumn --> B", "fnt::near_rule"),
        ("@StartRule\nA --> case true: B else: C", "fnt::unreachable"),
        ("@StartRule\nA --> B\ntest \"t\" { expect count(Q) == 0 }", "fnt::unknown_target"),
        ("@StartRule\nA --> B\ntest \"t\" { expect count(1) == 0 }", "fnt::query"),
    ];
    let mut wrong = Vec::new();
    for (text, code) in cases {
        let got = codes_of(text);
        if !got.contains(code) {
            wrong.push(format!("{text:?}: expected {code}, got {got:?}"));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn a_clean_file_has_no_diagnostics() {
    assert_eq!(codes_of("@StartRule\nLot --> rect(10, 10) extrude(3) Mass"), Vec::<&str>::new());
}

#[test]
fn the_language_brief_checks_without_errors() {
    let (program, diags) = diagnose(&Path::new(DIR).join("language_example.fnt"));
    let errors: Vec<&Diagnostic> = diags.iter().filter(|d| d.is_error()).collect();
    assert!(errors.is_empty(), "{}", render(&program, &diags));
}

#[test]
fn the_parser_and_the_table_agree_on_the_operations() {
    for name in syntax::OPERATIONS {
        assert!(ops::op(name).is_some(), "the parser knows `{name}`, the ops table does not");
    }
    for sig in ops::OPS {
        assert!(
            syntax::OPERATIONS.contains(&sig.name),
            "the ops table has `{}`, the parser does not lower it",
            sig.name
        );
    }
}

#[test]
fn symbols_point_at_their_items() {
    let text = "import \"lib/arches.fnt\" as arches\nattr a = 1\nconst c = 2\nf(x, y) = x\npreset p { a = 2 }\n@StartRule\nR(h) --> extrude(h)\n";
    let (program, diags) = syntax::load_str("<test>", text, Path::new(DIR));
    assert!(diags.is_empty(), "{diags:?}");
    let syms = check::symbols(&program);
    let root = &syms[0];
    assert_eq!(root.attrs["a"], 1);
    assert_eq!(root.consts["c"], 2);
    assert_eq!(root.functions["f"], check::FuncSym { item: 3, arity: 2 });
    assert_eq!(root.presets["p"], 4);
    assert_eq!(root.rules["R"], check::RuleSym { item: 5, params: 1 });
    assert_eq!(root.start, Some(5));
    let lib = root.imports["arches"];
    assert!(syms[lib].rules.contains_key("Pointed"));
}

/// A large generated file, for timing by hand (no timed assertions in tests):
/// `cargo test --release --test integration check:: -- --ignored --nocapture`.
#[test]
#[ignore]
fn a_ten_megabyte_file_checks_quickly() {
    let mut text = String::from("@StartRule\nR0 --> rect(10, 10) R1\n");
    let mut i = 1;
    let size: usize = std::env::var("FNT_BIG_BYTES").ok().and_then(|s| s.parse().ok()).unwrap_or(10_000_000);
    while text.len() < size {
        text.push_str(&format!(
            "attr a{i} = {i}\nconst c{i} = a{i} * 2\nf{i}(x) = x + c{i}\n\
             R{i} --> extrude(f{i}(a{i})) split(y) {{ ~1: R{n} | 2: Wall{i} | {{ 0.5: Gap{i} }}* }} \
             comp(f) {{ top: Roof | side: t(0, '0.5, 0) Side{i} }} S{i}\n\
             S{i} --> 30%: Colum{i}  20%: case a{i} > 3: Wall{i} else: NIL  else: NIL\n",
            n = i + 1
        ));
        i += 1;
    }
    text.push_str(&format!("R{i} --> NIL\n"));
    let started = std::time::Instant::now();
    let (program, diags) = syntax::load_str("<big>", &text, Path::new(DIR));
    let loaded = started.elapsed();
    assert!(diags.is_empty(), "{:?}", &diags[..diags.len().min(3)]);
    // The fastest of five runs: these machines are noisy.
    let mut checked = std::time::Duration::MAX;
    let mut diags = Vec::new();
    for _ in 0..5 {
        let started = std::time::Instant::now();
        diags = check::check(&program);
        checked = checked.min(started.elapsed());
    }
    let errors = diags.iter().filter(|d| d.is_error()).count();
    assert_eq!(errors, 0, "{:?}", &diags[..diags.len().min(3)]);
    println!(
        "{} bytes, {i} rules: load {loaded:?}, check {checked:?} (best of 5), {} warnings",
        text.len(),
        diags.len()
    );
}

/// Checks every `.fnt` file under `FNT_CHECK_DIR` and prints the diagnostics: for looking
/// at real programs by hand (`FNT_CHECK_DIR=path cargo test --test integration check:: -- --ignored
/// --nocapture print_diagnostics_of`).
#[test]
#[ignore]
fn print_diagnostics_of_a_directory() {
    let Some(dir) = std::env::var_os("FNT_CHECK_DIR") else { return };
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("directory")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "fnt"))
        .collect();
    files.sort();
    for path in files {
        let (program, diags) = diagnose(&path);
        println!("=== {}\n{}", path.display(), render(&program, &diags));
    }
}
