//! Rule bodies: sequences, operations and their blocks, successors, `case` and
//! stochastic choices.

use super::exprs::args_span;
use super::ops::{self, Arg, BlockUse, OpSig};
use super::{did_you_mean, given, is_lower_initial, or_list, plural, takes, Checker, Cx, Ty, Value};
use crate::ast::{
    Block, Body, Entry, EntryItem, Expr, ExprKind, Head, Ident, Item, OpCall, Seq, SizeKind, Stmt, Successor,
};
use crate::diag::Diagnostic;
use crate::lang::codes::Code;
use crate::lang::names::Cutter;
use crate::span::Span;

/// The rule whose body is being walked: its successors become edges from it.
pub(crate) type RuleKey = (usize, usize);

impl<'p> Checker<'p> {
    pub(crate) fn body(&mut self, b: &'p Body, cx: Cx<'p>, from: RuleKey) {
        match b {
            Body::Seq(s) => self.seq(s, cx, from),
            Body::Case(c) => {
                let mut always: Option<Span> = None;
                let mut reported = false;
                for br in &c.branches {
                    if let (Some(t), false) = (always, reported) {
                        self.unreachable(br.span, t, "case");
                        reported = true;
                    }
                    let t = self.expr(&br.cond, cx);
                    self.condition(t, br.cond.span);
                    if matches!(br.cond.kind, ExprKind::Bool(true)) && always.is_none() {
                        always = Some(br.cond.span);
                    }
                    self.body(&br.body, cx, from);
                }
                if let Some(o) = &c.otherwise {
                    if let (Some(t), false) = (always, reported) {
                        self.unreachable(o.span(), t, "else");
                    }
                    self.body(o, cx, from);
                }
            }
            Body::Stochastic(s) => {
                let mut sum = Some(0.0);
                let mut over = false;
                for br in &s.branches {
                    let t = self.expr(&br.weight, cx);
                    self.expect_ty(t, Ty::Num, br.weight.span, "a weight must be");
                    match self.eval(&br.weight, cx) {
                        Some(Value::Num(w)) => {
                            if w < 0.0 {
                                self.report(
                                    Diagnostic::error(
                                        Code::Weight,
                                        br.weight.span,
                                        format!("a weight cannot be negative, but this one is {} %", super::fmt_num(w)),
                                    )
                                    .with_label("negative weight")
                                    .with_help("weights are percentages between 0 and 100"),
                                );
                            }
                            if let Some(total) = sum.as_mut() {
                                *total += w;
                                if *total > 100.0 + 1e-9 && !over {
                                    over = true;
                                    self.report(
                                        Diagnostic::error(
                                            Code::Weight,
                                            br.weight.span,
                                            "the weights of this choice add up to more than 100 %",
                                        )
                                        .with_label(format!("the total reaches {} % here", super::fmt_num(*total)))
                                        .with_help("weights are percentages of one choice; lower them, and let `else:` take the rest"),
                                    );
                                }
                            }
                        }
                        _ => sum = None,
                    }
                    self.body(&br.body, cx, from);
                }
                if let Some(o) = &s.otherwise {
                    self.body(o, cx, from);
                }
            }
        }
    }

    fn seq(&mut self, s: &'p Seq, cx: Cx<'p>, from: RuleKey) {
        for stmt in &s.stmts {
            match stmt {
                Stmt::Op(o) => self.op_call(o, cx, from),
                Stmt::Successor(s) => self.successor(s, cx, from),
                Stmt::Push(inner) => {
                    if !inner.stmts.is_empty() && !makes_something(inner) {
                        self.report(
                            Diagnostic::warning(Code::NoEffect, inner.span, "this branch makes nothing")
                                .with_label("its statements end without a successor")
                                .with_help(
                                    "`[ … ]` works on a copy that is thrown away at `]`; end it with a successor to \
                                     keep what it made: `[ t(0, 3, 0) i(\"sphere\") Crown ]`",
                                ),
                        );
                    }
                    self.seq(inner, cx, from)
                }
                Stmt::Nil(_) => {}
            }
        }
    }

    /// A later `comp` or `offset` entry whose selector an earlier entry already takes
    /// selects nothing: each component goes to the first entry that selects it.
    /// `setback`'s `all` takes every edge but not the remainder, and its `side` only the
    /// left and right edges.
    fn unreachable_selectors(&mut self, entries: &'p [Entry], setback: bool) {
        let mut seen: Vec<&'p Ident> = Vec::new();
        for entry in entries {
            let Entry::Item(EntryItem { head: Some(Head::Selector(id)), .. }) = entry else { continue };
            let covers = |earlier: &str, later: &str| {
                earlier == later
                    || (earlier == "all" && !(setback && later == "remainder"))
                    || (earlier == "side" && matches!(later, "left" | "right"))
                    || (earlier == "side" && !setback && matches!(later, "front" | "back"))
            };
            if let Some(first) = seen.iter().find(|e| covers(&e.name, &id.name)) {
                self.report(
                    Diagnostic::warning(Code::Unreachable, id.span, format!("`{}` selects nothing here", id.name))
                        .with_label("an earlier entry takes these components")
                        .with_secondary(first.span, format!("`{}` takes them first", first.name))
                        .with_help(
                            "each component goes to the first entry that selects it: put the narrower selector first",
                        ),
                );
            }
            seen.push(id);
        }
    }

    fn successor(&mut self, s: &'p Successor, cx: Cx<'p>, from: RuleKey) {
        let id = &s.rule.name;
        let args = s.args.as_deref().unwrap_or(&[]);
        if let Some(alias) = &s.rule.module {
            if let Some(m) = self.alias(alias, cx.module) {
                match self.syms[m].rules.get(&id.name).copied() {
                    Some(r) => {
                        self.edges[from.0][from.1].push((m, r.item));
                        self.rule_arity(m, r.item, s);
                    }
                    None => self.unknown_rule_in(alias, m, id),
                }
            }
            self.exprs(args, cx);
            return;
        }
        let name = id.name.as_str();
        if let Some(r) = self.syms[cx.module].rules.get(name).copied() {
            self.edges[from.0][from.1].push((cx.module, r.item));
            self.rule_arity(cx.module, r.item, s);
            self.exprs(args, cx);
            return;
        }
        if let Some(sig) = ops::op(name) {
            // The parser lowers calls of operations to `Stmt::Op`; a bare `extrude` lands here.
            self.report(
                Diagnostic::error(Code::Arity, s.span, format!("operation `{name}` needs its arguments"))
                    .with_label("written without arguments")
                    .with_help(write_as(sig.summary)),
            );
        } else if is_lower_initial(name) && s.args.is_some() {
            self.unknown_operation(id, cx);
        } else if s.args.is_some() {
            // A terminal takes no arguments: `C(1, 2)` names a rule, or is a mistake. The
            // compiler refuses it too (found by the differential test, check/differential.rs).
            let rules = self.syms[cx.module].rules.keys().map(String::as_str);
            let help = did_you_mean(name, rules);
            self.report(
                Diagnostic::error(Code::UnknownRule, id.span, format!("unknown rule `{name}`"))
                    .with_label("called with arguments, but no rule has this name")
                    .with_help(
                        help.unwrap_or_else(|| format!("define it: `{name}(a, b) --> …`, or drop the arguments")),
                    ),
            );
        } else {
            self.terminals.push((cx.module, name, id.span));
            self.shape_names.insert(name.into());
        }
        self.exprs(args, cx);
    }

    fn unknown_operation(&mut self, id: &Ident, cx: Cx<'p>) {
        let name = id.name.as_str();
        let syms = &self.syms[cx.module];
        let d = if syms.functions.contains_key(name) || ops::function(name).is_some() {
            Diagnostic::error(Code::UnknownOperation, id.span, format!("`{name}` is a function, not an operation"))
                .with_label("functions compute values inside expressions")
                .with_help(format!("use its value as an argument, e.g. `extrude({name}(…))`"))
        } else if let Some(help) = crate::lang::cga::operation(name) {
            Diagnostic::error(Code::UnknownOperation, id.span, format!("unknown operation `{name}`"))
                .with_label("a CGA name")
                .with_help(help)
        } else if let Some(help) = did_you_mean(name, ops::OPS.iter().map(|o| o.name)) {
            Diagnostic::error(Code::UnknownOperation, id.span, format!("unknown operation `{name}`"))
                .with_label("no operation has this name")
                .with_help(help)
        } else {
            Diagnostic::error(Code::UnknownOperation, id.span, format!("unknown operation or rule `{name}`"))
                .with_label("no operation or rule has this name")
                .with_help_opt(did_you_mean(name, syms.rules.keys().map(String::as_str)).or_else(|| {
                    Some("define a rule of this name, or see the list of operations in the language reference".into())
                }))
        };
        self.report(d);
    }

    /// A successor naming a rule: the argument count must match its parameters.
    fn rule_arity(&mut self, m: usize, item: usize, s: &Successor) {
        let Item::Rule(r) = &self.items_of(m)[item] else {
            return;
        };
        let want = r.params.len();
        let got = s.args.as_ref().map_or(0, Vec::len);
        if want == got {
            return;
        }
        let params: Vec<&str> = r.params.iter().map(|p| p.name.as_str()).collect();
        let form = format!("{}({})", s.rule.display(), params.join(", "));
        let (message, span, label) = if want == 0 {
            (
                format!("rule `{}` takes no arguments, but {}", s.rule.display(), given(got)),
                args_span(s.args.as_deref().unwrap_or(&[]), s.span),
                "extra arguments".to_string(),
            )
        } else {
            let span = match &s.args {
                Some(a) if a.len() > want => args_span(&a[want..], s.span),
                _ => s.span,
            };
            (
                format!(
                    "rule `{}` takes {} ({}), but {}",
                    s.rule.display(),
                    plural(want, "argument"),
                    params.join(", "),
                    given(got)
                ),
                span,
                if got > want { "extra arguments".into() } else { format!("expected {}", plural(want, "argument")) },
            )
        };
        let help =
            if want == 0 { format!("write `{}` alone", s.rule.display()) } else { format!("pass them as in `{form}`") };
        self.report(
            Diagnostic::error(Code::Arity, span, message)
                .with_label(label)
                .with_secondary(r.name.span, "defined here")
                .with_help(help),
        );
    }

    fn op_call(&mut self, o: &'p OpCall, cx: Cx<'p>, from: RuleKey) {
        let name = o.name.name.as_str();
        let Some(sig) = ops::op(name) else {
            // Only if the parser's list of operations and the table disagree.
            self.unknown_operation(&o.name, cx);
            self.exprs(&o.args, cx);
            if let Some(b) = &o.block {
                self.entries(None, None, &b.entries, cx, from);
            }
            return;
        };
        self.op_arity(sig, o);
        let mut word = None;
        for (i, a) in o.args.iter().enumerate() {
            match sig.arg(i) {
                Arg::Word if i == 0 => word = self.word(sig, a),
                Arg::Str if self.unquoted(name, a, cx) => {}
                Arg::Any if name == "color" && o.args.len() == 1 && self.unquoted(name, a, cx) => {}
                kind => {
                    let t = self.expr(a, Cx { relative_ok: sig.relative, ..cx });
                    let want = match kind {
                        Arg::Num => Some(Ty::Num),
                        Arg::Str => Some(Ty::Str),
                        _ => None,
                    };
                    if let Some(want) = want {
                        self.expect_ty(t, want, a.span, format_args!("`{name}` expects"));
                    }
                    self.op_value(sig, i, o.args.len(), a, cx);
                }
            }
        }
        if name == "color" && o.args.len() == 3 {
            let t = self.expr_ty_quiet(&o.args[0], cx);
            self.expect_ty(t, Ty::Num, o.args[0].span, "`color(r, g, b)` expects");
        }
        if name == "color" && o.args.len() == 1 {
            let t = self.expr_ty_quiet(&o.args[0], cx);
            if t == Some(Ty::Num) {
                self.report(
                    Diagnostic::error(
                        Code::Type,
                        o.args[0].span,
                        "`color` with one argument expects a hex string, but this is a number",
                    )
                    .with_label("this is a number")
                    .with_help("write `color(\"#rrggbb\")` or `color(r, g, b)` with values from 0 to 1"),
                );
            }
        }
        match (sig.block, &o.block) {
            (BlockUse::Required, None) => {
                self.report(
                    Diagnostic::error(Code::MissingBlock, o.span, format!("`{name}` needs a block of entries"))
                        .with_label("no `{ … }` after it")
                        .with_help(format!("for example `{}`", block_example(name))),
                );
            }
            (BlockUse::Forbidden, Some(b)) => {
                self.report(
                    Diagnostic::error(Code::UnexpectedBlock, b.span, format!("`{name}` takes no block"))
                        .with_label("unexpected block")
                        .with_help(format!(
                            "only split, repeat, radial, comp and offset have blocks; write the successors after the call: `{} A`",
                            sig.summary
                        )),
                );
                self.entries(None, None, &b.entries, cx, from);
            }
            (_, Some(b)) => self.block(sig, word, b, cx, from),
            _ => {}
        }
    }

    /// The type of an argument already checked, without reporting it again.
    fn expr_ty_quiet(&mut self, e: &'p Expr, cx: Cx<'p>) -> Option<Ty> {
        self.silent += 1;
        let t = self.expr(e, cx);
        self.silent -= 1;
        t
    }

    fn op_arity(&mut self, sig: &OpSig, o: &'p OpCall) {
        let n = o.args.len();
        if sig.name == "subtract" && sig.accepts(n) {
            if let Some(Ok(cutter)) = o.args.first().map(Cutter::written) {
                let (kind, want, form) = (cutter.name(), cutter.numbers() + 1, cutter.form());
                if want != n {
                    let span = if n > want {
                        args_span(&o.args[want..], o.span)
                    } else {
                        o.name.span.to(args_span(&o.args, o.name.span))
                    };
                    self.report(
                        Diagnostic::error(
                            Code::Arity,
                            span,
                            format!("`subtract(\"{kind}\", …)` takes {}, but {}", plural(want, "argument"), given(n)),
                        )
                        .with_label(if n > want { "extra arguments" } else { "too few arguments" })
                        .with_help(format!("write it as `{form}`")),
                    );
                }
            }
            return;
        }
        if sig.accepts(n) {
            return;
        }
        let expected = match sig.name {
            "color" => "a hex string or three numbers".to_string(),
            "revolve" => "(radius, height) pairs, at least two".to_string(),
            "uv_project" => "a plane and two tile sizes, then optionally two offsets (3 or 5)".to_string(),
            _ => takes(sig.min_args, sig.max_args),
        };
        let span = match sig.max_args {
            Some(m) if n > m => args_span(&o.args[m..], o.span),
            _ if n > sig.min_args => args_span(&o.args, o.name.span),
            _ => o.name.span.to(args_span(&o.args, o.name.span)),
        };
        let label = match sig.max_args {
            Some(m) if n > m => "extra arguments",
            _ if n < sig.min_args => "too few arguments",
            _ => "wrong number of arguments",
        };
        self.report(
            Diagnostic::error(Code::Arity, span, format!("`{}` takes {expected}, but {}", sig.name, given(n)))
                .with_label(label)
                .with_help(write_as(sig.summary)),
        );
    }

    /// The first argument of `split`, `repeat`, `center`, `comp`: a bare word.
    fn word(&mut self, sig: &OpSig, a: &'p Expr) -> Option<&'p str> {
        let words = sig.words.unwrap_or(&[]);
        let found = match &a.kind {
            ExprKind::Name(id) if words.contains(&id.name.as_str()) => return Some(id.name.as_str()),
            ExprKind::Name(id) => Some(id.name.as_str()),
            _ => None,
        };
        let label = match found {
            Some(w) => format!("`{w}` is not {}", sig.word_noun),
            None => format!("write {} here, as a bare word", sig.word_noun),
        };
        let help = found.filter(|w| w.chars().count() >= 3).and_then(|w| did_you_mean(w, words.iter().copied()));
        let help = help.or_else(|| Some(write_as(sig.summary)));
        self.report(
            Diagnostic::error(Code::BadWord, a.span, format!("expected {}: {}", sig.word_noun, or_list(words, false)))
                .with_label(label)
                .with_help_opt(help),
        );
        None
    }

    /// Checks constant string arguments against the choices an operation knows.
    fn op_value(&mut self, sig: &OpSig, i: usize, n: usize, a: &'p Expr, cx: Cx<'p>) {
        let needs = sig.choices(i).is_some() || matches!(sig.name, "i" | "insert" | "color" | "label" | "texture");
        if !needs {
            return;
        }
        if sig.name == "subtract" && i == 0 && Cutter::written(a) == Err(None) {
            // Fixed at compile time (the IR holds a `Cutter`). A wrong count or a number is
            // already reported.
            if sig.accepts(n) && matches!(self.expr_ty_quiet(a, cx), None | Some(Ty::Str)) {
                self.report(
                    Diagnostic::error(
                        Code::BadValue,
                        a.span,
                        "`subtract` names the shape it cuts with a string literal",
                    )
                    .with_label("not a string literal")
                    .with_help(
                        "the shape is fixed when the file is compiled: write subtract(\"ngon\", n, r), \
                             subtract(\"circle\", r) or subtract(\"rect\", w, d)",
                    ),
                );
            }
            return;
        }
        let Some(Value::Str(s)) = self.eval(a, cx) else {
            return;
        };
        if sig.name == "label" {
            self.shape_names.insert(s.into());
        } else if let Some(choices) = sig.choices(i) {
            if !choices.contains(&s.as_str()) {
                let help = did_you_mean(&s, choices.iter().copied()).map(|h| h.replace('`', "\""));
                self.report(
                    Diagnostic::error(Code::BadValue, a.span, format!("`{}` does not know {s:?}", sig.name))
                        .with_label(format!("expected {}", or_list(choices, true)))
                        .with_help_opt(help),
                );
            }
        } else if matches!(sig.name, "i" | "insert") {
            if !ops::asset_ok(&s) {
                let help = did_you_mean(&s, ops::BUILTIN_ASSETS.iter().copied()).map(|h| h.replace('`', "\""));
                self.report(
                    Diagnostic::error(Code::BadValue, a.span, format!("`{}` cannot insert {s:?}", sig.name))
                        .with_label(
                            "expected \"box\", \"cylinder\", \"sphere\" or a path ending in .glb, .gltf or .obj",
                        )
                        .with_help_opt(help),
                );
            }
        } else if sig.name == "texture" && !crate::lang::ops::texture_name_ok(&s) {
            self.report(
                Diagnostic::error(Code::BadValue, a.span, format!("`texture` cannot read {s:?}"))
                    .with_label("expected a path ending in .png, .jpg or .jpeg")
                    .with_help("the procedural textures are `material(\"stone\" | \"marble\" | …)`"),
            );
        } else if sig.name == "color" && n == 1 && !hex_color_ok(&s) {
            self.report(
                Diagnostic::error(Code::BadValue, a.span, format!("{s:?} is not a colour"))
                    .with_label("expected a hex colour such as \"#eeeeee\"")
                    .with_help(
                        "write `color(\"#rrggbb\")`, `color(\"#rgb\")` or `color(r, g, b)` with values from 0 to 1",
                    ),
            );
        }
    }

    fn block(&mut self, sig: &OpSig, word: Option<&'p str>, b: &'p Block, cx: Cx<'p>, from: RuleKey) {
        if matches!(sig.name, "comp" | "offset" | "setback") {
            self.unreachable_selectors(&b.entries, sig.name == "setback");
        }
        self.entries(Some(sig), word, &b.entries, cx, from);
    }

    /// The entries of a block; `sig` is `None` for a block that should not be there.
    fn entries(&mut self, sig: Option<&OpSig>, word: Option<&'p str>, entries: &'p [Entry], cx: Cx<'p>, from: RuleKey) {
        // Sizes and selectors are evaluated outside the pieces they make; the pieces
        // see `index`, `count` and `angle`.
        let outer = cx;
        let inner = Cx { in_block: cx.in_block || sig.is_some_and(ops::binds_block_names), ..cx };
        for entry in entries {
            match entry {
                Entry::Repeat(group) => {
                    if let Some(sig) = sig.filter(|s| s.name != "split") {
                        self.report(
                            Diagnostic::error(Code::Entry, group.span, format!("`{}` cannot repeat entries", sig.name))
                                .with_label("a repeat group `{ … }*`")
                                .with_help("only `split` fills its scope by repeating entries"),
                        );
                    }
                    self.entries(sig, word, &group.entries, outer, from);
                }
                Entry::Item(item) => {
                    if let Some(sig) = sig {
                        self.head(sig, word, item.head.as_ref(), item.span, outer);
                    }
                    self.body(&item.body, inner, from);
                }
            }
        }
    }

    fn head(&mut self, sig: &OpSig, word: Option<&str>, head: Option<&'p Head>, entry: Span, cx: Cx<'p>) {
        match sig.name {
            "split" => match head {
                Some(Head::Size(_, e)) => {
                    let t = self.expr(e, cx);
                    self.expect_ty(t, Ty::Num, e.span, "a size must be");
                }
                Some(Head::Selector(id)) => {
                    // `floor_h: Floor`: a name used as a size.
                    let t = self.name(id, cx);
                    self.expect_ty(t, Ty::Num, id.span, "a size must be");
                }
                None => self.report(
                    Diagnostic::error(Code::Entry, entry, "a `split` entry needs a size")
                        .with_label("no size before the piece")
                        .with_help("write `2: A` (metres), `~1: A` (stretch to fill) or `'0.5: A` (a fraction)"),
                ),
            },
            "repeat" | "radial" => {
                if let Some(h) = head {
                    let span = match h {
                        Head::Size(_, e) => e.span,
                        Head::Selector(id) => id.span,
                    };
                    let help = if sig.name == "repeat" {
                        "the size is `repeat`'s second argument: `repeat(x, 2) { A }`"
                    } else {
                        "`radial(8) { A }` turns 8 copies of the shape and makes each one an A"
                    };
                    self.report(
                        Diagnostic::error(
                            Code::Entry,
                            span,
                            format!("the entries of `{}` take no size or selector", sig.name),
                        )
                        .with_label("unexpected")
                        .with_help(help),
                    );
                }
            }
            _ if !sig.selectors.is_empty() => {
                let allowed = ops::selectors_for(sig, word);
                let indices = matches!(sig.name, "comp" | "setback");
                match head {
                    Some(Head::Selector(id)) => self.selector(sig, word, allowed, id),
                    Some(Head::Size(SizeKind::Absolute, e)) => match &e.kind {
                        ExprKind::Name(id) => self.selector(sig, word, allowed, id),
                        ExprKind::Num(n) if indices => {
                            if n.fract() != 0.0 || *n < 0.0 {
                                self.report(
                                    Diagnostic::error(
                                        Code::Entry,
                                        e.span,
                                        "a component index must be a whole number, 0 or more",
                                    )
                                    .with_label("not an index"),
                                );
                            }
                        }
                        _ if indices => {
                            let t = self.expr(e, cx);
                            self.expect_ty(t, Ty::Num, e.span, "a component index must be");
                        }
                        _ => self.bad_selector_head(sig, word, allowed, e.span),
                    },
                    Some(Head::Size(_, e)) => self.bad_selector_head(sig, word, allowed, e.span),
                    None => self.bad_selector_head(sig, word, allowed, entry),
                }
            }
            _ => {}
        }
    }

    fn selector(&mut self, sig: &OpSig, word: Option<&str>, allowed: &[&str], id: &Ident) {
        if allowed.contains(&id.name.as_str()) {
            return;
        }
        let call = describe_call(sig, word);
        let help = did_you_mean(&id.name, allowed.iter().copied()).or_else(|| {
            (sig.name == "comp" && sig.selectors.contains(&id.name.as_str()))
                .then(|| "named sides exist only for faces: `comp(f) { … }`".to_string())
        });
        self.report(
            Diagnostic::error(Code::UnknownSelector, id.span, format!("`{call}` has no selector `{}`", id.name))
                .with_label(format!("expected {}", selector_list(sig, allowed)))
                .with_help_opt(help),
        );
    }

    fn bad_selector_head(&mut self, sig: &OpSig, word: Option<&str>, allowed: &[&str], span: Span) {
        let call = describe_call(sig, word);
        self.report(
            Diagnostic::error(
                Code::Entry,
                span,
                format!("{} `{call}` entry needs a selector", if call.starts_with('o') { "an" } else { "a" }),
            )
            .with_label(format!("expected {}", selector_list(sig, allowed)))
            .with_help(format!("for example `{}`", block_example(sig.name))),
        );
    }
}

fn describe_call(sig: &OpSig, word: Option<&str>) -> String {
    match word {
        Some(w) => format!("{}({w})", sig.name),
        None => sig.name.to_string(),
    }
}

fn selector_list(sig: &OpSig, allowed: &[&str]) -> String {
    if matches!(sig.name, "comp" | "setback") {
        let mut v: Vec<&str> = allowed.to_vec();
        v.push("an index");
        or_list(&v, false)
    } else {
        or_list(allowed, false)
    }
}

fn block_example(name: &str) -> &'static str {
    match name {
        "split" => "split(x) { 2: A | ~1: B }",
        "repeat" => "repeat(x, 2) { A }",
        "radial" => "radial(8) { A }",
        "comp" => "comp(f) { top: Roof | side: Wall }",
        "offset" => "offset(0.5) { inside: Pool | border: Rim }",
        "setback" => "setback(3) { front: Garden | remainder: Building }",
        _ => "{ … }",
    }
}

fn hex_color_ok(s: &str) -> bool {
    let Some(hex) = s.strip_prefix('#') else {
        return false;
    };
    matches!(hex.len(), 3 | 6) && hex.chars().all(|c| c.is_ascii_hexdigit())
}

/// "write it as `extrude(h)`"; a summary with alternatives at the top level
/// (`color("#rrggbb") | color(r, g, b)`) becomes "write it as `…` or `…`".
fn write_as(summary: &str) -> String {
    let mut forms = Vec::new();
    let (mut depth, mut start) = (0i32, 0);
    let bytes = summary.as_bytes();
    for (i, &b) in bytes.iter().enumerate() {
        match b {
            b'(' | b'{' => depth += 1,
            b')' | b'}' => depth -= 1,
            b'|' if depth == 0 => {
                forms.push(summary[start..i].trim());
                start = i + 1;
            }
            _ => {}
        }
    }
    forms.push(summary[start..].trim());
    let quoted: Vec<String> = forms.iter().map(|f| format!("`{f}`")).collect();
    let refs: Vec<&str> = quoted.iter().map(String::as_str).collect();
    format!("write it as {}", or_list(&refs, false))
}

/// Whether a sequence run on a copy (`[ … ]`) leaves anything: a successor, a block
/// operation's pieces, a `print`, or a nested branch that does.
fn makes_something(s: &Seq) -> bool {
    s.stmts.iter().any(|st| match st {
        Stmt::Successor(_) => true,
        // `print` and `report` say something even from a copy that is thrown away.
        Stmt::Op(o) => o.block.is_some() || matches!(o.name.name.as_str(), "print" | "report"),
        Stmt::Push(inner) => makes_something(inner),
        Stmt::Nil(_) => false,
    })
}
