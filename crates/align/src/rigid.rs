//! The rigid alignment: principal-axis starts and ICP (nearest neighbours,
//! weighted Kabsch), between centred unit-area meshes.

use faer::Mat;
use modlat_mesh::TriMesh;
use modlat_transfer::PointMap;
use serde::{Deserialize, Serialize};

use crate::points::{P3, changed, nearest, normalised_points, symmetric_residual};
use crate::{AlignError, AlignReport, Aligned, RigidReport, StageReport, Stop};

/// Parameters of [`rigid_point_map`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RigidOptions {
    /// ICP rounds of every one of the nine starts, before the best is chosen (≥ 1).
    pub start_rounds: usize,
    /// ICP rounds on the best start.
    pub rounds: usize,
}

impl Default for RigidOptions {
    fn default() -> Self {
        RigidOptions { start_rounds: 5, rounds: 15 }
    }
}

impl RigidOptions {
    pub(crate) fn check(&self, prefix: &str) -> Result<(), AlignError> {
        if self.start_rounds == 0 {
            return Err(AlignError::Options {
                field: format!("{prefix}start_rounds"),
                why: "must be at least 1 (the starts are compared after their rounds)".into(),
            });
        }
        Ok(())
    }
}

/// A rotation (or reflection) and a translation.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rigid {
    pub(crate) r: [[f64; 3]; 3],
    pub(crate) t: P3,
}

impl Rigid {
    pub(crate) fn apply(&self, x: P3) -> P3 {
        let (r, t) = (&self.r, self.t);
        [0, 1, 2].map(|i| r[i][0] * x[0] + r[i][1] * x[1] + r[i][2] * x[2] + t[i])
    }
}

fn det(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// The principal axes of weighted points (rows of the result, by decreasing variance).
fn principal_axes(points: &[P3], w: &[f64]) -> Result<[[f64; 3]; 3], AlignError> {
    let cov = Mat::from_fn(3, 3, |a, b| points.iter().zip(w).map(|(x, w)| w * x[a] * x[b]).sum::<f64>());
    let eig = cov
        .self_adjoint_eigen(faer::Side::Lower)
        .map_err(|e| AlignError::Numerical { step: "principal axes (eigendecomposition)", why: format!("{e:?}") })?;
    let u = eig.U();
    Ok([2, 1, 0].map(|j| [u[(0, j)], u[(1, j)], u[(2, j)]]))
}

/// One weighted Kabsch step: the rigid map (with the determinant sign of
/// `sign_of`) that best takes `moving` onto its matches `fixed[nn]`.
fn kabsch(fixed: &[P3], moving: &[P3], w: &[f64], nn: &[usize], sign_of: &[[f64; 3]; 3]) -> Result<Rigid, AlignError> {
    let wsum: f64 = w.iter().sum();
    let mx = [0, 1, 2].map(|k| moving.iter().zip(w).map(|(x, w)| w * x[k]).sum::<f64>() / wsum);
    let my = [0, 1, 2].map(|k| nn.iter().zip(w).map(|(&j, w)| w * fixed[j][k]).sum::<f64>() / wsum);
    let h = Mat::from_fn(3, 3, |a, b| {
        moving.iter().zip(nn).zip(w).map(|((x, &j), w)| w * (fixed[j][a] - my[a]) * (x[b] - mx[b])).sum::<f64>()
    });
    let svd = h.svd().map_err(|e| AlignError::Numerical { step: "ICP rotation (SVD)", why: format!("{e:?}") })?;
    let (u, v) = (svd.U(), svd.V());
    let mut d = [1.0, 1.0, 1.0];
    let uv: [[f64; 3]; 3] = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| u[(i, k)] * v[(j, k)]).sum::<f64>()));
    if det(&uv).signum() != det(sign_of).signum() {
        d[2] = -1.0;
    }
    let r = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| u[(i, k)] * d[k] * v[(j, k)]).sum::<f64>()));
    let t = [0, 1, 2].map(|i| my[i] - (r[i][0] * mx[0] + r[i][1] * mx[1] + r[i][2] * mx[2]));
    Ok(Rigid { r, t })
}

/// Rigid ICP of `moving` (weights `w`) onto `fixed` from `start`: up to
/// `rounds` rounds of nearest neighbours and weighted Kabsch (rotations keep
/// the determinant of the start), stopping early when the matches repeat
/// (the next step would return the same transform). Returns the transform
/// and the stage report, whose residual is the mean symmetric
/// nearest-neighbour distance at the end.
fn icp(
    fixed: &[P3],
    fixed_w: &[f64],
    moving: &[P3],
    w: &[f64],
    start: Rigid,
    rounds: usize,
) -> Result<(Rigid, StageReport), AlignError> {
    let mut fit = start;
    let mut previous: Option<Vec<usize>> = None;
    let mut last_changed = moving.len();
    let mut done = 0;
    for _ in 0..rounds {
        let moved: Vec<P3> = moving.iter().map(|&x| fit.apply(x)).collect();
        let nn = nearest(&moved, fixed)?;
        last_changed = changed(previous.as_deref(), &nn);
        if last_changed == 0 {
            break;
        }
        fit = kabsch(fixed, moving, w, &nn, &start.r)?;
        done += 1;
        previous = Some(nn);
    }
    let moved: Vec<P3> = moving.iter().map(|&x| fit.apply(x)).collect();
    let there = nearest(&moved, fixed)?;
    let back = nearest(fixed, &moved)?;
    let residual = symmetric_residual(fixed, fixed_w, &moved, w, &there, &back);
    let settled = last_changed == 0 || previous.as_deref() == Some(there.as_slice());
    let changed_last = if settled { 0 } else { changed(previous.as_deref(), &there) };
    let stop = if settled { Stop::MatchesFixed } else { Stop::RoundLimit };
    Ok((fit, StageReport { rounds: done, residual, changed: changed_last, stop }))
}

/// Both meshes centred and scaled to unit area, the target rigidly aligned onto the source.
pub(crate) struct RigidlyAligned {
    /// Source points and weights.
    pub(crate) p: Vec<P3>,
    pub(crate) pw: Vec<f64>,
    /// Target points after the alignment, and weights.
    pub(crate) q: Vec<P3>,
    pub(crate) qw: Vec<f64>,
    pub(crate) report: RigidReport,
}

pub(crate) fn rigid_alignment(
    src: &TriMesh,
    dst: &TriMesh,
    options: &RigidOptions,
) -> Result<RigidlyAligned, AlignError> {
    let (p, pw) = normalised_points(src, "source mesh")?;
    let (q, qw) = normalised_points(dst, "target mesh")?;
    let (ap, aq) = (principal_axes(&p, &pw)?, principal_axes(&q, &qw)?);
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut starts = vec![identity];
    for signs in 0..8 {
        let s = [0, 1, 2].map(|k| if signs >> k & 1 == 1 { -1.0 } else { 1.0 });
        // x ↦ A_pᵀ diag(s) A_q x.
        starts.push([0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| ap[k][i] * s[k] * aq[k][j]).sum::<f64>())));
    }
    let mut best: Option<(usize, Rigid, f64)> = None;
    let mut start_residuals = Vec::with_capacity(starts.len());
    for (n, r) in starts.into_iter().enumerate() {
        let (fit, report) = icp(&p, &pw, &q, &qw, Rigid { r, t: [0.0; 3] }, options.start_rounds)?;
        start_residuals.push(report.residual);
        if best.as_ref().is_none_or(|b| report.residual < b.2) {
            best = Some((n, fit, report.residual));
        }
    }
    let Some((start, fit, _)) = best else {
        return Err(AlignError::Numerical { step: "rigid starts", why: "no start gave a finite residual".into() });
    };
    let (fit, refine) = icp(&p, &pw, &q, &qw, fit, options.rounds)?;
    let q = q.iter().map(|&x| fit.apply(x)).collect();
    let report = RigidReport { start, start_residuals, refine, rotation: fit.r, translation: fit.t };
    Ok(RigidlyAligned { p, pw, q, qw, report })
}

/// An extrinsic point map from `dst` to `src` (for every vertex of `dst`, a
/// vertex of `src`): both meshes centred and scaled to unit area, `dst`
/// rigidly aligned onto `src` — the best by mean symmetric nearest-neighbour
/// distance of nine starts (the identity, and the principal axes of `dst`
/// onto those of `src` with every sign pattern), each refined by
/// `start_rounds` rounds of ICP, then up to `rounds` more on the best — and
/// every vertex sent to its nearest neighbour. For shapes of a category that
/// share their pose and build up to a rotation (furniture, vases, busts), not
/// for articulated ones.
pub fn rigid_point_map(src: &TriMesh, dst: &TriMesh, options: &RigidOptions) -> Result<Aligned, AlignError> {
    options.check("rigid.")?;
    let a = rigid_alignment(src, dst, options)?;
    let images = nearest(&a.q, &a.p)?;
    let residual = a.report.refine.residual;
    let report = AlignReport { rigid: a.report, affine: None, deform: Vec::new(), residual };
    Ok(Aligned { map: PointMap::new(images, src.n_vertices())?, report })
}
