//! The locally linear embedding baseline (Roweis & Saul 2000; paper Fig. 2)
//! with out-of-sample reconstruction weights.
//!
//! Fit: for each atom its `k` nearest other atoms and the weights `w`
//! (Σw = 1) that best rebuild it, `(G + ρ_i I) w ∝ 1` with the local Gram
//! matrix `G` and `ρ_i = reg · tr G / k`; the embedding `Y` (N × D) is the
//! eigenvectors 2..D+1 (ascending) of `(I − W)ᵀ (I − W)`; atom i sits at
//! row i of `Y`.
//!
//! A query `c` takes the same kind of weights over its `k` nearest atoms,
//! with one fixed `ρ = reg · mean_i(tr G_i / k)` (so `e` is smooth between
//! changes of the neighbour set): `u = (G + ρI)⁻¹ 1`, `w = u / Σu`,
//! `e(c) = Σ_j w_j y_j`. A query on an atom (distance ≤ `zero_tolerance` ×
//! the mean neighbour distance) returns that atom's row exactly, so
//! `E = Yᵀ` column by column. Jacobian: with `Z = [c − c_j]` (r × k) and
//! `z_a` its row a, `∂G/∂c_a = 1 z_aᵀ + z_a 1ᵀ`, `∂u = −(G+ρI)⁻¹(1 (z_a·u) + z_a Σu)`,
//! `∂w = (∂u − w Σ∂u) / Σu`, `∂e = Σ_j ∂w_j y_j`.

use std::collections::BTreeMap;

use faer::linalg::solvers::Solve;
use faer::{Mat, MatMut, MatRef, Side};

use crate::pca::{
    check_jacobian, check_query, checked_distances, column, embedding_matrix, neighbour_scales, state_array,
};
use crate::{Embedding, EmbeddingError, EmbeddingState};

/// Options of [`LleEmbedding::fit`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LleOptions {
    /// Target dimension D (capped at N − 2).
    pub dim: usize,
    /// Neighbours per atom / query (capped at N − 1).
    pub k: usize,
    /// Relative regularisation of the local Gram matrices.
    pub reg: f64,
    /// Relative distance under which a query is an atom.
    pub zero_tolerance: f64,
}

impl Default for LleOptions {
    fn default() -> Self {
        Self { dim: 10, k: crate::DEFAULT_K, reg: 1e-3, zero_tolerance: 1e-9 }
    }
}

/// LLE of the training atoms with out-of-sample weights (module docs).
#[derive(Debug, Clone)]
pub struct LleEmbedding {
    atoms: Mat<f64>,
    /// N × D.
    y: Mat<f64>,
    k: usize,
    rho: f64,
    zero_sq: f64,
    scales: Vec<f64>,
    matrix: Mat<f64>,
}

/// Indices of the `k` smallest entries of `d` (ties by index).
fn k_smallest(d: &[f64], k: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..d.len()).collect();
    idx.sort_by(|&a, &b| d[a].total_cmp(&d[b]).then(a.cmp(&b)));
    idx.truncate(k);
    idx
}

impl LleEmbedding {
    /// Fits LLE on `atoms` (r × N, column i is `c_i`, N ≥ 3).
    pub fn fit(atoms: MatRef<'_, f64>, options: &LleOptions) -> Result<Self, EmbeddingError> {
        if options.dim == 0 || options.k == 0 {
            return Err(EmbeddingError::InvalidOption { what: "dim and k must be at least 1".into() });
        }
        if !(options.reg > 0.0 && options.reg.is_finite()) {
            return Err(EmbeddingError::InvalidOption { what: format!("reg {} must be positive", options.reg) });
        }
        if !(options.zero_tolerance >= 0.0 && options.zero_tolerance < 1e-2) {
            return Err(EmbeddingError::InvalidOption {
                what: format!("zero_tolerance {} must lie in [0, 1e-2)", options.zero_tolerance),
            });
        }
        let d2 = checked_distances(atoms, 3)?;
        let (r, n) = (atoms.nrows(), atoms.ncols());
        let k = options.k.min(n - 1);
        let dim = options.dim.min(n - 2);
        // Reconstruction weights W (N × N, row i rebuilds atom i).
        let mut w = Mat::<f64>::zeros(n, n);
        let mut traces = Vec::with_capacity(n);
        for i in 0..n {
            let row: Vec<f64> = (0..n).map(|j| if j == i { f64::INFINITY } else { d2[(i, j)] }).collect();
            let nb = k_smallest(&row, k);
            let z = Mat::from_fn(r, k, |a, j| atoms[(a, nb[j])] - atoms[(a, i)]);
            let mut g = z.transpose() * &z;
            let trace = (0..k).map(|j| g[(j, j)]).sum::<f64>();
            traces.push(trace / k as f64);
            for j in 0..k {
                g[(j, j)] += options.reg * trace / k as f64;
            }
            let u = solve_ones(&g).map_err(|why| EmbeddingError::Numerical {
                step: format!("LLE reconstruction weights of atom {i} (Cholesky)"),
                why,
            })?;
            let s: f64 = u.iter().sum();
            if !(s.is_finite() && s != 0.0) {
                return Err(EmbeddingError::Numerical {
                    step: format!("LLE reconstruction weights of atom {i}"),
                    why: format!("the weights sum to {s}, which cannot be normalised"),
                });
            }
            for j in 0..k {
                w[(i, nb[j])] = u[j] / s;
            }
        }
        let iw = Mat::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.0 } - w[(i, j)]);
        let m = iw.transpose() * &iw;
        let eig = m.self_adjoint_eigen(Side::Lower).map_err(|e| EmbeddingError::Numerical {
            step: format!("LLE embedding of the {n} atoms (eigendecomposition of (I - W)ᵀ(I - W))"),
            why: format!("no convergence ({e:?})"),
        })?;
        let u = eig.U();
        let y = Mat::from_fn(n, dim, |i, c| u[(i, c + 1)]);
        let rho = options.reg * traces.iter().sum::<f64>() / n as f64;
        let scales = neighbour_scales(d2.as_ref(), k);
        let mean_scale = scales.iter().sum::<f64>() / n as f64;
        let zero_sq = options.zero_tolerance * options.zero_tolerance * mean_scale;
        let mut emb = Self { atoms: atoms.to_owned(), y, k, rho, zero_sq, scales, matrix: Mat::zeros(0, 0) };
        emb.matrix = embedding_matrix(&emb)?;
        Ok(emb)
    }

    /// Rebuilds from a state written by [`Embedding::to_state`].
    pub fn from_state(state: &EmbeddingState) -> Result<Self, EmbeddingError> {
        if state.kind != "lle" {
            return Err(EmbeddingError::BadState { what: format!("kind '{}' is not 'lle'", state.kind) });
        }
        let atoms = state.array("atoms")?.clone();
        let n = atoms.ncols();
        let y = state_array(state, "y", Some(n), None)?.clone();
        let scales = state_array(state, "scales", Some(n), Some(1))?.col(0).iter().copied().collect();
        let matrix = state_array(state, "matrix", Some(y.ncols()), Some(n))?.clone();
        let k = state.param("k")?;
        if !(k >= 1.0 && k.fract() == 0.0 && (k as usize) < n) {
            return Err(EmbeddingError::BadState { what: format!("k = {k}") });
        }
        Ok(Self { atoms, y, k: k as usize, rho: state.param("rho")?, zero_sq: state.param("zero_sq")?, scales, matrix })
    }

    /// The query's neighbours, the factored `G + ρI`, `u` and `Σu`; `Err(atom)` when `c` is on an atom.
    fn weights(&self, c: &[f64]) -> Result<Result<Local, usize>, EmbeddingError> {
        let (r, n) = (self.atoms.nrows(), self.atoms.ncols());
        let d: Vec<f64> = (0..n).map(|j| (0..r).map(|a| (c[a] - self.atoms[(a, j)]).powi(2)).sum::<f64>()).collect();
        let nb = k_smallest(&d, self.k);
        if d[nb[0]] <= self.zero_sq {
            return Ok(Err(nb[0]));
        }
        let z = Mat::from_fn(r, self.k, |a, j| c[a] - self.atoms[(a, nb[j])]);
        let mut g = z.transpose() * &z;
        for j in 0..self.k {
            g[(j, j)] += self.rho;
        }
        let llt = g.llt(Side::Lower).map_err(|e| EmbeddingError::Numerical {
            step: "LLE weights of a query (Cholesky)".into(),
            why: format!("the regularised local Gram matrix is not positive definite ({e:?})"),
        })?;
        let ones = Mat::from_fn(self.k, 1, |_, _| 1.0);
        let u = llt.solve(ones.as_ref());
        let u: Vec<f64> = (0..self.k).map(|j| u[(j, 0)]).collect();
        let s: f64 = u.iter().sum();
        if !(s.is_finite() && s != 0.0) {
            return Err(EmbeddingError::Numerical {
                step: "LLE weights of a query".into(),
                why: format!("the weights sum to {s}, which cannot be normalised"),
            });
        }
        Ok(Ok(Local { nb, z, llt, u, s }))
    }
}

/// Scratch of one out-of-sample evaluation.
struct Local {
    nb: Vec<usize>,
    z: Mat<f64>,
    llt: faer::linalg::solvers::Llt<f64>,
    u: Vec<f64>,
    s: f64,
}

/// `G⁻¹ 1` for a symmetric positive definite `G`; `Err` says why `G` could not be factored.
fn solve_ones(g: &Mat<f64>) -> Result<Vec<f64>, String> {
    let llt = g
        .llt(Side::Lower)
        .map_err(|e| format!("the regularised local Gram matrix is not positive definite ({e:?})"))?;
    let ones = Mat::from_fn(g.nrows(), 1, |_, _| 1.0);
    let u = llt.solve(ones.as_ref());
    Ok((0..g.nrows()).map(|j| u[(j, 0)]).collect())
}

impl Embedding for LleEmbedding {
    fn kind(&self) -> &'static str {
        "lle"
    }

    fn coord_dim(&self) -> usize {
        self.atoms.nrows()
    }

    fn embed_dim(&self) -> usize {
        self.y.ncols()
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
        match self.weights(c)? {
            Err(atom) => {
                for (k, o) in out.iter_mut().enumerate() {
                    *o = self.y[(atom, k)];
                }
            }
            Ok(local) => {
                for (k, o) in out.iter_mut().enumerate() {
                    *o = local.nb.iter().zip(&local.u).map(|(&j, uj)| uj / local.s * self.y[(j, k)]).sum();
                }
            }
        }
        Ok(())
    }

    fn embed_jacobian_into(
        &self,
        c: &[f64],
        out: &mut [f64],
        mut jacobian: MatMut<'_, f64>,
    ) -> Result<(), EmbeddingError> {
        let (d, r) = (self.embed_dim(), self.coord_dim());
        check_jacobian(&jacobian, d, r)?;
        self.embed_into(c, out)?;
        let local = match self.weights(c)? {
            Ok(local) => local,
            Err(_) => {
                // On an atom: the one-sided derivative from a point a hair away.
                let eps = self.zero_sq.sqrt().max(1e-12) * 4.0;
                let mut shifted = c.to_vec();
                shifted[0] += eps;
                let mut scratch = vec![0.0; d];
                return self.embed_jacobian_into(&shifted, &mut scratch, jacobian);
            }
        };
        let k = self.k;
        let w: Vec<f64> = local.u.iter().map(|u| u / local.s).collect();
        let udot = |a: usize| (0..k).map(|j| local.z[(a, j)] * local.u[j]).sum::<f64>();
        for a in 0..r {
            // rhs = 1 (z_a · u) + z_a Σu
            let za_u = udot(a);
            let rhs = Mat::from_fn(k, 1, |j, _| za_u + local.z[(a, j)] * local.s);
            let x = local.llt.solve(rhs.as_ref());
            let du: Vec<f64> = (0..k).map(|j| -x[(j, 0)]).collect();
            let ds: f64 = du.iter().sum();
            for kk in 0..d {
                jacobian[(kk, a)] =
                    (0..k).map(|j| (du[j] - w[j] * ds) / local.s * self.y[(local.nb[j], kk)]).sum::<f64>();
            }
        }
        Ok(())
    }

    fn length_scale(&self, atom: usize) -> f64 {
        let mean = self.scales.iter().sum::<f64>() / self.scales.len().max(1) as f64;
        self.scales.get(atom).copied().unwrap_or(mean)
    }

    fn to_state(&self) -> EmbeddingState {
        let mut params = BTreeMap::new();
        params.insert("k".to_string(), self.k as f64);
        params.insert("rho".to_string(), self.rho);
        params.insert("zero_sq".to_string(), self.zero_sq);
        let mut arrays = BTreeMap::new();
        arrays.insert("atoms".to_string(), self.atoms.clone());
        arrays.insert("y".to_string(), self.y.clone());
        arrays.insert("scales".to_string(), column(&self.scales));
        arrays.insert("matrix".to_string(), self.matrix.clone());
        EmbeddingState { kind: "lle".into(), params, arrays }
    }
}
