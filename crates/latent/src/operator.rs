//! The factorised embedding matrix of one shape: `E⁺`, cond(E) and the §3.6
//! diagonal form `E = A Θ`.

use faer::{Mat, MatRef, Par};

use crate::LatentError;

/// Pseudo-inverse with a relative singular-value cut-off: singular values
/// `σ ≤ rel_cutoff · σ_max` are treated as zero. Returns `(pinv, σ, rank)`.
pub fn pseudo_inverse(
    m: MatRef<'_, f64>,
    rel_cutoff: f64,
    what: &'static str,
) -> Result<(Mat<f64>, Vec<f64>, usize), LatentError> {
    let (u, s, v) = thin_svd_seq(m).ok_or(LatentError::SvdFailed { what })?;
    let smax = s.iter().copied().fold(0.0, f64::max);
    let keep: Vec<usize> = (0..s.len()).filter(|&i| s[i] > rel_cutoff * smax && s[i] > 0.0).collect();
    // pinv = V_k diag(1/σ_k) U_kᵀ, N × D.
    let vk = Mat::from_fn(m.ncols(), keep.len(), |r, k| v[(r, keep[k])] / s[keep[k]]);
    let uk = Mat::from_fn(m.nrows(), keep.len(), |c, k| u[(c, keep[k])]);
    let mut pinv = Mat::<f64>::zeros(m.ncols(), m.nrows());
    faer::linalg::matmul::matmul(pinv.as_mut(), faer::Accum::Replace, vk.as_ref(), uk.transpose(), 1.0, Par::Seq);
    let mut sorted = s;
    sorted.sort_by(|a, b| b.total_cmp(a));
    Ok((pinv, sorted, keep.len()))
}

/// Thin SVD `m = U diag(s) Vᵀ` on one thread (`Mat::thin_svd` follows faer's
/// global parallelism, whose rayon default made the N × N factorisation of a
/// module build 1.7x slower here; the crate parallelises across shapes instead).
fn thin_svd_seq(m: MatRef<'_, f64>) -> Option<(Mat<f64>, Vec<f64>, Mat<f64>)> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::svd::{ComputeSvdVectors, svd, svd_scratch};
    let (rows, cols) = m.shape();
    let size = rows.min(cols);
    let (mut u, mut v, mut s) = (Mat::zeros(rows, size), Mat::zeros(cols, size), faer::diag::Diag::zeros(size));
    let thin = ComputeSvdVectors::Thin;
    let scratch = svd_scratch::<f64>(rows, cols, thin, thin, Par::Seq, Default::default());
    let mut buffer = MemBuffer::new(scratch);
    let stack = MemStack::new(&mut buffer);
    svd(m, s.as_mut(), Some(u.as_mut()), Some(v.as_mut()), Par::Seq, stack, Default::default()).ok()?;
    Some((u, s.column_vector().iter().copied().collect(), v))
}

/// The default relative pseudo-inverse cut-off for a D × N matrix:
/// `max(D, N) · ε_machine`, MATLAB's `pinv` default.
pub fn default_pinv_cutoff(rows: usize, cols: usize) -> f64 {
    rows.max(cols) as f64 * f64::EPSILON
}

/// `E` (D × N) factorised for transport: `E⁺` (N × D), its singular values,
/// cond(E), and the §3.6 form `E = A Θ` (Θ = column norms, A unit-norm columns, `A⁺`).
#[derive(Debug, Clone, PartialEq)]
pub struct LatentOperator {
    pub(crate) pinv: Mat<f64>,
    pub(crate) singular_values: Vec<f64>,
    pub(crate) rank: usize,
    pub(crate) rel_cutoff: f64,
    pub(crate) theta: Vec<f64>,
    pub(crate) a_pinv: Mat<f64>,
}

impl LatentOperator {
    /// Factorises `e` with the relative cut-off (`None`: [`default_pinv_cutoff`]).
    pub fn new(e: MatRef<'_, f64>, rel_cutoff: Option<f64>) -> Result<Self, LatentError> {
        let rel_cutoff = rel_cutoff.unwrap_or_else(|| default_pinv_cutoff(e.nrows(), e.ncols()));
        if !(rel_cutoff.is_finite() && (0.0..1.0).contains(&rel_cutoff)) {
            return Err(LatentError::ShapeMismatch {
                what: format!("pseudo-inverse cut-off {rel_cutoff} outside [0, 1)"),
                expected: 0,
                found: 0,
            });
        }
        let (pinv, singular_values, rank) = pseudo_inverse(e, rel_cutoff, "embedding matrix E")?;
        let theta: Vec<f64> = (0..e.ncols()).map(|j| e.col(j).iter().map(|v| v * v).sum::<f64>().sqrt()).collect();
        if let Some(j) = theta.iter().position(|t| t.is_nan() || *t <= 0.0) {
            return Err(LatentError::BadFile { what: format!("embedding matrix column {j} is zero") });
        }
        // With E of full column rank, A⁺ = (E Θ⁻¹)⁺ = Θ E⁺ exactly; otherwise
        // (column scaling changes a truncated pseudo-inverse) factorise A itself.
        let a_pinv = if rank == e.ncols() {
            Mat::from_fn(e.ncols(), e.nrows(), |i, j| theta[i] * pinv[(i, j)])
        } else {
            let a = Mat::from_fn(e.nrows(), e.ncols(), |i, j| e[(i, j)] / theta[j]);
            pseudo_inverse(a.as_ref(), rel_cutoff, "normalised embedding matrix A")?.0
        };
        Ok(Self { pinv, singular_values, rank, rel_cutoff, theta, a_pinv })
    }

    /// `E⁺`, N × D.
    pub fn pinv(&self) -> MatRef<'_, f64> {
        self.pinv.as_ref()
    }

    /// Singular values of E, descending.
    pub fn singular_values(&self) -> &[f64] {
        &self.singular_values
    }

    /// Number of singular values above the cut-off.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// The relative cut-off used for `E⁺` and `A⁺`.
    pub fn rel_cutoff(&self) -> f64 {
        self.rel_cutoff
    }

    /// cond(E) = σ_max / σ_min (infinite if E is singular).
    pub fn cond(&self) -> f64 {
        let smax = self.singular_values.first().copied().unwrap_or(0.0);
        let smin = self.singular_values.last().copied().unwrap_or(0.0);
        if smin > 0.0 { smax / smin } else { f64::INFINITY }
    }

    /// Θ: the column norms of E (length N).
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }

    /// `A⁺` of the unit-column form `A = E Θ⁻¹`, N × D.
    pub fn a_pinv(&self) -> MatRef<'_, f64> {
        self.a_pinv.as_ref()
    }
}

/// Dense matrix–vector product `m x` (m is rows × cols, x has cols entries).
pub(crate) fn matvec(m: MatRef<'_, f64>, x: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; m.nrows()];
    for (j, &xj) in x.iter().enumerate() {
        if xj != 0.0 {
            for (o, v) in out.iter_mut().zip(m.col(j).iter()) {
                *o += v * xj;
            }
        }
    }
    out
}

/// Rank completion (docs/method.md §4): the training descriptors whose columns
/// are linearly independent in **both** `e1` and `e2`.
///
/// Joint column-pivoted Gram–Schmidt: at every step the column with the largest
/// `min(‖r¹_j‖/‖e¹_j‖, ‖r²_j‖/‖e²_j‖)` (residuals after projecting out the
/// columns kept so far, in each matrix) is kept, until that value falls to
/// `rel_tol` or below. Deterministic and independent of the column order up to
/// exact ties. Returns `(kept, dropped)`, both ascending.
pub fn joint_independent_columns(e1: MatRef<'_, f64>, e2: MatRef<'_, f64>, rel_tol: f64) -> (Vec<usize>, Vec<usize>) {
    let n = e1.ncols().min(e2.ncols());
    let mut r1 = e1.to_owned();
    let mut r2 = e2.to_owned();
    let norm = |m: &Mat<f64>, j: usize| m.col_as_slice(j).iter().map(|v| v * v).sum::<f64>().sqrt();
    let n1: Vec<f64> = (0..n).map(|j| norm(&r1, j)).collect();
    let n2: Vec<f64> = (0..n).map(|j| norm(&r2, j)).collect();
    let mut kept = Vec::new();
    let mut used = vec![false; n];
    loop {
        let mut best: Option<(usize, f64)> = None;
        for j in (0..n).filter(|&j| !used[j]) {
            let s = if n1[j] > 0.0 && n2[j] > 0.0 { (norm(&r1, j) / n1[j]).min(norm(&r2, j) / n2[j]) } else { 0.0 };
            if best.is_none_or(|(_, b)| s > b) {
                best = Some((j, s));
            }
        }
        let Some((p, score)) = best else { break };
        if score.is_nan() || score <= rel_tol {
            break;
        }
        used[p] = true;
        kept.push(p);
        for m in [&mut r1, &mut r2] {
            // Two passes of Gram–Schmidt against the new direction keep it orthogonal.
            let q: Vec<f64> = {
                let col = m.col_as_slice(p);
                let nq = col.iter().map(|v| v * v).sum::<f64>().sqrt();
                col.iter().map(|v| v / nq).collect()
            };
            for j in (0..n).filter(|&j| !used[j]) {
                for _ in 0..2 {
                    let col = m.col_as_slice_mut(j);
                    let d: f64 = col.iter().zip(&q).map(|(a, b)| a * b).sum();
                    for (c, qv) in col.iter_mut().zip(&q) {
                        *c -= d * qv;
                    }
                }
            }
        }
    }
    kept.sort_unstable();
    let dropped = (0..n).filter(|j| !used[*j]).collect();
    (kept, dropped)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pseudo_inverse_of_invertible_is_inverse() {
        let m = Mat::from_fn(4, 4, |i, j| if i == j { 2.0 + i as f64 } else { 0.3 / (1.0 + (i + j) as f64) });
        let (p, s, rank) = pseudo_inverse(m.as_ref(), 1e-14, "test").unwrap();
        assert_eq!(rank, 4);
        assert!(s.windows(2).all(|w| w[0] >= w[1]));
        for i in 0..4 {
            for j in 0..4 {
                let v: f64 = (0..4).map(|k| m[(i, k)] * p[(k, j)]).sum();
                assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-13);
            }
        }
    }

    #[test]
    fn rank_completion_drops_a_column_dependent_in_either_matrix() {
        // Column 2 = column 0 + column 1 in e1 only; column 3 = 2·column 0 in e2 only.
        let mut e1 = Mat::from_fn(6, 5, |i, j| ((i * 5 + j * 3) % 7) as f64 + (i as f64 * j as f64).sin());
        let mut e2 = Mat::from_fn(6, 5, |i, j| ((i * 3 + j * 5) % 11) as f64 + (i as f64 + j as f64).cos());
        for i in 0..6 {
            e1[(i, 2)] = e1[(i, 0)] + e1[(i, 1)];
            e2[(i, 3)] = 2.0 * e2[(i, 0)];
        }
        let (kept, dropped) = joint_independent_columns(e1.as_ref(), e2.as_ref(), 1e-10);
        assert_eq!(kept.len(), 3);
        assert_eq!(dropped.len(), 2);
        // Whatever was kept is independent in both: no dependent triple / pair survives.
        assert!(!(kept.contains(&0) && kept.contains(&1) && kept.contains(&2)));
        assert!(!(kept.contains(&0) && kept.contains(&3)));
    }
}
