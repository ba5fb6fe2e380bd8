//! The one table of built-in operations and expression functions. The checker validates
//! calls against it; the interpreter dispatches on the same names, so a new operation
//! is added here first. Only the *shape* of a call lives here (arity, bare words, block,
//! selectors, argument types); what an operation does belongs to the interpreter.

use super::FastHash;
use std::collections::HashMap;
use std::sync::OnceLock;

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
    /// [`subtract_arity`]; this only checks the range).
    pub fn accepts(&self, n: usize) -> bool {
        if n < self.min_args || self.max_args.is_some_and(|m| n > m) {
            return false;
        }
        match self.name {
            "color" => n != 2,
            "revolve" => n % 2 == 0,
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
const COMP_KINDS: &[&str] = &["f", "e", "v"];
const FACE_SELECTORS: &[&str] = &["top", "bottom", "side", "front", "back", "left", "right", "all"];
const ALL_SELECTOR: &[&str] = &["all"];
const OFFSET_SELECTORS: &[&str] = &["inside", "border"];
/// The assets `i(…)` knows without a file.
pub const BUILTIN_ASSETS: &[&str] = &["box", "cylinder", "sphere"];
/// `dome`'s profiles.
pub const DOME_PROFILES: &[&str] = &["hemisphere", "pointed", "onion", "cone"];
/// `arch`'s kinds.
pub const ARCH_KINDS: &[&str] = &["round", "pointed", "ogee", "horseshoe"];
/// `material`'s names.
pub const MATERIALS: &[&str] = &["stone", "marble", "wood", "lead", "bronze", "copper"];
/// `subtract`'s shapes.
pub const SUBTRACT_KINDS: &[&str] = &["ngon", "circle", "rect"];

const NONE: &[(usize, &[&str])] = &[];

const fn sig(name: &'static str, min: usize, max: Option<usize>, args: &'static [Arg], summary: &'static str) -> OpSig {
    OpSig {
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
    sig("rect", 2, Some(2), &[Num], "rect(w, d)"),
    sig("ngon", 2, Some(2), &[Num], "ngon(n, r)"),
    sig("circle", 1, Some(2), &[Num], "circle(r [, segments])"),
    sig("i", 1, Some(1), &[Str], "i(\"box\" | \"cylinder\" | \"sphere\" | \"path/asset.glb\")"),
    sig("insert", 1, Some(1), &[Str], "insert(\"box\" | \"cylinder\" | \"sphere\" | \"path/asset.glb\")"),
    // transform
    relative(sig("t", 3, Some(3), &[Num], "t(x, y, z)")),
    relative(sig("translate", 3, Some(3), &[Num], "translate(x, y, z)")),
    relative(sig("s", 3, Some(3), &[Num], "s(x, y, z)")),
    sig("r", 3, Some(3), &[Num], "r(x, y, z)"),
    sig("rotate", 3, Some(3), &[Num], "rotate(x, y, z)"),
    with_words(sig("center", 1, Some(1), &[Word], "center(x | y | z | xy | xz | yz | xyz)"), CENTER_AXES, "an axis"),
    // grow
    sig("extrude", 1, Some(1), &[Num], "extrude(h)"),
    sig("taper", 2, Some(2), &[Num], "taper(h, top_scale)"),
    sig("roof_pyramid", 1, Some(1), &[Num], "roof_pyramid(angle)"),
    with_choices(sig("dome", 1, Some(2), &[Num, Str], "dome(h [, profile])"), &[(1, DOME_PROFILES)]),
    sig("revolve", 4, None, &[Num], "revolve(r0, y0, r1, y1, …)"),
    with_choices(sig("arch", 2, Some(2), &[Str, Num], "arch(kind, rise)"), &[(0, ARCH_KINDS)]),
    // split
    with_block(
        with_words(sig("split", 1, Some(1), &[Word], "split(x | y | z | angle) { … }"), AXES, "an axis"),
        BlockUse::Required,
    ),
    with_block(
        with_words(sig("repeat", 2, Some(2), &[Word, Num], "repeat(x | y | z | angle, size) { … }"), AXES, "an axis"),
        BlockUse::Required,
    ),
    with_block(sig("radial", 1, Some(2), &[Num], "radial(n [, start_deg]) { … }"), BlockUse::Required),
    // components and footprints
    with_block(
        with_selectors(
            with_words(sig("comp", 1, Some(1), &[Word], "comp(f | e | v) { … }"), COMP_KINDS, "a component kind"),
            FACE_SELECTORS,
        ),
        BlockUse::Required,
    ),
    with_block(
        with_selectors(sig("offset", 1, Some(1), &[Num], "offset(d) { inside: … | border: … }"), OFFSET_SELECTORS),
        BlockUse::Optional,
    ),
    with_choices(
        sig(
            "subtract",
            2,
            Some(3),
            &[Str, Num],
            "subtract(\"ngon\", n, r) | subtract(\"circle\", r) | subtract(\"rect\", w, d)",
        ),
        &[(0, SUBTRACT_KINDS)],
    ),
    // look
    sig("color", 1, Some(3), &[Any, Num], "color(\"#rrggbb\") | color(r, g, b)"),
    with_choices(sig("material", 1, Some(2), &[Str, Any], "material(name [, variant])"), &[(0, MATERIALS)]),
    sig("uv", 1, Some(1), &[Num], "uv(scale)"),
    // misc
    sig("label", 1, Some(1), &[Str], "label(text)"),
    sig("print", 1, Some(1), &[Any], "print(expr)"),
];

/// The signature of the operation `name`.
pub fn op(name: &str) -> Option<&'static OpSig> {
    // Looked up for every call and every successor of a file: hashed, not scanned.
    static INDEX: OnceLock<HashMap<&'static str, &'static OpSig, FastHash>> = OnceLock::new();
    INDEX.get_or_init(|| OPS.iter().map(|s| (s.name, s)).collect()).get(name).copied()
}

/// The selectors allowed in a `comp(kind)` or `offset` block: faces have named sides,
/// edges and vertices only `all` (and, like faces, numeric indices).
pub fn selectors_for(sig: &OpSig, word: Option<&str>) -> &'static [&'static str] {
    match (sig.name, word) {
        ("comp", Some("e" | "v")) => ALL_SELECTOR,
        _ => sig.selectors,
    }
}

/// The number of arguments `subtract(kind, …)` takes for each kind, kind included.
pub fn subtract_arity(kind: &str) -> Option<(usize, &'static str)> {
    match kind {
        "ngon" => Some((3, "subtract(\"ngon\", n, r)")),
        "circle" => Some((2, "subtract(\"circle\", r)")),
        "rect" => Some((3, "subtract(\"rect\", w, d)")),
        _ => None,
    }
}

/// True if `asset` names something `i(…)` can insert: a built-in primitive or a glTF file.
pub fn asset_ok(asset: &str) -> bool {
    let lower = asset.to_ascii_lowercase();
    BUILTIN_ASSETS.contains(&asset) || lower.ends_with(".glb") || lower.ends_with(".gltf")
}

/// Built-in functions usable in expressions: name, fewest and most arguments (`None`: no limit).
/// Trigonometry works in degrees. The last six are test queries, see [`TEST_QUERIES`].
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
];

/// The functions only valid inside `test` blocks. Their first argument is a rule (or
/// terminal) name, not an expression; `all`/`any` take a predicate over each matching
/// shape as the second, in which `scope`, `label`, `material` and `depth` are bound.
pub const TEST_QUERIES: &[&str] = &["count", "exists", "bbox", "all", "any", "approx"];

/// The queries whose first argument names a rule.
pub const RULE_QUERIES: &[&str] = &["count", "exists", "bbox", "all", "any"];

/// The fields of `bbox(Rule)`, each a vector with `x`, `y`, `z`.
pub const BBOX_FIELDS: &[&str] = &["min", "max", "size", "center"];

/// The fields of `scope`.
pub const SCOPE_FIELDS: &[&str] = &["sx", "sy", "sz"];

/// Names bound in the blocks of `split`, `repeat`, `radial` and `comp`.
pub const BLOCK_NAMES: &[&str] = &["index", "count", "angle"];

/// Names bound in the predicate of `all(Rule, pred)` / `any(Rule, pred)` besides `scope`.
pub const PREDICATE_NAMES: &[&str] = &["label", "material", "depth", "geometry"];

/// The shapes a test may `start … on`: name and exact argument count.
pub const START_SHAPES: &[(&str, usize, &str)] =
    &[("box", 3, "box(w, h, d)"), ("rect", 2, "rect(w, d)"), ("ngon", 2, "ngon(n, r)"), ("circle", 1, "circle(r)")];

/// The fewest and most arguments of the built-in function `name`.
pub fn function(name: &str) -> Option<(usize, Option<usize>)> {
    type Arity = (usize, Option<usize>);
    static INDEX: OnceLock<HashMap<&'static str, Arity, FastHash>> = OnceLock::new();
    INDEX.get_or_init(|| FUNCTIONS.iter().map(|f| (f.0, (f.1, f.2))).collect()).get(name).copied()
}

/// True if an operation with this block use binds `index`, `count` and `angle` in its entries.
pub fn binds_block_names(sig: &OpSig) -> bool {
    matches!(sig.name, "split" | "repeat" | "radial" | "comp")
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
    fn special_counts() {
        let color = op("color").unwrap();
        assert!(color.accepts(1) && !color.accepts(2) && color.accepts(3) && !color.accepts(4));
        let revolve = op("revolve").unwrap();
        assert!(!revolve.accepts(3) && revolve.accepts(4) && !revolve.accepts(5) && revolve.accepts(6));
        assert_eq!(selectors_for(op("comp").unwrap(), Some("e")), &["all"]);
        assert!(asset_ok("box") && asset_ok("a/b.GLB") && !asset_ok("cube"));
    }
}
