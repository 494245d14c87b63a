//! [`Error`]: the one error type of the façade. The component crates keep
//! their own; each converts into a variant here that keeps it as the source.

/// Everything the façade can fail with.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or writing a file.
    #[error(transparent)]
    Io(#[from] modlat_io::IoError),
    /// An invalid mesh.
    #[error(transparent)]
    Mesh(#[from] modlat_mesh::MeshError),
    /// Operators or the eigensolve.
    #[error(transparent)]
    Laplace(#[from] modlat_laplace::LaplaceError),
    /// A descriptor spec or its computation.
    #[error(transparent)]
    Descriptors(#[from] modlat_descriptors::DescriptorError),
    /// Modules, collections, transport.
    #[error(transparent)]
    Latent(#[from] modlat_latent::LatentError),
    /// A collection directory (lock, journal, check, repair).
    #[error(transparent)]
    Collection(#[from] modlat_collection::CollectionError),
    /// The transfer seam (any method).
    #[error(transparent)]
    Transfer(#[from] modlat_transfer::TransferError),
    /// Functional maps.
    #[error(transparent)]
    Fmap(#[from] modlat_fmap::FmapError),
    /// Pairwise matching (hypotheses, smooth shells, confidence).
    #[error(transparent)]
    Match(#[from] modlat_match::MatchError),
    /// Normalisation and the SVD dictionary.
    #[error(transparent)]
    Dictionary(#[from] modlat_dictionary::DictionaryError),
    /// Labels, indicators and the segmentation cleanups.
    #[error(transparent)]
    Segment(#[from] modlat_segment::SegmentError),
    /// Latent functional bases and maps across a collection.
    #[error(transparent)]
    Network(#[from] modlat_network::NetworkError),
    /// The extrinsic alignments (options, input, or a numerical failure).
    #[error(transparent)]
    Align(#[from] modlat_align::AlignError),
    /// Error metrics.
    #[error(transparent)]
    Eval(#[from] modlat_eval::EvalError),
    /// Building one shape's module.
    #[error("building the module of {shape}: {source}")]
    Module {
        /// The shape.
        shape: String,
        /// What failed.
        #[source]
        source: modlat_latent::LatentError,
    },
    /// A configuration value out of its range.
    #[error("invalid method option '{field}': {why}")]
    Config {
        /// The option.
        field: String,
        /// Why it is refused.
        why: String,
    },
    /// A module's spec is not a resolved descriptor spec of this library.
    #[error("module '{module}' does not store a resolved descriptor spec: {why}")]
    SpecKey {
        /// The module's name.
        module: String,
        /// Why it could not be read.
        why: String,
    },
}

impl Error {
    /// Whether the failure is numerical: valid input and options, but a
    /// decomposition that failed at run time or an iterative solver that
    /// stopped short (as opposed to a bad file, mesh or option, which
    /// [`Error::Config`] and the component errors name). Each component error
    /// says the same of itself (`is_numerical` on `FmapError`, `LaplaceError`,
    /// `AlignError`, ...); a transfer method's own error is looked through.
    pub fn is_numerical(&self) -> bool {
        match self {
            Error::Laplace(e) => e.is_numerical(),
            Error::Descriptors(e) => e.is_numerical(),
            Error::Latent(e) | Error::Module { source: e, .. } => e.is_numerical(),
            Error::Collection(modlat_collection::CollectionError::Latent(e)) => e.is_numerical(),
            Error::Transfer(e) => transfer_is_numerical(e),
            Error::Fmap(e) => e.is_numerical(),
            Error::Match(e) => e.is_numerical(),
            Error::Dictionary(e) => e.is_numerical(),
            Error::Segment(modlat_segment::SegmentError::Transfer(e)) => transfer_is_numerical(e),
            Error::Segment(e) => e.is_numerical(),
            Error::Align(e) => e.is_numerical(),
            Error::Network(e) => e.is_numerical(),
            Error::Io(_)
            | Error::Mesh(_)
            | Error::Collection(_)
            | Error::Eval(_)
            | Error::Config { .. }
            | Error::SpecKey { .. } => false,
        }
    }
}

/// Whether a transfer failed numerically: the method's own error (the
/// latent transport's, the functional map's), looked up by its type.
fn transfer_is_numerical(e: &modlat_transfer::TransferError) -> bool {
    let modlat_transfer::TransferError::Method { source, .. } = e else { return false };
    if let Some(e) = source.downcast_ref::<modlat_latent::LatentError>() {
        e.is_numerical()
    } else if let Some(e) = source.downcast_ref::<modlat_fmap::FmapError>() {
        e.is_numerical()
    } else {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::Error;

    #[test]
    fn numerical_failures_are_told_apart_from_configuration_errors() {
        let numerical = Error::from(modlat_align::AlignError::Numerical {
            step: "ICP rotation (SVD)",
            why: "no convergence".into(),
        });
        assert!(numerical.is_numerical());
        assert!(numerical.to_string().starts_with("numerical failure in ICP rotation (SVD)"), "{numerical}");
        let cg = Error::from(modlat_fmap::FmapError::NotConverged {
            solver: "masked Sylvester conjugate gradients",
            iterations: 300,
            residual: 1e-3,
            accepted: 1e-8,
        });
        assert!(cg.is_numerical());
        assert!(cg.to_string().contains("stopped after 300 iterations"), "{cg}");
        let lanczos = Error::from(modlat_laplace::LaplaceError::NotConverged { converged: 3, k: 10, restarts: 25 });
        assert!(lanczos.is_numerical());
        let degenerate = Error::from(modlat_laplace::LaplaceError::ZeroMass { vertex: 4 });
        assert!(!degenerate.is_numerical());
        let pca =
            modlat_embedding::EmbeddingError::Numerical { step: "PCA (thin SVD)".into(), why: "no convergence".into() };
        let module = Error::Module { shape: "wolf0".into(), source: modlat_latent::LatentError::Embedding(pca) };
        assert!(module.is_numerical(), "{module}");
        // A method's own error inside the transfer seam is looked through.
        let singular = modlat_transfer::TransferError::method("fmap", modlat_fmap::FmapError::SingularRow { row: 7 });
        assert!(Error::from(singular).is_numerical());
        let sizes = modlat_transfer::TransferError::method(
            "fmap",
            modlat_fmap::FmapError::ShapeMismatch { what: "3 rows, 4 expected".into() },
        );
        assert!(!Error::from(sizes).is_numerical());
        assert!(Error::from(modlat_match::MatchError::Numerical { what: "shell fit (Cholesky)" }).is_numerical());
        let option = modlat_match::MatchError::BadOption { name: "shells", why: "must be at least 1".into() };
        assert!(!Error::from(option).is_numerical());
        let config = Error::Config { field: "route".into(), why: "unknown".into() };
        assert!(!config.is_numerical());
        let option =
            Error::from(modlat_align::AlignError::Options { field: "deform.smoothness".into(), why: "< 0".into() });
        assert!(!option.is_numerical());
    }
}
