//! The eigensolver against analytic spectra, the dense solver, invariances
//! and bad input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use faer::Mat;
use modlat_laplace::{
    DENSE_MAX_BYTES, EigsMethod, EigsOptions, LaplaceError, MassKind, Spectrum, SpectrumOptions, cotan_laplacian, eigs,
    eigs_observed, mass_matrix,
};
use modlat_mesh::TriMesh;
use modlat_mesh::primitives::{grid, icosphere};
use proptest::prelude::*;

fn lanczos() -> SpectrumOptions {
    SpectrumOptions { eigs: EigsOptions { method: EigsMethod::Lanczos, ..Default::default() }, ..Default::default() }
}

fn dense() -> SpectrumOptions {
    SpectrumOptions { eigs: EigsOptions { method: EigsMethod::Dense, ..Default::default() }, ..Default::default() }
}

fn with_mass(mut o: SpectrumOptions, mass: MassKind) -> SpectrumOptions {
    o.mass = mass;
    o
}

/// Groups sorted eigenvalues into clusters of relative width `tol`.
fn clusters(evals: &[f64], tol: f64) -> Vec<(f64, usize)> {
    let mut out: Vec<(f64, usize)> = Vec::new();
    for &e in evals {
        match out.last_mut() {
            Some((c, m)) if (e - *c).abs() <= tol * e.abs().max(1.0) => *m += 1,
            _ => out.push((e, 1)),
        }
    }
    out
}

#[test]
fn icosphere_spectrum_approaches_l_times_l_plus_1_with_multiplicity_2l_plus_1() {
    // Unit sphere: λ = l(l+1), multiplicity 2l+1. l = 0..5 fills the first 36 pairs.
    let k = 36;
    let mut previous_error = f64::INFINITY;
    for subdivisions in [2, 3, 4, 5] {
        let mesh = icosphere(subdivisions);
        let s = Spectrum::compute(&mesh, k, &lanczos()).unwrap();
        assert!(
            s.report.max_residual().unwrap() <= EigsOptions::default().tol,
            "residual {:?}",
            s.report.max_residual()
        );
        let mut worst = 0.0f64;
        let mut idx = 0;
        for l in 0..6usize {
            let exact = (l * (l + 1)) as f64;
            for _ in 0..(2 * l + 1) {
                let e = s.evals[idx];
                worst = worst.max(if l == 0 { e.abs() } else { (e - exact).abs() / exact });
                idx += 1;
            }
        }
        assert!(
            worst < previous_error,
            "subdivision {subdivisions}: error {worst} did not drop below {previous_error}"
        );
        previous_error = worst;
    }
    // The finest mesh is within 1% of the analytic spectrum.
    assert!(previous_error < 0.01, "relative error {previous_error}");
}

#[test]
fn lanczos_finds_every_copy_of_repeated_eigenvalues_like_the_dense_solver() {
    let mesh = icosphere(3); // 642 vertices: icosahedral symmetry gives multiplicities 1, 3, 4, 5
    let k = 49; // l = 0..6
    let a = Spectrum::compute(&mesh, k, &lanczos()).unwrap();
    let b = Spectrum::compute(&mesh, k, &dense()).unwrap();
    assert_eq!(a.report.method, EigsMethod::Lanczos);
    for (x, y) in a.evals.iter().zip(&b.evals) {
        assert!((x - y).abs() <= 1e-9 * y.abs().max(1.0), "lanczos {x} vs dense {y}");
    }
    let ca = clusters(&a.evals, 1e-6);
    let cb = clusters(&b.evals, 1e-6);
    assert_eq!(ca.iter().map(|c| c.1).collect::<Vec<_>>(), cb.iter().map(|c| c.1).collect::<Vec<_>>());
}

#[test]
fn lanczos_matches_dense_with_galerkin_and_voronoi_mass() {
    let mesh = bumpy(20);
    for kind in [MassKind::Galerkin, MassKind::Voronoi] {
        let a = Spectrum::compute(&mesh, 30, &with_mass(lanczos(), kind)).unwrap();
        let b = Spectrum::compute(&mesh, 30, &with_mass(dense(), kind)).unwrap();
        for (x, y) in a.evals.iter().zip(&b.evals) {
            assert!((x - y).abs() <= 1e-9 * y.abs().max(b.evals[1]), "{kind:?}: {x} vs {y}");
        }
        assert_m_orthonormal(&a);
    }
}

fn assert_m_orthonormal(s: &Spectrum) {
    let mphi = Mat::from_fn(s.evecs.nrows(), s.evecs.ncols(), |i, j| s.evecs[(i, j)]);
    let mut gram = Mat::<f64>::zeros(s.len(), s.len());
    let mass_phi: Vec<Vec<f64>> =
        (0..s.len()).map(|j| s.mass.apply(&(0..mphi.nrows()).map(|i| mphi[(i, j)]).collect::<Vec<_>>())).collect();
    for a in 0..s.len() {
        for b in 0..s.len() {
            gram[(a, b)] = (0..mphi.nrows()).map(|i| mphi[(i, a)] * mass_phi[b][i]).sum();
        }
    }
    for a in 0..s.len() {
        for b in 0..s.len() {
            let expected = if a == b { 1.0 } else { 0.0 };
            assert!((gram[(a, b)] - expected).abs() < 1e-9, "Φᵀ M Φ [{a},{b}] = {}", gram[(a, b)]);
        }
    }
}

#[test]
fn eigenvectors_are_m_orthonormal_and_eigenvalues_ascend() {
    let s = Spectrum::compute(&icosphere(3), 40, &lanczos()).unwrap();
    assert_m_orthonormal(&s);
    assert!(s.evals.windows(2).all(|w| w[0] <= w[1]));
}

#[test]
fn flat_square_has_the_neumann_spectrum() {
    // Unit square, free boundary: λ = π²(p² + q²), p, q ≥ 0.
    let mut exact: Vec<f64> =
        (0..6).flat_map(|p| (0..6).map(move |q| std::f64::consts::PI.powi(2) * (p * p + q * q) as f64)).collect();
    exact.sort_by(f64::total_cmp);
    let k = 12;
    let mut prev = f64::INFINITY;
    for n in [16, 32, 64] {
        let s = Spectrum::compute(&grid(n, n, 1.0, 1.0), k, &lanczos()).unwrap();
        let err = (1..k).map(|i| (s.evals[i] - exact[i]).abs() / exact[i]).fold(0.0, f64::max);
        assert!(err < prev * 0.5, "grid {n}: error {err}, previous {prev}");
        prev = err;
    }
    assert!(prev < 5e-3, "error on the 64 x 64 grid: {prev}");
}

#[test]
fn disconnected_mesh_has_one_zero_eigenvalue_per_component() {
    // Three unit spheres far apart: three zero eigenvalues, then 2 (×9).
    let parts: Vec<TriMesh> =
        (0..3).map(|c| icosphere(3).map_positions(|p| [p[0] + 5.0 * c as f64, p[1], p[2]]).unwrap()).collect();
    let mut positions = Vec::new();
    let mut faces = Vec::new();
    for part in &parts {
        let offset = positions.len();
        positions.extend_from_slice(part.positions());
        faces.extend(part.faces().iter().map(|f| f.map(|i| i + offset)));
    }
    let mesh = TriMesh::new(positions, faces).unwrap();
    let s = Spectrum::compute(&mesh, 12, &lanczos()).unwrap();
    assert_eq!(s.report.method, EigsMethod::Lanczos);
    let zeros = s.evals.iter().filter(|e| e.abs() < 1e-8).count();
    assert_eq!(zeros, 3, "eigenvalues {:?}", s.evals);
    for e in &s.evals[3..12] {
        assert!((e - 2.0).abs() < 0.05, "eigenvalues {:?}", s.evals);
    }
}

fn bumpy(n: usize) -> TriMesh {
    grid(n, n, 1.0, 1.0)
        .map_positions(|p| [p[0] + 0.02 * (7.0 * p[1]).sin(), p[1], 0.1 * (3.0 * p[0]).sin() * (2.0 * p[1]).cos()])
        .unwrap()
}

fn rotation(a: f64, b: f64, c: f64) -> [[f64; 3]; 3] {
    let (sa, ca, sb, cb, sc, cc) = (a.sin(), a.cos(), b.sin(), b.cos(), c.sin(), c.cos());
    let rz = [[ca, -sa, 0.0], [sa, ca, 0.0], [0.0, 0.0, 1.0]];
    let ry = [[cb, 0.0, sb], [0.0, 1.0, 0.0], [-sb, 0.0, cb]];
    let rx = [[1.0, 0.0, 0.0], [0.0, cc, -sc], [0.0, sc, cc]];
    let mul = |x: [[f64; 3]; 3], y: [[f64; 3]; 3]| {
        let mut r = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = (0..3).map(|k| x[i][k] * y[k][j]).sum();
            }
        }
        r
    };
    mul(rz, mul(ry, rx))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]

    #[test]
    fn spectrum_is_invariant_under_rigid_motion_and_scales_as_one_over_s_squared(
        a in -3.2f64..3.2, b in -3.2f64..3.2, c in -3.2f64..3.2,
        t in prop::array::uniform3(-10.0f64..10.0), scale in 0.1f64..10.0,
    ) {
        let mesh = bumpy(12);
        let r = rotation(a, b, c);
        let moved = mesh
            .map_positions(|p| {
                let q: [f64; 3] = std::array::from_fn(|i| (0..3).map(|j| r[i][j] * p[j]).sum::<f64>() + t[i]);
                q
            })
            .unwrap();
        let scaled = mesh.map_positions(|p| p.map(|x| x * scale)).unwrap();
        let k = 20;
        let s0 = Spectrum::compute(&mesh, k, &lanczos()).unwrap();
        let s1 = Spectrum::compute(&moved, k, &lanczos()).unwrap();
        let s2 = Spectrum::compute(&scaled, k, &lanczos()).unwrap();
        for i in 1..k {
            prop_assert!((s0.evals[i] - s1.evals[i]).abs() <= 1e-9 * s0.evals[i]);
            prop_assert!((s0.evals[i] - s2.evals[i] * scale * scale).abs() <= 1e-9 * s0.evals[i]);
        }
    }

    #[test]
    fn spectrum_is_invariant_under_vertex_permutation(seed in 0u64..1000) {
        let mesh = bumpy(12);
        let n = mesh.n_vertices();
        // Fisher–Yates with a small LCG.
        let mut order: Vec<usize> = (0..n).collect();
        let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        for i in (1..n).rev() {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            order.swap(i, (state >> 33) as usize % (i + 1));
        }
        let permuted = mesh.permute_vertices(&order).unwrap();
        let k = 15;
        let s0 = Spectrum::compute(&mesh, k, &lanczos()).unwrap();
        let s1 = Spectrum::compute(&permuted, k, &lanczos()).unwrap();
        for i in 1..k {
            prop_assert!((s0.evals[i] - s1.evals[i]).abs() <= 1e-9 * s0.evals[i]);
        }
        // Simple eigenvalues: the eigenvector is permuted (signs are fixed canonically).
        for j in 1..4 {
            if (s0.evals[j + 1] - s0.evals[j]) > 1e-3 * s0.evals[j] && (s0.evals[j] - s0.evals[j - 1]) > 1e-3 * s0.evals[j] {
                for (new, &old) in order.iter().enumerate() {
                    prop_assert!((s1.evecs[(new, j)] - s0.evecs[(old, j)]).abs() < 1e-7);
                }
            }
        }
    }
}

#[test]
fn the_solver_is_deterministic() {
    let mesh = bumpy(25);
    let a = Spectrum::compute(&mesh, 20, &lanczos()).unwrap();
    let b = Spectrum::compute(&mesh, 20, &lanczos()).unwrap();
    assert_eq!(a.evals, b.evals);
    assert_eq!(a.evecs, b.evecs);
}

#[test]
fn the_solver_gives_the_same_bits_on_one_two_and_three_threads() {
    // Large enough for every split of the block products and solves to
    // happen (icosphere, 2562 vertices, k = 40: basis products of ≥ 2^19
    // multiply-adds); each thread count twice, all against one thread.
    let mesh = icosphere(4);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| Spectrum::compute(&mesh, 40, &lanczos()).unwrap())
    };
    let one = run(1);
    let bits = |s: &Spectrum| -> Vec<u64> {
        s.evals.iter().chain((0..s.evecs.ncols()).flat_map(|j| s.evecs.col_as_slice(j))).map(|v| v.to_bits()).collect()
    };
    for threads in [1, 2, 2, 3] {
        assert!(bits(&run(threads)) == bits(&one), "{threads} threads changed the result");
    }
}

#[test]
fn bad_requests_are_errors() {
    let mesh = bumpy(5);
    let l = cotan_laplacian(&mesh).unwrap();
    let m = mass_matrix(&mesh, MassKind::Barycentric).unwrap();
    let n = mesh.n_vertices();
    assert_eq!(eigs(&l, &m, 0, &EigsOptions::default()).unwrap_err(), LaplaceError::NoEigenpairs);
    assert_eq!(
        eigs(&l, &m, n + 1, &EigsOptions::default()).unwrap_err(),
        LaplaceError::TooManyEigenpairs { k: n + 1, n }
    );
    let other = mass_matrix(&bumpy(6), MassKind::Barycentric).unwrap();
    assert!(matches!(eigs(&l, &other, 3, &EigsOptions::default()), Err(LaplaceError::ShapeMismatch { .. })));
    // The shift below the spectrum must be below it; the interior fraction positive.
    let big = bumpy(40);
    let lb = cotan_laplacian(&big).unwrap();
    let mb = mass_matrix(&big, MassKind::Barycentric).unwrap();
    for bad in [
        EigsOptions { method: EigsMethod::Lanczos, shift: 1e6, interior_shift: None, ..Default::default() },
        EigsOptions { method: EigsMethod::Lanczos, shift: f64::NAN, ..Default::default() },
        EigsOptions { method: EigsMethod::Lanczos, interior_shift: Some(-0.5), ..Default::default() },
        EigsOptions { method: EigsMethod::Lanczos, interior_shift: Some(f64::NAN), ..Default::default() },
    ] {
        assert!(matches!(eigs(&lb, &mb, 5, &bad), Err(LaplaceError::InvalidOption { .. })), "{bad:?}");
    }
}

#[test]
fn interior_shift_gives_the_smallest_pairs() {
    // A 40 x 40 bumpy grid (1681 vertices, free boundary: Weyl's area term
    // overestimates λ_k, so the first σ is lowered by the inertia count), 30
    // pairs: the shift below the spectrum and interior shifts with 45 % and
    // 50 % of the wanted eigenvalues below σ return the same eigenvalues.
    let mesh = bumpy(40);
    let l = cotan_laplacian(&mesh).unwrap();
    let m = mass_matrix(&mesh, MassKind::Barycentric).unwrap();
    let k = 30;
    let lanczos =
        |interior| EigsOptions { method: EigsMethod::Lanczos, interior_shift: interior, ..Default::default() };
    let (below, _, rb) = eigs(&l, &m, k, &lanczos(None)).unwrap();
    assert!(rb.sigma < 0.0 && rb.below_sigma.is_none() && !rb.interior_fallback);
    let scale = below[k - 1];
    for fraction in [0.45, 0.5] {
        let (inside, _, ri) = eigs(&l, &m, k, &lanczos(Some(fraction))).unwrap();
        assert!(ri.sigma > 0.0 && !ri.interior_fallback, "{ri:?}");
        let counted = ri.below_sigma.unwrap();
        assert!(counted >= 1 && 2 * counted <= k, "eigenvalues below σ: {counted}");
        assert_eq!(inside.iter().filter(|&&e| e < ri.sigma).count(), counted);
        for j in 0..k {
            assert!((inside[j] - below[j]).abs() <= 1e-9 * scale, "pair {j}: {} vs {}", inside[j], below[j]);
        }
        assert!(inside.windows(2).all(|w| w[0] <= w[1]), "ascending");
    }
    let bad = lanczos(Some(0.6));
    assert!(matches!(eigs(&l, &m, k, &bad), Err(LaplaceError::InvalidOption { .. })));
}

/// The real-data directory ([`modlat_io::data_for_test`]): `None` (the skip recorded) if
/// absent; a panic if absent while `MODLAT_REQUIRE_DATA` is set.
fn data_dir() -> Option<PathBuf> {
    // MODLAT_REQUIRE_DATA is set: a missing data directory fails the test.
    modlat_io::data_for_test().unwrap_or_else(|e| panic!("{e}"))
}

fn read_off(path: &std::path::Path) -> TriMesh {
    // A minimal reader for the plain OFF files of ../shared/data (the io crate is tested on its own).
    let text = std::fs::read_to_string(path).unwrap();
    let mut it = text.split_whitespace().skip(1);
    let mut next = || it.next().unwrap();
    let nv: usize = next().parse().unwrap();
    let nf: usize = next().parse().unwrap();
    next();
    let positions = (0..nv).map(|_| [0; 3].map(|_| next().parse::<f64>().unwrap())).collect();
    let faces = (0..nf)
        .map(|_| {
            next();
            [0; 3].map(|_| next().parse::<usize>().unwrap())
        })
        .collect();
    TriMesh::new(positions, faces).unwrap()
}

#[test]
fn real_mesh_cat0_k100_meets_the_residual_target() {
    let Some(dir) = data_dir() else { return };
    let mesh = read_off(&dir.join("tosca_hires/cat0.off"));
    let s = Spectrum::compute(&mesh, 100, &SpectrumOptions::default()).unwrap();
    assert_eq!(s.report.method, EigsMethod::Lanczos);
    assert!(s.report.max_residual().unwrap() <= 1e-8, "max residual {:?}", s.report.max_residual());
    assert!(s.evals[0].abs() < 1e-10 * s.evals[99]);
    assert!(s.evals[1] > 0.0);
    assert_m_orthonormal(&s.truncated(20));
}

#[test]
fn two_poses_of_a_tosca_shape_have_close_spectra() {
    // Near-isometric poses: the low spectrum agrees to a few percent.
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures");
    let a = Spectrum::compute(&read_off(&root.join("wolf0.off")), 30, &SpectrumOptions::default()).unwrap();
    let b = Spectrum::compute(&read_off(&root.join("wolf1.off")), 30, &SpectrumOptions::default()).unwrap();
    let worst = (1..30).map(|i| (a.evals[i] - b.evals[i]).abs() / a.evals[i]).fold(0.0, f64::max);
    assert!(worst < 0.1, "largest relative difference {worst}");
}

#[test]
fn more_components_than_the_block_size_still_give_every_zero_eigenvalue() {
    let count = 30;
    let mut positions = Vec::new();
    let mut faces = Vec::new();
    for c in 0..count {
        let part = icosphere(2).map_positions(|p| [p[0] + 3.0 * c as f64, p[1], p[2]]).unwrap();
        let offset = positions.len();
        positions.extend_from_slice(part.positions());
        faces.extend(part.faces().iter().map(|f| f.map(|i| i + offset)));
    }
    let mesh = TriMesh::new(positions, faces).unwrap();
    let s = Spectrum::compute(&mesh, count + 4, &lanczos()).unwrap();
    let zeros = s.evals.iter().filter(|e| e.abs() < 1e-8).count();
    assert_eq!(zeros, count, "eigenvalues {:?}", s.evals);
}

#[test]
fn a_large_k_on_a_big_mesh_is_refused_not_solved_densely() {
    // Icosphere(5): 10,242 vertices, a dense |V| x |V| matrix of 800 MiB. k > |V|/4
    // used to fall back to the dense solver (minutes, several GiB); it is refused at once.
    let mesh = icosphere(5);
    let n = mesh.n_vertices();
    assert_eq!(n, 10_242);
    let l = cotan_laplacian(&mesh).unwrap();
    let m = mass_matrix(&mesh, MassKind::Barycentric).unwrap();
    let t = std::time::Instant::now();
    let expected = LaplaceError::DenseTooLarge { k: 3000, n, matrix_bytes: 8 * n * n, limit_bytes: DENSE_MAX_BYTES };
    assert_eq!(eigs(&l, &m, 3000, &EigsOptions::default()).unwrap_err(), expected);
    let text = expected.to_string();
    for needle in ["k = 3000", "|V| = 10242", "800 MiB", "256 MiB", "k <= 2560"] {
        assert!(text.contains(needle), "{text:?} lacks {needle:?}");
    }
    // Asking for the dense solver explicitly on this mesh is refused the same way.
    let dense = EigsOptions { method: EigsMethod::Dense, ..Default::default() };
    assert!(matches!(eigs(&l, &m, 5, &dense), Err(LaplaceError::DenseTooLarge { k: 5, n: 10_242, .. })));
    assert!(t.elapsed().as_secs_f64() < 5.0, "refusing must not attempt the solve");
    // Small meshes keep the dense path for k > |V|/4 (642 vertices, 3.1 MiB per matrix) ...
    let small = icosphere(3);
    let (ls, ms) = (cotan_laplacian(&small).unwrap(), mass_matrix(&small, MassKind::Barycentric).unwrap());
    let (evals, _, report) = eigs(&ls, &ms, 200, &EigsOptions::default()).unwrap();
    assert_eq!(report.method, EigsMethod::Dense);
    assert!(evals[0].abs() < 1e-8 && (evals[1] - 2.0).abs() < 0.05, "{:?}", &evals[..4]);
    // ... unless the limit is lowered below one of its matrices.
    let tight = EigsOptions { dense_max_bytes: 8 * 642 * 642 - 1, ..Default::default() };
    assert!(matches!(
        eigs(&ls, &ms, 200, &tight),
        Err(LaplaceError::DenseTooLarge { k: 200, n: 642, matrix_bytes, limit_bytes }) if matrix_bytes == 8 * 642 * 642 && limit_bytes + 1 == matrix_bytes
    ));
}

#[test]
fn k_equal_to_the_vertex_count_is_an_error() {
    // k = |V| is refused by the Lanczos solver (it used to fall back to the
    // dense one silently); the full spectrum stays available from the dense
    // solver on small meshes, and k > |V| is always an error.
    let mesh = bumpy(5);
    let n = mesh.n_vertices();
    let l = cotan_laplacian(&mesh).unwrap();
    let m = mass_matrix(&mesh, MassKind::Barycentric).unwrap();
    let lanczos = EigsOptions { method: EigsMethod::Lanczos, ..Default::default() };
    let e = eigs(&l, &m, n, &lanczos).unwrap_err();
    assert_eq!(e, LaplaceError::TooManyEigenpairs { k: n, n });
    assert!(e.to_string().contains("k must be below |V|"), "{e}");
    assert_eq!(
        eigs(&l, &m, n + 1, &EigsOptions::default()).unwrap_err(),
        LaplaceError::TooManyEigenpairs { k: n + 1, n }
    );
    let dense = EigsOptions { method: EigsMethod::Dense, ..Default::default() };
    assert_eq!(eigs(&l, &m, n, &dense).unwrap().0.len(), n);
    assert_eq!(eigs(&l, &m, n, &EigsOptions::default()).unwrap().2.method, EigsMethod::Dense);
    // On a mesh too large for the dense solver, k = |V| is a clear error too.
    let big = icosphere(5);
    let (lb, mb) = (cotan_laplacian(&big).unwrap(), mass_matrix(&big, MassKind::Barycentric).unwrap());
    let nb = big.n_vertices();
    assert!(
        matches!(eigs(&lb, &mb, nb, &EigsOptions::default()), Err(LaplaceError::DenseTooLarge { k, n, .. }) if k == nb && n == nb)
    );
    assert_eq!(eigs(&lb, &mb, nb, &lanczos).unwrap_err(), LaplaceError::TooManyEigenpairs { k: nb, n: nb });
}

#[test]
fn eigensolve_progress_goes_to_the_observer_not_the_environment() {
    use std::sync::Mutex;
    let mesh = bumpy(25);
    let l = cotan_laplacian(&mesh).unwrap();
    let m = mass_matrix(&mesh, MassKind::Barycentric).unwrap();
    let k = 20;
    type Event = (String, u64, Option<u64>, String);
    let events: Mutex<Vec<Event>> = Mutex::new(Vec::new());
    let record = |p: &modlat_observe::Progress<'_>| {
        events.lock().unwrap().push((p.task.to_string(), p.done, p.total, p.detail.to_string()));
    };
    let options = EigsOptions { method: EigsMethod::Lanczos, ..Default::default() };
    let (evals, evecs, _) = eigs_observed(&l, &m, k, &options, &record).unwrap();
    let seen = events.into_inner().unwrap();
    assert!(seen.len() >= 2, "{seen:?}");
    assert!(
        seen.iter().all(|(task, done, total, _)| task == "eigensolve" && *done <= k as u64 && *total == Some(k as u64))
    );
    let last = seen.last().unwrap();
    assert_eq!(last.1, k as u64);
    assert!(last.3.contains("solve"), "the last event carries the profile: {:?}", last.3);
    // Observing changes nothing: the same bits as the plain call.
    let (plain_evals, plain_evecs, _) = eigs(&l, &m, k, &options).unwrap();
    assert_eq!(evals, plain_evals);
    assert_eq!(evecs, plain_evecs);
    // The dense solver reports once, done = k.
    let count = std::sync::atomic::AtomicUsize::new(0);
    let dense = EigsOptions { method: EigsMethod::Dense, ..Default::default() };
    let counter = |p: &modlat_observe::Progress<'_>| {
        assert_eq!((p.task, p.done, p.total, p.detail), ("eigensolve", 5, Some(5), "dense"));
        count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    };
    eigs_observed(&l, &m, 5, &dense, &counter).unwrap();
    assert_eq!(count.into_inner(), 1);
}
