//! kill -9 during builds: the file at the output path is always the old model or the new one,
//! a `.gltf` always finds its own side files, and the next build leaves no temporary file.
//!
//! `FNT_KILLS` sets the number of kills (default 12, split between `.glb` and `.gltf`); the
//! campaign of the issue is `FNT_KILLS=100 cargo test --release --test integration kill::` (progress and
//! where the kills landed go to stderr; `-- --nocapture` shows them).
//!
//! Each kill replaces kiosk with city (22 MB as a `.glb`, about a second). Three kills in
//! four land inside the write: the test watches for the build's first temporary file and
//! kills at a random point of the write as long as it took in a complete build; the fourth
//! lands anywhere from the start. The old model is put back by copying its files, not by
//! building it again, so a kill costs one build.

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

/// One xorshift64 step.
fn next(seed: &mut u64) -> u64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    *seed
}

/// Whether the build with process id `pid` has begun writing: a temporary file of its own
/// (`.fnt-<tag>-<pid>-<n>.tmp`; those of killed builds may still lie about) is in `dir`.
fn writing(dir: &Path, pid: u32) -> bool {
    let mark = format!("-{pid}-");
    std::fs::read_dir(dir).unwrap().any(|e| {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        name.ends_with(".tmp") && name.contains(&mark)
    })
}

/// Builds the new model to `main` and waits until it is done; returns how long the write
/// took (from its first temporary file to the end) and the whole build.
fn timed(dir: &Path, input: &str, main: &str) -> (Duration, Duration) {
    let t0 = Instant::now();
    let mut child = build(dir, input, main);
    let mut started = None;
    while child.try_wait().unwrap().is_none() {
        if started.is_none() && writing(dir, child.id()) {
            started = Some(Instant::now());
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    assert!(child.wait().unwrap().success(), "{input} → {main}");
    let end = Instant::now();
    (end - started.unwrap_or(end), end - t0)
}

fn put_back(dir: &Path, files: &[(String, Vec<u8>)]) {
    for (name, bytes) in files {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
}

#[test]
fn kill_9_never_leaves_a_broken_or_mismatched_model() {
    let kills: usize = std::env::var("FNT_KILLS").ok().and_then(|v| v.parse().ok()).unwrap_or(12);
    campaign("city", "examples/kiosk.fnt", "examples/city.fnt", kills);
}

/// The same with models whose side files are images of the user's own (a `.jpg` texture, an
/// asset's `.png`), copied beside a `.gltf` rather than drawn: the brick facade replaced by
/// the asset yard.
#[test]
fn kill_9_never_leaves_a_model_without_its_own_images() {
    let kills: usize = std::env::var("FNT_KILLS").ok().and_then(|v| v.parse().ok()).unwrap_or(12);
    let files = campaign("images", "examples/textured_facade.fnt", "examples/asset_yard.fnt", kills);
    assert!(
        files.iter().any(|f| f.starts_with("t.") && f.ends_with(".png")),
        "the yard's own image beside t.gltf: {files:?}"
    );
}

/// `kills` builds of `new` over `old`, each killed at a random moment (three in four inside
/// the write), at `g.glb` and `t.gltf` in turn; returns the files left in the end, those of
/// the new models.
fn campaign(tag: &str, old: &str, new: &str, kills: usize) -> Vec<String> {
    let dir: PathBuf = std::env::temp_dir().join(format!("fnt-kill-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (old, new) = (crate_path(old), crate_path(new));
    // The two complete models each path may hold, and how long the new one takes to build
    // and to write.
    let mut reference = Vec::new();
    for main in ["g.glb", "t.gltf"] {
        finish(&dir, &old, main);
        let o = model(&dir, main).unwrap();
        let (write, whole) = timed(&dir, &new, main);
        reference.push((main, o, model(&dir, main).unwrap(), write, whole));
    }
    let t0 = Instant::now();
    let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
    let (mut old_seen, mut new_seen) = (0, 0);
    // Where the kills landed: before the write, in each tenth of it, after it.
    let (mut before, mut tenths, mut after) = (0, [0usize; 10], 0);
    for k in 0..kills {
        let (main, o, n, write, whole) = &reference[k % 2];
        put_back(&dir, o); // the old model at the path
        let mut child = build(&dir, &new, main);
        let start = Instant::now();
        let in_write = next(&mut seed) % 4 != 0;
        let span = if in_write { *write } else { *whole };
        let delay = Duration::from_micros(next(&mut seed) % (span.as_micros() as u64 + 1));
        // Wait for the delay, from the start of the write or of the build, noting when the
        // write began.
        let mut began = None;
        let finished = loop {
            if child.try_wait().unwrap().is_some() {
                break true;
            }
            if began.is_none() && writing(&dir, child.id()) {
                began = Some(Instant::now());
            }
            match (in_write, began) {
                (true, Some(b)) if b.elapsed() >= delay => break false,
                (false, _) if start.elapsed() >= delay => break false,
                _ => std::thread::sleep(Duration::from_micros(100)),
            }
        };
        let killed = Instant::now();
        let _ = child.kill(); // SIGKILL
        child.wait().unwrap();
        match (finished, began) {
            (true, _) => after += 1,
            (false, None) => before += 1,
            (false, Some(b)) => match ((killed - b).as_secs_f64() / write.as_secs_f64().max(1e-6) * 10.0) as usize {
                i @ 0..=9 => tenths[i] += 1,
                _ => after += 1,
            },
        }
        let got = model(&dir, main).unwrap_or_else(|e| panic!("kill {k} after {delay:?}: {e}"));
        if got == *o {
            old_seen += 1;
        } else if got == *n {
            new_seen += 1;
        } else {
            panic!("kill {k} after {delay:?}: {main} is neither the old nor the new model");
        }
        if (k + 1) % 10 == 0 {
            eprintln!("kill: {} of {kills} in {:.0} s", k + 1, t0.elapsed().as_secs_f64());
        }
    }
    // The next complete build removes what the killed ones left.
    for (main, _, n, _, _) in &reference {
        finish(&dir, &new, main);
        assert_eq!(model(&dir, main).unwrap(), *n);
    }
    let left: Vec<String> = names(&dir).into_iter().filter(|n| n.ends_with(".tmp")).collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
    let mut expected: Vec<String> =
        reference.iter().flat_map(|(_, _, n, _, _)| n.iter().map(|(f, _)| f.clone())).collect();
    expected.sort();
    expected.dedup();
    assert_eq!(names(&dir), expected, "only the new models' files remain");
    let writes: Vec<String> = reference.iter().map(|r| format!("{} {:?} of {:?}", r.0, r.3, r.4)).collect();
    eprintln!(
        "{kills} kills in {:.0} s: {old_seen} left the old model, {new_seen} the new one; \
         {before} before the write, by tenth of the write {tenths:?}, {after} after it (writes: {})",
        t0.elapsed().as_secs_f64(),
        writes.join(", ")
    );
    std::fs::remove_dir_all(&dir).unwrap();
    expected
}
