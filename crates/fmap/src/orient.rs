//! Orientation operators (Ren, Poulenard, Wonka & Ovsjanikov 2018,
//! "Continuous and orientation-preserving correspondences via functional
//! maps", §4): for a function `f`, the operator `D_f : g ↦ ⟨n × ∇f, ∇g⟩`.
//! A map that preserves orientation and descriptors commutes with `D_f`; a
//! reflection (a left-right flip of a symmetric shape) reverses its sign, so
//! the commutativity term tells the two apart where descriptors cannot.
//!
//! Discretisation (piecewise-linear functions): on face `t` with area `a_t`,
//! unit normal `n_t` and counter-clockwise corners, the gradient of the hat
//! function of corner `i` is `n_t × e_i / (2 a_t)` (`e_i` the edge opposite
//! `i`, oriented counter-clockwise); `(D_f g)_t = ⟨n_t × ∇f_t, ∇g_t⟩` is
//! constant on the face and is carried to a vertex `v` as the area-weighted
//! mean over the faces around it, `(D_f g)(v) = Σ_{t∋v} (a_t/3)(D_f g)_t / A_v`.
//! With the lumped mass `A_v` the reduced operator `W = Φᵀ M D_f Φ` is then
//! `W_jj' = Σ_t (a_t/3) (Σ_{v∈t} φ_j(v)) ⟨n_t × ∇f_t, ∇φ_j',t⟩`, independent of
//! how `A_v` is defined.

use faer::Mat;
use modlat_laplace::Spectrum;
use modlat_mesh::TriMesh;

use crate::FmapError;
use crate::basis::{at_b, basis, check_functions};

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The reduced orientation operators `Φ_kᵀ M D_f Φ_k` (k × k) of every column
/// `f` of `functions` (|V| × m) on `mesh` (module docs).
pub fn orientation_operators(
    mesh: &TriMesh,
    spectrum: &Spectrum,
    k: usize,
    functions: faer::MatRef<'_, f64>,
) -> Result<Vec<Mat<f64>>, FmapError> {
    let phi = basis(spectrum, k, "source")?;
    if mesh.n_vertices() != spectrum.n_vertices() {
        return Err(FmapError::ShapeMismatch {
            what: format!("the mesh has {} vertices, the spectrum {}", mesh.n_vertices(), spectrum.n_vertices()),
        });
    }
    check_functions(functions, mesh.n_vertices(), "orientation functions")?;
    let nf = mesh.n_faces();
    // Per face: the hat gradients ∇φ_i = n × e_i / (2a) and the weight a/3.
    let mut grads = Vec::with_capacity(nf);
    let mut weights = Vec::with_capacity(nf);
    let mut normals = Vec::with_capacity(nf);
    for t in 0..nf {
        let [p0, p1, p2] = mesh.corners(t);
        let nrm = cross(sub(p1, p0), sub(p2, p0));
        let twice_area = dot(nrm, nrm).sqrt();
        if !(twice_area > 0.0 && twice_area.is_finite()) {
            grads.push([[0.0; 3]; 3]);
            weights.push(0.0);
            normals.push([0.0; 3]);
            continue;
        }
        let n = [nrm[0] / twice_area, nrm[1] / twice_area, nrm[2] / twice_area];
        let edges = [sub(p2, p1), sub(p0, p2), sub(p1, p0)];
        let g = edges.map(|e| {
            let c = cross(n, e);
            [c[0] / twice_area, c[1] / twice_area, c[2] / twice_area]
        });
        grads.push(g);
        weights.push(twice_area / 6.0);
        normals.push(n);
    }
    let faces = mesh.faces();
    // S (|F| × k): (a_t/3) Σ_{v∈t} φ_j(v); G_d (|F| × k × 3): ∇φ_j' per face.
    let s = Mat::from_fn(nf, k, |t, j| weights[t] * faces[t].iter().map(|&v| phi[(v, j)]).sum::<f64>());
    let mut grad_phi = [Mat::<f64>::zeros(nf, k), Mat::<f64>::zeros(nf, k), Mat::<f64>::zeros(nf, k)];
    for t in 0..nf {
        for j in 0..k {
            let mut g = [0.0; 3];
            for (c, &v) in faces[t].iter().enumerate() {
                for d in 0..3 {
                    g[d] += phi[(v, j)] * grads[t][c][d];
                }
            }
            for d in 0..3 {
                grad_phi[d][(t, j)] = g[d];
            }
        }
    }
    let mut out = Vec::with_capacity(functions.ncols());
    for col in 0..functions.ncols() {
        // Rotated field n × ∇f per face, then ⟨·, ∇φ_j'⟩.
        let rot: Vec<[f64; 3]> = (0..nf)
            .map(|t| {
                let mut gf = [0.0; 3];
                for (c, &v) in faces[t].iter().enumerate() {
                    for dd in 0..3 {
                        gf[dd] += functions[(v, col)] * grads[t][c][dd];
                    }
                }
                cross(normals[t], gf)
            })
            .collect();
        let d = Mat::from_fn(nf, k, |t, j| {
            let r = rot[t];
            r[0] * grad_phi[0][(t, j)] + r[1] * grad_phi[1][(t, j)] + r[2] * grad_phi[2][(t, j)]
        });
        let w = at_b(s.as_ref(), d.as_ref());
        if w.col_iter().any(|c| c.iter().any(|v| !v.is_finite())) {
            return Err(FmapError::NonFinite { what: "orientation operator" });
        }
        out.push(w);
    }
    Ok(out)
}
