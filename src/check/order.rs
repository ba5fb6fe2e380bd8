//! Definitions in dependency order. The types of attrs, consts and functions and the
//! values of consts are memoised on demand ([`Checker::decl_type`] and friends), which
//! recurses once per definition in a chain: 8 000 chained consts overflowed the stack.
//! Computing every definition after the ones it names, in an order found on an explicit
//! stack, keeps that recursion one definition deep however long the chain is.

use super::{Checker, HashSet, Memo};
use crate::ast::{Expr, ExprKind, Ident, Item};
use crate::lang::symbols::{Resolved, Value as Named};

/// A definition: (module, item index).
type Def = (usize, usize);

impl<'p> Checker<'p> {
    /// Computes the type of every attr, const and function, and the value of every
    /// const, dependencies first. Where a cycle closes, the definition it returns to is
    /// marked in progress before the others are computed, so a value cycle is reported
    /// and a recursive function cut exactly as the on-demand recursion would.
    pub(crate) fn definitions_in_order(&mut self) {
        // One number per item across modules, for the walk's marks.
        let mut offset = Vec::with_capacity(self.program.modules.len());
        let mut total = 0;
        for m in 0..self.program.modules.len() {
            offset.push(total);
            total += self.items_of(m).len();
        }
        let roots: Vec<Def> = (0..self.program.modules.len())
            .flat_map(|m| (0..self.items_of(m).len()).map(move |i| (m, i)))
            .filter(|&(m, i)| is_definition(&self.items_of(m)[i]))
            .collect();
        let walk = crate::lang::order::post_order(roots, total, |(m, i)| offset[m] + i, |d| self.names_in(d));
        let (order, heads): (Vec<Def>, HashSet<Def>) = (walk.order, walk.heads.into_iter().collect());
        for &(m, i) in &heads {
            self.decl_ty[m].insert(i, Memo::InProgress);
            if matches!(self.items_of(m)[i], Item::Const(_)) {
                self.const_val[m].insert(i, Memo::InProgress);
            }
        }
        for (m, i) in order {
            if heads.contains(&(m, i)) {
                self.decl_ty[m].remove(&i);
                self.const_val[m].remove(&i);
            }
            match &self.items_of(m)[i] {
                Item::Func(_) => {
                    self.func_type(m, i);
                }
                Item::Const(c) => {
                    self.decl_type(m, i, c.name.span);
                    self.const_value(m, i);
                }
                Item::Attr(a) => {
                    self.decl_type(m, i, a.name.span);
                }
                _ => {}
            }
        }
    }

    /// The attrs, consts and functions a definition names (directly).
    fn names_in(&self, (m, i): Def) -> Vec<Def> {
        let mut out = Vec::new();
        match &self.items_of(m)[i] {
            Item::Attr(a) => self.refs(&a.value, m, &[], &mut out),
            Item::Const(c) => self.refs(&c.value, m, &[], &mut out),
            Item::Func(f) => self.refs(&f.body, m, &f.params, &mut out),
            _ => {}
        }
        out
    }

    /// Collects the definitions an expression names. Recursive over the expression only,
    /// whose nesting the parser bounds.
    fn refs(&self, e: &Expr, m: usize, params: &[Ident], out: &mut Vec<Def>) {
        let syms = &self.syms[m];
        let is_param = |n: &str| params.iter().any(|p| p.name == n);
        match &e.kind {
            ExprKind::Num(_) | ExprKind::Str(_) | ExprKind::Bool(_) => {}
            ExprKind::Name(id) => {
                // No shape here: no predicate or block names, only parameters and values.
                let names = params.iter().map(|p| p.name.as_str());
                if let Resolved::Value(Named::Attr(item) | Named::Const(item)) =
                    syms.resolve(&id.name, names, false, false)
                {
                    out.push((m, item));
                }
            }
            ExprKind::Field(base, field) => {
                if let ExprKind::Name(alias) = &base.kind {
                    if !is_param(&alias.name) && !syms.has_value(&alias.name) {
                        if let Some(&m2) = syms.imports.get(&alias.name) {
                            let s2 = &self.syms[m2];
                            if let Some(Named::Attr(item) | Named::Const(item)) = s2.value(&field.name) {
                                out.push((m2, item));
                            }
                        }
                    }
                }
                self.refs(base, m, params, out);
            }
            ExprKind::Call { module, name, args } => {
                let target = match module {
                    Some(alias) => {
                        syms.imports.get(&alias.name).map(|&m2| (m2, self.syms[m2].functions.get(&name.name)))
                    }
                    None => Some((m, syms.functions.get(&name.name))),
                };
                if let Some((m2, Some(f))) = target {
                    out.push((m2, f.item));
                }
                for a in args {
                    self.refs(a, m, params, out);
                }
            }
            ExprKind::Unary(_, x) | ExprKind::Relative(x) => self.refs(x, m, params, out),
            ExprKind::Binary(_, a, b) => {
                self.refs(a, m, params, out);
                self.refs(b, m, params, out);
            }
            ExprKind::Case(branches, otherwise) => {
                for (c, v) in branches {
                    self.refs(c, m, params, out);
                    self.refs(v, m, params, out);
                }
                self.refs(otherwise, m, params, out);
            }
        }
    }
}

fn is_definition(item: &Item) -> bool {
    matches!(item, Item::Attr(_) | Item::Const(_) | Item::Func(_))
}
