//! Every diagnostic code, with what it means. A code is what a user (and `expect error
//! fnt::range` in a test) relies on, so the set is closed: a test scans the sources for
//! `"fnt::…"` and fails on a code that is not listed here. Diagnostics still carry the
//! code's text (`Diagnostic::code`); [`Code::from_name`] reads it back.

macro_rules! codes {
    ($($variant:ident = $name:literal : $meaning:literal,)*) => {
        /// A diagnostic code.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[allow(missing_docs)]
        pub enum Code {
            $($variant,)*
        }

        impl Code {
            /// Every code, in the order of the table.
            pub const ALL: &'static [Code] = &[$(Code::$variant,)*];

            /// The code as printed: `fnt::range`.
            pub fn name(self) -> &'static str {
                match self {
                    $(Code::$variant => $name,)*
                }
            }

            /// What the code means, in one line.
            pub fn meaning(self) -> &'static str {
                match self {
                    $(Code::$variant => $meaning,)*
                }
            }
        }
    };
}

/// Codes order by their text, as they did when they were strings (warnings are sorted by
/// place, then code).
impl Ord for Code {
    fn cmp(&self, other: &Code) -> std::cmp::Ordering {
        self.name().cmp(other.name())
    }
}

impl PartialOrd for Code {
    fn partial_cmp(&self, other: &Code) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

codes! {
    // Reading and parsing.
    Io = "fnt::io": "a file cannot be read or written",
    Parse = "fnt::parse": "the text is not well-formed",
    TooDeep = "fnt::too_deep": "expressions or blocks nested deeper than the parser allows",
    Import = "fnt::import": "an imported file cannot be found or read",
    ImportCycle = "fnt::import_cycle": "files that import each other",
    DuplicateAlias = "fnt::duplicate_alias": "two imports with the same alias",
    // Names.
    UnknownOperation = "fnt::unknown_operation": "a lowercase call in a rule body names no operation or rule",
    UnknownFunction = "fnt::unknown_function": "a call in an expression names no built-in or user function",
    UnknownName = "fnt::unknown_name": "a name that is no parameter, attr, const or bound name",
    UnknownField = "fnt::unknown_field": "a field `scope` does not have",
    UnknownRule = "fnt::unknown_rule": "a rule that does not exist",
    UnknownImport = "fnt::unknown_import": "`alias.…` where no import has that alias",
    UnknownAttr = "fnt::unknown_attr": "a preset, `--set` or test `set` of something that is not an attr",
    UnknownPreset = "fnt::unknown_preset": "a preset that does not exist",
    UnknownSelector = "fnt::unknown_selector": "a `comp` or `offset` entry names a part that does not exist",
    UnknownAnnotation = "fnt::unknown_annotation": "an annotation the language does not know",
    UnknownTarget = "fnt::unknown_target": "a test query names no rule, terminal or label",
    UnknownCode = "fnt::unknown_code": "`expect error fnt::…` with a code that no diagnostic has",
    Duplicate = "fnt::duplicate": "a name defined twice",
    NoIndex = "fnt::no_index": "`index`, `count` or `angle` outside a block entry",
    // The shape of calls.
    Arity = "fnt::arity": "a call with the wrong number of arguments",
    BadWord = "fnt::bad_word": "a first argument that is not one of the operation's bare words",
    BadValue = "fnt::bad_value": "a value the operation or the attr does not accept",
    BadSet = "fnt::bad_set": "a `--set` that is not of the form name=value",
    Block = "fnt::block": "an operation without the block it needs, or with one it takes none",
    MissingBlock = "fnt::missing_block": "split, repeat, radial or comp without its `{ … }`",
    UnexpectedBlock = "fnt::unexpected_block": "a `{ … }` after an operation that takes none",
    Entry = "fnt::entry": "a block entry with the wrong kind of head",
    Relative = "fnt::relative": "a relative value `'x` outside the arguments of `t` and `s`",
    Weight = "fnt::weight": "a negative stochastic weight, or weights over 100 %",
    // Values and types.
    Annotation = "fnt::annotation": "an annotation with wrong arguments or in the wrong place",
    Enum = "fnt::enum": "a value that is not among the `@Enum` values",
    Range = "fnt::range": "a value outside the `@Range`",
    Type = "fnt::type": "a value of the wrong type",
    Cycle = "fnt::cycle": "an attr or const whose value needs itself",
    NotGlobal = "fnt::not_global": "an attr, const or preset value that reads the shape",
    NotHere = "fnt::not_here": "a name without a value where a test reads it",
    DivZero = "fnt::div_zero": "division by zero",
    Domain = "fnt::domain": "a built-in function outside its domain (`sqrt(-1)`)",
    NonFinite = "fnt::non_finite": "a number beyond what a model can hold",
    NegativeSize = "fnt::negative_size": "a negative size",
    Color = "fnt::color": "a colour that is not `#rrggbb` or three numbers",
    Material = "fnt::material": "an unknown material",
    Selector = "fnt::selector": "a selector the shape cannot take apart into",
    // Rules and tests.
    NoStartRule = "fnt::no_start_rule": "the root file has rules but no `@StartRule`",
    NoStart = "fnt::no_start": "nothing to derive from",
    StartRule = "fnt::start_rule": "more than one `@StartRule`, or one with parameters",
    StartShape = "fnt::start_shape": "a test's start shape that cannot be made",
    TestOnly = "fnt::test_only": "a test query outside a `test` block",
    QueryOutsideTest = "fnt::query_outside_test": "a test query outside a `test` block",
    Query = "fnt::query": "a test query whose first argument is not a rule name",
    Bbox = "fnt::bbox": "a bounding box used as a number",
    EmptyQuery = "fnt::empty_query": "the bounding box of shapes that were not derived",
    TestFailed = "fnt::test_failed": "an expectation of a test that does not hold",
    // Deriving.
    Operation = "fnt::operation": "an operation that cannot apply to this shape",
    SplitOverflow = "fnt::split_overflow": "a split whose fixed sizes overflow the scope",
    Asset = "fnt::asset": "an asset that cannot be inserted",
    Texture = "fnt::texture": "an image texture that cannot be used",
    Recursion = "fnt::recursion": "user-function calls nested too deep",
    Cancelled = "fnt::cancelled": "a subtree stopped because another failed",
    BudgetDepth = "fnt::budget_depth": "the tree grew deeper than --max-depth",
    BudgetShapes = "fnt::budget_shapes": "more shapes than --max-shapes",
    BudgetVertices = "fnt::budget_vertices": "more vertices than --max-vertices",
    BudgetSteps = "fnt::budget_steps": "more user-function calls than --max-steps",
    BudgetMemory = "fnt::budget_memory": "more memory than --max-memory",
    BudgetWork = "fnt::budget_work": "more pieces made by splits, repeats, comps and copies than --max-shapes allows",
    BudgetTime = "fnt::budget_time": "a derivation that ran past its time limit",
    BudgetString = "fnt::budget_string": "a string longer than allowed",
    // Warnings.
    UnusedRule = "fnt::unused_rule": "a rule that the start rule and the tests never reach",
    UnusedAttr = "fnt::unused_attr": "an attr of the root file that nothing reads",
    UnusedConst = "fnt::unused_const": "a const of the root file that nothing reads",
    UnusedFunction = "fnt::unused_function": "a function of the root file that nothing calls",
    NearRule = "fnt::near_rule": "a terminal whose name is one or two edits from a rule's",
    Unreachable = "fnt::unreachable": "a case branch after a branch whose condition is `true`, or a comp/offset entry an earlier one takes",
    EmptyModel = "fnt::empty_model": "a build whose model has no triangles",
    NoEffect = "fnt::no_effect": "an operation that can change nothing where it stands",
    NothingSelected = "fnt::nothing_selected": "a comp whose entries select none of the shape's components",
    // Output and tools.
    Output = "fnt::output": "an output name or export option refused before any work",
    Export = "fnt::export": "the scene cannot be written as glTF",
    Render = "fnt::render": "the renderer cannot run",
    RenderInput = "fnt::render::input": "a model the renderer cannot read",
    Serve = "fnt::serve": "the preview server cannot start",
    Watch = "fnt::watch": "the file watcher cannot start",
    Fmt = "fnt::fmt": "the formatter cannot format the file",
    Lots = "fnt::lots": "a GIS lots file, or a lot of it, that cannot be built",
}

/// How every code begins.
pub const PREFIX: &str = "fnt::";

impl Code {
    /// The code printed as `name`.
    pub fn from_name(name: &str) -> Option<Code> {
        Code::ALL.iter().copied().find(|c| c.name() == name)
    }
}

impl std::fmt::Display for Code {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Diagnostics name their code as a [`Code`], never as text the table might not list;
    /// and the table has no code twice.
    #[test]
    fn no_code_is_written_as_text_and_none_twice() {
        let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        for p in crate::fmt::files_with_extension(&src, "rs") {
            if p.ends_with("lang/codes.rs") {
                continue;
            }
            let text = std::fs::read_to_string(&p).unwrap();
            for line in text.lines().filter(|l| !l.trim_start().starts_with("//")) {
                for (i, _) in line.match_indices("\"fnt::") {
                    let Some(end) = line[i + 1..].find('"') else { continue };
                    let code = &line[i + 1..][..end];
                    // Prose in help lines names codes too; only a whole code is a code.
                    let whole = code.len() > PREFIX.len()
                        && code.chars().all(|c| c.is_ascii_lowercase() || c == '_' || c == ':');
                    assert!(!whole || Code::from_name(code).is_none(), "{code} is written as text in {}", p.display());
                }
            }
        }
        for (i, c) in Code::ALL.iter().enumerate() {
            assert!(Code::ALL[i + 1..].iter().all(|d| d.name() != c.name()), "{c} twice");
        }
    }
}
