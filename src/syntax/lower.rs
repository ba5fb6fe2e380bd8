//! Lowering: pest pairs → [`crate::ast`]. One `lower_<rule>`-style method per grammar rule;
//! operator precedence is settled here by a [`PrattParser`] over the flat `expr` rule.
//!
//! Lowering also decides what the grammar leaves open: whether a call in a sequence is an
//! operation or a successor ([`crate::lang::ops::OPS`]), whether a block head is a size or a
//! component selector, and it refuses trees deeper than [`MAX_DEPTH`]. It collects every
//! problem it finds rather than stopping at the first.

use super::grammar::{FntParser, Rule};
use super::prescan::MAX_DEPTH;
use crate::ast::*;
use crate::diag::{self, Diagnostic};
use crate::lang::codes::Code;
use crate::lang::ops::{self as lang_ops, BlockUse, OPS};
use crate::span::Span;
use pest::iterators::{Pair, Pairs};
use pest::pratt_parser::{Assoc, Op, PrattParser};
use pest::Parser;
use std::sync::LazyLock;

/// Operator precedence, loosest first; it agrees with [`BinOp::precedence`]: prefix
/// operators bind tighter than `* / %` and looser than `^` (so `-2^2` is `-(2^2)`).
static PRATT: LazyLock<PrattParser<Rule>> = LazyLock::new(|| {
    PrattParser::new()
        .op(Op::infix(Rule::or, Assoc::Left))
        .op(Op::infix(Rule::and, Assoc::Left))
        .op(Op::infix(Rule::eq, Assoc::Left)
            | Op::infix(Rule::ne, Assoc::Left)
            | Op::infix(Rule::lt, Assoc::Left)
            | Op::infix(Rule::le, Assoc::Left)
            | Op::infix(Rule::gt, Assoc::Left)
            | Op::infix(Rule::ge, Assoc::Left))
        .op(Op::infix(Rule::add, Assoc::Left) | Op::infix(Rule::sub, Assoc::Left))
        .op(Op::infix(Rule::mul, Assoc::Left) | Op::infix(Rule::div, Assoc::Left) | Op::infix(Rule::rem, Assoc::Left))
        .op(Op::prefix(Rule::neg) | Op::prefix(Rule::not) | Op::prefix(Rule::rel))
        .op(Op::infix(Rule::pow, Assoc::Right))
        .op(Op::postfix(Rule::field))
});

/// Why a lowering function gave up. The diagnostic is already recorded, except for
/// `TooDeep`, which comes out of the Pratt closures that cannot reach the recorder.
#[derive(Debug)]
pub(crate) enum Fail {
    Reported,
    TooDeep(Span),
}

type LResult<T> = Result<T, Fail>;

/// An expression and the depth of its tree (a leaf is 1).
struct Deep {
    expr: Expr,
    depth: u32,
}

pub(crate) struct Lower<'t> {
    file: u32,
    /// The text pest parsed: comments and whitespace there are spaces (see prescan.rs).
    text: &'t [u8],
    /// Offset of the text pest was given (one item) in the whole file.
    base: usize,
    diags: Vec<Diagnostic>,
    body_depth: usize,
    /// Expressions being lowered inside one another. A tree of depth `MAX_DEPTH` inside
    /// `MAX_DEPTH` brackets nests `2 * MAX_DEPTH`; more is refused before recursing.
    expr_nesting: usize,
}

/// Parses and lowers `text` one item at a time. `file = { SOI ~ item* ~ EOI }` is greedy,
/// so reading items one by one finds the same items; but each pest run then holds one
/// item's tokens rather than the whole file's, which keeps large files in cache (twice as
/// fast on a 10 MB file). `Err(())` is a syntax error: the caller parses the whole file
/// again for a message that knows everything that could have come next.
pub(crate) fn lower_items(file: u32, text: &str) -> Result<Result<Module, Vec<Diagnostic>>, ()> {
    let (items, diags) = lower_range(file, text, 0, text.len())?;
    Ok(if diags.is_empty() { Ok(Module { items, span: Span::new(file, 0, text.len()) }) } else { Err(diags) })
}

/// The items of `text[start..end]`, and the lowering's diagnostics; `Err(())` if that
/// range is not a sequence of whole items.
pub(crate) fn lower_range(file: u32, text: &str, start: usize, end: usize) -> Result<(Vec<Item>, Vec<Diagnostic>), ()> {
    let mut l = Lower { file, text: text.as_bytes(), base: 0, diags: Vec::new(), body_depth: 0, expr_nesting: 0 };
    let mut items = Vec::new();
    let text = &text[..end];
    let mut pos = skip_spaces(text, start);
    while pos < text.len() {
        let Ok(mut pairs) = FntParser::parse(Rule::next_item, &text[pos..]) else {
            return Err(());
        };
        let Some(item) = pairs.next().and_then(|p| p.into_inner().next()) else {
            return Err(());
        };
        let item_end = pos + item.as_span().end();
        l.base = pos;
        match l.item(item) {
            Ok(item) => items.push(item),
            Err(f) => l.record(f),
        }
        pos = skip_spaces(text, item_end);
    }
    Ok((items, l.diags))
}

fn skip_spaces(text: &str, mut pos: usize) -> usize {
    let b = text.as_bytes();
    while pos < b.len() && b[pos] == b' ' {
        pos += 1;
    }
    pos
}

fn too_deep_diag(span: Span) -> Diagnostic {
    Diagnostic::error(Code::TooDeep, span, format!("nesting deeper than {MAX_DEPTH} levels"))
        .with_label("this is nested too deeply")
        .with_help("give parts of it a name of their own: a `const`, a function or a rule")
}

impl Lower<'_> {
    /// A pair's span without the whitespace pest leaves after a trailing optional part.
    /// In the text pest parsed, comments and whitespace are spaces, so trimming spaces
    /// is enough.
    fn span(&self, pair: &Pair<'_, Rule>) -> Span {
        let (start, mut end) = (self.base + pair.as_span().start(), self.base + pair.as_span().end());
        while end > start && self.text[end - 1] == b' ' {
            end -= 1;
        }
        Span::new(self.file, start, end)
    }

    fn record(&mut self, f: Fail) {
        if let Fail::TooDeep(span) = f {
            self.diags.push(too_deep_diag(span));
        }
    }

    /// Records a failure so that lowering can go on with the next sibling.
    fn absorb(&mut self, f: Fail) -> Fail {
        self.record(f);
        Fail::Reported
    }

    fn error(&mut self, d: Diagnostic) -> Fail {
        self.diags.push(d);
        Fail::Reported
    }

    fn ident(&self, pair: Pair<'_, Rule>) -> Ident {
        Ident { name: pair.as_str().to_string(), span: self.span(&pair) }
    }

    // ------------------------------------------------------------ items

    fn item(&mut self, pair: Pair<'_, Rule>) -> LResult<Item> {
        let inner = pair.into_inner().next().expect("item has one child");
        match inner.as_rule() {
            Rule::import_item => self.import_item(inner).map(Item::Import),
            Rule::preset_item => self.preset_item(inner).map(Item::Preset),
            Rule::test_item => self.test_item(inner).map(Item::Test),
            _ => self.decl(inner),
        }
    }

    fn import_item(&mut self, pair: Pair<'_, Rule>) -> LResult<Import> {
        let span = self.span(&pair);
        let mut path = None;
        let mut alias = None;
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::string => path = Some(self.string(p)?),
                Rule::ident => alias = Some(self.ident(p)),
                _ => {}
            }
        }
        let (path, path_span) = path.expect("import has a path");
        Ok(Import { path, path_span, alias: alias.expect("import has an alias"), span })
    }

    fn decl(&mut self, pair: Pair<'_, Rule>) -> LResult<Item> {
        let span = self.span(&pair);
        let mut annotations = Vec::new();
        let mut failed = None;
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::annotation => match self.annotation(p) {
                    Ok(a) => annotations.push(a),
                    Err(f) => failed = Some(self.absorb(f)),
                },
                Rule::attr_decl => {
                    let (name, value) = self.named_value(p)?;
                    if let Some(f) = failed {
                        return Err(f);
                    }
                    return Ok(Item::Attr(AttrDecl { annotations, name, value, span }));
                }
                Rule::const_decl => {
                    let (name, value) = self.named_value(p)?;
                    if let Some(f) = failed {
                        return Err(f);
                    }
                    return Ok(Item::Const(ConstDecl { annotations, name, value, span }));
                }
                Rule::rule_decl => {
                    let (name, params, body) = self.rule_decl(p)?;
                    if let Some(f) = failed {
                        return Err(f);
                    }
                    return Ok(Item::Rule(RuleDecl { annotations, name, params, body, span }));
                }
                _ => {
                    let (name, params, body) = self.func_decl(p)?;
                    if let Some(f) = failed {
                        return Err(f);
                    }
                    return Ok(Item::Func(FuncDecl { annotations, name, params, body, span }));
                }
            }
        }
        unreachable!("decl ends with a declaration")
    }

    fn annotation(&mut self, pair: Pair<'_, Rule>) -> LResult<Annotation> {
        let span = self.span(&pair);
        let mut name = None;
        let mut args = Vec::new();
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::annotation_name => {
                    name = Some(self.ident(p.into_inner().next().expect("annotation name has an ident")))
                }
                Rule::expr => args.push(self.expr(p)?),
                _ => {}
            }
        }
        Ok(Annotation { name: name.expect("annotation has a name"), args, span })
    }

    /// `attr name = expr`, `const name = expr`, and a preset's or `set`'s `name = expr`.
    fn named_value(&mut self, pair: Pair<'_, Rule>) -> LResult<(Ident, Expr)> {
        let mut name = None;
        let mut value = None;
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::ident => name = Some(self.ident(p)),
                Rule::expr => value = Some(self.expr(p)?),
                _ => {}
            }
        }
        Ok((name.expect("has a name"), value.expect("has a value")))
    }

    fn params(&mut self, pair: Pair<'_, Rule>) -> Vec<Ident> {
        pair.into_inner().filter(|p| p.as_rule() == Rule::ident).map(|p| self.ident(p)).collect()
    }

    fn rule_decl(&mut self, pair: Pair<'_, Rule>) -> LResult<(Ident, Vec<Ident>, Body)> {
        let mut name = None;
        let mut params = Vec::new();
        let mut parts = pair.into_inner();
        let head = parts.next().expect("a declaration starts with its head");
        for p in head.into_inner().chain(parts) {
            match p.as_rule() {
                Rule::ident => name = Some(self.ident(p)),
                Rule::params => params = self.params(p),
                Rule::body => return Ok((name.expect("rule has a name"), params, self.body(p)?)),
                _ => {}
            }
        }
        unreachable!("rule has a body")
    }

    fn func_decl(&mut self, pair: Pair<'_, Rule>) -> LResult<(Ident, Vec<Ident>, Expr)> {
        let mut name = None;
        let mut params = Vec::new();
        let mut params_span = None;
        let mut parts = pair.into_inner();
        let head = parts.next().expect("a declaration starts with its head");
        for p in head.into_inner().chain(parts) {
            match p.as_rule() {
                Rule::ident => name = Some(self.ident(p)),
                Rule::params => {
                    params_span = Some(self.span(&p));
                    params = self.params(p);
                }
                Rule::expr => {
                    let name: Ident = name.expect("function has a name");
                    let body = self.expr(p)?;
                    if params.is_empty() {
                        let d = Diagnostic::error(
                            Code::Parse,
                            params_span.unwrap_or(name.span),
                            format!("the function `{}` has no parameters", name.name),
                        )
                        .with_label("a function needs at least one parameter")
                        .with_help(format!("for a value without parameters write `const {} = …`", name.name));
                        return Err(self.error(d));
                    }
                    return Ok((name, params, body));
                }
                _ => {}
            }
        }
        unreachable!("function has a body")
    }

    fn preset_item(&mut self, pair: Pair<'_, Rule>) -> LResult<Preset> {
        let span = self.span(&pair);
        let mut name = None;
        let mut assigns = Vec::new();
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::ident => name = Some(self.ident(p)),
                Rule::assign => assigns.push(self.assign(p)?),
                _ => {}
            }
        }
        Ok(Preset { name: name.expect("preset has a name"), assigns, span })
    }

    fn assign(&mut self, pair: Pair<'_, Rule>) -> LResult<Assign> {
        let span = self.span(&pair);
        let (name, value) = self.named_value(pair)?;
        Ok(Assign { name, value, span })
    }

    // ------------------------------------------------------------ tests

    fn test_item(&mut self, pair: Pair<'_, Rule>) -> LResult<TestDecl> {
        let span = self.span(&pair);
        let mut name = None;
        let mut stmts = Vec::new();
        let mut failed = None;
        for p in pair.into_inner() {
            let stmt = match p.as_rule() {
                Rule::string => {
                    name = Some(self.string(p)?);
                    continue;
                }
                Rule::set_stmt => self.set_stmt(p),
                Rule::seed_stmt => self.seed_stmt(p),
                Rule::preset_stmt => {
                    let span = self.span(&p);
                    match p.into_inner().find(|q| q.as_rule() == Rule::ident) {
                        Some(id) => Ok(TestStmt::Preset(self.ident(id), span)),
                        None => continue,
                    }
                }
                Rule::start_stmt => self.start_stmt(p).map(TestStmt::Start),
                Rule::expect_error => self.expect_error(p),
                Rule::expect_stmt => self.expect_stmt(p),
                _ => continue,
            };
            match stmt {
                Ok(s) => stmts.push(s),
                Err(f) => failed = Some(self.absorb(f)),
            }
        }
        if let Some(f) = failed {
            return Err(f);
        }
        let (name, name_span) = name.expect("test has a name");
        Ok(TestDecl { name, name_span, stmts, span })
    }

    fn set_stmt(&mut self, pair: Pair<'_, Rule>) -> LResult<TestStmt> {
        let span = self.span(&pair);
        let assign = pair.into_inner().find(|p| p.as_rule() == Rule::assign).expect("set has an assignment");
        let (name, value) = self.named_value(assign)?;
        Ok(TestStmt::Set(Assign { name, value, span }))
    }

    fn seed_stmt(&mut self, pair: Pair<'_, Rule>) -> LResult<TestStmt> {
        let span = self.span(&pair);
        let e = pair.into_inner().find(|p| p.as_rule() == Rule::expr).expect("seed has a value");
        Ok(TestStmt::Seed(self.expr(e)?, span))
    }

    fn start_stmt(&mut self, pair: Pair<'_, Rule>) -> LResult<StartStmt> {
        let span = self.span(&pair);
        let mut rule = None;
        let mut args = None;
        let mut on = None;
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::rule_ref => rule = Some(self.rule_ref(p)),
                Rule::call_args => args = Some(self.call_args(p)?),
                Rule::expr => on = Some(self.expr(p)?),
                _ => {}
            }
        }
        Ok(StartStmt { rule: rule.expect("start names a rule"), args, on, span })
    }

    fn rule_ref(&mut self, pair: Pair<'_, Rule>) -> RuleRef {
        let span = self.span(&pair);
        let mut ids: Vec<Ident> =
            pair.into_inner().filter(|p| p.as_rule() == Rule::ident).map(|p| self.ident(p)).collect();
        let name = ids.pop().expect("rule ref has a name");
        RuleRef { module: ids.pop(), name, span }
    }

    fn expect_error(&mut self, pair: Pair<'_, Rule>) -> LResult<TestStmt> {
        let span = self.span(&pair);
        let s = pair
            .into_inner()
            .find(|p| matches!(p.as_rule(), Rule::string | Rule::error_code))
            .expect("expect error has a text or a code");
        // `expect error fnt::range` is kept as the text `fnt::range`, which the test
        // runner compares with the codes of the errors (a message never holds one).
        let (text, text_span) =
            if s.as_rule() == Rule::error_code { (s.as_str().to_string(), self.span(&s)) } else { self.string(s)? };
        Ok(TestStmt::Expect(Expect { kind: ExpectKind::Error(text, text_span), span }))
    }

    fn expect_stmt(&mut self, pair: Pair<'_, Rule>) -> LResult<TestStmt> {
        let span = self.span(&pair);
        let mut exprs = Vec::new();
        for p in pair.into_inner() {
            if p.as_rule() == Rule::expr {
                exprs.push(self.expr(p)?);
            }
        }
        let kind = if exprs.len() == 3 {
            let tol = exprs.pop().expect("three");
            let right = exprs.pop().expect("three");
            let left = exprs.pop().expect("three");
            ExpectKind::Approx { left, right, tol }
        } else {
            ExpectKind::Cond(exprs.pop().expect("expect has a condition"))
        };
        Ok(TestStmt::Expect(Expect { kind, span }))
    }

    // ------------------------------------------------------------ bodies

    fn body(&mut self, pair: Pair<'_, Rule>) -> LResult<Body> {
        if self.body_depth >= MAX_DEPTH {
            let span = self.span(&pair);
            return Err(self.error(too_deep_diag(span)));
        }
        self.body_depth += 1;
        let r = self.body_inner(pair);
        self.body_depth -= 1;
        r
    }

    fn body_inner(&mut self, pair: Pair<'_, Rule>) -> LResult<Body> {
        let inner = pair.clone().into_inner().next().expect("body has a child");
        match inner.as_rule() {
            Rule::stoch_body => self.stoch_body(inner),
            Rule::case_body => self.case_body(inner),
            Rule::group_body => {
                let b = inner.into_inner().find(|p| p.as_rule() == Rule::body).expect("group has a body");
                self.body(b)
            }
            // A sequence: the body's children are its statements.
            _ => self.seq(pair).map(Body::Seq),
        }
    }

    fn else_branch(&mut self, pair: Pair<'_, Rule>) -> LResult<Box<Body>> {
        let b = pair.into_inner().find(|p| p.as_rule() == Rule::body).expect("else has a body");
        Ok(Box::new(self.body(b)?))
    }

    fn stoch_body(&mut self, pair: Pair<'_, Rule>) -> LResult<Body> {
        let span = self.span(&pair);
        let mut branches = Vec::new();
        let mut otherwise = None;
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::stoch_branch => {
                    let bspan = self.span(&p);
                    let mut weight = None;
                    for q in p.into_inner() {
                        match q.as_rule() {
                            Rule::weight => weight = Some(self.weight(q)?),
                            Rule::body => {
                                let body = self.body(q)?;
                                let weight = weight.take().expect("branch has a weight");
                                branches.push(StochBranch { weight, body, span: bspan });
                            }
                            _ => {}
                        }
                    }
                }
                Rule::else_branch => otherwise = Some(self.else_branch(p)?),
                _ => {}
            }
        }
        Ok(Body::Stochastic(StochBody { branches, otherwise, span }))
    }

    fn weight(&mut self, pair: Pair<'_, Rule>) -> LResult<Expr> {
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::number => return self.number(p).map(|d| d.expr),
                Rule::expr => return self.expr(p),
                _ => {}
            }
        }
        unreachable!("weight has a value")
    }

    fn case_body(&mut self, pair: Pair<'_, Rule>) -> LResult<Body> {
        let span = self.span(&pair);
        let mut branches = Vec::new();
        let mut otherwise = None;
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::case_branch => {
                    let bspan = self.span(&p);
                    let mut cond = None;
                    for q in p.into_inner() {
                        match q.as_rule() {
                            Rule::expr => cond = Some(self.expr(q)?),
                            Rule::body => {
                                let body = self.body(q)?;
                                let cond = cond.take().expect("branch has a condition");
                                branches.push(CaseBranch { cond, body, span: bspan });
                            }
                            _ => {}
                        }
                    }
                }
                Rule::else_branch => otherwise = Some(self.else_branch(p)?),
                _ => {}
            }
        }
        Ok(Body::Case(CaseBody { branches, otherwise, span }))
    }

    fn seq(&mut self, pair: Pair<'_, Rule>) -> LResult<Seq> {
        let span = self.span(&pair);
        let stmts = self.stmts(pair.into_inner())?;
        Ok(Seq { stmts, span })
    }

    /// The statements among `pairs`; every statement is lowered even when one fails.
    fn stmts(&mut self, pairs: Pairs<'_, Rule>) -> LResult<Vec<Stmt>> {
        let mut stmts = Vec::with_capacity(pairs.len());
        let mut failed = None;
        for p in pairs {
            if p.as_rule() == Rule::stmt {
                match self.stmt(p) {
                    Ok(s) => stmts.push(s),
                    Err(f) => failed = Some(self.absorb(f)),
                }
            }
        }
        match failed {
            Some(f) => Err(f),
            None => Ok(stmts),
        }
    }

    fn stmt(&mut self, pair: Pair<'_, Rule>) -> LResult<Stmt> {
        let inner = pair.clone().into_inner().next().expect("stmt has a child");
        match inner.as_rule() {
            Rule::nil => Ok(Stmt::Nil(self.span(&inner))),
            Rule::push => {
                let span = self.span(&inner);
                let stmts = self.stmts(inner.into_inner())?;
                Ok(Stmt::Push(Seq { stmts, span }))
            }
            _ => self.call_stmt(pair),
        }
    }

    fn call_stmt(&mut self, pair: Pair<'_, Rule>) -> LResult<Stmt> {
        let span = self.span(&pair);
        let mut parts = pair.into_inner();
        let head = parts.next().expect("call has a head");
        let block_pair = parts.next();
        let pair = head;
        // `name` or `module.name`: the first name read is the module's if a second follows.
        let mut module = None;
        let mut name: Option<Ident> = None;
        let mut args = None;
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::ident => module = name.replace(self.ident(p)),
                Rule::call_args => args = Some(self.call_args(p)?),
                _ => {}
            }
        }
        let name = name.expect("call has a name");
        let name_span = match &module {
            Some(m) => m.span.to(name.span),
            None => name.span,
        };
        let op = if module.is_none() { lang_ops::Op::from_name(&name.name) } else { None };
        if let Some(op) = op {
            let block = match block_pair {
                Some(b) => Some(self.block(b, op.has_selectors())?),
                None => None,
            };
            return Ok(Stmt::Op(OpCall { name, args: args.unwrap_or_default(), block, span }));
        }
        if let Some(b) = block_pair {
            let shown = match &module {
                Some(m) => format!("{}.{}", m.name, name.name),
                None => name.name.clone(),
            };
            let block_ops: Vec<&str> = OPS.iter().filter(|s| s.block != BlockUse::Forbidden).map(|s| s.name).collect();
            let help = match diag::nearest(&name.name, block_ops.iter().copied(), 2) {
                Some(op) if module.is_none() => format!("did you mean the operation `{op}`?"),
                _ => format!("the operations that take a block are {}", quoted_list(&block_ops)),
            };
            let block_span = self.span(&b);
            let d = Diagnostic::error(
                Code::Parse,
                block_span,
                format!("a block can only follow an operation, and `{shown}` is a successor"),
            )
            .with_label("this block")
            .with_secondary(name_span, format!("`{shown}` is not an operation, so it names a rule"))
            .with_help(help);
            return Err(self.error(d));
        }
        let rule = RuleRef { module, name, span: name_span };
        Ok(Stmt::Successor(Successor { rule, args, span }))
    }

    fn call_args(&mut self, pair: Pair<'_, Rule>) -> LResult<Vec<Expr>> {
        let pairs = pair.into_inner();
        // Arguments, commas and the closing parenthesis: about half are arguments.
        let mut args = Vec::with_capacity(pairs.len() / 2);
        for p in pairs {
            if p.as_rule() == Rule::expr {
                args.push(self.expr(p)?);
            }
        }
        Ok(args)
    }

    fn block(&mut self, pair: Pair<'_, Rule>, selectors: bool) -> LResult<Block> {
        let span = self.span(&pair);
        let repeats = pair.clone().into_inner().any(|p| p.as_rule() == Rule::star);
        let mut entries = self.entries(pair.into_inner(), selectors)?;
        if repeats {
            // CGA's `{ … }*`: the block is one repeat group of all its entries.
            entries = vec![Entry::Repeat(RepeatGroup { entries, span })];
        }
        Ok(Block { entries, span })
    }

    fn entries(&mut self, pairs: Pairs<'_, Rule>, selectors: bool) -> LResult<Vec<Entry>> {
        let mut entries = Vec::with_capacity(pairs.len() / 2);
        let mut failed = None;
        for p in pairs {
            let entry = match p.as_rule() {
                Rule::repeat_group => {
                    let span = self.span(&p);
                    self.entries(p.into_inner(), selectors).map(|entries| Entry::Repeat(RepeatGroup { entries, span }))
                }
                Rule::entry_item => self.entry_item(p, selectors).map(Entry::Item),
                _ => continue,
            };
            match entry {
                Ok(e) => entries.push(e),
                Err(f) => failed = Some(self.absorb(f)),
            }
        }
        match failed {
            Some(f) => Err(f),
            None => Ok(entries),
        }
    }

    fn entry_item(&mut self, pair: Pair<'_, Rule>, selectors: bool) -> LResult<EntryItem> {
        let span = self.span(&pair);
        let mut head = None;
        for p in pair.into_inner() {
            let kind = match p.as_rule() {
                Rule::head_floating => SizeKind::Floating,
                Rule::head_relative => SizeKind::Relative,
                Rule::head_absolute => SizeKind::Absolute,
                Rule::body => {
                    let body = self.body(p)?;
                    return Ok(EntryItem { head, body, span });
                }
                _ => continue,
            };
            let e = p.into_inner().next().expect("head has an expression");
            // A bare word before `:` in a `comp` or `offset` block selects a component.
            if selectors && kind == SizeKind::Absolute {
                let mut parts = e.clone().into_inner();
                if let (Some(only), None) = (parts.next(), parts.next()) {
                    let mut inner = only.clone().into_inner();
                    if let (Rule::call, Some(name), None) = (only.as_rule(), inner.next(), inner.next()) {
                        head = Some(Head::Selector(self.ident(name)));
                        continue;
                    }
                }
            }
            head = Some(Head::Size(kind, self.expr(e)?));
        }
        unreachable!("entry has a body")
    }

    // ------------------------------------------------------------ expressions

    fn expr(&mut self, pair: Pair<'_, Rule>) -> LResult<Expr> {
        self.deep_expr(pair).map(|d| d.expr)
    }

    fn deep_expr(&mut self, pair: Pair<'_, Rule>) -> LResult<Deep> {
        if self.expr_nesting >= 2 * MAX_DEPTH {
            return Err(Fail::TooDeep(self.span(&pair)));
        }
        self.expr_nesting += 1;
        let r = self.deep_expr_inner(pair);
        self.expr_nesting -= 1;
        r
    }

    fn deep_expr_inner(&mut self, pair: Pair<'_, Rule>) -> LResult<Deep> {
        // The Pratt parser recurses once per prefix operator and per `^` in a row; such a
        // run is also a path in the tree, so a run longer than the limit is too deep anyway.
        let children = pair.clone().into_inner();
        if children.len() == 1 {
            // A lone operand, by far the most common expression: no Pratt machinery.
            let only = children.into_iter().next().expect("one child");
            return self.primary(only);
        }
        let mut run = 0usize;
        if children.len() < MAX_DEPTH {
            // Too short for a run of MAX_DEPTH operators.
        } else {
            for p in children {
                match p.as_rule() {
                    Rule::neg | Rule::not | Rule::rel | Rule::pow => {
                        run += 1;
                        if run >= MAX_DEPTH {
                            return Err(Fail::TooDeep(self.span(&pair)));
                        }
                    }
                    Rule::or
                    | Rule::and
                    | Rule::eq
                    | Rule::ne
                    | Rule::lt
                    | Rule::le
                    | Rule::gt
                    | Rule::ge
                    | Rule::add
                    | Rule::sub
                    | Rule::mul
                    | Rule::div
                    | Rule::rem => run = 0,
                    _ => {}
                }
            }
        }
        let file = self.file;
        let base = self.base;
        let sp = move |p: &Pair<'_, Rule>| Span::new(file, base + p.as_span().start(), base + p.as_span().end());
        let node = |kind: ExprKind, span: Span, depth: u32| -> LResult<Deep> {
            if depth as usize > MAX_DEPTH {
                Err(Fail::TooDeep(span))
            } else {
                Ok(Deep { expr: Expr { kind, span }, depth })
            }
        };
        PRATT
            .map_primary(|p| self.primary(p))
            .map_prefix(move |op, rhs| {
                let rhs = rhs?;
                let span = sp(&op).to(rhs.expr.span);
                let kind = match op.as_rule() {
                    Rule::neg => ExprKind::Unary(UnOp::Neg, Box::new(rhs.expr)),
                    Rule::not => ExprKind::Unary(UnOp::Not, Box::new(rhs.expr)),
                    _ => ExprKind::Relative(Box::new(rhs.expr)),
                };
                node(kind, span, rhs.depth + 1)
            })
            .map_postfix(move |lhs, op| {
                let lhs = lhs?;
                let field = op.into_inner().next().expect("field has a name");
                let field = Ident { name: field.as_str().to_string(), span: sp(&field) };
                let span = lhs.expr.span.to(field.span);
                node(ExprKind::Field(Box::new(lhs.expr), field), span, lhs.depth + 1)
            })
            .map_infix(move |lhs, op, rhs| {
                let (lhs, rhs) = (lhs?, rhs?);
                let op = match op.as_rule() {
                    Rule::or => BinOp::Or,
                    Rule::and => BinOp::And,
                    Rule::eq => BinOp::Eq,
                    Rule::ne => BinOp::Ne,
                    Rule::lt => BinOp::Lt,
                    Rule::le => BinOp::Le,
                    Rule::gt => BinOp::Gt,
                    Rule::ge => BinOp::Ge,
                    Rule::add => BinOp::Add,
                    Rule::sub => BinOp::Sub,
                    Rule::mul => BinOp::Mul,
                    Rule::div => BinOp::Div,
                    Rule::rem => BinOp::Rem,
                    _ => BinOp::Pow,
                };
                let span = lhs.expr.span.to(rhs.expr.span);
                let depth = lhs.depth.max(rhs.depth) + 1;
                node(ExprKind::Binary(op, Box::new(lhs.expr), Box::new(rhs.expr)), span, depth)
            })
            .parse(pair.into_inner())
    }

    fn primary(&mut self, pair: Pair<'_, Rule>) -> LResult<Deep> {
        let span = self.span(&pair);
        match pair.as_rule() {
            Rule::number => self.number(pair),
            Rule::string => {
                let (s, span) = self.string(pair)?;
                Ok(Deep { expr: Expr { kind: ExprKind::Str(s), span }, depth: 1 })
            }
            Rule::boolean => Ok(Deep { expr: Expr { kind: ExprKind::Bool(pair.as_str() == "true"), span }, depth: 1 }),
            Rule::paren => {
                let inner = pair.into_inner().find(|p| p.as_rule() == Rule::expr).expect("paren has an expression");
                let mut d = self.deep_expr(inner)?;
                d.expr.span = span;
                Ok(d)
            }
            Rule::call => {
                let mut module = None;
                let mut name: Option<Ident> = None;
                let mut args = None;
                let mut depth = 0;
                for p in pair.into_inner() {
                    match p.as_rule() {
                        Rule::ident => module = name.replace(self.ident(p)),
                        Rule::call_args => {
                            let inner = p.into_inner();
                            let mut list = Vec::with_capacity(inner.len() / 2);
                            for a in inner {
                                if a.as_rule() == Rule::expr {
                                    let d = self.deep_expr(a)?;
                                    depth = depth.max(d.depth);
                                    list.push(d.expr);
                                }
                            }
                            args = Some(list);
                        }
                        _ => {}
                    }
                }
                let name = name.expect("call has a name");
                let Some(args) = args else {
                    return Ok(Deep { expr: Expr { kind: ExprKind::Name(name), span }, depth: 1 });
                };
                self.checked(ExprKind::Call { module, name, args }, span, depth + 1)
            }
            _ => {
                // case_expr: conditions and values alternate, the last value is the `else`.
                let mut values = Vec::new();
                let mut depth = 0;
                for p in pair.into_inner() {
                    if p.as_rule() == Rule::expr {
                        let d = self.deep_expr(p)?;
                        depth = depth.max(d.depth);
                        values.push(d.expr);
                    }
                }
                let otherwise = values.pop().expect("case has an else");
                let mut branches = Vec::with_capacity(values.len() / 2);
                let mut it = values.into_iter();
                while let (Some(c), Some(v)) = (it.next(), it.next()) {
                    branches.push((c, v));
                }
                self.checked(ExprKind::Case(branches, Box::new(otherwise)), span, depth + 1)
            }
        }
    }

    fn checked(&mut self, kind: ExprKind, span: Span, depth: u32) -> LResult<Deep> {
        if depth as usize > MAX_DEPTH {
            return Err(Fail::TooDeep(span));
        }
        Ok(Deep { expr: Expr { kind, span }, depth })
    }

    fn number(&mut self, pair: Pair<'_, Rule>) -> LResult<Deep> {
        let span = self.span(&pair);
        let text = pair.as_str();
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Deep { expr: Expr { kind: ExprKind::Num(v), span }, depth: 1 }),
            _ => {
                let d = Diagnostic::error(Code::Parse, span, format!("the number `{text}` is too large"))
                    .with_label("not a finite number")
                    .with_help("numbers must be below about 1.8e308");
                Err(self.error(d))
            }
        }
    }

    /// A string literal's value and span (quotes included), with escapes resolved.
    fn string(&mut self, pair: Pair<'_, Rule>) -> LResult<(String, Span)> {
        let span = self.span(&pair);
        let raw = pair.as_str();
        let raw = &raw[1..raw.len() - 1];
        if !raw.contains('\\') {
            return Ok((raw.to_string(), span));
        }
        let mut out = String::with_capacity(raw.len());
        let mut chars = raw.char_indices();
        let mut bad = None;
        while let Some((i, c)) = chars.next() {
            if c != '\\' {
                out.push(c);
                continue;
            }
            match chars.next() {
                Some((_, '"')) => out.push('"'),
                Some((_, '\\')) => out.push('\\'),
                Some((_, 'n')) => out.push('\n'),
                Some((_, 't')) => out.push('\t'),
                Some((j, other)) if bad.is_none() => {
                    let start = span.start as usize + 1 + i;
                    let end = span.start as usize + 1 + j + other.len_utf8();
                    bad = Some((Span::new(self.file, start, end), other));
                }
                Some(_) => {}
                None => {}
            }
        }
        if let Some((at, c)) = bad {
            let d = Diagnostic::error(Code::Parse, at, format!("unknown escape `\\{c}` in a string"))
                .with_label("not an escape")
                .with_help("the escapes are `\\\"`, `\\\\`, `\\n` and `\\t`; write `\\\\` for a backslash");
            return Err(self.error(d));
        }
        Ok((out, span))
    }
}

fn quoted_list(words: &[&str]) -> String {
    let mut s = String::new();
    for (i, w) in words.iter().enumerate() {
        if i > 0 {
            s.push_str(if i + 1 == words.len() { " and " } else { ", " });
        }
        s.push('`');
        s.push_str(w);
        s.push('`');
    }
    s
}
