//! A rule file from a stranger: what it may read (confinement to the read root, regular
//! files only, no file contents in diagnostics), hostile assets, output that is never lost
//! or mismatched, and commands that end quietly when their output goes nowhere. Each test is
//! a reproducer from the attack review (issue 15).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const MARKER: &str = "TOP-SECRET-MARKER-4711";
const RULES: &str = "@StartRule\nA --> s(1, 1, 1) i(\"box\") X\n";

struct Run {
    code: i32,
    stdout: String,
    stderr: String,
}

/// Runs fnt from `dir` and kills it after 20 s, so a hang fails the test instead of stalling it.
fn fnt_in(dir: &Path, args: &[&str]) -> Run {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fnt"))
        .args(args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs fnt");
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > Duration::from_secs(20) {
            child.kill().unwrap();
            panic!("fnt {args:?} hung");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().unwrap();
    // Diagnostics wrap at 100 columns; the checks read them as one line of words.
    let stderr = String::from_utf8_lossy(&out.stderr).replace('│', " ");
    let r = Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: stderr.split_whitespace().collect::<Vec<_>>().join(" "),
    };
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    r
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fnt-sec-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

fn mkfifo(path: &Path) {
    let ok = Command::new("mkfifo").arg(path).status().unwrap().success();
    assert!(ok, "mkfifo {path:?}");
}

/// A folder with `proj/` (the rule files) and, outside it, secrets a rule file must not reach.
fn layout(name: &str) -> PathBuf {
    let d = temp(name);
    write(&d.join("secret.txt"), &format!("{MARKER}\nline two\n"));
    write(&d.join("secret.fnt"), &format!("attr key = \"{MARKER}\"\n"));
    write(&d.join("secret.bin"), &MARKER.repeat(8));
    std::fs::create_dir_all(d.join("proj")).unwrap();
    d
}

fn import_rules(path: &str) -> String {
    format!("import \"{path}\" as p\n@StartRule\nA --> s(1, 1, 1) i(\"box\") X\n")
}

#[test]
fn imports_outside_the_root_are_refused_and_never_echoed() {
    let d = layout("imports");
    let proj = d.join("proj");
    std::os::unix::fs::symlink(d.join("secret.fnt"), proj.join("link.fnt")).unwrap();
    std::fs::create_dir_all(proj.join("sub")).unwrap();
    let abs = d.join("secret.fnt").to_string_lossy().into_owned();
    for path in [abs.as_str(), "../secret.fnt", "link.fnt", "/etc/passwd", "sub/../../secret.txt"] {
        write(&proj.join("a.fnt"), &import_rules(path));
        let r = fnt_in(&proj, &["build", "a.fnt", "-o", "a.glb"]);
        assert_eq!(r.code, 1, "{path}: {}", r.stderr);
        assert!(r.stderr.contains("outside the folder fnt may read"), "{path}: {}", r.stderr);
        assert!(!r.stderr.contains(MARKER) && !r.stderr.contains("root:x:"), "{path} leaked:\n{}", r.stderr);
        assert!(!proj.join("a.glb").exists());
    }
    // --allow-read widens the root on purpose; --root moves it.
    write(&proj.join("a.fnt"), &import_rules("../secret.fnt"));
    let r = fnt_in(&proj, &["check", "a.fnt", "--allow-read", ".."]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let r = fnt_in(&proj, &["check", "a.fnt", "--root", ".."]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    std::fs::remove_dir_all(&d).unwrap();
}

/// A missing file outside the root gets the same answer as a present one, word for word, so
/// a rule file cannot probe which files exist outside its root: through an import, an asset,
/// a buffer URI inside an asset, or a symbolic link in the root.
#[test]
fn outside_the_root_a_missing_file_and_a_present_one_are_refused_alike() {
    let d = layout("probe");
    let proj = d.join("proj");
    write(&d.join("secret.gltf"), &gltf_with_buffer_uri("secret.bin", 36));
    // `secret` exists outside the root, `absent` (as long, so the carets line up) does not.
    let same = |what: &str, run: &mut dyn FnMut(&str) -> Run| {
        let present = run("secret");
        let missing = run("absent");
        assert_eq!(present.code, 1, "{what}: {}", present.stderr);
        assert!(present.stderr.contains("outside the folder fnt may read"), "{what}: {}", present.stderr);
        assert_eq!(missing.code, 1, "{what}: {}", missing.stderr);
        assert_eq!(missing.stderr.replace("absent", "secret"), present.stderr, "{what}: the answers differ");
        assert!(!proj.join("a.glb").exists(), "{what}");
    };
    let build = |rules: &str| {
        write(&proj.join("a.fnt"), rules);
        fnt_in(&proj, &["build", "a.fnt", "-o", "a.glb"])
    };
    let abs = format!("{}/{{}}.fnt", d.display());
    for spelled in ["../{}.fnt", abs.as_str(), "sub/../../{}.fnt", "../{}.txt/x.fnt", "../{}.gltf/../x.fnt"] {
        same(spelled, &mut |name| build(&import_rules(&spelled.replace("{}", name))));
    }
    same("asset", &mut |name| build(&format!("@StartRule\nA --> s(1, 1, 1) i(\"../{name}.gltf\") X\n")));
    same("buffer uri", &mut |name| {
        write(&proj.join("probe.gltf"), &gltf_with_buffer_uri(&format!("../{name}.bin"), 36));
        build("@StartRule\nA --> s(1, 1, 1) i(\"probe.gltf\") X\n")
    });
    same("symlink in the root", &mut |name| {
        let _ = std::fs::remove_file(proj.join("link.fnt"));
        std::os::unix::fs::symlink(d.join(format!("{name}.fnt")), proj.join("link.fnt")).unwrap();
        build(&import_rules("link.fnt"))
    });
    // Inside the root, a missing file is still reported as missing.
    let r = build(&import_rules("absent.fnt"));
    assert!(r.stderr.contains("cannot find the imported file"), "{}", r.stderr);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn an_import_that_is_not_a_rule_file_shows_none_of_its_lines() {
    let d = layout("notfnt");
    let proj = d.join("proj");
    write(&proj.join("notes.txt"), &format!("{MARKER}\n"));
    std::fs::write(proj.join("binary.fnt"), [0xff, 0xfe, b'A', b'\n']).unwrap();
    for (path, why) in [("notes.txt", "not a rule file"), ("binary.fnt", "not UTF-8")] {
        write(&proj.join("a.fnt"), &import_rules(path));
        let r = fnt_in(&proj, &["check", "a.fnt"]);
        assert_eq!(r.code, 1);
        assert!(r.stderr.contains(why), "{path}: {}", r.stderr);
        assert!(r.stderr.contains(path), "the path is named: {}", r.stderr);
        assert!(!r.stderr.contains(MARKER), "{}", r.stderr);
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn fifos_and_devices_end_quickly_with_a_diagnostic() {
    let d = layout("fifo");
    let proj = d.join("proj");
    mkfifo(&proj.join("pipe.fnt"));
    mkfifo(&proj.join("pipe.glb"));
    mkfifo(&proj.join("pipe.bin"));
    std::os::unix::fs::symlink("/dev/zero", proj.join("zero.glb")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", proj.join("zero.fnt")).unwrap();
    // The input itself.
    for input in ["pipe.fnt", "/dev/zero", "/dev/stdin", "zero.fnt"] {
        let r = fnt_in(&proj, &["check", input, "--allow-read", "/dev"]);
        assert_eq!(r.code, 1, "{input}: {}", r.stderr);
        assert!(r.stderr.contains("not a regular file"), "{input}: {}", r.stderr);
    }
    // An import.
    for import in ["pipe.fnt", "zero.fnt"] {
        write(&proj.join("a.fnt"), &import_rules(import));
        let r = fnt_in(&proj, &["check", "a.fnt", "--allow-read", "/dev"]);
        assert_eq!(r.code, 1, "{}", r.stderr);
        assert!(r.stderr.contains("not a regular file"), "{import}: {}", r.stderr);
    }
    // An asset: the message says what the file is, not "not found".
    for asset in ["pipe.glb", "zero.glb"] {
        write(&proj.join("a.fnt"), &format!("@StartRule\nA --> s(1, 1, 1) i(\"{asset}\") X\n"));
        let r = fnt_in(&proj, &["build", "a.fnt", "-o", "a.glb", "--allow-read", "/dev"]);
        assert_eq!(r.code, 1, "{}", r.stderr);
        assert!(r.stderr.contains("not a regular file") && !r.stderr.contains("not found"), "{asset}: {}", r.stderr);
    }
    // A buffer inside an asset.
    write(&proj.join("buf.gltf"), &gltf_with_buffer_uri("pipe.bin", 36));
    write(&proj.join("a.fnt"), "@StartRule\nA --> s(1, 1, 1) i(\"buf.gltf\") X\n");
    let r = fnt_in(&proj, &["build", "a.fnt", "-o", "a.glb"]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("not a regular file"), "{}", r.stderr);
    std::fs::remove_dir_all(&d).unwrap();
}

/// A triangle whose positions are in buffer 0 (`uri`, `len` bytes): 3 floats × 3 vertices.
fn gltf_with_buffer_uri(uri: &str, len: usize) -> String {
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,1]}}],
"bufferViews":[{{"buffer":0,"byteLength":36}}],
"buffers":[{{"uri":"{uri}","byteLength":{len}}}]}}"#
    )
}

/// A triangle in a `data:` buffer of 48 bytes, with the view and accessor fields given.
fn gltf_inline(view_extra: &str, accessor_extra: &str, buffer_len: u64) -> String {
    // Three vertices (0,0,0) (1,0,0) (0,1,0) as little-endian f32, plus 12 bytes of padding.
    let floats: [f32; 12] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0];
    let bytes: Vec<u8> = floats.iter().flat_map(|f| f.to_le_bytes()).collect();
    let b64 = base64(&bytes);
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,1]{accessor_extra}}}],
"bufferViews":[{{"buffer":0,"byteLength":48{view_extra}}}],
"buffers":[{{"uri":"data:application/octet-stream;base64,{b64}","byteLength":{buffer_len}}}]}}"#
    )
}

fn base64(bytes: &[u8]) -> String {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[test]
fn asset_buffers_cannot_exfiltrate_files_outside_the_root() {
    let d = layout("exfil");
    let proj = d.join("proj");
    let abs = d.join("secret.bin").to_string_lossy().into_owned();
    write(&proj.join("a.fnt"), "@StartRule\nA --> s(1, 1, 1) material(\"stone\") i(\"exfil.gltf\") X\n");
    for uri in ["../secret.bin", "%2e%2e/secret.bin", "%2E%2E%2Fsecret.bin", abs.as_str(), "/etc/passwd"] {
        write(&proj.join("exfil.gltf"), &gltf_with_buffer_uri(uri, 36));
        let r = fnt_in(&proj, &["build", "a.fnt", "-o", "a.glb"]);
        assert_eq!(r.code, 1, "{uri}: {}", r.stderr);
        assert!(r.stderr.contains("outside the folder fnt may read"), "{uri}: {}", r.stderr);
        assert!(!proj.join("a.glb").exists(), "{uri}: a model was written");
    }
    for uri in ["file:///etc/passwd", "http://example.com/x.bin"] {
        write(&proj.join("exfil.gltf"), &gltf_with_buffer_uri(uri, 36));
        let r = fnt_in(&proj, &["build", "a.fnt", "-o", "a.glb"]);
        assert_eq!(r.code, 1, "{uri}: {}", r.stderr);
        assert!(r.stderr.contains("not a relative file name"), "{uri}: {}", r.stderr);
    }
    // The asset itself outside the root.
    std::fs::copy(proj.join("exfil.gltf"), d.join("outside.gltf")).unwrap();
    for asset in ["../outside.gltf", &d.join("outside.gltf").to_string_lossy()] {
        write(&proj.join("a.fnt"), &format!("@StartRule\nA --> s(1, 1, 1) i(\"{asset}\") X\n"));
        let r = fnt_in(&proj, &["build", "a.fnt", "-o", "a.glb"]);
        assert_eq!(r.code, 1, "{asset}: {}", r.stderr);
        assert!(r.stderr.contains("outside the folder fnt may read"), "{asset}: {}", r.stderr);
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn hostile_accessors_are_diagnostics_not_panics() {
    let d = temp("hostile");
    write(&d.join("a.fnt"), "@StartRule\nA --> s(1, 1, 1) i(\"h.gltf\") X\n");
    // The control: the same asset, well formed, builds.
    write(&d.join("h.gltf"), &gltf_inline("", "", 48));
    let r = fnt_in(&d, &["build", "a.fnt", "-o", "a.glb"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let cases = [
        (gltf_inline(r#","byteStride":4"#, "", 48), "byteStride of 4"),
        (gltf_inline("", r#","byteOffset":18446744073709551612"#, 48), "runs past"),
        (gltf_inline("", "", 1 << 40), "more than the read limit"),
        (gltf_inline("", "", 48).replace(r#""type":"VEC3""#, r#""type":"VEC2""#), "does not allow"),
    ];
    for (json, needle) in cases {
        write(&d.join("h.gltf"), &json);
        let r = fnt_in(&d, &["build", "a.fnt", "-o", "a.glb"]);
        assert_eq!(r.code, 1, "{needle}: {}", r.stderr);
        assert!(r.stderr.contains(needle), "{needle}: {}", r.stderr);
    }
    std::fs::remove_dir_all(&d).unwrap();
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

/// The side files a `.gltf` names, all of which must exist.
fn side_files(gltf: &Path) -> Vec<String> {
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(gltf).unwrap()).unwrap();
    let mut out = Vec::new();
    for key in ["buffers", "images"] {
        for item in v[key].as_array().into_iter().flatten() {
            if let Some(uri) = item["uri"].as_str() {
                out.push(uri.to_string());
            }
        }
    }
    out
}

fn crate_path(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel).to_string_lossy().into_owned()
}

#[test]
fn a_gltf_set_is_replaced_as_a_whole() {
    let d = temp("gltfset");
    let kiosk = crate_path("examples/kiosk.fnt");
    let shadirvan = crate_path("rules/shadirvan.fnt");
    let args = |input: &str| {
        vec![
            "build".to_string(),
            input.to_string(),
            "-o".into(),
            "k.gltf".into(),
            "--textures".into(),
            "external".into(),
            "--texture-size".into(),
            "16".into(),
        ]
    };
    let run = |input: &str| {
        let a = args(input);
        fnt_in(&d, &a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let r = run(&kiosk);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let first = side_files(&d.join("k.gltf"));
    assert!(first.iter().any(|f| f.ends_with(".bin")) && first.iter().any(|f| f.ends_with(".png")), "{first:?}");
    // Replaced by another model: the new side files are there, the old ones are gone.
    let r = run(&shadirvan);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let second = side_files(&d.join("k.gltf"));
    let mut expected: Vec<String> = second.clone();
    expected.push("k.gltf".into());
    expected.sort();
    assert_eq!(names(&d), expected, "exactly the new model's files");
    // A failed final rename (the name is now a non-empty directory) leaves every file as it
    // was and adds none: the new side files are removed again.
    std::fs::create_dir(d.join("m.gltf")).unwrap();
    write(&d.join("m.gltf/keep"), "x");
    let before: Vec<(String, Vec<u8>)> = names(&d)
        .into_iter()
        .filter(|n| n != "m.gltf")
        .map(|n| (n.clone(), std::fs::read(d.join(&n)).unwrap()))
        .collect();
    let r = fnt_in(&d, &["build", &kiosk, "-o", "m.gltf", "--textures", "external", "--texture-size", "16"]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    let after: Vec<(String, Vec<u8>)> = names(&d)
        .into_iter()
        .filter(|n| n != "m.gltf")
        .map(|n| (n.clone(), std::fs::read(d.join(&n)).unwrap()))
        .collect();
    assert!(before == after, "files changed: {:?}", names(&d));
    std::fs::remove_dir_all(&d).unwrap();
}

/// The side files `main` (a `.glb` or `.gltf`) names by URI.
fn side_files_of(main: &Path) -> Vec<String> {
    let bytes = std::fs::read(main).unwrap();
    if !bytes.starts_with(b"glTF") {
        return side_files(main);
    }
    let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let v: serde_json::Value = serde_json::from_slice(&bytes[20..20 + len]).unwrap();
    v["images"].as_array().into_iter().flatten().filter_map(|i| i["uri"].as_str().map(String::from)).collect()
}

/// Runs the Khronos validator (tools/validate.mjs) on `files`, when it is installed.
fn khronos_clean(files: &[PathBuf]) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    if !root.join("tools/node_modules/gltf-validator").exists() {
        println!("note: Khronos validator not installed (run `npm ci --prefix tools`); skipped");
        return;
    }
    let out = Command::new("node").arg(root.join("tools/validate.mjs")).args(files).output().expect("node runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "the validator found errors or warnings:\n{stdout}");
    for line in stdout.lines().filter(|l| l.starts_with("  ")) {
        let words: Vec<&str> = line.split_whitespace().collect();
        // The validator does not know EXT_mesh_gpu_instancing: it says so, and lists the
        // instance accessors as unused.
        let instancing = match words.get(1..3) {
            Some(["UNSUPPORTED_EXTENSION", _]) => line.contains("'EXT_mesh_gpu_instancing'"),
            Some(["UNUSED_OBJECT", pointer]) => pointer.starts_with("/accessors/"),
            _ => false,
        };
        let code = words.get(1).copied().unwrap_or("");
        assert!(code == "URI_GLB" || instancing, "unexpected validator remark: {line}");
    }
}

#[test]
fn a_glb_and_a_gltf_of_one_stem_keep_their_own_side_files() {
    let d = temp("samestem");
    let kiosk = crate_path("examples/kiosk.fnt");
    let build = |out: &str, size: &str| {
        let r = fnt_in(&d, &["build", &kiosk, "-o", out, "--textures", "external", "--texture-size", size]);
        assert_eq!(r.code, 0, "{}", r.stderr);
    };
    // The same model twice, so the PNGs have the same content: once they had the same names.
    build("k.glb", "16");
    build("k.gltf", "16");
    let glb_sides = side_files_of(&d.join("k.glb"));
    let gltf_sides = side_files_of(&d.join("k.gltf"));
    assert!(glb_sides.iter().any(|f| f.ends_with(".png")), "{glb_sides:?}");
    assert!(glb_sides.iter().all(|f| !gltf_sides.contains(f)), "shared side files: {glb_sides:?} {gltf_sides:?}");
    // Rebuilding one of them (other textures, so its old side files are removed) leaves the
    // other whole.
    build("k.gltf", "32");
    build("k.glb", "64");
    let mut expected: Vec<String> = side_files_of(&d.join("k.glb"));
    expected.extend(side_files_of(&d.join("k.gltf")));
    expected.extend(["k.glb".to_string(), "k.gltf".to_string()]);
    expected.sort();
    assert_eq!(names(&d), expected, "each model's files, nothing else");
    for main in ["k.glb", "k.gltf"] {
        for side in side_files_of(&d.join(main)) {
            assert!(d.join(&side).is_file(), "{main} names {side}, which is gone");
        }
        let r = fnt_in(&d, &["render", main, "-o", &format!("{main}.png"), "--size", "64x48", "--samples", "1"]);
        assert_eq!(r.code, 0, "{main}: {}", r.stderr);
        std::fs::remove_file(d.join(format!("{main}.png"))).unwrap();
    }
    khronos_clean(&[d.join("k.glb"), d.join("k.gltf")]);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn fnt_render_reads_a_model_through_the_same_read_root() {
    let d = temp("render-root");
    std::fs::create_dir_all(d.join("proj")).unwrap();
    std::fs::create_dir_all(d.join("shared")).unwrap();
    let kiosk = crate_path("examples/kiosk.fnt");
    let r = fnt_in(&d, &["build", &kiosk, "-o", "proj/k.gltf", "--texture-size", "16"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    // Move the buffer out of the model's folder and point the model at it.
    let bin = side_files(&d.join("proj/k.gltf")).into_iter().find(|f| f.ends_with(".bin")).unwrap();
    std::fs::rename(d.join("proj").join(&bin), d.join("shared").join(&bin)).unwrap();
    let json = std::fs::read_to_string(d.join("proj/k.gltf")).unwrap();
    std::fs::write(d.join("proj/k.gltf"), json.replace(&format!("\"{bin}\""), &format!("\"../shared/{bin}\"")))
        .unwrap();
    let render = |extra: &[&str]| {
        let mut args = vec!["render", "proj/k.gltf", "-o", "k.png", "--size", "64x48", "--samples", "1"];
        args.extend_from_slice(extra);
        fnt_in(&d, &args)
    };
    let r = render(&[]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("outside the folder fnt may read") && r.stderr.contains("--allow-read"), "{}", r.stderr);
    assert!(!d.join("k.png").exists());
    assert_eq!(render(&["--allow-read", "shared"]).code, 0);
    assert_eq!(render(&["--root", "."]).code, 0);
    let r = render(&["--root", ".", "--max-read-bytes", "1000"]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("larger than the read limit of 1000 bytes"), "{}", r.stderr);
    // The model itself must be inside the root, and a symlink is judged by its target.
    let r = render(&["--root", "shared"]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("outside the folder fnt may read"), "{}", r.stderr);
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(d.join("shared").join(&bin), d.join("proj/link.bin")).unwrap();
        let json = std::fs::read_to_string(d.join("proj/k.gltf")).unwrap();
        std::fs::write(d.join("proj/k.gltf"), json.replace(&format!("../shared/{bin}"), "link.bin")).unwrap();
        let r = render(&[]);
        assert_eq!(r.code, 1, "{}", r.stderr);
        assert!(r.stderr.contains("outside the folder fnt may read"), "{}", r.stderr);
        assert_eq!(render(&["--allow-read", "shared"]).code, 0);
    }
    // A FIFO as a buffer neither hangs nor is read.
    mkfifo(&d.join("proj/pipe.bin"));
    let json = std::fs::read_to_string(d.join("proj/k.gltf")).unwrap();
    std::fs::write(d.join("proj/k.gltf"), json.replace("link.bin", "pipe.bin")).unwrap();
    let r = render(&[]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("a FIFO, not a regular file"), "{}", r.stderr);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn leftover_temp_files_of_killed_builds_are_removed() {
    let d = temp("temps");
    // A process that has ended: its pid names the leftovers of a killed build.
    let mut child = Command::new("true").spawn().unwrap();
    let pid = child.id();
    child.wait().unwrap();
    // FNV-1a of the output's file name, as the exporter names its temporary files.
    let tag = fnv(b"k.glb");
    let stale = format!(".fnt-{tag}-{pid}-0.tmp");
    write(&d.join(&stale), "partial");
    let other = format!(".fnt-{}-{pid}-0.tmp", fnv(b"other.glb"));
    write(&d.join(&other), "another output's");
    let r = fnt_in(&d, &["build", &crate_path("examples/kiosk.fnt"), "-o", "k.glb"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(names(&d), [other, "k.glb".to_string()], "only this output's leftovers are removed");
    std::fs::remove_dir_all(&d).unwrap();
}

fn fnv(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

#[test]
fn output_names_are_checked_once_and_first() {
    let d = temp("outname");
    // Onto the input, or onto an import: refused, the rules survive.
    write(&d.join("src.glb"), RULES);
    write(&d.join("lib.fnt"), "const w = 1\n");
    write(&d.join("main.fnt"), "import \"lib.fnt\" as lib\n@StartRule\nA --> s(lib.w, 1, 1) i(\"box\") X\n");
    let r = fnt_in(&d, &["build", "src.glb", "-o", "src.glb"]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("fnt::output") && r.stderr.contains("overwrite"), "{}", r.stderr);
    assert_eq!(std::fs::read_to_string(d.join("src.glb")).unwrap(), RULES);
    // A bad extension fails before the file is even read (this input does not parse).
    write(&d.join("broken.fnt"), "A -> \n");
    let r = fnt_in(&d, &["build", "broken.fnt", "-o", "out.obj"]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("fnt::output") && !r.stderr.contains("fnt::parse"), "{}", r.stderr);
    let r = fnt_in(&d, &["build", "broken.fnt", "-o", "out.glb", "--texture-size", "100"]);
    assert!(r.stderr.contains("fnt::output") && r.stderr.contains("power of two"), "{}", r.stderr);
    // Upper-case extensions are the formats they name.
    let r = fnt_in(&d, &["build", "main.fnt", "-o", "K.GLB"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(&std::fs::read(d.join("K.GLB")).unwrap()[..4], b"glTF");
    // A legal 250-byte name works (the temporary name must fit too).
    let long = format!("{}.glb", "n".repeat(246));
    let r = fnt_in(&d, &["build", "main.fnt", "-o", &long]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(d.join(&long).is_file());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn the_model_does_not_depend_on_how_the_path_was_typed() {
    let d = temp("paths");
    let abs = crate_path("examples/kiosk.fnt");
    let a = d.join("abs.glb").to_string_lossy().into_owned();
    let b = d.join("rel.glb").to_string_lossy().into_owned();
    let c = d.join("dots.glb").to_string_lossy().into_owned();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    assert_eq!(fnt_in(root, &["build", &abs, "-o", &a]).code, 0);
    assert_eq!(fnt_in(root, &["build", "examples/kiosk.fnt", "-o", &b]).code, 0);
    assert_eq!(fnt_in(&root.join("rules"), &["build", "../examples/./kiosk.fnt", "-o", &c]).code, 0);
    let bytes = std::fs::read(&a).unwrap();
    assert!(bytes == std::fs::read(&b).unwrap() && bytes == std::fs::read(&c).unwrap(), "the three builds differ");
    let text = String::from_utf8_lossy(&bytes);
    assert!(text.contains("\"source\":\"kiosk.fnt:"), "extras.source is relative to the root");
    assert!(!text.contains(env!("CARGO_MANIFEST_DIR")), "the builder's folders leak into the model");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn test_runs_each_file_once_through_symlink_loops() {
    let d = temp("loops");
    std::fs::copy(crate_path("examples/kiosk.fnt"), d.join("kiosk.fnt")).unwrap();
    std::os::unix::fs::symlink(".", d.join("a")).unwrap();
    std::os::unix::fs::symlink(".", d.join("b")).unwrap();
    std::os::unix::fs::symlink("kiosk.fnt", d.join("again.fnt")).unwrap();
    let r = fnt_in(&d, &["test", "."]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    let alone = fnt_in(Path::new(env!("CARGO_MANIFEST_DIR")), &["test", "examples/kiosk.fnt"]);
    let count = |s: &str| s.lines().filter(|l| l.starts_with("test ")).count();
    assert!(count(&alone.stdout) > 0);
    assert_eq!(count(&r.stdout), count(&alone.stdout), "{}", r.stdout);
    std::fs::remove_dir_all(&d).unwrap();
}

/// The write end of a pipe whose read end is already closed.
fn closed_pipe() -> Stdio {
    use std::os::fd::{FromRawFd, OwnedFd};
    let mut fds = [0; 2];
    // SAFETY: `pipe` fills two new descriptors, which are owned here and nowhere else.
    assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0, "pipe()");
    let (read, write) = unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) };
    drop(read);
    Stdio::from(write)
}

/// Runs fnt with stdout and stderr going where the test says; returns the exit code and stderr.
fn run_with(args: &[&str], stdout: Stdio, stderr: Stdio, close_early: bool) -> (i32, String) {
    // The reader is gone before fnt writes (`fnt tree … | head -0`): a pipe whose read end
    // is closed before fnt starts, so no write can land in the pipe's buffer first (closing
    // it after the spawn raced with a fast child under load).
    let stdout = if close_early { closed_pipe() } else { stdout };
    let child = Command::new(env!("CARGO_BIN_EXE_fnt"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NO_COLOR", "1")
        .stdout(stdout)
        .stderr(stderr)
        .spawn()
        .unwrap();
    let out = child.wait_with_output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn closed_pipes_and_full_disks_end_quietly() {
    let full = || Stdio::from(std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap());
    let d = temp("full");
    let warned = d.join("warned.fnt");
    write(&warned, "@StartRule\nA --> s(1, 1, 1) i(\"box\") X\nUnused --> X\n");
    let warned = warned.to_string_lossy().into_owned();
    let commands: [&[&str]; 6] = [
        &["tree", "examples/city.fnt"],
        &["tree", "--json", "examples/kiosk.fnt"],
        &["params", "rules/shadirvan.fnt"],
        &["params", "--json", "rules/shadirvan.fnt"],
        &["check", "--format", "json", &warned],
        &["test", "examples/kiosk.fnt"],
    ];
    for args in commands {
        let (code, err) = run_with(args, Stdio::piped(), Stdio::piped(), true);
        assert_eq!(code, 1, "{args:?} on a closed pipe: {err}");
        assert!(!err.contains("panicked"), "{err}");
        let (code, err) = run_with(args, full(), Stdio::piped(), false);
        assert_eq!(code, 1, "{args:?} on a full disk: {err}");
        assert!(!err.contains("panicked") && err.contains("No space left"), "{err}");
    }
    let out = d.join("k.glb").to_string_lossy().into_owned();
    let (code, _) = run_with(&["build", "examples/kiosk.fnt", "-o", &out], Stdio::null(), full(), false);
    assert_eq!(code, 1, "build with stderr on a full disk");
    std::fs::remove_dir_all(&d).unwrap();
}
