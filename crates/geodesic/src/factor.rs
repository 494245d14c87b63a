//! A sequential sparse Cholesky factor (AMD ordering, faer), factorised once
//! and solved against many right-hand sides.

use std::sync::Arc;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::{Conj, MatMut, Par, Side};
use modlat_laplace::SparseMat;

use crate::GeodesicError;

/// `A = P L Lᵀ Pᵀ` of a symmetric positive definite sparse matrix.
#[derive(Debug, Clone)]
pub(crate) struct Cholesky {
    symbolic: Arc<SymbolicCholesky<usize>>,
    values: Vec<f64>,
}

impl Cholesky {
    /// Factorises `a` (both triangles stored; the lower one is read).
    pub(crate) fn new(a: &SparseMat, what: &'static str) -> Result<Self, GeodesicError> {
        let fail = |reason: String| GeodesicError::Factorisation { what, reason };
        let symbolic = factorize_symbolic_cholesky(
            a.symbolic(),
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| fail(format!("symbolic: {e:?}")))?;
        let mut values = vec![0.0; symbolic.len_val()];
        let scratch = symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default());
        let mut mem = MemBuffer::try_new(scratch).map_err(|e| fail(format!("out of memory: {e:?}")))?;
        let none = LltRegularization { dynamic_regularization_delta: 0.0, dynamic_regularization_epsilon: 0.0 };
        symbolic
            .factorize_numeric_llt(
                &mut values,
                a.as_ref(),
                Side::Lower,
                none,
                Par::Seq,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| fail(format!("{e:?}")))?;
        Ok(Self { symbolic: Arc::new(symbolic), values })
    }

    /// Overwrites `rhs` (|V| × b) with `A⁻¹ rhs` (sequential kernels).
    pub(crate) fn solve_in_place(&self, rhs: MatMut<'_, f64>) {
        let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(rhs.ncols(), Par::Seq));
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            rhs,
            Par::Seq,
            MemStack::new(&mut mem),
        );
    }
}
