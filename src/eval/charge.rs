//! What a terminal's mesh costs the memory budget, known from the tree alone: the mesher
//! charges distinct meshes with it, and the derivation adds up the same charges as it goes
//! (so a model of too many distinct meshes stops during the derive). It lives here, beside
//! the tree's geometry, because the derivation may not read the mesher.

use super::tree::Geom;
use crate::geom::Mesh;
use glam::Vec3;

/// The first words of the key of a geometry that needs no polygon or profile (a box, a
/// cylinder, a sphere, an arch), and how many of the three there are.
pub(crate) fn simple_key(geom: &Geom) -> Option<([u32; 3], usize)> {
    Some(match *geom {
        Geom::Cuboid => ([3, 0, 0], 1),
        Geom::Cylinder => ([4, 0, 0], 1),
        Geom::Sphere => ([5, 0, 0], 1),
        Geom::Arch { kind, rise } => ([9, kind as u32, rise.to_bits()], 3),
        _ => return None,
    })
}

/// What a distinct mesh is charged against the memory budget in the first pass: its key
/// in the table, and (twice its least size) the buffer holding the mesh again and the
/// JSON its accessors and views.
pub(crate) fn unique_charge(least: usize, key_words: usize) -> usize {
    2 * least + 4 * key_words + 1024
}

/// For a terminal whose mesh needs no polygon (a box, cylinder, sphere or arch): a 64-bit
/// fingerprint of its mesh key and what the mesher charges it as a distinct mesh. The
/// derivation adds these up as it goes when the tree is to be meshed: different keys may
/// share a fingerprint but equal keys never differ, so the sum is at most what the mesher
/// counts, and a model of too many distinct meshes stops during the derive (1.99 M boxes of
/// random heights derived to the end first, then failed here) while one the mesher would
/// take never does.
pub fn simple_mesh_charge(geom: &Geom, size: Vec3, uv: f32) -> Option<(u64, usize)> {
    let (head, n) = simple_key(geom)?;
    let mut h = 0x243F_6A88_85A3_08D3u64;
    for w in head[..n].iter().chain(&[size.x.to_bits(), size.y.to_bits(), size.z.to_bits(), uv.to_bits()]) {
        // splitmix64's finaliser over each word.
        let mut x = (h ^ *w as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
        x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        h = x ^ (x >> 31);
    }
    let least = match geom {
        Geom::Cuboid if size.is_finite() && size.min_element() > 0.0 => CUBOID_BYTES,
        _ => std::mem::size_of::<Mesh>(),
    };
    Some((h, unique_charge(least, n + 4)))
}

/// A box's mesh: 24 vertices and 36 indices.
pub(crate) const CUBOID_BYTES: usize = std::mem::size_of::<Mesh>() + 24 * 32 + 36 * 4;
