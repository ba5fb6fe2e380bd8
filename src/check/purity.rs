//! Which user functions read the shape (`scope`, `rand`), directly or through the
//! functions they call. Attrs and consts are fixed before any shape exists, so the
//! interpreter refuses such a read there (`fnt::not_global`); the checker refuses the
//! same expressions, so that what passes `fnt check` also builds.

use super::{Checker, HashMap};
use crate::ast::{Expr, ExprKind, Ident, Item};
use crate::span::Span;

/// A definition: (module, item index).
type Def = (usize, usize);

impl<'p> Checker<'p> {
    /// Where the function `(m, item)` first reads the shape, following its calls.
    pub(crate) fn shape_read_in(&mut self, m: usize, item: usize) -> Option<Span> {
        if self.shape_readers.is_none() {
            self.shape_readers = Some(self.find_shape_readers());
        }
        self.shape_readers.as_ref().and_then(|r| r.get(&(m, item)).copied())
    }

    fn find_shape_readers(&self) -> HashMap<Def, Span> {
        let mut direct: HashMap<Def, Span> = HashMap::default();
        let mut calls: Vec<(Def, Vec<Def>)> = Vec::new();
        for m in 0..self.program.modules.len() {
            for (i, item) in self.items_of(m).iter().enumerate() {
                let Item::Func(f) = item else { continue };
                let mut found = None;
                let mut callees = Vec::new();
                self.walk(&f.body, m, &f.params, &mut found, &mut callees);
                if let Some(at) = found {
                    direct.insert((m, i), at);
                }
                calls.push(((m, i), callees));
            }
        }
        // A fixpoint over the call graph: a function reads the shape if it calls one that
        // does. Each round marks at least one more function, or stops.
        let mut readers = direct;
        loop {
            let mut changed = false;
            for (f, callees) in &calls {
                if readers.contains_key(f) {
                    continue;
                }
                if let Some(at) = callees.iter().find_map(|c| readers.get(c).copied()) {
                    readers.insert(*f, at);
                    changed = true;
                }
            }
            if !changed {
                return readers;
            }
        }
    }

    /// The first direct read of the shape in `e`, and the user functions it calls.
    /// Recursive over the expression only, whose nesting the parser bounds.
    fn walk(&self, e: &Expr, m: usize, params: &[Ident], found: &mut Option<Span>, callees: &mut Vec<Def>) {
        let syms = &self.syms[m];
        let is_param = |n: &str| params.iter().any(|p| p.name == n);
        match &e.kind {
            ExprKind::Num(_) | ExprKind::Str(_) | ExprKind::Bool(_) => {}
            ExprKind::Name(id) => {
                let shape = id.name == "scope" || (id.name == "geometry" && !syms.imports.contains_key("geometry"));
                if shape && !is_param(&id.name) && !syms.has_value(&id.name) && found.is_none() {
                    *found = Some(id.span);
                }
            }
            ExprKind::Field(base, _) => self.walk(base, m, params, found, callees),
            ExprKind::Call { module, name, args } => {
                let target = match module {
                    Some(alias) => syms
                        .imports
                        .get(&alias.name)
                        .and_then(|&m2| self.syms[m2].functions.get(&name.name).map(|f| (m2, f.item))),
                    None => syms.functions.get(&name.name).map(|f| (m, f.item)),
                };
                match target {
                    Some(def) => callees.push(def),
                    None if module.is_none()
                        && (name.name == "rand" || crate::lang::ops::Occlusion::from_name(&name.name).is_some())
                        && found.is_none() =>
                    {
                        *found = Some(e.span)
                    }
                    // `geometry.area()`: the shape's geometry, unless `geometry` is an import.
                    None if module
                        .as_ref()
                        .is_some_and(|a| a.name == "geometry" && !syms.imports.contains_key("geometry"))
                        && found.is_none() =>
                    {
                        *found = Some(e.span)
                    }
                    None => {}
                }
                for a in args {
                    self.walk(a, m, params, found, callees);
                }
            }
            ExprKind::Unary(_, x) | ExprKind::Relative(x) => self.walk(x, m, params, found, callees),
            ExprKind::Binary(_, a, b) => {
                self.walk(a, m, params, found, callees);
                self.walk(b, m, params, found, callees);
            }
            ExprKind::Case(branches, otherwise) => {
                for (c, v) in branches {
                    self.walk(c, m, params, found, callees);
                    self.walk(v, m, params, found, callees);
                }
                self.walk(otherwise, m, params, found, callees);
            }
        }
    }
}
