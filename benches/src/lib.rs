//! Shared helpers for the criterion benches in `benches/benches/`: where the
//! shared data and the fixtures are, and the meshes every bench runs on.

use std::path::{Path, PathBuf};

use modlat_mesh::TriMesh;

/// The shared data directory ([`modlat_io::require_shared_data`]: `MODLAT_DATA`, or
/// `../shared/data` beside the repository), if present. A missing directory is a
/// skip (with a message), or a panic when `MODLAT_REQUIRE_DATA` is set.
pub fn data_dir() -> Option<PathBuf> {
    match modlat_io::require_shared_data() {
        Ok(Some(dir)) => Some(dir),
        Ok(None) => {
            eprintln!("shared data not found at {} (set MODLAT_DATA)", modlat_io::shared_data_dir().display());
            None
        }
        Err(e) => panic!("{e}"),
    }
}

/// A file of `fixtures/`.
pub fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures").join(name)
}

/// The bench meshes: the fixture wolf, and TOSCA cat0 when the shared data is
/// present. Each comes with its bench-id label (`wolf0`, `cat0`).
pub fn bench_meshes() -> Vec<(&'static str, TriMesh)> {
    let mut out = Vec::new();
    if let Ok(mesh) = modlat_io::read_mesh(&fixture("wolf0.off")) {
        out.push(("wolf0", mesh));
    }
    match data_dir().map(|d| d.join("tosca_hires/cat0.off")) {
        Some(path) if path.is_file() => match modlat_io::read_mesh(&path) {
            Ok(mesh) => out.push(("cat0", mesh)),
            Err(e) => eprintln!("skipping cat0: {e}"),
        },
        Some(path) => eprintln!("skipping cat0: {} not found", path.display()),
        None => eprintln!("skipping cat0"),
    }
    out
}
