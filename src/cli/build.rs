//! `fnt build`: compile a rule file (on each lot of `--lots`) to a glTF 2.0 model.

use crate::cli::output::Out;
use crate::cli::run::{self, LotsArgs, LotsRun, RunArgs};
use clap::{Args, ValueEnum};
use fnt::diag::Diagnostic;
use fnt::driver::{Compiled, Failure};
use fnt::export::ExportOptions;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Arguments of `fnt build`.
#[derive(Args)]
pub struct BuildArgs {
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

/// The meshed scene and what went into it: the derivations, kept until the scene is written.
struct Meshed {
    scene: fnt::scene::Scene,
    stats: fnt::mesher::MeshStats,
    trees: Vec<fnt::eval::Derivation>,
    lots_run: Option<LotsRun>,
    /// Seconds the derive took, and when meshing began.
    t_derive: f64,
    t_mesh_start: Instant,
}

/// Derives, meshes and writes the model; its report and the lots' failures after it.
pub fn run(out: &Out, args: BuildArgs) -> Result<(), ExitCode> {
    let t0 = Instant::now();
    let path = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(args.run.file.file_stem().unwrap_or_default()).with_extension("glb"));
    let eopts = export_options(&args);
    // Before the derive, which may take long: a wrong name should fail at once.
    fnt::export::check_output(&path, &eopts).map_err(|d| out.failure(&Failure::global(d)))?;
    if let Some(p) = &args.report {
        fnt::export::check_json_output(p, "--report").map_err(|d| out.failure(&Failure::global(d)))?;
    }
    let progress = fnt::progress::Progress::start(!args.quiet, "deriving");
    let c = run::compile(out, &args.run)?;
    if let Some(input) = overwrites_a_source(&path, &c) {
        let d = Diagnostic::global(
            fnt::export::OUTPUT_CODE,
            format!("the output `{}` is the rule file `{input}`, which it would overwrite", path.display()),
        )
        .with_help("choose another output name with -o");
        return Err(out.failure(&c.fail(vec![d])));
    }
    let m = derive_and_mesh(out, &args, &c, &progress)?;
    let t_mesh = m.t_mesh_start.elapsed().as_secs_f64();
    if m.stats.triangles == 0 {
        let trees: Vec<&fnt::eval::ShapeTree> = m.trees.iter().map(|d| &d.tree).collect();
        out.report(&c.program.sources, &[c.empty_model_warning(&trees)]);
    }
    // The trees are not needed to write the scene: give their memory back while the
    // export allocates its own (it was a third of the peak of a 16x city).
    let reports = args.report.as_ref().map(|_| run::collect_reports(m.trees.iter().map(|d| &d.tree)));
    let trees = m.trees;
    let freeing = std::thread::spawn(move || drop(trees));
    let t2 = Instant::now();
    progress.stage("writing");
    let ws = fnt::export::write(&m.scene, &path, &eopts).map_err(|e| out.failure(&c.fail(vec![e])))?;
    progress.finish();
    if args.timings {
        let load = m.t_mesh_start.duration_since(t0).as_secs_f64() - m.t_derive;
        print_timings(&eopts, [load, m.t_derive, t_mesh, t2.elapsed().as_secs_f64()]);
    }
    errln!(
        "wrote {} ({} nodes, {} meshes, {} triangles, {} bytes) in {:.0} ms",
        path.display(),
        ws.nodes,
        m.stats.unique_meshes,
        m.stats.triangles,
        ws.bytes,
        t0.elapsed().as_secs_f64() * 1e3
    );
    // The model is in place: nothing of the scene or the trees is needed any more, and
    // freeing millions of nodes one by one takes longer than the system reclaiming
    // the pages at exit (7 % of a 16x city build).
    std::mem::forget(m.scene);
    drop(freeing);
    if let (Some(p), Some(r)) = (&args.report, reports) {
        fnt::export::write_json_output(p, &r.to_bytes()).map_err(|e| out.failure(&c.fail(vec![e])))?;
    }
    if let Some(lr) = m.lots_run {
        lr.finish(out)?;
    }
    Ok(())
}

/// The export's options from the flags.
fn export_options(args: &BuildArgs) -> ExportOptions {
    ExportOptions {
        textures: match args.textures {
            Textures::Embedded => fnt::export::TextureMode::Embedded,
            Textures::External => fnt::export::TextureMode::External,
            Textures::None => fnt::export::TextureMode::None,
        },
        texture_size: args.texture_size,
        merge: args.merge,
        instancing: match args.instancing {
            InstancingArg::Auto => fnt::export::Instancing::Auto,
            InstancingArg::Always => fnt::export::Instancing::Always,
            InstancingArg::Never => fnt::export::Instancing::Never,
        },
        generator: format!("fnt {}", env!("CARGO_PKG_VERSION")),
        cache: (!args.no_cache).then(|| std::sync::Arc::new(fnt::export::TextureCache::from_env())),
        threads: args.run.threads,
    }
}

/// Derives the rule file (each lot with --lots) and meshes the tree or trees.
fn derive_and_mesh(
    out: &Out,
    args: &BuildArgs,
    c: &Compiled,
    progress: &fnt::progress::Progress,
) -> Result<Meshed, ExitCode> {
    let opts = fnt::mesher::MeshOptions {
        max_vertices: args.max_vertices,
        max_memory: args.run.max_memory,
        // One glTF node per scene node: the JSON of every node counts against the budget.
        per_node_json: matches!(args.instancing, InstancingArg::Never),
        threads: args.run.threads,
        ..Default::default()
    };
    if args.lots.lots.is_some() {
        let mut lr = run::derive_lots(out, &args.run, c, &args.lots, true)?;
        progress.stage("meshing");
        let t_mesh_start = Instant::now();
        let (scene, stats, trees) = fnt::lots::mesh(&lr.lots.lots, std::mem::take(&mut lr.built), &opts)
            .map_err(|e| out.failure(&c.fail(vec![e])))?;
        let t_derive = lr.seconds;
        Ok(Meshed { scene, stats, trees, lots_run: Some(lr), t_derive, t_mesh_start })
    } else {
        let (d, t_derive) = run::derive_compiled(out, &args.run, c, true)?;
        progress.stage("meshing");
        let t_mesh_start = Instant::now();
        let (scene, stats) = fnt::mesher::mesh(&d.tree, &opts).map_err(|e| out.failure(&c.fail(vec![e])))?;
        Ok(Meshed { scene, stats, trees: vec![d], lots_run: None, t_derive, t_mesh_start })
    }
}

/// `--timings`: seconds of load+check+compile, derive, mesh and export; the texture cache's use.
fn print_timings(eopts: &ExportOptions, [load, derive, mesh, export]: [f64; 4]) {
    errln!(
        "timings: load+check+compile {:.1} ms, derive {:.1} ms, mesh {:.1} ms, export {:.1} ms",
        load * 1e3,
        derive * 1e3,
        mesh * 1e3,
        export * 1e3
    );
    if let Some(cache) = &eopts.cache {
        let s = cache.stats();
        errln!("textures: {} from the cache, {} drawn", s.disk_hits + s.memory_hits, s.drawn);
    }
}

/// The rule file (the input or an import) that writing `output` would replace, if any.
fn overwrites_a_source(output: &Path, c: &Compiled) -> Option<String> {
    let target = std::fs::canonicalize(output).ok()?;
    c.program.sources.files().iter().find(|f| f.path.as_deref() == Some(target.as_path())).map(|f| f.name.clone())
}
