//! Options and report of the eigensolver [`eigs`](crate::eigs).

/// Default of [`EigsOptions::dense_max_bytes`]: 256 MiB per dense |V| × |V| matrix.
pub const DENSE_MAX_BYTES: usize = 256 << 20;

/// Which algorithm [`eigs`](crate::eigs) uses.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EigsMethod {
    /// Dense when `|V| <= dense_below` or `k > |V| / 4`, Lanczos otherwise
    /// (a dense solve beyond `dense_max_bytes` is refused).
    #[default]
    Auto,
    /// Shift-invert block Lanczos with restarts and locking.
    Lanczos,
    /// Dense generalised eigendecomposition (O(|V|³) time, O(|V|²) memory).
    Dense,
}

/// Options of [`eigs`](crate::eigs).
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
    /// Largest accepted relative residual (see [`relative_residuals`](crate::relative_residuals)).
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
    /// Largest size in bytes of one dense |V| × |V| matrix the dense solver
    /// may allocate (default 256 MiB, i.e. |V| ≤ 5792; it holds several such
    /// matrices at once). A dense solve above it — `Dense`, or `Auto` with
    /// `k > |V| / 4` — is refused with [`LaplaceError::DenseTooLarge`](crate::LaplaceError::DenseTooLarge)
    /// instead of running for minutes and possibly exhausting memory.
    pub dense_max_bytes: usize,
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
            dense_max_bytes: DENSE_MAX_BYTES,
        }
    }
}

/// What [`eigs`](crate::eigs) did.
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
    /// Relative residual of every returned pair (see [`relative_residuals`](crate::relative_residuals));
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

    /// The report of a dense solve that took `seconds` (residuals filled in by [`eigs`](crate::eigs)).
    pub(crate) fn dense(seconds: f64) -> Self {
        Self { method: EigsMethod::Dense, iterate_seconds: seconds, ..Self::unknown() }
    }

    /// The largest relative residual, `None` when residuals are unknown.
    pub fn max_residual(&self) -> Option<f64> {
        (!self.residuals.is_empty()).then(|| self.residuals.iter().copied().fold(0.0, f64::max))
    }
}
