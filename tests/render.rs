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

/// A `.glb` file of `json` and the binary chunk `bin`.
fn glb(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).expect("json");
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while b.len() % 4 != 0 {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

/// Runs `fnt render ARGS` under an address-space limit of `kib` KiB and a 60 s timeout, so
/// that a render that would take gigabytes or minutes fails the test instead of the machine.
fn render_bounded(kib: u64, args: &[&str]) -> (Option<i32>, String) {
    let fnt = env!("CARGO_BIN_EXE_fnt");
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    let script = format!("ulimit -v {kib}; exec timeout 60 '{fnt}' render {}", quoted.join(" "));
    let out = std::process::Command::new("sh")
        .args(["-c", &script])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NO_COLOR", "1")
        .output()
        .expect("runs sh");
    (out.status.code(), String::from_utf8_lossy(&out.stderr).replace("\n  │ ", " "))
}

/// One triangle's positions (three VEC3 floats) as bytes.
fn one_triangle() -> Vec<u8> {
    [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0].iter().flat_map(|x| x.to_le_bytes()).collect()
}

#[test]
fn a_glb_whose_nodes_share_children_is_refused_before_it_is_expanded() {
    // Node i has children [i+1, i+1]: 31 levels make 2^30 instances of the last node's one
    // triangle from a 2 KB file.
    let d = out_dir("dag");
    let n = 31;
    let mut nodes: Vec<serde_json::Value> =
        (0..n - 1).map(|i| serde_json::json!({"children": [i + 1, i + 1]})).collect();
    nodes.push(serde_json::json!({"mesh": 0}));
    let bin = one_triangle();
    let json = serde_json::json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": nodes,
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [{"buffer": 0, "byteLength": bin.len()}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}]
    });
    let file = d.join("dag.glb");
    std::fs::write(&file, glb(&json, &bin)).expect("writes");
    let o = d.join("o.png");
    let (code, err) = render_bounded(1 << 20, &[s(&file), "-o", s(&o), "--size", "200x150"]);
    assert_eq!(code, Some(1), "refused with exit 1 within 1 GiB and 60 s:\n{err}");
    assert!(err.contains("more than 40000000 triangles"), "{err}");
    assert!(!o.exists());
}

#[test]
fn a_long_triangle_strip_is_refused_by_the_memory_budget_before_it_is_drawn() {
    // 3 positions and 10 M u8 indices as one TRIANGLE_STRIP: 10 M triangles from 10 MB.
    let d = out_dir("strip");
    let count = 10_000_000usize;
    let mut bin = one_triangle();
    bin.extend((0..count).map(|i| (i % 3) as u8));
    let json = serde_json::json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "mode": 5}]}],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": count}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5121, "count": count, "type": "SCALAR"}
        ]
    });
    let file = d.join("strip.glb");
    std::fs::write(&file, glb(&json, &bin)).expect("writes");
    let o = d.join("o.png");
    let args = [s(&file), "-o", s(&o), "--size", "64x48", "--samples", "1"];
    let (code, err) = render_bounded(1 << 20, &args);
    assert_eq!(code, Some(1), "refused with exit 1 within 1 GiB and 60 s:\n{err}");
    assert!(err.contains("more than --max-memory 1 GiB") && err.contains("9999998 triangles"), "{err}");
}

/// A `.glb` of `n` triangles, each with its own material and its own `side`×`side` PNG (all
/// zeros, so the file stays small).
fn textured_glb(n: usize, side: u32) -> Vec<u8> {
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png_bytes, side, side);
        enc.set_color(png::ColorType::Rgba);
        enc.set_compression(png::Compression::Fast);
        let mut w = enc.write_header().expect("header");
        w.write_image_data(&vec![0u8; (side * side * 4) as usize]).expect("pixels");
    }
    let mut bin = Vec::new();
    let (mut views, mut accessors, mut meshes, mut nodes) = (vec![], vec![], vec![], vec![]);
    let (mut materials, mut images, mut textures) = (vec![], vec![], vec![]);
    for k in 0..n {
        let x = k as f32 * 1.5;
        let pos: Vec<u8> = [x, 0.0, 0.0, x + 1.0, 0.0, 0.0, x, 1.0, 0.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        let uv: Vec<u8> = [0.0f32, 0.0, 1.0, 0.0, 0.0, 1.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        for (bytes, ty, min, max) in [
            (pos, "VEC3", serde_json::json!([x, 0, 0]), serde_json::json!([x + 1.0, 1, 0])),
            (uv, "VEC2", serde_json::Value::Null, serde_json::Value::Null),
        ] {
            views.push(serde_json::json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()}));
            let mut a =
                serde_json::json!({"bufferView": views.len() - 1, "componentType": 5126, "count": 3, "type": ty});
            if !min.is_null() {
                a["min"] = min;
                a["max"] = max;
            }
            accessors.push(a);
            bin.extend(bytes);
        }
        views.push(serde_json::json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": png_bytes.len()}));
        bin.extend(&png_bytes);
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        images.push(serde_json::json!({"bufferView": views.len() - 1, "mimeType": "image/png"}));
        textures.push(serde_json::json!({"source": k}));
        materials.push(serde_json::json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": k}}}));
        let primitive = serde_json::json!({"attributes": {"POSITION": 2 * k, "TEXCOORD_0": 2 * k + 1}, "material": k});
        meshes.push(serde_json::json!({"primitives": [primitive]}));
        nodes.push(serde_json::json!({"mesh": k}));
    }
    let json = serde_json::json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": (0..n).collect::<Vec<_>>()}], "nodes": nodes,
        "meshes": meshes, "materials": materials, "images": images, "textures": textures,
        "buffers": [{"byteLength": bin.len()}], "bufferViews": views, "accessors": accessors
    });
    glb(&json, &bin)
}

#[test]
fn large_textures_are_kept_at_the_resolution_the_frame_can_show() {
    // 12 materials with a 4096² PNG each: 12 × 85 MB once decoded with their mip chains,
    // to draw 12 triangles at 200×150.
    let d = out_dir("pngbomb");
    let file = d.join("textures.glb");
    std::fs::write(&file, textured_glb(12, 4096)).expect("writes");
    let o = d.join("o.png");
    let (code, err) = render_bounded(700 << 10, &[s(&file), "-o", s(&o), "--size", "200x150"]);
    assert_eq!(code, Some(0), "drawn within 700 MiB:\n{err}");
    let p = read_png(&o);
    assert_eq!((p.width, p.height), (200, 150));
    // The textures are black: the triangles are dark on the light background.
    assert!(p.rgba.chunks_exact(4).any(|c| c[0] < 60), "the triangles are drawn");
    // From the library: each texture is kept at 512 texels (200×150 at 4 samples a pixel is
    // 400 samples across), and refused when even that does not fit the budget.
    let bytes = std::fs::read(&file).expect("reads");
    let limits = fnt::render::gltf::Limits { max_memory: 1 << 30, texture_side: 512, frame_bytes: 0 };
    let m = fnt::render::gltf::from_bytes_limited(&bytes, None, &limits).expect("reads");
    assert!(
        m.textures.iter().all(|t| t.size() == 512.0),
        "{:?}",
        m.textures.iter().map(|t| t.size()).collect::<Vec<_>>()
    );
    let tight = fnt::render::gltf::Limits { max_memory: 4 << 20, texture_side: 512, frame_bytes: 0 };
    let Err(e) = fnt::render::gltf::from_bytes_limited(&bytes, None, &tight) else { panic!("read within 4 MiB") };
    assert!(e.message.contains("of textures") && e.message.contains("more than --max-memory 4 MiB"), "{}", e.message);
}

/// A PNG as it is stored: colour type, bit depth, size and raw samples (16-bit ones
/// big-endian), with the palette of an indexed one.
struct RawPng {
    color: png::ColorType,
    depth: png::BitDepth,
    width: usize,
    height: usize,
    data: Vec<u8>,
    palette: Option<Vec<u8>>,
}

fn read_raw(path: &Path) -> RawPng {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("reads {}: {e}", path.display()));
    let mut d = png::Decoder::new(std::io::Cursor::new(bytes));
    d.set_transformations(png::Transformations::IDENTITY);
    let mut r = d.read_info().expect("a PNG");
    let palette = r.info().palette.as_ref().map(|p| p.to_vec());
    let mut buf = vec![0; r.output_buffer_size().expect("a size")];
    let info = r.next_frame(&mut buf).expect("a frame");
    buf.truncate(info.buffer_size());
    RawPng {
        color: info.color_type,
        depth: info.bit_depth,
        width: info.width as usize,
        height: info.height as usize,
        data: buf,
        palette,
    }
}

/// The first preset of rules/shadirvan.fnt.
fn first_preset() -> String {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("rules/shadirvan.fnt")).expect("reads");
    let line = text.lines().find(|l| l.starts_with("preset ")).expect("a preset");
    line["preset ".len()..].split(|c: char| !c.is_alphanumeric() && c != '_').next().expect("a name").to_string()
}

#[test]
fn the_mask_is_white_exactly_where_the_picture_shows_the_model() {
    let d = out_dir("mask");
    let preset = first_preset();
    let base = ["rules/shadirvan.fnt", "--preset", &preset, "--size", "160x120", "--view", "30,15"];
    let (rgb, rgb1, mask, mask1) = (d.join("rgb.png"), d.join("rgb1.png"), d.join("mask.png"), d.join("mask1.png"));
    render(&[&base[..], &["-o", s(&rgb)]].concat());
    render(&[&base[..], &["-o", s(&mask), "--mode", "mask"]].concat());
    render(&[&base[..], &["-o", s(&rgb1), "--samples", "1"]].concat());
    render(&[&base[..], &["-o", s(&mask1), "--mode", "mask", "--samples", "1"]].concat());
    let bg = [0xe4, 0xe8, 0xed];
    for (picture, m, samples) in [(&rgb, &mask, 4), (&rgb1, &mask1, 1)] {
        let m = read_raw(m);
        assert_eq!((m.color, m.depth, m.width, m.height), (png::ColorType::Grayscale, png::BitDepth::Eight, 160, 120));
        assert!(m.data.iter().all(|&v| v == 0 || v == 255), "a mask is 0 or 255");
        let white = m.data.iter().filter(|&&v| v == 255).count();
        assert!(white > 160 * 120 / 10 && white < 160 * 120 * 9 / 10, "{white} white pixels");
        let p = read_png(picture);
        let differs: Vec<bool> = p.rgba.chunks_exact(4).map(|c| c[..3] != bg).collect();
        // Every white pixel shows the model; with one sample a pixel, every pixel that shows
        // it is white (a few may be the background's colour by chance).
        let white_on_bg = m.data.iter().zip(&differs).filter(|(&v, &d)| v == 255 && !d).count();
        assert!(white_on_bg <= white / 500, "{white_on_bg} white pixels show the background");
        let missed = m.data.iter().zip(&differs).filter(|(&v, &d)| v == 0 && d).count();
        let edge = if samples == 1 { 0 } else { white / 10 };
        assert!(missed <= edge, "{missed} pixels show the model but are black in the mask ({samples} samples)");
    }
}

#[test]
fn depth_is_millimetres_from_the_camera_and_grows_away_from_it() {
    let d = out_dir("depth");
    let scene = test_scene(&d);
    let o = d.join("depth.png");
    // Looking down at the floor (y = -1) between the cubes, from 8 m away: the centre pixel
    // (201×151 has one; with one sample a pixel, at its centre) sees the target, 8.246 m
    // along the view direction.
    let camera = ["--size", "201x151", "--eye", "0,1,8", "--target", "0,-1,0"];
    render(&[&[s(&scene), "-o", s(&o), "--mode", "depth", "--samples", "1"], &camera[..]].concat());
    let p = read_raw(&o);
    assert_eq!((p.color, p.depth), (png::ColorType::Grayscale, png::BitDepth::Sixteen));
    let at =
        |x: usize, y: usize| u16::from_be_bytes([p.data[2 * (y * p.width + x)], p.data[2 * (y * p.width + x) + 1]]);
    let centre = at(100, 75);
    assert!((8240..=8252).contains(&centre), "the centre is {centre} mm away, not 8246");
    // Up the centre column the floor recedes: depth grows row by row while it is floor,
    // and the sky above the floor is 0.
    let column: Vec<u16> = (0..151).rev().map(|y| at(100, y)).collect();
    let floor: Vec<u16> = column.iter().copied().skip_while(|&v| v == 0).take_while(|&v| v > 0).collect();
    assert!(floor.len() > 40, "{column:?}");
    assert!(floor.windows(2).all(|w| w[1] >= w[0]), "depth grows away from the camera: {floor:?}");
    assert!(floor.last() > floor.first());
    assert_eq!(at(100, 0), 0, "the background is 0");
    // With 4 samples a pixel takes its nearest sample's depth: a little nearer on the floor.
    render(&[&[s(&scene), "-o", s(&o), "--mode", "depth"], &camera[..]].concat());
    let p = read_raw(&o);
    let centre4 = u16::from_be_bytes([p.data[2 * (75 * 201 + 100)], p.data[2 * (75 * 201 + 100) + 1]]);
    assert!((8180..=8246).contains(&centre4), "{centre4} mm with 4 samples");
}

#[test]
fn parts_are_an_indexed_png_with_a_legend_naming_the_rules_of_the_file() {
    let d = out_dir("parts");
    let preset = first_preset();
    let o = d.join("parts.png");
    render(&["rules/shadirvan.fnt", "--preset", &preset, "-o", s(&o), "--mode", "parts", "--size", "200x150"]);
    let p = read_raw(&o);
    assert_eq!((p.color, p.depth), (png::ColorType::Indexed, png::BitDepth::Eight));
    let legend: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("parts.json")).expect("the legend beside the image"))
            .expect("json");
    let parts = legend["parts"].as_array().expect("parts");
    let rules =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("rules/shadirvan.fnt")).expect("reads");
    let mut total = legend["background"]["pixels"].as_u64().expect("background pixels");
    for (k, part) in parts.iter().enumerate() {
        assert_eq!(part["id"].as_u64(), Some(k as u64 + 1));
        let name = part["name"].as_str().expect("a name");
        let source = part["source"].as_str().expect("a source");
        let line: usize = source.strip_prefix("shadirvan.fnt:").expect("a line of the file").parse().expect("a line");
        // The source is the line that made the shape (for the start rule, its first line,
        // the `@StartRule` above it).
        let at_rule = rules.lines().skip(line - 1).take(2).any(|l| l.contains(name));
        assert!(at_rule, "{name} is not made at {source}");
        let pixels = p.data.iter().filter(|&&v| v as usize == k + 1).count() as u64;
        assert_eq!(part["pixels"].as_u64(), Some(pixels), "{name}");
        total += pixels;
    }
    assert_eq!(total, 200 * 150, "every pixel is the background or a part of the legend");
    let seen: std::collections::HashSet<u8> = p.data.iter().copied().filter(|&v| v > 0).collect();
    assert!(seen.len() >= 8, "only {} parts seen", seen.len());
    let names: Vec<&str> = parts.iter().map(|q| q["name"].as_str().unwrap_or("")).collect();
    assert!(names.contains(&"Dome") || names.contains(&"TopRoof"), "{names:?}");
    assert!(p.palette.expect("a palette").len() >= 3 * (parts.len() + 1));
    // --legend puts it elsewhere; the same bytes for one thread and two.
    let (a, b, l) = (d.join("a.png"), d.join("b.png"), d.join("legend.json"));
    let args = ["rules/shadirvan.fnt", "--preset", &preset, "--mode", "parts", "--size", "200x150"];
    render(&[&args[..], &["-o", s(&a), "--threads", "1", "--legend", s(&l)]].concat());
    render(&[&args[..], &["-o", s(&b), "--threads", "2"]].concat());
    assert!(l.exists() && d.join("b.json").exists());
    assert_eq!(std::fs::read(&a).expect("a"), std::fs::read(&b).expect("b"));
    assert_eq!(std::fs::read(&a).expect("a"), std::fs::read(&o).expect("o"));
}

#[test]
fn a_camera_placed_with_eye_and_target_draws_what_the_same_view_draws() {
    let d = out_dir("eye");
    let (v, cam, e) = (d.join("view.png"), d.join("cam.json"), d.join("eye.png"));
    let base = ["examples/kiosk.fnt", "--size", "240x180", "--fov", "50"];
    render(&[&base[..], &["-o", s(&v), "--view", "120,25", "--camera-json", s(&cam)]].concat());
    let c: serde_json::Value = serde_json::from_slice(&std::fs::read(&cam).expect("reads")).expect("json");
    let point = |k: &str| c[k].as_array().expect(k).iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",");
    let (eye, target) = (point("eye"), point("target"));
    render(&[&base[..], &["-o", s(&e), "--eye", &eye, "--target", &target]].concat());
    let (a, b) = (read_png(&v), read_png(&e));
    let differ = a
        .rgba
        .chunks_exact(4)
        .zip(b.rgba.chunks_exact(4))
        .filter(|(p, q)| p.iter().zip(q.iter()).any(|(x, y)| x.abs_diff(*y) > 12))
        .count();
    assert!(differ <= 240 * 180 / 500, "{differ} pixels differ between --view and the same --eye/--target");
    // The model need not be in the frame: looking away from it gives an empty mask.
    let away = d.join("away.png");
    render(&[
        "examples/kiosk.fnt",
        "-o",
        s(&away),
        "--size",
        "64x48",
        "--mode",
        "mask",
        "--eye",
        "0,1.6,-30",
        "--target",
        "0,1.6,-60",
    ]);
    assert!(read_raw(&away).data.iter().all(|&x| x == 0));
}

#[test]
fn modes_and_cameras_that_do_not_fit_together_are_refused() {
    let d = out_dir("mode-bad");
    let o = d.join("o.png");
    let k = "examples/kiosk.fnt";
    let clap = |args: &[&str], words: &str| {
        let out = run_fnt(&[&["render", k, "-o", s(&o)], args].concat());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(words), "{args:?}: {err}");
    };
    clap(&["--eye", "1,2,3", "--target", "0,0,0", "--view", "front"], "cannot be used with");
    clap(&["--eye", "1,2,3", "--target", "0,0,0", "--distance", "5"], "cannot be used with");
    clap(&["--eye", "1,2,3"], "--target");
    clap(&["--target", "1,2,3"], "--eye");
    clap(&["--eye", "1,2", "--target", "0,0,0"], "is not a point");
    clap(&["--mode", "normals"], "is not a mode");
    fails(&[k, "-o", s(&o), "--eye", "1,2,3", "--target", "1,2,3"], "the camera has no direction");
    fails(&[k, "-o", s(&d.join("o.gif")), "--mode", "mask"], "the output must end in .png");
    fails(&[k, "-o", s(&o), "--mode", "depth", "--turntable", "4"], "leave out --turntable");
    fails(&[k, "-o", s(&o), "--legend", s(&d.join("l.json"))], "--legend is the legend of --mode parts");
    fails(&[k, "-o", s(&o), "--mode", "parts", "--legend", s(&o)], "must not be the image itself");
    fails(&[k, "-o", s(&o), "--max-memory", "1M"], "more than --max-memory 1 MiB");
    assert!(!o.exists());
}
