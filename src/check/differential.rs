//! The differential test between the checker and the interpreter: for every `.fnt` of the
//! repository and a generated corpus of constant expressions, what passes `check` lowers
//! without an error, and every constant the checker folds equals the value the
//! interpreter computes. This is what keeps `fnt check` and `fnt build` from drifting
//! apart again (issue 11: `%`, `==`, `@Enum` once meant different things to each).
#![cfg(test)]

use super::{symbols, Checker, Value};
use crate::ast::Item;
use crate::eval::{self, Overrides};
use crate::syntax::{self, Program};
use std::path::Path;

/// The root module's consts as the checker folds them (`None`: not constant to it).
fn folded(program: &Program) -> Vec<(String, Option<Value>)> {
    let syms = symbols(program);
    let mut c = Checker::new(program, &syms);
    c.run();
    let items = &program.modules[0].ast.items;
    let mut out = Vec::new();
    for (i, item) in items.iter().enumerate() {
        if let Item::Const(k) = item {
            out.push((k.name.name.clone(), c.const_value(0, i)));
        }
    }
    out
}

fn same(checked: &Value, run: &eval::Value) -> bool {
    match (checked, run) {
        (Value::Num(a), eval::Value::Num(b)) => a.to_bits() == b.to_bits(),
        (Value::Str(a), eval::Value::Str(b)) => a.as_str() == &**b,
        (Value::Bool(a), eval::Value::Bool(b)) => a == b,
        _ => false,
    }
}

/// Checks one program both ways; returns how many folded constants were compared.
fn agree(what: &str, program: &Program) -> usize {
    let diags = super::check(program);
    if diags.iter().any(|d| d.is_error()) {
        return 0;
    }
    let rs = match eval::compile(program) {
        Ok(rs) => rs,
        Err(e) => {
            panic!("{what} passes check but does not lower: {:?}", e.iter().map(|d| &d.message).collect::<Vec<_>>())
        }
    };
    let run = eval::resolve(&rs, &Overrides::default());
    let mut compared = 0;
    for (name, v) in folded(program) {
        let Some(v) = v else { continue };
        let params = match &run {
            Ok(p) => p,
            Err(e) => panic!("{what}: the checker folds `{name}` to {v:?}, but the run fails: {:?}", e[0].message),
        };
        let i = rs.consts.iter().position(|c| c.name == name).expect("the const is compiled");
        assert!(same(&v, &params.consts[i]), "{what}: `{name}` folds to {v:?} but runs to {:?}", params.consts[i]);
        compared += 1;
    }
    compared
}

#[test]
fn every_file_of_the_repository() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for d in ["rules", "examples", "tests"] {
        files.extend(crate::fmt::fnt_files(&root.join(d)));
    }
    assert!(files.len() > 50, "found only {} files", files.len());
    let mut compared = 0;
    for f in &files {
        let (program, diags) = syntax::load(f);
        if diags.iter().any(|d| d.is_error()) {
            continue;
        }
        compared += agree(&f.display().to_string(), &program);
    }
    assert!(compared > 10, "only {compared} folded constants compared");
}

/// A small deterministic generator (xorshift), so a failure names a reproducible case.
struct Gen(u64);

impl Gen {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn pick<'a>(&mut self, xs: &[&'a str]) -> &'a str {
        xs[(self.next() % xs.len() as u64) as usize]
    }
    fn num(&mut self) -> String {
        self.pick(&["0", "1", "-1", "2", "3", "-3", "0.5", "0.1", "0.2", "0.3", "7", "-7.25", "90", "1000"]).into()
    }
    fn expr(&mut self, depth: u32) -> String {
        if depth == 0 || self.next() % 4 == 0 {
            return self.num();
        }
        let d = depth - 1;
        match self.next() % 6 {
            0 | 1 => {
                let op = self.pick(&["+", "-", "*", "/", "%", "^"]);
                format!("({} {op} {})", self.expr(d), self.expr(d))
            }
            2 => {
                let f = self.pick(&["sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "abs", "floor", "ceil"]);
                format!("{f}({})", self.expr(d))
            }
            3 => {
                let f = self.pick(&["round", "exp", "ln", "log"]);
                format!("{f}({})", self.expr(d))
            }
            4 => {
                let f = self.pick(&["min", "max", "atan2", "pow"]);
                format!("{f}({}, {})", self.expr(d), self.expr(d))
            }
            _ => {
                let cmp = self.pick(&["==", "!=", "<", "<=", ">", ">="]);
                format!(
                    "(case {} {cmp} {}: {} else: clamp({}, -2, 2))",
                    self.expr(d),
                    self.expr(d),
                    self.expr(d),
                    self.expr(d)
                )
            }
        }
    }
}

#[test]
fn a_generated_corpus_of_constants() {
    let mut g = Gen(0x9e37_79b9_7f4a_7c15);
    let mut compared = 0;
    for case in 0..400 {
        let e = g.expr(4);
        let text = format!("const c = {e}\nconst d = c % 3 == 2\n@StartRule\nA --> rect(1, 1) extrude(c) X\n");
        let (program, diags) = syntax::load_str("<gen>", &text, Path::new("."));
        assert!(!diags.iter().any(|d| d.is_error()), "case {case} does not parse: {text}");
        compared += agree(&format!("case {case}: {text}"), &program);
    }
    assert!(compared > 200, "only {compared} constants folded");
}
