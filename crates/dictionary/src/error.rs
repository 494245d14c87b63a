//! The error type of the dictionary crate.

/// Everything that can go wrong when normalising descriptors or fitting,
/// encoding and decoding with a [`crate::Dictionary`].
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum DictionaryError {
    /// The descriptor matrix has no rows or no columns.
    #[error("descriptor matrix is empty ({rows} x {cols})")]
    Empty {
        /// Rows (vertices).
        rows: usize,
        /// Columns (descriptors).
        cols: usize,
    },
    /// A non-finite value (NaN or infinity) in an input.
    #[error("non-finite value in {what} at row {row}, column {col}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Row of the value.
        row: usize,
        /// Column of the value.
        col: usize,
    },
    /// A descriptor is constant over the shape, so min-max normalisation is undefined.
    #[error("descriptor {column} is constant over the shape (value {value}); it cannot be min-max normalised")]
    ConstantDescriptor {
        /// Column index of the descriptor.
        column: usize,
        /// Its (constant) value.
        value: f64,
    },
    /// An input vector or matrix has the wrong size.
    #[error("{what}: expected length {expected}, found {found}")]
    ShapeMismatch {
        /// Which input.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length found.
        found: usize,
    },
    /// An option is out of range.
    #[error("invalid dictionary option: {what}")]
    InvalidOption {
        /// Which option and why.
        what: String,
    },
    /// The descriptor matrix has rank zero under the cut-off.
    #[error("descriptor matrix has numerical rank 0 (largest singular value {largest})")]
    ZeroRank {
        /// Largest singular value.
        largest: f64,
    },
    /// The SVD did not converge.
    #[error("the thin SVD of the descriptor matrix did not converge")]
    SvdFailed,
}

impl DictionaryError {
    /// Whether this is a numerical failure (the SVD of valid input did not
    /// converge), not a bad input or option.
    pub fn is_numerical(&self) -> bool {
        matches!(self, DictionaryError::SvdFailed)
    }
}
