//! Hand-built test meshes with known segmentations (test builds only).

use modlat_mesh::TriMesh;
use modlat_mesh::primitives::cylinder;

/// Band of a height on the banded cylinder: `floor(z)`, the top ring in the last band.
pub fn band_of_height(z: f64) -> usize {
    (z + 1e-9).floor().max(0.0) as usize
}

/// An open cylinder of height `bands` (16 vertices per ring, 10 rings per
/// unit height) with every vertex labelled by its band `floor(z)` (the top
/// ring joins the last band).
pub fn banded_cylinder(bands: usize) -> (TriMesh, Vec<usize>) {
    let mesh = cylinder(1.0, bands as f64, 16, 10 * bands);
    let labels = mesh.positions().iter().map(|p| band_of_height(p[2]).min(bands - 1)).collect();
    (mesh, labels)
}
