//! The derivation: runs rules on shapes and grows the [`ShapeTree`]. An explicit
//! work stack (no recursion over the tree, so deep derivations cannot overflow the
//! stack); budgets on depth, shape count and vertices stop runaways with the rule
//! chain that caused them. Operations are in [`super::ops`].

use super::compile::Ruleset;
use super::expr::{self, Env};
use super::ir::*;
use super::params::Params;
use super::tree::*;
use super::Value;
use crate::diag::Diagnostic;
use crate::span::Span;
use glam::Vec3;
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Limits that stop a runaway derivation.
#[derive(Debug, Clone, Copy)]
pub struct Budget {
    /// Deepest tree allowed.
    pub max_depth: u32,
    /// Most nodes allowed.
    pub max_shapes: usize,
}

impl Default for Budget {
    fn default() -> Budget {
        Budget { max_depth: 256, max_shapes: 2_000_000 }
    }
}

/// Everything a derivation needs besides the ruleset.
#[derive(Debug, Clone, Default)]
pub struct DeriveOptions {
    /// The random seed.
    pub seed: u64,
    /// Limits.
    pub budget: Budget,
    /// Start from this rule (with arguments) instead of the `@StartRule`.
    pub start: Option<(u32, Vec<Value>)>,
    /// Start on this shape instead of an empty scope at the origin.
    pub start_shape: Option<StartShape>,
    /// Threads deriving independent subtrees: 0 = the current rayon pool's size, 1 = only
    /// the calling thread. The tree is the same for every value.
    pub threads: usize,
}

/// A shape to start a derivation on (a test's `start Rule on …`), centred at the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StartShape {
    /// `box(w, h, d)`: a solid box standing on the origin.
    Box(Vec3),
    /// `rect(w, d)`: a footprint.
    Rect(f32, f32),
    /// `ngon(n, r)`: a regular footprint.
    Ngon(usize, f32),
    /// `circle(r)`: a round footprint.
    Circle(f32),
}

/// A derived tree and the warnings met on the way.
#[derive(Debug, Clone)]
pub struct Derivation {
    /// The tree.
    pub tree: ShapeTree,
    /// Warnings (deduplicated by place).
    pub warnings: Vec<Diagnostic>,
}

/// The state of the shape a rule is working on.
#[derive(Debug, Clone, Copy)]
pub struct State {
    /// Its scope.
    pub scope: Scope,
    /// Its geometry.
    pub geom: Geom,
    /// Its look.
    pub look: u32,
    /// Its label.
    pub label: u32,
}

/// Bindings visible while a body runs.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    /// The rule's arguments.
    pub args: &'a [Value],
    /// `index` inside a block.
    pub index: f64,
    /// `count` inside a block.
    pub count: f64,
    /// `angle` inside a block.
    pub angle: f64,
    /// The scope when the rule (or the innermost `[ ]`) began, for `center`.
    pub prev: Scope,
    /// The enclosing rule's name, for pieces left without a successor.
    pub rule_sym: u32,
    /// True while the rule's own shape is the current shape (not a block piece or a
    /// `[ ]` copy), so `NIL` deletes the node itself.
    pub own: bool,
}

/// Shapes a deriver takes from the shared shape budget at a time, so that the count is
/// not an atomic operation per shape.
const BUDGET_CHUNK: usize = 1024;

/// What every deriver of one derivation shares.
struct Shared {
    /// Shapes made or reserved so far (all derivers).
    shapes: AtomicUsize,
}

struct Work {
    node: u32,
    rule: u32,
    args: Vec<Value>,
    hash: u64,
}

/// The derivation in progress.
pub struct Deriver<'r> {
    pub(super) rs: &'r Ruleset,
    pub(super) params: &'r Params,
    pub(super) tree: ShapeTree,
    work: VecDeque<Work>,
    pub(super) budget: Budget,
    shared: &'r Shared,
    /// Shapes this deriver may still make before taking more from `shared.shapes`.
    allowance: usize,
    warnings: Vec<Diagnostic>,
    warned: HashMap<(u32, u32, &'static str), usize>,
    look_ids: HashMap<[u32; 5], u32>,
    /// The node whose rule is running (its children are being made).
    pub(super) current: u32,
    hash: u64,
    rng: u64,
}

fn mix(mut x: u64) -> u64 {
    // splitmix64 finaliser
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Derives the shape tree.
pub fn derive(rs: &Ruleset, params: &Params, opts: &DeriveOptions) -> Result<Derivation, Vec<Diagnostic>> {
    let (rule, args) = match &opts.start {
        Some((r, a)) => (*r, a.clone()),
        None => match rs.start {
            Some(r) => (r, Vec::new()),
            None => {
                return Err(vec![Diagnostic::global("fnt::no_start", "the rule file has no @StartRule")
                    .with_help("mark the rule to start from with @StartRule")])
            }
        },
    };
    let shared = Shared { shapes: AtomicUsize::new(1) };
    let mut d = Deriver {
        rs,
        params,
        tree: ShapeTree {
            symbols: rs.symbols.clone(),
            looks: vec![Look::default()],
            sources: Some(std::sync::Arc::new(rs.sources.clone())),
            ..ShapeTree::default()
        },
        work: VecDeque::new(),
        budget: opts.budget,
        shared: &shared,
        allowance: 0,
        warnings: Vec::new(),
        warned: HashMap::new(),
        look_ids: HashMap::new(),
        current: 0,
        hash: 0,
        rng: 0,
    };
    let mut st = State { scope: Scope::default(), geom: Geom::None, look: 0, label: 0 };
    match opts.start_shape {
        None => {}
        Some(StartShape::Box(size)) => {
            st.scope = Scope { origin: Vec3::new(-size.x * 0.5, 0.0, -size.z * 0.5), size, ..Scope::default() };
            st.geom = Geom::Cuboid;
        }
        Some(StartShape::Rect(w, dd)) => d.create(&mut st, crate::geom::Polygon::rect(w, dd), false),
        Some(StartShape::Ngon(n, r)) => d.create(&mut st, crate::geom::Polygon::regular(n, r), false),
        Some(StartShape::Circle(r)) => {
            d.create(&mut st, crate::geom::Polygon::regular(super::ops::CIRCLE_SEGMENTS as usize, r), true)
        }
    }
    let (scope, geom) = (st.scope, st.geom);
    let r = &rs.rules[rule as usize];
    d.tree.nodes.push(Node {
        name: r.sym,
        label: 0,
        look: 0,
        parent: u32::MAX,
        first_child: 0,
        child_count: 0,
        span: r.span,
        depth: 0,
        flags: flags::RULE,
        scope,
        geom,
    });
    d.work.push_back(Work { node: 0, rule, args, hash: mix(opts.seed) });
    while let Some(w) = d.work.pop_back() {
        d.run(w).map_err(|e| vec![e])?;
    }
    d.release();
    let mut warnings = d.warnings;
    for w in warnings.iter_mut() {
        let key = w.span.map(|s| (s.file, s.start, w.code)).unwrap_or((0, 0, w.code));
        if let Some(&n) = d.warned.get(&key) {
            if n > 1 {
                w.message = format!("{} ({n} times)", w.message);
            }
        }
    }
    Ok(Derivation { tree: d.tree, warnings })
}

impl<'r> Deriver<'r> {
    /// Records a warning once per place.
    pub(super) fn warn(&mut self, d: Diagnostic) {
        let key = d.span.map(|s| (s.file, s.start, d.code)).unwrap_or((0, 0, d.code));
        let n = self.warned.entry(key).or_insert(0);
        *n += 1;
        if *n == 1 {
            self.warnings.push(d);
        }
    }

    fn run(&mut self, w: Work) -> Result<(), Diagnostic> {
        let node = self.tree.nodes[w.node as usize];
        self.current = w.node;
        self.hash = w.hash;
        self.rng = mix(w.hash ^ 0x5EED);
        self.tree.nodes[w.node as usize].first_child = self.tree.nodes.len() as u32;
        let rule = &self.rs.rules[w.rule as usize];
        let mut st = State { scope: node.scope, geom: node.geom, look: node.look, label: node.label };
        let frame = Frame {
            args: &w.args,
            index: 0.0,
            count: 0.0,
            angle: 0.0,
            prev: node.scope,
            rule_sym: rule.sym,
            own: true,
        };
        let consumed = self.body(&rule.body, &mut st, frame)?;
        let n = &mut self.tree.nodes[w.node as usize];
        n.scope = st.scope;
        n.geom = st.geom;
        n.look = st.look;
        n.label = st.label;
        if !consumed {
            n.flags |= flags::TERMINAL;
        }
        Ok(())
    }

    /// Runs a body; returns whether the shape was consumed (by a successor, a block
    /// operation or NIL).
    pub(super) fn body(&mut self, body: &'r Body, st: &mut State, fr: Frame) -> Result<bool, Diagnostic> {
        match body {
            Body::Seq(stmts) => self.seq(stmts, st, fr),
            Body::Case(branches, otherwise) => {
                for (cond, b) in branches {
                    match self.eval(cond, st, &fr)? {
                        Value::Bool(true) => return self.body(b, st, fr),
                        Value::Bool(false) => {}
                        other => {
                            return Err(Diagnostic::error(
                                "fnt::type",
                                cond.span,
                                format!("a case condition must be true or false, found {other}"),
                            ))
                        }
                    }
                }
                match otherwise {
                    Some(b) => self.body(b, st, fr),
                    None => Ok(false),
                }
            }
            Body::Stoch(branches, otherwise, span) => {
                let draw = self.next_rand() * 100.0;
                let mut acc = 0.0;
                for (w, b) in branches {
                    let weight = self.num(w, st, &fr)?;
                    if !(0.0..=100.0).contains(&weight) {
                        return Err(Diagnostic::error(
                            "fnt::weight",
                            w.span,
                            format!(
                                "a stochastic weight must be within 0 to 100 %, got {}",
                                super::value::fmt_num(weight)
                            ),
                        ));
                    }
                    acc += weight;
                    if draw < acc {
                        return self.body(b, st, fr);
                    }
                }
                if acc > 100.0 + 1e-9 {
                    return Err(Diagnostic::error(
                        "fnt::weight",
                        *span,
                        "stochastic weights add up to more than 100 %",
                    ));
                }
                match otherwise {
                    Some(b) => self.body(b, st, fr),
                    None => Ok(false),
                }
            }
        }
    }

    pub(super) fn seq(&mut self, stmts: &'r [Stmt], st: &mut State, fr: Frame) -> Result<bool, Diagnostic> {
        let mut consumed = false;
        for s in stmts {
            match s {
                Stmt::Nil(_) => {
                    consumed = true;
                    if fr.own {
                        self.tree.nodes[self.current as usize].flags |= flags::DELETED;
                    }
                }
                Stmt::Push(inner) => {
                    let mut copy = *st;
                    let fr2 = Frame { prev: st.scope, own: false, ..fr };
                    self.seq(inner, &mut copy, fr2)?;
                }
                Stmt::Succ { target, args, span } => {
                    let mut vals = Vec::with_capacity(args.len());
                    for a in args {
                        vals.push(self.eval(a, st, &fr)?);
                    }
                    self.emit(st, *target, vals, *span)?;
                    consumed = true;
                }
                Stmt::Op(op) => {
                    if self.op(op, st, fr)? {
                        consumed = true;
                    }
                }
            }
        }
        Ok(consumed)
    }

    /// Makes a child node of the current node from a shape state.
    pub(super) fn emit(&mut self, st: &State, target: Target, args: Vec<Value>, span: Span) -> Result<(), Diagnostic> {
        let parent = self.current;
        let id = self.tree.nodes.len() as u32;
        let pdepth = self.tree.nodes[parent as usize].depth as u32;
        if self.allowance == 0 {
            self.refill(span)?;
        }
        self.allowance -= 1;
        if pdepth + 1 > self.budget.max_depth {
            return Err(Diagnostic::error(
                "fnt::budget_depth",
                span,
                format!("the shape tree grew deeper than {} levels", self.budget.max_depth),
            )
            .with_label("recursing here")
            .with_help(format!(
                "rule chain: {}; a recursive rule needs a case that stops it (or raise --max-depth)",
                self.chain(parent)
            )));
        }
        let (name, fl) = match target {
            Target::Rule(r) => (self.rs.rules[r as usize].sym, flags::RULE),
            Target::Terminal(sym) => (sym, flags::TERMINAL),
        };
        let p = &mut self.tree.nodes[parent as usize];
        let ordinal = p.child_count;
        p.child_count += 1;
        debug_assert_eq!(p.first_child + ordinal, id, "children of a node are contiguous");
        self.tree.nodes.push(Node {
            name,
            label: st.label,
            look: st.look,
            parent,
            first_child: id + 1,
            child_count: 0,
            span,
            depth: (pdepth + 1) as u16,
            flags: fl,
            scope: st.scope,
            geom: st.geom,
        });
        if let Target::Rule(r) = target {
            let hash = mix(self.hash ^ mix(((ordinal as u64) << 32) | name as u64));
            self.work.push_back(Work { node: id, rule: r, args, hash });
        }
        Ok(())
    }

    /// Takes up to [`BUDGET_CHUNK`] more shapes from the shared budget; fails when it is
    /// spent. With one deriver at a time this fails exactly when the tree already holds
    /// `max_shapes` nodes.
    #[cold]
    fn refill(&mut self, span: Span) -> Result<(), Diagnostic> {
        let max = self.budget.max_shapes;
        let take = |n: usize| (n < max).then(|| n + BUDGET_CHUNK.min(max - n));
        match self.shared.shapes.fetch_update(Ordering::Relaxed, Ordering::Relaxed, take) {
            Ok(n) => {
                self.allowance = BUDGET_CHUNK.min(max - n);
                Ok(())
            }
            Err(_) => Err(Diagnostic::error(
                "fnt::budget_shapes",
                span,
                format!("the derivation made more than {} shapes", self.budget.max_shapes),
            )
            .with_label("while making this shape")
            .with_help(format!(
                "rule chain: {}; raise the limit with --max-shapes if this is intended",
                self.chain(self.current)
            ))),
        }
    }

    /// Gives the shapes this deriver reserved but did not make back to the shared budget.
    fn release(&mut self) {
        self.shared.shapes.fetch_sub(self.allowance, Ordering::Relaxed);
        self.allowance = 0;
    }

    /// The chain of rule names from the root to a node, for budget messages.
    fn chain(&self, id: u32) -> String {
        self.tree.chain(id)
    }

    /// The next number of the current shape's random generator, in [0, 1).
    pub(super) fn next_rand(&mut self) -> f64 {
        self.rng = mix(self.rng);
        (self.rng >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Evaluates an expression in the context of a shape.
    pub(super) fn eval(&mut self, e: &Expr, st: &State, fr: &Frame) -> Result<Value, Diagnostic> {
        let mut env = ShapeEnv { d: self, st, fr };
        expr::eval(e, &mut env, fr.args, 0)
    }

    /// Evaluates to a number.
    pub(super) fn num(&mut self, e: &Expr, st: &State, fr: &Frame) -> Result<f64, Diagnostic> {
        let mut env = ShapeEnv { d: self, st, fr };
        expr::num(e, &mut env, fr.args, 0)
    }

    /// Interns a look.
    pub(super) fn look_id(&mut self, look: Look) -> u32 {
        let key = [
            look.color[0].to_bits(),
            look.color[1].to_bits(),
            look.color[2].to_bits(),
            look.texture.map(|(k, v)| (k as u32) << 16 | v).unwrap_or(u32::MAX),
            look.uv_scale.to_bits(),
        ];
        if let Some(&id) = self.look_ids.get(&key) {
            return id;
        }
        let id = self.tree.looks.len() as u32;
        self.tree.looks.push(look);
        self.look_ids.insert(key, id);
        id
    }
}

struct ShapeEnv<'a, 'r> {
    d: &'a mut Deriver<'r>,
    st: &'a State,
    fr: &'a Frame<'a>,
}

impl<'r> Env<'r> for ShapeEnv<'_, 'r> {
    fn ruleset(&self) -> &'r Ruleset {
        self.d.rs
    }
    fn lookup(&mut self, e: &Expr) -> Result<Value, Diagnostic> {
        Ok(match &e.kind {
            ExprKind::Attr(i) => self.d.params.attrs[*i as usize].clone(),
            ExprKind::ConstRef(i) => self.d.params.consts[*i as usize].clone(),
            ExprKind::Index => Value::Num(self.fr.index),
            ExprKind::Count => Value::Num(self.fr.count),
            ExprKind::Angle => Value::Num(self.fr.angle),
            ExprKind::Scope(f) => {
                let s = &self.st.scope;
                Value::Num(match f {
                    ScopeField::Sx => s.size.x,
                    ScopeField::Sy => s.size.y,
                    ScopeField::Sz => s.size.z,
                    ScopeField::Tx => s.origin.x,
                    ScopeField::Ty => s.origin.y,
                    ScopeField::Tz => s.origin.z,
                } as f64)
            }
            ExprKind::Call(Builtin::Rand, args) => {
                let (lo, hi) = match args.len() {
                    0 => (0.0, 1.0),
                    1 => (0.0, expr::num(&args[0], self, self.fr.args, 0)?),
                    _ => {
                        let lo = expr::num(&args[0], self, self.fr.args, 0)?;
                        (lo, expr::num(&args[1], self, self.fr.args, 0)?)
                    }
                };
                Value::Num(lo + (hi - lo) * self.d.next_rand())
            }
            _ => {
                return Err(Diagnostic::error("fnt::not_here", e.span, "this can only be used inside a test"));
            }
        })
    }
}

/// World-space bounds of the geometry under a node (its terminals' scopes), or of
/// its own scope when it has no terminals.
pub fn subtree_bounds(tree: &ShapeTree, id: u32) -> (Vec3, Vec3) {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    let mut stack = vec![id];
    let mut any = false;
    while let Some(n) = stack.pop() {
        let node = &tree.nodes[n as usize];
        if node.is_terminal() && node.flags & flags::DELETED == 0 {
            let (a, b) = node.scope.world_bounds();
            lo = lo.min(a);
            hi = hi.max(b);
            any = true;
        }
        stack.extend(node.children());
    }
    if any {
        (lo, hi)
    } else {
        tree.nodes[id as usize].scope.world_bounds()
    }
}
