//! The `fnt render` command: its arguments and what it does with them, so that
//! `src/main.rs` only registers it.

use super::{Background, Encoder, Format, Look, Mode, Options, Sheet, View};
use crate::diag::{self, Diagnostic, Style};
use crate::eval::{Budget, DeriveOptions, Overrides};
use crate::fs::ReadOptions;
use crate::lang::codes::Code;
use crate::span::SourceMap;
use std::path::{Path, PathBuf};

/// Arguments of `fnt render`.
#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    /// A rule file (.fnt, built in memory as `fnt build` would) or a glTF model (.glb, .gltf).
    pub file: PathBuf,
    /// The image to write: `.png`, or `.gif`. With --turntable an animated PNG (APNG) or GIF,
    /// unless --sheet.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Start from a preset defined in the rule file.
    #[arg(long)]
    pub preset: Option<String>,
    /// Set an attr of the rule file: `--set name=value` (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub sets: Vec<String>,
    /// Random seed for stochastic rules and rand().
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Image size in pixels.
    #[arg(long, default_value = "1600x1200", value_parser = super::parse_size)]
    pub size: (u32, u32),
    /// What to draw:
    ///   rgb    the shaded picture
    ///   mask   the silhouette: an 8-bit grey PNG, 255 where the model covers at least
    ///          half of a pixel, 0 elsewhere
    ///   depth  a 16-bit grey PNG: planar depth in front of the camera in millimetres,
    ///          0 for the background
    ///   parts  an indexed PNG whose index is a part id (0: the background), and a JSON
    ///          legend naming each part's rule (or label) and the file:line that made it
    /// The last three skip shading, shadows and AO, and need a .png output and no
    /// --turntable (docs/render.md).
    #[arg(long, default_value = "rgb", value_parser = Mode::parse, verbatim_doc_comment)]
    pub mode: Mode,
    /// With --mode parts: where to write the legend (default: the output with .json for
    /// its extension, beside it).
    #[arg(long, value_name = "PATH")]
    pub legend: Option<PathBuf>,
    /// Camera: iso, front, side, top, eye (1.6 m above the ground, looking at the model),
    /// eye,AZ, or AZ,EL in degrees (azimuth from +Z towards +X, elevation above the horizon).
    /// The camera is framed to fit the model; for a camera placed by hand, --eye and --target.
    #[arg(long, default_value = "iso", value_parser = View::parse, allow_hyphen_values = true)]
    pub view: View,
    /// A camera placed by hand: the eye at X,Y,Z in metres (the model's frame, y up).
    /// Needs --target; replaces --view and --distance, and the model need not be centred
    /// or in the frame at all.
    #[arg(long, value_name = "X,Y,Z", value_parser = super::parse_point, allow_hyphen_values = true,
          requires = "target", conflicts_with_all = ["view", "distance", "turntable"])]
    pub eye: Option<glam::Vec3>,
    /// With --eye: the point at the centre of the frame, X,Y,Z in metres. The camera is
    /// level (no roll).
    #[arg(long, value_name = "X,Y,Z", value_parser = super::parse_point, allow_hyphen_values = true,
          requires = "eye")]
    pub target: Option<glam::Vec3>,
    /// Vertical field of view in degrees (1 to 150).
    #[arg(long, default_value_t = 35.0)]
    pub fov: f32,
    /// Camera distance in metres from what it looks at (default: framed to fit the model).
    #[arg(long)]
    pub distance: Option<f32>,
    /// Render N frames once around the model: an animated PNG, or one image with --sheet.
    #[arg(long, value_name = "N")]
    pub turntable: Option<u32>,
    /// With --turntable: lay the frames out as a contact sheet in one still PNG.
    #[arg(long, requires = "turntable")]
    pub sheet: bool,
    /// Behind the model: `transparent` or an sRGB colour `#rrggbb`.
    #[arg(long, default_value = "#e4e8ed", value_parser = Background::parse)]
    pub background: Background,
    /// Anti-aliasing samples per pixel: 1, 4, 9 or 16.
    #[arg(long, default_value_t = 4)]
    pub samples: u32,
    /// Leave out the sun's shadows.
    #[arg(long)]
    pub no_shadows: bool,
    /// Leave out ambient occlusion.
    #[arg(long)]
    pub no_ao: bool,
    /// Also write the camera and light as JSON (for comparing with other viewers).
    #[arg(long, value_name = "FILE")]
    pub camera_json: Option<PathBuf>,
    /// Threads (0: one per core; at most 256). The image is the same for any number.
    #[arg(long, default_value_t = 0, value_parser = crate::threads::parse_count)]
    pub threads: usize,
    /// Most memory the model, its textures and the frame may take, in bytes or with a unit
    /// (`512M`, `2G`): checked from the file's counts before anything is expanded or
    /// decoded.
    #[arg(long, default_value = "1G", value_parser = parse_memory)]
    pub max_memory: u64,
    /// No progress spinner (it shows on a terminal when a render takes over a second).
    #[arg(long, short)]
    pub quiet: bool,
    /// Neither read nor write the texture cache when building a rule file (as `fnt build
    /// --no-cache`): draw every texture. The picture is the same with it or without.
    #[arg(long)]
    pub no_cache: bool,
}

/// Runs `fnt render`; diagnostics are printed to stderr. `Err` means exit status 1.
// The error carries nothing: its diagnostics are already printed when it is returned.
#[allow(clippy::result_unit_err)]
pub fn run(args: &RenderArgs, style: Style, read: &ReadOptions) -> Result<(), ()> {
    // Above the spinner, which may be showing.
    let fail = |sources: &SourceMap, diags: &[Diagnostic]| {
        crate::progress::above(|| {
            for d in diags {
                eprint!("{}", diag::render(d, sources, style));
            }
            let n = diags.iter().filter(|d| d.is_error()).count();
            eprintln!("error: {n} error{} found", if n == 1 { "" } else { "s" });
        })
    };
    let none = SourceMap::default();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(args.threads).build().map_err(|e| {
        fail(&none, &[Diagnostic::global(Code::Render, format!("cannot start {} threads: {e}", args.threads))])
    })?;
    pool.install(|| {
        let t0 = std::time::Instant::now();
        let opts = options(args);
        let format = check(args, &opts).map_err(|d| fail(&none, &[d]))?;
        let (frames, mut sheet) = plan_frames(args, &opts).map_err(|d| fail(&none, &[d]))?;
        let progress = crate::progress::Progress::start(!args.quiet, "building");
        let model = load(args, &opts, read, style).map_err(|(sources, diags)| fail(&sources, &diags))?;
        progress.stage("rendering");
        let (bytes, (w, h)) = if opts.mode == Mode::Rgb {
            draw_rgb(args, &opts, &model, format, frames, &mut sheet, &progress)
        } else {
            draw_layer(args, &opts, &model)
        }
        .map_err(|d| fail(&none, &[d]))?;
        progress.stage("writing");
        if let Some(path) = &args.camera_json {
            let json = super::camera_json(&model, &opts).map_err(|d| fail(&none, &[d]))?;
            let text = serde_json::to_string_pretty(&json).unwrap_or_default();
            write_atomically(path, text.as_bytes()).map_err(|d| fail(&none, &[d]))?;
        }
        write_atomically(&args.output, &bytes).map_err(|d| fail(&none, &[d]))?;
        progress.finish();
        let shown = if args.sheet { 1 } else { frames };
        eprintln!(
            "wrote {} ({}x{}, {} frame{}, {} triangles) in {:.0} ms",
            args.output.display(),
            w,
            h,
            shown,
            if shown == 1 { "" } else { "s" },
            model.tris.len(),
            t0.elapsed().as_secs_f64() * 1e3
        );
        Ok(())
    })
}

fn options(args: &RenderArgs) -> Options {
    let (width, height) = args.size;
    Options {
        width,
        height,
        view: args.view,
        fov: args.fov,
        distance: args.distance,
        samples: args.samples,
        background: args.background,
        shadows: !args.no_shadows,
        ao: !args.no_ao,
        mode: args.mode,
        look: args.eye.zip(args.target).map(|(eye, target)| Look { eye, target }),
    }
}

/// Checks what can be checked before the model is read: the options, the output's format
/// and what the mode allows.
fn check(args: &RenderArgs, opts: &Options) -> Result<Format, Diagnostic> {
    let bad = |m: String| Diagnostic::global(Code::Render, m);
    let Some(format) = Format::of(&args.output) else {
        return Err(bad(format!("the output `{}` must end in .png or .gif", args.output.display())));
    };
    opts.check()?;
    if opts.mode != Mode::Rgb {
        if format != Format::Png {
            return Err(bad(format!("--mode {} writes a PNG: the output must end in .png", mode_name(opts.mode))));
        }
        if args.turntable.is_some() {
            return Err(bad(format!("--mode {} draws one frame: leave out --turntable", mode_name(opts.mode))));
        }
    }
    if args.legend.is_some() && opts.mode != Mode::Parts {
        return Err(bad("--legend is the legend of --mode parts".into()));
    }
    if opts.frame_bytes() > args.max_memory {
        return Err(Diagnostic::global(
            Code::BudgetMemory,
            format!(
                "a {}x{} frame with {} samples a pixel needs {} of buffers, more than --max-memory {}",
                opts.width,
                opts.height,
                opts.samples,
                fmt_bytes(opts.frame_bytes()),
                fmt_bytes(args.max_memory)
            ),
        )
        .with_help("use a smaller --size or fewer --samples, or raise --max-memory"));
    }
    Ok(format)
}

fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Rgb => "rgb",
        Mode::Mask => "mask",
        Mode::Depth => "depth",
        Mode::Parts => "parts",
    }
}

fn fmt_bytes(n: u64) -> String {
    crate::eval::budget::fmt_bytes(usize::try_from(n).unwrap_or(usize::MAX))
}

/// The number of frames, and the contact sheet they go on, checked before any work, so
/// that a turntable too large to hold fails at once.
fn plan_frames(args: &RenderArgs, opts: &Options) -> Result<(u32, Option<Sheet>), Diagnostic> {
    let frames = args.turntable.unwrap_or(1);
    if args.sheet {
        return Ok((frames, Some(Sheet::new(frames, opts.width, opts.height, opts.background)?)));
    }
    if frames > 1 {
        super::check_animation(opts.width, opts.height, frames)?;
    }
    Ok((frames, None))
}

/// The shaded picture, a turntable or a contact sheet, encoded; and its size.
fn draw_rgb(
    args: &RenderArgs,
    opts: &Options,
    model: &super::Model,
    format: Format,
    frames: u32,
    sheet: &mut Option<Sheet>,
    progress: &crate::progress::Progress,
) -> Result<(Vec<u8>, (u32, u32)), Diagnostic> {
    let mut bytes = Vec::new();
    let (w, h) = match sheet {
        Some(s) => (s.width(), s.height()),
        None => (opts.width, opts.height),
    };
    let mut enc = Encoder::new(&mut bytes, format, w, h, if sheet.is_some() { 1 } else { frames })?;
    match args.turntable {
        None => enc.push(super::render(model, opts)?)?,
        Some(n) => {
            let mut k = 0;
            super::turntable_each(model, opts, n, |img| {
                k += 1;
                progress.stage(&format!("rendering frame {k} of {n}"));
                match sheet {
                    Some(s) => {
                        s.put(k - 1, &img);
                        Ok(())
                    }
                    None => enc.push(img),
                }
            })?;
            if let Some(s) = sheet.take() {
                enc.push(s.finish())?;
            }
        }
    }
    enc.finish()?;
    Ok((bytes, (w, h)))
}

/// A mask, depth or parts frame as a PNG (and the parts' legend, written first); and its
/// size.
fn draw_layer(args: &RenderArgs, opts: &Options, model: &super::Model) -> Result<(Vec<u8>, (u32, u32)), Diagnostic> {
    let layer = super::layer(model, opts)?;
    if opts.mode == Mode::Parts {
        let path = args.legend.clone().unwrap_or_else(|| args.output.with_extension("json"));
        if path == args.output {
            return Err(Diagnostic::global(Code::Render, "--legend must not be the image itself"));
        }
        let mut json = super::legend_json(model, &layer);
        json["image"] = serde_json::Value::from(args.output.to_string_lossy().into_owned());
        let text = serde_json::to_string_pretty(&json).unwrap_or_default();
        write_atomically(&path, text.as_bytes())?;
    }
    Ok((super::encode_layer(&layer, model.parts.len())?, (opts.width, opts.height)))
}

/// `1G`, `512M`, `64K`, `1000`: binary units (K = 1024 bytes).
fn parse_memory(s: &str) -> Result<u64, String> {
    crate::fs::parse_bytes(s).map(|n| n as u64)
}

/// The model of `args.file`: read as glTF, or a rule file built to `.glb` bytes in memory
/// (so the render goes through the exporter too).
fn load(
    args: &RenderArgs,
    opts: &Options,
    read: &ReadOptions,
    style: Style,
) -> Result<super::Model, (SourceMap, Vec<Diagnostic>)> {
    let file = &args.file;
    let limits = super::gltf::Limits {
        max_memory: usize::try_from(args.max_memory).unwrap_or(usize::MAX),
        texture_side: opts.texture_side(),
        frame_bytes: opts.frame_bytes(),
    };
    let ext = file.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if matches!(ext.as_deref(), Some("glb" | "gltf")) {
        if args.preset.is_some() || !args.sets.is_empty() {
            let d = Diagnostic::global(Code::Render, "--preset and --set apply to rule files, not to glTF models");
            return Err((SourceMap::default(), vec![d]));
        }
        return super::gltf::read_file_limited(file, read, &limits).map_err(|d| (SourceMap::default(), vec![d]));
    }
    let glb = build_glb(file, args, read, style)?;
    super::gltf::from_bytes_limited(&glb, None, &limits).map_err(|d| (SourceMap::default(), vec![d]))
}

/// Builds the rule file as `fnt build` would, printing its warnings and `print` lines to
/// stderr as `fnt build` does.
fn build_glb(
    file: &Path,
    args: &RenderArgs,
    read: &ReadOptions,
    style: Style,
) -> Result<Vec<u8>, (SourceMap, Vec<Diagnostic>)> {
    let c = crate::driver::compile_file_with(file, read).map_err(|f| (f.sources, f.diagnostics))?;
    let warn = |ws: &[Diagnostic]| {
        crate::progress::above(|| ws.iter().for_each(|w| eprint!("{}", diag::render(w, &c.program.sources, style))))
    };
    warn(&c.warnings);
    let style_free = |d: Vec<Diagnostic>| (c.program.sources.clone(), d);
    let mut sets = Vec::new();
    for s in &args.sets {
        let Some((k, v)) = s.split_once('=') else {
            let d = Diagnostic::global(Code::BadSet, format!("--set `{s}` is not of the form name=value"));
            return Err(style_free(vec![d]));
        };
        sets.push((k.trim().to_string(), v.to_string()));
    }
    let ov = Overrides { preset: args.preset.clone(), sets, values: Vec::new() };
    let params = c.params(&ov).map_err(|f| (f.sources, f.diagnostics))?;
    // Prints are written as they happen, as `fnt build` writes them.
    let printer = crate::eval::exec::Printer(std::sync::Arc::new(|line: &str| {
        crate::progress::above(|| eprintln!("print: {line}"))
    }));
    let opts = DeriveOptions {
        seed: args.seed,
        budget: Budget::default(),
        threads: args.threads,
        printer: Some(printer),
        // It is meshed next: count distinct meshes against the memory budget as it derives.
        count_meshes: true,
        ..Default::default()
    };
    let d = c.derive(&params, &opts).map_err(|f| (f.sources, f.diagnostics))?;
    warn(&d.warnings);
    let (scene, _) =
        crate::mesher::mesh(&d.tree, &crate::mesher::MeshOptions::default()).map_err(|e| style_free(vec![e]))?;
    let cache = (!args.no_cache).then(|| std::sync::Arc::new(crate::export::TextureCache::from_env()));
    let eopts = crate::export::ExportOptions::default().with_cache(cache);
    crate::export::to_glb_bytes(&scene, &eopts).map_err(|e| style_free(vec![e]))
}

/// Writes to a temporary sibling and renames it into place, so a failed write leaves no
/// half-written image.
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), Diagnostic> {
    use std::io::Write;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let temp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let io = |e: std::io::Error| Diagnostic::global(Code::Io, format!("cannot write `{}`: {e}", path.display()));
    let result = std::fs::File::create(&temp)
        .and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_all()))
        .and_then(|()| std::fs::rename(&temp, path));
    if let Err(e) = result {
        let _ = std::fs::remove_file(&temp);
        return Err(io(e));
    }
    Ok(())
}
