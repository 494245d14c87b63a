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
    /// `L − σM` was not positive definite (σ above the smallest eigenvalue,
    /// or `L` not positive semi-definite).
    #[error("L - sigma M is not positive definite for sigma = {sigma:e}: {reason}")]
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
    /// A dense decomposition failed.
    #[error("dense eigendecomposition failed: {0}")]
    Dense(String),
}
