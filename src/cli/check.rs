//! `fnt check`: parse and check a rule file, and report every problem found.

use crate::cli::output::{plural, Out};
use clap::{Args, ValueEnum};
use fnt::diag;
use fnt::driver;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `fnt check`.
#[derive(Args)]
pub struct CheckArgs {
    /// The rule file.
    file: PathBuf,
    /// `human` (miette reports) or `json` (one object per line, for editors).
    #[arg(long, value_enum, default_value = "human")]
    format: Format,
}

#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum Format {
    Human,
    Json,
}

/// Reports the warnings and errors; exit code 1 when there is an error.
pub fn run(out: &Out, args: &CheckArgs) -> Result<(), ExitCode> {
    let file = &args.file;
    let (sources, diags) = match driver::compile_file_with(file, &out.read) {
        Ok(c) => (c.program.sources, c.warnings),
        Err(f) => (f.sources, f.diagnostics),
    };
    if args.format == Format::Json {
        for d in &diags {
            outln!("{}", diag::to_json(d, &sources));
        }
    } else {
        out.report(&sources, &diags);
        let e = diags.iter().filter(|d| d.is_error()).count();
        let w = diags.len() - e;
        if e == 0 {
            errln!("{}: ok ({w} warning{})", file.display(), if w == 1 { "" } else { "s" });
        } else {
            errln!("error: {e} error{} and {w} warning{} in {}", plural(e), plural(w), file.display());
        }
    }
    if diags.iter().any(|d| d.is_error()) {
        return Err(ExitCode::from(1));
    }
    Ok(())
}
