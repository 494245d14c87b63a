//! The error type of the fmap crate.

/// Why a functional map could not be fitted, built or applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FmapError {
    /// A basis of `requested` functions was asked of a spectrum holding fewer.
    #[error("the {which} spectrum holds {available} eigenpairs, {requested} were requested")]
    NotEnoughEigenpairs {
        /// "source" or "target".
        which: &'static str,
        /// Basis size asked for.
        requested: usize,
        /// Eigenpairs in the spectrum.
        available: usize,
    },
    /// A basis of zero functions was asked for.
    #[error("the basis size k must be at least 1")]
    EmptyBasis,
    /// Array shapes disagree.
    #[error("shape mismatch: {what}")]
    ShapeMismatch {
        /// What disagreed, with the sizes.
        what: String,
    },
    /// No descriptors were given to fit a map.
    #[error("no descriptors given: a functional map needs at least one descriptor pair")]
    NoDescriptors,
    /// An input holds NaN or an infinity.
    #[error("{what} has a non-finite entry")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// A vertex index is out of range.
    #[error("{what}: index {index} is out of range for {len} vertices")]
    IndexOutOfRange {
        /// Which map.
        what: &'static str,
        /// The offending index.
        index: usize,
        /// Number of vertices of that shape.
        len: usize,
    },
    /// A weight or regularisation parameter is negative or not finite.
    #[error("parameter {name} = {value} must be finite and non-negative")]
    BadParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A row system of the closed-form solve is not positive definite.
    #[error("row {row} of the functional-map system is singular (add descriptors or raise the Laplacian weight)")]
    SingularRow {
        /// Row of C.
        row: usize,
    },
    /// A numerical step failed on valid input: a factorisation of a system
    /// that should be positive definite, a non-positive curvature in
    /// conjugate gradients (a numerical failure, not a bad option).
    #[error("numerical failure in {step}: {why}")]
    Numerical {
        /// The step (`the energy's normal equations (Cholesky)`, ...).
        step: &'static str,
        /// What went wrong.
        why: String,
    },
    /// An iterative solver stopped at its iteration cap with its residual
    /// above what is accepted.
    #[error(
        "{solver} stopped after {iterations} iterations at a relative residual of {residual:e} (accepted: {accepted:e})"
    )]
    NotConverged {
        /// The solver.
        solver: &'static str,
        /// Iterations run.
        iterations: usize,
        /// Relative residual at the end.
        residual: f64,
        /// The largest relative residual accepted.
        accepted: f64,
    },
    /// Too few landmark pairs to determine a k × k map by least squares.
    #[error("{pairs} landmark pairs cannot determine a map on a basis of {k} functions (need at least k)")]
    TooFewLandmarks {
        /// Landmark pairs given.
        pairs: usize,
        /// Basis size of the source.
        k: usize,
    },
}
