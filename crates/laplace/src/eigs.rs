//! The generalised symmetric eigensolver front end: checks, the choice
//! between block Lanczos and the dense solver, the interior shift and its
//! fallback, retries with a larger block, and deterministic signs.

use std::time::Instant;

use faer::Mat;
use modlat_observe::{Observer, Progress, Silent};

use crate::block::relative_residuals;
use crate::pencil::{Pencil, Shifted, place_interior_shift};
use crate::{EigsMethod, EigsOptions, EigsReport, LaplaceError, Mass, SparseMat, dense, lanczos};

/// The `k` smallest eigenpairs of `L φ = λ M φ` for symmetric positive
/// semi-definite `L` and symmetric positive definite `M`.
///
/// Returns eigenvalues ascending, eigenvectors |V| × k with `ΦᵀMΦ = I`, and a
/// report. Each eigenvector's sign is fixed so that its entry of largest
/// magnitude is positive (deterministic output). `k` must lie in `1..|V|`
/// (`k = |V|`, the full spectrum, only from the dense solver); a
/// request that needs the dense solver on a mesh too large for it is refused
/// ([`LaplaceError::DenseTooLarge`], see [`EigsOptions::dense_max_bytes`]).
pub fn eigs(
    stiffness: &SparseMat,
    mass: &Mass,
    k: usize,
    options: &EigsOptions,
) -> Result<(Vec<f64>, Mat<f64>, EigsReport), LaplaceError> {
    eigs_observed(stiffness, mass, k, options, &Silent)
}

/// [`eigs`], reporting progress to `observer`: `Progress { task:
/// "eigensolve", done, total: Some(k), .. }` with `done` the number of the k
/// wanted pairs converged so far, after every Rayleigh–Ritz step of the
/// Lanczos iteration, and a last event with `done = k` (detail `dense` for
/// the dense solver; for Lanczos the seconds per phase).
pub fn eigs_observed(
    stiffness: &SparseMat,
    mass: &Mass,
    k: usize,
    options: &EigsOptions,
    observer: &dyn Observer,
) -> Result<(Vec<f64>, Mat<f64>, EigsReport), LaplaceError> {
    let n = stiffness.nrows();
    if stiffness.ncols() != n || mass.matrix.nrows() != n || mass.matrix.ncols() != n || mass.diagonal.len() != n {
        return Err(LaplaceError::ShapeMismatch {
            what: format!(
                "L is {} x {}, M is {} x {}",
                stiffness.nrows(),
                stiffness.ncols(),
                mass.matrix.nrows(),
                mass.matrix.ncols()
            ),
        });
    }
    if k == 0 {
        return Err(LaplaceError::NoEigenpairs);
    }

    if stiffness.val().iter().any(|v| !v.is_finite()) {
        return Err(LaplaceError::NonFinite { matrix: "L" });
    }
    if mass.matrix.val().iter().any(|v| !v.is_finite()) {
        return Err(LaplaceError::NonFinite { matrix: "M" });
    }
    let use_dense = match options.method {
        EigsMethod::Dense => true,
        EigsMethod::Lanczos => false,
        EigsMethod::Auto => n <= options.dense_below || 4 * k > n,
    };
    // All |V| pairs (the full spectrum, e.g. for exact spectral filters) only
    // from the dense solver, i.e. on meshes small enough for it.
    if k > n || (k == n && !use_dense) {
        return Err(LaplaceError::TooManyEigenpairs { k, n });
    }
    let t0 = Instant::now();
    let (evals, mut evecs, mut report) = if use_dense {
        let (evals, evecs) = dense::checked(stiffness, mass, k, options.dense_max_bytes)?;
        observer.progress(&Progress { task: "eigensolve", done: k as u64, total: Some(k as u64), detail: "dense" });
        (evals, evecs, EigsReport::dense(t0.elapsed().as_secs_f64()))
    } else {
        if !(options.shift < 0.0 && options.shift.is_finite()) {
            return Err(LaplaceError::InvalidOption {
                what: format!(
                    "shift {} must be negative (below the spectrum); a shift inside it is `interior_shift`",
                    options.shift
                ),
            });
        }
        let below = options.shift / mass.total_area();
        // Supernodal: faster to analyse and to factor than faer's simplicial
        // choice here, and swept with all the block's columns at once.
        let pencil = Pencil::with_structure(stiffness, mass, crate::FactorStructure::Supernodal)?;
        let interior = match options.interior_shift {
            Some(fraction) if !(fraction > 0.0 && fraction <= 0.5) => {
                return Err(LaplaceError::InvalidOption {
                    what: format!("interior_shift {fraction} must lie in (0, 0.5]"),
                });
            }
            Some(fraction) => place_interior_shift(&pencil, mass, k, fraction)?,
            None => None,
        };
        let from_below = |fallback: bool| -> Result<_, LaplaceError> {
            let shifted = pencil.factor(below)?;
            let (evals, evecs, mut report) =
                lanczos_with_retries(stiffness, mass, k, &pencil, &shifted, options, observer)?;
            report.interior_fallback = fallback;
            Ok((evals, evecs, report))
        };
        match interior {
            Some(shifted) => match lanczos_with_retries(stiffness, mass, k, &pencil, &shifted, options, observer) {
                Err(LaplaceError::IncompleteSpectrum { .. }) => from_below(true)?,
                result => result?,
            },
            None => from_below(options.interior_shift.is_some())?,
        }
    };
    fix_signs(&mut evecs);
    if report.residuals.len() != k {
        report.residuals = relative_residuals(stiffness, mass, &evals, evecs.as_ref());
    }
    if evals.iter().any(|v| !v.is_finite()) {
        return Err(LaplaceError::NonFinite { matrix: "eigenvalues" });
    }
    Ok((evals, evecs, report))
}

/// The Lanczos solve on a factored `L − σM`. A cluster larger than the block
/// converges slowly or loses a copy: when the iteration does not converge or
/// the inertia shows a missed eigenvalue, try again with twice the block (and
/// a subspace to match), up to 64.
fn lanczos_with_retries(
    stiffness: &SparseMat,
    mass: &Mass,
    k: usize,
    pencil: &Pencil,
    shifted: &Shifted,
    options: &EigsOptions,
    observer: &dyn Observer,
) -> Result<(Vec<f64>, Mat<f64>, EigsReport), LaplaceError> {
    let n = stiffness.nrows();
    let mut attempt = options.clone();
    loop {
        match lanczos::shift_invert_block_lanczos_observed(stiffness, mass, k, pencil, shifted, &attempt, observer) {
            Err(LaplaceError::NotConverged { .. } | LaplaceError::MissedEigenvalues { .. })
                if attempt.block_size < 64 && 4 * attempt.block_size < n =>
            {
                attempt.block_size *= 2;
                attempt.subspace = 0;
            }
            result => break result,
        }
    }
}

/// Flips each column so that its entry of largest magnitude is positive
/// (columns in parallel: each is decided on its own).
fn fix_signs(evecs: &mut Mat<f64>) {
    use rayon::prelude::*;
    evecs.par_col_iter_mut().for_each(|mut col| {
        let mut best = 0.0f64;
        for i in 0..col.nrows() {
            let v = col[i];
            if v.abs() > best.abs() + 1e-12 * best.abs() {
                best = v;
            }
        }
        if best < 0.0 {
            for i in 0..col.nrows() {
                col[i] = -col[i];
            }
        }
    });
}
