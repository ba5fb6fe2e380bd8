//! The layering that docs/ARCHITECTURE.md states, checked by reading the `crate::…` paths
//! of every source file (outside comments and `#[cfg(test)]` modules), so that the
//! document cannot silently go stale.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Top-level module → the top-level modules its non-test code names.
fn dependencies() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut deps: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for p in fnt::fmt::files_with_extension(&src, "rs") {
        let rel = p.strip_prefix(&src).unwrap();
        let first = rel.components().next().unwrap().as_os_str().to_string_lossy().into_owned();
        let module = first.trim_end_matches(".rs").to_string();
        if module == "lib" || module == "main" {
            continue;
        }
        let entry = deps.entry(module.clone()).or_default();
        let text = std::fs::read_to_string(&p).unwrap();
        if text.contains("\n#![cfg(test)]") {
            continue; // a test-only file
        }
        for line in code_lines(&text) {
            for (i, _) in line.match_indices("crate::") {
                let rest = &line[i + "crate::".len()..];
                let name: String = rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                if !name.is_empty() && name != module {
                    entry.insert(name);
                }
            }
        }
    }
    deps
}

/// The lines of `text` before its first `#[cfg(test)]`, without comments.
fn code_lines(text: &str) -> impl Iterator<Item = &str> {
    text.lines()
        .take_while(|l| !l.trim_start().starts_with("#[cfg(test)]"))
        .filter(|l| !l.trim_start().starts_with("//"))
        .map(|l| l.split("//").next().unwrap_or(""))
}

fn assert_only(deps: &BTreeMap<String, BTreeSet<String>>, module: &str, allowed: &[&str]) {
    let got = deps.get(module).unwrap_or_else(|| panic!("no module {module}"));
    let extra: Vec<&String> = got.iter().filter(|d| !allowed.contains(&d.as_str())).collect();
    assert!(extra.is_empty(), "`{module}` may use only {allowed:?}, but it uses {extra:?}");
}

#[test]
fn lang_depends_on_the_ast_only() {
    assert_only(&dependencies(), "lang", &["ast"]);
}

#[test]
fn syntax_knows_no_phase_after_it() {
    // The parser reads the registry of words (`lang`) and the file system for imports;
    // it never asks the checker, the interpreter or the geometry.
    assert_only(&dependencies(), "syntax", &["ast", "diag", "span", "fs", "lang"]);
}

#[test]
fn geom_is_a_leaf() {
    // `scene` is for `TextureKind`, which belongs in `geom::texture` (see ARCHITECTURE.md).
    assert_only(&dependencies(), "geom", &["diag", "span", "fs", "scene", "lang"]);
}

#[test]
fn check_never_evaluates_shapes() {
    assert_only(&dependencies(), "check", &["ast", "diag", "span", "syntax", "lang"]);
}

#[test]
fn eval_never_imports_the_checker() {
    let deps = dependencies();
    // `scene` is for `TextureKind` only (see ARCHITECTURE.md).
    assert_only(&deps, "eval", &["ast", "diag", "span", "syntax", "lang", "geom", "fs", "scene", "threads"]);
    let eval = &deps["eval"];
    for forbidden in ["check", "mesher", "export", "driver", "render", "serve", "lsp"] {
        assert!(!eval.contains(forbidden), "eval uses {forbidden}");
    }
}

#[test]
fn the_mesher_reads_the_tree_and_the_geometry() {
    assert_only(&dependencies(), "mesher", &["diag", "eval", "geom", "scene", "lang", "threads"]);
}

#[test]
fn threads_is_a_leaf() {
    assert_only(&dependencies(), "threads", &[]);
}

#[test]
fn export_reads_only_the_scene() {
    assert_only(&dependencies(), "export", &["diag", "geom", "scene", "fs", "span", "lang", "threads"]);
}

/// Every `.rs` file under `src/<dir>`, with its text.
fn sources_under(dir: &str) -> Vec<(std::path::PathBuf, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src").join(dir);
    fnt::fmt::files_with_extension(&root, "rs")
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            (p, text)
        })
        .collect()
}

/// The functions of a rustfmt-formatted file as (name, first line, length in lines): a
/// function runs from its `fn` line to the `}` at the same indentation. Declarations
/// without a body (trait methods) are left out.
fn functions(text: &str) -> Vec<(String, usize, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let t = line.trim_start();
        let Some(at) = t.find("fn ") else { continue };
        let before = &t[..at];
        let words_ok = before
            .split_whitespace()
            .all(|w| matches!(w, "pub" | "const" | "async" | "unsafe" | "extern" | "default") || w.starts_with("pub("));
        if !words_ok || t.starts_with("//") {
            continue;
        }
        let name: String = t[at + 3..].chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
        if name.is_empty() {
            continue;
        }
        let indent = &line[..line.len() - t.len()];
        let close = format!("{indent}}}");
        let mut end = None;
        for (j, l) in lines.iter().enumerate().skip(i) {
            if l.trim_end().ends_with(';') && !lines[i..j].iter().any(|x| x.trim_end().ends_with('{')) {
                break; // a declaration
            }
            if j == i && l.contains('{') && l.trim_end().ends_with('}') {
                end = Some(j);
                break;
            }
            if j > i && *l == close {
                end = Some(j);
                break;
            }
        }
        if let Some(j) = end {
            out.push((name, i + 1, j - i + 1));
        }
    }
    out
}

#[test]
fn no_function_in_eval_is_over_80_lines() {
    let mut long = Vec::new();
    let mut seen = 0;
    for (path, text) in sources_under("eval") {
        for (name, line, len) in functions(&text) {
            seen += 1;
            if len > 80 {
                long.push(format!("{}:{line} `{name}` has {len} lines", path.display()));
            }
        }
    }
    assert!(seen > 100, "found only {seen} functions in src/eval: the counter is broken");
    assert!(long.is_empty(), "functions in src/eval over 80 lines (split them):\n{}", long.join("\n"));
}

#[test]
fn the_counter_finds_a_long_function() {
    let body: String = (0..81).map(|i| format!("    let x{i} = {i};\n")).collect();
    let text = format!("trait T {{\n    fn decl(&self) -> u32;\n}}\n\nfn long() {{\n{body}}}\n\nfn one() {{}}\n");
    let fs = functions(&text);
    assert_eq!(fs, vec![("long".to_string(), 5, 83), ("one".to_string(), 89, 1)]);
}

#[test]
fn the_operations_know_nothing_of_the_scheduler() {
    // eval/exec.rs (the scheduler) calls the interpreter core and the operations; the
    // operations see only their context (`ops::Ctx`), so there is no import circle.
    let files = sources_under("eval/ops");
    assert!(files.len() >= 5, "eval/ops/ holds one file per operation family");
    for (path, text) in files {
        for line in code_lines(&text) {
            for forbidden in ["exec", "interp", "Deriver", "rayon", "Work"] {
                let hit = line
                    .match_indices(forbidden)
                    .any(|(i, _)| !line[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_'));
                assert!(!hit, "{} names `{forbidden}`: {line}", path.display());
            }
        }
    }
}

/// The public modules, found by walking `pub mod NAME;` from `lib.rs` (a `pub(crate) mod`
/// or a private one is not followed): `fnt::eval::exec`, …
fn public_modules() -> Vec<String> {
    fn walk(file: &Path, path: &str, out: &mut Vec<String>) {
        let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        for line in code_lines(&text) {
            let Some(name) = line.trim().strip_prefix("pub mod ").and_then(|r| r.strip_suffix(';')) else {
                continue;
            };
            let child = format!("{path}::{name}");
            let dir = file.parent().unwrap();
            let stem = file.file_stem().unwrap().to_string_lossy();
            // `src/eval/mod.rs` and `src/lib.rs` hold their children beside them,
            // `src/lang.rs` (were there one) in `src/lang/`.
            let base = if stem == "mod" || stem == "lib" { dir.to_path_buf() } else { dir.join(&*stem) };
            let (flat, nested) = (base.join(format!("{name}.rs")), base.join(name).join("mod.rs"));
            out.push(child.clone());
            walk(if flat.exists() { &flat } else { &nested }, &child, out);
        }
    }
    let mut out = Vec::new();
    walk(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs"), "fnt", &mut out);
    out
}

#[test]
fn every_public_module_is_listed_in_the_architecture() {
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/ARCHITECTURE.md")).unwrap();
    let section = doc.split("## The public API").nth(1).and_then(|s| s.split("\n## ").next()).expect("the section");
    let public = public_modules();
    assert!(public.len() > 20 && public.contains(&"fnt::eval::exec".to_string()), "{public:?}");
    // Top-level modules are public as a rule; the submodules are each named.
    let unlisted: Vec<&String> =
        public.iter().filter(|m| m.matches("::").count() > 1 && !section.contains(&format!("`{m}`"))).collect();
    assert!(unlisted.is_empty(), "public but not in docs/ARCHITECTURE.md's public API: {unlisted:?}");
    for (i, _) in section.match_indices("`fnt::") {
        let named: String = section[i + 1..].chars().take_while(|c| *c != '`').collect();
        assert!(public.contains(&named), "docs/ARCHITECTURE.md names `{named}`, which is not a public module");
    }
}
