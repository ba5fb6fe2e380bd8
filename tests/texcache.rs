//! The texture cache as a user meets it: `fnt build` with the cache in a folder of its own
//! (`FNT_CACHE_DIR`, so no test touches the real home), warm and cold, with `--no-cache`,
//! with damaged or hostile entries and with a folder that cannot be written. In every case
//! the `.glb` must be the same bytes as a build that draws every texture.

use fnt::export::{ExportOptions, TextureCache};
use fnt::scene::TextureKind;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fnt-texcache-it-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `fnt build rules/shadirvan.fnt --preset ayasofya` into `out`, with the cache in `cache`,
/// small textures (the cache does not care about the size) and `--timings` (which counts the
/// textures found and drawn); `threads` sets both the derive's and rayon's thread count.
fn build(cache: &Path, out: &Path, extra: &[&str], threads: usize) -> Output {
    let out = out.to_str().unwrap();
    let t = threads.to_string();
    let mut args = vec!["build", "rules/shadirvan.fnt", "--preset", "ayasofya", "--texture-size", "64", "--timings"];
    args.extend_from_slice(&["-o", out, "--threads", &t]);
    args.extend_from_slice(extra);
    let o = Command::new(env!("CARGO_BIN_EXE_fnt"))
        .args(&args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NO_COLOR", "1")
        .env("FNT_CACHE_DIR", cache)
        .env("RAYON_NUM_THREADS", &t)
        .output()
        .expect("runs fnt");
    assert!(o.status.success(), "fnt build failed: {}", String::from_utf8_lossy(&o.stderr));
    o
}

/// (from the cache, drawn), as `--timings` reports them.
fn counts(o: &Output) -> (usize, usize) {
    let err = String::from_utf8_lossy(&o.stderr);
    let line = err.lines().find(|l| l.starts_with("textures: ")).unwrap_or_else(|| panic!("no count in {err}"));
    let n: Vec<usize> = line.split(|c: char| !c.is_ascii_digit()).filter_map(|w| w.parse().ok()).collect();
    (n[0], n[1])
}

fn entries(cache: &Path) -> Vec<PathBuf> {
    let Ok(dir) = std::fs::read_dir(cache.join("textures")) else { return Vec::new() };
    let mut v: Vec<PathBuf> = dir.flatten().map(|e| e.path()).collect();
    v.sort();
    v
}

/// The model built with `--no-cache`: every texture drawn.
fn reference(name: &str) -> Vec<u8> {
    let d = temp(name);
    let out = d.join("ref.glb");
    build(&d.join("unused"), &out, &["--no-cache"], 2);
    std::fs::read(out).unwrap()
}

#[test]
fn a_warm_build_is_the_same_bytes_as_a_cold_one_for_any_thread_count() {
    let want = reference("warm-ref");
    let d = temp("warm");
    let cache = d.join("cache");
    let out = d.join("a.glb");
    let cold = build(&cache, &out, &[], 2);
    let (hits, drawn) = counts(&cold);
    assert_eq!(hits, 0);
    assert!(drawn > 0);
    assert_eq!(std::fs::read(&out).unwrap(), want, "cold build");
    assert_eq!(entries(&cache).len(), drawn, "one entry per texture drawn");
    for threads in [1, 2, 3] {
        let warm = build(&cache, &out, &[], threads);
        assert_eq!(counts(&warm), (drawn, 0), "every texture from the cache");
        assert_eq!(std::fs::read(&out).unwrap(), want, "warm build, {threads} threads");
    }
}

#[test]
fn no_cache_writes_nothing_to_the_cache_folder() {
    let d = temp("nocache");
    let cache = d.join("cache");
    let o = build(&cache, &d.join("a.glb"), &["--no-cache"], 2);
    assert!(!cache.exists(), "the cache folder was created");
    assert!(!String::from_utf8_lossy(&o.stderr).contains("textures: "), "no cache, no counts");
    // And it reads nothing from a filled one either: a garbage entry cannot matter.
    build(&cache, &d.join("b.glb"), &[], 2);
    for e in entries(&cache) {
        std::fs::write(e, b"garbage").unwrap();
    }
    let before: Vec<_> = entries(&cache).iter().map(|e| std::fs::read(e).unwrap()).collect();
    build(&cache, &d.join("c.glb"), &["--no-cache"], 2);
    let after: Vec<_> = entries(&cache).iter().map(|e| std::fs::read(e).unwrap()).collect();
    assert_eq!(before, after);
    assert_eq!(std::fs::read(d.join("a.glb")).unwrap(), std::fs::read(d.join("c.glb")).unwrap());
}

#[test]
fn an_unusable_cache_folder_still_builds_the_same_model() {
    let want = reference("unusable-ref");
    let d = temp("unusable");
    // A regular file where the folder should be: nothing can be created under it (even by
    // root, for whom permission bits would not stop a write).
    let file = d.join("file");
    std::fs::write(&file, b"not a folder").unwrap();
    for cache in [file.clone(), file.join("below")] {
        let out = d.join("a.glb");
        let o = build(&cache, &out, &[], 2);
        assert_eq!(counts(&o).0, 0);
        assert_eq!(std::fs::read(&out).unwrap(), want);
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"not a folder");
    // The entries' folder replaced by a symlink to another folder: not followed.
    let elsewhere = temp("unusable-elsewhere");
    let cache = d.join("linked");
    std::fs::create_dir_all(&cache).unwrap();
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(&elsewhere, cache.join("textures")).unwrap();
        let out = d.join("b.glb");
        build(&cache, &out, &[], 2);
        assert_eq!(std::fs::read(&out).unwrap(), want);
        assert_eq!(std::fs::read_dir(&elsewhere).unwrap().count(), 0, "wrote through the symlink");
    }
}

/// A way to spoil an entry, given its path and its good bytes.
type Damage = Box<dyn Fn(&Path, &[u8])>;

fn content_damages(other: Vec<u8>) -> Vec<(&'static str, Damage)> {
    vec![
        ("truncated", Box::new(|p, g| std::fs::write(p, &g[..g.len() / 2]).unwrap())),
        ("empty", Box::new(|p, _| std::fs::write(p, b"").unwrap())),
        (
            "one bit flipped in the PNG",
            Box::new(|p, g| {
                let mut b = g.to_vec();
                let i = b.len() - 40;
                b[i] ^= 1;
                std::fs::write(p, b).unwrap()
            }),
        ),
        (
            "a header claiming a huge PNG",
            Box::new(|p, g| {
                let mut b = g.to_vec();
                b[16..24].copy_from_slice(&u64::MAX.to_le_bytes());
                std::fs::write(p, b).unwrap()
            }),
        ),
        ("another entry's bytes", Box::new(move |p, _| std::fs::write(p, &other).unwrap())),
    ]
}

#[cfg(unix)]
fn file_damages(outside: PathBuf) -> Vec<(&'static str, Damage)> {
    use std::os::unix::fs::PermissionsExt;
    vec![
        (
            "a huge file",
            Box::new(|p, _| {
                let f = std::fs::File::create(p).unwrap();
                f.set_len(1 << 32).unwrap(); // sparse: no disk used
            }),
        ),
        (
            "a symlink to a valid copy outside the folder",
            Box::new(move |p, _| {
                std::fs::remove_file(p).unwrap();
                std::os::unix::fs::symlink(&outside, p).unwrap();
            }),
        ),
        (
            "a FIFO, which must not block the build",
            Box::new(|p, _| {
                std::fs::remove_file(p).unwrap();
                let c = std::ffi::CString::new(p.to_str().unwrap()).unwrap();
                // SAFETY: a valid NUL-terminated path.
                assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
            }),
        ),
        (
            "writable by others: anyone could have put it there",
            Box::new(|p, _| std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o666)).unwrap()),
        ),
    ]
}

#[test]
fn damaged_entries_are_ignored_and_repaired() {
    let want = reference("damaged-ref");
    let d = temp("damaged");
    let cache = d.join("cache");
    let out = d.join("a.glb");
    let (_, n) = counts(&build(&cache, &out, &[], 2));
    let names = entries(&cache);
    assert_eq!(names.len(), n);
    let good: Vec<Vec<u8>> = names.iter().map(|e| std::fs::read(e).unwrap()).collect();
    let outside = d.join("outside.fnttex");
    std::fs::write(&outside, &good[0]).unwrap();

    let mut rounds = vec![content_damages(good[1].clone())];
    #[cfg(unix)]
    rounds.push(file_damages(outside.clone()));
    for damages in rounds {
        assert!(damages.len() <= n, "the preset has {n} textures, too few to damage");
        for ((_, hurt), (path, g)) in damages.iter().zip(names.iter().zip(&good)) {
            hurt(path, g);
        }
        let o = build(&cache, &out, &[], 2);
        let what: Vec<&str> = damages.iter().map(|d| d.0).collect();
        assert_eq!(std::fs::read(&out).unwrap(), want, "the model built over damaged entries: {what:?}");
        assert_eq!(counts(&o), (n - damages.len(), damages.len()), "each damaged entry redrawn: {what:?}");
        // Repaired: the same names, the good bytes again, all used by the next build.
        assert_eq!(entries(&cache), names);
        for (p, g) in names.iter().zip(&good) {
            assert!(std::fs::symlink_metadata(p).unwrap().is_file(), "{} not replaced", p.display());
            assert!(&std::fs::read(p).unwrap() == g, "{} not repaired ({what:?})", p.display());
        }
        assert_eq!(counts(&build(&cache, &out, &[], 2)), (n, 0));
        assert_eq!(std::fs::read(&out).unwrap(), want);
    }
    assert_eq!(std::fs::read(&outside).unwrap(), good[0], "the file outside was left alone");
}

#[test]
fn the_library_cache_returns_exactly_what_the_texture_code_encodes() {
    let d = temp("lib");
    let disk = TextureCache::on_disk(&d);
    let both = TextureCache::on_disk(&d).with_memory(1 << 20);
    for kind in TextureKind::ALL {
        let want = fnt::geom::texture::encode_png(&fnt::geom::texture::base_color(kind, 2, 32));
        assert_eq!(&*disk.png(kind, 2, 32), &want[..], "{kind:?} drawn");
        assert_eq!(&*both.png(kind, 2, 32), &want[..], "{kind:?} from disk");
        assert_eq!(&*both.png(kind, 2, 32), &want[..], "{kind:?} from memory");
    }
    assert_eq!(disk.stats().drawn, 6);
    assert_eq!((both.stats().disk_hits, both.stats().memory_hits, both.stats().drawn), (6, 6, 0));
}

#[test]
fn glb_bytes_do_not_depend_on_the_cache() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("rules/shadirvan.fnt");
    let c = fnt::driver::compile_file(&path).ok().expect("compiles");
    let ov = fnt::eval::Overrides { preset: Some("merzifon".into()), ..Default::default() };
    let p = c.params(&ov).ok().expect("params");
    let d = c.derive(&p, &Default::default()).ok().expect("derives");
    let (scene, _) = fnt::mesher::mesh(&d.tree, &Default::default()).expect("meshes");
    let opts = ExportOptions::default().with_texture_size(64);
    let want = fnt::export::to_glb_bytes(&scene, &opts).expect("exports");
    let dir = temp("glb");
    let cache = Arc::new(TextureCache::on_disk(&dir).with_memory(1 << 20));
    for _ in 0..3 {
        let got = fnt::export::to_glb_bytes(&scene, &opts.clone().with_cache(Some(cache.clone()))).expect("exports");
        assert!(got == want);
    }
    let s = cache.stats();
    assert!(s.drawn > 0 && s.memory_hits == 2 * s.drawn, "{s:?}");
}
