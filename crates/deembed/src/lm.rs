//! Levenberg–Marquardt (Householder-QR least-squares steps) with the analytic Jacobian.

use faer::Mat;
use modlat_embedding::Embedding;

use crate::solver::check_target;
use crate::{DeembedError, Deembedder, SolveStats, SolverOptions, Termination};

/// Levenberg–Marquardt with isotropic damping `(JᵀJ + μ·max diag(JᵀJ)·I) δ = −Jᵀr`
/// and Nielsen's damping update, on the analytic Jacobian of the embedding.
///
/// Method-notes §9: with local scaling the objective has kinks where the
/// neighbour set changes; plain Gauss–Newton stalls there, the damped step
/// does not. Each step is a damped least-squares solve by QR (r ≤ 60
/// columns); rows of the Jacobian that underflowed to zero are skipped.
#[derive(Debug, Clone, Default)]
pub struct LevenbergMarquardt {
    /// Stopping rules and proximal term.
    pub options: SolverOptions,
}

struct Point {
    c: Vec<f64>,
    e: Vec<f64>,
    jac: Mat<f64>,
    cost: f64,
}

fn cost_of(e: &[f64], target: &[f64], c: &[f64], start: &[f64], prox_w2: f64) -> f64 {
    let data: f64 = e.iter().zip(target).map(|(a, b)| (a - b) * (a - b)).sum();
    let prox: f64 =
        if prox_w2 > 0.0 { c.iter().zip(start).map(|(a, b)| (a - b) * (a - b)).sum::<f64>() * prox_w2 } else { 0.0 };
    data + prox
}

/// The damped Gauss–Newton step: least-squares solution of
/// `[J_act; w I; √λ I] δ ≈ −[r_act; w (c − c₀); 0]` by Householder QR, so the
/// conditioning of J is not squared as in the normal equations.
/// `J_act`, `r_act`: the rows of the Jacobian that did not underflow to zero.
fn damped_step(
    p: &Point,
    target: &[f64],
    start: &[f64],
    prox_w: f64,
    lambda: f64,
    active: &[usize],
) -> Option<Vec<f64>> {
    let r = p.jac.ncols();
    let extra = if prox_w > 0.0 { r } else { 0 };
    let rows = active.len() + extra + r;
    // Column-major rows × r matrix and right-hand side.
    let mut m = vec![0.0; rows * r];
    let mut b = vec![0.0; rows];
    for (i, &j) in active.iter().enumerate() {
        for k in 0..r {
            m[k * rows + i] = p.jac[(j, k)];
        }
        b[i] = -(p.e[j] - target[j]);
    }
    let sl = lambda.sqrt();
    for k in 0..r {
        if extra > 0 {
            m[k * rows + active.len() + k] = prox_w;
            b[active.len() + k] = -prox_w * (p.c[k] - start[k]);
        }
        m[k * rows + active.len() + extra + k] = sl;
    }
    householder_lstsq(&mut m, &mut b, rows, r)
}

/// Least squares `min ‖M x − b‖` for a column-major `rows × cols` M of full
/// column rank (rows ≥ cols), by Householder QR in place. Returns `x`.
fn householder_lstsq(m: &mut [f64], b: &mut [f64], rows: usize, cols: usize) -> Option<Vec<f64>> {
    for k in 0..cols {
        let col = &mut m[k * rows..(k + 1) * rows];
        let norm = col[k..].iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm.is_nan() || norm <= 0.0 || !norm.is_finite() {
            return None;
        }
        let alpha = if col[k] > 0.0 { -norm } else { norm };
        // v = x − α e_k, stored in place of column k below the diagonal.
        col[k] -= alpha;
        let vnorm2 = col[k..].iter().map(|v| v * v).sum::<f64>();
        if vnorm2.is_nan() || vnorm2 <= 0.0 {
            return None;
        }
        // Apply H = I − 2 v vᵀ / ‖v‖² to the later columns and to b (v lives in column k).
        let (head, tail) = m.split_at_mut((k + 1) * rows);
        let v = &head[k * rows + k..(k + 1) * rows];
        for j in 0..(cols - k - 1) {
            let cj = &mut tail[j * rows + k..(j + 1) * rows];
            let d: f64 = cj.iter().zip(v).map(|(a, b)| a * b).sum::<f64>() * 2.0 / vnorm2;
            for (a, vv) in cj.iter_mut().zip(v) {
                *a -= d * vv;
            }
        }
        let bk = &mut b[k..];
        let d: f64 = bk.iter().zip(v).map(|(a, b)| a * b).sum::<f64>() * 2.0 / vnorm2;
        for (a, vv) in bk.iter_mut().zip(v) {
            *a -= d * vv;
        }
        // R's diagonal entry; the rest of column k (v) is no longer needed.
        let col = &mut head[k * rows..(k + 1) * rows];
        col[k] = alpha;
    }
    // Back substitution R x = (Qᵀ b)[..cols].
    let mut x = vec![0.0; cols];
    for i in (0..cols).rev() {
        let mut s = b[i];
        for j in (i + 1)..cols {
            s -= m[j * rows + i] * x[j];
        }
        let d = m[i * rows + i];
        if d == 0.0 {
            return None;
        }
        x[i] = s / d;
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Cost of the linearised model at step δ: `‖r + Jδ‖² + w² ‖c + δ − c₀‖²`.
fn model_cost(p: &Point, target: &[f64], start: &[f64], prox_w2: f64, delta: &[f64]) -> f64 {
    let (n, r) = (p.jac.nrows(), p.jac.ncols());
    let mut cost = 0.0;
    for (j, (e, t)) in p.e.iter().zip(target).enumerate().take(n) {
        let mut v = e - t;
        for (k, d) in delta.iter().enumerate().take(r) {
            v += p.jac[(j, k)] * d;
        }
        cost += v * v;
    }
    if prox_w2 > 0.0 {
        cost += prox_w2 * (0..r).map(|k| (p.c[k] + delta[k] - start[k]).powi(2)).sum::<f64>();
    }
    cost
}

impl LevenbergMarquardt {
    fn evaluate(
        embedding: &dyn Embedding,
        c: Vec<f64>,
        target: &[f64],
        start: &[f64],
        prox_w2: f64,
    ) -> Result<Point, DeembedError> {
        let (n, r) = (embedding.embed_dim(), embedding.coord_dim());
        let mut e = vec![0.0; n];
        let mut jac = Mat::<f64>::zeros(n, r);
        embedding.embed_jacobian_into(&c, &mut e, jac.as_mut())?;
        let cost = cost_of(&e, target, &c, start, prox_w2);
        Ok(Point { c, e, jac, cost })
    }

    /// Gradient `Jᵀ r (+ w² (c − c₀))`, the largest squared column norm of J,
    /// and the rows of J that matter: rows whose largest entry is below
    /// `1e-12 ×` the largest entry of J (kernel weights that underflowed or
    /// nearly so) contribute below 1e-24 relative to `JᵀJ` and are left out of
    /// the step (not of the cost).
    fn gradient(p: &Point, target: &[f64], start: &[f64], prox_w2: f64) -> (Vec<f64>, f64, Vec<usize>) {
        let (n, r) = (p.jac.nrows(), p.jac.ncols());
        let mut g = vec![0.0; r];
        let mut col2 = vec![0.0; r];
        let row_max: Vec<f64> = (0..n).map(|j| (0..r).fold(0.0f64, |m, k| m.max(p.jac[(j, k)].abs()))).collect();
        let global = row_max.iter().copied().fold(0.0f64, f64::max);
        let mut active = Vec::new();
        for j in 0..n {
            let res = p.e[j] - target[j];
            if row_max[j] == 0.0 {
                continue;
            }
            for k in 0..r {
                let v = p.jac[(j, k)];
                g[k] += v * res;
                col2[k] += v * v;
            }
            if row_max[j] >= 1e-12 * global {
                active.push(j);
            }
        }
        if prox_w2 > 0.0 {
            for k in 0..r {
                g[k] += prox_w2 * (p.c[k] - start[k]);
                col2[k] += prox_w2;
            }
        }
        (g, col2.iter().copied().fold(0.0, f64::max), active)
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
        o.validate()?;
        check_target(embedding, target)?;
        let r = embedding.coord_dim();
        if start.len() != r {
            return Err(DeembedError::ShapeMismatch { what: "start point", expected: r, found: start.len() });
        }
        let prox_w2 = match o.proximal {
            Some(w) if prox_scale > 0.0 => w * w / prox_scale,
            _ => 0.0,
        };
        let mut evaluations = 1;
        // e jumps at every atom under local scaling (an atom at distance zero is
        // skipped in the query's own neighbour list): start a hair (1e-6 √ε₀)
        // off the atom, so the model and the trial points live on one branch.
        let h = 1e-6 * prox_scale.max(0.0).sqrt() / (r as f64).sqrt();
        let shifted: Vec<f64> = start.iter().map(|v| v + h).collect();
        let mut p = Self::evaluate(embedding, shifted, target, start, prox_w2)?;
        let (mut g, mut max_diag, mut active) = Self::gradient(&p, target, start, prox_w2);
        let prox_w = prox_w2.sqrt();
        let mut mu = 1e-3;
        let mut nu = 2.0;
        let mut iterations = 0;
        let termination = loop {
            if p.cost.sqrt() <= o.residual_tol {
                break Termination::ResidualTolerance;
            }
            if g.iter().fold(0.0f64, |m, v| m.max(v.abs())) <= o.gtol {
                break Termination::GradientTolerance;
            }
            if iterations >= o.max_iters {
                break Termination::MaxIterations;
            }
            iterations += 1;
            // Isotropic (Levenberg) damping λ = μ · max ‖J_k‖²: the kernel depends
            // on Euclidean distances in c, so no coordinate direction is preferred.
            let lambda = mu * max_diag.max(f64::MIN_POSITIVE);
            let Some(delta) = damped_step(&p, target, start, prox_w, lambda, &active) else {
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
            let pred = p.cost - model_cost(&p, target, start, prox_w2, &delta);
            let trial_c: Vec<f64> = p.c.iter().zip(&delta).map(|(c, d)| c + d).collect();
            evaluations += 1;
            let trial = Self::evaluate(embedding, trial_c, target, start, prox_w2)?;
            let actual = p.cost - trial.cost;
            let rho = if pred > 0.0 { actual / pred } else { -1.0 };
            if rho > 0.0 && actual > 0.0 {
                let rel = actual / p.cost.max(f64::MIN_POSITIVE);
                let rel_pred = pred / p.cost.max(f64::MIN_POSITIVE);
                p = trial;
                (g, max_diag, active) = Self::gradient(&p, target, start, prox_w2);
                mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
                nu = 2.0;
                if rel <= o.ftol && rel_pred <= o.ftol {
                    break Termination::CostTolerance;
                }
            } else {
                mu *= nu;
                nu *= 2.0;
                if mu > 1e20 {
                    break Termination::Stalled;
                }
            }
        };
        Ok((p.c, SolveStats { iterations, evaluations, termination }))
    }
}

#[cfg(test)]
mod tests {
    use super::householder_lstsq;

    #[test]
    fn householder_least_squares_matches_normal_equations() {
        // M = [[1, 0], [1, 1], [1, 2]], b = (1, 2, 2): x = (7/6, 1/2).
        let mut m = vec![1.0, 1.0, 1.0, 0.0, 1.0, 2.0];
        let mut b = vec![1.0, 2.0, 2.0];
        let x = householder_lstsq(&mut m, &mut b, 3, 2).unwrap();
        assert!((x[0] - 7.0 / 6.0).abs() < 1e-14 && (x[1] - 0.5).abs() < 1e-14, "{x:?}");
    }
}
