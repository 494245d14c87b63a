//! [`TransportCache`]: what the §3.6 efficient transport needs from one
//! module, computed once per module (at build and when read back) so that a
//! pair's set-up costs O(N) instead of a rank completion and a
//! pseudo-inverse per pair.

use faer::{Mat, MatRef};

use crate::LatentError;
use crate::operator::{LatentOperator, joint_independent_columns, pseudo_inverse};
use crate::transport::DEFAULT_RANK_TOL;

/// Per-module factorisations of the efficient path (paper §3.6): the unit
/// column form `A = E Θ⁻¹`, the module's own independent descriptors `K`
/// (rank completion of `E` alone at [`DEFAULT_RANK_TOL`]) and `A_K⁺`.
///
/// A pair keeps `K_src ∩ K_dst`; a subset of independent columns is
/// independent, so this is a valid rank completion of the pair (it may keep
/// fewer descriptors than the joint completion of the plain path, never a
/// dependent one). When the intersection equals `K_src` (always when both
/// modules are well conditioned) the pair's set-up is the diagonal only.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TransportCache {
    /// `A = E Θ⁻¹`, D × N.
    pub(crate) a: Mat<f64>,
    /// The module's independent descriptors, ascending.
    pub(crate) independent: Vec<usize>,
    /// `A_K⁺` (|K| × D) when `K` is not every descriptor (else `A⁺` of the operator serves).
    pub(crate) a_pinv_independent: Option<Mat<f64>>,
}

impl TransportCache {
    /// Computes the cache of a module whose embedding matrix is `e` (D × N).
    pub(crate) fn new(operator: &LatentOperator, e: MatRef<'_, f64>) -> Result<Self, LatentError> {
        let n = e.ncols();
        let theta = operator.theta();
        if theta.len() != n {
            return Err(LatentError::ShapeMismatch {
                what: "column norms of E".into(),
                expected: n,
                found: theta.len(),
            });
        }
        let a = Mat::from_fn(e.nrows(), n, |i, j| e[(i, j)] / theta[j]);
        let s = operator.singular_values();
        let well_conditioned =
            s.len() == n && s.last().copied().unwrap_or(0.0) > DEFAULT_RANK_TOL * s.first().copied().unwrap_or(0.0);
        let independent =
            if well_conditioned { (0..n).collect() } else { joint_independent_columns(e, e, DEFAULT_RANK_TOL).0 };
        let a_pinv_independent = if independent.len() == n {
            None
        } else {
            let ak = Mat::from_fn(a.nrows(), independent.len(), |i, k| a[(i, independent[k])]);
            Some(pseudo_inverse(ak.as_ref(), operator.rel_cutoff(), "independent columns of A")?.0)
        };
        Ok(Self { a, independent, a_pinv_independent })
    }
}

/// Ascending intersection of two ascending index lists.
pub(crate) fn intersect(x: &[usize], y: &[usize]) -> Vec<usize> {
    let (mut i, mut j, mut out) = (0, 0, Vec::with_capacity(x.len().min(y.len())));
    while i < x.len() && j < y.len() {
        match x[i].cmp(&y[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                out.push(x[i]);
                i += 1;
                j += 1;
            }
        }
    }
    out
}
