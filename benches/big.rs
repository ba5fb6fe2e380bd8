//! A 10 MB generated rule file built end to end: load and check, compile, derive, mesh and
//! the `.glb` bytes, so the cost of a large file is measured through every stage, not only
//! the parser (issue 15: time proportional to the file).
//!
//!   cargo bench --bench big
//!
//! The file (10.6 MB) is a city of 36 792 houses, each with rules of its own (`House{n}`,
//! `Roof{n}`, `Facade{n}`, split into storeys), reached through a binary tree of `T{n}` split
//! rules, so every one of its 147 000 rules is used.

use divan::counter::BytesCount;
use divan::Bencher;
use std::fmt::Write;
use std::path::Path;

/// The command line's allocator (src/main.rs), so the figures are the ones its users get.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    divan::main();
}

/// About this many bytes of rules.
const SIZE: usize = 10 << 20;

/// A rule file of about `bytes` bytes where every rule is used: `T0` splits the ground into
/// halves (alternating x and z) down to the houses.
fn city_source(bytes: usize) -> String {
    // Bytes per house (its three rules and its share of the tree), to size the tree.
    const PER_HOUSE: usize = 285;
    let houses = (bytes / PER_HOUSE).max(1);
    let side = (houses as f64).sqrt() * 12.0;
    let mut s = String::with_capacity(bytes + 4096);
    let _ = writeln!(
        s,
        "# generated: {houses} houses\nattr storey = 3.2\n\n@StartRule\nCity --> rect({side:.0}, {side:.0}) T0\n"
    );
    // A heap-numbered binary tree: node n has children 2n+1 and 2n+2; the last `houses`
    // nodes are houses.
    let internal = houses - 1;
    for n in 0..internal {
        let axis = if depth(n) % 2 == 0 { "x" } else { "z" };
        let child = |c: usize| if c < internal { format!("T{c}") } else { format!("House{}", c - internal) };
        let _ = writeln!(s, "T{n} --> split({axis}) {{ ~1: {} | ~1: {} }}", child(2 * n + 1), child(2 * n + 2));
    }
    for h in 0..houses {
        let floors = 1 + h % 4;
        let _ = writeln!(
            s,
            "House{h} --> s('0.8, '1, '0.8) center(xz) extrude(storey * {floors}) comp(f) {{ top: Roof{h} | side: Facade{h} | bottom: NIL }}"
        );
        let _ = writeln!(s, "Facade{h} --> split(y) {{ {{ ~storey: Floor }}* }} color(\"#d9cbb0\")");
        let _ = writeln!(s, "Roof{h} --> roof_pyramid({}) material(\"lead\")", 20 + (h % 5) * 5);
    }
    s
}

fn depth(n: usize) -> u32 {
    (n + 1).ilog2()
}

fn base_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Load, check and compile.
#[divan::bench(sample_count = 3, sample_size = 1)]
fn check(bencher: Bencher) {
    let text = city_source(SIZE);
    bencher
        .counter(BytesCount::new(text.len()))
        .bench(|| fnt::driver::compile_str("big.fnt", divan::black_box(&text), base_dir()).ok().expect("compiles"));
}

/// Check, derive, mesh and `.glb` bytes (default options and textures).
#[divan::bench(sample_count = 3, sample_size = 1)]
fn end_to_end_glb(bencher: Bencher) {
    let text = city_source(SIZE);
    bencher.counter(BytesCount::new(text.len())).bench(|| {
        let c = fnt::driver::compile_str("big.fnt", divan::black_box(&text), base_dir()).ok().expect("compiles");
        let p = c.params(&Default::default()).ok().expect("params");
        let d = c.derive(&p, &Default::default()).ok().expect("derives");
        let (scene, _) = fnt::mesher::mesh(&d.tree, &Default::default()).expect("meshes");
        fnt::export::to_glb_bytes(&scene, &fnt::export::ExportOptions::default()).expect("exports")
    });
}
