//! `fnt serve`: the editor page (parameter panel, 3D view, source) of one rule file.

use crate::cli::output::Out;
use clap::Args;
use fnt::diag::Diagnostic;
use fnt::driver::Failure;
use fnt::lang::codes::Code;
use fnt::span::SourceMap;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `fnt serve`.
#[derive(Args)]
pub struct ServeArgs {
    /// The rule file (the server reads its folder and writes only this file, on save).
    file: PathBuf,
    /// Port to listen on (0: any free port).
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// Address to listen on; the default is loopback only.
    #[arg(long, default_value = "127.0.0.1")]
    bind: std::net::IpAddr,
    /// Open the page in a browser (with xdg-open).
    #[arg(long)]
    open: bool,
}

/// Serves until stopped; refuses the global read flags, which the server does not obey.
pub fn run(out: &Out, args: &ServeArgs) -> Result<(), ExitCode> {
    // The read flags are global, so `fnt serve --help` lists them; the server has its
    // own fixed policy, and silently ignoring them would be a lie.
    let r = &out.read;
    if r.root.is_some() || !r.allow.is_empty() || r.max_bytes != fnt::fs::DEFAULT_MAX_READ_BYTES {
        let d = Diagnostic::global(
            Code::Serve,
            "--root, --allow-read and --max-read-bytes do not apply to fnt serve: it reads only inside \
             the served file's folder, each file up to 1 MiB (see docs/serve.md)",
        );
        return Err(out.failure(&Failure { sources: SourceMap::default(), diagnostics: vec![d] }));
    }
    fnt::serve::run(&args.file, std::net::SocketAddr::new(args.bind, args.port), args.open)
        .map_err(|d| out.failure(&Failure { sources: SourceMap::default(), diagnostics: vec![d] }))
}
