//! The error type of the synchronisation crate.

/// Why a map synchronisation could not be set up or solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SyncError {
    /// A shape index is out of range.
    #[error("shape {shape} is out of range for a problem of {n_shapes} shapes")]
    ShapeOutOfRange {
        /// The offending shape index.
        shape: usize,
        /// Shapes in the problem.
        n_shapes: usize,
    },
    /// A map from a shape to itself was given (its block is the identity by definition).
    #[error("a map from shape {shape} to itself was given; diagonal blocks are fixed to the identity")]
    SelfMap {
        /// The shape.
        shape: usize,
    },
    /// A map does not have one entry per point of its source shape.
    #[error("map {from} -> {to} has {found} entries, shape {from} has {expected} points")]
    MapLength {
        /// Source shape.
        from: usize,
        /// Target shape.
        to: usize,
        /// Points of the source shape.
        expected: usize,
        /// Entries given.
        found: usize,
    },
    /// A map sends a point beyond the target's points.
    #[error("map {from} -> {to} sends point {point} to {image}, shape {to} has {n_points} points")]
    ImageOutOfRange {
        /// Source shape.
        from: usize,
        /// Target shape.
        to: usize,
        /// Source point.
        point: usize,
        /// Its image.
        image: usize,
        /// Points of the target shape.
        n_points: usize,
    },
    /// A shape has no points, or the problem has fewer than two shapes.
    #[error("{what}")]
    Empty {
        /// What is empty.
        what: &'static str,
    },
    /// An option is out of its range.
    #[error("option {name} = {value} is out of range ({range})")]
    BadOption {
        /// Option name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The admissible range.
        range: &'static str,
    },
    /// The block matrix is too large for a dense eigendecomposition per iteration.
    #[error("the block matrix would be {size} × {size}; the limit is {limit}")]
    TooLarge {
        /// Σ m_i.
        size: usize,
        /// The limit.
        limit: usize,
    },
    /// The eigendecomposition of the PSD projection failed, or produced non-finite values.
    #[error("the eigendecomposition of the {size} × {size} PSD projection failed at iteration {iteration}")]
    Eigen {
        /// Σ m_i.
        size: usize,
        /// ADMM iteration.
        iteration: usize,
    },
}

impl SyncError {
    /// Whether this is a numerical failure (the PSD projection's
    /// eigendecomposition failed or went non-finite), not a bad input or option.
    pub fn is_numerical(&self) -> bool {
        matches!(self, SyncError::Eigen { .. })
    }
}
