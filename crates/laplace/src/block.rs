//! Dense block operations of the eigensolver on |V| × b blocks: products
//! with the sparse `L` and `M`, column dot products and updates, and the
//! relative residual of eigenpairs.

use faer::{Mat, MatRef};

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
        // One column at a time into one buffer: no |V| × k products, and `M φ`
        // straight from the diagonal.
        let (n, l) = (evecs.nrows(), stiffness.as_ref());
        let mut lx = vec![0.0; n];
        let mut x = vec![0.0; n];
        return (0..evals.len())
            .map(|j| {
                x.iter_mut().zip(evecs.col(j).iter()).for_each(|(a, b)| *a = *b);
                lx.iter_mut().for_each(|v| *v = 0.0);
                for (c, &xc) in x.iter().enumerate() {
                    for (i, v) in l.row_idx_of_col(c).zip(l.val_of_col(c)) {
                        lx[i] += v * xc;
                    }
                }
                let (mut r2, mut p2) = (0.0, 0.0);
                for ((&li, &xi), &mi) in lx.iter().zip(&x).zip(&mass.diagonal) {
                    let r = li - evals[j] * (mi * xi);
                    r2 += r * r;
                    p2 += xi * xi;
                }
                r2.sqrt() / ((nl + evals[j].abs() * nm) * p2.sqrt())
            })
            .collect();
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
    let mut d = tail.as_mut().col_mut(0);
    for i in 0..s.nrows() {
        d[i] += alpha * s[i];
    }
}
