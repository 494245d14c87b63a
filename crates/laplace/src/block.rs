//! Dense block operations of the eigensolver on |V| × b blocks: products
//! with the sparse `L` and `M`, column dot products and updates, the
//! products with the basis split over threads, and the relative residual of
//! eigenpairs.
//!
//! The products with the basis are split into halves (of the basis columns
//! or of the rows) by their size alone, whatever the number of threads, and
//! the halves run side by side through `rayon::join` (one after the other on
//! one thread): the result has the same bits for every thread count.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};

use crate::{Mass, SparseMat};

/// The relative residual of every pair, the normwise backward error
///
/// ```text
/// ρ(λ, φ) = ‖L φ − λ M φ‖₂ / ((‖L‖₁ + |λ| ‖M‖₁) ‖φ‖₂)
/// ```
///
/// with `‖·‖₁` the matrix 1-norm (largest absolute column sum). It is the
/// smallest relative perturbation of `L` and `M` for which `(λ, φ)` is an
/// exact pair, so it is meaningful for λ = 0 too.
pub fn relative_residuals(stiffness: &SparseMat, mass: &Mass, evals: &[f64], evecs: MatRef<'_, f64>) -> Vec<f64> {
    let norm1 = |m: &SparseMat| {
        (0..m.ncols()).map(|j| m.val_of_col(j).iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max)
    };
    let (nl, nm) = (norm1(stiffness), norm1(&mass.matrix));
    if mass.is_lumped() {
        // Four columns at a time into one buffer: no |V| × k products, each
        // index of L read once per four columns, and `M φ` straight from the
        // diagonal. Every column's sums run in the same order as one column's,
        // and the groups of four are independent (computed in parallel).
        const W: usize = 4;
        let (n, l) = (evecs.nrows(), stiffness.as_ref());
        let group = |first: usize| -> Vec<f64> {
            let w = W.min(evals.len() - first);
            let x: Vec<[f64; W]> =
                (0..n).map(|i| std::array::from_fn(|c| if c < w { evecs[(i, first + c)] } else { 0.0 })).collect();
            let mut lx = vec![[0.0; W]; n];
            for (col, xc) in x.iter().enumerate() {
                for (i, v) in l.row_idx_of_col(col).zip(l.val_of_col(col)) {
                    let li = &mut lx[i];
                    for c in 0..W {
                        li[c] += v * xc[c];
                    }
                }
            }
            (0..w)
                .map(|c| {
                    let lambda = evals[first + c];
                    let (mut r2, mut p2) = (0.0, 0.0);
                    for ((li, xi), &mi) in lx.iter().zip(&x).zip(&mass.diagonal) {
                        let r = li[c] - lambda * (mi * xi[c]);
                        r2 += r * r;
                        p2 += xi[c] * xi[c];
                    }
                    r2.sqrt() / ((nl + lambda.abs() * nm) * p2.sqrt())
                })
                .collect()
        };
        let firsts: Vec<usize> = (0..evals.len()).step_by(W).collect();
        let groups: Vec<Vec<f64>> = if rayon::current_num_threads() > 1 && firsts.len() > 1 {
            use rayon::prelude::*;
            firsts.par_iter().map(|&f| group(f)).collect()
        } else {
            firsts.iter().map(|&f| group(f)).collect()
        };
        return groups.concat();
    }
    let lphi = spmm(stiffness, evecs);
    let mphi = spmm(&mass.matrix, evecs);
    (0..evals.len())
        .map(|j| {
            let mut r2 = 0.0;
            let mut p2 = 0.0;
            for i in 0..evecs.nrows() {
                let r = lphi[(i, j)] - evals[j] * mphi[(i, j)];
                r2 += r * r;
                p2 += evecs[(i, j)] * evecs[(i, j)];
            }
            r2.sqrt() / ((nl + evals[j].abs() * nm) * p2.sqrt())
        })
        .collect()
}

/// Multiply-adds below which a product is not split over threads (a join
/// costs microseconds; this is tens of them of work).
const SPLIT_WORK: usize = 1 << 19;

/// `xᵀ v` (b × w) for a tall `v` (n × w) and a thin block `x` (n × b), with
/// `v` the right-hand operand read in place (as the left operand `vᵀ`, a
/// row-major view, the GEMM would pack all of `v` first, which costs as much
/// as the memory-bound product itself). A large product is split into the
/// two halves of the columns of `v`, computed side by side.
pub(crate) fn inner_products(v: MatRef<'_, f64>, x: MatRef<'_, f64>) -> Mat<f64> {
    let (b, w) = (x.ncols(), v.ncols());
    let mut t = Mat::zeros(b, w);
    if w < 16 || v.nrows() * w * b < SPLIT_WORK {
        matmul(t.as_mut(), Accum::Replace, x.transpose(), v, 1.0, Par::Seq);
        return t;
    }
    let half = w / 2;
    let (left, right) = t.as_mut().split_at_col_mut(half);
    rayon::join(
        || matmul(left, Accum::Replace, x.transpose(), v.subcols(0, half), 1.0, Par::Seq),
        || matmul(right, Accum::Replace, x.transpose(), v.subcols(half, w - half), 1.0, Par::Seq),
    );
    t
}

/// `x += alpha v c` for a tall `v` (n × w) and small `c` (w × b); a large
/// product is split into the two halves of the rows, computed side by side.
pub(crate) fn add_product(x: MatMut<'_, f64>, v: MatRef<'_, f64>, c: MatRef<'_, f64>, alpha: f64) {
    let n = x.nrows();
    if n < 64 || n * v.ncols() * c.ncols() < SPLIT_WORK {
        matmul(x, Accum::Add, v, c, alpha, Par::Seq);
        return;
    }
    let half = (n / 2).next_multiple_of(8).min(n);
    let (top, bottom) = x.split_at_row_mut(half);
    rayon::join(
        || matmul(top, Accum::Add, v.subrows(0, half), c, alpha, Par::Seq),
        || matmul(bottom, Accum::Add, v.subrows(half, n - half), c, alpha, Par::Seq),
    );
}

/// `A X` for sparse `A` and dense `X`.
pub(crate) fn spmm(a: &SparseMat, x: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::zeros(a.nrows(), x.ncols());
    faer::sparse::linalg::matmul::sparse_dense_matmul(
        out.as_mut(),
        faer::Accum::Replace,
        a.as_ref(),
        x,
        1.0,
        faer::Par::Seq,
    );
    out
}

/// `M x` for a dense block into `out` (resized to the block's shape; with
/// a lumped mass no allocation once `out` has held a block of that size).
pub(crate) fn apply_mass_into(mass: &Mass, x: MatRef<'_, f64>, out: &mut Mat<f64>) {
    if !mass.is_lumped() {
        *out = spmm(&mass.matrix, x);
        return;
    }
    if out.nrows() != x.nrows() || out.ncols() != x.ncols() {
        *out = Mat::zeros(x.nrows(), x.ncols());
    }
    for j in 0..x.ncols() {
        let dst = out.col_as_slice_mut(j);
        match x.col(j).try_as_col_major() {
            Some(src) => {
                for ((d, s), m) in dst.iter_mut().zip(src.as_slice()).zip(&mass.diagonal) {
                    *d = s * m;
                }
            }
            None => {
                for (i, d) in dst.iter_mut().enumerate() {
                    *d = x[(i, j)] * mass.diagonal[i];
                }
            }
        }
    }
}

/// `M x` for a dense block.
pub(crate) fn apply_mass(mass: &Mass, x: MatRef<'_, f64>) -> Mat<f64> {
    if mass.is_lumped() {
        let mut out = Mat::zeros(x.nrows(), x.ncols());
        for j in 0..x.ncols() {
            let dst = out.col_as_slice_mut(j);
            match x.col(j).try_as_col_major() {
                Some(src) => {
                    for ((d, s), m) in dst.iter_mut().zip(src.as_slice()).zip(&mass.diagonal) {
                        *d = s * m;
                    }
                }
                None => {
                    for (i, d) in dst.iter_mut().enumerate() {
                        *d = x[(i, j)] * mass.diagonal[i];
                    }
                }
            }
        }
        out
    } else {
        spmm(&mass.matrix, x)
    }
}

pub(crate) fn dot(a: faer::ColRef<'_, f64>, b: faer::ColRef<'_, f64>) -> f64 {
    match (a.try_as_col_major(), b.try_as_col_major()) {
        (Some(a), Some(b)) => a.as_slice().iter().zip(b.as_slice()).map(|(x, y)| x * y).sum(),
        _ => (0..a.nrows()).map(|i| a[i] * b[i]).sum(),
    }
}

/// Column `j` of an owned matrix as a mutable slice (owned columns are contiguous).
pub(crate) fn col_mut(v: &mut Mat<f64>, j: usize) -> &mut [f64] {
    v.col_as_slice_mut(j)
}

/// `v[:, dst] += alpha * v[:, src]` for `src < dst`.
pub(crate) fn axpy_cols(v: &mut Mat<f64>, src: usize, dst: usize, alpha: f64) {
    let (head, mut tail) = v.as_mut().split_at_col_mut(dst);
    let s = head.col(src);
    match (s.try_as_col_major(), tail.as_mut().col_mut(0).try_as_col_major_mut()) {
        (Some(s), Some(d)) => d.as_slice_mut().iter_mut().zip(s.as_slice()).for_each(|(d, s)| *d += alpha * s),
        _ => {
            let mut d = tail.as_mut().col_mut(0);
            for i in 0..s.nrows() {
                d[i] += alpha * s[i];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MassKind, cotan_laplacian, mass_matrix};

    /// The lumped-mass path (four columns at a time) against the definition
    /// written out with dense `L` and `M`, on vectors that are not
    /// eigenvectors (residuals of order one) and on a column count that leaves a
    /// partial block; exact eigenpairs of a dense solve give residuals at rounding.
    #[test]
    fn lumped_residuals_match_the_definition() {
        let mesh = modlat_mesh::primitives::icosphere(2);
        let l = cotan_laplacian(&mesh).unwrap_or_else(|e| panic!("{e}"));
        let mass = mass_matrix(&mesh, MassKind::Barycentric).unwrap_or_else(|e| panic!("{e}"));
        let n = l.nrows();
        let k = 7;
        let x = Mat::from_fn(n, k, |i, j| ((i * 31 + j * 17) as f64).sin());
        let evals: Vec<f64> = (0..k).map(|j| 0.5 + j as f64).collect();
        let (ld, md) = (l.to_dense(), mass.matrix.to_dense());
        let norm1 = |m: &Mat<f64>| (0..n).map(|j| (0..n).map(|i| m[(i, j)].abs()).sum::<f64>()).fold(0.0, f64::max);
        let (nl, nm) = (norm1(&ld), norm1(&md));
        let got = relative_residuals(&l, &mass, &evals, x.as_ref());
        for j in 0..k {
            let r = &ld * x.col(j) - evals[j] * (&md * x.col(j));
            let want = r.norm_l2() / ((nl + evals[j].abs() * nm) * x.col(j).norm_l2());
            assert!((got[j] - want).abs() <= 1e-13 * want, "column {j}: {} vs {want}", got[j]);
        }
        let (vals, vecs) = crate::dense::generalized_eigen(&l, &mass, 5).unwrap_or_else(|e| panic!("{e}"));
        let exact = relative_residuals(&l, &mass, &vals, vecs.as_ref());
        assert!(exact.iter().all(|&r| r < 1e-12), "{exact:?}");
    }
}
