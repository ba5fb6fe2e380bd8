//! Split layout: where each piece of a `split` goes along its axis. Absolute and
//! relative sizes are fixed; floating (`~w`) sizes share what is left in proportion
//! to their weights; a repeat group `{ … }*` is repeated as often as fits
//! (`round(R / nominal)` times, at least once, when it holds a floating size, so it
//! stretches to fill exactly; `floor(R / length)` times when all its sizes are fixed).
//! If the fixed sizes overflow the length, floating sizes get nothing and pieces past
//! the end are cut off or dropped (CGA's behaviour), and the caller warns.

/// A size in a split, already evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Size {
    /// Metres (relative sizes are converted to metres before layout).
    Fixed(f64),
    /// A floating weight.
    Float(f64),
}

/// An item of a split: a sized entry (its index) or a repeat group.
#[cfg(test)]
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// Entry index and size.
    Leaf(usize, Size),
    /// A repeat group of leaves (nested groups are expanded once).
    Group(Vec<Item>),
}

/// One laid-out piece.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    /// Which entry it instantiates.
    pub entry: usize,
    /// Start along the axis (metres from the scope origin).
    pub start: f64,
    /// Length along the axis.
    pub len: f64,
}

/// The result of a layout.
#[cfg(test)]
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Layout {
    /// Pieces in order.
    pub pieces: Vec<Piece>,
    /// True when the fixed sizes did not fit.
    pub overflow: bool,
}

/// A sized entry of a split in flat form: the items of [`layout`] with each repeat group's
/// leaves (nested groups expanded once) marked by the group's number, so a split lays
/// itself out without a vector per group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leaf {
    /// Which entry it instantiates.
    pub entry: usize,
    /// Its size.
    pub size: Size,
    /// 0 for an entry outside any repeat group; else the number (from 1) of the top-level
    /// group it belongs to.
    pub group: u32,
}

#[cfg(test)]
fn flatten(items: &[Item], group: u32, next: &mut u32, out: &mut Vec<Leaf>) {
    for it in items {
        match it {
            Item::Leaf(entry, size) => out.push(Leaf { entry: *entry, size: *size, group }),
            Item::Group(inner) => {
                let g = if group == 0 {
                    *next += 1;
                    *next
                } else {
                    group
                };
                flatten(inner, g, next, out);
            }
        }
    }
}

/// Most pieces a single split may make (a guard against `{ 0.0001: A }*` over a kilometre).
pub const MAX_PIECES: usize = 1_000_000;

/// Lays out `items` along a length `len`.
#[cfg(test)]
pub fn layout(len: f64, items: &[Item]) -> Layout {
    let mut leaves = Vec::new();
    flatten(items, 0, &mut 0, &mut leaves);
    let groups = items.iter().filter(|it| matches!(it, Item::Group(_))).count();
    let mut pieces = Vec::new();
    let overflow = layout_into(len, &leaves, groups, &mut Vec::new(), &mut pieces);
    Layout { pieces, overflow }
}

fn fixed_of(s: Size) -> f64 {
    if let Size::Fixed(f) = s {
        f
    } else {
        0.0
    }
}

fn float_of(s: Size) -> f64 {
    if let Size::Float(w) = s {
        w
    } else {
        0.0
    }
}

/// The entries and sizes of a layout in order, the repeat groups repeated (at most
/// [`MAX_PIECES`]).
fn sequence(len: f64, leaves: &[Leaf], groups: usize, seq: &mut Vec<(usize, Size)>) {
    let mut fixed_out = 0.0;
    for l in leaves.iter().filter(|l| l.group == 0) {
        if let Size::Fixed(f) = l.size {
            fixed_out += f;
        }
    }
    let per_group = if groups > 0 { ((len - fixed_out) / groups as f64).max(0.0) } else { 0.0 };
    let mut i = 0;
    while i < leaves.len() {
        let g = leaves[i].group;
        if g == 0 {
            seq.push((leaves[i].entry, leaves[i].size));
            i += 1;
        } else {
            let run = leaves[i..].iter().take_while(|l| l.group == g).count();
            let body = &leaves[i..i + run];
            i += run;
            let fixed: f64 = body.iter().map(|l| fixed_of(l.size)).sum();
            let float: f64 = body.iter().map(|l| float_of(l.size)).sum();
            let n = if float > 0.0 {
                ((per_group / (fixed + float)).round() as usize).max(1)
            } else if fixed > 0.0 {
                ((per_group + 1e-9 * len.max(1.0)) / fixed).floor() as usize
            } else {
                1
            };
            let n = n.min(MAX_PIECES / body.len().max(1));
            for _ in 0..n {
                seq.extend(body.iter().map(|l| (l.entry, l.size)));
            }
        }
        if seq.len() > MAX_PIECES {
            seq.truncate(MAX_PIECES);
            break;
        }
    }
}

/// [`layout`] over flat leaves (`groups`: how many top-level repeat groups there are,
/// empty ones too) into reused buffers: `pieces` gets the pieces, `seq` is scratch.
/// Returns true when the fixed sizes did not fit.
pub fn layout_into(
    len: f64,
    leaves: &[Leaf],
    groups: usize,
    seq: &mut Vec<(usize, Size)>,
    pieces: &mut Vec<Piece>,
) -> bool {
    let len = len.max(0.0);
    seq.clear();
    pieces.clear();
    sequence(len, leaves, groups, seq);
    let fixed: f64 = seq.iter().map(|(_, s)| fixed_of(*s)).sum();
    let weights: f64 = seq.iter().map(|(_, s)| float_of(*s)).sum();
    let spare = len - fixed;
    let overflow = spare < -1e-6 * len.max(1.0);
    let unit = if overflow || weights <= 0.0 { 0.0 } else { spare / weights };
    pieces.reserve(seq.len());
    let mut at = 0.0;
    for &(entry, s) in seq.iter() {
        let want = match s {
            Size::Fixed(f) => f,
            Size::Float(w) => w * unit,
        };
        if overflow {
            if at >= len - 1e-9 {
                break;
            }
            let l = want.min(len - at);
            pieces.push(Piece { entry, start: at, len: l });
            at += l;
        } else {
            pieces.push(Piece { entry, start: at, len: want });
            at += want;
        }
    }
    // Floating sizes fill exactly: put any rounding error on the last piece.
    if !overflow && weights > 0.0 {
        if let Some(last) = pieces.last_mut() {
            last.len = (len - last.start).max(0.0);
        }
    }
    overflow
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lens(l: &Layout) -> Vec<f64> {
        l.pieces.iter().map(|p| (p.len * 1000.0).round() / 1000.0).collect()
    }

    #[test]
    fn fixed_and_floating() {
        let l = layout(
            10.0,
            &[Item::Leaf(0, Size::Fixed(2.0)), Item::Leaf(1, Size::Float(1.0)), Item::Leaf(2, Size::Fixed(2.5))],
        );
        assert_eq!(lens(&l), vec![2.0, 5.5, 2.5]);
        assert!(!l.overflow);
    }

    #[test]
    fn floating_repeat_stretches_to_fill() {
        // { ~3: A }* over 10 m: round(10 / 3) = 3 pieces of 3.333 m.
        let l = layout(10.0, &[Item::Group(vec![Item::Leaf(0, Size::Float(3.0))])]);
        assert_eq!(l.pieces.len(), 3);
        let total: f64 = l.pieces.iter().map(|p| p.len).sum();
        assert!((total - 10.0).abs() < 1e-9);
        // At least once, even when the nominal size is larger than the space.
        let l = layout(1.0, &[Item::Group(vec![Item::Leaf(0, Size::Float(3.0))])]);
        assert_eq!(l.pieces.len(), 1);
        assert!((l.pieces[0].len - 1.0).abs() < 1e-12);
    }

    #[test]
    fn mixed_repeat_with_outer_float() {
        // { ~1: Gap | { 0.4: Col | ~2: Gap }* } over 10 m: 4 repetitions, everything tiles.
        let l = layout(
            10.0,
            &[
                Item::Leaf(0, Size::Float(1.0)),
                Item::Group(vec![Item::Leaf(1, Size::Fixed(0.4)), Item::Leaf(2, Size::Float(2.0))]),
            ],
        );
        assert_eq!(l.pieces.len(), 9);
        assert_eq!(l.pieces.iter().filter(|p| p.entry == 1).count(), 4);
        let mut at = 0.0;
        for p in &l.pieces {
            assert!((p.start - at).abs() < 1e-9);
            at += p.len;
        }
        assert!((at - 10.0).abs() < 1e-9);
    }

    #[test]
    fn fixed_repeat_fits_whole_copies() {
        let l = layout(7.0, &[Item::Group(vec![Item::Leaf(0, Size::Fixed(2.0))])]);
        assert_eq!(lens(&l), vec![2.0, 2.0, 2.0]);
    }

    #[test]
    fn adjacent_and_nested_groups_repeat_apart() {
        // { 1: A }* { ~1: B | { 0.5: C }* }* over 8 m: two groups of 4 m each; the nested
        // group is expanded once into the second, which repeats round(4 / 1.5) = 3 times.
        let l = layout(
            8.0,
            &[
                Item::Group(vec![Item::Leaf(0, Size::Fixed(1.0))]),
                Item::Group(vec![Item::Leaf(1, Size::Float(1.0)), Item::Group(vec![Item::Leaf(2, Size::Fixed(0.5))])]),
            ],
        );
        let entries: Vec<usize> = l.pieces.iter().map(|p| p.entry).collect();
        assert_eq!(entries, vec![0, 0, 0, 0, 1, 2, 1, 2, 1, 2]);
        assert!((l.pieces.iter().map(|p| p.len).sum::<f64>() - 8.0).abs() < 1e-9);
    }

    #[test]
    fn an_empty_group_still_takes_its_share() {
        // Two groups share 10 m: the empty one makes nothing, the other fits 5 whole metres.
        let l = layout(10.0, &[Item::Group(vec![]), Item::Group(vec![Item::Leaf(0, Size::Fixed(1.0))])]);
        assert_eq!(lens(&l), vec![1.0; 5]);
    }

    #[test]
    fn overflow_cuts_and_drops() {
        let l = layout(
            5.0,
            &[
                Item::Leaf(0, Size::Fixed(3.0)),
                Item::Leaf(1, Size::Float(1.0)),
                Item::Leaf(2, Size::Fixed(3.0)),
                Item::Leaf(3, Size::Fixed(1.0)),
            ],
        );
        assert!(l.overflow);
        assert_eq!(lens(&l), vec![3.0, 0.0, 2.0]);
    }
}
