//! Parse throughput: `cargo bench --bench parse`. Reports bytes per second of `.fnt` text
//! turned into an AST (pre-scan, pest and lowering), of parse and check together, and of
//! printing it back.

use divan::counter::BytesCount;
use divan::Bencher;
use fnt::syntax;

/// The command line's allocator (src/main.rs), so the figures are the ones its users get.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    divan::main();
}

/// A generated rule file of about this many bytes (rules with splits, repeats, cases,
/// choices and arithmetic).
const SIZES: &[usize] = &[64 << 10, 8 << 20];

#[divan::bench(args = SIZES, sample_count = 10)]
fn parse(bencher: Bencher, size: usize) {
    let text = syntax::synthetic_source(size);
    bencher
        .counter(BytesCount::new(text.len()))
        .bench(|| syntax::parse(0, divan::black_box(&text)).expect("the generated file parses"));
}

#[divan::bench(args = SIZES, sample_count = 10)]
fn print(bencher: Bencher, size: usize) {
    let text = syntax::synthetic_source(size);
    let module = syntax::parse(0, &text).expect("the generated file parses");
    bencher.counter(BytesCount::new(text.len())).bench(|| syntax::print(divan::black_box(&module)));
}

/// Parse and check together, as `fnt check` runs them.
#[divan::bench(args = SIZES, sample_count = 10)]
fn parse_and_check(bencher: Bencher, size: usize) {
    let text = syntax::synthetic_source(size);
    // The generated file imports `lib/arches.fnt`, which the check snippets provide.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snippets/check");
    bencher.counter(BytesCount::new(text.len())).bench(|| {
        let (program, diags) = syntax::load_str("bench.fnt", divan::black_box(&text), &dir);
        assert!(!diags.iter().any(|d| d.is_error()), "{:?}", diags.first().map(|d| &d.message));
        fnt::check::check(&program)
    });
}
