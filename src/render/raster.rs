//! Triangle setup and rasterization into a visibility buffer (a depth key and a triangle
//! id per sample), for the camera and for the sun's shadow map.
//!
//! Vertices are snapped to 1/256 of a sample and edges are tested in 64-bit integers with a
//! top-left rule, so neighbouring triangles neither overlap nor leave cracks. The image is
//! cut into horizontal bands; each band is rasterized by one rayon task in triangle order,
//! so the result does not depend on the number of threads.

use glam::{Vec3, Vec4};
use rayon::prelude::*;

/// Rows per band: small enough to share out over the threads, large enough that binning
/// stays cheap.
pub(super) const BAND: usize = 16;
/// Triangles per setup task (a constant, so the order of the output never depends on the
/// number of threads).
const CHUNK: usize = 4096;
const SUB: f64 = 256.0;
/// How far past the image edges (as a multiple of the half-size) triangles are kept before
/// they are clipped, which bounds the fixed-point coordinates.
const GUARD: f32 = 2.0;
/// A sample no triangle covers.
pub(super) const NONE: u32 = u32::MAX;

/// How view space maps to the sample grid.
#[derive(Clone, Copy, Debug)]
pub(super) enum Proj {
    /// Perspective: `f` is the focal length in samples, `near` the clipping distance.
    Persp { f: f32, near: f32 },
    /// Orthographic: `s` samples per metre.
    Ortho { s: f32 },
}

/// A camera: an origin, an orthonormal basis (x right, y up, z forward, depth positive) and
/// a projection onto a `w`×`h` grid of samples.
#[derive(Clone, Copy, Debug)]
pub(super) struct Camera {
    pub origin: Vec3,
    pub right: Vec3,
    pub up: Vec3,
    pub fwd: Vec3,
    pub proj: Proj,
    pub w: usize,
    pub h: usize,
}

impl Camera {
    pub fn to_view(self, p: Vec3) -> Vec3 {
        let d = p - self.origin;
        Vec3::new(d.dot(self.right), d.dot(self.up), d.dot(self.fwd))
    }

    /// Sample-grid x, y and the depth key (larger is nearer; linear across the screen).
    pub fn project(&self, v: Vec3) -> (f32, f32, f32) {
        let (cx, cy) = (self.w as f32 * 0.5, self.h as f32 * 0.5);
        match self.proj {
            Proj::Persp { f, .. } => (cx + f * v.x / v.z, cy - f * v.y / v.z, 1.0 / v.z),
            Proj::Ortho { s } => (cx + s * v.x, cy - s * v.y, -v.z),
        }
    }

    /// Clip planes in view space (`dot(p.xyz, v) + p.w >= 0` inside).
    fn planes(&self) -> Vec<Vec4> {
        let (cx, cy) = (self.w as f32 * 0.5, self.h as f32 * 0.5);
        match self.proj {
            Proj::Persp { f, near } => {
                let (gx, gy) = (GUARD * cx / f, GUARD * cy / f);
                vec![
                    Vec4::new(0.0, 0.0, 1.0, -near),
                    Vec4::new(-1.0, 0.0, gx, 0.0),
                    Vec4::new(1.0, 0.0, gx, 0.0),
                    Vec4::new(0.0, -1.0, gy, 0.0),
                    Vec4::new(0.0, 1.0, gy, 0.0),
                ]
            }
            Proj::Ortho { s } => {
                let (gx, gy) = (GUARD * cx / s, GUARD * cy / s);
                vec![
                    Vec4::new(-1.0, 0.0, 0.0, gx),
                    Vec4::new(1.0, 0.0, 0.0, gx),
                    Vec4::new(0.0, -1.0, 0.0, gy),
                    Vec4::new(0.0, 1.0, 0.0, gy),
                ]
            }
        }
    }
}

/// A triangle ready for the sample grid.
#[derive(Clone, Copy, Debug)]
pub(super) struct RasterTri {
    /// Fixed-point vertices, counter-clockwise on screen (y down).
    x: [i64; 3],
    y: [i64; 3],
    /// The depth key as a plane over sample coordinates: `a*x + b*y + c`.
    plane: [f64; 3],
    /// Inclusive-exclusive sample bounds.
    x0: i32,
    x1: i32,
    y0: i32,
    y1: i32,
    /// The model triangle it comes from.
    pub id: u32,
}

/// Clips, culls and projects the triangles `include` keeps. `cull(i)` says whether triangle
/// `i` is single-sided (its back faces are dropped, for perspective cameras only).
pub(super) fn setup(
    cam: &Camera,
    positions: &[Vec3],
    tris: &[[u32; 3]],
    include: impl Fn(usize) -> bool + Sync,
    cull: impl Fn(usize) -> bool + Sync,
) -> Vec<RasterTri> {
    let planes = cam.planes();
    let persp = matches!(cam.proj, Proj::Persp { .. });
    let chunks: Vec<Vec<RasterTri>> = tris
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let mut out = Vec::new();
            let mut poly = Vec::with_capacity(12);
            let mut scratch = Vec::with_capacity(12);
            for (k, t) in chunk.iter().enumerate() {
                let id = c * CHUNK + k;
                if !include(id) {
                    continue;
                }
                let w = [positions[t[0] as usize], positions[t[1] as usize], positions[t[2] as usize]];
                if persp && cull(id) && (w[1] - w[0]).cross(w[2] - w[0]).dot(w[0] - cam.origin) >= 0.0 {
                    continue;
                }
                poly.clear();
                poly.extend(w.iter().map(|&p| cam.to_view(p)));
                clip(&mut poly, &mut scratch, &planes);
                for i in 1..poly.len().saturating_sub(1) {
                    if let Some(r) = raster_tri(cam, [poly[0], poly[i], poly[i + 1]], id as u32) {
                        out.push(r);
                    }
                }
            }
            out
        })
        .collect();
    chunks.concat()
}

/// Sutherland–Hodgman against every plane; `poly` is left empty when nothing remains.
fn clip(poly: &mut Vec<Vec3>, scratch: &mut Vec<Vec3>, planes: &[Vec4]) {
    for p in planes {
        let dist = |v: Vec3| p.truncate().dot(v) + p.w;
        if poly.iter().all(|&v| dist(v) >= 0.0) {
            continue;
        }
        scratch.clear();
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            let (da, db) = (dist(a), dist(b));
            if da >= 0.0 {
                scratch.push(a);
            }
            if (da >= 0.0) != (db >= 0.0) {
                scratch.push(a + (b - a) * (da / (da - db)));
            }
        }
        std::mem::swap(poly, scratch);
        if poly.len() < 3 {
            poly.clear();
            return;
        }
    }
}

fn raster_tri(cam: &Camera, v: [Vec3; 3], id: u32) -> Option<RasterTri> {
    let p = v.map(|v| cam.project(v));
    if p.iter().any(|q| !(q.0.is_finite() && q.1.is_finite() && q.2.is_finite())) {
        return None;
    }
    let mut x = p.map(|q| (q.0 as f64 * SUB).round() as i64);
    let mut y = p.map(|q| (q.1 as f64 * SUB).round() as i64);
    let mut k = p.map(|q| q.2 as f64);
    let area = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0]);
    if area == 0 {
        return None;
    }
    if area < 0 {
        x.swap(1, 2);
        y.swap(1, 2);
        k.swap(1, 2);
    }
    let (w, h) = (cam.w as i64, cam.h as i64);
    // Samples sit at i + 0.5: the first covered one is ceil(min - 0.5).
    let lo = |m: i64| ((m - 128).max(0) + 255) / 256;
    let hi = |m: i64, n: i64| ((m - 128).div_euclid(256) + 1).min(n);
    let (x0, x1) = (lo(*x.iter().min()?), hi(*x.iter().max()?, w));
    let (y0, y1) = (lo(*y.iter().min()?), hi(*y.iter().max()?, h));
    if x0 >= x1 || y0 >= y1 {
        return None;
    }
    // The depth-key plane in sample units, from the snapped vertices.
    let (fx, fy) = (x.map(|v| v as f64 / SUB), y.map(|v| v as f64 / SUB));
    let (e1x, e1y, e1k) = (fx[1] - fx[0], fy[1] - fy[0], k[1] - k[0]);
    let (e2x, e2y, e2k) = (fx[2] - fx[0], fy[2] - fy[0], k[2] - k[0]);
    let det = e1x * e2y - e1y * e2x;
    let a = (e1k * e2y - e2k * e1y) / det;
    let b = (e2k * e1x - e1k * e2x) / det;
    let c = k[0] - a * fx[0] - b * fy[0];
    Some(RasterTri { x, y, plane: [a, b, c], x0: x0 as i32, x1: x1 as i32, y0: y0 as i32, y1: y1 as i32, id })
}

/// For each band of `h` rows, the indices of the triangles touching it, in order.
pub(super) fn bin(tris: &[RasterTri], h: usize) -> Vec<Vec<u32>> {
    let mut bins = vec![Vec::new(); h.div_ceil(BAND)];
    for (i, t) in tris.iter().enumerate() {
        for bin in &mut bins[(t.y0 as usize / BAND)..=((t.y1 as usize - 1) / BAND)] {
            bin.push(i as u32);
        }
    }
    bins
}

/// Walks the samples that the triangles `list` cover in band `band` (`rows` rows from
/// `band*BAND`), in triangle order: `put(row in the band, x, depth key, triangle id)`.
fn raster_rows(
    tris: &[RasterTri],
    list: &[u32],
    band: usize,
    rows: usize,
    mut put: impl FnMut(usize, usize, f32, u32),
) {
    let row0 = (band * BAND) as i32;
    let rows = rows as i32;
    for &ti in list {
        let t = &tris[ti as usize];
        let (ya, yb) = (t.y0.max(row0), t.y1.min(row0 + rows));
        // Edge i runs from vertex i+1 to vertex i+2; it owns the samples exactly on it
        // when it is a top or left edge, so a shared edge belongs to one triangle.
        let mut ex = [0i64; 3];
        let mut ey = [0i64; 3];
        let mut e0 = [0i64; 3];
        let (px, py) = (t.x0 as i64 * 256 + 128, ya as i64 * 256 + 128);
        for i in 0..3 {
            let (a, b) = ((i + 1) % 3, (i + 2) % 3);
            let (dx, dy) = (t.x[b] - t.x[a], t.y[b] - t.y[a]);
            // E(p) = dx*(p.y-a.y) - dy*(p.x-a.x), positive inside for this orientation.
            let owns = dy < 0 || (dy == 0 && dx > 0);
            e0[i] = dx * (py - t.y[a]) - dy * (px - t.x[a]) - if owns { 0 } else { 1 };
            ex[i] = -dy * 256;
            ey[i] = dx * 256;
        }
        let [a, b, c] = t.plane;
        let width = (t.x1 - t.x0) as i64;
        for yy in ya..yb {
            let dyr = (yy - ya) as i64;
            // The covered run of this row, solved exactly from the three edge functions
            // (no per-sample tests, and slivers cost only their own samples).
            let (mut k0, mut k1) = (0i64, width - 1);
            for ((&e0, &ey), &step) in e0.iter().zip(&ey).zip(&ex) {
                let e = e0 + ey * dyr;
                if step > 0 {
                    k0 = k0.max((-e).div_euclid(step) + ((-e).rem_euclid(step) != 0) as i64);
                } else if step < 0 {
                    k1 = k1.min(e.div_euclid(-step));
                } else if e < 0 {
                    k1 = -1;
                }
            }
            if k0 > k1 {
                continue;
            }
            let r = (yy - row0) as usize;
            let fy = yy as f64 + 0.5;
            for xx in (t.x0 as i64 + k0) as i32..=(t.x0 as i64 + k1) as i32 {
                let key = (a * (xx as f64 + 0.5) + b * fy + c) as f32;
                put(r, xx as usize, key, t.id);
            }
        }
    }
}

/// Rasterizes band `band` (rows `band*BAND ..`) of a `w`-wide grid: `depth` and `id` are
/// that band's rows. A sample is written when its key is larger than the one stored and,
/// with `behind`, larger than `behind`'s (used for the transparent layer, which must lie in
/// front of the opaque one).
pub(super) fn raster_band(
    tris: &[RasterTri],
    list: &[u32],
    band: usize,
    w: usize,
    depth: &mut [f32],
    id: &mut [u32],
    behind: Option<&[f32]>,
) {
    raster_rows(tris, list, band, depth.len() / w, |r, x, key, tid| {
        let s = r * w + x;
        if key > depth[s] && behind.is_none_or(|o| key > o[s]) {
            depth[s] = key;
            id[s] = tid;
        }
    });
}

/// Side of the square tiles a depth-only map (the sun's shadow map) is stored in: 4×4 keys
/// are one 64-byte cache line, so a 2×2 filter tap usually reads one line and neighbouring
/// pixels share lines. Stored row by row, the 16 MB map missed the cache on nearly every
/// lookup.
pub(super) const TILE: usize = 4;

/// Where sample (x, y) of a `w`-wide map is in the tiled layout: tiles row by row, each
/// tile's keys row by row. A band of [`BAND`] rows is a whole number of tile rows, so the
/// index of a band's sample relative to the band's start is `tile_index(x, y - band start)`.
pub(super) fn tile_index(x: usize, y: usize, w: usize) -> usize {
    let tiles_across = w.div_ceil(TILE);
    ((y / TILE) * tiles_across + x / TILE) * TILE * TILE + (y % TILE) * TILE + x % TILE
}

/// Rasterizes the depth keys alone (no triangle ids) of a `w`×`h` grid straight into the
/// tiled layout of [`tile_index`]; samples no triangle covers keep `empty_key`.
pub(super) fn raster_depth_tiled(tris: &[RasterTri], w: usize, h: usize, empty_key: f32) -> Vec<f32> {
    const { assert!(BAND % TILE == 0) };
    let bins = bin(tris, h);
    let band_len = w.div_ceil(TILE) * TILE * BAND;
    let mut depth = vec![empty_key; band_len * h.div_ceil(BAND)];
    depth.par_chunks_mut(band_len).enumerate().for_each(|(band, d)| {
        let rows = BAND.min(h - band * BAND);
        raster_rows(tris, &bins[band], band, rows, |r, x, key, _| {
            let s = tile_index(x, r, w);
            if key > d[s] {
                d[s] = key;
            }
        });
    });
    depth
}

/// Rasterizes every band of a `w`×`h` grid in parallel into fresh buffers.
pub(super) fn raster_all(
    tris: &[RasterTri],
    w: usize,
    h: usize,
    behind: Option<&[f32]>,
    empty_key: f32,
) -> (Vec<f32>, Vec<u32>) {
    let bins = bin(tris, h);
    let mut depth = vec![empty_key; w * h];
    let mut id = vec![NONE; w * h];
    depth.par_chunks_mut(BAND * w).zip(id.par_chunks_mut(BAND * w)).enumerate().for_each(|(band, (d, i))| {
        let behind = behind.map(|o| &o[band * BAND * w..band * BAND * w + d.len()]);
        raster_band(tris, &bins[band], band, w, d, i, behind);
    });
    (depth, id)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam(w: usize, h: usize) -> Camera {
        Camera { origin: Vec3::ZERO, right: Vec3::X, up: Vec3::Y, fwd: Vec3::Z, proj: Proj::Ortho { s: 1.0 }, w, h }
    }

    #[test]
    fn two_triangles_of_a_square_cover_it_once_without_cracks() {
        // A 10×10 square split on the diagonal, centred on a 16×16 grid.
        let p = [
            Vec3::new(-5.0, -5.0, 1.0),
            Vec3::new(5.0, -5.0, 1.0),
            Vec3::new(5.0, 5.0, 1.0),
            Vec3::new(-5.0, 5.0, 1.0),
        ];
        let tris = [[0, 1, 2], [0, 2, 3]];
        let c = cam(16, 16);
        let rt = setup(&c, &p, &tris, |_| true, |_| false);
        let bins = bin(&rt, 16);
        let mut depth = vec![f32::NEG_INFINITY; 256];
        let mut id = vec![NONE; 256];
        let mut hits = vec![0; 256];
        for t in 0..2 {
            let one: Vec<u32> = bins[0].iter().copied().filter(|&i| rt[i as usize].id == t).collect();
            let mut d = vec![f32::NEG_INFINITY; 256];
            let mut ids = vec![NONE; 256];
            raster_band(&rt, &one, 0, 16, &mut d, &mut ids, None);
            for s in 0..256 {
                hits[s] += (ids[s] != NONE) as u32;
            }
        }
        raster_band(&rt, &bins[0], 0, 16, &mut depth, &mut id, None);
        assert_eq!(hits.iter().filter(|&&h| h == 1).count(), 100, "each of the 10×10 samples exactly once");
        assert!(hits.iter().all(|&h| h <= 1));
        assert_eq!(id.iter().filter(|&&i| i != NONE).count(), 100);
    }

    #[test]
    fn triangles_behind_the_camera_are_clipped_away() {
        let mut c = cam(8, 8);
        c.proj = Proj::Persp { f: 4.0, near: 0.1 };
        let p = [Vec3::new(-1.0, -1.0, -1.0), Vec3::new(1.0, -1.0, -1.0), Vec3::new(0.0, 1.0, -1.0)];
        assert!(setup(&c, &p, &[[0, 1, 2]], |_| true, |_| false).is_empty());
        // Half in front: clipped, not dropped, and inside the grid.
        let p = [Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, 3.0), Vec3::new(-1.0, 0.5, 3.0)];
        let rt = setup(&c, &p, &[[0, 1, 2]], |_| true, |_| false);
        assert!(!rt.is_empty());
        assert!(rt.iter().all(|t| t.x0 >= 0 && t.x1 <= 8 && t.y0 >= 0 && t.y1 <= 8));
    }
}
