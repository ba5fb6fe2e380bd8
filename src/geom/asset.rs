//! Imported assets: a `.glb` / `.gltf` file read into one [`Mesh`] ([`load_glb`]), and
//! that mesh fitted onto a shape's scope box ([`fit_to_scope`]).
//!
//! Only geometry is read: every triangle primitive of the default scene, with its node's
//! world transform baked in. Materials and images are ignored (the rule file chooses the
//! material). Buffers may be the GLB BIN chunk, files beside the asset or base64 `data:`
//! URIs.

use super::Mesh;
use crate::diag::Diagnostic;
use crate::fs::{ReadError, ReadPolicy, DEFAULT_MAX_READ_BYTES};
use crate::lang::codes::Code;
use crate::span::Span;
use glam::{Mat3, Mat4, Vec2, Vec3};
use std::path::Path;

/// Reads every triangle of the default scene (or the first scene; or, with no scene, every
/// root node) of a `.glb` or `.gltf` file into one mesh, in the file's coordinates.
///
/// Normals are transformed with their node and renormalised; a primitive without normals
/// gets flat ones (its vertices are then unshared). Missing `TEXCOORD_0` becomes zeros,
/// and v is flipped back (`v = -v_gltf`) to this crate's convention of v pointing up, which
/// is the inverse of what the exporter writes. Triangle strips and fans are converted;
/// points and lines are skipped.
pub fn load_glb(path: &Path) -> Result<Mesh, String> {
    load_glb_in(path, None)
}

/// [`load_glb`] under a read policy: the asset itself and every buffer file it names must be
/// regular files inside the policy's folders and under its size cap (see [`crate::fs`]).
/// Without a policy, the asset's own folder is the root and the default cap applies.
pub fn load_glb_in(path: &Path, policy: Option<&ReadPolicy>) -> Result<Mesh, String> {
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
    let gltf::Gltf { document: gltf, mut blob } = parse_gltf(&bytes).map_err(|e| fail(e.to_string()))?;

    let mut buffers: Vec<Vec<u8>> = Vec::new();
    for buffer in gltf.buffers() {
        // A declared length is only a claim; refuse a huge one before reading anything for it.
        if buffer.length() as u64 > policy.max_bytes() {
            return Err(fail(format!(
                "buffer {} declares {} bytes, more than the read limit of {} bytes",
                buffer.index(),
                buffer.length(),
                policy.max_bytes()
            )));
        }
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => blob.take().ok_or_else(|| fail("the BIN chunk is missing".into()))?,
            gltf::buffer::Source::Uri(uri) => read_uri(dir, uri, policy).map_err(fail)?,
        };
        if data.len() < buffer.length() {
            return Err(fail(format!(
                "buffer {} has {} bytes, expected {}",
                buffer.index(),
                data.len(),
                buffer.length()
            )));
        }
        buffers.push(data);
    }

    let mut out = Mesh::new();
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
            return Err(fail("the node hierarchy has a cycle or shared children".into()));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(mesh) = node.mesh() {
            for primitive in mesh.primitives() {
                append_primitive(&mut out, &primitive, &buffers, &world)
                    .map_err(|e| fail(format!("mesh {} primitive {}: {e}", mesh.index(), primitive.index())))?;
            }
        }
        let children: Vec<gltf::Node> = node.children().collect();
        stack.extend(children.into_iter().rev().map(|c| (c, world)));
    }
    Ok(out)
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

/// Reads a buffer URI: a base64 `data:` URI or a (percent-encoded) path relative to `dir`.
/// The path is decoded before it is checked, so `%2e%2e/` is judged as the `../` it is.
fn read_uri(dir: &Path, uri: &str, policy: &ReadPolicy) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (header, data) = rest.split_once(',').ok_or("a data: URI without a comma")?;
        if !header.ends_with(";base64") {
            return Err("a data: URI that is not base64".into());
        }
        return base64_decode(data).ok_or_else(|| "a data: URI with invalid base64".into());
    }
    if uri.contains(':') {
        return Err(format!("buffer URI `{uri}` is not a relative file name"));
    }
    let file = dir.join(percent_decode(uri));
    policy.read(&file).map(|(_, bytes)| bytes).map_err(|e| format!("cannot read the buffer `{uri}`: {e}"))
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

/// Decodes `%XX` escapes (a malformed escape is kept as written).
pub(crate) fn percent_decode(s: &str) -> String {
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

fn append_primitive(
    out: &mut Mesh,
    primitive: &gltf::Primitive,
    buffers: &[Vec<u8>],
    world: &Mat4,
) -> Result<(), String> {
    use gltf::mesh::Mode;
    let mode = primitive.mode();
    if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
        return Ok(());
    }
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
            return Ok(()); // nothing to draw
        }
    }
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

    let linear = Mat3::from_mat4(*world);
    let flip = linear.determinant() < 0.0;
    let normal_matrix = cofactor(linear) * if flip { -1.0 } else { 1.0 };
    let p: Vec<Vec3> = positions.iter().map(|&p| world.transform_point3(p)).collect();
    let order = |t: [u32; 3]| if flip { [t[0], t[2], t[1]] } else { t };
    match normals {
        Some(normals) => {
            let base = out.positions.len() as u32;
            out.positions.extend_from_slice(&p);
            out.normals.extend(normals.iter().map(|&n| (normal_matrix * n).try_normalize().unwrap_or(Vec3::Y)));
            out.uvs.extend_from_slice(&uvs);
            for t in triangles {
                out.indices.extend(order(t).map(|i| base + i));
            }
        }
        None => {
            // Flat normals need their own vertices per triangle.
            for t in triangles {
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
    Ok(())
}

/// `det(m) · m⁻ᵀ`, defined even when `m` is singular: transforms normals.
fn cofactor(m: Mat3) -> Mat3 {
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    Mat3::from_cols(b.cross(c), c.cross(a), a.cross(b))
}

/// Scales and translates `mesh` so that its bounding box becomes `[0, sx] × [0, sy] × [0, sz]`.
///
/// Each axis is scaled on its own (so the fit is not proportional); an axis along which
/// the asset has no extent stays flat at 0. Normals follow the scale (and stay unit);
/// UVs are kept. An empty mesh is returned unchanged.
pub fn fit_to_scope(mesh: &Mesh, size: Vec3) -> Mesh {
    if mesh.positions.is_empty() {
        return mesh.clone();
    }
    let (min, max) = bounds(&mesh.positions);
    let extent = max - min;
    let scale = Vec3::select(extent.cmpgt(Vec3::ZERO), size / extent, Vec3::ONE);
    let linear = Mat3::from_diagonal(scale);
    let det = linear.determinant();
    let normal_matrix = cofactor(linear) * if det < 0.0 { -1.0 } else { 1.0 };
    let mut out = mesh.clone();
    for p in &mut out.positions {
        *p = (*p - min) * scale;
    }
    for n in &mut out.normals {
        *n = (normal_matrix * *n).try_normalize().unwrap_or(*n);
    }
    if det < 0.0 {
        for t in out.indices.chunks_exact_mut(3) {
            t.swap(1, 2);
        }
    }
    out
}

fn bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    points
        .iter()
        .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)))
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
