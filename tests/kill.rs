//! kill -9 during builds: the file at the output path is always the old model or the new one,
//! a `.gltf` always finds its own side files, and the next build leaves no temporary file.
//!
//! `FNT_KILLS` sets the number of kills (default 12, split between `.glb` and `.gltf`); the
//! campaign of the issue is `FNT_KILLS=100 cargo test --release --test kill`.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn build(dir: &Path, input: &str, out: &str) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_fnt"))
        .args(["build", input, "-o", out, "--textures", "external", "--texture-size", "64"])
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

fn finish(dir: &Path, input: &str, out: &str) {
    assert!(build(dir, input, out).wait().unwrap().success(), "{input} → {out}");
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

/// The model at `main` with every side file it names (name → bytes), or a description of
/// what is wrong with it.
fn model(dir: &Path, main: &str) -> Result<Vec<(String, Vec<u8>)>, String> {
    let bytes = std::fs::read(dir.join(main)).map_err(|e| format!("{main}: {e}"))?;
    let json: &[u8] = if main.ends_with(".glb") {
        let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        &bytes[20..20 + len]
    } else {
        &bytes
    };
    let v: serde_json::Value = serde_json::from_slice(json).map_err(|e| format!("{main} is not a model: {e}"))?;
    let mut files = vec![(main.to_string(), bytes.clone())];
    for key in ["buffers", "images"] {
        for item in v[key].as_array().into_iter().flatten() {
            if let Some(uri) = item["uri"].as_str() {
                let side = std::fs::read(dir.join(uri)).map_err(|e| format!("{main} names {uri}: {e}"))?;
                files.push((uri.to_string(), side));
            }
        }
    }
    Ok(files)
}

fn crate_path(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel).to_string_lossy().into_owned()
}

#[test]
fn kill_9_never_leaves_a_broken_or_mismatched_model() {
    let kills: usize = std::env::var("FNT_KILLS").ok().and_then(|v| v.parse().ok()).unwrap_or(12);
    let dir: PathBuf = std::env::temp_dir().join(format!("fnt-kill-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (old, new) = (crate_path("examples/kiosk.fnt"), crate_path("examples/city.fnt"));
    // The two complete models each path may hold, and how long the new one takes.
    let mut reference = Vec::new();
    let mut took = Duration::ZERO;
    for main in ["g.glb", "t.gltf"] {
        finish(&dir, &old, main);
        let o = model(&dir, main).unwrap();
        let t0 = Instant::now();
        finish(&dir, &new, main);
        took = took.max(t0.elapsed());
        reference.push((main, o, model(&dir, main).unwrap()));
    }
    let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
    let (mut old_seen, mut new_seen) = (0, 0);
    for k in 0..kills {
        let (main, o, n) = &reference[k % 2];
        finish(&dir, &old, main); // the old model at the path
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        let delay = Duration::from_micros(seed % (took.as_micros() as u64 + 1));
        let mut child = build(&dir, &new, main);
        std::thread::sleep(delay);
        let _ = child.kill(); // SIGKILL
        child.wait().unwrap();
        let got = model(&dir, main).unwrap_or_else(|e| panic!("kill {k} after {delay:?}: {e}"));
        if got == *o {
            old_seen += 1;
        } else if got == *n {
            new_seen += 1;
        } else {
            panic!("kill {k} after {delay:?}: {main} is neither the old nor the new model");
        }
    }
    // The next complete build removes what the killed ones left.
    for (main, _, n) in &reference {
        finish(&dir, &new, main);
        assert_eq!(model(&dir, main).unwrap(), *n);
    }
    let left: Vec<String> = names(&dir).into_iter().filter(|n| n.ends_with(".tmp")).collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
    let mut expected: Vec<String> = reference.iter().flat_map(|(_, _, n)| n.iter().map(|(f, _)| f.clone())).collect();
    expected.sort();
    expected.dedup();
    assert_eq!(names(&dir), expected, "only the new models' files remain");
    eprintln!("{kills} kills: {old_seen} left the old model, {new_seen} the new one");
    std::fs::remove_dir_all(&dir).unwrap();
}
