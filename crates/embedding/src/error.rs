//! The error type of the embedding crate.

/// Everything that can go wrong when fitting or evaluating an embedding.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum EmbeddingError {
    /// Too few training atoms for the requested neighbour count.
    #[error("{n_atoms} training descriptors are too few for k = {k} neighbours (need at least k + 1)")]
    TooFewAtoms {
        /// Number of atoms.
        n_atoms: usize,
        /// Neighbour count.
        k: usize,
    },
    /// Two training descriptors coincide (in reduced coordinates).
    #[error(
        "training descriptors {first} and {second} are duplicates (distance {distance:e} in reduced coordinates); \
         remove one of them"
    )]
    DuplicateAtoms {
        /// Index of the first.
        first: usize,
        /// Index of the second.
        second: usize,
        /// Their distance.
        distance: f64,
    },
    /// A non-finite value in an input.
    #[error("non-finite value in {what} at index {index}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Flat index of the value.
        index: usize,
    },
    /// An input has the wrong size.
    #[error("{what}: expected {expected}, found {found}")]
    ShapeMismatch {
        /// Which input.
        what: &'static str,
        /// Expected size.
        expected: usize,
        /// Size found.
        found: usize,
    },
    /// An option is out of range.
    #[error("invalid embedding option: {what}")]
    InvalidOption {
        /// Which option and why.
        what: String,
    },
    /// A decomposition failed on valid input and options (an eigensolver or
    /// SVD that did not converge, a Gram matrix that is not positive definite
    /// at run time): a numerical failure, not a bad option.
    #[error("numerical failure in {step}: {why}")]
    Numerical {
        /// The step (`PCA of the atoms (SVD)`, `LLE weights of atom 7 (Cholesky)`, ...).
        step: String,
        /// What went wrong.
        why: String,
    },
    /// A stored embedding state cannot be turned back into an embedding.
    #[error("bad stored embedding state: {what}")]
    BadState {
        /// What is wrong.
        what: String,
    },
}

impl EmbeddingError {
    /// Whether this is a numerical failure ([`EmbeddingError::Numerical`]):
    /// valid input and options, but a decomposition that failed at run time.
    pub fn is_numerical(&self) -> bool {
        matches!(self, EmbeddingError::Numerical { .. })
    }
}
