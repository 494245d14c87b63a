//! The error type of the descriptors crate.

use modlat_laplace::LaplaceError;

/// Why a descriptor could not be parsed, resolved or computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DescriptorError {
    /// A spec string could not be parsed.
    #[error("descriptor spec {spec:?}, at byte {position} ({token:?}): {reason}")]
    Spec {
        /// The whole spec string.
        spec: String,
        /// Byte offset of the offending token in `spec`.
        position: usize,
        /// The offending token.
        token: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A TOML spec could not be read.
    #[error("descriptor spec (TOML): {0}")]
    Toml(String),
    /// A parameter is out of its domain (e.g. a negative time).
    #[error("{family}: {reason}")]
    BadParameter {
        /// The family (e.g. `hks`).
        family: String,
        /// What is wrong.
        reason: String,
    },
    /// The descriptor needs an input the caller did not provide.
    #[error("{descriptor} needs {needs}, which was not provided")]
    MissingInput {
        /// The descriptor's name.
        descriptor: String,
        /// What it needs (e.g. `a spectrum`).
        needs: &'static str,
    },
    /// The spectrum has no usable non-zero eigenvalue to choose scales from.
    #[error("{family}: the spectrum has {k} eigenpairs and {nonzero} non-zero eigenvalues; need at least {needed}")]
    SpectrumTooShort {
        /// The family choosing scales.
        family: String,
        /// Eigenpairs in the spectrum.
        k: usize,
        /// Eigenvalues above the zero threshold.
        nonzero: usize,
        /// How many are needed.
        needed: usize,
    },
    /// Inputs disagree in size (e.g. a spectrum of another mesh).
    #[error("shape mismatch: {what}")]
    ShapeMismatch {
        /// What disagreed.
        what: String,
    },
    /// A column is constant, so min-max normalisation is undefined.
    #[error("column {index} ({column}) is constant (= {value:e}); it cannot be min-max normalised")]
    ConstantColumn {
        /// Column index.
        index: usize,
        /// Column name.
        column: String,
        /// Its value.
        value: f64,
    },
    /// A column holds a NaN or an infinity.
    #[error("column {index} ({column}) is not finite at vertex {vertex}")]
    NonFinite {
        /// Column index.
        index: usize,
        /// Column name.
        column: String,
        /// First offending vertex.
        vertex: usize,
    },
    /// A column index is out of range.
    #[error("column index {index} out of range ({n_columns} columns)")]
    ColumnOutOfRange {
        /// The index asked for.
        index: usize,
        /// Number of columns.
        n_columns: usize,
    },
    /// A vertex or face index (of an indicator) is out of range.
    #[error("{what} index {index} out of range ({len})")]
    IndexOutOfRange {
        /// `vertex` or `face`.
        what: &'static str,
        /// The index.
        index: usize,
        /// The number of elements.
        len: usize,
    },
    /// The sparse Cholesky factorisation of `M + tL` failed.
    #[error("factoring M + tL at t = {t:e} failed: {reason}")]
    Factorization {
        /// The diffusion time.
        t: f64,
        /// The factorisation's reason.
        reason: String,
    },
    /// A Laplacian or mass matrix could not be built.
    #[error(transparent)]
    Laplace(#[from] LaplaceError),
    /// Geodesic distances (the heat method) could not be computed.
    #[error("geodesic distances: {0}")]
    Geodesic(#[from] modlat_geodesic::GeodesicError),
}

impl DescriptorError {
    /// Whether this is a numerical failure (a factorisation, the eigensolver
    /// or the heat method failed on valid input), not a bad spec, parameter or input.
    pub fn is_numerical(&self) -> bool {
        match self {
            DescriptorError::Factorization { .. } => true,
            DescriptorError::Laplace(e) => e.is_numerical(),
            DescriptorError::Geodesic(e) => e.is_numerical(),
            _ => false,
        }
    }
}
