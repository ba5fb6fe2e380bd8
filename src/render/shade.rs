//! Materials under the renderer's light: mip-mapped textures, a metallic/roughness BRDF
//! (GGX specular, Lambert diffuse), a sun and a sky/ground hemisphere with an analytic
//! environment for reflections, and the Khronos PBR Neutral tone mapping.
//!
//! Reflections come from the same sky/ground gradient as the diffuse light, so metals show
//! the sky (lead reads grey, bronze warm) instead of going black as they do in viewers
//! without an environment light.

use glam::{Vec2, Vec3, Vec4};
use std::sync::OnceLock;

/// One mip level: RGBA8 texels, row by row.
struct Level {
    w: usize,
    h: usize,
    px: Vec<[u8; 4]>,
}

/// The next mip level of a `w`×`h` level whose texel `i` (row by row) is `at(i)`: each
/// texel the rounded mean of a 2×2 block (clamped at an odd edge).
fn halve(w: usize, h: usize, at: impl Fn(usize) -> [u8; 4]) -> Level {
    let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
    let mut px = Vec::with_capacity(nw * nh);
    for y in 0..nh {
        for x in 0..nw {
            let mut sum = [0u32; 4];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let p = at((2 * y + dy).min(h - 1) * w + (2 * x + dx).min(w - 1));
                for (s, v) in sum.iter_mut().zip(p) {
                    *s += v as u32;
                }
            }
            px.push(sum.map(|s| ((s + 2) / 4) as u8));
        }
    }
    Level { w: nw, h: nh, px }
}

/// A texture with its mip chain (box-filtered, down to 1×1).
pub struct Texture {
    levels: Vec<Level>,
}

fn srgb_lut() -> &'static [f32; 256] {
    static LUT: OnceLock<[f32; 256]> = OnceLock::new();
    LUT.get_or_init(|| std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0)))
}

/// An sRGB-encoded byte as a linear value.
pub fn srgb_lut_value(v: u8) -> f32 {
    srgb_lut()[v as usize]
}

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear 0..1 to an sRGB byte, through a table fine enough that no byte is skipped.
pub fn encode_srgb(c: f32) -> u8 {
    static LUT: OnceLock<Vec<u8>> = OnceLock::new();
    let lut = LUT.get_or_init(|| (0..=4096).map(|i| (linear_to_srgb(i as f32 / 4096.0) * 255.0 + 0.5) as u8).collect());
    lut[(c.clamp(0.0, 1.0) * 4096.0 + 0.5) as usize]
}

/// Linear to sRGB-encoded, both 0..1.
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

impl Texture {
    /// A texture from `w`×`h` RGBA8 pixels (`rgba.len() == 4*w*h`, `w, h > 0`).
    pub fn new(w: u32, h: u32, rgba: Vec<u8>) -> Texture {
        Texture::with_max_side(w, h, rgba, u32::MAX)
    }

    /// The size of the top level [`Texture::with_max_side`] keeps of a `w`×`h` image.
    pub fn kept_size(w: u32, h: u32, max_side: u32) -> (u32, u32) {
        let (mut w, mut h) = (w.max(1), h.max(1));
        while w > max_side.max(1) || h > max_side.max(1) {
            (w, h) = ((w / 2).max(1), (h / 2).max(1));
        }
        (w, h)
    }

    /// A texture from `w`×`h` RGBA8 pixels whose top level has at most `max_side` texels
    /// on a side: the mip levels above that are dropped (each made, as the chain is, by a
    /// 2×2 box filter of the one above, and freed once the next is made). Sampling chooses
    /// its level from [`Texture::size`], so every sample whose footprint spans at least a
    /// texel of the kept top level reads the same texels as with the whole chain.
    pub fn with_max_side(w: u32, h: u32, rgba: Vec<u8>, max_side: u32) -> Texture {
        let max = max_side.max(1) as usize;
        let (w, h) = (w as usize, h as usize);
        let texel = |i: usize| [rgba[4 * i], rgba[4 * i + 1], rgba[4 * i + 2], rgba[4 * i + 3]];
        let mut top =
            if w <= max && h <= max { Level { w, h, px: (0..w * h).map(texel).collect() } } else { halve(w, h, texel) };
        drop(rgba);
        while top.w > max || top.h > max {
            top = halve(top.w, top.h, |i| top.px[i]);
        }
        let mut levels = vec![top];
        while let Some(l) = levels.last().filter(|l| l.w > 1 || l.h > 1) {
            let next = halve(l.w, l.h, |i| l.px[i]);
            levels.push(next);
        }
        Texture { levels }
    }

    /// Texels per unit of UV along one side (the geometric mean of width and height).
    pub fn size(&self) -> f32 {
        ((self.levels[0].w * self.levels[0].h) as f32).sqrt()
    }

    /// Trilinear sample with repeat wrapping; `srgb` decodes colour channels to linear
    /// before filtering.
    pub fn sample(&self, uv: Vec2, lod: f32, srgb: bool) -> Vec4 {
        let lod = lod.clamp(0.0, (self.levels.len() - 1) as f32);
        let l0 = lod as usize;
        let t = lod - l0 as f32;
        let a = self.bilinear(l0, uv, srgb);
        if t > 0.0 && l0 + 1 < self.levels.len() {
            a.lerp(self.bilinear(l0 + 1, uv, srgb), t)
        } else {
            a
        }
    }

    fn bilinear(&self, level: usize, uv: Vec2, srgb: bool) -> Vec4 {
        let l = &self.levels[level];
        let lut = srgb_lut();
        let fetch = |x: i64, y: i64| {
            // Texel coordinates are at most one texel outside the level: the division of
            // `rem_euclid` (most of this function's time) only at its edges.
            let wrap = |x: i64, n: usize| {
                if (0..n as i64).contains(&x) {
                    x as usize
                } else {
                    x.rem_euclid(n as i64) as usize
                }
            };
            let p = l.px[wrap(y, l.h) * l.w + wrap(x, l.w)];
            if srgb {
                Vec4::new(lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize], p[3] as f32 / 255.0)
            } else {
                Vec4::new(p[0] as f32, p[1] as f32, p[2] as f32, p[3] as f32) / 255.0
            }
        };
        // Wrap first so huge UVs keep their precision.
        let u = (uv.x - floor(uv.x)) * l.w as f32 - 0.5;
        let v = (uv.y - floor(uv.y)) * l.h as f32 - 0.5;
        if !(u.is_finite() && v.is_finite()) {
            return fetch(0, 0);
        }
        let (x0, y0) = (floor(u), floor(v));
        let (fx, fy) = (u - x0, v - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = fetch(x0, y0).lerp(fetch(x0 + 1, y0), fx);
        let bottom = fetch(x0, y0 + 1).lerp(fetch(x0 + 1, y0 + 1), fx);
        top.lerp(bottom, fy)
    }
}

/// `x.floor()` without the libm call (the build targets baseline x86-64, which has no
/// rounding instruction); exact for |x| < 2^31, and huge UVs only need to stay finite.
pub(super) fn floor(x: f32) -> f32 {
    if x.abs() >= 2.0e9 {
        return x.floor();
    }
    let t = x as i32 as f32;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// The light of the scene: a sun and a sky/ground hemisphere (linear radiance).
#[derive(Clone, Copy, Debug)]
pub struct Lights {
    /// Towards the sun (unit).
    pub sun_dir: Vec3,
    pub sun: Vec3,
    pub zenith: Vec3,
    pub horizon: Vec3,
    pub ground: Vec3,
}

impl Lights {
    /// The default light for a camera looking along `view_dir`.
    pub fn default_for(view_dir: Vec3) -> Lights {
        // The sun stands 70° to the left of the camera, 45° up: light from the side shows
        // the relief, and the shadows fall where the camera sees them.
        let flat = Vec3::new(view_dir.x, 0.0, view_dir.z).try_normalize().unwrap_or(Vec3::NEG_Z);
        let back = -flat;
        let (s, c) = (70f32.to_radians().sin(), 70f32.to_radians().cos());
        let side = Vec3::new(back.x * c - back.z * s, 0.0, back.x * s + back.z * c);
        let el = 45f32.to_radians();
        let sun_dir = (side * el.cos() + Vec3::Y * el.sin()).normalize();
        Lights {
            sun_dir,
            sun: Vec3::new(1.0, 0.95, 0.88) * 2.6,
            zenith: Vec3::new(0.42, 0.55, 0.78),
            horizon: Vec3::new(0.78, 0.82, 0.86),
            ground: Vec3::new(0.30, 0.28, 0.25),
        }
    }

    /// Radiance of the sky (or ground) seen in direction `d`.
    pub fn env(&self, d: Vec3) -> Vec3 {
        if d.y >= 0.0 {
            self.horizon.lerp(self.zenith, d.y.sqrt())
        } else {
            self.ground.lerp(self.horizon * 0.6, (1.0 + d.y * 4.0).max(0.0))
        }
    }

    /// Irradiance over π (so `albedo * irradiance` is the diffuse radiance) of a surface
    /// facing `n`.
    pub fn irradiance(&self, n: Vec3) -> Vec3 {
        let sky = (self.zenith * 0.6 + self.horizon * 0.4) * 1.05;
        self.ground.lerp(sky, 0.5 + 0.5 * n.y)
    }
}

/// What a surface point needs for shading.
pub struct Surface {
    pub albedo: Vec3,
    pub metallic: f32,
    pub roughness: f32,
    pub emissive: Vec3,
    pub n: Vec3,
    /// Towards the viewer.
    pub v: Vec3,
    /// 0 (in shadow) … 1 (lit by the sun).
    pub sun: f32,
    /// Ambient occlusion, 0 … 1.
    pub ao: f32,
}

/// Outgoing linear radiance.
pub fn shade(s: &Surface, lights: &Lights) -> Vec3 {
    let n = s.n;
    let nv = n.dot(s.v).max(1e-4);
    let rough = s.roughness.clamp(0.04, 1.0);
    let a = rough * rough;
    let f0 = Vec3::splat(0.04).lerp(s.albedo, s.metallic);
    let diffuse_colour = s.albedo * (1.0 - s.metallic);
    let mut out = s.emissive;

    let l = lights.sun_dir;
    let nl = n.dot(l);
    if nl > 0.0 && s.sun > 0.0 {
        let h = (l + s.v).normalize_or_zero();
        let nh = n.dot(h).max(0.0);
        let vh = s.v.dot(h).max(0.0);
        let a2 = a * a;
        let d = a2 / (std::f32::consts::PI * (nh * nh * (a2 - 1.0) + 1.0).powi(2));
        let k = a * 0.5;
        let g = (nl / (nl * (1.0 - k) + k)) * (nv / (nv * (1.0 - k) + k));
        let f = f0 + (Vec3::ONE - f0) * (1.0 - vh).powi(5);
        let spec = f * (d * g / (4.0 * nl * nv).max(1e-4));
        let diff = diffuse_colour * std::f32::consts::FRAC_1_PI * (Vec3::ONE - f);
        out += (diff + spec) * lights.sun * nl * s.sun;
    }

    // Ambient: the hemisphere for diffuse, the environment along the reflection for
    // specular (blurred towards the irradiance as the surface gets rougher), weighted by
    // Karis's analytic fit of the split-sum BRDF.
    out += diffuse_colour * lights.irradiance(n) * s.ao;
    let r = (2.0 * nv * n - s.v).normalize_or_zero();
    let env = lights.env(r).lerp(lights.irradiance(r), rough);
    let c0 = Vec4::new(-1.0, -0.0275, -0.572, 0.022);
    let c1 = Vec4::new(1.0, 0.0425, 1.04, -0.04);
    let q = c0 * rough + c1;
    let a004 = (q.x * q.x).min((-9.28 * nv).exp2()) * q.x + q.y;
    let (ab_x, ab_y) = (-1.04 * a004 + q.z, 1.04 * a004 + q.w);
    out += env * (f0 * ab_x + Vec3::splat(ab_y)) * s.ao;
    out
}

/// Khronos PBR Neutral tone mapping: keeps base colours true up to 0.76 and rolls the
/// highlights off towards white.
pub fn tone_map(c: Vec3) -> Vec3 {
    const START: f32 = 0.8 - 0.04;
    const DESATURATION: f32 = 0.15;
    let x = c.min_element();
    let offset = if x < 0.08 { x - 6.25 * x * x } else { 0.04 };
    let c = c - Vec3::splat(offset);
    let peak = c.max_element();
    if peak < START {
        return c.max(Vec3::ZERO);
    }
    let d = 1.0 - START;
    let new_peak = 1.0 - d * d / (peak + d - START);
    let c = c * (new_peak / peak);
    let g = 1.0 - 1.0 / (DESATURATION * (peak - new_peak) + 1.0);
    c.lerp(Vec3::splat(new_peak), g).max(Vec3::ZERO)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metal_is_not_black_and_keeps_its_hue() {
        let lights = Lights::default_for(Vec3::new(-1.0, -0.5, -1.0).normalize());
        let v = Vec3::new(1.0, 0.5, 1.0).normalize();
        let bronze = Surface {
            albedo: Vec3::new(0.55, 0.35, 0.15),
            metallic: 1.0,
            roughness: 0.5,
            emissive: Vec3::ZERO,
            n: Vec3::new(1.0, 0.0, 0.0),
            v,
            sun: 0.0,
            ao: 1.0,
        };
        let c = tone_map(shade(&bronze, &lights));
        // Facing sideways in shadow it reflects the lower sky and the ground: dim, not black.
        assert!(linear_to_srgb(c.x) > 0.3, "a metal in shadow still reflects its surroundings: {c}");
        assert!(c.x > c.y && c.y > c.z, "bronze stays warm: {c}");
    }

    #[test]
    fn tone_mapping_is_monotonic_and_bounded() {
        let mut last = -1.0;
        for i in 0..200 {
            let c = tone_map(Vec3::splat(i as f32 * 0.05)).x;
            assert!(c >= last && c <= 1.0);
            last = c;
        }
    }

    #[test]
    fn mips_reach_one_texel_and_average() {
        let t = Texture::new(4, 2, [[255u8, 0, 0, 255], [0, 0, 255, 255]].repeat(4).concat());
        assert_eq!(t.levels.last().map(|l| (l.w, l.h)), Some((1, 1)));
        let p = t.levels.last().unwrap().px[0];
        assert!((p[0] as i32 - 128).abs() <= 1 && (p[2] as i32 - 128).abs() <= 1);
    }
}
