//! The `fnt` command line: check, tree, build, params, test, serve and watch.

#![allow(clippy::result_large_err)] // diagnostics travel only on the error path

use clap::{Args, Parser, Subcommand, ValueEnum};
use fnt::diag::{self, Diagnostic, Style};
use fnt::driver::{self, Compiled, Failure};
use fnt::eval::{Budget, DeriveOptions, Overrides};
use fnt::span::SourceMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// fnt — a shape-grammar compiler: CGA-style `.fnt` rule files to glTF 2.0 models.
#[derive(Parser)]
#[command(name = "fnt", version, about, long_about = None, after_help = "Examples:\n  fnt build rules/shadirvan.fnt --preset ayasofya -o ayasofya.glb\n  fnt check rules/shadirvan.fnt\n  fnt tree rules/shadirvan.fnt --set column_count=6 --stats\n  fnt params rules/shadirvan.fnt\n  fnt test rules/")]
struct Cli {
    /// When to colour diagnostics.
    #[arg(long, value_enum, default_value = "auto", global = true)]
    color: ColorChoice,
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
        /// Most vertices the model may have.
        #[arg(long, default_value_t = 50_000_000)]
        max_vertices: usize,
        /// Print how long each stage took.
        #[arg(long)]
        timings: bool,
    },
    /// List the attrs (the parameter panel) and presets of a rule file.
    Params {
        /// The rule file.
        file: PathBuf,
        /// Print JSON for tools.
        #[arg(long)]
        json: bool,
    },
    /// Run the `test` blocks of rule files.
    Test {
        /// A rule file, or a directory searched for `.fnt` files.
        path: PathBuf,
        /// Only run tests whose name contains this text.
        #[arg(long)]
        filter: Option<String>,
    },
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
enum Textures {
    Embedded,
    External,
    None,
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
    /// Threads for deriving independent subtrees (0: one per core). The output is the
    /// same for any number.
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

struct Out {
    style: Style,
}

impl Out {
    fn report(&self, sources: &SourceMap, diags: &[Diagnostic]) {
        for d in diags {
            eprint!("{}", diag::render(d, sources, self.style));
        }
    }
    fn failure(&self, f: &Failure) -> ExitCode {
        self.report(&f.sources, &f.diagnostics);
        let n = f.diagnostics.iter().filter(|d| d.is_error()).count();
        if n > 0 {
            eprintln!("error: {n} error{} found", if n == 1 { "" } else { "s" });
        }
        ExitCode::from(1)
    }
}

fn overrides(run: &RunArgs) -> Result<Overrides, Diagnostic> {
    let mut sets = Vec::new();
    for s in &run.sets {
        let Some((k, v)) = s.split_once('=') else {
            return Err(Diagnostic::global("fnt::bad_set", format!("--set `{s}` is not of the form name=value")));
        };
        sets.push((k.trim().to_string(), v.to_string()));
    }
    Ok(Overrides { preset: run.preset.clone(), sets, values: Vec::new() })
}

fn derive(out: &Out, run: &RunArgs) -> Result<(Compiled, fnt::eval::Derivation, f64), ExitCode> {
    let c = driver::compile_file(&run.file).map_err(|f| out.failure(&f))?;
    out.report(&c.program.sources, &c.warnings);
    let ov = overrides(run).map_err(|d| out.failure(&c.fail(vec![d])))?;
    let params = c.params(&ov).map_err(|f| out.failure(&f))?;
    let opts = DeriveOptions {
        seed: run.seed,
        budget: Budget { max_depth: run.max_depth, max_shapes: run.max_shapes },
        threads: run.threads,
        ..DeriveOptions::default()
    };
    let t0 = Instant::now();
    let d = c.derive(&params, &opts).map_err(|f| out.failure(&f))?;
    let dt = t0.elapsed().as_secs_f64();
    out.report(&c.program.sources, &d.warnings);
    for p in &d.tree.printed {
        eprintln!("print: {p}");
    }
    Ok((c, d, dt))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let colour = match cli.color {
        ColorChoice::Always => true,
        ColorChoice::Never => false,
        ColorChoice::Auto => std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none(),
    };
    let out = Out { style: if colour { Style::Colour } else { Style::Plain } };
    match run(&out, cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(code) => code,
    }
}

fn run(out: &Out, cmd: Command) -> Result<(), ExitCode> {
    match cmd {
        Command::Check { file, format } => {
            let (sources, diags) = match driver::compile_file(&file) {
                Ok(c) => (c.program.sources, c.warnings),
                Err(f) => (f.sources, f.diagnostics),
            };
            if format == Format::Json {
                for d in &diags {
                    println!("{}", diag::to_json(d, &sources));
                }
            } else {
                out.report(&sources, &diags);
                let e = diags.iter().filter(|d| d.is_error()).count();
                let w = diags.len() - e;
                if e == 0 {
                    eprintln!("{}: ok ({w} warning{})", file.display(), if w == 1 { "" } else { "s" });
                } else {
                    eprintln!("error: {e} error{} and {w} warning{} in {}", plural(e), plural(w), file.display());
                }
            }
            if diags.iter().any(|d| d.is_error()) {
                return Err(ExitCode::from(1));
            }
        }
        Command::Tree { run, json, stats } => {
            let (_, d, dt) = derive(out, &run)?;
            if stats {
                let st = fnt::eval::report::stats(&d.tree);
                println!("{:<32} {:>10} {:>10}", "rule", "nodes", "terminals");
                for (name, (n, t)) in &st {
                    println!("{name:<32} {n:>10} {t:>10}");
                }
                let total_t: usize = st.values().map(|v| v.1).sum();
                println!("{:<32} {:>10} {:>10}", "total", d.tree.nodes.len(), total_t);
                println!("derive time: {:.3} ms", dt * 1e3);
                let node = std::mem::size_of::<fnt::eval::Node>();
                let side: usize = d.tree.polys.iter().map(|p| std::mem::size_of_val(p) + 8 * p.outer.len()).sum();
                println!(
                    "memory: {node} bytes per node, {} bytes per node with polygons and looks",
                    (node * d.tree.nodes.len() + side) / d.tree.nodes.len().max(1)
                );
            } else if json {
                println!("{}", serde_json::to_string_pretty(&fnt::eval::report::to_json(&d.tree)).unwrap_or_default());
            } else {
                print!("{}", fnt::eval::report::to_text(&d.tree));
            }
        }
        Command::Build { run, output, textures, texture_size, merge, max_vertices, timings } => {
            let t0 = Instant::now();
            let (c, d, t_derive) = derive(out, &run)?;
            let t1 = Instant::now();
            let opts = fnt::mesher::MeshOptions { max_vertices, ..Default::default() };
            let (scene, stats) = fnt::mesher::mesh(&d.tree, &opts).map_err(|e| out.failure(&c.fail(vec![e])))?;
            let t_mesh = t1.elapsed().as_secs_f64();
            let t2 = Instant::now();
            let path =
                output.unwrap_or_else(|| PathBuf::from(run.file.file_stem().unwrap_or_default()).with_extension("glb"));
            let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
            if ext != "glb" && ext != "gltf" {
                return Err(out.failure(&c.fail(vec![Diagnostic::global(
                    "fnt::output",
                    format!("the output `{}` must end in .glb or .gltf", path.display()),
                )])));
            }
            if !texture_size.is_power_of_two() || !(16..=4096).contains(&texture_size) {
                return Err(out.failure(&c.fail(vec![Diagnostic::global(
                    "fnt::texture_size",
                    format!("--texture-size must be a power of two from 16 to 4096, got {texture_size}"),
                )])));
            }
            let eopts = fnt::export::ExportOptions {
                textures: match textures {
                    Textures::Embedded => fnt::export::TextureMode::Embedded,
                    Textures::External => fnt::export::TextureMode::External,
                    Textures::None => fnt::export::TextureMode::None,
                },
                texture_size,
                merge,
                generator: format!("fnt {}", env!("CARGO_PKG_VERSION")),
            };
            let ws = fnt::export::write(&scene, &path, &eopts).map_err(|e| out.failure(&c.fail(vec![e])))?;
            if timings {
                eprintln!(
                    "timings: load+check+compile {:.1} ms, derive {:.1} ms, mesh {:.1} ms, export {:.1} ms",
                    (t1.duration_since(t0).as_secs_f64() - t_derive) * 1e3,
                    t_derive * 1e3,
                    t_mesh * 1e3,
                    t2.elapsed().as_secs_f64() * 1e3
                );
            }
            eprintln!(
                "wrote {} ({} nodes, {} meshes, {} triangles, {} bytes) in {:.0} ms",
                path.display(),
                ws.nodes,
                stats.unique_meshes,
                stats.triangles,
                ws.bytes,
                t0.elapsed().as_secs_f64() * 1e3
            );
        }
        Command::Params { file, json } => {
            let c = driver::compile_file(&file).map_err(|f| out.failure(&f))?;
            let params = c.params(&Overrides::default()).map_err(|f| out.failure(&f))?;
            print_params(&c, &params, json);
        }
        Command::Test { path, filter } => return run_tests(out, &path, filter.as_deref()),
        Command::Serve { file, port, bind, open } => {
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

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

fn print_params(c: &Compiled, params: &fnt::eval::Params, json: bool) {
    let rs = &c.ruleset;
    if json {
        let attrs: Vec<serde_json::Value> = rs
            .attrs
            .iter()
            .enumerate()
            .filter(|(_, a)| a.module == 0)
            .map(|(i, a)| {
                serde_json::json!({
                    "name": a.name,
                    "type": params.attrs[i].type_name(),
                    "default": params.attrs[i].to_json(),
                    "enum": a.enum_values.as_ref().map(|v| v.iter().map(|x| x.to_json()).collect::<Vec<_>>()),
                    "range": a.range.map(|(lo, hi)| [lo, hi]),
                    "description": a.description,
                    "group": a.group,
                })
            })
            .collect();
        let presets: Vec<serde_json::Value> = rs
            .presets
            .iter()
            .map(|p| {
                let sets: serde_json::Map<String, serde_json::Value> = p
                    .assigns
                    .iter()
                    .map(|(i, e)| {
                        let v = match &e.kind {
                            fnt::eval::ir::ExprKind::Const(v) => v.to_json(),
                            _ => serde_json::Value::String(c.program.sources.snippet(e.span).to_string()),
                        };
                        (rs.attrs[*i as usize].name.clone(), v)
                    })
                    .collect();
                serde_json::json!({"name": p.name, "set": sets})
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"attrs": attrs, "presets": presets})).unwrap_or_default()
        );
        return;
    }
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, a) in rs.attrs.iter().enumerate().filter(|(_, a)| a.module == 0) {
        let g = a.group.clone().unwrap_or_else(|| "General".into());
        match groups.iter_mut().find(|(n, _)| *n == g) {
            Some((_, v)) => v.push(i),
            None => groups.push((g, vec![i])),
        }
    }
    for (g, ids) in &groups {
        println!("{g}");
        for &i in ids {
            let a = &rs.attrs[i];
            let v = &params.attrs[i];
            let allowed = match (&a.enum_values, a.range) {
                (Some(e), _) => e.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(" | "),
                (None, Some((lo, hi))) => {
                    format!("{} … {}", fnt::eval::value::fmt_num(lo), fnt::eval::value::fmt_num(hi))
                }
                _ => String::new(),
            };
            println!("  {:<22} {:<8} {:<14} {}", a.name, v.type_name(), v.to_string(), allowed);
            if let Some(d) = &a.description {
                println!("  {:<22} {}", "", d);
            }
        }
        println!();
    }
    if !rs.presets.is_empty() {
        println!("Presets");
        for p in &rs.presets {
            let sets: Vec<String> = p
                .assigns
                .iter()
                .map(|(i, e)| format!("{}={}", rs.attrs[*i as usize].name, c.program.sources.snippet(e.span)))
                .collect();
            println!("  {:<12} {}", p.name, sets.join(" "));
        }
    }
}

fn fnt_files(path: &Path) -> Vec<PathBuf> {
    if path.is_file() {
        return vec![path.to_path_buf()];
    }
    let mut out = Vec::new();
    let mut stack = vec![path.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&dir) else { continue };
        let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == "fnt") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn run_tests(out: &Out, path: &Path, filter: Option<&str>) -> Result<(), ExitCode> {
    if !path.exists() {
        eprintln!("error: `{}` does not exist", path.display());
        return Err(ExitCode::from(1));
    }
    let files = fnt_files(path);
    let t0 = Instant::now();
    let (mut passed, mut failed, mut broken) = (0usize, 0usize, 0usize);
    let mut reports: Vec<(SourceMap, String, Vec<Diagnostic>)> = Vec::new();
    for f in &files {
        let stem = f.file_stem().and_then(|s| s.to_str()).unwrap_or("file").to_string();
        let c = match driver::compile_file(f) {
            Ok(c) => c,
            Err(fail) => {
                println!("test {stem} ... FAILED (the file does not compile)");
                broken += 1;
                reports.push((fail.sources, format!("{stem} (compile)"), fail.diagnostics));
                continue;
            }
        };
        for r in fnt::testing::run_tests(&c.ruleset, filter) {
            let name = format!("{stem}::{}", r.name);
            if r.passed() {
                println!("test {name} ... ok");
                passed += 1;
            } else {
                println!("test {name} ... FAILED");
                failed += 1;
                reports.push((c.program.sources.clone(), name, r.failures));
            }
        }
    }
    if !reports.is_empty() {
        println!("\nfailures:\n");
        for (sources, name, diags) in &reports {
            println!("---- {name} ----");
            for d in diags {
                print!("{}", diag::render(d, sources, out.style));
            }
        }
    }
    let failed_total = failed + broken;
    println!(
        "\ntest result: {}. {passed} passed; {failed_total} failed; finished in {:.2}s",
        if failed_total == 0 { "ok" } else { "FAILED" },
        t0.elapsed().as_secs_f64()
    );
    if failed_total > 0 {
        return Err(ExitCode::from(1));
    }
    Ok(())
}
