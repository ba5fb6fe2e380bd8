//! The city benchmark (`examples/city.fnt`, ~420 houses, ~150 000 terminal shapes):
//! derive only (one thread, and subtrees shared out over the rayon pool), mesh, and end
//! to end to .glb bytes.
//!
//!   cargo bench --bench city

use std::path::Path;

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
