//! Warnings about use: rules the derivation never reaches, attrs, consts and functions
//! nothing reads, and terminals whose names are one or two edits from a rule's.

use super::suggest::NameIndex;
use super::Checker;
use super::HashMap;
use crate::ast::Item;
use crate::diag::Diagnostic;
use crate::lang::codes::Code;

impl Checker<'_> {
    /// Unused definitions: rules of any module that the start rule and the tests do not
    /// reach, and attrs, consts and functions of the root module that nothing reads (an
    /// imported module's values are its exports and are never reported).
    pub(crate) fn unused(&mut self, meant: &[(usize, usize)]) {
        if self.program.modules.is_empty() {
            return;
        }
        let mut reached: Vec<Vec<bool>> = self.edges.iter().map(|m| vec![false; m.len()]).collect();
        let mut stack = self.roots.clone();
        stack.extend_from_slice(meant);
        while let Some((m, i)) = stack.pop() {
            if std::mem::replace(&mut reached[m][i], true) {
                continue;
            }
            stack.extend(self.edges[m][i].iter().copied().filter(|&(m2, i2)| !reached[m2][i2]));
        }
        // Without a start rule everything would be unused; the missing start rule is
        // reported instead.
        let rules_known = !self.roots.is_empty();
        let start_name = self.syms[0].start.and_then(|i| match &self.items_of(0)[i] {
            Item::Rule(r) => Some(r.name.name.clone()),
            _ => None,
        });
        let syms = &self.syms[0];
        let mut warnings = Vec::new();
        for (i, item) in self.items_of(0).iter().enumerate() {
            let d = match item {
                Item::Rule(r)
                    if rules_known && !reached[0][i] && syms.rules.get(&r.name.name).is_some_and(|s| s.item == i) =>
                {
                    let label = match &start_name {
                        Some(s) => {
                            format!("not reachable from the start rule `{s}` or from any test")
                        }
                        None => "not reachable from any test".to_string(),
                    };
                    Diagnostic::warning(Code::UnusedRule, r.name.span, format!("rule `{}` is never used", r.name.name))
                        .with_label(label)
                        .with_help("name it as a successor of a rule that is used, or remove it")
                }
                Item::Attr(a) if !self.used[0][i] && syms.attrs.get(&a.name.name) == Some(&i) => {
                    Diagnostic::warning(Code::UnusedAttr, a.name.span, format!("attr `{}` is never read", a.name.name))
                        .with_label("no rule, function, const or test reads it")
                        .with_help("use it in an expression, or remove it")
                }
                Item::Const(c) if !self.used[0][i] && syms.consts.get(&c.name.name) == Some(&i) => Diagnostic::warning(
                    Code::UnusedConst,
                    c.name.span,
                    format!("const `{}` is never used", c.name.name),
                )
                .with_label("nothing reads it")
                .with_help("use it in an expression, or remove it"),
                Item::Func(f) if !self.used[0][i] && syms.functions.get(&f.name.name).is_some_and(|s| s.item == i) => {
                    Diagnostic::warning(
                        Code::UnusedFunction,
                        f.name.span,
                        format!("function `{}` is never called", f.name.name),
                    )
                    .with_label("nothing calls it")
                    .with_help("call it in an expression, or remove it")
                }
                _ => continue,
            };
            warnings.push(d);
        }
        // Rules of imported modules are used when something of the program reaches
        // them through `alias.Rule`; their attrs, consts and functions are never reported.
        for (m, reached) in reached.iter().enumerate().skip(1) {
            if !rules_known {
                break;
            }
            let alias =
                self.program.modules.iter().flat_map(|u| &u.imports).find(|(_, i)| *i == m).map(|(a, _)| a.as_str());
            for (i, item) in self.items_of(m).iter().enumerate() {
                let Item::Rule(r) = item else { continue };
                if reached[i] || self.syms[m].rules.get(&r.name.name).is_none_or(|s| s.item != i) {
                    continue;
                }
                let help = match alias {
                    Some(a) => format!("an imported rule is used when the program names it, as `{a}.{}`", r.name.name),
                    None => "an imported rule is used when the program names it".to_string(),
                };
                warnings.push(
                    Diagnostic::warning(Code::UnusedRule, r.name.span, format!("rule `{}` is never used", r.name.name))
                        .with_label("no rule or test of this program reaches it")
                        .with_help(help),
                );
            }
        }
        for d in warnings {
            self.report(d);
        }
    }

    /// A successor that matches no rule is a terminal; if its name is one or two edits
    /// from a rule's, it is probably a typo. Returns the rules suggested, as (module, item).
    pub(crate) fn near_rules(&mut self) -> Vec<(usize, usize)> {
        let mut meant = Vec::new();
        let mut indices: HashMap<usize, NameIndex<'_>> = HashMap::default();
        let mut cache: HashMap<(usize, &str), Option<&str>> = HashMap::default();
        let mut warnings = Vec::new();
        for &(m, name, span) in &self.terminals {
            let found = *cache.entry((m, name)).or_insert_with(|| {
                // Names under three letters (`A`, `B`) are too short to call anything a typo.
                let limit = 2.min(name.chars().count() / 3);
                if limit == 0 {
                    return None;
                }
                let index =
                    indices.entry(m).or_insert_with(|| NameIndex::new(self.syms[m].rules.keys().map(String::as_str)));
                index.nearest(name, limit)
            });
            if let Some(rule) = found {
                meant.push((m, self.syms[m].rules[rule].item));
                warnings.push(
                    Diagnostic::warning(
                        Code::NearRule,
                        span,
                        format!("`{name}` matches no rule, so it stays a terminal"),
                    )
                    .with_label("no rule of this name")
                    .with_help(format!("did you mean `{rule}`?")),
                );
            }
        }
        for d in warnings {
            self.report(d);
        }
        meant
    }
}
