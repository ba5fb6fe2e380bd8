//! Syntax tests: golden snippets, the parse → print → parse round trip over every `.fnt`
//! file in the repository, import loading, stress inputs and a no-panic fuzz loop.
//!
//! `tests/snippets/syntax/valid/*.fnt` must parse and round-trip;
//! `tests/snippets/syntax/invalid/NAME.fnt` must fail with the rendered diagnostics stored in
//! `NAME.expected` beside it. Regenerate those with `FNT_BLESS=1 cargo test --test integration syntax::`
//! and review the diff before committing it.

use fnt::ast::{EraseSpans, Module};
use fnt::diag::{self, Style};
use fnt::span::SourceMap;
use fnt::syntax::{self, load, load_str, parse, print};
use std::path::{Path, PathBuf};

const HEADER: &str =
    "// Rendered diagnostics of the .fnt file beside this one. Regenerate: FNT_BLESS=1 cargo test --test integration syntax::";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn fnt_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            fnt_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "fnt") {
            out.push(p);
        }
    }
}

/// All diagnostics of parsing `text`, rendered as the CLI prints them without colour.
fn rendered(name: &str, text: &str) -> Option<String> {
    let mut sources = SourceMap::new();
    let file = sources.add(name, None, text);
    match parse(file, text) {
        Ok(_) => None,
        Err(ds) => Some(ds.iter().map(|d| diag::render(d, &sources, Style::Plain)).collect::<Vec<_>>().join("\n")),
    }
}

fn parse_ok(name: &str, text: &str) -> Module {
    match parse(0, text) {
        Ok(m) => m,
        Err(_) => panic!("{name} should parse:\n{}", rendered(name, text).unwrap_or_default()),
    }
}

/// parse → print → parse gives an equal tree, and printing is idempotent.
fn assert_round_trip(name: &str, text: &str) {
    let first = parse_ok(name, text);
    let printed = print(&first);
    let second = match parse(0, &printed) {
        Ok(m) => m,
        Err(_) => panic!("printed {name} does not parse:\n{printed}\n{}", rendered(name, &printed).unwrap_or_default()),
    };
    assert_eq!(printed, print(&second), "{name}: printing is not idempotent");
    assert_eq!(
        first.without_spans(),
        second.without_spans(),
        "{name}: printed form parses to a different tree:\n{printed}"
    );
}

/// `Span` equality is real: two trees that differ only in where they were written are
/// unequal, and equal once their spans are erased. Erasing reaches every span: the debug
/// form of an erased tree (spans print as `file:start..end`) shows no other span.
#[test]
fn spans_matter_and_erasing_them_compares_structure() {
    let text = "attr x = 1\nA --> split(x) { ~1: B | { 2: C }* } [ t(0, 'x, 0) NIL ]\n";
    let moved = format!("\n  {}", text.replace(" = ", "  =  "));
    let (a, b) = (parse_ok("a", text), parse_ok("b", &moved));
    assert_ne!(a, b, "the same tree at other places must compare unequal");
    assert_eq!(a.clone().without_spans(), b.clone().without_spans());
    let other = parse_ok("c", &text.replace("~1", "~2"));
    assert_ne!(a.without_spans(), other.without_spans(), "erasing spans keeps the structure");

    let shipped = std::fs::read_to_string(root().join("rules/shadirvan.fnt")).expect("readable");
    let debug = format!("{:?}", parse_ok("shadirvan", &shipped).without_spans());
    let spans = debug.match_indices("..").count();
    assert!(spans > 1000, "the debug form shows spans ({spans})");
    assert_eq!(debug.matches("0:0..0").count(), spans, "a span survived erasing");
}

#[test]
fn snippets() {
    let dir = root().join("tests/snippets/syntax");
    let bless = std::env::var_os("FNT_BLESS").is_some();
    let mut valid = Vec::new();
    fnt_files(&dir.join("valid"), &mut valid);
    for path in &valid {
        let text = std::fs::read_to_string(path).unwrap();
        assert_round_trip(&path.display().to_string(), &text);
    }
    let mut invalid = Vec::new();
    fnt_files(&dir.join("invalid"), &mut invalid);
    let mut failures = Vec::new();
    for path in &invalid {
        let text = std::fs::read_to_string(path).unwrap();
        let name = format!("invalid/{}", path.file_name().unwrap().to_string_lossy());
        let Some(got) = rendered(&name, &text) else {
            failures.push(format!("{name} parsed without error"));
            continue;
        };
        let expected_path = path.with_extension("expected");
        if bless {
            std::fs::write(&expected_path, format!("{HEADER}\n{got}")).unwrap();
            continue;
        }
        let expected = std::fs::read_to_string(&expected_path).unwrap_or_default();
        let expected = expected.split_once('\n').map_or("", |(_, rest)| rest);
        if expected != got {
            failures.push(format!("{name}: diagnostics differ\n--- expected\n{expected}\n--- got\n{got}"));
        }
    }
    assert!(
        valid.len() >= 10 && invalid.len() >= 10,
        "snippets missing: {} valid, {} invalid",
        valid.len(),
        invalid.len()
    );
    assert!(
        failures.is_empty(),
        "{}\n(FNT_BLESS=1 cargo test --test integration syntax:: regenerates)",
        failures.join("\n\n")
    );
}

/// Every `.fnt` file in the repository round-trips (the invalid snippets excepted).
#[test]
fn every_fnt_file_round_trips() {
    let mut files = Vec::new();
    for dir in ["rules", "examples", "tests/snippets"] {
        fnt_files(&root().join(dir), &mut files);
    }
    let invalid = root().join("tests/snippets/syntax/invalid");
    let mut n = 0;
    for path in files.iter().filter(|p| !p.starts_with(&invalid)) {
        let text = std::fs::read_to_string(path).unwrap();
        // Files of other topics may hold deliberate errors; those are not the printer's concern.
        if path.starts_with(root().join("tests/snippets"))
            && !path.starts_with(root().join("tests/snippets/syntax"))
            && parse(0, &text).is_err()
        {
            continue;
        }
        assert_round_trip(&path.display().to_string(), &text);
        n += 1;
    }
    assert!(n > 0);
}

/// The fenced examples of the language brief parse and round-trip, when the brief is at hand.
#[test]
fn language_brief_examples() {
    let candidates = [
        root().join("../shared/design/LANGUAGE.md"),
        root().join("../../shared/design/LANGUAGE.md"),
        "/work/shared/design/LANGUAGE.md".into(),
    ];
    let Some(text) = candidates.iter().find_map(|p| std::fs::read_to_string(p).ok()) else {
        return;
    };
    let mut rest = text.as_str();
    let mut n = 0;
    while let Some(start) = rest.find("```\n") {
        let body = &rest[start + 4..];
        let end = body.find("```").unwrap();
        assert_round_trip(&format!("LANGUAGE.md example {n}"), &body[..end]);
        rest = &body[end + 3..];
        n += 1;
    }
    assert!(n >= 3);
}

// ---------------------------------------------------------------- the tree itself

fn only_rule(text: &str) -> fnt::ast::RuleDecl {
    match parse_ok("t", text).items.into_iter().next() {
        Some(fnt::ast::Item::Rule(r)) => r,
        other => panic!("not a rule: {other:?}"),
    }
}

fn const_value(text: &str) -> fnt::ast::Expr {
    match parse_ok("t", &format!("const c = {text}")).items.into_iter().next() {
        Some(fnt::ast::Item::Const(c)) => c.value,
        other => panic!("not a const: {other:?}"),
    }
}

#[test]
fn precedence_and_associativity() {
    use fnt::ast::{BinOp, ExprKind, UnOp};
    // -2^2 is -(2^2); 2^3^2 is 2^(3^2); 1-2-3 is (1-2)-3.
    match const_value("-2^2").kind {
        ExprKind::Unary(UnOp::Neg, inner) => {
            assert!(matches!(inner.kind, ExprKind::Binary(BinOp::Pow, ..)))
        }
        k => panic!("{k:?}"),
    }
    match const_value("2^3^2").kind {
        ExprKind::Binary(BinOp::Pow, l, r) => {
            assert!(matches!(l.kind, ExprKind::Num(_)));
            assert!(matches!(r.kind, ExprKind::Binary(BinOp::Pow, ..)));
        }
        k => panic!("{k:?}"),
    }
    match const_value("1 - 2 - 3").kind {
        ExprKind::Binary(BinOp::Sub, l, _) => {
            assert!(matches!(l.kind, ExprKind::Binary(BinOp::Sub, ..)))
        }
        k => panic!("{k:?}"),
    }
    match const_value("a || b && c == d + e * f").kind {
        ExprKind::Binary(BinOp::Or, _, r) => match r.kind {
            ExprKind::Binary(BinOp::And, _, r) => {
                assert!(matches!(r.kind, ExprKind::Binary(BinOp::Eq, ..)))
            }
            k => panic!("{k:?}"),
        },
        k => panic!("{k:?}"),
    }
    match const_value("bbox(X).min.y").kind {
        ExprKind::Field(inner, y) => {
            assert_eq!(y.name, "y");
            assert!(matches!(inner.kind, ExprKind::Field(..)));
        }
        k => panic!("{k:?}"),
    }
    assert!(matches!(const_value("'0.5").kind, ExprKind::Relative(_)));
    assert!(matches!(const_value("arches.width(2)").kind, ExprKind::Call { module: Some(_), .. }));
    assert!(matches!(const_value("case a: 1 case b: 2 else: 3").kind, ExprKind::Case(ref b, _) if b.len() == 2));
}

#[test]
fn operations_successors_and_heads() {
    use fnt::ast::{Body, Entry, Head, SizeKind, Stmt};
    let r = only_rule(
        "Lot --> split(x) { 2: NIL | ~1: B | '0.25: C | { 0.4: Col }* } comp(f) { top: R | 0: S } X arches.Y(1) Z()",
    );
    let Body::Seq(seq) = r.body else { panic!() };
    let Stmt::Op(split) = &seq.stmts[0] else { panic!() };
    let entries = &split.block.as_ref().unwrap().entries;
    let kinds: Vec<_> = entries
        .iter()
        .map(|e| match e {
            Entry::Item(i) => match &i.head {
                Some(Head::Size(k, _)) => format!("{k:?}"),
                other => format!("{other:?}"),
            },
            Entry::Repeat(_) => "Repeat".into(),
        })
        .collect();
    assert_eq!(kinds, ["Absolute", "Floating", "Relative", "Repeat"]);
    let Stmt::Op(comp) = &seq.stmts[1] else { panic!() };
    let heads: Vec<_> = comp
        .block
        .as_ref()
        .unwrap()
        .entries
        .iter()
        .map(|e| match e {
            Entry::Item(i) => i.head.clone().unwrap(),
            _ => panic!(),
        })
        .collect();
    assert!(matches!(&heads[0], Head::Selector(id) if id.name == "top"));
    assert!(matches!(&heads[1], Head::Size(SizeKind::Absolute, _)));
    assert!(matches!(&seq.stmts[2], Stmt::Successor(s) if s.args.is_none() && s.rule.module.is_none()));
    assert!(
        matches!(&seq.stmts[3], Stmt::Successor(s) if s.args.as_ref().unwrap().len() == 1 && s.rule.display() == "arches.Y")
    );
    assert!(matches!(&seq.stmts[4], Stmt::Successor(s) if s.args.as_ref().unwrap().is_empty()));
    // In a split, a bare word is a size expression, not a selector.
    let r = only_rule("A --> split(x) { w: B }");
    let Body::Seq(seq) = r.body else { panic!() };
    let Stmt::Op(op) = &seq.stmts[0] else { panic!() };
    assert!(
        matches!(&op.block.as_ref().unwrap().entries[0], Entry::Item(i) if matches!(i.head, Some(Head::Size(SizeKind::Absolute, _))))
    );
}

#[test]
fn sequences_stop_at_the_next_item() {
    let m = parse_ok(
        "t",
        "A --> B C\nD --> E\nF(a, b) --> G(a)\nhalf(x) = x / 2\nH --> I(1) J\n@StartRule K --> L\nM(p) --> N(p == 2)\n",
    );
    let kinds: Vec<String> = m.items.iter().map(|i| format!("{i:?}").split('(').next().unwrap().to_string()).collect();
    assert_eq!(kinds, ["Rule", "Rule", "Rule", "Func", "Rule", "Rule", "Rule"]);
}

#[test]
fn spans_cover_their_own_text() {
    let text = "Bay --> [ t(0, 2, 0) Lamp ]   Wall # end\n\nattr   x = 1 +  2   // c\n";
    let m = parse_ok("t", text);
    let snip = |s: fnt::span::Span| &text[s.start as usize..s.end as usize];
    match &m.items[0] {
        fnt::ast::Item::Rule(r) => {
            assert_eq!(snip(r.span), "Bay --> [ t(0, 2, 0) Lamp ]   Wall");
            assert_eq!(snip(r.name.span), "Bay");
            assert_eq!(snip(r.body.span()), "[ t(0, 2, 0) Lamp ]   Wall");
            let fnt::ast::Body::Seq(s) = &r.body else { panic!() };
            assert_eq!(snip(s.stmts[0].span()), "[ t(0, 2, 0) Lamp ]");
            assert_eq!(snip(s.stmts[1].span()), "Wall");
        }
        other => panic!("{other:?}"),
    }
    match &m.items[1] {
        fnt::ast::Item::Attr(a) => {
            assert_eq!(snip(a.span), "attr   x = 1 +  2");
            assert_eq!(snip(a.value.span), "1 +  2");
        }
        other => panic!("{other:?}"),
    }
}

/// Inputs that once broke the round trip, frozen.
#[test]
fn fuzz_found_cases_round_trip() {
    for text in [
        // An absolute size whose first operand is relative must keep its parentheses.
        "A --> split(x) { ('0 || 0): A }",
        // A name as a `comp` size is not a selector.
        "A --> comp(f) { (top): A | top: B }",
        // Nested case and choice without `else`, ended by parentheses.
        "A --> case a: (case b: B) case c: C\nD --> 30%: (20%: E) else: F",
    ] {
        assert_round_trip(text, text);
    }
}

#[test]
fn spans_of_blocks_entries_imports_and_tests() {
    use fnt::ast::{Body, Entry, Head, Item, Stmt, TestStmt};
    let text = "import \"lib/a.fnt\" as a\nLot --> split(x) { 2: A B | { ~1: C }* }  comp(f) { top: D }\ntest \"t\" { set x = 1 expect y }\n";
    let m = parse_ok("t", text);
    let snip = |s: fnt::span::Span| &text[s.start as usize..s.end as usize];
    let Item::Import(imp) = &m.items[0] else { panic!() };
    assert_eq!(
        (snip(imp.path_span), snip(imp.alias.span), snip(imp.span)),
        ("\"lib/a.fnt\"", "a", "import \"lib/a.fnt\" as a")
    );
    let Item::Rule(r) = &m.items[1] else { panic!() };
    let Body::Seq(seq) = &r.body else { panic!() };
    let Stmt::Op(split) = &seq.stmts[0] else { panic!() };
    assert_eq!(snip(split.span), "split(x) { 2: A B | { ~1: C }* }");
    assert_eq!(snip(split.name.span), "split");
    let block = split.block.as_ref().unwrap();
    assert_eq!(snip(block.span), "{ 2: A B | { ~1: C }* }");
    let Entry::Item(first) = &block.entries[0] else { panic!() };
    assert_eq!((snip(first.span), snip(first.body.span())), ("2: A B", "A B"));
    let Some(Head::Size(_, size)) = &first.head else { panic!() };
    assert_eq!(snip(size.span), "2");
    assert_eq!(snip(block.entries[1].span()), "{ ~1: C }*");
    let Stmt::Op(comp) = &seq.stmts[1] else { panic!() };
    let Entry::Item(top) = &comp.block.as_ref().unwrap().entries[0] else { panic!() };
    let Some(Head::Selector(sel)) = &top.head else { panic!() };
    assert_eq!(snip(sel.span), "top");
    let Item::Test(t) = &m.items[2] else { panic!() };
    assert_eq!((snip(t.name_span), snip(t.span)), ("\"t\"", "test \"t\" { set x = 1 expect y }"));
    let TestStmt::Set(set) = &t.stmts[0] else { panic!() };
    assert_eq!(snip(set.span), "set x = 1");
    let TestStmt::Expect(e) = &t.stmts[1] else { panic!() };
    assert_eq!(snip(e.span), "expect y");
}

// ---------------------------------------------------------------- load()

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fnt-syntax-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("lib")).unwrap();
    d
}

#[test]
fn load_resolves_imports_relative_to_the_importer() {
    let d = temp_dir("ok");
    std::fs::write(d.join("main.fnt"), "import \"lib/a.fnt\" as a\nimport \"lib/b.fnt\" as b\nS --> a.X b.Y\n")
        .unwrap();
    std::fs::write(d.join("lib/a.fnt"), "import \"c.fnt\" as c\nX --> c.Z\n").unwrap();
    std::fs::write(d.join("lib/b.fnt"), "import \"c.fnt\" as c\nY --> c.Z\n").unwrap();
    std::fs::write(d.join("lib/c.fnt"), "Z --> NIL\n").unwrap();
    let (prog, diags) = load(&d.join("main.fnt"));
    assert!(diags.is_empty(), "{diags:?}");
    assert_eq!(prog.modules.len(), 4, "c.fnt is loaded once");
    let names: Vec<(String, usize)> = prog.modules[0].imports.clone();
    assert_eq!(names[0].0, "a");
    assert_eq!(names[1].0, "b");
    let c_from_a = prog.modules[names[0].1].imports[0].1;
    let c_from_b = prog.modules[names[1].1].imports[0].1;
    assert_eq!(c_from_a, c_from_b);
    // load_str resolves against the directory it is given.
    let (prog, diags) = load_str("<snippet>", "import \"lib/c.fnt\" as c\nS --> c.Z", &d);
    assert!(diags.is_empty(), "{diags:?}");
    assert_eq!(prog.modules.len(), 2);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn load_reports_missing_imports_cycles_and_duplicate_aliases() {
    let d = temp_dir("bad");
    std::fs::write(d.join("a.fnt"), "import \"b.fnt\" as b\nimport \"nope.fnt\" as n\nA --> b.B\n").unwrap();
    std::fs::write(d.join("b.fnt"), "import \"a.fnt\" as a\nimport \"a.fnt\" as a\nB --> NIL\n").unwrap();
    let (prog, diags) = load(&d.join("a.fnt"));
    let codes: Vec<&str> = diags.iter().map(|d| d.code.name()).collect();
    assert_eq!(codes, ["fnt::import_cycle", "fnt::duplicate_alias", "fnt::import"], "{diags:?}");
    assert!(
        diags[0].message.contains("a.fnt → ")
            && diags[0].message.contains("b.fnt → ")
            && diags[0].message.ends_with("a.fnt"),
        "{}",
        diags[0].message
    );
    let cycle_span = diags[0].span.unwrap();
    assert_eq!(prog.sources.snippet(cycle_span), "\"a.fnt\"");
    assert_eq!(prog.sources.snippet(diags[2].span.unwrap()), "\"nope.fnt\"");
    assert_eq!(prog.modules.len(), 2);
    // A syntax error in an import is reported with the imported file's name.
    std::fs::write(d.join("c.fnt"), "import \"lib/broken.fnt\" as x\n").unwrap();
    std::fs::write(d.join("lib/broken.fnt"), "A -> B\n").unwrap();
    let (prog, diags) = load(&d.join("c.fnt"));
    assert_eq!(diags.len(), 1);
    assert!(prog.sources.file(diags[0].span.unwrap().file).name.ends_with("broken.fnt"));
    assert_eq!(prog.modules.len(), 1);
    assert!(prog.modules[0].imports.is_empty());
    // An unreadable root.
    let (prog, diags) = load(&d.join("missing.fnt"));
    assert!(prog.modules.is_empty());
    assert_eq!(diags[0].code.name(), "fnt::io");
    let _ = std::fs::remove_dir_all(&d);
}

// ---------------------------------------------------------------- stress

fn first_code(text: &str) -> Option<&'static str> {
    parse(0, text).err().map(|d| d[0].code.name())
}

#[test]
fn deep_nesting_is_refused_not_overflowed() {
    let parens = format!("const x = {}1{}", "(".repeat(10_000), ")".repeat(10_000));
    assert_eq!(first_code(&parens), Some("fnt::too_deep"));
    let brackets = format!("A --> {}B{}", "[ ".repeat(10_000), " ]".repeat(10_000));
    assert_eq!(first_code(&brackets), Some("fnt::too_deep"));
    let braces = format!("A --> {}B{}", "split(x) { 1: ".repeat(10_000), " }".repeat(10_000));
    assert_eq!(first_code(&braces), Some("fnt::too_deep"));
    // 256 levels are fine.
    let ok = format!("const x = {}1{}", "(".repeat(256), ")".repeat(256));
    parse_ok("256 parens", &ok);
    let ok = format!("A --> {}B{}", "split(x) { 1: ".repeat(255), " }".repeat(255));
    assert_round_trip("255 blocks", &ok);
}

#[test]
fn long_chains_are_refused_not_overflowed() {
    let sum = format!("const x = 1{}", "+1".repeat(100_000));
    assert_eq!(first_code(&sum), Some("fnt::too_deep"));
    let pow = format!("const x = 2{}", "^2".repeat(100_000));
    assert_eq!(first_code(&pow), Some("fnt::too_deep"));
    let neg = format!("const x = {}1", "-".repeat(100_000));
    assert_eq!(first_code(&neg), Some("fnt::too_deep"));
    let case_expr = format!("const x = {}1{}", "case a: ".repeat(10_000), " else: 2".repeat(10_000));
    assert_eq!(first_code(&case_expr), Some("fnt::too_deep"));
    let case_body = format!("A --> {}B", "case a: ".repeat(10_000));
    assert_eq!(first_code(&case_body), Some("fnt::too_deep"));
    let stoch = format!("A --> {}B", "50%: ".repeat(10_000));
    assert_eq!(first_code(&stoch), Some("fnt::too_deep"));
    // Long but shallow is fine: 200 terms.
    assert_round_trip("200 terms", &format!("const x = 1{}", " + 1".repeat(199)));
}

#[test]
fn the_generated_program_round_trips() {
    // Long rules, so the printer's broken layouts are read back too.
    assert_round_trip("generated", &syntax::synthetic_source(64 << 10));
}

#[test]
fn a_ten_megabyte_file_parses() {
    let text = syntax::synthetic_source(10 << 20);
    let m = parse_ok("10 MB", &text);
    assert!(m.items.len() > 10_000);
}

// ---------------------------------------------------------------- robustness

/// A small deterministic generator (PCG-style LCG) so that failures reproduce.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        self.0 >> 33
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

const TOKENS: &[&str] = &[
    "A",
    "Column",
    "x",
    "y",
    "scope",
    ".",
    "sx",
    "index",
    "-->",
    "->",
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    "}*",
    "|",
    ":",
    ",",
    ";",
    "=",
    "==",
    "!=",
    "<",
    "<=",
    ">",
    ">=",
    "+",
    "-",
    "*",
    "/",
    "%",
    "^",
    "!",
    "&&",
    "||",
    "'",
    "~",
    "≈",
    "~=",
    "@",
    "@StartRule",
    "@Range(1, 2)",
    "attr",
    "const",
    "case",
    "else",
    "import",
    "as",
    "preset",
    "test",
    "set",
    "expect",
    "seed",
    "start",
    "on",
    "within",
    "error",
    "NIL",
    "true",
    "false",
    "0",
    "1",
    "2.5",
    "1e3",
    ".5",
    "30%",
    "\"s\"",
    "\"a\\\"b\"",
    "\"",
    "#",
    "//",
    "/*",
    "*/",
    "\n",
    " ",
    "\t",
    "split",
    "comp",
    "extrude",
    "s",
    "t",
    "r",
    "i",
    "radial",
    "offset",
    "top",
    "side",
    "f",
    "half",
    "arches",
    "1e999",
    "9x",
    "é",
    "\u{0}",
];

const MUTATION_CHARS: &[char] = &[
    '(', ')', '[', ']', '{', '}', '|', ':', '-', '>', '=', '"', '\'', '~', '%', '*', '#', '/', '.', ',', '@', 'a', '1',
    ' ', '\n', '\\', '^', '!', '≈',
];

fn valid_snippets() -> Vec<String> {
    let mut files = Vec::new();
    fnt_files(&root().join("tests/snippets/syntax/valid"), &mut files);
    files.iter().map(|p| std::fs::read_to_string(p).unwrap()).collect()
}

/// Parses `text`; when it parses, the printed form must parse to the same tree.
fn no_panic(text: &str) {
    let outcome = std::panic::catch_unwind(|| {
        if let Ok(m) = parse(0, text) {
            let printed = print(&m);
            match parse(0, &printed) {
                Ok(again) => {
                    assert_eq!(m.without_spans(), again.without_spans(), "round trip changed the tree:\n{printed}")
                }
                Err(e) => panic!("printed form does not parse: {e:?}\n{printed}"),
            }
        }
    });
    if outcome.is_err() {
        panic!("panicked on input {text:?}");
    }
}

/// Runs `n` generated inputs of each kind; returns how many inputs were tried.
fn fuzz(seed: u64, n: usize) -> usize {
    let mut rng = Lcg(seed);
    let snippets = valid_snippets();
    let mut count = 0;
    let mut run = |s: &str| {
        no_panic(s);
        count += 1;
    };
    for _ in 0..n {
        // Random bytes.
        let len = rng.below(64);
        let bytes: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
        run(&String::from_utf8_lossy(&bytes));
        // Random token soup.
        let len = 1 + rng.below(40);
        let mut s = String::new();
        for _ in 0..len {
            s.push_str(TOKENS[rng.below(TOKENS.len())]);
            if rng.below(3) > 0 {
                s.push(' ');
            }
        }
        run(&s);
        // Single-character mutations of a valid snippet.
        let base = &snippets[rng.below(snippets.len())];
        let chars: Vec<char> = base.chars().collect();
        let at = rng.below(chars.len() + 1);
        let c = MUTATION_CHARS[rng.below(MUTATION_CHARS.len())];
        let mut m: Vec<char> = chars.clone();
        match rng.below(3) {
            0 if at < m.len() => m[at] = c,
            1 if at < m.len() => {
                m.remove(at);
            }
            _ => m.insert(at, c),
        }
        run(&m.into_iter().collect::<String>());
    }
    count
}

/// Every valid snippet truncated at every character boundary.
fn truncations() -> usize {
    let mut count = 0;
    for s in valid_snippets() {
        for (i, _) in s.char_indices() {
            no_panic(&s[..i]);
            count += 1;
        }
    }
    count
}

#[test]
fn fuzz_no_panic_quick() {
    let n = truncations() + fuzz(0x5eed, 5_000);
    assert!(n >= 20_000, "only {n} inputs");
}

/// The long run: `cargo test --release --test integration syntax::fuzz_no_panic_long -- --ignored --nocapture`.
#[test]
#[ignore]
fn fuzz_no_panic_long() {
    let t = std::time::Instant::now();
    let n = truncations() + fuzz(0xf00d_cafe, 340_000);
    eprintln!("fuzz: {n} inputs in {:.1?}", t.elapsed());
    assert!(n >= 1_000_000);
}

// ---------------------------------------------------------------- printer, property-tested

/// Random trees of the shapes the parser produces; printing one and parsing the text must
/// give the tree back. This reaches layouts the snippets do not: nested cases and choices
/// without `else`, every operator pairing, odd numbers and strings.
mod printed_trees_read_back {
    use fnt::ast::*;
    use fnt::span::Span;
    use proptest::prelude::*;

    fn id(name: &str) -> Ident {
        Ident { name: name.to_string(), span: Span::default() }
    }
    fn ex(kind: ExprKind) -> Expr {
        Expr { kind, span: Span::default() }
    }
    fn name_in(pool: &'static [&'static str]) -> BoxedStrategy<Ident> {
        proptest::sample::select(pool).prop_map(id).boxed()
    }
    const LOWER: &[&str] = &["x", "h", "size", "index", "scope", "_t", "casement", "w2"];
    const RULES: &[&str] = &["A", "Col", "Wall", "B2", "Nil_"];
    const ALIASES: &[&str] = &["arches", "lib"];
    const OPS: &[&str] = &["extrude", "split", "comp", "offset", "radial", "s", "t", "i", "color"];
    const BINOPS: &[BinOp] = &[
        BinOp::Or,
        BinOp::And,
        BinOp::Eq,
        BinOp::Ne,
        BinOp::Lt,
        BinOp::Le,
        BinOp::Gt,
        BinOp::Ge,
        BinOp::Add,
        BinOp::Sub,
        BinOp::Mul,
        BinOp::Div,
        BinOp::Rem,
        BinOp::Pow,
    ];

    fn number() -> BoxedStrategy<f64> {
        prop_oneof![
            (0u32..1000u32).prop_map(f64::from),
            0.0f64..1e6,
            (proptest::num::f64::POSITIVE | proptest::num::f64::ZERO).prop_filter("finite", |v| v.is_finite()),
        ]
        .boxed()
    }

    fn string() -> BoxedStrategy<String> {
        proptest::collection::vec(
            proptest::sample::select(&['a', ' ', '"', '\\', '\n', '\t', '#', '/', '*', 'é', '≈', '{', '\r'][..]),
            0..6,
        )
        .prop_map(|cs| cs.into_iter().collect())
        .boxed()
    }

    fn expr() -> BoxedStrategy<Expr> {
        let leaf = prop_oneof![
            number().prop_map(|v| ex(ExprKind::Num(v))),
            string().prop_map(|s| ex(ExprKind::Str(s))),
            any::<bool>().prop_map(|b| ex(ExprKind::Bool(b))),
            name_in(LOWER).prop_map(|n| ex(ExprKind::Name(n))),
        ];
        leaf.prop_recursive(4, 24, 3, |inner| {
            prop_oneof![
                (inner.clone(), name_in(LOWER)).prop_map(|(e, f)| ex(ExprKind::Field(Box::new(e), f))),
                (
                    proptest::option::of(name_in(ALIASES)),
                    name_in(LOWER),
                    proptest::collection::vec(inner.clone(), 0..3)
                )
                    .prop_map(|(module, name, args)| ex(ExprKind::Call { module, name, args })),
                (any::<bool>(), inner.clone())
                    .prop_map(|(neg, e)| ex(ExprKind::Unary(if neg { UnOp::Neg } else { UnOp::Not }, Box::new(e)))),
                inner.clone().prop_map(|e| ex(ExprKind::Relative(Box::new(e)))),
                (proptest::sample::select(BINOPS), inner.clone(), inner.clone())
                    .prop_map(|(op, l, r)| ex(ExprKind::Binary(op, Box::new(l), Box::new(r)))),
                (proptest::collection::vec((inner.clone(), inner.clone()), 1..3), inner)
                    .prop_map(|(b, e)| ex(ExprKind::Case(b, Box::new(e)))),
            ]
        })
        .boxed()
    }

    fn successor() -> BoxedStrategy<Stmt> {
        (
            proptest::option::of(name_in(ALIASES)),
            name_in(RULES),
            proptest::option::of(proptest::collection::vec(expr(), 0..2)),
        )
            .prop_map(|(module, name, args)| {
                Stmt::Successor(Successor {
                    rule: RuleRef { module, name, span: Span::default() },
                    args,
                    span: Span::default(),
                })
            })
            .boxed()
    }

    fn body() -> BoxedStrategy<Body> {
        let leaf_stmt = prop_oneof![
            successor(),
            Just(Stmt::Nil(Span::default())),
            (name_in(OPS), proptest::collection::vec(expr(), 0..2))
                .prop_map(|(name, args)| { Stmt::Op(OpCall { name, args, block: None, span: Span::default() }) }),
        ];
        let seq = proptest::collection::vec(leaf_stmt, 1..3)
            .prop_map(|stmts| Body::Seq(Seq { stmts, span: Span::default() }));
        seq.prop_recursive(4, 16, 3, |inner| {
            let entry = (proptest::option::of(head()), inner.clone())
                .prop_map(|(head, body)| Entry::Item(EntryItem { head, body, span: Span::default() }));
            let entries = proptest::collection::vec(
                prop_oneof![
                    3 => entry.clone(),
                    1 => proptest::collection::vec(entry, 1..3)
                        .prop_map(|entries| Entry::Repeat(RepeatGroup { entries, span: Span::default() })),
                ],
                1..3,
            );
            let block_op = (name_in(&["split", "radial", "repeat"]), proptest::collection::vec(expr(), 0..2), entries)
                .prop_map(|(name, args, entries)| {
                    Stmt::Op(OpCall {
                        name,
                        args,
                        block: Some(Block { entries, span: Span::default() }),
                        span: Span::default(),
                    })
                });
            let selector_entry =
                (name_in(&["top", "side", "inside", "border"]), inner.clone()).prop_map(|(sel, body)| {
                    Entry::Item(EntryItem { head: Some(Head::Selector(sel)), body, span: Span::default() })
                });
            let comp_op = (name_in(&["comp", "offset"]), proptest::collection::vec(selector_entry, 1..3)).prop_map(
                |(name, entries)| {
                    Stmt::Op(OpCall {
                        name,
                        args: vec![],
                        block: Some(Block { entries, span: Span::default() }),
                        span: Span::default(),
                    })
                },
            );
            let push = proptest::collection::vec(successor(), 0..3)
                .prop_map(|stmts| Stmt::Push(Seq { stmts, span: Span::default() }));
            let stmts = proptest::collection::vec(prop_oneof![successor(), block_op, comp_op, push], 1..3)
                .prop_map(|stmts| Body::Seq(Seq { stmts, span: Span::default() }));
            let otherwise = proptest::option::of(inner.clone().prop_map(Box::new));
            let case = (proptest::collection::vec((expr(), inner.clone()), 1..3), otherwise.clone()).prop_map(
                |(bs, otherwise)| {
                    let branches =
                        bs.into_iter().map(|(cond, body)| CaseBranch { cond, body, span: Span::default() }).collect();
                    Body::Case(CaseBody { branches, otherwise, span: Span::default() })
                },
            );
            let weight = prop_oneof![number().prop_map(|v| ex(ExprKind::Num(v))), expr()];
            let stoch = (proptest::collection::vec((weight, inner), 1..3), otherwise).prop_map(|(bs, otherwise)| {
                let branches =
                    bs.into_iter().map(|(weight, body)| StochBranch { weight, body, span: Span::default() }).collect();
                Body::Stochastic(StochBody { branches, otherwise, span: Span::default() })
            });
            prop_oneof![stmts, case, stoch]
        })
        .boxed()
    }

    fn head() -> BoxedStrategy<Head> {
        (proptest::sample::select(&[SizeKind::Absolute, SizeKind::Relative, SizeKind::Floating][..]), expr())
            .prop_map(|(k, e)| Head::Size(k, e))
            .boxed()
    }

    fn annotations() -> impl Strategy<Value = Vec<Annotation>> {
        proptest::collection::vec(
            (name_in(&["StartRule", "Range", "Enum"]), proptest::collection::vec(expr(), 0..2))
                .prop_map(|(name, args)| Annotation { name, args, span: Span::default() }),
            0..2,
        )
    }

    fn item() -> impl Strategy<Value = Item> {
        let sp = Span::default;
        prop_oneof![
            (string(), name_in(ALIASES)).prop_map(move |(path, alias)| Item::Import(Import {
                path,
                path_span: sp(),
                alias,
                span: sp()
            })),
            (annotations(), name_in(LOWER), expr()).prop_map(move |(annotations, name, value)| {
                Item::Attr(AttrDecl { annotations, name, value, span: sp() })
            }),
            (annotations(), name_in(LOWER), expr()).prop_map(move |(annotations, name, value)| {
                Item::Const(ConstDecl { annotations, name, value, span: sp() })
            }),
            (annotations(), name_in(LOWER), proptest::collection::vec(name_in(LOWER), 1..3), expr()).prop_map(
                move |(annotations, name, params, body)| Item::Func(FuncDecl {
                    annotations,
                    name,
                    params,
                    body,
                    span: sp()
                })
            ),
            (name_in(LOWER), proptest::collection::vec((name_in(LOWER), expr()), 0..3)).prop_map(move |(name, a)| {
                let assigns = a.into_iter().map(|(name, value)| Assign { name, value, span: sp() }).collect();
                Item::Preset(Preset { name, assigns, span: sp() })
            }),
            (annotations(), name_in(RULES), proptest::collection::vec(name_in(LOWER), 0..3), body()).prop_map(
                move |(annotations, name, params, body)| Item::Rule(RuleDecl {
                    annotations,
                    name,
                    params,
                    body,
                    span: sp()
                })
            ),
            (string(), proptest::collection::vec(test_stmt(), 0..4))
                .prop_map(move |(name, stmts)| Item::Test(TestDecl { name, name_span: sp(), stmts, span: sp() })),
        ]
    }

    fn test_stmt() -> impl Strategy<Value = TestStmt> {
        let sp = Span::default;
        prop_oneof![
            (name_in(LOWER), expr()).prop_map(move |(name, value)| TestStmt::Set(Assign { name, value, span: sp() })),
            expr().prop_map(move |e| TestStmt::Seed(e, sp())),
            (
                proptest::option::of(name_in(ALIASES)),
                name_in(RULES),
                proptest::option::of(proptest::collection::vec(expr(), 0..2)),
                proptest::option::of(expr())
            )
                .prop_map(move |(module, name, args, on)| TestStmt::Start(StartStmt {
                    rule: RuleRef { module, name, span: sp() },
                    args,
                    on,
                    span: sp()
                })),
            expr().prop_map(move |e| TestStmt::Expect(Expect { kind: ExpectKind::Cond(e), span: sp() })),
            (expr(), expr(), expr()).prop_map(move |(left, right, tol)| TestStmt::Expect(Expect {
                kind: ExpectKind::Approx { left, right, tol },
                span: sp()
            })),
            string().prop_map(move |s| TestStmt::Expect(Expect { kind: ExpectKind::Error(s, sp()), span: sp() })),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]
        #[test]
        fn print_then_parse_is_identity(items in proptest::collection::vec(item(), 0..5)) {
            let module = Module { items, span: Span::default() };
            let text = fnt::syntax::print(&module);
            match fnt::syntax::parse(0, &text) {
                Ok(back) => prop_assert_eq!(module.without_spans(), back.without_spans(), "printed:\n{}", text),
                Err(d) => prop_assert!(false, "printed text does not parse: {:?}\n{}", d, text),
            }
        }
    }
}
