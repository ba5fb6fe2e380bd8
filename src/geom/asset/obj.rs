//! OBJ assets (`i("chair.obj")`), read by the `tobj` crate: triangulated, one index for
//! position, normal and UV. The `.mtl` files an OBJ names (`mtllib`) and the images they name
//! (`map_Kd`) are read through the same [`ReadPolicy`] as the OBJ, relative to its folder.
//!
//! MTL has no metallic-roughness model, so the material is mapped as Blender's importer
//! does: `Kd` → base colour (linear), `d` (or `1 − Tr`) → alpha, `Ns` → roughness
//! `1 − √(Ns / 1000)`, metallic 0, `Ke` → emissive; the PBR extension's `Pr` and `Pm`, where
//! given, are used as they are. `Ks` is not used (it has no PBR counterpart). `map_Kd` → the
//! base colour image.
//!
//! Every triangle gets vertices of its own, so what a file becomes follows from its `f`
//! lines: they are counted ([`count_faces`]) and charged against the [`Spend`] before the
//! file is parsed, which is where tobj would expand them.

use super::loaded::{AssetMaterial, LoadedAsset, Spend, TRIANGLE_BYTES, VERTEX_BYTES};
use crate::fs::ReadPolicy;
use crate::geom::image_file;
use crate::geom::Mesh;
use glam::{Vec2, Vec3};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;
use std::sync::Arc;

/// Reads an OBJ file's bytes (`dir`: its folder) into parts by material, once what its
/// faces become is charged to `spend`.
pub(super) fn load_obj(
    bytes: &[u8],
    dir: &Path,
    policy: &ReadPolicy,
    materials: bool,
    spend: &mut Spend,
) -> Result<LoadedAsset, String> {
    let (refs, triangles) = count_faces(bytes);
    // tobj's scratch: the numbers of the `v`, `vt` and `vn` lines (at most two bytes of
    // f32 per byte of text, once more while a list grows), each face's references (three
    // words each), a vertex per reference and the indices of its triangles.
    let scratch = (bytes.len() as u64).saturating_mul(4)
        + refs.saturating_mul(24 + VERTEX_BYTES)
        + triangles.saturating_mul(TRIANGLE_BYTES);
    spend.charge(triangles.saturating_mul(3), triangles, scratch)?;
    let options = tobj::LoadOptions { triangulate: true, single_index: true, ignore_points: true, ignore_lines: true };
    // The first `mtllib` that may not be read; tobj would only skip it.
    let refused: RefCell<Option<String>> = RefCell::new(None);
    let (models, mtl) = tobj::load_obj_buf(&mut Cursor::new(bytes), &options, |name| {
        if !materials {
            return Ok((Vec::new(), Default::default()));
        }
        match policy.read(&dir.join(name)) {
            Ok((_, text)) => tobj::load_mtl_buf(&mut Cursor::new(text)),
            Err(e) => {
                refused.borrow_mut().get_or_insert_with(|| format!("cannot read the mtllib `{}`: {e}", name.display()));
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    })
    .map_err(|e| format!("not a readable OBJ file: {e}"))?;
    if let Some(e) = refused.into_inner() {
        return Err(e);
    }
    let mats = match (materials, mtl) {
        (false, _) => Vec::new(),
        (true, Ok(m)) => convert(&m, dir, policy)?,
        (true, Err(e)) => return Err(format!("not a readable MTL file: {e}")),
    };
    let mut groups: BTreeMap<Option<usize>, Mesh> = BTreeMap::new();
    for model in &models {
        let material = model.mesh.material_id.filter(|&i| i < mats.len());
        append(groups.entry(material).or_default(), &model.mesh)
            .map_err(|e| format!("object `{}`: {e}", model.name))?;
    }
    Ok(LoadedAsset::from_groups(groups, mats))
}

/// The references on the file's `f` lines and the triangles they make (a face of `k`
/// references is `k − 2` triangles), read as tobj reads a line: split at whitespace, the
/// first word names the statement.
fn count_faces(bytes: &[u8]) -> (u64, u64) {
    let (mut refs, mut triangles) = (0u64, 0u64);
    for line in bytes.split(|&b| b == b'\n') {
        let mut words = line.split(|b| b.is_ascii_whitespace()).filter(|w| !w.is_empty());
        if words.next() == Some(b"f") {
            let k = words.count() as u64;
            refs += k;
            triangles += k.saturating_sub(2);
        }
    }
    (refs, triangles)
}

fn append(out: &mut Mesh, m: &tobj::Mesh) -> Result<(), String> {
    let n = m.positions.len() / 3;
    let p: Vec<Vec3> = m.positions.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
    if let Some(&i) = m.indices.iter().find(|&&i| i as usize >= n) {
        return Err(format!("index {i} is out of range for {n} vertices"));
    }
    // Partial normals or UVs (some faces with, some without) are dropped as a whole.
    let uvs: Vec<Vec2> = match m.texcoords.len() == 2 * n {
        true => m.texcoords.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])).collect(),
        false => vec![Vec2::ZERO; n],
    };
    let normals = (m.normals.len() == 3 * n).then(|| {
        m.normals
            .chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]).try_normalize().unwrap_or(Vec3::Y))
            .collect::<Vec<_>>()
    });
    for t in m.indices.chunks_exact(3) {
        let [a, b, c] = [t[0], t[1], t[2]].map(|i| i as usize);
        let flat = (p[b] - p[a]).cross(p[c] - p[a]).try_normalize().unwrap_or(Vec3::Y);
        let base = out.positions.len() as u32;
        for i in [a, b, c] {
            let normal = normals.as_ref().map_or(flat, |ns| ns[i]);
            out.push_vertex(p[i], normal, uvs[i]);
        }
        out.push_triangle(base, base + 1, base + 2);
    }
    Ok(())
}

/// MTL materials as PBR factors (see the module's doc), their `map_Kd` images read once.
fn convert(mtl: &[tobj::Material], dir: &Path, policy: &ReadPolicy) -> Result<Vec<AssetMaterial>, String> {
    let mut images: BTreeMap<String, Arc<image_file::ImageData>> = BTreeMap::new();
    let mut out = Vec::with_capacity(mtl.len());
    for (i, m) in mtl.iter().enumerate() {
        let param = |key: &str| -> Option<Vec<f32>> {
            let v: Vec<f32> = m.unknown_param.get(key)?.split_whitespace().filter_map(|x| x.parse().ok()).collect();
            (!v.is_empty()).then_some(v)
        };
        let unit = |v: f32| if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 };
        let kd = m.diffuse.unwrap_or([0.8; 3]).map(unit);
        let alpha = m.dissolve.or_else(|| param("Tr").map(|t| 1.0 - t[0])).map_or(1.0, unit);
        let roughness = match param("Pr") {
            Some(r) => unit(r[0]),
            None => m.shininess.map_or(0.8, |ns| unit(1.0 - (unit(ns / 1000.0)).sqrt())),
        };
        let metallic = param("Pm").map_or(0.0, |v| unit(v[0]));
        let emissive = m.emissive.unwrap_or([0.0; 3]).map(unit);
        let image = match m.diffuse_texture.as_deref().map(file_of_map) {
            Some(file) if !file.is_empty() => Some(match images.get(file) {
                Some(img) => img.clone(),
                None => {
                    let img = read_map(file, dir, policy)?;
                    images.insert(file.to_string(), img.clone());
                    img
                }
            }),
            _ => None,
        };
        let name = if m.name.is_empty() { format!("material{i}") } else { m.name.clone() };
        out.push(AssetMaterial {
            name,
            base_color: [kd[0], kd[1], kd[2], alpha],
            metallic,
            roughness,
            emissive,
            image,
        });
    }
    Ok(out)
}

/// The file of a `map_Kd` statement, whose options (`-s 1 1 1`, `-bm 0.5`) come first: the
/// last word when there are options, the whole rest (which may hold spaces) otherwise.
fn file_of_map(map: &str) -> &str {
    let map = map.trim();
    match map.starts_with('-') {
        true => map.rsplit(char::is_whitespace).next().unwrap_or(""),
        false => map,
    }
}

fn read_map(file: &str, dir: &Path, policy: &ReadPolicy) -> Result<Arc<image_file::ImageData>, String> {
    let (_, bytes) = policy.read(&dir.join(file)).map_err(|e| format!("cannot read the map_Kd `{file}`: {e}"))?;
    let name = Path::new(file).file_stem().map_or_else(|| "map_Kd".into(), |s| s.to_string_lossy().into_owned());
    image_file::probe(&name, Arc::from(bytes)).map(Arc::new).map_err(|e| format!("the map_Kd `{file}` {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_kd_options_come_before_the_file() {
        assert_eq!(file_of_map("bricks.png"), "bricks.png");
        assert_eq!(file_of_map("-s 2 2 1 tex/bricks.png"), "tex/bricks.png");
        assert_eq!(file_of_map(" old bricks.png "), "old bricks.png");
    }

    #[test]
    fn faces_are_counted_as_tobj_reads_them() {
        let text = b"v 0 0 0\nf 1 2 3\r\n  f\t1/1 2/2 3/3 4/4\nfo 1 2 3\nf 1 2\n# f 1 2 3\nf";
        assert_eq!(count_faces(text), (9, 3));
    }
}
