//! The cotangent stiffness matrix.

use faer::sparse::Triplet;
use modlat_mesh::{TriMesh, cross, dot, norm, sub};

use crate::{LaplaceError, SparseMat};

/// The cotangent Laplacian `L` of `mesh`, |V| × |V|, symmetric positive
/// semi-definite: `L_ij = −(cot α_ij + cot β_ij) / 2` for an edge `ij` with
/// opposite angles `α_ij, β_ij`, and `L_ii = −Σ_j L_ij`, so `L · 1 = 0`.
///
/// `fᵀ L f = ∫ |∇f|²` for the piecewise-linear interpolant of `f`.
/// A zero-area face is an error ([`LaplaceError::DegenerateFace`]).
pub fn cotan_laplacian(mesh: &TriMesh) -> Result<SparseMat, LaplaceError> {
    let n = mesh.n_vertices();
    let mut triplets = Vec::with_capacity(mesh.n_faces() * 12);
    for (f, face) in mesh.faces().iter().enumerate() {
        let p = mesh.corners(f);
        let double_area = norm(cross(sub(p[1], p[0]), sub(p[2], p[0])));
        if !(double_area.is_finite() && double_area > 0.0) {
            return Err(LaplaceError::DegenerateFace { face: f });
        }
        for c in 0..3 {
            // Corner c is opposite the edge (i, j).
            let (i, j) = ((c + 1) % 3, (c + 2) % 3);
            let u = sub(p[i], p[c]);
            let v = sub(p[j], p[c]);
            // cot = cos / sin = (u·v) / |u × v|, and |u × v| = 2 * area.
            let w = 0.5 * dot(u, v) / double_area;
            let (vi, vj) = (face[i], face[j]);
            triplets.push(Triplet::new(vi, vj, -w));
            triplets.push(Triplet::new(vj, vi, -w));
            triplets.push(Triplet::new(vi, vi, w));
            triplets.push(Triplet::new(vj, vj, w));
        }
    }
    SparseMat::try_new_from_triplets(n, n, &triplets)
        .map_err(|e| LaplaceError::ShapeMismatch { what: format!("assembling L: {e:?}") })
}
