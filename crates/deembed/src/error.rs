//! The error type of the de-embedding crate.

use modlat_embedding::EmbeddingError;

/// What can go wrong in a de-embedding. A solver that merely stops early is
/// not an error: see [`crate::Termination`].
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum DeembedError {
    /// The embedding failed to evaluate.
    #[error(transparent)]
    Embedding(#[from] EmbeddingError),
    /// An input has the wrong length.
    #[error("{what}: expected length {expected}, found {found}")]
    ShapeMismatch {
        /// Which input.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length found.
        found: usize,
    },
    /// A non-finite value in the target embedding vector.
    #[error("non-finite value in the target embedding vector at index {index}")]
    NonFinite {
        /// Index of the value.
        index: usize,
    },
    /// The solver library failed for a reason of its own (not the
    /// embedding's, not a mere early stop).
    #[error("{solver} failed: {what}")]
    Solver {
        /// Which solver.
        solver: &'static str,
        /// What the library said.
        what: String,
    },
    /// An option is out of range.
    #[error("invalid de-embedding option: {what}")]
    InvalidOption {
        /// Which option and why.
        what: String,
    },
}

impl DeembedError {
    /// Whether this is a numerical failure (the solver library failed, or the
    /// embedding's own numerical failure), not a bad input or option. A solve
    /// that stops at its iteration cap is not an error: its report says so.
    pub fn is_numerical(&self) -> bool {
        match self {
            DeembedError::Solver { .. } => true,
            DeembedError::Embedding(e) => e.is_numerical(),
            _ => false,
        }
    }
}
