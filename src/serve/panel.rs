//! The parameter panel of a rule file, written one way for every reader: `fnt params`
//! (text), `fnt params --json` and the page's `GET /api/params`.
//!
//! The panel lists the root module's attrs in display order: by `@Order(n)` (lower first;
//! attrs without one after them, in file order), each `@Group` section where its first
//! attr falls (attrs without a group in "General"). `@Hidden` attrs are left out of the
//! text and of the page's panel; the JSON lists them with `"hidden": true`, since a script
//! may still set them.

use crate::driver::Compiled;
use crate::eval::{Overrides, Params, Value as FntValue};
use serde_json::{json, Value};
use std::collections::HashMap;
use std::fmt::Write;

/// The section of attrs without a `@Group`.
pub const GENERAL: &str = "General";

/// One attr of the root module as the panel shows it.
struct Entry {
    /// Index in the rule set's attrs.
    index: usize,
    order: Option<f64>,
    hidden: bool,
    group: String,
}

/// The root module's attrs in display order, with their sections.
fn entries(c: &Compiled) -> Vec<Entry> {
    let mut annotations = HashMap::new();
    if let Some(m) = c.program.modules.first() {
        for item in &m.ast.items {
            if let crate::ast::Item::Attr(a) = item {
                let order = a.annotations.iter().find(|n| n.name.name == "Order").and_then(|n| match n.args.first() {
                    Some(crate::ast::Expr { kind: crate::ast::ExprKind::Num(x), .. }) => Some(*x),
                    // `@Order(-1)`
                    Some(crate::ast::Expr { kind: crate::ast::ExprKind::Unary(crate::ast::UnOp::Neg, e), .. }) => {
                        match &e.kind {
                            crate::ast::ExprKind::Num(x) => Some(-*x),
                            _ => None,
                        }
                    }
                    _ => None,
                });
                let hidden = a.annotations.iter().any(|n| n.name.name == "Hidden");
                annotations.insert(a.name.name.clone(), (order, hidden));
            }
        }
    }
    let mut out: Vec<Entry> = c
        .ruleset
        .attrs
        .iter()
        .enumerate()
        .filter(|(_, a)| a.module == 0)
        .map(|(index, a)| {
            let (order, hidden) = annotations.get(&a.name).copied().unwrap_or((None, false));
            Entry { index, order, hidden, group: a.group.clone().unwrap_or_else(|| GENERAL.to_string()) }
        })
        .collect();
    // Stable: equal orders keep file order.
    out.sort_by(|a, b| a.order.unwrap_or(f64::INFINITY).total_cmp(&b.order.unwrap_or(f64::INFINITY)));
    // Sections where their first attr falls, attrs within a section in the order above.
    let mut sections: Vec<&str> = Vec::new();
    for e in &out {
        if !sections.contains(&e.group.as_str()) {
            sections.push(&e.group);
        }
    }
    let rank: HashMap<String, usize> = sections.iter().enumerate().map(|(i, g)| (g.to_string(), i)).collect();
    out.sort_by_key(|e| rank[&e.group]);
    out
}

/// The panel as JSON: `{attrs, presets, rules, groups}`. `attrs` are in display order,
/// each `{name, type, default, enum, range, description, group, order, hidden, line}`;
/// `groups` names the sections of the shown attrs in order; `rules` gives each rule of the
/// root file its lines, for the page's source pane. Defaults are null when they cannot be
/// computed (the page still shows the attrs).
pub fn to_json(c: &Compiled) -> Value {
    let rs = &c.ruleset;
    let defaults = c.params(&Overrides::default()).ok();
    let entries = entries(c);
    let attrs: Vec<Value> = entries
        .iter()
        .map(|e| {
            let a = &rs.attrs[e.index];
            let (ty, default) = match &defaults {
                Some(p) => (json!(p.attrs[e.index].type_name()), p.attrs[e.index].to_json()),
                None => (Value::Null, Value::Null),
            };
            json!({
                "name": a.name,
                "type": ty,
                "default": default,
                "enum": a.enum_values.as_ref().map(|v| v.iter().map(|x| x.to_json()).collect::<Vec<_>>()),
                "range": a.range.map(|(lo, hi)| [lo, hi]),
                "description": a.description,
                "group": a.group,
                "order": e.order,
                "hidden": e.hidden,
                "line": line_of(c, a.span),
            })
        })
        .collect();
    let mut groups: Vec<&str> = Vec::new();
    for e in entries.iter().filter(|e| !e.hidden) {
        if !groups.contains(&e.group.as_str()) {
            groups.push(&e.group);
        }
    }
    let presets: Vec<Value> = rs
        .presets
        .iter()
        .map(|p| {
            let sets: serde_json::Map<String, Value> = p
                .assigns
                .iter()
                .map(|(i, e)| {
                    let v = match &e.kind {
                        crate::eval::ir::ExprKind::Const(v) => v.to_json(),
                        _ => Value::String(c.program.sources.snippet(e.span).to_string()),
                    };
                    (rs.attrs[*i as usize].name.clone(), v)
                })
                .collect();
            json!({"name": p.name, "set": sets})
        })
        .collect();
    let root_file = c.program.modules.first().map(|m| m.file);
    let rules: Vec<Value> = rs
        .rules
        .iter()
        .filter(|r| Some(r.span.file) == root_file)
        .filter_map(|r| {
            let f = c.program.sources.get(r.span.file)?;
            let (start, _) = f.line_col(r.span.start);
            let (end, _) = f.line_col(r.span.end.saturating_sub(1).max(r.span.start));
            Some(json!({"name": r.name, "line": start, "end_line": end}))
        })
        .collect();
    json!({"attrs": attrs, "groups": groups, "presets": presets, "rules": rules})
}

/// The panel as `fnt params` prints it: each section, its attrs (name, type, value, what
/// is allowed, the description under it), then the presets. Hidden attrs are left out and
/// counted at the end.
pub fn to_text(c: &Compiled, params: &Params) -> String {
    let rs = &c.ruleset;
    let entries = entries(c);
    let mut out = String::new();
    let mut section: Option<&str> = None;
    for e in entries.iter().filter(|e| !e.hidden) {
        if section != Some(e.group.as_str()) {
            if section.is_some() {
                out.push('\n');
            }
            let _ = writeln!(out, "{}", e.group);
            section = Some(&e.group);
        }
        let a = &rs.attrs[e.index];
        let v: &FntValue = &params.attrs[e.index];
        let allowed = match (&a.enum_values, a.range) {
            (Some(vals), _) => vals.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(" | "),
            (None, Some((lo, hi))) => {
                format!("{} … {}", crate::eval::value::fmt_num(lo), crate::eval::value::fmt_num(hi))
            }
            _ => String::new(),
        };
        let _ = writeln!(out, "  {:<22} {:<8} {:<14} {}", a.name, v.type_name(), v.to_string(), allowed);
        if let Some(d) = &a.description {
            let _ = writeln!(out, "  {:<22} {}", "", d);
        }
    }
    if section.is_some() {
        out.push('\n');
    }
    if !rs.presets.is_empty() {
        out.push_str("Presets\n");
        for p in &rs.presets {
            let sets: Vec<String> = p
                .assigns
                .iter()
                .map(|(i, e)| format!("{}={}", rs.attrs[*i as usize].name, c.program.sources.snippet(e.span)))
                .collect();
            let _ = writeln!(out, "  {:<12} {}", p.name, sets.join(" "));
        }
    }
    let hidden = entries.iter().filter(|e| e.hidden).count();
    if hidden > 0 {
        let _ = writeln!(
            out,
            "({hidden} @Hidden attr{} not shown; `fnt params --json` lists {})",
            if hidden == 1 { "" } else { "s" },
            if hidden == 1 { "it" } else { "them" }
        );
    }
    out
}

fn line_of(c: &Compiled, span: crate::span::Span) -> Option<usize> {
    c.program.sources.get(span.file).map(|f| f.line_col(span.start).0)
}
