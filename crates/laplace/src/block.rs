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
        // Four columns at a time into one buffer: no |V| × k products, each
        // index of L read once per four columns, and `M φ` straight from the
        // diagonal. Every column's sums run in the same order as one column's.
        const W: usize = 4;
        let (n, l) = (evecs.nrows(), stiffness.as_ref());
        let mut lx = vec![[0.0; W]; n];
        let mut x = vec![[0.0; W]; n];
        let mut out = Vec::with_capacity(evals.len());
        for first in (0..evals.len()).step_by(W) {
            let w = W.min(evals.len() - first);
            for (i, xi) in x.iter_mut().enumerate() {
                *xi = std::array::from_fn(|c| if c < w { evecs[(i, first + c)] } else { 0.0 });
            }
            lx.iter_mut().for_each(|v| *v = [0.0; W]);
            for (col, xc) in x.iter().enumerate() {
                for (i, v) in l.row_idx_of_col(col).zip(l.val_of_col(col)) {
                    let li = &mut lx[i];
                    for c in 0..W {
                        li[c] += v * xc[c];
                    }
                }
            }
            for c in 0..w {
                let lambda = evals[first + c];
                let (mut r2, mut p2) = (0.0, 0.0);
                for ((li, xi), &mi) in lx.iter().zip(&x).zip(&mass.diagonal) {
                    let r = li[c] - lambda * (mi * xi[c]);
                    r2 += r * r;
                    p2 += xi[c] * xi[c];
                }
                out.push(r2.sqrt() / ((nl + lambda.abs() * nm) * p2.sqrt()));
            }
        }
        return out;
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
