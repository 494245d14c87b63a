//! The classical MDS baseline embedding (Torgerson; paper Fig. 2) with the
//! Nyström out-of-sample extension of Bengio et al. (2004).
//!
//! Fit: squared distances `D²` of the N atoms, Gram matrix
//! `B = −½ J D² J` (`J` the centring matrix), its top `dim` eigenpairs
//! `(λ_k, u_k)` with `λ_k > rank_tolerance · λ_max`; atom i sits at
//! `√λ_k u_ik`. A query `c` with squared distances `d²_j = ‖c − c_j‖²`:
//!
//! ```text
//! e_k(c) = (1 / √λ_k) Σ_j u_jk · (−½) (d²_j − m_j),     m_j = mean_l D²_jl
//! ```
//!
//! which gives back `√λ_k u_ik` on atom i (the other Gower-centring terms are
//! constant in j and vanish against `Σ_j u_jk = 0`). Its Jacobian is
//! `∂e_k/∂c = (1/√λ_k) Σ_j u_jk (c_j − c)`. On Euclidean reduced coordinates
//! classical MDS is PCA truncated to `dim` axes (up to a rotation), so it
//! differs from [`crate::PcaEmbedding`] only through `dim`.

use std::collections::BTreeMap;

use faer::{Mat, MatMut, MatRef, Side};

use crate::pca::{
    check_jacobian, check_query, checked_distances, column, embedding_matrix, neighbour_scales, state_array,
};
use crate::{Embedding, EmbeddingError, EmbeddingState};

/// Options of [`MdsEmbedding::fit`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MdsOptions {
    /// Target dimension D (capped at the number of positive eigenvalues).
    pub dim: usize,
    /// Eigenvalues ≤ `rank_tolerance · λ_max` are dropped.
    pub rank_tolerance: f64,
    /// Neighbour count of [`Embedding::length_scale`].
    pub k: usize,
}

impl Default for MdsOptions {
    fn default() -> Self {
        Self { dim: 10, rank_tolerance: 1e-10, k: crate::DEFAULT_K }
    }
}

/// Classical MDS of the training atoms with Nyström extension (module docs).
#[derive(Debug, Clone)]
pub struct MdsEmbedding {
    atoms: Mat<f64>,
    /// N × D: `u_jk / √λ_k`.
    weights: Mat<f64>,
    /// Row means `m_j` of `D²`.
    row_means: Vec<f64>,
    scales: Vec<f64>,
    matrix: Mat<f64>,
}

impl MdsEmbedding {
    /// Fits classical MDS on `atoms` (r × N, column i is `c_i`, N ≥ 2).
    pub fn fit(atoms: MatRef<'_, f64>, options: &MdsOptions) -> Result<Self, EmbeddingError> {
        if options.dim == 0 {
            return Err(EmbeddingError::InvalidOption { what: "dim must be at least 1".into() });
        }
        if !(options.rank_tolerance >= 0.0 && options.rank_tolerance < 1.0) {
            return Err(EmbeddingError::InvalidOption {
                what: format!("rank_tolerance {} must lie in [0, 1)", options.rank_tolerance),
            });
        }
        let d2 = checked_distances(atoms, 2)?;
        let n = atoms.ncols();
        let row_means: Vec<f64> = (0..n).map(|i| (0..n).map(|j| d2[(i, j)]).sum::<f64>() / n as f64).collect();
        let grand = row_means.iter().sum::<f64>() / n as f64;
        let b = Mat::from_fn(n, n, |i, j| -0.5 * (d2[(i, j)] - row_means[i] - row_means[j] + grand));
        let eig = b.self_adjoint_eigen(Side::Lower).map_err(|e| EmbeddingError::Numerical {
            step: format!("classical MDS of the {n} atoms (eigendecomposition)"),
            why: format!("no convergence ({e:?})"),
        })?;
        let evals = eig.S().column_vector();
        // Ascending order: take from the top.
        let lmax = evals[n - 1].max(0.0);
        let keep: Vec<usize> = (0..n)
            .rev()
            .filter(|&i| evals[i] > options.rank_tolerance * lmax && evals[i] > 0.0)
            .take(options.dim)
            .collect();
        if keep.is_empty() {
            return Err(EmbeddingError::InvalidOption {
                what: "the Gram matrix of the atoms has no positive eigenvalue".into(),
            });
        }
        let u = eig.U();
        let weights = Mat::from_fn(n, keep.len(), |j, k| u[(j, keep[k])] / evals[keep[k]].sqrt());
        let scales = neighbour_scales(d2.as_ref(), options.k);
        let mut emb = Self { atoms: atoms.to_owned(), weights, row_means, scales, matrix: Mat::zeros(0, 0) };
        emb.matrix = embedding_matrix(&emb)?;
        Ok(emb)
    }

    /// Rebuilds from a state written by [`Embedding::to_state`].
    pub fn from_state(state: &EmbeddingState) -> Result<Self, EmbeddingError> {
        if state.kind != "mds" {
            return Err(EmbeddingError::BadState { what: format!("kind '{}' is not 'mds'", state.kind) });
        }
        let atoms = state.array("atoms")?.clone();
        let n = atoms.ncols();
        let weights = state_array(state, "weights", Some(n), None)?.clone();
        let row_means = state_array(state, "row_means", Some(n), Some(1))?.col(0).iter().copied().collect();
        let scales = state_array(state, "scales", Some(n), Some(1))?.col(0).iter().copied().collect();
        let matrix = state_array(state, "matrix", Some(weights.ncols()), Some(n))?.clone();
        Ok(Self { atoms, weights, row_means, scales, matrix })
    }

    fn dist2(&self, c: &[f64], j: usize) -> f64 {
        c.iter().zip(self.atoms.col(j).iter()).map(|(a, b)| (a - b) * (a - b)).sum()
    }
}

impl Embedding for MdsEmbedding {
    fn kind(&self) -> &'static str {
        "mds"
    }

    fn coord_dim(&self) -> usize {
        self.atoms.nrows()
    }

    fn embed_dim(&self) -> usize {
        self.weights.ncols()
    }

    fn n_atoms(&self) -> usize {
        self.atoms.ncols()
    }

    fn atoms(&self) -> MatRef<'_, f64> {
        self.atoms.as_ref()
    }

    fn matrix(&self) -> MatRef<'_, f64> {
        self.matrix.as_ref()
    }

    fn embed_into(&self, c: &[f64], out: &mut [f64]) -> Result<(), EmbeddingError> {
        check_query(c, self.coord_dim(), out.len(), self.embed_dim())?;
        let g: Vec<f64> = (0..self.n_atoms()).map(|j| -0.5 * (self.dist2(c, j) - self.row_means[j])).collect();
        for (k, o) in out.iter_mut().enumerate() {
            *o = g.iter().enumerate().map(|(j, gj)| self.weights[(j, k)] * gj).sum();
        }
        Ok(())
    }

    fn embed_jacobian_into(
        &self,
        c: &[f64],
        out: &mut [f64],
        mut jacobian: MatMut<'_, f64>,
    ) -> Result<(), EmbeddingError> {
        check_jacobian(&jacobian, self.embed_dim(), self.coord_dim())?;
        self.embed_into(c, out)?;
        for k in 0..self.embed_dim() {
            for i in 0..self.coord_dim() {
                jacobian[(k, i)] =
                    (0..self.n_atoms()).map(|j| self.weights[(j, k)] * (self.atoms[(i, j)] - c[i])).sum();
            }
        }
        Ok(())
    }

    fn length_scale(&self, atom: usize) -> f64 {
        let mean = self.scales.iter().sum::<f64>() / self.scales.len().max(1) as f64;
        self.scales.get(atom).copied().unwrap_or(mean)
    }

    fn to_state(&self) -> EmbeddingState {
        let mut arrays = BTreeMap::new();
        arrays.insert("atoms".to_string(), self.atoms.clone());
        arrays.insert("weights".to_string(), self.weights.clone());
        arrays.insert("row_means".to_string(), column(&self.row_means));
        arrays.insert("scales".to_string(), column(&self.scales));
        arrays.insert("matrix".to_string(), self.matrix.clone());
        EmbeddingState { kind: "mds".into(), params: BTreeMap::new(), arrays }
    }
}
