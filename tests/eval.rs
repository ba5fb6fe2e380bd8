//! Data-driven interpreter tests: every `tests/snippets/eval/NAME.fnt` is derived and
//! its shape tree (JSON, floats rounded) compared with `NAME.json` beside it.
//! A first line `# seeds: 1 2` derives under each seed. Regenerate the expectations
//! with `FNT_BLESS=1 cargo test --test eval` and review the diff before committing.

use std::path::{Path, PathBuf};

fn snippets() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snippets/eval");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("tests/snippets/eval exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "fnt"))
        .collect();
    v.sort();
    v
}

fn seeds(text: &str) -> Vec<u64> {
    text.lines()
        .find_map(|l| l.strip_prefix("# seeds:"))
        .map(|s| s.split_whitespace().filter_map(|n| n.parse().ok()).collect())
        .unwrap_or_else(|| vec![0])
}

fn derive_json(path: &Path) -> serde_json::Value {
    let c = match fnt::driver::compile_file(path) {
        Ok(c) => c,
        Err(f) => {
            let msgs: Vec<String> = f.diagnostics.iter().map(|d| format!("{}: {}", d.code, d.message)).collect();
            return serde_json::json!({ "errors": msgs });
        }
    };
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let params = match c.params(&Default::default()) {
        Ok(p) => p,
        Err(f) => {
            return serde_json::json!({ "errors": f.diagnostics.iter().map(|d| d.message.clone()).collect::<Vec<_>>() })
        }
    };
    let mut out = serde_json::Map::new();
    for seed in seeds(&text) {
        let opts = fnt::eval::DeriveOptions { seed, ..Default::default() };
        let v = match c.derive(&params, &opts) {
            Ok(d) => serde_json::json!({
                "warnings": d.warnings.iter().map(|w| w.message.clone()).collect::<Vec<_>>(),
                "tree": fnt::eval::report::to_json(&d.tree),
            }),
            Err(f) => {
                serde_json::json!({ "errors": f.diagnostics.iter().map(|d| d.message.clone()).collect::<Vec<_>>() })
            }
        };
        out.insert(format!("seed {seed}"), v);
    }
    serde_json::Value::Object(out)
}

#[test]
fn eval_snippets_match_their_trees() {
    let bless = std::env::var_os("FNT_BLESS").is_some();
    let mut failed = Vec::new();
    let all = snippets();
    assert!(all.len() >= 15, "the eval snippets are missing");
    for path in all {
        let got = serde_json::to_string_pretty(&derive_json(&path)).unwrap() + "\n";
        let expected_path = path.with_extension("json");
        if bless {
            std::fs::write(&expected_path, &got).unwrap();
            continue;
        }
        match std::fs::read_to_string(&expected_path) {
            Ok(want) if want == got => {}
            Ok(_) => failed.push(format!("{} differs from {}", path.display(), expected_path.display())),
            Err(_) => failed.push(format!("{} has no expectation (run with FNT_BLESS=1)", path.display())),
        }
    }
    assert!(
        failed.is_empty(),
        "{}\n(regenerate with FNT_BLESS=1 cargo test --test integration eval:: and review the diff)",
        failed.join("\n")
    );
}
