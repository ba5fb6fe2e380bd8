//! `fnt fmt`: rewrite rule files in the canonical layout, or with `--check` show the diff.

use crate::cli::output::{plural, Out};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `fnt fmt`.
#[derive(Args)]
pub struct FmtArgs {
    /// Rule files, or directories searched for `.fnt` files.
    #[arg(required = true)]
    paths: Vec<PathBuf>,
    /// Write nothing: print a unified diff and exit 1 when a file is not formatted.
    #[arg(long)]
    check: bool,
}

/// Formats every file; exit code 1 when one cannot be, or with --check is not formatted.
pub fn run(out: &Out, args: &FmtArgs) -> Result<(), ExitCode> {
    let (paths, check) = (&args.paths, args.check);
    if let Some(missing) = paths.iter().find(|p| !p.exists()) {
        eprintln!("error: `{}` does not exist", missing.display());
        return Err(ExitCode::from(1));
    }
    let (mut changed, mut failed) = (0usize, 0usize);
    for f in fnt::fmt::files_to_format(paths) {
        match fnt::fmt::format_file(&f, check) {
            Ok(fnt::fmt::Outcome::Unchanged) => {}
            Ok(fnt::fmt::Outcome::Changed(diff)) => {
                changed += 1;
                if check {
                    print!("{diff}");
                } else {
                    eprintln!("formatted {}", f.display());
                }
            }
            Err((sources, diags)) => {
                failed += 1;
                out.report(&sources, &diags);
            }
        }
    }
    if failed > 0 {
        eprintln!("error: {failed} file{} could not be formatted", plural(failed));
    }
    if check && changed > 0 {
        let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
        eprintln!("error: {changed} file{} not formatted (run `fnt fmt {}`)", plural(changed), names.join(" "));
    }
    if failed > 0 || (check && changed > 0) {
        return Err(ExitCode::from(1));
    }
    Ok(())
}
