//! Expression evaluation, shared by global values (attrs, consts), rule bodies and
//! test queries. What a name means is asked of an [`Env`]; arithmetic, built-ins and
//! user functions are the same everywhere. Errors carry the span that caused them.

use super::compile::Ruleset;
use super::ir::{Builtin, Expr, ExprKind};
use super::Value;
use crate::ast::BinOp;
use crate::diag::Diagnostic;
use crate::lang::builtins::{self, arith, num_eq, DivZero, Scalar};
use crate::lang::codes::Code;
use std::sync::Arc;

/// Deepest user-function recursion before it is reported as a runaway.
pub const MAX_CALL_DEPTH: u32 = 200;

/// Where an expression's names get their values.
pub trait Env<'r> {
    /// The ruleset (for user functions).
    fn ruleset(&self) -> &'r Ruleset;
    /// The value of an attr, const, index/count/angle, scope field, `rand`, or query.
    fn lookup(&mut self, e: &Expr) -> Result<Value, Diagnostic>;
    /// Counts one call of user function `func` (at `call`) against the evaluation-step
    /// budget; the budget error once it is spent. Every loop in an expression goes
    /// through a user function (recursion), so counting calls bounds the time.
    fn call_step(&mut self, call: &Expr, func: &str) -> Result<(), Diagnostic>;
}

/// Most user-function calls a derivation (or the attr and const values, or one test)
/// may make, by default. No shipped model comes near it (see docs/language.md).
pub const DEFAULT_MAX_STEPS: u64 = 2_000_000;

/// The error when the step budget is spent, for every [`Env`].
pub fn steps_spent(call: &Expr, func: &str, max: u64, context: &str) -> Diagnostic {
    Diagnostic::error(
        Code::BudgetSteps,
        call.span,
        format!("evaluation made more than {max} user-function calls (calling `{func}`)"),
    )
    .with_label("while calling this")
    .with_help(format!(
        "{context}a function whose calls grow exponentially (such as `f(n-1) + f(n-1)`) never finishes; \
         raise the limit with --max-steps if this is intended"
    ))
}

/// The longest string an expression may build, in bytes: strings double under `+`, so
/// without it a short recursion asks for any amount of memory.
pub const MAX_STRING_BYTES: usize = 16 << 20;

fn type_err(e: &Expr, want: &str, got: &Value) -> Diagnostic {
    Diagnostic::error(Code::Type, e.span, format!("expected a {want}, found a {}", got.type_name()))
        .with_label(format!("this is {got}"))
}

/// Evaluates to a number or reports a type error at the expression.
pub fn num<'r, E: Env<'r> + ?Sized>(e: &Expr, env: &mut E, params: &[Value], depth: u32) -> Result<f64, Diagnostic> {
    match eval(e, env, params, depth)? {
        Value::Num(n) => Ok(n),
        other => Err(type_err(e, "number", &other)),
    }
}

fn boolean<'r, E: Env<'r> + ?Sized>(e: &Expr, env: &mut E, params: &[Value], depth: u32) -> Result<bool, Diagnostic> {
    match eval(e, env, params, depth)? {
        Value::Bool(b) => Ok(b),
        other => Err(type_err(e, "boolean", &other)),
    }
}

/// Evaluates an expression.
pub fn eval<'r, E: Env<'r> + ?Sized>(e: &Expr, env: &mut E, params: &[Value], depth: u32) -> Result<Value, Diagnostic> {
    Ok(match &e.kind {
        ExprKind::Const(v) => v.clone(),
        ExprKind::Param(i) => params.get(*i as usize).cloned().unwrap_or(Value::Num(0.0)),
        ExprKind::Word(w) => Value::Str(Arc::from(w.name())),
        ExprKind::Cutter(c) => Value::Str(Arc::from(c.name())),
        ExprKind::Neg(x) => Value::Num(-num(x, env, params, depth)?),
        ExprKind::Not(x) => Value::Bool(!boolean(x, env, params, depth)?),
        ExprKind::Rel(x) => eval(x, env, params, depth)?,
        ExprKind::Case(branches, otherwise) => {
            for (c, v) in branches {
                if boolean(c, env, params, depth)? {
                    return eval(v, env, params, depth);
                }
            }
            eval(otherwise, env, params, depth)?
        }
        ExprKind::Bin(op, a, b) => binary(*op, a, b, e, env, params, depth)?,
        ExprKind::Call(Builtin::Rand, _) => env.lookup(e)?,
        ExprKind::Call(f, args) => builtin(*f, args, e, env, params, depth)?,
        ExprKind::User(id, args) => {
            if depth >= MAX_CALL_DEPTH {
                return Err(too_deep(env.ruleset(), *id, e));
            }
            let rs = env.ruleset();
            env.call_step(e, &rs.funcs[*id as usize].name)?;
            let mut vals = Vec::with_capacity(args.len());
            for a in args {
                vals.push(eval(a, env, params, depth)?);
            }
            let body = &env.ruleset().funcs[*id as usize].body;
            eval(body, env, &vals, depth + 1)?
        }
        _ => env.lookup(e)?,
    })
}

/// The error for a call nested [`MAX_CALL_DEPTH`] deep: worded for a recursion when a
/// function that calls itself (directly or through others) leads to the one called,
/// else for a chain of distinct functions calling each other too deep.
fn too_deep(rs: &Ruleset, id: u32, call: &Expr) -> Diagnostic {
    let name = &rs.funcs[id as usize].name;
    let d = Diagnostic::error(
        Code::Recursion,
        call.span,
        format!("user-function calls nested more than {MAX_CALL_DEPTH} deep (calling `{name}`)"),
    );
    if recursion_reaches(rs, id) {
        d.with_label("recursing here")
            .with_help("give the recursion a case that stops it, or shorten the chain of functions calling functions")
    } else {
        d.with_label("the call past the depth limit").with_help(format!(
            "no function here calls itself: this is a chain of more than {MAX_CALL_DEPTH} functions each \
             calling the next, deeper than calls may nest; shorten the chain (compute parts of it in consts \
             or in fewer functions)"
        ))
    }
}

/// Whether some function on a cycle of the call graph calls `target`, directly or not
/// (or `target` is on one itself). The functions that reach `target` are found walking
/// the calls backwards; they hold a cycle exactly when ordering them caller-first leaves
/// some out. Iterative, for chains of any length.
fn recursion_reaches(rs: &Ruleset, target: u32) -> bool {
    let n = rs.funcs.len();
    let mut callers: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut calls: Vec<Vec<u32>> = vec![Vec::new(); n];
    for (f, func) in rs.funcs.iter().enumerate() {
        let mut stack = vec![&func.body];
        while let Some(e) = stack.pop() {
            if let ExprKind::User(g, _) = e.kind {
                calls[f].push(g);
                callers[g as usize].push(f as u32);
            }
            push_children(e, &mut stack);
        }
    }
    // Those that reach the target.
    let mut reach = vec![false; n];
    reach[target as usize] = true;
    let mut todo = vec![target];
    while let Some(f) = todo.pop() {
        for &c in &callers[f as usize] {
            if !std::mem::replace(&mut reach[c as usize], true) {
                todo.push(c);
            }
        }
    }
    // Kahn's ordering of them: each taken once every caller among them is.
    let mut waiting = vec![0usize; n];
    for f in (0..n).filter(|&f| reach[f]) {
        for &g in &calls[f] {
            waiting[g as usize] += 1;
        }
    }
    let mut ready: Vec<u32> = (0..n as u32).filter(|&f| reach[f as usize] && waiting[f as usize] == 0).collect();
    let mut taken = 0;
    while let Some(f) = ready.pop() {
        taken += 1;
        for &g in &calls[f as usize] {
            waiting[g as usize] -= 1;
            if waiting[g as usize] == 0 {
                ready.push(g);
            }
        }
    }
    taken < reach.iter().filter(|&&r| r).count()
}

/// Pushes the sub-expressions of `e` (any that may hold a call).
fn push_children<'e>(e: &'e Expr, out: &mut Vec<&'e Expr>) {
    match &e.kind {
        ExprKind::Call(_, args) | ExprKind::User(_, args) => out.extend(args),
        ExprKind::Neg(x) | ExprKind::Not(x) | ExprKind::Rel(x) => out.push(x),
        ExprKind::Occlusion(_, Some(x)) => out.push(x),
        ExprKind::Bin(_, a, b) => out.extend([&**a, &**b]),
        ExprKind::Case(branches, otherwise) => {
            out.extend(branches.iter().flat_map(|(c, v)| [c, v]));
            out.push(otherwise);
        }
        ExprKind::Query(super::ir::Query::All(_, x) | super::ir::Query::Any(_, x) | super::ir::Query::Report(x, _)) => {
            out.push(x)
        }
        _ => {}
    }
}

#[allow(clippy::too_many_arguments)]
fn binary<'r, E: Env<'r> + ?Sized>(
    op: BinOp,
    a: &Expr,
    b: &Expr,
    whole: &Expr,
    env: &mut E,
    params: &[Value],
    depth: u32,
) -> Result<Value, Diagnostic> {
    match op {
        BinOp::And => return Ok(Value::Bool(boolean(a, env, params, depth)? && boolean(b, env, params, depth)?)),
        BinOp::Or => return Ok(Value::Bool(boolean(a, env, params, depth)? || boolean(b, env, params, depth)?)),
        _ => {}
    }
    let x = eval(a, env, params, depth)?;
    let y = eval(b, env, params, depth)?;
    Ok(match (op, &x, &y) {
        (BinOp::Eq, _, _) => Value::Bool(values_eq(&x, &y)),
        (BinOp::Ne, _, _) => Value::Bool(!values_eq(&x, &y)),
        (BinOp::Add, Value::Str(s), other) | (BinOp::Add, other @ Value::Num(_), Value::Str(s)) => {
            let (l, r) =
                if matches!(x, Value::Str(_)) { (s.to_string(), plain(other)) } else { (plain(other), s.to_string()) };
            if l.len() + r.len() > MAX_STRING_BYTES {
                return Err(Diagnostic::error(
                    Code::BudgetString,
                    whole.span,
                    format!("this string would be {} bytes long, more than {MAX_STRING_BYTES}", l.len() + r.len()),
                )
                .with_label("joined here")
                .with_help("a string that doubles on every call grows without bound"));
            }
            Value::Str(Arc::from(format!("{l}{r}").as_str()))
        }
        (_, Value::Num(p), Value::Num(q)) => match arith(op, *p, *q) {
            Some(Ok(Scalar::Num(n))) => Value::Num(n),
            Some(Ok(Scalar::Bool(t))) => Value::Bool(t),
            Some(Err(DivZero)) => {
                return Err(Diagnostic::error(Code::DivZero, whole.span, "division by zero")
                    .with_secondary(b.span, "this is 0"))
            }
            None => unreachable!("== != && || are handled above"),
        },
        (BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge, Value::Str(p), Value::Str(q)) => Value::Bool(match op {
            BinOp::Lt => p < q,
            BinOp::Le => p <= q,
            BinOp::Gt => p > q,
            _ => p >= q,
        }),
        _ => {
            let bad = if matches!(x, Value::Num(_)) { (b, &y) } else { (a, &x) };
            return Err(Diagnostic::error(
                Code::Type,
                bad.0.span,
                format!("`{}` needs numbers, found a {}", op.symbol(), bad.1.type_name()),
            )
            .with_label(format!("this is {}", bad.1)));
        }
    })
}

fn plain(v: &Value) -> String {
    match v {
        Value::Str(s) => s.to_string(),
        other => other.to_string(),
    }
}

fn values_eq(x: &Value, y: &Value) -> bool {
    match (x, y) {
        (Value::Num(a), Value::Num(b)) => num_eq(*a, *b),
        _ => x == y,
    }
}

fn builtin<'r, E: Env<'r> + ?Sized>(
    f: Builtin,
    args: &[Expr],
    whole: &Expr,
    env: &mut E,
    params: &[Value],
    depth: u32,
) -> Result<Value, Diagnostic> {
    use Builtin::*;
    let mut n = [0.0f64; 3];
    let r = match f {
        Min | Max => {
            // Pairwise, as the arguments are evaluated: no list of them is built.
            let mut acc = num(&args[0], env, params, depth)?;
            for a in &args[1..] {
                let v = num(a, env, params, depth)?;
                acc = builtins::apply(f, &[acc, v]).expect("min and max are total");
            }
            acc
        }
        Rand => unreachable!("rand is looked up in the environment"),
        _ => {
            let fixed = args.len().min(3);
            for i in 0..fixed {
                n[i] = num(&args[i], env, params, depth)?;
            }
            match builtins::apply(f, &n) {
                Ok(v) if f == Approx => return Ok(Value::Bool(v != 0.0)),
                Ok(v) => v,
                Err(d) => {
                    return Err(Diagnostic::error(
                        Code::Domain,
                        whole.span,
                        format!("{} is not defined here", d.what()),
                    )
                    .with_label(format!("argument {}", super::value::fmt_num(n[0]))))
                }
            }
        }
    };
    Ok(Value::Num(r))
}
