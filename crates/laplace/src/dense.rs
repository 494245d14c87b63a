//! The dense generalised eigensolver, for small problems and cross-checks.

use faer::{Mat, Side};

use crate::{LaplaceError, Mass, SparseMat};

/// Maps eigenvectors of the standard problem back to the generalised one.
type BackTransform = Box<dyn Fn(Mat<f64>) -> Mat<f64>>;

/// Bytes of one dense |V| × |V| f64 matrix (saturating).
pub(crate) fn matrix_bytes(n: usize) -> usize {
    n.saturating_mul(n).saturating_mul(std::mem::size_of::<f64>())
}

/// [`generalized_eigen`] unless one dense |V| × |V| matrix would exceed
/// `max_bytes` ([`LaplaceError::DenseTooLarge`], checked before allocating).
pub(crate) fn checked(
    l: &SparseMat,
    mass: &Mass,
    k: usize,
    max_bytes: usize,
) -> Result<(Vec<f64>, Mat<f64>), LaplaceError> {
    let n = l.nrows();
    let bytes = matrix_bytes(n);
    if bytes > max_bytes {
        return Err(LaplaceError::DenseTooLarge { k, n, matrix_bytes: bytes, limit_bytes: max_bytes });
    }
    generalized_eigen(l, mass, k)
}

/// All-dense solution of `L φ = λ M φ`, first `k` pairs.
///
/// Reduces to the standard problem `C⁻¹ L C⁻ᵀ y = λ y` with `M = C Cᵀ`
/// (`C = diag(√m)` for a lumped mass), then `φ = C⁻ᵀ y`.
pub(crate) fn generalized_eigen(l: &SparseMat, mass: &Mass, k: usize) -> Result<(Vec<f64>, Mat<f64>), LaplaceError> {
    let n = l.nrows();
    let l_dense = l.to_dense();
    let (a, back): (Mat<f64>, BackTransform) = if mass.is_lumped() {
        let s: Vec<f64> = mass.diagonal.iter().map(|m| 1.0 / m.sqrt()).collect();
        let a = Mat::from_fn(n, n, |i, j| s[i] * l_dense[(i, j)] * s[j]);
        let s2 = s.clone();
        (a, Box::new(move |y: Mat<f64>| Mat::from_fn(y.nrows(), y.ncols(), |i, j| s2[i] * y[(i, j)])))
    } else {
        let m_dense = mass.matrix.to_dense();
        let llt = m_dense
            .llt(Side::Lower)
            .map_err(|e| LaplaceError::NotPositiveDefinite { sigma: 0.0, reason: format!("M: {e:?}") })?;
        let c = llt.L().to_owned();
        // A = C⁻¹ L C⁻ᵀ
        let mut x = l_dense.clone();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(c.as_ref(), x.as_mut(), faer::Par::Seq);
        let mut xt = x.transpose().to_owned();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(c.as_ref(), xt.as_mut(), faer::Par::Seq);
        let a = Mat::from_fn(n, n, |i, j| 0.5 * (xt[(i, j)] + xt[(j, i)]));
        (
            a,
            Box::new(move |mut y: Mat<f64>| {
                faer::linalg::triangular_solve::solve_upper_triangular_in_place(
                    c.transpose(),
                    y.as_mut(),
                    faer::Par::Seq,
                );
                y
            }),
        )
    };
    let evd = a.self_adjoint_eigen(Side::Lower).map_err(|e| LaplaceError::Dense(format!("{e:?}")))?;
    let evals: Vec<f64> = (0..k).map(|i| evd.S()[i]).collect();
    let y = evd.U().subcols(0, k).to_owned();
    Ok((evals, back(y)))
}
