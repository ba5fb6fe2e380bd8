//! What the language server knows of a document, independent of the protocol: the
//! definitions and name occurrences of a parsed module, the word under a position when the
//! text does not parse, hover text, and the completion context read from the raw text.

use crate::ast::*;
use crate::check::ops;
use crate::span::Span;
use crate::syntax;

/// What a name defines or refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A rule (or a terminal of that name).
    Rule,
    /// An attr or a const: one namespace.
    Value,
    /// A user function.
    Func,
    /// A built-in operation.
    Op,
    /// A preset.
    Preset,
    /// A test.
    Test,
    /// An import alias.
    Import,
}

/// One definition of a module.
#[derive(Debug, Clone)]
pub struct Def {
    /// The name defined.
    pub name: String,
    /// What it is.
    pub kind: Kind,
    /// An attr (as opposed to a const), for the symbol kind and hover.
    pub is_attr: bool,
    /// Where the name is written.
    pub name_span: Span,
    /// The item's index in the module.
    pub item: usize,
}

/// Every definition of `module`, in source order.
pub fn defs(module: &Module) -> Vec<Def> {
    let mut out = Vec::new();
    for (i, item) in module.items.iter().enumerate() {
        let (name, kind, is_attr, span) = match item {
            Item::Import(im) => (im.alias.name.clone(), Kind::Import, false, im.alias.span),
            Item::Attr(a) => (a.name.name.clone(), Kind::Value, true, a.name.span),
            Item::Const(c) => (c.name.name.clone(), Kind::Value, false, c.name.span),
            Item::Func(f) => (f.name.name.clone(), Kind::Func, false, f.name.span),
            Item::Preset(p) => (p.name.name.clone(), Kind::Preset, false, p.name.span),
            Item::Rule(r) => (r.name.name.clone(), Kind::Rule, false, r.name.span),
            Item::Test(t) => (t.name.clone(), Kind::Test, false, t.name_span),
        };
        out.push(Def { name, kind, is_attr, name_span: span, item: i });
    }
    out
}

/// A name written in a module: a definition or a use.
#[derive(Debug, Clone)]
pub struct Occ {
    /// The name.
    pub name: String,
    /// What it refers to.
    pub kind: Kind,
    /// The import alias it is qualified with (`arches` in `arches.Pointed`).
    pub module: Option<String>,
    /// Where the name (without the alias) is written.
    pub span: Span,
    /// This is the definition itself.
    pub is_def: bool,
    /// The index of the module item it is written in (whose parameters are in scope).
    pub item: usize,
    /// Written inside the entries of a block (`index count angle` are bound there).
    pub in_block: bool,
    /// Written inside the predicate of `all(Rule, …)` / `any(Rule, …)`.
    pub in_pred: bool,
}

/// Every name occurrence of `module` that refers to a rule, attr, const, function or
/// operation, sorted by position. Parameters shadow attrs and consts of the same name.
pub fn occurrences(module: &Module) -> Vec<Occ> {
    let mut w = Walker { out: Vec::new(), params: Vec::new(), item: 0, in_block: false, in_pred: false };
    for (i, item) in module.items.iter().enumerate() {
        w.item = i;
        w.item(item);
    }
    w.out.sort_by_key(|o| o.span.start);
    w.out
}

struct Walker {
    out: Vec<Occ>,
    params: Vec<String>,
    item: usize,
    in_block: bool,
    in_pred: bool,
}

impl Walker {
    fn push(&mut self, id: &Ident, kind: Kind, module: Option<&Ident>, is_def: bool) {
        self.out.push(Occ {
            name: id.name.clone(),
            kind,
            module: module.map(|m| m.name.clone()),
            span: id.span,
            is_def,
            item: self.item,
            in_block: self.in_block,
            in_pred: self.in_pred,
        });
    }

    fn annotations(&mut self, anns: &[Annotation]) {
        for a in anns {
            a.args.iter().for_each(|e| self.expr(e));
        }
    }

    fn item(&mut self, item: &Item) {
        match item {
            Item::Import(_) => {}
            Item::Attr(a) => {
                self.annotations(&a.annotations);
                self.push(&a.name, Kind::Value, None, true);
                self.expr(&a.value);
            }
            Item::Const(c) => {
                self.annotations(&c.annotations);
                self.push(&c.name, Kind::Value, None, true);
                self.expr(&c.value);
            }
            Item::Func(f) => {
                self.annotations(&f.annotations);
                self.push(&f.name, Kind::Func, None, true);
                self.params = f.params.iter().map(|p| p.name.clone()).collect();
                self.expr(&f.body);
                self.params.clear();
            }
            Item::Preset(p) => {
                for a in &p.assigns {
                    self.push(&a.name, Kind::Value, None, false);
                    self.expr(&a.value);
                }
            }
            Item::Rule(r) => {
                self.annotations(&r.annotations);
                self.push(&r.name, Kind::Rule, None, true);
                self.params = r.params.iter().map(|p| p.name.clone()).collect();
                self.body(&r.body);
                self.params.clear();
            }
            Item::Test(t) => {
                for s in &t.stmts {
                    match s {
                        TestStmt::Set(a) => {
                            self.push(&a.name, Kind::Value, None, false);
                            self.expr(&a.value);
                        }
                        TestStmt::Seed(e, _) => self.expr(e),
                        TestStmt::Preset(..) => {}
                        TestStmt::Start(st) => {
                            self.push(&st.rule.name, Kind::Rule, st.rule.module.as_ref(), false);
                            st.args.iter().flatten().for_each(|e| self.expr(e));
                            if let Some(on) = &st.on {
                                self.expr(on);
                            }
                        }
                        TestStmt::Expect(e) => match &e.kind {
                            ExpectKind::Cond(c) => self.expr(c),
                            ExpectKind::Approx { left, right, tol } => {
                                self.expr(left);
                                self.expr(right);
                                self.expr(tol);
                            }
                            ExpectKind::Error(..) => {}
                        },
                    }
                }
            }
        }
    }

    fn body(&mut self, body: &Body) {
        match body {
            Body::Seq(s) => s.stmts.iter().for_each(|s| self.stmt(s)),
            Body::Case(c) => {
                for b in &c.branches {
                    self.expr(&b.cond);
                    self.body(&b.body);
                }
                if let Some(e) = &c.otherwise {
                    self.body(e);
                }
            }
            Body::Stochastic(s) => {
                for b in &s.branches {
                    self.expr(&b.weight);
                    self.body(&b.body);
                }
                if let Some(e) = &s.otherwise {
                    self.body(e);
                }
            }
        }
    }

    fn stmt(&mut self, s: &Stmt) {
        match s {
            Stmt::Op(op) => {
                self.push(&op.name, Kind::Op, None, false);
                let words = ops::op(&op.name.name).and_then(|sig| sig.words).is_some();
                for (i, a) in op.args.iter().enumerate() {
                    // `split(x)`'s axis is a bare word, not a name.
                    if !(i == 0 && words && matches!(a.kind, ExprKind::Name(_))) {
                        self.expr(a);
                    }
                }
                if let Some(b) = &op.block {
                    let outer = std::mem::replace(&mut self.in_block, true);
                    b.entries.iter().for_each(|e| self.entry(e));
                    self.in_block = outer;
                }
            }
            Stmt::Successor(s) => {
                self.push(&s.rule.name, Kind::Rule, s.rule.module.as_ref(), false);
                s.args.iter().flatten().for_each(|e| self.expr(e));
            }
            Stmt::Push(seq) => seq.stmts.iter().for_each(|s| self.stmt(s)),
            Stmt::Nil(_) => {}
        }
    }

    fn entry(&mut self, e: &Entry) {
        match e {
            Entry::Item(it) => {
                if let Some(Head::Size(_, e)) = &it.head {
                    self.expr(e);
                }
                self.body(&it.body);
            }
            Entry::Repeat(r) => r.entries.iter().for_each(|e| self.entry(e)),
        }
    }

    fn expr(&mut self, e: &Expr) {
        match &e.kind {
            ExprKind::Num(_) | ExprKind::Str(_) | ExprKind::Bool(_) => {}
            ExprKind::Name(id) => {
                if !self.params.contains(&id.name) {
                    self.push(id, Kind::Value, None, false);
                }
            }
            ExprKind::Field(inner, f) => match &inner.kind {
                // `alias.attr`
                ExprKind::Name(m) if !self.params.contains(&m.name) => self.push(f, Kind::Value, Some(m), false),
                _ => self.expr(inner),
            },
            ExprKind::Call { module, name, args } => {
                let rule_query = module.is_none() && ops::RULE_QUERIES.contains(&name.name.as_str());
                self.push(name, Kind::Func, module.as_ref(), false);
                // The predicate of `all`/`any` binds the predicate and block names.
                let pred = module.is_none() && matches!(name.name.as_str(), "all" | "any");
                for (i, a) in args.iter().enumerate() {
                    match &a.kind {
                        ExprKind::Name(r) if i == 0 && rule_query => self.push(r, Kind::Rule, None, false),
                        _ if i == 1 && pred => {
                            let outer = (self.in_block, self.in_pred);
                            (self.in_block, self.in_pred) = (true, true);
                            self.expr(a);
                            (self.in_block, self.in_pred) = outer;
                        }
                        _ => self.expr(a),
                    }
                }
            }
            ExprKind::Unary(_, x) | ExprKind::Relative(x) => self.expr(x),
            ExprKind::Binary(_, l, r) => {
                self.expr(l);
                self.expr(r);
            }
            ExprKind::Case(branches, otherwise) => {
                for (c, v) in branches {
                    self.expr(c);
                    self.expr(v);
                }
                self.expr(otherwise);
            }
        }
    }
}

/// The occurrence whose name covers byte `offset`.
pub fn occurrence_at(occs: &[Occ], offset: usize) -> Option<&Occ> {
    let i = occs.partition_point(|o| (o.span.start as usize) <= offset);
    occs[..i].iter().rev().take(4).find(|o| (o.span.start as usize) <= offset && offset <= o.span.end as usize)
}

/// The word under byte `offset` of `text` (for text that does not parse): the name, its
/// byte range, the alias before a `.`, and whether a `(` follows.
pub fn word_at(text: &str, offset: usize) -> Option<(String, std::ops::Range<usize>, Option<String>, bool)> {
    let b = text.as_bytes();
    if offset > b.len() {
        return None;
    }
    let is_word = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    let mut start = offset;
    while start > 0 && is_word(b[start - 1]) {
        start -= 1;
    }
    let mut end = offset;
    while end < b.len() && is_word(b[end]) {
        end += 1;
    }
    if start == end || b[start].is_ascii_digit() {
        return None;
    }
    let mut alias = None;
    if start >= 2 && b[start - 1] == b'.' {
        let mut a = start - 1;
        while a > 0 && is_word(b[a - 1]) {
            a -= 1;
        }
        if a < start - 1 {
            alias = Some(text[a..start - 1].to_string());
        }
    }
    let call = b.get(end) == Some(&b'(');
    Some((text[start..end].to_string(), start..end, alias, call))
}

/// The doc line of each operation, from the operations table of docs/language.md (the
/// reference the user reads), keyed by operation name.
pub fn op_doc(name: &str) -> Option<&'static str> {
    use std::sync::OnceLock;
    static DOCS: OnceLock<Vec<(String, &'static str)>> = OnceLock::new();
    let docs = DOCS.get_or_init(|| {
        let text: &'static str = include_str!("../../docs/language.md");
        let mut out = Vec::new();
        let Some(start) = text.find("| operation | does |") else { return out };
        for line in text[start..].lines().skip(2) {
            if !line.starts_with('|') {
                break;
            }
            // `| forms | does |`, with `\|` inside the forms.
            let cells: Vec<&str> = line.trim_matches('|').split(" | ").collect();
            let [forms, does, ..] = cells[..] else { continue };
            let mut names = Vec::new();
            for part in forms.split('`').skip(1).step_by(2) {
                let n: String = part.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                if !n.is_empty() && !names.contains(&n) {
                    names.push(n);
                }
            }
            for n in names {
                out.push((n, does.trim()));
            }
        }
        out
    });
    docs.iter().find(|(n, _)| n == name).map(|(_, d)| *d)
}

/// Hover text of a built-in operation or expression function.
pub fn builtin_hover(name: &str, call: bool) -> Option<String> {
    if let Some(sig) = ops::op(name) {
        let mut s = format!("```fnt\n{}\n```\n", sig.summary);
        if let Some(d) = op_doc(name) {
            s.push_str(&format!("\n{d}\n"));
        }
        match sig.block {
            ops::BlockUse::Required => s.push_str("\nTakes a `{ … }` block."),
            ops::BlockUse::Optional => s.push_str("\nA `{ … }` block is optional."),
            ops::BlockUse::Forbidden => {}
        }
        if !sig.selectors.is_empty() {
            s.push_str(&format!("\n\nSelectors: {}", sig.selectors.join(", ")));
        }
        for (i, c) in sig.choices {
            s.push_str(&format!("\n\nArgument {} is one of: {}", i + 1, c.join(", ")));
        }
        return Some(s);
    }
    if call {
        if let Some((min, max)) = ops::function(name) {
            let arity = match max {
                Some(m) if m == min => format!("{min} argument{}", if min == 1 { "" } else { "s" }),
                Some(m) => format!("{min} to {m} arguments"),
                None => format!("{min} or more arguments"),
            };
            let mut s = format!("```fnt\n{name}(…)\n```\n\nBuilt-in function, {arity}.");
            if ops::TEST_QUERIES.contains(&name) {
                s.push_str(" Only inside `test` blocks.");
            }
            if matches!(name, "sin" | "cos" | "tan" | "asin" | "acos" | "atan" | "atan2") {
                s.push_str(" Angles in degrees.");
            }
            return Some(s);
        }
    }
    None
}

/// Hover text of a definition: its source (printed canonically), the comment block above
/// it, and for an attr its annotations spelt out.
pub fn def_hover(module: &Module, src: &str, def: &Def) -> String {
    let item = &module.items[def.item];
    let one = Module { items: vec![item.clone()], span: module.span };
    let printed = syntax::print(&one);
    let mut code: Vec<&str> = printed.lines().filter(|l| !l.starts_with('@')).collect();
    if code.len() > 12 {
        code.truncate(12);
        code.push("  …");
    }
    let mut s = format!("```fnt\n{}\n```\n", code.join("\n"));
    if let Item::Attr(a) = item {
        let arg = |name: &str| a.annotations.iter().find(|x| x.name.name == name).map(|x| &x.args);
        if let Some(args) = arg("Description") {
            if let Some(Expr { kind: ExprKind::Str(d), .. }) = args.first() {
                s.push_str(&format!("\n{d}\n"));
            }
        }
        s.push_str(&format!("\ndefault: `{}`", syntax::print_expr(&a.value)));
        if let Some(args) = arg("Range") {
            let v: Vec<String> = args.iter().map(syntax::print_expr).collect();
            s.push_str(&format!(" · range: {}", v.join(" … ")));
        }
        if let Some(args) = arg("Enum") {
            let v: Vec<String> = args.iter().map(syntax::print_expr).collect();
            s.push_str(&format!(" · one of: {}", v.join(", ")));
        }
        if let Some(args) = arg("Group") {
            if let Some(Expr { kind: ExprKind::Str(g), .. }) = args.first() {
                s.push_str(&format!(" · group: {g}"));
            }
        }
        s.push('\n');
    }
    let doc = doc_comment(src, item.span().start as usize);
    if !doc.is_empty() {
        s.push_str(&format!("\n{doc}\n"));
    }
    s
}

/// The own-line comments directly above byte `start` (no blank line between), their
/// markers stripped.
fn doc_comment(src: &str, start: usize) -> String {
    let Some(before) = src.get(..start) else { return String::new() };
    let mut lines: Vec<&str> = Vec::new();
    // The last line of `before` is the start of the item's own line unless it ends there.
    let partial = usize::from(!before.ends_with('\n'));
    for line in before.lines().rev().skip(partial) {
        let t = line.trim();
        if let Some(c) = t.strip_prefix('#').or_else(|| t.strip_prefix("//")) {
            lines.push(c.strip_prefix(' ').unwrap_or(c));
        } else {
            break;
        }
    }
    lines.reverse();
    lines.join("\n")
}

/// Where a completion is asked for, read from the text before the cursor.
#[derive(Debug, PartialEq)]
pub enum Context {
    /// Before `:` in a `comp` or `offset` block: these selectors.
    Selectors(Vec<&'static str>),
    /// An argument of an operation that takes one of these words or strings; `quoted`
    /// when the cursor is inside the string already.
    Choices { values: Vec<&'static str>, string: bool, quoted: bool },
    /// After `alias.`.
    Qualified(String),
    /// Inside a comment: nothing to offer.
    Nothing,
    /// Anywhere else.
    General,
}

/// Reads the completion context at byte `offset` of `text` (which need not parse).
pub fn context(text: &str, offset: usize) -> Context {
    let Some(before) = text.get(..offset) else { return Context::General };
    let b = before.as_bytes();
    // Open brackets (offset, byte), outside strings and comments.
    let mut stack: Vec<(usize, u8)> = Vec::new();
    let mut in_string = None;
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'"' => {
                let start = i;
                i += 1;
                loop {
                    match b.get(i) {
                        None => {
                            in_string = Some(start);
                            break;
                        }
                        Some(b'"') | Some(b'\n') => break,
                        Some(b'\\') => i += 2,
                        _ => i += 1,
                    }
                }
            }
            b'#' => {
                i = before[i..].find('\n').map_or(b.len(), |n| i + n);
                if i == b.len() {
                    return Context::Nothing;
                }
            }
            b'/' if b.get(i + 1) == Some(&b'/') => {
                i = before[i..].find('\n').map_or(b.len(), |n| i + n);
                if i == b.len() {
                    return Context::Nothing;
                }
            }
            b'/' if b.get(i + 1) == Some(&b'*') => match before[i + 2..].find("*/") {
                Some(n) => i += n + 3,
                None => return Context::Nothing,
            },
            c @ (b'(' | b'[' | b'{') => stack.push((i, c)),
            b')' | b']' | b'}' => {
                stack.pop();
            }
            _ => {}
        }
        i += 1;
    }
    // `alias.` right before the cursor.
    let word_start = before.trim_end_matches(|c: char| c.is_ascii_alphanumeric() || c == '_').len();
    if in_string.is_none() && before[..word_start].ends_with('.') {
        let head = &before[..word_start - 1];
        let alias = &head[head.trim_end_matches(|c: char| c.is_ascii_alphanumeric() || c == '_').len()..];
        if !alias.is_empty() && !alias.as_bytes()[0].is_ascii_digit() {
            return Context::Qualified(alias.to_string());
        }
    }
    let Some(&(open, kind)) = stack.last() else { return Context::General };
    let call_name = |at: usize| {
        let head = &before[..at];
        head[head.trim_end_matches(|c: char| c.is_ascii_alphanumeric() || c == '_').len()..].to_string()
    };
    match kind {
        b'(' => {
            let name = call_name(open);
            let Some(sig) = ops::op(&name) else { return Context::General };
            let arg = before[open + 1..].bytes().filter(|&c| c == b',').count();
            let quoted = in_string.is_some();
            if arg == 0 {
                if let Some(words) = sig.words {
                    return Context::Choices { values: words.to_vec(), string: false, quoted };
                }
                if matches!(name.as_str(), "i" | "insert") {
                    return Context::Choices { values: ops::BUILTIN_ASSETS.to_vec(), string: true, quoted };
                }
            }
            match sig.choices(arg) {
                Some(c) => Context::Choices { values: c.to_vec(), string: true, quoted },
                None => Context::General,
            }
        }
        b'{' => {
            // `comp(f) {` or `offset(d) {`: find the call before the brace.
            let head = before[..open].trim_end();
            let Some(close) = head.strip_suffix(')') else { return Context::General };
            let Some(paren) = close.rfind('(') else { return Context::General };
            let name = call_name(paren);
            let Some(sig) = ops::op(&name) else { return Context::General };
            if sig.selectors.is_empty() {
                return Context::General;
            }
            // Only before the `:` of the current entry.
            let entry = &before[open + 1..];
            let entry = &entry[entry.rfind('|').map_or(0, |n| n + 1)..];
            if entry.contains(':') {
                return Context::General;
            }
            let word = close[paren + 1..].trim();
            Context::Selectors(ops::selectors_for(sig, Some(word)).to_vec())
        }
        _ => Context::General,
    }
}

/// Definitions found by reading lines, for a document that has never parsed: `attr x`,
/// `const x`, `Name -->`, `Name(a) -->`, `name(a) =`, after any annotations.
pub fn scan_defs(text: &str) -> Vec<(String, Kind)> {
    let mut out = Vec::new();
    for line in text.lines() {
        let mut t = line.trim_start();
        while let Some(rest) = t.strip_prefix('@') {
            let n = rest.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(rest.len());
            t = &rest[n..];
            if t.starts_with('(') {
                t = t.find(')').map_or("", |n| &t[n + 1..]);
            }
            t = t.trim_start();
        }
        let word = |s: &str| -> String { s.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect() };
        if let Some(r) = t.strip_prefix("attr ").or_else(|| t.strip_prefix("const ")) {
            let w = word(r.trim_start());
            if !w.is_empty() {
                out.push((w, Kind::Value));
            }
            continue;
        }
        let w = word(t);
        if w.is_empty() || w.as_bytes()[0].is_ascii_digit() {
            continue;
        }
        let mut rest = &t[w.len()..];
        if rest.starts_with('(') {
            rest = rest.find(')').map_or("", |n| &rest[n + 1..]);
        }
        let rest = rest.trim_start();
        if rest.starts_with("-->") {
            out.push((w, Kind::Rule));
        } else if rest.starts_with('=') && !rest.starts_with("==") && t[w.len()..].starts_with('(') {
            out.push((w, Kind::Func));
        }
    }
    out
}

/// Why renaming to `new` the name of kind `kind` written at `occ` (an occurrence in an
/// item whose parameters are `params`, [`item_params`]) would make that place mean something else, if it would: a parameter, block
/// name or predicate name of that name is nearer there and would capture the use
/// (resolved as the compiler does, [`crate::lang::names::local`]); for a function, a
/// built-in of that name, whose calls would then reach the user's function, or a query.
pub fn capture(params: &[String], kind: Kind, occ: &Occ, new: &str) -> Option<String> {
    use crate::lang::names::{local, Local};
    match kind {
        Kind::Value if occ.module.is_none() && !occ.is_def => {
            match local(new, params.iter().map(String::as_str), occ.in_pred, occ.in_block) {
                Local::Global => None,
                Local::Param(_) => Some(format!("`{new}` is a parameter where `{}` is used", occ.name)),
                Local::Block(_) => {
                    Some(format!("`{new}` is a block name inside the block where `{}` is used", occ.name))
                }
                Local::Predicate(_) => {
                    Some(format!("`{new}` is a predicate name in the predicate where `{}` is used", occ.name))
                }
            }
        }
        Kind::Func if ops::FUNCTIONS.iter().any(|(n, ..)| *n == new) => Some(format!("`{new}` is a built-in function")),
        Kind::Func if ops::RULE_QUERIES.contains(&new) || new == "report" => {
            Some(format!("`{new}(…)` is a built-in query"))
        }
        _ => None,
    }
}

/// The parameters of item `item` of `module` (none for what is not a rule or function).
pub fn item_params(module: &Module, item: usize) -> Vec<String> {
    match module.items.get(item) {
        Some(Item::Rule(r)) => r.params.iter().map(|p| p.name.clone()).collect(),
        Some(Item::Func(f)) => f.params.iter().map(|p| p.name.clone()).collect(),
        _ => Vec::new(),
    }
}

/// Whether `name` can be written as a rule, attr, const or function name.
pub fn valid_name(name: &str) -> bool {
    let mut chars = name.chars();
    let first_ok = chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_');
    const KEYWORDS: &[&str] = &[
        "case", "const", "else", "expect", "error", "set", "seed", "start", "attr", "as", "test", "true", "false",
        "import", "on", "preset", "within", "NIL",
    ];
    first_ok
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !KEYWORDS.contains(&name)
        && !syntax::OPERATIONS.contains(&name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_completion_context() {
        let t = "A --> comp(f) { top: X | ";
        assert!(matches!(context(t, t.len()), Context::Selectors(s) if s.contains(&"side")));
        let t = "A --> comp(e) { ";
        assert_eq!(context(t, t.len()), Context::Selectors(vec!["all"]));
        let t = "A --> dome(2, \"";
        assert!(
            matches!(context(t, t.len()), Context::Choices { values, quoted: true, .. } if values.contains(&"onion"))
        );
        let t = "A --> split(";
        assert!(matches!(context(t, t.len()), Context::Choices { values, string: false, .. } if values.contains(&"x")));
        let t = "A --> arches.";
        assert_eq!(context(t, t.len()), Context::Qualified("arches".into()));
        let t = "A --> extrude(2) ";
        assert_eq!(context(t, t.len()), Context::General);
    }

    #[test]
    fn every_operation_has_a_doc_line() {
        for op in ops::OPS {
            assert!(op_doc(op.name).is_some(), "{} has no row in docs/language.md", op.name);
        }
    }

    #[test]
    fn scans_definitions_of_broken_text() {
        let d = scan_defs("@Range(1, 2) attr h = 3\nconst k = \nLot(a) --> extrude(\nf(x) = x +\n  B C\n");
        let names: Vec<&str> = d.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["h", "k", "Lot", "f"]);
    }
}
