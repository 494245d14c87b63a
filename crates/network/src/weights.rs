//! Consistency-based edge weights: the 3-cycles of the map graph and the
//! inconsistency of each edge (docs/method.md §12).
//!
//! A 3-cycle `(x, y, z)` composes the functional maps around it,
//! `G(x←y) G(y←z) G(z←x)`, where `G(u←v) : F(v) → F(u)` is `C_e` for an
//! edge `e = u → v` and `C_eᵀ` for `e = v → u` (near-isometric maps are
//! close to orthogonal); its cost is `‖G G G − I‖_F / √k`. An edge's
//! inconsistency is the median cost of the cycles through it: a failed map
//! makes most of its cycles inconsistent, a correct one only those that
//! also hold a failed map. Weights are `exp(−(x/σ)²/2)` with σ the median
//! inconsistency (Consistent ZoomOut's normalisation), 1 for an edge in no
//! cycle. [`residual_weights`] is the same kernel on the residuals of the
//! latent basis (iteratively reweighted least squares).

use std::collections::{BTreeMap, BTreeSet};

use faer::Mat;

use crate::linalg::{frob, mul};

/// The undirected 3-cycles of the graph of `edges`, each as its three nodes ascending.
pub fn three_cycles(n: usize, edges: &[(usize, usize)]) -> Vec<[usize; 3]> {
    let mut adj: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
    for &(a, b) in edges {
        if a != b && a < n && b < n {
            adj[a].insert(b);
            adj[b].insert(a);
        }
    }
    let mut cycles = Vec::new();
    for u in 0..n {
        for &v in adj[u].range(u + 1..) {
            for &w in adj[v].range(v + 1..) {
                if adj[u].contains(&w) {
                    cycles.push([u, v, w]);
                }
            }
        }
    }
    cycles
}

/// The cost of every 3-cycle (module docs) and, per edge, the indices of the cycles through it.
pub fn cycle_costs(
    n: usize,
    edges: &[(usize, usize)],
    fmaps: &[Mat<f64>],
) -> (Vec<[usize; 3]>, Vec<f64>, Vec<Vec<usize>>) {
    let cycles = three_cycles(n, edges);
    // The first edge of each ordered pair, either direction.
    let mut lookup: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    for (e, &(a, b)) in edges.iter().enumerate() {
        lookup.entry((a, b)).or_insert(e);
    }
    let hop = |u: usize, v: usize| -> Option<Mat<f64>> {
        if let Some(&e) = lookup.get(&(u, v)) {
            Some(fmaps[e].clone())
        } else {
            lookup.get(&(v, u)).map(|&e| fmaps[e].transpose().to_owned())
        }
    };
    let mut costs = Vec::with_capacity(cycles.len());
    let mut through: Vec<Vec<usize>> = vec![Vec::new(); edges.len()];
    for (t, &[x, y, z]) in cycles.iter().enumerate() {
        let (Some(xy), Some(yz), Some(zx)) = (hop(x, y), hop(y, z), hop(z, x)) else {
            costs.push(f64::NAN);
            continue;
        };
        let k = xy.nrows();
        let mut g = mul(mul(xy.as_ref(), yz.as_ref()).as_ref(), zx.as_ref());
        for i in 0..k {
            g[(i, i)] -= 1.0;
        }
        costs.push(frob(g.as_ref()) / (k as f64).sqrt());
        for (e, &(a, b)) in edges.iter().enumerate() {
            let (p, q) = (a.min(b), a.max(b));
            if (p == x && q == y) || (p == y && q == z) || (p == x && q == z) {
                through[e].push(t);
            }
        }
    }
    (cycles, costs, through)
}

/// The median of a non-empty slice (mean of the middle two for an even count).
pub fn median(values: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let h = v.len() / 2;
    Some(if v.len() % 2 == 1 { v[h] } else { 0.5 * (v[h - 1] + v[h]) })
}

/// Smallest σ of the weight kernels (residuals and costs are relative).
const MIN_SCALE: f64 = 1e-3;

/// Smallest weight of an edge with a finite cost: an outvoted edge counts for
/// nothing next to its member's other edges, but a member's only edge still
/// ties it to the graph (a weight that underflowed to 0 would disconnect it).
pub const MIN_WEIGHT: f64 = 1e-6;

/// Per-edge inconsistency (median cost of its cycles; `None` in no cycle) and the weights.
pub fn cycle_weights(n: usize, edges: &[(usize, usize)], fmaps: &[Mat<f64>]) -> (Vec<Option<f64>>, Vec<f64>) {
    let (_, costs, through) = cycle_costs(n, edges, fmaps);
    let x: Vec<Option<f64>> =
        through.iter().map(|ts| median(&ts.iter().map(|&t| costs[t]).collect::<Vec<_>>())).collect();
    let present: Vec<f64> = x.iter().flatten().copied().collect();
    let sigma = median(&present).unwrap_or(1.0).max(MIN_SCALE);
    let w = x.iter().map(|v| v.map_or(1.0, |v| (-(v / sigma).powi(2) / 2.0).exp().max(MIN_WEIGHT))).collect();
    (x, w)
}

/// Weights `max(exp(−(r/σ)²/2), MIN_WEIGHT)` of residuals `r`, σ = max(median r, 1e-3)
/// (0 for a non-finite residual).
pub fn residual_weights(residuals: &[f64]) -> Vec<f64> {
    let sigma = median(residuals).unwrap_or(1.0).max(MIN_SCALE);
    residuals
        .iter()
        .map(|r| if r.is_finite() { (-(r / sigma).powi(2) / 2.0).exp().max(MIN_WEIGHT) } else { 0.0 })
        .collect()
}

/// Least weight of the edges that tie the graph together ([`attach`]).
pub const MIN_ATTACHMENT: f64 = 0.25;

/// Raises every edge of a maximum-weight spanning tree of the graph to at
/// least [`MIN_ATTACHMENT`], so that the edges weighing that much connect
/// every member. A member — or a group of members, strongly tied among
/// themselves — held to the rest only by near-zero weights is nearly free
/// in the block matrix: k functions of its own would cost almost nothing
/// and take the place of the latent functions common to all among the
/// smallest eigenvectors. The spanning tree raises, for every such cut, the
/// edge across it that the vote disliked least (for a single member: its
/// best edge). Kruskal's algorithm on the weights, heaviest first (ties by
/// edge index); edges that would close a cycle, and self-loops, are left alone.
pub fn attach(n: usize, edges: &[(usize, usize)], weights: &mut [f64]) {
    let mut order: Vec<usize> = (0..edges.len()).filter(|&e| weights[e].is_finite()).collect();
    order.sort_by(|&x, &y| weights[y].total_cmp(&weights[x]).then(x.cmp(&y)));
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for e in order {
        let (a, b) = edges[e];
        if a >= n || b >= n {
            continue;
        }
        let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
        if ra == rb {
            continue;
        }
        parent[ra] = rb;
        if weights[e] < MIN_ATTACHMENT {
            weights[e] = MIN_ATTACHMENT;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_with_one_diagonal_has_two_triangles() {
        let edges = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)];
        assert_eq!(three_cycles(4, &edges), vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn a_flipped_edge_is_the_inconsistent_one() {
        // Four members, all pairs, maps are ±1 (k = 1): the edge 0 -> 1 is flipped.
        let edges: Vec<(usize, usize)> = vec![(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
        let fmaps: Vec<Mat<f64>> =
            edges.iter().map(|&e| Mat::from_fn(1, 1, |_, _| if e == (0, 1) { -1.0 } else { 1.0 })).collect();
        let (x, w) = cycle_weights(4, &edges, &fmaps);
        // Edge 0-1 lies in two cycles, both broken (cost 2); every other edge in one broken of two.
        assert_eq!(x[0], Some(2.0));
        assert!(w[0] < 0.2 && w[1..].iter().all(|&v| v > w[0]), "{w:?}");
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        // A residual far above the others is outvoted but keeps its edge in the graph.
        let w = residual_weights(&[0.01, 0.01, 0.01, 10.0]);
        assert!(w[3] == MIN_WEIGHT && w[0] > 0.5, "{w:?}");
    }

    #[test]
    fn a_member_held_by_outvoted_edges_keeps_its_best_one() {
        // Member 3 hangs on two outvoted edges; members 0-2 form a good triangle.
        let edges = [(0, 1), (1, 2), (2, 0), (3, 0), (3, 1)];
        let mut w = vec![1.0, 0.9, 0.8, 1e-6, 1e-3];
        attach(4, &edges, &mut w);
        assert_eq!(w, vec![1.0, 0.9, 0.8, 1e-6, MIN_ATTACHMENT]);
        // A member with a good edge is left alone.
        let mut w = vec![1.0, 0.9, 0.8, 1e-6, 0.6];
        attach(4, &edges, &mut w);
        assert_eq!(w, vec![1.0, 0.9, 0.8, 1e-6, 0.6]);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
    }

    #[test]
    fn a_group_held_by_outvoted_edges_keeps_its_best_tie() {
        // Two good triangles {0, 1, 2} and {3, 4, 5}; every edge between them
        // is outvoted. Each member has a good edge, so only a tie across the
        // cut can keep the groups together: the best of the three.
        let edges = [(0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3), (3, 0), (4, 1), (5, 2)];
        let mut w = vec![1.0, 0.9, 0.8, 1.0, 0.9, 0.8, 1e-6, 1e-2, 1e-3];
        attach(6, &edges, &mut w);
        assert_eq!(w, vec![1.0, 0.9, 0.8, 1.0, 0.9, 0.8, 1e-6, MIN_ATTACHMENT, 1e-3]);
        // Already tied: nothing changes.
        let mut w = vec![1.0, 0.9, 0.8, 1.0, 0.9, 0.8, 1e-6, 0.5, 1e-3];
        attach(6, &edges, &mut w);
        assert_eq!(w, vec![1.0, 0.9, 0.8, 1.0, 0.9, 0.8, 1e-6, 0.5, 1e-3]);
    }
}
