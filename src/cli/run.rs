//! What the subcommands that derive a model share: the flags of a derive ([`RunArgs`]) and of
//! GIS lots ([`LotsArgs`]), compiling and deriving with them, and `report(name, value)` output.

use crate::cli::output::Out;
use clap::{Args, ValueEnum};
use fnt::diag::Diagnostic;
use fnt::driver::{self, Compiled, Failure};
use fnt::eval::{Budget, DeriveOptions, Overrides};
use fnt::lang::codes::Code;
use fnt::span::SourceMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// GIS lots (docs/lots.md).
#[derive(Args)]
pub struct LotsArgs {
    /// Apply the start rule to every polygon of a GeoJSON FeatureCollection (RFC 7946), as
    /// CityEngine does its lots; a feature's properties named like attrs set them for that
    /// lot. A lot that fails is reported and the others still build (exit status 1).
    #[arg(long, value_name = "FILE")]
    pub lots: Option<PathBuf>,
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

/// The rule file, its parameters, its seed and the budgets of its derive.
#[derive(Args)]
pub struct RunArgs {
    /// The rule file.
    pub file: PathBuf,
    /// Start from a preset defined in the file.
    #[arg(long)]
    preset: Option<String>,
    /// Set an attr: `--set name=value` (repeatable; checked against @Range and @Enum).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Random seed for stochastic rules and rand().
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Deepest shape tree allowed.
    #[arg(long, default_value_t = Budget::default().max_depth)]
    max_depth: u32,
    /// Most shapes allowed.
    #[arg(long, default_value_t = Budget::default().max_shapes)]
    max_shapes: usize,
    /// Threads for deriving, meshing and writing (0: one per core; at most 256). The output
    /// is the same for any number.
    #[arg(long, default_value_t = 0, value_parser = fnt::threads::parse_count)]
    pub threads: usize,
    /// Most user-function calls the derivation may make (stops runaway recursion).
    #[arg(long, default_value_t = Budget::default().max_steps)]
    max_steps: u64,
    /// Most memory the shape tree and the meshes may take, in bytes or with a unit:
    /// `512M`, `2G`, `1500K`.
    #[arg(long, default_value = "1G", value_parser = fnt::fs::parse_bytes)]
    pub max_memory: usize,
}

/// The `--preset` and `--set` flags as the library's overrides.
pub fn overrides(run: &RunArgs) -> Result<Overrides, Diagnostic> {
    let mut sets = Vec::new();
    for s in &run.sets {
        let Some((k, v)) = s.split_once('=') else {
            return Err(Diagnostic::global(Code::BadSet, format!("--set `{s}` is not of the form name=value")));
        };
        sets.push((k.trim().to_string(), v.to_string()));
    }
    Ok(Overrides { preset: run.preset.clone(), sets, values: Vec::new() })
}

/// Loads, checks and compiles the rule file; its warnings are reported.
pub fn compile(out: &Out, run: &RunArgs) -> Result<Compiled, ExitCode> {
    let c = driver::compile_file_with(&run.file, &out.read).map_err(|f| out.failure(&f))?;
    out.report(&c.program.sources, &c.warnings);
    Ok(c)
}

/// Compiles and derives the rule file; the derivation, and how long the derive took.
pub fn derive(out: &Out, run: &RunArgs) -> Result<(Compiled, fnt::eval::Derivation, f64), ExitCode> {
    let c = compile(out, run)?;
    let (d, dt) = derive_compiled(out, run, &c, false)?;
    Ok((c, d, dt))
}

/// `meshed`: the tree will be meshed, so its distinct meshes count against the memory
/// budget while it is derived.
pub fn derive_compiled(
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
pub struct LotsRun {
    pub lots: fnt::lots::Lots,
    pub built: Vec<(usize, fnt::eval::Derivation)>,
    failed: Vec<String>,
    pub seconds: f64,
}

/// Reads the GeoJSON file of `--lots` (at `path`) in the CRS of `--lots-crs`.
pub fn read_lots(out: &Out, la: &LotsArgs, path: &Path) -> Result<fnt::lots::Lots, ExitCode> {
    let crs = match la.lots_crs {
        LotsCrs::Wgs84 => fnt::lots::Crs::Wgs84,
        LotsCrs::Metres => fnt::lots::Crs::Metres,
    };
    fnt::lots::read(path, crs, out.read.max_bytes).map_err(|d| out.failure(&Failure::global(d)))
}

/// Derives every lot of `--lots`; an error only when no lot could be built.
pub fn derive_lots(out: &Out, run: &RunArgs, c: &Compiled, la: &LotsArgs, meshed: bool) -> Result<LotsRun, ExitCode> {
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
    pub fn finish(&self, out: &Out) -> Result<(), ExitCode> {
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

/// The reports of the trees (one, or each lot's in lot order), summed.
pub fn collect_reports<'a>(trees: impl Iterator<Item = &'a fnt::eval::ShapeTree>) -> fnt::eval::reporting::Reports {
    let mut all = fnt::eval::reporting::Reports::default();
    for t in trees {
        all.merge(&fnt::eval::reporting::collect(t));
    }
    all
}

/// `--report FILE` of `fnt tree`.
pub fn write_reports<'a>(
    out: &Out,
    path: &Path,
    trees: impl Iterator<Item = &'a fnt::eval::ShapeTree>,
) -> Result<(), ExitCode> {
    let bytes = collect_reports(trees).to_bytes();
    fnt::export::write_json_output(path, &bytes).map_err(|d| out.failure(&Failure::global(d)))
}
