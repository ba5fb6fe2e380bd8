//! The glTF binary buffer as it is laid out, not as one block of bytes: its views are
//! placed while the document is built, but the largest parts are only referenced, and
//! their bytes are made as the file is written.
//!
//! - Mesh geometry is made while the document is built (its POSITION bounds go into the
//!   JSON), into the buffer's own bytes.
//! - Images (generated PNGs, a rule's or an asset's own files) are shared, not copied.
//! - Instance attributes (`EXT_mesh_gpu_instancing`'s TRANSLATION, ROTATION and SCALE:
//!   nearly all of a city's buffer) are written from the scene's nodes a window at a
//!   time, on the current pool's threads, while the window before is being written out.
//!
//! So writing a `.glb` never holds the buffer whole; [`Buffer::to_vec`] makes it when the
//! bytes themselves are wanted (a `.gltf`'s `.bin`, named by a hash of its content; a
//! `.glb` in memory). Every element has its own place, so the bytes are the same for any
//! number of threads and any window.

use crate::scene::{Scene, SceneNode};
use gltf_json as json;
use json::validation::{Checked::Valid, USize64};
use rayon::prelude::*;
use std::io::{self, Write};
use std::sync::Arc;

/// Instance elements one task of a parallel fill handles at least.
const CHUNK: usize = 4096;

/// Instance elements made per window: 3–4 MiB for 12- and 16-byte elements.
const WINDOW: usize = 1 << 18;

/// Writes one instance attribute element of a node (12 or 16 bytes).
pub(crate) type Fill = Box<dyn Fn(&mut [u8], &SceneNode) + Send + Sync>;

/// One part of the buffer, in order.
enum Part {
    /// Bytes made while the document was built.
    Bytes(Vec<u8>),
    /// Bytes shared with their owner: a generated PNG with the texture cache, an image
    /// file's own bytes with the scene's material.
    Shared(Arc<[u8]>),
    /// Instance attribute elements of `size` bytes: for each `(list, fill)`, one per node
    /// of `lists[list]`, made by `fill`.
    Members { size: usize, runs: Vec<(usize, Fill)> },
}

/// The binary buffer of a document and its views.
pub(crate) struct Buffer<'s> {
    scene: &'s Scene,
    parts: Vec<Part>,
    /// Bytes being appended to (the last part, not yet closed).
    data: Vec<u8>,
    /// Bytes in `parts`.
    closed: usize,
    /// Node lists that instance parts make one element per node of.
    lists: Vec<Vec<u32>>,
    /// The views, in the order they were placed.
    pub views: Vec<json::buffer::View>,
}

impl<'s> Buffer<'s> {
    /// An empty buffer whose instance parts read `scene`'s nodes.
    pub fn new(scene: &'s Scene) -> Buffer<'s> {
        Buffer { scene, parts: Vec::new(), data: Vec::new(), closed: 0, lists: Vec::new(), views: Vec::new() }
    }

    /// Its length in bytes.
    pub fn len(&self) -> usize {
        self.closed + self.data.len()
    }

    /// Whether it has no bytes.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The bytes being appended to, for geometry made in place.
    pub fn data(&mut self) -> &mut Vec<u8> {
        &mut self.data
    }

    /// Closes the view that started at `start` (a [`Buffer::len`] taken before its bytes
    /// were added), padding the buffer to 4 bytes.
    pub fn view(&mut self, start: usize, target: Option<json::buffer::Target>) -> json::Index<json::buffer::View> {
        let len = self.len() - start;
        let pad = self.len().next_multiple_of(4) - self.len();
        self.data.extend(std::iter::repeat_n(0, pad));
        json::Index::push(
            &mut self.views,
            json::buffer::View {
                buffer: json::Index::new(0),
                byte_length: USize64(len as u64),
                byte_offset: (start > 0).then_some(USize64(start as u64)),
                byte_stride: None,
                name: None,
                target: target.map(Valid),
                extensions: None,
                extras: None,
            },
        )
    }

    /// Ends the bytes being appended to, before a part of another kind.
    fn close(&mut self) {
        if !self.data.is_empty() {
            self.closed += self.data.len();
            self.parts.push(Part::Bytes(std::mem::take(&mut self.data)));
        }
    }

    fn push(&mut self, part: Part, len: usize) {
        self.close();
        self.closed += len;
        self.parts.push(part);
    }

    /// A view of bytes shared with their owner (an image: a generated PNG, or an image
    /// file's own bytes), not copied.
    pub fn shared(&mut self, bytes: Arc<[u8]>) -> json::Index<json::buffer::View> {
        let start = self.len();
        let len = bytes.len();
        self.push(Part::Shared(bytes), len);
        self.view(start, None)
    }

    /// Keeps a list of scene nodes for instance views; returns its number.
    pub fn list(&mut self, nodes: Vec<u32>) -> usize {
        self.lists.push(nodes);
        self.lists.len() - 1
    }

    /// The nodes of list `list`.
    pub fn nodes(&self, list: usize) -> &[u32] {
        &self.lists[list]
    }

    /// A view (no target: not vertex data) of `size`-byte elements: for each run, one per
    /// node of its list, made by its fill when the buffer is written. `size` is a multiple
    /// of 4.
    pub fn members(&mut self, size: usize, runs: Vec<(usize, Fill)>) -> json::Index<json::buffer::View> {
        debug_assert_eq!(size % 4, 0);
        let start = self.len();
        let len = size * runs.iter().map(|(l, _)| self.lists[*l].len()).sum::<usize>();
        self.push(Part::Members { size, runs }, len);
        self.view(start, None)
    }

    /// Writes the buffer to `out`, making the instance parts a window at a time on the
    /// current pool's threads while the window before is written.
    pub fn write_to<W: Write + Send>(&self, out: &mut W) -> io::Result<()> {
        for part in &self.parts {
            match part {
                Part::Bytes(b) => out.write_all(b)?,
                Part::Shared(b) => out.write_all(b)?,
                Part::Members { size, runs } => self.write_members(*size, runs, out)?,
            }
        }
        out.write_all(&self.data)
    }

    /// The buffer's bytes.
    pub fn to_vec(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.len());
        self.write_to(&mut out).expect("writing to memory cannot fail");
        out
    }

    /// Writes a part of instance elements: each window is made while the one before is
    /// written, both as jobs of the pool (the first writes nothing), so a window is made on
    /// the pool's threads even when this is called from outside the pool.
    fn write_members<W: Write + Send>(&self, size: usize, runs: &[(usize, Fill)], out: &mut W) -> io::Result<()> {
        let total: usize = runs.iter().map(|(l, _)| self.lists[*l].len()).sum();
        let (mut ready, mut next) = (Vec::new(), Vec::new());
        let mut at = 0;
        loop {
            let (written, ()) = rayon::join(
                || out.write_all(&ready),
                || {
                    next.clear();
                    if at < total {
                        self.fill_window(size, runs, at, &mut next);
                    }
                },
            );
            written?;
            if next.is_empty() {
                return Ok(());
            }
            at += next.len() / size;
            std::mem::swap(&mut ready, &mut next);
        }
    }

    /// Makes into `out` (emptied first) the elements from number `from` of the runs laid end
    /// to end, at most [`WINDOW`] of them.
    fn fill_window(&self, size: usize, runs: &[(usize, Fill)], from: usize, out: &mut Vec<u8>) {
        let mut skip = from;
        let mut room = WINDOW;
        out.clear();
        for (list, fill) in runs {
            let nodes = &self.lists[*list];
            if skip >= nodes.len() {
                skip -= nodes.len();
                continue;
            }
            let take = (nodes.len() - skip).min(room);
            let nodes = &nodes[skip..skip + take];
            skip = 0;
            let start = out.len();
            out.resize(start + take * size, 0);
            let scene = self.scene;
            out[start..]
                .par_chunks_mut(size)
                .with_min_len(CHUNK)
                .zip(nodes.par_iter())
                .for_each(|(o, &i)| fill(o, &scene.nodes[i as usize]));
            room -= take;
            if room == 0 {
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn scene(n: usize) -> Scene {
        let mut s = Scene::default();
        for i in 0..n {
            s.nodes.push(SceneNode { translation: Vec3::new(i as f32, 0.5, -(i as f32)), ..Default::default() });
        }
        s
    }

    fn translation() -> Fill {
        Box::new(|out: &mut [u8], n: &SceneNode| {
            for (o, c) in out.chunks_exact_mut(4).zip(n.translation.to_array()) {
                o.copy_from_slice(&c.to_le_bytes());
            }
        })
    }

    /// What the buffer must hold: the parts' bytes in order, each view 4-byte aligned.
    fn expected(scene: &Scene, lists: &[Vec<u32>]) -> Vec<u8> {
        let mut v = vec![1u8, 2, 3, 0];
        v.extend_from_slice(b"PNGDATA\0");
        for l in lists {
            for &i in l {
                v.extend(scene.nodes[i as usize].translation.to_array().iter().flat_map(|c| c.to_le_bytes()));
            }
        }
        v.extend([9, 9, 9, 9]);
        v
    }

    #[test]
    fn the_streamed_buffer_is_its_parts_in_order_on_any_pool() {
        // Longer than a window, in two runs, so windows cross runs and the last is short.
        let n = WINDOW + WINDOW / 2 + 7;
        let s = scene(n);
        let lists = vec![(0..n as u32 / 3).collect::<Vec<u32>>(), (n as u32 / 3..n as u32).rev().collect()];
        let build = || {
            let mut b = Buffer::new(&s);
            let start = b.len();
            b.data().extend([1, 2, 3]);
            b.view(start, None);
            b.shared(Arc::from(&b"PNGDATA"[..]));
            let runs: Vec<(usize, Fill)> = lists.iter().map(|l| (b.list(l.clone()), translation())).collect();
            let members = b.members(12, runs);
            let start = b.len();
            b.data().extend([9, 9, 9, 9]);
            b.view(start, None);
            assert_eq!(b.views[members.value()].byte_offset, Some(USize64(12)));
            assert_eq!(b.views[members.value()].byte_length, USize64(12 * n as u64));
            b
        };
        let want = expected(&s, &lists);
        for threads in [1, 2, 3] {
            let b = crate::threads::in_pool(threads, build);
            assert_eq!(b.len(), want.len());
            let bytes = crate::threads::in_pool(threads, || b.to_vec());
            assert!(bytes == want, "{threads} threads");
        }
    }
}
