//! The error type of the matching crate.

/// Why a pair could not be matched.
#[derive(Debug, thiserror::Error)]
pub enum MatchError {
    /// An option is out of its range.
    #[error("invalid matching option {name}: {why}")]
    BadOption {
        /// The option.
        name: &'static str,
        /// What is wrong with its value.
        why: String,
    },
    /// A spectrum does not fit its mesh or holds too few eigenpairs.
    #[error("the {which} shape: {why}")]
    BadInput {
        /// "source" or "target".
        which: &'static str,
        /// What is wrong.
        why: String,
    },
    /// A dense factorisation or decomposition failed on the data (not on the options).
    #[error("numerical failure in {what}")]
    Numerical {
        /// Which step.
        what: &'static str,
    },
    /// A functional-map step failed.
    #[error(transparent)]
    Fmap(#[from] modlat_fmap::FmapError),
    /// Building the point map failed.
    #[error(transparent)]
    Transfer(#[from] modlat_transfer::TransferError),
}
