//! The shape tree as text and JSON (`fnt tree`), and per-rule statistics
//! (`fnt tree --stats`). Both walk the tree in child order, so they do not depend on
//! how the arena happens to be laid out.

use super::tree::{flags, ShapeTree};
use serde_json::{json, Value as Json};
use std::collections::BTreeMap;
use std::fmt::Write;

fn round(v: f32) -> Json {
    let r = (v as f64 * 1e4).round() / 1e4;
    let r = if r == 0.0 { 0.0 } else { r };
    json!(r)
}

fn v3(v: glam::Vec3) -> Json {
    json!([round(v.x), round(v.y), round(v.z)])
}

/// The tree as JSON: every node `{rule, label, terminal, scope: {origin, axes, size}, children}`
/// in world coordinates, floats rounded to 1e-4.
pub fn to_json(tree: &ShapeTree) -> Json {
    if tree.nodes.is_empty() {
        return Json::Null;
    }
    // Build bottom-up without recursion: children are created after their parent.
    let order = {
        let mut v = Vec::with_capacity(tree.nodes.len());
        tree.walk(|id, _| v.push(id));
        v
    };
    let mut built: Vec<Option<Json>> = vec![None; tree.nodes.len()];
    for &id in order.iter().rev() {
        let n = &tree.nodes[id as usize];
        let children: Vec<Json> = n.children().map(|c| built[c as usize].take().unwrap_or(Json::Null)).collect();
        let mut obj = fields(tree, id);
        obj.insert("children".into(), Json::Array(children));
        built[id as usize] = Some(Json::Object(obj));
    }
    built[0].take().unwrap_or(Json::Null)
}

/// Writes [`to_json`]'s document, pretty-printed exactly as
/// `serde_json::to_string_pretty` prints it, node by node: a tree of two million nodes
/// would take gigabytes as one JSON value. Keys are sorted, so `children` comes first
/// and a node's other fields are written after its subtree (on an explicit stack).
pub fn write_json(tree: &ShapeTree, w: &mut impl std::io::Write) -> std::io::Result<()> {
    if tree.nodes.is_empty() {
        return writeln!(w, "null");
    }
    let pad = |w: &mut dyn std::io::Write, level: usize| w.write_all("  ".repeat(level).as_bytes());
    // (node, next child, indent level of the node's braces)
    let mut stack: Vec<(u32, u32, usize)> = vec![(0, 0, 0)];
    w.write_all(b"{\n")?;
    pad(w, 1)?;
    w.write_all(b"\"children\": [")?;
    while let Some(&mut (id, ref mut next, level)) = stack.last_mut() {
        let n = &tree.nodes[id as usize];
        if *next < n.child_count {
            let c = n.first_child + *next;
            w.write_all(if *next == 0 { b"\n" } else { b",\n" })?;
            *next += 1;
            // A child object sits in its parent's `children` array: two levels in.
            pad(w, level + 2)?;
            w.write_all(b"{\n")?;
            pad(w, level + 3)?;
            w.write_all(b"\"children\": [")?;
            stack.push((c, 0, level + 2));
            continue;
        }
        if n.child_count > 0 {
            w.write_all(b"\n")?;
            pad(w, level + 1)?;
        }
        w.write_all(b"],\n")?;
        let mut obj = fields(tree, id);
        obj.remove("children");
        let text = serde_json::to_string_pretty(&Json::Object(obj)).map_err(std::io::Error::other)?;
        // Drop the braces of the fields' own object and indent its lines to this node.
        let inner = text.trim_start_matches('{').trim_end_matches('}').trim_matches('\n');
        for (i, line) in inner.lines().enumerate() {
            if i > 0 {
                w.write_all(b"\n")?;
            }
            pad(w, level)?;
            w.write_all(line.as_bytes())?;
        }
        w.write_all(b"\n")?;
        pad(w, level)?;
        w.write_all(b"}")?;
        stack.pop();
    }
    w.write_all(b"\n")
}

/// A node's fields as [`to_json`] writes them, with empty `children`.
fn fields(tree: &ShapeTree, id: u32) -> serde_json::Map<String, Json> {
    let n = &tree.nodes[id as usize];
    let [x, y, z] = n.scope.axes();
    let mut obj = serde_json::Map::new();
    obj.insert("rule".into(), json!(tree.name(id)));
    obj.insert("label".into(), tree.label(id).map(|l| json!(l)).unwrap_or(Json::Null));
    obj.insert("terminal".into(), json!(n.is_terminal()));
    if n.flags & flags::DELETED != 0 {
        obj.insert("deleted".into(), json!(true));
    }
    obj.insert(
        "scope".into(),
        json!({"origin": v3(n.scope.origin), "axes": [v3(x), v3(y), v3(z)], "size": v3(n.scope.size)}),
    );
    obj.insert("children".into(), Json::Array(Vec::new()));
    obj
}

/// The tree as indented text: rule, label, scope size, `*` for terminals.
pub fn to_text(tree: &ShapeTree) -> String {
    let mut out = String::new();
    tree.walk(|id, n| {
        let indent = "  ".repeat(n.depth as usize);
        let s = n.scope.size;
        let mark = if n.is_terminal() {
            " *"
        } else if n.flags & flags::DELETED != 0 {
            " (NIL)"
        } else {
            ""
        };
        let label = tree.label(id).map(|l| format!(" [{l}]")).unwrap_or_default();
        let _ = writeln!(out, "{indent}{}{label} {:.3} × {:.3} × {:.3}{mark}", tree.name(id), s.x, s.y, s.z);
    });
    out
}

/// Node and terminal counts per rule name, sorted by name.
pub fn stats(tree: &ShapeTree) -> BTreeMap<String, (usize, usize)> {
    let mut m: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for (id, n) in tree.nodes.iter().enumerate() {
        let e = m.entry(tree.name(id as u32).to_string()).or_default();
        e.0 += 1;
        if n.is_terminal() {
            e.1 += 1;
        }
    }
    m
}
