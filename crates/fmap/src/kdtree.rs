//! An exact nearest-neighbour k-d tree (Bentley 1975) over the rows of a
//! dense matrix, for any number of dimensions.
//!
//! Spectral embeddings have tens of coordinates but their rows lie near a
//! two-dimensional surface, so the tree prunes well; it splits each node at
//! the median of its widest coordinate and answers queries by depth-first
//! branch and bound (the nearer child first, the farther one only when the
//! splitting plane is closer than the best distance so far). Ties go to the
//! smaller row index, as in the brute-force search.

use faer::MatRef;

/// Points per leaf.
const LEAF: usize = 16;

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

impl KdTree {
    /// Builds the tree over the rows of `points` (finite entries).
    pub(crate) fn new(points: MatRef<'_, f64>) -> Self {
        let (n, dims) = (points.nrows(), points.ncols());
        let mut rows: Vec<usize> = (0..n).collect();
        let mut nodes = Vec::new();
        build(points, &mut rows, 0, n, &mut nodes);
        let mut coords = Vec::with_capacity(n * dims);
        for &r in &rows {
            coords.extend((0..dims).map(|d| points[(r, d)]));
        }
        Self { dims, coords, index: rows, nodes }
    }

    /// The original row index of the point nearest to `q` (`dims` entries).
    pub(crate) fn nearest(&self, q: &[f64]) -> usize {
        let mut best = (f64::INFINITY, usize::MAX);
        self.search(0, q, &mut best);
        best.1
    }

    fn search(&self, node: usize, q: &[f64], best: &mut (f64, usize)) {
        match self.nodes[node] {
            Node::Leaf { start, end } => {
                for p in start..end {
                    let row = &self.coords[p * self.dims..(p + 1) * self.dims];
                    let mut d = 0.0;
                    for (a, b) in row.iter().zip(q) {
                        let t = a - b;
                        d += t * t;
                        if d > best.0 {
                            break;
                        }
                    }
                    let i = self.index[p];
                    if d < best.0 || (d == best.0 && i < best.1) {
                        *best = (d, i);
                    }
                }
            }
            Node::Split { dim, value, left, right } => {
                let diff = q[dim] - value;
                let (near, far) = if diff <= 0.0 { (left, right) } else { (right, left) };
                self.search(near, q, best);
                if diff * diff <= best.0 {
                    self.search(far, q, best);
                }
            }
        }
    }
}

/// Builds the subtree over `rows[start..end]`, returns its node index.
fn build(points: MatRef<'_, f64>, rows: &mut [usize], start: usize, end: usize, nodes: &mut Vec<Node>) -> usize {
    let id = nodes.len();
    if end - start <= LEAF {
        nodes.push(Node::Leaf { start, end });
        return id;
    }
    let mut dim = 0;
    let mut widest = -1.0;
    for d in 0..points.ncols() {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &r in &rows[start..end] {
            let v = points[(r, d)];
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if hi - lo > widest {
            widest = hi - lo;
            dim = d;
        }
    }
    if widest <= 0.0 {
        nodes.push(Node::Leaf { start, end });
        return id;
    }
    let mid = start + (end - start) / 2;
    rows[start..end].select_nth_unstable_by(mid - start, |&a, &b| points[(a, dim)].total_cmp(&points[(b, dim)]));
    let value = points[(rows[mid], dim)];
    nodes.push(Node::Leaf { start, end }); // placeholder
    let left = build(points, rows, start, mid, nodes);
    let right = build(points, rows, mid, end, nodes);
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
