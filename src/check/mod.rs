//! The semantic checker: everything that can be known about a loaded program without
//! deriving it. Names (rules, attrs, consts, functions, parameters, imports, operations,
//! selectors, annotations), arity, the types of constant and literal values, `@Range` and
//! `@Enum` constraints, start rules, tests; and warnings for unused definitions, probable
//! typos in terminal names and unreachable case branches.
//!
//! It owns the table of built-in operations and functions ([`ops`]), shared with the
//! interpreter, and the resolved names of each module ([`symbols`]). Parse errors and
//! import problems (unresolved files, cycles) are reported by [`crate::syntax::load`];
//! the checker never repeats them. What only a derivation can tell (split sizes that
//! overflow a scope, recursion budgets) is left to the interpreter.
//!
//! Every problem is collected; the checker never stops at the first one.

/// The operation table, which lives in [`crate::lang`]; kept under this path for its readers.
use crate::lang::codes::Code;
pub use crate::lang::ops;
mod symbols;

mod bodies;
mod differential;
mod exprs;
mod items;
mod order;
mod purity;
mod suggest;
mod usage;

pub use symbols::{symbols, FastHash, FuncSym, FxHasher, ModuleSymbols, NameMap, RuleSym};

use crate::ast::{Ident, Item};
use crate::diag::{self, Diagnostic, Severity};
use crate::span::Span;
use crate::syntax::Program;
use std::borrow::Cow;
use std::collections::{HashMap as StdHashMap, HashSet as StdHashSet};

/// The checker's own tables hash with [`FastHash`].
type HashMap<K, V> = StdHashMap<K, V, FastHash>;
type HashSet<K> = StdHashSet<K, FastHash>;

/// Every diagnostic code the checker emits, whether it is an error or a warning, and
/// what it means (for the reference and for `--explain`-style help).
pub const CODES: &[(Code, Severity, &str)] = &[
    (Code::UnknownOperation, Severity::Error, "a lowercase call in a rule body names no operation or rule"),
    (Code::UnknownFunction, Severity::Error, "a call in an expression names no built-in or user function"),
    (
        Code::UnknownName,
        Severity::Error,
        "a name in an expression is no parameter, attr, const or bound name; or a field that does not exist",
    ),
    (
        Code::UnknownRule,
        Severity::Error,
        "`alias.Rule` where the module has no such rule, or a test starts from a missing rule",
    ),
    (Code::UnknownImport, Severity::Error, "`alias.…` where no import has that alias"),
    (Code::UnknownAttr, Severity::Error, "a preset or a test's `set` assigns something that is not an attr"),
    (Code::UnknownPreset, Severity::Error, "a test's `preset` names no preset of the file"),
    (Code::UnknownSelector, Severity::Error, "a `comp` or `offset` entry names a part that does not exist"),
    (Code::UnknownAnnotation, Severity::Error, "an annotation the language does not know"),
    (Code::UnknownCode, Severity::Error, "`expect error fnt::…` with a code that no diagnostic has"),
    (Code::UnknownTarget, Severity::Warning, "a test query names no rule, terminal or label, so it finds nothing"),
    (
        Code::Arity,
        Severity::Error,
        "an operation, function, rule or start shape called with the wrong number of arguments",
    ),
    (
        Code::BadWord,
        Severity::Error,
        "the first argument of split, repeat, center or comp is not one of its bare words",
    ),
    (Code::BadValue, Severity::Error, "a constant string argument that the operation does not accept"),
    (Code::MissingBlock, Severity::Error, "split, repeat, radial or comp without its `{ … }`"),
    (Code::UnexpectedBlock, Severity::Error, "a `{ … }` after an operation that takes none"),
    (
        Code::Entry,
        Severity::Error,
        "a block entry with the wrong kind of head (size, selector, none) or a misplaced repeat",
    ),
    (Code::Duplicate, Severity::Error, "a name defined twice"),
    (
        Code::NotGlobal,
        Severity::Error,
        "an attr, const or preset value draws `rand` or calls a function that reads the shape",
    ),
    (Code::Annotation, Severity::Error, "an annotation with wrong arguments, on the wrong item, or written twice"),
    (Code::Enum, Severity::Error, "`@Enum` values of mixed types, or a value that is not among them"),
    (Code::Range, Severity::Error, "`@Range` upside down, on a non-number, or a value outside it"),
    (Code::Type, Severity::Error, "a value of the wrong type where the checker can tell"),
    (Code::Relative, Severity::Error, "a relative value `'x` outside the arguments of `t` and `s`"),
    (Code::Weight, Severity::Error, "a negative stochastic weight, or constant weights over 100 %"),
    (Code::Cycle, Severity::Error, "an attr or const whose value needs itself"),
    (Code::NoStartRule, Severity::Error, "the root file has rules but none is marked `@StartRule`"),
    (Code::StartRule, Severity::Error, "more than one `@StartRule`, or a start rule with parameters"),
    (Code::TestOnly, Severity::Error, "a test query (`count`, `bbox`, …) outside a `test` block"),
    (Code::Query, Severity::Error, "a test query whose first argument is not a rule name"),
    (Code::UnusedRule, Severity::Warning, "a rule that the start rule and the tests never reach"),
    (Code::UnusedAttr, Severity::Warning, "an attr of the root file that nothing reads"),
    (Code::UnusedConst, Severity::Warning, "a const of the root file that nothing reads"),
    (Code::UnusedFunction, Severity::Warning, "a function of the root file that nothing calls"),
    (Code::NearRule, Severity::Warning, "a terminal whose name is one or two edits from a rule's"),
    (
        Code::Unreachable,
        Severity::Warning,
        "a case branch after a branch whose condition is `true`, or a comp/offset entry an earlier one takes",
    ),
    (Code::NoEffect, Severity::Warning, "a `[ … ]` branch that makes nothing"),
];

/// Checks a loaded program; returns every problem found (errors and warnings), sorted by
/// file and position. `program.modules[0]` is the root: only it needs a `@StartRule`, and
/// only its definitions get "unused" warnings (an imported module is a library).
pub fn check(program: &Program) -> Vec<Diagnostic> {
    SUGGESTIONS_LEFT.with(|left| left.set(SUGGESTION_BUDGET));
    let syms = symbols(program);
    let mut c = Checker::new(program, &syms);
    c.run();
    let mut diags = c.diags;
    diags.sort_by_key(|d| d.span.map(|s| (1, s.file, s.start, s.end)).unwrap_or((0, 0, 0, 0)));
    diags
}

/// A value's type, as far as the checker can tell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Ty {
    Num,
    Str,
    Bool,
    /// `bbox(Rule)`: fields `min`, `max`, `size`, `center`.
    Bbox,
    /// `bbox(Rule).min`: fields `x`, `y`, `z`.
    Vec3,
    /// `report("name")` in a test: fields `count`, `sum`, `mean`, `min`, `max`.
    Report,
}

impl Ty {
    fn noun(self) -> &'static str {
        match self {
            Ty::Num => "a number",
            Ty::Str => "a string",
            Ty::Bool => "a boolean",
            Ty::Bbox => "a bounding box",
            Ty::Vec3 => "a vector",
            Ty::Report => "a report",
        }
    }
}

/// A constant value.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Value {
    Num(f64),
    Str(String),
    Bool(bool),
}

impl Value {
    fn ty(&self) -> Ty {
        match self {
            Value::Num(_) => Ty::Num,
            Value::Str(_) => Ty::Str,
            Value::Bool(_) => Ty::Bool,
        }
    }
    fn show(&self) -> String {
        match self {
            Value::Num(n) => fmt_num(*n),
            Value::Str(s) => format!("{s:?}"),
            Value::Bool(b) => b.to_string(),
        }
    }
    /// Equality as `==` and `@Enum` have it at run time: exact.
    fn same(&self, other: &Value) -> bool {
        match (self, other) {
            (Value::Num(a), Value::Num(b)) => crate::lang::builtins::num_eq(*a, *b),
            _ => self == other,
        }
    }
}

fn fmt_num(n: f64) -> String {
    if n.fract() == 0.0 && n.abs() < 1e15 {
        format!("{}", n as i64)
    } else {
        let s = format!("{n:.6}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// Where an expression is written, which decides the names it may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Place {
    /// A rule body: `scope`, parameters, block names.
    Rule,
    /// A function body: `scope`, parameters.
    Function,
    /// An attr or const value, an annotation, a preset: only attrs, consts and functions.
    Global,
    /// A test: queries allowed; `scope` only inside predicates.
    Test,
}

/// The context of one expression.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cx<'a> {
    module: usize,
    params: &'a [Ident],
    place: Place,
    /// Inside the entries of split/repeat/radial/comp: `index`, `count`, `angle` bound.
    in_block: bool,
    /// Inside the predicate of `all`/`any`.
    in_pred: bool,
    /// In an argument of `t`/`s`, where `'x` is allowed.
    relative_ok: bool,
    /// The item being checked, so that a definition using itself does not count as a use.
    item: usize,
}

impl<'a> Cx<'a> {
    fn new(module: usize, item: usize, place: Place, params: &'a [Ident]) -> Cx<'a> {
        Cx { module, params, place, in_block: false, in_pred: false, relative_ok: false, item }
    }
    fn has_param(&self, name: &str) -> bool {
        self.params.iter().any(|p| p.name == name)
    }
    fn scope_ok(&self) -> bool {
        matches!(self.place, Place::Rule | Place::Function) || self.in_pred
    }
}

/// A memo slot for values computed on demand (types of declarations, constant values).
#[derive(Debug, Clone)]
enum Memo<T> {
    InProgress,
    Done(T),
}

/// What an attr's annotations allow.
#[derive(Debug, Clone, Default)]
struct AttrRules {
    range: Option<(f64, f64)>,
    enumeration: Option<Vec<Value>>,
}

struct Checker<'p> {
    program: &'p Program,
    syms: &'p [ModuleSymbols],
    diags: Vec<Diagnostic>,
    /// While > 0, diagnostics are dropped (computing a declaration's type on demand).
    silent: u32,
    /// Aliases written in `import` items per module, loaded or not: references through an
    /// alias whose file failed to load are not reported again.
    declared_aliases: Vec<HashSet<&'p str>>,
    /// Per module, per item: read by some other item.
    used: Vec<Vec<bool>>,
    decl_ty: Vec<HashMap<usize, Memo<Option<Ty>>>>,
    const_val: Vec<HashMap<usize, Memo<Option<Value>>>>,
    attr_rules: Vec<HashMap<usize, AttrRules>>,
    cycles_reported: HashSet<(usize, usize)>,
    /// Per module, per rule item: the rules its successors name (module, item).
    edges: Vec<Vec<Vec<(usize, usize)>>>,
    /// Rules a derivation or a test starts from.
    roots: Vec<(usize, usize)>,
    /// Successor names that match no rule: (module, name, span).
    terminals: Vec<(usize, &'p str, Span)>,
    /// Every shape name a query may find: rule names, terminals, labels.
    shape_names: HashSet<Cow<'p, str>>,
    /// The user functions that read the shape, and where (found on first need).
    shape_readers: Option<HashMap<(usize, usize), Span>>,
}

impl<'p> Checker<'p> {
    fn new(program: &'p Program, syms: &'p [ModuleSymbols]) -> Checker<'p> {
        let n = program.modules.len();
        let declared_aliases = program
            .modules
            .iter()
            .map(|m| {
                m.ast
                    .items
                    .iter()
                    .filter_map(|i| match i {
                        Item::Import(imp) => Some(imp.alias.name.as_str()),
                        _ => None,
                    })
                    .collect()
            })
            .collect();
        let per_item = |v: bool| program.modules.iter().map(|m| vec![v; m.ast.items.len()]).collect::<Vec<_>>();
        Checker {
            program,
            syms,
            diags: Vec::new(),
            silent: 0,
            declared_aliases,
            used: per_item(false),
            decl_ty: vec![HashMap::default(); n],
            const_val: vec![HashMap::default(); n],
            attr_rules: vec![HashMap::default(); n],
            cycles_reported: HashSet::default(),
            edges: program.modules.iter().map(|m| vec![Vec::new(); m.ast.items.len()]).collect(),
            roots: Vec::new(),
            terminals: Vec::new(),
            shape_names: HashSet::default(),
            shape_readers: None,
        }
    }

    fn run(&mut self) {
        self.definitions_in_order();
        for m in 0..self.program.modules.len() {
            self.duplicates(m);
            self.all_annotations(m);
        }
        for m in 0..self.program.modules.len() {
            self.items(m);
        }
        // Tests last: their queries may name any terminal found in the rules.
        for m in 0..self.program.modules.len() {
            self.tests(m);
        }
        self.start_rules();
        // A terminal one edit from a rule probably meant that rule: count the rule as
        // reached, or every rule below it would be reported unused as well.
        let meant = self.near_rules();
        self.unused(&meant);
    }

    fn report(&mut self, d: Diagnostic) {
        if self.silent == 0 {
            self.diags.push(d);
        }
    }

    fn items_of(&self, m: usize) -> &'p [Item] {
        &self.program.modules[m].ast.items
    }
}

/// How many candidate names the "did you mean" suggestions of one [`check`] may compare.
/// One suggestion scans its candidates, which is fine for a few errors; a huge file full
/// of errors stops getting suggestions rather than taking quadratic time.
const SUGGESTION_BUDGET: usize = 2_000_000;

thread_local! {
    static SUGGESTIONS_LEFT: std::cell::Cell<usize> = const { std::cell::Cell::new(SUGGESTION_BUDGET) };
}

/// "did you mean `x`?" for the candidate nearest to `name`, if there is a plausible one.
fn did_you_mean<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<String> {
    // One letter is one edit from every other letter: no suggestion means anything there.
    if name.chars().count() < 2 {
        return None;
    }
    SUGGESTIONS_LEFT.with(|left| {
        let budget = left.get();
        let mut used = 0;
        let found = diag::nearest(name, candidates.into_iter().take(budget).inspect(|_| used += 1), 3);
        left.set(budget - used);
        found.map(|n| format!("did you mean `{n}`?"))
    })
}

/// "1 argument", "2 arguments".
fn plural(n: usize, what: &str) -> String {
    if n == 1 {
        format!("1 {what}")
    } else {
        format!("{n} {what}s")
    }
}

/// "x, y, z or angle".
fn or_list(words: &[&str], quote: bool) -> String {
    let w: Vec<String> = words.iter().map(|w| if quote { format!("{w:?}") } else { (*w).to_string() }).collect();
    match w.len() {
        0 => String::new(),
        1 => w[0].clone(),
        n => format!("{} or {}", w[..n - 1].join(", "), w[n - 1]),
    }
}

/// "1 was given", "2 were given", "none were given".
fn given(n: usize) -> String {
    match n {
        0 => "none were given".into(),
        1 => "1 was given".into(),
        n => format!("{n} were given"),
    }
}

/// How many arguments a call takes, for messages: "1 argument", "1 to 2 arguments",
/// "at least 2 arguments".
fn takes(min: usize, max: Option<usize>) -> String {
    match max {
        Some(max) if max == min => {
            if min == 0 {
                "no arguments".into()
            } else {
                plural(min, "argument")
            }
        }
        Some(max) => format!("{min} to {max} arguments"),
        None => format!("at least {}", plural(min, "argument")),
    }
}

fn is_lower_initial(name: &str) -> bool {
    name.chars().next().is_some_and(|c| c.is_lowercase())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_emitted_is_listed() {
        let sources = [
            include_str!("bodies.rs"),
            include_str!("exprs.rs"),
            include_str!("items.rs"),
            include_str!("usage.rs"),
            include_str!("purity.rs"),
        ];
        let mut seen = 0;
        for src in sources {
            for (i, _) in src.match_indices("Code::") {
                let name: String =
                    src[i + "Code::".len()..].chars().take_while(|c| c.is_ascii_alphanumeric()).collect();
                // `Code::from_name`, `Code::ALL`: not a variant (variants are CamelCase).
                if !name.starts_with(|c: char| c.is_ascii_uppercase()) || name == "ALL" {
                    continue;
                }
                let code = Code::ALL.iter().find(|c| format!("{c:?}") == name);
                let code = code.unwrap_or_else(|| panic!("Code::{name} is not a code"));
                assert!(CODES.iter().any(|c| c.0 == *code), "{code} is not in CODES");
                seen += 1;
            }
        }
        assert!(seen > 30, "found only {seen} codes in the checker");
        for (i, c) in CODES.iter().enumerate() {
            assert!(CODES[i + 1..].iter().all(|d| d.0 != c.0), "{} twice", c.0);
        }
    }

    #[test]
    fn message_helpers() {
        assert_eq!(or_list(&["x", "y", "z", "angle"], false), "x, y, z or angle");
        assert_eq!(or_list(&["a"], true), "\"a\"");
        assert_eq!(takes(1, Some(1)), "1 argument");
        assert_eq!(takes(0, Some(2)), "0 to 2 arguments");
        assert_eq!(takes(2, None), "at least 2 arguments");
        assert_eq!(fmt_num(3.0), "3");
        assert_eq!(fmt_num(0.25), "0.25");
    }
}
