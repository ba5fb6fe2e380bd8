//! `fnt render` as a user runs it: golden images with a tolerance (regenerate with
//! `FNT_BLESS=1 cargo test --release --test render` and look at the diff), the same pixels
//! for any thread count, turntables, framing, metals that are not black, glTF files from
//! elsewhere, and bad input refused with exit status 1.

use crate::common;

use common::run_fnt;
use std::path::{Path, PathBuf};

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("render").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("creates the output folder");
    d
}

struct Png {
    width: u32,
    height: u32,
    frames: u32,
    rgba: Vec<u8>,
}

fn read_png(path: &Path) -> Png {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("reads {}: {e}", path.display()));
    let mut r = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().expect("a PNG");
    let frames = r.info().animation_control().map_or(1, |a| a.num_frames);
    let mut buf = vec![0; r.output_buffer_size().expect("a size")];
    let info = r.next_frame(&mut buf).expect("a first frame");
    assert_eq!(info.color_type, png::ColorType::Rgba);
    buf.truncate(info.buffer_size());
    Png { width: info.width, height: info.height, frames, rgba: buf }
}

fn render(args: &[&str]) -> std::process::Output {
    let out = run_fnt(&[&["render"], args].concat());
    assert!(out.status.success(), "fnt render {args:?} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    out
}

/// Compares with the golden image `tests/render/NAME.png`: at most 1 % of the pixels may
/// differ by more than 12 levels in some channel (the renderer is deterministic, but
/// floating-point details may move between compilers and platforms).
fn golden(name: &str, got: &Path) {
    let want = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/render").join(format!("{name}.png"));
    if std::env::var_os("FNT_BLESS").is_some() {
        std::fs::create_dir_all(want.parent().expect("a folder")).expect("creates tests/render");
        std::fs::copy(got, &want).expect("blesses");
        return;
    }
    assert!(want.exists(), "{} is missing: run FNT_BLESS=1 cargo test --release --test render", want.display());
    let (a, b) = (read_png(got), read_png(&want));
    assert_eq!((a.width, a.height), (b.width, b.height), "{name}: the size changed");
    let differ = a
        .rgba
        .chunks_exact(4)
        .zip(b.rgba.chunks_exact(4))
        .filter(|(p, q)| p.iter().zip(q.iter()).any(|(x, y)| x.abs_diff(*y) > 12))
        .count();
    let share = differ as f64 / (a.width * a.height) as f64;
    assert!(
        share <= 0.01,
        "{name}: {:.2} % of the pixels differ from {} (see {}); if the change is intended, \
         FNT_BLESS=1 cargo test --release --test integration render:: and look at the new image",
        share * 100.0,
        want.display(),
        got.display()
    );
}

/// A small glTF scene written the way other tools write them: a lead-grey metal cube on a
/// double-sided stone floor, and a second, mirrored instance of the cube's mesh in bronze.
fn test_scene(dir: &Path) -> PathBuf {
    let mut bin: Vec<u8> = Vec::new();
    let mut put = |v: &[f32]| v.iter().for_each(|x| bin.extend_from_slice(&x.to_le_bytes()));
    // Cube: 6 faces × 4 vertices, outward normals, counter-clockwise from outside.
    let faces: [([f32; 3], [f32; 3], [f32; 3]); 6] = [
        ([1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]),
        ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ([0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
        ([0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    ];
    let mut pos = Vec::new();
    let mut nor = Vec::new();
    for (n, u, v) in faces {
        for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            pos.extend((0..3).map(|k| n[k] + a * u[k] + b * v[k]));
            nor.extend(n);
        }
    }
    put(&pos);
    put(&nor);
    let floor_pos = [-4.0, -1.0, -4.0, -4.0, -1.0, 4.0, 4.0, -1.0, 4.0, 4.0, -1.0, -4.0];
    put(&floor_pos);
    put(&[0.0, 1.0, 0.0].repeat(4));
    let mut idx: Vec<u16> = Vec::new();
    for f in 0..6u16 {
        idx.extend([0, 1, 2, 0, 2, 3].map(|i| f * 4 + i));
    }
    idx.extend([0u16, 1, 2, 0, 2, 3]);
    idx.iter().for_each(|i| bin.extend_from_slice(&i.to_le_bytes()));
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let json = serde_json::json!({
        "asset": {"version": "2.0", "generator": "fnt tests"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1, 2]}],
        "nodes": [
            {"mesh": 0, "translation": [-1.3, 0.0, 0.0]},
            {"mesh": 1, "translation": [1.3, -0.4, 0.5], "scale": [-0.6, 0.6, 0.6], "rotation": [0.0, 0.3826834, 0.0, 0.9238795]},
            {"mesh": 2}
        ],
        "meshes": [
            {"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 4, "material": 0}]},
            {"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 4, "material": 1}]},
            {"primitives": [{"attributes": {"POSITION": 2, "NORMAL": 3}, "indices": 5, "material": 2}]}
        ],
        "materials": [
            {"name": "lead", "pbrMetallicRoughness": {"baseColorFactor": [0.36, 0.38, 0.41, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.45}},
            {"name": "bronze", "pbrMetallicRoughness": {"baseColorFactor": [0.55, 0.33, 0.14, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.35}},
            {"name": "stone", "doubleSided": true, "pbrMetallicRoughness": {"baseColorFactor": [0.7, 0.66, 0.6, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.9}}
        ],
        "buffers": [{"uri": "scene.bin", "byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 288},
            {"buffer": 0, "byteOffset": 288, "byteLength": 288},
            {"buffer": 0, "byteOffset": 576, "byteLength": 48},
            {"buffer": 0, "byteOffset": 624, "byteLength": 48},
            {"buffer": 0, "byteOffset": 672, "byteLength": 84}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 24, "type": "VEC3", "min": [-1, -1, -1], "max": [1, 1, 1]},
            {"bufferView": 1, "componentType": 5126, "count": 24, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-4, -1, -4], "max": [4, -1, 4]},
            {"bufferView": 3, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 4, "componentType": 5123, "count": 36, "type": "SCALAR"},
            {"bufferView": 4, "byteOffset": 72, "componentType": 5123, "count": 6, "type": "SCALAR"}
        ]
    });
    std::fs::write(dir.join("scene.bin"), &bin).expect("writes the buffer");
    let path = dir.join("scene.gltf");
    std::fs::write(&path, serde_json::to_vec_pretty(&json).expect("json")).expect("writes the scene");
    path
}

fn s(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

#[test]
fn kiosk_matches_its_golden_image() {
    let d = out_dir("kiosk");
    let png = d.join("kiosk.png");
    render(&["examples/kiosk.fnt", "-o", s(&png), "--size", "320x240"]);
    golden("kiosk", &png);
}

#[test]
fn gltf_scene_from_elsewhere_matches_its_golden_image() {
    let d = out_dir("scene");
    let scene = test_scene(&d);
    let png = d.join("scene.png");
    render(&[s(&scene), "-o", s(&png), "--size", "320x240", "--view", "30,25"]);
    golden("scene", &png);
}

#[test]
fn same_pixels_for_one_thread_and_two() {
    let d = out_dir("threads");
    let (a, b) = (d.join("one.png"), d.join("two.png"));
    render(&["examples/kiosk.fnt", "-o", s(&a), "--size", "300x200", "--threads", "1"]);
    render(&["examples/kiosk.fnt", "-o", s(&b), "--size", "300x200", "--threads", "2"]);
    assert!(std::fs::read(&a).ok() == std::fs::read(&b).ok(), "the PNGs differ between 1 and 2 threads");
}

/// Mean sRGB colour of the opaque pixels whose colour is closest to `hint`'s hue family,
/// over a transparent background.
fn covered(p: &Png) -> Vec<[u8; 3]> {
    p.rgba.chunks_exact(4).filter(|c| c[3] == 255).map(|c| [c[0], c[1], c[2]]).collect()
}

#[test]
fn metals_read_as_metal_not_black() {
    let d = out_dir("metal");
    let scene = test_scene(&d);
    let png = d.join("metal.png");
    // From above, so the floor is hidden behind the cubes' top faces as little as possible
    // and both cubes show three faces.
    render(&[s(&scene), "-o", s(&png), "--size", "240x180", "--view", "30,25", "--background", "transparent"]);
    let p = read_png(&png);
    let px = covered(&p);
    assert!(px.len() > 10_000, "the model covers most of the frame");
    // Lead: grey pixels (channels within 12 of each other); bronze: red above blue.
    let grey: Vec<_> = px.iter().filter(|c| c[0].abs_diff(c[2]) < 12 && c[0] < 200).collect();
    let warm: Vec<_> = px.iter().filter(|c| c[0] as i32 - c[2] as i32 > 40).collect();
    assert!(
        grey.len() > 500 && warm.len() > 500,
        "lead and bronze are both visible ({} grey, {} warm)",
        grey.len(),
        warm.len()
    );
    let mean =
        |v: &[&[u8; 3]]| v.iter().map(|c| c.iter().map(|&x| x as f64).sum::<f64>() / 3.0).sum::<f64>() / v.len() as f64;
    assert!(mean(&grey) > 60.0, "lead is not black: mean {}", mean(&grey));
    assert!(mean(&warm) > 60.0, "bronze is not black: mean {}", mean(&warm));
}

#[test]
fn the_model_fills_most_of_the_frame_and_is_centred() {
    let d = out_dir("frame");
    let png = d.join("kiosk.png");
    render(&[
        "examples/kiosk.fnt",
        "-o",
        s(&png),
        "--size",
        "400x300",
        "--samples",
        "1",
        "--background",
        "transparent",
    ]);
    let p = read_png(&png);
    let (mut x0, mut x1, mut y0, mut y1) = (u32::MAX, 0, u32::MAX, 0);
    for (i, c) in p.rgba.chunks_exact(4).enumerate() {
        if c[3] > 0 {
            let (x, y) = (i as u32 % p.width, i as u32 / p.width);
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
    }
    let (w, h) = ((x1 - x0 + 1) as f64 / p.width as f64, (y1 - y0 + 1) as f64 / p.height as f64);
    assert!(w.max(h) > 0.85, "the model spans {:.0} % × {:.0} % of the frame", w * 100.0, h * 100.0);
    let (cx, cy) = ((x0 + x1) as f64 / 2.0 / p.width as f64, (y0 + y1) as f64 / 2.0 / p.height as f64);
    assert!((cx - 0.5).abs() < 0.03 && (cy - 0.5).abs() < 0.03, "centred: {cx:.3}, {cy:.3}");
}

#[test]
fn turntables_are_animated_pngs_or_contact_sheets() {
    let d = out_dir("turntable");
    let (anim, sheet) = (d.join("spin.png"), d.join("sheet.png"));
    render(&["examples/kiosk.fnt", "-o", s(&anim), "--size", "120x90", "--samples", "1", "--turntable", "5"]);
    let a = read_png(&anim);
    assert_eq!((a.width, a.height, a.frames), (120, 90, 5));
    render(&[
        "examples/kiosk.fnt",
        "-o",
        s(&sheet),
        "--size",
        "120x90",
        "--samples",
        "1",
        "--turntable",
        "5",
        "--sheet",
    ]);
    let b = read_png(&sheet);
    assert_eq!((b.width, b.height, b.frames), (360, 180, 1), "5 frames on a 3×2 grid");
    // The first frame of the animation is the sheet's top-left cell.
    for y in 0..90 {
        assert_eq!(a.rgba[y * 480..(y + 1) * 480], b.rgba[y * 1440..y * 1440 + 480], "row {y}");
    }
}

#[test]
fn turntables_can_be_animated_gifs() {
    use image::AnimationDecoder;
    let d = out_dir("gif");
    let (gif, png) = (d.join("spin.gif"), d.join("spin.png"));
    let args = ["--size", "120x90", "--samples", "1", "--turntable", "4"];
    render(&[&["examples/kiosk.fnt", "-o", s(&gif)], &args[..]].concat());
    render(&[&["examples/kiosk.fnt", "-o", s(&png)], &args[..]].concat());
    let bytes = std::fs::read(&gif).expect("reads the GIF");
    assert!(bytes.starts_with(b"GIF89a"), "a GIF file");
    let dec = image::codecs::gif::GifDecoder::new(std::io::Cursor::new(bytes)).expect("a GIF");
    let frames: Vec<image::Frame> = dec.into_frames().collect::<Result<_, _>>().expect("decodes every frame");
    assert_eq!(frames.len(), 4);
    let (num, den) = frames[0].delay().numer_denom_ms();
    assert!((f64::from(num) / f64::from(den) - 1000.0 / 12.0).abs() < 10.0, "12 frames a second: {num}/{den} ms");
    // Each frame is the APNG's frame in 256 colours: close to it, pixel for pixel.
    let a = read_png(&png);
    let first = frames[0].buffer();
    assert_eq!(first.dimensions(), (120, 90));
    let far = first
        .as_raw()
        .chunks_exact(4)
        .zip(a.rgba.chunks_exact(4))
        .filter(|(p, q)| p[..3].iter().zip(&q[..3]).any(|(x, y)| x.abs_diff(*y) > 40))
        .count();
    assert!(far < 120 * 90 / 50, "{far} pixels of the GIF's first frame are far from the PNG's");
    // The frames turn: the last is not the first.
    assert_ne!(frames[0].buffer().as_raw(), frames[3].buffer().as_raw());
}

#[test]
fn a_rule_files_warnings_and_prints_are_shown_when_it_is_rendered() {
    let d = out_dir("prints");
    let rules = d.join("p.fnt");
    std::fs::write(&rules, "@StartRule\nLot --> rect(4, 3) print(\"lot of \" + scope.sx) extrude(2) Mass\nMass --> color(\"#aa5533\")\nUnused --> NIL\n")
        .expect("writes");
    let out = render(&[s(&rules), "-o", s(&d.join("p.png")), "--size", "80x60", "--samples", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("print: ") && err.contains("p.fnt:2:20: lot of 4"), "the print line:\n{err}");
    assert!(err.contains("Unused"), "the unused-rule warning:\n{err}");
}

#[test]
fn eye_level_views_stand_at_a_persons_height() {
    let d = out_dir("eye");
    let png = d.join("eye.png");
    render(&[
        "examples/kiosk.fnt",
        "-o",
        s(&png),
        "--size",
        "200x150",
        "--view",
        "eye",
        "--distance",
        "2",
        "--samples",
        "1",
    ]);
    let p = read_png(&png);
    // Standing under the roof two metres from the centre: most of the picture is the
    // model, not the background.
    let bg = p.rgba.chunks_exact(4).filter(|c| c[..3] == [0xe4, 0xe8, 0xed]).count();
    assert!(bg < (p.width * p.height / 2) as usize, "{bg} background pixels");
}

fn fails(args: &[&str], message: &str) {
    let out = run_fnt(&[&["render"], args].concat());
    // miette wraps long messages at a line width: join the wrapped lines again.
    let err = String::from_utf8_lossy(&out.stderr).replace("\n  │ ", " ");
    assert_eq!(out.status.code(), Some(1), "exit 1 for {args:?}:\n{err}");
    assert!(err.contains(message), "{args:?}: expected `{message}` in:\n{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_input_is_refused_with_a_clear_error() {
    let d = out_dir("bad");
    let garbage = d.join("garbage.glb");
    std::fs::write(&garbage, b"glTF\x02\0\0\0garbage garbage garbage").expect("writes");
    let o = d.join("o.png");
    fails(&[s(&garbage), "-o", s(&o)], "not a valid glTF file");
    fails(&["examples/kiosk.fnt", "-o", s(&o), "--size", "100000x100000"], "out of range");
    fails(&["examples/kiosk.fnt", "-o", s(&o), "--size", "16000x16000"], "more than the");
    fails(&["examples/kiosk.fnt", "-o", s(&o), "--turntable", "0"], "1 to 720 frames");
    fails(&["examples/kiosk.fnt", "-o", s(&o), "--samples", "3"], "--samples must be");
    fails(&["examples/kiosk.fnt", "-o", s(&d.join("o.jpg"))], "must end in .png or .gif");
    // Turntables too large to hold are refused before a frame is drawn.
    let big = ["--size", "4000x4000", "--samples", "1", "--turntable", "720"];
    fails(
        &[&["examples/kiosk.fnt", "-o", s(&o)], &big[..], &["--sheet"]].concat(),
        "sheet of 4000x4000 frames is too large",
    );
    fails(&[&["examples/kiosk.fnt", "-o", s(&o)], &big[..]].concat(), "more than the 268435456 an animation may have");
    fails(&[s(&d.join("missing.glb")), "-o", s(&o)], "cannot read");
    let empty = d.join("empty.gltf");
    std::fs::write(&empty, br#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{}]}"#).expect("writes");
    fails(&[s(&empty), "-o", s(&o)], "no triangles");
    // A file that exists beside the model's folder, so the refusal is for where it is.
    std::fs::write(d.join("../secret.bin"), b"1234").expect("writes");
    let escape = d.join("escape.gltf");
    std::fs::write(&escape, br#"{"asset":{"version":"2.0"},"buffers":[{"uri":"..%2Fsecret.bin","byteLength":4}]}"#)
        .expect("writes");
    fails(&[s(&escape), "-o", s(&o)], "outside the folder fnt may read");
    let absolute = d.join("absolute.gltf");
    std::fs::write(&absolute, br#"{"asset":{"version":"2.0"},"buffers":[{"uri":"/etc/passwd","byteLength":4}]}"#)
        .expect("writes");
    fails(&[s(&absolute), "-o", s(&o)], "outside the folder fnt may read");
    // A buffer shorter than an accessor says: refused, not read out of bounds.
    let short = d.join("short.gltf");
    std::fs::write(
        &short,
        br#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
        "buffers":[{"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAA","byteLength":12}],
        "bufferViews":[{"buffer":0,"byteLength":12}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[0,0,0]}]}"#,
    )
    .expect("writes");
    fails(&[s(&short), "-o", s(&o)], "reads past the end");
    assert!(!o.exists(), "no image is written on failure");
}
