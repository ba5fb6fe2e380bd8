//! The whole pipeline (check → derive → mesh → glTF) never panics on mutated rule
//! files (numbers replaced by zero, negatives, huge and tiny values, tokens dropped), and
//! neither the asset loader behind `i("…")` nor `fnt render`'s reader panics, hangs or
//! runs out of memory on hostile `.glb`/`.gltf`/`.obj` assets (truncated, flipped bytes,
//! huge counts, strides and offsets, bad URIs, deep JSON). Each input must end in a model
//! or in diagnostics.
//!
//! The assets start from the seed corpus in `tests/fuzz/corpus/` (every reproducer of a bug
//! found is added there). `cargo test` runs a short pass; the campaign of issue 15 is
//!
//! ```text
//! FNT_FUZZ_EXECS=1000000 nice -n 19 cargo test --release --test integration pipeline_fuzz:: -- --ignored --nocapture
//! ```
//!
//! under a 4 GiB address-space cap, with a watchdog that aborts on an input that takes more
//! than 30 s (the input is then in `target/fuzz-work/root/`). `FNT_FUZZ_SEED` picks
//! another random sequence.

use fnt::eval::{Budget, DeriveOptions};
use std::path::{Path, PathBuf};

fn sources() -> Vec<(PathBuf, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = Vec::new();
    for dir in ["rules", "examples", "tests/snippets/eval"] {
        for e in std::fs::read_dir(root.join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "fnt") {
                let text = std::fs::read_to_string(&p).unwrap();
                out.push((p, text));
            }
        }
    }
    out.sort();
    out
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

const NUMBERS: &[&str] = &["0", "-1", "1e9", "0.0001", "3", "1e-30", "99999", "-0.5", "360", "1e300"];

fn mutate(text: &str, rng: &mut Rng) -> String {
    let mut out = String::with_capacity(text.len());
    let bytes = text.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        if c.is_ascii_digit() && (i == 0 || !bytes[i - 1].is_ascii_alphanumeric() && bytes[i - 1] != b'_') {
            let mut j = i;
            while j < bytes.len() && (bytes[j].is_ascii_digit() || bytes[j] == b'.') {
                j += 1;
            }
            if rng.next() % 6 == 0 {
                out.push_str(NUMBERS[(rng.next() % NUMBERS.len() as u64) as usize]);
            } else {
                out.push_str(&text[i..j]);
            }
            i = j;
            continue;
        }
        if c == b' ' && rng.next() % 97 == 0 {
            // drop the next word
            let mut j = i + 1;
            while j < bytes.len() && bytes[j].is_ascii_alphanumeric() {
                j += 1;
            }
            i = j;
            continue;
        }
        let ch = text[i..].chars().next().unwrap();
        out.push(ch);
        i += ch.len_utf8();
    }
    out
}

#[test]
fn mutated_rule_files_never_panic() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let sources = sources();
    let mut built = 0;
    let rounds = if cfg!(debug_assertions) { 4 } else { 40 };
    for round in 0..rounds {
        for (path, text) in &sources {
            let m = if round == 0 { text.clone() } else { mutate(text, &mut rng) };
            let base = path.parent().unwrap();
            let Ok(c) = fnt::driver::compile_str("<fuzz>", &m, base) else { continue };
            let Ok(p) = c.params(&Default::default()) else { continue };
            let opts = DeriveOptions {
                budget: Budget { max_depth: 64, max_shapes: 50_000, ..Budget::default() },
                ..Default::default()
            };
            let Ok(d) = c.derive(&p, &opts) else { continue };
            let mopts = fnt::mesher::MeshOptions { max_vertices: 2_000_000, ..Default::default() };
            let Ok((scene, _)) = fnt::mesher::mesh(&d.tree, &mopts) else { continue };
            let eopts = fnt::export::ExportOptions::default().with_textures(fnt::export::TextureMode::None);
            if fnt::export::to_glb_bytes(&scene, &eopts).is_ok() {
                built += 1;
            }
        }
    }
    assert!(built > sources.len(), "most unmutated and many mutated inputs should build ({built})");
}

/// Seeds: every `.glb`, `.gltf` and `.obj` of the corpus, with the files they refer to.
fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz/corpus")
}

fn seeds() -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(corpus_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "glb" || x == "gltf" || x == "obj"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    out.sort();
    out
}

/// Numbers that break layouts: zero, negatives, the edges of u16/u32/u64 and f32, odd sizes.
const HOSTILE_NUMBERS: &[&str] = &[
    "0",
    "-1",
    "1",
    "2",
    "3",
    "4",
    "5",
    "7",
    "252",
    "255",
    "256",
    "65535",
    "65536",
    "2147483647",
    "4294967295",
    "4294967296",
    "9007199254740993",
    "18446744073709551612",
    "18446744073709551615",
    "1e308",
    "-1e308",
    "1e39",
    "0.5",
    "1e-45",
    "5120",
    "5121",
    "5122",
    "5123",
    "5125",
    "5126",
    "34962",
    "34963",
];

/// URIs a hostile asset may name: outside the root, devices, a FIFO, a folder, schemes, bad
/// escapes and bad `data:` URIs.
const HOSTILE_URIS: &[&str] = &[
    "tri.bin",
    "tex.png",
    "../secret.bin",
    "%2e%2e/secret.bin",
    "%2E%2E%2Fsecret.bin",
    "sub/../../secret.bin",
    "/etc/passwd",
    "/dev/zero",
    "/dev/urandom",
    "/dev/stdin",
    "fifo.bin",
    "dir.bin",
    "link.bin",
    "missing.bin",
    "http://example.com/x.bin",
    "file:///etc/passwd",
    "C:/x.bin",
    "a\\b.bin",
    "",
    "%zz",
    "tri.bin%00",
    "data:,",
    "data:application/octet-stream;base64,",
    "data:application/octet-stream;base64,!!!!",
    "data:application/octet-stream;base64,AAAA",
    "data:text/plain,abc",
    "tri.glb",
    "interleaved.gltf",
];

/// Fields inserted into a random JSON object.
const HOSTILE_FIELDS: &[&str] = &[
    "\"byteStride\":4",
    "\"byteStride\":1",
    "\"byteStride\":253",
    "\"byteStride\":0",
    "\"byteOffset\":4294967292",
    "\"byteOffset\":18446744073709551612",
    "\"count\":4294967295",
    "\"count\":0",
    "\"count\":1000000000",
    "\"byteLength\":1099511627776",
    "\"byteLength\":0",
    "\"children\":[0]",
    "\"children\":[1,1]",
    "\"children\":[99]",
    "\"mesh\":99",
    "\"mesh\":0",
    "\"material\":99",
    "\"indices\":0",
    "\"mode\":0",
    "\"mode\":5",
    "\"mode\":6",
    "\"mode\":99",
    "\"normalized\":true",
    "\"componentType\":5121",
    "\"componentType\":5125",
    "\"componentType\":1",
    "\"type\":\"MAT4\"",
    "\"type\":\"VEC4\"",
    "\"matrix\":[1e308,0,0,0,0,1e308,0,0,0,0,1e308,0,1e308,0,0,1]",
    "\"matrix\":[0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0]",
    "\"scale\":[0,0,0]",
    "\"rotation\":[0,0,0,0]",
    "\"translation\":[1e39,0,0]",
    "\"sparse\":{\"count\":1,\"indices\":{\"bufferView\":0,\"componentType\":5123},\"values\":{\"bufferView\":0}}",
    "\"extensionsRequired\":[\"KHR_draco_mesh_compression\"]",
    "\"bufferView\":99",
    "\"source\":99",
    "\"scene\":99",
    "\"uri\":\"/etc/passwd\"",
    "\"POSITION\":2",
    "\"TEXCOORD_0\":0",
    "\"COLOR_0\":0",
    "\"baseColorTexture\":{\"index\":9}",
    "\"images\":[{\"uri\":\"/dev/zero\"}]",
];

fn pick<'a, T>(rng: &mut Rng, items: &'a [T]) -> &'a T {
    &items[(rng.next() % items.len() as u64) as usize]
}

fn below(rng: &mut Rng, n: usize) -> usize {
    if n == 0 {
        0
    } else {
        (rng.next() % n as u64) as usize
    }
}

/// Byte-level damage anywhere in the file.
fn mutate_bytes(b: &mut Vec<u8>, rng: &mut Rng) {
    match rng.next() % 7 {
        0 => b.truncate(below(rng, b.len())),
        1 => {
            for _ in 0..1 + below(rng, 8) {
                let i = below(rng, b.len());
                if let Some(x) = b.get_mut(i) {
                    *x ^= 1 << (rng.next() % 8);
                }
            }
        }
        2 => {
            for _ in 0..1 + below(rng, 4) {
                let i = below(rng, b.len());
                if let Some(x) = b.get_mut(i) {
                    *x = *pick(rng, &[0u8, 0xff, 0x7f, 0x80, b'"', b'{', b'}', b'[', b',', b'-', b'9', b'%']);
                }
            }
        }
        3 => {
            let i = below(rng, b.len());
            let n = below(rng, (b.len() - i).min(64));
            b.drain(i..i + n);
        }
        4 => {
            let i = below(rng, b.len());
            let n = below(rng, (b.len() - i).min(64));
            let chunk = b[i..i + n].to_vec();
            let j = below(rng, b.len());
            b.splice(j..j, chunk);
        }
        5 => {
            // A little-endian u32 somewhere: a length, count or offset of a binary header.
            let i = below(rng, b.len().saturating_sub(4)) & !3;
            if i + 4 <= b.len() {
                let v = *pick(rng, &[0u32, 1, 3, 0xffff_ffff, 0x7fff_ffff, 0x8000_0000, 12, 20, b.len() as u32 * 2]);
                b[i..i + 4].copy_from_slice(&v.to_le_bytes());
            }
        }
        _ => {
            let i = below(rng, b.len());
            let extra: Vec<u8> = (0..1 + below(rng, 16)).map(|_| rng.next() as u8).collect();
            b.splice(i..i, extra);
        }
    }
}

/// Places in JSON text where a number starts.
fn number_spans(t: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < t.len() {
        let starts = (t[i].is_ascii_digit() || t[i] == b'-') && i > 0 && b":[,".contains(&t[i - 1]);
        if starts {
            let mut j = i + 1;
            while j < t.len() && (t[j].is_ascii_digit() || b".eE+-".contains(&t[j])) {
                j += 1;
            }
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// Damage that keeps the JSON parseable more often: a number, a URI or a field replaced, an
/// object spliced in, a value buried deep in arrays.
fn mutate_json(t: &mut Vec<u8>, rng: &mut Rng, seeds: &[(String, Vec<u8>)]) {
    match rng.next() % 6 {
        0 | 1 => {
            let spans = number_spans(t);
            if !spans.is_empty() {
                let (i, j) = *pick(rng, &spans);
                t.splice(i..j, pick(rng, HOSTILE_NUMBERS).bytes());
            }
        }
        2 => {
            let uris: Vec<usize> =
                t.windows(7).enumerate().filter(|(_, w)| *w == b"\"uri\":\"").map(|(i, _)| i + 7).collect();
            if let Some(&start) = uris.get(below(rng, uris.len())) {
                let end = t[start..].iter().position(|&c| c == b'"').map_or(t.len(), |p| start + p);
                let uri = pick(rng, HOSTILE_URIS).replace('\\', "\\\\");
                t.splice(start..end, uri.bytes());
            }
        }
        3 => {
            let opens: Vec<usize> = t.iter().enumerate().filter(|&(_, &c)| c == b'{').map(|(i, _)| i + 1).collect();
            if let Some(&at) = opens.get(below(rng, opens.len())) {
                let field = format!("{},", pick(rng, HOSTILE_FIELDS));
                t.splice(at..at, field.bytes());
            }
        }
        4 => {
            // A value nested deeper than any parser should follow.
            let spans = number_spans(t);
            if !spans.is_empty() {
                let (i, j) = *pick(rng, &spans);
                let depth = *pick(rng, &[64usize, 200, 5000, 100_000]);
                let mut v = "[".repeat(depth);
                v.push_str(std::str::from_utf8(&t[i..j]).unwrap_or("0"));
                v.push_str(&"]".repeat(depth));
                t.splice(i..j, v.bytes());
            }
        }
        _ => {
            // An array of another seed's JSON spliced over one of ours.
            let (_, other) = pick(rng, seeds);
            let other = json_part(other).unwrap_or_default();
            let key = *pick(rng, &["\"accessors\":", "\"bufferViews\":", "\"nodes\":", "\"meshes\":", "\"buffers\":"]);
            let find = |hay: &[u8]| hay.windows(key.len()).position(|w| w == key.as_bytes()).map(|p| p + key.len());
            if let (Some(a), Some(b)) = (find(t), find(&other)) {
                let end = |hay: &[u8], from: usize| {
                    let mut depth = 0i32;
                    for (k, &c) in hay[from..].iter().enumerate() {
                        match c {
                            b'[' | b'{' => depth += 1,
                            b']' | b'}' => {
                                depth -= 1;
                                if depth == 0 {
                                    return from + k + 1;
                                }
                            }
                            _ => {}
                        }
                    }
                    hay.len()
                };
                let (ea, eb) = (end(t, a), end(&other, b));
                t.splice(a..ea, other[b..eb].iter().copied());
            }
        }
    }
}

/// The JSON of a `.glb` (its JSON chunk) or of a `.gltf`.
fn json_part(b: &[u8]) -> Option<Vec<u8>> {
    if b.len() >= 20 && &b[0..4] == b"glTF" {
        let len = u32::from_le_bytes(b[12..16].try_into().ok()?) as usize;
        return b.get(20..20 + len).map(<[u8]>::to_vec);
    }
    Some(b.to_vec())
}

/// A `.glb` with `json` in place of its JSON chunk, the headers made consistent again.
fn repack_glb(old: &[u8], mut json: Vec<u8>) -> Vec<u8> {
    let len = u32::from_le_bytes(old[12..16].try_into().unwrap()) as usize;
    let rest = old.get(20 + len..).unwrap_or_default();
    json.resize(json.len().next_multiple_of(4), b' ');
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((20 + json.len() + rest.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(rest);
    out
}

/// One hostile asset: a seed with one to four mutations stacked.
fn hostile_asset(seeds: &[(String, Vec<u8>)], rng: &mut Rng) -> (String, Vec<u8>) {
    let (name, bytes) = pick(rng, seeds).clone();
    let mut b = bytes;
    for _ in 0..1 + below(rng, 4) {
        let glb = b.len() >= 20 && &b[0..4] == b"glTF";
        if rng.next() % 3 == 0 || name.ends_with(".obj") {
            mutate_bytes(&mut b, rng);
        } else if glb {
            let mut json = json_part(&b).unwrap_or_default();
            mutate_json(&mut json, rng, seeds);
            b = repack_glb(&b, json);
        } else {
            mutate_json(&mut b, rng, seeds);
        }
    }
    // Sometimes under the other extension: `.glb` bytes named `.gltf` and the reverse.
    let ext = match (name.rsplit('.').next(), rng.next() % 8) {
        (Some("glb"), 0) => "gltf",
        (Some("gltf"), 0) => "glb",
        (Some(e), _) => e,
        (None, _) => "glb",
    };
    (ext.to_string(), b)
}

/// The folder the fuzzed assets are written to: `root/` is the read root, with the files a
/// URI may name (some regular, a FIFO, a folder, a symlink leaving the root) and a secret
/// beside it, outside.
fn work_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("target").join(name);
    let _ = std::fs::remove_dir_all(&d);
    let root = d.join("root");
    std::fs::create_dir_all(root.join("dir.bin")).unwrap();
    std::fs::create_dir_all(root.join("sub")).unwrap();
    std::fs::write(d.join("secret.bin"), [0x5a; 256]).unwrap();
    for f in ["tri.bin", "tex.png", "tri.glb", "interleaved.gltf"] {
        std::fs::copy(corpus_dir().join(f), root.join(f)).unwrap();
    }
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(d.join("secret.bin"), root.join("link.bin")).unwrap();
        let ok = std::process::Command::new("mkfifo").arg(root.join("fifo.bin")).status().unwrap().success();
        assert!(ok, "mkfifo");
    }
    d
}

/// Runs one asset through `i("…")` (the whole pipeline) and through `fnt render`'s reader.
struct AssetTarget {
    root: PathBuf,
    /// The compiled `i("asset.EXT")` rule file per extension.
    rules: Vec<(String, fnt::driver::Compiled)>,
    read: fnt::fs::ReadOptions,
}

impl AssetTarget {
    fn new(dir: &Path) -> AssetTarget {
        let root = dir.join("root");
        let rules = ["glb", "gltf", "obj"]
            .iter()
            .map(|ext| {
                let text = format!("@StartRule\nA --> s(2, 1, 1) i(\"asset.{ext}\") X\n");
                let c = fnt::driver::compile_str("<fuzz>", &text, &root).unwrap_or_else(|_| panic!("host rule"));
                (ext.to_string(), c)
            })
            .collect();
        let read = fnt::fs::ReadOptions { root: Some(root.clone()), max_bytes: 1 << 20, ..Default::default() };
        AssetTarget { root, rules, read }
    }

    /// Whether the asset made a model through each path (for the statistics).
    fn run(&self, ext: &str, bytes: &[u8]) -> (bool, bool) {
        let path = self.root.join(format!("asset.{ext}"));
        std::fs::write(&path, bytes).unwrap();
        let Some((_, c)) = self.rules.iter().find(|(e, _)| e == ext) else {
            // Not an asset fnt reads: a rule naming it is refused by the checker.
            let text = format!("@StartRule\nA --> i(\"asset.{ext}\") X\n");
            assert!(fnt::driver::compile_str("<fuzz>", &text, &self.root).is_err(), "`i(\"asset.{ext}\")` is refused");
            return (false, false);
        };
        let built = (|| {
            let p = c.params(&Default::default()).ok()?;
            let opts = DeriveOptions { threads: 1, ..Default::default() };
            let d = c.derive(&p, &opts).ok()?;
            let (scene, _) = fnt::mesher::mesh(&d.tree, &fnt::mesher::MeshOptions::default()).ok()?;
            let eopts = fnt::export::ExportOptions::default().with_textures(fnt::export::TextureMode::None);
            fnt::export::to_glb_bytes(&scene, &eopts).ok()
        })()
        .is_some();
        let rendered = fnt::render::gltf::read_file_with(&path, &self.read).is_ok();
        (built, rendered)
    }
}

/// Where a panicking input is kept.
fn keep_crash(ext: &str, bytes: &[u8], n: usize) -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fuzz-crashes");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("crash-{n}.{ext}"));
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Runs the corpus, then `execs` hostile assets; returns (executions, built, rendered) and
/// panics with the kept inputs if any execution panicked.
fn asset_campaign(work: &str, execs: usize, seed: u64, watchdog: bool) -> (usize, usize, usize) {
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::Arc;
    let seeds = seeds();
    let dir = work_dir(work);
    let target = AssetTarget::new(&dir);
    // Seconds since the start at which the current execution began (0: none running).
    let started = Arc::new(AtomicU64::new(0));
    let t0 = std::time::Instant::now();
    if watchdog {
        let started = started.clone();
        let work = work.to_string();
        std::thread::spawn(move || loop {
            std::thread::sleep(std::time::Duration::from_secs(1));
            let s = started.load(Ordering::Relaxed);
            if s > 0 && t0.elapsed().as_secs().saturating_sub(s) > 30 {
                eprintln!("an input ran for more than 30 s (a hang); it is in target/{work}/root/");
                std::process::abort();
            }
        });
    }
    let mut rng = Rng(seed | 1);
    let (mut built, mut rendered, mut crashes) = (0, 0, Vec::new());
    let inputs = seeds.iter().map(|(n, b)| (n.rsplit('.').next().unwrap_or("glb").to_string(), b.clone()));
    let mut total = 0;
    let run_one = |ext: &str, bytes: &[u8]| {
        started.store(t0.elapsed().as_secs().max(1), Ordering::Relaxed);
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| target.run(ext, bytes)));
        started.store(0, Ordering::Relaxed);
        r.ok()
    };
    let mut count = |ext: &str, bytes: &[u8], total: usize| match run_one(ext, bytes) {
        Some((b, r)) => {
            built += b as usize;
            rendered += r as usize;
        }
        None => crashes.push(keep_crash(ext, bytes, total)),
    };
    for (ext, bytes) in inputs {
        count(&ext, &bytes, total);
        total += 1;
    }
    for _ in 0..execs {
        let (ext, bytes) = hostile_asset(&seeds, &mut rng);
        count(&ext, &bytes, total);
        total += 1;
        if watchdog && total % 10_000 == 0 {
            eprintln!("{total} executions in {:.0} s", t0.elapsed().as_secs_f64());
        }
    }
    assert!(crashes.is_empty(), "{} inputs panicked; kept as {crashes:?}", crashes.len());
    let _ = std::fs::remove_dir_all(&dir);
    (total, built, rendered)
}

#[test]
fn hostile_assets_never_panic() {
    let execs = if cfg!(debug_assertions) { 300 } else { 3000 };
    let (total, built, rendered) = asset_campaign("fuzz-work-short", execs, 0x5DEE_CE66_D1CE_4E5B, false);
    // The unmutated seeds build, and many mutants still make a model through each path.
    assert!(built > 10 && rendered > 10, "{total} executions: {built} built, {rendered} read by render");
}

/// The campaign of issue 15: `FNT_FUZZ_EXECS` hostile assets (default 1 000 000) under a
/// 4 GiB address-space cap.
#[test]
#[ignore]
fn hostile_asset_campaign() {
    let execs: usize = std::env::var("FNT_FUZZ_EXECS").ok().and_then(|v| v.parse().ok()).unwrap_or(1_000_000);
    let seed: u64 = std::env::var("FNT_FUZZ_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(0x0123_4567_89AB_CDEF);
    #[cfg(unix)]
    {
        let cap = libc::rlimit { rlim_cur: 4 << 30, rlim_max: 4 << 30 };
        // SAFETY: setrlimit only reads the struct passed.
        assert_eq!(unsafe { libc::setrlimit(libc::RLIMIT_AS, &cap) }, 0, "setrlimit");
    }
    let t0 = std::time::Instant::now();
    let (total, built, rendered) = asset_campaign("fuzz-work", execs, seed, true);
    eprintln!(
        "{total} executions in {:.0} s: 0 panics, 0 hangs, 0 out of memory; {built} built, {rendered} read by render",
        t0.elapsed().as_secs_f64()
    );
}
