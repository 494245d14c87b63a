//! The error type of the alignment crate: bad options, unusable input and
//! numerical failures are told apart.

/// Why an alignment could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum AlignError {
    /// An option out of its range (a configuration error).
    #[error("invalid alignment option '{field}': {why}")]
    Options {
        /// The option, e.g. `deform.smoothness`.
        field: String,
        /// Why it is refused.
        why: String,
    },
    /// An input that no alignment can use (a mesh without area, a spectrum of another mesh).
    #[error("unusable {what}: {why}")]
    Input {
        /// Which input (`source mesh`, `target spectrum`, ...).
        what: &'static str,
        /// What is wrong with it.
        why: String,
    },
    /// A numerical step failed on valid input and options (a decomposition
    /// that did not converge, a system that is singular at run time).
    #[error("numerical failure in {step}: {why}")]
    Numerical {
        /// The step (`ICP rotation (SVD)`, `affine fit (Cholesky)`, ...).
        step: &'static str,
        /// What went wrong.
        why: String,
    },
    /// The nearest-neighbour search.
    #[error(transparent)]
    Search(#[from] modlat_fmap::FmapError),
    /// Building the point map.
    #[error(transparent)]
    Map(#[from] modlat_transfer::TransferError),
}
