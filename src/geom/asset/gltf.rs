//! glTF assets (`.glb`, `.gltf`): every triangle primitive of the default scene, with its
//! node's world transform baked in, grouped by its material — base colour, metallic,
//! roughness and emissive factors, and the base colour texture's image (a bufferView, a
//! `data:` URI or a file beside the asset). Buffers may be the GLB BIN chunk, files beside
//! the asset or base64 `data:` URIs; every file is read through the [`ReadPolicy`].
//!
//! Normals are transformed with their node and renormalised; a primitive without normals
//! gets flat ones (its vertices are then unshared). Missing `TEXCOORD_0` becomes zeros, and
//! v is flipped back (`v = -v_gltf`) to this crate's convention of v pointing up, which is
//! the inverse of what the exporter writes. Triangle strips and fans are converted; points
//! and lines are skipped. Each primitive's triangles and vertices follow from its accessors'
//! counts, and are charged against the [`Spend`] before any of them is read.

use super::fit::cofactor;
use super::loaded::{AssetMaterial, LoadedAsset, Spend, TRIANGLE_BYTES, VERTEX_BYTES};
use crate::fs::ReadPolicy;
use crate::geom::image_file::ImageData;
use crate::geom::Mesh;
use glam::{Mat3, Mat4, Vec2, Vec3};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// Reads a glTF file's bytes (`dir`: its folder) into parts by material (all in one part
/// without a material, and no image read, unless `materials`).
pub(super) fn load_gltf(
    bytes: &[u8],
    dir: &Path,
    policy: &ReadPolicy,
    materials: bool,
    spend: &mut Spend,
) -> Result<LoadedAsset, String> {
    let gltf::Gltf { document: gltf, blob } = parse_gltf(bytes)?;
    let buffers = read_buffers(&gltf, blob, dir, policy)?;
    let mats = match materials {
        true => gltf_materials(&gltf, &buffers, dir, policy)?,
        false => Vec::new(),
    };
    let mut groups: BTreeMap<Option<usize>, Mesh> = BTreeMap::new();
    let roots: Vec<gltf::Node> = match gltf.default_scene().or_else(|| gltf.scenes().next()) {
        Some(scene) => scene.nodes().collect(),
        None => {
            let mut child = vec![false; gltf.nodes().len()];
            for node in gltf.nodes() {
                for c in node.children() {
                    child[c.index()] = true;
                }
            }
            gltf.nodes().filter(|n| !child[n.index()]).collect()
        }
    };
    let mut stack: Vec<(gltf::Node, Mat4)> = roots.into_iter().rev().map(|n| (n, Mat4::IDENTITY)).collect();
    let mut visits = 0usize;
    while let Some((node, parent)) = stack.pop() {
        visits += 1;
        if visits > gltf.nodes().len() {
            return Err("the node hierarchy has a cycle or shared children".into());
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(mesh) = node.mesh() {
            for primitive in mesh.primitives() {
                let material = if materials { primitive.material().index() } else { None };
                let out = groups.entry(material).or_default();
                append_primitive(out, &primitive, &buffers, &world, spend)
                    .map_err(|e| format!("mesh {} primitive {}: {e}", mesh.index(), primitive.index()))?;
            }
        }
        let children: Vec<gltf::Node> = node.children().collect();
        stack.extend(children.into_iter().rev().map(|c| (c, world)));
    }
    Ok(LoadedAsset::from_groups(groups, mats))
}

/// The file's buffers: the BIN chunk, `data:` URIs or files beside it, each at least as
/// long as it declares.
fn read_buffers(
    gltf: &gltf::Document,
    mut blob: Option<Vec<u8>>,
    dir: &Path,
    policy: &ReadPolicy,
) -> Result<Vec<Vec<u8>>, String> {
    let mut buffers: Vec<Vec<u8>> = Vec::new();
    for buffer in gltf.buffers() {
        // A declared length is only a claim; refuse a huge one before reading anything for it.
        if buffer.length() as u64 > policy.max_bytes() {
            return Err(format!(
                "buffer {} declares {} bytes, more than the read limit of {} bytes",
                buffer.index(),
                buffer.length(),
                policy.max_bytes()
            ));
        }
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => blob.take().ok_or("the BIN chunk is missing")?,
            gltf::buffer::Source::Uri(uri) => read_uri(dir, uri, policy, "buffer")?,
        };
        if data.len() < buffer.length() {
            return Err(format!("buffer {} has {} bytes, expected {}", buffer.index(), data.len(), buffer.length()));
        }
        buffers.push(data);
    }
    Ok(buffers)
}

/// The file's materials, each image read once (through the policy) and checked by its header.
fn gltf_materials(
    gltf: &gltf::Document,
    buffers: &[Vec<u8>],
    dir: &Path,
    policy: &ReadPolicy,
) -> Result<Vec<AssetMaterial>, String> {
    let mut images: Vec<Option<Arc<ImageData>>> = vec![None; gltf.images().len()];
    let mut out = Vec::with_capacity(gltf.materials().len());
    for m in gltf.materials() {
        let i = m.index().unwrap_or(0);
        let pbr = m.pbr_metallic_roughness();
        let image = match pbr.base_color_texture() {
            Some(info) => {
                let img = info.texture().source();
                let k = img.index();
                if images[k].is_none() {
                    images[k] = Some(Arc::new(read_image(&img, buffers, dir, policy)?));
                }
                images[k].clone()
            }
            None => None,
        };
        out.push(AssetMaterial {
            name: m.name().map_or_else(|| format!("material{i}"), str::to_string),
            base_color: pbr.base_color_factor(),
            metallic: pbr.metallic_factor().clamp(0.0, 1.0),
            roughness: pbr.roughness_factor().clamp(0.0, 1.0),
            emissive: m.emissive_factor(),
            image,
        });
    }
    Ok(out)
}

/// One image of a glTF file: from a bufferView, a `data:` URI or a file beside the asset.
fn read_image(img: &gltf::Image, buffers: &[Vec<u8>], dir: &Path, policy: &ReadPolicy) -> Result<ImageData, String> {
    let k = img.index();
    let (bytes, name) = match img.source() {
        gltf::image::Source::View { view, .. } => {
            let buffer = buffers.get(view.buffer().index()).ok_or_else(|| format!("image {k} has no buffer"))?;
            let end = view.offset().checked_add(view.length()).filter(|&e| e <= buffer.len());
            let Some(end) = end else {
                return Err(format!("image {k}: buffer view {} runs past its buffer", view.index()));
            };
            (buffer[view.offset()..end].to_vec(), None)
        }
        gltf::image::Source::Uri { uri, .. } => {
            let stem = (!uri.starts_with("data:"))
                .then(|| Path::new(&percent_decode(uri)).file_stem().map(|s| s.to_string_lossy().into_owned()))
                .flatten();
            (read_uri(dir, uri, policy, "image")?, stem)
        }
    };
    let name = img.name().map(str::to_string).or(name).unwrap_or_else(|| format!("image{k}"));
    crate::geom::image_file::probe(&name, Arc::from(bytes)).map_err(|e| format!("image {k} (`{name}`) {e}"))
}

/// `gltf::Gltf::from_slice` without its panics: gltf-json 1.4's validation indexes a
/// primitive's POSITION accessor unchecked, so an index past the accessors panics instead of
/// failing, and `Image::source` unwraps an image's `uri` (or a view's `mimeType`) that
/// validation does not require. Those are checked first, then the crate validates.
pub(crate) fn parse_gltf(bytes: &[u8]) -> Result<gltf::Gltf, String> {
    let gltf::Gltf { document, blob } = gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| e.to_string())?;
    let root = document.into_json();
    let accessors = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            if let Some(bad) = primitive.attributes.values().find(|a| a.value() >= accessors) {
                return Err(format!(
                    "mesh {m} primitive {p} uses accessor {}, but the file has {accessors}",
                    bad.value()
                ));
            }
        }
    }
    // `Image::source` unwraps these two, which validation leaves unchecked as well.
    for (i, image) in root.images.iter().enumerate() {
        let ok = match image.buffer_view {
            Some(_) => image.mime_type.is_some(),
            None => image.uri.is_some(),
        };
        if !ok {
            return Err(format!("image {i} needs a uri, or a bufferView with a mimeType"));
        }
    }
    let document = gltf::Document::from_json(root).map_err(|e| e.to_string())?;
    Ok(gltf::Gltf { document, blob })
}

/// Reads a buffer or image URI (`what`): a base64 `data:` URI or a (percent-encoded) path
/// relative to `dir`. The path is decoded before it is checked, so `%2e%2e/` is judged as the
/// `../` it is; a URI with a scheme (`file:`, `http:`) is refused, never fetched.
fn read_uri(dir: &Path, uri: &str, policy: &ReadPolicy, what: &str) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (header, data) = rest.split_once(',').ok_or("a data: URI without a comma")?;
        if !header.ends_with(";base64") {
            return Err("a data: URI that is not base64".into());
        }
        return base64_decode(data).ok_or_else(|| "a data: URI with invalid base64".into());
    }
    if uri.contains(':') {
        return Err(format!("{what} URI `{uri}` is not a relative file name"));
    }
    let file = dir.join(percent_decode(uri));
    policy.read(&file).map(|(_, bytes)| bytes).map_err(|e| format!("cannot read the {what} `{uri}`: {e}"))
}

/// Decodes `%XX` escapes (a malformed escape is kept as written).
fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            if let (Some(h), Some(l)) = (hex(bytes[i + 1]), hex(bytes[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let value = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            _ => return None,
        } as u32)
    };
    let digits: Vec<u8> = s.bytes().filter(|c| !c.is_ascii_whitespace() && *c != b'=').collect();
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for chunk in digits.chunks(4) {
        if chunk.len() == 1 {
            return None;
        }
        let mut n = 0u32;
        for (k, &c) in chunk.iter().enumerate() {
            n |= value(c)? << (18 - 6 * k);
        }
        out.extend_from_slice(&n.to_be_bytes()[1..chunk.len()]);
    }
    Some(out)
}

/// What the reader will read an accessor as; anything else would make the gltf crate
/// panic (an `unreachable!` on an index type, an element longer than the stride).
#[derive(Clone, Copy)]
enum Expect {
    /// POSITION or NORMAL.
    Vec3F32,
    /// TEXCOORD_0.
    Vec2,
    /// The index accessor.
    Index,
}

/// Checks that an accessor the primitive reads has the type the reader expects, that its
/// stride holds one element and that it lies inside its buffer (all with checked
/// arithmetic), so the reader cannot panic or run off the end of a short or malicious file.
fn check_accessor(accessor: &gltf::Accessor, expect: Expect, buffers: &[Vec<u8>]) -> Result<(), String> {
    use gltf::accessor::{DataType as T, Dimensions as D};
    let i = accessor.index();
    if accessor.sparse().is_some() {
        return Err(format!("accessor {i} is sparse, which is not supported"));
    }
    let ok = match expect {
        Expect::Vec3F32 => accessor.dimensions() == D::Vec3 && accessor.data_type() == T::F32,
        Expect::Vec2 => accessor.dimensions() == D::Vec2 && matches!(accessor.data_type(), T::F32 | T::U8 | T::U16),
        Expect::Index => accessor.dimensions() == D::Scalar && matches!(accessor.data_type(), T::U8 | T::U16 | T::U32),
    };
    if !ok {
        return Err(format!(
            "accessor {i} is {:?} {:?}, which glTF does not allow for this attribute",
            accessor.data_type(),
            accessor.dimensions()
        ));
    }
    let Some(view) = accessor.view() else {
        return Ok(()); // all zeros: nothing to read
    };
    let buffer =
        buffers.get(view.buffer().index()).ok_or_else(|| format!("buffer view {} has no buffer", view.index()))?;
    let view_end = view.offset().checked_add(view.length()).filter(|&e| e <= buffer.len());
    let Some(view_end) = view_end else {
        return Err(format!("buffer view {} runs past its buffer", view.index()));
    };
    let size = accessor.size();
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return Err(format!(
            "buffer view {} has a byteStride of {stride}, less than its {size}-byte elements",
            view.index()
        ));
    }
    if accessor.count() > 0 {
        let last = (accessor.count() - 1)
            .checked_mul(stride)
            .and_then(|l| l.checked_add(accessor.offset()))
            .and_then(|l| l.checked_add(size))
            .and_then(|l| l.checked_add(view.offset()));
        if last.is_none_or(|l| l > view_end) {
            return Err(format!("accessor {i} runs past its buffer view"));
        }
    }
    Ok(())
}

/// Appends one primitive's triangles to `out`, once their count (from the accessors) is
/// charged to `spend`.
fn append_primitive(
    out: &mut Mesh,
    primitive: &gltf::Primitive,
    buffers: &[Vec<u8>],
    world: &Mat4,
    spend: &mut Spend,
) -> Result<(), String> {
    use gltf::mesh::Mode;
    let mode = primitive.mode();
    if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan)
        || !check_primitive(primitive, buffers)?
    {
        return Ok(());
    }
    charge_primitive(primitive, spend)?;
    let reader = primitive.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
    let Some(positions) = reader.read_positions() else {
        return Ok(());
    };
    let positions: Vec<Vec3> = positions.map(Vec3::from).collect();
    let n = positions.len();
    let normals: Option<Vec<Vec3>> = reader.read_normals().map(|it| it.map(Vec3::from).collect());
    let uvs: Vec<Vec2> = match reader.read_tex_coords(0) {
        Some(it) => it.into_f32().map(|[u, v]| Vec2::new(u, 0.0 - v)).collect(),
        None => vec![Vec2::ZERO; n],
    };
    let indices: Vec<u32> = match reader.read_indices() {
        Some(it) => it.into_u32().collect(),
        None => (0..n as u32).collect(),
    };
    if let Some(&i) = indices.iter().find(|&&i| i as usize >= n) {
        return Err(format!("index {i} is out of range for {n} vertices"));
    }
    if normals.as_ref().is_some_and(|v| v.len() != n) || uvs.len() != n {
        return Err("attributes have different counts".into());
    }
    let triangles: Vec<[u32; 3]> = match mode {
        Mode::TriangleStrip => (2..indices.len())
            .map(|k| {
                let t = [indices[k - 2], indices[k - 1], indices[k]];
                if k % 2 == 0 {
                    t
                } else {
                    [t[1], t[0], t[2]]
                }
            })
            .collect(),
        Mode::TriangleFan => (2..indices.len()).map(|k| [indices[0], indices[k - 1], indices[k]]).collect(),
        _ => indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
    };
    drop(indices);
    emit(out, world, &positions, normals, &uvs, &triangles);
    Ok(())
}

/// Checks every accessor the primitive reads ([`check_accessor`]); false when one is
/// empty, so there is nothing to draw.
fn check_primitive(primitive: &gltf::Primitive, buffers: &[Vec<u8>]) -> Result<bool, String> {
    let mut read = Vec::new();
    for (semantic, accessor) in primitive.attributes() {
        match semantic {
            gltf::Semantic::Positions | gltf::Semantic::Normals => read.push((accessor, Expect::Vec3F32)),
            gltf::Semantic::TexCoords(0) => read.push((accessor, Expect::Vec2)),
            _ => {} // never read
        }
    }
    if let Some(indices) = primitive.indices() {
        read.push((indices, Expect::Index));
    }
    for (accessor, expect) in &read {
        check_accessor(accessor, *expect, buffers)?;
        if accessor.count() == 0 {
            return Ok(false);
        }
    }
    Ok(true)
}

/// Charges what reading a (checked) primitive makes, from its accessors' counts: its
/// triangles, with a vertex per position (or three per triangle when flat normals unshare
/// them), and the scratch of reading it (the attributes, the indices and the triangles).
fn charge_primitive(primitive: &gltf::Primitive, spend: &mut Spend) -> Result<(), String> {
    use gltf::mesh::Mode;
    let Some(positions) = primitive.get(&gltf::Semantic::Positions) else {
        return Ok(());
    };
    let n = positions.count() as u64;
    let count = primitive.indices().map_or(n, |a| a.count() as u64);
    let triangles = match primitive.mode() {
        Mode::TriangleStrip | Mode::TriangleFan => count.saturating_sub(2),
        _ => count / 3,
    };
    let flat = primitive.get(&gltf::Semantic::Normals).is_none();
    let vertices = if flat { triangles.saturating_mul(3) } else { n };
    // Positions as read and as placed, normals, UVs; the indices; the triangles.
    let scratch =
        n.saturating_mul(VERTEX_BYTES + 12) + count.saturating_mul(4) + triangles.saturating_mul(TRIANGLE_BYTES);
    spend.charge(vertices, triangles, scratch)
}

/// Appends triangles over `positions` (in the node's frame) to `out`, in world space:
/// with the file's normals, or flat ones on unshared vertices.
fn emit(
    out: &mut Mesh,
    world: &Mat4,
    positions: &[Vec3],
    normals: Option<Vec<Vec3>>,
    uvs: &[Vec2],
    triangles: &[[u32; 3]],
) {
    let linear = Mat3::from_mat4(*world);
    let flip = linear.determinant() < 0.0;
    let normal_matrix = cofactor(linear) * if flip { -1.0 } else { 1.0 };
    let p: Vec<Vec3> = positions.iter().map(|&p| world.transform_point3(p)).collect();
    let order = |t: [u32; 3]| if flip { [t[0], t[2], t[1]] } else { t };
    let vertices = if normals.is_some() { p.len() } else { 3 * triangles.len() };
    out.positions.reserve(vertices);
    out.normals.reserve(vertices);
    out.uvs.reserve(vertices);
    out.indices.reserve(3 * triangles.len());
    match normals {
        Some(normals) => {
            let base = out.positions.len() as u32;
            out.positions.extend_from_slice(&p);
            out.normals.extend(normals.iter().map(|&n| (normal_matrix * n).try_normalize().unwrap_or(Vec3::Y)));
            out.uvs.extend_from_slice(uvs);
            for &t in triangles {
                out.indices.extend(order(t).map(|i| base + i));
            }
        }
        None => {
            // Flat normals need their own vertices per triangle.
            for &t in triangles {
                let t = order(t);
                let [a, b, c] = t.map(|i| p[i as usize]);
                let normal = (b - a).cross(c - a).try_normalize().unwrap_or(Vec3::Y);
                let base = out.positions.len() as u32;
                for i in t {
                    out.positions.push(p[i as usize]);
                    out.normals.push(normal);
                    out.uvs.push(uvs[i as usize]);
                }
                out.indices.extend([base, base + 1, base + 2]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_and_percent_decoding() {
        assert_eq!(base64_decode("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(base64_decode("aGVsbA==").unwrap(), b"hell");
        assert_eq!(base64_decode("aGVs").unwrap(), b"hel");
        assert!(base64_decode("a").is_none());
        assert_eq!(percent_decode("a%20b_%C3%BC.bin"), "a b_ü.bin");
        assert_eq!(percent_decode("100%"), "100%");
    }
}
