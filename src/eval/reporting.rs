//! What `report(name, value)` collected, per name: count, sum, mean, min and max, as
//! CityEngine's reports panel shows them (`fnt build --report`, `fnt tree --report`,
//! `expect report("windows").count == 96`).
//!
//! Every `report` that ran counts, whatever became of its shape afterwards: a shape
//! removed by `NIL` or a copy in a `[ ]` branch keeps what it reported, as in CGA (whose
//! own example reports a window and then removes it with `NIL`). Values are summed in
//! the order of the tree's arena, which is the same for any thread count, so a sum is
//! byte-identical whether a tree was derived on one thread or eight.

use super::tree::ShapeTree;
use serde_json::{json, Value as Json};
use std::collections::BTreeMap;

/// The statistics of one report name.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stat {
    /// How many values were reported.
    pub count: u64,
    /// Their sum.
    pub sum: f64,
    /// The smallest.
    pub min: f64,
    /// The largest.
    pub max: f64,
}

impl Stat {
    fn one(v: f64) -> Stat {
        Stat { count: 1, sum: v, min: v, max: v }
    }

    fn add(&mut self, o: &Stat) {
        self.count += o.count;
        self.sum += o.sum;
        self.min = self.min.min(o.min);
        self.max = self.max.max(o.max);
    }

    /// `sum / count`.
    pub fn mean(&self) -> f64 {
        self.sum / self.count as f64
    }

    /// One statistic by name (`count`, `sum`, `mean`, `min`, `max`).
    pub fn part(&self, part: Part) -> f64 {
        match part {
            Part::Count => self.count as f64,
            Part::Sum => self.sum,
            Part::Mean => self.mean(),
            Part::Min => self.min,
            Part::Max => self.max,
        }
    }
}

pub use super::ir::{Part, PARTS};

/// Every report name with its statistics, sorted by name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Reports(pub BTreeMap<String, Stat>);

/// The reports of one tree. Values are taken in arena order of the nodes that reported
/// them (and in statement order within a node).
pub fn collect(tree: &ShapeTree) -> Reports {
    let mut order: Vec<usize> = (0..tree.reports.len()).collect();
    order.sort_by_key(|&i| tree.reports[i].node);
    let mut out: BTreeMap<String, Stat> = BTreeMap::new();
    for i in order {
        let r = &tree.reports[i];
        match out.get_mut(&*r.name) {
            Some(s) => s.add(&Stat::one(r.value)),
            None => {
                out.insert(r.name.to_string(), Stat::one(r.value));
            }
        }
    }
    Reports(out)
}

impl Reports {
    /// Adds another tree's reports (a lot's, with `--lots`): call in a fixed order.
    pub fn merge(&mut self, other: &Reports) {
        for (name, s) in &other.0 {
            match self.0.get_mut(name) {
                Some(t) => t.add(s),
                None => {
                    self.0.insert(name.clone(), *s);
                }
            }
        }
    }

    /// `{"name": {"count": …, "sum": …, "mean": …, "min": …, "max": …}, …}`, names sorted.
    pub fn to_json(&self) -> Json {
        let m: serde_json::Map<String, Json> = self
            .0
            .iter()
            .map(|(n, s)| {
                let v = json!({"count": s.count, "sum": s.sum, "mean": s.mean(), "min": s.min, "max": s.max});
                (n.clone(), v)
            })
            .collect();
        Json::Object(m)
    }

    /// [`Reports::to_json`] pretty-printed, with a final newline: the bytes of `--report`.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = serde_json::to_vec_pretty(&self.to_json()).unwrap_or_default();
        b.push(b'\n');
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::tree::Reported;

    #[test]
    fn stats_per_name_in_arena_order() {
        let mut t = ShapeTree::default();
        for (node, name, v) in [(3, "a", 2.0), (1, "a", 4.0), (2, "b", -1.0), (1, "a", 0.5)] {
            t.reports.push(Reported { node, name: name.into(), value: v });
        }
        let r = collect(&t);
        let a = r.0["a"];
        assert_eq!((a.count, a.sum, a.min, a.max), (3, 6.5, 0.5, 4.0));
        assert_eq!(r.0["b"].mean(), -1.0);
        let mut m = r.clone();
        m.merge(&r);
        assert_eq!(m.0["a"].count, 6);
        assert_eq!(m.0["a"].min, 0.5);
        let text = String::from_utf8(r.to_bytes()).unwrap();
        assert!(text.starts_with("{\n  \"a\": {\n    \"count\": 3,"), "{text}");
        assert!(text.ends_with("}\n"));
    }
}
