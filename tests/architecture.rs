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
    assert_only(&dependencies(), "geom", &["diag", "span", "fs", "lang"]);
}

#[test]
fn fs_is_a_leaf() {
    // The read policy is handed to `fs::asset_path`; `fs` never reads the source map.
    assert_only(&dependencies(), "fs", &[]);
}

#[test]
fn check_never_evaluates_shapes() {
    assert_only(&dependencies(), "check", &["ast", "diag", "span", "syntax", "lang"]);
}

#[test]
fn eval_never_imports_the_checker() {
    let deps = dependencies();
    assert_only(&deps, "eval", &["ast", "diag", "span", "syntax", "lang", "geom", "fs", "threads"]);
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

/// The library's source files by module path (`["eval", "exec"]` → `src/eval/exec.rs`,
/// `[]` → `src/lib.rs`), found by following `mod NAME;` from `lib.rs` (test-only modules
/// left out), with each file's code (see [`code_lines`]) as one text.
fn module_files() -> BTreeMap<Vec<String>, (String, String)> {
    fn walk(src: &Path, file: &Path, path: Vec<String>, out: &mut BTreeMap<Vec<String>, (String, String)>) {
        let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        if text.contains("\n#![cfg(test)]") {
            return;
        }
        let code: String = code_lines(&text).flat_map(|l| [l, "\n"]).collect();
        let dir = file.parent().unwrap();
        let stem = file.file_stem().unwrap().to_string_lossy();
        let base = if stem == "mod" || stem == "lib" { dir.to_path_buf() } else { dir.join(&*stem) };
        for name in child_modules(&code) {
            let (flat, nested) = (base.join(format!("{name}.rs")), base.join(&name).join("mod.rs"));
            let mut child = path.clone();
            child.push(name);
            walk(src, if flat.exists() { &flat } else { &nested }, child, out);
        }
        let rel = file.strip_prefix(src).unwrap().to_string_lossy().into_owned();
        out.insert(path, (rel, code));
    }
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut out = BTreeMap::new();
    walk(&src, &src.join("lib.rs"), Vec::new(), &mut out);
    out
}

/// The modules a file declares with `mod NAME;` (any visibility).
fn child_modules(code: &str) -> Vec<String> {
    code.lines()
        .filter_map(|l| {
            let t = l.trim();
            let t = t.strip_prefix("pub(crate) ").or_else(|| t.strip_prefix("pub ")).unwrap_or(t);
            t.strip_prefix("mod ").and_then(|r| r.strip_suffix(';')).map(str::to_string)
        })
        .collect()
}

/// Every path in `code` that starts at `crate`, `super`, `self` or one of `children`, as
/// its segments, with `use` groups expanded (`crate::a::{b, c::d}` → `crate::a::b`,
/// `crate::a::c::d`); the flag tells a path in a `pub use` (a re-export) apart.
fn paths_in(code: &str, children: &[String]) -> Vec<(Vec<String>, bool)> {
    fn ident(c: char) -> bool {
        c.is_ascii_alphanumeric() || c == '_'
    }
    /// Reads a path's tail at `at` (after `prefix`), pushing every expansion to `out`.
    fn tail(s: &[char], mut at: usize, prefix: Vec<String>, out: &mut Vec<Vec<String>>) -> usize {
        let mut path = prefix;
        loop {
            while s.get(at) == Some(&' ') || s.get(at) == Some(&'\n') {
                at += 1;
            }
            if s.get(at) == Some(&'{') {
                at += 1;
                loop {
                    while s.get(at).is_some_and(|c| c.is_whitespace() || *c == ',') {
                        at += 1;
                    }
                    match s.get(at) {
                        None => return at,
                        Some('}') => return at + 1,
                        _ => {}
                    }
                    let before = at;
                    at = tail(s, at, path.clone(), out);
                    if at == before {
                        at += 1; // `*` or `self` inside a group
                    }
                }
            }
            let start = at;
            while s.get(at).is_some_and(|&c| ident(c)) {
                at += 1;
            }
            if at == start {
                break;
            }
            path.push(s[start..at].iter().collect());
            if s.get(at) == Some(&':') && s.get(at + 1) == Some(&':') {
                at += 2;
            } else {
                break;
            }
        }
        if !path.is_empty() {
            out.push(path);
        }
        at
    }
    let s: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < s.len() {
        if ident(s[i]) && (i == 0 || !(ident(s[i - 1]) || s[i - 1] == ':')) {
            let end = (i..s.len()).find(|&j| !ident(s[j])).unwrap_or(s.len());
            let word: String = s[i..end].iter().collect();
            let rooted = ["crate", "super", "self"].contains(&word.as_str()) || children.contains(&word);
            if rooted && s.get(end) == Some(&':') && s.get(end + 1) == Some(&':') {
                let line_start = s[..i].iter().rposition(|&c| c == '\n' || c == ';').map_or(0, |p| p + 1);
                let head: String = s[line_start..i].iter().collect();
                let re_export = head.trim_start().starts_with("pub") && head.contains("use ");
                let mut found = Vec::new();
                i = tail(&s, end + 2, vec![word], &mut found);
                out.extend(found.into_iter().map(|p| (p, re_export)));
                continue;
            }
            i = end;
            continue;
        }
        i += 1;
    }
    out
}

/// The file-level import graph of the library: file → the files its code names.
///
/// A path names the deepest module it reaches (`crate::geom::asset::Fit` →
/// `geom/asset/mod.rs`); an item that module re-exports (`pub use fit::Fit;`) is followed
/// to the file that defines it, and a re-export is not itself a use of that file. A module
/// and the modules nested in it are one unit (`ops/mod.rs` runs each family, which takes
/// its `Ctx`): the uses between them are left out.
fn file_graph() -> BTreeMap<String, BTreeSet<String>> {
    let files = module_files();
    let resolve_start = |module: &[String], p: &[String]| -> Vec<String> {
        let mut base = module.to_vec();
        let mut rest = p;
        match p[0].as_str() {
            "crate" => (base.clear(), rest = &p[1..]).1,
            "self" => rest = &p[1..],
            "super" => {
                while rest.first().is_some_and(|s| s == "super") {
                    base.pop();
                    rest = &rest[1..];
                }
            }
            _ => {}
        }
        base.extend(rest.iter().cloned());
        base
    };
    // (module, item) → the absolute path a `pub use` gives it.
    let mut re_exports: BTreeMap<(Vec<String>, String), Vec<String>> = BTreeMap::new();
    for (module, (_, code)) in &files {
        for (p, re_export) in paths_in(code, &child_modules(code)) {
            if re_export {
                let full = resolve_start(module, &p);
                re_exports.insert((module.clone(), full.last().unwrap().clone()), full);
            }
        }
    }
    // The file an absolute path leads to: down the modules, then through re-exports.
    let target = |full: &[String]| -> Vec<String> {
        let mut full = full.to_vec();
        for _ in 0..8 {
            let depth = (0..=full.len()).rev().find(|&d| files.contains_key(&full[..d])).unwrap_or(0);
            match full.get(depth).and_then(|item| re_exports.get(&(full[..depth].to_vec(), item.clone()))) {
                Some(next) if *next != full => full = next.clone(),
                _ => return full[..depth].to_vec(),
            }
        }
        full
    };
    let mut graph = BTreeMap::new();
    for (module, (file, code)) in &files {
        let mut uses = BTreeSet::new();
        for (p, re_export) in paths_in(code, &child_modules(code)) {
            let to_module = target(&resolve_start(module, &p));
            let nested = to_module.starts_with(module) || module.starts_with(&to_module);
            if !re_export && !nested {
                let to = &files[&to_module].0;
                if to != file {
                    uses.insert(to.clone());
                }
            }
        }
        graph.insert(file.clone(), uses);
    }
    graph
}

/// A circle in `graph` (its files in order), if there is one.
fn a_circle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    // Depth-first, colouring files: on the path (1) or done (2); an edge back to a file on
    // the path closes a circle.
    fn visit(
        f: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(f.to_string(), 1);
        path.push(f.to_string());
        for to in graph.get(f).into_iter().flatten() {
            match state.get(to.as_str()) {
                Some(1) => {
                    let at = path.iter().position(|p| p == to).unwrap();
                    return Some(path[at..].to_vec());
                }
                Some(_) => {}
                None => {
                    if let Some(c) = visit(to, graph, state, path) {
                        return Some(c);
                    }
                }
            }
        }
        path.pop();
        state.insert(f.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for f in graph.keys() {
        if !state.contains_key(f.as_str()) {
            if let Some(c) = visit(f, graph, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn no_import_circle_between_files() {
    let graph = file_graph();
    assert!(graph.len() > 80 && graph["lib.rs"].is_empty(), "the file graph is broken: {graph:?}");
    assert!(graph["geom/asset/gltf.rs"].contains("geom/asset/loaded.rs"), "{:?}", graph["geom/asset/gltf.rs"]);
    // Through `geom`'s re-export of `Mesh`, not to `geom/mod.rs`.
    assert!(graph["scene.rs"].contains("geom/mesh.rs"), "{:?}", graph["scene.rs"]);
    if let Some(c) = a_circle(&graph) {
        panic!("an import circle between files: {} -> {}", c.join(" -> "), c[0]);
    }
}

#[test]
fn the_circle_check_finds_a_circle_between_two_files() {
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    graph.entry("a.rs".into()).or_default().insert("b.rs".into());
    graph.entry("b.rs".into()).or_default().insert("c.rs".into());
    assert_eq!(a_circle(&graph), None);
    graph.entry("c.rs".into()).or_default().insert("a.rs".into());
    assert_eq!(a_circle(&graph), Some(vec!["a.rs".to_string(), "b.rs".into(), "c.rs".into()]));
    let code = "use super::{image_file::ImageData, Mesh};\npub use fit::{Fit, FIT_WORDS};\nlet x = crate::geom::asset::parse_gltf(b);\n";
    let paths = paths_in(code, &["fit".to_string()]);
    let want = [
        (vec!["super", "image_file", "ImageData"], false),
        (vec!["super", "Mesh"], false),
        (vec!["fit", "Fit"], true),
        (vec!["fit", "FIT_WORDS"], true),
        (vec!["crate", "geom", "asset", "parse_gltf"], false),
    ];
    let want: Vec<(Vec<String>, bool)> =
        want.iter().map(|(p, r)| (p.iter().map(|s| s.to_string()).collect(), *r)).collect();
    assert_eq!(paths, want);
}
