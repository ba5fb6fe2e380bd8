//! Attribute values for one derivation: defaults, then a preset, then `--set`
//! overrides, each checked against the attr's type, `@Range` and `@Enum`; then
//! constants. All are global (they cannot read the shape).

use super::compile::Ruleset;
use super::expr::{steps_spent, DEFAULT_MAX_STEPS};
use super::ir::{Expr, ExprKind};
use super::Value;
use crate::diag::{nearest, Diagnostic};
use crate::lang::codes::Code;
use std::sync::Arc;

/// The values of every attr and const for one derivation.
#[derive(Debug, Clone, Default)]
pub struct Params {
    /// One value per attr of the ruleset.
    pub attrs: Vec<Value>,
    /// One value per const.
    pub consts: Vec<Value>,
}

/// What the user asked for on the command line (or a test's `set`).
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `--preset NAME`
    pub preset: Option<String>,
    /// `--set name=value`, as written.
    pub sets: Vec<(String, String)>,
    /// Already-typed overrides (from test blocks): attr index and value.
    pub values: Vec<(u32, Value)>,
}

#[derive(Clone)]
enum Slot {
    Todo,
    Busy,
    Done(Value),
    /// Its value is an error: reported again to every reader rather than recomputed.
    Failed(Box<Diagnostic>),
}

/// Evaluates attr and const values in dependency order.
pub fn resolve(rs: &Ruleset, ov: &Overrides) -> Result<Params, Vec<Diagnostic>> {
    let mut errors = Vec::new();
    let mut fixed: Vec<Option<Value>> = vec![None; rs.attrs.len()];
    preset_values(rs, ov, &mut fixed, &mut errors);
    set_values(rs, ov, &mut fixed, &mut errors);
    for (i, v) in &ov.values {
        match check_value(rs, *i as usize, v.clone()) {
            Ok(v) => fixed[*i as usize] = Some(v),
            Err(msg) => {
                errors.push(Diagnostic::global(Code::BadValue, format!("`{}` {msg}", rs.attrs[*i as usize].name)))
            }
        }
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let mut ev = Globals::new(rs, &fixed);
    let mut attrs = Vec::with_capacity(rs.attrs.len());
    for i in 0..rs.attrs.len() {
        match ev.attr(i) {
            Ok(v) => attrs.push(v),
            Err(d) => errors.push(d),
        }
    }
    let mut consts = Vec::with_capacity(rs.consts.len());
    for i in 0..rs.consts.len() {
        match ev.konst(i) {
            Ok(v) => consts.push(v),
            Err(d) => errors.push(d),
        }
    }
    if errors.is_empty() {
        Ok(Params { attrs, consts })
    } else {
        // A failed value is reported once, not once per reader.
        let mut seen = std::collections::HashSet::new();
        errors.retain(|d| seen.insert((d.code, d.span.map(|s| (s.file, s.start, s.end)), d.message.clone())));
        Err(errors)
    }
}

/// Fixes the attrs the chosen preset sets (expressions over the defaults).
fn preset_values(rs: &Ruleset, ov: &Overrides, fixed: &mut [Option<Value>], errors: &mut Vec<Diagnostic>) {
    let mut pending: Vec<(u32, &Expr)> = Vec::new();
    if let Some(name) = &ov.preset {
        match rs.presets.iter().find(|p| &p.name == name) {
            Some(p) => pending.extend(p.assigns.iter().map(|(i, e)| (*i, e))),
            None => {
                let names: Vec<&str> = rs.presets.iter().map(|p| p.name.as_str()).collect();
                let help = match nearest(name, names.iter().copied(), 3) {
                    Some(n) => format!("did you mean `{n}`?"),
                    None if names.is_empty() => "this file defines no presets".into(),
                    None => format!("presets: {}", names.join(", ")),
                };
                errors
                    .push(Diagnostic::global(Code::UnknownPreset, format!("unknown preset `{name}`")).with_help(help));
            }
        }
    }
    let mut ev = Globals::new(rs, fixed);
    // Preset values are expressions over defaults.
    let mut preset_vals = Vec::new();
    for (i, e) in pending {
        match ev.expr(e) {
            Ok(v) => preset_vals.push((i, v, e.span)),
            Err(d) => errors.push(d),
        }
    }
    for (i, v, span) in preset_vals {
        match check_value(rs, i as usize, v) {
            Ok(v) => fixed[i as usize] = Some(v),
            Err(msg) => {
                let a = &rs.attrs[i as usize];
                errors.push(Diagnostic::error(Code::BadValue, span, format!("preset sets `{}` {msg}", a.name)))
            }
        }
    }
}

/// Fixes the attrs given with `--set name=value`, parsed as the default's type.
fn set_values(rs: &Ruleset, ov: &Overrides, fixed: &mut [Option<Value>], errors: &mut Vec<Diagnostic>) {
    for (name, text) in &ov.sets {
        let Some(i) = rs.attr_index(name) else {
            let help = nearest(name, rs.attrs.iter().map(|a| a.name.as_str()), 3)
                .map(|n| format!("did you mean `{n}`?"))
                .unwrap_or_else(|| "run `fnt params FILE` to list the attrs".into());
            errors.push(Diagnostic::global(Code::UnknownAttr, format!("--set: unknown attr `{name}`")).with_help(help));
            continue;
        };
        let v = match parse_as(&default_type(rs, i, fixed), text) {
            Ok(v) => v,
            Err(msg) => {
                errors.push(Diagnostic::global(Code::BadValue, format!("--set {name}={text}: {msg}")));
                continue;
            }
        };
        match check_value(rs, i, v) {
            Ok(v) => fixed[i] = Some(v),
            Err(msg) => errors.push(
                Diagnostic::global(Code::BadValue, format!("--set {name}={text}: `{name}` {msg}"))
                    .with_help_opt(allowed(rs, i)),
            ),
        }
    }
}

fn default_type(rs: &Ruleset, i: usize, fixed: &[Option<Value>]) -> Value {
    let mut ev = Globals::new(rs, fixed);
    ev.attr(i).unwrap_or(Value::Num(0.0))
}

fn allowed(rs: &Ruleset, i: usize) -> Option<String> {
    let a = &rs.attrs[i];
    if let Some(vals) = &a.enum_values {
        let list: Vec<String> = vals.iter().map(|v| v.to_string()).collect();
        return Some(format!("allowed values: {}", list.join(", ")));
    }
    a.range.map(|(lo, hi)| format!("allowed range: {} to {}", super::value::fmt_num(lo), super::value::fmt_num(hi)))
}

/// Parses a `--set` value as the same type as the attr's default.
fn parse_as(like: &Value, text: &str) -> Result<Value, String> {
    match like {
        Value::Num(_) => text
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|n| n.is_finite())
            .ok_or_else(|| format!("expected a number, got `{text}`"))
            .and_then(|n| {
                // A model holds f32: a larger value would become infinite in it.
                if (n as f32).is_finite() {
                    Ok(Value::Num(n))
                } else {
                    Err(format!("{text} is beyond what a model can hold (±3.4e38)"))
                }
            }),
        Value::Bool(_) => match text.trim() {
            "true" => Ok(Value::Bool(true)),
            "false" => Ok(Value::Bool(false)),
            _ => Err(format!("expected true or false, got `{text}`")),
        },
        Value::Str(_) => {
            let t = text.trim();
            let t = t.strip_prefix('"').and_then(|t| t.strip_suffix('"')).unwrap_or(t);
            Ok(Value::Str(Arc::from(t)))
        }
    }
}

/// Checks a value against the `@Range` / `@Enum` of attr `i`; the error completes a
/// sentence about the attr ("must be within 1 to 10, got 12").
pub fn check_attr_value(rs: &Ruleset, i: usize, v: Value) -> Result<Value, String> {
    check_value(rs, i, v)
}

/// Checks a value against an attr's `@Range` / `@Enum`.
fn check_value(rs: &Ruleset, i: usize, v: Value) -> Result<Value, String> {
    let a = &rs.attrs[i];
    if let Some((lo, hi)) = a.range {
        match v.as_num() {
            Some(n) if n >= lo && n <= hi => {}
            Some(n) => {
                return Err(format!(
                    "must be within {} to {}, got {}",
                    super::value::fmt_num(lo),
                    super::value::fmt_num(hi),
                    super::value::fmt_num(n)
                ))
            }
            None => return Err(format!("must be a number, got {}", v.type_name())),
        }
    }
    if let Some(vals) = &a.enum_values {
        if !vals.contains(&v) {
            let list: Vec<String> = vals.iter().map(|v| v.to_string()).collect();
            // Membership is exact: `0.1 + 0.2` is not `0.3`, though both print as 0.3.
            let got = match &v {
                Value::Num(n) if list.contains(&v.to_string()) => format!("{n:?} (not exactly {v})"),
                _ => v.to_string(),
            };
            return Err(format!("must be one of {}, got {got}", list.join(", ")));
        }
    }
    Ok(v)
}

struct Globals<'a> {
    rs: &'a Ruleset,
    attrs: Vec<Slot>,
    consts: Vec<Slot>,
    fixed: &'a [Option<Value>],
    /// User-function calls made so far.
    steps: u64,
}

/// A global definition, for ordering: an attr, a const or a user function.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
enum Global {
    Attr(u32),
    Const(u32),
    Func(u32),
}

impl<'a> Globals<'a> {
    /// Evaluates every attr and const once, each after the ones it reads (found on an
    /// explicit stack), so that reading one later recurses at most one definition deep:
    /// a chain of 8 000 attrs must not overflow the stack. Where a cycle closes, the
    /// definition it returns to is marked busy first and so reported as depending on
    /// itself, as the recursive reading would report it.
    fn new(rs: &'a Ruleset, fixed: &'a [Option<Value>]) -> Globals<'a> {
        let mut g = Globals {
            rs,
            attrs: vec![Slot::Todo; rs.attrs.len()],
            consts: vec![Slot::Todo; rs.consts.len()],
            fixed,
            steps: 0,
        };
        let (order, heads) = dependency_order(rs);
        for &h in &heads {
            match h {
                Global::Attr(i) => g.attrs[i as usize] = Slot::Busy,
                Global::Const(i) => g.consts[i as usize] = Slot::Busy,
                Global::Func(_) => {}
            }
        }
        for d in order {
            match d {
                Global::Attr(i) => {
                    if heads.contains(&d) {
                        g.attrs[i as usize] = Slot::Todo;
                    }
                    let _ = g.attr(i as usize);
                }
                Global::Const(i) => {
                    if heads.contains(&d) {
                        g.consts[i as usize] = Slot::Todo;
                    }
                    let _ = g.konst(i as usize);
                }
                Global::Func(_) => {}
            }
        }
        g
    }

    fn attr(&mut self, i: usize) -> Result<Value, Diagnostic> {
        if let Some(v) = &self.fixed[i] {
            return Ok(v.clone());
        }
        match &self.attrs[i] {
            Slot::Done(v) => return Ok(v.clone()),
            Slot::Failed(d) => return Err((**d).clone()),
            Slot::Busy => {
                let a = &self.rs.attrs[i];
                return Err(Diagnostic::error(Code::Cycle, a.span, format!("attr `{}` depends on itself", a.name)));
            }
            Slot::Todo => {}
        }
        self.attrs[i] = Slot::Busy;
        let v = self.expr(&self.rs.attrs[i].default);
        self.attrs[i] = match &v {
            Ok(v) => Slot::Done(v.clone()),
            Err(d) => Slot::Failed(Box::new(d.clone())),
        };
        v
    }
    fn konst(&mut self, i: usize) -> Result<Value, Diagnostic> {
        match &self.consts[i] {
            Slot::Done(v) => return Ok(v.clone()),
            Slot::Failed(d) => return Err((**d).clone()),
            Slot::Busy => {
                let c = &self.rs.consts[i];
                return Err(Diagnostic::error(Code::Cycle, c.span, format!("const `{}` depends on itself", c.name)));
            }
            Slot::Todo => {}
        }
        self.consts[i] = Slot::Busy;
        let v = self.expr(&self.rs.consts[i].value);
        self.consts[i] = match &v {
            Ok(v) => Slot::Done(v.clone()),
            Err(d) => Slot::Failed(Box::new(d.clone())),
        };
        v
    }
    fn expr(&mut self, e: &Expr) -> Result<Value, Diagnostic> {
        super::expr::eval(e, self, &[], 0)
    }
}

impl<'a> super::expr::Env<'a> for Globals<'a> {
    fn ruleset(&self) -> &'a Ruleset {
        self.rs
    }
    fn call_step(&mut self, call: &Expr, func: &str) -> Result<(), Diagnostic> {
        self.steps += 1;
        if self.steps > DEFAULT_MAX_STEPS {
            return Err(steps_spent(call, func, DEFAULT_MAX_STEPS, "in the values of attrs and consts: "));
        }
        Ok(())
    }
    fn lookup(&mut self, e: &Expr) -> Result<Value, Diagnostic> {
        match &e.kind {
            ExprKind::Attr(i) => self.attr(*i as usize),
            ExprKind::ConstRef(i) => self.konst(*i as usize),
            _ => Err(Diagnostic::error(
                Code::NotGlobal,
                e.span,
                "attrs and consts cannot read the shape (scope, index, rand, …)",
            )
            .with_help("compute it in a rule or a rule parameter; a test can fix a value with `set`")),
        }
    }
}

/// Every attr and const after the definitions it reads (through functions too), and the
/// definitions where a cycle closes, by the walk the checker uses too.
fn dependency_order(rs: &Ruleset) -> (Vec<Global>, std::collections::HashSet<Global>) {
    let names_in = |g: Global| {
        let mut out = Vec::new();
        let e = match g {
            Global::Attr(i) => &rs.attrs[i as usize].default,
            Global::Const(i) => &rs.consts[i as usize].value,
            Global::Func(i) => &rs.funcs[i as usize].body,
        };
        refs(e, &mut out);
        out
    };
    let index = |g: Global| match g {
        Global::Attr(i) => i as usize,
        Global::Const(i) => rs.attrs.len() + i as usize,
        Global::Func(i) => rs.attrs.len() + rs.consts.len() + i as usize,
    };
    let roots = (0..rs.attrs.len() as u32).map(Global::Attr).chain((0..rs.consts.len() as u32).map(Global::Const));
    let len = rs.attrs.len() + rs.consts.len() + rs.funcs.len();
    let walk = crate::lang::order::post_order(roots, len, index, names_in);
    (walk.order, walk.heads.into_iter().collect())
}

/// The attrs, consts and functions an expression names. Recursive over the expression
/// only, whose nesting the parser bounds.
fn refs(e: &Expr, out: &mut Vec<Global>) {
    match &e.kind {
        ExprKind::Attr(i) => out.push(Global::Attr(*i)),
        ExprKind::ConstRef(i) => out.push(Global::Const(*i)),
        ExprKind::User(f, args) => {
            out.push(Global::Func(*f));
            args.iter().for_each(|a| refs(a, out));
        }
        ExprKind::Call(_, args) => args.iter().for_each(|a| refs(a, out)),
        ExprKind::Neg(x) | ExprKind::Not(x) | ExprKind::Rel(x) => refs(x, out),
        ExprKind::Bin(_, a, b) => {
            refs(a, out);
            refs(b, out);
        }
        ExprKind::Case(branches, otherwise) => {
            for (c, v) in branches {
                refs(c, out);
                refs(v, out);
            }
            refs(otherwise, out);
        }
        _ => {}
    }
}
