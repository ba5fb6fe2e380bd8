//! Turns pest's first syntax error into a [`Diagnostic`] that reads well: the rules pest
//! expected are named in words (never `stmt` or `EOI`), the offending token is quoted, and a
//! help line is added where a likely cause can be seen (`->` for `-->`, `=` for `==`, a
//! missing `:` after a split size, a bracket left open, …).

use super::grammar::Rule;
use super::prescan::{Brackets, MAX_DEPTH};
use crate::diag::Diagnostic;
use crate::lang::codes::Code;
use crate::span::{SourceFile, Span};
use pest::error::{Error, ErrorVariant, InputLocation};

/// What the parser wanted, in words. A continuation (`(`, `{`, an operator) could extend
/// what was just read; it is left out when there are other, more telling expectations.
fn describe(rule: Rule) -> Option<(&'static str, bool)> {
    use Rule::*;
    let d = match rule {
        stmt => ("an operation or successor (such as `extrude(h)` or `Column`)", false),
        body => ("a rule body (such as `extrude(3) Mass`)", false),
        item => ("a new item (a rule, `attr`, `const`, …)", false),
        EOI => ("the end of the file", false),
        expr => ("an expression", false),
        ident => ("a name", false),
        number => ("a number", false),
        string => ("a string in double quotes", false),
        arrow => ("`-->`", false),
        assign_eq => ("`=`", false),
        colon | head_colon => ("`:`", false),
        close_paren => ("`)`", false),
        close_bracket => ("`]`", false),
        close_brace => ("`}`", false),
        bar => ("`|`", false),
        comma => ("`,`", false),
        percent => ("`%`", false),
        star => ("`*`", false),
        kw_as => ("`as`", false),
        kw_within => ("`within`", false),
        kw_error => ("`error`", false),
        kw_set | kw_seed | kw_start | kw_expect => ("a test statement (`set`, `seed`, `start` or `expect`)", false),
        kw_attr | kw_const => ("the `attr`, `const`, rule or function it annotates", false),
        open_brace => ("`{`", true),
        open_paren | call_args | params => ("`(`", true),
        kw_case => ("`case`", true),
        kw_else => ("`else`", true),
        kw_on => ("`on`", true),
        approx => ("`≈`", true),
        annotation | annotation_name => ("another annotation", true),
        or | and | eq | ne | le | ge | lt | gt | add | sub | mul | div | rem | pow => ("an operator", true),
        separator | dot | field => return None,
        _ => return None,
    };
    Some(d)
}

/// Rules that only start an expression: when one of them is expected, an expression is.
fn starts_expr(rule: Rule) -> bool {
    matches!(rule, Rule::neg | Rule::not | Rule::rel | Rule::boolean | Rule::paren | Rule::case_expr | Rule::call)
}

const KEYWORDS: &[&str] = &[
    "attr", "as", "const", "case", "else", "import", "preset", "test", "set", "seed", "start", "on", "within", "error",
    "expect", "NIL", "true", "false",
];

/// The token at `pos`: its description for the message and its span.
fn token_at(text: &str, clean: &str, pos: usize) -> (String, usize, usize, bool) {
    let rest = &text[pos..];
    let Some(c) = rest.chars().next() else {
        // Point just after the last text, not at trailing blank lines miette would not show.
        let end = clean.trim_end().len();
        return ("the end of the file".into(), end, end, false);
    };
    let word_len =
        |pred: &dyn Fn(char) -> bool| rest.char_indices().find(|&(_, c)| !pred(c)).map_or(rest.len(), |(i, _)| i);
    if c.is_ascii_alphabetic() || c == '_' {
        let n = word_len(&|c| c.is_ascii_alphanumeric() || c == '_');
        let w = &rest[..n];
        let is_kw = KEYWORDS.contains(&w);
        let desc = if is_kw { format!("the keyword `{w}`") } else { format!("`{w}`") };
        return (desc, pos, pos + n, is_kw);
    }
    if c.is_ascii_digit() || (c == '.' && rest[1..].starts_with(|d: char| d.is_ascii_digit())) {
        let n = word_len(&|c| c.is_ascii_alphanumeric() || c == '_' || c == '.');
        return (format!("`{}`", &rest[..n]), pos, pos + n, false);
    }
    if c == '"' {
        let n = rest[1..].find(['"', '\n']).map_or(rest.len(), |i| i + 2).min(rest.len());
        return ("a string".into(), pos, pos + n, false);
    }
    for p in ["-->", "->", "=>", "==", "!=", "<=", ">=", "&&", "||", "~=", "//", "/*"] {
        if rest.starts_with(p) {
            return (format!("`{p}`"), pos, pos + p.len(), false);
        }
    }
    let shown = match c {
        '`' => "a backtick".to_string(),
        c if c.is_control() => format!("the character U+{:04X}", c as u32),
        c => format!("`{c}`"),
    };
    (shown, pos, pos + c.len_utf8(), false)
}

fn join_or(words: &[&str]) -> String {
    match words {
        [] => "something else".into(),
        [a] => a.to_string(),
        [a, b] => format!("{a} or {b}"),
        _ => {
            let (last, init) = words.split_last().expect("non-empty");
            format!("{}, or {last}", init.join(", "))
        }
    }
}

fn bracket_name(b: u8) -> &'static str {
    match b {
        b'(' => "`(`",
        b'[' => "`[`",
        b'{' => "`{`",
        b')' => "`)`",
        b']' => "`]`",
        _ => "`}`",
    }
}

/// The diagnostic for pest's error `err` on `text`.
/// `text` is the source; `clean` the copy pest parsed (comments blanked, same offsets).
pub(crate) fn syntax_error(file: u32, text: &str, clean: &str, brackets: &Brackets, err: Error<Rule>) -> Diagnostic {
    let pos = match err.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    }
    .min(text.len());
    let (positives, negatives) = match err.variant {
        ErrorVariant::ParsingError { positives, negatives } => (positives, negatives),
        ErrorVariant::CustomError { .. } => {
            // pest's own stack or call budget ran out: only deep nesting does that.
            let end = (pos + 1).min(text.len()).max(pos);
            return Diagnostic::error(
                Code::TooDeep,
                Span::new(file, pos, floor(text, end)),
                format!("nesting deeper than {MAX_DEPTH} levels"),
            )
            .with_label("nested too deeply to parse")
            .with_help("give parts of it a name of their own: a `const`, a function or a rule");
        }
    };
    let (found, start, end, found_keyword) = token_at(text, clean, pos);
    let found_str = &text[start..end];

    let expr_expected = positives.iter().any(|&r| starts_expr(r));
    let mut words: Vec<(&'static str, bool)> = Vec::new();
    for &r in &positives {
        let d = if expr_expected
            && (starts_expr(r)
                || matches!(r, Rule::number | Rule::string | Rule::ident | Rule::open_paren | Rule::kw_case))
        {
            Some(("an expression", false))
        } else {
            describe(r)
        };
        if let Some(d) = d {
            if !words.contains(&d) {
                words.push(d);
            }
        }
    }
    // A new item already includes the end of the file.
    if words.iter().any(|w| w.0.starts_with("a new item")) {
        words.retain(|w| w.0 != "the end of the file");
    }
    // `Name =` is a function without parameters (the lowering says so); a rule is likelier.
    if words.contains(&("`-->`", false)) {
        words.retain(|w| w.0 != "`=`");
    }
    // After an annotation a name can only start the rule or function it annotates.
    let after_annotation = positives.contains(&Rule::kw_attr);
    if after_annotation {
        words.retain(|w| w.0 != "a name");
    }
    // Statements first, then punctuation, then what could start anew.
    let rank = |w: &str| {
        if w.starts_with("an operation") {
            0
        } else if w.starts_with("a new item") || w.starts_with("the end") {
            2
        } else {
            1
        }
    };
    words.sort_by_key(|w| rank(w.0));
    let main: Vec<&str> = words.iter().filter(|w| !w.1).map(|w| w.0).collect();
    let shown: Vec<&str> = if main.is_empty() { words.iter().map(|w| w.0).collect() } else { main };
    let expects = |r: Rule| positives.contains(&r);
    let expects_word = |w: &str| shown.contains(&w);

    let message = if found_keyword && expects(Rule::ident) && shown.len() <= 2 {
        format!("expected {}, found {found}", join_or(&shown))
    } else if shown.is_empty() && !negatives.is_empty() {
        format!("unexpected {found}")
    } else {
        format!("expected {}, found {found}", join_or(&shown))
    };

    let mut help: Option<String> = None;
    let mut secondary: Option<(Span, String)> = None;
    let line_before = text[..start].rsplit('\n').next().unwrap_or("");
    if found_str == "=" && line_before.trim_start().starts_with('@') && line_before.contains('(') {
        // CGA's `@Range(min=1, max=10)`.
        help = Some(
            "fnt's annotations take their values in order, without names: `@Range(1, 10)`, `@Enum(\"a\", \"b\")`"
                .into(),
        );
    } else if found_str == "=" && expects(Rule::head_colon) {
        // CGA's merge form `comp(f) { side = Wall }`.
        help = Some(
            "CGA's merge form `sel = Rule` is not in fnt: write `side: Wall`, which hands each selected \
             component to the rule as its own shape"
                .into(),
        );
    } else if found_str == "%" {
        help = Some("a weight that is a name or an expression goes in parentheses: `(p)%: A  else: B`".into());
    } else if found_str == "[" && (expr_expected || expects(Rule::expr)) {
        help = Some(
            "fnt has no arrays: an attr holds one number, string or boolean; for a choice between values write \
             `@Enum(1, 2, 3) attr a = 1`"
                .into(),
        );
    } else if found_str == "->" || found_str == "=>" {
        help = Some("a rule is written `Name --> body`, with two dashes before the `>`".into());
    } else if found_str == "=" && !expects(Rule::assign_eq) {
        help = Some(
            "to compare two values write `==`; a single `=` only gives a value (in `attr`, `const`, `set` and presets)"
                .into(),
        );
    } else if after_annotation {
        help =
            Some("an annotation such as `@Range(1, 5)` goes right before an `attr`, `const`, rule or function".into());
    } else if found_keyword && expects(Rule::ident) {
        help = Some(format!("`{found_str}` is a reserved word and cannot be used as a name"));
    } else if expects(Rule::head_colon) {
        help = Some("a block entry is written `size: body`, such as `2: Wall`, `~1: Gap` or `'0.5: Door`".into());
    } else if expects(Rule::kw_else) && expects(Rule::kw_case) && !expects(Rule::stmt) && !expects(Rule::item) {
        help = Some("a `case` expression needs a final `else: value`".into());
    } else if found_str == "|" {
        help = Some("`|` separates the entries of a block, as in `split(x) { 2: A | ~1: B }`".into());
    } else if found_str.starts_with(|c: char| c.is_ascii_digit() || c == '.')
        && found_str.len() > 1
        && found_str.parse::<f64>().is_err()
    {
        help = Some(format!("`{found_str}` is not a number; numbers are written like `3`, `0.25` or `1.5e3`"));
    } else if found_str == "{" && expects_word("an operation or successor (such as `extrude(h)` or `Column`)") {
        help = Some("a block follows an operation that takes one, as in `split(x) { … }` or `comp(f) { … }`".into());
    } else if found_str == "("
        && clean[..start].ends_with([' ', '\t'])
        && clean[..start].trim_end().ends_with(|c: char| c.is_ascii_alphanumeric() || c == '_')
    {
        let before = clean[..start].trim_end();
        let name_start = before.rfind(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).map_or(0, |i| i + 1);
        help = Some(format!(
            "write `{}(…)`: parameters and arguments follow the name without a space",
            &before[name_start..]
        ));
    } else if expects(Rule::arrow) {
        help = Some("a rule is written `Name --> body`, such as `Lot --> extrude(3) Mass`".into());
    } else if expects(Rule::percent) && found_str == ":" {
        help = Some("a weighted choice is written `30%: A  70%: B`".into());
    } else if expects(Rule::kw_error) {
        help = Some("write `expect condition`, `expect a ≈ b within tolerance` or `expect error \"text\"`".into());
    } else if expects(Rule::assign_eq) && !expects(Rule::arrow) {
        help = Some("an assignment is written `name = value`".into());
    } else if expects(Rule::kw_as) {
        help = Some("an import is written `import \"path.fnt\" as name`".into());
    } else if expects(Rule::body) || (expects(Rule::stmt) && clean[..start].trim_end().ends_with("-->")) {
        help = Some("a rule needs at least one operation or successor; `NIL` deletes the shape".into());
    } else if (expr_expected || expects(Rule::expr))
        && clean[..start].trim_end().ends_with('=')
        && !clean[..start].trim_end().ends_with("==")
    {
        help = Some("the value after `=` is missing".into());
    }
    // A bracket left open (or closed by the wrong bracket) is the likely cause of many errors.
    if help.is_none() {
        let src = SourceFile::new(String::new(), None, text);
        if let Some((at, close, open)) = brackets.mismatch {
            match open {
                Some((o, ob)) => {
                    let (line, _) = src.line_col(o as u32);
                    help = Some(format!(
                        "the {} on line {line} is closed by the {} here",
                        bracket_name(ob),
                        bracket_name(close)
                    ));
                    secondary = Some((Span::new(file, o, o + 1), "opened here".into()));
                    if at != pos {
                        secondary = Some((
                            Span::new(file, at, at + 1),
                            format!("this {} closes the {} on line {line}", bracket_name(close), bracket_name(ob)),
                        ));
                    }
                }
                None => {
                    let (line, _) = src.line_col(at as u32);
                    help = Some(format!("the {} on line {line} has no opening bracket", bracket_name(close)));
                    if at != pos {
                        secondary = Some((Span::new(file, at, at + 1), "closes nothing".into()));
                    }
                }
            }
        } else if let Some((o, ob)) = brackets.unclosed {
            let (line, _) = src.line_col(o as u32);
            help = Some(format!("the {} on line {line} is never closed", bracket_name(ob)));
            secondary = Some((Span::new(file, o, o + 1), "opened here".into()));
        }
    }

    let label = if start == end {
        "the file ends here".to_string()
    } else {
        format!("unexpected {}", found.trim_start_matches("the "))
    };
    let mut d =
        Diagnostic::error(Code::Parse, Span::new(file, start, end), message).with_label(label).with_help_opt(help);
    if let Some((s, l)) = secondary {
        d = d.with_secondary(s, l);
    }
    d
}

fn floor(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}
