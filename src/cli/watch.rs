//! `fnt watch`: rebuild a model every time the rule file (or a file in its folder) changes.

use crate::cli::output::Out;
use crate::cli::run::{self, RunArgs};
use clap::Args;
use fnt::driver::Failure;
use fnt::span::SourceMap;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `fnt watch`.
#[derive(Args)]
pub struct WatchArgs {
    #[command(flatten)]
    run: RunArgs,
    /// The model to write (.glb or .gltf).
    #[arg(short, long)]
    output: PathBuf,
}

/// Watches until stopped.
pub fn run(out: &Out, args: WatchArgs) -> Result<(), ExitCode> {
    let ov = run::overrides(&args.run)
        .map_err(|d| out.failure(&Failure { sources: SourceMap::default(), diagnostics: vec![d] }))?;
    let opts = fnt::serve::watch::WatchOptions {
        file: args.run.file.clone(),
        output: args.output,
        preset: ov.preset,
        sets: ov.sets,
        seed: args.run.seed,
        style: out.style,
    };
    fnt::serve::watch::run(&opts)
        .map_err(|d| out.failure(&Failure { sources: SourceMap::default(), diagnostics: vec![d] }))
}
