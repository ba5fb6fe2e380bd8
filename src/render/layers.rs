//! The data modes of `fnt render` (`--mode mask|depth|parts`): what each pixel of the
//! frame covers, rather than how it looks. They use the same camera, the same visibility
//! buffer and the same supersampling grid as the shaded picture, but no shading, shadow map
//! or ambient occlusion, so they cost a rasterization and little more (a fit to a photograph
//! renders thousands of silhouettes).
//!
//! A pixel is the model's when at least half of its samples see a triangle (so the mask is
//! exactly 0 or 255, and a pixel's depth and part are there exactly where its mask is);
//! its depth is that of its nearest sample, and its part the one most of its samples see
//! (on a tie, the first in [`Model::parts`]). Transparent surfaces count as the model.

use super::raster::{self, NONE};
use super::{camera_of, no_triangles, Mode, Model, Options, CODE};
use crate::diag::Diagnostic;
use rayon::prelude::*;

/// Most parts an indexed PNG can tell apart (index 0 is the background).
pub const MAX_PARTS: usize = 255;

/// One frame of a data mode: a value per pixel, row by row from the top.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layer {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// What the values are.
    pub mode: Mode,
    /// Per pixel: 0 or 255 (mask), millimetres (depth, 1 to 65 535; 0 for the background),
    /// or 1 + the part's index in [`Model::parts`] (parts; 0 for the background).
    pub values: Vec<u16>,
}

/// Renders one frame of `opts.mode` (mask, depth or parts).
pub fn layer(model: &Model, opts: &Options) -> Result<Layer, Diagnostic> {
    opts.check()?;
    if opts.mode == Mode::Rgb {
        return Err(Diagnostic::global(CODE, "the shaded picture is drawn by `render`, not as a layer"));
    }
    if opts.mode == Mode::Parts && model.parts.len() > MAX_PARTS {
        return Err(Diagnostic::global(
            CODE,
            format!(
                "the model has {} parts, more than the {MAX_PARTS} an indexed PNG can tell apart",
                model.parts.len()
            ),
        )
        .with_help("--mode parts tells parts apart by the name and source of their glTF nodes"));
    }
    let bounds = model.bounds().ok_or_else(no_triangles)?;
    let s = (opts.samples as f32).sqrt() as usize;
    let (w, h) = (opts.width as usize * s, opts.height as usize * s);
    let cam = camera_of(model, bounds, opts, w, h).cam;
    let single = |i: usize| !model.materials[model.tri_material[i] as usize].double_sided;
    let tris = raster::setup(&cam, &model.positions, &model.tris, |_| true, single);
    let (depth, id) = raster::raster_all(&tris, w, h, None, 0.0);
    drop(tris);
    let (width, height) = (opts.width as usize, opts.height as usize);
    let need = (s * s).div_ceil(2);
    let mut values = vec![0u16; width * height];
    values.par_chunks_mut(width).enumerate().for_each(|(py, row)| {
        // (part, samples) of the pixel's covered samples.
        let mut parts: Vec<(u32, u32)> = Vec::with_capacity(16);
        for (px, out) in row.iter_mut().enumerate() {
            let (mut covered, mut nearest) = (0, 0.0f32);
            parts.clear();
            for sy in 0..s {
                let first = (py * s + sy) * w + px * s;
                for i in first..first + s {
                    if id[i] == NONE {
                        continue;
                    }
                    covered += 1;
                    nearest = nearest.max(depth[i]);
                    if opts.mode == Mode::Parts {
                        let p = model.tri_part[id[i] as usize];
                        match parts.iter_mut().find(|e| e.0 == p) {
                            Some(e) => e.1 += 1,
                            None => parts.push((p, 1)),
                        }
                    }
                }
            }
            if covered < need {
                continue;
            }
            *out = match opts.mode {
                Mode::Mask => 255,
                // The key is 1 / the planar depth in metres.
                Mode::Depth => (1000.0 / nearest).round().clamp(1.0, 65535.0) as u16,
                _ => {
                    let best = parts.iter().max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)));
                    best.map_or(0, |&(p, _)| p as u16 + 1)
                }
            };
        }
    });
    Ok(Layer { width: opts.width, height: opts.height, mode: opts.mode, values })
}

/// The PNG of a layer: 8-bit grey (mask), 16-bit grey (depth), or indexed with one
/// palette entry per part of `parts` parts (black for the background, then colours far
/// apart in hue).
pub fn encode_layer(layer: &Layer, parts: usize) -> Result<Vec<u8>, Diagnostic> {
    let e = |x: png::EncodingError| Diagnostic::global(CODE, format!("cannot encode the PNG: {x}"));
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, layer.width, layer.height);
    enc.set_compression(png::Compression::Fast);
    let data: Vec<u8> = match layer.mode {
        Mode::Depth => {
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Sixteen);
            layer.values.iter().flat_map(|v| v.to_be_bytes()).collect()
        }
        Mode::Parts => {
            enc.set_color(png::ColorType::Indexed);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_palette((0..=parts.min(MAX_PARTS)).flat_map(palette).collect::<Vec<u8>>());
            layer.values.iter().map(|&v| v as u8).collect()
        }
        _ => {
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Eight);
            layer.values.iter().map(|&v| v.min(255) as u8).collect()
        }
    };
    let mut w = enc.write_header().map_err(e)?;
    w.write_image_data(&data).map_err(e)?;
    w.finish().map_err(e)?;
    Ok(out)
}

/// Palette entry `k`: black for 0, then hues a golden angle apart, bright and saturated.
fn palette(k: usize) -> [u8; 3] {
    if k == 0 {
        return [0, 0, 0];
    }
    let hue = (k as f32 * 0.618_034).fract() * 6.0;
    let (v, s) = (0.95, if k % 2 == 0 { 0.55 } else { 0.8 });
    let c = v * s;
    let x = c * (1.0 - (hue % 2.0 - 1.0).abs());
    let (r, g, b) = match hue as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r, g, b].map(|t| ((t + m) * 255.0 + 0.5) as u8)
}

/// The legend of a parts layer: every part of the model with its index in the PNG, the
/// name and source of the glTF node it comes from, its palette colour and how many pixels
/// of the frame show it.
pub fn legend_json(model: &Model, layer: &Layer) -> serde_json::Value {
    let mut pixels = vec![0u64; model.parts.len() + 1];
    for &v in &layer.values {
        if let Some(n) = pixels.get_mut(v as usize) {
            *n += 1;
        }
    }
    let parts: Vec<serde_json::Value> = model
        .parts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let [r, g, b] = palette(i + 1);
            serde_json::json!({
                "id": i + 1,
                "name": p.name,
                "source": p.source,
                "colour": format!("#{r:02x}{g:02x}{b:02x}"),
                "pixels": pixels[i + 1],
            })
        })
        .collect();
    serde_json::json!({
        "width": layer.width,
        "height": layer.height,
        "background": { "id": 0, "pixels": pixels[0] },
        "parts": parts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn palette_entries_are_distinct() {
        let all: std::collections::HashSet<[u8; 3]> = (0..=MAX_PARTS).map(palette).collect();
        assert_eq!(all.len(), MAX_PARTS + 1);
    }
}
