//! A sparse Cholesky factor of a symmetric positive definite matrix, with
//! sequential multi-right-hand-side solves (the kernel of shift-invert).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::{Conj, MatMut, Par, Side};

use crate::SparseMat;

/// `A = P Lᶜ Lᶜᵀ Pᵀ`: AMD-ordered, supernodal where it pays.
pub(crate) struct Cholesky {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
}

impl Cholesky {
    /// Factors `a` (both triangles stored; the lower one is read).
    /// Returns the index of the failing pivot if `a` is not positive definite.
    pub(crate) fn new(a: &SparseMat) -> Result<Self, String> {
        let symbolic = factorize_symbolic_cholesky(
            a.symbolic(),
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| format!("symbolic factorisation: {e:?}"))?;
        let mut values = vec![0.0; symbolic.len_val()];
        let par = Par::Seq;
        let mut mem = MemBuffer::try_new(symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()))
            .map_err(|e| format!("out of memory: {e:?}"))?;
        symbolic
            .factorize_numeric_llt(
                &mut values,
                a.as_ref(),
                Side::Lower,
                LltRegularization { dynamic_regularization_delta: 0.0, dynamic_regularization_epsilon: 0.0 },
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| format!("{e:?}"))?;
        Ok(Self { symbolic, values })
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
        faer::sparse::linalg::cholesky::LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            rhs,
            Par::Seq,
            MemStack::new(&mut mem.buffer),
        );
    }
}

/// Reusable workspace of [`Cholesky::solve_in_place`].
pub(crate) struct SolveScratch {
    buffer: MemBuffer,
    cols: usize,
}

impl SolveScratch {
    pub(crate) fn new() -> Self {
        Self { buffer: MemBuffer::new(faer::dyn_stack::StackReq::EMPTY), cols: 0 }
    }
}
