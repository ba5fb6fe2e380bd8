//! Image textures, `texture("bricks.jpg")`, and `uv_project(…)`, through the CLI: a PNG and
//! a JPEG end to end into `.glb` (embedded, its original bytes), `.gltf` (embedded, or a
//! file beside it with `--textures external`) and `--textures none` (the image's average
//! tint); a projection's UVs running on across the pieces of a split; and hostile images
//! (truncated, wrong magic, a huge declared size, a folder, outside the root, a symlink
//! out) refused with a diagnostic at the string.

use crate::common;
use common::{fnt, temp};
use std::path::Path;

/// The example's brick texture: a running bond of eight courses, two bricks a course,
/// each brick its own shade of red, light mortar between. Drawn here rather than taken
/// from anywhere, so its licence is the crate's. `tools/make_bricks.sh` writes it to
/// examples/textures/bricks.jpg.
fn bricks(size: u32) -> image::RgbImage {
    let course = (size / 8).max(1);
    let brick = (size / 2).max(1);
    let mortar = (size / 128).max(1);
    let mut seed = 0x2545_f491_u32;
    let mut shade = [[0u8; 3]; 24];
    for s in &mut shade {
        seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        let k = (seed >> 24) as i32 - 128; // −128 … 127
        *s = [(150 + k / 5) as u8, (62 + k / 9) as u8, (45 + k / 10) as u8];
    }
    image::RgbImage::from_fn(size, size, |x, y| {
        let row = y / course;
        let shift = if row % 2 == 1 { brick / 2 } else { 0 };
        let bx = (x + shift) % size;
        let col = bx / brick;
        let in_mortar = y % course < mortar || bx % brick < mortar;
        // A little grain, the same on every run.
        let grain = ((x.wrapping_mul(73_856_093) ^ y.wrapping_mul(19_349_663)) % 17) as u8;
        if in_mortar {
            [196 + grain / 2, 190 + grain / 2, 178 + grain / 2].into()
        } else {
            let [r, g, b] = shade[((row * 3 + col) % 24) as usize];
            [r.saturating_add(grain), g.saturating_add(grain / 2), b.saturating_add(grain / 2)].into()
        }
    })
}

fn encode(img: &image::RgbImage, format: image::ImageFormat) -> Vec<u8> {
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), format).unwrap();
    out
}

fn png(size: u32) -> Vec<u8> {
    encode(&bricks(size), image::ImageFormat::Png)
}

fn jpeg(size: u32) -> Vec<u8> {
    encode(&bricks(size), image::ImageFormat::Jpeg)
}

/// A wall with a texture, split in three, each piece on its own.
const WALL: &str = "@StartRule\n\
    Lot --> rect(6, 1) extrude(3) comp(f) { front: Wall }\n\
    Wall --> texture(\"IMAGE\") uv_project(xy, 1.5, 1) split(x) { ~1: Piece | ~1: Piece | ~1: Piece }\n";

/// Writes the rule file `src` (IMAGE replaced by `image`) and the image bytes into a fresh
/// folder; builds it to `out` with `args`; returns the folder and the run.
fn build(name: &str, image: &str, bytes: &[u8], out: &str, args: &[&str]) -> (std::path::PathBuf, common::Run) {
    let dir = temp(name);
    std::fs::write(dir.join(image), bytes).unwrap();
    let rules = dir.join("wall.fnt");
    std::fs::write(&rules, WALL.replace("IMAGE", image)).unwrap();
    let out = dir.join(out);
    let mut all = vec!["build", rules.to_str().unwrap(), "-o", out.to_str().unwrap(), "-q"];
    all.extend_from_slice(args);
    let r = fnt(&all);
    (dir, r)
}

/// A built model's document and buffers (the GLB's BIN chunk or the `.bin` beside it).
fn load(path: &Path) -> (gltf::Document, Vec<Vec<u8>>) {
    let g = gltf::Gltf::open(path).unwrap();
    let buffers = g
        .buffers()
        .map(|b| match b.source() {
            gltf::buffer::Source::Bin => g.blob.clone().expect("a BIN chunk"),
            gltf::buffer::Source::Uri(uri) => std::fs::read(path.parent().unwrap().join(uri)).unwrap(),
        })
        .collect();
    (g.document, buffers)
}

/// The one image of a built model: its mime type, its bytes, and whether the material of
/// every drawn primitive uses it through a texture with TEXCOORD_0 present.
fn the_image(path: &Path) -> (String, Vec<u8>) {
    let (doc, buffers) = load(path);
    assert_eq!(doc.images().count(), 1, "one image");
    let img = doc.images().next().unwrap();
    let (mime, bytes) = match img.source() {
        gltf::image::Source::View { view, mime_type } => {
            let b = &buffers[view.buffer().index()];
            (mime_type.to_string(), b[view.offset()..view.offset() + view.length()].to_vec())
        }
        gltf::image::Source::Uri { uri, mime_type } => {
            let b = std::fs::read(path.parent().unwrap().join(uri)).unwrap();
            (mime_type.expect("a mimeType").to_string(), b)
        }
    };
    let mut drawn = 0;
    for mesh in doc.meshes() {
        for p in mesh.primitives() {
            let info = p.material().pbr_metallic_roughness().base_color_texture().expect("a base colour texture");
            assert_eq!(info.texture().source().index(), img.index());
            assert!(p.get(&gltf::Semantic::TexCoords(0)).is_some(), "UVs present");
            drawn += 1;
        }
    }
    assert!(drawn > 0);
    (mime, bytes)
}

#[test]
fn a_png_and_a_jpeg_are_embedded_in_a_glb_as_they_are() {
    for (file, bytes, mime) in [("bricks.png", png(64), "image/png"), ("bricks.jpg", jpeg(64), "image/jpeg")] {
        let (dir, r) = build(&format!("glb-{file}"), file, &bytes, "wall.glb", &[]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let (m, b) = the_image(&dir.join("wall.glb"));
        assert_eq!(m, mime);
        assert!(b == bytes, "{file}: the image's own bytes");
    }
}

#[test]
fn a_gltf_embeds_the_image_or_writes_it_beside_itself() {
    let bytes = jpeg(64);
    let (dir, r) = build("gltf-embedded", "bricks.jpg", &bytes, "wall.gltf", &[]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(the_image(&dir.join("wall.gltf")), ("image/jpeg".to_string(), bytes.clone()));

    let (dir, r) = build("gltf-external", "bricks.jpg", &bytes, "wall.gltf", &["--textures", "external"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(the_image(&dir.join("wall.gltf")), ("image/jpeg".to_string(), bytes.clone()));
    let side: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".jpg") && n != "bricks.jpg")
        .collect();
    assert_eq!(side.len(), 1, "{side:?}");
    assert!(side[0].starts_with("wall.gltf.bricks."), "{side:?}");
    // A rebuild with another image removes the old side file.
    std::fs::write(dir.join("bricks.jpg"), jpeg(32)).unwrap();
    let r = fnt(&[
        "build",
        dir.join("wall.fnt").to_str().unwrap(),
        "-o",
        dir.join("wall.gltf").to_str().unwrap(),
        "-q",
        "--textures",
        "external",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(!dir.join(&side[0]).exists(), "the old side file is gone");
}

#[test]
fn without_textures_the_base_colour_is_the_images_average() {
    let (dir, r) = build("none", "bricks.png", &png(64), "wall.glb", &["--textures", "none"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let (doc, _) = load(&dir.join("wall.glb"));
    assert_eq!(doc.images().count(), 0);
    let m = doc.materials().next().unwrap();
    assert!(m.pbr_metallic_roughness().base_color_texture().is_none());
    let c = m.pbr_metallic_roughness().base_color_factor();
    // Brick red with light mortar: more red than green or blue, not white.
    assert!(c[0] > c[1] && c[0] > c[2] && c[0] < 0.9, "{c:?}");
}

/// Every drawn vertex of a built model: world position, and UV (glTF's v, down the image).
fn world_uvs(path: &Path) -> Vec<(glam::Vec3, glam::Vec2)> {
    let (doc, buffers) = load(path);
    let mut out = Vec::new();
    for node in doc.nodes() {
        let Some(mesh) = node.mesh() else { continue };
        let m = glam::Mat4::from_cols_array_2d(&node.transform().matrix());
        for p in mesh.primitives() {
            let r = p.reader(|b| Some(&buffers[b.index()]));
            let pos: Vec<_> = r.read_positions().unwrap().collect();
            let uv: Vec<_> = r.read_tex_coords(0).unwrap().into_f32().collect();
            for (a, b) in pos.into_iter().zip(uv) {
                out.push((m.transform_point3(a.into()), b.into()));
            }
        }
    }
    out
}

/// The distance between two UVs as the texture shows them: it repeats, so whole tiles
/// apart is the same place.
fn wrapped(a: glam::Vec2, b: glam::Vec2) -> f32 {
    let d = a - b;
    (d - d.round()).abs().max_element()
}

#[test]
fn a_projection_runs_on_across_the_pieces_of_a_split() {
    let (dir, r) = build("continuous", "bricks.png", &png(16), "wall.glb", &["--instancing", "never"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v = world_uvs(&dir.join("wall.glb"));
    // The front face lies at z = 1, from x = 0 to 6, y = 0 to 3; the pieces meet at x = 2, 4.
    let mut shared = 0;
    for (i, (p, uv)) in v.iter().enumerate() {
        // World-scaled from the facade's own origin: a tile is 1.5 × 1 m.
        let expect = glam::Vec2::new(p.x / 1.5, -p.y);
        assert!(wrapped(*uv, expect) < 1e-4, "{p} has uv {uv}, expected {expect}");
        for (q, uv2) in &v[i + 1..] {
            if p.distance(*q) < 1e-5 {
                assert!(wrapped(*uv, *uv2) < 1e-4, "at {p}: {uv} and {uv2}");
                shared += 1;
            }
        }
    }
    assert!(shared >= 4, "the pieces share their edges' corners ({shared})");

    // Without the projection, each piece starts its own texture: the shared corners disagree.
    let rules = dir.join("wall.fnt");
    std::fs::write(&rules, WALL.replace("IMAGE", "bricks.png").replace("uv_project(xy, 1.5, 1)", "uv(1.5)")).unwrap();
    let out = dir.join("plain.glb");
    let r = fnt(&["build", rules.to_str().unwrap(), "-o", out.to_str().unwrap(), "-q", "--instancing", "never"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v = world_uvs(&out);
    let disagree = v
        .iter()
        .enumerate()
        .any(|(i, (p, uv))| v[i + 1..].iter().any(|(q, uv2)| p.distance(*q) < 1e-5 && wrapped(*uv, *uv2) > 0.01));
    assert!(disagree, "uv(…) alone is per piece");
}

#[test]
fn offsets_shift_the_texture_and_equal_pieces_a_tile_apart_share_a_mesh() {
    let dir = temp("offsets");
    std::fs::write(dir.join("b.png"), png(16)).unwrap();
    let rules = dir.join("r.fnt");
    std::fs::write(
        &rules,
        "@StartRule\n\
         Lot --> rect(8, 1) extrude(2) comp(f) { front: Wall }\n\
         Wall --> texture(\"b.png\") uv_project(xy, 2, 1, 0.5, 0.25) repeat(x, 2) { Tile }\n",
    )
    .unwrap();
    let out = dir.join("r.glb");
    let r = fnt(&["build", rules.to_str().unwrap(), "-o", out.to_str().unwrap(), "-q", "--instancing", "never"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    for (p, uv) in world_uvs(&out) {
        let expect = glam::Vec2::new((p.x - 0.5) / 2.0, -(p.y - 0.25));
        assert!(wrapped(uv, expect) < 1e-4, "{p}: {uv} vs {expect}");
    }
    // Four tiles, each exactly one texture tile wide: one mesh for all four.
    let (doc, _) = load(&out);
    assert_eq!(doc.meshes().count(), 1);
    assert_eq!(doc.nodes().filter(|n| n.mesh().is_some()).count(), 4);
}

/// Builds `src` in `dir` and returns the run (expected to fail).
fn refused(dir: &Path, src: &str) -> common::Run {
    let rules = dir.join("r.fnt");
    std::fs::write(&rules, src).unwrap();
    let out = dir.join("r.glb");
    fnt(&["build", rules.to_str().unwrap(), "-o", out.to_str().unwrap(), "-q"])
}

fn texture_rule(name: &str) -> String {
    format!("@StartRule\nLot --> rect(2, 2) extrude(1) texture(\"{name}\") Mass\n")
}

#[test]
fn hostile_images_are_diagnostics_at_the_string() {
    let root = temp("hostile");
    let dir = root.join("model");
    std::fs::create_dir_all(dir.join("folder.png")).unwrap();
    let good = png(16);
    std::fs::write(dir.join("cut.png"), &good[..good.len() / 2]).unwrap();
    std::fs::write(dir.join("gif.png"), b"GIF89a\x01\x00\x01\x00\x00\x00\x00;").unwrap();
    std::fs::write(dir.join("empty.jpg"), b"").unwrap();
    // A PNG whose header claims 20000 × 20000 pixels (and a right CRC), and nothing else.
    let mut huge = png(1);
    huge[16..20].copy_from_slice(&20000u32.to_be_bytes());
    huge[20..24].copy_from_slice(&20000u32.to_be_bytes());
    let crc = crc32fast::hash(&huge[12..29]);
    huge[29..33].copy_from_slice(&crc.to_be_bytes());
    std::fs::write(dir.join("huge.png"), &huge).unwrap();
    std::fs::write(root.join("outside.png"), &good).unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(root.join("outside.png"), dir.join("link.png")).unwrap();
    let cases: &[(&str, &str)] = &[
        ("missing.png", "not found"),
        ("cut.png", "cannot use the image `cut.png`"),
        ("gif.png", "is not a PNG or JPEG image"),
        ("empty.jpg", "is empty"),
        ("huge.png", "20000 × 20000 pixels"),
        ("folder.png", "cannot use the image `folder.png`"),
        ("../outside.png", "cannot use the image `../outside.png`"),
        #[cfg(unix)]
        ("link.png", "cannot use the image `link.png`"),
    ];
    for (name, says) in cases {
        let src = texture_rule(name);
        let r = refused(&dir, &src);
        assert_eq!(r.code, 1, "{name}: {}", r.stderr);
        assert!(r.stderr.contains(says), "{name}: wanted {says:?} in\n{}", r.stderr);
        assert!(r.stderr.contains("fnt::texture"), "{name}: {}", r.stderr);
        // At the string: the caret line is under `"name"`.
        let col = src.lines().nth(1).unwrap().find(&format!("\"{name}\"")).unwrap();
        assert!(r.stderr.contains(&format!("r.fnt:2:{}", col + 1)), "{name}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{name}");
    }
    // A name that is no image is found before anything is read, by the checker.
    let r = refused(&dir, &texture_rule("bricks.gif"));
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("fnt::bad_value") && r.stderr.contains("cannot read \"bricks.gif\""), "{}", r.stderr);
    // The file outside the folder is readable when a flag allows it.
    let src = texture_rule("../outside.png");
    std::fs::write(dir.join("r.fnt"), &src).unwrap();
    let r = fnt(&[
        "build",
        dir.join("r.fnt").to_str().unwrap(),
        "-o",
        dir.join("r.glb").to_str().unwrap(),
        "-q",
        "--allow-read",
        root.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

#[test]
fn the_render_draws_an_image_texture() {
    let (dir, r) = build("render", "bricks.jpg", &jpeg(64), "wall.glb", &[]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let png_out = dir.join("wall.png");
    let r =
        fnt(&["render", dir.join("wall.glb").to_str().unwrap(), "-o", png_out.to_str().unwrap(), "--size", "96x96"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let img = image::open(&png_out).unwrap().to_rgb8();
    // Brick red shows: some pixels clearly redder than they are green.
    let red = img.pixels().filter(|p| p.0[0] as i32 > p.0[1] as i32 + 40).count();
    assert!(red > 50, "{red} red pixels");
}

/// The example's texture is the one [`bricks`] draws: `FNT_BLESS=1` (tools/make_bricks.sh)
/// writes it; otherwise the committed file must decode to nearly the same pixels.
#[test]
fn the_example_bricks_are_drawn_by_this_file() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/textures/bricks.jpg");
    let drawn = bricks(512);
    if std::env::var_os("FNT_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let mut out = Vec::new();
        let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90);
        drawn.write_with_encoder(enc).unwrap();
        std::fs::write(&path, out).unwrap();
    }
    let committed = image::open(&path).unwrap().to_rgb8();
    assert_eq!(committed.dimensions(), drawn.dimensions());
    let diff: u64 =
        committed.pixels().zip(drawn.pixels()).map(|(a, b)| (a.0[0] as i64 - b.0[0] as i64).unsigned_abs()).sum();
    let mean = diff as f64 / (512.0 * 512.0);
    assert!(mean < 8.0, "mean red difference {mean}");
}
