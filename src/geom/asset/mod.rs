//! Imported assets: a `.glb` / `.gltf` / `.obj` file read into parts of one material each
//! ([`load_asset_in`]), and those fitted onto a shape's scope box ([`Fit`], [`fit_parts`]).
//!
//! One reader per format: [`gltf`] (glTF 2.0, binary or JSON) and [`obj`] (Wavefront OBJ
//! with its `.mtl` files), both making a [`LoadedAsset`] ([`loaded`]). Every file an asset
//! names is read through the [`ReadPolicy`], and what a file becomes is charged against an
//! [`AssetBudget`] from the file's own counts before it is made. [`fit`] places the parts.

mod fit;
mod gltf;
mod loaded;
mod obj;

pub use fit::{fit_mesh, fit_parts, fit_to_scope, Fit, FitMode, FIT_WORDS};
pub(crate) use gltf::parse_gltf;
pub use loaded::{AssetBudget, AssetMaterial, AssetPart, LoadedAsset};

use crate::diag::Diagnostic;
use crate::fs::{ReadError, ReadPolicy, DEFAULT_MAX_READ_BYTES};
use crate::geom::Mesh;
use crate::lang::codes::Code;
use crate::span::Span;
use loaded::Spend;
use std::path::Path;

/// Reads every triangle of the default scene (or the first scene; or, with no scene, every
/// root node) of a `.glb` or `.gltf` file into one mesh, in the file's coordinates, within
/// the default [`AssetBudget`]. See [`gltf`] for what is read and how.
pub fn load_glb(path: &Path) -> Result<Mesh, String> {
    load_glb_in(path, None, AssetBudget::DEFAULT)
}

/// [`load_glb`] under a read policy and a budget: the asset itself and every buffer file it
/// names must be regular files inside the policy's folders and under its size cap (see
/// [`crate::fs`]), and what it becomes must fit `budget`. Without a policy, the asset's own
/// folder is the root and the default cap applies. An `.obj` file is read as [`obj`] reads it.
pub fn load_glb_in(path: &Path, policy: Option<&ReadPolicy>, budget: AssetBudget) -> Result<Mesh, String> {
    load_asset_in(path, policy, false, budget).map(|a| a.merged())
}

/// Reads an asset (`.glb`, `.gltf` or `.obj`) into its parts, with its materials and their
/// images when `materials` is set (otherwise every triangle is in one part without a
/// material, and no image is read). Reads go through `policy` as in [`load_glb_in`]; an
/// asset whose triangles and vertices (known from the file before they are made) would
/// not fit `budget` is refused.
pub fn load_asset_in(
    path: &Path,
    policy: Option<&ReadPolicy>,
    materials: bool,
    budget: AssetBudget,
) -> Result<LoadedAsset, String> {
    let fail = |what: String| format!("cannot load `{}`: {what}", path.display());
    let dir = path.parent().unwrap_or(Path::new(""));
    let own;
    let policy = match policy {
        Some(p) => p,
        None => {
            own = ReadPolicy::new(dir, DEFAULT_MAX_READ_BYTES).map_err(|e| fail(e.to_string()))?;
            &own
        }
    };
    let (_, bytes) = policy.read(path).map_err(|e| fail(e.to_string()))?;
    let mut spend = Spend::new(budget);
    match path.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj")) {
        true => obj::load_obj(&bytes, dir, policy, materials, &mut spend),
        false => gltf::load_gltf(&bytes, dir, policy, materials, &mut spend),
    }
    .map_err(fail)
}

/// The diagnostic for an `i("…")` asset that may not be read.
pub fn refused(name: &str, base_dir: &Path, e: &ReadError, span: Span) -> Diagnostic {
    let d = match e {
        ReadError::NotFound(_) => Diagnostic::error(Code::Asset, span, format!("asset `{name}` not found"))
            .with_label(format!("looked for {}", base_dir.join(name).display()))
            .with_help("asset paths are relative to the rule file"),
        _ => Diagnostic::error(Code::Asset, span, format!("cannot use the asset `{name}`: {e}")),
    };
    match e.help() {
        Some(h) => d.with_help(h),
        None => d,
    }
}
