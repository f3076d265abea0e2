//! Disjoint sets over `0..n` in a plain `parent` slice (`parent[i] == i` for a root): path
//! halving, and the smaller root wins a union, so the grouping and each group's root are
//! deterministic. Written here rather than taken from a crate: it is a dozen lines, and the
//! callers (the radar merge, the GNN associator's clusters) keep the slice in buffers they
//! reuse between calls.

/// The root of `x`'s set. `x` and every entry of `parent` must be `< parent.len()`.
pub fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// Joins the sets of `a` and `b`; the smaller root becomes the root of both.
pub fn union(parent: &mut [usize], a: usize, b: usize) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    parent[ra.max(rb)] = ra.min(rb);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smaller_root_wins_and_sets_stay_apart() {
        let mut p: Vec<usize> = (0..6).collect();
        union(&mut p, 4, 2);
        union(&mut p, 5, 4);
        union(&mut p, 1, 3);
        assert_eq!(
            (0..6).map(|i| find(&mut p, i)).collect::<Vec<_>>(),
            vec![0, 1, 2, 1, 2, 2]
        );
        union(&mut p, 3, 5);
        assert!((1..6).all(|i| find(&mut p, i) == 1));
        assert_eq!(find(&mut p, 0), 0);
    }
}
