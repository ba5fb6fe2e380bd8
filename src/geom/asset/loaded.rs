//! What every asset reader makes — an asset's parts of one material each and their
//! materials ([`LoadedAsset`]) — and what it may make of one file ([`AssetBudget`]).
//!
//! A reader knows the size of what it will make from the file's own counts (a glTF
//! accessor's `count`, the references on an OBJ `f` line) before it allocates any of it,
//! and charges that first ([`Spend::charge`]): a small file that expands to gigabytes is
//! refused at once, not after the memory is spent.

use crate::geom::image_file::ImageData;
use crate::geom::Mesh;
use std::collections::BTreeMap;
use std::sync::Arc;

/// A material as the asset's file gives it: linear factors (glTF's metallic-roughness).
#[derive(Debug, Clone, PartialEq)]
pub struct AssetMaterial {
    /// The material's name in the file (or `material<i>`).
    pub name: String,
    /// Linear RGBA base colour, multiplied by the image.
    pub base_color: [f32; 4],
    /// 0 for dielectrics, 1 for metals.
    pub metallic: f32,
    /// 0 smooth … 1 rough.
    pub roughness: f32,
    /// Linear RGB light given off.
    pub emissive: [f32; 3],
    /// The base colour image, checked by [`crate::geom::image_file::probe`].
    pub image: Option<Arc<ImageData>>,
}

/// The triangles of an asset that share one material.
#[derive(Debug, Clone, Default)]
pub struct AssetPart {
    /// Index into [`LoadedAsset::materials`]; `None`: the file gives these no material, so
    /// the shape's own look draws them.
    pub material: Option<usize>,
    /// The triangles, in the file's coordinates (y up, as glTF).
    pub mesh: Mesh,
}

/// An asset file, read: its parts (one per material, in the file's order of materials, the
/// part without a material first) and its materials.
#[derive(Debug, Clone, Default)]
pub struct LoadedAsset {
    /// Non-empty parts.
    pub parts: Vec<AssetPart>,
    /// The materials the parts use (empty when read without materials).
    pub materials: Vec<AssetMaterial>,
}

impl LoadedAsset {
    /// Every part in one mesh (what the geometry queries and a painted-over asset use).
    pub fn merged(&self) -> Mesh {
        let mut out = Mesh::new();
        for p in &self.parts {
            out.append(&p.mesh);
        }
        out
    }

    /// Groups meshes by material into parts, dropping empty ones.
    pub(crate) fn from_groups(groups: BTreeMap<Option<usize>, Mesh>, materials: Vec<AssetMaterial>) -> LoadedAsset {
        let parts = groups
            .into_iter()
            .filter(|(_, m)| !m.is_empty())
            .map(|(material, mesh)| AssetPart { material, mesh })
            .collect();
        LoadedAsset { parts, materials }
    }
}

/// The most one asset file may become: bytes of meshes (with the scratch the reader needs
/// while it makes them) and vertices. The mesher passes what its `--max-memory` and
/// `--max-vertices` budgets have left.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AssetBudget {
    /// Most bytes the asset's meshes, and the reader's scratch while it makes them, may take.
    pub max_bytes: usize,
    /// Most vertices the asset's meshes may hold.
    pub max_vertices: usize,
}

impl AssetBudget {
    /// The derivation's default budgets: 1 GiB (`--max-memory`), 50 000 000 vertices
    /// (`--max-vertices`).
    pub const DEFAULT: AssetBudget = AssetBudget { max_bytes: 1 << 30, max_vertices: 50_000_000 };
}

/// Bytes one vertex of a [`Mesh`] takes: a position, a normal and a UV.
pub(crate) const VERTEX_BYTES: u64 = 32;
/// Bytes one triangle's indices take.
pub(crate) const TRIANGLE_BYTES: u64 = 12;

/// What a reader has charged against its [`AssetBudget`] so far.
#[derive(Debug)]
pub(crate) struct Spend {
    budget: AssetBudget,
    bytes: u64,
    vertices: u64,
}

impl Spend {
    pub(crate) fn new(budget: AssetBudget) -> Spend {
        Spend { budget, bytes: 0, vertices: 0 }
    }

    /// Charges a piece that adds `vertices` vertices and `triangles` triangles to the
    /// asset's meshes and needs `scratch` bytes more while it is made (freed after), before
    /// any of it is allocated: refused, saying what it would need, when it does not fit.
    pub(crate) fn charge(&mut self, vertices: u64, triangles: u64, scratch: u64) -> Result<(), String> {
        let kept = vertices.saturating_mul(VERTEX_BYTES).saturating_add(triangles.saturating_mul(TRIANGLE_BYTES));
        let need = self.bytes.saturating_add(kept);
        let peak = need.saturating_add(scratch);
        let all_vertices = self.vertices.saturating_add(vertices);
        if all_vertices > self.budget.max_vertices as u64 {
            return Err(format!(
                "its {triangles} triangles would make the asset {all_vertices} vertices, more than the \
                 {} the vertex budget leaves for it; raise the limit with --max-vertices if this is intended",
                self.budget.max_vertices
            ));
        }
        if peak > self.budget.max_bytes as u64 {
            return Err(format!(
                "its {triangles} triangles ({vertices} vertices) would need {} of memory to read, more than \
                 the {} the memory budget leaves for the asset; raise the limit with --max-memory if this \
                 is intended",
                show_bytes(peak),
                show_bytes(self.budget.max_bytes as u64)
            ));
        }
        (self.bytes, self.vertices) = (need, all_vertices);
        Ok(())
    }
}

/// `n` bytes in the largest binary unit it reaches, to one decimal (`1.5 GiB`, `512.0 MiB`).
fn show_bytes(n: u64) -> String {
    for (unit, size) in [("GiB", 1u64 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)] {
        if n >= size {
            return format!("{:.1} {unit}", n as f64 / size as f64);
        }
    }
    format!("{n} bytes")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_charge_past_either_budget_is_refused_and_leaves_the_total() {
        let mut s = Spend::new(AssetBudget { max_bytes: 1000, max_vertices: 20 });
        s.charge(10, 5, 100).unwrap(); // 320 + 60 kept, 480 at the peak
        let e = s.charge(11, 1, 0).unwrap_err();
        assert!(e.contains("21 vertices") && e.contains("--max-vertices"), "{e}");
        let e = s.charge(10, 1, 300).unwrap_err(); // 380 + 332 + 300
        assert!(e.contains("1012 bytes") && e.contains("1000 bytes") && e.contains("--max-memory"), "{e}");
        s.charge(10, 1, 0).unwrap();
        assert_eq!((s.bytes, s.vertices), (712, 20));
        assert!(s.charge(u64::MAX, u64::MAX, u64::MAX).is_err());
        assert_eq!(show_bytes(3 << 29), "1.5 GiB");
    }
}
