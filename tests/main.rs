//! The integration tests: one test crate, with each file of `tests/` a module of it.
//!
//! One crate links the library once instead of once per file, which is most of the time a
//! test build takes. A test's full name is its file and its name, e.g.
//! `cargo test --release --test integration models::every_structural_combination_builds_and_stands_up`;
//! `cargo test --release --test integration lsp::` runs one file's tests.
//!
//! A new test file is a new `mod` line here. The folders beside the files (`snippets/`,
//! `fuzz/`, `lsp/`, `render/`) hold the inputs and the expected outputs the tests read.

mod common;

mod architecture;
mod assets;
mod assets_hostile;
mod budgets;
mod cga;
mod check;
mod cli;
mod divergences;
mod docs_commands;
mod editors;
mod eval;
mod export;
mod fmt;
mod instancing;
mod kill;
mod lenient;
mod lots;
mod lsp;
mod lsp_fuzz;
mod models;
mod occlusion;
mod parallel;
mod pbr;
mod pipeline_fuzz;
mod progress;
mod props;
mod prose;
mod render;
mod reports;
mod roofs;
mod rule_tests;
mod security;
mod serve;
mod serve_fuzz;
mod setback;
mod syntax;
mod texcache;
mod textures_image;

/// A file of `tests/` without its `mod` line above would never be compiled, let alone run.
#[test]
fn every_test_file_is_a_module() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    let main = std::fs::read_to_string(dir.join("main.rs")).unwrap();
    let mut missing = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let stem = path.file_stem().unwrap_or_default().to_string_lossy().into_owned();
        if path.extension().is_some_and(|e| e == "rs") && stem != "main" && !main.contains(&format!("\nmod {stem};\n"))
        {
            missing.push(format!("tests/{stem}.rs"));
        }
    }
    missing.sort();
    assert!(missing.is_empty(), "{missing:?} not compiled: add `mod NAME;` for each to tests/main.rs");
}
