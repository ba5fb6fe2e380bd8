//! The city benchmark (`examples/city.fnt`, ~420 houses, ~150 000 terminal shapes):
//! derive only (one thread, and subtrees shared out over the rayon pool), mesh, and end
//! to end to .glb bytes; the same end to end for the 16× city (`blocks_x = 84`,
//! `blocks_z = 80`: 6 720 houses, 2.37 M terminals), with and without
//! `EXT_mesh_gpu_instancing`, on one thread and on two. The file size and node count of
//! each output are printed once before its runs; peak memory is measured on the command
//! line (`/usr/bin/time -v`, see the README).
//!
//!   cargo bench --bench city

use std::path::Path;

/// The command line's allocator (src/main.rs), so the figures are the ones its users get.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    divan::main();
}

fn compiled() -> fnt::driver::Compiled {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/city.fnt");
    fnt::driver::compile_file(&path).unwrap_or_else(|_| panic!("examples/city.fnt compiles"))
}

fn derive_on(bencher: divan::Bencher, threads: usize) {
    let c = compiled();
    let p = c.params(&Default::default()).ok().expect("params");
    let opts = fnt::eval::DeriveOptions { threads, ..Default::default() };
    let terminals = c.derive(&p, &opts).ok().expect("derives").tree.terminals().len();
    bencher.counter(divan::counter::ItemsCount::new(terminals)).bench(|| c.derive(&p, &opts).ok().expect("derives"));
}

/// One thread.
#[divan::bench(sample_count = 10)]
fn derive(bencher: divan::Bencher) {
    derive_on(bencher, 1);
}

/// Every thread of the rayon pool.
#[divan::bench(sample_count = 10)]
fn derive_parallel(bencher: divan::Bencher) {
    derive_on(bencher, 0);
}

#[divan::bench(sample_count = 10)]
fn derive_and_mesh(bencher: divan::Bencher) {
    let c = compiled();
    let p = c.params(&Default::default()).ok().expect("params");
    let opts = fnt::eval::DeriveOptions::default();
    bencher.bench(|| {
        let d = c.derive(&p, &opts).ok().expect("derives");
        fnt::mesher::mesh(&d.tree, &Default::default()).expect("meshes")
    });
}

#[divan::bench(sample_count = 10)]
fn end_to_end_glb(bencher: divan::Bencher) {
    let c = compiled();
    let p = c.params(&Default::default()).ok().expect("params");
    let opts = fnt::eval::DeriveOptions::default();
    let d = c.derive(&p, &opts).ok().expect("derives");
    let (_, stats) = fnt::mesher::mesh(&d.tree, &Default::default()).expect("meshes");
    let eopts = fnt::export::ExportOptions::default();
    bencher.counter(divan::counter::ItemsCount::new(stats.triangles)).bench(|| {
        let d = c.derive(&p, &opts).ok().expect("derives");
        let (scene, _) = fnt::mesher::mesh(&d.tree, &Default::default()).expect("meshes");
        fnt::export::to_glb_bytes(&scene, &eopts).expect("exports")
    });
}

/// The city `scale` times over: a 21·√scale × 20·√scale grid of lots (16: 84 × 80).
fn city_overrides(scale: usize) -> fnt::eval::Overrides {
    let side = (scale as f64).sqrt().round() as usize;
    let sets = vec![("blocks_x".into(), (21 * side).to_string()), ("blocks_z".into(), (20 * side).to_string())];
    fnt::eval::Overrides { sets, ..Default::default() }
}

/// Derive (on `threads`), mesh and .glb bytes of the city `scale` times over.
fn city_glb(bencher: divan::Bencher, scale: usize, instancing: fnt::export::Instancing, threads: usize) {
    let c = compiled();
    let p = c.params(&city_overrides(scale)).ok().expect("params");
    let mut opts = fnt::eval::DeriveOptions { threads, ..Default::default() };
    opts.budget.max_shapes = 10_000_000;
    opts.budget.max_memory = 4 << 30;
    let mopts = fnt::mesher::MeshOptions { max_memory: 4 << 30, ..Default::default() };
    let eopts = fnt::export::ExportOptions::default().with_instancing(instancing);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a pool");
    let run = || {
        pool.install(|| {
            let d = c.derive(&p, &opts).ok().expect("derives");
            let (scene, _) = fnt::mesher::mesh(&d.tree, &mopts).expect("meshes");
            let glb = fnt::export::to_glb_bytes(&scene, &eopts).expect("exports");
            let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
            let json: serde_json::Value = serde_json::from_slice(&glb[20..20 + json_len]).expect("json");
            (glb.len(), json["nodes"].as_array().map_or(0, Vec::len))
        })
    };
    let (bytes, nodes) = run();
    eprintln!("city ×{scale}, {instancing:?}, {threads} thread(s): {bytes} bytes, {nodes} nodes");
    bencher.bench(|| {
        pool.install(|| {
            let d = c.derive(&p, &opts).ok().expect("derives");
            let (scene, _) = fnt::mesher::mesh(&d.tree, &mopts).expect("meshes");
            fnt::export::to_glb_bytes(&scene, &eopts).expect("exports").len()
        })
    });
}

/// The 1× city, one node per shape (the format before instancing), 1 and 2 threads.
#[divan::bench(sample_count = 10, args = [1, 2])]
fn city1_glb_never(bencher: divan::Bencher, threads: usize) {
    city_glb(bencher, 1, fnt::export::Instancing::Never, threads);
}

/// The 1× city instanced (the default), 1 and 2 threads.
#[divan::bench(sample_count = 10, args = [1, 2])]
fn city1_glb_auto(bencher: divan::Bencher, threads: usize) {
    city_glb(bencher, 1, fnt::export::Instancing::Auto, threads);
}

/// The 16× city, one node per shape, 1 and 2 threads.
#[divan::bench(sample_count = 3, args = [1, 2])]
fn city16_glb_never(bencher: divan::Bencher, threads: usize) {
    city_glb(bencher, 16, fnt::export::Instancing::Never, threads);
}

/// The 16× city instanced, 1 and 2 threads.
#[divan::bench(sample_count = 3, args = [1, 2])]
fn city16_glb_auto(bencher: divan::Bencher, threads: usize) {
    city_glb(bencher, 16, fnt::export::Instancing::Auto, threads);
}
