//! Multi-scale curvature: signed mean curvature from the cotangent
//! Laplacian of the positions and Gaussian curvature from the angle defect,
//! each heat-diffused at several times (see [`crate::HeatSolver`] for why
//! diffusion and not geodesic balls).

use faer::Mat;
use modlat_laplace::{Mass, SparseMat};
use modlat_mesh::{TriMesh, boundary_loops, cross, dot, norm, sub};

use crate::{Column, Descriptor, DescriptorError, DescriptorInput, Descriptors, Operators};

/// Area-weighted vertex normals (not normalised): the sum of the incident
/// faces' `(p1 − p0) × (p2 − p0)`. Outward for a consistently
/// counter-clockwise oriented closed mesh.
pub fn vertex_normals(mesh: &TriMesh) -> Vec<[f64; 3]> {
    let mut normals = vec![[0.0; 3]; mesh.n_vertices()];
    for (f, face) in mesh.faces().iter().enumerate() {
        let p = mesh.corners(f);
        let n = cross(sub(p[1], p[0]), sub(p[2], p[0]));
        for &v in face {
            for d in 0..3 {
                normals[v][d] += n[d];
            }
        }
    }
    normals
}

/// Signed mean curvature per vertex (|V| entries):
/// `H n = (M⁻¹ L X) / 2` with `L` the PSD cotangent stiffness, `M` the
/// lumped mass diagonal and `X` the positions; `H = |M⁻¹ L X| / 2`, with the
/// sign of `(M⁻¹ L X) · n` for the vertex normal `n`. Positive on a convex
/// shape with outward normals: `1/R` on a sphere of radius R.
///
/// On a boundary vertex `M⁻¹ L X` also holds the boundary's curvature, so
/// values there are not mean curvature.
pub fn mean_curvature(mesh: &TriMesh, stiffness: &SparseMat, mass: &Mass) -> Result<Vec<f64>, DescriptorError> {
    let n = mesh.n_vertices();
    if stiffness.nrows() != n || mass.diagonal.len() != n {
        return Err(DescriptorError::ShapeMismatch {
            what: format!("mesh of {n} vertices, L of {}, M of {}", stiffness.nrows(), mass.diagonal.len()),
        });
    }
    let x = mesh.positions();
    let mut lx = vec![[0.0; 3]; n];
    let l = stiffness.as_ref();
    for (j, xj) in x.iter().enumerate() {
        for (i, &v) in l.row_idx_of_col(j).zip(l.val_of_col(j)) {
            for d in 0..3 {
                lx[i][d] += v * xj[d];
            }
        }
    }
    let normals = vertex_normals(mesh);
    Ok((0..n)
        .map(|i| {
            let v = lx[i].map(|c| c / mass.diagonal[i]);
            let h = 0.5 * norm(v);
            if dot(v, normals[i]) < 0.0 { -h } else { h }
        })
        .collect())
}

/// Gaussian curvature per vertex (|V| entries): the angle defect
/// `2π − Σ θ` (`π − Σ θ` on a boundary vertex, the discrete geodesic
/// curvature of the boundary) divided by the lumped mass `M_ii`.
///
/// By Gauss–Bonnet, `Σ_i M_ii K_i = 2π χ` on a closed mesh.
pub fn gaussian_curvature(mesh: &TriMesh, mass: &Mass) -> Result<Vec<f64>, DescriptorError> {
    let n = mesh.n_vertices();
    if mass.diagonal.len() != n {
        return Err(DescriptorError::ShapeMismatch {
            what: format!("mesh of {n} vertices, M of {}", mass.diagonal.len()),
        });
    }
    let mut angle_sum = vec![0.0; n];
    for (f, face) in mesh.faces().iter().enumerate() {
        let p = mesh.corners(f);
        for c in 0..3 {
            let u = sub(p[(c + 1) % 3], p[c]);
            let v = sub(p[(c + 2) % 3], p[c]);
            angle_sum[face[c]] += norm(cross(u, v)).atan2(dot(u, v));
        }
    }
    let mut full = vec![2.0 * std::f64::consts::PI; n];
    for lp in boundary_loops(mesh) {
        for v in lp {
            full[v] = std::f64::consts::PI;
        }
    }
    Ok((0..n).map(|i| (full[i] - angle_sum[i]) / mass.diagonal[i]).collect())
}

/// Diffuses `f` at every time and names the columns `family[t=…]`.
fn diffused(family: &str, f: &[f64], times: &[f64], operators: &Operators) -> Result<Descriptors, DescriptorError> {
    let column = Mat::from_fn(f.len(), 1, |i, _| f[i]);
    let solved = operators.heat.diffuse_many(column.as_ref(), times)?;
    let mut values = Mat::zeros(f.len(), times.len());
    for (j, u) in solved.iter().enumerate() {
        values.col_mut(j).copy_from(u.col(0));
    }
    let columns = times.iter().map(|&t| Column::new(family, &[("t", t)])).collect();
    Descriptors::new(values, columns)
}

/// The default curvature scales: `n` times log-spaced over `[h², A / 64]`
/// for mean edge length `h` and total area `A`, i.e. heat-kernel radii
/// `2√t` from two edge lengths to a quarter of `√A`.
pub fn default_curvature_times(mesh: &TriMesh, family: &str, n: usize) -> Result<Vec<f64>, DescriptorError> {
    let h = mesh.mean_edge_length();
    let (lo, hi) = (h * h, mesh.total_area() / 64.0);
    if lo.is_nan() || hi.is_nan() || lo >= hi {
        return Err(DescriptorError::BadParameter {
            family: family.into(),
            reason: format!(
                "the mesh is too coarse for automatic scales (h^2 = {lo:e} >= A/64 = {hi:e}); give @t=[a,b]"
            ),
        });
    }
    Ok(crate::spectral::geomspace(lo, hi, n))
}

fn check_times(family: &str, times: &[f64]) -> Result<(), DescriptorError> {
    if times.is_empty() {
        return Err(DescriptorError::BadParameter { family: family.into(), reason: "no times".into() });
    }
    if let Some(t) = times.iter().find(|t| !(**t >= 0.0 && t.is_finite())) {
        return Err(DescriptorError::BadParameter {
            family: family.into(),
            reason: format!("times must be finite and >= 0, got {t}"),
        });
    }
    Ok(())
}

/// Multi-scale signed mean curvature: [`mean_curvature`] diffused by
/// `(M + tL) u = M H` at every time (t = 0 gives H itself).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MeanCurvature {
    /// Diffusion times, ≥ 0.
    pub times: Vec<f64>,
}

impl Descriptor for MeanCurvature {
    fn name(&self) -> &str {
        "curv"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        check_times("curv", &self.times)?;
        let mesh = input.mesh_for("curv")?;
        let ops = input.operators_for("curv")?;
        let h = mean_curvature(mesh, &ops.stiffness, &ops.mass)?;
        diffused("curv", &h, &self.times, ops)
    }
}

/// Multi-scale Gaussian curvature: [`gaussian_curvature`] diffused like
/// [`MeanCurvature`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GaussCurvature {
    /// Diffusion times, ≥ 0.
    pub times: Vec<f64>,
}

impl Descriptor for GaussCurvature {
    fn name(&self) -> &str {
        "gauss"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        check_times("gauss", &self.times)?;
        let mesh = input.mesh_for("gauss")?;
        let ops = input.operators_for("gauss")?;
        let k = gaussian_curvature(mesh, &ops.mass)?;
        diffused("gauss", &k, &self.times, ops)
    }
}
