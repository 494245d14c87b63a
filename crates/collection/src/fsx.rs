//! File-system primitives of a collection directory: the advisory lock of the
//! directory ([`DirLock`], flock through `fs4`: released by the kernel when
//! its holder dies, so a stale lock never blocks the next writer), temporary
//! files that carry a lock of their own while their writer lives ([`Temp`]),
//! and directory syncs.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use fs4::FileExt;

use crate::CollectionError;

/// File name of the lock file inside a collection directory: empty, never
/// removed (removing a lock file races with its next user).
pub const LOCK: &str = "collection.lock";

/// A held lock of a collection directory (exclusive or shared); dropping it
/// closes the file, which releases the lock.
pub(crate) struct DirLock {
    _file: File,
}

fn lock_error(path: &Path) -> impl FnOnce(std::io::Error) -> CollectionError + '_ {
    move |source| CollectionError::Lock { path: path.to_path_buf(), source }
}

/// Takes the exclusive lock of `dir` (creating the lock file), waiting while
/// another writer or reader holds it.
pub(crate) fn exclusive(dir: &Path) -> Result<DirLock, CollectionError> {
    let path = dir.join(LOCK);
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(CollectionError::io(&path))?;
    FileExt::lock(&file).map_err(lock_error(&path))?;
    Ok(DirLock { _file: file })
}

/// Takes the shared lock of `dir`, waiting while a writer holds the
/// exclusive one. `None` when there is no lock file and none can be made
/// (a read-only copy of a collection: then no writer can be at work in it).
pub(crate) fn shared(dir: &Path) -> Result<Option<DirLock>, CollectionError> {
    let path = dir.join(LOCK);
    let file = match OpenOptions::new().read(true).write(true).create(true).truncate(false).open(&path) {
        Ok(f) => f,
        Err(_) => match File::open(&path) {
            Ok(f) => f,
            Err(_) => return Ok(None),
        },
    };
    FileExt::lock_shared(&file).map_err(lock_error(&path))?;
    Ok(Some(DirLock { _file: file }))
}

/// Whether a file is locked by a live process: `Some(true)` held,
/// `Some(false)` free (its writer is gone), `None` when it cannot be opened.
pub(crate) fn is_locked(path: &Path) -> Option<bool> {
    let file = OpenOptions::new().read(true).write(true).open(path).ok()?;
    match FileExt::try_lock(&file) {
        Ok(()) => Some(false),
        Err(fs4::TryLockError::WouldBlock) => Some(true),
        Err(fs4::TryLockError::Error(_)) => None,
    }
}

/// Syncs a directory, so that a rename or a new file in it survives a power
/// loss. Not every platform can open a directory (Windows cannot; its
/// renames are journaled by NTFS), so that case is skipped.
pub(crate) fn sync_dir(dir: &Path) -> Result<(), CollectionError> {
    match File::open(dir) {
        Ok(d) => d.sync_all().or_else(|e| if cfg!(unix) { Err(e) } else { Ok(()) }).map_err(CollectionError::io(dir)),
        Err(_) if !cfg!(unix) => Ok(()),
        Err(e) => Err(CollectionError::Io { path: dir.to_path_buf(), source: e }),
    }
}

/// Whether `name` is one of the temporary files this crate makes
/// (`.<stem>.<process>-<nonce>-<count>.tmp`), and not some other dot file.
pub(crate) fn is_temp_name(name: &str) -> bool {
    let Some(inner) = name.strip_prefix('.').and_then(|n| n.strip_suffix(".tmp")) else { return false };
    let Some((stem, tag)) = inner.rsplit_once('.') else { return false };
    let parts: Vec<&str> = tag.split('-').collect();
    !stem.is_empty()
        && parts.len() == 3
        && parts[0].bytes().all(|b| b.is_ascii_digit())
        && parts[1].bytes().all(|b| b.is_ascii_hexdigit())
        && parts[2].bytes().all(|b| b.is_ascii_digit())
        && parts.iter().all(|p| !p.is_empty())
}

/// A temporary file in a collection directory, locked while its writer
/// lives; removed when dropped unless [`Temp::persist`]ed. A writer killed
/// part-way leaves it unlocked, which is how `check` tells it from one that
/// is still being written.
pub(crate) struct Temp {
    path: PathBuf,
    file: Option<File>,
    persisted: bool,
}

static COUNTER: AtomicU64 = AtomicU64::new(0);

impl Temp {
    /// A new, empty, locked temporary file for `stem` in `dir`. A caller that
    /// does not hold the directory's exclusive lock holds its shared lock
    /// around this (see [`Temp::create_guarded`]), so that a repair, which
    /// removes unlocked temporary files under the exclusive lock, never sees
    /// one between its creation and its lock.
    pub(crate) fn create(dir: &Path, stem: &str) -> Result<Self, CollectionError> {
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        loop {
            let n = COUNTER.fetch_add(1, Ordering::Relaxed);
            let path = dir.join(format!(".{stem}.{}-{:x}-{n}.tmp", std::process::id(), nanos as u64));
            match OpenOptions::new().read(true).write(true).create_new(true).open(&path) {
                Ok(file) => {
                    // A new file no one else has opened: the lock is free.
                    FileExt::try_lock(&file).map_err(|e| CollectionError::Lock {
                        path: path.clone(),
                        source: std::io::Error::other(e.to_string()),
                    })?;
                    return Ok(Self { path, file: Some(file), persisted: false });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(CollectionError::Io { path, source: e }),
            }
        }
    }

    /// [`Temp::create`] under the directory's shared lock.
    pub(crate) fn create_guarded(dir: &Path, stem: &str) -> Result<Self, CollectionError> {
        let _guard = shared(dir)?;
        Self::create(dir, stem)
    }

    /// Writes all of `bytes` and syncs them to the disk.
    pub(crate) fn write(&mut self, bytes: &[u8]) -> Result<(), CollectionError> {
        let path = &self.path;
        let file = self.file.as_mut().ok_or_else(|| CollectionError::Io {
            path: path.clone(),
            source: std::io::Error::other("temporary file already closed"),
        })?;
        file.write_all(bytes).and_then(|()| file.sync_all()).map_err(CollectionError::io(path))
    }

    /// Renames the file onto `to` (atomically replacing it) and syncs the
    /// directory. The file stays open (and locked) until the `Temp` is dropped.
    pub(crate) fn persist(&mut self, to: &Path) -> Result<(), CollectionError> {
        std::fs::rename(&self.path, to).map_err(CollectionError::io(to))?;
        self.persisted = true;
        if let Some(dir) = to.parent() {
            sync_dir(dir)?;
        }
        Ok(())
    }
}

impl Temp {
    /// Whether [`Temp::persist`] renamed the file.
    pub(crate) fn is_persisted(&self) -> bool {
        self.persisted
    }
}

impl Drop for Temp {
    fn drop(&mut self) {
        drop(self.file.take());
        if !self.persisted {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_file_names_are_told_from_other_dot_files() {
        let dir = std::env::temp_dir().join(format!("modlat-collection-fsx-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let temp = Temp::create(&dir, "wolf0.mlsm").unwrap();
        let name = temp.path.file_name().unwrap().to_str().unwrap().to_string();
        assert!(is_temp_name(&name), "{name}");
        assert_eq!(is_locked(&temp.path), Some(true), "held while its writer lives");
        drop(temp);
        assert!(!dir.join(&name).exists(), "removed when dropped unpersisted");
        for other in [".cache.tmp", ".notes.tmp", "wolf0.mlsm.tmp", ".a.1-x-2.tmp", ".a.1-ff.tmp", "..1-ff-2.tmp"] {
            assert!(!is_temp_name(other), "{other}");
        }
        assert!(is_temp_name(".collection.json.123-1a2b-0.tmp"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
