//! A cache of the procedural textures' PNG files, so that a build needing a texture an
//! earlier build already drew (the next `fnt build`, another preset, a slider step in
//! `fnt serve`) copies its bytes instead of drawing and encoding it again.
//!
//! Two layers, each optional: one in memory, for a long-running process (`fnt serve`), and
//! one on disk, one file per texture under a folder of the user's cache directory
//! ([`TextureCache::default_dir`]: `$FNT_CACHE_DIR`, or `fnt` in the platform's cache
//! directory, which on Linux is `$XDG_CACHE_HOME` or `~/.cache`). The pixels and the PNG
//! bytes come from [`crate::geom::texture`] only; this module decides nothing about them, so
//! a build writes the same bytes whether a texture came from a cache or was drawn.
//!
//! A disk entry is untrusted input. It is used only when all of this holds, and is otherwise
//! ignored, drawn again and replaced:
//! - its name is the one this build of fnt gives that texture: kind, variant, size and a
//!   fingerprint of everything that decides the bytes (the cache format, fnt's version, the
//!   source of the texture code, `Cargo.lock` — which pins the PNG encoder — and the PNG of
//!   a small probe texture per kind, drawn and encoded at start-up);
//! - it is a regular file (not followed if it is a symlink, never waited on if it is a FIFO),
//!   owned by the user running fnt and writable by no one else;
//! - it is no larger than a PNG of that size can be, and its header's magic, name hash,
//!   length and CRC-32 match the PNG after it, which starts with the PNG signature and an
//!   IHDR of the right size.
//!
//! Entries are written to a temporary file in the same folder and renamed into place, so a
//! reader sees a whole entry or none; the folder is kept under [`MAX_DISK_BYTES`] by removing
//! the least recently written entries. Nothing here fails a build: a cache folder that cannot
//! be created, read or written means no disk cache.

use crate::geom::texture;
use crate::scene::TextureKind;
use rayon::prelude::*;
use std::collections::VecDeque;
use std::fs;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, SystemTime};

/// Most bytes the disk cache's folder may hold; past it, the least recently written entries go.
pub const MAX_DISK_BYTES: u64 = 256 << 20;
/// The in-memory layer's size for a long-running process (`fnt serve`).
pub const DEFAULT_MEMORY_BYTES: usize = 64 << 20;
/// The environment variable that moves the disk cache (tests point it at a temporary folder).
pub const DIR_ENV: &str = "FNT_CACHE_DIR";

/// Bumped when the entry format or the key changes.
const FORMAT: &str = "fnt texture cache 1";
/// The header of an entry: magic (8), name hash (8), PNG length (8), CRC-32 (4), zero (4).
const MAGIC: &[u8; 8] = b"fnttex1\n";
const HEADER: usize = 32;
/// The sub-folder of the cache directory that holds the entries.
const SUBDIR: &str = "textures";
const EXT: &str = "fnttex";
/// Entries looked at when pruning: a folder flooded with files is not read to its end.
const MAX_SCAN: usize = 10_000;
/// A temporary file older than this was left by a killed build.
const STALE_TEMP: Duration = Duration::from_secs(3600);

/// Generated texture PNGs kept between builds: in memory, on disk, both or neither.
///
/// Equality is identity: two caches are equal only when they are the same object (a cache
/// never changes what a build writes, so options that differ only in their cache are
/// equivalent anyway).
pub struct TextureCache {
    /// The folder asked for (the entries go in its `textures` sub-folder).
    root: Option<PathBuf>,
    /// The entries' folder once checked, or `None` when it cannot be used.
    dir: OnceLock<Option<PathBuf>>,
    memory: Option<Mutex<Memory>>,
    memory_hits: AtomicUsize,
    disk_hits: AtomicUsize,
    drawn: AtomicUsize,
}

/// How the textures of a cache's builds were found so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CacheStats {
    /// Found in memory.
    pub memory_hits: usize,
    /// Read from a disk entry.
    pub disk_hits: usize,
    /// Drawn and encoded (no entry, or one that was rejected).
    pub drawn: usize,
}

#[derive(Clone, Copy, PartialEq, Eq)]
struct Key {
    kind: TextureKind,
    variant: u32,
    size: u32,
}

struct Memory {
    /// Oldest use first.
    entries: VecDeque<(Key, Arc<[u8]>)>,
    bytes: usize,
    max_bytes: usize,
}

impl std::fmt::Debug for TextureCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TextureCache")
            .field("disk", &self.root)
            .field("memory", &self.memory.as_ref().map(|m| m.lock().map(|m| m.max_bytes).unwrap_or(0)))
            .finish()
    }
}

impl PartialEq for TextureCache {
    fn eq(&self, other: &TextureCache) -> bool {
        std::ptr::eq(self, other)
    }
}

impl TextureCache {
    fn new(root: Option<PathBuf>, memory: Option<usize>) -> TextureCache {
        TextureCache {
            root,
            dir: OnceLock::new(),
            memory: memory.map(|max_bytes| Mutex::new(Memory { entries: VecDeque::new(), bytes: 0, max_bytes })),
            memory_hits: AtomicUsize::new(0),
            disk_hits: AtomicUsize::new(0),
            drawn: AtomicUsize::new(0),
        }
    }

    /// A cache that keeps nothing: every texture is drawn.
    pub fn disabled() -> TextureCache {
        TextureCache::new(None, None)
    }

    /// A disk cache in `root` (its entries go in `root/textures`, created when needed).
    pub fn on_disk(root: impl Into<PathBuf>) -> TextureCache {
        TextureCache::new(Some(root.into()), None)
    }

    /// A cache in memory only, of at most `max_bytes`.
    pub fn in_memory(max_bytes: usize) -> TextureCache {
        TextureCache::new(None, Some(max_bytes))
    }

    /// The disk cache in [`TextureCache::default_dir`] (none if there is no such folder).
    pub fn from_env() -> TextureCache {
        TextureCache::new(TextureCache::default_dir(), None)
    }

    /// Adds an in-memory layer of at most `max_bytes` in front of the disk.
    pub fn with_memory(mut self, max_bytes: usize) -> TextureCache {
        self.memory = Some(Mutex::new(Memory { entries: VecDeque::new(), bytes: 0, max_bytes }));
        self
    }

    /// Where the disk cache goes by default: `$FNT_CACHE_DIR` when set and not empty, else
    /// `fnt` in the user's cache directory (`$XDG_CACHE_HOME` or `~/.cache` on Linux,
    /// `~/Library/Caches` on macOS, the local application data folder on Windows).
    pub fn default_dir() -> Option<PathBuf> {
        match std::env::var_os(DIR_ENV) {
            Some(d) if !d.is_empty() => Some(PathBuf::from(d)),
            _ => dirs::cache_dir().map(|d| d.join("fnt")),
        }
    }

    /// The folder the disk entries are in, if the disk layer is on and usable.
    pub fn entries_dir(&self) -> Option<&Path> {
        self.dir.get_or_init(|| self.root.as_deref().and_then(prepare_dir)).as_deref()
    }

    /// How the textures were found so far.
    pub fn stats(&self) -> CacheStats {
        CacheStats {
            memory_hits: self.memory_hits.load(Ordering::Relaxed),
            disk_hits: self.disk_hits.load(Ordering::Relaxed),
            drawn: self.drawn.load(Ordering::Relaxed),
        }
    }

    /// The PNG of a texture: from memory, from disk, or drawn (and then kept in both).
    /// Always the bytes of `texture::encode_png(&texture::base_color(kind, variant, size))`.
    pub fn png(&self, kind: TextureKind, variant: u32, size: u32) -> Arc<[u8]> {
        self.png_noting(kind, variant, size).0
    }

    /// [`TextureCache::png`], and whether a disk entry was written.
    fn png_noting(&self, kind: TextureKind, variant: u32, size: u32) -> (Arc<[u8]>, bool) {
        let key = Key { kind, variant, size };
        if let Some(png) = self.memory_get(key) {
            self.memory_hits.fetch_add(1, Ordering::Relaxed);
            return (png, false);
        }
        let dir = self.entries_dir();
        if let Some(png) = dir.and_then(|d| read_entry(d, key)) {
            self.disk_hits.fetch_add(1, Ordering::Relaxed);
            let png: Arc<[u8]> = png.into();
            self.memory_put(key, png.clone());
            return (png, false);
        }
        self.drawn.fetch_add(1, Ordering::Relaxed);
        let png: Arc<[u8]> = draw(key).into();
        let wrote = dir.is_some_and(|d| write_entry(d, key, &png));
        self.memory_put(key, png.clone());
        (png, wrote)
    }

    /// The PNGs of `keys` at `size`, in order, drawn in parallel where missing; prunes the
    /// disk folder when entries were added.
    pub(crate) fn pngs(&self, keys: &[(TextureKind, u32)], size: u32) -> Vec<Arc<[u8]>> {
        let found: Vec<(Arc<[u8]>, bool)> = keys.par_iter().map(|&(k, v)| self.png_noting(k, v, size)).collect();
        if found.iter().any(|f| f.1) {
            if let Some(dir) = self.entries_dir() {
                prune(dir, MAX_DISK_BYTES);
            }
        }
        found.into_iter().map(|f| f.0).collect()
    }

    fn memory_get(&self, key: Key) -> Option<Arc<[u8]>> {
        let mut m = self.memory.as_ref()?.lock().ok()?;
        let i = m.entries.iter().position(|(k, _)| *k == key)?;
        let e = m.entries.remove(i)?;
        let png = e.1.clone();
        m.entries.push_back(e);
        Some(png)
    }

    fn memory_put(&self, key: Key, png: Arc<[u8]>) {
        let Some(Ok(mut m)) = self.memory.as_ref().map(|m| m.lock()) else { return };
        if png.len() > m.max_bytes || m.entries.iter().any(|(k, _)| *k == key) {
            return;
        }
        m.bytes += png.len();
        m.entries.push_back((key, png));
        while m.bytes > m.max_bytes {
            let Some((_, old)) = m.entries.pop_front() else { break };
            m.bytes -= old.len();
        }
    }
}

fn draw(key: Key) -> Vec<u8> {
    texture::encode_png(&texture::base_color(key.kind, key.variant, key.size))
}

/// 64-bit FNV-1a, for the fingerprint and the name hash (not for the entries' content, which
/// CRC-32 checks much faster).
struct Fnv(u64);

impl Fnv {
    fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn write(&mut self, bytes: &[u8]) -> &mut Fnv {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
        // A separator, so that ("ab", "c") and ("a", "bc") differ.
        self.0 = (self.0 ^ 0xff).wrapping_mul(0x0000_0100_0000_01b3);
        self
    }
}

/// Everything that decides a texture's bytes besides its key, hashed once per process.
fn fingerprint() -> u64 {
    static FP: OnceLock<u64> = OnceLock::new();
    *FP.get_or_init(|| {
        let mut h = Fnv::new();
        h.write(FORMAT.as_bytes())
            .write(env!("CARGO_PKG_VERSION").as_bytes())
            .write(include_bytes!("../geom/texture.rs"))
            .write(include_bytes!("../../Cargo.lock"));
        // The encoder and the maths as this very binary runs them (16 px: a millisecond).
        for kind in TextureKind::ALL {
            h.write(&texture::encode_png(&texture::base_color(kind, 1, 16)));
        }
        h.0
    })
}

fn entry_name(key: Key) -> String {
    format!("{}{}-{}-{:016x}.{EXT}", key.kind.name(), key.variant, key.size, fingerprint())
}

/// Generous upper bound of a PNG of `size`² RGBA pixels (deflate can expand data a little).
pub(super) fn png_bound(size: u32) -> usize {
    let raw = (size as usize * 4 + 1) * size as usize;
    raw + raw / 64 + 4096
}

/// The largest PNG of `size`² RGBA pixels an entry may hold.
fn max_png(size: u32) -> usize {
    png_bound(size)
}

/// Creates (or finds) the entries' folder under `root`: a real folder, not a symlink, owned
/// by this user. `None` when it cannot be had.
fn prepare_dir(root: &Path) -> Option<PathBuf> {
    let dir = root.join(SUBDIR);
    let mut builder = fs::DirBuilder::new();
    builder.recursive(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::DirBuilderExt;
        builder.mode(0o700);
    }
    builder.create(&dir).ok()?;
    let meta = fs::symlink_metadata(&dir).ok()?;
    (meta.is_dir() && owned_and_private(&meta)).then_some(dir)
}

/// Owned by the user running fnt and writable by no one else (always true off Unix).
fn owned_and_private(meta: &fs::Metadata) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        // SAFETY: geteuid has no preconditions and cannot fail.
        let me = unsafe { libc::geteuid() };
        meta.uid() == me && meta.mode() & 0o022 == 0
    }
    #[cfg(not(unix))]
    {
        let _ = meta;
        true
    }
}

/// Opens an entry for reading without following a symlink or waiting on a FIFO.
fn open_entry(path: &Path) -> std::io::Result<fs::File> {
    let mut options = fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK);
    }
    options.open(path)
}

fn name_hash(name: &str) -> u64 {
    Fnv::new().write(name.as_bytes()).0
}

fn header(name: &str, png: &[u8]) -> [u8; HEADER] {
    let mut h = [0u8; HEADER];
    h[0..8].copy_from_slice(MAGIC);
    h[8..16].copy_from_slice(&name_hash(name).to_le_bytes());
    h[16..24].copy_from_slice(&(png.len() as u64).to_le_bytes());
    h[24..28].copy_from_slice(&crc32fast::hash(png).to_le_bytes());
    h
}

/// The PNG of a valid entry for `key` in `dir`, or `None` (no entry, or one to replace).
fn read_entry(dir: &Path, key: Key) -> Option<Vec<u8>> {
    let name = entry_name(key);
    let mut file = open_entry(&dir.join(&name)).ok()?;
    let meta = file.metadata().ok()?;
    let max = HEADER + max_png(key.size);
    if !meta.is_file() || !owned_and_private(&meta) || meta.len() < HEADER as u64 || meta.len() > max as u64 {
        return None;
    }
    let mut head = [0u8; HEADER];
    file.read_exact(&mut head).ok()?;
    let len = u64::from_le_bytes(head[16..24].try_into().ok()?);
    if &head[0..8] != MAGIC
        || head[8..16] != name_hash(&name).to_le_bytes()
        || head[28..32] != [0; 4]
        || len != meta.len() - HEADER as u64
    {
        return None;
    }
    let mut png = Vec::with_capacity(len as usize);
    // `take` bounds the read even if the file grew since it was measured.
    file.take(len + 1).read_to_end(&mut png).ok()?;
    let crc = u32::from_le_bytes(head[24..28].try_into().ok()?);
    (png.len() as u64 == len && crc32fast::hash(&png) == crc && is_png_of_size(&png, key.size)).then_some(png)
}

/// The PNG signature, then an IHDR chunk of `size` × `size` pixels.
fn is_png_of_size(png: &[u8], size: u32) -> bool {
    const SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";
    png.len() > 33
        && png.starts_with(SIGNATURE)
        && &png[12..16] == b"IHDR"
        && png[16..20] == size.to_be_bytes()
        && png[20..24] == size.to_be_bytes()
}

/// Writes the entry for `key` atomically; whether it was written.
fn write_entry(dir: &Path, key: Key, png: &[u8]) -> bool {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = entry_name(key);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let temp = dir.join(format!(".{name}.{}-{n}.tmp", std::process::id()));
    let mut options = fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    let written = options.open(&temp).and_then(|mut f| {
        f.write_all(&header(&name, png))?;
        f.write_all(png)
    });
    // No fsync: an entry cut short by a crash fails its length or CRC check and is redrawn.
    if written.and_then(|()| fs::rename(&temp, dir.join(&name))).is_err() {
        let _ = fs::remove_file(&temp);
        return false;
    }
    true
}

/// Keeps `dir` under `max_bytes`: removes temporary files left by killed builds, then the
/// least recently written entries. Looks only at this module's own names and regular files.
fn prune(dir: &Path, max_bytes: u64) {
    let Ok(read) = fs::read_dir(dir) else { return };
    let now = SystemTime::now();
    let mut entries = Vec::new();
    let mut total = 0u64;
    for e in read.flatten().take(MAX_SCAN) {
        let name = e.file_name();
        let Some(name) = name.to_str() else { continue };
        let Ok(meta) = e.metadata() else { continue }; // of the link itself, not its target
        if !meta.is_file() {
            continue;
        }
        let modified = meta.modified().unwrap_or(SystemTime::UNIX_EPOCH);
        if name.starts_with('.') && name.ends_with(".tmp") {
            if now.duration_since(modified).unwrap_or_default() > STALE_TEMP {
                let _ = fs::remove_file(e.path());
            }
            continue;
        }
        if name.ends_with(EXT) {
            total += meta.len();
            entries.push((modified, e.path(), meta.len()));
        }
    }
    if total <= max_bytes {
        return;
    }
    entries.sort();
    for (_, path, len) in entries {
        if total <= max_bytes {
            break;
        }
        if fs::remove_file(path).is_ok() {
            total -= len;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("fnt-texcache-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn the_name_hash_ties_an_entry_to_its_name() {
        let key = Key { kind: TextureKind::Stone, variant: 1, size: 16 };
        let dir = temp_dir("rename");
        let cache = TextureCache::on_disk(&dir);
        let png = cache.png(TextureKind::Stone, 1, 16);
        let entries = cache.entries_dir().expect("a usable folder").to_path_buf();
        // A valid entry of another texture renamed to this one's name is not taken for it.
        let other = Key { kind: TextureKind::Marble, variant: 1, size: 16 };
        assert!(write_entry(&entries, other, &draw(other)));
        fs::rename(entries.join(entry_name(other)), entries.join(entry_name(key))).unwrap();
        assert_eq!(read_entry(&entries, key), None);
        assert_eq!(&*TextureCache::on_disk(&dir).png(TextureKind::Stone, 1, 16), &*png);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn pruning_keeps_the_folder_under_its_bound() {
        let dir = temp_dir("prune");
        let cache = TextureCache::on_disk(&dir);
        let keys: Vec<_> = TextureKind::ALL.iter().map(|&k| (k, 1)).collect();
        cache.pngs(&keys, 64);
        let entries = cache.entries_dir().unwrap().to_path_buf();
        let size = |d: &Path| fs::read_dir(d).unwrap().flatten().map(|e| e.metadata().unwrap().len()).sum::<u64>();
        let before = size(&entries);
        prune(&entries, before / 2);
        let after = size(&entries);
        assert!(after <= before / 2 && after > 0, "{before} → {after}");
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_memory_layer_is_bounded() {
        let cache = TextureCache::in_memory(1);
        cache.png(TextureKind::Wood, 1, 16);
        cache.png(TextureKind::Wood, 1, 16);
        assert_eq!(cache.stats(), CacheStats { memory_hits: 0, disk_hits: 0, drawn: 2 });
        let cache = TextureCache::in_memory(1 << 20);
        cache.png(TextureKind::Wood, 1, 16);
        cache.png(TextureKind::Wood, 1, 16);
        assert_eq!(cache.stats(), CacheStats { memory_hits: 1, disk_hits: 0, drawn: 1 });
    }
}
