//! The `fnt` command line: parses the arguments and calls the subcommand's module in
//! [`cli`] (check, tree, build, params, test, fmt, lsp, serve, watch) or `fnt::render::cli`.

#![allow(clippy::result_large_err)] // diagnostics travel only on the error path

mod cli;

use clap::{Parser, Subcommand, ValueEnum};
use cli::output::Out;
use fnt::diag::Style;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

/// The derive makes and drops hundreds of thousands of small vectors a second: glibc's malloc
/// and free were a third of its instructions; mimalloc's thread-local free lists are not.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// fnt — a shape-grammar compiler: CGA-style `.fnt` rule files to glTF 2.0 models.
#[derive(Parser)]
#[command(name = "fnt", version, about, long_about = None, after_help = "Examples:\n  fnt build rules/shadirvan.fnt --preset ayasofya -o ayasofya.glb\n  fnt check rules/shadirvan.fnt\n  fnt tree rules/shadirvan.fnt --set column_count=6 --stats\n  fnt params rules/shadirvan.fnt\n  fnt test rules/")]
struct Cli {
    /// When to colour diagnostics.
    #[arg(long, value_enum, default_value = "auto", global = true)]
    color: ColorChoice,
    /// The folder a rule file, its imports and its assets (or a model given to `render`, and
    /// its buffers and images) may read (default: that file's folder). Symlinks are resolved
    /// before the check; see docs/security.md.
    #[arg(long, global = true, value_name = "DIR")]
    root: Option<PathBuf>,
    /// Also allow reading inside DIR (repeatable).
    #[arg(long = "allow-read", global = true, value_name = "DIR")]
    allow_read: Vec<PathBuf>,
    /// Largest file fnt reads (a rule file, an import, an asset or its buffer), in bytes.
    #[arg(long, global = true, value_name = "BYTES", default_value_t = fnt::fs::DEFAULT_MAX_READ_BYTES)]
    max_read_bytes: u64,
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum ColorChoice {
    Auto,
    Always,
    Never,
}

#[derive(Subcommand)]
enum Command {
    /// Parse and check a rule file; report every problem found.
    Check(cli::check::CheckArgs),
    /// Derive the shape tree and print it (text, or JSON with --json).
    Tree(cli::tree::TreeArgs),
    /// Compile a rule file to a glTF 2.0 model (.glb or .gltf).
    Build(cli::build::BuildArgs),
    /// List the attrs (the parameter panel) and presets of a rule file.
    Params(cli::params::ParamsArgs),
    /// Render a rule file or a glTF model to a PNG with fnt's own software renderer.
    Render(fnt::render::cli::RenderArgs),
    /// Run the `test` blocks of rule files.
    Test(cli::test::TestArgs),
    /// Rewrite rule files in the canonical layout, keeping every comment.
    Fmt(cli::fmt::FmtArgs),
    /// Run the language server on stdin and stdout (for editors; see docs/editors.md).
    Lsp,
    /// Serve the editor page: parameter panel, 3D view and source of a rule file, live.
    Serve(cli::serve::ServeArgs),
    /// Rebuild a model every time the rule file (or a file in its folder) changes.
    Watch(cli::watch::WatchArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let colour = match cli.color {
        ColorChoice::Always => true,
        ColorChoice::Never => false,
        ColorChoice::Auto => std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none(),
    };
    let read = fnt::fs::ReadOptions { root: cli.root, allow: cli.allow_read, max_bytes: cli.max_read_bytes };
    let out = Out { style: if colour { Style::Colour } else { Style::Plain }, read };
    let code = match run(&out, cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(code) => code,
    };
    // The last of the output may still be buffered; a failure to write it is a failure too.
    if std::io::Write::flush(&mut std::io::stdout()).is_err() {
        return ExitCode::from(1);
    }
    code
}

/// Calls the subcommand; its error is the exit code, its diagnostics already printed.
fn run(out: &Out, cmd: Command) -> Result<(), ExitCode> {
    match cmd {
        Command::Check(args) => cli::check::run(out, &args),
        Command::Tree(args) => cli::tree::run(out, &args),
        Command::Build(args) => cli::build::run(out, args),
        Command::Params(args) => cli::params::run(out, &args),
        Command::Render(args) => fnt::render::cli::run(&args, out.style, &out.read).map_err(|()| ExitCode::from(1)),
        Command::Test(args) => cli::test::run(out, &args),
        Command::Fmt(args) => cli::fmt::run(out, &args),
        Command::Lsp => cli::lsp::run(),
        Command::Serve(args) => cli::serve::run(out, &args),
        Command::Watch(args) => cli::watch::run(out, args),
    }
}
