//! Image files a model uses as they are: a rule's `texture("bricks.jpg")` and the images
//! inside an inserted asset. An image is checked by its header only ([`probe`]) — its
//! format by magic number, its size against [`MAX_SIDE`] and [`MAX_PIXELS`] — and then
//! carried as its original bytes into the glTF file, so a 20 000 × 20 000 image is refused
//! before anything is decoded into memory, and a good one is never re-encoded.

use std::sync::Arc;

/// The longest side an image may have, in pixels (what every glTF viewer tested loads).
pub const MAX_SIDE: u32 = 16384;
/// The most pixels an image may have (8192 × 8192: 256 MiB once decoded as RGBA).
pub const MAX_PIXELS: u64 = 8192 * 8192;

/// The image formats glTF 2.0 allows without an extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ImageFormat {
    /// PNG.
    Png,
    /// JPEG.
    Jpeg,
}

impl ImageFormat {
    /// The glTF `mimeType`.
    pub fn mime(self) -> &'static str {
        match self {
            ImageFormat::Png => "image/png",
            ImageFormat::Jpeg => "image/jpeg",
        }
    }

    /// The file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            ImageFormat::Png => "png",
            ImageFormat::Jpeg => "jpg",
        }
    }

    /// The `image` crate's name for the format, to read it with no guessing.
    fn codec(self) -> image::ImageFormat {
        match self {
            ImageFormat::Png => image::ImageFormat::Png,
            ImageFormat::Jpeg => image::ImageFormat::Jpeg,
        }
    }
}

/// An image file checked by [`probe`]: its bytes, untouched, and what its header says.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ImageData {
    /// A short name for the image (its file stem), used for the glTF image's name and for
    /// the file written beside a `.gltf`.
    pub name: String,
    /// PNG or JPEG, from the magic number (never from the file name).
    pub format: ImageFormat,
    /// Width in pixels, from the header.
    pub width: u32,
    /// Height in pixels, from the header.
    pub height: u32,
    /// The file's bytes, shared.
    pub bytes: Arc<[u8]>,
}

/// Checks an image from its header alone: a PNG or JPEG by magic number, at most
/// [`MAX_SIDE`] on a side and [`MAX_PIXELS`] in all. Nothing is decoded. The error says
/// what is wrong in words for a diagnostic ("is not a PNG or JPEG image", "is 20000 × 20000
/// pixels, more than …").
pub fn probe(name: &str, bytes: Arc<[u8]>) -> Result<ImageData, String> {
    let format = match bytes.get(..8) {
        Some([0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a]) => ImageFormat::Png,
        Some([0xff, 0xd8, 0xff, ..]) => ImageFormat::Jpeg,
        _ if bytes.is_empty() => return Err("is empty".into()),
        _ => return Err("is not a PNG or JPEG image (its first bytes are neither's)".into()),
    };
    let reader = image::ImageReader::with_format(std::io::Cursor::new(&bytes[..]), format.codec());
    let (width, height) = reader
        .into_dimensions()
        .map_err(|e| format!("is not a readable {} image: {e}", format.extension().to_uppercase()))?;
    check_size(width, height)?;
    Ok(ImageData { name: name.to_string(), format, width, height, bytes })
}

/// A 64-bit FNV-1a hash of an image's bytes: its identity where looks are interned (so two
/// files of the same content are one texture).
pub fn content_hash(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// An image file read and probed once: kept while the file's length and modification time
/// stay the same, so a rule writing `texture("bricks.jpg")` on ten thousand shapes reads
/// the file once, and a rebuild in `fnt serve` after the file changed reads it again.
struct Cached {
    len: u64,
    modified: Option<std::time::SystemTime>,
    image: (u64, Arc<ImageData>),
}

/// Images kept at most, in bytes; past this the cache starts afresh.
const CACHE_BYTES: usize = 512 << 20;

fn cache() -> &'static std::sync::Mutex<std::collections::HashMap<std::path::PathBuf, Cached>> {
    static CACHE: std::sync::OnceLock<std::sync::Mutex<std::collections::HashMap<std::path::PathBuf, Cached>>> =
        std::sync::OnceLock::new();
    CACHE.get_or_init(Default::default)
}

/// Reads the image at `path` (a path the read policy checked and made canonical) through
/// `policy`, checks it with [`probe`] and returns it with its [`content_hash`]. The error
/// is the policy's refusal or the probe's words, for a diagnostic at the rule's string.
pub fn load(path: &std::path::Path, policy: &crate::fs::ReadPolicy) -> Result<(u64, Arc<ImageData>), String> {
    let path = &policy.check(path).map_err(|e| e.to_string())?;
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot be read: {e}"))?;
    if !meta.is_file() {
        return Err("is not a file".into());
    }
    let modified = meta.modified().ok();
    let mut held = cache().lock().unwrap_or_else(|e| e.into_inner());
    if let Some(c) = held.get(path) {
        if c.len == meta.len() && c.modified == modified {
            return Ok(c.image.clone());
        }
    }
    let (_, bytes) = policy.read(path).map_err(|e| e.to_string())?;
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "image".into());
    let image = probe(&name, bytes.into())?;
    // The header was fine; a file cut short or damaged after it is found now, not by the
    // viewer (the size is within what [`probe`] allows, so the decode is bounded).
    decode_rgba(&image)?;
    let entry = (content_hash(&image.bytes), Arc::new(image));
    let total: usize = held.values().map(|c| c.image.1.bytes.len()).sum();
    if total + entry.1.bytes.len() > CACHE_BYTES {
        held.clear();
    }
    held.insert(path.to_path_buf(), Cached { len: meta.len(), modified, image: entry.clone() });
    Ok(entry)
}

/// Refuses an image too large to decode or to load in a viewer.
pub fn check_size(width: u32, height: u32) -> Result<(), String> {
    if width == 0 || height == 0 {
        return Err(format!("is {width} × {height} pixels: it has no pixels"));
    }
    if width > MAX_SIDE || height > MAX_SIDE || u64::from(width) * u64::from(height) > MAX_PIXELS {
        return Err(format!(
            "is {width} × {height} pixels, more than fnt accepts ({MAX_SIDE} on a side and \
             {MAX_PIXELS} pixels in all); scale it down"
        ));
    }
    Ok(())
}

/// Decodes a probed image to RGBA8 (for the renderer and for a texture's average tint),
/// within the limits [`probe`] checked and a matching allocation cap.
pub fn decode_rgba(img: &ImageData) -> Result<image::RgbaImage, String> {
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    limits.max_alloc = Some(MAX_PIXELS * 4 + (64 << 20));
    let mut reader = image::ImageReader::with_format(std::io::Cursor::new(&img.bytes[..]), img.format.codec());
    reader.limits(limits);
    let decoded = reader.decode().map_err(|e| format!("cannot be decoded: {e}"))?;
    // No copy when the image is RGBA8 already.
    Ok(decoded.into_rgba8())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png(w: u32, h: u32) -> Arc<[u8]> {
        let img = image::RgbaImage::from_pixel(w, h, image::Rgba([200, 100, 50, 255]));
        let mut out = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png).unwrap();
        out.into()
    }

    fn jpeg(w: u32, h: u32) -> Arc<[u8]> {
        let img = image::RgbImage::from_pixel(w, h, image::Rgb([200, 100, 50]));
        let mut out = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Jpeg).unwrap();
        out.into()
    }

    #[test]
    fn png_and_jpeg_are_read_from_their_headers() {
        let p = probe("bricks", png(7, 3)).unwrap();
        assert_eq!((p.format, p.width, p.height), (ImageFormat::Png, 7, 3));
        let j = probe("bricks", jpeg(16, 9)).unwrap();
        assert_eq!((j.format, j.width, j.height), (ImageFormat::Jpeg, 16, 9));
        let rgba = decode_rgba(&j).unwrap();
        assert_eq!(rgba.dimensions(), (16, 9));
    }

    #[test]
    fn wrong_magic_truncated_and_empty_are_refused() {
        assert!(probe("x", Arc::from(&b"GIF89a........"[..])).unwrap_err().contains("not a PNG or JPEG"));
        assert!(probe("x", Arc::from(&b""[..])).unwrap_err().contains("empty"));
        let whole = png(4, 4);
        let cut: Arc<[u8]> = Arc::from(&whole[..12]);
        assert!(probe("x", cut).is_err());
    }

    #[test]
    fn a_huge_declared_size_is_refused_before_decoding() {
        // A PNG header claiming 20000 × 20000 pixels, followed by nothing: refused from the
        // header, without the 1.6 GB a decode would ask for.
        let mut bytes = png(1, 1).to_vec();
        // IHDR's width and height are bytes 16..24, its CRC bytes 29..33.
        bytes[16..20].copy_from_slice(&20000u32.to_be_bytes());
        bytes[20..24].copy_from_slice(&20000u32.to_be_bytes());
        let crc = crc32fast::hash(&bytes[12..29]);
        bytes[29..33].copy_from_slice(&crc.to_be_bytes());
        let e = probe("huge", bytes.into()).unwrap_err();
        assert!(e.contains("20000 × 20000 pixels"), "{e}");
        assert!(check_size(20000, 20000).unwrap_err().contains("20000 × 20000 pixels"));
        assert!(check_size(16384, 4096).is_ok());
    }
}
