//! Two baselines of the functional-map family that look at both directions
//! of a map: coupled functional maps (Eynard, Rodolà, Glashoff & Bronstein
//! 2016, "Coupled functional maps") and adjoint-regularised functional maps
//! (Huang & Ovsjanikov 2017, "Adjoint map representation for shape analysis
//! and matching").
//!
//! Notation as in the [`energy`](crate::FmapEnergy) module: `C` (r × c)
//! carries source coefficients to target coefficients, `A = Φᵀ M F` (c × q),
//! `B = Φ̃ᵀ M̃ F̃` (r × q), `W` the Laplacian mask (r × c,
//! [`laplacian_mask`](crate::laplacian_mask)), `∘` the entrywise product.
//!
//! **Coupled.** Both directions, `C` (source → target) and `D` (c × r,
//! target → source), are estimated together, each preserving the descriptors
//! and commuting with the Laplacians, coupled by asking them to be each
//! other's inverse:
//!
//! ```text
//! E(C, D) = w_d/τ_A · ½‖C A − B‖² + w_d/τ_B · ½‖D B − A‖²
//!         + w_l/τ_l · ½ (Σ W∘C∘C + Σ Wᵀ∘D∘D)
//!         + w_c · ½ (‖C D − I‖² + ‖D C − I‖²)
//! ```
//!
//! minimised by alternation (exact minimisation in `C` with `D` fixed, then
//! in `D` with `C` fixed; the energy never increases), starting from both
//! uncoupled fits (`w_c = 0`). With `D` fixed, `E` is quadratic in `C` with
//! the normal equation
//!
//! ```text
//! C (w_d'/τ_A A Aᵀ + w_c D Dᵀ) + w_c DᵀD C + w_l'/τ_l W∘C = w_d'/τ_A B Aᵀ + 2 w_c Dᵀ
//! ```
//!
//! (and symmetrically in `D`).
//!
//! **Adjoint-regularised.** For an area-preserving map the functional map of
//! the inverse is the adjoint of the map's functional map (Huang &
//! Ovsjanikov 2017), and in M-orthonormal bases the adjoint of `C` is `Cᵀ`.
//! The regularised fit asks the adjoint to carry the target descriptors back
//! to the source ones, which makes the reverse direction part of a single
//! quadratic problem in `C`:
//!
//! ```text
//! E(C) = w_d/τ_A · ½‖C A − B‖² + w_a/τ_B · ½‖Cᵀ B − A‖² + w_l/τ_l · ½ Σ W∘C∘C,
//! C (w_d'/τ_A A Aᵀ) + (w_a'/τ_B B Bᵀ) C + w_l'/τ_l W∘C = (w_d'/τ_A + w_a'/τ_B) B Aᵀ.
//! ```
//!
//! Normalisers (so one set of weights serves any scale, basis size and
//! number of descriptors): `τ_A = ‖A‖² / m`, `τ_B = ‖B‖² / m`,
//! `τ_l = m Σ W / (r c)` with `m = min(r, c)`; the primed weights are the
//! weights divided by their sum.
//!
//! Both normal equations have the form `X P + Q X + V∘X = R` with `P`, `Q`
//! symmetric positive semi-definite and `V ≥ 0` entrywise; the operator is
//! symmetric positive definite whenever the system is determined, and it is
//! solved by conjugate gradients preconditioned by the row blocks
//! `P + diag(V[i, :]) + Qᵢᵢ I` (exact when `Q` is diagonal), `O(k³)` per
//! iteration — no `k² × k²` matrix is formed.

use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef};
use modlat_laplace::Spectrum;

use crate::basis::{a_b, at_b};
use crate::fit::{Projected, project_descriptors};
use crate::{FmapError, FunctionalMap, LaplacianMask, laplacian_mask};

/// Weights and sizes of [`FunctionalMap::fit_coupled`] (module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CoupledOptions {
    /// Size of the source basis (columns of C).
    pub k_source: usize,
    /// Size of the target basis (rows of C).
    pub k_target: usize,
    /// w_d: descriptor preservation (both directions).
    pub descriptor: f64,
    /// w_l: Laplacian commutativity (both directions).
    pub laplacian: f64,
    /// w_c: the coupling `‖C D − I‖² + ‖D C − I‖²`.
    pub coupling: f64,
    /// The Laplacian mask.
    pub mask: LaplacianMask,
    /// At most this many alternations (one C step and one D step each).
    pub iterations: usize,
    /// Stop when an alternation lowers the energy by less than this fraction.
    pub tolerance: f64,
}

impl Default for CoupledOptions {
    /// k = 50, w_d = 1, w_l = 10⁻², w_c = 10⁻¹, resolvent mask γ = 0.5,
    /// at most 20 alternations, relative tolerance 10⁻⁶.
    fn default() -> Self {
        Self {
            k_source: 50,
            k_target: 50,
            descriptor: 1.0,
            laplacian: 1e-2,
            coupling: 1e-1,
            mask: LaplacianMask::Resolvent { gamma: 0.5 },
            iterations: 20,
            tolerance: 1e-6,
        }
    }
}

/// Weights and sizes of [`FunctionalMap::fit_adjoint`] (module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdjointOptions {
    /// Size of the source basis (columns of C).
    pub k_source: usize,
    /// Size of the target basis (rows of C).
    pub k_target: usize,
    /// w_d: descriptor preservation by `C`.
    pub descriptor: f64,
    /// w_a: descriptor preservation by the adjoint `Cᵀ`, target → source.
    pub adjoint: f64,
    /// w_l: Laplacian commutativity.
    pub laplacian: f64,
    /// The Laplacian mask.
    pub mask: LaplacianMask,
}

impl Default for AdjointOptions {
    /// k = 50, w_d = w_a = 1, w_l = 10⁻², resolvent mask γ = 0.5.
    fn default() -> Self {
        Self {
            k_source: 50,
            k_target: 50,
            descriptor: 1.0,
            adjoint: 1.0,
            laplacian: 1e-2,
            mask: LaplacianMask::Resolvent { gamma: 0.5 },
        }
    }
}

/// What [`FunctionalMap::fit_coupled`] did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CoupledReport {
    /// The energy of the module docs after the uncoupled start and after
    /// every alternation (non-increasing).
    pub energies: Vec<f64>,
    /// `‖C D − I‖ / √r` at the end.
    pub inverse_residual: f64,
    /// Every masked-Sylvester solve of the fit, in order (two per alternation).
    pub solves: Vec<SylvesterReport>,
}

/// The relative residual [`solve_sylvester_masked`] aims for, `‖R − A(X)‖ / ‖R‖`.
pub const SYLVESTER_TOLERANCE: f64 = 1e-12;

/// The relative residual [`solve_sylvester_masked`] still accepts when it
/// reaches its iteration cap first (reported as not converged); above it the
/// solve is an error, [`FmapError::NotConverged`].
pub const SYLVESTER_ACCEPTED: f64 = 1e-8;

/// What one [`solve_sylvester_masked`] did.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SylvesterReport {
    /// Conjugate-gradient iterations.
    pub iterations: usize,
    /// Relative residual `‖R − A(X)‖ / ‖R‖` of the returned X (recomputed, not the recursion's).
    pub residual: f64,
    /// Whether it reached [`SYLVESTER_TOLERANCE`]; `false`: it stopped at its
    /// iteration cap `10 r c + 100` with the residual within [`SYLVESTER_ACCEPTED`].
    pub converged: bool,
}

fn check_weights(weights: &[(&'static str, f64)]) -> Result<f64, FmapError> {
    for &(name, value) in weights {
        if !(value.is_finite() && value >= 0.0) {
            return Err(FmapError::BadParameter { name, value });
        }
    }
    let total: f64 = weights.iter().map(|w| w.1).sum();
    if total <= 0.0 {
        return Err(FmapError::BadParameter { name: "sum of the energy weights", value: 0.0 });
    }
    Ok(total)
}

fn check_mask(mask: LaplacianMask) -> Result<(), FmapError> {
    if let LaplacianMask::Resolvent { gamma } = mask
        && !(gamma > 0.0 && gamma <= 1.0)
    {
        return Err(FmapError::BadParameter { name: "resolvent gamma", value: gamma });
    }
    Ok(())
}

/// `τ_A, τ_B, τ_l` of the module docs.
fn normalisers(a: MatRef<'_, f64>, b: MatRef<'_, f64>, mask: MatRef<'_, f64>) -> (f64, f64, f64) {
    let (r, c) = (mask.nrows(), mask.ncols());
    let m = r.min(c) as f64;
    let guard = |v: f64| if v > 0.0 && v.is_finite() { v } else { 1.0 };
    let sum: f64 = mask.col_iter().map(|col| col.iter().sum::<f64>()).sum();
    (guard(a.squared_norm_l2() / m), guard(b.squared_norm_l2() / m), guard(m * sum / (r * c) as f64))
}

/// The operator `X ↦ X P + Q X + V∘X`.
fn apply(x: MatRef<'_, f64>, p: MatRef<'_, f64>, q: MatRef<'_, f64>, v: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = a_b(x, p) + a_b(q, x);
    for j in 0..x.ncols() {
        for i in 0..x.nrows() {
            out[(i, j)] += v[(i, j)] * x[(i, j)];
        }
    }
    out
}

fn dot(x: MatRef<'_, f64>, y: MatRef<'_, f64>) -> f64 {
    (0..x.ncols()).map(|j| x.col(j).iter().zip(y.col(j).iter()).map(|(a, b)| a * b).sum::<f64>()).sum()
}

/// Solves `X P + Q X + V∘X = R` (X r × c, P c × c and Q r × r symmetric
/// positive semi-definite, V ≥ 0) by block-Jacobi-preconditioned conjugate
/// gradients from `x0`, to a relative residual of [`SYLVESTER_TOLERANCE`]
/// (module docs), with the report of the iteration. At the iteration cap the
/// residual is recomputed: within [`SYLVESTER_ACCEPTED`] the solution is
/// returned with `converged: false`, beyond it the solve fails
/// ([`FmapError::NotConverged`]).
pub fn solve_sylvester_masked(
    p: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    v: MatRef<'_, f64>,
    rhs: MatRef<'_, f64>,
    x0: Option<MatRef<'_, f64>>,
) -> Result<(Mat<f64>, SylvesterReport), FmapError> {
    let (r, c) = (rhs.nrows(), rhs.ncols());
    if p.nrows() != c || p.ncols() != c || q.nrows() != r || q.ncols() != r || v.nrows() != r || v.ncols() != c {
        return Err(FmapError::ShapeMismatch {
            what: format!(
                "X P + Q X + V∘X = R with R {r} × {c}, P {} × {}, Q {} × {}, V {} × {}",
                p.nrows(),
                p.ncols(),
                q.nrows(),
                q.ncols(),
                v.nrows(),
                v.ncols()
            ),
        });
    }
    // Block-Jacobi preconditioner: row i of X against `P + diag(V[i, :]) + Q[i, i] I`,
    // exact when Q is diagonal (the row-separable fits converge in one step).
    let scale = (0..c).map(|j| p[(j, j)].abs()).chain((0..r).map(|i| q[(i, i)].abs())).fold(0.0f64, f64::max)
        + v.col_iter().map(|col| col.iter().fold(0.0f64, |m, d| m.max(d.abs()))).fold(0.0, f64::max);
    if !(scale > 0.0 && scale.is_finite()) {
        return Err(FmapError::Numerical {
            step: "masked Sylvester solve",
            why: format!("the operator's scale is {scale} (P, Q and V all zero, or not finite)"),
        });
    }
    let blocks = (0..r)
        .map(|i| {
            let mut m = p.to_owned();
            for j in 0..c {
                m[(j, j)] += v[(i, j)] + q[(i, i)] + 1e-13 * scale;
            }
            m.llt(faer::Side::Lower).map_err(|e| FmapError::Numerical {
                step: "masked Sylvester preconditioner (Cholesky)",
                why: format!("the block of row {i} is not positive definite ({e:?})"),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut x = x0.map_or_else(|| Mat::zeros(r, c), |x| x.to_owned());
    let mut res = rhs.to_owned() - apply(x.as_ref(), p, q, v);
    let precond = |m: &Mat<f64>| {
        let mut out = Mat::zeros(r, c);
        for (i, llt) in blocks.iter().enumerate() {
            let row = Mat::from_fn(c, 1, |j, _| m[(i, j)]);
            let sol = llt.solve(row.as_ref());
            for j in 0..c {
                out[(i, j)] = sol[(j, 0)];
            }
        }
        out
    };
    let mut z = precond(&res);
    let mut dir = z.clone();
    let mut rz = dot(res.as_ref(), z.as_ref());
    let norm = rhs.norm_l2().max(f64::MIN_POSITIVE);
    let target = SYLVESTER_TOLERANCE * norm;
    let max_iter = 10 * r * c + 100;
    let mut iterations = 0;
    let mut converged = false;
    while iterations < max_iter {
        if res.norm_l2() <= target {
            converged = true;
            break;
        }
        let ad = apply(dir.as_ref(), p, q, v);
        let curvature = dot(dir.as_ref(), ad.as_ref());
        if curvature.is_nan() || curvature <= 0.0 {
            return Err(FmapError::Numerical {
                step: "masked Sylvester conjugate gradients",
                why: format!(
                    "curvature {curvature:e} at iteration {iterations}: the operator is not positive definite"
                ),
            });
        }
        iterations += 1;
        let alpha = rz / curvature;
        x += alpha * &dir;
        res -= alpha * &ad;
        z = precond(&res);
        let rz_new = dot(res.as_ref(), z.as_ref());
        dir = &z + (rz_new / rz) * &dir;
        rz = rz_new;
    }
    if x.col_iter().any(|col| col.iter().any(|e| !e.is_finite())) {
        return Err(FmapError::NonFinite { what: "solution of the functional-map normal equation" });
    }
    // The recursion's residual drifts from the true one: the report and the
    // acceptance use the recomputed residual.
    let residual = (rhs.to_owned() - apply(x.as_ref(), p, q, v)).norm_l2() / norm;
    converged = converged || res.norm_l2() <= target;
    if !converged && (residual.is_nan() || residual > SYLVESTER_ACCEPTED) {
        return Err(FmapError::NotConverged {
            solver: "masked Sylvester conjugate gradients",
            iterations,
            residual,
            accepted: SYLVESTER_ACCEPTED,
        });
    }
    Ok((x, SylvesterReport { iterations, residual, converged }))
}

/// Weighted terms of the coupled energy (coefficient form).
struct Coupled<'a> {
    a: MatRef<'a, f64>,
    b: MatRef<'a, f64>,
    mask: MatRef<'a, f64>,
    wa: f64,
    wb: f64,
    wl: f64,
    wc: f64,
}

impl Coupled<'_> {
    fn energy(&self, c: MatRef<'_, f64>, d: MatRef<'_, f64>) -> f64 {
        let masked = |x: MatRef<'_, f64>, transposed: bool| -> f64 {
            let mut s = 0.0;
            for j in 0..x.ncols() {
                for i in 0..x.nrows() {
                    let w = if transposed { self.mask[(j, i)] } else { self.mask[(i, j)] };
                    s += w * x[(i, j)].powi(2);
                }
            }
            s
        };
        let inv = |x: MatRef<'_, f64>, y: MatRef<'_, f64>| -> f64 {
            let mut p = a_b(x, y);
            for i in 0..p.nrows() {
                p[(i, i)] -= 1.0;
            }
            p.squared_norm_l2()
        };
        0.5 * (self.wa * (a_b(c, self.a) - self.b).squared_norm_l2()
            + self.wb * (a_b(d, self.b) - self.a).squared_norm_l2()
            + self.wl * (masked(c, false) + masked(d, true))
            + self.wc * (inv(c, d) + inv(d, c)))
    }

    /// argmin over X of `wx/2 ‖X F − G‖² + wl/2 Σ V∘X∘X + wc/2 (‖X Y − I‖² + ‖Y X − I‖²)`.
    fn step(
        &self,
        f: MatRef<'_, f64>,
        g: MatRef<'_, f64>,
        v: MatRef<'_, f64>,
        wx: f64,
        y: MatRef<'_, f64>,
        x0: MatRef<'_, f64>,
    ) -> Result<(Mat<f64>, SylvesterReport), FmapError> {
        let p = wx * a_b(f, f.transpose()) + self.wc * a_b(y, y.transpose());
        let q = self.wc * at_b(y, y);
        let vv = Mat::from_fn(v.nrows(), v.ncols(), |i, j| self.wl * v[(i, j)]);
        let rhs = wx * a_b(g, f.transpose()) + (2.0 * self.wc) * y.transpose();
        solve_sylvester_masked(p.as_ref(), q.as_ref(), vv.as_ref(), rhs.as_ref(), Some(x0))
    }
}

/// The coupled fit on coefficients (module docs): `A` (c × q), `B` (r × q),
/// the mask `W` (r × c); returns `C` (r × c), `D` (c × r) and the report.
pub fn coupled_coefficients(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    mask: MatRef<'_, f64>,
    options: &CoupledOptions,
) -> Result<(Mat<f64>, Mat<f64>, CoupledReport), FmapError> {
    let total = check_weights(&[
        ("descriptor", options.descriptor),
        ("laplacian", options.laplacian),
        ("coupling", options.coupling),
    ])?;
    if !(options.tolerance.is_finite() && options.tolerance >= 0.0) {
        return Err(FmapError::BadParameter { name: "tolerance", value: options.tolerance });
    }
    let (r, c) = (b.nrows(), a.nrows());
    if a.ncols() != b.ncols() || mask.nrows() != r || mask.ncols() != c {
        return Err(FmapError::ShapeMismatch {
            what: format!(
                "A {} × {}, B {} × {}, mask {} × {}",
                a.nrows(),
                a.ncols(),
                b.nrows(),
                b.ncols(),
                mask.nrows(),
                mask.ncols()
            ),
        });
    }
    let (ta, tb, tl) = normalisers(a, b, mask);
    let w = Coupled {
        a,
        b,
        mask,
        wa: options.descriptor / total / ta,
        wb: options.descriptor / total / tb,
        wl: options.laplacian / total / tl,
        wc: options.coupling / total,
    };
    let mask_t = mask.transpose().to_owned();
    let uncoupled = Coupled { wc: 0.0, ..w };
    let (zc, zd) = (Mat::<f64>::zeros(r, c), Mat::<f64>::zeros(c, r));
    let mut solves = Vec::new();
    let (mut cm, sc) = uncoupled.step(a, b, mask, w.wa, zd.as_ref(), zc.as_ref())?;
    let (mut dm, sd) = uncoupled.step(b, a, mask_t.as_ref(), w.wb, zc.as_ref(), zd.as_ref())?;
    solves.extend([sc, sd]);
    let mut energies = vec![w.energy(cm.as_ref(), dm.as_ref())];
    if w.wc > 0.0 {
        for _ in 0..options.iterations {
            let (c_next, sc) = w.step(a, b, mask, w.wa, dm.as_ref(), cm.as_ref())?;
            cm = c_next;
            let (d_next, sd) = w.step(b, a, mask_t.as_ref(), w.wb, cm.as_ref(), dm.as_ref())?;
            dm = d_next;
            solves.extend([sc, sd]);
            let e = w.energy(cm.as_ref(), dm.as_ref());
            let last = energies[energies.len() - 1];
            energies.push(e);
            if last - e <= options.tolerance * last.abs() {
                break;
            }
        }
    }
    let mut cd = a_b(cm.as_ref(), dm.as_ref());
    for i in 0..r {
        cd[(i, i)] -= 1.0;
    }
    let inverse_residual = cd.norm_l2() / (r as f64).sqrt();
    Ok((cm, dm, CoupledReport { energies, inverse_residual, solves }))
}

/// The adjoint-regularised fit on coefficients (module docs): `A` (c × q),
/// `B` (r × q), the mask `W` (r × c); returns `C` (r × c) and the report of
/// its masked-Sylvester solve.
pub fn adjoint_coefficients(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    mask: MatRef<'_, f64>,
    options: &AdjointOptions,
) -> Result<(Mat<f64>, SylvesterReport), FmapError> {
    let total = check_weights(&[
        ("descriptor", options.descriptor),
        ("adjoint", options.adjoint),
        ("laplacian", options.laplacian),
    ])?;
    let (r, c) = (b.nrows(), a.nrows());
    if a.ncols() != b.ncols() || mask.nrows() != r || mask.ncols() != c {
        return Err(FmapError::ShapeMismatch {
            what: format!("A {} × {}, B {} × {}, mask {} × {}", a.nrows(), a.ncols(), b.nrows(), b.ncols(), r, c),
        });
    }
    let (ta, tb, tl) = normalisers(a, b, mask);
    let (wd, wa, wl) = (options.descriptor / total / ta, options.adjoint / total / tb, options.laplacian / total / tl);
    let p = wd * a_b(a, a.transpose());
    let q = wa * a_b(b, b.transpose());
    let v = Mat::from_fn(r, c, |i, j| wl * mask[(i, j)]);
    let rhs = (wd + wa) * a_b(b, a.transpose());
    solve_sylvester_masked(p.as_ref(), q.as_ref(), v.as_ref(), rhs.as_ref(), None)
}

fn check_sizes(k_source: usize, k_target: usize) -> Result<(), FmapError> {
    if k_source == 0 || k_target == 0 {
        return Err(FmapError::EmptyBasis);
    }
    Ok(())
}

/// The checked inputs both fits share: the descriptors' coefficients `A`
/// (k_source × q), `B` (k_target × q) and the Laplacian mask.
struct Inputs {
    a: Mat<f64>,
    b: Mat<f64>,
    mask: Mat<f64>,
}

/// [`Inputs`] of a fit, its sizes and mask checked.
fn projected(
    source: &Spectrum,
    target: &Spectrum,
    source_desc: MatRef<'_, f64>,
    target_desc: MatRef<'_, f64>,
    mask: LaplacianMask,
    k_source: usize,
    k_target: usize,
) -> Result<Inputs, FmapError> {
    check_mask(mask)?;
    check_sizes(k_source, k_target)?;
    let Projected { a, b, .. } = project_descriptors(source, target, k_source, k_target, source_desc, target_desc)?;
    let mask = laplacian_mask(mask, &source.evals[..k_source], &target.evals[..k_target]);
    Ok(Inputs { a, b, mask })
}

impl FunctionalMap {
    /// Coupled functional maps (module docs) from corresponding descriptors
    /// (|V| × q, |Ṽ| × q): `C` source → target (k_target × k_source), `D`
    /// target → source (k_source × k_target) and the report.
    pub fn fit_coupled(
        source: &Spectrum,
        target: &Spectrum,
        source_desc: MatRef<'_, f64>,
        target_desc: MatRef<'_, f64>,
        options: &CoupledOptions,
    ) -> Result<(Self, Self, CoupledReport), FmapError> {
        let Inputs { a, b, mask } =
            projected(source, target, source_desc, target_desc, options.mask, options.k_source, options.k_target)?;
        let (cm, dm, report) = coupled_coefficients(a.as_ref(), b.as_ref(), mask.as_ref(), options)?;
        Ok((Self::from_matrix(cm)?, Self::from_matrix(dm)?, report))
    }

    /// Adjoint-regularised functional map (module docs), source → target
    /// (k_target × k_source), from corresponding descriptors (|V| × q, |Ṽ| × q).
    /// Its solve's report: [`adjoint_coefficients`].
    pub fn fit_adjoint(
        source: &Spectrum,
        target: &Spectrum,
        source_desc: MatRef<'_, f64>,
        target_desc: MatRef<'_, f64>,
        options: &AdjointOptions,
    ) -> Result<Self, FmapError> {
        let Inputs { a, b, mask } =
            projected(source, target, source_desc, target_desc, options.mask, options.k_source, options.k_target)?;
        Self::from_matrix(adjoint_coefficients(a.as_ref(), b.as_ref(), mask.as_ref(), options)?.0)
    }
}
