//! Resolves a loaded program's AST into the interpreter's IR ([`super::ir`]):
//! binds every name to a slot and every call to an operation, a built-in or a user
//! function, and reports what cannot be bound. The checker ([`crate::check`]) reports
//! the same problems with more help; this pass keeps the interpreter safe on its own.

use super::ir::*;
use super::Value;
use crate::ast;
use crate::diag::{nearest, Diagnostic};
use crate::lang::codes::Code;
use crate::lang::ops::BlockUse;
use crate::lang::symbols::{ModuleSymbols, Resolved, Value as Named};
use crate::span::{SourceMap, Span};
use crate::syntax::Program;
use std::sync::Arc;

/// A compiled ruleset, ready to derive.
#[derive(Debug, Clone)]
pub struct Ruleset {
    /// The sources, for diagnostics.
    pub sources: SourceMap,
    /// Rules.
    pub rules: Vec<Rule>,
    /// Attributes (all modules).
    pub attrs: Vec<Attr>,
    /// Constants (all modules).
    pub consts: Vec<Const>,
    /// User functions (all modules).
    pub funcs: Vec<Func>,
    /// Presets of the root module.
    pub presets: Vec<Preset>,
    /// Test blocks of the root module.
    pub tests: Vec<Test>,
    /// The `@StartRule` of the root module.
    pub start: Option<u32>,
    /// Interned names.
    pub symbols: Symbols,
    /// Directory of the root file, for asset paths.
    pub base_dir: std::path::PathBuf,
    /// Some rule asks an occlusion query: the derivation runs twice (see
    /// [`super::exec::derive`]).
    pub occlusion: bool,
}

impl Ruleset {
    /// Index of the attribute named `name` (as written in the root module, or `alias.name`).
    pub fn attr_index(&self, name: &str) -> Option<usize> {
        self.attrs.iter().position(|a| a.name == name)
    }
    /// Index of the rule named `name`.
    pub fn rule_index(&self, name: &str) -> Option<usize> {
        self.rules.iter().position(|r| r.name == name)
    }
}

/// One module's names as the one resolver ([`ModuleSymbols`], which the checker uses
/// too) finds them, and the IR slot each defining item was given.
struct ModNames {
    syms: ModuleSymbols,
    /// By item index: the rule, attr, const or function slot; [`NO_SLOT`] for other items
    /// and for a second definition of a name (the first one wins, as in the checker).
    slots: Vec<u32>,
}

const NO_SLOT: u32 = u32::MAX;

impl ModNames {
    fn slot(&self, item: usize) -> Option<u32> {
        self.slots.get(item).copied().filter(|&s| s != NO_SLOT)
    }
    /// A rule's slot and parameter count.
    fn rule(&self, name: &str) -> Option<(u32, usize)> {
        let r = self.syms.rules.get(name)?;
        Some((self.slot(r.item)?, r.params))
    }
    /// A user function's slot and arity.
    fn func(&self, name: &str) -> Option<(u32, usize)> {
        let f = self.syms.functions.get(name)?;
        Some((self.slot(f.item)?, f.arity))
    }
    fn attr(&self, name: &str) -> Option<u32> {
        self.slot(*self.syms.attrs.get(name)?)
    }
    fn import(&self, alias: &str) -> Option<usize> {
        self.syms.imports.get(alias).copied()
    }
    /// An attr or const as an expression.
    fn value(&self, v: Named) -> Option<ExprKind> {
        match v {
            Named::Attr(item) => self.slot(item).map(ExprKind::Attr),
            Named::Const(item) => self.slot(item).map(ExprKind::ConstRef),
        }
    }
}

struct Cx<'a> {
    program: &'a Program,
    mods: Vec<ModNames>,
    out: Ruleset,
    diags: Vec<Diagnostic>,
}

#[derive(Clone, Copy)]
struct Where<'a> {
    module: usize,
    params: &'a [ast::Ident],
    in_block: bool,
    in_test: bool,
    in_pred: bool,
}

/// Compiles a loaded program. Errors are returned as diagnostics; the ruleset is
/// returned only when there are none.
pub fn compile(program: &Program) -> Result<Ruleset, Vec<Diagnostic>> {
    let base_dir = program
        .modules
        .first()
        .and_then(|m| program.sources.get(m.file))
        .and_then(|f| f.path.as_ref())
        .and_then(|p| p.parent().map(|d| d.to_path_buf()))
        .unwrap_or_else(|| std::path::PathBuf::from("."));
    let mut cx = Cx {
        program,
        mods: Vec::new(),
        out: Ruleset {
            sources: program.sources.clone(),
            rules: Vec::new(),
            attrs: Vec::new(),
            consts: Vec::new(),
            funcs: Vec::new(),
            presets: Vec::new(),
            tests: Vec::new(),
            start: None,
            symbols: Symbols::default(),
            base_dir,
            occlusion: false,
        },
        diags: Vec::new(),
    };
    cx.declare();
    cx.resolve();
    if cx.diags.iter().any(|d| d.is_error()) {
        return Err(cx.diags);
    }
    Ok(cx.out)
}

fn prefix(program: &Program, module: usize) -> String {
    if module == 0 {
        return String::new();
    }
    for m in &program.modules {
        for (alias, idx) in &m.imports {
            if *idx == module {
                return format!("{alias}.");
            }
        }
    }
    format!("m{module}.")
}

impl Cx<'_> {
    fn err(&mut self, code: Code, span: Span, msg: impl Into<String>) -> Diagnostic {
        Diagnostic::error(code, span, msg)
    }

    fn declare(&mut self) {
        let program = self.program;
        for (mi, unit) in program.modules.iter().enumerate() {
            let pre = prefix(program, mi);
            let syms = ModuleSymbols::of(&unit.ast, &unit.imports);
            let mut slots = vec![NO_SLOT; unit.ast.items.len()];
            for (i, item) in unit.ast.items.iter().enumerate() {
                slots[i] = match item {
                    ast::Item::Rule(r) if syms.rules.get(&r.name.name).is_some_and(|s| s.item == i) => {
                        self.declare_rule(r, &pre, mi)
                    }
                    ast::Item::Attr(a) if syms.attrs.get(&a.name.name) == Some(&i) => {
                        let id = self.out.attrs.len() as u32;
                        let (range, enum_values, description, group) = annotations(&a.annotations);
                        self.out.attrs.push(Attr {
                            name: format!("{pre}{}", a.name.name),
                            default: placeholder(a.span),
                            range,
                            enum_values,
                            description,
                            group,
                            span: a.span,
                            module: mi,
                        });
                        id
                    }
                    ast::Item::Const(c) if syms.consts.get(&c.name.name) == Some(&i) => {
                        let id = self.out.consts.len() as u32;
                        self.out.consts.push(Const {
                            name: format!("{pre}{}", c.name.name),
                            value: placeholder(c.span),
                            span: c.span,
                        });
                        id
                    }
                    ast::Item::Func(f) if syms.functions.get(&f.name.name).is_some_and(|s| s.item == i) => {
                        let id = self.out.funcs.len() as u32;
                        self.out.funcs.push(Func {
                            name: format!("{pre}{}", f.name.name),
                            params: f.params.len(),
                            body: placeholder(f.span),
                        });
                        id
                    }
                    _ => NO_SLOT,
                };
            }
            self.mods.push(ModNames { syms, slots });
        }
    }

    /// Gives a rule its slot (its body is lowered later, once every name is known).
    fn declare_rule(&mut self, r: &ast::RuleDecl, pre: &str, mi: usize) -> u32 {
        let full = format!("{pre}{}", r.name.name);
        let sym = self.out.symbols.intern(&full);
        let id = self.out.rules.len() as u32;
        self.out.rules.push(Rule {
            name: full,
            sym,
            params: r.params.len(),
            body: Body::Seq(Vec::new()),
            span: r.span,
        });
        if mi == 0 && r.is_start() && self.out.start.is_none() {
            self.out.start = Some(id);
        }
        id
    }

    fn resolve(&mut self) {
        let program = self.program;
        for (mi, unit) in program.modules.iter().enumerate() {
            for (i, item) in unit.ast.items.iter().enumerate() {
                let top = Where { module: mi, params: &[], in_block: false, in_test: false, in_pred: false };
                let slot = self.mods[mi].slot(i);
                match (item, slot) {
                    (ast::Item::Rule(r), Some(id)) => {
                        let w = Where { params: &r.params, ..top };
                        let body = self.body(&r.body, w);
                        self.out.rules[id as usize].body = body;
                    }
                    (ast::Item::Attr(a), Some(id)) => self.out.attrs[id as usize].default = self.expr(&a.value, top),
                    (ast::Item::Const(c), Some(id)) => self.out.consts[id as usize].value = self.expr(&c.value, top),
                    (ast::Item::Func(f), Some(id)) => {
                        let w = Where { params: &f.params, ..top };
                        let body = self.expr(&f.body, w);
                        self.out.funcs[id as usize].body = body;
                    }
                    (ast::Item::Preset(p), _) if mi == 0 => {
                        let mut assigns = Vec::new();
                        for a in &p.assigns {
                            if let Some(id) = self.attr_ref(&a.name, 0) {
                                assigns.push((id, self.expr(&a.value, top)));
                            }
                        }
                        self.out.presets.push(Preset { name: p.name.name.clone(), assigns, span: p.span });
                    }
                    (ast::Item::Test(t), _) if mi == 0 => {
                        let test = self.test(t);
                        self.out.tests.push(test);
                    }
                    _ => {}
                }
            }
        }
    }

    fn attr_ref(&mut self, name: &ast::Ident, module: usize) -> Option<u32> {
        if let Some(id) = self.mods[module].attr(&name.name) {
            return Some(id);
        }
        let help = nearest(&name.name, self.mods[module].syms.attrs.keys().map(|s| s.as_str()), 2)
            .map(|n| format!("did you mean `{n}`?"));
        let d = self
            .err(Code::UnknownAttr, name.span, format!("unknown attr `{}`", name.name))
            .with_label("no attr of this name")
            .with_help_opt(help);
        self.diags.push(d);
        None
    }

    fn test(&mut self, t: &ast::TestDecl) -> Test {
        let w = Where { module: 0, params: &[], in_block: false, in_test: true, in_pred: false };
        let mut test = Test {
            name: t.name.clone(),
            sets: Vec::new(),
            seed: None,
            preset: None,
            start: None,
            expects: Vec::new(),
            span: t.span,
        };
        for s in &t.stmts {
            match s {
                ast::TestStmt::Set(a) => {
                    let plain = Where { in_test: false, ..w };
                    if let Some(id) = self.attr_ref(&a.name, 0) {
                        test.sets.push((id, self.expr(&a.value, plain)));
                    }
                }
                ast::TestStmt::Seed(e, _) => test.seed = Some(self.expr(e, w)),
                ast::TestStmt::Preset(p, _) => test.preset = Some(p.name.clone()),
                ast::TestStmt::Start(st) => {
                    let plain = Where { in_test: false, ..w };
                    if let Some(Target::Rule(id)) = self.rule_ref(&st.rule, 0, true) {
                        let args: Vec<Expr> = st.args.iter().flatten().map(|a| self.expr(a, plain)).collect();
                        self.check_rule_arity(id, args.len(), st.span);
                        let on = st.on.as_ref().map(|e| self.start_shape(e));
                        test.start = Some((id, args, on.flatten()));
                    }
                }
                ast::TestStmt::Expect(e) => match &e.kind {
                    ast::ExpectKind::Cond(c) => test.expects.push(TestExpect::Cond(self.expr(c, w), e.span)),
                    ast::ExpectKind::Approx { left, right, tol } => {
                        let (l, r, t) = (self.expr(left, w), self.expr(right, w), self.expr(tol, w));
                        test.expects.push(TestExpect::Approx(l, r, t, e.span))
                    }
                    ast::ExpectKind::Error(text, _) => test.expects.push(TestExpect::Error(text.clone(), e.span)),
                },
            }
        }
        test
    }

    /// `box(w, h, d)`, `rect(w, d)`, `ngon(n, r)`, `circle(r)` as a test's start shape.
    fn start_shape(&mut self, e: &ast::Expr) -> Option<StartShape> {
        let plain = Where { module: 0, params: &[], in_block: false, in_test: false, in_pred: false };
        if let ast::ExprKind::Call { module: None, name, args } = &e.kind {
            if let Some(kind) = crate::lang::names::StartKind::from_name(&name.name) {
                let args: Vec<Expr> = args.iter().map(|a| self.expr(a, plain)).collect();
                let want = kind.arity();
                if args.len() != want {
                    let d = self.err(
                        Code::Arity,
                        e.span,
                        format!("`{}` as a start shape takes {want} arguments, not {}", name.name, args.len()),
                    );
                    self.diags.push(d);
                    return None;
                }
                return Some(StartShape { kind, args, span: e.span });
            }
        }
        let d = self
            .err(Code::StartShape, e.span, "expected a start shape")
            .with_help("write `on box(w, h, d)`, `on rect(w, d)`, `on ngon(n, r)` or `on circle(r)`");
        self.diags.push(d);
        None
    }

    fn rule_ref(&mut self, r: &ast::RuleRef, module: usize, must_exist: bool) -> Option<Target> {
        let target_mod = match &r.module {
            None => module,
            Some(alias) => match self.mods[module].import(&alias.name) {
                Some(m) => m,
                None => {
                    let d = self
                        .err(Code::UnknownImport, alias.span, format!("unknown import alias `{}`", alias.name))
                        .with_help("import a module with `import \"file.fnt\" as name`");
                    self.diags.push(d);
                    return None;
                }
            },
        };
        if let Some((id, _)) = self.mods[target_mod].rule(&r.name.name) {
            return Some(Target::Rule(id));
        }
        if must_exist || r.module.is_some() {
            let help = nearest(&r.name.name, self.mods[target_mod].syms.rules.keys().map(|s| s.as_str()), 2)
                .map(|n| format!("did you mean `{n}`?"));
            let d = self.err(Code::UnknownRule, r.span, format!("unknown rule `{}`", r.display())).with_help_opt(help);
            self.diags.push(d);
            return None;
        }
        Some(Target::Terminal(self.out.symbols.intern(&r.name.name)))
    }

    fn check_rule_arity(&mut self, id: u32, n: usize, span: Span) {
        let rule = &self.out.rules[id as usize];
        if rule.params != n {
            let msg = format!("rule `{}` takes {} arguments, but {} were given", rule.name, rule.params, n);
            let d = self.err(Code::Arity, span, msg);
            self.diags.push(d);
        }
    }

    fn body(&mut self, b: &ast::Body, w: Where) -> Body {
        match b {
            ast::Body::Seq(s) => Body::Seq(self.stmts(&s.stmts, w)),
            ast::Body::Case(c) => {
                let branches = c.branches.iter().map(|br| (self.expr(&br.cond, w), self.body(&br.body, w))).collect();
                let otherwise = c.otherwise.as_ref().map(|o| Box::new(self.body(o, w)));
                Body::Case(branches, otherwise)
            }
            ast::Body::Stochastic(s) => {
                let branches = s.branches.iter().map(|br| (self.expr(&br.weight, w), self.body(&br.body, w))).collect();
                let otherwise = s.otherwise.as_ref().map(|o| Box::new(self.body(o, w)));
                Body::Stoch(branches, otherwise, s.span)
            }
        }
    }

    fn stmts(&mut self, stmts: &[ast::Stmt], w: Where) -> Vec<Stmt> {
        stmts.iter().filter_map(|s| self.stmt(s, w)).collect()
    }

    fn stmt(&mut self, s: &ast::Stmt, w: Where) -> Option<Stmt> {
        Some(match s {
            ast::Stmt::Nil(span) => Stmt::Nil(*span),
            ast::Stmt::Push(seq) => Stmt::Push(self.stmts(&seq.stmts, w)),
            ast::Stmt::Successor(succ) => {
                let target = self.rule_ref(&succ.rule, w.module, false)?;
                let args: Vec<Expr> = succ.args.iter().flatten().map(|a| self.expr(a, w)).collect();
                match target {
                    Target::Rule(id) => self.check_rule_arity(id, args.len(), succ.span),
                    Target::Terminal(_) if succ.args.is_some() => {
                        let name = &succ.rule.name.name;
                        let ops = crate::lang::ops::OP_NAMES;
                        let help = nearest(name, ops.iter().copied(), 2)
                            .map(|n| format!("did you mean the operation `{n}`?"))
                            .or_else(|| {
                                let m = &self.mods[w.module];
                                nearest(name, m.syms.rules.keys().map(|s| s.as_str()), 2)
                                    .map(|n| format!("did you mean the rule `{n}`?"))
                            });
                        let d = self
                            .err(Code::UnknownOperation, succ.rule.span, format!("unknown operation or rule `{name}`"))
                            .with_label("called here with arguments, but nothing has this name")
                            .with_help_opt(help);
                        self.diags.push(d);
                        return None;
                    }
                    Target::Terminal(_) => {}
                }
                Stmt::Succ { target, args, span: succ.span }
            }
            ast::Stmt::Op(op) => Stmt::Op(self.op(op, w)?),
        })
    }

    fn op(&mut self, op: &ast::OpCall, w: Where) -> Option<Op> {
        let Some(kind) = OpKind::from_name(&op.name.name) else {
            let d = self.err(Code::UnknownOperation, op.name.span, format!("unknown operation `{}`", op.name.name));
            self.diags.push(d);
            return None;
        };
        let (lo, hi) = kind.arity();
        if op.args.len() < lo || op.args.len() > hi {
            let want = if lo == hi {
                format!("{lo}")
            } else if hi == usize::MAX {
                format!("at least {lo}")
            } else {
                format!("{lo} to {hi}")
            };
            let d = self.err(
                Code::Arity,
                op.span,
                format!("`{}` takes {want} arguments, but {} were given", op.name.name, op.args.len()),
            );
            self.diags.push(d);
            return None;
        }
        let mut args = Vec::with_capacity(op.args.len());
        for (i, a) in op.args.iter().enumerate() {
            if i == 0 && kind == OpKind::Subtract {
                args.push(self.cutter(op)?);
                continue;
            }
            if i == 0 {
                if let (Some(words), ast::ExprKind::Name(id)) = (kind.words(), &a.kind) {
                    if let Some(word) = crate::lang::words::Word::parse(kind, &id.name) {
                        args.push(Expr { kind: ExprKind::Word(word), span: a.span });
                        continue;
                    }
                    let d = self
                        .err(Code::BadWord, a.span, format!("`{}` is not allowed here", id.name))
                        .with_help(format!("`{}` takes one of: {}", op.name.name, words.join(", ")));
                    self.diags.push(d);
                    return None;
                }
            }
            args.push(self.expr(a, w));
        }
        let block = match (&op.block, kind.block()) {
            (Some(_), BlockUse::Forbidden) => {
                let d = self.err(Code::Block, op.span, format!("`{}` takes no block", op.name.name));
                self.diags.push(d);
                return None;
            }
            (None, BlockUse::Required) => {
                let d = self
                    .err(Code::Block, op.span, format!("`{}` needs a block", op.name.name))
                    .with_help(format!("write `{}(…) {{ … }}`", op.name.name));
                self.diags.push(d);
                return None;
            }
            (Some(b), _) => {
                let inner = Where { in_block: true, ..w };
                Some(self.entries(&b.entries, inner))
            }
            (None, _) => None,
        };
        Some(Op { kind, args, block, span: op.span })
    }

    /// `subtract`'s shape as a typed IR node: a string literal naming a cutter that takes
    /// as many numbers as follow it (the checker reports the same, with more help).
    fn cutter(&mut self, op: &ast::OpCall) -> Option<Expr> {
        use crate::lang::names::Cutter;
        let a = &op.args[0];
        let help = "write subtract(\"ngon\", n, r), subtract(\"circle\", r) or subtract(\"rect\", w, d)";
        let d = match Cutter::written(a) {
            Ok(c) if c.numbers() + 1 == op.args.len() => return Some(Expr { kind: ExprKind::Cutter(c), span: a.span }),
            Ok(c) => self.err(
                Code::Arity,
                op.span,
                format!(
                    "`subtract(\"{}\", …)` takes {} arguments, but {} were given",
                    c.name(),
                    c.numbers() + 1,
                    op.args.len()
                ),
            ),
            Err(Some(name)) => self.err(Code::BadValue, a.span, format!("`subtract` does not know {name:?}")),
            Err(None) => self.err(Code::BadValue, a.span, "`subtract` names the shape it cuts with a string literal"),
        };
        self.diags.push(d.with_help(help));
        None
    }

    fn entries(&mut self, entries: &[ast::Entry], w: Where) -> Vec<Entry> {
        entries
            .iter()
            .map(|e| match e {
                ast::Entry::Repeat(r) => Entry::Repeat(self.entries(&r.entries, w), r.span),
                ast::Entry::Item(item) => {
                    let head = match &item.head {
                        None => Head::None,
                        Some(ast::Head::Selector(id)) => match crate::lang::words::Selector::from_name(&id.name) {
                            Some(s) => Head::Selector(s, id.span),
                            None => {
                                let d = self.err(Code::Selector, id.span, format!("unknown selector `{}`", id.name));
                                self.diags.push(d);
                                Head::None
                            }
                        },
                        Some(ast::Head::Size(k, e)) => Head::Size(*k, self.expr(e, w)),
                    };
                    Entry::Item { head, body: self.body(&item.body, w), span: item.span }
                }
            })
            .collect()
    }

    fn unknown_name(&mut self, id: &ast::Ident, w: Where) -> Expr {
        let m = &self.mods[w.module];
        let mut cands: Vec<&str> = m.syms.attrs.keys().chain(m.syms.consts.keys()).map(|s| s.as_str()).collect();
        cands.extend(w.params.iter().map(|p| p.name.as_str()));
        cands.extend(["index", "count", "angle"]);
        let help = nearest(&id.name, cands, 2).map(|n| format!("did you mean `{n}`?"));
        let d = self
            .err(Code::UnknownName, id.span, format!("unknown name `{}`", id.name))
            .with_label("not an attr, const or parameter")
            .with_help_opt(help);
        self.diags.push(d);
        placeholder(id.span)
    }

    fn expr(&mut self, e: &ast::Expr, w: Where) -> Expr {
        let span = e.span;
        let kind = match &e.kind {
            ast::ExprKind::Num(n) => ExprKind::Const(Value::Num(*n)),
            ast::ExprKind::Str(s) => ExprKind::Const(Value::Str(Arc::from(s.as_str()))),
            ast::ExprKind::Bool(b) => ExprKind::Const(Value::Bool(*b)),
            ast::ExprKind::Name(id) => return self.name(id, span, w),
            ast::ExprKind::Field(base, field) => return self.field(base, field, span, w),
            ast::ExprKind::Call { module, name, args } => return self.call(module.as_ref(), name, args, span, w),
            ast::ExprKind::Unary(op, x) => {
                let x = Box::new(self.expr(x, w));
                match op {
                    ast::UnOp::Neg => ExprKind::Neg(x),
                    ast::UnOp::Not => ExprKind::Not(x),
                }
            }
            ast::ExprKind::Binary(op, a, b) => ExprKind::Bin(*op, Box::new(self.expr(a, w)), Box::new(self.expr(b, w))),
            ast::ExprKind::Relative(x) => ExprKind::Rel(Box::new(self.expr(x, w))),
            ast::ExprKind::Case(branches, otherwise) => ExprKind::Case(
                branches.iter().map(|(c, v)| (self.expr(c, w), self.expr(v, w))).collect(),
                Box::new(self.expr(otherwise, w)),
            ),
        };
        Expr { kind, span }
    }

    /// A bare name, as [`ModuleSymbols::resolve`] finds it.
    fn name(&mut self, id: &ast::Ident, span: Span, w: Where) -> Expr {
        use crate::lang::names::{BlockName, Local, PredicateName};
        let params = w.params.iter().map(|p| p.name.as_str());
        let kind = match self.mods[w.module].syms.resolve(&id.name, params, w.in_pred, w.in_block) {
            Resolved::Local(Local::Param(i)) => ExprKind::Param(i as u16),
            Resolved::Local(Local::Predicate(PredicateName::Label)) => ExprKind::ShapeLabel,
            Resolved::Local(Local::Predicate(PredicateName::Material)) => ExprKind::ShapeMaterial,
            Resolved::Local(Local::Predicate(PredicateName::Depth)) => ExprKind::ShapeDepth,
            Resolved::Local(Local::Predicate(PredicateName::Geometry)) => ExprKind::ShapeGeometry,
            Resolved::Local(Local::Block(BlockName::Index)) => ExprKind::Index,
            Resolved::Local(Local::Block(BlockName::Count)) => ExprKind::Count,
            Resolved::Local(Local::Block(BlockName::Angle)) => ExprKind::Angle,
            Resolved::Value(v) => match self.mods[w.module].value(v) {
                Some(kind) => kind,
                None => return self.unknown_name(id, w),
            },
            Resolved::BlockOutside(_) => {
                let d = self
                    .err(Code::NoIndex, id.span, format!("`{}` is only defined inside a block", id.name))
                    .with_help("use it inside `split`, `repeat`, `radial` or `comp` entries");
                self.diags.push(d);
                ExprKind::Const(Value::Num(0.0))
            }
            Resolved::Local(Local::Global) | Resolved::Unknown => return self.unknown_name(id, w),
        };
        Expr { kind, span }
    }

    fn field(&mut self, base: &ast::Expr, field: &ast::Ident, span: Span, w: Where) -> Expr {
        if let ast::ExprKind::Name(id) = &base.kind {
            if id.name == "scope" && !w.params.iter().any(|p| p.name == "scope") {
                let f = match ScopeField::from_name(&field.name) {
                    Some(f) => f,
                    None => {
                        let names = crate::lang::names::SCOPE_FIELDS.iter().map(|(n, _)| *n);
                        let help = nearest(&field.name, names, 2)
                            .map(|n| format!("did you mean `scope.{n}`?"))
                            .unwrap_or_else(|| "scope has sx, sy, sz (size) and tx, ty, tz (position)".into());
                        let d = self
                            .err(Code::UnknownField, field.span, format!("scope has no field `{}`", field.name))
                            .with_help(help);
                        self.diags.push(d);
                        return placeholder(span);
                    }
                };
                return Expr { kind: ExprKind::Scope(f), span };
            }
            if id.name == "geometry" && self.is_geometry(w) {
                return self.geometry_query(field, &[], span, w);
            }
            if let Some(m) = self.mods[w.module].import(&id.name) {
                // `alias.name`: an attr or const of that module, nothing nearer.
                if let Some(kind) = self.mods[m].syms.value(&field.name).and_then(|v| self.mods[m].value(v)) {
                    return Expr { kind, span };
                }
                return self
                    .unknown_name(field, Where { module: m, params: &[], in_block: false, in_pred: false, ..w });
            }
        }
        // bbox(X).part.axis
        let (call, part, axis) = match &base.kind {
            ast::ExprKind::Field(inner, p) => (inner.as_ref(), Some(p), Some(field)),
            _ => (base, Some(field), None),
        };
        if let ast::ExprKind::Call { module: None, name, args } = &call.kind {
            if name.name == "report" && axis.is_none() {
                return self.report_query(args, field, span, w);
            }
            if name.name == "bbox" && w.in_test {
                let part = match part.map(|p| p.name.as_str()) {
                    Some("min") => Some(BoxPart::Min),
                    Some("max") => Some(BoxPart::Max),
                    Some("size") => Some(BoxPart::Size),
                    Some("center") => Some(BoxPart::Center),
                    _ => None,
                };
                let axis = match axis.map(|a| a.name.as_str()) {
                    Some("x") => Some(0),
                    Some("y") => Some(1),
                    Some("z") => Some(2),
                    _ => None,
                };
                if let (Some(part), Some(axis), Some(sym)) = (part, axis, self.query_name(args, span)) {
                    return Expr { kind: ExprKind::Query(Query::BBox(sym, part, axis)), span };
                }
                let d = self
                    .err(Code::Bbox, span, "a bounding box is read one number at a time")
                    .with_help("write e.g. `bbox(Dome).min.y`; parts are min, max, size, center and axes x, y, z");
                self.diags.push(d);
                return placeholder(span);
            }
        }
        let d = self.err(Code::UnknownField, field.span, format!("no field `{}` here", field.name)).with_help(
            "fields exist on `scope` (scope.sx), import aliases (alias.attr) and bbox queries (bbox(X).min.y)",
        );
        self.diags.push(d);
        placeholder(span)
    }

    fn query_name(&mut self, args: &[ast::Expr], span: Span) -> Option<u32> {
        match args.first().map(|a| &a.kind) {
            Some(ast::ExprKind::Name(id)) => Some(self.out.symbols.intern(&id.name)),
            Some(ast::ExprKind::Field(b, f)) => {
                if let ast::ExprKind::Name(m) = &b.kind {
                    Some(self.out.symbols.intern(&format!("{}.{}", m.name, f.name)))
                } else {
                    None
                }
            }
            _ => {
                let d = self.err(Code::Query, span, "a query names a rule or label, e.g. `count(Column)`");
                self.diags.push(d);
                None
            }
        }
    }

    fn call(
        &mut self,
        module: Option<&ast::Ident>,
        name: &ast::Ident,
        args: &[ast::Expr],
        span: Span,
        w: Where,
    ) -> Expr {
        if module.is_some_and(|m| m.name == "geometry") && self.is_geometry(w) {
            return self.geometry_query(name, args, span, w);
        }
        let fmod = match module {
            None => w.module,
            Some(alias) => match self.mods[w.module].import(&alias.name) {
                Some(m) => m,
                None => {
                    let d = self.err(Code::UnknownImport, alias.span, format!("unknown import alias `{}`", alias.name));
                    self.diags.push(d);
                    return placeholder(span);
                }
            },
        };
        if module.is_none() && name.name == "report" {
            let d = self
                .err(Code::Query, span, "a report is read one statistic at a time")
                .with_help("write e.g. `report(\"windows\").count`; there are count, sum, mean, min and max");
            self.diags.push(d);
            return placeholder(span);
        }
        if module.is_none() {
            let q = matches!(name.name.as_str(), "count" | "exists" | "all" | "any");
            if q || name.name == "bbox" {
                return self.query(name, args, span, w);
            }
        }
        let cargs: Vec<Expr> = args.iter().map(|a| self.expr(a, w)).collect();
        if let Some((id, n)) = self.mods[fmod].func(&name.name) {
            if n != cargs.len() {
                let d = self.err(
                    Code::Arity,
                    span,
                    format!("function `{}` takes {n} arguments, but {} were given", name.name, cargs.len()),
                );
                self.diags.push(d);
            }
            return Expr { kind: ExprKind::User(id, cargs), span };
        }
        if module.is_none() {
            if let Some(q) = crate::lang::ops::Occlusion::from_name(&name.name) {
                return self.occlusion_query(q, name, cargs, span, w);
            }
            if let Some(spec) = Builtin::from_name(&name.name) {
                let (b, lo, hi) = (spec.builtin, spec.min_args, spec.max_args.unwrap_or(usize::MAX));
                if cargs.len() < lo || cargs.len() > hi {
                    let d = self.err(Code::Arity, span, format!("`{}` takes {lo}–{hi} arguments", name.name));
                    self.diags.push(d);
                }
                return Expr { kind: ExprKind::Call(b, cargs), span };
            }
        }
        let builtins = crate::lang::builtins::BUILTINS.iter().map(|b| b.name).filter(|n| *n != "approx");
        let m = &self.mods[fmod];
        let help = nearest(&name.name, m.syms.functions.keys().map(|s| s.as_str()).chain(builtins), 2)
            .map(|n| format!("did you mean `{n}`?"));
        let d =
            self.err(Code::UnknownFunction, name.span, format!("unknown function `{}`", name.name)).with_help_opt(help);
        self.diags.push(d);
        placeholder(span)
    }

    /// A test query: `count(R)`, `exists(R)`, `all(R, pred)`, `any(R, pred)`, `bbox(R)…`.
    fn query(&mut self, name: &ast::Ident, args: &[ast::Expr], span: Span, w: Where) -> Expr {
        if !w.in_test {
            let d = self
                .err(Code::QueryOutsideTest, span, format!("`{}` is a test query", name.name))
                .with_help("queries over the derived tree are only available inside `test` blocks");
            self.diags.push(d);
            return placeholder(span);
        }
        let want = if matches!(name.name.as_str(), "all" | "any") { 2 } else { 1 };
        if args.len() != want {
            let d = self.err(Code::Arity, span, format!("`{}` takes {want} arguments", name.name));
            self.diags.push(d);
            return placeholder(span);
        }
        let Some(sym) = self.query_name(args, span) else { return placeholder(span) };
        let kind = match name.name.as_str() {
            "count" => ExprKind::Query(Query::Count(sym)),
            "exists" => ExprKind::Query(Query::Exists(sym)),
            "bbox" => {
                let d = self
                    .err(Code::Bbox, span, "a bounding box is read one number at a time")
                    .with_help("write e.g. `bbox(Dome).min.y`");
                self.diags.push(d);
                return placeholder(span);
            }
            other => {
                let pw = Where { in_pred: true, in_block: true, ..w };
                let pred = Box::new(self.expr(&args[1], pw));
                if other == "all" {
                    ExprKind::Query(Query::All(sym, pred))
                } else {
                    ExprKind::Query(Query::Any(sym, pred))
                }
            }
        };
        Expr { kind, span }
    }
}

impl Cx<'_> {
    /// True if `geometry` here is the current shape's geometry: not a parameter, an import
    /// alias or a test predicate's `geometry` (the kind's name).
    fn is_geometry(&self, w: Where) -> bool {
        !w.in_pred && !w.params.iter().any(|p| p.name == "geometry") && self.mods[w.module].import("geometry").is_none()
    }

    /// `geometry.area(top)`, `geometry.n_faces`, … (the checker has said what is wrong
    /// with one; this only refuses to lower it).
    fn geometry_query(&mut self, field: &ast::Ident, args: &[ast::Expr], span: Span, w: Where) -> Expr {
        use crate::lang::names::GeometryQuery;
        use crate::lang::words::{Selector, SELECTORS};
        let Some(q) = GeometryQuery::from_name(&field.name) else {
            let d = self
                .err(Code::UnknownField, field.span, format!("geometry has no query `{}`", field.name))
                .with_help("geometry has area, n_faces, n_vertices, height and is_closed");
            self.diags.push(d);
            return placeholder(span);
        };
        if w.in_test {
            let d = self
                .err(Code::QueryOutsideTest, span, "`geometry.*` reads the current shape, which a test has not")
                .with_help("in a test, ask about shapes with `all(Name, …)` and `bbox(Name)`");
            self.diags.push(d);
            return placeholder(span);
        }
        let sel = match (q, args) {
            (_, []) => Some(Selector::All),
            (GeometryQuery::Area, [a]) => match &a.kind {
                ast::ExprKind::Name(id) if crate::lang::names::AREA_SELECTORS.contains(&id.name.as_str()) => {
                    SELECTORS.iter().find(|(n, _)| *n == id.name).map(|(_, s)| *s)
                }
                _ => None,
            },
            _ => None,
        };
        let Some(sel) = sel else {
            let d = self
                .err(
                    Code::Arity,
                    span,
                    format!("`geometry.{}` takes no argument but a face selector for area", field.name),
                )
                .with_help("write `geometry.area()`, `geometry.area(top)` (or bottom, side, front, back, left, right)");
            self.diags.push(d);
            return placeholder(span);
        };
        Expr { kind: ExprKind::Geometry(q, sel), span }
    }

    /// `inside()`, `overlaps("Mass")`, `touches()` (the checker has said what is wrong
    /// with one; this only refuses to lower it). Marks the ruleset as needing the first
    /// pass that finds the occluders.
    fn occlusion_query(
        &mut self,
        q: crate::lang::ops::Occlusion,
        name: &ast::Ident,
        mut cargs: Vec<Expr>,
        span: Span,
        w: Where,
    ) -> Expr {
        if w.in_test || w.in_pred {
            let d = self
                .err(
                    Code::QueryOutsideTest,
                    span,
                    format!("`{}` asks about the current shape, which a test has not", name.name),
                )
                .with_help("occlusion queries are read in rules and the functions they call");
            self.diags.push(d);
            return placeholder(span);
        }
        if cargs.len() > 1 {
            let d = self.err(Code::Arity, span, format!("`{}` takes 0–1 arguments (a label)", name.name));
            self.diags.push(d);
            return placeholder(span);
        }
        self.out.occlusion = true;
        Expr { kind: ExprKind::Occlusion(q, cargs.pop().map(Box::new)), span }
    }

    /// `report("name").part` in a test: a statistic of what the derivation reported.
    fn report_query(&mut self, args: &[ast::Expr], part: &ast::Ident, span: Span, w: Where) -> Expr {
        use super::reporting::{Part, PARTS};
        if !w.in_test {
            let d = self
                .err(Code::QueryOutsideTest, span, "`report(…)` is read only inside `test` blocks")
                .with_help("in a rule, `report(name, value)` is the operation that records a value");
            self.diags.push(d);
            return placeholder(span);
        }
        let Some(p) = Part::from_name(&part.name) else {
            let names = PARTS.iter().map(|(n, _)| *n);
            let help = nearest(&part.name, names, 2).map(|n| format!("did you mean `.{n}`?"));
            let d = self
                .err(Code::UnknownField, part.span, format!("a report has no field `{}`", part.name))
                .with_help(help.unwrap_or_else(|| "a report has count, sum, mean, min and max".into()));
            self.diags.push(d);
            return placeholder(span);
        };
        if args.len() != 1 {
            let d = self.err(Code::Arity, span, "`report(name)` takes 1 argument in a test");
            self.diags.push(d);
            return placeholder(span);
        }
        let name = Box::new(self.expr(&args[0], w));
        Expr { kind: ExprKind::Query(Query::Report(name, p)), span }
    }
}

fn placeholder(span: Span) -> Expr {
    Expr { kind: ExprKind::Const(Value::Num(0.0)), span }
}

/// Reads `@Range`, `@Enum`, `@Description`, `@Group` (constant arguments only).
#[allow(clippy::type_complexity)]
fn annotations(anns: &[ast::Annotation]) -> (Option<(f64, f64)>, Option<Vec<Value>>, Option<String>, Option<String>) {
    let lit = |e: &ast::Expr| -> Option<Value> {
        match &e.kind {
            ast::ExprKind::Num(n) => Some(Value::Num(*n)),
            ast::ExprKind::Str(s) => Some(Value::Str(Arc::from(s.as_str()))),
            ast::ExprKind::Bool(b) => Some(Value::Bool(*b)),
            ast::ExprKind::Unary(ast::UnOp::Neg, x) => match &x.kind {
                ast::ExprKind::Num(n) => Some(Value::Num(-*n)),
                _ => None,
            },
            _ => None,
        }
    };
    let (mut range, mut en, mut desc, mut group) = (None, None, None, None);
    for a in anns {
        match a.name.name.as_str() {
            "Range" if a.args.len() == 2 => {
                if let (Some(Value::Num(lo)), Some(Value::Num(hi))) = (lit(&a.args[0]), lit(&a.args[1])) {
                    range = Some((lo, hi));
                }
            }
            "Enum" => en = Some(a.args.iter().filter_map(lit).collect()),
            "Description" => desc = a.args.first().and_then(lit).and_then(|v| v.as_str().map(String::from)),
            "Group" => group = a.args.first().and_then(lit).and_then(|v| v.as_str().map(String::from)),
            _ => {}
        }
    }
    (range, en, desc, group)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lang::names::Cutter;

    fn lower(body: &str) -> Result<Ruleset, Vec<Diagnostic>> {
        let text = format!("attr hole = \"circle\"\n@StartRule\nLot --> rect(10, 10) {body} Ground\n");
        let (program, diags) = crate::syntax::load_str("cutter.fnt", &text, std::path::Path::new("."));
        assert!(diags.is_empty(), "{diags:?}");
        compile(&program)
    }

    /// Without the checker in front, the compiler alone refuses what is not a cutter and
    /// lowers one that is into a typed IR node.
    #[test]
    fn subtract_shape_is_a_typed_node_fixed_at_compile_time() {
        let rs = lower("subtract(\"rect\", 2, 3)").expect("lowers");
        let Body::Seq(stmts) = &rs.rules[0].body else { panic!("a sequence") };
        let Stmt::Op(op) = &stmts[1] else { panic!("an operation") };
        assert_eq!(op.args[0].kind, ExprKind::Cutter(Cutter::Rect));
        for (body, code, text) in [
            ("subtract(\"square\", 1)", Code::BadValue, "does not know \"square\""),
            ("subtract(hole, 1)", Code::BadValue, "with a string literal"),
            ("subtract(\"circle\", 1, 2)", Code::Arity, "takes 2 arguments, but 3 were given"),
            ("subtract(\"ngon\", 8)", Code::Arity, "takes 3 arguments, but 2 were given"),
        ] {
            let errs = lower(body).expect_err(body);
            assert_eq!(errs.len(), 1, "{body}: {errs:?}");
            assert_eq!(errs[0].code, code, "{body}");
            assert!(errs[0].message.contains(text), "{body}: {}", errs[0].message);
        }
    }
}
