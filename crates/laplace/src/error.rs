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
    /// More eigenpairs were asked for than the problem has.
    #[error("asked for {k} eigenpairs of a {n} x {n} problem")]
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
    /// An option out of its range.
    #[error("invalid eigensolver option: {what}")]
    InvalidOption {
        /// What was wrong.
        what: String,
    },
    /// A dense decomposition failed.
    #[error("dense eigendecomposition failed: {0}")]
    Dense(String),
}
