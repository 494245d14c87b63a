//! The affine and non-rigid stages on top of the rigid alignment: affine ICP
//! on symmetric matches, then a smooth displacement of the target in its
//! own eigenfunctions, coarse to fine.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use modlat_laplace::Spectrum;
use modlat_mesh::TriMesh;
use modlat_transfer::PointMap;
use serde::{Deserialize, Serialize};

use crate::points::{P3, changed, nearest, symmetric_matching, symmetric_residual};
use crate::rigid::{RigidOptions, rigid_alignment};
use crate::{AlignError, AlignReport, Aligned, StageReport, Stop};

/// Parameters of [`affine_point_map`] (and the affine stage of [`deform_point_map`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AffineOptions {
    /// The rigid alignment it starts from.
    pub rigid: RigidOptions,
    /// Rounds of affine ICP (0: none). All of them run: the ridge pulls every
    /// round's increment towards the identity, so repeated matches are not a
    /// fixed point.
    pub rounds: usize,
    /// Ridge `ridge |A − I|²` that keeps every round's affine map near the
    /// identity (relative to the unit-area data term).
    pub ridge: f64,
}

impl Default for AffineOptions {
    fn default() -> Self {
        AffineOptions { rigid: RigidOptions::default(), rounds: 10, ridge: 1e-3 }
    }
}

/// Parameters of [`deform_point_map`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeformOptions {
    /// The rigid and affine alignment it starts from.
    pub affine: AffineOptions,
    /// First basis size of the displacement field (eigenfunctions of the target).
    pub k_start: usize,
    /// Last basis size (capped at the target's eigenpairs; 0: no non-rigid step).
    pub k_end: usize,
    /// Basis growth per level.
    pub step: usize,
    /// Rounds of matching and fitting per level, at most (a level stops
    /// early when its matches repeat).
    pub rounds: usize,
    /// Weight `μ` of the displacement's Dirichlet energy `μ Σ_k λ_k |c_k|²`
    /// (eigenvalues of the unit-area target).
    pub smoothness: f64,
}

impl Default for DeformOptions {
    fn default() -> Self {
        DeformOptions { affine: AffineOptions::default(), k_start: 6, k_end: 30, step: 6, rounds: 5, smoothness: 1e-3 }
    }
}

impl AffineOptions {
    fn check(&self) -> Result<(), AlignError> {
        self.rigid.check("affine.rigid.")?;
        if !(self.ridge >= 0.0 && self.ridge.is_finite()) {
            return Err(AlignError::Options { field: "affine.ridge".into(), why: "must be finite and ≥ 0".into() });
        }
        Ok(())
    }
}

impl DeformOptions {
    fn check(&self) -> Result<(), AlignError> {
        self.affine.check()?;
        let bad =
            |field: &str, why: &str| Err(AlignError::Options { field: format!("deform.{field}"), why: why.into() });
        if !(self.smoothness > 0.0 && self.smoothness.is_finite()) {
            return bad("smoothness", "must be finite and > 0");
        }
        if self.k_end > 0 && (self.k_start == 0 || self.step == 0 || self.k_start > self.k_end) {
            return bad("k_start", "needs 0 < k_start ≤ k_end and step > 0");
        }
        Ok(())
    }
}

/// One weighted least-squares affine fit `y ≈ A x + b` with a ridge
/// `ridge |A − I|²`; returns the moved points.
fn affine_step(x: &[P3], weight: &[f64], y: &[P3], ridge: f64) -> Result<Vec<P3>, AlignError> {
    let mut g = Mat::<f64>::zeros(4, 4);
    let mut rhs = Mat::<f64>::zeros(4, 3);
    for ((xi, &wi), yi) in x.iter().zip(weight).zip(y) {
        let h = [xi[0], xi[1], xi[2], 1.0];
        for a in 0..4 {
            for b in 0..4 {
                g[(a, b)] += wi * h[a] * h[b];
            }
            for k in 0..3 {
                rhs[(a, k)] += wi * h[a] * yi[k];
            }
        }
    }
    for a in 0..3 {
        g[(a, a)] += ridge;
        rhs[(a, a)] += ridge;
    }
    let llt = g.llt(Side::Lower).map_err(|e| AlignError::Numerical {
        step: "affine fit (Cholesky)",
        why: format!("the normal equations are not positive definite ({e:?}): the matched points are degenerate"),
    })?;
    let b = llt.solve(rhs.as_ref());
    Ok(x.iter()
        .map(|xi| [0, 1, 2].map(|k| xi[0] * b[(0, k)] + xi[1] * b[(1, k)] + xi[2] * b[(2, k)] + b[(3, k)]))
        .collect())
}

/// The aligned point sets after the rigid and affine stages.
struct Stages {
    p: Vec<P3>,
    pw: Vec<f64>,
    q: Vec<P3>,
    qw: Vec<f64>,
    report: AlignReport,
}

fn rigid_then_affine(src: &TriMesh, dst: &TriMesh, options: &AffineOptions) -> Result<Stages, AlignError> {
    let a = rigid_alignment(src, dst, &options.rigid)?;
    let mut q = a.q;
    let mut affine = None;
    let mut previous: Option<Vec<usize>> = None;
    for round in 0..options.rounds {
        let m = symmetric_matching(&a.p, &a.pw, &q, &a.qw)?;
        let changed = changed(previous.as_deref(), &m.matches);
        q = affine_step(&q, &m.weight, &m.targets, options.ridge)?;
        let stop = if changed == 0 { Stop::MatchesFixed } else { Stop::RoundLimit };
        affine = Some(StageReport { rounds: round + 1, residual: m.residual, changed, stop });
        previous = Some(m.matches);
    }
    let residual = a.report.refine.residual;
    let report = AlignReport { rigid: a.report, affine, deform: Vec::new(), residual };
    Ok(Stages { p: a.p, pw: a.pw, q, qw: a.qw, report })
}

/// Every displaced target vertex sent to its nearest source vertex, with the final residual.
fn finish(stages: Stages, moved: &[P3], n_src: usize) -> Result<Aligned, AlignError> {
    let Stages { p, pw, qw, mut report, .. } = stages;
    let there = nearest(moved, &p)?;
    let back = nearest(&p, moved)?;
    report.residual = symmetric_residual(&p, &pw, moved, &qw, &there, &back);
    Ok(Aligned { map: PointMap::new(there, n_src)?, report })
}

/// An extrinsic point map from `dst` to `src` after the rigid alignment of
/// [`crate::rigid_point_map`] and `rounds` rounds of affine ICP (per-axis scale
/// and shear, on symmetric nearest-neighbour matches; the shapes of a
/// category differ in proportions): every moved vertex of `dst` goes to its
/// nearest source vertex.
pub fn affine_point_map(src: &TriMesh, dst: &TriMesh, options: &AffineOptions) -> Result<Aligned, AlignError> {
    options.check()?;
    let stages = rigid_then_affine(src, dst, options)?;
    let moved = stages.q.clone();
    finish(stages, &moved, src.n_vertices())
}

/// A non-rigid extrinsic point map from `dst` to `src` (for every vertex of
/// `dst`, a vertex of `src`). After the rigid and affine stages of
/// [`affine_point_map`], a smooth displacement `D = Φ_K C` of the target in
/// its first `K` eigenfunctions (`dst_spectrum`, M-orthonormal on the
/// unit-area target), `K` growing from `k_start` to `k_end` by `step`: per
/// round, the symmetric nearest-neighbour matches `T` (with weights `W`) of
/// the displaced target, and `C` the minimiser of
/// `Σ_i W_i |q_i + (Φ C)_i − T_i|² + μ Σ_k λ_k |c_k|²` — a regularised least
/// squares of size `K` (the non-rigid ICP of Amberg et al. 2007 with the
/// displacement in a spectral basis, as in the coarse-to-fine spectral
/// deformations of ZoomOut). Every displaced vertex of `dst` then goes to its
/// nearest source vertex.
pub fn deform_point_map(
    src: &TriMesh,
    dst: &TriMesh,
    dst_spectrum: &Spectrum,
    options: &DeformOptions,
) -> Result<Aligned, AlignError> {
    options.check()?;
    if dst_spectrum.evecs.nrows() != dst.n_vertices() {
        return Err(AlignError::Input {
            what: "target spectrum",
            why: format!("{} rows for {} vertices", dst_spectrum.evecs.nrows(), dst.n_vertices()),
        });
    }
    let mut stages = rigid_then_affine(src, dst, &options.affine)?;
    let base = stages.q.clone();
    let mut moved = base.clone();
    let area = dst.total_area();
    let k_max = options.k_end.min(dst_spectrum.evals.len());
    let mut k = options.k_start.min(k_max);
    while k > 0 {
        // The basis of the unit-area target: φ √A, eigenvalues λ A.
        let phi = Mat::from_fn(dst.n_vertices(), k, |i, j| dst_spectrum.evecs[(i, j)] * area.sqrt());
        let lambda: Vec<f64> = dst_spectrum.evals[..k].iter().map(|l| l.max(0.0) * area).collect();
        let mut previous: Option<Vec<usize>> = None;
        let mut level = StageReport { rounds: 0, residual: f64::NAN, changed: 0, stop: Stop::RoundLimit };
        for _ in 0..options.rounds {
            let m = symmetric_matching(&stages.p, &stages.pw, &moved, &stages.qw)?;
            level.changed = changed(previous.as_deref(), &m.matches);
            level.residual = m.residual;
            if level.changed == 0 {
                // The same matches give the same fit: the level is at its fixed point.
                level.stop = Stop::MatchesFixed;
                break;
            }
            let wphi = Mat::from_fn(phi.nrows(), k, |i, j| m.weight[i] * phi[(i, j)]);
            let mut g = wphi.transpose() * &phi;
            for j in 0..k {
                g[(j, j)] += options.smoothness * lambda[j];
            }
            let r = Mat::from_fn(phi.nrows(), 3, |i, c| m.targets[i][c] - base[i][c]);
            let rhs = wphi.transpose() * &r;
            let llt = g.llt(Side::Lower).map_err(|e| AlignError::Numerical {
                step: "displacement fit (Cholesky)",
                why: format!("the normal equations of K = {k} are not positive definite ({e:?})"),
            })?;
            let c = llt.solve(rhs.as_ref());
            let d = &phi * &c;
            moved = base.iter().enumerate().map(|(i, b)| [0, 1, 2].map(|n| b[n] + d[(i, n)])).collect();
            level.rounds += 1;
            previous = Some(m.matches);
        }
        stages.report.deform.push((k, level));
        if k == k_max {
            break;
        }
        k = (k + options.step).min(k_max);
    }
    finish(stages, &moved, src.n_vertices())
}
