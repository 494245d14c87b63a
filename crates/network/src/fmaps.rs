//! Functional maps of the edges of a map graph, from point maps.
//!
//! An edge `a → b` holds a point map π from the vertices of `a` to those of
//! `b`. It carries functions of `b` to `a` by pull-back, `g ↦ g ∘ π`, so in
//! the eigenbases its functional map is `C : F(b) → F(a)` with
//! `Φ_a C ≈ Π Φ_b` (Π the |V_a| × |V_b| selection matrix of π). On all
//! vertices `C = Φ_aᵀ M_a Π Φ_b` (Φ_a is M-orthonormal); on a sample `S` of
//! `a` (the iterations of the joint solve) `C` is the least-squares solution
//! of `Φ_a[S] C ≈ Φ_b[π(S)]`, as Consistent ZoomOut fits its maps on
//! subsamples.

use faer::Mat;

use crate::linalg::{least_squares, select_rows};
use crate::{MemberShape, NetworkError};

/// `C = Φ_a[:, :k]ᵀ M_a Φ_b[π, :k]` (k × k) of the point map π from `a` to `b`.
pub fn fmap_of_point_map(a: &MemberShape, b: &MemberShape, map: &[usize], k: usize) -> Result<Mat<f64>, NetworkError> {
    check(a, b, map.len(), a.n_vertices(), k)?;
    check_images(map, b.n_vertices())?;
    let (pa, pb) = (a.basis(k), b.basis(k));
    let mut c = Mat::<f64>::zeros(k, k);
    for (v, &w) in map.iter().enumerate() {
        let m = a.mass[v];
        for j in 0..k {
            let bj = m * pb[(w, j)];
            for i in 0..k {
                c[(i, j)] += pa[(v, i)] * bj;
            }
        }
    }
    Ok(c)
}

/// The least-squares `C` (k × k) of `Φ_a[S] C ≈ Φ_b[images]` on the samples `S`
/// of `a` with their images on `b`.
pub fn fmap_of_samples(
    a: &MemberShape,
    b: &MemberShape,
    samples: &[usize],
    images: &[usize],
    k: usize,
) -> Result<Mat<f64>, NetworkError> {
    check(a, b, images.len(), samples.len(), k)?;
    check_images(images, b.n_vertices())?;
    if samples.len() < k {
        return Err(NetworkError::Shape { what: format!("{} samples cannot fit a {k} x {k} map", samples.len()) });
    }
    let lhs = select_rows(a.basis(k), samples, k);
    let rhs = select_rows(b.basis(k), images, k);
    least_squares(lhs.as_ref(), rhs.as_ref())
}

fn check(a: &MemberShape, b: &MemberShape, len: usize, expected: usize, k: usize) -> Result<(), NetworkError> {
    if k == 0 || k > a.n_eigen() || k > b.n_eigen() {
        return Err(NetworkError::Shape {
            what: format!("a {k} x {k} map needs {k} eigenpairs, the members have {} and {}", a.n_eigen(), b.n_eigen()),
        });
    }
    if len != expected {
        return Err(NetworkError::Shape { what: format!("a point map has {len} images for {expected} points") });
    }
    Ok(())
}

fn check_images(images: &[usize], n: usize) -> Result<(), NetworkError> {
    if let Some((v, &w)) = images.iter().enumerate().find(|(_, w)| **w >= n) {
        return Err(NetworkError::Shape { what: format!("point {v} maps to vertex {w}, the target has {n}") });
    }
    Ok(())
}
