//! The pretty-printer: an AST back to canonical `.fnt` source. Parsing its output gives an
//! equal AST (spans aside). [`print`] drops comments; [`format_source`] (what `fnt fmt`
//! runs) puts back every comment of the source text and its blank lines between items.
//!
//! Layout: one item per line group, two-space indents, a rule or block on one line when it
//! fits in [`WIDTH`] columns, otherwise one case branch or block entry per line:
//!
//! ```text
//! Lot --> split(x) {
//!     2: NIL
//!   | 8: extrude(3) House
//!   | ~1: Yard
//! }
//! ```
//!
//! Expressions get the parentheses their precedence needs and no others (a nested `case`
//! expression is always parenthesised). A nested case or choice without `else` that would
//! swallow the branches after it is wrapped in `( … )`.
//!
//! Comments are anchored at the places the layout puts on a line of their own: items,
//! statements of a sequence, block entries, case and choice branches, test statements and
//! preset assignments. A comment alone on its line stays alone on its line before the next
//! anchor; any other comment trails the construct it is in or follows (a comment inside an
//! expression moves to the end of that statement's line, except a one-line block comment
//! before an argument of an operation, a successor or a call in them, which stays before
//! that argument). Block comments come out with `\n` line ends. A construct holding a comment is
//! never printed flat, so a `#` comment cannot swallow the code after it. One blank line
//! between items, or between comments at item level, is kept where the source had one.

use super::trivia::{self, Comment};
use crate::ast::*;
use std::fmt::Write;

/// The line width the printer aims for.
pub const WIDTH: usize = 100;

/// Pretty-prints a module back to `.fnt` source (canonical formatting), without comments.
pub fn print(module: &Module) -> String {
    print_with(module, Trivia { src: "", list: Vec::new(), next: 0, last_end: 0 })
}

/// Pretty-prints `module`, parsed from `src`, keeping the comments of `src`.
pub fn format_source(module: &Module, src: &str) -> String {
    SOURCE.with(|s| *s.borrow_mut() = src.to_string());
    let out = print_with(module, Trivia { src, list: trivia::comments(src), next: 0, last_end: 0 });
    SOURCE.with(|s| s.borrow_mut().clear());
    out
}

thread_local! {
    /// The source [`format_source`] is formatting, so that a number keeps the spelling its
    /// author gave it (`9.0`, `1e3`) where that spelling reads back as the same value. The
    /// expression printers are free functions; this saves threading the text through each.
    static SOURCE: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
}

/// The number as written at `span` of the source being formatted, if it is a plain literal
/// of value `v`.
fn written_num(span: crate::span::Span, v: f64) -> Option<String> {
    SOURCE.with(|s| {
        let s = s.borrow();
        let text = s.get(span.start as usize..span.end as usize)?;
        let plain = !text.is_empty() && text.bytes().all(|b| b.is_ascii_digit() || b".eE+-_".contains(&b));
        (plain && text.parse::<f64>().ok()? == v).then(|| text.to_string())
    })
}

fn print_with(module: &Module, trivia: Trivia<'_>) -> String {
    let mut out = String::new();
    let mut prev: Option<(u8, bool)> = None;
    let mut p = Printer { out: String::new(), line_start: 0, line_indent: 0, trivia, pending_break: false };
    // End of the previous item and its trailing comments, for the blank lines of the source.
    let mut last_end = 0;
    for item in &module.items {
        let span = item.span();
        let start = span.start as usize;
        let leading = p.trivia.take_before(start);
        let first = leading.first().map_or(start, |c| c.start);
        let single = {
            p.out.clear();
            p.line_start = 0;
            p.line_indent = 0;
            p.item(item);
            !p.out.trim_end().contains('\n') && !has_annotations(item)
        };
        let group = group_of(item);
        if let Some((g, s)) = prev {
            if g != group || !s || !single || trivia::blank_between(p.trivia.src, last_end, first) {
                out.push('\n');
            }
        }
        let mut from = last_end;
        for c in &leading {
            if c.blank_before && from > 0 && !out.is_empty() && !out.ends_with("\n\n") {
                out.push('\n');
            }
            out.push_str(&comment_text(c, p.trivia.src));
            out.push('\n');
            from = c.end;
        }
        if !leading.is_empty() && trivia::blank_between(p.trivia.src, from, start) {
            out.push('\n');
        }
        out.push_str(&p.out);
        last_end = p.trivia.last_end.max(span.end as usize);
        prev = Some((group, single));
    }
    let rest = p.trivia.take_before(usize::MAX);
    for c in &rest {
        if c.blank_before && !out.is_empty() && !out.ends_with("\n\n") {
            out.push('\n');
        }
        out.push_str(&comment_text(c, p.trivia.src));
        out.push('\n');
    }
    out
}

fn test_stmt_span(s: &TestStmt) -> crate::span::Span {
    match s {
        TestStmt::Set(a) => a.span,
        TestStmt::Seed(_, span) | TestStmt::Preset(_, span) => *span,
        TestStmt::Start(st) => st.span,
        TestStmt::Expect(e) => e.span,
    }
}

/// A comment's text as written out: trailing spaces dropped and, inside a block comment,
/// `\r\n` line ends made `\n` like every other line end of the output, so a CRLF file
/// does not come out with mixed line ends.
fn comment_text(c: &Comment, src: &str) -> String {
    c.text(src).trim_end().replace("\r\n", "\n")
}

/// The comments of the source not yet written, in order.
struct Trivia<'s> {
    src: &'s str,
    list: Vec<Comment>,
    next: usize,
    /// End of the last comment taken.
    last_end: usize,
}

impl Trivia<'_> {
    /// Whether a comment not yet written starts before `pos`.
    fn before(&self, pos: usize) -> bool {
        self.list.get(self.next).is_some_and(|c| c.start < pos)
    }

    fn take_before(&mut self, pos: usize) -> Vec<Comment> {
        let mut out = Vec::new();
        while self.before(pos) {
            out.push(self.take());
        }
        out
    }

    fn take(&mut self) -> Comment {
        let c = self.list[self.next].clone();
        self.next += 1;
        self.last_end = self.last_end.max(c.end);
        c
    }
}

fn group_of(item: &Item) -> u8 {
    match item {
        Item::Import(_) => 0,
        Item::Attr(_) | Item::Const(_) | Item::Func(_) => 1,
        Item::Preset(_) => 2,
        Item::Rule(_) => 3,
        Item::Test(_) => 4,
    }
}

fn has_annotations(item: &Item) -> bool {
    match item {
        Item::Attr(a) => !a.annotations.is_empty(),
        Item::Const(c) => !c.annotations.is_empty(),
        Item::Func(f) => !f.annotations.is_empty(),
        Item::Rule(r) => !r.annotations.is_empty(),
        _ => false,
    }
}

/// What may follow a body in its place; a body that would swallow it needs `( … )`.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Follow {
    Nothing,
    Case,
    Weight,
    Else,
}

/// Which following tokens a body would take as its own.
fn absorbs(body: &Body, follow: Follow) -> bool {
    match body {
        Body::Seq(_) => false,
        Body::Case(c) => match &c.otherwise {
            Some(e) => absorbs(e, follow),
            None => {
                matches!(follow, Follow::Case | Follow::Else)
                    || c.branches.last().is_some_and(|b| absorbs(&b.body, follow))
            }
        },
        Body::Stochastic(s) => match &s.otherwise {
            Some(e) => absorbs(e, follow),
            None => {
                matches!(follow, Follow::Weight | Follow::Else)
                    || s.branches.last().is_some_and(|b| absorbs(&b.body, follow))
            }
        },
    }
}

struct Printer<'s> {
    out: String,
    /// Byte offset where the current line starts.
    line_start: usize,
    /// Column at which the current line's content starts: blocks broken on this line
    /// close at this column.
    line_indent: usize,
    trivia: Trivia<'s>,
    /// A comment ended the current line: whatever comes next starts a new one.
    pending_break: bool,
}

impl Printer<'_> {
    fn col(&self) -> usize {
        self.out[self.line_start..].chars().count()
    }

    fn newline(&mut self, indent: usize) {
        while self.out.ends_with(' ') {
            self.out.pop();
        }
        self.out.push('\n');
        self.line_start = self.out.len();
        for _ in 0..indent {
            self.out.push(' ');
        }
        self.line_indent = indent;
    }

    /// Whether `flat`, a construct ending at byte `end` of the source, fits on the current
    /// line. A construct with a comment in it (or before it, not yet written) never does.
    fn fits(&self, flat: &str, end: u32) -> bool {
        self.col() + flat.chars().count() <= WIDTH && !flat.contains('\n') && !self.trivia.before(end as usize)
    }

    fn line_blank(&self) -> bool {
        self.out[self.line_start..].trim().is_empty()
    }

    /// Starts a new line at `indent`, unless the current one is still empty.
    fn brk(&mut self, indent: usize) {
        if self.line_blank() {
            self.out.truncate(self.line_start);
            for _ in 0..indent {
                self.out.push(' ');
            }
            self.line_indent = indent;
        } else {
            self.newline(indent);
        }
        self.pending_break = false;
    }

    /// Writes a comment: after the code on the current line when it trailed code in the
    /// source (or `trailing` says so), else on a line of its own at `indent`.
    fn comment(&mut self, c: &Comment, indent: usize, trailing: bool) {
        let text = &comment_text(c, self.trivia.src);
        // Never after a line comment: the two would read back as one.
        if (trailing || !c.own_line) && !self.line_blank() && !self.pending_break {
            while self.out.ends_with(' ') {
                self.out.pop();
            }
            self.out.push(' ');
            self.out.push_str(text);
            self.pending_break |= c.line || text.contains('\n');
            if !self.pending_break {
                // Code may follow a block comment on the same line.
                self.out.push(' ');
            }
        } else {
            self.brk(indent);
            self.out.push_str(text);
            self.pending_break = true;
        }
    }

    /// Writes the comments that come before byte `pos` (an anchor's start).
    fn lead(&mut self, pos: u32, indent: usize) {
        while self.trivia.before(pos as usize) {
            let c = self.trivia.take();
            self.comment(&c, indent, false);
        }
    }

    /// Writes the comments inside a construct that ended at byte `end`, and those after it
    /// on the same source line, at the end of the current line.
    fn trail(&mut self, end: u32, indent: usize) {
        let mut from = end as usize;
        while let Some(c) = self.trivia.list.get(self.trivia.next) {
            // After a line comment the rest waits for the next anchor, where a comment on a
            // line of its own belongs.
            if self.pending_break || (c.start >= from && !trivia::same_line(self.trivia.src, from, c.start)) {
                break;
            }
            let c = self.trivia.take();
            from = from.max(c.end);
            self.comment(&c, indent, true);
        }
    }

    /// Honours a comment that ended the line: a new line at `indent`.
    fn settle(&mut self, indent: usize) {
        if self.pending_break {
            self.brk(indent);
        }
    }

    // ------------------------------------------------------------ items

    fn item(&mut self, item: &Item) {
        match item {
            Item::Import(i) => {
                let _ = write!(self.out, "import {} as {}", string(&i.path), i.alias.name);
            }
            Item::Attr(a) => {
                self.annotations(&a.annotations);
                let _ = write!(self.out, "attr {} = {}", a.name.name, expr(&a.value));
            }
            Item::Const(c) => {
                self.annotations(&c.annotations);
                let _ = write!(self.out, "const {} = {}", c.name.name, expr(&c.value));
            }
            Item::Func(f) => {
                self.annotations(&f.annotations);
                let _ = write!(self.out, "{}{} = {}", f.name.name, params(&f.params), expr(&f.body));
            }
            Item::Preset(p) => self.preset(p),
            Item::Rule(r) => self.rule(r),
            Item::Test(t) => self.test(t),
        }
        self.trail(item.span().end, 0);
        self.pending_break = false;
        self.newline(0);
    }

    /// An item's annotations above it, as many to a line as fit (CGA's own habit:
    /// `@Group("Size") @Range(3, 30)`), a long one alone on its line. Only the width
    /// decides: comments are not anchored between annotations (one inside them trails the
    /// item either way), so a second run lays them out the same.
    fn annotations(&mut self, anns: &[Annotation]) {
        let mut on_line = false;
        for a in anns {
            let text = if a.args.is_empty() {
                format!("@{}", a.name.name)
            } else {
                format!("@{}{}", a.name.name, args(&a.args))
            };
            if on_line && self.col() + 1 + text.chars().count() > WIDTH {
                self.newline(0);
                on_line = false;
            }
            if on_line {
                self.out.push(' ');
            }
            self.out.push_str(&text);
            on_line = true;
        }
        if on_line {
            self.newline(0);
        }
    }

    fn preset(&mut self, p: &Preset) {
        let assigns: Vec<String> = p.assigns.iter().map(|a| format!("{} = {}", a.name.name, expr(&a.value))).collect();
        let flat = if assigns.is_empty() {
            format!("preset {} {{}}", p.name.name)
        } else {
            format!("preset {} {{ {} }}", p.name.name, assigns.join("  "))
        };
        if self.fits(&flat, p.span.end) {
            self.out.push_str(&flat);
            return;
        }
        let _ = write!(self.out, "preset {} {{", p.name.name);
        for (a, text) in p.assigns.iter().zip(&assigns) {
            self.lead(a.span.start, 2);
            self.brk(2);
            self.out.push_str(text);
            self.trail(a.span.end, 2);
        }
        self.lead(p.span.end, 2);
        self.brk(0);
        self.out.push('}');
    }

    fn test(&mut self, t: &TestDecl) {
        let _ = write!(self.out, "test {} {{", string(&t.name));
        for s in &t.stmts {
            self.lead(test_stmt_span(s).start, 2);
            self.brk(2);
            match s {
                TestStmt::Set(a) => {
                    let _ = write!(self.out, "set {} = {}", a.name.name, expr(&a.value));
                }
                TestStmt::Seed(e, _) => {
                    let _ = write!(self.out, "seed {}", expr(e));
                }
                TestStmt::Preset(p, _) => {
                    let _ = write!(self.out, "preset {}", p.name);
                }
                TestStmt::Start(st) => {
                    let _ = write!(self.out, "start {}", st.rule.display());
                    if let Some(a) = &st.args {
                        self.out.push_str(&args(a));
                    }
                    if let Some(on) = &st.on {
                        let _ = write!(self.out, " on {}", expr(on));
                    }
                }
                TestStmt::Expect(e) => match &e.kind {
                    ExpectKind::Cond(c) => {
                        let _ = write!(self.out, "expect {}", expr(c));
                    }
                    ExpectKind::Approx { left, right, tol } => {
                        let _ = write!(self.out, "expect {} ≈ {} within {}", expr(left), expr(right), expr(tol));
                    }
                    ExpectKind::Error(text, _) if crate::lang::codes::Code::from_name(text).is_some() => {
                        let _ = write!(self.out, "expect error {text}");
                    }
                    ExpectKind::Error(text, _) => {
                        let _ = write!(self.out, "expect error {}", string(text));
                    }
                },
            }
            self.trail(test_stmt_span(s).end, 2);
        }
        self.lead(t.span.end, 2);
        self.brk(0);
        self.out.push('}');
    }

    fn rule(&mut self, r: &RuleDecl) {
        self.annotations(&r.annotations);
        let head =
            if r.params.is_empty() { r.name.name.clone() } else { format!("{}{}", r.name.name, params(&r.params)) };
        let flat = format!("{head} --> {}", flat_body(&r.body, Follow::Nothing));
        if self.fits(&flat, r.span.end) {
            self.out.push_str(&flat);
            return;
        }
        let _ = write!(self.out, "{head} -->");
        match &r.body {
            Body::Seq(s) => {
                self.out.push(' ');
                // Continuation lines line up under the first statement, unless the head is long.
                let align = if self.col() <= 24 { self.col() } else { 2 };
                self.line_indent = align;
                self.seq(&s.stmts, align);
            }
            body => {
                self.newline(2);
                self.body(body, 2, Follow::Nothing);
            }
        }
    }

    // ------------------------------------------------------------ bodies

    /// Writes a body at the current position; continuation lines are indented by `indent`.
    fn body(&mut self, body: &Body, indent: usize, follow: Follow) {
        let grouped = absorbs(body, follow);
        let flat = flat_body(body, follow);
        if self.fits(&flat, body.span().end) {
            self.out.push_str(&flat);
            return;
        }
        if grouped {
            self.out.push('(');
        }
        let inner_follow = if grouped { Follow::Nothing } else { follow };
        match body {
            Body::Seq(s) => self.seq(&s.stmts, indent),
            Body::Case(c) => {
                for (i, b) in c.branches.iter().enumerate() {
                    self.lead(b.span.start, indent);
                    if i > 0 || self.pending_break {
                        self.brk(indent);
                    }
                    let _ = write!(self.out, "case {}: ", expr_min(&b.cond, 1));
                    let f = branch_follow(i, c.branches.len(), Follow::Case, c.otherwise.is_some(), inner_follow);
                    self.branch_body(&b.body, indent, f);
                    self.trail(b.span.end, indent);
                }
                if let Some(e) = &c.otherwise {
                    self.lead(e.span().start, indent);
                    self.brk(indent);
                    self.out.push_str("else: ");
                    self.branch_body(e, indent, inner_follow);
                }
            }
            Body::Stochastic(s) => {
                for (i, b) in s.branches.iter().enumerate() {
                    self.lead(b.span.start, indent);
                    if i > 0 || self.pending_break {
                        self.brk(indent);
                    }
                    let _ = write!(self.out, "{}%: ", weight(&b.weight));
                    let f = branch_follow(i, s.branches.len(), Follow::Weight, s.otherwise.is_some(), inner_follow);
                    self.branch_body(&b.body, indent, f);
                    self.trail(b.span.end, indent);
                }
                if let Some(e) = &s.otherwise {
                    self.lead(e.span().start, indent);
                    self.brk(indent);
                    self.out.push_str("else: ");
                    self.branch_body(e, indent, inner_follow);
                }
            }
        }
        if grouped {
            self.settle(indent);
            self.out.push(')');
        }
    }

    /// A branch's body: on the branch's line if it fits, else on the lines below it.
    fn branch_body(&mut self, body: &Body, indent: usize, follow: Follow) {
        let flat = flat_body(body, follow);
        if self.fits(&flat, body.span().end) || matches!(body, Body::Seq(_)) {
            self.body(body, indent + 2, follow);
        } else {
            self.newline(indent + 2);
            self.body(body, indent + 2, follow);
        }
    }

    /// A sequence; when it does not fit on the line, every `[ … ]` in it gets a line of its
    /// own, as branches of the shape tree read best one under another.
    fn seq(&mut self, stmts: &[Stmt], indent: usize) {
        let line_indent = self.line_indent;
        let broken = stmts.len() > 1 && !self.fits(&flat_stmts(stmts), stmts.last().map_or(0, |s| s.span().end));
        for (i, s) in stmts.iter().enumerate() {
            let flat = flat_stmt(s);
            self.lead(s.span().start, indent.max(line_indent));
            let own_line = broken && i > 0 && (matches!(s, Stmt::Push(_)) || matches!(stmts[i - 1], Stmt::Push(_)));
            if self.pending_break {
                self.brk(indent.max(line_indent));
            } else if i > 0 && !self.line_blank() {
                if own_line || (self.col() + 1 + flat.chars().count() > WIDTH && self.col() > indent) {
                    self.newline(indent.max(line_indent));
                } else if !self.out.ends_with(' ') {
                    self.out.push(' ');
                }
            }
            self.stmt(s, indent);
            self.trail(s.span().end, indent.max(line_indent));
        }
    }

    fn stmt(&mut self, s: &Stmt, indent: usize) {
        let flat = flat_stmt(s);
        if self.fits(&flat, s.span().end) {
            self.out.push_str(&flat);
            return;
        }
        match s {
            Stmt::Op(op) => {
                self.out.push_str(&op.name.name);
                self.args(&op.args);
                if let Some(b) = &op.block {
                    self.out.push(' ');
                    self.block(&b.entries, b.span.end, false);
                }
            }
            Stmt::Push(seq) => {
                self.out.push_str("[ ");
                let base = self.line_indent;
                self.seq(&seq.stmts, indent + 2);
                self.lead(seq.span.end, indent + 2);
                if self.pending_break || self.line_indent != base || self.out[self.line_start..].contains('\n') {
                    self.newline(base);
                    self.out.push(']');
                } else {
                    self.out.push_str(if self.out.ends_with(' ') { "]" } else { " ]" });
                }
            }
            Stmt::Successor(succ) => {
                self.out.push_str(&succ.rule.display());
                if let Some(a) = &succ.args {
                    self.args(a);
                }
            }
            other => self.out.push_str(&flat_stmt(other)),
        }
    }

    /// Writes `(a, b, …)` with the block comments that stand before an argument in the
    /// source kept before it (`f(a, /* c */ b)`), and so too inside a call that is an
    /// argument. A line comment, or one spanning lines, is left to trail the statement: it
    /// would end the line inside the parentheses.
    fn args(&mut self, a: &[Expr]) {
        self.out.push('(');
        for (i, e) in a.iter().enumerate() {
            if i > 0 {
                self.out.push_str(", ");
            }
            self.inline_comments(e.span.start as usize);
            match &e.kind {
                ExprKind::Call { module, name, args: inner } if self.trivia.before(e.span.end as usize) => {
                    if let Some(m) = module {
                        self.out.push_str(&m.name);
                        self.out.push('.');
                    }
                    self.out.push_str(&name.name);
                    self.args(inner);
                }
                _ => self.out.push_str(&expr(e)),
            }
        }
        self.out.push(')');
    }

    /// Writes, inline, the block comments on one line that come before byte `pos`, each
    /// followed by a space; stops at the first other comment (comments keep their order).
    fn inline_comments(&mut self, pos: usize) {
        while let Some(c) = self.trivia.list.get(self.trivia.next) {
            let text = c.text(self.trivia.src);
            if c.start >= pos || c.line || text.contains('\n') || self.pending_break {
                break;
            }
            let text = text.to_string();
            self.trivia.take();
            self.out.push_str(&text);
            self.out.push(' ');
        }
    }

    /// Writes `{ entries }` (or `{ entries }*`), broken one entry per line.
    fn block(&mut self, entries: &[Entry], end: u32, repeat: bool) {
        let base = self.line_indent;
        self.out.push('{');
        for (i, e) in entries.iter().enumerate() {
            self.lead(e.span().start, base + 2);
            self.brk(base + 2);
            self.out.push_str(if i == 0 { "  " } else { "| " });
            self.line_indent = base + 4;
            self.entry(e);
            self.trail(e.span().end, base + 4);
        }
        self.lead(end, base + 2);
        self.brk(base);
        self.out.push_str(if repeat { "}*" } else { "}" });
    }

    fn entry(&mut self, e: &Entry) {
        let flat = flat_entry(e);
        if self.fits(&flat, e.span().end) {
            self.out.push_str(&flat);
            return;
        }
        match e {
            Entry::Repeat(r) => self.block(&r.entries, r.span.end, true),
            Entry::Item(item) => {
                if let Some(h) = &item.head {
                    self.out.push_str(&head(h));
                    self.out.push_str(": ");
                }
                let indent = self.line_indent + 2;
                self.body(&item.body, indent, Follow::Nothing);
            }
        }
    }
}

fn branch_follow(i: usize, n: usize, next: Follow, has_else: bool, outer: Follow) -> Follow {
    if i + 1 < n {
        next
    } else if has_else {
        Follow::Else
    } else {
        outer
    }
}

// ---------------------------------------------------------------- flat forms

fn flat_body(body: &Body, follow: Follow) -> String {
    let grouped = absorbs(body, follow);
    let inner_follow = if grouped { Follow::Nothing } else { follow };
    let mut s = String::new();
    match body {
        Body::Seq(seq) => s = flat_stmts(&seq.stmts),
        Body::Case(c) => {
            for (i, b) in c.branches.iter().enumerate() {
                if i > 0 {
                    s.push(' ');
                }
                let f = branch_follow(i, c.branches.len(), Follow::Case, c.otherwise.is_some(), inner_follow);
                let _ = write!(s, "case {}: {}", expr_min(&b.cond, 1), flat_body(&b.body, f));
            }
            if let Some(e) = &c.otherwise {
                let _ = write!(s, " else: {}", flat_body(e, inner_follow));
            }
        }
        Body::Stochastic(st) => {
            for (i, b) in st.branches.iter().enumerate() {
                if i > 0 {
                    s.push(' ');
                }
                let f = branch_follow(i, st.branches.len(), Follow::Weight, st.otherwise.is_some(), inner_follow);
                let _ = write!(s, "{}%: {}", weight(&b.weight), flat_body(&b.body, f));
            }
            if let Some(e) = &st.otherwise {
                let _ = write!(s, " else: {}", flat_body(e, inner_follow));
            }
        }
    }
    if grouped {
        format!("({s})")
    } else {
        s
    }
}

fn flat_stmts(stmts: &[Stmt]) -> String {
    let parts: Vec<String> = stmts.iter().map(flat_stmt).collect();
    parts.join(" ")
}

fn flat_stmt(s: &Stmt) -> String {
    match s {
        Stmt::Nil(_) => "NIL".into(),
        Stmt::Push(seq) => {
            if seq.stmts.is_empty() {
                "[ ]".into()
            } else {
                format!("[ {} ]", flat_stmts(&seq.stmts))
            }
        }
        Stmt::Successor(succ) => {
            let mut s = succ.rule.display();
            if let Some(a) = &succ.args {
                s.push_str(&args(a));
            }
            s
        }
        Stmt::Op(op) => {
            let mut s = format!("{}{}", op.name.name, args(&op.args));
            if let Some(b) = &op.block {
                s.push(' ');
                s.push_str(&flat_entries(&b.entries));
            }
            s
        }
    }
}

fn flat_entries(entries: &[Entry]) -> String {
    let parts: Vec<String> = entries.iter().map(flat_entry).collect();
    format!("{{ {} }}", parts.join(" | "))
}

fn flat_entry(e: &Entry) -> String {
    match e {
        Entry::Repeat(r) => format!("{}*", flat_entries(&r.entries)),
        Entry::Item(item) => match &item.head {
            Some(h) => format!("{}: {}", head(h), flat_body(&item.body, Follow::Nothing)),
            None => flat_body(&item.body, Follow::Nothing),
        },
    }
}

fn head(h: &Head) -> String {
    match h {
        Head::Selector(id) => id.name.clone(),
        Head::Size(SizeKind::Floating, e) => format!("~{}", expr_min(e, 7)),
        Head::Size(SizeKind::Relative, e) => format!("'{}", expr_min(e, 7)),
        Head::Size(SizeKind::Absolute, e) => {
            let s = expr_min(e, 1);
            // Written bare, these would read back as a relative size (`'x + 1`) or a
            // selector (`top`).
            if s.starts_with('\'') || matches!(e.kind, ExprKind::Name(_)) {
                format!("({s})")
            } else {
                s
            }
        }
    }
}

fn weight(e: &Expr) -> String {
    match e.kind {
        ExprKind::Num(v) => written_num(e.span, v).unwrap_or_else(|| num(v)),
        _ => format!("({})", expr(e)),
    }
}

fn params(ps: &[Ident]) -> String {
    let names: Vec<&str> = ps.iter().map(|p| p.name.as_str()).collect();
    format!("({})", names.join(", "))
}

fn args(a: &[Expr]) -> String {
    let parts: Vec<String> = a.iter().map(expr).collect();
    format!("({})", parts.join(", "))
}

// ---------------------------------------------------------------- expressions

/// Binding level of an expression: an operand printed where a level of at least `min`
/// is needed gets parentheses.
fn level(e: &Expr) -> u8 {
    match &e.kind {
        ExprKind::Case(..) => 0,
        ExprKind::Binary(op, ..) => op.precedence(),
        ExprKind::Unary(..) | ExprKind::Relative(_) => 6,
        ExprKind::Field(..) => 8,
        _ => 9,
    }
}

fn expr(e: &Expr) -> String {
    expr_min(e, 0)
}

/// An expression in canonical form (for hover text and messages).
pub fn print_expr(e: &Expr) -> String {
    expr(e)
}

fn expr_min(e: &Expr, min: u8) -> String {
    let mut s = String::new();
    write_expr(&mut s, e, min);
    s
}

fn write_expr(s: &mut String, e: &Expr, min: u8) {
    if level(e) < min {
        s.push('(');
        write_expr(s, e, 0);
        s.push(')');
        return;
    }
    match &e.kind {
        ExprKind::Num(v) => s.push_str(&written_num(e.span, *v).unwrap_or_else(|| num(*v))),
        ExprKind::Str(v) => s.push_str(&string(v)),
        ExprKind::Bool(b) => s.push_str(if *b { "true" } else { "false" }),
        ExprKind::Name(id) => s.push_str(&id.name),
        ExprKind::Field(inner, f) => {
            let min = if matches!(inner.kind, ExprKind::Num(_)) { 10 } else { 8 };
            write_expr(s, inner, min);
            s.push('.');
            s.push_str(&f.name);
        }
        ExprKind::Call { module, name, args: a } => {
            if let Some(m) = module {
                s.push_str(&m.name);
                s.push('.');
            }
            s.push_str(&name.name);
            s.push_str(&args(a));
        }
        ExprKind::Unary(op, inner) => {
            s.push(if *op == UnOp::Neg { '-' } else { '!' });
            write_expr(s, inner, 6);
        }
        ExprKind::Relative(inner) => {
            s.push('\'');
            write_expr(s, inner, 6);
        }
        ExprKind::Binary(op, l, r) => {
            let p = op.precedence();
            let (lmin, rmin) = if *op == BinOp::Pow { (8, 6) } else { (p, p + 1) };
            write_expr(s, l, lmin);
            s.push(' ');
            s.push_str(op.symbol());
            s.push(' ');
            write_expr(s, r, rmin);
        }
        ExprKind::Case(branches, otherwise) => {
            for (c, v) in branches {
                s.push_str("case ");
                write_expr(s, c, 1);
                s.push_str(": ");
                write_expr(s, v, 1);
                s.push(' ');
            }
            s.push_str("else: ");
            write_expr(s, otherwise, 1);
        }
    }
}

/// A number that reads back as the same `f64`.
fn num(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-5..1e16).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A string literal with `"`, `\`, newline and tab escaped.
fn string(v: &str) -> String {
    let mut s = String::with_capacity(v.len() + 2);
    s.push('"');
    for c in v.chars() {
        match c {
            '"' => s.push_str("\\\""),
            '\\' => s.push_str("\\\\"),
            '\n' => s.push_str("\\n"),
            '\t' => s.push_str("\\t"),
            c => s.push(c),
        }
    }
    s.push('"');
    s
}
