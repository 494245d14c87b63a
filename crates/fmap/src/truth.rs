//! The ground-truth floor: the best functional map a pair of truncated bases
//! allows when the true correspondence is known.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use modlat_laplace::Spectrum;

use crate::basis::{at_b, basis};
use crate::{FmapError, FunctionalMap};

fn check_indices(indices: &[usize], len: usize, what: &'static str) -> Result<(), FmapError> {
    match indices.iter().find(|&&i| i >= len) {
        Some(&index) => Err(FmapError::IndexOutOfRange { what, index, len }),
        None => Ok(()),
    }
}

/// The functional map of a full vertex correspondence: `C = Φ̃ᵀ M̃ Π Φ`
/// (k̃ × k), where `Π` (|Ṽ| × |V|) maps target vertex `j` to source vertex
/// `target_to_source[j]` (`(Π f)ⱼ = f[target_to_source[j]]`).
///
/// For every `f = Φ a` in the source span, `Φ̃ C a` is the M̃-orthogonal
/// projection of `Π f` onto the target span: no k̃-dimensional map does
/// better, which makes the transport error of this map a floor for any
/// functional map on the same bases.
pub fn ground_truth_map(
    source: &Spectrum,
    target: &Spectrum,
    k_source: usize,
    k_target: usize,
    target_to_source: &[usize],
) -> Result<FunctionalMap, FmapError> {
    let phi = basis(source, k_source, "source")?;
    let phi_t = basis(target, k_target, "target")?;
    if target_to_source.len() != target.n_vertices() {
        return Err(FmapError::ShapeMismatch {
            what: format!(
                "the correspondence has {} entries, the target has {} vertices",
                target_to_source.len(),
                target.n_vertices()
            ),
        });
    }
    check_indices(target_to_source, source.n_vertices(), "target-to-source correspondence")?;
    // (Π Φ) row j = Φ row π(j).
    let pulled = Mat::from_fn(target.n_vertices(), k_source, |j, c| phi[(target_to_source[j], c)]);
    let weighted = crate::basis::mass_times(&target.mass, pulled.as_ref());
    FunctionalMap::from_matrix(at_b(phi_t, weighted.as_ref()))
}

/// The functional map of a sparse correspondence (landmark pairs
/// `source_idx[l] ↔ target_idx[l]`, e.g. the `.vts` maps of remeshed shapes):
/// the weighted least-squares solution of `Φ̃[b, :] C ≈ Φ[a, :]`,
///
/// ```text
/// C = (Φ̃_bᵀ W Φ̃_b)⁻¹ Φ̃_bᵀ W Φ_a,      W = diag(M̃_bb) (lumped target mass)
/// ```
///
/// With every target vertex as a landmark and a lumped mass this equals
/// [`ground_truth_map`] (because `Φ̃ᵀ M̃ Φ̃ = I`).
pub fn landmark_map(
    source: &Spectrum,
    target: &Spectrum,
    k_source: usize,
    k_target: usize,
    source_idx: &[usize],
    target_idx: &[usize],
) -> Result<FunctionalMap, FmapError> {
    let phi = basis(source, k_source, "source")?;
    let phi_t = basis(target, k_target, "target")?;
    if source_idx.len() != target_idx.len() {
        return Err(FmapError::ShapeMismatch {
            what: format!("{} source landmarks against {} target landmarks", source_idx.len(), target_idx.len()),
        });
    }
    check_indices(source_idx, source.n_vertices(), "source landmarks")?;
    check_indices(target_idx, target.n_vertices(), "target landmarks")?;
    if source_idx.len() < k_target {
        return Err(FmapError::TooFewLandmarks { pairs: source_idx.len(), k: k_target });
    }
    let n = source_idx.len();
    let w = &target.mass.diagonal;
    let phi_b = Mat::from_fn(n, k_target, |l, c| phi_t[(target_idx[l], c)]);
    let w_phi_b = Mat::from_fn(n, k_target, |l, c| w[target_idx[l]] * phi_b[(l, c)]);
    let phi_a = Mat::from_fn(n, k_source, |l, c| phi[(source_idx[l], c)]);
    let normal = at_b(phi_b.as_ref(), w_phi_b.as_ref());
    let rhs = at_b(w_phi_b.as_ref(), phi_a.as_ref());
    let llt = normal.llt(Side::Lower).map_err(|_| FmapError::TooFewLandmarks { pairs: n, k: k_target })?;
    let c = llt.solve(rhs.as_ref());
    FunctionalMap::from_matrix(c)
}
