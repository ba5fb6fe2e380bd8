//! A şadırvan preset from source to `.glb` bytes in memory (load, check, compile, derive,
//! mesh, textures, export), as `fnt build` runs it:
//! - `cold`: no texture cache, every texture drawn and encoded;
//! - `warm_disk`: the textures read from a filled disk cache (what a second `fnt build`
//!   does); a new cache object per run, so nothing is kept in memory between runs;
//! - `warm_memory`: the textures kept in memory (what `fnt serve` does on a slider step);
//! - the same three at `detail = "high"`.
//!
//! Whole-process figures (start-up and the file write included) are in the README, taken
//! with `hyperfine -N 'fnt build rules/shadirvan.fnt --preset ayasofya -o a.glb'`.
//!
//!   cargo bench --bench preset

use fnt::export::{ExportOptions, TextureCache};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The command line's allocator (src/main.rs), so the figures are the ones its users get.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    divan::main();
}

const PRESET: &str = "ayasofya";

fn build(detail: Option<&str>, cache: Option<Arc<TextureCache>>) -> Vec<u8> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("rules/shadirvan.fnt");
    let c = fnt::driver::compile_file(&path).ok().expect("rules/shadirvan.fnt compiles");
    let mut ov = fnt::eval::Overrides { preset: Some(PRESET.into()), ..Default::default() };
    if let Some(d) = detail {
        ov.sets.push(("detail".into(), format!("\"{d}\"")));
    }
    let p = c.params(&ov).ok().expect("params");
    let d = c.derive(&p, &Default::default()).ok().expect("derives");
    let (scene, _) = fnt::mesher::mesh(&d.tree, &Default::default()).expect("meshes");
    fnt::export::to_glb_bytes(&scene, &ExportOptions::default().with_cache(cache)).expect("exports")
}

/// A disk cache filled by one build, in a folder of its own.
fn filled_dir(tag: &str, detail: Option<&str>) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fnt-bench-preset-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    build(detail, Some(Arc::new(TextureCache::on_disk(&dir))));
    dir
}

fn cold_on(bencher: divan::Bencher, detail: Option<&str>) {
    bencher.bench(|| build(detail, None));
}

fn warm_disk_on(bencher: divan::Bencher, detail: Option<&str>, tag: &str) {
    let dir = filled_dir(tag, detail);
    bencher.bench(|| build(detail, Some(Arc::new(TextureCache::on_disk(&dir)))));
    let _ = std::fs::remove_dir_all(&dir);
}

fn warm_memory_on(bencher: divan::Bencher, detail: Option<&str>) {
    let cache = Arc::new(TextureCache::in_memory(fnt::export::DEFAULT_MEMORY_BYTES));
    build(detail, Some(cache.clone()));
    bencher.bench(|| build(detail, Some(cache.clone())));
}

#[divan::bench(sample_count = 10)]
fn cold(bencher: divan::Bencher) {
    cold_on(bencher, None);
}

#[divan::bench(sample_count = 20)]
fn warm_disk(bencher: divan::Bencher) {
    warm_disk_on(bencher, None, "medium");
}

#[divan::bench(sample_count = 20)]
fn warm_memory(bencher: divan::Bencher) {
    warm_memory_on(bencher, None);
}

#[divan::bench(sample_count = 10)]
fn high_cold(bencher: divan::Bencher) {
    cold_on(bencher, Some("high"));
}

#[divan::bench(sample_count = 20)]
fn high_warm_disk(bencher: divan::Bencher) {
    warm_disk_on(bencher, Some("high"), "high");
}

#[divan::bench(sample_count = 20)]
fn high_warm_memory(bencher: divan::Bencher) {
    warm_memory_on(bencher, Some("high"));
}
