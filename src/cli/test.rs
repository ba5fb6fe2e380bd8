//! `fnt test`: run the `test` blocks of a rule file, or of every `.fnt` file in a folder.

use crate::cli::output::Out;
use clap::Args;
use fnt::diag::{self, Diagnostic};
use fnt::driver;
use fnt::span::SourceMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Arguments of `fnt test`.
#[derive(Args)]
pub struct TestArgs {
    /// A rule file, or a directory searched for `.fnt` files.
    path: PathBuf,
    /// Only run tests whose name contains this text.
    #[arg(long)]
    filter: Option<String>,
}

/// A failed test or a file that did not compile: its sources, its name and why.
type Failed = (SourceMap, String, Vec<Diagnostic>);

/// Runs the tests, printing a line each and the failures after; exit code 1 if one failed.
pub fn run(out: &Out, args: &TestArgs) -> Result<(), ExitCode> {
    let path = &args.path;
    if !path.exists() {
        errln!("error: `{}` does not exist", path.display());
        return Err(ExitCode::from(1));
    }
    let files = fnt_files(path);
    let t0 = Instant::now();
    let (mut passed, mut failed, mut broken) = (0usize, 0usize, 0usize);
    let mut reports: Vec<Failed> = Vec::new();
    for f in &files {
        let stem = f.file_stem().and_then(|s| s.to_str()).unwrap_or("file").to_string();
        let c = match driver::compile_file_with(f, &out.read) {
            Ok(c) => c,
            Err(fail) => {
                outln!("test {stem} ... FAILED (the file does not compile)");
                broken += 1;
                reports.push((fail.sources, format!("{stem} (compile)"), fail.diagnostics));
                continue;
            }
        };
        for r in fnt::testing::run_tests(&c.ruleset, args.filter.as_deref()) {
            let name = format!("{stem}::{}", r.name);
            if r.passed() {
                outln!("test {name} ... ok");
                passed += 1;
            } else {
                outln!("test {name} ... FAILED");
                failed += 1;
                reports.push((c.program.sources.clone(), name, r.failures));
            }
        }
    }
    print_failures(out, &reports);
    let failed_total = failed + broken;
    outln!(
        "\ntest result: {}. {passed} passed; {failed_total} failed; finished in {:.2}s",
        if failed_total == 0 { "ok" } else { "FAILED" },
        t0.elapsed().as_secs_f64()
    );
    if failed_total > 0 {
        return Err(ExitCode::from(1));
    }
    Ok(())
}

/// The diagnostics of each failure, on stdout after the test lines.
fn print_failures(out: &Out, reports: &[Failed]) {
    if reports.is_empty() {
        return;
    }
    outln!("\nfailures:\n");
    for (sources, name, diags) in reports {
        outln!("---- {name} ----");
        for d in diags {
            out!("{}", diag::render(d, sources, out.style));
        }
    }
}

/// The `.fnt` files under `path`, each once (the shared walk: each real folder entered
/// once, links to folders not followed; links to files are tested).
fn fnt_files(path: &Path) -> Vec<PathBuf> {
    fnt::fs::walk_files(path, "fnt").readable()
}
