//! Extrinsic point maps between the meshes of a category (shapes that share
//! their pose, so that their surfaces overlap once aligned): a rigid
//! alignment ([`rigid_point_map`]: centring, unit area, principal axes and
//! ICP), and a non-rigid one on top of it ([`deform_point_map`]: an affine
//! ICP, then a smooth displacement of the target in its own first
//! Laplace–Beltrami eigenfunctions fitted to symmetric nearest-neighbour
//! matches, coarse to fine). Every vertex of the target then goes to its
//! nearest source vertex. The routes of `modlat::segmentation` that use them
//! are measured in `docs/experiments/fig8.md`.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use modlat_laplace::Spectrum;
use modlat_mesh::TriMesh;
use modlat_transfer::PointMap;

use crate::Error;

/// Area-weighted vertex positions of `mesh`, centred on their centroid and
/// scaled to unit total area, with the weights (a third of the incident face
/// areas per vertex, summing to 1).
fn normalised_points(mesh: &TriMesh) -> Result<(Vec<[f64; 3]>, Vec<f64>), Error> {
    let area = mesh.total_area();
    if !(area > 0.0 && area.is_finite()) {
        return Err(Error::Config { field: "mesh".into(), why: format!("total area {area} is not positive") });
    }
    let mut w = vec![0.0; mesh.n_vertices()];
    for (f, face) in mesh.faces().iter().enumerate() {
        for &v in face {
            w[v] += mesh.face_area(f) / (3.0 * area);
        }
    }
    let p = mesh.positions();
    let c = [0, 1, 2].map(|k| p.iter().zip(&w).map(|(x, w)| w * x[k]).sum::<f64>());
    let s = 1.0 / area.sqrt();
    Ok((p.iter().map(|x| [0, 1, 2].map(|k| (x[k] - c[k]) * s)).collect(), w))
}

/// The principal axes of weighted points (rows of the result, by decreasing variance).
fn principal_axes(points: &[[f64; 3]], w: &[f64]) -> Result<[[f64; 3]; 3], Error> {
    let cov = Mat::from_fn(3, 3, |a, b| points.iter().zip(w).map(|(x, w)| w * x[a] * x[b]).sum::<f64>());
    let eig = cov
        .self_adjoint_eigen(faer::Side::Lower)
        .map_err(|_| Error::Config { field: "mesh".into(), why: "principal axes did not converge".into() })?;
    let u = eig.U();
    Ok([2, 1, 0].map(|j| [u[(0, j)], u[(1, j)], u[(2, j)]]))
}

/// A rotation (or reflection) `R`, a translation `t` and the residual of a fit.
type Fit = ([[f64; 3]; 3], [f64; 3], f64);

fn apply(r: &[[f64; 3]; 3], t: [f64; 3], x: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| r[i][0] * x[0] + r[i][1] * x[1] + r[i][2] * x[2] + t[i])
}

fn rows(points: &[[f64; 3]]) -> faer::Mat<f64> {
    Mat::from_fn(points.len(), 3, |i, k| points[i][k])
}

/// Rigid ICP of `moving` (weights `w`) onto `fixed` from `(r, t)`:
/// `iterations` rounds of nearest neighbours and weighted Kabsch (rotations
/// keep the determinant of the start). Returns the transform and the mean
/// symmetric nearest-neighbour distance at the end.
fn icp(
    fixed: &[[f64; 3]],
    fixed_w: &[f64],
    moving: &[[f64; 3]],
    w: &[f64],
    mut r: [[f64; 3]; 3],
    mut t: [f64; 3],
    iterations: usize,
) -> Result<Fit, Error> {
    let fixed_rows = rows(fixed);
    let distance =
        |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    for _ in 0..iterations {
        let moved: Vec<[f64; 3]> = moving.iter().map(|&x| apply(&r, t, x)).collect();
        let nn = modlat_fmap::nearest_rows(rows(&moved).as_ref(), fixed_rows.as_ref())?;
        // Weighted Kabsch between moving (x) and its matches (y): y ≈ R x + t.
        let wsum: f64 = w.iter().sum();
        let mx = [0, 1, 2].map(|k| moving.iter().zip(w).map(|(x, w)| w * x[k]).sum::<f64>() / wsum);
        let my = [0, 1, 2].map(|k| nn.iter().zip(w).map(|(&j, w)| w * fixed[j][k]).sum::<f64>() / wsum);
        let h = Mat::from_fn(3, 3, |a, b| {
            moving.iter().zip(&nn).zip(w).map(|((x, &j), w)| w * (fixed[j][a] - my[a]) * (x[b] - mx[b])).sum::<f64>()
        });
        let svd =
            h.svd().map_err(|_| Error::Config { field: "mesh".into(), why: "ICP SVD did not converge".into() })?;
        let (u, v) = (svd.U(), svd.V());
        let det = |m: &[[f64; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let target_sign = det(&r).signum();
        let mut d = [1.0, 1.0, 1.0];
        let uv: [[f64; 3]; 3] =
            [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| u[(i, k)] * v[(j, k)]).sum::<f64>()));
        if det(&uv).signum() != target_sign {
            d[2] = -1.0;
        }
        r = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| u[(i, k)] * d[k] * v[(j, k)]).sum::<f64>()));
        t = [0, 1, 2].map(|i| my[i] - (r[i][0] * mx[0] + r[i][1] * mx[1] + r[i][2] * mx[2]));
    }
    let moved: Vec<[f64; 3]> = moving.iter().map(|&x| apply(&r, t, x)).collect();
    let there = modlat_fmap::nearest_rows(rows(&moved).as_ref(), fixed_rows.as_ref())?;
    let back = modlat_fmap::nearest_rows(fixed_rows.as_ref(), rows(&moved).as_ref())?;
    let a: f64 = moved.iter().zip(&there).zip(w).map(|((x, &j), w)| w * distance(*x, fixed[j])).sum();
    let b: f64 = fixed.iter().zip(&back).zip(fixed_w).map(|((y, &i), w)| w * distance(*y, moved[i])).sum();
    Ok((r, t, 0.5 * (a + b)))
}

/// Both meshes centred and scaled to unit area, `dst` rigidly aligned onto
/// `src` (see [`rigid_point_map`]).
struct Aligned {
    /// Source points and weights.
    p: Vec<[f64; 3]>,
    pw: Vec<f64>,
    /// Target points after the alignment, and weights.
    q: Vec<[f64; 3]>,
    qw: Vec<f64>,
}

fn rigid_alignment(src: &TriMesh, dst: &TriMesh) -> Result<Aligned, Error> {
    let (p, pw) = normalised_points(src)?;
    let (q, qw) = normalised_points(dst)?;
    let (ap, aq) = (principal_axes(&p, &pw)?, principal_axes(&q, &qw)?);
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut starts = vec![identity];
    for signs in 0..8 {
        let s = [0, 1, 2].map(|k| if signs >> k & 1 == 1 { -1.0 } else { 1.0 });
        // x ↦ A_pᵀ diag(s) A_q x.
        starts.push([0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| ap[k][i] * s[k] * aq[k][j]).sum::<f64>())));
    }
    let mut best: Option<Fit> = None;
    for r in starts {
        let fit = icp(&p, &pw, &q, &qw, r, [0.0; 3], 5)?;
        if best.as_ref().is_none_or(|b| fit.2 < b.2) {
            best = Some(fit);
        }
    }
    let (r, t, _) = best.ok_or_else(|| Error::Config { field: "mesh".into(), why: "no alignment".into() })?;
    let (r, t, _) = icp(&p, &pw, &q, &qw, r, t, 15)?;
    let q = q.iter().map(|&x| apply(&r, t, x)).collect();
    Ok(Aligned { p, pw, q, qw })
}

/// An extrinsic point map from `dst` to `src` (for every vertex of `dst`, a
/// vertex of `src`): both meshes centred and scaled to unit area, `dst`
/// rigidly aligned onto `src` — the best by mean symmetric nearest-neighbour
/// distance of nine starts (the identity, and the principal axes of `dst`
/// onto those of `src` with every sign pattern), each refined by a few
/// rounds of ICP, then more rounds on the best — and every vertex sent to
/// its nearest neighbour. For shapes of a category that share their pose
/// and build up to a rotation (furniture, vases, busts), not for articulated ones.
pub fn rigid_point_map(src: &TriMesh, dst: &TriMesh) -> Result<PointMap, Error> {
    let a = rigid_alignment(src, dst)?;
    let images = modlat_fmap::nearest_rows(rows(&a.q).as_ref(), rows(&a.p).as_ref())?;
    Ok(PointMap::new(images, src.n_vertices())?)
}

/// Parameters of [`deform_point_map`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeformOptions {
    /// Rounds of affine ICP after the rigid alignment (0: none).
    pub affine: usize,
    /// Ridge that keeps the affine map near a rotation (relative to the unit-area data term).
    pub affine_ridge: f64,
    /// First basis size of the displacement field (eigenfunctions of the target).
    pub k_start: usize,
    /// Last basis size (capped at the target's eigenpairs; 0: no non-rigid step).
    pub k_end: usize,
    /// Basis growth per level.
    pub step: usize,
    /// Rounds of matching and fitting per level.
    pub iterations: usize,
    /// Weight `μ` of the displacement's Dirichlet energy `μ Σ_k λ_k |c_k|²`
    /// (eigenvalues of the unit-area target).
    pub smoothness: f64,
}

impl Default for DeformOptions {
    fn default() -> Self {
        DeformOptions {
            affine: 10,
            affine_ridge: 1e-3,
            k_start: 6,
            k_end: 30,
            step: 6,
            iterations: 5,
            smoothness: 1e-3,
        }
    }
}

impl DeformOptions {
    fn check(&self) -> Result<(), Error> {
        let bad = |field: &str, why: &str| Err(Error::Config { field: format!("deform.{field}"), why: why.into() });
        if !(self.affine_ridge >= 0.0 && self.affine_ridge.is_finite()) {
            return bad("affine_ridge", "must be finite and ≥ 0");
        }
        if !(self.smoothness > 0.0 && self.smoothness.is_finite()) {
            return bad("smoothness", "must be finite and > 0");
        }
        if self.k_end > 0 && (self.k_start == 0 || self.step == 0 || self.k_start > self.k_end) {
            return bad("k_start", "needs 0 < k_start ≤ k_end and step > 0");
        }
        Ok(())
    }
}

/// For every moving point, the weight and the weighted mean of the fixed
/// points matched to it: its own nearest fixed point (its weight), and every
/// fixed point whose nearest moving point it is (their weights) — the
/// symmetric nearest-neighbour matching, which keeps a fit from shrinking the
/// moving shape onto part of the fixed one.
fn symmetric_targets(
    fixed: &[[f64; 3]],
    fixed_w: &[f64],
    moving: &[[f64; 3]],
    w: &[f64],
) -> Result<(Vec<f64>, Vec<[f64; 3]>), Error> {
    let moving_rows = rows(moving);
    let there = modlat_fmap::nearest_rows(moving_rows.as_ref(), rows(fixed).as_ref())?;
    let back = modlat_fmap::nearest_rows(rows(fixed).as_ref(), moving_rows.as_ref())?;
    let mut weight: Vec<f64> = w.to_vec();
    let mut sum: Vec<[f64; 3]> = there.iter().zip(w).map(|(&j, &wi)| fixed[j].map(|c| wi * c)).collect();
    for ((y, &wj), &i) in fixed.iter().zip(fixed_w).zip(&back) {
        weight[i] += wj;
        for k in 0..3 {
            sum[i][k] += wj * y[k];
        }
    }
    let targets = sum.iter().zip(&weight).map(|(s, &wi)| s.map(|c| c / wi)).collect();
    Ok((weight, targets))
}

/// One weighted least-squares affine fit `y ≈ A x + b` with a ridge
/// `ridge |A − I|²`; returns the moved points.
fn affine_step(x: &[[f64; 3]], weight: &[f64], y: &[[f64; 3]], ridge: f64) -> Result<Vec<[f64; 3]>, Error> {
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
    let llt = g.llt(Side::Lower).map_err(|_| Error::Config {
        field: "mesh".into(),
        why: "affine fit is singular (degenerate points)".into(),
    })?;
    let b = llt.solve(rhs.as_ref());
    Ok(x.iter()
        .map(|xi| [0, 1, 2].map(|k| xi[0] * b[(0, k)] + xi[1] * b[(1, k)] + xi[2] * b[(2, k)] + b[(3, k)]))
        .collect())
}

/// A non-rigid extrinsic point map from `dst` to `src` (for every vertex of
/// `dst`, a vertex of `src`). After the rigid alignment of
/// [`rigid_point_map`], `affine` rounds of affine ICP (per-axis scale and
/// shear: the shapes of a category differ in proportions), then a smooth
/// displacement `D = Φ_K C` of the target in its first `K` eigenfunctions
/// (`dst_spectrum`, M-orthonormal on the unit-area target), `K` growing from
/// `k_start` to `k_end` by `step`: per round, the symmetric nearest-neighbour
/// matches `T` (with weights `W`) of the displaced target, and `C` the
/// minimiser of `Σ_i W_i |q_i + (Φ C)_i − T_i|² + μ Σ_k λ_k |c_k|²` — a
/// regularised least squares of size `K` (the non-rigid ICP of Amberg et al.
/// 2007 with the displacement in a spectral basis, as in the coarse-to-fine
/// spectral deformations of ZoomOut). Every displaced vertex of `dst` then
/// goes to its nearest source vertex.
pub fn deform_point_map(
    src: &TriMesh,
    dst: &TriMesh,
    dst_spectrum: &Spectrum,
    options: &DeformOptions,
) -> Result<PointMap, Error> {
    options.check()?;
    if dst_spectrum.evecs.nrows() != dst.n_vertices() {
        return Err(Error::Config {
            field: "spectrum".into(),
            why: format!("{} rows for {} vertices", dst_spectrum.evecs.nrows(), dst.n_vertices()),
        });
    }
    let a = rigid_alignment(src, dst)?;
    let mut base = a.q.clone();
    for _ in 0..options.affine {
        let (weight, targets) = symmetric_targets(&a.p, &a.pw, &base, &a.qw)?;
        base = affine_step(&base, &weight, &targets, options.affine_ridge)?;
    }
    let mut moved = base.clone();
    let area = dst.total_area();
    let k_max = options.k_end.min(dst_spectrum.evals.len());
    let mut k = options.k_start.min(k_max);
    while k > 0 {
        // The basis of the unit-area target: φ √A, eigenvalues λ A.
        let phi = Mat::from_fn(dst.n_vertices(), k, |i, j| dst_spectrum.evecs[(i, j)] * area.sqrt());
        let lambda: Vec<f64> = dst_spectrum.evals[..k].iter().map(|l| l.max(0.0) * area).collect();
        for _ in 0..options.iterations {
            let (weight, targets) = symmetric_targets(&a.p, &a.pw, &moved, &a.qw)?;
            let wphi = Mat::from_fn(phi.nrows(), k, |i, j| weight[i] * phi[(i, j)]);
            let mut g = wphi.transpose() * &phi;
            for j in 0..k {
                g[(j, j)] += options.smoothness * lambda[j];
            }
            let r = Mat::from_fn(phi.nrows(), 3, |i, c| targets[i][c] - base[i][c]);
            let rhs = wphi.transpose() * &r;
            let llt = g.llt(Side::Lower).map_err(|_| Error::Config {
                field: "spectrum".into(),
                why: "the displacement's normal equations are singular".into(),
            })?;
            let c = llt.solve(rhs.as_ref());
            let d = &phi * &c;
            moved = base.iter().enumerate().map(|(i, b)| [0, 1, 2].map(|m| b[m] + d[(i, m)])).collect();
        }
        if k == k_max {
            break;
        }
        k = (k + options.step).min(k_max);
    }
    let images = modlat_fmap::nearest_rows(rows(&moved).as_ref(), rows(&a.p).as_ref())?;
    Ok(PointMap::new(images, src.n_vertices())?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use modlat_laplace::SpectrumOptions;

    /// Mean distance (on `truth`'s mesh) between every vertex's image and itself.
    fn mean_error(mesh: &TriMesh, map: &PointMap) -> f64 {
        let p = mesh.positions();
        let d =
            |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        map.images().iter().enumerate().map(|(i, &j)| d(p[i], p[j])).sum::<f64>() / p.len() as f64
    }

    fn exact(map: &PointMap) -> usize {
        map.images().iter().enumerate().filter(|&(i, &j)| i == j).count()
    }

    /// A rotation about an oblique axis, a scale and a translation.
    fn moved(p: [f64; 3]) -> [f64; 3] {
        let (c, s) = (0.6f64.cos(), 0.6f64.sin());
        let q = [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]];
        [3.0 * q[0] + 1.0, 3.0 * (c * q[1] - s * q[2]) - 2.0, 3.0 * (s * q[1] + c * q[2]) + 0.5]
    }

    /// An asymmetric blob (no symmetry that an alignment could confuse).
    fn blob() -> TriMesh {
        modlat_mesh::primitives::icosphere(3)
            .map_positions(|p| {
                [1.6 * p[0] + 0.3 * p[1] * p[1], p[1] + 0.25 * p[2] * p[0], 0.7 * p[2] + 0.2 * p[0] * p[0]]
            })
            .unwrap()
    }

    #[test]
    fn a_rigidly_moved_copy_is_mapped_onto_itself() {
        // An asymmetric curved sheet, rotated, translated and scaled.
        let sheet = modlat_mesh::primitives::grid(24, 12, 2.0, 1.0)
            .map_positions(|p| [p[0], p[1], 0.3 * p[0] * p[0] + 0.2 * p[1].powi(3) + 0.1 * p[0] * p[1]])
            .unwrap();
        let copy = sheet.map_positions(moved).unwrap();
        let map = rigid_point_map(&sheet, &copy).unwrap();
        assert_eq!(exact(&map), sheet.n_vertices());
        // A mesh without area is refused.
        let flat = TriMesh::new(vec![[0.0; 3]; 3], vec![[0, 1, 2]]);
        if let Ok(flat) = flat {
            assert!(rigid_point_map(&flat, &sheet).is_err());
        }
    }

    #[test]
    fn an_affinely_stretched_copy_is_recovered_by_the_affine_step() {
        let shape = blob();
        // Stretched along one axis, squeezed along another, sheared, then moved.
        let copy = shape.map_positions(|p| moved([1.25 * p[0] + 0.1 * p[1], 0.85 * p[1], p[2] + 0.05 * p[0]])).unwrap();
        let spectrum = Spectrum::compute(&copy, 10, &SpectrumOptions::default()).unwrap();
        let rigid = rigid_point_map(&shape, &copy).unwrap();
        let affine = DeformOptions { k_end: 0, affine: 20, affine_ridge: 0.0, ..DeformOptions::default() };
        let map = deform_point_map(&shape, &copy, &spectrum, &affine).unwrap();
        let n = shape.n_vertices();
        assert!(exact(&map) as f64 > 0.95 * n as f64, "affine: {} of {n} exact", exact(&map));
        assert!(exact(&rigid) < exact(&map) / 2, "rigid {} exact, affine {}", exact(&rigid), exact(&map));
    }

    #[test]
    fn a_smoothly_bent_copy_is_recovered_by_the_deformation() {
        let shape = blob();
        // A bend and a stretch that vary along the long axis (no affine map undoes them), then moved.
        let copy = shape
            .map_positions(|p| {
                moved([p[0], p[1] * (1.0 + 0.15 * p[0]), p[2] + 0.2 * (p[0] * p[0] - 0.5) + 0.05 * p[1] * p[0]])
            })
            .unwrap();
        let spectrum = Spectrum::compute(&copy, 30, &SpectrumOptions::default()).unwrap();
        let rigid = rigid_point_map(&shape, &copy).unwrap();
        let affine =
            deform_point_map(&shape, &copy, &spectrum, &DeformOptions { k_end: 0, ..DeformOptions::default() })
                .unwrap();
        let deform = deform_point_map(&shape, &copy, &spectrum, &DeformOptions::default()).unwrap();
        let (er, ea, ed) = (mean_error(&shape, &rigid), mean_error(&shape, &affine), mean_error(&shape, &deform));
        let n = shape.n_vertices();
        // The mean edge length of the blob is about 0.1: the deformation's images are within a fraction of an edge.
        assert!(ed < 0.25 * er && ed < 0.5 * ea && ed < 0.05, "errors rigid {er:.4} affine {ea:.4} deform {ed:.4}");
        assert!(exact(&deform) as f64 > 0.6 * n as f64, "deform: {} of {n} exact", exact(&deform));
        // Options are checked.
        let bad = DeformOptions { smoothness: -1.0, ..DeformOptions::default() };
        assert!(deform_point_map(&shape, &copy, &spectrum, &bad).is_err());
        let small = Spectrum::compute(&modlat_mesh::primitives::icosphere(2), 10, &SpectrumOptions::default()).unwrap();
        assert!(deform_point_map(&shape, &copy, &small, &DeformOptions::default()).is_err());
    }
}
