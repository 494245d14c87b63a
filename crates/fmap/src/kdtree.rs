//! An exact nearest-neighbour k-d tree (Bentley 1975) over the rows of a
//! dense matrix, for any number of dimensions.
//!
//! Spectral and product embeddings have tens of coordinates but their rows lie
//! near a two-dimensional surface, so the tree prunes well when the queries lie
//! near the same surface; it splits each node at the median of its widest
//! coordinate (the widest over a strided subset of the node's points) and answers queries by depth-first branch and bound, the nearer
//! child first. A farther child is visited only when the box of the cells on
//! its path can hold a point nearer than the best so far: the squared distance
//! from the query to that box is kept incrementally, one coordinate offset per
//! split dimension (Arya & Mount 1993), which bounds much tighter than the
//! distance to the last splitting plane alone. Leaves are scanned with a
//! vectorised distance and the few points within a rounding slack of the best
//! are compared by the sum in coordinate order, ties to the smaller row index,
//! as in the exhaustive search: the two give the same answer.

use faer::MatRef;

/// Points per leaf.
const LEAF: usize = 16;

/// Points of a node whose coordinate ranges choose its split dimension (a
/// strided subset of a larger node: any split keeps the search exact, and the
/// widest range of a few dozen points is that of the node but for slivers).
const SPREAD_SAMPLES: usize = 32;

/// Relative slack of every comparison against the best distance so far: far
/// above the rounding of the vectorised distance (`(d + 2) ε` relative, so
/// about 2e-14 for a hundred dimensions) and of the cell bound (a float sum
/// updated along a path of a few dozen splits), so that rounding never drops
/// the point the exact comparison would pick.
const SLACK: f64 = 1e-9;

enum Node {
    Leaf { start: usize, end: usize },
    Split { dim: usize, value: f64, left: usize, right: usize },
}

/// A k-d tree over the rows of a matrix (row-major copy).
pub(crate) struct KdTree {
    dims: usize,
    /// Row-major coordinates, in tree order.
    coords: Vec<f64>,
    /// Original row index of every point in tree order.
    index: Vec<usize>,
    nodes: Vec<Node>,
}

/// Per-query state of a search: the smallest fast distance so far, the points
/// within [`SLACK`] of it, and the query's offset from the current cell in
/// every dimension.
struct Query<'q> {
    q: &'q [f64],
    best: f64,
    candidates: Vec<(f64, usize)>,
    offsets: Vec<f64>,
    visited: usize,
}

impl Query<'_> {
    /// Points or cells farther than this cannot hold the nearest point.
    fn bound(&self) -> f64 {
        self.best * (1.0 + SLACK)
    }
}

impl KdTree {
    /// Builds the tree over the rows of `points` (finite entries).
    pub(crate) fn new(points: MatRef<'_, f64>) -> Self {
        let (n, dims) = (points.nrows(), points.ncols());
        let mut rows = vec![0.0; n * dims];
        for d in 0..dims {
            for (i, v) in points.col(d).iter().enumerate() {
                rows[i * dims + d] = *v;
            }
        }
        let mut order: Vec<usize> = (0..n).collect();
        let mut nodes = Vec::new();
        let mut lo = vec![0.0; dims];
        let mut hi = vec![0.0; dims];
        build(&rows, dims, &mut order, 0, n, &mut nodes, (&mut lo, &mut hi));
        let mut coords = Vec::with_capacity(n * dims);
        for &r in &order {
            coords.extend_from_slice(&rows[r * dims..(r + 1) * dims]);
        }
        Self { dims, coords, index: order, nodes }
    }

    /// The original row index of the point nearest to `q` (`dims` entries).
    pub(crate) fn nearest(&self, q: &[f64]) -> usize {
        self.nearest_counted(q).0
    }

    /// [`KdTree::nearest`] and how many points the search compared with `q`.
    ///
    /// Leaves are scanned with a vectorised squared distance (eight partial
    /// sums); every point within a relative [`SLACK`] of the smallest such
    /// distance is kept, and the kept few are compared by the exact sum in
    /// coordinate order, ties to the smaller row index.
    pub(crate) fn nearest_counted(&self, q: &[f64]) -> (usize, usize) {
        let mut s = Query { q, best: f64::INFINITY, candidates: Vec::new(), offsets: vec![0.0; self.dims], visited: 0 };
        self.search(0, 0.0, &mut s);
        let bound = s.bound();
        let mut winner = (f64::INFINITY, usize::MAX);
        for &(fast, p) in &s.candidates {
            if fast > bound {
                continue;
            }
            let row = &self.coords[p * self.dims..(p + 1) * self.dims];
            let mut d = 0.0;
            for (a, b) in row.iter().zip(q) {
                let t = a - b;
                d += t * t;
            }
            let i = self.index[p];
            if d < winner.0 || (d == winner.0 && i < winner.1) {
                winner = (d, i);
            }
        }
        (winner.1, s.visited)
    }

    /// Number of points in the tree.
    pub(crate) fn len(&self) -> usize {
        self.index.len()
    }

    /// Visits `node`, whose cell is at squared distance `cell` from the query.
    fn search(&self, node: usize, cell: f64, s: &mut Query<'_>) {
        match self.nodes[node] {
            Node::Leaf { start, end } => {
                s.visited += end - start;
                for p in start..end {
                    let d = fast_distance(&self.coords[p * self.dims..(p + 1) * self.dims], s.q, s.bound());
                    if d <= s.bound() {
                        s.best = s.best.min(d);
                        s.candidates.push((d, p));
                    }
                }
                if s.candidates.len() > 64 {
                    let bound = s.bound();
                    s.candidates.retain(|c| c.0 <= bound);
                }
            }
            Node::Split { dim, value, left, right } => {
                let diff = s.q[dim] - value;
                let (near, far) = if diff <= 0.0 { (left, right) } else { (right, left) };
                self.search(near, cell, s);
                // The far cell: the query's offset in `dim` becomes `diff`.
                let old = s.offsets[dim];
                let far_cell = cell - old * old + diff * diff;
                if far_cell <= s.bound() {
                    s.offsets[dim] = diff;
                    self.search(far, far_cell, s);
                    s.offsets[dim] = old;
                }
            }
        }
    }
}

/// `Σ_c (a_c − b_c)²` in eight independent partial sums (vectorised), within
/// a relative `(d + 2) ε` of the sum in coordinate order; or, as soon as the
/// sum over the first coordinates exceeds `bound`, that partial sum (a lower
/// bound of the whole, which then cannot be a candidate).
fn fast_distance(a: &[f64], b: &[f64], bound: f64) -> f64 {
    let mut lanes = [0.0f64; 8];
    let (ac, bc) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ar, br) = (ac.remainder(), bc.remainder());
    for (x, y) in ac.zip(bc) {
        for l in 0..8 {
            let t = x[l] - y[l];
            lanes[l] += t * t;
        }
        let partial: f64 = lanes.iter().sum();
        if partial > bound {
            return partial;
        }
    }
    for (l, (x, y)) in ar.iter().zip(br).enumerate() {
        let t = x - y;
        lanes[l] += t * t;
    }
    lanes.iter().sum()
}

/// Builds the subtree over `order[start..end]` (indices of rows of the
/// row-major `rows`), returns its node index; `bounds` is scratch space.
fn build(
    rows: &[f64],
    dims: usize,
    order: &mut [usize],
    start: usize,
    end: usize,
    nodes: &mut Vec<Node>,
    bounds: (&mut [f64], &mut [f64]),
) -> usize {
    let id = nodes.len();
    if end - start <= LEAF {
        nodes.push(Node::Leaf { start, end });
        return id;
    }
    let (lo, hi) = bounds;
    lo.fill(f64::INFINITY);
    hi.fill(f64::NEG_INFINITY);
    let stride = ((end - start) / SPREAD_SAMPLES).max(1);
    for &r in order[start..end].iter().step_by(stride) {
        for ((v, l), h) in rows[r * dims..(r + 1) * dims].iter().zip(lo.iter_mut()).zip(hi.iter_mut()) {
            *l = l.min(*v);
            *h = h.max(*v);
        }
    }
    let mut dim = 0;
    let mut widest = -1.0;
    for d in 0..dims {
        if hi[d] - lo[d] > widest {
            widest = hi[d] - lo[d];
            dim = d;
        }
    }
    if widest <= 0.0 {
        nodes.push(Node::Leaf { start, end });
        return id;
    }
    let mid = start + (end - start) / 2;
    let at = |r: usize| rows[r * dims + dim];
    order[start..end].select_nth_unstable_by(mid - start, |&a, &b| at(a).total_cmp(&at(b)));
    let value = at(order[mid]);
    nodes.push(Node::Leaf { start, end }); // placeholder
    let left = build(rows, dims, order, start, mid, nodes, (&mut *lo, &mut *hi));
    let right = build(rows, dims, order, mid, end, nodes, (lo, hi));
    nodes[id] = Node::Split { dim, value, left, right };
    id
}

#[cfg(test)]
mod tests {
    use super::KdTree;
    use faer::Mat;

    /// Exhaustive search: the nearest row, ties to the smaller index.
    fn brute(points: &Mat<f64>, q: &[f64]) -> usize {
        let mut best = (f64::INFINITY, 0);
        for i in 0..points.nrows() {
            let d: f64 = q.iter().enumerate().map(|(c, v)| (points[(i, c)] - v).powi(2)).sum();
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }

    #[test]
    fn the_tree_finds_the_exhaustive_nearest_row() {
        // Points on a curved 2-D sheet in 12 dimensions plus a few duplicates,
        // from a deterministic generator.
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = 700;
        let uv: Vec<(f64, f64)> = (0..n).map(|_| (next(), next())).collect();
        let mut points = Mat::from_fn(n, 12, |i, c| {
            let (u, v) = uv[i];
            ((c + 1) as f64 * u).sin() + ((c as f64) * v).cos() * 0.5
        });
        for c in 0..12 {
            points[(n - 1, c)] = points[(3, c)];
        }
        let tree = KdTree::new(points.as_ref());
        for t in 0..300 {
            let q: Vec<f64> = if t < 20 {
                (0..12).map(|c| points[(t, c)]).collect()
            } else {
                (0..12).map(|_| 2.0 * next() - 0.5).collect()
            };
            assert_eq!(tree.nearest(&q), brute(&points, &q), "query {t}");
        }
    }
}
