//! The abstract syntax tree of a `.fnt` file. It knows nothing of pest: the
//! parser in [`crate::syntax`] lowers pest pairs into these types, the checker and the
//! interpreter read them. Every node carries a [`Span`].

use crate::span::Span;

/// A name as written, with its place.
#[derive(Debug, Clone, PartialEq)]
pub struct Ident {
    /// The name.
    pub name: String,
    /// Where it is written.
    pub span: Span,
}

/// A whole `.fnt` file.
#[derive(Debug, Clone, PartialEq)]
pub struct Module {
    /// Top-level items in source order.
    pub items: Vec<Item>,
    /// The whole file.
    pub span: Span,
}

/// A top-level item.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// `import "path.fnt" as name`
    Import(Import),
    /// `attr name = expr`
    Attr(AttrDecl),
    /// `const name = expr`
    Const(ConstDecl),
    /// `name(a, b) = expr`
    Func(FuncDecl),
    /// `preset name { k = v … }`
    Preset(Preset),
    /// `Name(params) --> body`
    Rule(RuleDecl),
    /// `test "name" { … }`
    Test(TestDecl),
}

impl Item {
    /// The whole item, annotations included.
    pub fn span(&self) -> Span {
        match self {
            Item::Import(i) => i.span,
            Item::Attr(a) => a.span,
            Item::Const(c) => c.span,
            Item::Func(f) => f.span,
            Item::Preset(p) => p.span,
            Item::Rule(r) => r.span,
            Item::Test(t) => t.span,
        }
    }
}

/// `import "lib/arches.fnt" as arches`
#[derive(Debug, Clone, PartialEq)]
pub struct Import {
    /// The path as written, relative to the importing file.
    pub path: String,
    /// Span of the path string literal.
    pub path_span: Span,
    /// The name the imported module is referred to by.
    pub alias: Ident,
    /// The whole item.
    pub span: Span,
}

/// `@Range(3, 20)`, `@StartRule`, …
#[derive(Debug, Clone, PartialEq)]
pub struct Annotation {
    /// Without the `@`.
    pub name: Ident,
    /// Arguments, empty when written without parentheses.
    pub args: Vec<Expr>,
    /// The whole annotation.
    pub span: Span,
}

/// `attr name = default`
#[derive(Debug, Clone, PartialEq)]
pub struct AttrDecl {
    /// Annotations written before it.
    pub annotations: Vec<Annotation>,
    /// The attribute's name.
    pub name: Ident,
    /// Its default value.
    pub value: Expr,
    /// The whole item.
    pub span: Span,
}

/// `const name = expr`
#[derive(Debug, Clone, PartialEq)]
pub struct ConstDecl {
    /// Annotations written before it.
    pub annotations: Vec<Annotation>,
    /// The constant's name.
    pub name: Ident,
    /// Its value.
    pub value: Expr,
    /// The whole item.
    pub span: Span,
}

/// `half(x) = x / 2`
#[derive(Debug, Clone, PartialEq)]
pub struct FuncDecl {
    /// Annotations written before it.
    pub annotations: Vec<Annotation>,
    /// The function's name.
    pub name: Ident,
    /// Parameter names.
    pub params: Vec<Ident>,
    /// The body expression.
    pub body: Expr,
    /// The whole item.
    pub span: Span,
}

/// `preset fatih { column_count = 8 … }`
#[derive(Debug, Clone, PartialEq)]
pub struct Preset {
    /// The preset's name (`--preset NAME`).
    pub name: Ident,
    /// Attribute assignments.
    pub assigns: Vec<Assign>,
    /// The whole item.
    pub span: Span,
}

/// `name = expr` inside a preset, or after `set` in a test.
#[derive(Debug, Clone, PartialEq)]
pub struct Assign {
    /// The attribute assigned.
    pub name: Ident,
    /// The value.
    pub value: Expr,
    /// The whole assignment.
    pub span: Span,
}

/// `Name(a, b) --> body`
#[derive(Debug, Clone, PartialEq)]
pub struct RuleDecl {
    /// Annotations written before it (`@StartRule`).
    pub annotations: Vec<Annotation>,
    /// The rule's name.
    pub name: Ident,
    /// Parameter names; empty for a rule written without parentheses.
    pub params: Vec<Ident>,
    /// What the rule does.
    pub body: Body,
    /// The whole rule.
    pub span: Span,
}

impl RuleDecl {
    /// True if the rule carries `@StartRule`.
    pub fn is_start(&self) -> bool {
        self.annotations.iter().any(|a| a.name.name == "StartRule")
    }
}

/// The right-hand side of a rule, or the body of a block entry.
#[derive(Debug, Clone, PartialEq)]
pub enum Body {
    /// Operations and successors, left to right.
    Seq(Seq),
    /// `case c: … case c: … else: …`
    Case(CaseBody),
    /// `30%: … 50%: … else: …`
    Stochastic(StochBody),
}

impl Body {
    /// The span of the whole body.
    pub fn span(&self) -> Span {
        match self {
            Body::Seq(s) => s.span,
            Body::Case(c) => c.span,
            Body::Stochastic(s) => s.span,
        }
    }
}

/// A sequence of statements.
#[derive(Debug, Clone, PartialEq)]
pub struct Seq {
    /// The statements, left to right.
    pub stmts: Vec<Stmt>,
    /// The whole sequence (empty span at the position for an empty one).
    pub span: Span,
}

/// `case cond: body … else: body`
#[derive(Debug, Clone, PartialEq)]
pub struct CaseBody {
    /// Conditions and their bodies, tried in order.
    pub branches: Vec<CaseBranch>,
    /// The `else:` body, if written.
    pub otherwise: Option<Box<Body>>,
    /// The whole case.
    pub span: Span,
}

/// One `case cond: body`.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseBranch {
    /// The condition.
    pub cond: Expr,
    /// Taken when the condition holds.
    pub body: Body,
    /// The whole branch.
    pub span: Span,
}

/// `30%: A 50%: B else: C`
#[derive(Debug, Clone, PartialEq)]
pub struct StochBody {
    /// Weighted branches (weights in percent).
    pub branches: Vec<StochBranch>,
    /// The `else:` body, taking the rest up to 100 %.
    pub otherwise: Option<Box<Body>>,
    /// The whole choice.
    pub span: Span,
}

/// One `30%: body`.
#[derive(Debug, Clone, PartialEq)]
pub struct StochBranch {
    /// Percentage (a number literal or a parenthesised expression).
    pub weight: Expr,
    /// The body taken with that probability.
    pub body: Body,
    /// The whole branch.
    pub span: Span,
}

/// One statement of a sequence.
#[derive(Debug, Clone, PartialEq)]
pub enum Stmt {
    /// `extrude(3)`, `split(x) { … }`
    Op(OpCall),
    /// `Column`, `Column(1, 2)`, `arches.Pointed`
    Successor(Successor),
    /// `[ … ]`: run the inner statements on a copy of the scope.
    Push(Seq),
    /// `NIL`: delete the current shape.
    Nil(Span),
}

impl Stmt {
    /// The statement's span.
    pub fn span(&self) -> Span {
        match self {
            Stmt::Op(o) => o.span,
            Stmt::Successor(s) => s.span,
            Stmt::Push(s) => s.span,
            Stmt::Nil(s) => *s,
        }
    }
}

/// An operation call, possibly with a block.
#[derive(Debug, Clone, PartialEq)]
pub struct OpCall {
    /// The operation's name (a built-in operation).
    pub name: Ident,
    /// Its arguments.
    pub args: Vec<Expr>,
    /// `{ … }` after the call (split, comp, offset, radial, repeat).
    pub block: Option<Block>,
    /// The whole call, block included.
    pub span: Span,
}

/// A reference to a rule, possibly through an import alias.
#[derive(Debug, Clone, PartialEq)]
pub struct RuleRef {
    /// The import alias (`arches` in `arches.Pointed`).
    pub module: Option<Ident>,
    /// The rule's name.
    pub name: Ident,
    /// The whole reference.
    pub span: Span,
}

impl RuleRef {
    /// The name as written, `alias.Name` or `Name`.
    pub fn display(&self) -> String {
        match &self.module {
            Some(m) => format!("{}.{}", m.name, self.name.name),
            None => self.name.name.clone(),
        }
    }
}

/// A successor: the current shape goes on as this rule (or as a terminal of this name).
#[derive(Debug, Clone, PartialEq)]
pub struct Successor {
    /// The rule named.
    pub rule: RuleRef,
    /// Arguments; `None` when written without parentheses.
    pub args: Option<Vec<Expr>>,
    /// The whole successor.
    pub span: Span,
}

/// `{ entry | entry | { … }* }`
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// The entries, left to right.
    pub entries: Vec<Entry>,
    /// From `{` to `}`.
    pub span: Span,
}

/// One entry of a block.
#[derive(Debug, Clone, PartialEq)]
pub enum Entry {
    /// `head: body`, or a body alone.
    Item(EntryItem),
    /// `{ … }*`: the inner entries repeat to fill the space.
    Repeat(RepeatGroup),
}

impl Entry {
    /// The entry's span.
    pub fn span(&self) -> Span {
        match self {
            Entry::Item(i) => i.span,
            Entry::Repeat(r) => r.span,
        }
    }
}

/// `2: A`, `~1: B`, `'0.25: C`, `top: D`, or just `A` (in `radial(n) { A }`).
#[derive(Debug, Clone, PartialEq)]
pub struct EntryItem {
    /// The size or selector before the colon, if any.
    pub head: Option<Head>,
    /// What the piece becomes.
    pub body: Body,
    /// The whole entry.
    pub span: Span,
}

/// `{ 0.4: Col | ~2: Gap }*`
#[derive(Debug, Clone, PartialEq)]
pub struct RepeatGroup {
    /// The repeated entries.
    pub entries: Vec<Entry>,
    /// From `{` to `*`.
    pub span: Span,
}

/// What stands before the colon of a block entry.
#[derive(Debug, Clone, PartialEq)]
pub enum Head {
    /// A split size: `2`, `'0.25`, `~1`. For `comp`, an absolute size is a component index.
    Size(SizeKind, Expr),
    /// A component or offset selector: `top`, `side`, `inside`, `border`, …
    Selector(Ident),
}

/// How a split size is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SizeKind {
    /// Metres (or degrees for `split(angle)`).
    Absolute,
    /// `'x`: a fraction of the whole.
    Relative,
    /// `~x`: stretched to fill what the fixed sizes leave.
    Floating,
}

/// An expression with its span.
#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    /// What kind of expression.
    pub kind: ExprKind,
    /// Where it is written.
    pub span: Span,
}

/// Expression forms.
#[derive(Debug, Clone, PartialEq)]
pub enum ExprKind {
    /// `3`, `0.25`, `1e3`
    Num(f64),
    /// `"marble"`
    Str(String),
    /// `true`, `false`
    Bool(bool),
    /// A name: attr, const, parameter, `index`, `count`, `angle`, or an axis word.
    Name(Ident),
    /// `expr.field`: `scope.sx`, `bbox(Dome).min.y`, `alias.attr`
    Field(Box<Expr>, Ident),
    /// `f(a, b)` or `alias.f(a, b)`: built-in or user function.
    Call {
        /// The import alias, if any.
        module: Option<Ident>,
        /// The function's name.
        name: Ident,
        /// Arguments.
        args: Vec<Expr>,
    },
    /// `-x`, `!x`
    Unary(UnOp, Box<Expr>),
    /// `a + b`, …
    Binary(BinOp, Box<Expr>, Box<Expr>),
    /// `'x`: relative to the current scope (in `s`, `t` arguments).
    Relative(Box<Expr>),
    /// `case c: e … else: e`
    Case(Vec<(Expr, Expr)>, Box<Expr>),
}

/// Prefix operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnOp {
    /// `-`
    Neg,
    /// `!`
    Not,
}

/// Infix operators, loosest first: `||`, `&&`, comparisons, `+ -`, `* / %`, `^`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    /// `||`
    Or,
    /// `&&`
    And,
    /// `==`
    Eq,
    /// `!=`
    Ne,
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
    /// `%`
    Rem,
    /// `^` (power, right-associative)
    Pow,
}

impl BinOp {
    /// The operator as written.
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Or => "||",
            BinOp::And => "&&",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Rem => "%",
            BinOp::Pow => "^",
        }
    }
    /// Binding power: higher binds tighter.
    pub fn precedence(self) -> u8 {
        match self {
            BinOp::Or => 1,
            BinOp::And => 2,
            BinOp::Eq | BinOp::Ne | BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => 3,
            BinOp::Add | BinOp::Sub => 4,
            BinOp::Mul | BinOp::Div | BinOp::Rem => 5,
            BinOp::Pow => 7,
        }
    }
}

/// `test "name" { … }`
#[derive(Debug, Clone, PartialEq)]
pub struct TestDecl {
    /// The test's name as written in the string.
    pub name: String,
    /// Span of the name string.
    pub name_span: Span,
    /// Statements in order.
    pub stmts: Vec<TestStmt>,
    /// The whole test.
    pub span: Span,
}

/// A statement inside a `test` block.
#[derive(Debug, Clone, PartialEq)]
pub enum TestStmt {
    /// `set attr = value`
    Set(Assign),
    /// `seed 7`
    Seed(Expr, Span),
    /// `preset fatih`: start from a preset's values (before any `set`).
    Preset(Ident, Span),
    /// `start Rule(args) on box(w, h, d)`
    Start(StartStmt),
    /// `expect …`
    Expect(Expect),
}

/// `start Column on box(0.4, 3, 0.4)`
#[derive(Debug, Clone, PartialEq)]
pub struct StartStmt {
    /// The rule to start from.
    pub rule: RuleRef,
    /// Arguments for a parameterised rule.
    pub args: Option<Vec<Expr>>,
    /// The initial shape (`box(w, h, d)`, `rect(w, d)`, `ngon(n, r)`, `circle(r)`); empty scope if absent.
    pub on: Option<Expr>,
    /// The whole statement.
    pub span: Span,
}

/// One `expect`.
#[derive(Debug, Clone, PartialEq)]
pub struct Expect {
    /// What is expected.
    pub kind: ExpectKind,
    /// The whole statement.
    pub span: Span,
}

/// The forms of `expect`.
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)] // built once per test statement; boxing buys nothing
pub enum ExpectKind {
    /// `expect cond`
    Cond(Expr),
    /// `expect a ≈ b within tol`
    Approx {
        /// Left side.
        left: Expr,
        /// Right side.
        right: Expr,
        /// Largest allowed difference.
        tol: Expr,
    },
    /// `expect error "text"`
    Error(String, Span),
}

/// Comparing trees by their structure alone: [`EraseSpans::erase_spans`] sets every span of
/// a tree to [`Span::default`], so two trees that differ only in where they were written
/// become equal. [`Span`]'s own equality is real (same file, same bytes); this is what the
/// parse → print → parse round trip and the formatter's meaning check compare with.
///
/// Every node destructures all its fields (no `..`), so a field added to the AST without
/// being erased here is a compile error rather than a comparison that silently looks at it.
pub trait EraseSpans {
    /// Sets every span in `self` and below to [`Span::default`].
    fn erase_spans(&mut self);
    /// `self` with every span erased: `a.without_spans() == b.without_spans()` is
    /// "equal modulo spans".
    fn without_spans(mut self) -> Self
    where
        Self: Sized,
    {
        self.erase_spans();
        self
    }
}

impl EraseSpans for Span {
    fn erase_spans(&mut self) {
        *self = Span::default();
    }
}

impl<T: EraseSpans> EraseSpans for Vec<T> {
    fn erase_spans(&mut self) {
        self.iter_mut().for_each(T::erase_spans);
    }
}

impl<T: EraseSpans> EraseSpans for Option<T> {
    fn erase_spans(&mut self) {
        if let Some(t) = self {
            t.erase_spans();
        }
    }
}

impl<T: EraseSpans> EraseSpans for Box<T> {
    fn erase_spans(&mut self) {
        (**self).erase_spans();
    }
}

impl<A: EraseSpans, B: EraseSpans> EraseSpans for (A, B) {
    fn erase_spans(&mut self) {
        self.0.erase_spans();
        self.1.erase_spans();
    }
}

/// A name or a path: no span in it.
impl EraseSpans for String {
    fn erase_spans(&mut self) {}
}

/// A struct: every field erased, named exhaustively.
macro_rules! erase_fields {
    ($($t:ident { $($f:ident),* })*) => {$(
        impl EraseSpans for $t {
            fn erase_spans(&mut self) {
                let $t { $($f),* } = self;
                $($f.erase_spans();)*
            }
        }
    )*};
}
erase_fields! {
    Ident { name, span }
    Module { items, span }
    Import { path, path_span, alias, span }
    Annotation { name, args, span }
    AttrDecl { annotations, name, value, span }
    ConstDecl { annotations, name, value, span }
    FuncDecl { annotations, name, params, body, span }
    Preset { name, assigns, span }
    Assign { name, value, span }
    RuleDecl { annotations, name, params, body, span }
    Seq { stmts, span }
    CaseBody { branches, otherwise, span }
    CaseBranch { cond, body, span }
    StochBody { branches, otherwise, span }
    StochBranch { weight, body, span }
    OpCall { name, args, block, span }
    RuleRef { module, name, span }
    Successor { rule, args, span }
    Block { entries, span }
    EntryItem { head, body, span }
    RepeatGroup { entries, span }
    Expr { kind, span }
    TestDecl { name, name_span, stmts, span }
    StartStmt { rule, args, on, span }
    Expect { kind, span }
}

impl EraseSpans for Item {
    fn erase_spans(&mut self) {
        match self {
            Item::Import(i) => i.erase_spans(),
            Item::Attr(a) => a.erase_spans(),
            Item::Const(c) => c.erase_spans(),
            Item::Func(f) => f.erase_spans(),
            Item::Preset(p) => p.erase_spans(),
            Item::Rule(r) => r.erase_spans(),
            Item::Test(t) => t.erase_spans(),
        }
    }
}

impl EraseSpans for Body {
    fn erase_spans(&mut self) {
        match self {
            Body::Seq(s) => s.erase_spans(),
            Body::Case(c) => c.erase_spans(),
            Body::Stochastic(s) => s.erase_spans(),
        }
    }
}

impl EraseSpans for Stmt {
    fn erase_spans(&mut self) {
        match self {
            Stmt::Op(o) => o.erase_spans(),
            Stmt::Successor(s) => s.erase_spans(),
            Stmt::Push(s) => s.erase_spans(),
            Stmt::Nil(s) => s.erase_spans(),
        }
    }
}

impl EraseSpans for Entry {
    fn erase_spans(&mut self) {
        match self {
            Entry::Item(i) => i.erase_spans(),
            Entry::Repeat(r) => r.erase_spans(),
        }
    }
}

impl EraseSpans for Head {
    fn erase_spans(&mut self) {
        match self {
            Head::Size(_, e) => e.erase_spans(),
            Head::Selector(s) => s.erase_spans(),
        }
    }
}

impl EraseSpans for ExprKind {
    fn erase_spans(&mut self) {
        match self {
            ExprKind::Num(_) | ExprKind::Str(_) | ExprKind::Bool(_) => {}
            ExprKind::Name(i) => i.erase_spans(),
            ExprKind::Field(e, i) => {
                e.erase_spans();
                i.erase_spans();
            }
            ExprKind::Call { module, name, args } => {
                module.erase_spans();
                name.erase_spans();
                args.erase_spans();
            }
            ExprKind::Unary(_, e) | ExprKind::Relative(e) => e.erase_spans(),
            ExprKind::Binary(_, a, b) => {
                a.erase_spans();
                b.erase_spans();
            }
            ExprKind::Case(arms, otherwise) => {
                arms.erase_spans();
                otherwise.erase_spans();
            }
        }
    }
}

impl EraseSpans for TestStmt {
    fn erase_spans(&mut self) {
        match self {
            TestStmt::Set(a) => a.erase_spans(),
            TestStmt::Seed(e, s) => {
                e.erase_spans();
                s.erase_spans();
            }
            TestStmt::Preset(i, s) => {
                i.erase_spans();
                s.erase_spans();
            }
            TestStmt::Start(s) => s.erase_spans(),
            TestStmt::Expect(e) => e.erase_spans(),
        }
    }
}

impl EraseSpans for ExpectKind {
    fn erase_spans(&mut self) {
        match self {
            ExpectKind::Cond(e) => e.erase_spans(),
            ExpectKind::Approx { left, right, tol } => {
                left.erase_spans();
                right.erase_spans();
                tol.erase_spans();
            }
            ExpectKind::Error(_, s) => s.erase_spans(),
        }
    }
}
