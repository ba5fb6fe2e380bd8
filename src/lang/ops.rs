//! The one table of built-in operations and expression functions: each operation's
//! [`Op`], its names, arity, bare words, block, selectors, argument kinds and documented
//! form. The parser (which names are operations), the checker (every call's shape), the
//! compiler (lowering to [`Op`]) and the editor support all read it. Only the *shape* of a
//! call lives here; what an operation does belongs to the interpreter (`eval::ops`).

use std::collections::HashMap;
use std::sync::OnceLock;

/// A built-in operation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[allow(missing_docs)]
pub enum Op {
    Rect,
    Ngon,
    Polygon,
    Circle,
    Insert,
    Translate,
    Scale,
    Rotate,
    Center,
    Mirror,
    Extrude,
    Taper,
    RoofPyramid,
    RoofHip,
    RoofGable,
    RoofShed,
    Dome,
    Revolve,
    Arch,
    Split,
    Repeat,
    Radial,
    Comp,
    Offset,
    Subtract,
    Color,
    Material,
    Uv,
    UvProject,
    Texture,
    Roughness,
    Metallic,
    Emissive,
    Label,
    Print,
    Setback,
    InnerRect,
    Report,
}

impl Op {
    /// The operation written `name` (an alias such as `i` or `t` included).
    pub fn from_name(name: &str) -> Option<Op> {
        op(name).map(|s| s.op)
    }

    /// The operation's spec under its first name in [`OPS`].
    pub fn spec(self) -> &'static OpSig {
        static BY_OP: OnceLock<HashMap<Op, &'static OpSig>> = OnceLock::new();
        BY_OP.get_or_init(|| {
            let mut m = HashMap::new();
            for s in OPS {
                m.entry(s.op).or_insert(s);
            }
            m
        })[&self]
    }

    /// Allowed argument counts (min, max), a bare first word included; `usize::MAX` for
    /// no limit.
    pub fn arity(self) -> (usize, usize) {
        let s = self.spec();
        (s.min_args, s.max_args.unwrap_or(usize::MAX))
    }

    /// The bare words allowed as the first argument, if it takes one.
    pub fn words(self) -> Option<&'static [&'static str]> {
        self.spec().words
    }

    /// Whether a `{ … }` block follows.
    pub fn block(self) -> BlockUse {
        self.spec().block
    }

    /// True if block entries may be headed by a selector word (`top:`, `inside:`).
    pub fn has_selectors(self) -> bool {
        !self.spec().selectors.is_empty()
    }
}

/// Every operation name, aliases included, in the order of [`OPS`].
pub const OP_NAMES: [&str; OPS.len()] = names_of(OPS);

const fn names_of<const N: usize>(ops: &[OpSig]) -> [&'static str; N] {
    let mut out = [""; N];
    let mut i = 0;
    while i < N {
        out[i] = ops[i].name;
        i += 1;
    }
    out
}

/// True if `name`, called in a rule body, is an operation (and not a successor).
pub fn is_operation(name: &str) -> bool {
    op(name).is_some()
}

/// Whether an operation takes a `{ … }` block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlockUse {
    /// `split(x) { … }`: the block is the point of the operation.
    Required,
    /// `offset(d)` alone insets the shape; `offset(d) { inside: A | border: B }` names the parts.
    Optional,
    /// `extrude(h) { … }` is an error.
    Forbidden,
}

/// What one argument of an operation must be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arg {
    /// A number.
    Num,
    /// A string.
    Str,
    /// Anything (`print(x)`, `material`'s variant, `color`'s first argument).
    Any,
    /// A bare word from [`OpSig::words`] (`x` in `split(x)`); never evaluated.
    Word,
}

/// The signature of one built-in operation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OpSig {
    /// The operation.
    pub op: Op,
    /// The name as written.
    pub name: &'static str,
    /// Fewest arguments.
    pub min_args: usize,
    /// Most arguments; `None` for no limit. See [`OpSig::accepts`] for the counts in
    /// between that are still refused (`color` takes 1 or 3, `revolve` an even number).
    pub max_args: Option<usize>,
    /// Whether a `{ … }` block follows.
    pub block: BlockUse,
    /// The bare words allowed as the FIRST argument (`split`'s axes), if it takes one.
    pub words: Option<&'static [&'static str]>,
    /// What the words are, for messages: "an axis".
    pub word_noun: &'static str,
    /// Named selectors allowed before `:` in the block (`comp(f)`'s `top`, `offset`'s
    /// `inside`); empty for blocks of sizes. For `comp` this is the list for faces,
    /// see [`selectors_for`].
    pub selectors: &'static [&'static str],
    /// The argument types by position; the last one repeats for the remaining arguments.
    pub args: &'static [Arg],
    /// Allowed string values by argument position (`dome`'s profile, `arch`'s kind).
    pub choices: &'static [(usize, &'static [&'static str])],
    /// True if arguments may be relative to the scope (`'0.5`): only `t`, `translate`, `s`.
    pub relative: bool,
    /// The call as documented: "extrude(h)".
    pub summary: &'static str,
}

impl OpSig {
    /// True if the operation accepts `n` arguments. Besides `min_args..=max_args`:
    /// `color` takes a hex string or three numbers (not two), `revolve` takes (radius,
    /// height) pairs (an even count), `subtract`'s count depends on its kind (see
    /// `Cutter::numbers`; this only checks the range).
    pub fn accepts(&self, n: usize) -> bool {
        if n < self.min_args || self.max_args.is_some_and(|m| n > m) {
            return false;
        }
        match self.op {
            Op::Color | Op::Emissive => n != 2,
            Op::Revolve => n % 2 == 0,
            Op::UvProject => n != 4,
            _ => true,
        }
    }

    /// The expected type of argument `i`.
    pub fn arg(&self, i: usize) -> Arg {
        self.args.get(i).or(self.args.last()).copied().unwrap_or(Arg::Any)
    }

    /// The allowed string values of argument `i`, if restricted.
    pub fn choices(&self, i: usize) -> Option<&'static [&'static str]> {
        self.choices.iter().find(|(j, _)| *j == i).map(|(_, c)| *c)
    }
}

const AXES: &[&str] = &["x", "y", "z", "angle"];
const CENTER_AXES: &[&str] = &["x", "y", "z", "xy", "xz", "yz", "xyz"];
const UV_PLANES: &[&str] = &["xy", "xz", "yz"];
const COMP_KINDS: &[&str] = &["f", "e", "v"];
const FACE_SELECTORS: &[&str] = &["top", "bottom", "side", "front", "back", "left", "right", "all"];
const ALL_SELECTOR: &[&str] = &["all"];
const OFFSET_SELECTORS: &[&str] = &["inside", "border"];
const SETBACK_SELECTORS: &[&str] = &["front", "back", "left", "right", "side", "top", "bottom", "all", "remainder"];
/// The assets `i(…)` knows without a file.
pub const BUILTIN_ASSETS: &[&str] = &["box", "cylinder", "sphere"];
/// The fit words `i(path, …)` takes after the path (`geom::asset::FIT_WORDS`, which a
/// test keeps equal).
pub const FIT_WORDS: &[&str] = &["fit_scope", "keep_proportions", "keep_size", "y_up", "z_up"];

/// `dome`'s profiles.
pub const DOME_PROFILES: &[&str] = &["hemisphere", "pointed", "onion", "cone"];
/// `arch`'s kinds.
pub const ARCH_KINDS: &[&str] = &["round", "pointed", "ogee", "horseshoe"];
/// `material`'s names.
pub const MATERIALS: &[&str] = &["stone", "marble", "wood", "lead", "bronze", "copper"];
/// `subtract`'s shapes.
pub const SUBTRACT_KINDS: &[&str] = &["ngon", "circle", "rect"];

const NONE: &[(usize, &[&str])] = &[];

const fn sig(
    op: Op,
    name: &'static str,
    min: usize,
    max: Option<usize>,
    args: &'static [Arg],
    summary: &'static str,
) -> OpSig {
    OpSig {
        op,
        name,
        min_args: min,
        max_args: max,
        block: BlockUse::Forbidden,
        words: None,
        word_noun: "",
        selectors: &[],
        args,
        choices: NONE,
        relative: false,
        summary,
    }
}

const fn with_block(mut s: OpSig, block: BlockUse) -> OpSig {
    s.block = block;
    s
}

const fn with_words(mut s: OpSig, words: &'static [&'static str], noun: &'static str) -> OpSig {
    s.words = Some(words);
    s.word_noun = noun;
    s
}

const fn with_selectors(mut s: OpSig, selectors: &'static [&'static str]) -> OpSig {
    s.selectors = selectors;
    s
}

const fn with_choices(mut s: OpSig, choices: &'static [(usize, &'static [&'static str])]) -> OpSig {
    s.choices = choices;
    s
}

const fn relative(mut s: OpSig) -> OpSig {
    s.relative = true;
    s
}

use Arg::{Any, Num, Str, Word};

/// Every built-in operation, in the order of the language reference.
pub const OPS: &[OpSig] = &[
    // create
    sig(Op::Rect, "rect", 2, Some(2), &[Num], "rect(w, d)"),
    sig(Op::Ngon, "ngon", 2, Some(2), &[Num], "ngon(n, r)"),
    sig(Op::Polygon, "polygon", 6, None, &[Num], "polygon(x0, z0, x1, z1, x2, z2, …)"),
    sig(Op::Circle, "circle", 1, Some(2), &[Num], "circle(r [, segments])"),
    with_choices(
        sig(
            Op::Insert,
            "i",
            1,
            Some(3),
            &[Str],
            "i(\"box\" | \"cylinder\" | \"sphere\" | \"path/asset.glb\" [, fit] [, up])",
        ),
        &[(1, FIT_WORDS), (2, FIT_WORDS)],
    ),
    with_choices(
        sig(
            Op::Insert,
            "insert",
            1,
            Some(3),
            &[Str],
            "insert(\"box\" | \"cylinder\" | \"sphere\" | \"path/asset.glb\" [, fit] [, up])",
        ),
        &[(1, FIT_WORDS), (2, FIT_WORDS)],
    ),
    // transform
    relative(sig(Op::Translate, "t", 3, Some(3), &[Num], "t(x, y, z)")),
    relative(sig(Op::Translate, "translate", 3, Some(3), &[Num], "translate(x, y, z)")),
    relative(sig(Op::Scale, "s", 3, Some(3), &[Num], "s(x, y, z)")),
    sig(Op::Rotate, "r", 3, Some(3), &[Num], "r(x, y, z)"),
    sig(Op::Rotate, "rotate", 3, Some(3), &[Num], "rotate(x, y, z)"),
    with_words(
        sig(Op::Center, "center", 1, Some(1), &[Word], "center(x | y | z | xy | xz | yz | xyz)"),
        CENTER_AXES,
        "an axis",
    ),
    with_words(
        sig(Op::Mirror, "mirror", 1, Some(1), &[Word], "mirror(x | y | z | xy | xz | yz | xyz)"),
        CENTER_AXES,
        "an axis",
    ),
    // grow
    sig(Op::Extrude, "extrude", 1, Some(1), &[Num], "extrude(h)"),
    sig(Op::Taper, "taper", 2, Some(2), &[Num], "taper(h, top_scale)"),
    sig(Op::RoofPyramid, "roof_pyramid", 1, Some(1), &[Num], "roof_pyramid(angle)"),
    sig(Op::RoofHip, "roof_hip", 1, Some(2), &[Num], "roof_hip(angle [, overhang])"),
    sig(Op::RoofGable, "roof_gable", 1, Some(3), &[Num], "roof_gable(angle [, overhang_x, overhang_y])"),
    sig(Op::RoofShed, "roof_shed", 1, Some(2), &[Num], "roof_shed(angle [, edge_index])"),
    with_choices(sig(Op::Dome, "dome", 1, Some(2), &[Num, Str], "dome(h [, profile])"), &[(1, DOME_PROFILES)]),
    sig(Op::Revolve, "revolve", 4, None, &[Num], "revolve(r0, y0, r1, y1, …)"),
    with_choices(sig(Op::Arch, "arch", 2, Some(2), &[Str, Num], "arch(kind, rise)"), &[(0, ARCH_KINDS)]),
    // split
    with_block(
        with_words(sig(Op::Split, "split", 1, Some(1), &[Word], "split(x | y | z | angle) { … }"), AXES, "an axis"),
        BlockUse::Required,
    ),
    with_block(
        with_words(
            sig(Op::Repeat, "repeat", 2, Some(2), &[Word, Num], "repeat(x | y | z | angle, size) { … }"),
            AXES,
            "an axis",
        ),
        BlockUse::Required,
    ),
    with_block(sig(Op::Radial, "radial", 1, Some(2), &[Num], "radial(n [, start_deg]) { … }"), BlockUse::Required),
    // components and footprints
    with_block(
        with_selectors(
            with_words(
                sig(Op::Comp, "comp", 1, Some(1), &[Word], "comp(f | e | v) { … }"),
                COMP_KINDS,
                "a component kind",
            ),
            FACE_SELECTORS,
        ),
        BlockUse::Required,
    ),
    with_block(
        with_selectors(
            sig(Op::Offset, "offset", 1, Some(1), &[Num], "offset(d) { inside: … | border: … }"),
            OFFSET_SELECTORS,
        ),
        BlockUse::Optional,
    ),
    with_choices(
        sig(
            Op::Subtract,
            "subtract",
            2,
            Some(3),
            &[Str, Num],
            "subtract(\"ngon\", n, r) | subtract(\"circle\", r) | subtract(\"rect\", w, d)",
        ),
        &[(0, SUBTRACT_KINDS)],
    ),
    with_block(
        with_selectors(
            sig(Op::Setback, "setback", 1, Some(1), &[Num], "setback(d) { front: … | side: … | remainder: … }"),
            SETBACK_SELECTORS,
        ),
        BlockUse::Required,
    ),
    sig(Op::InnerRect, "inner_rect", 0, Some(0), &[Num], "inner_rect()"),
    // look
    sig(Op::Color, "color", 1, Some(3), &[Any, Num], "color(\"#rrggbb\") | color(r, g, b)"),
    with_choices(
        sig(Op::Material, "material", 1, Some(2), &[Str, Any], "material(name [, variant])"),
        &[(0, MATERIALS)],
    ),
    sig(Op::Uv, "uv", 1, Some(1), &[Num], "uv(scale)"),
    with_words(
        sig(
            Op::UvProject,
            "uv_project",
            3,
            Some(5),
            &[Word, Num],
            "uv_project(xy | xz | yz, tile_u, tile_v [, offset_u, offset_v])",
        ),
        UV_PLANES,
        "a plane of the scope",
    ),
    sig(Op::Texture, "texture", 1, Some(1), &[Str], "texture(\"file.png\" | \"file.jpg\")"),
    sig(Op::Roughness, "roughness", 1, Some(1), &[Num], "roughness(r)"),
    sig(Op::Metallic, "metallic", 1, Some(1), &[Num], "metallic(m)"),
    sig(Op::Emissive, "emissive", 1, Some(3), &[Any, Num], "emissive(\"#rrggbb\") | emissive(r, g, b)"),
    // misc
    sig(Op::Label, "label", 1, Some(1), &[Str], "label(text)"),
    sig(Op::Print, "print", 1, Some(1), &[Any], "print(expr)"),
    sig(Op::Report, "report", 2, Some(2), &[Str, Num], "report(name, value)"),
];

/// The signature of the operation `name`.
pub fn op(name: &str) -> Option<&'static OpSig> {
    // Looked up for every call and every successor of a file: hashed, not scanned.
    static INDEX: OnceLock<HashMap<&'static str, &'static OpSig>> = OnceLock::new();
    INDEX.get_or_init(|| OPS.iter().map(|s| (s.name, s)).collect()).get(name).copied()
}

/// The selectors allowed in a `comp(kind)` or `offset` block: faces have named sides,
/// edges and vertices only `all` (and, like faces, numeric indices).
pub fn selectors_for(sig: &OpSig, word: Option<&str>) -> &'static [&'static str] {
    match (sig.op, word) {
        (Op::Comp, Some("e" | "v")) => ALL_SELECTOR,
        _ => sig.selectors,
    }
}

/// True if `asset` names something `i(…)` can insert: a built-in primitive or a glTF file.
pub fn asset_ok(asset: &str) -> bool {
    crate::lang::names::asset(asset).is_some()
}

/// True if `name` ends in an image extension `texture(…)` reads (`.png`, `.jpg`, `.jpeg`,
/// in any case); the format itself is read from the file's first bytes.
pub fn texture_name_ok(name: &str) -> bool {
    let lower = name.to_ascii_lowercase();
    [".png", ".jpg", ".jpeg"].iter().any(|ext| lower.len() > ext.len() && lower.ends_with(ext))
}

/// Built-in functions usable in expressions: name, fewest and most arguments (`None`: no limit).
/// Trigonometry works in degrees. Seven are test queries, see [`TEST_QUERIES`]; the last
/// three the occlusion queries, see [`OCCLUSION_QUERIES`].
pub const FUNCTIONS: &[(&str, usize, Option<usize>)] = &[
    ("sin", 1, Some(1)),
    ("cos", 1, Some(1)),
    ("tan", 1, Some(1)),
    ("asin", 1, Some(1)),
    ("acos", 1, Some(1)),
    ("atan", 1, Some(1)),
    ("atan2", 2, Some(2)),
    ("sqrt", 1, Some(1)),
    ("abs", 1, Some(1)),
    ("min", 2, None),
    ("max", 2, None),
    ("floor", 1, Some(1)),
    ("ceil", 1, Some(1)),
    ("round", 1, Some(1)),
    ("clamp", 3, Some(3)),
    ("rand", 0, Some(2)),
    ("pow", 2, Some(2)),
    ("exp", 1, Some(1)),
    ("ln", 1, Some(1)),
    ("log", 1, Some(1)),
    ("count", 1, Some(1)),
    ("exists", 1, Some(1)),
    ("bbox", 1, Some(1)),
    ("all", 2, Some(2)),
    ("any", 2, Some(2)),
    ("approx", 3, Some(3)),
    ("report", 1, Some(1)),
    ("inside", 0, Some(1)),
    ("overlaps", 0, Some(1)),
    ("touches", 0, Some(1)),
];

/// An occlusion query: how the current shape's geometry meets the closed geometry of
/// other shapes (docs/language.md, "Occlusion queries").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Occlusion {
    /// `inside([label])`: wholly inside (or on the surface of) one occluder.
    Inside,
    /// `overlaps([label])`: partly inside one occluder, or one partly inside it.
    Overlaps,
    /// `touches([label])`: overlaps one, or lies on its surface somewhere.
    Touches,
}

/// The occlusion queries by name; each takes an optional label (a string).
pub const OCCLUSION_QUERIES: &[(&str, Occlusion)] =
    &[("inside", Occlusion::Inside), ("overlaps", Occlusion::Overlaps), ("touches", Occlusion::Touches)];

impl Occlusion {
    /// The query called `name`.
    pub fn from_name(name: &str) -> Option<Occlusion> {
        OCCLUSION_QUERIES.iter().find(|(n, _)| *n == name).map(|(_, q)| *q)
    }
}

/// The functions only valid inside `test` blocks. Their first argument is a rule (or
/// terminal) name, not an expression; `all`/`any` take a predicate over each matching
/// shape as the second, in which `scope`, `label`, `material` and `depth` are bound.
pub const TEST_QUERIES: &[&str] = &["count", "exists", "bbox", "all", "any", "approx", "report"];

/// The statistics of `report(name)` in a test (`report("windows").count`), each a number.
pub const REPORT_FIELDS: &[&str] = &["count", "sum", "mean", "min", "max"];

/// The queries whose first argument names a rule.
pub const RULE_QUERIES: &[&str] = &["count", "exists", "bbox", "all", "any"];

/// The fields of `bbox(Rule)`, each a vector with `x`, `y`, `z`.
pub const BBOX_FIELDS: &[&str] = &["min", "max", "size", "center"];

/// The shapes a test may `start … on`: name, kind, exact argument count, form.
pub use super::names::START_SHAPES;

/// The fewest and most arguments of the built-in function `name`.
pub fn function(name: &str) -> Option<(usize, Option<usize>)> {
    type Arity = (usize, Option<usize>);
    static INDEX: OnceLock<HashMap<&'static str, Arity>> = OnceLock::new();
    INDEX.get_or_init(|| FUNCTIONS.iter().map(|f| (f.0, (f.1, f.2))).collect()).get(name).copied()
}

/// True if an operation with this block use binds `index`, `count` and `angle` in its entries.
pub fn binds_block_names(sig: &OpSig) -> bool {
    matches!(sig.op, Op::Split | Op::Repeat | Op::Radial | Op::Comp | Op::Setback)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique() {
        for (i, a) in OPS.iter().enumerate() {
            assert!(OPS[i + 1..].iter().all(|b| b.name != a.name), "{} twice", a.name);
        }
        for (i, a) in FUNCTIONS.iter().enumerate() {
            assert!(FUNCTIONS[i + 1..].iter().all(|b| b.0 != a.0), "{} twice", a.0);
        }
    }

    #[test]
    fn word_ops_say_what_the_words_are() {
        for s in OPS {
            assert_eq!(s.words.is_some(), !s.word_noun.is_empty(), "{}", s.name);
            assert_eq!(s.words.is_some(), s.arg(0) == Arg::Word, "{}", s.name);
            assert!(s.summary.starts_with(s.name), "{}", s.name);
        }
    }

    #[test]
    fn the_lists_here_are_the_languages() {
        // Kept as string lists for the editor's completions; the language's own are in `lang`.
        let assets: Vec<&str> = crate::lang::names::BUILTIN_ASSETS.iter().map(|a| a.0).collect();
        assert_eq!(BUILTIN_ASSETS, assets.as_slice());
        for b in crate::lang::builtins::BUILTINS {
            assert_eq!(function(b.name), Some((b.min_args, b.max_args)), "{}", b.name);
        }
        let builtin = |f: &&(&str, usize, Option<usize>)| {
            (!TEST_QUERIES.contains(&f.0) || f.0 == "approx") && Occlusion::from_name(f.0).is_none()
        };
        for (name, ..) in FUNCTIONS.iter().filter(builtin) {
            assert!(crate::lang::Builtin::from_name(name).is_some(), "{name}");
        }
    }

    #[test]
    fn special_counts() {
        let color = op("color").unwrap();
        assert!(color.accepts(1) && !color.accepts(2) && color.accepts(3) && !color.accepts(4));
        let revolve = op("revolve").unwrap();
        assert!(!revolve.accepts(3) && revolve.accepts(4) && !revolve.accepts(5) && revolve.accepts(6));
        assert_eq!(selectors_for(op("comp").unwrap(), Some("e")), &["all"]);
        assert!(asset_ok("box") && asset_ok("a/b.GLB") && !asset_ok("cube"));
    }
}
