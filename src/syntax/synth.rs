//! A generator of large valid programs, for the parse benchmark and the stress tests.

use std::fmt::Write;

/// A valid `.fnt` program of at least `bytes` bytes: attrs, functions and many rules with
/// splits, repeats, cases, stochastic choices, pushes and arithmetic. Deterministic.
#[doc(hidden)]
pub fn synthetic_source(bytes: usize) -> String {
    let mut s = String::with_capacity(bytes + 4096);
    s.push_str("# generated\nimport \"lib/arches.fnt\" as arches\n\n");
    s.push_str("@Range(3.0, 20.0) @Description(\"ground width, metres\")\nattr size = 9.0\n");
    s.push_str("@Enum(\"circle\", \"pyramid\")\nattr dome_shape = \"pyramid\"\nhalf(x) = x / 2\n\n");
    let mut i = 0u64;
    while s.len() < bytes {
        let n = i;
        let _ = writeln!(
            s,
            "Mass{n}(h, w) --> extrude(h * 1.5 + {}) comp(f) {{ top: Roof{n} | side: Facade{n}(w) | bottom: NIL }}",
            n % 7
        );
        let _ = writeln!(
            s,
            "Facade{n}(w) --> split(y) {{ 4.5: Ground{n} | {{ ~3.2: Floor{n}(index) }}* | 0.6: Cornice }}  # floors"
        );
        let _ = writeln!(
            s,
            "Floor{n}(k) --> split(x) {{ ~1: Wall | {{ 0.4: Column(scope.sy, 0.2) | ~2.5: Window{n}(k % 3) }}* | ~1: Wall }}"
        );
        let _ = writeln!(
            s,
            "Window{n}(k) --> case k == 0 && scope.sx > 2: [ t(0, 0, -0.2) s('1, '0.8, 0.1) arches.Pointed ] Glass\n    case k == 1: 30%: Glass  50%: Shutter  else: NIL\n    else: s('0.9, '0.9, '1) center(xz) i(\"box\") color(\"#d9cbb0\")"
        );
        let _ = writeln!(
            s,
            "Roof{n} --> case dome_shape == \"circle\": dome(size / 2, \"onion\") Lead else: roof_pyramid(max(20, min(45, half(size) * {}.5))) Lead\n",
            n % 9
        );
        i += 1;
    }
    s
}
