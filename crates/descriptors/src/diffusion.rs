//! Heat diffusion by one backward-Euler step, `(M + tL) u = M f`, for many
//! times `t` from one symbolic sparse Cholesky factorisation.
//!
//! Many times at once ([`HeatSolver::diffuse_many`]) share numeric
//! factorisations too: with one factor of `M + t₀L` and
//! `A = (M + t₀L)⁻¹ M` (self-adjoint in the M-inner product, eigenvalues
//! `1 / (1 + t₀λ)` in (0, 1]), every `M + tL` is
//! `(M + t₀L) ((1 − s) A + s I)` for `s = t / t₀`, so
//! `u(t) = A ((1 − s) A + s I)⁻¹ f`: a shifted system in one operator. One
//! Lanczos run on `A` from `f` (one triangular solve pair per step) serves
//! every time of a group (the multi-shift property of Krylov spaces, as in
//! multi-shift CG); each shifted system has condition number at most
//! `max(s, 1/s)`, so a group spans a bounded ratio of times around its `t₀`.
//! The iteration stops on an upper bound of the M-norm error of every time
//! (see [`shifted_error_bound`]), and a time whose bound does not fall below the
//! tolerance is solved directly.
//!
//! Why backward Euler and not integration over geodesic radii: `(M + tL)⁻¹M`
//! is a smooth, intrinsic, isometry-invariant low-pass filter (it damps the
//! eigenfunction `φ_k` by `1 / (1 + tλ_k)`), needs one sparse solve per scale
//! and no geodesic distances. Averages over geodesic balls need geodesic
//! distances from every vertex to its whole ball (a truncated Dijkstra or
//! fast marching per vertex: O(|V| · ball size) per radius, so the large
//! radii cost O(|V|²)), and Dijkstra over edges overestimates distances by
//! a mesh-dependent factor; the hard ball boundary also makes the average
//! jump when a vertex enters a ball, which makes two differently sampled
//! poses correspond less well. Note that one backward-Euler step is a
//! resolvent, not the heat semigroup `exp(−t M⁻¹L)`: it damps high
//! frequencies like `1/(tλ)` rather than exponentially.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use modlat_laplace::{FactorStructure, LaplaceError, Mass, Pencil, PencilFactor, SparseMat};
use rayon::prelude::{IntoParallelIterator, IntoParallelRefIterator, ParallelIterator};

use crate::DescriptorError;

/// Solves `(M + tL) u = M f` for any `t ≥ 0`, reusing one symbolic
/// factorisation (AMD ordering) of the common sparsity pattern of `L` and `M`
/// — the [`modlat_laplace::Pencil`] the eigensolver uses for `L − σM` —;
/// one time ([`HeatSolver::diffuse`]) costs one numeric factorisation and one
/// solve, a group of times ([`HeatSolver::diffuse_many`]) one numeric
/// factorisation and one Lanczos run per column (see the module documentation).
///
/// The factor structure is forced supernodal: faer's automatic choice picks
/// the simplicial variant for these very sparse factors, whose numeric
/// factorisation measured 30–45 ms on cat0 against 20 ms supernodal.
#[derive(Debug)]
pub struct HeatSolver {
    pencil: Pencil,
    mass: Mass,
}

impl HeatSolver {
    /// Prepares the solver for the stiffness `L` (|V| × |V|, PSD) and mass `M`.
    pub fn new(stiffness: &SparseMat, mass: &Mass) -> Result<Self, DescriptorError> {
        let n = stiffness.nrows();
        if stiffness.ncols() != n || mass.matrix.nrows() != n || mass.matrix.ncols() != n {
            return Err(DescriptorError::ShapeMismatch {
                what: format!(
                    "L is {} x {}, M is {} x {}",
                    n,
                    stiffness.ncols(),
                    mass.matrix.nrows(),
                    mass.matrix.ncols()
                ),
            });
        }
        // AMD: on cat0 (27,894 vertices) its factor has 0.78 M entries; a
        // BFS-level nested dissection tried here gave 2.2 M.
        let pencil = Pencil::with_structure(stiffness, mass, FactorStructure::Supernodal).map_err(|e| match e {
            LaplaceError::ShapeMismatch { what } => DescriptorError::ShapeMismatch { what },
            other => DescriptorError::Factorization { t: 0.0, reason: other.to_string() },
        })?;
        Ok(Self { pencil, mass: mass.clone() })
    }

    /// Number of vertices |V|.
    pub fn n_vertices(&self) -> usize {
        self.pencil.n_vertices()
    }

    /// `u = (M + tL)⁻¹ M f` for every column of `f` (|V| × m), at one time `t ≥ 0`.
    pub fn diffuse(&self, f: MatRef<'_, f64>, t: f64) -> Result<Mat<f64>, DescriptorError> {
        if f.nrows() != self.n_vertices() {
            return Err(DescriptorError::ShapeMismatch {
                what: format!("diffusing {} rows on a mesh of {} vertices", f.nrows(), self.n_vertices()),
            });
        }
        if !(t >= 0.0 && t.is_finite()) {
            return Err(DescriptorError::BadParameter {
                family: "diffusion".into(),
                reason: format!("time must be finite and >= 0, got {t}"),
            });
        }
        let factor = self.pencil.factor_heat(t).map_err(|e| match e {
            LaplaceError::HeatNotPositiveDefinite { t, reason } => DescriptorError::Factorization { t, reason },
            other => DescriptorError::Factorization { t, reason: other.to_string() },
        })?;
        let mut u = self.apply_mass(f);
        factor.solve_in_place(u.as_mut());
        Ok(u)
    }

    /// [`HeatSolver::diffuse`] at every time in `times`: `t = 0` returns `f`;
    /// the positive times are grouped so that the largest of a group is at
    /// most [`GROUP_SPREAD`] times its smallest, and a group of three or more
    /// shares one factorisation at the geometric middle of its range through
    /// the shifted Lanczos iteration of the module documentation (error
    /// bound ≤ [`SHIFTED_TOL`] relative in the M-norm for every time and
    /// column); smaller groups are solved directly. Groups and columns run in
    /// parallel (rayon).
    pub fn diffuse_many(&self, f: MatRef<'_, f64>, times: &[f64]) -> Result<Vec<Mat<f64>>, DescriptorError> {
        if f.nrows() != self.n_vertices() {
            return Err(DescriptorError::ShapeMismatch {
                what: format!("diffusing {} rows on a mesh of {} vertices", f.nrows(), self.n_vertices()),
            });
        }
        if let Some(t) = times.iter().find(|t| !(**t >= 0.0 && t.is_finite())) {
            return Err(DescriptorError::BadParameter {
                family: "diffusion".into(),
                reason: format!("time must be finite and >= 0, got {t}"),
            });
        }
        let mut order: Vec<usize> = (0..times.len()).filter(|&i| times[i] > 0.0).collect();
        order.sort_by(|&a, &b| times[a].total_cmp(&times[b]));
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for i in order {
            match groups.last_mut() {
                Some(g) if times[i] <= GROUP_SPREAD * times[g[0]] => g.push(i),
                _ => groups.push(vec![i]),
            }
        }
        let solved: Vec<Vec<(usize, Mat<f64>)>> = groups
            .par_iter()
            .map(|g| {
                if g.len() < 3 {
                    return g.iter().map(|&i| Ok((i, self.diffuse(f, times[i])?))).collect();
                }
                let group_times: Vec<f64> = g.iter().map(|&i| times[i]).collect();
                let solved = self.diffuse_group(f, &group_times)?;
                Ok(g.iter().copied().zip(solved).collect())
            })
            .collect::<Result<_, DescriptorError>>()?;
        let mut out: Vec<Option<Mat<f64>>> = times.iter().map(|&t| (t == 0.0).then(|| f.to_owned())).collect();
        for (i, u) in solved.into_iter().flatten() {
            out[i] = Some(u);
        }
        out.into_iter()
            .enumerate()
            .map(|(i, u)| {
                u.ok_or_else(|| DescriptorError::Factorization { t: times[i], reason: "time not solved".into() })
            })
            .collect()
    }

    /// One group of positive times (sorted ascending): one factorisation at
    /// `t₀ = √(t_min t_max)` and one shifted Lanczos run per column of `f`;
    /// a time that did not converge is solved directly.
    fn diffuse_group(&self, f: MatRef<'_, f64>, times: &[f64]) -> Result<Vec<Mat<f64>>, DescriptorError> {
        let (lo, hi) = (times[0], times[times.len() - 1]);
        let t0 = (lo * hi).sqrt();
        let factor = self.factor(t0)?;
        let columns: Vec<(Mat<f64>, Vec<bool>)> =
            (0..f.ncols()).into_par_iter().map(|c| self.shifted_lanczos(&factor, f.col(c), t0, times)).collect();
        let mut out: Vec<Mat<f64>> = (0..times.len()).map(|_| Mat::zeros(f.nrows(), f.ncols())).collect();
        for (c, (u, converged)) in columns.iter().enumerate() {
            for (j, &t) in times.iter().enumerate() {
                if converged[j] {
                    out[j].as_mut().col_mut(c).copy_from(u.col(j));
                } else {
                    let direct = self.diffuse(f.subcols(c, 1), t)?;
                    out[j].as_mut().col_mut(c).copy_from(direct.col(0));
                }
            }
        }
        Ok(out)
    }

    /// The numeric factorisation of `M + tL`.
    fn factor(&self, t: f64) -> Result<PencilFactor, DescriptorError> {
        self.pencil.factor_heat(t).map_err(|e| match e {
            LaplaceError::HeatNotPositiveDefinite { t, reason } => DescriptorError::Factorization { t, reason },
            other => DescriptorError::Factorization { t, reason: other.to_string() },
        })
    }

    /// Lanczos on `A = (M + t₀L)⁻¹ M` (M-inner product) from `f`, and
    /// `u(t) ≈ ‖f‖_M V T z` with `((1 − s) T + s I) z = e₁` for every time:
    /// returns |V| × times and which times met [`SHIFTED_TOL`].
    fn shifted_lanczos(
        &self,
        factor: &PencilFactor,
        f: faer::ColRef<'_, f64>,
        t0: f64,
        times: &[f64],
    ) -> (Mat<f64>, Vec<bool>) {
        let n = f.nrows();
        let shifts: Vec<f64> = times.iter().map(|t| t / t0).collect();
        let mut out = Mat::zeros(n, times.len());
        let mut v: Vec<f64> = f.iter().copied().collect();
        let mut mv = self.mass_times(&v);
        let beta0 = dot(&v, &mv).max(0.0).sqrt();
        if beta0 == 0.0 || !beta0.is_finite() {
            // f = 0 diffuses to 0; a non-finite f is left to the direct solve.
            return (out, vec![beta0 == 0.0; times.len()]);
        }
        for (x, y) in v.iter_mut().zip(mv.iter_mut()) {
            *x /= beta0;
            *y /= beta0;
        }
        let mut basis: Vec<f64> = Vec::with_capacity(n * 64);
        let (mut alpha, mut beta) = (Vec::new(), Vec::new());
        let mut converged = vec![false; times.len()];
        let mut w = vec![0.0; n];
        let mut mprev = vec![0.0; n];
        for step in 0..MAX_SHIFTED_STEPS {
            basis.extend_from_slice(&v);
            w.copy_from_slice(&mv);
            factor.solve_in_place(faer::MatMut::from_column_major_slice_mut(&mut w, n, 1));
            let prev = (step > 0).then(|| &basis[(step - 1) * n..step * n]);
            if let Some(prev) = prev {
                let b = beta[step - 1];
                w.iter_mut().zip(prev).for_each(|(x, p)| *x -= b * p);
            }
            let mut a = 0.0;
            // Two local passes keep the new vector orthogonal to the last two
            // (the second one's coefficients are rounding).
            for pass in 0..2 {
                let c = dot(&mv, &w);
                w.iter_mut().zip(&v).for_each(|(x, p)| *x -= c * p);
                a += c;
                if let (1, Some(prev)) = (pass, prev) {
                    let d = dot(&mprev, &w);
                    w.iter_mut().zip(prev).for_each(|(x, p)| *x -= d * p);
                }
            }
            alpha.push(a);
            let mw = self.mass_times(&w);
            let b = dot(&w, &mw).max(0.0).sqrt();
            beta.push(b);
            let breakdown = b.is_nan() || b <= 1e-300;
            let last = step + 1 == MAX_SHIFTED_STEPS || breakdown;
            if last || (step + 1) % CHECK_EVERY == 0 {
                let done = shifts.iter().all(|&s| shifted_error_bound(&alpha, &beta, s) <= SHIFTED_TOL);
                if done || last {
                    for (j, &s) in shifts.iter().enumerate() {
                        converged[j] = shifted_error_bound(&alpha, &beta, s) <= SHIFTED_TOL;
                    }
                    break;
                }
            }
            std::mem::swap(&mut mprev, &mut mv);
            for ((x, y), (wi, mwi)) in v.iter_mut().zip(mv.iter_mut()).zip(w.iter().zip(&mw)) {
                *x = wi / b;
                *y = mwi / b;
            }
        }
        let m = alpha.len();
        let mut coef = Mat::zeros(m, times.len());
        for (j, &s) in shifts.iter().enumerate() {
            let z = shifted_coefficients(&alpha, &beta, s);
            for i in 0..m {
                coef[(i, j)] = beta0 * z[i];
            }
        }
        let vmat = MatRef::from_column_major_slice(&basis[..n * m], n, m);
        matmul(out.as_mut(), Accum::Replace, vmat, coef.as_ref(), 1.0, Par::Seq);
        (out, converged)
    }

    /// `M x` for one vector.
    fn mass_times(&self, x: &[f64]) -> Vec<f64> {
        if self.mass.is_lumped() {
            return x.iter().zip(&self.mass.diagonal).map(|(a, m)| a * m).collect();
        }
        let m = self.mass.matrix.as_ref();
        let mut out = vec![0.0; x.len()];
        for (j, &xj) in x.iter().enumerate() {
            for (i, v) in m.row_idx_of_col(j).zip(m.val_of_col(j)) {
                out[i] += v * xj;
            }
        }
        out
    }

    /// `M f`.
    fn apply_mass(&self, f: MatRef<'_, f64>) -> Mat<f64> {
        if self.mass.is_lumped() {
            return Mat::from_fn(f.nrows(), f.ncols(), |i, j| self.mass.diagonal[i] * f[(i, j)]);
        }
        let mut out = Mat::zeros(f.nrows(), f.ncols());
        let m = self.mass.matrix.as_ref();
        for c in 0..f.ncols() {
            for j in 0..m.ncols() {
                let x = f[(j, c)];
                for (i, v) in m.row_idx_of_col(j).zip(m.val_of_col(j)) {
                    out[(i, c)] += v * x;
                }
            }
        }
        out
    }
}

/// Largest ratio of the largest to the smallest time of one group sharing a
/// factorisation in [`HeatSolver::diffuse_many`] (every shifted system then
/// has condition number at most its square root).
pub const GROUP_SPREAD: f64 = 400.0;

/// Relative M-norm error bound at which the shifted Lanczos iteration of
/// [`HeatSolver::diffuse_many`] stops.
pub const SHIFTED_TOL: f64 = 1e-12;

/// Most Lanczos steps per group and column before the remaining times are solved directly.
const MAX_SHIFTED_STEPS: usize = 400;

/// Steps between convergence checks.
const CHECK_EVERY: usize = 4;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `T z` for `((1 − s) T + s I) z = e₁` with `T` the symmetric tridiagonal
/// Lanczos matrix (diagonal `alpha`, off-diagonal `beta[..m − 1]`): the
/// coefficients of `u / ‖f‖_M` in the Lanczos basis. The matrix is positive
/// definite (the eigenvalues of `T` lie in (0, 1]), so elimination without
/// pivoting is stable.
fn shifted_coefficients(alpha: &[f64], beta: &[f64], s: f64) -> Vec<f64> {
    let z = shifted_solve(alpha, beta, s);
    let m = alpha.len();
    (0..m)
        .map(|i| {
            let mut y = alpha[i] * z[i];
            if i > 0 {
                y += beta[i - 1] * z[i - 1];
            }
            if i + 1 < m {
                y += beta[i] * z[i + 1];
            }
            y
        })
        .collect()
}

/// `z = ((1 − s) T + s I)⁻¹ e₁` by the Thomas algorithm.
fn shifted_solve(alpha: &[f64], beta: &[f64], s: f64) -> Vec<f64> {
    let m = alpha.len();
    let diag: Vec<f64> = alpha.iter().map(|a| (1.0 - s) * a + s).collect();
    let off = |i: usize| (1.0 - s) * beta[i];
    let mut c = vec![0.0; m];
    let mut d = vec![0.0; m];
    let mut piv = diag[0];
    c[0] = if m > 1 { off(0) / piv } else { 0.0 };
    d[0] = 1.0 / piv;
    for i in 1..m {
        piv = diag[i] - off(i - 1) * c[i - 1];
        c[i] = if i + 1 < m { off(i) / piv } else { 0.0 };
        d[i] = -off(i - 1) * d[i - 1] / piv;
    }
    let mut z = d;
    for i in (0..m - 1).rev() {
        z[i] -= c[i] * z[i + 1];
    }
    z
}

/// An upper bound of `‖u − u_m‖_M / ‖u_m‖_M` after m Lanczos steps at
/// `s = t / t₀`: with `y = ((1 − s)A + sI)⁻¹ f` and `u = A y`, the Lanczos
/// approximation has shifted residual `r = −(1 − s) β_{m} z_m v_{m+1} ‖f‖`, and
/// `u − u_m = A((1 − s)A + sI)⁻¹ r + β_m z_m v_{m+1} ‖f‖`, where
/// `‖A((1 − s)A + sI)⁻¹‖_M ≤ 1` on (0, 1]; so
/// `‖u − u_m‖_M ≤ ‖f‖_M β_m |z_m| (1 + |1 − s|)`.
fn shifted_error_bound(alpha: &[f64], beta: &[f64], s: f64) -> f64 {
    let m = alpha.len();
    let z = shifted_solve(alpha, beta, s);
    let y = shifted_coefficients(alpha, beta, s);
    let norm = y.iter().map(|x| x * x).sum::<f64>().sqrt();
    beta[m - 1] * z[m - 1].abs() * (1.0 + (1.0 - s).abs()) / norm
}
