//! Truncated Laplace–Beltrami bases: projection of functions onto the first
//! `k` eigenfunctions and reconstruction from coefficients.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use modlat_laplace::{Mass, Spectrum};

use crate::FmapError;

/// The first `k` eigenvectors of `spectrum` (|V| × k), checked.
pub(crate) fn basis<'a>(spectrum: &'a Spectrum, k: usize, which: &'static str) -> Result<MatRef<'a, f64>, FmapError> {
    if k == 0 {
        return Err(FmapError::EmptyBasis);
    }
    if k > spectrum.len() {
        return Err(FmapError::NotEnoughEigenpairs { which, requested: k, available: spectrum.len() });
    }
    Ok(spectrum.evecs.as_ref().subcols(0, k))
}

/// Checks that `f` has one row per vertex and finite entries.
pub(crate) fn check_functions(f: MatRef<'_, f64>, n_vertices: usize, what: &'static str) -> Result<(), FmapError> {
    if f.nrows() != n_vertices {
        return Err(FmapError::ShapeMismatch {
            what: format!("{what} has {} rows, the shape has {n_vertices} vertices", f.nrows()),
        });
    }
    for j in 0..f.ncols() {
        if f.col(j).iter().any(|v| !v.is_finite()) {
            return Err(FmapError::NonFinite { what });
        }
    }
    Ok(())
}

/// `M F` for the mass matrix `M` (|V| × |V|) and functions `F` (|V| × m).
pub(crate) fn mass_times(mass: &Mass, f: MatRef<'_, f64>) -> Mat<f64> {
    if mass.is_lumped() {
        return Mat::from_fn(f.nrows(), f.ncols(), |i, j| mass.diagonal[i] * f[(i, j)]);
    }
    let mut out = Mat::zeros(f.nrows(), f.ncols());
    faer::sparse::linalg::matmul::sparse_dense_matmul(
        out.as_mut(),
        Accum::Replace,
        mass.matrix.as_ref(),
        f,
        1.0,
        Par::Seq,
    );
    out
}

/// `Xᵀ Y` (sequential kernel).
pub(crate) fn at_b(x: MatRef<'_, f64>, y: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::zeros(x.ncols(), y.ncols());
    matmul(out.as_mut(), Accum::Replace, x.transpose(), y, 1.0, Par::Seq);
    out
}

/// `X Y` (sequential kernel).
pub(crate) fn a_b(x: MatRef<'_, f64>, y: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::zeros(x.nrows(), y.ncols());
    matmul(out.as_mut(), Accum::Replace, x, y, 1.0, Par::Seq);
    out
}

/// Spectral coefficients `Φ_kᵀ M F` of functions `F` (|V| × m): a k × m matrix.
///
/// This is the M-orthogonal projection onto the first `k` eigenfunctions, so
/// `reconstruct(spectrum, project(spectrum, k, F))` is the best approximation
/// of `F` in the `M`-norm within their span.
pub fn project(spectrum: &Spectrum, k: usize, f: MatRef<'_, f64>) -> Result<Mat<f64>, FmapError> {
    let phi = basis(spectrum, k, "source")?;
    check_functions(f, spectrum.n_vertices(), "functions")?;
    Ok(at_b(phi, mass_times(&spectrum.mass, f).as_ref()))
}

/// Functions `Φ_k A` (|V| × m) from coefficients `A` (k × m, `k` = `coeffs.nrows()`).
pub fn reconstruct(spectrum: &Spectrum, coeffs: MatRef<'_, f64>) -> Result<Mat<f64>, FmapError> {
    let phi = basis(spectrum, coeffs.nrows(), "target")?;
    if coeffs.col_iter().any(|c| c.iter().any(|v| !v.is_finite())) {
        return Err(FmapError::NonFinite { what: "coefficients" });
    }
    Ok(a_b(phi, coeffs))
}
