//! [`CollectionError`]: everything a collection directory can fail with, each
//! variant naming the file or the shape it is about.

use std::path::PathBuf;

use modlat_latent::LatentError;

/// What went wrong with a collection directory.
#[derive(Debug, thiserror::Error)]
pub enum CollectionError {
    /// Reading, writing, renaming or removing a file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The advisory lock of the directory could not be taken (not because it
    /// is held: a held lock is waited for).
    #[error(
        "{}: cannot lock the collection: {source} (the file system must support flock; on NFS it needs \
         the lock manager, not a `nolock` or `local_lock` mount)",
        path.display()
    )]
    Lock {
        /// The lock file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The directory holds no manifest.
    #[error("{} is not a collection (no collection.json): create it with `modlat collection add DIR MESH --spec SPEC`", dir.display())]
    NotACollection {
        /// The directory.
        dir: PathBuf,
    },
    /// Creating a collection where there is one.
    #[error("{} already holds a collection", dir.display())]
    Exists {
        /// The directory.
        dir: PathBuf,
    },
    /// Adding a name that is already a member, without replacing it.
    #[error("a shape named '{name}' is already in the collection {} (--replace replaces it)", dir.display())]
    NameTaken {
        /// The directory.
        dir: PathBuf,
        /// The name.
        name: String,
    },
    /// The manifest or the journal does not read.
    #[error("{}: {what}", path.display())]
    Manifest {
        /// The manifest or journal file.
        path: PathBuf,
        /// What is wrong, and what to do.
        what: String,
    },
    /// A member's module file is not what its record says.
    #[error("{}: {what} (`modlat collection check` tells more)", path.display())]
    Member {
        /// The module file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// The collection changed between the start of a write computed from it
    /// and its commit (another writer added a member, or a re-solve committed
    /// a new generation): the write is refused, nothing changed.
    #[error("{}: {what}; nothing was written: run it again", dir.display())]
    Stale {
        /// The directory.
        dir: PathBuf,
        /// What changed.
        what: String,
    },
    /// A member has no file of a role (e.g. no functional basis).
    #[error("member '{name}' of {} has no {role} file{hint}", dir.display())]
    NoFile {
        /// The directory.
        dir: PathBuf,
        /// The member.
        name: String,
        /// The role.
        role: String,
        /// What to do.
        hint: String,
    },
    /// A module or manifest problem (spec mismatch, bad name, bad module file).
    #[error(transparent)]
    Latent(#[from] LatentError),
}

impl CollectionError {
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| Self::Io { path, source }
    }
}
