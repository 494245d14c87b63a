//! [`SegmentError`]: what can go wrong with labels and their transfer.

use modlat_transfer::TransferError;

/// Errors of the segmentation crate.
#[derive(Debug, thiserror::Error)]
pub enum SegmentError {
    /// A label list or matrix has the wrong length / row count.
    #[error("{what}: expected {expected}, found {found}")]
    ShapeMismatch {
        /// What was checked.
        what: &'static str,
        /// Expected count.
        expected: usize,
        /// Count found.
        found: usize,
    },
    /// A vertex is used by no face, so it has no face label to take.
    #[error("vertex {vertex} is used by no face: it has no label")]
    UnreferencedVertex {
        /// The vertex.
        vertex: usize,
    },
    /// A soft label value is NaN or infinite.
    #[error("soft labels: non-finite value at vertex {row}, label column {column}")]
    NonFinite {
        /// Vertex.
        row: usize,
        /// Label column.
        column: usize,
    },
    /// There are no labels (no columns, or no faces).
    #[error("no labels: {what}")]
    NoLabels {
        /// What is empty.
        what: &'static str,
    },
    /// A label is not one of the known label ids.
    #[error("label {label} is not among the {n_labels} known labels")]
    UnknownLabel {
        /// The label.
        label: usize,
        /// How many labels are known.
        n_labels: usize,
    },
    /// A parameter is out of its range.
    #[error("parameter {name} = {value} is out of range ({range})")]
    BadParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range in words.
        range: &'static str,
    },
    /// The refinement's sparse matrix could not be factorised.
    #[error("factorising the boundary refinement's diffusion: {reason}")]
    Factorisation {
        /// faer's message.
        reason: String,
    },
    /// The transfer of the indicator functions failed.
    #[error("transferring the part indicators: {0}")]
    Transfer(#[from] TransferError),
}

impl SegmentError {
    /// Whether this is a numerical failure (the refinement's factorisation
    /// failed on valid input), not bad labels, sizes or parameters.
    pub fn is_numerical(&self) -> bool {
        matches!(self, SegmentError::Factorisation { .. })
    }
}
