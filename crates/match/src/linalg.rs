//! Small dense helpers: sequential products (parallelism is across hypotheses), row
//! gathers, the nearest orthogonal matrix and the weighted Kabsch rotation.

use faer::linalg::matmul::matmul;
use faer::linalg::solvers::Solve;
use faer::{Accum, Mat, MatRef, Par, Side};

use crate::MatchError;

/// A 3 × 3 rotation, row-major.
pub type Rotation = [[f64; 3]; 3];

/// The identity rotation.
pub const IDENTITY: Rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `a b` on one thread.
pub(crate) fn mul(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::zeros(a.nrows(), b.ncols());
    matmul(out.as_mut(), Accum::Replace, a, b, 1.0, Par::Seq);
    out
}

/// `aᵀ b` on one thread.
pub(crate) fn tmul(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    mul(a.transpose(), b)
}

/// Rows `idx` of `m`.
pub(crate) fn rows(m: MatRef<'_, f64>, idx: &[usize]) -> Mat<f64> {
    Mat::from_fn(idx.len(), m.ncols(), |i, j| m[(idx[i], j)])
}

/// Solves the symmetric positive (semi-)definite system `g x = rhs`: Cholesky, with a
/// pivoted LU when `g` is only semi-definite.
pub(crate) fn solve_spd(g: &Mat<f64>, rhs: &Mat<f64>, what: &'static str) -> Result<Mat<f64>, MatchError> {
    let x = match g.llt(Side::Lower) {
        Ok(l) => l.solve(rhs),
        Err(_) => g.partial_piv_lu().solve(rhs),
    };
    if x.col_iter().any(|c| c.iter().any(|v| !v.is_finite())) {
        return Err(MatchError::Numerical { what });
    }
    Ok(x)
}

/// The orthogonal matrix nearest to `c` in the Frobenius norm (`U Vᵀ` of its SVD).
pub(crate) fn nearest_orthogonal(c: &Mat<f64>) -> Result<Mat<f64>, MatchError> {
    let svd = c.svd().map_err(|_| MatchError::Numerical { what: "the SVD of a functional map" })?;
    Ok(mul(svd.U(), svd.V().transpose()))
}

fn det3(r: &Rotation) -> f64 {
    r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1]) - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0])
}

/// Whether `r` is a proper rotation (determinant +1, up to rounding).
pub(crate) fn is_proper(r: &Rotation) -> bool {
    det3(r) > 0.0
}

/// The proper rotation `R` and shift `t` minimising `Σ wᵢ |R aᵢ + t − bᵢ|²` (weighted
/// Kabsch; rows of `a` and `b` are points).
pub(crate) fn kabsch(a: MatRef<'_, f64>, b: MatRef<'_, f64>, w: &[f64]) -> Result<(Rotation, [f64; 3]), MatchError> {
    let ws: f64 = w.iter().sum();
    if !(ws > 0.0 && ws.is_finite()) {
        return Err(MatchError::Numerical { what: "the weights of a rigid fit" });
    }
    let centre = |m: MatRef<'_, f64>| [0, 1, 2].map(|k| (0..m.nrows()).map(|i| w[i] * m[(i, k)]).sum::<f64>() / ws);
    let (ma, mb) = (centre(a), centre(b));
    let h = Mat::from_fn(3, 3, |p, q| {
        (0..a.nrows()).map(|i| w[i] * (b[(i, p)] - mb[p]) * (a[(i, q)] - ma[q])).sum::<f64>()
    });
    let svd = h.svd().map_err(|_| MatchError::Numerical { what: "the SVD of a rigid fit" })?;
    let (u, v) = (svd.U(), svd.V());
    let uv: Rotation = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| u[(i, k)] * v[(j, k)]).sum::<f64>()));
    let d = [1.0, 1.0, if det3(&uv) < 0.0 { -1.0 } else { 1.0 }];
    let r: Rotation = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| u[(i, k)] * d[k] * v[(j, k)]).sum::<f64>()));
    let t = [0, 1, 2].map(|i| mb[i] - (0..3).map(|j| r[i][j] * ma[j]).sum::<f64>());
    Ok((r, t))
}

/// The principal axes of weighted points (rows of the result, by decreasing variance).
pub(crate) fn principal_axes(x: MatRef<'_, f64>, w: &[f64]) -> Result<Rotation, MatchError> {
    let cov = Mat::from_fn(3, 3, |a, b| (0..x.nrows()).map(|i| w[i] * x[(i, a)] * x[(i, b)]).sum::<f64>());
    let eig = cov.self_adjoint_eigen(Side::Lower).map_err(|_| MatchError::Numerical { what: "the principal axes" })?;
    let u = eig.U();
    Ok([2, 1, 0].map(|j| [u[(0, j)], u[(1, j)], u[(2, j)]]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rot(axis: [f64; 3], angle: f64) -> Rotation {
        let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        let [x, y, z] = axis.map(|a| a / n);
        let (s, c) = angle.sin_cos();
        let t = 1.0 - c;
        [
            [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
        ]
    }

    #[test]
    fn kabsch_recovers_a_known_rotation_and_shift() {
        let a = Mat::from_fn(40, 3, |i, k| ((i * 7 + k * 3) % 11) as f64 - 5.0 + 0.1 * (i as f64).sin());
        let r = rot([1.0, 2.0, -0.5], 2.3);
        let t = [0.5, -1.0, 2.0];
        let b = Mat::from_fn(40, 3, |i, k| (0..3).map(|j| r[k][j] * a[(i, j)]).sum::<f64>() + t[k]);
        let w: Vec<f64> = (0..40).map(|i| 1.0 + (i % 3) as f64).collect();
        let (rr, tt) = kabsch(a.as_ref(), b.as_ref(), &w).unwrap();
        for i in 0..3 {
            assert!((tt[i] - t[i]).abs() < 1e-10);
            for j in 0..3 {
                assert!((rr[i][j] - r[i][j]).abs() < 1e-10);
            }
        }
        assert!(is_proper(&rr));
    }

    #[test]
    fn kabsch_of_a_mirror_image_is_still_a_rotation() {
        let a = Mat::from_fn(30, 3, |i, k| ((i * 5 + k * 7) % 13) as f64 - 6.0);
        let b = Mat::from_fn(30, 3, |i, k| if k == 0 { -a[(i, 0)] } else { a[(i, k)] });
        let (r, _) = kabsch(a.as_ref(), b.as_ref(), &[1.0; 30]).unwrap();
        assert!(is_proper(&r), "a reflection cannot be returned");
    }

    #[test]
    fn nearest_orthogonal_is_orthogonal_and_keeps_an_orthogonal_input() {
        let q = Mat::from_fn(3, 3, |i, j| rot([0.3, 1.0, 0.2], 0.7)[i][j]);
        let back = nearest_orthogonal(&q).unwrap();
        assert!((&back - &q).norm_l2() < 1e-12);
        let c = Mat::from_fn(5, 5, |i, j| ((i * 3 + j * 5) % 7) as f64 - 3.0 + if i == j { 4.0 } else { 0.0 });
        let o = nearest_orthogonal(&c).unwrap();
        let oto = tmul(o.as_ref(), o.as_ref());
        for i in 0..5 {
            for j in 0..5 {
                assert!((oto[(i, j)] - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
    }
}
