//! Expressions: name resolution, calls, the types the checker can infer, and the
//! evaluation of constant expressions (for weights, annotations, presets, choices).

use super::ops::{self, BBOX_FIELDS, REPORT_FIELDS, RULE_QUERIES};
use super::{did_you_mean, given, takes, Checker, Cx, Memo, Place, Ty, Value};
use crate::ast::{BinOp, Expr, ExprKind, Ident, Item, UnOp};
use crate::diag::Diagnostic;
use crate::lang::codes::Code;
use crate::lang::names::{self, is_block_name, is_predicate_name, local, Local, PredicateName, ScopeField};
use crate::lang::symbols::{Resolved, Value as Named};
use crate::span::Span;

/// The span from the first to the last argument, or `fallback` when there are none.
pub(crate) fn args_span(args: &[Expr], fallback: Span) -> Span {
    match (args.first(), args.last()) {
        (Some(a), Some(b)) => a.span.to(b.span),
        _ => fallback,
    }
}

impl<'p> Checker<'p> {
    /// Checks an expression and returns its type when it can be known.
    pub(crate) fn expr(&mut self, e: &'p Expr, cx: Cx<'p>) -> Option<Ty> {
        match &e.kind {
            ExprKind::Num(_) => Some(Ty::Num),
            ExprKind::Str(_) => Some(Ty::Str),
            ExprKind::Bool(_) => Some(Ty::Bool),
            ExprKind::Name(id) => self.name(id, cx),
            ExprKind::Field(base, field) => self.field(base, field, cx),
            ExprKind::Call { module, name, args } => self.call(module.as_ref(), name, args, e.span, cx),
            ExprKind::Unary(op, x) => {
                let t = self.expr(x, cx);
                let want = match op {
                    UnOp::Neg => Ty::Num,
                    UnOp::Not => Ty::Bool,
                };
                self.expect_ty(t, want, x.span, format_args!("`{}` needs", if *op == UnOp::Neg { "-" } else { "!" }));
                Some(want)
            }
            ExprKind::Binary(op, a, b) => {
                let ta = self.expr(a, cx);
                let tb = self.expr(b, cx);
                self.binary(*op, (ta, a.span), (tb, b.span))
            }
            ExprKind::Relative(x) => {
                if !cx.relative_ok {
                    self.report(
                        Diagnostic::error(
                            Code::Relative,
                            e.span,
                            "a relative value `'x` is only allowed in the arguments of `t` and `s`",
                        )
                        .with_label("not an argument of `t` or `s`")
                        .with_help("`'0.5` means half of the scope's size along that axis, which only `t` and `s` have; write an absolute value"),
                    );
                }
                let t = self.expr(x, Cx { relative_ok: false, ..cx });
                self.expect_ty(t, Ty::Num, x.span, "`'` needs");
                Some(Ty::Num)
            }
            ExprKind::Case(branches, otherwise) => {
                let mut ty = None;
                let mut first = true;
                let mut always: Option<Span> = None;
                let mut unreachable_reported = false;
                for (cond, value) in branches {
                    if let (Some(t), false) = (always, unreachable_reported) {
                        self.unreachable(cond.span.to(value.span), t, "case");
                        unreachable_reported = true;
                    }
                    let tc = self.expr(cond, cx);
                    self.condition(tc, cond.span);
                    if matches!(cond.kind, ExprKind::Bool(true)) && always.is_none() {
                        always = Some(cond.span);
                    }
                    let tv = self.expr(value, cx);
                    ty = if first {
                        tv
                    } else if ty == tv {
                        ty
                    } else {
                        None
                    };
                    first = false;
                }
                if let (Some(t), false) = (always, unreachable_reported) {
                    self.unreachable(otherwise.span, t, "else");
                }
                let tv = self.expr(otherwise, cx);
                if ty == tv {
                    ty
                } else {
                    None
                }
            }
        }
    }

    /// Reports a branch that can never be taken because an earlier condition is `true`.
    pub(crate) fn unreachable(&mut self, span: Span, always: Span, what: &str) {
        self.report(
            Diagnostic::warning(Code::Unreachable, span, format!("this {what} can never be taken"))
                .with_label("unreachable")
                .with_secondary(always, "this condition is always true")
                .with_help("remove the branches after the `true` case, or change its condition"),
        );
    }

    /// Reports a condition whose type is known and is not a boolean.
    pub(crate) fn condition(&mut self, t: Option<Ty>, span: Span) {
        if let Some(t) = t {
            if t != Ty::Bool {
                self.report(
                    Diagnostic::error(
                        Code::Type,
                        span,
                        format!("a condition must be a boolean, but this is {}", t.noun()),
                    )
                    .with_label(format!("this is {}", t.noun()))
                    .with_help("compare it with something, e.g. `x > 0` or `name == \"octagon\"`"),
                );
            }
        }
    }

    /// Reports `t` when it is known and is not `want`; `who` starts the message ("`extrude` expects").
    pub(crate) fn expect_ty(&mut self, t: Option<Ty>, want: Ty, span: Span, who: impl std::fmt::Display) {
        if let Some(t) = t {
            if t != want {
                self.report(
                    Diagnostic::error(Code::Type, span, format!("{who} {}, but this is {}", want.noun(), t.noun()))
                        .with_label(format!("this is {}", t.noun())),
                );
            }
        }
    }

    fn binary(&mut self, op: BinOp, (ta, sa): (Option<Ty>, Span), (tb, sb): (Option<Ty>, Span)) -> Option<Ty> {
        let sym = op.symbol();
        match op {
            BinOp::Add => {
                if ta == Some(Ty::Str) || tb == Some(Ty::Str) {
                    return Some(Ty::Str);
                }
                self.expect_ty(ta, Ty::Num, sa, format_args!("`{sym}` needs"));
                self.expect_ty(tb, Ty::Num, sb, format_args!("`{sym}` needs"));
                if ta.is_none() || tb.is_none() {
                    None
                } else {
                    Some(Ty::Num)
                }
            }
            BinOp::Sub | BinOp::Mul | BinOp::Div | BinOp::Rem | BinOp::Pow => {
                self.expect_ty(ta, Ty::Num, sa, format_args!("`{sym}` needs"));
                self.expect_ty(tb, Ty::Num, sb, format_args!("`{sym}` needs"));
                Some(Ty::Num)
            }
            BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => {
                match (ta, tb) {
                    (Some(Ty::Str), _) | (_, Some(Ty::Str)) => {
                        self.expect_ty(ta, Ty::Str, sa, format_args!("`{sym}` between strings needs"));
                        self.expect_ty(tb, Ty::Str, sb, format_args!("`{sym}` between strings needs"));
                    }
                    _ => {
                        self.expect_ty(ta, Ty::Num, sa, format_args!("`{sym}` needs"));
                        self.expect_ty(tb, Ty::Num, sb, format_args!("`{sym}` needs"));
                    }
                }
                Some(Ty::Bool)
            }
            BinOp::Eq | BinOp::Ne => {
                if let (Some(a), Some(b)) = (ta, tb) {
                    if a != b {
                        self.report(
                            Diagnostic::error(
                                Code::Type,
                                sa.to(sb),
                                format!("`{sym}` compares {} with {}", a.noun(), b.noun()),
                            )
                            .with_label(format!(
                                "{} and {} are never equal",
                                a.noun(),
                                b.noun()
                            )),
                        );
                    }
                }
                Some(Ty::Bool)
            }
            BinOp::And | BinOp::Or => {
                self.expect_ty(ta, Ty::Bool, sa, format_args!("`{sym}` needs"));
                self.expect_ty(tb, Ty::Bool, sb, format_args!("`{sym}` needs"));
                Some(Ty::Bool)
            }
        }
    }

    /// A bare name in an expression.
    pub(crate) fn name(&mut self, id: &'p Ident, cx: Cx<'p>) -> Option<Ty> {
        let name = id.name.as_str();
        let params = cx.params.iter().map(|p| p.name.as_str());
        match self.syms[cx.module].resolve(name, params, cx.in_pred, cx.in_block) {
            Resolved::Local(Local::Param(_)) => None,
            Resolved::Local(Local::Predicate(PredicateName::Depth) | Local::Block(_)) => Some(Ty::Num),
            Resolved::Local(Local::Predicate(_)) => Some(Ty::Str),
            Resolved::Value(Named::Attr(item) | Named::Const(item)) => self.use_value(cx.module, item, cx, id.span),
            Resolved::Local(Local::Global) | Resolved::BlockOutside(_) | Resolved::Unknown => {
                self.unknown_name(id, cx);
                None
            }
        }
    }

    /// A bare name that names nothing, where operation `op` takes a string: the quotes were
    /// forgotten (`texture(stone)`, `label(Roof)`). Reports it with the quoted form as help.
    pub(crate) fn unquoted(&mut self, op: &str, a: &Expr, cx: Cx<'p>) -> bool {
        let ExprKind::Name(id) = &a.kind else { return false };
        let name = id.name.as_str();
        let params = cx.params.iter().map(|p| p.name.as_str());
        let syms = &self.syms[cx.module];
        if !matches!(syms.resolve(name, params, cx.in_pred, cx.in_block), Resolved::Unknown)
            || syms.rules.contains_key(name)
            || syms.functions.contains_key(name)
            || ops::function(name).is_some()
            || self.declared_aliases[cx.module].contains(name)
            || is_block_name(name)
            || is_predicate_name(name)
            || name == "scope"
        {
            return false;
        }
        let help = if op == "color" {
            "`color` takes a hex string, as in `color(\"#a0522d\")`, or three numbers from 0 to 1".to_string()
        } else if op == "texture" && ops::MATERIALS.contains(&name) {
            format!("`texture` reads an image file, as in `texture(\"{name}.jpg\")`; fnt's own {name} is `material(\"{name}\")`")
        } else {
            format!("`{op}` takes a string here: write `{op}(\"{name}\")`")
        };
        self.report(
            Diagnostic::error(Code::UnknownName, id.span, format!("unknown name `{name}`"))
                .with_label("a bare name, not a string")
                .with_help(help),
        );
        true
    }

    /// Marks a value (attr or const) as read and returns its type.
    fn use_value(&mut self, module: usize, item: usize, cx: Cx<'p>, at: Span) -> Option<Ty> {
        if module != cx.module || item != cx.item {
            self.used[module][item] = true;
        }
        self.decl_type(module, item, at)
    }

    fn unknown_name(&mut self, id: &Ident, cx: Cx<'p>) {
        let name = id.name.as_str();
        let syms = &self.syms[cx.module];
        let (message, label, help): (String, &str, Option<String>) = if name == "scope" {
            if cx.scope_ok() {
                (
                    "`scope` is not a value by itself".into(),
                    "use one of its fields",
                    Some("write `scope.sx`, `scope.sy` or `scope.sz`".into()),
                )
            } else {
                (
                    "`scope` is not available here".into(),
                    "there is no shape here",
                    Some("`scope` can be read in rules, in functions and in the predicate of `all`/`any`".into()),
                )
            }
        } else if is_block_name(name) {
            (
                format!("`{name}` is only defined inside the entries of `split`, `repeat`, `radial` and `comp`"),
                "not inside such a block",
                None,
            )
        } else if is_predicate_name(name) && cx.place == Place::Test {
            (
                format!("`{name}` is only defined in the predicate of `all(Rule, …)` and `any(Rule, …)`"),
                "not inside a predicate",
                None,
            )
        } else if syms.rules.contains_key(name) {
            (format!("`{name}` is a rule, not a value"), "a rule name", None)
        } else if syms.functions.contains_key(name) || ops::function(name).is_some() {
            (
                format!("`{name}` is a function, not a value"),
                "a function name",
                Some(format!("call it with arguments: `{name}(…)`")),
            )
        } else if self.declared_aliases[cx.module].contains(name) {
            (
                format!("`{name}` is an imported module, not a value"),
                "an import alias",
                Some(format!("name something in it: `{name}.some_attr`")),
            )
        } else {
            let mut candidates: Vec<&str> = cx.params.iter().map(|p| p.name.as_str()).collect();
            candidates.extend(syms.attrs.keys().map(String::as_str));
            candidates.extend(syms.consts.keys().map(String::as_str));
            if cx.in_block {
                candidates.extend(names::BLOCK_NAMES.iter().map(|(n, _)| *n));
            }
            if cx.in_pred {
                candidates.extend(names::PREDICATE_NAMES.iter().map(|(n, _)| *n));
            }
            if cx.scope_ok() {
                candidates.push("scope");
            }
            (
                format!("unknown name `{name}`"),
                match cx.place {
                    Place::Rule | Place::Function => "not a parameter, attr or const",
                    _ => "not an attr or const",
                },
                did_you_mean(name, candidates),
            )
        };
        self.report(Diagnostic::error(Code::UnknownName, id.span, message).with_label(label).with_help_opt(help));
    }

    /// `base.field`: `scope.sx`, `alias.attr`, `bbox(R).min.y`.
    fn field(&mut self, base: &'p Expr, field: &'p Ident, cx: Cx<'p>) -> Option<Ty> {
        if let ExprKind::Name(b) = &base.kind {
            let bn = b.name.as_str();
            let shadowed = cx.has_param(bn) || self.syms[cx.module].has_value(bn);
            if bn == "geometry" && !shadowed && !cx.in_pred && !self.declared_aliases[cx.module].contains(bn) {
                return self.geometry_query(base, field, &[], cx);
            }
            if bn == "scope" && !shadowed {
                if !cx.scope_ok() {
                    self.unknown_name(b, cx);
                } else if ScopeField::from_name(&field.name).is_none() {
                    self.report(
                        Diagnostic::error(
                            Code::UnknownName,
                            field.span,
                            format!("`scope` has no field `{}`", field.name),
                        )
                        .with_label("expected sx, sy, sz (size) or tx, ty, tz (origin)")
                        .with_help_opt(
                            crate::lang::cga::field("scope", &field.name)
                                .or_else(|| did_you_mean(&field.name, names::SCOPE_FIELDS.iter().map(|(n, _)| *n))),
                        ),
                    );
                }
                return Some(Ty::Num);
            }
            if !shadowed && self.declared_aliases[cx.module].contains(bn) {
                let Some(&m) = self.syms[cx.module].imports.get(bn) else {
                    return None; // the import failed to load; load() said so
                };
                let syms = &self.syms[m];
                if let Some(Named::Attr(item) | Named::Const(item)) = syms.value(&field.name) {
                    return self.use_value(m, item, cx, field.span);
                }
                let candidates = syms.attrs.keys().chain(syms.consts.keys()).map(String::as_str);
                let help = did_you_mean(&field.name, candidates);
                self.report(
                    Diagnostic::error(
                        Code::UnknownName,
                        field.span,
                        format!("module `{bn}` has no attr or const `{}`", field.name),
                    )
                    .with_label("not defined there")
                    .with_help_opt(help),
                );
                return None;
            }
            let bound = (cx.in_block && is_block_name(bn)) || (cx.in_pred && is_predicate_name(bn));
            let alias = self.declared_aliases[cx.module].contains(bn);
            if let Some(help) =
                (!shadowed && !bound && !alias).then(|| crate::lang::cga::field(bn, &field.name)).flatten()
            {
                self.report(
                    Diagnostic::error(
                        Code::UnknownName,
                        base.span.to(field.span),
                        format!("unknown name `{bn}.{}`", field.name),
                    )
                    .with_label("a CGA name")
                    .with_help(help),
                );
                return None;
            }
            if !shadowed && !bound {
                // `arhces.rise`: more likely a misspelt import than an unknown value.
                let aliases = self.declared_aliases[cx.module].iter().copied();
                if let Some(help) = did_you_mean(bn, aliases) {
                    self.report(
                        Diagnostic::error(Code::UnknownImport, b.span, format!("unknown import `{bn}`"))
                            .with_label("no import has this alias")
                            .with_help(help),
                    );
                    return None;
                }
            }
        }
        let t = self.expr(base, cx)?;
        let (fields, result): (&[&str], Ty) = match t {
            Ty::Bbox => (BBOX_FIELDS, Ty::Vec3),
            Ty::Report => (REPORT_FIELDS, Ty::Num),
            Ty::Vec3 => (&["x", "y", "z"], Ty::Num),
            other => {
                self.report(
                    Diagnostic::error(Code::Type, field.span, format!("{} has no fields", other.noun()))
                        .with_label(format!("`.{}` on {}", field.name, other.noun()))
                        .with_help("fields exist on `scope`, `bbox(Rule)` and its corners, and on import aliases"),
                );
                return None;
            }
        };
        if !fields.contains(&field.name.as_str()) {
            self.report(
                Diagnostic::error(Code::UnknownName, field.span, format!("{} has no field `{}`", t.noun(), field.name))
                    .with_label(format!("expected {}", super::or_list(fields, false)))
                    .with_help_opt(did_you_mean(&field.name, fields.iter().copied())),
            );
        }
        Some(result)
    }

    /// `geometry.query` or `geometry.query(args)`: the current shape's geometry, read where
    /// `scope` may be; `area` takes one face selector, the others nothing.
    fn geometry_query(&mut self, base: &Expr, field: &Ident, args: &'p [Expr], cx: Cx<'p>) -> Option<Ty> {
        use crate::lang::names::{GeometryQuery, GEOMETRY_FIELDS};
        let Some(q) = GeometryQuery::from_name(&field.name) else {
            let names: Vec<&str> = GEOMETRY_FIELDS.iter().map(|(n, _)| *n).collect();
            let help = crate::lang::cga::field("geometry", &field.name)
                .or_else(|| did_you_mean(&field.name, names.iter().copied()));
            self.report(
                Diagnostic::error(Code::UnknownName, field.span, format!("`geometry` has no query `{}`", field.name))
                    .with_label(format!("expected {}", super::or_list(&names, false)))
                    .with_help_opt(help),
            );
            return None;
        };
        if !cx.scope_ok() {
            self.report(
                Diagnostic::error(
                    Code::UnknownName,
                    base.span.to(field.span),
                    format!("`geometry.{}` reads the current shape, which there is none of here", field.name),
                )
                .with_label("no shape here")
                .with_help("geometry queries are read in rules and the functions they call"),
            );
            return None;
        }
        let sels = crate::lang::names::AREA_SELECTORS;
        match (q, args) {
            (_, []) => {}
            (GeometryQuery::Area, [a]) if matches!(&a.kind, ExprKind::Name(id) if sels.contains(&id.name.as_str())) => {
            }
            _ => {
                let what = if q == GeometryQuery::Area { "one face selector" } else { "no argument" };
                self.report(
                    Diagnostic::error(Code::Arity, field.span, format!("`geometry.{}` takes {what}", field.name))
                        .with_label("here")
                        .with_help(format!("selectors of `geometry.area(…)`: {}", super::or_list(sels, false))),
                );
            }
        }
        Some(if q.is_bool() { Ty::Bool } else { Ty::Num })
    }

    /// `inside()`, `overlaps("Mass")`, `touches()`: the current shape against the others,
    /// read where `scope` may be (a rule or a function it calls), never in an attr, a
    /// const or a test; the label, if any, is a string.
    fn occlusion_query(&mut self, n: &str, args: &'p [Expr], span: Span, cx: Cx<'p>) -> Option<Ty> {
        for a in args {
            let t = self.expr(a, cx);
            self.expect_ty(t, Ty::Str, a.span, format_args!("`{n}` expects a label:"));
        }
        if cx.place == Place::Global {
            self.report(not_global(span, format!("`{n}` asks about the shapes around the current one")));
        } else if !cx.scope_ok() || cx.in_pred {
            self.report(
                Diagnostic::error(
                    Code::UnknownName,
                    span,
                    format!("`{n}` asks about the current shape, which there is none of here"),
                )
                .with_label("no shape here")
                .with_help("occlusion queries are read in rules and the functions they call"),
            );
        }
        Some(Ty::Bool)
    }

    /// `f(args)` or `alias.f(args)` in an expression.
    fn call(
        &mut self,
        module: Option<&'p Ident>,
        name: &'p Ident,
        args: &'p [Expr],
        span: Span,
        cx: Cx<'p>,
    ) -> Option<Ty> {
        let n = name.name.as_str();
        if let Some(g) =
            module.filter(|g| g.name == "geometry" && !self.declared_aliases[cx.module].contains("geometry"))
        {
            let shadowed = cx.has_param("geometry") || self.syms[cx.module].has_value("geometry");
            if !shadowed && !cx.in_pred {
                let base = Expr { kind: ExprKind::Name(g.clone()), span: g.span };
                return self.geometry_query(&base, name, args, cx);
            }
        }
        if let Some(alias) = module {
            let Some(m) = self.alias(alias, cx.module) else {
                self.exprs(args, cx);
                return None;
            };
            let syms = &self.syms[m];
            let Some(f) = syms.functions.get(n).copied() else {
                let help = did_you_mean(n, syms.functions.keys().map(String::as_str));
                self.report(
                    Diagnostic::error(
                        Code::UnknownFunction,
                        name.span,
                        format!("module `{}` has no function `{n}`", alias.name),
                    )
                    .with_label("not defined there")
                    .with_help_opt(help),
                );
                self.exprs(args, cx);
                return None;
            };
            return self.user_call(m, f.item, name, args, span, cx);
        }
        if let Some(f) = self.syms[cx.module].functions.get(n).copied() {
            return self.user_call(cx.module, f.item, name, args, span, cx);
        }
        let Some((min, max)) = ops::function(n) else {
            let syms = &self.syms[cx.module];
            let (message, label, help) = if syms.rules.contains_key(n) {
                (format!("`{n}` is a rule, not a function"), "rules cannot be called in expressions", None)
            } else if ops::op(n).is_some() {
                (
                    format!("`{n}` is an operation, not a function"),
                    "operations cannot be used in expressions",
                    Some("write it in a rule body, before the successors".into()),
                )
            } else {
                let candidates = ops::FUNCTIONS
                    .iter()
                    .map(|f| f.0)
                    .filter(|f| cx.place == Place::Test || !ops::TEST_QUERIES.contains(f))
                    .chain(syms.functions.keys().map(String::as_str));
                (
                    format!("unknown function `{n}`"),
                    "no built-in or user function of this name",
                    did_you_mean(n, candidates),
                )
            };
            self.report(
                Diagnostic::error(Code::UnknownFunction, name.span, message).with_label(label).with_help_opt(help),
            );
            self.exprs(args, cx);
            return None;
        };
        self.arity_check(n, min, max, None, name.span, args, span);
        if n == "rand" && cx.place == Place::Global {
            self.report(not_global(span, "`rand` draws a number per shape"));
        }
        if ops::TEST_QUERIES.contains(&n) {
            return self.query(n, name, args, cx);
        }
        if ops::Occlusion::from_name(n).is_some() {
            return self.occlusion_query(n, args, span, cx);
        }
        for a in args {
            let t = self.expr(a, cx);
            self.expect_ty(t, Ty::Num, a.span, format_args!("`{n}` expects"));
        }
        Some(Ty::Num)
    }

    /// The module an alias names; reports an unknown alias. `None` also when the import
    /// was written but failed to load (already reported by `load`).
    pub(crate) fn alias(&mut self, alias: &Ident, module: usize) -> Option<usize> {
        if let Some(&m) = self.syms[module].imports.get(&alias.name) {
            return Some(m);
        }
        if !self.declared_aliases[module].contains(alias.name.as_str()) {
            if let Some(help) = crate::lang::cga::field(&alias.name, "") {
                self.report(
                    Diagnostic::error(Code::UnknownName, alias.span, format!("unknown name `{}`", alias.name))
                        .with_label("a CGA name")
                        .with_help(help),
                );
                return None;
            }
            let help = did_you_mean(&alias.name, self.declared_aliases[module].iter().copied())
                .unwrap_or_else(|| format!("import a file first: `import \"path.fnt\" as {}`", alias.name));
            self.report(
                Diagnostic::error(Code::UnknownImport, alias.span, format!("unknown import `{}`", alias.name))
                    .with_label("no import has this alias")
                    .with_help(help),
            );
        }
        None
    }

    fn user_call(
        &mut self,
        m: usize,
        item: usize,
        name: &Ident,
        args: &'p [Expr],
        span: Span,
        cx: Cx<'p>,
    ) -> Option<Ty> {
        let Item::Func(f) = &self.items_of(m)[item] else {
            return None;
        };
        if m != cx.module || item != cx.item {
            self.used[m][item] = true;
        }
        if cx.place == Place::Global {
            if let Some(at) = self.shape_read_in(m, item) {
                let d = not_global(span, format!("`{}` reads the shape", name.name));
                self.report(d.with_secondary(at, "read here"));
            }
        }
        let n = f.params.len();
        if args.len() != n {
            let params: Vec<&str> = f.params.iter().map(|p| p.name.as_str()).collect();
            let form = format!("{}({})", f.name.name, params.join(", "));
            self.arity_check(&name.name, n, Some(n), Some(&form), name.span, args, span);
        }
        self.exprs(args, cx);
        self.func_type(m, item)
    }

    pub(crate) fn exprs(&mut self, args: &'p [Expr], cx: Cx<'p>) {
        for a in args {
            self.expr(a, cx);
        }
    }

    /// Reports a call with the wrong number of arguments: too many point at the extra
    /// ones, too few at the call.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn arity_check(
        &mut self,
        name: &str,
        min: usize,
        max: Option<usize>,
        form: Option<&str>,
        name_span: Span,
        args: &[Expr],
        call: Span,
    ) -> bool {
        let n = args.len();
        if n >= min && max.is_none_or(|m| n <= m) {
            return true;
        }
        let span = match max {
            Some(m) if n > m => args_span(&args[m..], call),
            _ => name_span.to(args_span(args, name_span)),
        };
        let what = if form.is_some() { "function" } else { "built-in function" };
        self.report(
            Diagnostic::error(
                Code::Arity,
                span,
                format!("{what} `{name}` takes {}, but {}", takes(min, max), given(n)),
            )
            .with_label(if max.is_some_and(|m| n > m) { "extra arguments" } else { "too few arguments" })
            .with_help_opt(form.map(|f| format!("call it as `{f}`"))),
        );
        false
    }

    /// A test query: `count(R)`, `exists(R)`, `bbox(R)`, `all(R, pred)`, `any(R, pred)`, `approx(a, b, tol)`.
    fn query(&mut self, n: &str, name: &Ident, args: &'p [Expr], cx: Cx<'p>) -> Option<Ty> {
        if cx.place != Place::Test {
            self.report(
                Diagnostic::error(
                    Code::TestOnly,
                    name.span,
                    format!("`{n}(…)` can only be used inside a `test` block"),
                )
                .with_label("a test query")
                .with_help("queries look at a finished derivation; rules and functions run during one"),
            );
        }
        if n == "report" {
            for a in args {
                let t = self.expr(a, cx);
                self.expect_ty(t, Ty::Str, a.span, "`report` expects");
            }
            return Some(Ty::Report);
        }
        if n == "approx" {
            for a in args {
                let t = self.expr(a, cx);
                self.expect_ty(t, Ty::Num, a.span, "`approx` expects");
            }
            return Some(Ty::Bool);
        }
        if let Some(target) = args.first().filter(|_| cx.place == Place::Test) {
            self.query_target(n, target, cx);
        }
        if let Some(pred) = args.get(1) {
            let t = self.expr(pred, Cx { in_pred: true, ..cx });
            self.condition(t, pred.span);
        }
        self.exprs(args.get(2..).unwrap_or(&[]), cx);
        Some(match n {
            "count" => Ty::Num,
            "bbox" => Ty::Bbox,
            _ => Ty::Bool,
        })
    }

    /// The first argument of a rule query: a rule or terminal name, never evaluated.
    fn query_target(&mut self, n: &str, e: &'p Expr, cx: Cx<'p>) {
        debug_assert!(RULE_QUERIES.contains(&n));
        let (module, id) = match &e.kind {
            ExprKind::Name(id) => (None, id),
            ExprKind::Field(base, id) => match &base.kind {
                ExprKind::Name(alias) => (Some(alias), id),
                _ => return self.bad_query_target(n, e),
            },
            _ => return self.bad_query_target(n, e),
        };
        if let Some(alias) = module {
            let Some(m) = self.alias(alias, cx.module) else {
                return;
            };
            if !self.syms[m].rules.contains_key(&id.name) {
                self.unknown_rule_in(alias, m, id);
            }
            return;
        }
        if self.silent > 0 || self.shape_names.contains(id.name.as_str()) {
            return;
        }
        let help = did_you_mean(&id.name, self.shape_names.iter().map(|s| s.as_ref()));
        self.report(
            Diagnostic::warning(
                Code::UnknownTarget,
                id.span,
                format!("no rule, terminal or label is named `{}`", id.name),
            )
            .with_label(format!("`{n}` will find no shape of this name"))
            .with_help_opt(help),
        );
    }

    fn bad_query_target(&mut self, n: &str, e: &Expr) {
        self.report(
            Diagnostic::error(Code::Query, e.span, format!("the first argument of `{n}` must be a rule name"))
                .with_label("not a rule name")
                .with_help(format!(
                    "name the shapes to look at, e.g. `{n}(Column{})`",
                    if n == "all" || n == "any" { ", scope.sy > 0" } else { "" }
                )),
        );
    }

    /// `alias.Name` where the module has no rule `Name`.
    pub(crate) fn unknown_rule_in(&mut self, alias: &Ident, m: usize, id: &Ident) {
        let help = did_you_mean(&id.name, self.syms[m].rules.keys().map(String::as_str));
        self.report(
            Diagnostic::error(Code::UnknownRule, id.span, format!("module `{}` has no rule `{}`", alias.name, id.name))
                .with_label("not defined there")
                .with_help_opt(help),
        );
    }

    /// The type of an attr's or const's value, computed once on demand.
    pub(crate) fn decl_type(&mut self, m: usize, item: usize, at: Span) -> Option<Ty> {
        match self.decl_ty[m].get(&item) {
            Some(Memo::Done(t)) => return *t,
            Some(Memo::InProgress) => {
                self.cycle(m, item, at);
                return None;
            }
            None => {}
        }
        self.decl_ty[m].insert(item, Memo::InProgress);
        let value = match &self.items_of(m)[item] {
            Item::Attr(a) => &a.value,
            Item::Const(c) => &c.value,
            _ => unreachable!("values are attrs or consts"),
        };
        self.silent += 1;
        let t = self.expr(value, Cx::new(m, item, Place::Global, &[]));
        self.silent -= 1;
        self.decl_ty[m].insert(item, Memo::Done(t));
        t
    }

    fn cycle(&mut self, m: usize, item: usize, at: Span) {
        if !self.cycles_reported.insert((m, item)) {
            return;
        }
        let (kind, name) = match &self.items_of(m)[item] {
            Item::Attr(a) => ("attr", &a.name),
            Item::Const(c) => ("const", &c.name),
            _ => return,
        };
        let d =
            Diagnostic::error(Code::Cycle, name.span, format!("{kind} `{}` is defined in terms of itself", name.name))
                .with_label("its value needs itself")
                .with_secondary(at, "used here")
                .with_help("break the cycle by writing one of the values out");
        self.diags.push(d);
    }

    /// The type of a user function's result, computed once on demand.
    pub(crate) fn func_type(&mut self, m: usize, item: usize) -> Option<Ty> {
        match self.decl_ty[m].get(&item) {
            Some(Memo::Done(t)) => return *t,
            Some(Memo::InProgress) => return None, // recursion is fine
            None => {}
        }
        self.decl_ty[m].insert(item, Memo::InProgress);
        let Item::Func(f) = &self.items_of(m)[item] else {
            return None;
        };
        self.silent += 1;
        let t = self.expr(&f.body, Cx::new(m, item, Place::Function, &f.params));
        self.silent -= 1;
        self.decl_ty[m].insert(item, Memo::Done(t));
        t
    }

    /// The value of an expression, if it is a constant: literals, consts, operators,
    /// `case`, and the pure built-in functions. Attrs are not constant (a preset or
    /// `--set` may change them). Reports nothing.
    pub(crate) fn eval(&mut self, e: &'p Expr, cx: Cx<'p>) -> Option<Value> {
        Some(match &e.kind {
            ExprKind::Num(n) => Value::Num(*n),
            ExprKind::Str(s) => Value::Str(s.clone()),
            ExprKind::Bool(b) => Value::Bool(*b),
            ExprKind::Name(id) => {
                let n = id.name.as_str();
                if local(n, cx.params.iter().map(|p| p.name.as_str()), cx.in_pred, cx.in_block) != Local::Global {
                    return None;
                }
                let item = *self.syms[cx.module].consts.get(n)?;
                return self.const_value(cx.module, item);
            }
            ExprKind::Field(base, field) => {
                let ExprKind::Name(alias) = &base.kind else {
                    return None;
                };
                if cx.has_param(&alias.name) || self.syms[cx.module].has_value(&alias.name) {
                    return None;
                }
                let m = *self.syms[cx.module].imports.get(&alias.name)?;
                let item = *self.syms[m].consts.get(&field.name)?;
                return self.const_value(m, item);
            }
            ExprKind::Unary(UnOp::Neg, x) => match self.eval(x, cx)? {
                Value::Num(n) => Value::Num(-n),
                _ => return None,
            },
            ExprKind::Unary(UnOp::Not, x) => match self.eval(x, cx)? {
                Value::Bool(b) => Value::Bool(!b),
                _ => return None,
            },
            ExprKind::Binary(op, a, b) => {
                let a = self.eval(a, cx)?;
                let b = self.eval(b, cx)?;
                return binary_value(*op, a, b);
            }
            ExprKind::Case(branches, otherwise) => {
                for (c, v) in branches {
                    match self.eval(c, cx)? {
                        Value::Bool(true) => return self.eval(v, cx),
                        Value::Bool(false) => {}
                        _ => return None,
                    }
                }
                return self.eval(otherwise, cx);
            }
            ExprKind::Call { module: None, name, args } => {
                if self.syms[cx.module].functions.contains_key(&name.name) {
                    return None;
                }
                let mut xs = Vec::with_capacity(args.len());
                for a in args {
                    match self.eval(a, cx)? {
                        Value::Num(n) => xs.push(n),
                        _ => return None,
                    }
                }
                return builtin_value(&name.name, &xs).map(Value::Num);
            }
            ExprKind::Call { .. } | ExprKind::Relative(_) => return None,
        })
    }

    pub(crate) fn const_value(&mut self, m: usize, item: usize) -> Option<Value> {
        match self.const_val[m].get(&item) {
            Some(Memo::Done(v)) => return v.clone(),
            Some(Memo::InProgress) => return None,
            None => {}
        }
        let Item::Const(c) = &self.items_of(m)[item] else {
            return None;
        };
        self.const_val[m].insert(item, Memo::InProgress);
        let v = self.eval(&c.value, Cx::new(m, item, Place::Global, &[]));
        self.const_val[m].insert(item, Memo::Done(v.clone()));
        v
    }
}

/// An attr, const or preset value that reads the shape: its value is fixed before any
/// shape exists. The interpreter refuses it with the same code.
fn not_global(span: Span, label: impl Into<String>) -> Diagnostic {
    Diagnostic::error(Code::NotGlobal, span, "attrs and consts cannot read the shape (scope, index, rand, …)")
        .with_label(label)
        .with_help("compute it in a rule or a rule parameter; a test can fix a value with `set`")
}

/// `a op b` as the interpreter computes it ([`crate::lang::builtins::arith`]), or `None`
/// where the run would fail (a type mismatch, a division by zero) or leave the finite
/// numbers: the interpreter reports those, with the values it sees.
fn binary_value(op: BinOp, a: Value, b: Value) -> Option<Value> {
    use crate::lang::builtins::{arith, Scalar};
    use Value::*;
    let v = match (op, a, b) {
        (BinOp::Add, Str(a), Str(b)) => Str(a + &b),
        (BinOp::Eq, a, b) => Bool(a.same(&b)),
        (BinOp::Ne, a, b) => Bool(!a.same(&b)),
        (BinOp::And, Bool(a), Bool(b)) => Bool(a && b),
        (BinOp::Or, Bool(a), Bool(b)) => Bool(a || b),
        (op, Num(p), Num(q)) => match arith(op, p, q)?.ok()? {
            Scalar::Num(n) => Num(n),
            Scalar::Bool(b) => Bool(b),
        },
        _ => return None,
    };
    match v {
        Num(n) if !n.is_finite() => None,
        v => Some(v),
    }
}

/// The pure built-in function `name` at `x`, as the interpreter computes it; `None` for
/// `rand`, a wrong count (reported elsewhere) or an argument outside the domain.
fn builtin_value(name: &str, x: &[f64]) -> Option<f64> {
    let spec = crate::lang::Builtin::from_name(name)?;
    let arity_ok = x.len() >= spec.min_args && spec.max_args.is_none_or(|m| x.len() <= m);
    if !arity_ok || !spec.builtin.is_pure() || spec.builtin == crate::lang::Builtin::Approx {
        return None;
    }
    let v = crate::lang::builtins::apply(spec.builtin, x).ok()?;
    v.is_finite().then_some(v)
}

#[cfg(test)]
mod tests {
    use super::super::plural;
    use super::*;

    #[test]
    fn folding() {
        assert_eq!(binary_value(BinOp::Add, Value::Num(1.0), Value::Num(2.0)), Some(Value::Num(3.0)));
        assert_eq!(binary_value(BinOp::Div, Value::Num(1.0), Value::Num(0.0)), None);
        assert_eq!(binary_value(BinOp::Eq, Value::Str("a".into()), Value::Num(1.0)), Some(Value::Bool(false)));
        assert_eq!(builtin_value("max", &[1.0, 5.0, 3.0]), Some(5.0));
        assert!((builtin_value("sin", &[90.0]).unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(builtin_value("rand", &[]), None);
        assert_eq!(builtin_value("sqrt", &[-1.0]), None);
        // `%` as at run time: the Euclidean remainder.
        assert_eq!(binary_value(BinOp::Rem, Value::Num(-1.0), Value::Num(3.0)), Some(Value::Num(2.0)));
        // `==` as at run time: exact.
        assert_eq!(binary_value(BinOp::Eq, Value::Num(0.1 + 0.2), Value::Num(0.3)), Some(Value::Bool(false)));
    }

    #[test]
    fn plural_words() {
        assert_eq!(plural(1, "argument"), "1 argument");
    }
}
