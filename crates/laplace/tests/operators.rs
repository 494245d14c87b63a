//! Properties of the cotangent Laplacian and the mass matrices, checked on
//! random meshes (proptest) and on analytic shapes.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use faer::Mat;
use modlat_laplace::{LaplaceError, MassKind, SparseMat, cotan_laplacian, mass_matrix};
use modlat_mesh::TriMesh;
use modlat_mesh::primitives::{grid, icosphere};
use proptest::prelude::*;

/// A grid with random height field and in-plane jitter: a generic curved
/// surface with boundary, no degenerate faces.
fn bumpy_grid(nx: usize, ny: usize, heights: &[f64], jitter: &[f64]) -> TriMesh {
    let base = grid(nx, ny, 1.0, 1.0);
    let h = 0.3 / nx as f64;
    let (positions, faces) = base.into_parts();
    let positions = positions
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let jx = jitter[(2 * i) % jitter.len()] * h;
            let jy = jitter[(2 * i + 1) % jitter.len()] * h;
            [p[0] + jx, p[1] + jy, heights[i % heights.len()] * 0.2]
        })
        .collect();
    TriMesh::new(positions, faces).unwrap()
}

fn dense(m: &SparseMat) -> Mat<f64> {
    m.to_dense()
}

fn norm1(m: &Mat<f64>) -> f64 {
    (0..m.ncols()).map(|j| (0..m.nrows()).map(|i| m[(i, j)].abs()).sum::<f64>()).fold(0.0, f64::max)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn laplacian_kills_constants_is_symmetric_and_psd(
        nx in 2usize..7, ny in 2usize..7,
        heights in prop::collection::vec(-1.0f64..1.0, 1..40),
        jitter in prop::collection::vec(-1.0f64..1.0, 2..40),
    ) {
        let mesh = bumpy_grid(nx, ny, &heights, &jitter);
        let l = dense(&cotan_laplacian(&mesh).unwrap());
        let n = mesh.n_vertices();
        let scale = norm1(&l);
        for i in 0..n {
            let row: f64 = (0..n).map(|j| l[(i, j)]).sum();
            prop_assert!(row.abs() <= 1e-12 * scale, "row {i} sums to {row}");
            for j in 0..n {
                prop_assert!((l[(i, j)] - l[(j, i)]).abs() <= 1e-14 * scale);
            }
        }
        let evals = l.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
        prop_assert!(evals[0] >= -1e-12 * scale, "smallest eigenvalue {}", evals[0]);
        // Exactly one zero eigenvalue: the mesh is connected.
        prop_assert!(evals[1] > 1e-9 * scale);
    }

    #[test]
    fn mass_matrices_integrate_the_area(
        nx in 2usize..7, ny in 2usize..7,
        heights in prop::collection::vec(-1.0f64..1.0, 1..40),
        jitter in prop::collection::vec(-1.0f64..1.0, 2..40),
    ) {
        let mesh = bumpy_grid(nx, ny, &heights, &jitter);
        let area = mesh.total_area();
        for kind in [MassKind::Barycentric, MassKind::Voronoi, MassKind::Galerkin] {
            let m = mass_matrix(&mesh, kind).unwrap();
            let d = dense(&m.matrix);
            let total: f64 = (0..d.nrows()).flat_map(|i| (0..d.ncols()).map(move |j| (i, j))).map(|(i, j)| d[(i, j)]).sum();
            // 1ᵀ M 1 = area for every kind; trace(M) = area for the lumped ones.
            prop_assert!((total - area).abs() <= 1e-12 * area, "{kind:?}: 1ᵀM1 = {total}, area {area}");
            prop_assert!((m.total_area() - area).abs() <= 1e-12 * area);
            let trace: f64 = (0..d.nrows()).map(|i| d[(i, i)]).sum();
            let expected = if kind == MassKind::Galerkin { area / 2.0 } else { area };
            prop_assert!((trace - expected).abs() <= 1e-12 * area, "{kind:?}: trace {trace}");
            prop_assert!(m.diagonal.iter().all(|&x| x > 0.0));
        }
    }
}

#[test]
fn dirichlet_energy_of_a_linear_function_is_its_gradient_squared_times_area() {
    // fᵀ L f = ∫ |∇f|² exactly for linear f on a flat mesh: f = 2x + 3y → 13 · area.
    let mesh = grid(7, 5, 2.0, 1.5);
    let l = cotan_laplacian(&mesh).unwrap();
    let f: Vec<f64> = mesh.positions().iter().map(|p| 2.0 * p[0] + 3.0 * p[1]).collect();
    let lf = l.to_dense() * Mat::from_fn(f.len(), 1, |i, _| f[i]);
    let energy: f64 = (0..f.len()).map(|i| f[i] * lf[(i, 0)]).sum();
    assert!((energy - 13.0 * 3.0).abs() < 1e-10, "energy {energy}");
}

#[test]
fn laplacian_of_a_linear_function_vanishes_at_interior_vertices_of_a_flat_mesh() {
    let mesh = grid(6, 6, 1.0, 1.0);
    let l = cotan_laplacian(&mesh).unwrap().to_dense();
    let f = Mat::from_fn(mesh.n_vertices(), 1, |i, _| {
        let p = mesh.positions()[i];
        1.0 - 0.5 * p[0] + 4.0 * p[1]
    });
    let lf = &l * &f;
    for (i, p) in mesh.positions().iter().enumerate() {
        let interior = p[0] > 1e-9 && p[0] < 1.0 - 1e-9 && p[1] > 1e-9 && p[1] < 1.0 - 1e-9;
        if interior {
            assert!(lf[(i, 0)].abs() < 1e-12, "vertex {i}: {}", lf[(i, 0)]);
        }
    }
}

#[test]
fn voronoi_mass_of_a_regular_grid_is_a_cell_per_interior_vertex() {
    // Right isosceles triangles: the circumcentre is the hypotenuse midpoint,
    // so every interior vertex owns exactly one h × h cell.
    let (n, h) = (8usize, 1.0 / 8.0);
    let mesh = grid(n, n, 1.0, 1.0);
    let m = mass_matrix(&mesh, MassKind::Voronoi).unwrap();
    for (i, p) in mesh.positions().iter().enumerate() {
        let interior = p[0] > 1e-9 && p[0] < 1.0 - 1e-9 && p[1] > 1e-9 && p[1] < 1.0 - 1e-9;
        if interior {
            assert!((m.diagonal[i] - h * h).abs() < 1e-14, "vertex {i}: {}", m.diagonal[i]);
        }
    }
}

#[test]
fn galerkin_mass_reproduces_the_integral_of_a_product() {
    // ∫ x · y over the unit square is 1/4; the Galerkin mass integrates
    // products of piecewise-linear interpolants exactly, and x, y are linear.
    let mesh = grid(5, 4, 1.0, 1.0);
    let m = mass_matrix(&mesh, MassKind::Galerkin).unwrap();
    let x: Vec<f64> = mesh.positions().iter().map(|p| p[0]).collect();
    let y: Vec<f64> = mesh.positions().iter().map(|p| p[1]).collect();
    let my = m.apply(&y);
    let integral: f64 = x.iter().zip(&my).map(|(a, b)| a * b).sum();
    assert!((integral - 0.25).abs() < 1e-14, "{integral}");
}

#[test]
fn sphere_area_converges() {
    let exact = 4.0 * std::f64::consts::PI;
    let errors: Vec<f64> = (1..5).map(|s| (icosphere(s).total_area() - exact).abs() / exact).collect();
    for w in errors.windows(2) {
        assert!(w[1] < 0.3 * w[0], "area errors {errors:?}");
    }
}

#[test]
fn degenerate_face_is_an_error_naming_it() {
    let mesh = TriMesh::new(
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 0.0, 0.0]],
        vec![[0, 1, 2], [0, 1, 3]],
    )
    .unwrap();
    assert_eq!(cotan_laplacian(&mesh).unwrap_err(), LaplaceError::DegenerateFace { face: 1 });
    assert_eq!(mass_matrix(&mesh, MassKind::Barycentric).unwrap_err(), LaplaceError::DegenerateFace { face: 1 });
}

#[test]
fn unreferenced_vertex_is_a_zero_mass_error() {
    let mesh = TriMesh::new(vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [5.0, 5.0, 5.0]], vec![[0, 1, 2]])
        .unwrap();
    for kind in [MassKind::Barycentric, MassKind::Voronoi, MassKind::Galerkin] {
        assert_eq!(mass_matrix(&mesh, kind).unwrap_err(), LaplaceError::ZeroMass { vertex: 3 });
    }
}
