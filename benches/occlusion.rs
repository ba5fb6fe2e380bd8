//! Occlusion queries at city scale: `examples/city.fnt` derived as it is and with
//! `touches()` asked on every one of its 26 880 window tiles (the Tile rule made
//! `case touches(): Hidden else: …`), in the same run, on one thread and on the pool.
//! The variant derives twice (the first pass finds the occluders) and asks 26 880
//! queries against the 1 260 closed masses, lots and roofs in the R-tree; the aim is
//! within 3× of the plain city.
//!
//!   cargo bench --bench occlusion

use std::path::Path;

/// The command line's allocator (src/main.rs), so the figures are the ones its users get.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    divan::main();
}

fn source(queries: bool) -> String {
    let city = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/city.fnt"))
        .expect("reads examples/city.fnt");
    if !queries {
        return city;
    }
    let tile = "Tile --> split(x)";
    assert!(city.contains(tile), "the city's Tile rule changed");
    city.replace(tile, "Tile --> case touches(): Hidden\n         else: split(x)")
}

fn derive_on(bencher: divan::Bencher, queries: bool, threads: usize) {
    let c = fnt::driver::compile_str("city.fnt", &source(queries), Path::new(env!("CARGO_MANIFEST_DIR")))
        .unwrap_or_else(|_| panic!("the city compiles"));
    let p = c.params(&Default::default()).ok().expect("params");
    let opts = fnt::eval::DeriveOptions { threads, ..Default::default() };
    let terminals = c.derive(&p, &opts).ok().expect("derives").tree.terminals().len();
    bencher.counter(divan::counter::ItemsCount::new(terminals)).bench(|| c.derive(&p, &opts).ok().expect("derives"));
}

/// The city as shipped, one thread.
#[divan::bench(sample_count = 10)]
fn city(bencher: divan::Bencher) {
    derive_on(bencher, false, 1);
}

/// `touches()` on every window tile, one thread.
#[divan::bench(sample_count = 10)]
fn city_touches(bencher: divan::Bencher) {
    derive_on(bencher, true, 1);
}

/// The city as shipped, the rayon pool.
#[divan::bench(sample_count = 10)]
fn city_parallel(bencher: divan::Bencher) {
    derive_on(bencher, false, 0);
}

/// `touches()` on every window tile, the rayon pool.
#[divan::bench(sample_count = 10)]
fn city_touches_parallel(bencher: divan::Bencher) {
    derive_on(bencher, true, 0);
}
