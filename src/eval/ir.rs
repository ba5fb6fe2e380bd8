//! The resolved form of a ruleset that the interpreter runs: names are bound to
//! slots (attr, const, parameter, rule, function), operations to an [`OpKind`].
//! Made from the AST by [`super::compile`]; knows nothing of pest.

use crate::ast::{BinOp, SizeKind};
use crate::span::Span;
use std::collections::HashMap;

pub use crate::lang::names::ScopeField;
pub use crate::lang::ops::Op as OpKind;
pub use crate::lang::Builtin;

/// Which part of a bounding box a test query reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum BoxPart {
    Min,
    Max,
    Size,
    Center,
}

/// Test-only queries over the derived tree.
#[derive(Debug, Clone, PartialEq)]
pub enum Query {
    /// `count(Name)`
    Count(u32),
    /// `exists(Name)`
    Exists(u32),
    /// `bbox(Name).part.axis`
    BBox(u32, BoxPart, usize),
    /// `all(Name, pred)`
    All(u32, Box<Expr>),
    /// `any(Name, pred)`
    Any(u32, Box<Expr>),
    /// `report("name").count` (or `.sum`, `.mean`, `.min`, `.max`)
    Report(Box<Expr>, Part),
}

/// A resolved expression.
#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    /// What it computes.
    pub kind: ExprKind,
    /// Where it is written.
    pub span: Span,
}

/// Resolved expression forms.
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)]
pub enum ExprKind {
    Const(super::Value),
    Attr(u32),
    ConstRef(u32),
    Param(u16),
    Index,
    Count,
    Angle,
    Scope(ScopeField),
    /// `geometry.area(top)`, `geometry.n_faces`, …: the current shape's geometry.
    Geometry(crate::lang::names::GeometryQuery, crate::lang::words::Selector),
    /// `inside()`, `overlaps("Mass")`, `touches()`: the current shape against the
    /// occluders, with an optional label.
    Occlusion(crate::lang::ops::Occlusion, Option<Box<Expr>>),
    /// A bare word such as an axis (`x`, `xz`) or selector.
    Word(crate::lang::words::Word),
    /// `subtract`'s first argument: the shape it cuts, fixed when the file is compiled
    /// (the string literal `"ngon"`, `"circle"` or `"rect"`, with the right count of numbers).
    Cutter(crate::lang::names::Cutter),
    Call(Builtin, Vec<Expr>),
    User(u32, Vec<Expr>),
    Neg(Box<Expr>),
    Not(Box<Expr>),
    Bin(BinOp, Box<Expr>, Box<Expr>),
    Rel(Box<Expr>),
    Case(Vec<(Expr, Expr)>, Box<Expr>),
    Query(Query),
    /// In a test predicate: the shape's label, material name, depth.
    ShapeLabel,
    ShapeMaterial,
    ShapeDepth,
    /// In a test predicate: the kind of geometry (`"dome:cone"`, `"roof_pyramid"`, …).
    ShapeGeometry,
}

/// A rule body.
#[derive(Debug, Clone, PartialEq)]
pub enum Body {
    /// Statements in order.
    Seq(Vec<Stmt>),
    /// Conditions tried in order, then the else body.
    Case(Vec<(Expr, Body)>, Option<Box<Body>>),
    /// Weighted (percent) choices, then the else body.
    Stoch(Vec<(Expr, Body)>, Option<Box<Body>>, Span),
}

/// What a successor names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// A rule (index into `Ruleset::rules`).
    Rule(u32),
    /// No rule has this name: a terminal, named by the symbol.
    Terminal(u32),
}

/// A resolved statement.
#[derive(Debug, Clone, PartialEq)]
pub enum Stmt {
    /// A built-in operation.
    Op(Op),
    /// A successor.
    Succ {
        /// The rule or terminal name.
        target: Target,
        /// Arguments for a parameterised rule.
        args: Vec<Expr>,
        /// The statement's span.
        span: Span,
    },
    /// `[ … ]`
    Push(Vec<Stmt>),
    /// `NIL`
    Nil(Span),
}

/// An operation call.
#[derive(Debug, Clone, PartialEq)]
pub struct Op {
    /// Which operation.
    pub kind: OpKind,
    /// Its arguments.
    pub args: Vec<Expr>,
    /// Its block entries.
    pub block: Option<Vec<Entry>>,
    /// The call's span.
    pub span: Span,
}

/// A block entry.
#[derive(Debug, Clone, PartialEq)]
pub enum Entry {
    /// `head: body`
    Item {
        /// Size or selector.
        head: Head,
        /// What the piece becomes.
        body: Body,
        /// The entry's span.
        span: Span,
    },
    /// `{ … }*`
    Repeat(Vec<Entry>, Span),
}

/// A block entry's head.
#[derive(Debug, Clone, PartialEq)]
pub enum Head {
    /// No head (`radial(n) { A }`).
    None,
    /// A split size or component index.
    Size(SizeKind, Expr),
    /// A selector word.
    Selector(crate::lang::words::Selector, Span),
}

/// A resolved rule.
#[derive(Debug, Clone)]
pub struct Rule {
    /// The rule's name (qualified with its module alias for imported modules).
    pub name: String,
    /// Interned symbol of the name (shared with terminals and labels).
    pub sym: u32,
    /// Number of parameters.
    pub params: usize,
    /// The body.
    pub body: Body,
    /// The whole rule declaration.
    pub span: Span,
}

/// A resolved attribute with its annotations.
#[derive(Debug, Clone)]
pub struct Attr {
    /// Name (qualified for imported modules).
    pub name: String,
    /// Default expression.
    pub default: Expr,
    /// `@Range(lo, hi)`
    pub range: Option<(f64, f64)>,
    /// `@Enum(…)`
    pub enum_values: Option<Vec<super::Value>>,
    /// `@Description`
    pub description: Option<String>,
    /// `@Group`
    pub group: Option<String>,
    /// Declaration span.
    pub span: Span,
    /// Module index.
    pub module: usize,
}

/// A resolved constant.
#[derive(Debug, Clone)]
pub struct Const {
    /// Name.
    pub name: String,
    /// Value expression.
    pub value: Expr,
    /// Declaration span.
    pub span: Span,
}

/// A resolved user function.
#[derive(Debug, Clone)]
pub struct Func {
    /// Name.
    pub name: String,
    /// Number of parameters.
    pub params: usize,
    /// Body.
    pub body: Expr,
}

/// A preset: attribute index → value expression.
#[derive(Debug, Clone)]
pub struct Preset {
    /// Name.
    pub name: String,
    /// Assignments.
    pub assigns: Vec<(u32, Expr)>,
    /// Span.
    pub span: Span,
}

/// A resolved test block.
#[derive(Debug, Clone)]
pub struct Test {
    /// Name as written.
    pub name: String,
    /// `set` assignments.
    pub sets: Vec<(u32, Expr)>,
    /// `seed`
    pub seed: Option<Expr>,
    /// `preset name`
    pub preset: Option<String>,
    /// `start Rule(args) on shape`
    pub start: Option<(u32, Vec<Expr>, Option<StartShape>)>,
    /// The expects, in order.
    pub expects: Vec<TestExpect>,
    /// The whole test.
    pub span: Span,
}

/// The shape a test starts on: `box(w, h, d)`, `rect(w, d)`, `ngon(n, r)`, `circle(r)`.
#[derive(Debug, Clone)]
pub struct StartShape {
    /// Which shape.
    pub kind: crate::lang::names::StartKind,
    /// Its sizes, as many as [`crate::lang::names::StartKind::arity`] says.
    pub args: Vec<Expr>,
    /// The whole call.
    pub span: Span,
}

/// One `expect`.
#[derive(Debug, Clone)]
pub enum TestExpect {
    /// `expect cond`
    Cond(Expr, Span),
    /// `expect a ≈ b within tol`
    Approx(Expr, Expr, Expr, Span),
    /// `expect error "text"`
    Error(String, Span),
}

/// Which statistic a test reads: `report("windows").count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Part {
    Count,
    Sum,
    Mean,
    Min,
    Max,
}

/// The statistics a test may read, by name.
pub const PARTS: &[(&str, Part)] =
    &[("count", Part::Count), ("sum", Part::Sum), ("mean", Part::Mean), ("min", Part::Min), ("max", Part::Max)];

impl Part {
    /// The statistic called `name`.
    pub fn from_name(name: &str) -> Option<Part> {
        PARTS.iter().find(|(n, _)| *n == name).map(|(_, p)| *p)
    }
}

/// Interned names of rules, terminals and labels; symbol 0 is the empty name.
#[derive(Debug, Clone)]
pub struct Symbols {
    map: HashMap<String, u32>,
    names: Vec<String>,
}

impl Default for Symbols {
    fn default() -> Symbols {
        Symbols { map: HashMap::from([(String::new(), 0)]), names: vec![String::new()] }
    }
}

impl Symbols {
    /// The symbol of a name, adding it if new.
    pub fn intern(&mut self, name: &str) -> u32 {
        if let Some(&id) = self.map.get(name) {
            return id;
        }
        let id = self.names.len() as u32;
        self.names.push(name.to_string());
        self.map.insert(name.to_string(), id);
        id
    }
    /// The symbol of a name, if known.
    pub fn get(&self, name: &str) -> Option<u32> {
        self.map.get(name).copied()
    }
    /// How many symbols there are (the empty name included).
    pub fn len(&self) -> usize {
        self.names.len()
    }
    /// True when only the empty name is known.
    pub fn is_empty(&self) -> bool {
        self.names.len() <= 1
    }
    /// The name of a symbol.
    pub fn name(&self, id: u32) -> &str {
        &self.names[id as usize]
    }
}
