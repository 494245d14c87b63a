//! The [`Embedding`] trait every embedding of reduced coordinates implements.

use std::collections::BTreeMap;

use faer::{Mat, MatMut, MatRef};

use crate::EmbeddingError;

/// A nonlinear map `e: R^r → R^D` fitted on N training atoms `c_1..c_N`
/// (the reduced coordinates of one shape's training descriptors), with its
/// embedding matrix `E = [e(c_1) .. e(c_N)]` (D × N) and analytic Jacobian.
///
/// The latent transport (`modlat-latent`) and the de-embedding solvers
/// (`modlat-deembed`) only see this trait, so any embedding (diffusion, PCA,
/// MDS, LLE, …) runs through the whole pipeline. Contract for implementors:
///
/// * `atoms()` is r × N (column i is `c_i`), `matrix()` is D × N and column i
///   equals `embed(c_i)` exactly (same arithmetic), so `L(f_i) = 1_i` holds.
/// * `embed_into` never returns NaN silently: bad input is an error.
/// * `embed_jacobian_into` writes `e(c)` and `∂e/∂c` (D × r, row j is the
///   gradient of `e_j`); where `e` is only piecewise smooth, any one-sided
///   derivative is fine.
/// * `to_state` gives everything needed to rebuild the embedding bit-exactly
///   with [`crate::embedding_from_state`] (which must know the `kind`).
///
/// The trait is object-safe: pipelines hold a `Box<dyn Embedding>`.
pub trait Embedding: Send + Sync + std::fmt::Debug {
    /// Short name of the kind of embedding, e.g. `"diffusion"`; the key of
    /// [`crate::embedding_from_state`].
    fn kind(&self) -> &'static str;

    /// r: the length of the coordinate vectors it takes.
    fn coord_dim(&self) -> usize;

    /// D: the dimension of the embedding space.
    fn embed_dim(&self) -> usize;

    /// N: the number of training atoms.
    fn n_atoms(&self) -> usize;

    /// The training atoms, r × N (column i is `c_i`).
    fn atoms(&self) -> MatRef<'_, f64>;

    /// The embedding matrix `E = [e(c_1) .. e(c_N)]`, D × N.
    fn matrix(&self) -> MatRef<'_, f64>;

    /// Writes `e(c)` (length D) into `out`; `c` has length r.
    fn embed_into(&self, c: &[f64], out: &mut [f64]) -> Result<(), EmbeddingError>;

    /// Writes `e(c)` into `out` and the Jacobian `∂e/∂c` (D × r) into `jacobian`.
    fn embed_jacobian_into(&self, c: &[f64], out: &mut [f64], jacobian: MatMut<'_, f64>) -> Result<(), EmbeddingError>;

    /// Writes `e(c)` into `out` and the gradient of `½‖e(c) − z‖²`, i.e.
    /// `(∂e/∂c)ᵀ (e(c) − z)` (length r), into `grad`; returns `‖e(c) − z‖²`.
    /// The default forms the Jacobian; an embedding may fuse the product.
    fn embed_residual_gradient(
        &self,
        c: &[f64],
        target: &[f64],
        out: &mut [f64],
        grad: &mut [f64],
    ) -> Result<f64, EmbeddingError> {
        let (n, r) = (self.embed_dim(), self.coord_dim());
        check_residual_gradient_shapes(n, r, target, grad)?;
        let mut jacobian = Mat::<f64>::zeros(n, r);
        self.embed_jacobian_into(c, out, jacobian.as_mut())?;
        let residual: Vec<f64> = out.iter().zip(target).map(|(e, z)| e - z).collect();
        for (k, g) in grad.iter_mut().enumerate() {
            *g = jacobian.col_as_slice(k).iter().zip(&residual).map(|(j, w)| j * w).sum();
        }
        Ok(residual.iter().map(|w| w * w).sum())
    }

    /// Writes `e(c)` into `out` and the rows of `∂e/∂c` that are not
    /// identically zero: their indices (ascending) into `rows` and the rows
    /// themselves, one after another (`rows.len() × r`, row-major), into
    /// `values`. Both vectors are cleared first, so a solver can reuse them.
    /// The default forms the whole Jacobian and keeps its nonzero rows; a
    /// kernel embedding whose weights underflow (the diffusion embedding:
    /// all but a few tens of N) writes the rows of its nonzero weights only.
    fn embed_jacobian_rows(
        &self,
        c: &[f64],
        out: &mut [f64],
        rows: &mut Vec<usize>,
        values: &mut Vec<f64>,
    ) -> Result<(), EmbeddingError> {
        let (n, r) = (self.embed_dim(), self.coord_dim());
        let mut jacobian = Mat::<f64>::zeros(n, r);
        self.embed_jacobian_into(c, out, jacobian.as_mut())?;
        rows.clear();
        values.clear();
        for j in 0..n {
            if (0..r).any(|k| jacobian[(j, k)] != 0.0) {
                rows.push(j);
                values.extend((0..r).map(|k| jacobian[(j, k)]));
            }
        }
        Ok(())
    }

    /// A squared length scale of the coordinates around atom `atom` (the
    /// diffusion bandwidth `ε_atom`); de-embedding scales a proximal term with it.
    fn length_scale(&self, atom: usize) -> f64;

    /// Everything needed to rebuild this embedding (see [`EmbeddingState`]).
    fn to_state(&self) -> EmbeddingState;

    /// `e(c)` as a new vector.
    fn embed(&self, c: &[f64]) -> Result<Vec<f64>, EmbeddingError> {
        let mut out = vec![0.0; self.embed_dim()];
        self.embed_into(c, &mut out)?;
        Ok(out)
    }
}

/// A serialisable snapshot of an embedding: its kind, scalar parameters and
/// named arrays. The shape-module file stores it; [`crate::embedding_from_state`]
/// turns it back into a `Box<dyn Embedding>`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EmbeddingState {
    /// [`Embedding::kind`] of the embedding.
    pub kind: String,
    /// Scalar parameters by name.
    pub params: BTreeMap<String, f64>,
    /// Arrays by name.
    pub arrays: BTreeMap<String, Mat<f64>>,
}

impl EmbeddingState {
    /// A scalar parameter, or a [`EmbeddingError::BadState`] naming it.
    pub fn param(&self, name: &str) -> Result<f64, EmbeddingError> {
        self.params
            .get(name)
            .copied()
            .ok_or_else(|| EmbeddingError::BadState { what: format!("missing parameter '{name}'") })
    }

    /// An array, or a [`EmbeddingError::BadState`] naming it.
    pub fn array(&self, name: &str) -> Result<&Mat<f64>, EmbeddingError> {
        self.arrays.get(name).ok_or_else(|| EmbeddingError::BadState { what: format!("missing array '{name}'") })
    }
}

/// The lengths [`Embedding::embed_residual_gradient`] requires: `target` D, `grad` r.
pub(crate) fn check_residual_gradient_shapes(
    d: usize,
    r: usize,
    target: &[f64],
    grad: &[f64],
) -> Result<(), EmbeddingError> {
    if target.len() != d || grad.len() != r {
        return Err(EmbeddingError::ShapeMismatch {
            what: "target and gradient lengths",
            expected: d + r,
            found: target.len() + grad.len(),
        });
    }
    Ok(())
}
