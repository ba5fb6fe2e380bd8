//! The interpreter core: runs a rule's body on a shape — case and stochastic choices,
//! statements, `[ ]` copies, successors and operations — and evaluates expressions in a
//! shape's context. It implements the operations' context ([`ops::Ctx`]) for the
//! [`Deriver`]; which work item runs when, on which thread, and how the budgets are
//! shared is the scheduler's ([`super::exec`]), never this file's or the operations'.

use super::compile::Ruleset;
use super::exec::Deriver;
use super::expr::{self, Env};
use super::ir::*;
use super::ops::{self, Ctx, Frame, State};
use super::tree::*;
use super::Value;
use crate::diag::Diagnostic;
use crate::geom::Polygon;
use crate::lang::codes::Code;
use crate::span::Span;

impl<'r> Deriver<'r> {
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
                                Code::Type,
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
                            Code::Weight,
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
                    return Err(Diagnostic::error(Code::Weight, *span, "stochastic weights add up to more than 100 %"));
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
                    if ops::run(self, op, st, fr)? {
                        consumed = true;
                    }
                }
            }
        }
        Ok(consumed)
    }

    /// Evaluates an expression in the context of a shape.
    pub(super) fn eval(&mut self, e: &Expr, st: &State, fr: &Frame) -> Result<Value, Diagnostic> {
        let mut env = ShapeEnv { d: self, st, fr };
        expr::eval(e, &mut env, fr.args, 0)
    }

    /// Evaluates to a number.
    #[inline]
    pub(super) fn num(&mut self, e: &Expr, st: &State, fr: &Frame) -> Result<f64, Diagnostic> {
        // Split sizes are mostly literals and attrs: no environment for those.
        match &e.kind {
            ExprKind::Const(Value::Num(n)) => return Ok(*n),
            ExprKind::Attr(i) => {
                if let Value::Num(n) = self.params.attrs[*i as usize] {
                    return Ok(n);
                }
            }
            _ => {}
        }
        let mut env = ShapeEnv { d: self, st, fr };
        expr::num(e, &mut env, fr.args, 0)
    }

    /// The answer to an occlusion query on the shape in `st`: false in a first pass (no
    /// occluders yet). Each occluder tested costs steps of the step budget.
    fn occlusion(
        &mut self,
        q: crate::lang::ops::Occlusion,
        label: Option<&str>,
        st: &State,
        call: &Expr,
    ) -> Result<bool, Diagnostic> {
        let Some(occ) = self.occluders else { return Ok(false) };
        let name = crate::lang::ops::OCCLUSION_QUERIES.iter().find(|(_, o)| *o == q).map_or("", |(n, _)| n);
        let (tree, twin) = (std::mem::take(&mut self.tree), self.twin);
        let mut charge = |n: u64| -> Result<(), Diagnostic> {
            for _ in 0..n {
                if self.steps_left == 0 {
                    self.refill_steps(call, name)?;
                }
                self.steps_left -= 1;
            }
            Ok(())
        };
        let r = occ.query(&tree, (&st.geom, &st.scope), twin, (q, label), call.span, &mut charge);
        self.tree = tree;
        r
    }

    /// Interns a look.
    pub(super) fn look_id(&mut self, look: Look) -> u32 {
        let key = look.key();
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
    fn call_step(&mut self, call: &Expr, func: &str) -> Result<(), Diagnostic> {
        if self.d.steps_left == 0 {
            self.d.refill_steps(call, func)?;
        }
        self.d.steps_left -= 1;
        Ok(())
    }
    fn lookup(&mut self, e: &Expr) -> Result<Value, Diagnostic> {
        Ok(match &e.kind {
            ExprKind::Attr(i) => self.d.params.attrs[*i as usize].clone(),
            ExprKind::ConstRef(i) => self.d.params.consts[*i as usize].clone(),
            ExprKind::Index => Value::Num(self.fr.index),
            ExprKind::Count => Value::Num(self.fr.count),
            ExprKind::Angle => Value::Num(self.fr.angle),
            ExprKind::Scope(f) => Value::Num(super::query::scope_field(&self.st.scope, *f)),
            ExprKind::Geometry(q, sel) => {
                let v = super::query::geometry(&self.d.tree, &self.st.geom, self.st.scope.size, *q, *sel)
                    .map_err(|m| Diagnostic::error(Code::Operation, e.span, m))?;
                if q.is_bool() {
                    Value::Bool(v != 0.0)
                } else {
                    Value::Num(v)
                }
            }
            ExprKind::Occlusion(q, label) => {
                let label = match label {
                    None => None,
                    Some(l) => match expr::eval(l, self, self.fr.args, 0)? {
                        Value::Str(s) => Some(s),
                        other => {
                            let m = format!("an occlusion query's label must be a string, found {other}");
                            return Err(Diagnostic::error(Code::Type, l.span, m));
                        }
                    },
                };
                Value::Bool(self.d.occlusion(*q, label.as_deref(), self.st, e)?)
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
                return Err(Diagnostic::error(Code::NotHere, e.span, "this can only be used inside a test"));
            }
        })
    }
}

impl<'r> Ctx<'r> for Deriver<'r> {
    fn ruleset(&self) -> &'r Ruleset {
        self.rs
    }
    fn tree(&self) -> &ShapeTree {
        &self.tree
    }
    #[inline]
    fn eval(&mut self, e: &Expr, st: &State, fr: &Frame) -> Result<Value, Diagnostic> {
        Deriver::eval(self, e, st, fr)
    }
    #[inline]
    fn num(&mut self, e: &Expr, st: &State, fr: &Frame) -> Result<f64, Diagnostic> {
        Deriver::num(self, e, st, fr)
    }
    fn add_poly(&mut self, p: Polygon) -> PolyId {
        self.extra_bytes += 8 * (p.outer.len() + p.holes.iter().map(Vec::len).sum::<usize>());
        self.tree.polys.push(p);
        (self.tree.polys.len() - 1) as u32
    }
    fn add_profile(&mut self, profile: Vec<(f32, f32)>) -> u32 {
        self.tree.profiles.push(profile);
        (self.tree.profiles.len() - 1) as u32
    }
    fn asset_id(&mut self, full: std::path::PathBuf) -> u32 {
        let id = match self.tree.assets.iter().position(|p| *p == full) {
            Some(i) => i,
            None => {
                self.tree.assets.push(full);
                self.tree.assets.len() - 1
            }
        };
        id as u32
    }
    fn look_id(&mut self, look: Look) -> u32 {
        Deriver::look_id(self, look)
    }
    fn intern_label(&mut self, name: &str, span: Span) -> Result<u32, Diagnostic> {
        Deriver::intern_label(self, name, span)
    }
    fn print(&mut self, line: String, span: Span) -> Result<(), Diagnostic> {
        Deriver::print_line(self, line, span)
    }
    fn report(&mut self, name: std::sync::Arc<str>, value: f64, span: Span) -> Result<(), Diagnostic> {
        // The name is shared with the expression that made it; the entry is what is held.
        self.note_bytes(std::mem::size_of::<Reported>(), span)?;
        self.tree.reports.push(Reported { node: self.current, name, value });
        Ok(())
    }
    fn warn(&mut self, d: Diagnostic) {
        Deriver::warn(self, d)
    }
    fn scratch(&mut self) -> ops::split::Scratch<'r> {
        self.scratch.pop().unwrap_or_default()
    }
    fn recycle(&mut self, sc: ops::split::Scratch<'r>) {
        if sc.worth_keeping() {
            self.scratch.push(sc);
        }
    }
    fn look_memo(&mut self, from: u32, op: &'r Op) -> Option<u32> {
        self.look_memo.get(&(from, op as *const Op as usize)).copied()
    }
    fn set_look_memo(&mut self, from: u32, op: &'r Op, to: u32) {
        self.look_memo.insert((from, op as *const Op as usize), to);
    }
    fn work(&mut self, n: u64, span: Span) -> Result<(), Diagnostic> {
        Deriver::work(self, n, span)
    }
    fn piece(&mut self, body: &'r Body, mut st: State, fr: Frame, span: Span) -> Result<(), Diagnostic> {
        self.work(1, span)?;
        let fr2 = Frame { prev: st.scope, own: false, ..fr };
        if !self.body(body, &mut st, fr2)? {
            self.emit(&st, Target::Terminal(fr.rule_sym), Vec::new(), span)?;
        }
        Ok(())
    }
}
