//! The error type of the laplace crate.

/// Why an operator or a spectrum could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LaplaceError {
    /// A face has zero area, so its cotangent weights are undefined.
    #[error("face {face} has zero area (repair the mesh: drop degenerate faces)")]
    DegenerateFace {
        /// Face index.
        face: usize,
    },
    /// A vertex has zero mass (no face uses it), so `M` is singular.
    #[error("vertex {vertex} has zero mass: no face uses it (repair the mesh: drop unreferenced vertices)")]
    ZeroMass {
        /// Vertex index.
        vertex: usize,
    },
    /// `k ≥ |V|` eigenpairs were asked for: at most |V| − 1 are served
    /// (all |V| only by the dense solver, on meshes small enough for it).
    #[error(
        "asked for {k} eigenpairs of a {n} x {n} problem (mesh of {n} vertices): k must be below |V| (k = |V| only from the dense solver)"
    )]
    TooManyEigenpairs {
        /// Requested number.
        k: usize,
        /// Problem size.
        n: usize,
    },
    /// Zero eigenpairs were asked for.
    #[error("asked for 0 eigenpairs")]
    NoEigenpairs,
    /// Matrix shapes disagree.
    #[error("matrix shapes disagree: {what}")]
    ShapeMismatch {
        /// What disagreed.
        what: String,
    },
    /// A matrix entry is NaN or infinite.
    #[error("{matrix} has a non-finite entry")]
    NonFinite {
        /// Which matrix.
        matrix: &'static str,
    },
    /// `L − σM` could not be factored: not positive definite for σ < 0 (`L`
    /// not positive semi-definite), a zero pivot of `LDLᵀ` for σ > 0.
    #[error("L - sigma M could not be factored for sigma = {sigma:e}: {reason}")]
    NotPositiveDefinite {
        /// The shift used.
        sigma: f64,
        /// The factorisation's reason.
        reason: String,
    },
    /// The eigensolver stopped before every pair met the tolerance.
    #[error("eigensolver did not converge: {converged} of {k} pairs after {restarts} restarts")]
    NotConverged {
        /// Pairs that met the tolerance.
        converged: usize,
        /// Pairs requested.
        k: usize,
        /// Restarts performed.
        restarts: usize,
    },
    /// With a shift inside the spectrum, the pairs found near σ did not
    /// include every eigenvalue below σ that the inertia of `L − σM` counts
    /// (σ above λ_k / 2): they are not the k smallest.
    #[error(
        "the {found} eigenvalues found below sigma = {sigma:e} are not the {below} the inertia of L - sigma M counts"
    )]
    IncompleteSpectrum {
        /// The shift used.
        sigma: f64,
        /// Eigenvalues below σ (negative pivots of `LDLᵀ`).
        below: usize,
        /// Of the returned pairs, how many lie below σ.
        found: usize,
    },
    /// The inertia of `L − tM` counts more eigenvalues below `t` than were
    /// found: a cluster had more copies than the block could hold.
    #[error("{found} eigenvalues found below {threshold:e}, the inertia of L - t M counts {counted}")]
    MissedEigenvalues {
        /// The threshold t (inside the returned range).
        threshold: f64,
        /// Eigenvalues below t by the inertia.
        counted: usize,
        /// Returned eigenvalues below t.
        found: usize,
    },
    /// The request needs the dense solver (`k > |V| / 4`, or `Dense` asked
    /// for) on a mesh whose dense |V| × |V| matrices exceed
    /// [`EigsOptions::dense_max_bytes`](crate::EigsOptions::dense_max_bytes).
    #[error(
        "k = {k} eigenpairs of a mesh with |V| = {n} vertices need the dense eigensolver (k > |V|/4 = {quarter}, or asked for), \
         whose |V| x |V| matrices take {matrix_mib:.0} MiB each, several at once, above the limit of {limit_mib:.0} MiB; \
         ask for k <= {quarter} (sparse Lanczos) or raise EigsOptions::dense_max_bytes",
        quarter = n / 4,
        matrix_mib = *matrix_bytes as f64 / 1048576.0,
        limit_mib = *limit_bytes as f64 / 1048576.0
    )]
    DenseTooLarge {
        /// Pairs requested.
        k: usize,
        /// Problem size |V|.
        n: usize,
        /// Bytes of one dense |V| × |V| matrix.
        matrix_bytes: usize,
        /// The limit, `EigsOptions::dense_max_bytes`.
        limit_bytes: usize,
    },
    /// The small dense eigenproblem of a Rayleigh–Ritz step inside Lanczos
    /// failed (no convergence, or non-finite pairs).
    #[error("the Rayleigh-Ritz eigenproblem ({size} x {size}) inside the Lanczos iteration failed: {reason}")]
    RayleighRitz {
        /// Size of the projected matrix.
        size: usize,
        /// The decomposition's reason.
        reason: String,
    },
    /// `M + tL` of a heat-diffusion step could not be factored (not
    /// positive definite).
    #[error("M + t L could not be factored for t = {t:e}: {reason}")]
    HeatNotPositiveDefinite {
        /// The diffusion time.
        t: f64,
        /// The factorisation's reason.
        reason: String,
    },
    /// A symmetric positive definite matrix other than a pencil's could not be factored.
    #[error("{what} could not be factored by Cholesky: {reason}")]
    NotFactorable {
        /// Which matrix (e.g. `M + tL`).
        what: &'static str,
        /// faer's reason.
        reason: String,
    },
    /// An option out of its range.
    #[error("invalid eigensolver option: {what}")]
    InvalidOption {
        /// What was wrong.
        what: String,
    },
    /// A dense decomposition failed.
    #[error("dense eigendecomposition failed: {0}")]
    Dense(String),
    /// The input of the robust Laplacian cannot give one (named problem).
    #[error("robust Laplacian: {what}")]
    BadInput {
        /// What is wrong.
        what: String,
    },
}

impl LaplaceError {
    /// Whether this is a numerical failure: valid mesh and options, but a
    /// factorisation or the eigensolver failed at run time (did not converge,
    /// missed eigenvalues, a pencil that could not be factored). A degenerate
    /// face, a zero mass, a bad option or size is not one.
    pub fn is_numerical(&self) -> bool {
        matches!(
            self,
            LaplaceError::NotPositiveDefinite { .. }
                | LaplaceError::NotConverged { .. }
                | LaplaceError::IncompleteSpectrum { .. }
                | LaplaceError::MissedEigenvalues { .. }
                | LaplaceError::RayleighRitz { .. }
                | LaplaceError::HeatNotPositiveDefinite { .. }
                | LaplaceError::NotFactorable { .. }
                | LaplaceError::Dense(_)
        )
    }
}
