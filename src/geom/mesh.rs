//! Plain-data triangle meshes. Generators in [`crate::geom`] write them; the exporter
//! only reads them. Coordinates are metres in the local frame of one shape's scope
//! (the scope box spans `[0, sx] × [0, sy] × [0, sz]`), UVs are in metres too
//! (world-scaled projection) until the mesher applies `uv(scale)`.

use glam::{Vec2, Vec3};

/// An indexed triangle list with per-vertex normals and UVs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Unit normals, one per vertex.
    pub normals: Vec<Vec3>,
    /// Texture coordinates, one per vertex.
    pub uvs: Vec<Vec2>,
    /// Triangles, three indices each, counter-clockwise seen from outside.
    pub indices: Vec<u32>,
}

impl Mesh {
    /// An empty mesh.
    pub fn new() -> Mesh {
        Mesh::default()
    }
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }
    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }
    /// True when there is nothing to draw.
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }
}

/// Edge length below which two positions count as the same point when meshes are
/// compared for watertightness or welded (metres).
pub const WELD_EPSILON: f32 = 1e-5;

/// A triangle is degenerate when twice its area is at most this fraction of its
/// longest edge squared (its height is under ~1e-6 of its longest edge).
const DEGENERATE_RATIO: f64 = 1e-6;

fn quantize(p: Vec3) -> [i64; 3] {
    let q = |x: f32| (x as f64 / WELD_EPSILON as f64).round() as i64;
    [q(p.x), q(p.y), q(p.z)]
}

/// Editing, checking and measuring meshes.
impl Mesh {
    /// Adds one vertex and returns its index.
    pub fn push_vertex(&mut self, position: Vec3, normal: Vec3, uv: Vec2) -> u32 {
        let i = self.positions.len() as u32;
        self.positions.push(position);
        self.normals.push(normal);
        self.uvs.push(uv);
        i
    }

    /// Adds one triangle (counter-clockwise seen from outside).
    pub fn push_triangle(&mut self, a: u32, b: u32, c: u32) {
        self.indices.extend_from_slice(&[a, b, c]);
    }

    /// Appends `other`'s vertices and triangles to this mesh.
    pub fn append(&mut self, other: &Mesh) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.normals.extend_from_slice(&other.normals);
        self.uvs.extend_from_slice(&other.uvs);
        self.indices.extend(other.indices.iter().map(|i| i + base));
    }

    /// A copy moved by `m`. Normals go through the inverse transpose and are
    /// renormalized; a mirroring transform (negative determinant) flips the winding so
    /// triangles stay counter-clockwise from outside. UVs are kept as they are. A
    /// singular transform flattens the solid to nothing and gives an empty mesh.
    pub fn transformed(&self, m: glam::Affine3A) -> Mesh {
        let linear = glam::Mat3::from(m.matrix3);
        let det = linear.determinant();
        if det == 0.0 || !det.is_finite() {
            return Mesh::new();
        }
        let normal_matrix = linear.inverse().transpose();
        let mut out = Mesh {
            positions: self.positions.iter().map(|&p| m.transform_point3(p)).collect(),
            normals: self.normals.iter().map(|&n| (normal_matrix * n).normalize_or_zero()).collect(),
            uvs: self.uvs.clone(),
            indices: self.indices.clone(),
        };
        if det < 0.0 {
            for tri in out.indices.chunks_exact_mut(3) {
                tri.swap(1, 2);
            }
        }
        out
    }

    /// Multiplies every UV by `k` (the `uv(scale)` operation: UVs are metres until then).
    pub fn scale_uvs(&mut self, k: f32) {
        for uv in &mut self.uvs {
            *uv *= k;
        }
    }

    /// The axis-aligned box `(min, max)` around all vertices, `None` without vertices.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let first = *self.positions.first()?;
        Some(self.positions.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
    }

    /// Checks the invariants every generator promises: one normal and one UV per
    /// vertex, all finite; unit normals (±1e-3); whole triangles with indices in range;
    /// no degenerate (zero-area or needle-thin) triangles. The error names the first
    /// offending vertex or triangle.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.positions.len();
        if self.normals.len() != n || self.uvs.len() != n {
            return Err(format!(
                "attribute lengths differ: {} positions, {} normals, {} uvs",
                n,
                self.normals.len(),
                self.uvs.len()
            ));
        }
        if self.indices.len() % 3 != 0 {
            return Err(format!("{} indices is not a whole number of triangles", self.indices.len()));
        }
        for (i, ((p, nrm), uv)) in self.positions.iter().zip(&self.normals).zip(&self.uvs).enumerate() {
            if !p.is_finite() || !nrm.is_finite() || !uv.is_finite() {
                return Err(format!("vertex {i} is not finite: {p} {nrm} {uv}"));
            }
            if (nrm.length() - 1.0).abs() > 1e-3 {
                return Err(format!("vertex {i} normal {nrm} has length {}", nrm.length()));
            }
        }
        for (t, tri) in self.indices.chunks_exact(3).enumerate() {
            if let Some(&bad) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(format!("triangle {t} uses vertex {bad}, but there are {n} vertices"));
            }
            let [a, b, c] = [0, 1, 2].map(|k| self.positions[tri[k] as usize].as_dvec3());
            let twice_area = (b - a).cross(c - a).length();
            let longest = (b - a).length_squared().max((c - b).length_squared()).max((a - c).length_squared());
            if longest == 0.0 || twice_area <= DEGENERATE_RATIO * longest {
                return Err(format!("triangle {t} {tri:?} is degenerate (area {})", twice_area / 2.0));
            }
        }
        Ok(())
    }

    /// Number of edges not shared by exactly two triangles running along them in
    /// opposite directions, with vertices matched by position (quantized to
    /// `WELD_EPSILON`), so UV and normal seams do not count. 0 means the mesh is a
    /// closed, consistently oriented surface (watertight).
    pub fn open_edges(&self) -> usize {
        use std::collections::HashMap;
        // (forward uses, backward uses) per undirected edge
        let mut edges: HashMap<([i64; 3], [i64; 3]), (u32, u32)> = HashMap::new();
        let mut collapsed = 0;
        for tri in self.indices.chunks_exact(3) {
            for k in 0..3 {
                let a = quantize(self.positions[tri[k] as usize]);
                let b = quantize(self.positions[tri[(k + 1) % 3] as usize]);
                if a == b {
                    collapsed += 1;
                } else if a < b {
                    edges.entry((a, b)).or_default().0 += 1;
                } else {
                    edges.entry((b, a)).or_default().1 += 1;
                }
            }
        }
        collapsed + edges.values().filter(|&&uses| uses != (1, 1)).count()
    }

    /// Enclosed volume in cubic metres by the divergence theorem. Positive for a closed
    /// mesh whose triangles face outward; meaningless for an open one.
    pub fn volume(&self) -> f32 {
        let sum: f64 = self
            .indices
            .chunks_exact(3)
            .map(|tri| {
                let [a, b, c] = [0, 1, 2].map(|k| self.positions[tri[k] as usize].as_dvec3());
                a.dot(b.cross(c))
            })
            .sum();
        (sum / 6.0) as f32
    }

    /// Merges vertices whose position, normal and UV are bit-identical, keeping the
    /// first of each in order. Generators emit shared vertices twice and call this.
    pub fn dedup_vertices(&mut self) {
        use std::collections::HashMap;
        let mut seen: HashMap<[u32; 8], u32> = HashMap::with_capacity(self.positions.len());
        let mut remap = Vec::with_capacity(self.positions.len());
        let mut out = Mesh::new();
        for i in 0..self.positions.len() {
            let (p, n, uv) = (self.positions[i], self.normals[i], self.uvs[i]);
            let key = [p.x, p.y, p.z, n.x, n.y, n.z, uv.x, uv.y].map(f32::to_bits);
            let j = *seen.entry(key).or_insert_with(|| out.push_vertex(p, n, uv));
            remap.push(j);
        }
        out.indices = self.indices.iter().map(|&i| remap[i as usize]).collect();
        *self = out;
    }

    /// Recomputes normals so shading is smooth across edges whose dihedral angle is
    /// below `crease_deg` degrees and flat across sharper ones, and welds vertices that
    /// end up with the same position (within `WELD_EPSILON`), UV and smoothing group.
    ///
    /// Around each vertex position the triangles are grouped by walking across shared
    /// edges that are smooth; each group gets the angle-weighted mean of its face
    /// normals. UV seams stay split. Edges used by more than two triangles are creases.
    pub fn weld_smooth(&mut self, crease_deg: f32) {
        use std::collections::HashMap;
        let tri_count = self.indices.len() / 3;
        if tri_count == 0 {
            return;
        }
        // Position ids.
        let mut pid_of: HashMap<[i64; 3], u32> = HashMap::new();
        let pid: Vec<u32> = self
            .positions
            .iter()
            .map(|&p| {
                let next = pid_of.len() as u32;
                *pid_of.entry(quantize(p)).or_insert(next)
            })
            .collect();
        let corner_pos = |c: usize| self.positions[self.indices[c] as usize].as_dvec3();
        let face_normal: Vec<glam::DVec3> = (0..tri_count)
            .map(|t| {
                let [a, b, c] = [0, 1, 2].map(|k| corner_pos(3 * t + k));
                (b - a).cross(c - a).normalize_or_zero()
            })
            .collect();
        // Union-find over corners (3 * triangle + k).
        let mut parent: Vec<usize> = (0..3 * tri_count).collect();
        fn find(parent: &mut [usize], mut x: usize) -> usize {
            while parent[x] != x {
                parent[x] = parent[parent[x]];
                x = parent[x];
            }
            x
        }
        // Undirected edge -> [(corner at the smaller pid, corner at the larger pid)].
        let mut edges: HashMap<(u32, u32), Vec<(usize, usize)>> = HashMap::new();
        for t in 0..tri_count {
            for k in 0..3 {
                let (ca, cb) = (3 * t + k, 3 * t + (k + 1) % 3);
                let (pa, pb) = (pid[self.indices[ca] as usize], pid[self.indices[cb] as usize]);
                if pa == pb {
                    continue;
                }
                let entry = if pa < pb { (ca, cb) } else { (cb, ca) };
                edges.entry((pa.min(pb), pa.max(pb))).or_default().push(entry);
            }
        }
        let cos_crease = (crease_deg.clamp(0.0, 180.0) as f64).to_radians().cos();
        let mut edge_list: Vec<_> = edges.into_values().collect();
        edge_list.sort_unstable(); // deterministic union order
        for uses in edge_list {
            if let [(a1, b1), (a2, b2)] = uses[..] {
                let (n1, n2) = (face_normal[a1 / 3], face_normal[a2 / 3]);
                if n1 != glam::DVec3::ZERO && n2 != glam::DVec3::ZERO && n1.dot(n2) >= cos_crease {
                    for (x, y) in [(a1, a2), (b1, b2)] {
                        let (rx, ry) = (find(&mut parent, x), find(&mut parent, y));
                        parent[rx.max(ry)] = rx.min(ry);
                    }
                }
            }
        }
        // Angle-weighted normal sums per group.
        let mut sum = vec![glam::DVec3::ZERO; 3 * tri_count];
        for c in 0..3 * tri_count {
            let t = c / 3;
            let k = c % 3;
            let p = corner_pos(c);
            let e1 = (corner_pos(3 * t + (k + 1) % 3) - p).normalize_or_zero();
            let e2 = (corner_pos(3 * t + (k + 2) % 3) - p).normalize_or_zero();
            let angle = e1.dot(e2).clamp(-1.0, 1.0).acos();
            let root = find(&mut parent, c);
            sum[root] += face_normal[t] * angle;
        }
        // New vertices keyed by (position id, uv, group).
        let mut out = Mesh::new();
        let mut key_of: HashMap<(u32, [i64; 2], usize), u32> = HashMap::new();
        let mut indices = Vec::with_capacity(self.indices.len());
        for c in 0..3 * tri_count {
            let v = self.indices[c] as usize;
            let root = find(&mut parent, c);
            let uv = self.uvs[v];
            let uv_key = quantize(uv.extend(0.0));
            let key = (pid[v], [uv_key[0], uv_key[1]], root);
            let normal = match sum[root].try_normalize() {
                Some(n) => n.as_vec3(),
                None => self.normals[v].try_normalize().unwrap_or(Vec3::Y),
            };
            let position = self.positions[v];
            let j = *key_of.entry(key).or_insert_with(|| out.push_vertex(position, normal, uv));
            indices.push(j);
        }
        out.indices = indices;
        *self = out;
    }
}

/// Checks shared by the generators' tests.
#[cfg(test)]
pub(crate) mod testing {
    use super::Mesh;
    use glam::Vec3;
    use std::collections::HashSet;

    /// Vertices whose position, normal and uv all equal an earlier vertex's.
    pub fn duplicate_vertices(m: &Mesh) -> usize {
        let mut seen = HashSet::new();
        (0..m.positions.len())
            .filter(|&i| {
                let (p, n, t) = (m.positions[i], m.normals[i], m.uvs[i]);
                !seen.insert([p.x, p.y, p.z, n.x, n.y, n.z, t.x, t.y].map(f32::to_bits))
            })
            .count()
    }

    /// A valid, watertight, outward-facing solid without duplicate vertices, whose
    /// vertex normals agree with their triangles' geometric normals.
    pub fn assert_closed(m: &Mesh, what: &str) {
        assert!(!m.is_empty(), "{what}: empty");
        if let Err(e) = m.validate() {
            panic!("{what}: {e}");
        }
        assert_eq!(m.open_edges(), 0, "{what}: open edges");
        assert!(m.volume() > 0.0, "{what}: volume {} not positive", m.volume());
        assert_eq!(duplicate_vertices(m), 0, "{what}: duplicate vertices");
        for (t, tri) in m.indices.chunks_exact(3).enumerate() {
            let [a, b, c] = [0, 1, 2].map(|k| m.positions[tri[k] as usize]);
            let g = (b - a).cross(c - a).normalize();
            for &i in tri {
                let d = g.dot(m.normals[i as usize]);
                assert!(d > 0.0, "{what}: triangle {t} vertex {i} normal disagrees ({d})");
            }
        }
    }

    /// [`assert_closed`], and normals point away from `centre` on average per triangle
    /// (for solids star-shaped about `centre`).
    pub fn assert_star_solid(m: &Mesh, centre: Vec3, what: &str) {
        assert_closed(m, what);
        for (t, tri) in m.indices.chunks_exact(3).enumerate() {
            let s: f32 = tri.iter().map(|&i| m.normals[i as usize].dot(m.positions[i as usize] - centre)).sum();
            assert!(s > 0.0, "{what}: triangle {t} faces the centre");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::testing::*;
    use super::*;
    use crate::geom::prims::{cuboid, cylinder, sphere};
    use glam::{Affine3A, Quat};

    fn tetra() -> Mesh {
        let mut m = Mesh::new();
        let p = [Vec3::ZERO, Vec3::X, Vec3::Z, Vec3::Y];
        // faces counter-clockwise from outside
        for [a, b, c] in [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]] {
            let n = (p[b] - p[a]).cross(p[c] - p[a]).normalize();
            let i = m.push_vertex(p[a], n, Vec2::ZERO);
            m.push_vertex(p[b], n, Vec2::X);
            m.push_vertex(p[c], n, Vec2::Y);
            m.push_triangle(i, i + 1, i + 2);
        }
        m
    }

    #[test]
    fn tetrahedron_is_closed_with_volume_a_sixth() {
        let m = tetra();
        assert_closed(&m, "tetra");
        assert!((m.volume() - 1.0 / 6.0).abs() < 1e-6);
    }

    #[test]
    fn removing_a_triangle_opens_three_edges() {
        let mut m = tetra();
        m.indices.truncate(9);
        assert_eq!(m.open_edges(), 3);
    }

    #[test]
    fn flipped_triangle_is_an_open_edge_set() {
        let mut m = tetra();
        m.indices.swap(1, 2);
        assert_eq!(m.open_edges(), 3);
    }

    #[test]
    fn validate_names_each_broken_invariant() {
        let good = tetra();
        assert!(good.validate().is_ok());
        let mut m = good.clone();
        m.normals[0] = Vec3::new(0.0, 2.0, 0.0);
        assert!(m.validate().unwrap_err().contains("normal"));
        let mut m = good.clone();
        m.uvs.pop();
        assert!(m.validate().unwrap_err().contains("lengths"));
        let mut m = good.clone();
        m.positions[3].x = f32::NAN;
        assert!(m.validate().unwrap_err().contains("finite"));
        let mut m = good.clone();
        m.indices[4] = 99;
        assert!(m.validate().unwrap_err().contains("99"));
        let mut m = good.clone();
        m.positions[1] = m.positions[0];
        assert!(m.validate().unwrap_err().contains("degenerate"));
        let mut m = good;
        m.indices.push(0);
        assert!(m.validate().is_err());
    }

    #[test]
    fn append_offsets_indices() {
        let mut m = tetra();
        let other = tetra().transformed(Affine3A::from_translation(Vec3::splat(5.0)));
        m.append(&other);
        assert_eq!(m.vertex_count(), 24);
        assert_eq!(m.triangle_count(), 8);
        assert_closed(&m, "two tetras");
        assert!((m.volume() - 2.0 / 6.0).abs() < 1e-5);
    }

    #[test]
    fn transform_keeps_normals_perpendicular_and_outward() {
        let m = cuboid(Vec3::new(1.0, 2.0, 3.0));
        let xf = Affine3A::from_scale_rotation_translation(
            Vec3::new(2.0, 0.5, 1.0),
            Quat::from_rotation_y(0.7) * Quat::from_rotation_x(0.3),
            Vec3::new(1.0, -2.0, 3.0),
        );
        let t = m.transformed(xf);
        assert_closed(&t, "scaled box");
        assert!((t.volume() - 6.0).abs() < 1e-4);
        // a sheared sphere's normals stay perpendicular to its surface
        let s = sphere(Vec3::ONE, 16)
            .transformed(Affine3A::from_cols_array(&[1.0, 0.0, 0.0, 0.8, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]));
        s.validate().unwrap();
        assert_eq!(s.open_edges(), 0);
        for tri in s.indices.chunks_exact(3) {
            let [a, b, c] = [0, 1, 2].map(|k| s.positions[tri[k] as usize]);
            let g = (b - a).cross(c - a).normalize();
            assert!(tri.iter().all(|&i| g.dot(s.normals[i as usize]) > 0.8));
        }
    }

    #[test]
    fn mirroring_flips_winding() {
        let m = cylinder(Vec3::ONE, 12);
        let t = m.transformed(Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0)));
        assert_closed(&t, "mirrored cylinder");
        assert!((t.volume() - m.volume()).abs() < 1e-6);
    }

    #[test]
    fn singular_transform_gives_empty_mesh() {
        let t = tetra().transformed(Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0)));
        assert!(t.is_empty());
    }

    #[test]
    fn bounds_and_uv_scale() {
        assert_eq!(Mesh::new().bounds(), None);
        let mut m = cuboid(Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(m.bounds(), Some((Vec3::ZERO, Vec3::new(1.0, 2.0, 3.0))));
        m.scale_uvs(0.5);
        let max_u = m.uvs.iter().map(|t| t.x).fold(0.0, f32::max);
        assert_eq!(max_u, 1.5);
    }

    /// Every triangle with its own three vertices and its face normal.
    fn facetted(m: &Mesh) -> Mesh {
        let mut out = Mesh::new();
        for tri in m.indices.chunks_exact(3) {
            let [a, b, c] = [0, 1, 2].map(|k| m.positions[tri[k] as usize]);
            let n = (b - a).cross(c - a).normalize();
            for &i in tri {
                out.push_vertex(m.positions[i as usize], n, m.uvs[i as usize]);
            }
            let k = out.vertex_count() as u32;
            out.push_triangle(k - 3, k - 2, k - 1);
        }
        out
    }

    #[test]
    fn weld_smooth_keeps_box_corners_sharp() {
        let mut m = facetted(&cuboid(Vec3::ONE));
        assert_eq!(m.vertex_count(), 36);
        m.weld_smooth(30.0);
        assert_eq!(m.vertex_count(), 24);
        assert_closed(&m, "welded box");
        for (n, p) in m.normals.iter().zip(&m.positions) {
            assert_eq!(n.abs().max_element(), 1.0, "flat normal at {p}");
        }
    }

    #[test]
    fn weld_smooth_rounds_a_sphere_and_creases_a_cylinder() {
        let reference = sphere(Vec3::splat(2.0), 24);
        let mut m = facetted(&reference);
        m.weld_smooth(40.0);
        assert_closed(&m, "welded sphere");
        for (n, p) in m.normals.iter().zip(&m.positions) {
            assert!(n.dot((*p - Vec3::ONE).normalize()) > 0.999, "smooth at {p}");
        }
        // UV seams and the pole fans keep their split vertices, nothing else is split
        assert!(m.vertex_count() <= reference.vertex_count());

        let mut c = facetted(&cylinder(Vec3::new(2.0, 1.0, 2.0), 24));
        c.weld_smooth(30.0);
        assert_closed(&c, "welded cylinder");
        for (n, p) in c.normals.iter().zip(&c.positions) {
            let on_cap = n.y.abs() > 0.999;
            let on_side = n.y.abs() < 1e-6;
            assert!(on_cap || on_side, "cap/side crease kept at {p}: {n}");
        }
    }

    #[test]
    fn dedup_merges_identical_vertices_only() {
        let mut m = tetra();
        let n = m.vertex_count();
        m.dedup_vertices();
        assert_eq!(m.vertex_count(), n, "different normals stay apart");
        let mut two = cuboid(Vec3::ONE);
        two.append(&cuboid(Vec3::ONE));
        two.dedup_vertices();
        assert_eq!(two.vertex_count(), 24);
        assert_eq!(two.triangle_count(), 24);
    }
}
