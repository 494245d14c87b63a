//! Point-to-point maps: recovery from a functional map by nearest neighbours
//! in the spectral embedding, and transport of functions along a point map.

use faer::{Mat, MatRef};
use rayon::prelude::*;

use crate::basis::{a_b, basis, check_functions};
use crate::kdtree::KdTree;
use crate::{FmapError, FunctionalMap};
use modlat_laplace::Spectrum;

/// Queries per block of the brute-force search.
const BLOCK: usize = 256;

/// For every row of `queries` (n × d), the index of the nearest row of
/// `points` (m × d) in Euclidean distance; ties go to the smaller index.
///
/// An exact k-d tree search (the `kdtree` module), blocks of queries in
/// parallel (rayon): the rows of a spectral embedding lie near a surface,
/// so the tree prunes well even in 100 dimensions.
pub fn nearest_rows(queries: MatRef<'_, f64>, points: MatRef<'_, f64>) -> Result<Vec<usize>, FmapError> {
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
    let tree = KdTree::new(points);
    let d = queries.ncols();
    let starts: Vec<usize> = (0..queries.nrows()).step_by(BLOCK).collect();
    let blocks: Vec<Vec<usize>> = starts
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
        .collect();
    Ok(blocks.concat())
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
