//! Top-level items: duplicates, annotations and their constraints, attrs, consts,
//! functions, presets, rules, tests and the start rule.

use super::HashMap;
use super::{did_you_mean, given, or_list, takes, Checker, Cx, Place, Ty, Value};
use crate::ast::{Annotation, Assign, ExprKind, Ident, Item, TestStmt};
use crate::diag::Diagnostic;
use crate::lang::codes::Code;
use crate::span::Span;

/// An annotation the language knows.
struct AnnotationSig {
    name: &'static str,
    min: usize,
    max: Option<usize>,
    /// The kinds of item it may stand on.
    places: &'static [&'static str],
    /// Its form, for messages.
    form: &'static str,
}

const fn ann(
    name: &'static str,
    min: usize,
    max: Option<usize>,
    places: &'static [&'static str],
    form: &'static str,
) -> AnnotationSig {
    AnnotationSig { name, min, max, places, form }
}

/// The annotations the language knows.
const ANNOTATIONS: &[AnnotationSig] = &[
    ann("StartRule", 0, Some(0), &["rule"], "@StartRule"),
    ann("Range", 2, Some(2), &["attr"], "@Range(lo, hi)"),
    ann("Enum", 1, None, &["attr"], "@Enum(a, b, …)"),
    ann("Description", 1, Some(1), &["attr", "const", "function", "rule"], "@Description(\"text\")"),
    ann("Group", 1, Some(2), &["attr"], "@Group(\"name\" [, order])"),
    ann("Order", 1, Some(1), &["attr"], "@Order(n)"),
    ann("Hidden", 0, Some(0), &["attr"], "@Hidden"),
];

impl<'p> Checker<'p> {
    /// Reports every name defined twice in module `m`, pointing back at the first.
    pub(crate) fn duplicates(&mut self, m: usize) {
        let mut seen: HashMap<(&str, &'p str), (Span, &str)> = HashMap::default();
        for item in self.items_of(m) {
            let (space, kind, name, span) = match item {
                Item::Import(i) => ("import", "import alias", i.alias.name.as_str(), i.alias.span),
                Item::Attr(a) => ("value", "attr", a.name.name.as_str(), a.name.span),
                Item::Const(c) => ("value", "const", c.name.name.as_str(), c.name.span),
                Item::Func(f) => ("function", "function", f.name.name.as_str(), f.name.span),
                Item::Preset(p) => ("preset", "preset", p.name.name.as_str(), p.name.span),
                Item::Rule(r) => ("rule", "rule", r.name.name.as_str(), r.name.span),
                Item::Test(t) => ("test", "test", t.name.as_str(), t.name_span),
            };
            match seen.get(&(space, name)).copied() {
                Some((first, first_kind)) => {
                    let what = if space == "test" {
                        format!("test {name:?}")
                    } else if first_kind != kind {
                        format!(
                            "`{name}` is defined twice, as {} {first_kind} and as {} {kind}",
                            article(first_kind),
                            article(kind)
                        )
                    } else {
                        format!("{kind} `{name}`")
                    };
                    if first_kind != kind {
                        self.report(
                            Diagnostic::error(Code::Duplicate, span, what)
                                .with_label("defined again here")
                                .with_secondary(first, "first defined here")
                                .with_help("attrs and consts share one set of names; rename one of them"),
                        );
                    } else {
                        self.duplicate(&what, span, first);
                    }
                }
                None => {
                    seen.insert((space, name), (span, kind));
                }
            }
        }
    }

    fn duplicate(&mut self, what: &str, span: Span, first: Span) {
        self.report(
            Diagnostic::error(Code::Duplicate, span, format!("{what} is defined twice"))
                .with_label("defined again here")
                .with_secondary(first, "first defined here")
                .with_help("rename one of them, or remove it"),
        );
    }

    fn duplicate_names(&mut self, names: &[Ident], what: &str) {
        for (i, p) in names.iter().enumerate() {
            if let Some(first) = names[..i].iter().find(|q| q.name == p.name) {
                self.duplicate(&format!("{what} `{}`", p.name), p.span, first.span);
            }
        }
    }

    /// The annotations of every item of module `m`; first, so that presets and tests
    /// written before an attr still see its constraints.
    pub(crate) fn all_annotations(&mut self, m: usize) {
        for (i, item) in self.items_of(m).iter().enumerate() {
            match item {
                Item::Attr(a) => self.annotations(&a.annotations, "attr", m, i),
                Item::Const(c) => self.annotations(&c.annotations, "const", m, i),
                Item::Func(f) => self.annotations(&f.annotations, "function", m, i),
                Item::Rule(r) => self.annotations(&r.annotations, "rule", m, i),
                Item::Import(_) | Item::Preset(_) | Item::Test(_) => {}
            }
        }
    }

    /// Every item of module `m` except tests.
    pub(crate) fn items(&mut self, m: usize) {
        let items = self.items_of(m);
        for (i, item) in items.iter().enumerate() {
            match item {
                Item::Import(_) | Item::Test(_) => {}
                Item::Attr(a) => {
                    let t = self.expr(&a.value, Cx::new(m, i, Place::Global, &[]));
                    self.attr_default(m, i, t);
                }
                Item::Const(c) => {
                    self.expr(&c.value, Cx::new(m, i, Place::Global, &[]));
                }
                Item::Func(f) => {
                    self.duplicate_names(&f.params, "parameter");
                    self.expr(&f.body, Cx::new(m, i, Place::Function, &f.params));
                }
                Item::Preset(p) => {
                    let mut seen: HashMap<&str, Span> = HashMap::default();
                    for a in &p.assigns {
                        if let Some(first) = seen.insert(a.name.name.as_str(), a.name.span) {
                            self.report(
                                Diagnostic::error(
                                    Code::Duplicate,
                                    a.name.span,
                                    format!("preset `{}` sets `{}` twice", p.name.name, a.name.name),
                                )
                                .with_label("set again here")
                                .with_secondary(first, "first set here")
                                .with_help("keep one of the two"),
                            );
                        }
                        self.assign(m, i, a, "a preset", None);
                    }
                }
                Item::Rule(r) => {
                    self.duplicate_names(&r.params, "parameter");
                    if r.is_start() && !r.params.is_empty() {
                        let ps: Vec<&str> = r.params.iter().map(|p| p.name.as_str()).collect();
                        self.report(
                            Diagnostic::error(
                                Code::StartRule,
                                r.name.span,
                                format!("the start rule `{}` cannot take parameters", r.name.name),
                            )
                            .with_label(format!("takes ({})", ps.join(", ")))
                            .with_help("a derivation starts with no arguments to pass; start from a rule without parameters that calls this one"),
                        );
                    }
                    self.body(&r.body, Cx::new(m, i, Place::Rule, &r.params), (m, i));
                    self.shape_names.insert(r.name.name.as_str().into());
                }
            }
        }
    }

    /// Checks the annotations of one item of kind `kind` ("attr", "rule", …).
    fn annotations(&mut self, anns: &'p [Annotation], kind: &str, m: usize, item: usize) {
        let mut seen: HashMap<&str, Span> = HashMap::default();
        for a in anns {
            let n = a.name.name.as_str();
            let Some(&AnnotationSig { min, max, places, form, .. }) = ANNOTATIONS.iter().find(|x| x.name == n) else {
                let help = did_you_mean(n, ANNOTATIONS.iter().map(|x| x.name))
                    .map(|h| h.replacen('`', "`@", 1))
                    .unwrap_or_else(|| {
                        format!(
                            "the annotations are {}",
                            or_list(&ANNOTATIONS.iter().map(|x| x.form).collect::<Vec<_>>(), false)
                        )
                    });
                self.report(
                    Diagnostic::error(Code::UnknownAnnotation, a.name.span, format!("unknown annotation `@{n}`"))
                        .with_label("not an annotation")
                        .with_help(help),
                );
                continue;
            };
            if let Some(first) = seen.insert(n, a.span) {
                self.report(
                    Diagnostic::error(Code::Annotation, a.span, format!("`@{n}` is written twice on this {kind}"))
                        .with_label("again here")
                        .with_secondary(first, "first here")
                        .with_help("keep one of them"),
                );
                continue;
            }
            if !places.contains(&kind) {
                self.report(
                    Diagnostic::error(Code::Annotation, a.span, format!("`@{n}` does not apply to a {kind}"))
                        .with_label(format!("on a {kind}"))
                        .with_help(format!(
                            "`@{n}` applies to {}",
                            or_list(
                                &places
                                    .iter()
                                    .map(|p| format!("{p}s"))
                                    .collect::<Vec<_>>()
                                    .iter()
                                    .map(String::as_str)
                                    .collect::<Vec<_>>(),
                                false
                            )
                        )),
                );
                continue;
            }
            let n_args = a.args.len();
            if n_args < min || max.is_some_and(|x| n_args > x) {
                let span = if n_args == 0 { a.span } else { a.args[0].span.to(a.args[n_args - 1].span) };
                self.report(
                    Diagnostic::error(
                        Code::Annotation,
                        span,
                        format!("`@{n}` takes {}, but {}", takes(min, max), given(n_args)),
                    )
                    .with_label("wrong number of arguments")
                    .with_help(format!("write it as `{form}`")),
                );
                continue;
            }
            let cx = Cx::new(m, item, Place::Global, &[]);
            let mut values = Vec::with_capacity(n_args);
            for arg in &a.args {
                self.expr(arg, cx);
                match self.eval(arg, cx) {
                    Some(v) => values.push(Some(v)),
                    None => {
                        self.report(
                            Diagnostic::error(
                                Code::Annotation,
                                arg.span,
                                format!("the arguments of `@{n}` must be constants"),
                            )
                            .with_label("not a constant")
                            .with_help("write a number, a string or a boolean, or the name of a const"),
                        );
                        values.push(None);
                    }
                }
            }
            let want = |i: usize| -> Option<Ty> {
                match (n, i) {
                    ("Range", _) | ("Order", _) | ("Group", 1) => Some(Ty::Num),
                    ("Description", _) | ("Group", 0) => Some(Ty::Str),
                    _ => None,
                }
            };
            let mut ok = values.iter().all(Option::is_some);
            for (i, v) in values.iter().enumerate() {
                if let (Some(v), Some(w)) = (v, want(i)) {
                    if v.ty() != w {
                        ok = false;
                        self.report(
                            Diagnostic::error(
                                Code::Annotation,
                                a.args[i].span,
                                format!("`@{n}` expects {} here, but this is {}", w.noun(), v.ty().noun()),
                            )
                            .with_label(format!("this is {}", v.ty().noun()))
                            .with_help(format!("write it as `{form}`")),
                        );
                    }
                }
            }
            if !ok {
                continue;
            }
            let values: Vec<Value> = values.into_iter().flatten().collect();
            match n {
                "Range" => {
                    let (Value::Num(lo), Value::Num(hi)) = (&values[0], &values[1]) else {
                        continue;
                    };
                    if lo > hi {
                        self.report(
                            Diagnostic::error(
                                Code::Range,
                                a.args[0].span.to(a.args[1].span),
                                format!("`@Range` goes from {} down to {}", super::fmt_num(*lo), super::fmt_num(*hi)),
                            )
                            .with_label("the low end is above the high end")
                            .with_help(format!(
                                "write `@Range({}, {})`",
                                super::fmt_num(*hi),
                                super::fmt_num(*lo)
                            )),
                        );
                        continue;
                    }
                    self.attr_rules[m].entry(item).or_default().range = Some((*lo, *hi));
                }
                "Enum" => {
                    let first = values[0].ty();
                    let mut same = true;
                    for (i, v) in values.iter().enumerate().skip(1) {
                        if v.ty() != first {
                            same = false;
                            self.report(
                                Diagnostic::error(
                                    Code::Enum,
                                    a.args[i].span,
                                    format!(
                                        "the values of `@Enum` must all be of one type, but this one is {}",
                                        v.ty().noun()
                                    ),
                                )
                                .with_label(format!("this is {}", v.ty().noun()))
                                .with_secondary(a.args[0].span, format!("the first is {}", first.noun())),
                            );
                        }
                    }
                    if same {
                        self.attr_rules[m].entry(item).or_default().enumeration = Some(values);
                    }
                }
                _ => {}
            }
        }
    }

    /// Checks an attr's default against its `@Range` / `@Enum`.
    fn attr_default(&mut self, m: usize, item: usize, t: Option<Ty>) {
        let Item::Attr(a) = &self.items_of(m)[item] else {
            return;
        };
        let Some(rules) = self.attr_rules[m].get(&item).cloned() else {
            return;
        };
        let value = self.eval(&a.value, Cx::new(m, item, Place::Global, &[]));
        let t = value.as_ref().map(Value::ty).or(t);
        let ann_span =
            |name: &str| a.annotations.iter().find(|x| x.name.name == name).map(|x| x.span).unwrap_or(a.name.span);
        if let Some((lo, hi)) = rules.range {
            if let Some(t) = t.filter(|t| *t != Ty::Num) {
                self.report(
                    Diagnostic::error(
                        Code::Range,
                        a.value.span,
                        format!(
                            "attr `{}` has a `@Range`, so its value must be a number, but it is {}",
                            a.name.name,
                            t.noun()
                        ),
                    )
                    .with_label(format!("this is {}", t.noun()))
                    .with_secondary(ann_span("Range"), "the range"),
                );
            } else if let Some(Value::Num(v)) = value {
                if v < lo || v > hi {
                    self.report(
                        Diagnostic::error(
                            Code::Range,
                            a.value.span,
                            format!("the default of `{}` is outside its `@Range`", a.name.name),
                        )
                        .with_label(format!(
                            "{} is not between {} and {}",
                            super::fmt_num(v),
                            super::fmt_num(lo),
                            super::fmt_num(hi)
                        ))
                        .with_secondary(ann_span("Range"), "the range"),
                    );
                }
            }
        }
        if let Some(values) = &rules.enumeration {
            let et = values[0].ty();
            if let Some(t) = t.filter(|t| *t != et) {
                self.report(
                    Diagnostic::error(
                        Code::Enum,
                        ann_span("Enum"),
                        format!(
                            "the `@Enum` of `{}` lists {}s, but its value is {}",
                            a.name.name,
                            ty_word(et),
                            t.noun()
                        ),
                    )
                    .with_label(format!("{}s", ty_word(et)))
                    .with_secondary(a.value.span, format!("this is {}", t.noun()))
                    .with_help("list values of the attr's type"),
                );
            } else if let Some(v) = &value {
                if !values.iter().any(|x| x.same(v)) {
                    let shown: Vec<String> = values.iter().map(Value::show).collect();
                    self.report(
                        Diagnostic::error(
                            Code::Enum,
                            a.value.span,
                            format!("the default of `{}` is not one of its `@Enum` values", a.name.name),
                        )
                        .with_label(format!("{} is not listed", v.show()))
                        .with_secondary(ann_span("Enum"), "the allowed values")
                        .with_help(format!(
                            "use one of {}, or add it to the list",
                            or_list(&shown.iter().map(String::as_str).collect::<Vec<_>>(), false)
                        )),
                    );
                }
            }
        }
    }

    /// `name = value` in a preset or after `set` in a test: the attr must exist, and a
    /// constant value must fit its type, `@Range` and `@Enum`. A test's value outside the
    /// `@Range`/`@Enum` is that test's failure, not the file's: `in_test` says whether the
    /// test expects an error (then nothing is said here) or not (then a warning).
    fn assign(&mut self, m: usize, item: usize, a: &'p Assign, whose: &str, in_test: Option<bool>) {
        let cx = Cx::new(m, item, Place::Global, &[]);
        let t = self.expr(&a.value, cx);
        let syms = &self.syms[m];
        let Some(&attr) = syms.attrs.get(&a.name.name) else {
            let (message, label) = if syms.consts.contains_key(&a.name.name) {
                (format!("`{}` is a const; {whose} can only set attrs", a.name.name), "a const")
            } else {
                (format!("unknown attr `{}`", a.name.name), "no attr of this name")
            };
            let help = did_you_mean(&a.name.name, syms.attrs.keys().map(String::as_str));
            self.report(
                Diagnostic::error(Code::UnknownAttr, a.name.span, message).with_label(label).with_help_opt(help),
            );
            return;
        };
        let Item::Attr(decl) = &self.items_of(m)[attr] else {
            return;
        };
        let value = self.eval(&a.value, cx);
        let t = value.as_ref().map(Value::ty).or(t);
        let default_t = self
            .eval(&decl.value, Cx::new(m, attr, Place::Global, &[]))
            .map(|v| v.ty())
            .or_else(|| self.decl_type(m, attr, a.name.span));
        if let (Some(t), Some(d)) = (t, default_t) {
            if t != d {
                self.report(
                    Diagnostic::error(
                        Code::Type,
                        a.value.span,
                        format!("`{}` is {}, but this is {}", a.name.name, d.noun(), t.noun()),
                    )
                    .with_label(format!("this is {}", t.noun()))
                    .with_secondary(decl.value.span, format!("the attr's default is {}", d.noun())),
                );
                return;
            }
        }
        let Some(v) = value else { return };
        let Some(rules) = self.attr_rules[m].get(&attr).cloned() else {
            return;
        };
        let mut bad = Vec::new();
        if let (Some((lo, hi)), Value::Num(x)) = (rules.range, &v) {
            if *x < lo || *x > hi {
                bad.push(
                    Diagnostic::error(
                        Code::Range,
                        a.value.span,
                        format!("{} is outside the `@Range` of `{}`", super::fmt_num(*x), a.name.name),
                    )
                    .with_label(format!("not between {} and {}", super::fmt_num(lo), super::fmt_num(hi)))
                    .with_secondary(decl.name.span, "the attr"),
                );
            }
        }
        if let Some(values) = &rules.enumeration {
            if !values.iter().any(|x| x.same(&v)) {
                let shown: Vec<String> = values.iter().map(Value::show).collect();
                bad.push(
                    Diagnostic::error(
                        Code::Enum,
                        a.value.span,
                        format!("{} is not one of the `@Enum` values of `{}`", v.show(), a.name.name),
                    )
                    .with_label(format!(
                        "expected {}",
                        or_list(&shown.iter().map(String::as_str).collect::<Vec<_>>(), false)
                    ))
                    .with_secondary(decl.name.span, "the attr"),
                );
            }
        }
        for d in bad {
            match in_test {
                None => self.report(d),
                Some(true) => {}
                Some(false) => {
                    let d = Diagnostic { severity: crate::diag::Severity::Warning, ..d }
                        .with_help("this test fails with this error; add `expect error` if that is what it checks");
                    self.report(d);
                }
            }
        }
    }

    /// The `test` blocks of module `m`.
    pub(crate) fn tests(&mut self, m: usize) {
        for (i, item) in self.items_of(m).iter().enumerate() {
            let Item::Test(t) = item else { continue };
            let cx = Cx::new(m, i, Place::Test, &[]);
            let mut started = false;
            let expects_error = t
                .stmts
                .iter()
                .any(|s| matches!(s, TestStmt::Expect(e) if matches!(e.kind, crate::ast::ExpectKind::Error(..))));
            for stmt in &t.stmts {
                match stmt {
                    TestStmt::Set(a) => self.assign(m, i, a, "a test", Some(expects_error)),
                    TestStmt::Seed(e, _) => {
                        let ty = self.expr(e, cx);
                        self.expect_ty(ty, Ty::Num, e.span, "`seed` expects");
                    }
                    TestStmt::Preset(p, _) => {
                        if !self.syms[m].presets.contains_key(&p.name) {
                            let names: Vec<&str> = self.syms[m].presets.keys().map(|s| s.as_str()).collect();
                            let help = crate::diag::nearest(&p.name, names.iter().copied(), 3)
                                .map(|n| format!("did you mean `{n}`?"))
                                .unwrap_or_else(|| "define it with `preset name { … }`".into());
                            self.report(
                                Diagnostic::error(Code::UnknownPreset, p.span, format!("unknown preset `{}`", p.name))
                                    .with_help(help),
                            );
                        }
                    }
                    TestStmt::Start(s) => {
                        started = true;
                        self.test_start(m, s, cx);
                    }
                    TestStmt::Expect(e) => match &e.kind {
                        crate::ast::ExpectKind::Cond(c) => {
                            let ty = self.expr(c, cx);
                            if let Some(t) = ty.filter(|t| *t != Ty::Bool) {
                                self.report(
                                    Diagnostic::error(
                                        Code::Type,
                                        c.span,
                                        format!("`expect` needs a condition, but this is {}", t.noun()),
                                    )
                                    .with_label(format!("this is {}", t.noun()))
                                    .with_help("compare it with the value you expect, e.g. `expect count(Tap) == 16`"),
                                );
                            }
                        }
                        crate::ast::ExpectKind::Approx { left, right, tol } => {
                            for x in [left, right, tol] {
                                let ty = self.expr(x, cx);
                                self.expect_ty(ty, Ty::Num, x.span, "`≈` compares numbers; it needs");
                            }
                        }
                        crate::ast::ExpectKind::Error(text, span) => {
                            use crate::lang::codes::Code;
                            if text.starts_with(crate::lang::codes::PREFIX) && Code::from_name(text).is_none() {
                                let help = did_you_mean(text, Code::ALL.iter().map(|c| c.name()));
                                self.report(
                                    Diagnostic::error(
                                        Code::UnknownCode,
                                        *span,
                                        format!("no diagnostic has the code `{text}`"),
                                    )
                                    .with_label("not a code")
                                    .with_help_opt(help),
                                );
                            }
                        }
                    },
                }
            }
            if !started {
                if let Some(s) = self.syms[m].start {
                    self.roots.push((m, s));
                }
            }
        }
    }

    fn test_start(&mut self, m: usize, s: &'p crate::ast::StartStmt, cx: Cx<'p>) {
        let id = &s.rule.name;
        let target = match &s.rule.module {
            Some(alias) => match self.alias(alias, m) {
                Some(tm) => match self.syms[tm].rules.get(&id.name) {
                    Some(r) => Some((tm, r.item)),
                    None => {
                        self.unknown_rule_in(alias, tm, id);
                        None
                    }
                },
                None => None,
            },
            None => match self.syms[m].rules.get(&id.name) {
                Some(r) => Some((m, r.item)),
                None => {
                    let help = did_you_mean(&id.name, self.syms[m].rules.keys().map(String::as_str));
                    self.report(
                        Diagnostic::error(Code::UnknownRule, id.span, format!("unknown rule `{}`", id.name))
                            .with_label("a test starts from a rule, and no rule has this name")
                            .with_help_opt(help),
                    );
                    None
                }
            },
        };
        if let Some((tm, item)) = target {
            self.roots.push((tm, item));
            if let Item::Rule(r) = &self.items_of(tm)[item] {
                let want = r.params.len();
                let got = s.args.as_ref().map_or(0, Vec::len);
                if want != got {
                    let ps: Vec<&str> = r.params.iter().map(|p| p.name.as_str()).collect();
                    self.report(
                        Diagnostic::error(
                            Code::Arity,
                            s.rule.span.to(super::exprs::args_span(s.args.as_deref().unwrap_or(&[]), s.rule.span)),
                            format!(
                                "rule `{}` takes {}, but {}",
                                s.rule.display(),
                                takes(want, Some(want)),
                                given(got)
                            ),
                        )
                        .with_label("wrong number of arguments")
                        .with_secondary(r.name.span, "defined here")
                        .with_help(if want == 0 {
                            format!("write `start {}`", s.rule.display())
                        } else {
                            format!("write `start {}({})`", s.rule.display(), ps.join(", "))
                        }),
                    );
                }
            }
        }
        self.exprs(s.args.as_deref().unwrap_or(&[]), cx);
        if let Some(on) = &s.on {
            let shapes = super::ops::START_SHAPES;
            match &on.kind {
                ExprKind::Call { module: None, name, args } => match shapes.iter().find(|x| x.0 == name.name) {
                    Some(&(n, _, count, form)) => {
                        if args.len() != count {
                            self.report(
                                Diagnostic::error(
                                    Code::Arity,
                                    on.span,
                                    format!("`{n}` takes {}, but {}", takes(count, Some(count)), given(args.len())),
                                )
                                .with_label("wrong number of arguments")
                                .with_help(format!("write it as `{form}`")),
                            );
                        }
                        for a in args {
                            let t = self.expr(a, cx);
                            self.expect_ty(t, Ty::Num, a.span, format_args!("`{n}` expects"));
                        }
                    }
                    None => self.bad_start_shape(on.span, Some(&name.name)),
                },
                _ => self.bad_start_shape(on.span, None),
            }
        }
    }

    fn bad_start_shape(&mut self, span: Span, name: Option<&str>) {
        let forms: Vec<&str> = super::ops::START_SHAPES.iter().map(|x| x.3).collect();
        let help = name.and_then(|n| did_you_mean(n, super::ops::START_SHAPES.iter().map(|x| x.0)));
        self.report(
            Diagnostic::error(
                Code::UnknownFunction,
                span,
                "a test starts on a box, a rectangle, an n-gon, a circle or a face",
            )
            .with_label(format!("expected {}", or_list(&forms, false)))
            .with_help_opt(help),
        );
    }

    /// The root module needs exactly one `@StartRule` when it has rules.
    pub(crate) fn start_rules(&mut self) {
        let Some(root) = self.program.modules.first() else {
            return;
        };
        let mut starts = Vec::new();
        let mut first_rule = None;
        for (i, item) in root.ast.items.iter().enumerate() {
            if let Item::Rule(r) = item {
                first_rule.get_or_insert(r.name.span);
                if r.is_start() {
                    starts.push((i, r.name.span));
                }
            }
        }
        let Some(first_rule) = first_rule else { return };
        // `@Startrule` was already reported as an unknown annotation, with the right name.
        let misspelt = root.ast.items.iter().any(|i| match i {
            Item::Rule(r) => r
                .annotations
                .iter()
                .any(|a| a.name.name != "StartRule" && crate::diag::nearest(&a.name.name, ["StartRule"], 3).is_some()),
            _ => false,
        });
        if starts.is_empty() && misspelt {
            return;
        }
        match starts.as_slice() {
            [] => self.report(
                Diagnostic::error(Code::NoStartRule, first_rule, "this file has rules but no start rule")
                    .with_label("the derivation could start here, but nothing says so")
                    .with_help("mark the rule to start from with @StartRule"),
            ),
            [(i, _)] => self.roots.push((0, *i)),
            [(i, first), rest @ ..] => {
                self.roots.push((0, *i));
                for (_, span) in rest {
                    self.report(
                        Diagnostic::error(Code::StartRule, *span, "more than one rule is marked @StartRule")
                            .with_label("another start rule")
                            .with_secondary(*first, "the first start rule")
                            .with_help("keep @StartRule on one rule only"),
                    );
                }
            }
        }
    }
}

fn ty_word(t: Ty) -> &'static str {
    match t {
        Ty::Num => "number",
        Ty::Str => "string",
        Ty::Bool => "boolean",
        Ty::Bbox => "bounding box",
        Ty::Vec3 => "vector",
        Ty::Report => "report",
    }
}

fn article(kind: &str) -> &'static str {
    if kind.starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    }
}
