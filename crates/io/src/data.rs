//! Where the shared real-data directory is (the meshes and ground truth the
//! data tests, benches and experiments read), and the one rule for when it is
//! missing: skip, unless `MODLAT_REQUIRE_DATA` asks for it.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use crate::IoError;

/// The environment variable naming the data directory.
pub const DATA_ENV: &str = "MODLAT_DATA";
/// The environment variable that turns a missing data directory into an error (CI sets it):
/// set to anything but empty or `0`, the data is required ([`data_required`]).
pub const REQUIRE_DATA_ENV: &str = "MODLAT_REQUIRE_DATA";
/// The environment variable naming a file where skipped data tests are logged, one line each
/// (`cargo xtask test` sets it, then counts and prints them).
pub const SKIP_LOG_ENV: &str = "MODLAT_SKIP_LOG";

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
    check_data_dir(shared_data_dir(), data_required())
}

/// Whether `MODLAT_REQUIRE_DATA` asks for the real data: set to anything but
/// empty or `0`. The one reading of the variable (the Python tests read it the same way).
pub fn data_required() -> bool {
    required(std::env::var_os(REQUIRE_DATA_ENV))
}

fn required(env: Option<OsString>) -> bool {
    env.is_some_and(|v| !v.is_empty() && v != "0")
}

/// The shared data directory for a data test: `Some` when present; when
/// missing, `None` after [`record_skip`] (the test returns early), or
/// [`IoError::DataMissing`] when [`data_required`].
pub fn data_for_test() -> Result<Option<PathBuf>, IoError> {
    let found = require_shared_data()?;
    if found.is_none() {
        record_skip(&format!("shared data not found at {} (set MODLAT_DATA)", shared_data_dir().display()));
    }
    Ok(found)
}

/// Says that the running data test skips, and why: on stderr, and as a line
/// `test<TAB>why` appended to `$MODLAT_SKIP_LOG` when it is set (the test is
/// the current thread's name, which the test harness sets to the test's path).
pub fn record_skip(why: &str) {
    let log = std::env::var_os(SKIP_LOG_ENV).filter(|v| !v.is_empty()).map(PathBuf::from);
    record_skip_to(log.as_deref(), why);
}

fn record_skip_to(log: Option<&Path>, why: &str) {
    let test = std::thread::current().name().unwrap_or("?").to_string();
    eprintln!("skipped {test}: {why}");
    if let Some(log) = log {
        use std::io::Write;
        let line = format!("{test}\t{why}\n");
        // A log that cannot be written loses the count, not the test.
        if let Ok(mut f) = std::fs::OpenOptions::new().create(true).append(true).open(log) {
            let _ = f.write_all(line.as_bytes());
        }
    }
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

    #[test]
    fn a_skip_is_logged_under_the_test_s_name() {
        let log = std::env::temp_dir().join(format!("modlat-skips-{}.log", std::process::id()));
        let _ = std::fs::remove_file(&log);
        record_skip_to(Some(&log), "psb not found");
        record_skip_to(Some(&log), "faust_5k not found");
        let text = std::fs::read_to_string(&log).unwrap();
        let _ = std::fs::remove_file(&log);
        let name = "data::tests::a_skip_is_logged_under_the_test_s_name";
        assert_eq!(text, format!("{name}\tpsb not found\n{name}\tfaust_5k not found\n"));
    }
}
