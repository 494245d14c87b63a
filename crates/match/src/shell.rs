//! Smooth shells (Eisenberger, Lähner & Cremers 2020, §4): the coordinates of a surface
//! projected onto its first Laplace–Beltrami eigenfunctions with a sigmoid fall-off, so
//! that shell `k` is a smooth version of the surface keeping about `k` frequencies.
//!
//! With the coordinates `x` centred and scaled to unit area and `Φ` M-orthonormal, shell
//! `k` is `Φ_{:kk} diag(w) Φ_{:kk}ᵀ M x`, `w_j = 1 / (1 + exp(τ (j − k)))` for
//! `j = 1 … kk` (1-based), where `τ = ln 99 / 9` and `kk = k + 9` for `k ≥ 10` (the weights
//! fall from 0.99 at `j = k − 9` to 0.01 at `j = k + 9`), and `τ = ln 99 / (k − 1)`,
//! `kk = 2k − 1` below: the paper's sigmoid with truncation 1 %.

use faer::{Mat, MatRef};
use modlat_laplace::Spectrum;
use modlat_mesh::TriMesh;

use crate::MatchError;
use crate::linalg::{Rotation, mul, tmul};

/// The sigmoid weights of shell `k`, at most `available` of them (module docs).
pub fn shell_weights(k: usize, available: usize) -> Vec<f64> {
    const SPAN: usize = 10;
    if k <= 1 {
        return vec![1.0];
    }
    let (tau, len) = if k >= SPAN {
        ((99.0f64).ln() / (SPAN as f64 - 1.0), k + SPAN - 1)
    } else {
        ((99.0f64).ln() / (k as f64 - 1.0), 2 * k - 1)
    };
    (1..=len.min(available)).map(|j| 1.0 / (1.0 + (tau * (j as f64 - k as f64)).exp())).collect()
}

/// One shape prepared for matching: normalised coordinates, their spectral coefficients,
/// the basis and the area weights.
pub(crate) struct Side<'a> {
    pub mesh: &'a TriMesh,
    pub phi: MatRef<'a, f64>,
    pub evals: &'a [f64],
    /// Lumped mass divided by the total area (sums to 1).
    pub weights: Vec<f64>,
    /// Vertex positions centred on their area-weighted centroid and scaled to unit area.
    pub x: Mat<f64>,
    /// `Φᵀ M x` (K × 3).
    pub coef: Mat<f64>,
}

impl<'a> Side<'a> {
    pub fn new(mesh: &'a TriMesh, spectrum: &'a Spectrum, which: &'static str) -> Result<Self, MatchError> {
        let bad = |why: String| MatchError::BadInput { which, why };
        let n = mesh.n_vertices();
        if spectrum.n_vertices() != n {
            return Err(bad(format!("the spectrum has {} vertices, the mesh {n}", spectrum.n_vertices())));
        }
        let m = &spectrum.mass.diagonal;
        let total: f64 = m.iter().sum();
        let area = mesh.total_area();
        if !(total > 0.0 && total.is_finite() && area > 0.0 && area.is_finite()) {
            return Err(bad(format!("the surface area {area} (mass {total}) is not positive")));
        }
        let p = mesh.positions();
        let c = [0, 1, 2].map(|k| p.iter().zip(m).map(|(q, w)| w * q[k]).sum::<f64>() / total);
        let s = 1.0 / area.sqrt();
        let x = Mat::from_fn(n, 3, |i, k| (p[i][k] - c[k]) * s);
        let mx = Mat::from_fn(n, 3, |i, k| m[i] * x[(i, k)]);
        let coef = tmul(spectrum.evecs.as_ref(), mx.as_ref());
        if coef.col_iter().any(|col| col.iter().any(|v| !v.is_finite())) {
            return Err(bad("the spectrum has non-finite entries".into()));
        }
        Ok(Side {
            mesh,
            phi: spectrum.evecs.as_ref(),
            evals: &spectrum.evals,
            weights: m.iter().map(|w| w / total).collect(),
            x,
            coef,
        })
    }

    pub fn n(&self) -> usize {
        self.x.nrows()
    }

    /// Shell `weights` of the coordinates moved by `x ↦ r x + t`, at every vertex (|V| × 3).
    pub fn shell(&self, weights: &[f64], r: &Rotation, t: [f64; 3]) -> Mat<f64> {
        let kk = weights.len();
        let c = Mat::from_fn(kk, 3, |j, k| weights[j] * (0..3).map(|q| r[k][q] * self.coef[(j, q)]).sum::<f64>());
        let mut out = mul(self.phi.subcols(0, kk), c.as_ref());
        for i in 0..out.nrows() {
            for k in 0..3 {
                out[(i, k)] += t[k];
            }
        }
        out
    }
}

/// Unit vertex normals of the mesh's faces placed at `pos` (area-weighted face normals).
pub(crate) fn vertex_normals(mesh: &TriMesh, pos: MatRef<'_, f64>) -> Mat<f64> {
    let mut n = Mat::<f64>::zeros(pos.nrows(), 3);
    for f in mesh.faces() {
        let p = |v: usize| [pos[(v, 0)], pos[(v, 1)], pos[(v, 2)]];
        let (a, b, c) = (p(f[0]), p(f[1]), p(f[2]));
        let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let cr = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
        for &v in f {
            for k in 0..3 {
                n[(v, k)] += cr[k];
            }
        }
    }
    for i in 0..n.nrows() {
        let l = (n[(i, 0)].powi(2) + n[(i, 1)].powi(2) + n[(i, 2)].powi(2)).sqrt();
        if l > 0.0 {
            for k in 0..3 {
                n[(i, k)] /= l;
            }
        }
    }
    n
}

/// Euclidean farthest-point samples of the rows of `x` (|V| × 3), sorted; all rows when
/// `count` is 0 or at least |V|. Deterministic: the first sample is the point farthest
/// from the centroid (ties to the smaller index).
pub fn farthest_points(x: MatRef<'_, f64>, count: usize) -> Vec<usize> {
    let n = x.nrows();
    if count == 0 || count >= n {
        return (0..n).collect();
    }
    let d2 = |i: usize, c: [f64; 3]| (0..3).map(|k| (x[(i, k)] - c[k]).powi(2)).sum::<f64>();
    let row = |i: usize| [x[(i, 0)], x[(i, 1)], x[(i, 2)]];
    let argmax = |d: &[f64]| d.iter().enumerate().fold(0, |b, (i, v)| if *v > d[b] { i } else { b });
    let centre = [0, 1, 2].map(|k| (0..n).map(|i| x[(i, k)]).sum::<f64>() / n as f64);
    let from_centre: Vec<f64> = (0..n).map(|i| d2(i, centre)).collect();
    let first = argmax(&from_centre);
    let mut dist: Vec<f64> = (0..n).map(|i| d2(i, row(first))).collect();
    let mut out = vec![first];
    while out.len() < count {
        let next = argmax(&dist);
        out.push(next);
        let c = row(next);
        for (i, d) in dist.iter_mut().enumerate() {
            *d = d.min(d2(i, c));
        }
    }
    out.sort_unstable();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_weights_follow_the_sigmoid() {
        let w = shell_weights(20, 1000);
        assert_eq!(w.len(), 29);
        assert!((w[19] - 0.5).abs() < 1e-12, "half weight at j = k");
        assert!((w[10] - 0.99).abs() < 1e-9 && (w[28] - 0.01).abs() < 1e-9);
        assert!(w.windows(2).all(|p| p[0] > p[1]));
        let small = shell_weights(6, 1000);
        assert_eq!(small.len(), 11);
        assert!((small[0] - 0.99).abs() < 1e-9 && (small[10] - 0.01).abs() < 1e-9);
        assert_eq!(shell_weights(20, 12).len(), 12, "capped at the eigenpairs available");
    }

    #[test]
    fn farthest_points_spread_over_a_line() {
        // Points on a line at 0, 1, …, 99: three samples are both ends and the middle.
        let x = Mat::from_fn(100, 3, |i, k| if k == 0 { i as f64 } else { 0.0 });
        let s = farthest_points(x.as_ref(), 3);
        assert!(s.contains(&0) && s.contains(&99) && (48..=51).contains(&s[1]));
        assert_eq!(farthest_points(x.as_ref(), 0).len(), 100);
    }
}
