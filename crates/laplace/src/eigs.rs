//! The generalised symmetric eigensolver front end: options, report,
//! residuals, and the choice between block Lanczos and the dense solver.

use std::time::Instant;

use faer::{Mat, MatRef};

use crate::{LaplaceError, Mass, SparseMat, dense, lanczos};

/// Which algorithm [`eigs`] uses.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EigsMethod {
    /// Dense when `|V| <= dense_below` or `k > |V| / 4`, Lanczos otherwise.
    #[default]
    Auto,
    /// Shift-invert block Lanczos with restarts and locking.
    Lanczos,
    /// Dense generalised eigendecomposition (O(|V|³) time, O(|V|²) memory).
    Dense,
}

/// Options of [`eigs`].
#[derive(Debug, Clone, PartialEq)]
pub struct EigsOptions {
    /// Algorithm choice.
    pub method: EigsMethod,
    /// Shift σ below the spectrum, in units of `1 / total_area`: the solver
    /// factors `L − σM` (Cholesky) with σ = `shift / area`. Must be negative
    /// for a PSD `L` (default −0.01). Used when `interior_shift` is `None`,
    /// and as the fallback when the interior shift was placed too high.
    pub shift: f64,
    /// Place σ inside the spectrum so that about this fraction (in (0, 0.5],
    /// default 0.45), and at most half, of the k wanted eigenvalues lies
    /// below it; `L − σM` is then factored by `LDLᵀ`, whose inertia counts
    /// the eigenvalues below σ. The k eigenvalues nearest σ are the k
    /// smallest while σ ≤ λ_k / 2, and the Lanczos gap at the far end of the
    /// wanted range widens by `λ_k / (λ_k − σ)` (TOSCA cat0: 25–35 % fewer
    /// solves). The result is checked against the inertia; should it miss an
    /// eigenvalue below σ, the solve is repeated with `shift` below the
    /// spectrum and the report says so. `None`: always shift below.
    pub interior_shift: Option<f64>,
    /// Largest accepted relative residual (see [`relative_residuals`]).
    pub tol: f64,
    /// Block size of the Lanczos iteration (default 4: fewest solves on TOSCA
    /// with the interior shift). A cluster with more copies than the block
    /// converges slowly and may lose a copy; when the iteration fails to
    /// converge or the completeness certificate finds a missed eigenvalue it
    /// is retried with twice the block, up to 64, and the report says which ran.
    pub block_size: usize,
    /// Krylov subspace dimension; 0 picks `max(5k/2, k + 4 block)` rounded up
    /// to blocks (Rayleigh–Ritz runs from 2k vectors on, so the iteration
    /// usually stops before the subspace is full).
    pub subspace: usize,
    /// Most restarts before giving up.
    pub max_restarts: usize,
    /// Seed of the random start block.
    pub seed: u64,
    /// Problems with at most this many vertices go to the dense solver under `Auto`.
    pub dense_below: usize,
}

impl Default for EigsOptions {
    fn default() -> Self {
        Self {
            method: EigsMethod::Auto,
            shift: -0.01,
            interior_shift: Some(0.45),
            tol: 5e-9,
            block_size: 4,
            subspace: 0,
            max_restarts: 25,
            seed: 0x5eed_1a9c_2018,
            dense_below: 1000,
        }
    }
}

/// What [`eigs`] did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EigsReport {
    /// The algorithm that ran.
    pub method: EigsMethod,
    /// The absolute shift σ used (0 for the dense solver).
    pub sigma: f64,
    /// Block size of the run that succeeded (0 for dense).
    pub block_size: usize,
    /// Restarts of the Lanczos iteration (0 for dense).
    pub restarts: usize,
    /// Applications of `(L − σM)⁻¹` to a block, counted in vectors.
    pub solves: usize,
    /// Relative residual of every returned pair (see [`relative_residuals`]);
    /// empty for a spectrum read back from a file.
    pub residuals: Vec<f64>,
    /// With σ inside the spectrum: the number of eigenvalues below σ (the
    /// inertia of `L − σM`), which the returned pairs were checked to contain.
    pub below_sigma: Option<usize>,
    /// The interior shift could not be used — no placement left at most k/2
    /// eigenvalues below it, or its pairs missed an eigenvalue below σ — and
    /// the solve ran (again) with σ below the spectrum.
    pub interior_fallback: bool,
    /// Stored entries of the factor of `L − σM` (0 for dense).
    pub factor_nnz: usize,
    /// Seconds spent factoring `L − σM`.
    pub factor_seconds: f64,
    /// Seconds spent in the iteration (solves, orthogonalisation, Rayleigh–Ritz).
    pub iterate_seconds: f64,
}

impl EigsReport {
    /// The report of a spectrum read from storage: nothing is known, and
    /// `residuals` is empty.
    pub(crate) fn unknown() -> Self {
        Self {
            method: EigsMethod::Auto,
            sigma: 0.0,
            block_size: 0,
            restarts: 0,
            solves: 0,
            below_sigma: None,
            interior_fallback: false,
            factor_nnz: 0,
            residuals: Vec::new(),
            factor_seconds: 0.0,
            iterate_seconds: 0.0,
        }
    }

    /// The report of a dense solve that took `seconds` (residuals filled in by [`eigs`]).
    pub(crate) fn dense(seconds: f64) -> Self {
        Self { method: EigsMethod::Dense, iterate_seconds: seconds, ..Self::unknown() }
    }

    /// The largest relative residual, `None` when residuals are unknown.
    pub fn max_residual(&self) -> Option<f64> {
        (!self.residuals.is_empty()).then(|| self.residuals.iter().copied().fold(0.0, f64::max))
    }
}

/// The `k` smallest eigenpairs of `L φ = λ M φ` for symmetric positive
/// semi-definite `L` and symmetric positive definite `M`.
///
/// Returns eigenvalues ascending, eigenvectors |V| × k with `ΦᵀMΦ = I`, and a
/// report. Each eigenvector's sign is fixed so that its entry of largest
/// magnitude is positive (deterministic output).
pub fn eigs(
    stiffness: &SparseMat,
    mass: &Mass,
    k: usize,
    options: &EigsOptions,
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
    if k > n {
        return Err(LaplaceError::TooManyEigenpairs { k, n });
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
    let t0 = Instant::now();
    let (evals, mut evecs, mut report) = if use_dense {
        let (evals, evecs) = dense::generalized_eigen(stiffness, mass, k)?;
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
        let pencil = lanczos::Pencil::new(stiffness, mass)?;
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
            let (evals, evecs, mut report) = lanczos_with_retries(stiffness, mass, k, &pencil, &shifted, options)?;
            report.interior_fallback = fallback;
            Ok((evals, evecs, report))
        };
        match interior {
            Some(shifted) => match lanczos_with_retries(stiffness, mass, k, &pencil, &shifted, options) {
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

/// Places σ inside the spectrum so that about `fraction · k`, and at most
/// k/2, of the k smallest eigenvalues lie below it, and factors `L − σM`.
///
/// σ starts at `fraction` of Weyl's estimate `λ_k ≈ 4πk / area`; the inertia
/// ν of the factorisation counts the eigenvalues below σ, and while ν exceeds
/// k/2 σ is lowered to `σ · fraction k / ν` (up to 4 factorisations, ~0.05 s
/// each on 28k vertices). For a counting function N(λ) that is
/// concave (Weyl's `aλ + b√λ`, with b ≥ 0 for free boundaries),
/// `N(σ) ≤ k/2` implies `N(2σ) ≤ k`, i.e. σ ≤ λ_k / 2: the k eigenvalues
/// nearest σ are then the k smallest (checked again on the result).
/// `None` if no such σ was found (the caller shifts below the spectrum).
fn place_interior_shift(
    pencil: &lanczos::Pencil,
    mass: &Mass,
    k: usize,
    fraction: f64,
) -> Result<Option<lanczos::Shifted>, LaplaceError> {
    let aim = fraction * k as f64;
    let mut sigma = fraction * 4.0 * std::f64::consts::PI * k as f64 / mass.total_area();
    for _ in 0..4 {
        match pencil.factor(sigma) {
            Ok(shifted) => {
                let below = shifted.below().unwrap_or(0);
                if 2 * below <= k {
                    return Ok((below > 0).then_some(shifted));
                }
                sigma *= aim / below as f64;
            }
            // An exactly singular L − σM: move off the eigenvalue.
            Err(LaplaceError::NotPositiveDefinite { .. }) => sigma *= 0.99,
            Err(other) => return Err(other),
        }
    }
    Ok(None)
}

/// The Lanczos solve on a factored `L − σM`. A cluster larger than the block
/// converges slowly or loses a copy: when the iteration does not converge or
/// the inertia shows a missed eigenvalue, try again with twice the block (and
/// a subspace to match), up to 64.
fn lanczos_with_retries(
    stiffness: &SparseMat,
    mass: &Mass,
    k: usize,
    pencil: &lanczos::Pencil,
    shifted: &lanczos::Shifted,
    options: &EigsOptions,
) -> Result<(Vec<f64>, Mat<f64>, EigsReport), LaplaceError> {
    let n = stiffness.nrows();
    let mut attempt = options.clone();
    loop {
        match lanczos::shift_invert_block_lanczos(stiffness, mass, k, pencil, shifted, &attempt) {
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

/// Flips each column so that its entry of largest magnitude is positive.
fn fix_signs(evecs: &mut Mat<f64>) {
    for j in 0..evecs.ncols() {
        let mut best = 0.0f64;
        for i in 0..evecs.nrows() {
            let v = evecs[(i, j)];
            if v.abs() > best.abs() + 1e-12 * best.abs() {
                best = v;
            }
        }
        if best < 0.0 {
            for i in 0..evecs.nrows() {
                evecs[(i, j)] = -evecs[(i, j)];
            }
        }
    }
}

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
