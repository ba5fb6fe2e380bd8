//! Definitions in dependency order, found on an explicit stack. The checker (types and
//! constant values) and the interpreter (attr and const values) both compute every
//! definition after the ones it names, so that reading one later recurses at most one
//! definition deep: a chain of 8 000 consts must not overflow the stack. Both use this
//! one walk, so they agree on where a cycle closes.

/// The result of [`post_order`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ordered<N> {
    /// Every node reached from the roots, each after the nodes it depends on (those not
    /// on a cycle through it).
    pub order: Vec<N>,
    /// The nodes where a cycle closes (a dependency met while it was still on the
    /// stack), each once, in the order met. Marking them in progress before computing
    /// the others reports a cycle exactly where the on-demand recursion would.
    pub heads: Vec<N>,
}

/// The iterative post-order of the graph given by `deps` from `roots`. `index` maps a
/// node to a distinct number below `len`; a root already reached is skipped.
pub fn post_order<N: Copy>(
    roots: impl IntoIterator<Item = N>,
    len: usize,
    index: impl Fn(N) -> usize,
    mut deps: impl FnMut(N) -> Vec<N>,
) -> Ordered<N> {
    #[derive(Clone, Copy, PartialEq, Eq)]
    enum Mark {
        New,
        OnStack,
        Done,
    }
    let mut mark = vec![Mark::New; len];
    let mut is_head = vec![false; len];
    let mut out = Ordered { order: Vec::new(), heads: Vec::new() };
    for root in roots {
        if mark[index(root)] != Mark::New {
            continue;
        }
        mark[index(root)] = Mark::OnStack;
        // (node, what it names, how many of those are done)
        let mut stack = vec![(root, deps(root), 0usize)];
        while let Some((node, names, next)) = stack.last_mut() {
            if let Some(&d) = names.get(*next) {
                *next += 1;
                match mark[index(d)] {
                    Mark::New => {
                        mark[index(d)] = Mark::OnStack;
                        let names = deps(d);
                        stack.push((d, names, 0));
                    }
                    Mark::OnStack if !is_head[index(d)] => {
                        is_head[index(d)] = true;
                        out.heads.push(d);
                    }
                    Mark::OnStack | Mark::Done => {}
                }
            } else {
                let node = *node;
                mark[index(node)] = Mark::Done;
                out.order.push(node);
                stack.pop();
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walk(edges: &[&[usize]]) -> Ordered<usize> {
        post_order(0..edges.len(), edges.len(), |n| n, |n| edges[n].to_vec())
    }

    #[test]
    fn dependencies_come_first() {
        // 0 reads 1 and 2, 1 reads 2.
        let o = walk(&[&[1, 2], &[2], &[]]);
        assert_eq!(o.order, vec![2, 1, 0]);
        assert!(o.heads.is_empty());
    }

    #[test]
    fn a_cycle_has_one_head() {
        // 0 → 1 → 2 → 0, and 3 → 0.
        let o = walk(&[&[1], &[2], &[0], &[0]]);
        assert_eq!(o.order, vec![2, 1, 0, 3]);
        assert_eq!(o.heads, vec![0]);
        let self_loop = walk(&[&[0, 0]]);
        assert_eq!(self_loop.heads, vec![0]);
    }

    #[test]
    fn a_long_chain_does_not_recurse() {
        let n = 100_000;
        let o = post_order(0..n, n, |i| i, |i| if i + 1 < n { vec![i + 1] } else { vec![] });
        assert_eq!(o.order.first(), Some(&(n - 1)));
        assert_eq!(o.order.len(), n);
    }
}
