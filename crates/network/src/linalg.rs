//! Small dense kernels on one thread: products, the symmetric eigenproblem,
//! least squares through the normal equations.

use faer::linalg::matmul::matmul;
use faer::linalg::solvers::Solve;
use faer::{Accum, Mat, MatRef, Par, Side};

use crate::NetworkError;

/// `a · b` on one thread.
pub(crate) fn mul(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut c = Mat::<f64>::zeros(a.nrows(), b.ncols());
    matmul(c.as_mut(), Accum::Replace, a, b, 1.0, Par::Seq);
    c
}

/// `aᵀ · b` on one thread.
pub(crate) fn mul_tn(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    mul(a.transpose(), b)
}

/// Eigenvalues (ascending) and eigenvectors of a symmetric matrix, on one thread.
pub(crate) fn sym_eigen(a: MatRef<'_, f64>) -> Result<(Vec<f64>, Mat<f64>), NetworkError> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::{ComputeEigenvectors, self_adjoint_evd, self_adjoint_evd_scratch};
    let n = a.nrows();
    let sym = Mat::from_fn(n, n, |i, j| 0.5 * (a[(i, j)] + a[(j, i)]));
    let (mut u, mut s) = (Mat::<f64>::zeros(n, n), faer::diag::Diag::<f64>::zeros(n));
    let scratch = self_adjoint_evd_scratch::<f64>(n, ComputeEigenvectors::Yes, Par::Seq, Default::default());
    let mut buffer = MemBuffer::new(scratch);
    self_adjoint_evd(
        sym.as_ref(),
        s.as_mut(),
        Some(u.as_mut()),
        Par::Seq,
        MemStack::new(&mut buffer),
        Default::default(),
    )
    .map_err(|e| NetworkError::NonFinite { what: format!("a {n} x {n} symmetric eigenproblem ({e:?})") })?;
    let values: Vec<f64> = s.column_vector().iter().copied().collect();
    if values.iter().any(|v| !v.is_finite()) {
        return Err(NetworkError::NonFinite { what: format!("the eigenvalues of a {n} x {n} symmetric matrix") });
    }
    Ok((values, u))
}

/// The least-squares solution `X` of `A X ≈ B` (A tall, full column rank)
/// through the normal equations `AᵀA X = AᵀB`, with a tiny ridge
/// (1e-10 of the mean diagonal) so that a rank-deficient sample does not fail.
pub(crate) fn least_squares(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Result<Mat<f64>, NetworkError> {
    let mut ata = mul_tn(a, a);
    let atb = mul_tn(a, b);
    let n = ata.nrows();
    let trace: f64 = (0..n).map(|i| ata[(i, i)]).sum();
    let ridge = 1e-10 * trace / n.max(1) as f64;
    for i in 0..n {
        ata[(i, i)] += ridge;
    }
    let llt = ata.llt(Side::Lower).map_err(|_| NetworkError::NonFinite { what: "a least-squares fit".into() })?;
    Ok(llt.solve(atb.as_ref()))
}

/// Frobenius norm.
pub(crate) fn frob(a: MatRef<'_, f64>) -> f64 {
    let mut s = 0.0;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            s += a[(i, j)] * a[(i, j)];
        }
    }
    s.sqrt()
}

/// The top-left `rows × cols` corner of `a`, as a new matrix.
pub(crate) fn corner(a: MatRef<'_, f64>, rows: usize, cols: usize) -> Mat<f64> {
    Mat::from_fn(rows, cols, |i, j| a[(i, j)])
}

/// Rows `rows` of `a` (first `cols` columns), as a new matrix.
pub(crate) fn select_rows(a: MatRef<'_, f64>, rows: &[usize], cols: usize) -> Mat<f64> {
    Mat::from_fn(rows.len(), cols, |i, j| a[(rows[i], j)])
}
