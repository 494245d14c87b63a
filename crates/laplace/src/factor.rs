//! A sparse symmetric factorisation of `L − σM` with sequential
//! multi-right-hand-side solves (the kernel of shift-invert): Cholesky `LLᵀ`
//! when σ lies below the spectrum, `LDLᵀ` with its inertia when σ lies inside.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LdltRef, LltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use std::sync::Arc;

use faer::{Conj, MatMut, Par, Side};

#[cfg(test)]
use crate::SparseMat;

/// Which factorisation the values hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Llt,
    Ldlt,
}

/// `A = P Lᶜ Lᶜᵀ Pᵀ` or `A = P Lᶜ D Lᶜᵀ Pᵀ`: AMD-ordered, supernodal where it pays.
#[derive(Clone)]
pub(crate) struct Factor {
    symbolic: Arc<SymbolicCholesky<usize>>,
    values: Vec<f64>,
    kind: Kind,
}

/// The AMD ordering and symbolic factorisation of `a`'s pattern (shared by
/// every shift of one pencil: ~40 % of a factorisation on 28k vertices).
#[cfg(test)]
pub(crate) fn analyse(a: &SparseMat) -> Result<Arc<SymbolicCholesky<usize>>, String> {
    analyse_pattern(a.symbolic(), false)
}

/// [`analyse`] of a pattern; `supernodal` forces the supernodal structure
/// (otherwise faer chooses by its flop-ratio heuristic).
pub(crate) fn analyse_pattern(
    pattern: SymbolicSparseColMatRef<'_, usize>,
    supernodal: bool,
) -> Result<Arc<SymbolicCholesky<usize>>, String> {
    let params = if supernodal {
        CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        }
    } else {
        CholeskySymbolicParams::default()
    };
    factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Amd, params)
        .map(Arc::new)
        .map_err(|e| format!("symbolic factorisation: {e:?}"))
}

impl Factor {
    /// Cholesky of a positive definite `a` (both triangles stored; the lower
    /// one is read) with the pattern analysed by [`analyse`]. Fails, naming
    /// the reason, if `a` is not positive definite.
    #[cfg(test)]
    pub(crate) fn llt(a: &SparseMat, symbolic: &Arc<SymbolicCholesky<usize>>) -> Result<Self, String> {
        Self::numeric(a.as_ref(), symbolic, Kind::Llt)
    }

    /// [`Factor::llt`] of a matrix given by pattern and values.
    pub(crate) fn llt_ref(
        a: SparseColMatRef<'_, usize, f64>,
        symbolic: &Arc<SymbolicCholesky<usize>>,
    ) -> Result<Self, String> {
        Self::numeric(a, symbolic, Kind::Llt)
    }

    /// `LDLᵀ` of a symmetric, possibly indefinite `a`, without pivoting (the
    /// AMD order only). Fails on an exactly zero or non-finite pivot.
    #[cfg(test)]
    pub(crate) fn ldlt(a: &SparseMat, symbolic: &Arc<SymbolicCholesky<usize>>) -> Result<Self, String> {
        Self::ldlt_ref(a.as_ref(), symbolic)
    }

    /// [`Factor::ldlt`] of a matrix given by pattern and values.
    pub(crate) fn ldlt_ref(
        a: SparseColMatRef<'_, usize, f64>,
        symbolic: &Arc<SymbolicCholesky<usize>>,
    ) -> Result<Self, String> {
        let factor = Self::numeric(a, symbolic, Kind::Ldlt)?;
        if factor.pivots().any(|d| !d.is_finite()) {
            return Err("non-finite pivot".into());
        }
        Ok(factor)
    }

    /// The numeric factorisation of either kind on a shared symbolic one.
    fn numeric(
        a: SparseColMatRef<'_, usize, f64>,
        symbolic: &Arc<SymbolicCholesky<usize>>,
        kind: Kind,
    ) -> Result<Self, String> {
        let symbolic = Arc::clone(symbolic);
        let mut values = vec![0.0; symbolic.len_val()];
        let par = Par::Seq;
        let scratch = match kind {
            Kind::Llt => symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
            Kind::Ldlt => symbolic.factorize_numeric_ldlt_scratch::<f64>(par, Default::default()),
        };
        let mut mem = MemBuffer::try_new(scratch).map_err(|e| format!("out of memory: {e:?}"))?;
        let stack = MemStack::new(&mut mem);
        let side = Side::Lower;
        match kind {
            Kind::Llt => {
                let none = LltRegularization { dynamic_regularization_delta: 0.0, dynamic_regularization_epsilon: 0.0 };
                symbolic
                    .factorize_numeric_llt(&mut values, a, side, none, par, stack, Default::default())
                    .map(|_| ())
                    .map_err(|e| format!("{e:?}"))
            }
            Kind::Ldlt => symbolic
                .factorize_numeric_ldlt(&mut values, a, side, Default::default(), par, stack, Default::default())
                .map(|_| ())
                .map_err(|e| format!("{e:?}")),
        }?;
        Ok(Self { symbolic, values, kind })
    }

    /// The diagonal of the factor: D of an `LDLᵀ`, the pivots' square roots of an `LLᵀ`.
    fn pivots(&self) -> Box<dyn Iterator<Item = f64> + '_> {
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => {
                // Column j holds its diagonal entry first (row indices ascending).
                let (ptr, rows) = (s.col_ptr(), s.row_idx());
                Box::new((0..s.ncols()).map(move |j| {
                    debug_assert_eq!(rows[ptr[j]], j);
                    self.values[ptr[j]]
                }))
            }
            SymbolicCholeskyRaw::Supernodal(s) => {
                // Supernode t: a column-major block, its diagonal block on top.
                let (begin, end, val) = (s.supernode_begin(), s.supernode_end(), s.col_ptr_for_val());
                let row_ptr = s.col_ptr_for_row_idx();
                Box::new((0..s.n_supernodes()).flat_map(move |t| {
                    let ncols = end[t] - begin[t];
                    let nrows = ncols + (row_ptr[t + 1] - row_ptr[t]);
                    (0..ncols).map(move |j| self.values[val[t] + j * nrows + j])
                }))
            }
        }
    }

    /// The number of negative pivots of an `LDLᵀ`: by Sylvester's law of
    /// inertia, the number of eigenvalues of the factored matrix below 0 — for
    /// `L − σM` with M positive definite, the number of λ < σ. `None` for `LLᵀ`.
    pub(crate) fn negative_pivots(&self) -> Option<usize> {
        (self.kind == Kind::Ldlt).then(|| self.pivots().filter(|d| *d < 0.0).count())
    }

    /// Number of stored values of the factor.
    pub(crate) fn nnz(&self) -> usize {
        self.values.len()
    }

    /// Overwrites `rhs` (|V| × b) with `A⁻¹ rhs`.
    pub(crate) fn solve_in_place(&self, rhs: MatMut<'_, f64>, mem: &mut SolveScratch) {
        let b = rhs.ncols();
        if mem.cols < b {
            mem.buffer = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(b, Par::Seq));
            mem.cols = b;
        }
        let stack = MemStack::new(&mut mem.buffer);
        match self.kind {
            Kind::Llt => {
                LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(Conj::No, rhs, Par::Seq, stack)
            }
            Kind::Ldlt => {
                LdltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(Conj::No, rhs, Par::Seq, stack)
            }
        }
    }
}

/// Reusable workspace of [`Factor::solve_in_place`].
pub(crate) struct SolveScratch {
    buffer: MemBuffer,
    cols: usize,
}

impl SolveScratch {
    pub(crate) fn new() -> Self {
        Self { buffer: MemBuffer::new(faer::dyn_stack::StackReq::EMPTY), cols: 0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MassKind, cotan_laplacian, mass_matrix};
    use modlat_mesh::primitives;

    /// `L − σM` for a mesh.
    fn shifted(mesh: &modlat_mesh::TriMesh, sigma: f64) -> (SparseMat, Vec<f64>) {
        let l = cotan_laplacian(mesh).unwrap();
        let mass = mass_matrix(mesh, MassKind::Barycentric).unwrap();
        let mut triplets = Vec::new();
        for j in 0..l.ncols() {
            for (i, v) in l.as_ref().row_idx_of_col(j).zip(l.as_ref().val_of_col(j)) {
                triplets.push(faer::sparse::Triplet::new(i, j, *v));
            }
            triplets.push(faer::sparse::Triplet::new(j, j, -sigma * mass.diagonal[j]));
        }
        let a = SparseMat::try_new_from_triplets(l.nrows(), l.ncols(), &triplets).unwrap();
        let dense = crate::dense::generalized_eigen(&l, &mass, l.nrows()).unwrap().0;
        (a, dense)
    }

    #[test]
    fn inertia_counts_the_eigenvalues_below_the_shift() {
        // Icosphere: λ ≈ l(l+1) with multiplicity 2l+1 (1, 3, 5, 7 … copies);
        // shifts between the clusters and inside them.
        let mesh = primitives::icosphere(2);
        for sigma in [0.5, 3.0, 7.5, 13.0, 25.0] {
            let (a, dense) = shifted(&mesh, sigma);
            let below = dense.iter().filter(|&&l| l < sigma).count();
            let f = Factor::ldlt(&a, &analyse(&a).unwrap()).unwrap();
            assert_eq!(f.negative_pivots(), Some(below), "sigma {sigma}");
        }
        // Below the spectrum the matrix is positive definite: no negative pivot,
        // and Cholesky succeeds; inside it Cholesky refuses.
        let (a, _) = shifted(&mesh, -0.1);
        let symbolic = analyse(&a).unwrap();
        assert_eq!(Factor::ldlt(&a, &symbolic).unwrap().negative_pivots(), Some(0));
        assert!(Factor::llt(&a, &symbolic).is_ok());
        assert!(Factor::llt(&shifted(&mesh, 3.0).0, &symbolic).is_err());
    }
}
