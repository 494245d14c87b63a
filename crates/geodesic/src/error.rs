//! The error type of the geodesic crate.

/// Why geodesic distances could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeodesicError {
    /// A source (or target) vertex does not exist.
    #[error("{what}: vertex {vertex} is out of range for a mesh of {n_vertices} vertices")]
    VertexOutOfRange {
        /// Which argument.
        what: &'static str,
        /// The offending index.
        vertex: usize,
        /// Vertices of the mesh.
        n_vertices: usize,
    },
    /// No source vertex was given.
    #[error("no source vertex given")]
    NoSources,
    /// A parameter is not finite and positive.
    #[error("parameter {name} = {value} must be finite and positive")]
    BadParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// Building the operators failed (degenerate face, unused vertex).
    #[error("operators: {0}")]
    Operators(#[from] modlat_laplace::LaplaceError),
    /// A sparse factorisation failed.
    #[error("factorising {what}: {reason}")]
    Factorisation {
        /// Which matrix.
        what: &'static str,
        /// Why.
        reason: String,
    },
    /// The heat method produced a non-finite value.
    #[error("the heat method produced a non-finite distance at vertex {vertex}")]
    NonFinite {
        /// The vertex.
        vertex: usize,
    },
}

impl GeodesicError {
    /// Whether this is a numerical failure (a factorisation failed, the heat
    /// method produced a non-finite distance, or the operators' own numerical
    /// failure), not a bad source vertex or parameter.
    pub fn is_numerical(&self) -> bool {
        match self {
            GeodesicError::Factorisation { .. } | GeodesicError::NonFinite { .. } => true,
            GeodesicError::Operators(e) => e.is_numerical(),
            _ => false,
        }
    }
}
