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
    assemble(n, &triplets, "L")
}

/// The `n × n` sparse matrix of `triplets`, duplicates summed — the same pattern
/// and the same bits as `SparseMat::try_new_from_triplets`, which buckets the
/// triplets by column (a counting sort), sorts each bucket of indices by row
/// (`sort_unstable`) and sums duplicates in that order, then copies the result
/// once more through its generic path. Here the buckets are sorted the same way
/// and the values summed while the matrix is built, which halves the cost for
/// the twelve triplets per face of a mesh operator.
pub(crate) fn assemble(
    n: usize,
    triplets: &[Triplet<usize, usize, f64>],
    name: &str,
) -> Result<SparseMat, LaplaceError> {
    if let Some(t) = triplets.iter().find(|t| t.row >= n || t.col >= n) {
        return Err(LaplaceError::ShapeMismatch {
            what: format!("assembling {name}: entry ({}, {}) outside {n} x {n}", t.row, t.col),
        });
    }
    let mut start = vec![0usize; n + 1];
    for t in triplets {
        start[t.col + 1] += 1;
    }
    for j in 0..n {
        start[j + 1] += start[j];
    }
    let mut next = start.clone();
    let mut order = vec![0usize; triplets.len()];
    for (k, t) in triplets.iter().enumerate() {
        order[next[t.col]] = k;
        next[t.col] += 1;
    }
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx = Vec::with_capacity(triplets.len() / 2);
    let mut values: Vec<f64> = Vec::with_capacity(triplets.len() / 2);
    col_ptr.push(0);
    for j in 0..n {
        let bucket = &mut order[start[j]..start[j + 1]];
        bucket.sort_unstable_by_key(|&k| triplets[k].row);
        let mut last = usize::MAX;
        for &k in bucket.iter() {
            let t = &triplets[k];
            match values.last_mut() {
                Some(v) if t.row == last => *v += t.val,
                _ => {
                    row_idx.push(t.row);
                    values.push(t.val);
                    last = t.row;
                }
            }
        }
        col_ptr.push(row_idx.len());
    }
    let symbolic = faer::sparse::SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    Ok(SparseMat::new(symbolic, values))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bits of the values, pattern included.
    fn bits(m: &SparseMat) -> (Vec<usize>, Vec<usize>, Vec<u64>) {
        let s = m.symbolic();
        (s.col_ptr().to_vec(), s.row_idx().to_vec(), m.val().iter().map(|v| v.to_bits()).collect())
    }

    /// Against faer's own assembly, bit for bit: the cotangent triplets of a
    /// mesh (each edge twice, each diagonal entry six times or so) and a
    /// scrambled set with many duplicates in every column.
    #[test]
    fn assembly_equals_faers_triplet_assembly_bit_for_bit() {
        for level in [1, 3] {
            let mesh = modlat_mesh::primitives::icosphere(level);
            let n = mesh.n_vertices();
            let mut cotan = Vec::new();
            for (f, face) in mesh.faces().iter().enumerate() {
                let p = mesh.corners(f);
                let double_area = norm(cross(sub(p[1], p[0]), sub(p[2], p[0])));
                for c in 0..3 {
                    let (i, j) = ((c + 1) % 3, (c + 2) % 3);
                    let w = 0.5 * dot(sub(p[i], p[c]), sub(p[j], p[c])) / double_area;
                    let (vi, vj) = (face[i], face[j]);
                    cotan.extend([
                        Triplet::new(vi, vj, -w),
                        Triplet::new(vj, vi, -w),
                        Triplet::new(vi, vi, w),
                        Triplet::new(vj, vj, w),
                    ]);
                }
            }
            let scrambled: Vec<_> = (0..40 * n)
                .map(|k| {
                    let h = (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                    Triplet::new((h >> 7) as usize % n, (h >> 29) as usize % n, ((h >> 40) as f64).sqrt() - 900.0)
                })
                .collect();
            for triplets in [&cotan, &scrambled] {
                let ours = assemble(n, triplets, "test").map_err(|e| e.to_string());
                let theirs = SparseMat::try_new_from_triplets(n, n, triplets).map_err(|e| format!("{e:?}"));
                let (Ok(ours), Ok(theirs)) = (ours, theirs) else { panic!("assembly failed") };
                assert_eq!(bits(&ours), bits(&theirs), "icosphere({level})");
            }
            assert_eq!(bits(&cotan_laplacian(&mesh).unwrap_or_else(|e| panic!("{e}"))).2.len(), {
                let theirs = SparseMat::try_new_from_triplets(n, n, &cotan).map_err(|e| format!("{e:?}"));
                theirs.map(|m| m.val().len()).unwrap_or(0)
            });
        }
        assert!(assemble(3, &[Triplet::new(0, 3, 1.0)], "test").is_err());
    }
}
