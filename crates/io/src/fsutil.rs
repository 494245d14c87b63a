//! File helpers shared by every format: whole-file reads, text decoding with line numbers, and
//! atomic writes (write `<path>.tmp`, then rename, so a failed write never destroys an existing file).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::IoError;

/// Reads the whole file.
pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>, IoError> {
    std::fs::read(path).map_err(|source| IoError::Open { path: path.to_path_buf(), source })
}

/// Reads the whole file as UTF-8 text (a leading byte-order mark is dropped).
pub(crate) fn read_text(path: &Path) -> Result<String, IoError> {
    let bytes = read_bytes(path)?;
    match String::from_utf8(bytes) {
        Ok(mut text) => {
            if text.starts_with('\u{feff}') {
                text.drain(..'\u{feff}'.len_utf8());
            }
            Ok(text)
        }
        Err(e) => {
            let valid = e.utf8_error().valid_up_to();
            let line = 1 + e.as_bytes()[..valid].iter().filter(|&&b| b == b'\n').count();
            Err(IoError::parse(path, line, "the file is not valid UTF-8 text"))
        }
    }
}

/// `<path>.tmp`: the file name with `.tmp` appended.
fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Writes a file atomically: `body` writes into `<path>.tmp`, which is renamed onto `path` only
/// when everything succeeded. On failure the temporary file is removed and `path` is untouched.
pub(crate) fn write_atomic(
    path: &Path,
    body: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<(), IoError> {
    let tmp = temp_path(path);
    let result = (|| {
        let file = File::create(&tmp)?;
        let mut writer = BufWriter::new(file);
        body(&mut writer)?;
        let file = writer.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        IoError::Write { path: path.to_path_buf(), source }
    })
}

/// Writes all `bytes` to `path` atomically: into `<path>.tmp` in the same
/// directory, synced, then renamed onto `path`. A failure (or a crash) part-way
/// leaves `path` as it was and removes the temporary file.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    write_atomic(path, |w| w.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A write that fails part-way leaves the previous file whole and no temporary file.
    #[test]
    fn failed_atomic_write_leaves_the_previous_file() {
        let dir = std::env::temp_dir().join(format!("modlat-io-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("data.bin");
        write_bytes_atomic(&path, b"previous contents").unwrap();
        let result = write_atomic(&path, |w| {
            w.write_all(b"half of the new")?;
            Err(std::io::Error::other("interrupted"))
        });
        assert!(matches!(result, Err(IoError::Write { .. })), "{result:?}");
        assert_eq!(std::fs::read(&path).unwrap(), b"previous contents");
        assert!(!temp_path(&path).exists());
        write_bytes_atomic(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn temp_path_appends_suffix() {
        assert_eq!(temp_path(Path::new("a/b.off")), PathBuf::from("a/b.off.tmp"));
    }
}
