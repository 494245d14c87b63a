//! Levenberg–Marquardt on the normal equations of the analytic Jacobian.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use modlat_embedding::Embedding;

use crate::solver::prepare_solve;
use crate::{DeembedError, Deembedder, SolveStats, SolverOptions, Termination};

/// Levenberg–Marquardt with isotropic damping `(JᵀJ + μ·max diag(JᵀJ)·I) δ = −Jᵀr`
/// and Nielsen's damping update, on the analytic Jacobian of the embedding.
///
/// Why damping: with local scaling the objective has kinks where the
/// neighbour set changes; plain Gauss–Newton stalls there, the damped step
/// does not. Each accepted point forms `JᵀJ` once, over the m rows of J that
/// are not zero ([`Embedding::embed_jacobian_rows`]: an r × m by m × r
/// product, r ≤ 60, m ≈ 25 of N = 120 on TOSCA); every damping trial is then
/// an r × r Cholesky solve, and
/// the predicted decrease comes from the same Gram matrix. Squaring the
/// conditioning of J is harmless here: the damping keeps the system at
/// `cond ≤ 1/μ`, and a step whose actual decrease disagrees with the model is
/// rejected by the gain ratio like any other.
#[derive(Debug, Clone, Default)]
pub struct LevenbergMarquardt {
    /// Stopping rules and proximal term.
    pub options: SolverOptions,
}

/// Dot product with four partial sums: the r × r kernels here are short
/// dependency chains, and a single running sum would be latency-bound.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// One evaluated point: coordinates, embedding and the nonzero rows of the Jacobian.
struct Point {
    c: Vec<f64>,
    e: Vec<f64>,
    /// Indices of the rows of `∂e/∂c` that are not identically zero (in the
    /// diffusion embedding, the atoms whose kernel weight did not underflow:
    /// a few tens of the N).
    rows: Vec<usize>,
    /// Those rows, one after another: column-major, this is the r × m matrix `J_rowsᵀ`.
    jac_rows: Vec<f64>,
    /// `‖e(c) − z‖²`.
    data: f64,
    /// `data` plus the proximal term.
    cost: f64,
}

/// The quadratic model of the cost at a point: `H = JᵀJ (+ w² I)` (r × r,
/// dense, symmetric), the half gradient `g = Jᵀ(e − z) (+ w² (c − c₀))`.
struct Model {
    gram: Vec<f64>,
    grad: Vec<f64>,
    max_diag: f64,
    /// Scratch: the residual on the nonzero rows.
    res: Vec<f64>,
}

impl Point {
    fn evaluate(
        embedding: &dyn Embedding,
        c: Vec<f64>,
        target: &[f64],
        start: &[f64],
        prox_w2: f64,
        spare: Option<Point>,
    ) -> Result<Self, DeembedError> {
        let n = embedding.embed_dim();
        let (mut e, mut rows, mut jac_rows) = match spare {
            Some(p) => (p.e, p.rows, p.jac_rows),
            None => (vec![0.0; n], Vec::new(), Vec::new()),
        };
        embedding.embed_jacobian_rows(&c, &mut e, &mut rows, &mut jac_rows)?;
        let data: f64 = e.iter().zip(target).map(|(a, b)| (a - b) * (a - b)).sum();
        let prox: f64 = if prox_w2 > 0.0 {
            c.iter().zip(start).map(|(a, b)| (a - b) * (a - b)).sum::<f64>() * prox_w2
        } else {
            0.0
        };
        Ok(Self { c, e, rows, jac_rows, data, cost: data + prox })
    }

    fn model(&self, target: &[f64], start: &[f64], prox_w2: f64, into: &mut Model) {
        let (m, r) = (self.rows.len(), self.c.len());
        // Rows of J that vanish are left out of the Gram product.
        let jt = MatRef::from_column_major_slice(&self.jac_rows, r, m);
        matmul(
            MatMut::from_column_major_slice_mut(&mut into.gram, r, r),
            Accum::Replace,
            jt,
            jt.transpose(),
            1.0,
            Par::Seq,
        );
        into.res.clear();
        into.res.extend(self.rows.iter().map(|&j| self.e[j] - target[j]));
        into.grad.fill(0.0);
        for (row, &w) in self.jac_rows.chunks_exact(r).zip(&into.res) {
            for (g, &v) in into.grad.iter_mut().zip(row) {
                *g += v * w;
            }
        }
        if prox_w2 > 0.0 {
            for (k, (g, (c, c0))) in into.grad.iter_mut().zip(self.c.iter().zip(start)).enumerate() {
                *g += prox_w2 * (c - c0);
                into.gram[k * r + k] += prox_w2;
            }
        }
        into.max_diag = (0..r).map(|k| into.gram[k * r + k]).fold(0.0, f64::max);
    }
}

impl Model {
    fn new(r: usize) -> Self {
        Self { gram: vec![0.0; r * r], grad: vec![0.0; r], max_diag: 0.0, res: Vec::new() }
    }

    /// The damped step `(H + λI) δ = −g` by a right-looking Cholesky
    /// factorisation `H + λI = L Lᵀ` into `factor` (r × r, column-major, lower
    /// triangle used; every inner loop is a contiguous axpy or dot); `None`
    /// when `H + λI` is not numerically positive definite.
    fn step(&self, lambda: f64, factor: &mut [f64]) -> Option<Vec<f64>> {
        let r = self.grad.len();
        factor.copy_from_slice(&self.gram);
        for j in 0..r {
            let d = factor[j * r + j] + lambda;
            if !(d > 0.0 && d.is_finite()) {
                return None;
            }
            let ljj = d.sqrt();
            factor[j * r + j] = ljj;
            let inv = 1.0 / ljj;
            for v in &mut factor[j * r + j + 1..(j + 1) * r] {
                *v *= inv;
            }
            let (head, tail) = factor.split_at_mut((j + 1) * r);
            let col_j = &head[j * r..];
            for k in (j + 1)..r {
                let lkj = col_j[k];
                let col_k = &mut tail[(k - j - 1) * r..(k - j) * r];
                for (a, &l) in col_k[k..].iter_mut().zip(&col_j[k..]) {
                    *a -= lkj * l;
                }
            }
        }
        // L y = −g (column axpys), then Lᵀ δ = y (column dots).
        let mut x: Vec<f64> = self.grad.iter().map(|g| -g).collect();
        for j in 0..r {
            x[j] /= factor[j * r + j];
            let xj = x[j];
            for (xi, &l) in x[j + 1..].iter_mut().zip(&factor[j * r + j + 1..(j + 1) * r]) {
                *xi -= l * xj;
            }
        }
        for i in (0..r).rev() {
            let s = dot(&factor[i * r + i + 1..(i + 1) * r], &x[i + 1..]);
            x[i] = (x[i] - s) / factor[i * r + i];
        }
        x.iter().all(|v| v.is_finite()).then_some(x)
    }

    /// Decrease of the quadratic model at step δ: `−(2 gᵀδ + δᵀHδ)`.
    fn predicted_decrease(&self, delta: &[f64]) -> f64 {
        let r = delta.len();
        let quad: f64 = (0..r).map(|i| delta[i] * dot(&self.gram[i * r..(i + 1) * r], delta)).sum();
        let lin = dot(&self.grad, delta);
        -(2.0 * lin + quad)
    }
}

impl Deembedder for LevenbergMarquardt {
    fn name(&self) -> &'static str {
        "lm"
    }

    fn options(&self) -> &SolverOptions {
        &self.options
    }

    fn solve(
        &self,
        embedding: &dyn Embedding,
        target: &[f64],
        start: &[f64],
        prox_scale: f64,
    ) -> Result<(Vec<f64>, SolveStats), DeembedError> {
        let o = &self.options;
        let (prox_w2, shifted) = prepare_solve(o, embedding, target, start, prox_scale)?;
        let r = embedding.coord_dim();
        let mut evaluations = 1;
        let mut p = Point::evaluate(embedding, shifted, target, start, prox_w2, None)?;
        let mut model = Model::new(r);
        p.model(target, start, prox_w2, &mut model);
        let mut factor = vec![0.0; r * r];
        let mut spare: Option<Point> = None;
        let mut mu = 1e-3;
        let mut nu = 2.0;
        let mut iterations = 0;
        let termination = loop {
            if p.cost.sqrt() <= o.residual_tol {
                break Termination::ResidualTolerance;
            }
            if model.grad.iter().fold(0.0f64, |m, v| m.max(v.abs())) <= o.gtol {
                break Termination::GradientTolerance;
            }
            if iterations >= o.max_iters {
                break Termination::MaxIterations;
            }
            iterations += 1;
            // Isotropic (Levenberg) damping λ = μ · max ‖J_k‖²: the kernel depends
            // on Euclidean distances in c, so no coordinate direction is preferred.
            let lambda = mu * model.max_diag.max(f64::MIN_POSITIVE);
            let Some(delta) = model.step(lambda, &mut factor) else {
                mu *= nu;
                nu *= 2.0;
                if mu > 1e20 {
                    break Termination::Stalled;
                }
                continue;
            };
            let c_norm = p.c.iter().map(|v| v * v).sum::<f64>().sqrt();
            let d_norm = delta.iter().map(|v| v * v).sum::<f64>().sqrt();
            if d_norm <= o.xtol * (c_norm + o.xtol) {
                break Termination::StepTolerance;
            }
            let pred = model.predicted_decrease(&delta);
            let trial_c: Vec<f64> = p.c.iter().zip(&delta).map(|(c, d)| c + d).collect();
            evaluations += 1;
            let trial = Point::evaluate(embedding, trial_c, target, start, prox_w2, spare.take())?;
            let actual = p.cost - trial.cost;
            let rho = if pred > 0.0 { actual / pred } else { -1.0 };
            if rho > 0.0 && actual > 0.0 {
                let rel = actual / p.cost.max(f64::MIN_POSITIVE);
                let rel_pred = pred / p.cost.max(f64::MIN_POSITIVE);
                spare = Some(std::mem::replace(&mut p, trial));
                p.model(target, start, prox_w2, &mut model);
                mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
                nu = 2.0;
                if rel <= o.ftol && rel_pred <= o.ftol {
                    break Termination::CostTolerance;
                }
            } else {
                spare = Some(trial);
                mu *= nu;
                nu *= 2.0;
                if mu > 1e20 {
                    break Termination::Stalled;
                }
            }
        };
        let residual = Some(p.data.sqrt());
        Ok((p.c, SolveStats { iterations, evaluations, termination, residual }))
    }
}

#[cfg(test)]
mod tests {
    use super::Model;

    #[test]
    fn damped_step_solves_the_normal_equations() {
        // J = [[1, 0], [1, 1], [1, 2]], r = (−1, −2, −2): H = JᵀJ = [[3, 3], [3, 5]],
        // g = Jᵀr = (−5, −6); the undamped step is (7/6, 1/2) (least squares of J δ = −r).
        let mut model = Model::new(2);
        model.gram = vec![3.0, 3.0, 3.0, 5.0];
        model.grad = vec![-5.0, -6.0];
        let mut factor = vec![0.0; 4];
        let d = model.step(0.0, &mut factor).unwrap();
        assert!((d[0] - 7.0 / 6.0).abs() < 1e-14 && (d[1] - 0.5).abs() < 1e-14, "{d:?}");
        // Damped by λ = 1: (H + I) δ = −g → δ = (4·5 − 3·6, 3·6 − ... ) / det, det = 4·6 − 9 = 15.
        let d = model.step(1.0, &mut factor).unwrap();
        assert!((d[0] - (6.0 * 5.0 - 3.0 * 6.0) / 15.0).abs() < 1e-14, "{d:?}");
        assert!((d[1] - (4.0 * 6.0 - 3.0 * 5.0) / 15.0).abs() < 1e-14, "{d:?}");
        // The model's predicted decrease of the exact Gauss–Newton step is gᵀH⁻¹g = −gᵀδ.
        let d = model.step(0.0, &mut factor).unwrap();
        let expect = 5.0 * d[0] + 6.0 * d[1];
        assert!((model.predicted_decrease(&d) - expect).abs() < 1e-12);
        // An indefinite H is refused, not factored.
        model.gram = vec![1.0, 2.0, 2.0, 1.0];
        assert!(model.step(0.0, &mut factor).is_none());
    }
}
