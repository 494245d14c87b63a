//! [`TransferError`]: what can go wrong when carrying functions.

/// Errors of the transfer seam and of its implementations.
#[derive(Debug, thiserror::Error)]
pub enum TransferError {
    /// A matrix or map has the wrong number of rows / entries.
    #[error("{what}: expected {expected}, found {found}")]
    ShapeMismatch {
        /// What was being checked.
        what: String,
        /// Expected count.
        expected: usize,
        /// Count found.
        found: usize,
    },
    /// A point map names a vertex that does not exist on its target shape.
    #[error("point map: vertex {vertex} maps to {image}, but the shape it maps to has {len} vertices")]
    ImageOutOfRange {
        /// Vertex of the shape the map is from.
        vertex: usize,
        /// Its (invalid) image.
        image: usize,
        /// Vertices of the shape the map is to.
        len: usize,
    },
    /// A value to transfer is NaN or infinite.
    #[error("function {column} has a non-finite value at vertex {row}")]
    NonFinite {
        /// Vertex.
        row: usize,
        /// Function (column).
        column: usize,
    },
    /// The method itself failed (its own error, with the method's name).
    #[error("{method}: {source}")]
    Method {
        /// Name of the transfer method.
        method: String,
        /// The method's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl TransferError {
    /// Wraps a method's own error.
    pub fn method(method: &str, source: impl std::error::Error + Send + Sync + 'static) -> Self {
        Self::Method { method: method.to_string(), source: Box::new(source) }
    }
}
