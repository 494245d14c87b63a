//! Helpers shared by the integration tests: scratch directories and the shared data location.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// A scratch directory under the system temp dir, removed again when dropped.
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A fresh scratch directory for one test.
pub fn scratch(test: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("modlat-io-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    Scratch(dir)
}

/// Writes `contents` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, contents: impl AsRef<[u8]>) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, contents).expect("write test file");
    path
}

/// The shared data directory ([`modlat_io::require_shared_data`]): `None` (with a skip message)
/// if absent; a panic if absent while `MODLAT_REQUIRE_DATA` is set.
pub fn data_dir() -> Option<PathBuf> {
    // MODLAT_REQUIRE_DATA is set: a missing data directory fails the test.
    modlat_io::data_for_test().unwrap_or_else(|e| panic!("{e}"))
}

/// The workspace fixtures directory.
pub fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures")
}

/// This crate's test data (NumPy-written files, see tests/data/make_fixtures.py).
pub fn test_data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}
