//! `fnt render`: a deterministic software renderer for glTF models, so that fnt can show
//! what it builds without a GPU or a browser.
//!
//! The module owns the whole path from a `.glb`/`.gltf` (its own reader, [`gltf`]) to PNG
//! bytes: a perspective camera framed on the model ([`Options::view`]), a visibility buffer
//! rasterized in bands over rayon (`raster`), a sun with a shadow map and a sky/ground
//! hemisphere, screen-space ambient occlusion, the glTF metallic/roughness materials
//! (`shade`), tone mapping and supersampling; and turntables as animated PNGs or contact
//! sheets. Pixels depend only on the model and the options, never on the thread count.
//!
//! A `.fnt` is rendered through the same reader, from the `.glb` bytes the exporter writes,
//! so a render also shows what the export got wrong.

use crate::lang::codes::Code;
pub mod cli;
pub mod gltf;
mod layers;
mod raster;
mod shade;

pub use layers::{encode_layer, layer, legend_json, Layer};

pub use shade::Texture;

use crate::diag::Diagnostic;
use glam::{Vec2, Vec3, Vec4};
use raster::{tile_index, Camera, Proj, NONE};
use rayon::prelude::*;
use shade::{Lights, Surface};

const CODE: Code = Code::Render;
/// Largest image side, in pixels.
pub const MAX_SIDE: u32 = 16384;
/// Most samples (pixels × samples per pixel) in one frame: bounds the buffers at a few
/// hundred megabytes.
pub const MAX_SAMPLES: u64 = 1 << 25;
/// Shadow-map resolution.
const SHADOW_SIZE: usize = 2048;
/// Ambient-occlusion taps per shaded point.
const AO_TAPS: usize = 8;
/// Bytes a triangle may take from the file to the frame, at most: its corners, material and
/// part in the model (20), and while it is drawn two copies of its set-up form (the
/// per-task lists and the joined one) and its entry in a band's list.
pub const TRIANGLE_BYTES: u64 = 20 + 2 * std::mem::size_of::<raster::RasterTri>() as u64 + 4;
/// Bytes a vertex takes in the model: position, normal, texture coordinate and colour.
pub const VERTEX_BYTES: u64 = 12 + 12 + 8 + 16;

/// A material as the renderer uses it (linear colours).
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// The glTF material name.
    pub name: String,
    /// Base colour factor (linear RGBA).
    pub base_color: Vec4,
    /// Index into [`Model::textures`] of the base colour texture.
    pub base_texture: Option<u32>,
    /// Metallic factor.
    pub metallic: f32,
    /// Roughness factor.
    pub roughness: f32,
    /// Index into [`Model::textures`] of the metallic (B) / roughness (G) texture.
    pub mr_texture: Option<u32>,
    /// Emissive factor (linear).
    pub emissive: Vec3,
    /// Alpha mode BLEND: drawn as one transparent layer over the opaque surfaces.
    pub blend: bool,
    /// Alpha mode MASK's cutoff (drawn opaque: the renderer does not cut out texels).
    pub cutoff: Option<f32>,
    /// Back faces are drawn (and lit from their side).
    pub double_sided: bool,
}

impl Default for Material {
    /// The glTF default material: white, fully metallic, fully rough.
    fn default() -> Material {
        Material {
            name: String::new(),
            base_color: Vec4::ONE,
            base_texture: None,
            metallic: 1.0,
            roughness: 1.0,
            mr_texture: None,
            emissive: Vec3::ZERO,
            blend: false,
            cutoff: None,
            double_sided: false,
        }
    }
}

/// A part of a model, as `--mode parts` tells parts apart: the name of the glTF node that
/// holds the triangles (or of its nearest named ancestor) and that node's `extras.source`.
/// fnt names a node after the shape's label, or the rule that made it, and writes the
/// rule's `file:line` as its source.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Part {
    /// The node's name (`node N` for an unnamed node with no named ancestor).
    pub name: String,
    /// `extras.source`, if the node has one.
    pub source: Option<String>,
}

/// A model flattened into world space: every instance's triangles with their materials.
#[derive(Default)]
pub struct Model {
    /// World-space vertex positions.
    pub positions: Vec<Vec3>,
    /// World-space unit normals (zero where the file had none: the face normal is used).
    pub normals: Vec<Vec3>,
    /// TEXCOORD_0 (glTF orientation: v points down the image).
    pub uvs: Vec<Vec2>,
    /// COLOR_0 (linear RGBA; white where the file had none).
    pub colours: Vec<Vec4>,
    /// Triangles, counter-clockwise from the front.
    pub tris: Vec<[u32; 3]>,
    /// The material of each triangle.
    pub tri_material: Vec<u32>,
    /// The part of each triangle: an index into [`Model::parts`].
    pub tri_part: Vec<u32>,
    /// The parts, in the order the node hierarchy first meets them.
    pub parts: Vec<Part>,
    /// Materials.
    pub materials: Vec<Material>,
    /// Decoded textures.
    pub textures: Vec<Texture>,
}

impl Model {
    /// The axis-aligned bounds of the vertices that triangles use, or `None` without
    /// triangles.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut used = self.tris.iter().flatten().map(|&i| self.positions[i as usize]);
        let first = used.next()?;
        Some(used.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
    }
}

/// Where the camera looks from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum View {
    /// Three-quarter view from above: azimuth 45°, elevation 30°.
    Iso,
    /// From +Z, level.
    Front,
    /// From +X, level.
    Side,
    /// From straight above, north (−Z) up.
    Top,
    /// From a person's eye height (1.6 m above the model's lowest point) at this azimuth,
    /// looking at the model's centre (at most 24° up).
    Eye(f32),
    /// Azimuth (degrees from +Z towards +X) and elevation (degrees above the horizon).
    Angles(f32, f32),
}

impl View {
    /// Parses `iso`, `front`, `side`, `top`, `eye`, `eye,AZ` or `AZ,EL`.
    pub fn parse(s: &str) -> Result<View, String> {
        let num = |t: &str| t.trim().parse::<f32>().ok().filter(|x| x.is_finite());
        match s.trim() {
            "iso" => return Ok(View::Iso),
            "front" => return Ok(View::Front),
            "side" => return Ok(View::Side),
            "top" => return Ok(View::Top),
            "eye" => return Ok(View::Eye(45.0)),
            _ => {}
        }
        let bad = || format!("`{s}` is not a view: use iso, front, side, top, eye, eye,AZ or AZ,EL (degrees)");
        let (a, b) = s.split_once(',').ok_or_else(bad)?;
        if a.trim() == "eye" {
            return num(b).map(View::Eye).ok_or_else(bad);
        }
        match (num(a), num(b)) {
            (Some(az), Some(el)) if (-90.0..=90.0).contains(&el) => Ok(View::Angles(az, el)),
            _ => Err(bad()),
        }
    }

    fn angles(self) -> (f32, f32) {
        match self {
            View::Iso => (45.0, 30.0),
            View::Front => (0.0, 0.0),
            View::Side => (90.0, 0.0),
            View::Top => (0.0, 90.0),
            View::Eye(az) => (az, 0.0),
            View::Angles(az, el) => (az, el),
        }
    }

    fn rotated(self, degrees: f32) -> View {
        match self {
            View::Eye(az) => View::Eye(az + degrees),
            v => {
                let (az, el) = v.angles();
                View::Angles(az + degrees, el)
            }
        }
    }
}

/// What lies behind the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Background {
    /// Transparent pixels (alpha 0).
    Transparent,
    /// An sRGB colour.
    Colour([u8; 3]),
}

impl Background {
    /// Parses `transparent`, `#rrggbb` or `rrggbb`.
    pub fn parse(s: &str) -> Result<Background, String> {
        if s == "transparent" || s == "none" {
            return Ok(Background::Transparent);
        }
        let hex = s.strip_prefix('#').unwrap_or(s);
        let bad = || format!("`{s}` is not a background: use transparent or a colour #rrggbb");
        if hex.len() != 6 || !hex.is_ascii() {
            return Err(bad());
        }
        let byte = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).map_err(|_| bad());
        Ok(Background::Colour([byte(0)?, byte(2)?, byte(4)?]))
    }
}

/// Parses `WIDTHxHEIGHT`.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("`{s}` is not a size: use WIDTHxHEIGHT, e.g. 1600x1200");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    Ok((w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?))
}

/// What a frame shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The shaded picture (sun, shadows, sky, ambient occlusion, materials).
    Rgb,
    /// The silhouette: 255 where the model covers at least half of a pixel's samples,
    /// 0 elsewhere (an 8-bit grey PNG).
    Mask,
    /// Planar depth in millimetres in front of the camera, 0 for the background (a
    /// 16-bit grey PNG).
    Depth,
    /// Which part each pixel shows: 1 + its index in [`Model::parts`], 0 for the
    /// background (an indexed PNG, with a JSON legend).
    Parts,
}

impl Mode {
    /// Parses `rgb`, `mask`, `depth` or `parts`.
    pub fn parse(s: &str) -> Result<Mode, String> {
        match s.trim() {
            "rgb" => Ok(Mode::Rgb),
            "mask" => Ok(Mode::Mask),
            "depth" => Ok(Mode::Depth),
            "parts" => Ok(Mode::Parts),
            _ => Err(format!("`{s}` is not a mode: use rgb, mask, depth or parts")),
        }
    }
}

/// A camera placed by hand: where the eye is and the point it looks at, in metres
/// (y up; roll is always level).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Look {
    /// The eye.
    pub eye: Vec3,
    /// The point at the centre of the frame.
    pub target: Vec3,
}

/// Parses `X,Y,Z` (metres).
pub fn parse_point(s: &str) -> Result<Vec3, String> {
    let bad = || format!("`{s}` is not a point: use X,Y,Z in metres, e.g. 12,1.6,-8");
    let parts: Vec<f32> = s.split(',').map(|t| t.trim().parse::<f32>().map_err(|_| bad())).collect::<Result<_, _>>()?;
    match parts[..] {
        [x, y, z] if parts.iter().all(|v| v.is_finite()) => Ok(Vec3::new(x, y, z)),
        _ => Err(bad()),
    }
}

/// How to render.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Where the camera is.
    pub view: View,
    /// Vertical field of view in degrees.
    pub fov: f32,
    /// Camera distance from its target in metres (default: framed to fit).
    pub distance: Option<f32>,
    /// Samples per pixel: 1, 4, 9 or 16 (a square grid).
    pub samples: u32,
    /// Behind the model.
    pub background: Background,
    /// Sun shadows (a shadow map).
    pub shadows: bool,
    /// Screen-space ambient occlusion.
    pub ao: bool,
    /// What the frame shows.
    pub mode: Mode,
    /// A camera placed by hand, instead of `view` and `distance`.
    pub look: Option<Look>,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            width: 1600,
            height: 1200,
            view: View::Iso,
            fov: 35.0,
            distance: None,
            samples: 4,
            background: Background::Colour([0xe4, 0xe8, 0xed]),
            shadows: true,
            ao: true,
            mode: Mode::Rgb,
            look: None,
        }
    }
}

impl Options {
    /// Checks sizes and counts before anything is allocated.
    pub fn check(&self) -> Result<(), Diagnostic> {
        let e = |m: String| Err(Diagnostic::global(CODE, m));
        if self.width == 0 || self.height == 0 || self.width > MAX_SIDE || self.height > MAX_SIDE {
            return e(format!(
                "the image size {}x{} is out of range: each side must be 1 to {MAX_SIDE} pixels",
                self.width, self.height
            ));
        }
        if !matches!(self.samples, 1 | 4 | 9 | 16) {
            return e(format!("--samples must be 1, 4, 9 or 16 (a square grid per pixel), got {}", self.samples));
        }
        let total = self.width as u64 * self.height as u64 * self.samples as u64;
        if total > MAX_SAMPLES {
            return Err(Diagnostic::global(
                CODE,
                format!(
                    "{}x{} pixels with {} samples each is {total} samples, more than the {MAX_SAMPLES} one frame may have",
                    self.width, self.height, self.samples
                ),
            )
            .with_help("use a smaller --size or fewer --samples"));
        }
        if !(self.fov.is_finite() && (1.0..=150.0).contains(&self.fov)) {
            return e(format!("--fov must be between 1 and 150 degrees, got {}", self.fov));
        }
        if let Some(d) = self.distance {
            if !(d.is_finite() && d > 0.0) {
                return e(format!("--distance must be a positive number of metres, got {d}"));
            }
        }
        if let Some(l) = self.look {
            if !(l.eye.is_finite() && l.target.is_finite()) {
                return e("--eye and --target must be finite".into());
            }
            if (l.target - l.eye).length() < 1e-3 {
                return e(format!("--eye and --target are the same point ({}): the camera has no direction", l.eye));
            }
        }
        Ok(())
    }

    /// Bytes one frame's buffers take at most, whatever the model: per sample a depth key,
    /// a triangle id and the transparent layer's two; the ambient-occlusion keys, the sun's
    /// shadow map and the finished image.
    pub fn frame_bytes(&self) -> u64 {
        let samples = self.width as u64 * self.height as u64 * self.samples as u64;
        let shadow = (SHADOW_SIZE * SHADOW_SIZE * 4) as u64;
        samples * 16 + samples / 4 + shadow + self.width as u64 * self.height as u64 * 4
    }

    /// The longest texture side worth decoding for this frame: the frame's longer side in
    /// samples, up to the next power of two. A texture one repeat of which spans more
    /// samples than that is drawn from a smaller level than the file has, and no other.
    pub fn texture_side(&self) -> u32 {
        let s = (self.samples as f32).sqrt() as u32;
        (self.width.max(self.height) * s.max(1)).next_power_of_two()
    }
}

/// An RGBA8 image (sRGB, straight alpha).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `4 * width * height` bytes, row by row from the top.
    pub rgba: Vec<u8>,
}

fn no_triangles() -> Diagnostic {
    Diagnostic::global(CODE, "the model has no triangles to render")
        .with_help("check that the rules produce geometry (`fnt tree FILE --stats`)")
}

/// Renders one frame.
pub fn render(model: &Model, opts: &Options) -> Result<Image, Diagnostic> {
    opts.check()?;
    let bounds = model.bounds().ok_or_else(no_triangles)?;
    let s = (opts.samples as f32).sqrt() as usize;
    let (w, h) = (opts.width as usize * s, opts.height as usize * s);
    if opts.mode != Mode::Rgb {
        return Err(Diagnostic::global(CODE, "render draws the shaded picture: use `layer` for the other modes"));
    }
    let cam = camera_of(model, bounds, opts, w, h);
    Ok(draw(model, bounds, &cam.cam, opts, s))
}

/// The camera of a frame: the one `opts.look` places, or the one `opts.view` frames.
fn camera_of(model: &Model, bounds: (Vec3, Vec3), opts: &Options, w: usize, h: usize) -> Framed {
    match opts.look {
        Some(l) => look_at(l, opts.fov, w, h),
        None => frame(model, bounds, opts.view, opts.fov, opts.distance, w, h),
    }
}

/// A perspective camera at `l.eye` looking at `l.target` with a vertical field of view of
/// `fov` degrees, level (its right vector horizontal; looking straight up or down, +X).
fn look_at(l: Look, fov: f32, w: usize, h: usize) -> Framed {
    let to = l.target - l.eye;
    let fwd = to.normalize_or(Vec3::NEG_Z);
    let (right, up) = basis(fwd);
    let f = h as f32 * 0.5 / (fov.to_radians() * 0.5).tan();
    // A centimetre: anything nearer the eye than that is cut away.
    let near = 0.01;
    let cam = Camera { origin: l.eye, right, up, fwd, proj: Proj::Persp { f, near }, w, h };
    Framed { cam, distance: to.length() }
}

/// The camera and light of the frame [`render`] would draw, as JSON for other viewers
/// (the three.js cross-check): eye, target, up, vertical field of view in degrees, aspect,
/// near plane, and the sun and sky in linear RGB.
pub fn camera_json(model: &Model, opts: &Options) -> Result<serde_json::Value, Diagnostic> {
    opts.check()?;
    let bounds = model.bounds().ok_or_else(no_triangles)?;
    let s = (opts.samples as f32).sqrt() as usize;
    let (w, h) = (opts.width as usize * s, opts.height as usize * s);
    let c = camera_of(model, bounds, opts, w, h).cam;
    let l = Lights::default_for(c.fwd);
    let near = match c.proj {
        Proj::Persp { near, .. } => near,
        Proj::Ortho { .. } => 0.0,
    };
    let radius = ((bounds.1 - bounds.0).length() * 0.5).max(1e-3);
    let v = |v: Vec3| serde_json::json!([v.x, v.y, v.z]);
    Ok(serde_json::json!({
        "width": opts.width, "height": opts.height,
        "eye": v(c.origin), "target": v(c.origin + c.fwd), "up": v(c.up),
        "fov": opts.fov, "near": near, "far": (c.origin - (bounds.0 + bounds.1) * 0.5).length() + radius * 2.0,
        "bounds": [v(bounds.0), v(bounds.1)],
        "sun_dir": v(l.sun_dir), "sun": v(l.sun), "zenith": v(l.zenith), "horizon": v(l.horizon), "ground": v(l.ground),
    }))
}

/// Most pixels an animation may have in all its frames together. Frames are rendered and
/// encoded one at a time, but the encoded file is held until it is written: this bounds it
/// (and the time) before any frame is drawn.
pub const MAX_ANIMATION_PIXELS: u64 = 1 << 28;

/// Renders `frames` frames turning once around the model (the view's azimuth advancing),
/// all with the same camera distance so the model does not pump, handing each frame to
/// `each` as soon as it is drawn, so that only one frame is in memory at a time.
pub fn turntable_each(
    model: &Model,
    opts: &Options,
    frames: u32,
    mut each: impl FnMut(Image) -> Result<(), Diagnostic>,
) -> Result<(), Diagnostic> {
    opts.check()?;
    if opts.look.is_some() {
        return Err(Diagnostic::global(CODE, "--turntable turns the camera around the model: use --view, not --eye"));
    }
    if frames == 0 || frames > 720 {
        return Err(Diagnostic::global(CODE, format!("--turntable needs 1 to 720 frames, got {frames}")));
    }
    let bounds = model.bounds().ok_or_else(no_triangles)?;
    let s = (opts.samples as f32).sqrt() as usize;
    let (w, h) = (opts.width as usize * s, opts.height as usize * s);
    let views: Vec<View> = (0..frames).map(|i| opts.view.rotated(360.0 * i as f32 / frames as f32)).collect();
    let distance = opts.distance.unwrap_or_else(|| {
        views.iter().map(|&v| frame(model, bounds, v, opts.fov, None, w, h).distance).fold(0.0, f32::max)
    });
    for &v in &views {
        let cam = frame(model, bounds, v, opts.fov, Some(distance), w, h);
        each(draw(model, bounds, &cam.cam, opts, s))?;
    }
    Ok(())
}

/// Checks that an animation of `frames` frames of `width`×`height` fits
/// [`MAX_ANIMATION_PIXELS`].
pub fn check_animation(width: u32, height: u32, frames: u32) -> Result<(), Diagnostic> {
    let total = width as u64 * height as u64 * frames as u64;
    if total > MAX_ANIMATION_PIXELS {
        return Err(Diagnostic::global(
            CODE,
            format!(
                "{frames} frames of {width}x{height} are {total} pixels, more than the {MAX_ANIMATION_PIXELS} an animation may have"
            ),
        )
        .with_help("use a smaller --size, fewer --turntable frames, or --sheet"));
    }
    Ok(())
}

/// A placed camera and the distance it was placed at.
struct Framed {
    cam: Camera,
    distance: f32,
}

fn basis(fwd: Vec3) -> (Vec3, Vec3) {
    let right = fwd.cross(Vec3::Y).try_normalize().unwrap_or(Vec3::X);
    (right, right.cross(fwd))
}

/// Places the camera for `view`: looking along the view direction at the model, as close
/// as it can be with every vertex inside 92 % of the frame (or at `distance`), the model
/// centred on screen.
fn frame(
    model: &Model,
    (lo, hi): (Vec3, Vec3),
    view: View,
    fov: f32,
    distance: Option<f32>,
    w: usize,
    h: usize,
) -> Framed {
    let (az, el) = view.angles();
    let (az, el) = (az.to_radians(), el.to_radians());
    let to_cam = Vec3::new(az.sin() * el.cos(), el.sin(), az.cos() * el.cos());
    let ty = (fov.to_radians() * 0.5).tan();
    let tx = ty * w as f32 / h as f32;
    let f = h as f32 * 0.5 / ty;
    let centre = (lo + hi) * 0.5;
    let radius = ((hi - lo).length() * 0.5).max(1e-3);
    let persp = |origin: Vec3, fwd: Vec3, distance: f32| {
        let (right, up) = basis(fwd);
        // Near enough for anything in the model, far enough to keep depth precise.
        let near = (distance - radius).max(radius * 1e-4).max(0.01) * 0.5;
        Framed { cam: Camera { origin, right, up, fwd, proj: Proj::Persp { f, near }, w, h }, distance }
    };
    if let View::Eye(_) = view {
        let flat = Vec3::new(to_cam.x, 0.0, to_cam.z).normalize_or(Vec3::Z);
        let d = distance.unwrap_or_else(|| fit_distance(model, centre, -flat, tx, ty).0);
        let origin = Vec3::new(centre.x, lo.y + 1.6, centre.z) + flat * d;
        // Look at the centre, but no more than about 24° up: close in, a person looks
        // across under the roof rather than straight up at it.
        let look = Vec3::new(centre.x, centre.y.min(origin.y + d * 0.45), centre.z);
        let fwd = (look - origin).try_normalize().unwrap_or(-flat);
        return persp(origin, fwd, d);
    }
    let fwd = -to_cam;
    let mut target = centre;
    let mut d = distance.unwrap_or(radius * 2.0);
    if distance.is_none() {
        // Fit, then centre the projected extent, then fit again around the new target.
        for _ in 0..2 {
            let (fit, mid) = fit_distance(model, target, fwd, tx, ty);
            d = fit;
            let (right, up) = basis(fwd);
            target += (right * mid.x + up * mid.y) * d;
        }
        d = fit_distance(model, target, fwd, tx, ty).0;
    }
    persp(target - fwd * d, fwd, d)
}

/// The distance from `target` along `-fwd` at which every vertex fits inside 92 % of
/// the half-angles `tx`, `ty` (tangents), and the middle of the projected extent there.
fn fit_distance(model: &Model, target: Vec3, fwd: Vec3, tx: f32, ty: f32) -> (f32, Vec2) {
    let (right, up) = basis(fwd);
    let (mx, my) = (tx * 0.92, ty * 0.92);
    let rel = |p: Vec3| {
        let d = p - target;
        Vec3::new(d.dot(right), d.dot(up), d.dot(fwd))
    };
    let mut dist: f32 = 1e-3;
    for v in model.positions.iter().map(|&p| rel(p)) {
        dist = dist.max(v.x.abs() / mx - v.z).max(v.y.abs() / my - v.z);
    }
    let (mut lo, mut hi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
    for v in model.positions.iter().map(|&p| rel(p)) {
        let z = (dist + v.z).max(1e-6);
        let p = Vec2::new(v.x / z, v.y / z);
        lo = lo.min(p);
        hi = hi.max(p);
    }
    (dist, (lo + hi) * 0.5)
}

/// The sun's orthographic camera over the whole model.
fn sun_camera(lights: &Lights, (lo, hi): (Vec3, Vec3)) -> Camera {
    let centre = (lo + hi) * 0.5;
    let radius = ((hi - lo).length() * 0.5).max(1e-3);
    let fwd = -lights.sun_dir;
    let (right, up) = basis(fwd);
    let s = SHADOW_SIZE as f32 * 0.5 / (radius * 1.01);
    Camera {
        origin: centre - fwd * radius * 2.0,
        right,
        up,
        fwd,
        proj: Proj::Ortho { s },
        w: SHADOW_SIZE,
        h: SHADOW_SIZE,
    }
}

struct Buffers {
    id: Vec<u32>,
    /// The transparent layer (nearest BLEND surface in front of the opaque one), if any.
    glass: Option<(Vec<f32>, Vec<u32>)>,
    shadow: Option<(Camera, Vec<f32>)>,
    /// The opaque depth keys at half the output resolution, for ambient occlusion.
    ao: AoDepth,
}

/// The depth buffer as ambient occlusion reads it: one key (1/z, or 0 where nothing was
/// drawn) per `cell`×`cell` block of samples. AO is low-frequency, and its taps land all
/// over a radius of up to 32 pixels; read from the full supersampled buffer (12 MB at
/// 1024×768×4) nearly every tap missed the cache, which made AO most of a frame's time.
/// At half the output resolution the buffer stays in the L2 cache.
struct AoDepth {
    keys: Vec<f32>,
    w: usize,
    h: usize,
    cell: usize,
    /// `1 / cell`: a multiply per tap instead of an integer division.
    inv_cell: f32,
}

impl AoDepth {
    fn new(depth: &[f32], id: &[u32], w: usize, h: usize, s: usize) -> AoDepth {
        let cell = 2 * s;
        let (aw, ah) = (w.div_ceil(cell), h.div_ceil(cell));
        let mut keys = vec![0.0; aw * ah];
        keys.par_chunks_mut(aw).enumerate().for_each(|(cy, row)| {
            let y = (cy * cell + cell / 2).min(h - 1);
            for (cx, k) in row.iter_mut().enumerate() {
                let i = y * w + (cx * cell + cell / 2).min(w - 1);
                *k = if id[i] == NONE { 0.0 } else { depth[i] };
            }
        });
        AoDepth { keys, w: aw, h: ah, cell, inv_cell: 1.0 / cell as f32 }
    }
}

fn draw(model: &Model, bounds: (Vec3, Vec3), cam: &Camera, opts: &Options, s: usize) -> Image {
    let lights = Lights::default_for(cam.fwd);
    let blend = |i: usize| model.materials[model.tri_material[i] as usize].blend;
    let single = |i: usize| !model.materials[model.tri_material[i] as usize].double_sided;
    let opaque = raster::setup(cam, &model.positions, &model.tris, |i| !blend(i), single);
    let (depth, id) = raster::raster_all(&opaque, cam.w, cam.h, None, 0.0);
    drop(opaque);
    let glass = if model.materials.iter().any(|m| m.blend) {
        let t = raster::setup(cam, &model.positions, &model.tris, blend, single);
        (!t.is_empty()).then(|| raster::raster_all(&t, cam.w, cam.h, Some(&depth), 0.0))
    } else {
        None
    };
    let shadow = opts.shadows.then(|| {
        let sc = sun_camera(&lights, bounds);
        // Transparent surfaces cast no shadow (water should not darken the basin).
        let t = raster::setup(&sc, &model.positions, &model.tris, |i| !blend(i), |_| false);
        (sc, raster::raster_depth_tiled(&t, sc.w, sc.h, f32::NEG_INFINITY))
    });
    let ao = AoDepth::new(&depth, &id, cam.w, cam.h, s);
    let bufs = Buffers { id, glass, shadow, ao };
    let radius = ((bounds.1 - bounds.0).length() * 0.5).max(1e-3);
    let ctx = Ctx {
        model,
        cam,
        lights,
        bufs: &bufs,
        s,
        ao_radius: if opts.ao { (radius * 0.05).clamp(0.05, 1.0) } else { 0.0 },
    };

    let (width, height) = (opts.width as usize, opts.height as usize);
    let mut rgba = vec![0u8; width * height * 4];
    let bg = match opts.background {
        Background::Transparent => None,
        Background::Colour(c) => Some(Vec3::from(c.map(shade::srgb_lut_value))),
    };
    rgba.par_chunks_mut(width * 4).enumerate().for_each(|(py, row)| {
        let mut groups: Vec<(u32, u32, u32, Vec2)> = Vec::with_capacity(16);
        for px in 0..width {
            groups.clear();
            // Most pixels see one surface in all their samples: one group at the pixel's
            // centre (which is the mean of its sample points, exactly, as below).
            let first = py * s * cam.w + px * s;
            let (oid0, gid0) = (bufs.id[first], bufs.glass.as_ref().map_or(NONE, |g| g.1[first]));
            let uniform = (0..s).all(|sy| {
                let row = first + sy * cam.w;
                bufs.id[row..row + s].iter().all(|&o| o == oid0)
                    && bufs.glass.as_ref().is_none_or(|g| g.1[row..row + s].iter().all(|&o| o == gid0))
            });
            if uniform {
                if oid0 != NONE || gid0 != NONE {
                    let n = (s * s) as u32;
                    let c = ((px * s) as f32 + s as f32 * 0.5, (py * s) as f32 + s as f32 * 0.5);
                    groups.push((oid0, gid0, n, Vec2::new(c.0, c.1) * n as f32));
                }
            } else {
                for sy in 0..s {
                    for sx in 0..s {
                        let (x, y) = (px * s + sx, py * s + sy);
                        let i = y * cam.w + x;
                        let oid = bufs.id[i];
                        let gid = bufs.glass.as_ref().map_or(NONE, |g| g.1[i]);
                        if oid == NONE && gid == NONE {
                            continue;
                        }
                        let at = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                        match groups.iter_mut().find(|g| g.0 == oid && g.1 == gid) {
                            Some(g) => {
                                g.2 += 1;
                                g.3 += at;
                            }
                            None => groups.push((oid, gid, 1, at)),
                        }
                    }
                }
            }
            // Premultiplied sums: a glass-only group lets the background through.
            let (mut sum, mut cover) = (Vec3::ZERO, 0.0);
            for &(oid, gid, n, at) in &groups {
                let at = at / n as f32;
                // Shade once per triangle per pixel, at the centroid of its samples.
                let opaque = (oid != NONE).then(|| ctx.shade_at(oid, at).0);
                let (c, a) = match (opaque, gid) {
                    (Some(c), NONE) => (c, 1.0),
                    (Some(c), g) => {
                        let (gc, ga) = ctx.shade_at(g, at);
                        (c.lerp(gc, ga), 1.0)
                    }
                    (None, g) => {
                        let (gc, ga) = ctx.shade_at(g, at);
                        (gc * ga, ga)
                    }
                };
                sum += c * n as f32;
                cover += a * n as f32;
            }
            let total = (s * s) as f32;
            let out = &mut row[px * 4..px * 4 + 4];
            let (colour, alpha) = match bg {
                Some(b) => ((sum + b * (total - cover)) / total, 1.0),
                None if cover > 0.0 => (sum / cover, cover / total),
                None => (Vec3::ZERO, 0.0),
            };
            for (o, c) in out.iter_mut().zip(colour.to_array()) {
                *o = shade::encode_srgb(c);
            }
            out[3] = (alpha * 255.0 + 0.5) as u8;
        }
    });
    Image { width: opts.width, height: opts.height, rgba }
}

/// What shading a sample reads.
struct Ctx<'a> {
    model: &'a Model,
    cam: &'a Camera,
    lights: Lights,
    bufs: &'a Buffers,
    s: usize,
    ao_radius: f32,
}

impl Ctx<'_> {
    fn ray(&self, at: Vec2) -> Vec3 {
        let Proj::Persp { f, .. } = self.cam.proj else { unreachable!("the main camera is a perspective one") };
        let dx = (at.x - self.cam.w as f32 * 0.5) / f;
        let dy = -(at.y - self.cam.h as f32 * 0.5) / f;
        (self.cam.right * dx + self.cam.up * dy + self.cam.fwd).normalize()
    }

    /// Tone-mapped linear colour and alpha of triangle `tri` seen through sample-grid
    /// point `at`.
    fn shade_at(&self, tri: u32, at: Vec2) -> (Vec3, f32) {
        let m = self.model;
        let t = m.tris[tri as usize];
        let [i0, i1, i2] = t.map(|i| i as usize);
        let (p0, p1, p2) = (m.positions[i0], m.positions[i1], m.positions[i2]);
        let dir = self.ray(at);
        let (e1, e2) = (p1 - p0, p2 - p0);
        let pv = dir.cross(e2);
        let det = e1.dot(pv);
        let (mut u, mut v, dist);
        if det.abs() > 1e-12 {
            let tv = self.cam.origin - p0;
            let qv = tv.cross(e1);
            u = tv.dot(pv) / det;
            v = dir.dot(qv) / det;
            dist = e2.dot(qv) / det;
        } else {
            (u, v, dist) = (1.0 / 3.0, 1.0 / 3.0, (p0 - self.cam.origin).dot(dir));
        }
        u = u.clamp(0.0, 1.0);
        v = v.clamp(0.0, 1.0 - u);
        let w = 1.0 - u - v;
        let pos = self.cam.origin + dir * dist.max(0.0);
        let mut ng = e1.cross(e2).normalize_or(Vec3::Y);
        let mut n = m.normals[i0] * w + m.normals[i1] * u + m.normals[i2] * v;
        n = n.try_normalize().unwrap_or(ng);
        if ng.dot(dir) > 0.0 {
            ng = -ng;
            n = -n;
        }
        let view = -dir;
        if n.dot(view) < 0.0 {
            n = ng;
        }
        let mat = &m.materials[m.tri_material[tri as usize] as usize];
        let uv = m.uvs[i0] * w + m.uvs[i1] * u + m.uvs[i2] * v;
        let mut base = mat.base_color * (m.colours[i0] * w + m.colours[i1] * u + m.colours[i2] * v);
        let (mut metallic, mut roughness) = (mat.metallic, mat.roughness);
        if mat.base_texture.is_some() || mat.mr_texture.is_some() {
            // Mip level from the triangle's texel density and the pixel's footprint.
            let (u1, u2) = (m.uvs[i1] - m.uvs[i0], m.uvs[i2] - m.uvs[i0]);
            let uv_area = (u1.x * u2.y - u1.y * u2.x).abs();
            let area = e1.cross(e2).length().max(1e-20);
            let Proj::Persp { f, .. } = self.cam.proj else { unreachable!() };
            let pixel = dist * self.s as f32 / f / n.dot(view).abs().max(0.25).sqrt();
            let footprint = (uv_area / area).sqrt() * pixel;
            if let Some(ti) = mat.base_texture {
                let tex = &m.textures[ti as usize];
                base *= tex.sample(uv, (footprint * tex.size()).max(1e-6).log2(), true);
            }
            if let Some(ti) = mat.mr_texture {
                let tex = &m.textures[ti as usize];
                let mr = tex.sample(uv, (footprint * tex.size()).max(1e-6).log2(), false);
                roughness *= mr.y;
                metallic *= mr.z;
            }
        }
        let sun = self.sun_visibility(pos, ng);
        let ao = if self.ao_radius > 0.0 { self.occlusion(pos, n, at) } else { 1.0 };
        let surface =
            Surface { albedo: base.truncate(), metallic, roughness, emissive: mat.emissive, n, v: view, sun, ao };
        (shade::tone_map(shade::shade(&surface, &self.lights)), if mat.blend { base.w } else { 1.0 })
    }

    /// 0 … 1: how much of the sun reaches `pos` (2×2 percentage-closer filtering).
    fn sun_visibility(&self, pos: Vec3, ng: Vec3) -> f32 {
        let Some((sc, map)) = &self.bufs.shadow else { return 1.0 };
        let Proj::Ortho { s } = sc.proj else { return 1.0 };
        let texel = 1.0 / s;
        if ng.dot(self.lights.sun_dir) <= 0.0 {
            return 0.0;
        }
        let p = sc.to_view(pos + ng * texel * 1.5);
        let (x, y, key) = sc.project(p);
        let bias = texel * 1.0;
        let (fx, fy) = (x - 0.5, y - 0.5);
        let (x0, y0) = (shade::floor(fx), shade::floor(fy));
        let (tx, ty) = (fx - x0, fy - y0);
        let lit = |xi: i64, yi: i64| -> f32 {
            if xi < 0 || yi < 0 || xi >= sc.w as i64 || yi >= sc.h as i64 {
                return 1.0;
            }
            (key >= map[tile_index(xi as usize, yi as usize, sc.w)] - bias) as u8 as f32
        };
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = lit(x0, y0) * (1.0 - tx) + lit(x0 + 1, y0) * tx;
        let bottom = lit(x0, y0 + 1) * (1.0 - tx) + lit(x0 + 1, y0 + 1) * tx;
        top * (1.0 - ty) + bottom * ty
    }

    /// Screen-space ambient occlusion at `pos` (normal `n`), seen at grid point `at`:
    /// taps on a spiral in the opaque depth buffer, each occluding by how far above the
    /// tangent plane it lies, fading out beyond the radius.
    fn occlusion(&self, pos: Vec3, n: Vec3, at: Vec2) -> f32 {
        let Proj::Persp { f, .. } = self.cam.proj else { return 1.0 };
        let (w, h) = (self.cam.w, self.cam.h);
        let z = (pos - self.cam.origin).dot(self.cam.fwd).max(1e-4);
        let r = self.ao_radius;
        let r_px = (f * r / z).min(32.0 * self.s as f32);
        if r_px < 1.0 {
            return 1.0;
        }
        // Interleaved gradient noise on the pixel grid rotates the spiral per pixel.
        let (pxl, pyl) = (shade::floor(at.x / self.s as f32), shade::floor(at.y / self.s as f32));
        let noise = (52.982_918 * (0.067_110_56 * pxl + 0.005_837_15 * pyl).fract()).fract();
        let (rs, rc) = (noise * std::f32::consts::TAU).sin_cos();
        let (cx, cy) = (w as f32 * 0.5, h as f32 * 0.5);
        let mut occ = 0.0;
        for &(dx, dy, share) in spiral() {
            let rr = r_px * share;
            let (sx, sy) = (at.x + (dx * rc - dy * rs) * rr, at.y + (dx * rs + dy * rc) * rr);
            if sx < 0.0 || sy < 0.0 || sx >= w as f32 || sy >= h as f32 {
                continue;
            }
            let ao = &self.bufs.ao;
            let (ax, ay) = ((sx * ao.inv_cell) as usize, (sy * ao.inv_cell) as usize);
            let key = ao.keys[ay.min(ao.h - 1) * ao.w + ax.min(ao.w - 1)];
            if key <= 0.0 {
                continue;
            }
            let zq = 1.0 / key;
            // The sample the key was read at (the cell's centre sample).
            let (qx, qy) = (
                ((ax * ao.cell + ao.cell / 2).min(w - 1)) as f32 + 0.5,
                ((ay * ao.cell + ao.cell / 2).min(h - 1)) as f32 + 0.5,
            );
            let q = self.cam.origin
                + (self.cam.right * ((qx - cx) / f) - self.cam.up * ((qy - cy) / f) + self.cam.fwd) * zq;
            let d = q - pos;
            let len = d.length();
            if len < 1e-6 {
                continue;
            }
            let cos = (d.dot(n) / len - 0.1).max(0.0);
            let fall = (1.0 - (len / r).powi(2)).max(0.0);
            occ += cos * fall;
        }
        (1.0 - 1.4 * occ / AO_TAPS as f32).clamp(0.0, 1.0)
    }
}

/// The AO taps: unit directions on a golden-angle spiral, and each tap's distance as a share
/// of the radius (`sqrt((k + 0.5) / taps)`, so the taps cover the disc evenly).
fn spiral() -> &'static [(f32, f32, f32); AO_TAPS] {
    static DIRS: std::sync::OnceLock<[(f32, f32, f32); AO_TAPS]> = std::sync::OnceLock::new();
    DIRS.get_or_init(|| {
        std::array::from_fn(|k| {
            let (s, c) = (k as f32 * 2.399_963).sin_cos();
            (c, s, ((k as f32 + 0.5) / AO_TAPS as f32).sqrt())
        })
    })
}

/// The image formats `fnt render` writes, chosen by the output file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// PNG; an animated PNG (APNG) for several frames.
    Png,
    /// GIF (256 colours a frame); animated for several frames.
    Gif,
}

impl Format {
    /// The format of a file named `path`, if fnt can write it.
    pub fn of(path: &std::path::Path) -> Option<Format> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "png" => Some(Format::Png),
            "gif" => Some(Format::Gif),
            _ => None,
        }
    }
}

/// Frames per second of an animation.
const FPS: u16 = 12;

/// Encodes frames one at a time into `out`, so that an animation never holds more than one
/// drawn frame: a still, an animated PNG (APNG) or an animated GIF, 12 frames a second,
/// looping.
pub struct Encoder<'a> {
    kind: EncoderKind<'a>,
    size: (u32, u32),
}

enum EncoderKind<'a> {
    Png(png::Writer<&'a mut Vec<u8>>),
    Gif(image::codecs::gif::GifEncoder<&'a mut Vec<u8>>),
}

impl<'a> Encoder<'a> {
    /// An encoder of `frames` frames of `width`×`height` pixels.
    pub fn new(out: &'a mut Vec<u8>, format: Format, width: u32, height: u32, frames: u32) -> Result<Self, Diagnostic> {
        let kind = match format {
            Format::Png => {
                let e = |x: png::EncodingError| Diagnostic::global(CODE, format!("cannot encode the PNG: {x}"));
                let mut enc = png::Encoder::new(out, width, height);
                enc.set_color(png::ColorType::Rgba);
                enc.set_depth(png::BitDepth::Eight);
                // Balanced (miniz) took a sixth of a 1024×768 render (cachegrind: 519 M of 3.2 G
                // instructions); Fast (fdeflate) costs next to nothing for files 18 % larger.
                enc.set_compression(png::Compression::Fast);
                if frames > 1 {
                    enc.set_animated(frames, 0).map_err(e)?;
                    enc.set_frame_delay(1, FPS).map_err(e)?;
                }
                EncoderKind::Png(enc.write_header().map_err(e)?)
            }
            Format::Gif => {
                // Speed 10 of 1–30: NeuQuant's own default balance of palette quality and time.
                let mut enc = image::codecs::gif::GifEncoder::new_with_speed(out, 10);
                if frames > 1 {
                    enc.set_repeat(image::codecs::gif::Repeat::Infinite).map_err(gif_error)?;
                }
                EncoderKind::Gif(enc)
            }
        };
        Ok(Encoder { kind, size: (width, height) })
    }

    /// Adds the next frame, which must have the encoder's size.
    pub fn push(&mut self, img: Image) -> Result<(), Diagnostic> {
        if (img.width, img.height) != self.size {
            return Err(Diagnostic::global(CODE, "frames of an animation must all have one size"));
        }
        match &mut self.kind {
            EncoderKind::Png(w) => w
                .write_image_data(&img.rgba)
                .map_err(|x| Diagnostic::global(CODE, format!("cannot encode the PNG: {x}"))),
            EncoderKind::Gif(g) => {
                let buf = image::RgbaImage::from_raw(img.width, img.height, img.rgba)
                    .ok_or_else(|| Diagnostic::global(CODE, "a frame's pixels do not match its size"))?;
                let delay = image::Delay::from_numer_denom_ms(1000, u32::from(FPS));
                g.encode_frame(image::Frame::from_parts(buf, 0, 0, delay)).map_err(gif_error)
            }
        }
    }

    /// Ends the file.
    pub fn finish(self) -> Result<(), Diagnostic> {
        match self.kind {
            EncoderKind::Png(w) => {
                w.finish().map_err(|x| Diagnostic::global(CODE, format!("cannot encode the PNG: {x}")))
            }
            // The GIF trailer is written when the encoder is dropped.
            EncoderKind::Gif(g) => {
                drop(g);
                Ok(())
            }
        }
    }
}

fn gif_error(x: image::ImageError) -> Diagnostic {
    Diagnostic::global(CODE, format!("cannot encode the GIF: {x}"))
}

/// A contact sheet being filled: frames side by side in a grid (as square as it can be), left
/// to right, top down. Its size is checked before any frame is drawn.
pub struct Sheet {
    img: Image,
    cols: usize,
    frame: (usize, usize),
}

impl Sheet {
    /// A sheet for `frames` frames of `width`×`height`, filled with the background.
    pub fn new(frames: u32, width: u32, height: u32, background: Background) -> Result<Sheet, Diagnostic> {
        let n = frames.max(1) as usize;
        let cols = (n as f64).sqrt().ceil() as usize;
        let rows = n.div_ceil(cols);
        let (fw, fh) = (width as usize, height as usize);
        let (w, h) = (fw * cols, fh * rows);
        if w > MAX_SIDE as usize || h > MAX_SIDE as usize || (w * h) as u64 > MAX_SAMPLES {
            return Err(Diagnostic::global(CODE, format!("a {cols}×{rows} sheet of {fw}x{fh} frames is too large"))
                .with_help("use a smaller --size or fewer --turntable frames"));
        }
        let fill = match background {
            Background::Transparent => [0, 0, 0, 0],
            Background::Colour([r, g, b]) => [r, g, b, 255],
        };
        let img = Image { width: w as u32, height: h as u32, rgba: fill.repeat(w * h) };
        Ok(Sheet { img, cols, frame: (fw, fh) })
    }

    /// Puts frame `k` (counting from 0) in its place.
    pub fn put(&mut self, k: usize, f: &Image) {
        let (fw, fh) = self.frame;
        let w = self.img.width as usize;
        let (ox, oy) = ((k % self.cols) * fw, (k / self.cols) * fh);
        if (f.width as usize, f.height as usize) != (fw, fh) || oy + fh > self.img.height as usize {
            return;
        }
        for y in 0..fh {
            let dst = ((oy + y) * w + ox) * 4;
            self.img.rgba[dst..dst + fw * 4].copy_from_slice(&f.rgba[y * fw * 4..(y + 1) * fw * 4]);
        }
    }

    /// The sheet's width in pixels.
    pub fn width(&self) -> u32 {
        self.img.width
    }

    /// The sheet's height in pixels.
    pub fn height(&self) -> u32 {
        self.img.height
    }

    /// The finished sheet.
    pub fn finish(self) -> Image {
        self.img
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_sizes_and_backgrounds_parse() {
        assert_eq!(View::parse("iso"), Ok(View::Iso));
        assert_eq!(View::parse("30,20"), Ok(View::Angles(30.0, 20.0)));
        assert_eq!(View::parse("eye,90"), Ok(View::Eye(90.0)));
        assert!(View::parse("30,120").is_err() && View::parse("sideways").is_err() && View::parse("nan,1").is_err());
        assert_eq!(parse_size("800x600"), Ok((800, 600)));
        assert!(parse_size("800").is_err() && parse_size("-1x5").is_err());
        assert_eq!(Background::parse("#ff8000"), Ok(Background::Colour([255, 128, 0])));
        assert!(Background::parse("#ff80").is_err() && Background::parse("#ééé").is_err());
    }

    #[test]
    fn huge_sizes_are_refused_before_allocating() {
        let o = Options { width: 100_000, height: 100_000, ..Options::default() };
        assert!(o.check().is_err());
        let o = Options { width: 16384, height: 16384, samples: 16, ..Options::default() };
        assert!(o.check().is_err());
        assert!(Options { samples: 3, ..Options::default() }.check().is_err());
    }
}
