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

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMat, Triplet};
use faer::{Conj, Mat, MatRef, Par, Side};
use modlat_laplace::{Mass, SparseMat};
use rayon::prelude::{IntoParallelRefIterator, ParallelIterator};

use crate::DescriptorError;

/// Supernodal always: faer's automatic choice picks the simplicial variant
/// for these very sparse factors, whose numeric factorisation measured
/// 30–45 ms on cat0 against 20 ms supernodal.
fn symbolic_params() -> CholeskySymbolicParams<'static> {
    CholeskySymbolicParams {
        supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
        ..Default::default()
    }
}

/// Solves `(M + tL) u = M f` for any `t ≥ 0`, reusing one symbolic
/// factorisation (AMD ordering) of the common sparsity pattern of `L` and `M`;
/// each time costs one numeric factorisation and one solve.
#[derive(Debug)]
pub struct HeatSolver {
    pattern: SymbolicSparseColMat<usize>,
    l_values: Vec<f64>,
    m_values: Vec<f64>,
    symbolic: SymbolicCholesky<usize>,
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
        // The same index list twice: once carrying L's values, once M's, so
        // both assemble onto the identical (union) pattern.
        let mut entries: Vec<(usize, usize, f64, f64)> = Vec::new();
        for (matrix, is_l) in [(stiffness.as_ref(), true), (mass.matrix.as_ref(), false)] {
            for j in 0..n {
                for (i, &v) in matrix.row_idx_of_col(j).zip(matrix.val_of_col(j)) {
                    entries.push(if is_l { (i, j, v, 0.0) } else { (i, j, 0.0, v) });
                }
            }
        }
        let assemble = |pick: fn(&(usize, usize, f64, f64)) -> f64| {
            let triplets: Vec<Triplet<usize, usize, f64>> =
                entries.iter().map(|e| Triplet::new(e.0, e.1, pick(e))).collect();
            SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
                .map_err(|e| DescriptorError::ShapeMismatch { what: format!("assembling M + tL: {e:?}") })
        };
        let l = assemble(|e| e.2)?;
        let m = assemble(|e| e.3)?;
        let pattern = l
            .symbolic()
            .to_owned()
            .map_err(|e| DescriptorError::Factorization { t: 0.0, reason: format!("copying the pattern: {e:?}") })?;
        // AMD: on cat0 (27,894 vertices) its factor has 0.78 M entries; a
        // BFS-level nested dissection tried here gave 2.2 M.
        let symbolic =
            factorize_symbolic_cholesky(pattern.as_ref(), Side::Lower, SymmetricOrdering::Amd, symbolic_params())
                .map_err(|e| DescriptorError::Factorization { t: 0.0, reason: format!("symbolic: {e:?}") })?;
        Ok(Self { l_values: l.val().to_vec(), m_values: m.val().to_vec(), pattern, symbolic, mass: mass.clone() })
    }

    /// Number of vertices |V|.
    pub fn n_vertices(&self) -> usize {
        self.pattern.nrows()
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
        let values: Vec<f64> = self.m_values.iter().zip(&self.l_values).map(|(m, l)| m + t * l).collect();
        let a = SparseColMatRef::new(self.pattern.as_ref(), &values);
        let mut factor = vec![0.0; self.symbolic.len_val()];
        let mut buffer =
            MemBuffer::new(self.symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()));
        let llt = self
            .symbolic
            .factorize_numeric_llt(
                &mut factor,
                a,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut buffer),
                Default::default(),
            )
            .map_err(|e| DescriptorError::Factorization { t, reason: format!("{e:?}") })?;
        let mut u = self.apply_mass(f);
        let mut buffer = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(u.ncols(), Par::Seq));
        llt.solve_in_place_with_conj(Conj::No, u.as_mut(), Par::Seq, MemStack::new(&mut buffer));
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
