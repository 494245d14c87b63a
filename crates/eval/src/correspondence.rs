//! Ground-truth correspondences as vertex pairs.

use crate::EvalError;

/// A ground-truth correspondence: pairs `(source vertex, target vertex)`,
/// 0-based. Dense maps (one target per source vertex), the identity of shared
/// connectivity and the sparse `.vts` pairs of `../shared/data` all become this.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Correspondence {
    n_source: usize,
    n_target: usize,
    pairs: Vec<(usize, usize)>,
}

impl Correspondence {
    /// Vertex i ↔ vertex i (meshes with shared connectivity).
    pub fn identity(n: usize) -> Self {
        Self { n_source: n, n_target: n, pairs: (0..n).map(|i| (i, i)).collect() }
    }

    /// A dense map: `target_of[i]` (0-based) is the target vertex of source vertex i.
    pub fn from_target_map(target_of: &[usize], n_target: usize) -> Result<Self, EvalError> {
        Self::from_pairs(target_of.len(), n_target, target_of.iter().copied().enumerate().collect())
    }

    /// Sparse pairs from two index lists of equal length (line k of `A.vts`
    /// against line k of `B.vts`; 0-based).
    pub fn from_index_lists(
        source: &[usize],
        target: &[usize],
        n_source: usize,
        n_target: usize,
    ) -> Result<Self, EvalError> {
        if source.len() != target.len() {
            return Err(EvalError::ShapeMismatch {
                what: "lengths of the two index lists",
                expected: source.len(),
                found: target.len(),
            });
        }
        Self::from_pairs(n_source, n_target, source.iter().copied().zip(target.iter().copied()).collect())
    }

    /// Explicit pairs, checked against the vertex counts.
    pub fn from_pairs(n_source: usize, n_target: usize, pairs: Vec<(usize, usize)>) -> Result<Self, EvalError> {
        if pairs.is_empty() {
            return Err(EvalError::Empty { what: "correspondence pairs" });
        }
        for (k, &(s, t)) in pairs.iter().enumerate() {
            if s >= n_source {
                return Err(EvalError::IndexOutOfRange { pair: k, side: "source", index: s, n: n_source });
            }
            if t >= n_target {
                return Err(EvalError::IndexOutOfRange { pair: k, side: "target", index: t, n: n_target });
            }
        }
        Ok(Self { n_source, n_target, pairs })
    }

    /// Source vertex count.
    pub fn n_source(&self) -> usize {
        self.n_source
    }

    /// Target vertex count.
    pub fn n_target(&self) -> usize {
        self.n_target
    }

    /// The pairs.
    pub fn pairs(&self) -> &[(usize, usize)] {
        &self.pairs
    }

    /// `true` if every target vertex receives exactly one pair (the map can
    /// carry a whole function to the target).
    pub fn covers_target_once(&self) -> bool {
        let mut hit = vec![0u32; self.n_target];
        for &(_, t) in &self.pairs {
            hit[t] += 1;
        }
        hit.iter().all(|&h| h == 1)
    }

    /// Pushes a source function (length |V_src|) to the target through the
    /// pairs: `g[t] = mean of f[s]` over the pairs `(s, t)`; target vertices no
    /// pair reaches are `None`.
    pub fn push(&self, f: &[f64]) -> Result<Vec<Option<f64>>, EvalError> {
        if f.len() != self.n_source {
            return Err(EvalError::ShapeMismatch {
                what: "source function length",
                expected: self.n_source,
                found: f.len(),
            });
        }
        let mut sum = vec![0.0; self.n_target];
        let mut count = vec![0u32; self.n_target];
        for &(s, t) in &self.pairs {
            sum[t] += f[s];
            count[t] += 1;
        }
        Ok(sum.iter().zip(&count).map(|(s, &c)| if c > 0 { Some(s / f64::from(c)) } else { None }).collect())
    }
}
