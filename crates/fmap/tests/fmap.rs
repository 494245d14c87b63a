//! Functional-map properties on small procedural meshes: identity maps,
//! vertex permutations (exact floor, exact point-map recovery), the direction
//! of transport, and input errors.

#![allow(clippy::unwrap_used)] // tests: a panic is the failure report

use faer::Mat;
use modlat_fmap::{
    FmapError, FmapOptions, FunctionalMap, NearestSearch, ground_truth_map, landmark_map, nearest_rows,
    nearest_rows_by, point_map, project, pull_back, reconstruct,
};
use modlat_laplace::{Spectrum, SpectrumOptions};
use modlat_mesh::TriMesh;
use proptest::prelude::*;

/// Deterministic pseudo-random numbers in [0, 1) (SplitMix64).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A bumpy, jittered, non-symmetric grid surface (no repeated eigenvalues).
fn bumpy_grid(nx: usize, ny: usize, seed: u64) -> TriMesh {
    let mut rng = Rng(seed);
    let mut positions = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let x = i as f64 * 1.0 + 0.25 * (rng.next() - 0.5);
            let y = j as f64 * 1.13 + 0.25 * (rng.next() - 0.5);
            let z = 0.6 * (0.37 * x).sin() * (0.23 * y + 0.4).cos() + 0.1 * rng.next();
            positions.push([x, y, z]);
        }
    }
    let mut faces = Vec::new();
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            let v = j * nx + i;
            faces.push([v, v + 1, v + nx]);
            faces.push([v + 1, v + nx + 1, v + nx]);
        }
    }
    TriMesh::new(positions, faces).unwrap()
}

/// A permutation of 0..n (Fisher–Yates on the seeded generator).
fn permutation(n: usize, seed: u64) -> Vec<usize> {
    let mut rng = Rng(seed);
    let mut p: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = ((rng.next() * (i + 1) as f64) as usize).min(i);
        p.swap(i, j);
    }
    p
}

/// The target mesh whose vertex `j` is source vertex `order[j]`.
fn permuted(mesh: &TriMesh, order: &[usize]) -> TriMesh {
    mesh.permute_vertices(order).unwrap()
}

fn spectrum(mesh: &TriMesh, k: usize) -> Spectrum {
    Spectrum::compute(mesh, k, &SpectrumOptions::default()).unwrap()
}

/// Smooth non-linear "descriptors": heat-kernel-signature-like functions
/// `Σ exp(−t λ) φ²` at several times, plus coordinates.
fn descriptors(mesh: &TriMesh, s: &Spectrum, times: &[f64]) -> Mat<f64> {
    let n = mesh.n_vertices();
    let q = times.len() + 3;
    Mat::from_fn(n, q, |i, c| {
        if c < 3 {
            return mesh.positions()[i][c];
        }
        let t = times[c - 3];
        (0..s.len()).map(|m| (-t * s.evals[m]).exp() * s.evecs[(i, m)].powi(2)).sum()
    })
}

fn max_abs_diff(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    assert_eq!((a.nrows(), a.ncols()), (b.nrows(), b.ncols()));
    let mut m = 0.0f64;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            m = m.max((a[(i, j)] - b[(i, j)]).abs());
        }
    }
    m
}

/// Whether eigenvalue gaps separate the first `k` pairs from the rest.
fn gap_ok(s: &Spectrum, k: usize) -> bool {
    (1..k + 1).all(|i| s.evals[i] - s.evals[i - 1] > 1e-6 * s.evals[k])
}

#[test]
fn identical_shapes_fit_the_identity() {
    let mesh = bumpy_grid(14, 11, 1);
    let s = spectrum(&mesh, 40);
    let k = 12;
    let times: Vec<f64> = (0..30).map(|i| 0.05 * 1.25f64.powi(i)).collect();
    let f = descriptors(&mesh, &s, &times);
    let (fmap, report) = FunctionalMap::fit(&s, &s, f.as_ref(), f.as_ref(), &FmapOptions::with_k(k)).unwrap();
    let eye = Mat::<f64>::identity(k, k);
    let c = fmap.matrix().to_owned();
    let dev = max_abs_diff(&c, &eye);
    assert!(dev < 1e-5, "C is not the identity: max deviation {dev}");
    assert!(report.descriptor_residual < 1e-6 && report.commutator_residual < 1e-6, "{report:?}");
    // An in-span function comes back unchanged.
    let g = reconstruct(&s, Mat::from_fn(k, 1, |i, _| 1.0 / (1.0 + i as f64)).as_ref()).unwrap();
    let moved = fmap.transport(&s, &s, g.as_ref()).unwrap();
    assert!(max_abs_diff(&moved, &g) < 1e-6);
}

#[test]
fn independent_spectra_of_a_permuted_mesh_give_an_orthogonal_block_diagonal_map() {
    let mesh = bumpy_grid(14, 11, 2);
    let order = permutation(mesh.n_vertices(), 7);
    let target_mesh = permuted(&mesh, &order);
    let (s, t) = (spectrum(&mesh, 40), spectrum(&target_mesh, 40));
    let k = 15;
    assert!(gap_ok(&s, k));
    let times: Vec<f64> = (0..40).map(|i| 0.05 * 1.2f64.powi(i)).collect();
    let (f, ft) = (descriptors(&mesh, &s, &times), descriptors(&target_mesh, &t, &times));
    let (fmap, _) = FunctionalMap::fit(&s, &t, f.as_ref(), ft.as_ref(), &FmapOptions::with_k(k)).unwrap();
    let c = fmap.matrix();
    // Simple eigenvalues: C is diagonal with entries ±1 (eigenvector signs differ between the two solves).
    for i in 0..k {
        for j in 0..k {
            let want = if i == j { c[(i, i)].signum() } else { 0.0 };
            assert!((c[(i, j)] - want).abs() < 1e-3, "C[{i},{j}] = {}", c[(i, j)]);
        }
    }
    // Transport goes source -> target: a source function g arrives as Π g (g[order[j]] at target vertex j).
    let g = reconstruct(&s, Mat::from_fn(k, 1, |i, _| (i as f64 * 0.7).cos()).as_ref()).unwrap();
    let moved = fmap.transport(&s, &t, g.as_ref()).unwrap();
    let want = pull_back(g.as_ref(), &order).unwrap();
    assert!(max_abs_diff(&moved, &want) < 1e-3 * want.norm_max());
}

#[test]
fn the_ground_truth_floor_is_exact_in_the_span_and_recovers_the_permutation() {
    let mesh = bumpy_grid(13, 12, 3);
    let order = permutation(mesh.n_vertices(), 11);
    let target_mesh = permuted(&mesh, &order);
    let (s, t) = (spectrum(&mesh, 30), spectrum(&target_mesh, 30));
    let k = 20;
    assert!(gap_ok(&s, k));
    let fmap = ground_truth_map(&s, &t, k, k, &order).unwrap();
    // Exact for functions in the span, and C is orthogonal.
    let a = Mat::from_fn(k, 3, |i, j| ((i * 3 + j) as f64).sin());
    let g = reconstruct(&s, a.as_ref()).unwrap();
    let moved = fmap.transport(&s, &t, g.as_ref()).unwrap();
    let want = pull_back(g.as_ref(), &order).unwrap();
    assert!(max_abs_diff(&moved, &want) < 1e-8 * want.norm_max().max(1.0));
    let ctc = fmap.matrix().transpose() * fmap.matrix();
    assert!(max_abs_diff(&ctc, &Mat::identity(k, k)) < 1e-8);
    // Nearest neighbours in the spectral embedding give back the permutation.
    let recovered = point_map(&s, &t, &fmap).unwrap();
    assert_eq!(recovered, order);
    // A function outside the span is not reproduced exactly (the floor is a truncation error).
    let outside = Mat::from_fn(mesh.n_vertices(), 1, |i, _| if i == 0 { 1.0 } else { 0.0 });
    let moved = fmap.transport(&s, &t, outside.as_ref()).unwrap();
    let want = pull_back(outside.as_ref(), &order).unwrap();
    assert!(max_abs_diff(&moved, &want) > 1e-3);
}

#[test]
fn landmarks_on_every_vertex_reproduce_the_ground_truth_map() {
    let mesh = bumpy_grid(12, 10, 4);
    let order = permutation(mesh.n_vertices(), 5);
    let target_mesh = permuted(&mesh, &order);
    let (s, t) = (spectrum(&mesh, 20), spectrum(&target_mesh, 20));
    let full = ground_truth_map(&s, &t, 15, 12, &order).unwrap();
    let target_idx: Vec<usize> = (0..order.len()).collect();
    let sparse = landmark_map(&s, &t, 15, 12, &order, &target_idx).unwrap();
    assert_eq!((sparse.k_target(), sparse.k_source()), (12, 15));
    assert!(max_abs_diff(&full.matrix().to_owned(), &sparse.matrix().to_owned()) < 1e-9);
    // Half the vertices still pin down the low-frequency block.
    let half: Vec<usize> = (0..order.len()).step_by(2).collect();
    let src: Vec<usize> = half.iter().map(|&j| order[j]).collect();
    let sub = landmark_map(&s, &t, 6, 6, &src, &half).unwrap();
    let block = full.matrix().submatrix(0, 0, 6, 6).to_owned();
    assert!(max_abs_diff(&sub.matrix().to_owned(), &block) < 0.05);
}

#[test]
fn projection_then_reconstruction_is_the_identity_on_the_span() {
    let mesh = bumpy_grid(10, 9, 6);
    let s = spectrum(&mesh, 12);
    let a = Mat::from_fn(12, 2, |i, j| (i + 2 * j) as f64 - 4.0);
    let g = reconstruct(&s, a.as_ref()).unwrap();
    let back = project(&s, 12, g.as_ref()).unwrap();
    assert!(max_abs_diff(&back, &a) < 1e-9);
}

#[test]
fn bad_inputs_give_named_errors() {
    let mesh = bumpy_grid(8, 7, 8);
    let other = bumpy_grid(9, 7, 9);
    let (s, t) = (spectrum(&mesh, 10), spectrum(&other, 10));
    let f = Mat::from_fn(mesh.n_vertices(), 4, |i, j| (i * (j + 1)) as f64);
    let ft = Mat::from_fn(other.n_vertices(), 4, |i, j| (i + j) as f64);
    let opts = FmapOptions::with_k(8);
    // Descriptors of the wrong shape (source descriptors given for the target).
    let e = FunctionalMap::fit(&s, &t, f.as_ref(), f.as_ref(), &opts).unwrap_err();
    assert!(matches!(e, FmapError::ShapeMismatch { .. }), "{e}");
    // Different descriptor counts.
    let e = FunctionalMap::fit(&s, &t, f.as_ref(), ft.subcols(0, 3), &opts).unwrap_err();
    assert!(matches!(e, FmapError::ShapeMismatch { .. }), "{e}");
    // No descriptors.
    let e = FunctionalMap::fit(&s, &t, f.subcols(0, 0), ft.subcols(0, 0), &opts).unwrap_err();
    assert_eq!(e, FmapError::NoDescriptors);
    // Basis larger than the spectrum.
    let e = FunctionalMap::fit(&s, &t, f.as_ref(), ft.as_ref(), &FmapOptions::with_k(11)).unwrap_err();
    assert!(matches!(e, FmapError::NotEnoughEigenpairs { requested: 11, available: 10, .. }), "{e}");
    // NaN in a descriptor.
    let mut bad = f.clone();
    bad[(3, 1)] = f64::NAN;
    let e = FunctionalMap::fit(&s, &t, bad.as_ref(), ft.as_ref(), &opts).unwrap_err();
    assert!(matches!(e, FmapError::NonFinite { .. }), "{e}");
    // Negative weight.
    let e = FunctionalMap::fit(&s, &t, f.as_ref(), ft.as_ref(), &FmapOptions { laplacian_weight: -1.0, ..opts })
        .unwrap_err();
    assert!(matches!(e, FmapError::BadParameter { name: "laplacian_weight", .. }), "{e}");
    // Correspondences: wrong length, index out of range, too few landmarks.
    let e = ground_truth_map(&s, &t, 5, 5, &[0, 1, 2]).unwrap_err();
    assert!(matches!(e, FmapError::ShapeMismatch { .. }), "{e}");
    let mut map = vec![0; other.n_vertices()];
    map[4] = mesh.n_vertices();
    let e = ground_truth_map(&s, &t, 5, 5, &map).unwrap_err();
    assert!(matches!(e, FmapError::IndexOutOfRange { index, .. } if index == mesh.n_vertices()), "{e}");
    let e = landmark_map(&s, &t, 5, 5, &[0, 1, 2], &[0, 1, 2]).unwrap_err();
    assert!(matches!(e, FmapError::TooFewLandmarks { pairs: 3, k: 5 }), "{e}");
    let e = pull_back(f.as_ref(), &[0, mesh.n_vertices()]).unwrap_err();
    assert!(matches!(e, FmapError::IndexOutOfRange { .. }), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    #[test]
    fn nearest_rows_matches_a_naive_search(seed in 0u64..10_000, n in 1usize..40, m in 1usize..300, d in 1usize..6) {
        let mut rng = Rng(seed);
        let q = Mat::from_fn(n, d, |_, _| rng.next());
        let p = Mat::from_fn(m, d, |_, _| rng.next());
        let got = nearest_rows(q.as_ref(), p.as_ref()).unwrap();
        for (r, &g) in got.iter().enumerate() {
            let dist = |i: usize| (0..d).map(|c| (q[(r, c)] - p[(i, c)]).powi(2)).sum::<f64>();
            let best = (0..m).map(dist).fold(f64::INFINITY, f64::min);
            prop_assert!(dist(g) <= best + 1e-12);
        }
    }

    /// The tree and the exhaustive search give the same index for every query,
    /// exact ties included, in any dimension: points on a curved sheet with
    /// duplicated rows and coarse (tie-prone) coordinates, queries on the sheet,
    /// at points and off it.
    #[test]
    fn every_search_gives_the_same_nearest_row(seed in 0u64..10_000, m in 1usize..400, d in 1usize..40, grid in 0usize..2) {
        let mut rng = Rng(seed);
        let quantise = |v: f64| if grid == 1 { (v * 8.0).round() / 8.0 } else { v };
        let uv: Vec<(f64, f64)> = (0..m).map(|_| (rng.next(), rng.next())).collect();
        let sheet = |u: f64, v: f64, c: usize| quantise(((c + 1) as f64 * u).sin() + (c as f64 * v).cos() / (1 + c) as f64);
        let mut p = Mat::from_fn(m, d, |i, c| sheet(uv[i].0, uv[i].1, c));
        for i in (0..m).step_by(7).skip(1) {
            for c in 0..d {
                p[(i, c)] = p[(i / 2, c)];
            }
        }
        let n = 60;
        let q = Mat::from_fn(n, d, |r, c| match r % 3 {
            0 => p[(r % m, c)],
            1 => sheet(rng.next(), rng.next(), c),
            _ => 3.0 * rng.next() - 1.0,
        });
        let tree = nearest_rows_by(q.as_ref(), p.as_ref(), NearestSearch::Tree).unwrap();
        let exhaustive = nearest_rows_by(q.as_ref(), p.as_ref(), NearestSearch::Exhaustive).unwrap();
        prop_assert_eq!(&tree, &exhaustive);
        prop_assert_eq!(&nearest_rows(q.as_ref(), p.as_ref()).unwrap(), &tree);
        for (r, &g) in tree.iter().enumerate() {
            // The plain loop of the contract: distances summed in coordinate order, ties to the smaller index.
            let dist = |i: usize| (0..d).fold(0.0, |s, c| s + (q[(r, c)] - p[(i, c)]).powi(2));
            let naive = (0..m).fold(0, |b, i| if dist(i) < dist(b) { i } else { b });
            prop_assert_eq!(g, naive, "query {}", r);
        }
    }
}

#[test]
fn descriptor_commutativity_joint_solve_agrees_with_the_row_solve_and_keeps_exact_maps() {
    let mesh = bumpy_grid(12, 10, 12);
    let order = permutation(mesh.n_vertices(), 3);
    let target_mesh = permuted(&mesh, &order);
    let (s, t) = (spectrum(&mesh, 30), spectrum(&target_mesh, 30));
    let k = 12;
    let times: Vec<f64> = (0..25).map(|i| 0.05 * 1.25f64.powi(i)).collect();
    let (f, ft) = (descriptors(&mesh, &s, &times), descriptors(&target_mesh, &t, &times));
    let rows_only = FmapOptions::with_k(k);
    let (c_rows, _) = FunctionalMap::fit(&s, &t, f.as_ref(), ft.as_ref(), &rows_only).unwrap();
    // A vanishing commutativity weight: the joint system reduces to the row systems.
    let tiny = FmapOptions { commutativity_weight: 1e-14, ..rows_only };
    let (c_tiny, _) = FunctionalMap::fit(&s, &t, f.as_ref(), ft.as_ref(), &tiny).unwrap();
    let dev = max_abs_diff(&c_rows.matrix().to_owned(), &c_tiny.matrix().to_owned());
    assert!(dev < 1e-8, "joint vs row solve differ by {dev}");
    // A real weight: the exact map (a permutation, so every operator commutes) is still found.
    let strong = FmapOptions { commutativity_weight: 1.0, commutativity_descriptors: 10, ..rows_only };
    let (c, _) = FunctionalMap::fit(&s, &t, f.as_ref(), ft.as_ref(), &strong).unwrap();
    let truth = ground_truth_map(&s, &t, k, k, &order).unwrap();
    let dev = max_abs_diff(&c.matrix().to_owned(), &truth.matrix().to_owned());
    assert!(dev < 1e-3, "C deviates from the true map by {dev}");
    // Too many unknowns for the dense joint system.
    let huge = FmapOptions { k_source: 65, k_target: 65, commutativity_weight: 1.0, ..rows_only };
    let big = spectrum(&mesh, 70);
    let e = FunctionalMap::fit(&big, &big, f.as_ref(), f.as_ref(), &huge).unwrap_err();
    assert!(matches!(e, FmapError::BadParameter { .. }), "{e}");
}
