//! Hostile assets (issue 13): a truncated or mislabelled `.glb`, a huge declared buffer, an
//! image or `.mtl` an asset names outside the rule file's folder tree (`../`, absolute,
//! `file://`, `http://`, percent-encoded, through a symbolic link), an image of 20 000 ×
//! 20 000 pixels. Each is a diagnostic and exit 1, never a panic, and a secret file beside
//! the root is never read: its content appears in no output and no file is written.

use crate::common;
use common::{fnt, temp};
use std::path::{Path, PathBuf};

const SECRET: &str = "TOPSECRET-5f3a9";

/// A root folder `root/` (the rules' folder) and, beside it, secret files an asset might
/// name: `secret.png` (a real PNG with the secret in a text chunk), `secret.mtl`.
fn layout(name: &str) -> (PathBuf, PathBuf) {
    let d = temp(name);
    let root = d.join("root");
    std::fs::create_dir_all(&root).unwrap();
    std::fs::write(d.join("secret.png"), png(4, 4, SECRET)).unwrap();
    std::fs::write(d.join("secret.mtl"), format!("newmtl {SECRET}\nKd 1 0 0\n")).unwrap();
    (d, root)
}

/// A greyscale PNG of `w` × `h` with a tEXt chunk: black, stored uncompressed, for a tiny
/// image; for a huge one the IDAT is a token (its header alone is read before the refusal).
fn png(w: u32, h: u32, text: &str) -> Vec<u8> {
    fn chunk(out: &mut Vec<u8>, kind: &[u8], data: &[u8]) {
        out.extend((data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend(data);
        out.extend(&body);
        out.extend(crc32fast::hash(&body).to_be_bytes());
    }
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 0, 0, 0, 0]); // 8-bit greyscale
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"tEXt", format!("Comment\0{text}").as_bytes());
    let raw = vec![0u8; if w * h <= 4096 { ((w + 1) * h) as usize } else { 1 }];
    // zlib: a header, one stored block, the Adler-32 of the data.
    let mut z = vec![0x78, 0x01, 0x01];
    z.extend((raw.len() as u16).to_le_bytes());
    z.extend((!(raw.len() as u16)).to_le_bytes());
    z.extend(&raw);
    let (a, b) = raw.iter().fold((1u32, 0u32), |(a, b), &x| ((a + x as u32) % 65521, (b + a + x as u32) % 65521));
    z.extend((b << 16 | a).to_be_bytes());
    chunk(&mut out, b"IDAT", &z);
    chunk(&mut out, b"IEND", b"");
    out
}

fn base64(bytes: &[u8]) -> String {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            s.push(if k <= c.len() { A[(n >> (18 - 6 * k) & 63) as usize] as char } else { '=' });
        }
    }
    s
}

/// A triangle with UVs and a material whose base colour image is `image` (the JSON of a
/// glTF image object), `buffer_len` the buffer's declared length.
fn textured_gltf(image: &str, buffer_len: usize) -> String {
    let floats: [f32; 15] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0];
    let bytes: Vec<u8> = floats.iter().flat_map(|f| f.to_le_bytes()).collect();
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1}},"material":0}}]}}],
"materials":[{{"name":"m","pbrMetallicRoughness":{{"baseColorTexture":{{"index":0}}}}}}],
"textures":[{{"source":0}}],"images":[{image}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
 {{"bufferView":1,"componentType":5126,"count":3,"type":"VEC2"}}],
"bufferViews":[{{"buffer":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":24}}],
"buffers":[{{"uri":"data:application/octet-stream;base64,{}","byteLength":{buffer_len}}}]}}"#,
        base64(&bytes)
    )
}

/// Builds `root/a.fnt` inserting `asset` and checks the refusal: exit 1, `says` in the
/// message, no panic, no secret, no output file.
#[track_caller]
fn refused(root: &Path, asset: &str, says: &str) {
    std::fs::write(root.join("a.fnt"), format!("@StartRule\nA --> s(1, 1, 1) i(\"{asset}\") X\n")).unwrap();
    let out = root.join("a.glb");
    let _ = std::fs::remove_file(&out);
    let r = fnt(&["build", root.join("a.fnt").to_str().unwrap(), "-o", out.to_str().unwrap(), "-q"]);
    assert_eq!(r.code, 1, "{asset}: {}", r.stderr);
    // The message as words, without miette's line breaks and frame.
    let flat = r.stderr.replace('│', " ").split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(flat.contains(says), "{asset}: expected {says:?} in {}", r.stderr);
    assert!(!r.stderr.contains("panicked") && !r.stderr.contains(SECRET), "{asset}: {}", r.stderr);
    assert!(!r.stdout.contains(SECRET));
    assert!(!out.exists(), "{asset}: a model was written");
}

#[test]
fn broken_glb_files_are_diagnostics() {
    let (_, root) = layout("hostile-glb");
    let good = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/assets/kiosk.glb")).unwrap();
    std::fs::write(root.join("half.glb"), &good[..good.len() / 2]).unwrap();
    refused(&root, "half.glb", "cannot read the asset");
    let mut magic = good.clone();
    magic[..4].copy_from_slice(b"glTX");
    std::fs::write(root.join("magic.glb"), &magic).unwrap();
    refused(&root, "magic.glb", "cannot read the asset");
    std::fs::write(root.join("huge.gltf"), textured_gltf(r#"{"uri":"x.png"}"#, 1 << 40)).unwrap();
    refused(&root, "huge.gltf", "more than the read limit");
    // The control: kiosk.glb itself builds.
    std::fs::write(root.join("good.glb"), &good).unwrap();
    std::fs::write(root.join("a.fnt"), "@StartRule\nA --> s(1, 1, 1) i(\"good.glb\") X\n").unwrap();
    let r = fnt(&["build", root.join("a.fnt").to_str().unwrap(), "-o", root.join("a.glb").to_str().unwrap(), "-q"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

#[test]
fn an_asset_image_outside_the_root_is_never_read() {
    let (d, root) = layout("hostile-image-uri");
    // The control: the same image inside the root is read.
    std::fs::write(root.join("inside.png"), png(4, 4, "fine")).unwrap();
    std::fs::write(root.join("ok.gltf"), textured_gltf(r#"{"uri":"inside.png"}"#, 60)).unwrap();
    std::fs::write(root.join("a.fnt"), "@StartRule\nA --> s(1, 1, 1) i(\"ok.gltf\") X\n").unwrap();
    let r = fnt(&["build", root.join("a.fnt").to_str().unwrap(), "-o", root.join("a.glb").to_str().unwrap(), "-q"]);
    assert_eq!(r.code, 0, "{}", r.stderr);

    let abs = d.join("secret.png").to_string_lossy().into_owned();
    let cases = [
        ("../secret.png".to_string(), "outside the folder fnt may read"),
        ("%2e%2e/secret.png".to_string(), "outside the folder fnt may read"),
        (abs.clone(), "outside the folder fnt may read"),
        (format!("file://{abs}"), "is not a relative file name"),
        ("http://example.com/x.png".to_string(), "is not a relative file name"),
    ];
    for (k, (uri, says)) in cases.iter().enumerate() {
        let name = format!("img{k}.gltf");
        std::fs::write(root.join(&name), textured_gltf(&format!(r#"{{"uri":"{uri}"}}"#), 60)).unwrap();
        refused(&root, &name, says);
    }
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(d.join("secret.png"), root.join("link.png")).unwrap();
        std::fs::write(root.join("link.gltf"), textured_gltf(r#"{"uri":"link.png"}"#, 60)).unwrap();
        refused(&root, "link.gltf", "outside the folder fnt may read");
    }
}

#[test]
fn a_huge_or_false_image_in_an_asset_is_refused_by_its_header() {
    let (_, root) = layout("hostile-image-size");
    let huge = format!(r#"{{"uri":"data:image/png;base64,{}"}}"#, base64(&png(20000, 20000, "x")));
    std::fs::write(root.join("huge.gltf"), textured_gltf(&huge, 60)).unwrap();
    refused(&root, "huge.gltf", "is 20000 × 20000 pixels");
    std::fs::write(root.join("notpng.png"), "GIF89a, not a PNG").unwrap();
    std::fs::write(root.join("false.gltf"), textured_gltf(r#"{"uri":"notpng.png"}"#, 60)).unwrap();
    refused(&root, "false.gltf", "is not a PNG or JPEG image");
    // An image in a bufferView past its buffer.
    std::fs::write(
        root.join("view.gltf"),
        textured_gltf(r#"{"bufferView":1,"mimeType":"image/png"}"#, 60).replace(
            r#"{"buffer":0,"byteOffset":36,"byteLength":24}"#,
            r#"{"buffer":0,"byteOffset":36,"byteLength":99}"#,
        ),
    )
    .unwrap();
    refused(&root, "view.gltf", "cannot read the asset");
    // The same in an OBJ's map_Kd.
    std::fs::write(root.join("huge.png"), png(20000, 20000, "x")).unwrap();
    std::fs::write(root.join("huge.mtl"), "newmtl m\nmap_Kd huge.png\n").unwrap();
    std::fs::write(root.join("huge.obj"), "mtllib huge.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m\nf 1 2 3\n").unwrap();
    refused(&root, "huge.obj", "is 20000 × 20000 pixels");
}

#[test]
fn an_obj_cannot_name_files_outside_the_root() {
    let (d, root) = layout("hostile-obj");
    let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m\nf 1 2 3\n";
    let abs = d.join("secret.mtl").to_string_lossy().into_owned();
    for (k, mtllib) in ["../secret.mtl", abs.as_str()].iter().enumerate() {
        std::fs::write(root.join(format!("m{k}.obj")), format!("mtllib {mtllib}\n{tri}")).unwrap();
        refused(&root, &format!("m{k}.obj"), "outside the folder fnt may read");
    }
    let abs_png = d.join("secret.png").to_string_lossy().into_owned();
    for (k, map) in ["../secret.png", abs_png.as_str(), "-s 1 1 1 ../secret.png"].iter().enumerate() {
        std::fs::write(root.join(format!("t{k}.mtl")), format!("newmtl m\nKd 1 1 1\nmap_Kd {map}\n")).unwrap();
        std::fs::write(root.join(format!("t{k}.obj")), format!("mtllib t{k}.mtl\n{tri}")).unwrap();
        refused(&root, &format!("t{k}.obj"), "outside the folder fnt may read");
    }
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(d.join("secret.mtl"), root.join("link.mtl")).unwrap();
        std::fs::write(root.join("link.obj"), format!("mtllib link.mtl\n{tri}")).unwrap();
        refused(&root, "link.obj", "outside the folder fnt may read");
    }
    // Broken OBJ text: an index past the vertices, a face of garbage.
    std::fs::write(root.join("bad.obj"), "v 0 0 0\nv 1 0 0\nf 1 2 9\n").unwrap();
    refused(&root, "bad.obj", "not a readable OBJ file");
    std::fs::write(root.join("junk.obj"), "v 0 0 0\nf a b c\n").unwrap();
    refused(&root, "junk.obj", "not a readable OBJ file");
    // The control: the triangle with a material inside the root builds.
    std::fs::write(root.join("ok.mtl"), "newmtl m\nKd 1 0 0\n").unwrap();
    std::fs::write(root.join("ok.obj"), format!("mtllib ok.mtl\n{tri}")).unwrap();
    std::fs::write(root.join("a.fnt"), "@StartRule\nA --> s(1, 1, 1) i(\"ok.obj\") X\n").unwrap();
    let r = fnt(&["build", root.join("a.fnt").to_str().unwrap(), "-o", root.join("a.glb").to_str().unwrap(), "-q"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

/// A `.glb` of three positions and one `TRIANGLE_STRIP` of `n` u8 indices (no normals, so
/// every triangle gets three vertices of its own): `n` bytes of file, `n − 2` triangles.
fn strip_glb(n: usize) -> Vec<u8> {
    let mut bin: Vec<u8> =
        [0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0].iter().flat_map(|f| f.to_le_bytes()).collect();
    bin.extend((0..n).map(|i| (i % 3) as u8));
    bin.resize(bin.len().next_multiple_of(4), 0);
    let mut json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1,"mode":5}}]}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
 {{"bufferView":1,"componentType":5121,"count":{n},"type":"SCALAR"}}],
"bufferViews":[{{"buffer":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":{n}}}],
"buffers":[{{"byteLength":{}}}]}}"#,
        bin.len()
    )
    .into_bytes();
    json.resize(json.len().next_multiple_of(4), b' ');
    let mut out = b"glTF".to_vec();
    out.extend(2u32.to_le_bytes());
    out.extend(((12 + 8 + json.len() + 8 + bin.len()) as u32).to_le_bytes());
    out.extend((json.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(&json);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(&bin);
    out
}

/// Runs `fnt build root/a.fnt` inserting `asset`, with `extra` arguments, under an address
/// space of 1 GiB (`prlimit --as`, where there is one): a build that allocates what the
/// file expands to aborts there; one that counts first is refused with a diagnostic.
fn build_bounded(root: &Path, asset: &str, extra: &[&str]) -> common::Run {
    std::fs::write(root.join("a.fnt"), format!("@StartRule\nA --> s(2, 2, 2) i(\"{asset}\")\n")).unwrap();
    let (rules, out) = (root.join("a.fnt"), root.join("a.glb"));
    let mut args = vec!["build", rules.to_str().unwrap(), "-o", out.to_str().unwrap(), "-q"];
    args.extend(extra);
    let prlimit = std::process::Command::new("prlimit").arg("--version").output().is_ok_and(|o| o.status.success());
    let output = match prlimit {
        true => std::process::Command::new("prlimit")
            .arg(format!("--as={}", 1u64 << 30))
            .arg("--")
            .arg(env!("CARGO_BIN_EXE_fnt"))
            .args(&args)
            .env("NO_COLOR", "1")
            .output()
            .expect("runs prlimit"),
        false => common::run_fnt(&args),
    };
    let r = common::Run {
        code: output.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&output.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&output.stderr)
            .replace('│', " ")
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" "),
    };
    assert!(!r.stderr.contains("panicked") && !r.stderr.contains("memory allocation"), "{asset}: {}", r.stderr);
    r
}

#[test]
fn an_asset_that_expands_past_the_memory_budget_is_refused_before_it_is_made() {
    let (_, root) = layout("hostile-expand");
    // 10 MB of u8 strip indices: 10 M triangles of three vertices each, about 1.2 GiB of
    // meshes from 10 MB of file (this reached 2.2 GB before the budget refused it).
    std::fs::write(root.join("strip.glb"), strip_glb(10_000_000)).unwrap();
    let r = build_bounded(&root, "strip.glb", &[]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    for says in ["9999998 triangles (29999994 vertices)", "1.2 GiB", "512.0 MiB", "--max-memory"] {
        assert!(r.stderr.contains(says), "expected {says:?} in {}", r.stderr);
    }
    assert!(!root.join("a.glb").exists());
    // The vertex budget too, from the same count.
    std::fs::write(root.join("small.glb"), strip_glb(1000)).unwrap();
    let r = build_bounded(&root, "small.glb", &["--max-vertices", "2000"]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("2994 vertices, more than the 2000 the vertex budget leaves"), "{}", r.stderr);
    // An OBJ face of a million references: a 2 MB line that tobj would make into 3 M
    // vertices of ours, counted before it is parsed.
    let mut face = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\nf");
    for i in 0..1_000_000 {
        face.push_str([" 1", " 2", " 3"][i % 3]);
    }
    std::fs::write(root.join("face.obj"), face + "\n").unwrap();
    let r = build_bounded(&root, "face.obj", &["--max-memory", "256M"]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("999998 triangles (2999994 vertices)"), "{}", r.stderr);
    assert!(r.stderr.contains("more than the 128.0 MiB the memory budget leaves"), "{}", r.stderr);
    // The controls: the same files, small enough, build.
    std::fs::write(root.join("ok.glb"), strip_glb(1000)).unwrap();
    assert_eq!(build_bounded(&root, "ok.glb", &[]).code, 0);
    std::fs::write(root.join("ok.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\n").unwrap();
    assert_eq!(build_bounded(&root, "ok.obj", &["--max-memory", "256M"]).code, 0);
}
