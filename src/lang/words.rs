//! The bare words an operation takes as its first argument (`split(x)`, `comp(f)`,
//! `center(xz)`), as typed values. The compiler turns the word into a [`Word`] once; the
//! interpreter matches on the enum, never on the text, so an unknown word cannot fall
//! through to a default.

use super::ops::Op;

/// The axis of `split` and `repeat`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// Along the scope's x.
    X,
    /// Along the scope's y.
    Y,
    /// Along the scope's z.
    Z,
    /// Wedges about the scope's vertical centre axis.
    Angle,
}

impl Axis {
    /// The scope axis, 0 to 2, or `None` for [`Axis::Angle`].
    pub fn index(self) -> Option<usize> {
        match self {
            Axis::X => Some(0),
            Axis::Y => Some(1),
            Axis::Z => Some(2),
            Axis::Angle => None,
        }
    }
}

/// What `comp` takes apart into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CompKind {
    /// `comp(f)`: faces.
    Faces,
    /// `comp(e)`: edges.
    Edges,
    /// `comp(v)`: vertices.
    Vertices,
}

/// A bare first argument, resolved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Word {
    /// `split(x)`, `repeat(angle, …)`.
    Axis(Axis),
    /// `center(xz)`, `mirror(x)`: a set of the scope's axes (x, y, z).
    Axes([bool; 3]),
    /// `comp(f)`.
    Comp(CompKind),
}

impl Word {
    /// The word `name` as the first argument of `op`, if `op` takes it.
    pub fn parse(op: Op, name: &str) -> Option<Word> {
        if !op.words()?.contains(&name) {
            return None;
        }
        Some(match op {
            Op::Split | Op::Repeat => Word::Axis(match name {
                "x" => Axis::X,
                "y" => Axis::Y,
                "z" => Axis::Z,
                _ => Axis::Angle,
            }),
            Op::Comp => Word::Comp(match name {
                "f" => CompKind::Faces,
                "e" => CompKind::Edges,
                _ => CompKind::Vertices,
            }),
            Op::Center | Op::Mirror | Op::UvProject => {
                Word::Axes([name.contains('x'), name.contains('y'), name.contains('z')])
            }
            _ => return None,
        })
    }

    /// The word as written (for messages and for `print`).
    pub fn name(self) -> &'static str {
        match self {
            Word::Axis(Axis::X) => "x",
            Word::Axis(Axis::Y) => "y",
            Word::Axis(Axis::Z) => "z",
            Word::Axis(Axis::Angle) => "angle",
            Word::Comp(CompKind::Faces) => "f",
            Word::Comp(CompKind::Edges) => "e",
            Word::Comp(CompKind::Vertices) => "v",
            Word::Axes(axes) => {
                const NAMES: [&str; 8] = ["", "x", "y", "xy", "z", "xz", "yz", "xyz"];
                NAMES[(axes[0] as usize) | ((axes[1] as usize) << 1) | ((axes[2] as usize) << 2)]
            }
        }
    }
}

/// The name before `:` in a `comp` or `offset` entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Selector {
    All,
    Top,
    Bottom,
    Side,
    Front,
    Back,
    Left,
    Right,
    /// `offset`'s inset polygon.
    Inside,
    /// `offset`'s ring between the outline and the inset.
    Border,
    /// `setback`'s polygon inside the strips.
    Remainder,
}

/// Every selector by name.
pub const SELECTORS: &[(&str, Selector)] = &[
    ("all", Selector::All),
    ("top", Selector::Top),
    ("bottom", Selector::Bottom),
    ("side", Selector::Side),
    ("front", Selector::Front),
    ("back", Selector::Back),
    ("left", Selector::Left),
    ("right", Selector::Right),
    ("inside", Selector::Inside),
    ("border", Selector::Border),
    ("remainder", Selector::Remainder),
];

impl Selector {
    /// The selector called `name`.
    pub fn from_name(name: &str) -> Option<Selector> {
        SELECTORS.iter().find(|s| s.0 == name).map(|s| s.1)
    }

    /// The selector as written.
    pub fn name(self) -> &'static str {
        SELECTORS.iter().find(|s| s.1 == self).map_or("", |s| s.0)
    }

    /// True for the sides of a face (`comp(f)`); `offset`'s parts are not.
    pub fn is_face(self) -> bool {
        !matches!(self, Selector::Inside | Selector::Border | Selector::Remainder)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lang::ops::OPS;

    /// Every word of the table parses, and prints back as written.
    #[test]
    fn every_word_round_trips() {
        for s in OPS {
            for w in s.words.unwrap_or(&[]) {
                let word = Word::parse(s.op, w).unwrap_or_else(|| panic!("{}({w})", s.name));
                assert_eq!(word.name(), *w);
            }
        }
        assert_eq!(Word::parse(Op::Split, "xy"), None);
        for s in OPS {
            for sel in s.selectors {
                let parsed = Selector::from_name(sel).unwrap_or_else(|| panic!("{}: {sel}", s.name));
                assert_eq!(parsed.name(), *sel);
                let sided = s.op == Op::Comp || (s.op == Op::Setback && *sel != "remainder");
                assert_eq!(parsed.is_face(), sided || *sel == "all", "{sel}");
            }
        }
        assert_eq!(Word::parse(Op::Extrude, "x"), None);
    }
}
