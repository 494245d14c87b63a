//! The pencil `(L, M)` on the union of both sparsity patterns with one
//! symbolic factorisation (AMD ordering) shared by every matrix formed from
//! it: `L − σM` for the eigensolver (Cholesky below the spectrum, `LDLᵀ` with
//! its inertia inside it), and `M + tL` for heat diffusion
//! (see [`Pencil::factor_heat`]). Also the placement of an interior shift and
//! the completeness certificate, both of which count eigenvalues by inertia.

use std::sync::Arc;
use std::time::Instant;

use faer::MatMut;
use faer::sparse::linalg::cholesky::SymbolicCholesky;
use faer::sparse::{SparseColMatRef, Triplet};

use crate::factor::{Factor, SolveScratch, Structure, analyse_pattern};
use crate::{LaplaceError, Mass, SparseMat};

/// How the shared symbolic factorisation of a [`Pencil`] is structured.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum FactorStructure {
    /// faer's choice between simplicial and supernodal (its flop-ratio heuristic).
    #[default]
    Auto,
    /// Always supernodal: faster numeric factorisations for the very sparse
    /// `M + tL` of heat diffusion, where faer's heuristic picks simplicial.
    Supernodal,
}

/// `L` and `M` on the union of their patterns, analysed once: every matrix
/// `L − σM` or `M + tL` formed from it reuses the ordering and symbolic
/// factorisation and only refills the values.
#[derive(Debug)]
pub struct Pencil {
    /// `L + 0 · M` on the union pattern.
    l_part: SparseMat,
    /// The values of `0 · L + M` on the same pattern.
    m_values: Vec<f64>,
    symbolic: Arc<SymbolicCholesky<usize>>,
}

impl Pencil {
    /// The pencil of stiffness `L` and mass `M` (|V| × |V| both), with
    /// faer's choice of factor structure.
    pub fn new(stiffness: &SparseMat, mass: &Mass) -> Result<Self, LaplaceError> {
        Self::with_structure(stiffness, mass, FactorStructure::Auto)
    }

    /// [`Pencil::new`] with the given structure of the symbolic factorisation.
    pub fn with_structure(
        stiffness: &SparseMat,
        mass: &Mass,
        structure: FactorStructure,
    ) -> Result<Self, LaplaceError> {
        let n = stiffness.nrows();
        if stiffness.ncols() != n || mass.matrix.nrows() != n || mass.matrix.ncols() != n {
            return Err(LaplaceError::ShapeMismatch {
                what: format!(
                    "L is {} x {}, M is {} x {}",
                    n,
                    stiffness.ncols(),
                    mass.matrix.nrows(),
                    mass.matrix.ncols()
                ),
            });
        }
        let (l_part, m_values) = match on_stiffness_pattern(stiffness, &mass.matrix) {
            Some(parts) => parts,
            None => {
                let l_part = add_scaled(stiffness, &mass.matrix, 1.0, 0.0)?;
                let m_part = add_scaled(stiffness, &mass.matrix, 0.0, 1.0)?;
                if l_part.symbolic().col_ptr() != m_part.symbolic().col_ptr()
                    || l_part.symbolic().row_idx() != m_part.symbolic().row_idx()
                {
                    return Err(LaplaceError::ShapeMismatch { what: "patterns of L and M could not be merged".into() });
                }
                (l_part, m_part.val().to_vec())
            }
        };
        let structure = match structure {
            FactorStructure::Auto => Structure::Auto,
            FactorStructure::Supernodal => Structure::Supernodal,
        };
        let symbolic = analyse_pattern(l_part.symbolic(), structure)
            .map_err(|reason| LaplaceError::NotPositiveDefinite { sigma: 0.0, reason })?;
        Ok(Self { l_part, m_values, symbolic })
    }

    /// Number of vertices |V|.
    pub fn n_vertices(&self) -> usize {
        self.l_part.nrows()
    }

    /// `L − σM` factored: by Cholesky for σ below the spectrum (σ ≤ 0), by
    /// `LDLᵀ` (with its inertia) inside it.
    pub(crate) fn factor(&self, sigma: f64) -> Result<Shifted, LaplaceError> {
        let t0 = Instant::now();
        let values: Vec<f64> = self.l_part.val().iter().zip(&self.m_values).map(|(l, m)| l - sigma * m).collect();
        let a = SparseColMatRef::new(self.l_part.symbolic(), &values);
        let factor = if sigma > 0.0 { Factor::ldlt_ref(a, &self.symbolic) } else { Factor::llt_ref(a, &self.symbolic) }
            .map_err(|reason| LaplaceError::NotPositiveDefinite { sigma, reason })?;
        Ok(Shifted { sigma, factor, seconds: t0.elapsed().as_secs_f64() })
    }

    /// `M + tL` (t ≥ 0) factored by Cholesky: the backward-Euler heat step
    /// `(M + tL) u = M f`. Fails with [`LaplaceError::HeatNotPositiveDefinite`]
    /// if the matrix is not positive definite.
    pub fn factor_heat(&self, t: f64) -> Result<PencilFactor, LaplaceError> {
        // `m + 0.0` turns the `0 · L` fills of `m_values` into +0 (the heat
        // solver's own assembly had literal zeros there; the sign of a zero
        // entry can show in the sign of a zero result).
        let values: Vec<f64> = self.m_values.iter().zip(self.l_part.val()).map(|(m, l)| (m + 0.0) + t * l).collect();
        let a = SparseColMatRef::new(self.l_part.symbolic(), &values);
        let factor =
            Factor::llt_ref(a, &self.symbolic).map_err(|reason| LaplaceError::HeatNotPositiveDefinite { t, reason })?;
        Ok(PencilFactor { factor })
    }
}

/// The Cholesky factor of a symmetric positive definite sparse matrix that is
/// not one of a [`Pencil`] (AMD ordering, faer's choice of structure, one
/// factorisation and solves against many right-hand sides): the heat method's
/// `M + tL` and `L + εM`, or a diffusion on the faces of a mesh.
#[derive(Clone)]
pub struct Cholesky {
    factor: Factor,
}

impl Cholesky {
    /// Factors `a` (both triangles stored; the lower one is read); `what`
    /// names the matrix in the error if it is not positive definite.
    pub fn new(a: &SparseMat, what: &'static str) -> Result<Self, LaplaceError> {
        if a.nrows() != a.ncols() {
            return Err(LaplaceError::ShapeMismatch { what: format!("{what} is {} x {}", a.nrows(), a.ncols()) });
        }
        let fail = |reason: String| LaplaceError::NotFactorable { what, reason };
        let symbolic = analyse_pattern(a.symbolic(), Structure::Auto).map_err(fail)?;
        Ok(Self { factor: Factor::llt_ref(a.as_ref(), &symbolic).map_err(fail)? })
    }

    /// Overwrites `rhs` (n × b) with `A⁻¹ rhs`, sequentially.
    pub fn solve_in_place(&self, rhs: MatMut<'_, f64>) {
        self.factor.solve_in_place(rhs, &mut SolveScratch::new());
    }
}

impl std::fmt::Debug for Cholesky {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Cholesky").field("nnz", &self.factor.nnz()).finish()
    }
}

/// A factorisation of a matrix of a [`Pencil`] (see [`Pencil::factor_heat`]).
pub struct PencilFactor {
    factor: Factor,
}

impl PencilFactor {
    /// Overwrites `rhs` (|V| × b) with `A⁻¹ rhs`, sequentially.
    pub fn solve_in_place(&self, rhs: MatMut<'_, f64>) {
        self.factor.solve_in_place(rhs, &mut SolveScratch::new());
    }

    /// Number of stored values of the factor.
    pub fn nnz(&self) -> usize {
        self.factor.nnz()
    }
}

impl std::fmt::Debug for PencilFactor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PencilFactor").field("nnz", &self.nnz()).finish()
    }
}

/// `L − σM` factored (see [`Pencil::factor`]).
pub(crate) struct Shifted {
    pub(crate) sigma: f64,
    pub(crate) factor: Factor,
    pub(crate) seconds: f64,
}

impl Shifted {
    /// Eigenvalues below σ (`None` below the spectrum, where it is 0 by construction).
    pub(crate) fn below(&self) -> Option<usize> {
        self.factor.negative_pivots()
    }
}

/// `L + 0 · M` and the values of `0 · L + M` on the pattern of `L` when that
/// pattern holds the whole pattern of `M` (a diagonal `M` and an `L` with
/// its diagonal, rows ascending in every column): the values of
/// [`add_scaled`]'s triplet assembly, computed in place in O(nnz) instead of
/// sorting the triplets of both. `None` otherwise.
fn on_stiffness_pattern(l: &SparseMat, m: &SparseMat) -> Option<(SparseMat, Vec<f64>)> {
    let n = l.nrows();
    let (l_ref, m_ref) = (l.as_ref(), m.as_ref());
    let mut l_values = Vec::with_capacity(l.val().len());
    let mut m_values = Vec::with_capacity(l.val().len());
    for j in 0..n {
        let (m_rows, m_vals) = (m_ref.row_idx_of_col_raw(j), m_ref.val_of_col(j));
        let m_jj = match (m_rows, m_vals) {
            ([r], [v]) if *r == j => *v,
            _ => return None,
        };
        let rows = l_ref.row_idx_of_col_raw(j);
        if rows.windows(2).any(|w| w[0] >= w[1]) || !rows.contains(&j) {
            return None;
        }
        for (&i, &v) in rows.iter().zip(l_ref.val_of_col(j)) {
            // The same products and sums as the triplets `scale · value`.
            if i == j {
                l_values.push(1.0 * v + 0.0 * m_jj);
                m_values.push(0.0 * v + 1.0 * m_jj);
            } else {
                l_values.push(1.0 * v);
                m_values.push(0.0 * v);
            }
        }
    }
    Some((SparseMat::new(l.symbolic().to_owned().ok()?, l_values), m_values))
}

/// `alpha L + gamma M` on the union of both patterns (explicit zeros kept:
/// a zero `alpha` or `gamma` leaves `0 · x` fills).
fn add_scaled(l: &SparseMat, m: &SparseMat, alpha: f64, gamma: f64) -> Result<SparseMat, LaplaceError> {
    let n = l.nrows();
    let mut triplets = Vec::with_capacity(l.val().len() + m.val().len());
    for (mat, scale) in [(l, alpha), (m, gamma)] {
        let r = mat.as_ref();
        for j in 0..r.ncols() {
            for (i, v) in r.row_idx_of_col(j).zip(r.val_of_col(j)) {
                triplets.push(Triplet::new(i, j, scale * v));
            }
        }
    }
    SparseMat::try_new_from_triplets(n, n, &triplets)
        .map_err(|e| LaplaceError::ShapeMismatch { what: format!("forming L - sigma M: {e:?}") })
}

/// Places σ inside the spectrum so that about `fraction · k`, and at most
/// k/2, of the k smallest eigenvalues lie below it, and factors `L − σM`.
///
/// σ starts at `fraction` of Weyl's estimate `λ_k ≈ 4πk / area`; the inertia
/// ν of the factorisation counts the eigenvalues below σ, and while ν exceeds
/// k/2 σ is lowered to `σ · fraction k / ν` (up to 4 factorisations, ~0.05 s
/// each on 28k vertices). For a counting function N(λ) that is
/// concave (Weyl's `aλ + b√λ`, with b ≥ 0 for free boundaries),
/// `N(σ) ≤ k/2` implies `N(2σ) ≤ k`, i.e. σ ≤ λ_k / 2: the k eigenvalues
/// nearest σ are then the k smallest (checked again on the result).
/// `None` if no such σ was found (the caller shifts below the spectrum).
pub(crate) fn place_interior_shift(
    pencil: &Pencil,
    mass: &Mass,
    k: usize,
    fraction: f64,
) -> Result<Option<Shifted>, LaplaceError> {
    let aim = fraction * k as f64;
    let mut sigma = fraction * 4.0 * std::f64::consts::PI * k as f64 / mass.total_area();
    for _ in 0..4 {
        match pencil.factor(sigma) {
            Ok(shifted) => {
                let below = shifted.below().unwrap_or(0);
                if 2 * below <= k {
                    return Ok((below > 0).then_some(shifted));
                }
                sigma *= aim / below as f64;
            }
            // An exactly singular L − σM: move off the eigenvalue.
            Err(LaplaceError::NotPositiveDefinite { .. }) => sigma *= 0.99,
            Err(other) => return Err(other),
        }
    }
    Ok(None)
}

/// Certifies that no eigenvalue below the top of the returned range was
/// missed (a cluster with more copies than the block can lose one): with
/// `t` halfway between the largest returned eigenvalue and the next distinct
/// one below it, the inertia of `L − tM` must count exactly the returned
/// eigenvalues below `t` ([`LaplaceError::MissedEigenvalues`] otherwise).
/// One more `LDLᵀ` factorisation.
pub(crate) fn check_completeness(pencil: &Pencil, evals: &[f64]) -> Result<(), LaplaceError> {
    let Some(&top) = evals.last() else { return Ok(()) };
    let Some(&lower) = evals.iter().rev().find(|&&e| e < top - 1e-6 * top.abs()) else { return Ok(()) };
    let t = 0.5 * (lower + top);
    if t <= 0.0 {
        return Ok(()); // only the kernel below t: nothing an inertia count could add
    }
    // An exactly singular L − tM (t on an eigenvalue missed by the solver) is
    // moved off once, further into the gap.
    let (t, shifted) = match pencil.factor(t) {
        Ok(shifted) => (t, shifted),
        Err(LaplaceError::NotPositiveDefinite { .. }) => {
            let t = 0.5 * (lower + t);
            (t, pencil.factor(t)?)
        }
        Err(other) => return Err(other),
    };
    let counted = shifted.below().unwrap_or(0);
    let found = evals.iter().filter(|&&e| e < t).count();
    if counted != found {
        return Err(LaplaceError::MissedEigenvalues { threshold: t, counted, found });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MassKind, cotan_laplacian, mass_matrix};
    use modlat_mesh::primitives;

    /// The pencil's values as the eigensolver formed them before the pencil
    /// moved here: `alpha L + gamma M` on the union pattern by triplets.
    fn as_before(a: &SparseMat, c: &SparseMat, alpha: f64, gamma: f64) -> SparseMat {
        let n = a.nrows();
        let mut triplets = Vec::new();
        for (mat, scale) in [(a, alpha), (c, gamma)] {
            let r = mat.as_ref();
            for j in 0..r.ncols() {
                for (i, v) in r.row_idx_of_col(j).zip(r.val_of_col(j)) {
                    triplets.push(Triplet::new(i, j, scale * v));
                }
            }
        }
        SparseMat::try_new_from_triplets(n, n, &triplets).unwrap()
    }

    #[test]
    fn cholesky_solves_an_spd_system_and_names_an_indefinite_one() {
        // A = M + 0.1 L on an icosphere: A x = b for a known x, to rounding.
        let mesh = primitives::icosphere(2);
        let l = cotan_laplacian(&mesh).unwrap();
        let mass = mass_matrix(&mesh, MassKind::Galerkin).unwrap();
        let a = as_before(&l, &mass.matrix, 0.1, 1.0);
        let n = a.nrows();
        let x = faer::Mat::from_fn(n, 2, |i, j| ((i * (j + 3)) as f64 * 0.37).sin());
        let mut b = faer::Mat::<f64>::zeros(n, 2);
        faer::sparse::linalg::matmul::sparse_dense_matmul(
            b.as_mut(),
            faer::Accum::Replace,
            a.as_ref(),
            x.as_ref(),
            1.0,
            faer::Par::Seq,
        );
        let factor = Cholesky::new(&a, "M + 0.1 L").unwrap();
        factor.solve_in_place(b.as_mut());
        let err = (0..n).flat_map(|i| (0..2).map(move |j| (i, j))).map(|(i, j)| (b[(i, j)] - x[(i, j)]).abs());
        assert!(err.fold(0.0, f64::max) < 1e-10);
        // −L is negative semidefinite (negative diagonal): refused, naming the matrix.
        let e = Cholesky::new(&as_before(&l, &mass.matrix, -1.0, 0.0), "-L").unwrap_err();
        assert!(matches!(e, LaplaceError::NotFactorable { what: "-L", .. }), "{e}");
    }

    #[test]
    fn the_shifted_matrices_are_the_bits_of_the_former_pencil() {
        // The factored matrix L − σM, entry by entry, equals what the former
        // `L + 0·M` and `0·L + M` gave, down to the sign of zero entries (a
        // flat grid has exactly zero cotangent weights, -0.0 in L).
        let meshes =
            [primitives::icosphere(2), primitives::grid(6, 5, 1.0, 1.0), primitives::cylinder(1.0, 2.0, 12, 4)];
        for mesh in &meshes {
            let l = cotan_laplacian(mesh).unwrap();
            for kind in [MassKind::Barycentric, MassKind::Galerkin] {
                let mass = mass_matrix(mesh, kind).unwrap();
                let pencil = Pencil::new(&l, &mass).unwrap();
                let l_old = as_before(&l, &mass.matrix, 1.0, 0.0);
                let m_old = as_before(&l, &mass.matrix, 0.0, 1.0);
                assert_eq!(l_old.symbolic().row_idx(), pencil.l_part.symbolic().row_idx());
                for sigma in [-0.01, 0.0, 0.7, 3.0] {
                    let old: Vec<u64> =
                        l_old.val().iter().zip(m_old.val()).map(|(a, m)| (a - sigma * m).to_bits()).collect();
                    let new: Vec<u64> = pencil
                        .l_part
                        .val()
                        .iter()
                        .zip(&pencil.m_values)
                        .map(|(a, m)| (a - sigma * m).to_bits())
                        .collect();
                    assert_eq!(old, new, "{kind:?}, sigma {sigma}");
                }
            }
        }
    }
}
