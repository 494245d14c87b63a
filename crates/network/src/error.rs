//! The error type of the network crate.

/// Why a latent basis, an add or a collection map could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum NetworkError {
    /// An option is out of its range.
    #[error("option {name} = {value}: {why}")]
    BadOption {
        /// The option.
        name: &'static str,
        /// Its value, as text.
        value: String,
        /// The range it must lie in.
        why: &'static str,
    },
    /// Arrays that must agree in size do not.
    #[error("{what}")]
    Shape {
        /// What disagrees, in words.
        what: String,
    },
    /// A member index is out of range, or an edge joins a member to itself.
    #[error("edge {from} -> {to}: {why}")]
    BadEdge {
        /// Source member.
        from: usize,
        /// Target member.
        to: usize,
        /// Why.
        why: String,
    },
    /// The map graph falls apart: maps between its parts have nothing to agree with.
    #[error(
        "the map graph has {components} connected components (members {example:?} are not linked to member 0): \
         add edges between them"
    )]
    Disconnected {
        /// Number of components.
        components: usize,
        /// Some members outside the component of member 0.
        example: Vec<usize>,
    },
    /// A non-finite number in an input or a result.
    #[error("non-finite values in {what}")]
    NonFinite {
        /// Where.
        what: String,
    },
    /// The eigensolver of the block matrix failed.
    #[error("the latent basis eigenproblem ({size} unknowns, {wanted} vectors) failed: {source}")]
    Eigen {
        /// Unknowns.
        size: usize,
        /// Vectors wanted.
        wanted: usize,
        /// The solver's error.
        #[source]
        source: modlat_laplace::LaplaceError,
    },
    /// Nearest-neighbour search failed.
    #[error(transparent)]
    Fmap(#[from] modlat_fmap::FmapError),
    /// A transfer was refused.
    #[error(transparent)]
    Transfer(#[from] modlat_transfer::TransferError),
    /// A basis or edge file could not be read.
    #[error("{what}")]
    Format {
        /// What is wrong with the bytes, naming the upgrade when it is a version.
        what: String,
    },
}

impl NetworkError {
    /// Whether this is a numerical failure (an eigensolve or a nearest-neighbour search that
    /// failed at run time) rather than bad input or options.
    pub fn is_numerical(&self) -> bool {
        match self {
            NetworkError::Eigen { source, .. } => source.is_numerical(),
            NetworkError::Fmap(e) => e.is_numerical(),
            NetworkError::BadOption { .. }
            | NetworkError::Shape { .. }
            | NetworkError::BadEdge { .. }
            | NetworkError::Disconnected { .. }
            | NetworkError::NonFinite { .. }
            | NetworkError::Transfer(_)
            | NetworkError::Format { .. } => false,
        }
    }
}
