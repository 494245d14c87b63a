//! Shift-invert block Lanczos (placeholder: dense).

use faer::Mat;

use crate::{EigsMethod, EigsOptions, EigsReport, LaplaceError, Mass, SparseMat, dense};

pub(crate) fn shift_invert_block_lanczos(
    l: &SparseMat,
    mass: &Mass,
    k: usize,
    _options: &EigsOptions,
) -> Result<(Vec<f64>, Mat<f64>, EigsReport), LaplaceError> {
    let (e, v) = dense::generalized_eigen(l, mass, k)?;
    Ok((e, v, EigsReport { method: EigsMethod::Lanczos, sigma: 0.0, restarts: 0, solves: 0, residuals: vec![], factor_seconds: 0.0, iterate_seconds: 0.0 }))
}
