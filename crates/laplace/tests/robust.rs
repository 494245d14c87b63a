//! The robust Laplacian (Sharp & Crane 2020) against independent truth: it equals the cotangent
//! Laplacian on a Delaunay mesh, is PSD with constants in its kernel on non-manifold and
//! degenerate meshes, is unchanged (in spectrum) by duplicating every face, and on a point cloud
//! sampled from the unit sphere its eigenvalues approach the sphere's l(l + 1).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use modlat_laplace::{
    EigsMethod, EigsOptions, MassKind, RobustOptions, cotan_laplacian, eigs, mass_matrix, point_cloud_laplacian,
    robust_laplacian,
};
use modlat_mesh::TriMesh;
use modlat_mesh::primitives::{grid, icosphere};

fn dense() -> EigsOptions {
    EigsOptions { method: EigsMethod::Dense, ..Default::default() }
}

/// Row sums of L (should be zero) and its symmetry defect.
fn row_sums_and_asymmetry(l: &modlat_laplace::SparseMat) -> (f64, f64) {
    let d = l.to_dense();
    let n = d.nrows();
    let mut worst_row: f64 = 0.0;
    let mut asym: f64 = 0.0;
    for i in 0..n {
        worst_row = worst_row.max((0..n).map(|j| d[(i, j)]).sum::<f64>().abs());
        for j in 0..n {
            asym = asym.max((d[(i, j)] - d[(j, i)]).abs());
        }
    }
    (worst_row, asym)
}

/// The smallest eigenvalues of L alone (dense), to check PSD independently of M.
fn min_eigenvalue(l: &modlat_laplace::SparseMat) -> f64 {
    let d = l.to_dense();
    let e = d.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
    e.iter().copied().fold(f64::INFINITY, f64::min)
}

fn check_operator(mesh_name: &str, positions: Vec<[f64; 3]>, faces: Vec<[usize; 3]>) {
    let mesh = TriMesh::new(positions, faces).unwrap();
    let ops = robust_laplacian(&mesh, &RobustOptions::default()).unwrap();
    let (rows, asym) = row_sums_and_asymmetry(&ops.stiffness);
    let scale = ops.stiffness.val().iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(rows <= 1e-12 * scale.max(1.0), "{mesh_name}: L·1 = {rows}");
    assert!(asym <= 1e-12 * scale.max(1.0), "{mesh_name}: asymmetric by {asym}");
    assert!(min_eigenvalue(&ops.stiffness) >= -1e-10 * scale, "{mesh_name}: L not PSD");
    assert!(ops.mass.diagonal.iter().all(|&m| m > 0.0 && m.is_finite()), "{mesh_name}: mass");
    // Off-diagonal entries of an intrinsic Delaunay cotangent Laplacian are ≤ 0 (M-matrix).
    let d = ops.stiffness.to_dense();
    for i in 0..d.nrows() {
        for j in 0..d.ncols() {
            if i != j {
                assert!(d[(i, j)] <= 1e-12 * scale, "{mesh_name}: L[{i},{j}] = {} > 0", d[(i, j)]);
            }
        }
    }
}

#[test]
fn equals_the_cotangent_laplacian_on_a_delaunay_mesh() {
    // An icosphere is Delaunay: no flip, no mollification, the same matrix.
    let mesh = icosphere(2);
    let ops = robust_laplacian(&mesh, &RobustOptions::default()).unwrap();
    assert_eq!(ops.flips, 0);
    assert!(ops.is_delaunay() && ops.passes == 1 && ops.skipped_flips == 0);
    assert_eq!(ops.mollify_epsilon, 0.0);
    let (a, b) = (ops.stiffness.to_dense(), cotan_laplacian(&mesh).unwrap().to_dense());
    let m = mass_matrix(&mesh, MassKind::Barycentric).unwrap();
    let mut worst: f64 = 0.0;
    for i in 0..a.nrows() {
        for j in 0..a.ncols() {
            worst = worst.max((a[(i, j)] - b[(i, j)]).abs());
        }
        assert!((ops.mass.diagonal[i] - m.diagonal[i]).abs() <= 1e-14, "mass of vertex {i}");
    }
    assert!(worst <= 1e-12, "robust and cotan L differ by {worst}");
}

#[test]
fn spectrum_is_close_to_the_cotangent_one_and_to_the_truth_on_a_badly_triangulated_square() {
    // The unit square with its interior vertices pushed around (the boundary stays put): obtuse
    // triangles with negative cotangent weights, so flips happen. The Neumann eigenvalues of the
    // square are π²(m² + n²): 0, π², π², 2π², 4π², 4π², 5π², 5π², 8π², 9π². Both discretisations
    // are within 4 % of them, and within 1.5 % of each other.
    let g = grid(16, 16, 1.0, 1.0);
    let pi = std::f64::consts::PI;
    let bad = g.map_positions(|[x, y, z]| [x + 0.12 * (pi * x).sin() * (2.0 * pi * y).sin(), y, z]).unwrap();
    let ops = robust_laplacian(&bad, &RobustOptions::default()).unwrap();
    assert!(ops.flips > 0, "the perturbed grid is not Delaunay");
    assert!(ops.is_delaunay() && !ops.budget_exhausted && ops.passes >= 1, "{ops:?}");
    // No flip budget: the result is reported as not Delaunay, every edge left so skipped at least once.
    let none = robust_laplacian(&bad, &RobustOptions { max_flips_per_edge: 0, ..RobustOptions::default() }).unwrap();
    assert_eq!(none.flips, 0);
    assert!(!none.is_delaunay() && none.budget_exhausted, "{:?}", none.non_delaunay_edges);
    assert!(none.skipped_flips >= none.non_delaunay_edges && none.non_delaunay_edges > 0);
    let (ev_r, _, _) = eigs(&ops.stiffness, &ops.mass, 10, &dense()).unwrap();
    let cot = cotan_laplacian(&bad).unwrap();
    let m = mass_matrix(&bad, MassKind::Barycentric).unwrap();
    let (ev_c, _, _) = eigs(&cot, &m, 10, &dense()).unwrap();
    let truth = [0.0, 1.0, 1.0, 2.0, 4.0, 4.0, 5.0, 5.0, 8.0, 9.0].map(|t| t * pi * pi);
    assert!(ev_r[0].abs() < 1e-9 && ev_c[0].abs() < 1e-9);
    for i in 1..10 {
        let (r, c) = ((ev_r[i] - truth[i]).abs() / truth[i], (ev_c[i] - truth[i]).abs() / truth[i]);
        let between = (ev_r[i] - ev_c[i]).abs() / ev_c[i];
        assert!(c < 0.04, "eigenvalue {i}: cotan {} vs truth {} ({c})", ev_c[i], truth[i]);
        assert!(between < 0.015, "eigenvalue {i}: robust {} vs cotan {} ({between})", ev_r[i], ev_c[i]);
        assert!(r < 0.04, "eigenvalue {i}: robust {} vs truth {} ({r})", ev_r[i], truth[i]);
    }
    check_operator("perturbed grid", bad.positions().to_vec(), bad.faces().to_vec());
}

#[test]
fn psd_with_constant_kernel_on_non_manifold_and_degenerate_meshes() {
    let square = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
    // Three triangles on one edge (a book), a non-manifold edge.
    let mut book = square.clone();
    book.push([0.5, 0.5, 1.0]);
    check_operator("book", book, vec![[0, 1, 2], [0, 2, 3], [0, 2, 4]]);
    // Two triangles touching at one vertex (bow tie), a non-manifold vertex.
    let bowtie = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]];
    check_operator("bow tie", bowtie, vec![[0, 1, 2], [0, 3, 4]]);
    // A zero-area (collinear) face beside good ones: mollified, not refused.
    let mut flat = square.clone();
    flat.push([2.0, 0.0, 0.0]);
    check_operator("zero-area face", flat, vec![[0, 1, 2], [0, 2, 3], [0, 1, 4]]);
    // Duplicate and inconsistently oriented faces.
    check_operator("duplicates", square.clone(), vec![[0, 1, 2], [0, 2, 1], [0, 2, 3], [0, 2, 3]]);
    // A single triangle.
    check_operator("one triangle", square[..3].to_vec(), vec![[0, 1, 2]]);
    // The cotangent Laplacian refuses the zero-area face.
    let mut flat = square;
    flat.push([2.0, 0.0, 0.0]);
    let m = TriMesh::new(flat, vec![[0, 1, 2], [0, 2, 3], [0, 1, 4]]).unwrap();
    assert!(cotan_laplacian(&m).is_err());
}

#[test]
fn duplicating_every_face_leaves_the_spectrum_unchanged() {
    let mesh = grid(6, 5, 1.0, 0.7).map_positions(|[x, y, z]| [x + 0.5 * y, y, z + 0.2 * x * y]).unwrap();
    let ops = robust_laplacian(&mesh, &RobustOptions::default()).unwrap();
    let mut faces = mesh.faces().to_vec();
    faces.extend_from_slice(mesh.faces());
    let doubled = TriMesh::new(mesh.positions().to_vec(), faces).unwrap();
    let ops2 = robust_laplacian(&doubled, &RobustOptions::default()).unwrap();
    let (a, _, _) = eigs(&ops.stiffness, &ops.mass, 8, &dense()).unwrap();
    let (b, _, _) = eigs(&ops2.stiffness, &ops2.mass, 8, &dense()).unwrap();
    for i in 0..8 {
        assert!((a[i] - b[i]).abs() <= 1e-9 * (1.0 + a[i]), "eigenvalue {i}: {} vs {}", a[i], b[i]);
    }
}

#[test]
fn an_unused_vertex_is_named() {
    let mesh = TriMesh::new(vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [5.0, 5.0, 5.0]], vec![[0, 1, 2]])
        .unwrap();
    let e = robust_laplacian(&mesh, &RobustOptions::default()).unwrap_err();
    assert!(matches!(e, modlat_laplace::LaplaceError::ZeroMass { vertex: 3 }), "{e}");
}

#[test]
fn point_cloud_of_the_sphere_has_the_spheres_spectrum() {
    // The vertices of an icosphere, without faces. The unit sphere's eigenvalues are l(l + 1):
    // 0, then 2 (three times), then 6 (five times).
    let sphere = icosphere(3);
    let (ops, local) = point_cloud_laplacian(sphere.positions(), &RobustOptions::default()).unwrap();
    assert!(local.n_faces() > sphere.n_vertices());
    let (ev, _, _) = eigs(&ops.stiffness, &ops.mass, 9, &dense()).unwrap();
    assert!(ev[0].abs() < 1e-8, "{}", ev[0]);
    for (i, &e) in ev.iter().enumerate().skip(1) {
        let truth = if i < 4 { 2.0 } else { 6.0 };
        assert!((e - truth).abs() / truth < 0.05, "eigenvalue {i}: {e} vs {truth}");
    }
    // Total mass is the sphere's area (4π) to within the faceting of the samples.
    let area: f64 = ops.mass.diagonal.iter().sum();
    assert!((area - 4.0 * std::f64::consts::PI).abs() < 0.05 * 4.0 * std::f64::consts::PI, "area {area}");
    let (rows, asym) = row_sums_and_asymmetry(&ops.stiffness);
    assert!(rows < 1e-10 && asym < 1e-12, "{rows} {asym}");
}

#[test]
fn point_cloud_errors_name_the_problem() {
    let too_few = point_cloud_laplacian(&[[0.0; 3], [1.0, 0.0, 0.0]], &RobustOptions::default()).unwrap_err();
    assert!(too_few.to_string().contains("at least 3 points"), "{too_few}");
    let nan = point_cloud_laplacian(&[[0.0; 3], [1.0, 0.0, 0.0], [f64::NAN, 0.0, 0.0]], &RobustOptions::default())
        .unwrap_err();
    assert!(nan.to_string().contains("point 2"), "{nan}");
    let same = point_cloud_laplacian(&[[1.0; 3]; 5], &RobustOptions::default()).unwrap_err();
    assert!(!same.to_string().is_empty());
}
