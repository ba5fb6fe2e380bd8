//! Procedural, seamless, deterministic textures (stone, marble, wood, lead, bronze, copper).
//!
//! This module owns the pixels of every [`TextureKind`]: a base-colour image per kind and
//! numbered variant ([`base_color`]), the PBR factors that go with it ([`pbr`]) and a
//! deterministic PNG encoding ([`encode_png`]). It leaves to others where the textures go:
//! the mesher writes UVs in metres and the exporter embeds the PNG and the factors in a glTF
//! material.
//!
//! One tile of every texture represents about 1 m × 1 m of surface, so UVs in metres map one
//! texture repeat to one metre; `u` runs along the image's width and `v` down its height, as
//! glTF UVs do. Each tile wraps seamlessly in both directions: all noise is gradient noise on
//! lattices whose integer, power-of-two periods divide the tile (each octave shifted by its
//! own offset, which keeps the period), every regular feature (ashlar courses, vein
//! directions, wood rings, lead seams, specks) comes a whole number of times per tile, and
//! per-block or per-ring randomness is hashed from the index modulo that number.
//!
//! Determinism: the same arguments give the same pixels on every machine. Randomness comes
//! from integer hashing, never from a random-number generator; the shading uses only
//! `+ − × ÷`, comparisons, `abs`, `sqrt` and conversions, which IEEE 754 defines exactly (and
//! which Rust never fuses or widens), and never the platform maths library (`sin`, `powf`,
//! `exp`, whose last bits vary). Bands of rows are filled in parallel, but no pixel depends on
//! another or on the order of the bands, so the pixels are the same for any thread count.
//!
//! Colours are authored and mixed in sRGB, and the images are sRGB, as glTF expects of a
//! base-colour texture.

use image::RgbaImage;

/// The kinds of procedural texture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TextureKind {
    /// Limestone / sandstone ashlar.
    Stone,
    /// Veined marble.
    Marble,
    /// Wood grain.
    Wood,
    /// Lead sheet (metal).
    Lead,
    /// Bronze with patina (metal).
    Bronze,
    /// Copper sheathing with verdigris (metal).
    Copper,
}

impl TextureKind {
    /// Every kind, in a stable order.
    pub const ALL: [TextureKind; 6] = [
        TextureKind::Stone,
        TextureKind::Marble,
        TextureKind::Wood,
        TextureKind::Lead,
        TextureKind::Bronze,
        TextureKind::Copper,
    ];
    /// The name used in rule files (`material("marble", 2)`).
    pub fn name(self) -> &'static str {
        match self {
            TextureKind::Stone => "stone",
            TextureKind::Marble => "marble",
            TextureKind::Wood => "wood",
            TextureKind::Lead => "lead",
            TextureKind::Bronze => "bronze",
            TextureKind::Copper => "copper",
        }
    }
    /// Parses a name used in rule files.
    pub fn from_name(name: &str) -> Option<TextureKind> {
        TextureKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// How many numbered variants each kind has (stone 4, marble 4, wood 2, lead 4, bronze 2,
/// copper 2).
pub fn variant_count(kind: TextureKind) -> u32 {
    match kind {
        TextureKind::Stone => 4,
        TextureKind::Marble => 4,
        TextureKind::Wood => 2,
        TextureKind::Lead => 4,
        TextureKind::Bronze => 2,
        TextureKind::Copper => 2,
    }
}

/// The variant actually drawn for a requested one: 1-based, 0 treated as 1, wrapping past
/// the last (stone 5 is stone 1).
fn wrap_variant(kind: TextureKind, variant: u32) -> u32 {
    (variant.max(1) - 1) % variant_count(kind) + 1
}

/// Base-colour texture (sRGB RGBA8, square `size`×`size`, size a power of two ≥ 16), seamless
/// (tiles without a visible seam in both directions) and deterministic (same args → same
/// pixels, on every machine). `variant` is 1-based; out-of-range variants wrap (variant 0 is
/// treated as 1). One tile is about 1 m × 1 m of surface.
///
/// - stone: ashlar of fine-jointed blocks (three courses, two blocks each per tile) with
///   mottling, grain and specks; 1 warm beige limestone, 2 grey limestone, 3 reddish
///   sandstone with faint bedding, 4 dark basalt.
/// - marble: turbulence-warped veins over a clouded ground; 1 white with grey-blue veins,
///   2 cream with golden-brown veins, 3 grey with white and dark veins, 4 dark green with
///   pale veins.
/// - wood: grain running along `u`, the image's width (rings, fibres); 1 light oak with
///   pores, 2 dark walnut.
/// - lead: blue-grey sheet with standing seams every quarter tile, staggered laps and mottled
///   white oxidation; 1 fresh blue-grey, 2 weathered dark grey, 3 pale oxidised, 4 dark
///   blue-grey.
/// - bronze: golden-brown metal with green patina blotches; 1 light patina, 2 heavy patina on
///   darker metal.
/// - copper: sheathing laid like the lead sheet (standing seams, laps); 1 weathered brown
///   copper with verdigris streaks, 2 the full green verdigris of old roofs.
///
/// Fine detail is dropped at small sizes rather than aliased, so every size shows the same
/// surface.
///
/// # Panics
///
/// If `size` is not a power of two or is below 16.
pub fn base_color(kind: TextureKind, variant: u32, size: u32) -> RgbaImage {
    assert!(size >= 16 && size.is_power_of_two(), "texture size must be a power of two ≥ 16, got {size}");
    let variant = wrap_variant(kind, variant);
    let seed = hash(kind_salt(kind) ^ hash(variant));
    match kind {
        TextureKind::Stone => stone(variant, seed, size),
        TextureKind::Marble => marble(variant, seed, size),
        TextureKind::Wood => wood(variant, seed, size),
        TextureKind::Lead => lead(variant, seed, size),
        TextureKind::Bronze => bronze(variant, seed, size),
        TextureKind::Copper => copper(variant, seed, size),
    }
}

/// PBR metallic-roughness factors that go with a texture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pbr {
    /// 0 for stone, marble and wood; above 0 for the metals, lowest where a dielectric patina
    /// covers them (see [`pbr`]).
    pub metallic: f32,
    /// 0 smooth … 1 rough.
    pub roughness: f32,
}

/// PBR factors for a kind and variant (variants wrap as in [`base_color`]). Polished marble is
/// the smoothest surface, dressed stone the roughest.
///
/// The metals are given the metalness of their weathered surface, not of the bare metal:
/// roof lead is covered by a grey carbonate/oxide patina that reflects like a dielectric, so
/// it is barely metallic and rough; old copper sheathing is half covered by verdigris; bronze
/// fittings are worn bright where hands touch them, so they stay mostly metallic. A fully
/// metallic roof also renders near-black in a viewer without an environment light.
pub fn pbr(kind: TextureKind, variant: u32) -> Pbr {
    let variant = wrap_variant(kind, variant);
    let (metallic, roughness) = match (kind, variant) {
        (TextureKind::Stone, 4) => (0.0, 0.75),
        (TextureKind::Stone, 3) => (0.0, 0.92),
        (TextureKind::Stone, _) => (0.0, 0.88),
        (TextureKind::Marble, 1) => (0.0, 0.3),
        (TextureKind::Marble, 2) => (0.0, 0.35),
        (TextureKind::Marble, 3) => (0.0, 0.4),
        (TextureKind::Marble, _) => (0.0, 0.25),
        (TextureKind::Wood, 1) => (0.0, 0.7),
        (TextureKind::Wood, _) => (0.0, 0.55),
        (TextureKind::Lead, 1) => (0.2, 0.6),
        (TextureKind::Lead, 2) => (0.1, 0.72),
        (TextureKind::Lead, 3) => (0.05, 0.8),
        (TextureKind::Lead, _) => (0.15, 0.65),
        (TextureKind::Bronze, 1) => (0.7, 0.4),
        (TextureKind::Bronze, _) => (0.45, 0.55),
        (TextureKind::Copper, 1) => (0.5, 0.5),
        (TextureKind::Copper, _) => (0.1, 0.7),
    };
    Pbr { metallic, roughness }
}

/// PNG bytes of an image, deterministic: fixed compression and filter settings and no
/// metadata chunks (no timestamp, text or colour profile), so the same pixels give the same
/// bytes for a given build (the bytes may change when the `png` or `fdeflate` crate is
/// upgraded; the texture cache's fingerprint covers that).
pub fn encode_png(img: &RgbaImage) -> Vec<u8> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::{ExtendedColorType, ImageEncoder};
    let mut out = Vec::new();
    // `Fast` is fdeflate: about 9x faster than zlib level 3 on these textures (2-3 ms instead
    // of 23-37 ms at 512 px) for files 3-26 % larger (a preset's .glb about a fifth larger).
    // Encoding was half of a cold preset build.
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(img.as_raw(), img.width(), img.height(), ExtendedColorType::Rgba8)
        .expect("encoding a PNG into memory cannot fail");
    out
}

// ---------------------------------------------------------------------------------------------
// Hashing and noise

/// A fixed salt per kind, so reordering [`TextureKind`] never changes the pixels.
fn kind_salt(kind: TextureKind) -> u32 {
    match kind {
        TextureKind::Stone => 0x5701_e000,
        TextureKind::Marble => 0x3a4b_1e00,
        TextureKind::Wood => 0x00d0_0d00,
        TextureKind::Lead => 0x1ead_0000,
        TextureKind::Bronze => 0xb407_2e00,
        TextureKind::Copper => 0xc0ff_e500,
    }
}

/// Chris Wellons' `lowbias32` integer hash: cheap and well mixed.
fn hash(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

fn hash2(a: u32, b: u32) -> u32 {
    hash(a ^ hash(b.wrapping_add(0x9e37_79b9)))
}

fn hash3(a: u32, b: u32, c: u32) -> u32 {
    hash2(hash2(a, b), c)
}

/// A hash as a number in `[0, 1)`.
fn unit(h: u32) -> f32 {
    (h >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// A hash as a number in `[-1, 1)`.
fn signed(h: u32) -> f32 {
    unit(h) * 2.0 - 1.0
}

/// The random gradients of gradient noise on a lattice of `px` × `py` cells that wraps at
/// the tile edge, so the noise ([`Fbm::row`] evaluates it) has period one in both texture
/// coordinates. Periods are powers of two so that wrapping a lattice index is a mask, not a
/// division.
struct Lattice {
    px: u32,
    py: u32,
    offset: [f32; 2],
    grads: Vec<[f32; 2]>,
}

impl Lattice {
    fn new(seed: u32, px: u32, py: u32) -> Lattice {
        debug_assert!(px.is_power_of_two() && py.is_power_of_two());
        let grads = (0..py).flat_map(|j| (0..px).map(move |i| gradient(hash3(seed, i, j)))).collect();
        // Gradient noise is zero on lattice points; shifting each lattice by a random
        // fraction of the tile keeps octaves from sharing those zeros (and stays periodic).
        let offset = [unit(hash2(seed, 0xa11)), unit(hash2(seed, 0xb22))];
        Lattice { px, py, offset, grads }
    }
}

/// A unit gradient from a hash (normalised with `sqrt`, which is exactly rounded).
fn gradient(h: u32) -> [f32; 2] {
    let x = signed(h << 16 | 0x8000);
    let y = signed(h & 0xffff_0000 | 0x8000);
    let len = (x * x + y * y).sqrt();
    if len < 1e-3 {
        [1.0, 0.0]
    } else {
        [x / len, y / len]
    }
}

/// Perlin's quintic fade, smooth to the second derivative so octaves show no creases.
#[inline]
fn fade(t: f32) -> f32 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// Fractional Brownian motion: octaves of [`Lattice`] noise, each of twice the frequency of
/// the one before. Octaves finer than two pixels per cell are left out to avoid aliasing, but
/// the weights stay normalised over all requested octaves, so a small texture is a blurrier
/// version of a large one rather than a different one.
///
/// Built for one image size: each octave keeps, per image column, its lattice cell and the
/// position in it, so that [`Fbm::row`] costs a few multiplications per pixel and octave.
struct Fbm {
    layers: Vec<Layer>,
    /// Turbulence sums the absolute values of the octaves (creased, in `[0, 1]`).
    turbulent: bool,
}

struct Layer {
    lattice: Lattice,
    amp: f32,
    /// Per image column: position in its lattice cell and its fade weight.
    tx: Vec<f32>,
    sx: Vec<f32>,
    /// Runs of image columns in one lattice cell: (cell, first column, end column), so the
    /// inner loop reads the cell's coefficients once and runs over plain arrays.
    runs: Vec<(usize, usize, usize)>,
}

impl Fbm {
    /// Signed fBm, roughly in `[-1, 1]` (mostly within ±0.5).
    fn new(seed: u32, period: [u32; 2], octaves: u32, gain: f32, size: u32) -> Fbm {
        let mut layers = Vec::new();
        let (mut amp, mut total) = (1.0, 0.0);
        for k in 0..octaves {
            let (px, py) = (period[0] << k, period[1] << k);
            if 2 * px.max(py) <= size {
                let lattice = Lattice::new(hash2(seed, k), px, py);
                let (mut tx, mut sx, mut runs) = (Vec::new(), Vec::new(), Vec::<(usize, usize, usize)>::new());
                for x in 0..size as usize {
                    let u = (x as f32 + 0.5) / size as f32;
                    let t = (u + lattice.offset[0]) * px as f32;
                    let i = floor_i(t);
                    let f = t - i as f32;
                    tx.push(f);
                    sx.push(fade(f));
                    let cell = (i as u32 & (px - 1)) as usize;
                    match runs.last_mut() {
                        Some(run) if run.0 == cell => run.2 = x + 1,
                        _ => runs.push((cell, x, x + 1)),
                    }
                }
                layers.push(Layer { lattice, amp, tx, sx, runs });
            }
            total += amp;
            amp *= gain;
        }
        for layer in &mut layers {
            layer.amp /= total;
        }
        Fbm { layers, turbulent: false }
    }

    /// Turbulence, in `[0, 1]`: like [`Fbm::new`] but summing absolute octaves.
    fn turbulence(seed: u32, period: [u32; 2], octaves: u32, gain: f32, size: u32) -> Fbm {
        Fbm { turbulent: true, ..Fbm::new(seed, period, octaves, gain, size) }
    }

    /// The values at the pixel centres of the row at `v`, into `out`; `coef` is scratch.
    fn row(&self, v: f32, coef: &mut Vec<[f32; 2]>, out: &mut [f32]) {
        out.fill(0.0);
        for layer in &self.layers {
            let l = &layer.lattice;
            let y = (v + l.offset[1]) * l.py as f32;
            let j = floor_i(y);
            let ty = y - j as f32;
            let sy = fade(ty);
            let j0 = (j as u32 & (l.py - 1)) as usize * l.px as usize;
            let j1 = ((j as u32 + 1) & (l.py - 1)) as usize * l.px as usize;
            // Blending a lattice column's two gradients by `sy` leaves a contribution linear
            // in the distance `t` from that column: `c[0]·t + c[1]`.
            coef.clear();
            coef.extend(l.grads[j0..j0 + l.px as usize].iter().zip(&l.grads[j1..j1 + l.px as usize]).map(
                |(g0, g1)| {
                    let a = g0[0] + (g1[0] - g0[0]) * sy;
                    let b = g0[1] * ty + (g1[1] * (ty - 1.0) - g0[1] * ty) * sy;
                    [a, b]
                },
            ));
            coef.push(coef[0]);
            let k = layer.amp * std::f32::consts::SQRT_2;
            if self.turbulent {
                layer.add_row::<true>(coef, k, out);
            } else {
                layer.add_row::<false>(coef, k, out);
            }
        }
    }
}

impl Layer {
    /// Adds this octave's values along a row, given the row's per-cell coefficients (the
    /// same arithmetic per pixel in any case; the runs only let it vectorise).
    #[inline]
    fn add_row<const ABS: bool>(&self, coef: &[[f32; 2]], k: f32, out: &mut [f32]) {
        for &(i, start, end) in &self.runs {
            let (c0, c1) = (coef[i], coef[i + 1]);
            for ((o, &tx), &sx) in out[start..end].iter_mut().zip(&self.tx[start..end]).zip(&self.sx[start..end]) {
                let left = c0[0] * tx + c0[1];
                let right = c1[0] * (tx - 1.0) + c1[1];
                let n = (left + (right - left) * sx) * k;
                *o += if ABS { n.abs() } else { n };
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Shading helpers

type Rgb = [f32; 3];

/// An sRGB colour from `0xRRGGBB`.
fn hex(c: u32) -> Rgb {
    let f = |s: u32| ((c >> s) & 0xff) as f32 / 255.0;
    [f(16), f(8), f(0)]
}

fn mix(a: Rgb, b: Rgb, t: f32) -> Rgb {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}

fn scale(a: Rgb, k: f32) -> Rgb {
    [a[0] * k, a[1] * k, a[2] * k]
}

fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// `floor` as an integer, without the maths-library call `f32::floor` becomes on x86-64
/// CPUs older than SSE4.1 (exact for |x| < 2³¹, which every coordinate here is).
#[inline]
fn floor_i(x: f32) -> i32 {
    let i = x as i32;
    i - ((x < i as f32) as i32)
}

#[inline]
fn fract(x: f32) -> f32 {
    x - floor_i(x) as f32
}

/// A cosine-like wave of period one in `[-1, 1]` (1 at integers), built from a smoothed
/// triangle so it needs no `cos` from the platform maths library.
fn wave(x: f32) -> f32 {
    let t = (2.0 * fract(x) - 1.0).abs();
    2.0 * t * t * (3.0 - 2.0 * t) - 1.0
}

/// Specks: at most one ellipse per cell of a grid that wraps at the tile edge, sized and
/// placed at random. A speck may reach into the cells beside its own across (never up or
/// down), so no column of cell edges stays bare, as it would if specks kept to their cells.
///
/// Pixels are asked for row by row, so the specks of the current row of cells are kept.
#[derive(Clone)]
struct Dots {
    seed: u32,
    /// Cells across and down the tile.
    cells: [u32; 2],
    /// Fraction of cells with a speck.
    density: f32,
    /// Largest half-axes, across and down, in tile units; a speck gets 40–100 % of them.
    /// Across, at most a cell; down, at most half a cell.
    radius: [f32; 2],
    /// Pixel size, in tile units.
    px: f32,
    /// The row of cells whose specks are in `row`, if any.
    row_index: Option<i32>,
    row: Vec<Option<Speck>>,
}

#[derive(Clone, Copy)]
struct Speck {
    /// Centre, from the corner of its cell.
    offset: [f32; 2],
    radius: [f32; 2],
    strength: f32,
}

impl Dots {
    fn new(seed: u32, cells: [u32; 2], density: f32, radius: [f32; 2], size: u32) -> Dots {
        debug_assert!(radius[0] <= 1.0 / cells[0] as f32 && radius[1] <= 0.5 / cells[1] as f32);
        let px = 1.0 / size as f32;
        Dots { seed, cells, density, radius, px, row_index: None, row: Vec::new() }
    }

    fn fill_row(&mut self, j: i32) {
        let [cu, cv] = self.cells;
        let (cw, ch) = (1.0 / cu as f32, 1.0 / cv as f32);
        let wj = j.rem_euclid(cv as i32) as u32;
        let me = &*self;
        let row = (0..cu)
            .map(|i| {
                let h = hash3(me.seed, i, wj);
                (unit(h) < me.density).then(|| {
                    let s = 0.4 + 0.6 * unit(hash(h));
                    let (rx, ry) = (me.radius[0] * s, me.radius[1] * s);
                    let ox = (0.5 + 0.5 * signed(hash2(h, 1))) * cw;
                    let oy = 0.5 * ch + (0.5 * ch - ry - me.px).max(0.0) * signed(hash2(h, 2));
                    let strength = 0.35 + 0.65 * unit(hash2(h, 3));
                    Speck { offset: [ox, oy], radius: [rx, ry], strength }
                })
            })
            .collect();
        self.row = row;
        self.row_index = Some(j);
    }

    /// Coverage (0 … 1) at `(u, v)`, antialiased over a pixel; each speck's strength is
    /// random, from about a third to full.
    fn at(&mut self, u: f32, v: f32) -> f32 {
        let [cu, cv] = self.cells;
        let (cw, ch) = (1.0 / cu as f32, 1.0 / cv as f32);
        let (i, j) = (floor_i(u * cu as f32), floor_i(v * cv as f32));
        if self.row_index != Some(j) {
            self.fill_row(j);
        }
        let px = self.px;
        let mut cover = 0.0f32;
        for i in [i - 1, i, i + 1] {
            let Some(sp) = self.row[i.rem_euclid(cu as i32) as usize] else {
                continue;
            };
            let [rx, ry] = sp.radius;
            let (cx, cy) = (i as f32 * cw + sp.offset[0], j as f32 * ch + sp.offset[1]);
            // Most pixels are outside most specks' bounding boxes.
            if (u - cx).abs() > rx + px || (v - cy).abs() > ry + px {
                continue;
            }
            let (nx, ny) = ((u - cx) / rx, (v - cy) / ry);
            let q = (nx * nx + ny * ny).sqrt();
            // Distance outside the ellipse, in tile units, to first order: (q − 1) / |∇q|.
            let r = rx.min(ry);
            let d = if q < 0.5 {
                -r
            } else {
                let (gx, gy) = (nx / rx, ny / ry);
                (q - 1.0) * q / (gx * gx + gy * gy).sqrt()
            };
            // A speck thinner than a pixel only tints it, by the share of the pixel it covers.
            let thin = (r / px).min(1.0);
            cover = cover.max(sp.strength * thin * (1.0 - smoothstep(-0.5 * px, 0.5 * px, d)));
        }
        cover
    }
}

/// Rows per band of [`paint`]: small enough that the bands of one texture keep both cores
/// busy, large enough that the per-band set-up (scratch rows, state) is noise.
const BAND_ROWS: usize = 16;

/// Fills a `size`×`size` image by calling `shade(state, u, v, f)` at every pixel centre, with
/// `u` across and `v` down in `[0, 1)` and `f` the values of `fields` there. The pixel centres
/// of the last and first columns are one pixel apart across the wrap, as interior neighbours
/// are.
///
/// Bands of rows are filled in parallel, each with its own copy of `state` (a cache such as
/// [`Dots`]' row of specks): a pixel's value depends only on its coordinates, so the image is
/// the same for any number of threads and any order of the bands.
fn paint<const N: usize, S: Clone + Send + Sync>(
    size: u32,
    fields: [&Fbm; N],
    state: S,
    shade: impl Fn(&mut S, f32, f32, [f32; N]) -> Rgb + Sync,
) -> RgbaImage {
    use rayon::prelude::*;
    let mut img = RgbaImage::new(size, size);
    let inv = 1.0 / size as f32;
    let row_bytes = 4 * size as usize;
    let pixels: &mut [u8] = &mut img;
    pixels.par_chunks_mut(BAND_ROWS * row_bytes).enumerate().for_each(|(band, lines)| {
        let mut state = state.clone();
        let mut rows = [(); N].map(|_| vec![0.0f32; size as usize]);
        let mut coef = Vec::new();
        for (k, line) in lines.chunks_exact_mut(row_bytes).enumerate() {
            let y = band * BAND_ROWS + k;
            let v = (y as f32 + 0.5) * inv;
            for (field, row) in fields.iter().zip(&mut rows) {
                field.row(v, &mut coef, row);
            }
            for (x, px) in line.chunks_exact_mut(4).enumerate() {
                let u = (x as f32 + 0.5) * inv;
                let c = shade(&mut state, u, v, std::array::from_fn(|i| rows[i][x]));
                for (o, c) in px.iter_mut().zip(c) {
                    *o = (c.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
                }
                px[3] = 255;
            }
        }
    });
    img
}

// ---------------------------------------------------------------------------------------------
// Stone

/// How one stone variant looks.
struct StoneLook {
    base: Rgb,
    mottle: Rgb,
    light: Rgb,
    speck: Rgb,
    joint: Rgb,
    /// Opacity and density of the specks (shell fragments, crystals).
    specks: f32,
    speck_density: f32,
    /// Strength of horizontal bedding lines (sandstone).
    bedding: f32,
    /// Block-to-block tone variation.
    block_tone: f32,
}

fn stone(variant: u32, seed: u32, size: u32) -> RgbaImage {
    let look = match variant {
        1 => StoneLook {
            base: hex(0xd9c7a3),
            mottle: hex(0xc4ab82),
            light: hex(0xe8dcc1),
            speck: hex(0xa08b6c),
            joint: hex(0xbcac8f),
            specks: 0.5,
            speck_density: 0.18,
            bedding: 0.0,
            block_tone: 0.05,
        },
        2 => StoneLook {
            base: hex(0xb9b6ae),
            mottle: hex(0x9f9b92),
            light: hex(0xcfcdc6),
            speck: hex(0x77746d),
            joint: hex(0xa9a69f),
            specks: 0.5,
            speck_density: 0.18,
            bedding: 0.0,
            block_tone: 0.05,
        },
        3 => StoneLook {
            base: hex(0xb9805f),
            mottle: hex(0x9e6446),
            light: hex(0xcf9c7c),
            speck: hex(0x7a4c36),
            joint: hex(0xab8c78),
            specks: 0.35,
            speck_density: 0.2,
            bedding: 0.035,
            block_tone: 0.07,
        },
        _ => StoneLook {
            base: hex(0x4b4b4d),
            mottle: hex(0x38383b),
            light: hex(0x5b5b5c),
            speck: hex(0x77777a),
            joint: hex(0x66645f),
            specks: 0.55,
            speck_density: 0.3,
            bedding: 0.0,
            block_tone: 0.04,
        },
    };
    // Three courses of about 33 cm, two blocks of 50 cm per course, fine 5 mm joints.
    const COURSES: u32 = 3;
    const BLOCKS: u32 = 2;
    const JOINT_HALF: f32 = 0.0025;
    let px = 1.0 / size as f32;
    let mottle = Fbm::new(seed ^ 1, [2, 2], 6, 0.55, size);
    let patches = Fbm::new(seed ^ 2, [4, 4], 4, 0.5, size);
    let grain = Fbm::new(seed ^ 3, [32, 32], 3, 0.6, size);
    let sand = Fbm::new(seed ^ 4, [128, 128], 2, 0.5, size);
    let edge = Fbm::new(seed ^ 5, [16, 16], 3, 0.5, size);
    let specks = Dots::new(seed ^ 8, [128, 128], look.speck_density, [0.0022; 2], size);
    let offsets: Vec<f32> = (0..COURSES).map(|c| unit(hash2(seed ^ 6, c))).collect();
    let fields = [&mottle, &patches, &grain, &sand, &edge];
    paint(size, fields, specks, |specks, u, v, [m, patch, g, s, e]| {
        // Course joints sit half a course off the tile edge, at v = (k + ½) / COURSES; each
        // course shifts its head joints by its own random offset.
        let cv = v * COURSES as f32 + 0.5;
        let cf = floor_i(cv);
        let course = cf.rem_euclid(COURSES as i32) as u32;
        let bu = u * BLOCKS as f32 + offsets[course as usize];
        let bf = floor_i(bu);
        let block = bf.rem_euclid(BLOCKS as i32) as u32;
        let (fu, fv) = (bu - bf as f32, cv - cf as f32);
        let to_joint = (fu.min(1.0 - fu) / BLOCKS as f32).min(fv.min(1.0 - fv) / COURSES as f32);
        let to_joint = to_joint + 0.0015 * e;

        let mut c = mix(look.base, look.mottle, smoothstep(-0.25, 0.45, m));
        c = mix(c, look.light, 0.6 * smoothstep(0.1, 0.45, patch));
        let tone = signed(hash3(seed ^ 7, course, block));
        c = scale(c, 1.0 + look.block_tone * tone);
        c = scale(c, 1.0 + 0.06 * g + 0.05 * s);
        if look.bedding > 0.0 {
            c = scale(c, 1.0 + look.bedding * wave(v * 19.0 + 3.0 * m + 2.0 * patch));
        }
        c = mix(c, look.speck, look.specks * specks.at(u, v));
        // Worn arrises darken towards the joint, then the joint itself.
        c = scale(c, 1.0 - 0.08 * (1.0 - smoothstep(0.0, 0.012, to_joint)));
        let j = 1.0 - smoothstep(JOINT_HALF, JOINT_HALF + px, to_joint);
        mix(c, look.joint, 0.85 * j)
    })
}

// ---------------------------------------------------------------------------------------------
// Marble

/// How one marble variant looks.
struct MarbleLook {
    base: Rgb,
    cloud: Rgb,
    vein: Rgb,
    fine: Rgb,
    /// Main veins run along `k·u + m·v = const`; integers keep them periodic, and the
    /// length of the vector is about the number of veins per tile.
    dir: [i32; 2],
    /// Smooth warp and turbulent (creased) warp of the main veins, in vein spacings.
    warp: f32,
    turb: f32,
    /// Half-width of a main vein's core and of its haze, in vein spacings.
    width: f32,
    haze: f32,
    /// Opacity of the core and the haze.
    core_amount: f32,
    haze_amount: f32,
    /// Direction of the fine veins, as `dir`.
    fine_dir: [i32; 2],
    /// Opacity of the fine veins.
    fine_amount: f32,
}

fn marble(variant: u32, seed: u32, size: u32) -> RgbaImage {
    let look = match variant {
        // Proconnesian: white with soft grey-blue bands.
        1 => MarbleLook {
            base: hex(0xefeeea),
            cloud: hex(0xdcdedf),
            vein: hex(0x8c949e),
            fine: hex(0x9aa1a9),
            dir: [1, 5],
            warp: 0.8,
            turb: 0.8,
            width: 0.04,
            haze: 0.22,
            core_amount: 0.55,
            haze_amount: 0.4,
            fine_dir: [5, -2],
            fine_amount: 0.3,
        },
        2 => MarbleLook {
            base: hex(0xf0e6d0),
            cloud: hex(0xe2d2b3),
            vein: hex(0xa4865f),
            fine: hex(0xbfa37e),
            dir: [2, 1],
            warp: 0.9,
            turb: 0.35,
            width: 0.022,
            haze: 0.12,
            core_amount: 0.8,
            haze_amount: 0.3,
            fine_dir: [-1, 4],
            fine_amount: 0.45,
        },
        3 => MarbleLook {
            base: hex(0xa3a4a2),
            cloud: hex(0x8a8c8b),
            vein: hex(0xf0f0ec),
            fine: hex(0x55575a),
            dir: [1, -2],
            warp: 1.0,
            turb: 0.45,
            width: 0.02,
            haze: 0.1,
            core_amount: 0.9,
            haze_amount: 0.2,
            fine_dir: [3, 2],
            fine_amount: 0.5,
        },
        _ => MarbleLook {
            base: hex(0x4d6a59),
            cloud: hex(0x2f4539),
            vein: hex(0xd3dfd1),
            fine: hex(0xa3c1aa),
            dir: [3, 1],
            warp: 1.3,
            turb: 0.5,
            width: 0.018,
            haze: 0.08,
            core_amount: 0.85,
            haze_amount: 0.25,
            fine_dir: [-2, 5],
            fine_amount: 0.6,
        },
    };
    let px = 1.0 / size as f32;
    let cloud = Fbm::new(seed ^ 1, [2, 2], 6, 0.55, size);
    let warp = Fbm::new(seed ^ 2, [1, 1], 5, 0.5, size);
    let turb = Fbm::turbulence(seed ^ 3, [2, 2], 5, 0.5, size);
    let width = Fbm::new(seed ^ 4, [2, 2], 3, 0.5, size);
    let fine_warp = Fbm::new(seed ^ 5, [2, 2], 5, 0.5, size);
    let presence = Fbm::new(seed ^ 6, [2, 2], 3, 0.5, size);
    let grain = Fbm::new(seed ^ 7, [64, 64], 2, 0.5, size);
    let [k, m] = look.dir.map(|x| x as f32);
    let [fk, fm] = look.fine_dir.map(|x| x as f32);
    let spacing_px = px * (k * k + m * m).sqrt();
    let fine_spacing_px = px * (fk * fk + fm * fm).sqrt();
    let fields = [&cloud, &warp, &turb, &width, &fine_warp, &presence, &grain];
    paint(size, fields, (), |_, u, v, [cl, w, t, wd, fw, pr, g]| {
        let mut c = mix(look.base, look.cloud, smoothstep(-0.3, 0.5, cl));

        // Main veins: distance to the nearest warped level line of k·u + m·v, in spacings.
        let phase = k * u + m * v + 2.0 * look.warp * w + look.turb * t;
        let d = (fract(phase) - 0.5).abs();
        let thick = 0.25 + 1.5 * smoothstep(-0.35, 0.35, wd);
        // About a pixel and a half of antialiasing (the warp steepens the phase).
        let aa = 3.0 * spacing_px;
        let core = 1.0 - smoothstep(0.0, look.width * thick + aa, d);
        let haze = 1.0 - smoothstep(0.0, look.haze * thick + aa, d);
        c = mix(c, look.vein, look.haze_amount * haze * haze);
        c = mix(c, look.vein, look.core_amount * core);

        // Fine veins: another, more contorted family, thin and fading in and out.
        let fphase = fk * u + fm * v + 3.0 * fw + 0.6 * t;
        let fd = (fract(fphase) - 0.5).abs();
        let fine = 1.0 - smoothstep(0.0, 0.008 + 3.0 * fine_spacing_px, fd);
        c = mix(c, look.fine, look.fine_amount * fine * smoothstep(-0.05, 0.3, pr));

        scale(c, 1.0 + 0.02 * g)
    })
}

// ---------------------------------------------------------------------------------------------
// Wood

fn wood(variant: u32, seed: u32, size: u32) -> RgbaImage {
    // (earlywood, latewood, rings per tile, pore strength)
    let (early, late, rings, pores) = match variant {
        1 => (hex(0xc9a06f), hex(0x946a40), 26, 0.5),
        _ => (hex(0x6e4d36), hex(0x3d281c), 32, 0.2),
    };
    // Grain runs along u: every field varies slowly along u and fast across v.
    let bend = Fbm::new(seed ^ 1, [1, 2], 3, 0.5, size);
    let wobble = Fbm::new(seed ^ 2, [2, 16], 2, 0.5, size);
    let fibre = Fbm::new(seed ^ 3, [2, 64], 3, 0.6, size);
    // Pores: short dark dashes along the grain, placed at random (a thresholded noise
    // field would line them up on its lattice).
    let pore = Dots::new(seed ^ 4, [32, 160], 0.6, [0.012, 0.0016], size);
    let tone = Fbm::new(seed ^ 5, [1, 4], 4, 0.6, size);
    let fields = [&bend, &wobble, &fibre, &tone];
    paint(size, fields, pore, |pore, u, v, [b, w, f, t]| {
        let r = v * rings as f32 + 2.5 * b + 0.4 * w;
        let ring = floor_i(r);
        let f_ring = r - ring as f32;
        // A band of dark latewood in each ring, sharper at its outer edge; rings differ in
        // tone. The ring count per tile is whole, so ring numbers wrap with the tile.
        let lw = smoothstep(0.55, 0.78, f_ring) * (1.0 - smoothstep(0.9, 0.99, f_ring));
        let ring_tone = signed(hash2(seed ^ 6, ring.rem_euclid(rings) as u32));
        let mut c = mix(early, late, (0.6 + 0.2 * ring_tone) * lw);
        c = scale(c, 1.0 + 0.09 * f + 0.12 * t + 0.04 * ring_tone);
        scale(c, 1.0 - pores * 0.5 * pore.at(u, v))
    })
}

// ---------------------------------------------------------------------------------------------
// Lead

fn lead(variant: u32, seed: u32, size: u32) -> RgbaImage {
    // (sheet, oxidation white, oxidation amount)
    let (sheet, oxide, oxidation) = match variant {
        1 => (hex(0x87919b), hex(0xc9cdcf), 0.45),
        2 => (hex(0x676d74), hex(0xa6a9ab), 0.4),
        3 => (hex(0x9fa5a9), hex(0xdcdedd), 0.7),
        _ => (hex(0x55606c), hex(0x98a2aa), 0.35),
    };
    seamed_sheet(seed, size, sheet, oxide, oxidation)
}

// ---------------------------------------------------------------------------------------------
// Copper

fn copper(variant: u32, seed: u32, size: u32) -> RgbaImage {
    // Copper sheathing is laid like lead; its bloom is green verdigris instead of white.
    let (sheet, verdigris, amount) = match variant {
        1 => (hex(0x9a5b36), hex(0x5f9e86), 0.35),
        _ => (hex(0x5e9a82), hex(0x9ccdb6), 0.55),
    };
    seamed_sheet(seed, size, sheet, verdigris, amount)
}

/// A roof sheet with standing seams every quarter tile along `u` (so they run down the
/// slope when `v` does) and staggered laps, mottled with a bloom of `oxide`.
fn seamed_sheet(seed: u32, size: u32, sheet: Rgb, oxide: Rgb, oxidation: f32) -> RgbaImage {
    // Standing seams every quarter tile, at u = (k + ½) / 4; two laps per bay, staggered.
    const BAYS: u32 = 4;
    const LAPS: u32 = 2;
    const ROLL_HALF: f32 = 0.007;
    let px = 1.0 / size as f32;
    let ox = Fbm::new(seed ^ 1, [2, 2], 6, 0.55, size);
    let streak = Fbm::new(seed ^ 2, [16, 2], 4, 0.6, size);
    let fine = Fbm::new(seed ^ 3, [32, 32], 3, 0.5, size);
    let offsets: Vec<f32> = (0..BAYS).map(|b| unit(hash2(seed ^ 4, b))).collect();
    paint(size, [&ox, &streak, &fine], (), |_, u, v, [o, st, fi]| {
        let x = u * BAYS as f32 - 0.5;
        let xf = floor_i(x);
        let bay = xf.rem_euclid(BAYS as i32) as u32;
        let fx = x - xf as f32;
        // Signed distance to the nearest seam, in tile units.
        let d = (if fx < 0.5 { fx } else { fx - 1.0 }) / BAYS as f32;

        let lv = v * LAPS as f32 + offsets[bay as usize];
        let lf = floor_i(lv);
        let sheet_no = lf.rem_euclid(LAPS as i32) as u32;
        let fl = lv - lf as f32;
        let to_lap = fl.min(1.0 - fl) / LAPS as f32;

        let tone = signed(hash3(seed ^ 5, bay, sheet_no));
        let mut c = scale(sheet, 1.0 + 0.04 * tone);
        // White carbonate bloom and darker weathered patches, streaked down the slope.
        c = mix(c, oxide, oxidation * smoothstep(0.0, 0.45, o + 0.3 * st));
        c = scale(c, 1.0 - 0.12 * smoothstep(0.1, 0.5, -o));
        c = scale(c, 1.0 + 0.06 * st + 0.03 * fi);

        // The lap: a dark line where the upper sheet ends, its edge catching the light.
        let line = 1.0 - smoothstep(0.0012, 0.0012 + px, to_lap);
        let lip = if fl < 0.5 { 1.0 - smoothstep(0.0, 0.01, fl / LAPS as f32) } else { 0.0 };
        c = scale(c, (1.0 + 0.07 * lip) * (1.0 - 0.3 * line));

        // The seam roll: lit on one flank, with a soft shadow cast on the other side.
        let roll = 1.0 - smoothstep(ROLL_HALF, ROLL_HALF + px, d.abs());
        let across = (d / ROLL_HALF).clamp(-1.0, 1.0);
        let shadow = if d > 0.0 { 1.0 - smoothstep(ROLL_HALF, ROLL_HALF + 0.02, d) } else { 0.0 };
        let k_flat = 1.0 - 0.18 * shadow;
        let k_roll = 1.12 - 0.25 * across;
        scale(c, k_flat + (k_roll - k_flat) * roll)
    })
}

// ---------------------------------------------------------------------------------------------
// Bronze

fn bronze(variant: u32, seed: u32, size: u32) -> RgbaImage {
    // (light metal, dark metal, patina threshold: lower means more patina)
    let (light, dark, threshold) = match variant {
        1 => (hex(0xb8904a), hex(0x9a7339), 0.15),
        _ => (hex(0x94693a), hex(0x6e4b27), 0.0),
    };
    let (patina_dark, patina_light) = (hex(0x4f8069), hex(0x86b39a));
    let metal = Fbm::new(seed ^ 1, [2, 2], 4, 0.5, size);
    let blotch = Fbm::new(seed ^ 2, [4, 4], 6, 0.55, size);
    let fine = Fbm::new(seed ^ 3, [32, 32], 3, 0.55, size);
    let shade = Fbm::new(seed ^ 4, [16, 16], 2, 0.5, size);
    paint(size, [&metal, &blotch, &fine, &shade], (), |_, _, _, [m, b, f, sh]| {
        let mut c = mix(dark, light, smoothstep(-0.6, 0.6, m));
        c = scale(c, 1.0 + 0.05 * sh);
        let p = b + 0.2 * m + 0.15 * f;
        // A darker rim of tarnish, then the green patina, thin enough at its edge to let
        // the metal show through.
        let rim = smoothstep(threshold - 0.15, threshold, p);
        let patina = smoothstep(threshold, threshold + 0.18, p);
        c = scale(c, 1.0 - 0.1 * rim * (1.0 - patina));
        let green = mix(patina_dark, patina_light, smoothstep(-0.2, 0.5, 0.8 * f + p));
        mix(c, green, 0.9 * patina)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sum of |channel difference| over red, green and blue.
    fn pixel_diff(a: &image::Rgba<u8>, b: &image::Rgba<u8>) -> u64 {
        (0..3).map(|c| a.0[c].abs_diff(b.0[c]) as u64).sum()
    }

    /// Mean |channel difference| between column (or row) `a` and column (or row) `b`.
    fn mean_abs_diff(img: &RgbaImage, a: u32, b: u32, rows: bool) -> f64 {
        let n = img.width();
        let sum: u64 = (0..n)
            .map(|i| match rows {
                true => pixel_diff(img.get_pixel(i, a), img.get_pixel(i, b)),
                false => pixel_diff(img.get_pixel(a, i), img.get_pixel(b, i)),
            })
            .sum();
        sum as f64 / (3 * n) as f64
    }

    /// How much the wrap (last column or row against the first) stands out from the pairs of
    /// neighbours around it: (wrap difference, mean of the four pairs on either side). A seam
    /// is a spike at the wrap; comparing with the pairs beside it rather than with the whole
    /// image keeps a vein or ring that happens to cross the edge from counting as one.
    fn wrap_and_neighbours(img: &RgbaImage, rows: bool) -> (f64, f64) {
        let n = img.width();
        let wrap = mean_abs_diff(img, n - 1, 0, rows);
        let near: f64 =
            (1..=4).map(|k| mean_abs_diff(img, n - 1 - k, n - k, rows) + mean_abs_diff(img, k - 1, k, rows)).sum();
        (wrap, near / 8.0)
    }

    fn has_seam(img: &RgbaImage) -> Option<String> {
        [false, true].into_iter().find_map(|rows| {
            let (wrap, near) = wrap_and_neighbours(img, rows);
            let what = if rows { "rows" } else { "columns" };
            (wrap > 1.5 * near + 0.5).then(|| format!("{what}: wrap {wrap:.2} vs beside it {near:.2}"))
        })
    }

    fn every_texture() -> impl Iterator<Item = (TextureKind, u32)> {
        TextureKind::ALL.into_iter().flat_map(|k| (1..=variant_count(k)).map(move |v| (k, v)))
    }

    #[test]
    fn same_arguments_give_same_pixels() {
        for (kind, variant) in every_texture() {
            assert_eq!(base_color(kind, variant, 64), base_color(kind, variant, 64));
        }
    }

    #[test]
    fn the_pixels_do_not_depend_on_the_thread_count() {
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let three = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        for (kind, variant) in every_texture() {
            // 128 rows: eight bands, shared out between the threads.
            let a = one.install(|| base_color(kind, variant, 128));
            let b = three.install(|| base_color(kind, variant, 128));
            assert!(a == b, "{kind:?} {variant}");
        }
    }

    #[test]
    fn variants_and_kinds_differ() {
        let all: Vec<_> = every_texture().map(|(k, v)| ((k, v), base_color(k, v, 64))).collect();
        for (i, (a, ia)) in all.iter().enumerate() {
            for (b, ib) in &all[i + 1..] {
                // Mean |channel difference| over the whole image, out of 255.
                let diff = ia.pixels().zip(ib.pixels()).map(|(p, q)| pixel_diff(p, q)).sum::<u64>() as f64
                    / (3 * ia.pixels().len()) as f64;
                assert!(diff > 8.0, "{a:?} and {b:?} look alike (mean difference {diff:.1})");
            }
        }
    }

    #[test]
    fn variants_wrap() {
        for kind in TextureKind::ALL {
            let n = variant_count(kind);
            assert_eq!(base_color(kind, 0, 16), base_color(kind, 1, 16));
            assert_eq!(base_color(kind, n + 1, 16), base_color(kind, 1, 16));
            assert_eq!(pbr(kind, n + 2), pbr(kind, 2));
        }
    }

    #[test]
    fn images_have_the_requested_size_and_are_opaque() {
        for size in [16, 32, 128] {
            let img = base_color(TextureKind::Marble, 2, size);
            assert_eq!(img.dimensions(), (size, size));
            assert!(img.pixels().all(|p| p.0[3] == 255));
        }
    }

    #[test]
    fn textures_tile_without_a_seam() {
        for (kind, variant) in every_texture() {
            for size in [64, 256] {
                if let Some(seam) = has_seam(&base_color(kind, variant, size)) {
                    panic!("{}{variant} at {size} has a seam, {seam}", kind.name());
                }
            }
        }
    }

    #[test]
    fn the_seam_check_finds_seams() {
        // A quarter of a tile does not tile; the check must notice.
        for kind in TextureKind::ALL {
            let whole = base_color(kind, 1, 256);
            let quarter = image::imageops::crop_imm(&whole, 0, 0, 128, 128).to_image();
            assert!(has_seam(&quarter).is_some(), "{kind:?}");
        }
    }

    #[test]
    fn png_round_trips_and_is_stable() {
        for (kind, variant) in every_texture() {
            let img = base_color(kind, variant, 32);
            let png = encode_png(&img);
            assert_eq!(png, encode_png(&img));
            let back = image::load_from_memory(&png).expect("decodes").to_rgba8();
            assert_eq!(back, img);
        }
    }

    #[test]
    fn metals_are_metallic_and_roughness_is_in_range() {
        for (kind, variant) in every_texture() {
            let p = pbr(kind, variant);
            let metal = matches!(kind, TextureKind::Lead | TextureKind::Bronze | TextureKind::Copper);
            if metal {
                assert!(p.metallic > 0.0 && p.metallic <= 1.0, "{kind:?} {variant}");
            } else {
                assert_eq!(p.metallic, 0.0, "{kind:?}");
            }
            // Weathered lead is a dielectric patina: grey in any light, never a black mirror.
            if kind == TextureKind::Lead {
                assert!(p.metallic <= 0.2 && p.roughness >= 0.6, "lead {variant}: {p:?}");
            }
            assert!(p.roughness > 0.0 && p.roughness <= 1.0, "{kind:?} {variant}");
        }
    }

    #[test]
    #[should_panic(expected = "power of two")]
    fn rejects_sizes_that_are_not_powers_of_two() {
        base_color(TextureKind::Stone, 1, 100);
    }
}
