//! The facts of the language that more than one phase needs, spelled once. The checker,
//! the compiler and the interpreter read these instead of keeping their own copies, so
//! `fnt check` and `fnt build` cannot disagree about them. Only plain data and pure
//! functions live here: nothing in `lang` knows about shapes, scopes or diagnostics.

pub(crate) mod builtins;
pub(crate) mod cga;
pub mod codes;
pub(crate) mod names;
pub mod ops;
pub(crate) mod order;
pub(crate) mod symbols;
pub(crate) mod words;

pub use builtins::{Builtin, Domain, Scalar};

#[cfg(test)]
mod tests {
    /// The names the checker accepts are the ones the geometry knows.
    #[test]
    fn dome_and_arch_names_are_the_geometrys() {
        let domes: Vec<&str> = crate::geom::dome::DomeProfile::ALL.iter().map(|p| p.name()).collect();
        assert_eq!(super::ops::DOME_PROFILES, domes.as_slice());
        let arches: Vec<&str> = crate::geom::arch::ArchKind::ALL.iter().map(|k| k.name()).collect();
        assert_eq!(super::ops::ARCH_KINDS, arches.as_slice());
        let cutters: Vec<&str> = super::names::CUTTERS.iter().map(|(n, _)| *n).collect();
        assert_eq!(super::ops::SUBTRACT_KINDS, cutters.as_slice());
    }

    /// Every word of the registry is in the language reference, so that a new entry cannot
    /// be added without a line of documentation.
    #[test]
    fn every_entry_is_documented() {
        let doc = include_str!("../../docs/language.md");
        let mut missing = Vec::new();
        for s in super::ops::OPS {
            if !doc.contains(&format!("`{}(", s.name)) && !doc.contains(&format!("(`{}`)", s.name)) {
                missing.push(format!("operation {}", s.name));
            }
        }
        let has_word = |w: &str| {
            doc.match_indices(w).any(|(i, _)| {
                let before = doc[..i].chars().next_back().is_none_or(|c| !c.is_alphanumeric() && c != '_');
                let after = doc[i + w.len()..].chars().next().is_none_or(|c| !c.is_alphanumeric() && c != '_');
                before && after
            })
        };
        for b in super::builtins::BUILTINS.iter().filter(|b| b.name != "approx" && b.name != "log") {
            if !has_word(b.name) {
                missing.push(format!("built-in {}", b.name));
            }
        }
        for (name, _) in super::names::SCOPE_FIELDS {
            if !doc.contains(&format!("scope.{name}")) {
                missing.push(format!("scope field {name}"));
            }
        }
        let words = super::names::BLOCK_NAMES.iter().map(|w| w.0);
        let words = words.chain(super::names::PREDICATE_NAMES.iter().map(|w| w.0));
        for w in words {
            if !has_word(w) {
                missing.push(format!("name {w}"));
            }
        }
        let quoted = super::names::BUILTIN_ASSETS
            .iter()
            .map(|a| a.0)
            .chain(super::ops::DOME_PROFILES.iter().copied())
            .chain(super::ops::ARCH_KINDS.iter().copied());
        for w in quoted {
            if !doc.contains(&format!("\"{w}\"")) {
                missing.push(format!("string {w:?}"));
            }
        }
        for m in super::ops::MATERIALS {
            if !doc.contains(m) {
                missing.push(format!("material {m}"));
            }
        }
        assert!(missing.is_empty(), "not in docs/language.md: {missing:?}");
    }

    /// The editors' grammar highlights every operation of the registry as one (its list
    /// is the alternation of names followed by `\\b(?=\\()`), and nothing else as one.
    #[test]
    fn the_editor_grammar_knows_every_operation() {
        let grammar = include_str!("../../editors/fnt.tmLanguage.json");
        let end = grammar.find(")\\\\b(?=\\\\()").expect("the operation alternation");
        let start = grammar[..end].rfind("|(").expect("its opening group") + 2;
        let listed: std::collections::BTreeSet<&str> = grammar[start..end].split('|').collect();
        let ops: std::collections::BTreeSet<&str> = super::ops::OPS.iter().map(|s| s.name).collect();
        let missing: Vec<_> = ops.difference(&listed).collect();
        let extra: Vec<_> = listed.difference(&ops).collect();
        assert!(
            missing.is_empty() && extra.is_empty(),
            "editors/fnt.tmLanguage.json: missing {missing:?}, not operations {extra:?}"
        );
    }
}
