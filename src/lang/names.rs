//! The names an expression can read besides attrs, consts and parameters — the fields of
//! `scope`, the block names, the predicate names — the assets `i(…)` knows, and the order
//! in which a bare name is resolved. The checker and the compiler both ask [`local`], so an
//! `attr count` read inside a `split` entry means the same to both.

/// A field of `scope`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScopeField {
    /// The size along x.
    Sx,
    /// The size along y.
    Sy,
    /// The size along z.
    Sz,
    /// The origin's world x.
    Tx,
    /// The origin's world y.
    Ty,
    /// The origin's world z.
    Tz,
    /// The rotation about x, degrees (CGA's `scope.rx`).
    Rx,
    /// The rotation about y, degrees.
    Ry,
    /// The rotation about z, degrees.
    Rz,
    /// The origin's world y (CGA's `scope.elevation`; the same as `ty`).
    Elevation,
}

/// Every field of `scope`, by name.
pub const SCOPE_FIELDS: &[(&str, ScopeField)] = &[
    ("sx", ScopeField::Sx),
    ("sy", ScopeField::Sy),
    ("sz", ScopeField::Sz),
    ("tx", ScopeField::Tx),
    ("ty", ScopeField::Ty),
    ("tz", ScopeField::Tz),
    ("rx", ScopeField::Rx),
    ("ry", ScopeField::Ry),
    ("rz", ScopeField::Rz),
    ("elevation", ScopeField::Elevation),
];

/// A query of the current shape's geometry: `geometry.area()`, `geometry.n_faces`, ….
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeometryQuery {
    /// `geometry.area([selector])`: the area of the faces the selector names (all).
    Area,
    /// `geometry.n_faces`.
    NFaces,
    /// `geometry.n_vertices`.
    NVertices,
    /// `geometry.height`: the extent along the scope's y axis.
    Height,
    /// `geometry.is_closed`: a closed surface (a solid).
    IsClosed,
}

/// Every `geometry.*` query by name. Each may be written with or without `()`; only
/// `area` takes an argument, a face selector (`geometry.area(top)`).
pub const GEOMETRY_FIELDS: &[(&str, GeometryQuery)] = &[
    ("area", GeometryQuery::Area),
    ("n_faces", GeometryQuery::NFaces),
    ("n_vertices", GeometryQuery::NVertices),
    ("height", GeometryQuery::Height),
    ("is_closed", GeometryQuery::IsClosed),
];

/// The face selectors `geometry.area(…)` takes, sorting faces as `comp(f)` does.
pub const AREA_SELECTORS: &[&str] = &["all", "top", "bottom", "side", "front", "back", "left", "right"];

impl GeometryQuery {
    /// The query called `name`.
    pub fn from_name(name: &str) -> Option<GeometryQuery> {
        GEOMETRY_FIELDS.iter().find(|(n, _)| *n == name).map(|(_, q)| *q)
    }
    /// True for `is_closed`, a boolean; the others are numbers.
    pub fn is_bool(self) -> bool {
        self == GeometryQuery::IsClosed
    }
}

impl ScopeField {
    /// The field called `name`.
    pub fn from_name(name: &str) -> Option<ScopeField> {
        SCOPE_FIELDS.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
    }
}

/// A name bound in the entries of a `split`, `repeat`, `radial` or `comp` block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlockName {
    /// The entry's position, from 0.
    Index,
    /// How many entries there are.
    Count,
    /// The entry's angle in a `radial` block.
    Angle,
}

/// Every block name.
pub const BLOCK_NAMES: &[(&str, BlockName)] =
    &[("index", BlockName::Index), ("count", BlockName::Count), ("angle", BlockName::Angle)];

/// A name bound in the predicate of a test's `all(Rule, …)` / `any(Rule, …)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PredicateName {
    /// The shape's label (a string).
    Label,
    /// The shape's texture name, or `""`.
    Material,
    /// The shape's depth in the tree.
    Depth,
    /// What geometry the shape holds (`"prism"`, `"dome:cone"`, …).
    Geometry,
}

/// Every predicate name.
pub const PREDICATE_NAMES: &[(&str, PredicateName)] = &[
    ("label", PredicateName::Label),
    ("material", PredicateName::Material),
    ("depth", PredicateName::Depth),
    ("geometry", PredicateName::Geometry),
];

/// True if `name` is bound in block entries (`index count angle`).
pub fn is_block_name(name: &str) -> bool {
    BLOCK_NAMES.iter().any(|(n, _)| *n == name)
}

/// True if `name` is bound in a test's predicate (`label material depth geometry`).
pub fn is_predicate_name(name: &str) -> bool {
    PREDICATE_NAMES.iter().any(|(n, _)| *n == name)
}

/// What a bare name means before the module's attrs and consts are asked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Local {
    /// The parameter at this position of the rule or function.
    Param(usize),
    /// A predicate name, inside a predicate.
    Predicate(PredicateName),
    /// A block name, inside a block entry.
    Block(BlockName),
    /// None of these: look in the module's attrs and consts.
    Global,
}

/// Resolves a bare name in the documented order: the parameters, then inside a
/// predicate `label material depth geometry`, then inside block entries
/// `index count angle`, and only then the module's attrs and consts. A nearer binding
/// shadows a farther one.
pub fn local<'a>(name: &str, params: impl IntoIterator<Item = &'a str>, in_pred: bool, in_block: bool) -> Local {
    if let Some(i) = params.into_iter().position(|p| p == name) {
        return Local::Param(i);
    }
    if in_pred {
        if let Some((_, p)) = PREDICATE_NAMES.iter().find(|(n, _)| *n == name) {
            return Local::Predicate(*p);
        }
    }
    if in_block {
        if let Some((_, b)) = BLOCK_NAMES.iter().find(|(n, _)| *n == name) {
            return Local::Block(*b);
        }
    }
    Local::Global
}

/// The primitives `i(…)` inserts without a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BuiltinAsset {
    /// `i("box")`: the scope's box.
    Box,
    /// `i("cylinder")`: a cylinder along y fitted to the scope.
    Cylinder,
    /// `i("sphere")`: a sphere fitted to the scope.
    Sphere,
}

/// The built-in assets by name.
pub const BUILTIN_ASSETS: &[(&str, BuiltinAsset)] =
    &[("box", BuiltinAsset::Box), ("cylinder", BuiltinAsset::Cylinder), ("sphere", BuiltinAsset::Sphere)];

/// What `i(name)` inserts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Asset {
    /// A built-in primitive.
    Builtin(BuiltinAsset),
    /// A glTF or OBJ file (`.glb`, `.gltf` or `.obj`, in any case).
    File,
}

/// What `i(name)` would insert, or `None` if it cannot insert it.
pub fn asset(name: &str) -> Option<Asset> {
    if let Some((_, a)) = BUILTIN_ASSETS.iter().find(|(n, _)| *n == name) {
        return Some(Asset::Builtin(*a));
    }
    let lower = name.to_ascii_lowercase();
    (lower.ends_with(".glb") || lower.ends_with(".gltf") || lower.ends_with(".obj")).then_some(Asset::File)
}

/// The shape `subtract` cuts out of a footprint: `subtract("ngon", n, r)`,
/// `subtract("circle", r)`, `subtract("rect", w, d)`. It is fixed when the file is compiled:
/// the first argument is a string literal ([`Cutter::written`]), which the compiler turns
/// into this enum in the IR.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cutter {
    /// A regular n-gon of circumradius r.
    Ngon,
    /// A circle of radius r.
    Circle,
    /// A w × d rectangle.
    Rect,
}

/// The cutters by name, in the order of [`super::ops::SUBTRACT_KINDS`].
pub const CUTTERS: &[(&str, Cutter)] = &[("ngon", Cutter::Ngon), ("circle", Cutter::Circle), ("rect", Cutter::Rect)];

impl Cutter {
    /// The cutter called `name`.
    pub fn from_name(name: &str) -> Option<Cutter> {
        CUTTERS.iter().find(|(n, _)| *n == name).map(|(_, c)| *c)
    }

    /// How many numbers follow its name.
    pub fn numbers(self) -> usize {
        match self {
            Cutter::Ngon | Cutter::Rect => 2,
            Cutter::Circle => 1,
        }
    }

    /// The cutter's name as written.
    pub fn name(self) -> &'static str {
        CUTTERS.iter().find(|(_, c)| *c == self).map_or("", |(n, _)| n)
    }

    /// The documented call: `subtract("ngon", n, r)`.
    pub fn form(self) -> &'static str {
        match self {
            Cutter::Ngon => "subtract(\"ngon\", n, r)",
            Cutter::Circle => "subtract(\"circle\", r)",
            Cutter::Rect => "subtract(\"rect\", w, d)",
        }
    }

    /// `subtract`'s first argument as the checker and the compiler both read it: the
    /// cutter a string literal names, `Err(Some(name))` for a literal that names none,
    /// `Err(None)` for anything but a string literal (an attr, a const, an expression).
    pub fn written(arg: &crate::ast::Expr) -> Result<Cutter, Option<&str>> {
        match &arg.kind {
            crate::ast::ExprKind::Str(s) => Cutter::from_name(s).ok_or(Some(s.as_str())),
            _ => Err(None),
        }
    }
}

/// The shapes a test may `start … on`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartKind {
    /// `box(w, h, d)`: a mass.
    Box,
    /// `rect(w, d)`: a footprint.
    Rect,
    /// `ngon(n, r)`: a regular footprint.
    Ngon,
    /// `circle(r)`: a round footprint.
    Circle,
    /// `face(w, h)`: a vertical face, as `comp(f)` makes a façade.
    Face,
}

/// The start shapes: name, kind, argument count, documented form.
pub const START_SHAPES: &[(&str, StartKind, usize, &str)] = &[
    ("box", StartKind::Box, 3, "box(w, h, d)"),
    ("rect", StartKind::Rect, 2, "rect(w, d)"),
    ("ngon", StartKind::Ngon, 2, "ngon(n, r)"),
    ("circle", StartKind::Circle, 1, "circle(r)"),
    ("face", StartKind::Face, 2, "face(w, h)"),
];

impl StartKind {
    /// The start shape called `name`.
    pub fn from_name(name: &str) -> Option<StartKind> {
        START_SHAPES.iter().find(|s| s.0 == name).map(|s| s.1)
    }

    /// How many arguments it takes.
    pub fn arity(self) -> usize {
        START_SHAPES.iter().find(|s| s.1 == self).map_or(0, |s| s.2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearer_bindings_shadow_farther_ones() {
        assert_eq!(local("count", ["count"], true, true), Local::Param(0));
        assert_eq!(local("count", [], true, true), Local::Block(BlockName::Count));
        assert_eq!(local("count", [], true, false), Local::Global);
        assert_eq!(local("depth", [], true, true), Local::Predicate(PredicateName::Depth));
        assert_eq!(local("depth", [], false, true), Local::Global);
    }

    #[test]
    fn assets() {
        assert_eq!(asset("box"), Some(Asset::Builtin(BuiltinAsset::Box)));
        assert_eq!(asset("a/b.GLB"), Some(Asset::File));
        assert_eq!(asset("cube"), None);
        assert_eq!(ScopeField::from_name("tz"), Some(ScopeField::Tz));
    }
}
