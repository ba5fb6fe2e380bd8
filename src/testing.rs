//! Rule-snippet tests: runs the `test "…" { … }` blocks of a ruleset and answers
//! their queries (`count`, `exists`, `bbox`, `all`, `any`) over the derived tree.
//! Also the Rust API for users who test rules from `cargo test` ([`derive_snippet`]).

use crate::diag::Diagnostic;
use crate::eval::exec::{subtree_bounds, DeriveOptions, StartShape};
use crate::eval::expr::{self, Env};
use crate::eval::ir::{BoxPart, Expr, ExprKind, Query, TestExpect};
use crate::eval::reporting::{Part, Reports};
use crate::eval::tree::{flags, ShapeTree};
use crate::eval::{self, Overrides, Params, Ruleset, Value};
use crate::lang::codes::Code;
use crate::span::Span;
use glam::Vec3;

/// The outcome of one test block.
#[derive(Debug, Clone)]
pub struct TestResult {
    /// The test's name.
    pub name: String,
    /// Failures: a diagnostic per failed expect (empty when the test passed).
    pub failures: Vec<Diagnostic>,
}

impl TestResult {
    /// True when every expect held.
    pub fn passed(&self) -> bool {
        self.failures.is_empty()
    }
}

/// Ids of the nodes a query name selects: nodes made by the rule (or terminal) of
/// that name, and the top node of every subtree labelled with it.
pub fn select(tree: &ShapeTree, name: &str) -> Vec<u32> {
    let Some(sym) = tree.symbols.get(name) else { return Vec::new() };
    let mut out = Vec::new();
    tree.walk(|id, n| {
        // A deleted shape counts only when it had children (`Entrance --> [ Door ] NIL`):
        // it was there, and what it made still is.
        if n.flags & flags::DELETED != 0 && n.child_count == 0 {
            return;
        }
        let parent_label = if n.parent == u32::MAX { 0 } else { tree.nodes[n.parent as usize].label };
        if n.name == sym || (n.label == sym && parent_label != sym) {
            out.push(id);
        }
    });
    out
}

/// World bounds of everything a query name selects.
pub fn bbox(tree: &ShapeTree, name: &str) -> Option<(Vec3, Vec3)> {
    let ids = select(tree, name);
    if ids.is_empty() {
        return None;
    }
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for id in ids {
        let (a, b) = subtree_bounds(tree, id);
        lo = lo.min(a);
        hi = hi.max(b);
    }
    Some((lo, hi))
}

struct QueryEnv<'a> {
    rs: &'a Ruleset,
    params: &'a Params,
    tree: &'a ShapeTree,
    node: Option<u32>,
    /// User-function calls made so far by this expression.
    steps: u64,
    /// What the derivation reported.
    reports: &'a Reports,
}

impl<'a> Env<'a> for QueryEnv<'a> {
    fn ruleset(&self) -> &'a Ruleset {
        self.rs
    }
    fn call_step(&mut self, call: &Expr, func: &str) -> Result<(), Diagnostic> {
        self.steps += 1;
        if self.steps > expr::DEFAULT_MAX_STEPS {
            return Err(expr::steps_spent(call, func, expr::DEFAULT_MAX_STEPS, "in a test: "));
        }
        Ok(())
    }
    fn lookup(&mut self, e: &Expr) -> Result<Value, Diagnostic> {
        let tree = self.tree;
        Ok(match &e.kind {
            ExprKind::Attr(i) => self.params.attrs[*i as usize].clone(),
            ExprKind::ConstRef(i) => self.params.consts[*i as usize].clone(),
            ExprKind::Query(q) => match q {
                Query::Count(s) => Value::Num(select(tree, tree.symbols.name(*s)).len() as f64),
                Query::Exists(s) => Value::Bool(!select(tree, tree.symbols.name(*s)).is_empty()),
                Query::BBox(s, part, axis) => {
                    let name = tree.symbols.name(*s);
                    let Some((lo, hi)) = bbox(tree, name) else {
                        return Err(Diagnostic::error(
                            Code::EmptyQuery,
                            e.span,
                            format!("no shape `{name}` was derived, so it has no bounding box"),
                        ));
                    };
                    let v = match part {
                        BoxPart::Min => lo,
                        BoxPart::Max => hi,
                        BoxPart::Size => hi - lo,
                        BoxPart::Center => (lo + hi) * 0.5,
                    };
                    Value::Num(v[*axis] as f64)
                }
                Query::Report(name, part) => {
                    let name = match expr::eval(name, self, &[], 0)? {
                        Value::Str(s) => s,
                        other => {
                            return Err(Diagnostic::error(
                                Code::Type,
                                name.span,
                                format!("a report's name must be a string, found {other}"),
                            ))
                        }
                    };
                    match (self.reports.0.get(&*name), part) {
                        (Some(s), _) => Value::Num(s.part(*part)),
                        (None, Part::Count | Part::Sum) => Value::Num(0.0),
                        (None, _) => {
                            return Err(Diagnostic::error(
                                Code::EmptyQuery,
                                e.span,
                                format!("nothing was reported as \"{name}\", so it has no mean, min or max"),
                            )
                            .with_help("its count and sum are 0; `report(name, value)` records a value"))
                        }
                    }
                }
                Query::All(s, pred) | Query::Any(s, pred) => {
                    let all = matches!(q, Query::All(..));
                    let ids = select(tree, tree.symbols.name(*s));
                    let mut result = all;
                    for id in ids {
                        let mut env = QueryEnv { node: Some(id), ..*self };
                        let v = expr::eval(pred, &mut env, &[], 0);
                        self.steps = env.steps;
                        let ok = match v? {
                            Value::Bool(b) => b,
                            other => {
                                return Err(Diagnostic::error(
                                    Code::Type,
                                    pred.span,
                                    format!("a predicate must be true or false, found {other}"),
                                ))
                            }
                        };
                        if ok != all {
                            result = !all;
                            break;
                        }
                    }
                    Value::Bool(result)
                }
            },
            ExprKind::Scope(f) if self.node.is_some() => {
                let n = &tree.nodes[self.node.unwrap_or(0) as usize];
                let s = n.scope;
                Value::Num(crate::eval::query::scope_field(&s, *f))
            }
            ExprKind::ShapeLabel | ExprKind::ShapeMaterial | ExprKind::ShapeDepth | ExprKind::ShapeGeometry
                if self.node.is_some() =>
            {
                let id = self.node.unwrap_or(0);
                let n = &tree.nodes[id as usize];
                match e.kind {
                    ExprKind::ShapeLabel => Value::Str(tree.label(id).unwrap_or("").into()),
                    ExprKind::ShapeDepth => Value::Num(n.depth as f64),
                    ExprKind::ShapeGeometry => Value::Str(geometry_name(&n.geom).into()),
                    _ => {
                        let l = &tree.looks[n.look as usize];
                        let name = l.texture.map(|(k, _)| k.name()).unwrap_or("");
                        Value::Str(name.into())
                    }
                }
            }
            _ => {
                return Err(Diagnostic::error(
                    Code::NotHere,
                    e.span,
                    "this name has no value in a test outside a predicate",
                ))
            }
        })
    }
}

/// The start shape of a test's `on …` clause.
fn start_shape(rs: &Ruleset, params: &Params, on: &eval::ir::StartShape) -> Result<StartShape, Diagnostic> {
    use crate::lang::names::StartKind;
    let args = &on.args;
    let mut env =
        QueryEnv { rs, params, tree: &ShapeTree::default(), node: None, steps: 0, reports: &Reports::default() };
    let mut nums = Vec::new();
    for a in args {
        let v = expr::num(a, &mut env, &[], 0)?;
        if !(v.is_finite() && v >= 0.0) {
            return Err(Diagnostic::error(Code::NegativeSize, a.span, "a start shape's sizes must be numbers ≥ 0"));
        }
        if !(v as f32).is_finite() {
            return Err(Diagnostic::error(
                Code::NonFinite,
                a.span,
                "this size is beyond what a model can hold (±3.4e38)",
            ));
        }
        nums.push(v as f32);
    }
    Ok(match on.kind {
        StartKind::Box => StartShape::Box(Vec3::new(nums[0], nums[1], nums[2])),
        StartKind::Rect => StartShape::Rect(nums[0], nums[1]),
        StartKind::Ngon => {
            // The same limit as `ngon` in a rule: a start shape is a footprint too.
            let max = crate::eval::ops::MAX_SIDES;
            if !(3.0..=max as f32).contains(&nums[0]) || nums[0].fract() != 0.0 {
                return Err(Diagnostic::error(
                    Code::StartShape,
                    args[0].span,
                    format!("an ngon needs a whole number of sides from 3 to {max}, got {}", nums[0]),
                ));
            }
            StartShape::Ngon(nums[0] as usize, nums[1])
        }
        StartKind::Circle => StartShape::Circle(nums[0]),
        StartKind::Face => StartShape::Face(nums[0], nums[1]),
    })
}

/// The kind of a shape's geometry as test predicates see it.
pub fn geometry_name(g: &crate::eval::Geom) -> String {
    use crate::eval::Geom;
    match g {
        Geom::None => "none".into(),
        Geom::Poly { .. } => "polygon".into(),
        Geom::Prism { top, .. } if *top != 1.0 => "taper".into(),
        Geom::Prism { .. } => "prism".into(),
        Geom::Cuboid => "box".into(),
        Geom::Cylinder => "cylinder".into(),
        Geom::Sphere => "sphere".into(),
        Geom::Roof { kind, .. } => kind.name().into(),
        Geom::Dome { profile, .. } => format!("dome:{}", profile.name()),
        Geom::Revolve { .. } => "revolve".into(),
        Geom::Arch { kind, .. } => format!("arch:{}", kind.name()),
        Geom::Asset(..) => "asset".into(),
    }
}

fn failure(span: Span, msg: String) -> Diagnostic {
    Diagnostic::error(Code::TestFailed, span, msg)
}

/// Runs every test block of a ruleset whose name contains `filter`.
pub fn run_tests(rs: &Ruleset, filter: Option<&str>) -> Vec<TestResult> {
    let mut out = Vec::new();
    for t in &rs.tests {
        if let Some(f) = filter {
            if !t.name.contains(f) {
                continue;
            }
        }
        out.push(TestResult { name: t.name.clone(), failures: run_one(rs, t) });
    }
    out
}

/// The attr values a test runs with, and the tree it derives.
fn set_up_and_derive(rs: &Ruleset, t: &eval::ir::Test) -> Result<(Params, ShapeTree), Vec<Diagnostic>> {
    let base = Overrides { preset: t.preset.clone(), ..Overrides::default() };
    let defaults = eval::resolve(rs, &base)?;
    let mut env = QueryEnv {
        rs,
        params: &defaults,
        tree: &ShapeTree::default(),
        node: None,
        steps: 0,
        reports: &Reports::default(),
    };
    let mut values = Vec::new();
    for (i, e) in &t.sets {
        let v = expr::eval(e, &mut env, &[], 0).map_err(|d| vec![d])?;
        // Checked here, not in `resolve`, to point at the value that is wrong.
        let v = eval::params::check_attr_value(rs, *i as usize, v).map_err(|msg| {
            vec![Diagnostic::error(Code::BadValue, e.span, format!("`{}` {msg}", rs.attrs[*i as usize].name))
                .with_label("set here")]
        })?;
        values.push((*i, v));
    }
    let params = eval::resolve(rs, &Overrides { values, ..base }).map_err(|mut d| {
        for x in d.iter_mut() {
            x.span = x.span.or(Some(t.span));
        }
        d
    })?;
    let mut opts = DeriveOptions::default();
    let mut env = QueryEnv {
        rs,
        params: &params,
        tree: &ShapeTree::default(),
        node: None,
        steps: 0,
        reports: &Reports::default(),
    };
    if let Some(s) = &t.seed {
        opts.seed = expr::num(s, &mut env, &[], 0).map_err(|d| vec![d])? as u64;
    }
    if let Some((rule, args, on)) = &t.start {
        let mut vals = Vec::new();
        for a in args {
            vals.push(expr::eval(a, &mut env, &[], 0).map_err(|d| vec![d])?);
        }
        opts.start = Some((*rule, vals));
        if let Some(on) = on {
            opts.start_shape = Some(start_shape(rs, &params, on).map_err(|d| vec![d])?);
        }
    }
    let tree = eval::derive(rs, &params, &opts)?.tree;
    Ok((params, tree))
}

fn run_one(rs: &Ruleset, t: &eval::ir::Test) -> Vec<Diagnostic> {
    let expected = t.expects.iter().find_map(|e| match e {
        TestExpect::Error(text, span) => Some((text.as_str(), *span)),
        _ => None,
    });
    // Whatever goes wrong before the expectations — the test's own `set` values, its
    // seed, its start, the derivation — is this test's error, which `expect error`
    // may catch; the other tests run regardless.
    let (params, tree) = match (set_up_and_derive(rs, t), expected) {
        (Ok(done), None) => done,
        (Ok(_), Some((text, span))) => {
            return vec![failure(span, format!("expected the derivation to fail with \"{text}\", but it succeeded"))]
        }
        (Err(errs), None) => return errs,
        (Err(errs), Some((text, span))) => {
            let matches = |e: &Diagnostic| {
                e.code.name() == text || e.message.contains(text) || e.help.as_deref().unwrap_or("").contains(text)
            };
            if errs.iter().any(matches) {
                return Vec::new();
            }
            let got: Vec<&str> = errs.iter().map(|e| e.message.as_str()).collect();
            return vec![failure(span, format!("expected an error containing \"{text}\", got: {}", got.join("; ")))];
        }
    };
    let mut failures = Vec::new();
    let reports = crate::eval::reporting::collect(&tree);
    let mut env = QueryEnv { rs, params: &params, tree: &tree, node: None, steps: 0, reports: &reports };
    for e in &t.expects {
        match e {
            TestExpect::Error(..) => {}
            TestExpect::Cond(c, span) => match expr::eval(c, &mut env, &[], 0) {
                Ok(Value::Bool(true)) => {}
                Ok(Value::Bool(false)) => {
                    let detail = explain(c, &mut env);
                    failures.push(failure(*span, format!("expectation failed{detail}")).with_label("this is false"));
                }
                Ok(other) => failures.push(failure(*span, format!("an expect needs true or false, found {other}"))),
                Err(d) => failures.push(d),
            },
            TestExpect::Approx(a, b, tol, span) => {
                let r = (|| {
                    Ok::<_, Diagnostic>((
                        expr::num(a, &mut env, &[], 0)?,
                        expr::num(b, &mut env, &[], 0)?,
                        expr::num(tol, &mut env, &[], 0)?,
                    ))
                })();
                match r {
                    Ok((x, y, t)) if (x - y).abs() <= t => {}
                    Ok((x, y, t)) => failures.push(
                        failure(
                            *span,
                            format!(
                                "expected {} ≈ {} within {}, but they differ by {}",
                                fmt(x),
                                fmt(y),
                                fmt(t),
                                fmt((x - y).abs())
                            ),
                        )
                        .with_label(format!("left: {}, right: {}", fmt(x), fmt(y))),
                    ),
                    Err(d) => failures.push(d),
                }
            }
        }
    }
    failures
}

fn fmt(v: f64) -> String {
    eval::value::fmt_num(v)
}

/// For a failed comparison, the values on both sides.
fn explain(c: &Expr, env: &mut QueryEnv) -> String {
    if let ExprKind::Bin(op, a, b) = &c.kind {
        use crate::ast::BinOp::*;
        if matches!(op, Eq | Ne | Lt | Le | Gt | Ge) {
            if let (Ok(x), Ok(y)) = (expr::eval(a, env, &[], 0), expr::eval(b, env, &[], 0)) {
                return format!(": left side is {x}, right side is {y} (`{}`)", op.symbol());
            }
        }
    }
    String::new()
}

/// Compiles rule text, applies `--set`-style overrides (`("size", "12")`) and derives
/// it with seed 0 — the one-call API for testing rules from `cargo test`. Errors come
/// back rendered as plain text.
pub fn derive_snippet(source: &str, sets: &[(&str, &str)]) -> Result<ShapeTree, String> {
    let render = |sources: &crate::span::SourceMap, diags: &[Diagnostic]| -> String {
        diags.iter().map(|d| crate::diag::render(d, sources, crate::diag::Style::Plain)).collect()
    };
    let c = crate::driver::compile_str("<snippet>", source, std::path::Path::new("."))
        .map_err(|f| render(&f.sources, &f.diagnostics))?;
    let ov =
        Overrides { sets: sets.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect(), ..Overrides::default() };
    let params = c.params(&ov).map_err(|f| render(&f.sources, &f.diagnostics))?;
    let d = c.derive(&params, &DeriveOptions::default()).map_err(|f| render(&f.sources, &f.diagnostics))?;
    Ok(d.tree)
}
