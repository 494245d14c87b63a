//! Point-to-point maps: recovery from a functional map by nearest neighbours
//! in the spectral embedding, and transport of functions along a point map.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use rayon::prelude::*;

use crate::basis::{a_b, basis, check_functions};
use crate::kdtree::KdTree;
use crate::{FmapError, FunctionalMap};
use modlat_laplace::Spectrum;

/// Dimensions up to which [`nearest_rows`] searches a k-d tree; above, the
/// blocked exhaustive search by matrix products.
const TREE_DIMS: usize = 8;

/// Queries per block of a search (one rayon task).
const BLOCK: usize = 128;

/// Points per tile of the exhaustive search (a tile of `POINT_TILE × BLOCK`
/// inner products, 1 MiB, stays in the core's cache).
const POINT_TILE: usize = 1024;

/// How [`nearest_rows_by`] searches. Every search is exact and gives the same
/// answer; they differ only in speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NearestSearch {
    /// What [`nearest_rows`] does: a k-d tree up to 8 dimensions; in more, the
    /// tree when a probe of 64 queries finds that it prunes well (the queries lie
    /// near the points' surface), the exhaustive search when it does not.
    Auto,
    /// A k-d tree in any number of dimensions: the fast choice when the
    /// queries lie near the points' surface (two aligned shapes in a product
    /// embedding of coordinates and spectral features), slow when they do not.
    Tree,
    /// The blocked exhaustive search by matrix products, whatever the dimension.
    Exhaustive,
}

/// For every row of `queries` (n × d), the index of the nearest row of
/// `points` (m × d) in Euclidean distance; ties go to the smaller index.
///
/// Exact, and the same for any number of threads. Distances are compared as
/// `Σ_c (q_c − p_c)²` summed in coordinate order, as a plain loop over the
/// points would. In up to 8 dimensions a k-d tree answers the
/// queries (the `kdtree` module). In more, the tree answers when a probe shows
/// that it prunes well (two aligned shapes in a product embedding); when it
/// does not (spectral embeddings of two shapes that do not lie on one surface,
/// where a tree visits most leaves), an exhaustive search by matrix products:
/// for a block of queries and a tile of points `‖p‖² − 2 pᵀq` comes from one
/// GEMM, every point within a rounding bound of the smallest such value is
/// kept, and the kept few are compared by the exact sum. Blocks of queries run
/// in parallel (rayon).
pub fn nearest_rows(queries: MatRef<'_, f64>, points: MatRef<'_, f64>) -> Result<Vec<usize>, FmapError> {
    nearest_rows_by(queries, points, NearestSearch::Auto)
}

/// [`nearest_rows`] with a chosen search: the same answer (the exact nearest
/// row, distances summed in coordinate order, ties to the smaller index), by
/// the search that suits the data.
pub fn nearest_rows_by(
    queries: MatRef<'_, f64>,
    points: MatRef<'_, f64>,
    search: NearestSearch,
) -> Result<Vec<usize>, FmapError> {
    if queries.ncols() != points.ncols() {
        return Err(FmapError::ShapeMismatch {
            what: format!("queries have {} columns, points have {}", queries.ncols(), points.ncols()),
        });
    }
    if points.nrows() == 0 {
        return Err(FmapError::ShapeMismatch { what: "no points to search".to_string() });
    }
    for (m, what) in [(queries, "queries"), (points, "points")] {
        if m.col_iter().any(|c| c.iter().any(|v| !v.is_finite())) {
            return Err(FmapError::NonFinite { what });
        }
    }
    let d = queries.ncols();
    let tree = match search {
        NearestSearch::Tree => Some(KdTree::new(points)),
        NearestSearch::Exhaustive => None,
        NearestSearch::Auto if d <= TREE_DIMS => Some(KdTree::new(points)),
        NearestSearch::Auto => Some(KdTree::new(points)).filter(|t| prunes_well(t, queries)),
    };
    let starts: Vec<usize> = (0..queries.nrows()).step_by(BLOCK).collect();
    let blocks: Vec<Vec<usize>> = if let Some(tree) = tree {
        starts
            .par_iter()
            .map(|&s| {
                let len = BLOCK.min(queries.nrows() - s);
                let mut q = vec![0.0; d];
                (s..s + len)
                    .map(|r| {
                        for (c, v) in q.iter_mut().enumerate() {
                            *v = queries[(r, c)];
                        }
                        tree.nearest(&q)
                    })
                    .collect()
            })
            .collect()
    } else {
        // A few tasks per thread, each reusing its buffers over its blocks.
        let search = Exhaustive::new(points);
        let per_task = starts.len().div_ceil(4 * rayon::current_num_threads()).max(1);
        let tasks: Vec<&[usize]> = starts.chunks(per_task).collect();
        tasks
            .par_iter()
            .map(|blocks| {
                let mut buffers = Buffers::default();
                let found: Vec<usize> = blocks
                    .iter()
                    .flat_map(|&s| search.block(queries.subrows(s, BLOCK.min(queries.nrows() - s)), &mut buffers))
                    .collect();
                found
            })
            .collect()
    };
    Ok(blocks.concat())
}

/// Queries of the probe that decides between the tree and the exhaustive search.
const PROBE: usize = 64;

/// The tree is kept when a probe query compares with at most `d / TREE_WORK`
/// of the points in `d` dimensions: the exhaustive search costs `d` multiply-adds
/// per point (in matrix products), the tree a few dozen operations per point it
/// compares with (most are dismissed after the first eight coordinates), about
/// `TREE_WORK` times as many. Measured on the product embeddings of
/// `modlat-match` (coarse layers: 1,000 points in 12–26 dimensions, where the
/// tree loses above about 5 %; fine layers: 3,000 points in 27–105
/// dimensions, where it wins up to at least 10 %).
const TREE_WORK: f64 = 400.0;

/// Whether the tree prunes well for these queries: [`PROBE`] queries spread
/// over `queries` are answered by the tree, counting the points they compare
/// with. Either answer is exact; this only chooses the faster search.
fn prunes_well(tree: &KdTree, queries: MatRef<'_, f64>) -> bool {
    let n = queries.nrows();
    let step = n.div_ceil(PROBE).max(1);
    let mut q = vec![0.0; queries.ncols()];
    let (mut asked, mut visited) = (0usize, 0usize);
    for r in (0..n).step_by(step) {
        for (c, v) in q.iter_mut().enumerate() {
            *v = queries[(r, c)];
        }
        visited += tree.nearest_counted(&q).1;
        asked += 1;
    }
    let fraction = queries.ncols() as f64 / TREE_WORK;
    (visited as f64) <= fraction * (asked * tree.len()) as f64
}

/// Reused buffers of [`Exhaustive::block`]: the tile of inner products and its chunk minima.
struct Buffers {
    products: Mat<f64>,
    chunk_mins: Vec<f64>,
}

impl Default for Buffers {
    fn default() -> Self {
        Self { products: Mat::zeros(0, 0), chunk_mins: Vec::new() }
    }
}

/// The exhaustive nearest-row search of [`nearest_rows`] by matrix products.
struct Exhaustive<'a> {
    points: MatRef<'a, f64>,
    /// Row-major copy of the points, for the exact distances of the candidates.
    rows: Vec<f64>,
    /// `‖p‖²` of every point.
    norms: Vec<f64>,
    /// The largest `‖p‖²`.
    max_norm: f64,
}

impl<'a> Exhaustive<'a> {
    fn new(points: MatRef<'a, f64>) -> Self {
        let (m, d) = (points.nrows(), points.ncols());
        let mut rows = vec![0.0; m * d];
        for c in 0..d {
            for (i, v) in points.col(c).iter().enumerate() {
                rows[i * d + c] = *v;
            }
        }
        let norms: Vec<f64> = rows.chunks_exact(d).map(|r| r.iter().map(|v| v * v).sum()).collect();
        let max_norm = norms.iter().copied().fold(0.0, f64::max);
        Self { points, rows, norms, max_norm }
    }

    /// `Σ_c (q_c − p_c)²` in coordinate order (the comparison that decides).
    fn exact(&self, q: &[f64], i: usize) -> f64 {
        let d = q.len();
        let mut s = 0.0;
        for (a, b) in self.rows[i * d..(i + 1) * d].iter().zip(q) {
            let t = a - b;
            s += t * t;
        }
        s
    }

    /// The nearest point of every query row of `queries` (at most [`BLOCK`]).
    fn block(&self, queries: MatRef<'_, f64>, buffers: &mut Buffers) -> Vec<usize> {
        let (nq, d, m) = (queries.nrows(), queries.ncols(), self.points.nrows());
        let q_rows: Vec<Vec<f64>> = (0..nq).map(|r| (0..d).map(|c| queries[(r, c)]).collect()).collect();
        // `‖q − p‖² = ‖q‖² + ‖p‖² − 2 pᵀq`; each of the three products is off
        // by at most γ_d (‖q‖² + ‖p‖²) (γ_d = d u / (1 − d u), any order of
        // summation), the float sum of the exact formula by (d + 2) u ‖q − p‖²
        // more: 8 (d + 2) u (‖q‖² + max ‖p‖²) bounds both with room to spare.
        let slack: Vec<f64> = q_rows
            .iter()
            .map(|q| {
                let qn: f64 = q.iter().map(|v| v * v).sum();
                16.0 * (d as f64 + 2.0) * f64::EPSILON * (qn + self.max_norm)
            })
            .collect();
        // Per query: the smallest `‖p‖² − 2 pᵀq` so far and the points within `slack` of it.
        let mut best = vec![f64::INFINITY; nq];
        let mut kept: Vec<Vec<(f64, usize)>> = vec![Vec::new(); nq];
        if buffers.products.nrows() < POINT_TILE.min(m) || buffers.products.ncols() < nq {
            buffers.products = Mat::zeros(POINT_TILE.min(m), BLOCK);
            buffers.chunk_mins = vec![f64::INFINITY; POINT_TILE.div_ceil(CHUNK)];
        }
        let Buffers { products, chunk_mins } = buffers;
        for t0 in (0..m).step_by(POINT_TILE) {
            let mt = POINT_TILE.min(m - t0);
            let g = products.as_mut().submatrix_mut(0, 0, mt, nq);
            matmul(g, Accum::Replace, self.points.subrows(t0, mt), queries.transpose(), 1.0, Par::Seq);
            let norms = &self.norms[t0..t0 + mt];
            for (j, ((b, list), &eps)) in best.iter_mut().zip(kept.iter_mut()).zip(&slack).enumerate() {
                let col = &products.col_as_slice(j)[..mt];
                // A branch-free pass for the tile's smallest value; most tiles
                // hold no candidate and stop there.
                // Branch-free passes for the smallest value of every chunk;
                // only chunks that can hold a candidate are scanned.
                for (c, (g, p)) in col.chunks(CHUNK).zip(norms.chunks(CHUNK)).enumerate() {
                    chunk_mins[c] = chunk_min(g, p);
                }
                let chunks = mt.div_ceil(CHUNK);
                let smallest = chunk_mins[..chunks].iter().copied().fold(f64::INFINITY, f64::min);
                if smallest > *b + eps {
                    continue;
                }
                if smallest < *b {
                    *b = smallest;
                    list.retain(|&(w, _)| w <= smallest + eps);
                }
                let threshold = *b + eps;
                for (c, &cm) in chunk_mins[..chunks].iter().enumerate() {
                    if cm > threshold {
                        continue;
                    }
                    let lo = c * CHUNK;
                    let hi = (lo + CHUNK).min(mt);
                    for (i, (&gij, &pn)) in col[lo..hi].iter().zip(&norms[lo..hi]).enumerate() {
                        let v = pn - 2.0 * gij;
                        if v <= threshold {
                            list.push((v, t0 + lo + i));
                        }
                    }
                }
            }
        }
        q_rows
            .iter()
            .zip(&kept)
            .map(|(q, list)| {
                let mut winner = (f64::INFINITY, usize::MAX);
                for &(_, i) in list {
                    let e = self.exact(q, i);
                    if e < winner.0 || (e == winner.0 && i < winner.1) {
                        winner = (e, i);
                    }
                }
                winner.1
            })
            .collect()
    }
}

/// The point map encoded by a functional map: target vertex `j` goes to the
/// source vertex `i` whose spectral embedding `Φ[i, :]` is nearest to
/// `(Φ̃ C)[j, :]` (because `Φ̃ C ≈ Π Φ`). Returns |Ṽ| source indices.
pub fn point_map(source: &Spectrum, target: &Spectrum, fmap: &FunctionalMap) -> Result<Vec<usize>, FmapError> {
    let phi = basis(source, fmap.k_source(), "source")?;
    let phi_t = basis(target, fmap.k_target(), "target")?;
    let queries = a_b(phi_t, fmap.matrix());
    nearest_rows(queries.as_ref(), phi)
}

/// Pulls source functions `f` (|V| × m) back along a target-to-source point
/// map: `f̃[j, :] = f[target_to_source[j], :]` (|Ṽ| × m).
pub fn pull_back(f: MatRef<'_, f64>, target_to_source: &[usize]) -> Result<Mat<f64>, FmapError> {
    check_functions(f, f.nrows(), "functions")?;
    if let Some(&index) = target_to_source.iter().find(|&&i| i >= f.nrows()) {
        return Err(FmapError::IndexOutOfRange { what: "target-to-source point map", index, len: f.nrows() });
    }
    Ok(Mat::from_fn(target_to_source.len(), f.ncols(), |j, c| f[(target_to_source[j], c)]))
}

/// Points per chunk of a tile whose smallest value is taken in one branch-free pass.
const CHUNK: usize = 32;

/// `min_i (norms_i − 2 g_i)`, in eight independent lanes (vectorised).
fn chunk_min(g: &[f64], norms: &[f64]) -> f64 {
    let mut lanes = [f64::INFINITY; 8];
    let (gc, nc) = (g.chunks_exact(8), norms.chunks_exact(8));
    let (gr, nr) = (gc.remainder(), nc.remainder());
    for (gs, ns) in gc.zip(nc) {
        for l in 0..8 {
            let v = ns[l] - 2.0 * gs[l];
            if v < lanes[l] {
                lanes[l] = v;
            }
        }
    }
    for (gi, ni) in gr.iter().zip(nr) {
        let v = ni - 2.0 * gi;
        if v < lanes[0] {
            lanes[0] = v;
        }
    }
    lanes.iter().copied().fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::nearest_rows;
    use faer::Mat;

    /// Exhaustive search with the exact sum: the nearest row, ties to the smaller index.
    fn brute(points: &Mat<f64>, queries: &Mat<f64>) -> Vec<usize> {
        (0..queries.nrows())
            .map(|r| {
                let mut best = (f64::INFINITY, 0);
                for i in 0..points.nrows() {
                    let mut d = 0.0;
                    for c in 0..points.ncols() {
                        let t = points[(i, c)] - queries[(r, c)];
                        d += t * t;
                    }
                    if d < best.0 {
                        best = (d, i);
                    }
                }
                best.1
            })
            .collect()
    }

    #[test]
    fn nearest_rows_equals_the_exhaustive_search_in_low_and_high_dimensions() {
        // Points on a curved sheet plus duplicates (exact ties), queries that
        // are points themselves, near points, and far from all of them (where
        // ‖p‖² − 2pᵀq cancels most of its digits); in 3 dimensions (k-d tree)
        // and 12, 40, 100 (products), with more points than one tile.
        let mut seed = 99u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for d in [3, 12, 40, 100] {
            let n = 2500;
            let uv: Vec<(f64, f64)> = (0..n).map(|_| (next(), next())).collect();
            let mut points =
                Mat::from_fn(n, d, |i, c| ((c + 1) as f64 * uv[i].0).sin() + (c as f64 * uv[i].1).cos() * 0.5);
            for (dup, orig) in [(n - 1, 3), (n - 2, 1500), (700, 5)] {
                for c in 0..d {
                    points[(dup, c)] = points[(orig, c)];
                }
            }
            let nq = 600;
            let queries = Mat::from_fn(nq, d, |r, c| match r % 3 {
                0 => points[(r * 4 % n, c)],
                1 => points[(r * 4 % n, c)] + 1e-9 * ((r + c) as f64).sin(),
                _ => 40.0 + 3.0 * ((r * 7 + c) as f64).cos(),
            });
            assert_eq!(nearest_rows(queries.as_ref(), points.as_ref()).unwrap(), brute(&points, &queries), "d = {d}");
        }
    }
}
