//! Where the shared real-data directory is (the meshes and ground truth the
//! data tests, benches and experiments read), and the one rule for when it is
//! missing: skip, unless `MODLAT_REQUIRE_DATA` asks for it.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use crate::IoError;

/// The environment variable naming the data directory.
pub const DATA_ENV: &str = "MODLAT_DATA";
/// The environment variable that turns a missing data directory into an error (CI sets it).
pub const REQUIRE_DATA_ENV: &str = "MODLAT_REQUIRE_DATA";

/// The shared data directory: `$MODLAT_DATA`, else `<workspace>/../shared/data`
/// (it may not exist: see [`require_shared_data`]).
pub fn shared_data_dir() -> PathBuf {
    data_dir_from(std::env::var_os(DATA_ENV))
}

fn data_dir_from(env: Option<OsString>) -> PathBuf {
    match env {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    }
}

/// [`shared_data_dir`] if it is a directory; `Ok(None)` if it is missing
/// (callers skip, saying so), or [`IoError::DataMissing`] if it is missing
/// and `MODLAT_REQUIRE_DATA` is set (to anything but empty or `0`).
pub fn require_shared_data() -> Result<Option<PathBuf>, IoError> {
    check_data_dir(shared_data_dir(), required(std::env::var_os(REQUIRE_DATA_ENV)))
}

fn required(env: Option<OsString>) -> bool {
    env.is_some_and(|v| !v.is_empty() && v != "0")
}

/// The rule of [`require_shared_data`] for a given directory.
pub fn check_data_dir(dir: PathBuf, required: bool) -> Result<Option<PathBuf>, IoError> {
    if dir.is_dir() {
        Ok(Some(dir))
    } else if required {
        Err(IoError::DataMissing { path: dir })
    } else {
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_env_var_wins_and_the_default_is_beside_the_workspace() {
        assert_eq!(data_dir_from(Some("/some/where".into())), PathBuf::from("/some/where"));
        let default = data_dir_from(None);
        assert!(default.ends_with("../../../shared/data"), "{}", default.display());
        assert_eq!(data_dir_from(Some("".into())), default);
    }

    #[test]
    fn a_missing_directory_is_skipped_unless_required() {
        let missing = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("no-such-data-dir");
        assert!(matches!(check_data_dir(missing.clone(), false), Ok(None)));
        let e = check_data_dir(missing.clone(), true).unwrap_err();
        assert!(matches!(&e, IoError::DataMissing { path } if *path == missing), "{e}");
        assert!(e.to_string().contains("MODLAT_REQUIRE_DATA"), "{e}");
        let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        assert_eq!(check_data_dir(here.clone(), true).unwrap(), Some(here));
        assert!(required(Some("1".into())) && !required(Some("0".into())) && !required(Some("".into())));
        assert!(!required(None));
    }
}
