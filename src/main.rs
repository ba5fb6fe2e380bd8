//! The `fnt` command line: check, tree, build, params, test, serve and watch.

#![allow(clippy::result_large_err)] // diagnostics travel only on the error path

use clap::{Args, Parser, Subcommand, ValueEnum};
use fnt::diag::{self, Diagnostic, Style};
use fnt::driver::{self, Compiled, Failure};
use fnt::eval::{Budget, DeriveOptions, Overrides};
use fnt::lang::codes::Code;
use fnt::span::SourceMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// The derive makes and drops hundreds of thousands of small vectors a second: glibc's malloc
/// and free were a third of its instructions; mimalloc's thread-local free lists are not.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// `print!` that cannot panic: a closed pipe or a full disk on stdout ends the command
/// with exit code 1 (and a line on stderr, when stderr still works).
macro_rules! out {
    ($($t:tt)*) => { write_or_exit(true, format_args!($($t)*)) };
}
/// `println!` that cannot panic (see [`out!`]).
macro_rules! outln {
    () => { write_or_exit(true, format_args!("\n")) };
    ($($t:tt)*) => { write_or_exit(true, format_args!("{}\n", format_args!($($t)*))) };
}
/// `eprint!` that cannot panic: an unwritable stderr ends the command with exit code 1.
macro_rules! err {
    ($($t:tt)*) => { write_or_exit(false, format_args!($($t)*)) };
}
/// `eprintln!` that cannot panic (see [`err!`]).
macro_rules! errln {
    ($($t:tt)*) => { write_or_exit(false, format_args!("{}\n", format_args!($($t)*))) };
}

/// Exiting here, not returning an error through every caller, is safe: nothing is left half
/// written, since an output file is complete (renamed into place) before any message about
/// it is printed.
fn write_or_exit(stdout: bool, args: std::fmt::Arguments) {
    use std::io::Write;
    let written =
        if stdout { std::io::stdout().lock().write_fmt(args) } else { std::io::stderr().lock().write_fmt(args) };
    if let Err(e) = written {
        // A reader that stopped early (`| head`) is not an error worth a message.
        if stdout && e.kind() != std::io::ErrorKind::BrokenPipe {
            let _ = writeln!(std::io::stderr(), "error: cannot write to stdout: {e}");
        }
        std::process::exit(1);
    }
}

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
    Check {
        /// The rule file.
        file: PathBuf,
        /// `human` (miette reports) or `json` (one object per line, for editors).
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
    },
    /// Derive the shape tree and print it (text, or JSON with --json).
    Tree {
        #[command(flatten)]
        run: RunArgs,
        /// Print the tree as JSON (world-space scopes).
        #[arg(long)]
        json: bool,
        /// Print node and terminal counts per rule and the derive time instead of the tree.
        #[arg(long)]
        stats: bool,
        /// Write what `report(name, value)` collected to this JSON file: per name its
        /// count, sum, mean, min and max (summed over the lots with --lots).
        #[arg(long, value_name = "FILE")]
        report: Option<PathBuf>,
        #[command(flatten)]
        lots: LotsArgs,
    },
    /// Compile a rule file to a glTF 2.0 model (.glb or .gltf).
    Build {
        #[command(flatten)]
        run: RunArgs,
        /// Output file: `.glb` embeds everything; `.gltf` writes `.bin` and `.png` files beside it.
        /// Defaults to the rule file's name with `.glb`, in the current directory.
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Where textures go.
        #[arg(long, value_enum, default_value = "embedded")]
        textures: Textures,
        /// Texture size in pixels (a power of two).
        #[arg(long, default_value_t = 512)]
        texture_size: u32,
        /// Merge all geometry by material (for very large scenes).
        #[arg(long)]
        merge: bool,
        /// Write shapes that share a mesh as one node with EXT_mesh_gpu_instancing: `auto`
        /// for groups of 4 or more, `always`, or `never` (one node per shape). Labelled shapes
        /// always keep their own node.
        #[arg(long, value_enum, default_value = "auto")]
        instancing: InstancingArg,
        /// Most vertices the model may have.
        #[arg(long, default_value_t = 50_000_000)]
        max_vertices: usize,
        /// Print how long each stage took.
        #[arg(long)]
        timings: bool,
        /// No progress spinner (it shows on a terminal when a build takes over a second).
        #[arg(long, short)]
        quiet: bool,
        /// Neither read nor write the texture cache: draw every texture. The cache is in
        /// $FNT_CACHE_DIR, or `fnt` in the user's cache directory ($XDG_CACHE_HOME or
        /// ~/.cache on Linux); the model is the same bytes with it or without.
        #[arg(long)]
        no_cache: bool,
        /// Write what `report(name, value)` collected to this JSON file: per name its
        /// count, sum, mean, min and max (summed over the lots with --lots).
        #[arg(long, value_name = "FILE")]
        report: Option<PathBuf>,
        #[command(flatten)]
        lots: LotsArgs,
    },
    /// List the attrs (the parameter panel) and presets of a rule file.
    Params {
        /// The rule file.
        file: PathBuf,
        /// Print JSON for tools.
        #[arg(long)]
        json: bool,
        /// With --lots: also the attr values each lot's properties set, checked against
        /// @Range and @Enum.
        #[command(flatten)]
        lots: LotsArgs,
    },
    /// Render a rule file or a glTF model to a PNG with fnt's own software renderer.
    Render(fnt::render::cli::RenderArgs),
    /// Run the `test` blocks of rule files.
    Test {
        /// A rule file, or a directory searched for `.fnt` files.
        path: PathBuf,
        /// Only run tests whose name contains this text.
        #[arg(long)]
        filter: Option<String>,
    },
    /// Rewrite rule files in the canonical layout, keeping every comment.
    Fmt {
        /// Rule files, or directories searched for `.fnt` files.
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// Write nothing: print a unified diff and exit 1 when a file is not formatted.
        #[arg(long)]
        check: bool,
    },
    /// Run the language server on stdin and stdout (for editors; see docs/editors.md).
    Lsp,
    /// Serve the editor page: parameter panel, 3D view and source of a rule file, live.
    Serve {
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
    },
    /// Rebuild a model every time the rule file (or a file in its folder) changes.
    Watch {
        #[command(flatten)]
        run: RunArgs,
        /// The model to write (.glb or .gltf).
        #[arg(short, long)]
        output: PathBuf,
    },
}

#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum Format {
    Human,
    Json,
}

#[derive(Clone, Copy, ValueEnum)]
enum InstancingArg {
    Auto,
    Always,
    Never,
}

#[derive(Clone, Copy, ValueEnum)]
enum Textures {
    Embedded,
    External,
    None,
}

/// GIS lots (docs/lots.md).
#[derive(Args)]
struct LotsArgs {
    /// Apply the start rule to every polygon of a GeoJSON FeatureCollection (RFC 7946), as
    /// CityEngine does its lots; a feature's properties named like attrs set them for that
    /// lot. A lot that fails is reported and the others still build (exit status 1).
    #[arg(long, value_name = "FILE")]
    lots: Option<PathBuf>,
    /// How the lots' coordinates are read: `wgs84` (longitude and latitude, projected onto
    /// a plane about the collection's centre) or `metres` (metres east and north in a
    /// projected CRS, such as UTM).
    #[arg(long, value_enum, default_value = "wgs84", requires = "lots", value_name = "CRS")]
    lots_crs: LotsCrs,
}

#[derive(Clone, Copy, ValueEnum)]
enum LotsCrs {
    Wgs84,
    Metres,
}

#[derive(Args)]
struct RunArgs {
    /// The rule file.
    file: PathBuf,
    /// Start from a preset defined in the file.
    #[arg(long)]
    preset: Option<String>,
    /// Set an attr: `--set name=value` (repeatable; checked against @Range and @Enum).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Random seed for stochastic rules and rand().
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Deepest shape tree allowed.
    #[arg(long, default_value_t = Budget::default().max_depth)]
    max_depth: u32,
    /// Most shapes allowed.
    #[arg(long, default_value_t = Budget::default().max_shapes)]
    max_shapes: usize,
    /// Threads for deriving, meshing and writing (0: one per core; at most 256). The output
    /// is the same for any number.
    #[arg(long, default_value_t = 0, value_parser = fnt::threads::parse_count)]
    threads: usize,
    /// Most user-function calls the derivation may make (stops runaway recursion).
    #[arg(long, default_value_t = Budget::default().max_steps)]
    max_steps: u64,
    /// Most memory the shape tree and the meshes may take, in bytes or with a unit:
    /// `512M`, `2G`, `1500K`.
    #[arg(long, default_value = "1G", value_parser = parse_bytes)]
    max_memory: usize,
}

/// `1G`, `512M`, `64K`, `1000`: binary units (K = 1024 bytes).
fn parse_bytes(s: &str) -> Result<usize, String> {
    let t = s.trim();
    let (num, unit) = match t.find(|c: char| !c.is_ascii_digit()) {
        Some(i) => t.split_at(i),
        None => (t, ""),
    };
    let shift = match unit.trim().to_ascii_uppercase().trim_end_matches("IB").trim_end_matches('B') {
        "" => 0,
        "K" => 10,
        "M" => 20,
        "G" => 30,
        "T" => 40,
        _ => return Err(format!("`{s}` is not a size: write a number of bytes, or one with K, M or G")),
    };
    let n: usize = num.parse().map_err(|_| format!("`{s}` is not a size: write a number such as 512M or 1G"))?;
    n.checked_mul(1usize << shift).filter(|&b| b > 0).ok_or_else(|| format!("`{s}` is not a usable size"))
}

struct Out {
    style: Style,
    read: fnt::fs::ReadOptions,
}

impl Out {
    fn report(&self, sources: &SourceMap, diags: &[Diagnostic]) {
        // Above a spinner that may be showing, not over it.
        fnt::progress::above(|| {
            for d in diags {
                err!("{}", diag::render(d, sources, self.style));
            }
        })
    }
    fn failure(&self, f: &Failure) -> ExitCode {
        self.report(&f.sources, &f.diagnostics);
        let n = f.diagnostics.iter().filter(|d| d.is_error()).count();
        if n > 0 {
            fnt::progress::above(|| errln!("error: {n} error{} found", if n == 1 { "" } else { "s" }));
        }
        ExitCode::from(1)
    }
}

fn overrides(run: &RunArgs) -> Result<Overrides, Diagnostic> {
    let mut sets = Vec::new();
    for s in &run.sets {
        let Some((k, v)) = s.split_once('=') else {
            return Err(Diagnostic::global(Code::BadSet, format!("--set `{s}` is not of the form name=value")));
        };
        sets.push((k.trim().to_string(), v.to_string()));
    }
    Ok(Overrides { preset: run.preset.clone(), sets, values: Vec::new() })
}

fn compile(out: &Out, run: &RunArgs) -> Result<Compiled, ExitCode> {
    let c = driver::compile_file_with(&run.file, &out.read).map_err(|f| out.failure(&f))?;
    out.report(&c.program.sources, &c.warnings);
    Ok(c)
}

fn derive(out: &Out, run: &RunArgs) -> Result<(Compiled, fnt::eval::Derivation, f64), ExitCode> {
    let c = compile(out, run)?;
    let (d, dt) = derive_compiled(out, run, &c, false)?;
    Ok((c, d, dt))
}

/// `meshed`: the tree will be meshed, so its distinct meshes count against the memory
/// budget while it is derived.
fn derive_compiled(
    out: &Out,
    run: &RunArgs,
    c: &Compiled,
    meshed: bool,
) -> Result<(fnt::eval::Derivation, f64), ExitCode> {
    let ov = overrides(run).map_err(|d| out.failure(&c.fail(vec![d])))?;
    let params = c.params(&ov).map_err(|f| out.failure(&f))?;
    let opts = derive_options(run, meshed);
    let t0 = Instant::now();
    let d = c.derive(&params, &opts).map_err(|f| out.failure(&f))?;
    let dt = t0.elapsed().as_secs_f64();
    out.report(&c.program.sources, &d.warnings);
    Ok((d, dt))
}

fn derive_options(run: &RunArgs, meshed: bool) -> DeriveOptions {
    DeriveOptions {
        seed: run.seed,
        budget: Budget {
            max_depth: run.max_depth,
            max_shapes: run.max_shapes,
            max_steps: run.max_steps,
            max_memory: run.max_memory,
        },
        threads: run.threads,
        // Streamed as the derivation makes them, so they are never all held at once.
        printer: Some(fnt::eval::exec::Printer(std::sync::Arc::new(|line: &str| {
            fnt::progress::above(|| errln!("print: {line}"))
        }))),
        count_meshes: meshed,
        ..DeriveOptions::default()
    }
}

/// The lots of `--lots`, each derived: the ones that built with their derivations, and
/// how many failed (each failure and every distinct warning already reported).
struct LotsRun {
    lots: fnt::lots::Lots,
    built: Vec<(usize, fnt::eval::Derivation)>,
    failed: Vec<String>,
    seconds: f64,
}

fn read_lots(out: &Out, la: &LotsArgs, path: &Path) -> Result<fnt::lots::Lots, ExitCode> {
    let crs = match la.lots_crs {
        LotsCrs::Wgs84 => fnt::lots::Crs::Wgs84,
        LotsCrs::Metres => fnt::lots::Crs::Metres,
    };
    fnt::lots::read(path, crs, out.read.max_bytes).map_err(|d| out.failure(&Failure::global(d)))
}

fn derive_lots(out: &Out, run: &RunArgs, c: &Compiled, la: &LotsArgs, meshed: bool) -> Result<LotsRun, ExitCode> {
    let path = la.lots.as_deref().unwrap_or(Path::new(""));
    let lots = read_lots(out, la, path)?;
    let ov = overrides(run).map_err(|d| out.failure(&c.fail(vec![d])))?;
    // Bad --set or --preset values are everybody's error, not one lot's.
    c.params(&ov).map_err(|f| out.failure(&f))?;
    let t0 = Instant::now();
    let results = fnt::lots::derive(c, &lots.lots, &ov, &derive_options(run, meshed));
    let seconds = t0.elapsed().as_secs_f64();
    // Failures in the file's order, whether the feature could not be read or not derived.
    let mut failures: Vec<(usize, String, Vec<Diagnostic>)> =
        lots.failed.iter().map(|(f, who, d)| (*f, who.clone(), vec![d.clone()])).collect();
    let mut warnings: Vec<Diagnostic> = Vec::new();
    let mut built = Vec::new();
    for (i, r) in results.into_iter().enumerate() {
        let lot = &lots.lots[i];
        match r {
            Ok(d) => {
                for w in &d.warnings {
                    if !warnings.contains(w) {
                        warnings.push(w.clone());
                    }
                }
                built.push((i, d));
            }
            // Each error already names the lot (`fnt::lots::derive`).
            Err(ds) => failures.push((lot.feature, lot.name(), ds)),
        }
    }
    failures.sort_by_key(|f| f.0);
    for (_, _, ds) in &failures {
        out.report(&c.program.sources, ds);
    }
    let failed: Vec<String> = failures.into_iter().map(|f| f.1).collect();
    out.report(&c.program.sources, &warnings);
    if built.is_empty() {
        let d = Diagnostic::global(
            Code::Lots,
            format!("no lot of `{}` could be built ({} failed)", lots.file, failed.len()),
        );
        return Err(out.failure(&Failure::global(d)));
    }
    Ok(LotsRun { lots, built, failed, seconds })
}

impl LotsRun {
    /// Says which lots failed; the exit status then is 1.
    fn finish(&self, out: &Out) -> Result<(), ExitCode> {
        if self.failed.is_empty() {
            return Ok(());
        }
        let total = self.lots.lots.len() + self.lots.failed.len();
        let d = Diagnostic::global(
            Code::Lots,
            format!("{} of {total} lots of `{}` failed: {}", self.failed.len(), self.lots.file, self.failed.join("; ")),
        )
        .with_help("the other lots were built; fix the features named above");
        out.report(&SourceMap::default(), &[d]);
        Err(ExitCode::from(1))
    }
}

/// The rule file (the input or an import) that writing `output` would replace, if any.
fn overwrites_a_source(output: &Path, c: &Compiled) -> Option<String> {
    let target = std::fs::canonicalize(output).ok()?;
    c.program.sources.files().iter().find(|f| f.path.as_deref() == Some(target.as_path())).map(|f| f.name.clone())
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

fn run(out: &Out, cmd: Command) -> Result<(), ExitCode> {
    match cmd {
        Command::Check { file, format } => {
            let (sources, diags) = match driver::compile_file_with(&file, &out.read) {
                Ok(c) => (c.program.sources, c.warnings),
                Err(f) => (f.sources, f.diagnostics),
            };
            if format == Format::Json {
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
        }
        Command::Tree { run, json, stats, report, lots } => {
            if let Some(p) = &report {
                fnt::export::check_json_output(p, "--report").map_err(|d| out.failure(&Failure::global(d)))?;
            }
            // One tree, or one a lot (named) with --lots.
            let (trees, dt, lots_run) = if lots.lots.is_some() {
                let c = compile(out, &run)?;
                let mut lr = derive_lots(out, &run, &c, &lots, false)?;
                let trees: Vec<(Option<String>, fnt::eval::Derivation)> =
                    std::mem::take(&mut lr.built).into_iter().map(|(i, d)| (Some(lr.lots.lots[i].name()), d)).collect();
                let dt = lr.seconds;
                (trees, dt, Some(lr))
            } else {
                let (_, d, dt) = derive(out, &run)?;
                (vec![(None, d)], dt, None)
            };
            if stats {
                let mut st: std::collections::BTreeMap<String, (usize, usize)> = Default::default();
                for (_, d) in &trees {
                    for (name, (n, t)) in fnt::eval::report::stats(&d.tree) {
                        let e = st.entry(name).or_default();
                        e.0 += n;
                        e.1 += t;
                    }
                }
                outln!("{:<32} {:>10} {:>10}", "rule", "nodes", "terminals");
                for (name, (n, t)) in &st {
                    outln!("{name:<32} {n:>10} {t:>10}");
                }
                let total_t: usize = st.values().map(|v| v.1).sum();
                let nodes: usize = trees.iter().map(|(_, d)| d.tree.nodes.len()).sum();
                outln!("{:<32} {:>10} {:>10}", "total", nodes, total_t);
                outln!("derive time: {:.3} ms", dt * 1e3);
                let node = std::mem::size_of::<fnt::eval::Node>();
                let side: usize = trees
                    .iter()
                    .flat_map(|(_, d)| &d.tree.polys)
                    .map(|p| std::mem::size_of_val(p) + 8 * p.outer.len())
                    .sum();
                outln!(
                    "memory: {node} bytes per node, {} bytes per node with polygons and looks",
                    (node * nodes + side) / nodes.max(1)
                );
            } else if json {
                // Streamed: a document of millions of nodes is never built in memory.
                let mut w = std::io::BufWriter::new(std::io::stdout().lock());
                let written = write_trees_json(&trees, &mut w).and_then(|_| std::io::Write::flush(&mut w));
                if let Err(e) = written {
                    // As `outln!` does: say why, except to a reader that went away.
                    if e.kind() != std::io::ErrorKind::BrokenPipe {
                        errln!("error: cannot write to stdout: {e}");
                    }
                    return Err(ExitCode::from(1));
                }
            } else {
                for (name, d) in &trees {
                    if let Some(name) = name {
                        outln!("# {name}");
                    }
                    out!("{}", fnt::eval::report::to_text(&d.tree));
                }
            }
            if let Some(p) = &report {
                write_reports(out, p, trees.iter().map(|(_, d)| &d.tree))?;
            }
            if let Some(lr) = lots_run {
                lr.finish(out)?;
            }
        }
        Command::Build {
            run,
            output,
            textures,
            texture_size,
            merge,
            instancing,
            max_vertices,
            timings,
            quiet,
            no_cache,
            report,
            lots,
        } => {
            let t0 = Instant::now();
            let path =
                output.unwrap_or_else(|| PathBuf::from(run.file.file_stem().unwrap_or_default()).with_extension("glb"));
            let eopts = fnt::export::ExportOptions {
                textures: match textures {
                    Textures::Embedded => fnt::export::TextureMode::Embedded,
                    Textures::External => fnt::export::TextureMode::External,
                    Textures::None => fnt::export::TextureMode::None,
                },
                texture_size,
                merge,
                instancing: match instancing {
                    InstancingArg::Auto => fnt::export::Instancing::Auto,
                    InstancingArg::Always => fnt::export::Instancing::Always,
                    InstancingArg::Never => fnt::export::Instancing::Never,
                },
                generator: format!("fnt {}", env!("CARGO_PKG_VERSION")),
                cache: (!no_cache).then(|| std::sync::Arc::new(fnt::export::TextureCache::from_env())),
                threads: run.threads,
            };
            // Before the derive, which may take long: a wrong name should fail at once.
            fnt::export::check_output(&path, &eopts).map_err(|d| out.failure(&Failure::global(d)))?;
            if let Some(p) = &report {
                fnt::export::check_json_output(p, "--report").map_err(|d| out.failure(&Failure::global(d)))?;
            }
            let progress = fnt::progress::Progress::start(!quiet, "deriving");
            let c = compile(out, &run)?;
            if let Some(input) = overwrites_a_source(&path, &c) {
                let d = Diagnostic::global(
                    fnt::export::OUTPUT_CODE,
                    format!("the output `{}` is the rule file `{input}`, which it would overwrite", path.display()),
                )
                .with_help("choose another output name with -o");
                return Err(out.failure(&c.fail(vec![d])));
            }
            let opts = fnt::mesher::MeshOptions {
                max_vertices,
                max_memory: run.max_memory,
                threads: run.threads,
                ..Default::default()
            };
            let (scene, stats, t_derive, t1, lots_run, trees) = if lots.lots.is_some() {
                let mut lr = derive_lots(out, &run, &c, &lots, true)?;
                progress.stage("meshing");
                let t1 = Instant::now();
                let (scene, stats, trees) = fnt::lots::mesh(&lr.lots.lots, std::mem::take(&mut lr.built), &opts)
                    .map_err(|e| out.failure(&c.fail(vec![e])))?;
                let dt = lr.seconds;
                (scene, stats, dt, t1, Some(lr), trees)
            } else {
                let (d, t_derive) = derive_compiled(out, &run, &c, true)?;
                progress.stage("meshing");
                let t1 = Instant::now();
                let (scene, stats) = fnt::mesher::mesh(&d.tree, &opts).map_err(|e| out.failure(&c.fail(vec![e])))?;
                (scene, stats, t_derive, t1, None, vec![d])
            };
            let t_mesh = t1.elapsed().as_secs_f64();
            if stats.triangles == 0 {
                let trees: Vec<&fnt::eval::ShapeTree> = trees.iter().map(|d| &d.tree).collect();
                out.report(&c.program.sources, &[c.empty_model_warning(&trees)]);
            }
            // The trees are not needed to write the scene: give their memory back while the
            // export allocates its own (it was a third of the peak of a 16x city).
            let reports = report.as_ref().map(|_| collect_reports(trees.iter().map(|d| &d.tree)));
            let freeing = std::thread::spawn(move || drop(trees));
            let t2 = Instant::now();
            progress.stage("writing");
            let ws = fnt::export::write(&scene, &path, &eopts).map_err(|e| out.failure(&c.fail(vec![e])))?;
            progress.finish();
            if timings {
                errln!(
                    "timings: load+check+compile {:.1} ms, derive {:.1} ms, mesh {:.1} ms, export {:.1} ms",
                    (t1.duration_since(t0).as_secs_f64() - t_derive) * 1e3,
                    t_derive * 1e3,
                    t_mesh * 1e3,
                    t2.elapsed().as_secs_f64() * 1e3
                );
                if let Some(cache) = &eopts.cache {
                    let s = cache.stats();
                    errln!("textures: {} from the cache, {} drawn", s.disk_hits + s.memory_hits, s.drawn);
                }
            }
            errln!(
                "wrote {} ({} nodes, {} meshes, {} triangles, {} bytes) in {:.0} ms",
                path.display(),
                ws.nodes,
                stats.unique_meshes,
                stats.triangles,
                ws.bytes,
                t0.elapsed().as_secs_f64() * 1e3
            );
            // The model is in place: nothing of the scene or the trees is needed any more, and
            // freeing millions of nodes one by one takes longer than the system reclaiming
            // the pages at exit (7 % of a 16x city build).
            std::mem::forget(scene);
            drop(freeing);
            if let (Some(p), Some(r)) = (&report, reports) {
                fnt::export::write_json_output(p, &r.to_bytes()).map_err(|e| out.failure(&c.fail(vec![e])))?;
            }
            if let Some(lr) = lots_run {
                lr.finish(out)?;
            }
        }
        Command::Params { file, json, lots } => {
            let c = driver::compile_file_with(&file, &out.read).map_err(|f| out.failure(&f))?;
            let params = c.params(&Overrides::default()).map_err(|f| out.failure(&f))?;
            match &lots.lots {
                None => print_params(&c, &params, json),
                Some(path) => return print_lot_params(out, &c, &params, &read_lots(out, &lots, path)?, json),
            }
        }
        Command::Test { path, filter } => return run_tests(out, &path, filter.as_deref()),
        Command::Fmt { paths, check } => return run_fmt(out, &paths, check),
        Command::Lsp => {
            if let Err(e) = fnt::lsp::run() {
                eprintln!("error: fnt lsp: {e}");
                return Err(ExitCode::from(1));
            }
        }
        Command::Render(args) => {
            return fnt::render::cli::run(&args, out.style, &out.read).map_err(|()| ExitCode::from(1))
        }
        Command::Serve { file, port, bind, open } => {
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
            fnt::serve::run(&file, std::net::SocketAddr::new(bind, port), open)
                .map_err(|d| out.failure(&Failure { sources: SourceMap::default(), diagnostics: vec![d] }))?;
        }
        Command::Watch { run, output } => {
            let ov = overrides(&run)
                .map_err(|d| out.failure(&Failure { sources: SourceMap::default(), diagnostics: vec![d] }))?;
            let opts = fnt::serve::watch::WatchOptions {
                file: run.file.clone(),
                output,
                preset: ov.preset,
                sets: ov.sets,
                seed: run.seed,
                style: out.style,
            };
            fnt::serve::watch::run(&opts)
                .map_err(|d| out.failure(&Failure { sources: SourceMap::default(), diagnostics: vec![d] }))?;
        }
    }
    Ok(())
}

/// `fnt tree --json`: the tree, or with --lots `{"lots": [{"lot": name, "tree": …}, …]}`.
fn write_trees_json(
    trees: &[(Option<String>, fnt::eval::Derivation)],
    w: &mut impl std::io::Write,
) -> std::io::Result<()> {
    if let [(None, d)] = trees {
        return fnt::eval::report::write_json(&d.tree, w);
    }
    w.write_all(b"{\"lots\":[")?;
    for (i, (name, d)) in trees.iter().enumerate() {
        if i > 0 {
            w.write_all(b",")?;
        }
        write!(w, "{{\"lot\":{},\"tree\":", serde_json::Value::from(name.clone().unwrap_or_default()))?;
        fnt::eval::report::write_json(&d.tree, w)?;
        w.write_all(b"}")?;
    }
    w.write_all(b"]}\n")
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

/// `fnt params`: the panel's one writer, shared with `fnt serve` (`fnt::serve::panel`).
fn print_params(c: &Compiled, params: &fnt::eval::Params, json: bool) {
    if json {
        outln!("{}", serde_json::to_string_pretty(&fnt::serve::panel::to_json(c)).unwrap_or_default());
    } else {
        out!("{}", fnt::serve::panel::to_text(c, params));
    }
}

/// `fnt params --lots`: the panel, then what each lot sets (`lots` in the JSON), each lot
/// checked as a build would check it.
fn print_lot_params(
    out: &Out,
    c: &Compiled,
    params: &fnt::eval::Params,
    lots: &fnt::lots::Lots,
    json: bool,
) -> Result<(), ExitCode> {
    let mut rows = Vec::new();
    let mut errors = Vec::new();
    for (_, who, d) in &lots.failed {
        rows.push(serde_json::json!({ "lot": who, "error": d.message }));
        errors.push(d.clone());
    }
    for lot in &lots.lots {
        let checked = fnt::lots::attr_values(lot, &c.ruleset, params).and_then(|vals| {
            let ov = Overrides { values: vals.clone(), ..Overrides::default() };
            fnt::eval::resolve(&c.ruleset, &ov).map(|_| vals).map_err(|ds| fnt::lots::named(lot, ds).remove(0))
        });
        let mut row = serde_json::json!({ "lot": lot.name(), "feature": lot.feature, "polygon": lot.part,
            "node": lot.node_name() });
        match checked {
            Ok(vals) => {
                let set: serde_json::Map<String, serde_json::Value> =
                    vals.iter().map(|(i, v)| (c.ruleset.attrs[*i as usize].name.clone(), v.to_json())).collect();
                row["attrs"] = set.into();
            }
            Err(d) => {
                row["error"] = d.message.clone().into();
                errors.push(d);
            }
        }
        rows.push(row);
    }
    if json {
        let mut panel = fnt::serve::panel::to_json(c);
        panel["lots"] = rows.into();
        outln!("{}", serde_json::to_string_pretty(&panel).unwrap_or_default());
    } else {
        out!("{}", fnt::serve::panel::to_text(c, params));
        outln!("\nlots of {} ({} of them):", lots.file, rows.len());
        for r in &rows {
            let what = match (&r["attrs"], &r["error"]) {
                (serde_json::Value::Object(m), _) if m.is_empty() => "the defaults".to_string(),
                (serde_json::Value::Object(m), _) => m
                    .iter()
                    .map(|(k, v)| match v.as_f64() {
                        Some(n) => format!("{k} = {}", fnt::eval::value::fmt_num(n)),
                        None => format!("{k} = {v}"),
                    })
                    .collect::<Vec<_>>()
                    .join(", "),
                (_, e) => format!("error: {}", e.as_str().unwrap_or_default()),
            };
            outln!("  {}: {what}", r["lot"].as_str().unwrap_or_default());
        }
    }
    out.report(&SourceMap::default(), &errors);
    if errors.is_empty() {
        Ok(())
    } else {
        Err(ExitCode::from(1))
    }
}

/// The `.fnt` files under `path`, each once (the shared walk: each real folder entered
/// once, links to folders not followed; links to files are tested).
fn fnt_files(path: &Path) -> Vec<PathBuf> {
    fnt::fs::walk_files(path, "fnt").readable()
}

fn run_tests(out: &Out, path: &Path, filter: Option<&str>) -> Result<(), ExitCode> {
    if !path.exists() {
        errln!("error: `{}` does not exist", path.display());
        return Err(ExitCode::from(1));
    }
    let files = fnt_files(path);
    let t0 = Instant::now();
    let (mut passed, mut failed, mut broken) = (0usize, 0usize, 0usize);
    let mut reports: Vec<(SourceMap, String, Vec<Diagnostic>)> = Vec::new();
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
        for r in fnt::testing::run_tests(&c.ruleset, filter) {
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
    if !reports.is_empty() {
        outln!("\nfailures:\n");
        for (sources, name, diags) in &reports {
            outln!("---- {name} ----");
            for d in diags {
                out!("{}", diag::render(d, sources, out.style));
            }
        }
    }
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

fn run_fmt(out: &Out, paths: &[PathBuf], check: bool) -> Result<(), ExitCode> {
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

/// The reports of the trees (one, or each lot's in lot order), summed.
fn collect_reports<'a>(trees: impl Iterator<Item = &'a fnt::eval::ShapeTree>) -> fnt::eval::reporting::Reports {
    let mut all = fnt::eval::reporting::Reports::default();
    for t in trees {
        all.merge(&fnt::eval::reporting::collect(t));
    }
    all
}

/// `--report FILE` of `fnt tree`.
fn write_reports<'a>(
    out: &Out,
    path: &Path,
    trees: impl Iterator<Item = &'a fnt::eval::ShapeTree>,
) -> Result<(), ExitCode> {
    let bytes = collect_reports(trees).to_bytes();
    fnt::export::write_json_output(path, &bytes).map_err(|d| out.failure(&Failure::global(d)))
}
