//! The whole pipeline (check → derive → mesh → glTF) never panics on mutated rule
//! files: numbers replaced by zero, negatives, huge and tiny values, tokens dropped.
//! Each input must end in a model or in diagnostics.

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
