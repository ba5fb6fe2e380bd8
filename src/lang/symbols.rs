//! The one resolver: the names each module defines (rules, attrs, consts, functions,
//! presets, import aliases), and what a bare name in an expression means, in the
//! documented order. The checker (`check`) and the compiler (`eval::compile`) both build
//! their tables with [`ModuleSymbols::of`] and ask [`ModuleSymbols::resolve`], so they
//! cannot disagree on which definition a name reaches.

use super::names::{local, BlockName, Local};
use crate::ast::{Item, Module};
use std::collections::HashMap;

/// A rule as seen from its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RuleSym {
    /// Index of the [`Item::Rule`] in the module's items.
    pub item: usize,
    /// How many parameters it takes.
    pub params: usize,
}

/// A user function as seen from its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FuncSym {
    /// Index of the [`Item::Func`] in the module's items.
    pub item: usize,
    /// How many arguments it takes.
    pub arity: usize,
}

/// The resolved names of one module: every map goes from a name to the index of its
/// defining item in `program.modules[i].ast.items`.
///
/// Namespaces: rules; values (attrs and consts share one, so a name is either); user
/// functions; presets; import aliases. When a name is defined twice the FIRST definition
/// wins here (the checker reports the second as `fnt::duplicate`).
///
/// How a name in an expression resolves, innermost first (the interpreter must agree):
/// rule or function parameters; in the predicate of `all`/`any` the names `label`,
/// `material`, `depth`; inside the block entries of `split`, `repeat`, `radial`, `comp`
/// the names `index`, `count`, `angle`; then the module's attrs and consts. `scope.sx`
/// etc. are available in rules, functions and test predicates (not in attr or const
/// values, which are computed once, without a shape). A call `f(…)` resolves to a user
/// function of the module first, then to a built-in ([`super::ops::FUNCTIONS`]).
/// [`ModuleSymbols::resolve`] is that order for bare names.
/// `alias.name` and `alias.f(…)` look in the module imported as `alias`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModuleSymbols {
    /// Rules by name.
    pub rules: NameMap<RuleSym>,
    /// Attributes by name (item index).
    pub attrs: NameMap<usize>,
    /// Constants by name (item index).
    pub consts: NameMap<usize>,
    /// User functions by name.
    pub functions: NameMap<FuncSym>,
    /// Presets by name (item index).
    pub presets: NameMap<usize>,
    /// Imported modules by alias: index into `program.modules`. Only imports that loaded.
    pub imports: NameMap<usize>,
    /// The item index of the first rule marked `@StartRule`, if any.
    pub start: Option<usize>,
    /// Item indices of the `test` blocks, in source order.
    pub tests: Vec<usize>,
}

impl ModuleSymbols {
    /// Collects the names of one parsed module; `imports` maps aliases to module indices.
    pub fn of(module: &Module, imports: &[(String, usize)]) -> ModuleSymbols {
        let mut s = ModuleSymbols::default();
        for (i, item) in module.items.iter().enumerate() {
            match item {
                Item::Import(_) => {}
                Item::Attr(a) => {
                    if !s.consts.contains_key(&a.name.name) {
                        s.attrs.entry(a.name.name.clone()).or_insert(i);
                    }
                }
                Item::Const(c) => {
                    if !s.attrs.contains_key(&c.name.name) {
                        s.consts.entry(c.name.name.clone()).or_insert(i);
                    }
                }
                Item::Func(f) => {
                    s.functions.entry(f.name.name.clone()).or_insert(FuncSym { item: i, arity: f.params.len() });
                }
                Item::Preset(p) => {
                    s.presets.entry(p.name.name.clone()).or_insert(i);
                }
                Item::Rule(r) => {
                    s.rules.entry(r.name.name.clone()).or_insert(RuleSym { item: i, params: r.params.len() });
                    if s.start.is_none() && r.is_start() {
                        s.start = Some(i);
                    }
                }
                Item::Test(_) => s.tests.push(i),
            }
        }
        for (alias, m) in imports {
            s.imports.entry(alias.clone()).or_insert(*m);
        }
        s
    }

    /// True if `name` is an attr or a const.
    pub fn has_value(&self, name: &str) -> bool {
        self.attrs.contains_key(name) || self.consts.contains_key(name)
    }

    /// The attr or const `name` names in this module (`alias.name` from another one).
    pub fn value(&self, name: &str) -> Option<Value> {
        match (self.attrs.get(name), self.consts.get(name)) {
            (Some(&item), _) => Some(Value::Attr(item)),
            (None, Some(&item)) => Some(Value::Const(item)),
            (None, None) => None,
        }
    }

    /// What a bare name in an expression of this module means: the parameters, then
    /// inside a predicate `label material depth geometry`, then inside block entries
    /// `index count angle` (`local`), then the module's attrs and consts (one
    /// namespace: a name is either).
    pub fn resolve<'a>(
        &self,
        name: &str,
        params: impl IntoIterator<Item = &'a str>,
        in_pred: bool,
        in_block: bool,
    ) -> Resolved {
        match local(name, params, in_pred, in_block) {
            Local::Global => {}
            near => return Resolved::Local(near),
        }
        match self.value(name) {
            Some(v) => Resolved::Value(v),
            None => match super::names::BLOCK_NAMES.iter().find(|(n, _)| *n == name) {
                Some((_, b)) => Resolved::BlockOutside(*b),
                None => Resolved::Unknown,
            },
        }
    }
}

/// An attr or a const, by the index of its defining item.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Value {
    /// `attr name = …`
    Attr(usize),
    /// `const name = …`
    Const(usize),
}

/// What [`ModuleSymbols::resolve`] found for a bare name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resolved {
    /// A parameter, predicate name or block name (nearest first).
    Local(Local),
    /// An attr or const of the module.
    Value(Value),
    /// `index`, `count` or `angle` outside a block entry.
    BlockOutside(BlockName),
    /// Nothing of this name.
    Unknown,
}

/// The hasher of the checker's name tables: FxHash (as in rustc), several times faster
/// than the default SipHash on short names. Names come from the user's own files, so
/// hash flooding is not a concern.
#[derive(Debug, Clone, Copy, Default)]
pub struct FxHasher {
    hash: u64,
}

const FX_SEED: u64 = 0x51_7c_c1_b7_27_22_0a_95;

impl FxHasher {
    fn add(&mut self, word: u64) {
        self.hash = (self.hash.rotate_left(5) ^ word).wrapping_mul(FX_SEED);
    }
}

impl std::hash::Hasher for FxHasher {
    fn write(&mut self, mut bytes: &[u8]) {
        while bytes.len() >= 8 {
            self.add(u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")));
            bytes = &bytes[8..];
        }
        if bytes.len() >= 4 {
            self.add(u64::from(u32::from_le_bytes(bytes[..4].try_into().expect("4 bytes"))));
            bytes = &bytes[4..];
        }
        for &b in bytes {
            self.add(u64::from(b));
        }
    }
    fn write_u8(&mut self, i: u8) {
        self.add(u64::from(i));
    }
    fn write_u32(&mut self, i: u32) {
        self.add(u64::from(i));
    }
    fn write_u64(&mut self, i: u64) {
        self.add(i);
    }
    fn write_usize(&mut self, i: usize) {
        self.add(i as u64);
    }
    fn finish(&self) -> u64 {
        self.hash
    }
}

/// Builds [`FxHasher`]s.
pub type FastHash = std::hash::BuildHasherDefault<FxHasher>;

/// A map from names, as used by [`ModuleSymbols`].
pub type NameMap<V> = HashMap<String, V, FastHash>;
