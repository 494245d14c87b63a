//! The error type of the io crate: every variant names the file it is about.

use std::path::PathBuf;

use modlat_mesh::MeshError;

/// Why a file could not be read or written.
///
/// Every variant carries the path; text formats also carry the 1-based line.
/// `Display` reads like `path/to/file.off:12: expected 3 vertex coordinates, found "1.0 abc"`.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The file could not be opened or read.
    #[error("{}: cannot read: {source}", path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A text file has a bad token or record at a known line.
    #[error("{}:{line}: {reason}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What was wrong.
        reason: String,
    },
    /// The file is not in the expected format (bad magic, truncated binary data, unsupported variant).
    #[error("{}: {reason}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
    /// The file parsed, but the data is not a valid [`modlat_mesh::TriMesh`].
    #[error("{}: invalid mesh: {source}", path.display())]
    Mesh {
        /// The file.
        path: PathBuf,
        /// The mesh-level problem (it names the face or vertex).
        source: MeshError,
    },
    /// Writing the file (or renaming the temporary file into place) failed.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Data handed to a writer (or found in a file) does not fit together: lengths, shapes, NaN values.
    #[error("{}: {reason}", path.display())]
    Mismatch {
        /// The file being written or read.
        path: PathBuf,
        /// What does not fit.
        reason: String,
    },
    /// The file extension does not name a supported mesh format.
    #[error("{}: unknown mesh extension {extension:?} (supported: .off, .obj, .ply)", path.display())]
    UnknownExtension {
        /// The file.
        path: PathBuf,
        /// The extension found (empty if there is none).
        extension: String,
    },
    /// The shared data directory is missing although `MODLAT_REQUIRE_DATA` asks for it.
    #[error("{}: data directory not found, and MODLAT_REQUIRE_DATA is set (set MODLAT_DATA to the data directory)", path.display())]
    DataMissing {
        /// The directory looked for.
        path: PathBuf,
    },
    /// An in-memory array was built with a shape that does not match its data length.
    #[error("array shape {shape:?} needs {expected} values, but {len} were given")]
    Shape {
        /// The requested shape.
        shape: Vec<usize>,
        /// Product of the shape.
        expected: usize,
        /// Number of values given.
        len: usize,
    },
}

impl IoError {
    pub(crate) fn parse(path: &std::path::Path, line: usize, reason: impl Into<String>) -> Self {
        Self::Parse { path: path.to_path_buf(), line, reason: reason.into() }
    }

    pub(crate) fn format(path: &std::path::Path, reason: impl Into<String>) -> Self {
        Self::Format { path: path.to_path_buf(), reason: reason.into() }
    }

    pub(crate) fn mismatch(path: &std::path::Path, reason: impl Into<String>) -> Self {
        Self::Mismatch { path: path.to_path_buf(), reason: reason.into() }
    }
}
