//! Fuzz target: the PLY mesh parser on arbitrary bytes, then validation and, for a valid
//! mesh, the full repair of what it parsed.
#![no_main]

use std::path::Path;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(raw) = modlat_io::parse_raw(Path::new("fuzz.ply"), data) else { return };
    let _ = modlat_mesh::validate(&raw.positions, &raw.faces);
    if let Ok(mesh) = modlat_mesh::TriMesh::new(raw.positions, raw.faces) {
        let _ = modlat_mesh::repair(&mesh, modlat_mesh::RepairOptions::all());
    }
});
