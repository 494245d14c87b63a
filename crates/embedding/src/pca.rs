//! The PCA baseline embedding (Pearson 1901; paper Fig. 2): a linear
//! projection of the reduced coordinates onto their principal axes.
//!
//! `e(c) = Wᵀ (c − μ)` with `μ` the mean of the training atoms and `W`
//! (r × D) the left singular vectors of the centred atoms whose singular
//! values exceed `rank_tolerance · s_max` (at most `dim`). With every
//! component kept ("full rank", the default) `e` is invertible on the span of
//! the atoms, which is why the paper finds zero PCA self-error. Also holds
//! the helpers the other baselines share (atom checks, neighbour scales).

use std::collections::BTreeMap;

use faer::{Mat, MatMut, MatRef};

use crate::{Embedding, EmbeddingError, EmbeddingState};

/// Options of [`PcaEmbedding::fit`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PcaOptions {
    /// Largest number of components D; `None` keeps every component above
    /// the tolerance (full rank).
    pub dim: Option<usize>,
    /// Components with singular value ≤ `rank_tolerance · s_max` are dropped.
    pub rank_tolerance: f64,
    /// Neighbour count of [`Embedding::length_scale`].
    pub k: usize,
}

impl Default for PcaOptions {
    fn default() -> Self {
        Self { dim: None, rank_tolerance: 1e-10, k: crate::DEFAULT_K }
    }
}

/// PCA of the training atoms (see the module docs).
#[derive(Debug, Clone)]
pub struct PcaEmbedding {
    atoms: Mat<f64>,
    mean: Vec<f64>,
    /// r × D principal axes.
    components: Mat<f64>,
    scales: Vec<f64>,
    matrix: Mat<f64>,
}

/// Checks the atoms (r ≥ 1, N ≥ `min_atoms`, finite, no duplicates) and
/// returns their pairwise squared distances (N × N, difference form).
pub(crate) fn checked_distances(atoms: MatRef<'_, f64>, min_atoms: usize) -> Result<Mat<f64>, EmbeddingError> {
    let (r, n) = (atoms.nrows(), atoms.ncols());
    if r == 0 {
        return Err(EmbeddingError::ShapeMismatch { what: "coordinate dimension r", expected: 1, found: 0 });
    }
    if n < min_atoms {
        return Err(EmbeddingError::TooFewAtoms { n_atoms: n, k: min_atoms.saturating_sub(1) });
    }
    for j in 0..n {
        if let Some(i) = (0..r).position(|i| !atoms[(i, j)].is_finite()) {
            return Err(EmbeddingError::NonFinite { what: "training coordinates", index: j * r + i });
        }
    }
    let d2 = Mat::from_fn(n, n, |i, j| (0..r).map(|k| (atoms[(k, i)] - atoms[(k, j)]).powi(2)).sum::<f64>());
    for i in 0..n {
        for j in (i + 1)..n {
            if d2[(i, j)] == 0.0 {
                return Err(EmbeddingError::DuplicateAtoms { first: i, second: j, distance: 0.0 });
            }
            if !d2[(i, j)].is_finite() {
                // Finite coordinates whose squared distance overflows.
                return Err(EmbeddingError::NonFinite {
                    what: "squared distance between training atoms (coordinates too large)",
                    index: i * n + j,
                });
            }
        }
    }
    Ok(d2)
}

/// Per atom, the mean squared distance to its `k` nearest other atoms (`k` capped at N − 1).
pub(crate) fn neighbour_scales(d2: MatRef<'_, f64>, k: usize) -> Vec<f64> {
    let n = d2.nrows();
    let k = k.clamp(1, n.saturating_sub(1).max(1));
    (0..n)
        .map(|i| {
            let mut row: Vec<f64> = (0..n).filter(|&j| j != i).map(|j| d2[(i, j)]).collect();
            row.sort_by(f64::total_cmp);
            let take = k.min(row.len()).max(1);
            row.iter().take(take).sum::<f64>() / take as f64
        })
        .collect()
}

/// Checks a query `c` (length r, finite) and an output of length `d`.
pub(crate) fn check_query(c: &[f64], r: usize, out_len: usize, d: usize) -> Result<(), EmbeddingError> {
    if c.len() != r {
        return Err(EmbeddingError::ShapeMismatch { what: "coordinate length", expected: r, found: c.len() });
    }
    if out_len != d {
        return Err(EmbeddingError::ShapeMismatch { what: "embedding output length", expected: d, found: out_len });
    }
    if let Some(i) = c.iter().position(|v| !v.is_finite()) {
        return Err(EmbeddingError::NonFinite { what: "coordinates", index: i });
    }
    Ok(())
}

/// Checks a Jacobian output of `d` × `r`.
pub(crate) fn check_jacobian(jacobian: &MatMut<'_, f64>, d: usize, r: usize) -> Result<(), EmbeddingError> {
    if jacobian.nrows() != d || jacobian.ncols() != r {
        return Err(EmbeddingError::ShapeMismatch {
            what: "Jacobian rows x cols",
            expected: d * r,
            found: jacobian.nrows() * jacobian.ncols(),
        });
    }
    Ok(())
}

/// `E = [e(c_1) .. e(c_N)]` by calling `embed_into` on every atom (same arithmetic).
pub(crate) fn embedding_matrix(emb: &dyn Embedding) -> Result<Mat<f64>, EmbeddingError> {
    let (d, n) = (emb.embed_dim(), emb.n_atoms());
    let mut matrix = Mat::<f64>::zeros(d, n);
    for j in 0..n {
        let c: Vec<f64> = emb.atoms().col(j).iter().copied().collect();
        emb.embed_into(&c, matrix.col_as_slice_mut(j))?;
    }
    Ok(matrix)
}

/// A column vector as a Mat (state arrays).
pub(crate) fn column(v: &[f64]) -> Mat<f64> {
    Mat::from_fn(v.len(), 1, |i, _| v[i])
}

/// A state array of a given shape, or a `BadState` naming it.
pub(crate) fn state_array<'a>(
    state: &'a EmbeddingState,
    name: &str,
    rows: Option<usize>,
    cols: Option<usize>,
) -> Result<&'a Mat<f64>, EmbeddingError> {
    let a = state.array(name)?;
    if rows.is_some_and(|r| a.nrows() != r) || cols.is_some_and(|c| a.ncols() != c) {
        return Err(EmbeddingError::BadState { what: format!("array '{name}' is {} x {}", a.nrows(), a.ncols()) });
    }
    Ok(a)
}

impl PcaEmbedding {
    /// Fits PCA on `atoms` (r × N, column i is `c_i`, N ≥ 2).
    pub fn fit(atoms: MatRef<'_, f64>, options: &PcaOptions) -> Result<Self, EmbeddingError> {
        if !(options.rank_tolerance >= 0.0 && options.rank_tolerance < 1.0) {
            return Err(EmbeddingError::InvalidOption {
                what: format!("rank_tolerance {} must lie in [0, 1)", options.rank_tolerance),
            });
        }
        if options.dim == Some(0) {
            return Err(EmbeddingError::InvalidOption { what: "dim must be at least 1".into() });
        }
        let d2 = checked_distances(atoms, 2)?;
        let (r, n) = (atoms.nrows(), atoms.ncols());
        let mean: Vec<f64> = (0..r).map(|i| (0..n).map(|j| atoms[(i, j)]).sum::<f64>() / n as f64).collect();
        let centred = Mat::from_fn(r, n, |i, j| atoms[(i, j)] - mean[i]);
        let svd = centred.thin_svd().map_err(|e| EmbeddingError::Numerical {
            step: format!("PCA of the {n} atoms (thin SVD)"),
            why: format!("no convergence ({e:?})"),
        })?;
        let s = svd.S().column_vector();
        let s_max = if s.nrows() > 0 { s[0] } else { 0.0 };
        let mut dim = (0..s.nrows()).filter(|&i| s[i] > options.rank_tolerance * s_max && s[i] > 0.0).count();
        if let Some(cap) = options.dim {
            dim = dim.min(cap);
        }
        if dim == 0 {
            return Err(EmbeddingError::InvalidOption { what: "the centred atoms have rank 0".into() });
        }
        let components = svd.U().subcols(0, dim).to_owned();
        let scales = neighbour_scales(d2.as_ref(), options.k);
        let mut emb = Self { atoms: atoms.to_owned(), mean, components, scales, matrix: Mat::zeros(0, 0) };
        emb.matrix = embedding_matrix(&emb)?;
        Ok(emb)
    }

    /// The principal axes W (r × D, orthonormal columns).
    pub fn components(&self) -> MatRef<'_, f64> {
        self.components.as_ref()
    }

    /// Rebuilds from a state written by [`Embedding::to_state`].
    pub fn from_state(state: &EmbeddingState) -> Result<Self, EmbeddingError> {
        if state.kind != "pca" {
            return Err(EmbeddingError::BadState { what: format!("kind '{}' is not 'pca'", state.kind) });
        }
        let atoms = state.array("atoms")?.clone();
        let (r, n) = (atoms.nrows(), atoms.ncols());
        let mean = state_array(state, "mean", Some(r), Some(1))?.col(0).iter().copied().collect();
        let components = state_array(state, "components", Some(r), None)?.clone();
        let scales = state_array(state, "scales", Some(n), Some(1))?.col(0).iter().copied().collect();
        let matrix = state_array(state, "matrix", Some(components.ncols()), Some(n))?.clone();
        Ok(Self { atoms, mean, components, scales, matrix })
    }
}

impl Embedding for PcaEmbedding {
    fn kind(&self) -> &'static str {
        "pca"
    }

    fn coord_dim(&self) -> usize {
        self.atoms.nrows()
    }

    fn embed_dim(&self) -> usize {
        self.components.ncols()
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
        for (k, o) in out.iter_mut().enumerate() {
            *o = (0..c.len()).map(|i| self.components[(i, k)] * (c[i] - self.mean[i])).sum();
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
                jacobian[(k, i)] = self.components[(i, k)];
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
        arrays.insert("mean".to_string(), column(&self.mean));
        arrays.insert("components".to_string(), self.components.clone());
        arrays.insert("scales".to_string(), column(&self.scales));
        arrays.insert("matrix".to_string(), self.matrix.clone());
        EmbeddingState { kind: "pca".into(), params: BTreeMap::new(), arrays }
    }
}
