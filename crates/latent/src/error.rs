//! The error type of the latent crate.

use modlat_deembed::DeembedError;
use modlat_dictionary::DictionaryError;
use modlat_embedding::EmbeddingError;

/// Everything that can go wrong building, storing or transporting with shape modules.
#[derive(Debug, thiserror::Error)]
pub enum LatentError {
    /// Dictionary stage (normalisation, SVD, encode/decode).
    #[error("dictionary: {0}")]
    Dictionary(#[from] DictionaryError),
    /// Embedding stage.
    #[error("embedding: {0}")]
    Embedding(#[from] EmbeddingError),
    /// De-embedding stage.
    #[error("de-embedding: {0}")]
    Deembed(#[from] DeembedError),
    /// Two modules (or a module and a collection) use different descriptor specs.
    #[error(
        "descriptor spec mismatch: '{}' vs '{}' (modules correspond only when their descriptors were computed at the \
         same absolute scales: build the second from the first's resolved spec, `modlat build --spec-from FIRST.mlsm`)",
        short(left),
        short(right)
    )]
    SpecMismatch {
        /// The first spec.
        left: String,
        /// The second spec.
        right: String,
    },
    /// Modules with different numbers of training descriptors.
    #[error("modules have {left} and {right} training descriptors; transport needs the same descriptors on both")]
    DescriptorCountMismatch {
        /// Descriptors of the source.
        left: usize,
        /// Descriptors of the target.
        right: usize,
    },
    /// A transport produced a non-finite value (never returned as data).
    #[error("transported function {function} is not finite at target vertex {vertex}")]
    NonFiniteResult {
        /// Function (column).
        function: usize,
        /// Target vertex.
        vertex: usize,
    },
    /// An input has the wrong size.
    #[error("{what}: expected {expected}, found {found}")]
    ShapeMismatch {
        /// Which input.
        what: String,
        /// Expected size.
        expected: usize,
        /// Size found.
        found: usize,
    },
    /// The SVD of an embedding matrix failed.
    #[error("SVD of the {what} did not converge")]
    SvdFailed {
        /// Which matrix.
        what: &'static str,
    },
    /// Every training descriptor was dropped by rank completion.
    #[error("rank completion kept no training descriptor (tolerance {tolerance:e})")]
    NothingKept {
        /// Tolerance used.
        tolerance: f64,
    },
    /// A module file is not a module file.
    #[error(
        "not a modlat shape-module file: it starts with {:?}, expected {:?}",
        String::from_utf8_lossy(found),
        String::from_utf8_lossy(crate::MAGIC)
    )]
    BadMagic {
        /// The first bytes found.
        found: Vec<u8>,
    },
    /// A module file of another format version.
    #[error("shape-module file has format version {found}; this build reads version {supported}")]
    UnsupportedVersion {
        /// Version in the file.
        found: u32,
        /// Version this build reads.
        supported: u32,
    },
    /// A module file is shorter than its header says.
    #[error("shape-module file is truncated: {what} needs {needed} bytes, {available} available")]
    Truncated {
        /// Which part.
        what: &'static str,
        /// Bytes needed.
        needed: u64,
        /// Bytes available.
        available: u64,
    },
    /// The checksum does not match the content.
    #[error(
        "shape-module file is corrupt: it stores checksum {stored:016x}, but its header and payload hash to \
         {computed:016x} (FNV-1a 64)"
    )]
    Checksum {
        /// Stored checksum.
        stored: u64,
        /// Computed checksum.
        computed: u64,
    },
    /// The header or an array is inconsistent.
    #[error("bad shape-module file: {what}")]
    BadFile {
        /// What is wrong.
        what: String,
    },
    /// A collection problem (missing member, duplicate name, bad manifest).
    #[error("collection: {what}")]
    Collection {
        /// What is wrong.
        what: String,
    },
}

/// A spec shortened for messages (resolved specs list every scale).
fn short(spec: &str) -> String {
    const MAX: usize = 72;
    if spec.chars().count() <= MAX {
        spec.to_string()
    } else {
        let head: String = spec.chars().take(MAX).collect();
        format!("{head}… ({} chars)", spec.chars().count())
    }
}

impl LatentError {
    /// Whether this is a numerical failure: valid input and options, but an
    /// SVD, an embedding's decomposition or the de-embedding solver failed at
    /// run time, or a transport produced a non-finite value. A mismatched
    /// spec, size or file is not one.
    pub fn is_numerical(&self) -> bool {
        match self {
            LatentError::Dictionary(e) => e.is_numerical(),
            LatentError::Embedding(e) => e.is_numerical(),
            LatentError::Deembed(e) => e.is_numerical(),
            LatentError::SvdFailed { .. } | LatentError::NonFiniteResult { .. } => true,
            _ => false,
        }
    }
}
