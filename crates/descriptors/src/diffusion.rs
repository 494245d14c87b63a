//! Heat diffusion by one backward-Euler step, `(M + tL) u = M f`, for many
//! times `t` from one symbolic sparse Cholesky factorisation.
//!
//! Why backward Euler and not integration over geodesic radii: `(M + tL)⁻¹M`
//! is a smooth, intrinsic, isometry-invariant low-pass filter (it damps the
//! eigenfunction `φ_k` by `1 / (1 + tλ_k)`), needs one sparse solve per scale
//! and no geodesic distances. Averages over geodesic balls need geodesic
//! distances from every vertex to its whole ball (a truncated Dijkstra or
//! fast marching per vertex: O(|V| · ball size) per radius, so the large
//! radii cost O(|V|²)), and Dijkstra over edges overestimates distances by
//! a mesh-dependent factor; the hard ball boundary also makes the average
//! jump when a vertex enters a ball, which makes two differently sampled
//! poses correspond less well. Note that one backward-Euler step is a
//! resolvent, not the heat semigroup `exp(−t M⁻¹L)`: it damps high
//! frequencies like `1/(tλ)` rather than exponentially.

use faer::{Mat, MatRef};
use modlat_laplace::{FactorStructure, LaplaceError, Mass, Pencil, SparseMat};
use rayon::prelude::{IntoParallelRefIterator, ParallelIterator};

use crate::DescriptorError;

/// Solves `(M + tL) u = M f` for any `t ≥ 0`, reusing one symbolic
/// factorisation (AMD ordering) of the common sparsity pattern of `L` and `M`
/// — the [`modlat_laplace::Pencil`] the eigensolver uses for `L − σM` —;
/// each time costs one numeric factorisation and one solve.
///
/// The factor structure is forced supernodal: faer's automatic choice picks
/// the simplicial variant for these very sparse factors, whose numeric
/// factorisation measured 30–45 ms on cat0 against 20 ms supernodal.
#[derive(Debug)]
pub struct HeatSolver {
    pencil: Pencil,
    mass: Mass,
}

impl HeatSolver {
    /// Prepares the solver for the stiffness `L` (|V| × |V|, PSD) and mass `M`.
    pub fn new(stiffness: &SparseMat, mass: &Mass) -> Result<Self, DescriptorError> {
        let n = stiffness.nrows();
        if stiffness.ncols() != n || mass.matrix.nrows() != n || mass.matrix.ncols() != n {
            return Err(DescriptorError::ShapeMismatch {
                what: format!(
                    "L is {} x {}, M is {} x {}",
                    n,
                    stiffness.ncols(),
                    mass.matrix.nrows(),
                    mass.matrix.ncols()
                ),
            });
        }
        // AMD: on cat0 (27,894 vertices) its factor has 0.78 M entries; a
        // BFS-level nested dissection tried here gave 2.2 M.
        let pencil = Pencil::with_structure(stiffness, mass, FactorStructure::Supernodal).map_err(|e| match e {
            LaplaceError::ShapeMismatch { what } => DescriptorError::ShapeMismatch { what },
            other => DescriptorError::Factorization { t: 0.0, reason: other.to_string() },
        })?;
        Ok(Self { pencil, mass: mass.clone() })
    }

    /// Number of vertices |V|.
    pub fn n_vertices(&self) -> usize {
        self.pencil.n_vertices()
    }

    /// `u = (M + tL)⁻¹ M f` for every column of `f` (|V| × m), at one time `t ≥ 0`.
    pub fn diffuse(&self, f: MatRef<'_, f64>, t: f64) -> Result<Mat<f64>, DescriptorError> {
        if f.nrows() != self.n_vertices() {
            return Err(DescriptorError::ShapeMismatch {
                what: format!("diffusing {} rows on a mesh of {} vertices", f.nrows(), self.n_vertices()),
            });
        }
        if !(t >= 0.0 && t.is_finite()) {
            return Err(DescriptorError::BadParameter {
                family: "diffusion".into(),
                reason: format!("time must be finite and >= 0, got {t}"),
            });
        }
        let factor = self.pencil.factor_heat(t).map_err(|e| match e {
            LaplaceError::HeatNotPositiveDefinite { t, reason } => DescriptorError::Factorization { t, reason },
            other => DescriptorError::Factorization { t, reason: other.to_string() },
        })?;
        let mut u = self.apply_mass(f);
        factor.solve_in_place(u.as_mut());
        Ok(u)
    }

    /// [`HeatSolver::diffuse`] at every time in `times`, in parallel (rayon).
    pub fn diffuse_many(&self, f: MatRef<'_, f64>, times: &[f64]) -> Result<Vec<Mat<f64>>, DescriptorError> {
        times.par_iter().map(|&t| self.diffuse(f, t)).collect()
    }

    /// `M f`.
    fn apply_mass(&self, f: MatRef<'_, f64>) -> Mat<f64> {
        if self.mass.is_lumped() {
            return Mat::from_fn(f.nrows(), f.ncols(), |i, j| self.mass.diagonal[i] * f[(i, j)]);
        }
        let mut out = Mat::zeros(f.nrows(), f.ncols());
        let m = self.mass.matrix.as_ref();
        for c in 0..f.ncols() {
            for j in 0..m.ncols() {
                let x = f[(j, c)];
                for (i, v) in m.row_idx_of_col(j).zip(m.val_of_col(j)) {
                    out[(i, c)] += v * x;
                }
            }
        }
        out
    }
}
