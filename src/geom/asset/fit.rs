//! How an imported asset is fitted onto its shape's scope box: [`Fit`] (`i(path, mode, up)`)
//! and [`fit_parts`], which scales the parts of one asset together by their common bounds.

use crate::geom::Mesh;
use glam::{Mat3, Vec3};

/// How an asset is fitted into its scope: `i(path [, mode] [, up])`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Fit {
    /// How it is scaled.
    pub mode: FitMode,
    /// The file's up axis is z (Blender-style OBJ exports, CAD): it is turned to y first.
    pub z_up: bool,
}

/// How an asset is scaled into its scope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum FitMode {
    /// `"fit_scope"` (the default, CGA's `fitScope`): each axis on its own, so its bounding box
    /// becomes the scope.
    #[default]
    Scope,
    /// `"keep_proportions"`: one scale for all axes, the largest that fits inside the scope
    /// (axes where the scope is flat do not limit it), centred in x and z, standing on the
    /// scope's floor.
    Proportions,
    /// `"keep_size"` (CGA's `keepSizeAndPosition`): the file's metres and origin, unscaled,
    /// at the scope's origin.
    Size,
}

/// The words `i(…)` takes after the path, each setting a part of a [`Fit`].
pub const FIT_WORDS: &[&str] = &["fit_scope", "keep_proportions", "keep_size", "y_up", "z_up"];

impl Fit {
    /// Sets the part `word` (one of [`FIT_WORDS`]) names; `None` for another word. Returns
    /// whether the word set the mode (rather than the up axis).
    pub fn set(&mut self, word: &str) -> Option<bool> {
        match word {
            "fit_scope" => self.mode = FitMode::Scope,
            "keep_proportions" => self.mode = FitMode::Proportions,
            "keep_size" => self.mode = FitMode::Size,
            "y_up" => self.z_up = false,
            "z_up" => self.z_up = true,
            _ => return None,
        }
        Some(!word.ends_with("_up"))
    }

    /// A number that tells fits apart (for mesh keys).
    pub fn bits(self) -> u32 {
        self.mode as u32 | (self.z_up as u32) << 4
    }
}

/// Scales and translates `mesh` so that its bounding box becomes `[0, sx] × [0, sy] × [0, sz]`.
///
/// Each axis is scaled on its own (so the fit is not proportional); an axis along which
/// the asset has no extent stays flat at 0. Normals follow the scale (and stay unit);
/// UVs are kept. An empty mesh is returned unchanged.
pub fn fit_to_scope(mesh: &Mesh, size: Vec3) -> Mesh {
    fit_mesh(mesh, size, Fit::default())
}

/// [`fit_to_scope`] with a [`Fit`].
pub fn fit_mesh(mesh: &Mesh, size: Vec3, fit: Fit) -> Mesh {
    let mut one = [mesh.clone()];
    fit_parts(&mut one, size, fit);
    let [out] = one;
    out
}

/// Fits meshes that make one asset into the scope together, by the bounds of them all.
pub fn fit_parts(meshes: &mut [Mesh], size: Vec3, fit: Fit) {
    // z up → y up: (x, y, z) → (x, z, −y), a rotation, so normals turn alike.
    let turn = match fit.z_up {
        true => Mat3::from_cols(Vec3::X, -Vec3::Z, Vec3::Y),
        false => Mat3::IDENTITY,
    };
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for m in meshes.iter_mut() {
        if fit.z_up {
            m.positions.iter_mut().for_each(|p| *p = turn * *p);
            m.normals.iter_mut().for_each(|n| *n = turn * *n);
        }
        if !m.positions.is_empty() {
            let (a, b) = bounds(&m.positions);
            (lo, hi) = (lo.min(a), hi.max(b));
        }
    }
    if !lo.is_finite() || !hi.is_finite() {
        return;
    }
    let extent = hi - lo;
    let (scale, offset) = match fit.mode {
        FitMode::Scope => (Vec3::select(extent.cmpgt(Vec3::ZERO), size / extent, Vec3::ONE), -lo),
        FitMode::Proportions => {
            let k = (0..3)
                .filter(|&i| size[i] > 0.0 && extent[i] > 0.0)
                .map(|i| size[i] / extent[i])
                .fold(f32::INFINITY, f32::min);
            let k = if k.is_finite() { k } else { 1.0 };
            // Centred in x and z within the scope, on its floor.
            let centre = (size - extent * k) * 0.5 / k;
            (Vec3::splat(k), -lo + Vec3::new(centre.x, 0.0, centre.z))
        }
        FitMode::Size => (Vec3::ONE, Vec3::ZERO),
    };
    let linear = Mat3::from_diagonal(scale);
    let det = linear.determinant();
    let normal_matrix = cofactor(linear) * if det < 0.0 { -1.0 } else { 1.0 };
    for m in meshes.iter_mut() {
        for p in &mut m.positions {
            *p = (*p + offset) * scale;
        }
        for n in &mut m.normals {
            *n = (normal_matrix * *n).try_normalize().unwrap_or(*n);
        }
        if det < 0.0 {
            for t in m.indices.chunks_exact_mut(3) {
                t.swap(1, 2);
            }
        }
    }
}

fn bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    points
        .iter()
        .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)))
}

/// `det(m) · m⁻ᵀ`, defined even when `m` is singular: transforms normals.
pub(super) fn cofactor(m: Mat3) -> Mat3 {
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    Mat3::from_cols(b.cross(c), c.cross(a), a.cross(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    #[test]
    fn fit_scales_each_axis_and_keeps_flat_axes_flat() {
        let mesh = Mesh {
            positions: vec![Vec3::new(-1.0, 2.0, 5.0), Vec3::new(1.0, 6.0, 5.0), Vec3::new(0.0, 2.0, 5.0)],
            normals: vec![Vec3::new(1.0, 1.0, 0.0).normalize(); 3],
            uvs: vec![Vec2::ZERO; 3],
            indices: vec![0, 1, 2],
        };
        let fit = fit_to_scope(&mesh, Vec3::new(4.0, 2.0, 3.0));
        assert_eq!(fit.positions[0], Vec3::new(0.0, 0.0, 0.0));
        assert_eq!(fit.positions[1], Vec3::new(4.0, 2.0, 0.0));
        assert_eq!(fit.positions[2], Vec3::new(2.0, 0.0, 0.0));
        // x scaled by 2, y by 0.5: the normal (1, 1) becomes (1/2, 2) direction.
        let n = fit.normals[0];
        assert!((n - Vec3::new(0.5, 2.0, 0.0).normalize()).length() < 1e-6, "{n}");
        assert_eq!(fit.indices, mesh.indices);
    }
}
