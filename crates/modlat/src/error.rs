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
    /// Normalisation and the SVD dictionary.
    #[error(transparent)]
    Dictionary(#[from] modlat_dictionary::DictionaryError),
    /// Labels, indicators and the segmentation cleanups.
    #[error(transparent)]
    Segment(#[from] modlat_segment::SegmentError),
    /// Latent functional bases and maps across a collection.
    #[error(transparent)]
    Network(#[from] modlat_network::NetworkError),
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
