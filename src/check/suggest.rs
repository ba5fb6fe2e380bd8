//! "Did you mean" over many names at once. [`crate::diag::nearest`] compares a name with
//! every candidate, which is right for one error but quadratic when every terminal of a
//! large file is compared with every rule. [`NameIndex`] puts the candidates in a trie and
//! walks it with one row of the edit-distance table per node, pruning a branch as soon as
//! its row exceeds the limit, so a query visits only the prefixes within reach.

use super::HashMap;

/// Names longer than this are never compared (a guard against pathological input; no
/// typo suggestion is worth a table that wide).
const MAX_LEN: usize = 64;

struct Node {
    children: Vec<(char, u32)>,
    /// The original spellings that end here (several when they differ only in case).
    words: Vec<u32>,
    /// The shortest and longest word (in characters from the root) in this subtree: a
    /// branch whose words are all much longer or shorter than the query is cut early.
    min_len: u32,
    max_len: u32,
}

impl Default for Node {
    fn default() -> Node {
        Node { children: Vec::new(), words: Vec::new(), min_len: u32::MAX, max_len: 0 }
    }
}

/// A set of names to suggest from, compared case-insensitively like [`crate::diag::nearest`].
pub(crate) struct NameIndex<'a> {
    names: Vec<&'a str>,
    nodes: Vec<Node>,
    /// Scratch space reused by every query: the lowered query, the table rows, the path.
    query: Vec<char>,
    rows: Vec<usize>,
    stack: Vec<(u32, usize, usize)>,
}

impl<'a> NameIndex<'a> {
    pub(crate) fn new(names: impl IntoIterator<Item = &'a str>) -> NameIndex<'a> {
        let mut index = NameIndex {
            names: Vec::new(),
            nodes: vec![Node::default()],
            query: Vec::new(),
            rows: Vec::new(),
            stack: Vec::new(),
        };
        let mut child: HashMap<(u32, char), u32> = HashMap::default();
        let mut parent: Vec<u32> = vec![0];
        let mut depth: Vec<u32> = vec![0];
        for name in names {
            if name.chars().count() > MAX_LEN {
                continue;
            }
            let mut node = 0u32;
            for c in name.chars().flat_map(char::to_lowercase) {
                node = match child.get(&(node, c)) {
                    Some(&n) => n,
                    None => {
                        let n = index.nodes.len() as u32;
                        index.nodes.push(Node::default());
                        parent.push(node);
                        depth.push(depth[node as usize] + 1);
                        index.nodes[node as usize].children.push((c, n));
                        child.insert((node, c), n);
                        n
                    }
                };
            }
            index.nodes[node as usize].words.push(index.names.len() as u32);
            index.names.push(name);
        }
        // Children are created after their parents, so one backward pass sees every
        // subtree complete before its parent.
        for i in (0..index.nodes.len()).rev() {
            if !index.nodes[i].words.is_empty() {
                let d = depth[i];
                let node = &mut index.nodes[i];
                node.min_len = node.min_len.min(d);
                node.max_len = node.max_len.max(d);
            }
            if i > 0 {
                let (lo, hi) = (index.nodes[i].min_len, index.nodes[i].max_len);
                let p = &mut index.nodes[parent[i] as usize];
                p.min_len = p.min_len.min(lo);
                p.max_len = p.max_len.max(hi);
            }
        }
        index
    }

    /// The name nearest to `query` within `limit` edits (not `query` itself); ties go to
    /// the alphabetically first, as in [`crate::diag::nearest`].
    pub(crate) fn nearest(&mut self, query: &str, limit: usize) -> Option<&'a str> {
        let mut q = std::mem::take(&mut self.query);
        let mut rows = std::mem::take(&mut self.rows);
        let mut stack = std::mem::take(&mut self.stack);
        q.clear();
        q.extend(query.chars().flat_map(char::to_lowercase));
        let found = self.search(query, &q, limit, &mut rows, &mut stack);
        self.query = q;
        self.rows = rows;
        self.stack = stack;
        found
    }

    fn search(
        &self,
        query: &str,
        q: &[char],
        limit: usize,
        rows: &mut Vec<usize>,
        stack: &mut Vec<(u32, usize, usize)>,
    ) -> Option<&'a str> {
        if q.len() > MAX_LEN {
            return None;
        }
        let n = q.len();
        let far = limit + 1;
        // rows[d] is the table row for the trie node at depth d on the current path; only
        // the band |i - j| <= limit is computed and read, so the rows need no clearing.
        let size = (n + 1) * (n + limit + 2);
        if rows.len() < size {
            rows.resize(size, far);
        }
        for (j, cell) in rows[..=n].iter_mut().enumerate() {
            *cell = j.min(far);
        }
        let mut best: Option<(usize, &'a str)> = None;
        let mut limit = limit;
        // (node, depth of its children, next child to visit)
        stack.clear();
        stack.push((0, 1, 0));
        while let Some(top) = stack.last_mut() {
            let (node, depth, next) = *top;
            let Some(&(c, child)) = self.nodes[node as usize].children.get(next) else {
                stack.pop();
                continue;
            };
            top.2 += 1;
            let (prev, cur) = rows.split_at_mut(depth * (n + 1));
            let prev = &prev[(depth - 1) * (n + 1)..];
            let cur = &mut cur[..n + 1];
            let lo = depth.saturating_sub(limit).max(1);
            let hi = (depth + limit).min(n);
            cur[0] = depth.min(far);
            if lo > 1 {
                cur[lo - 1] = far;
            }
            // A lower bound on the distance to any word below: the cell's cost plus the
            // difference between what is left of the query and of the word.
            let below = &self.nodes[child as usize];
            let (rest_min, rest_max) =
                ((below.min_len as usize).saturating_sub(depth), (below.max_len as usize).saturating_sub(depth));
            let gap = |left: usize| left.saturating_sub(rest_max) + rest_min.saturating_sub(left);
            let mut bound = cur[0] + gap(n);
            for j in lo..=hi {
                let sub = prev[j - 1] + usize::from(q[j - 1] != c);
                let v = sub.min(prev[j] + 1).min(cur[j - 1] + 1).min(far);
                cur[j] = v;
                bound = bound.min(v + gap(n - j));
            }
            if hi < n {
                cur[hi + 1] = far;
            }
            let d = match n {
                0 => cur[0],
                _ if lo <= n && n <= hi => cur[n],
                _ => far,
            };
            if d <= limit {
                for &w in &self.nodes[child as usize].words {
                    let name = self.names[w as usize];
                    if name == query {
                        continue;
                    }
                    let better = match best {
                        None => true,
                        Some((bd, bn)) => d < bd || (d == bd && name < bn),
                    };
                    if better {
                        best = Some((d, name));
                        // Nothing farther can win now; equals still can, alphabetically.
                        limit = d;
                    }
                }
            }
            if bound <= limit && depth < n + limit {
                stack.push((child, depth + 1, 0));
            }
        }
        best.map(|(_, name)| name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag;

    #[test]
    fn agrees_with_the_linear_search() {
        let names = ["Column", "column", "Colonnade", "Wall", "Walls", "Gap", "Roof", "Dome", "A", "B", "Ab"];
        let mut index = NameIndex::new(names);
        for q in ["Colum", "Columm", "colum", "Wal", "Wallz", "Gaps", "Rof", "Dom", "X", "Abc", "Column", "Zzzzzz", ""]
        {
            for max in 1..=3 {
                // diag::nearest's own limit: at most a third of the name, at least one edit.
                let limit = max.min((q.chars().count() / 3).max(1));
                assert_eq!(index.nearest(q, limit), diag::nearest(q, names, max), "{q} within {max}");
            }
        }
    }

    #[test]
    fn agrees_with_the_linear_search_on_random_names() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = move |m: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % m
        };
        let word = |next: &mut dyn FnMut(u64) -> u64| -> String {
            let len = 1 + next(7) as usize;
            (0..len).map(|_| (b'a' + next(3) as u8) as char).collect()
        };
        for _ in 0..200 {
            let names: Vec<String> = (0..1 + next(30)).map(|_| word(&mut next)).collect();
            let refs: Vec<&str> = names.iter().map(String::as_str).collect();
            let mut index = NameIndex::new(refs.iter().copied());
            for _ in 0..20 {
                let q = word(&mut next);
                for max in 1..=2 {
                    let limit = max.min((q.chars().count() / 3).max(1));
                    assert_eq!(
                        index.nearest(&q, limit),
                        diag::nearest(&q, refs.iter().copied(), max),
                        "{q} in {refs:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn finds_within_the_limit_only() {
        let mut index = NameIndex::new(["Column", "Wall"]);
        assert_eq!(index.nearest("Colum", 1), Some("Column"));
        assert_eq!(index.nearest("Colu", 1), None);
        assert_eq!(index.nearest("Colu", 2), Some("Column"));
        assert_eq!(index.nearest("Column", 2), None, "a name is not its own typo");
        assert_eq!(index.nearest("column", 1), Some("Column"), "case does not count");
    }
}
