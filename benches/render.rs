//! The renderer's benchmark: a şadırvan preset at 1024×768 with shadows, ambient
//! occlusion and 4 samples a pixel, and the 420-house city at the same settings; and the
//! silhouettes a fit to a photograph draws by the thousand (`--mode mask` of the şadırvan at
//! 160×120, one sample a pixel and four, on the default threads: divan's items/s is masks a
//! second). The model is built and read once; only the rendering is timed.
//!
//!   cargo bench --bench render

use fnt::render::{Mode, Model, Options};
use std::path::Path;

/// The command line's allocator (src/main.rs), so the figures are the ones its users get.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    divan::main();
}

fn model(file: &str, preset: Option<&str>) -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
    let c = fnt::driver::compile_file(&path).unwrap_or_else(|_| panic!("{file} compiles"));
    let ov = fnt::eval::Overrides { preset: preset.map(str::to_string), ..Default::default() };
    let p = c.params(&ov).ok().expect("params");
    let d = c.derive(&p, &Default::default()).ok().expect("derives");
    let (scene, _) = fnt::mesher::mesh(&d.tree, &Default::default()).expect("meshes");
    let glb = fnt::export::to_glb_bytes(&scene, &Default::default()).expect("exports");
    fnt::render::gltf::from_bytes(&glb, None).expect("reads back")
}

fn opts() -> Options {
    Options { width: 1024, height: 768, samples: 4, ..Options::default() }
}

fn bench_model(bencher: divan::Bencher, m: &Model) {
    let o = opts();
    bencher
        .counter(divan::counter::ItemsCount::new(m.tris.len()))
        .bench(|| fnt::render::render(m, &o).expect("renders"));
}

/// The first preset of rules/shadirvan.fnt (the presets are renamed from time to time;
/// the first one is always there).
fn shadirvan() -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("rules/shadirvan.fnt");
    let c = fnt::driver::compile_file(&path).unwrap_or_else(|_| panic!("rules/shadirvan.fnt compiles"));
    let first = c.ruleset.presets.first().map(|p| p.name.clone());
    model("rules/shadirvan.fnt", first.as_deref())
}

#[divan::bench(sample_count = 10)]
fn shadirvan_1024x768_4spp(bencher: divan::Bencher) {
    bench_model(bencher, &shadirvan());
}

/// One silhouette of the şadırvan at 160×120 with `samples` samples a pixel, framed by
/// `--view 30,12`.
#[divan::bench(args = [1, 4], sample_count = 20, sample_size = 20)]
fn shadirvan_mask_160x120(bencher: divan::Bencher, samples: u32) {
    let m = shadirvan();
    let view = fnt::render::View::Angles(30.0, 12.0);
    let o = Options { width: 160, height: 120, samples, mode: Mode::Mask, view, ..Options::default() };
    bencher.counter(divan::counter::ItemsCount::new(1usize)).bench(|| fnt::render::layer(&m, &o).expect("renders"));
}

/// The same from a camera placed as a fit places it (`--eye`/`--target`: a person 14 m
/// away, looking at the middle of the fountain), which skips the framing.
#[divan::bench(args = [1, 4], sample_count = 20, sample_size = 20)]
fn shadirvan_mask_160x120_eye(bencher: divan::Bencher, samples: u32) {
    let m = shadirvan();
    let (lo, hi) = m.bounds().expect("triangles");
    let target = (lo + hi) * 0.5;
    let eye = glam::Vec3::new(target.x + 7.0, lo.y + 1.7, target.z + 12.1);
    let look = Some(fnt::render::Look { eye, target });
    let o = Options { width: 160, height: 120, samples, mode: Mode::Mask, look, fov: 50.0, ..Options::default() };
    bencher.counter(divan::counter::ItemsCount::new(1usize)).bench(|| fnt::render::layer(&m, &o).expect("renders"));
}
