//! Curvature against analytic values (sphere, cylinder), Gauss–Bonnet, and
#![allow(clippy::unwrap_used)]
//! the heat solver against the spectral filter it must equal.

mod common;

use common::{bumpy_sphere, cylinder, icosphere};
use faer::Mat;
use modlat_descriptors::{
    Descriptor, DescriptorInput, FaceLabels, GaussCurvature, Indicator, MeanCurvature, Operators, gaussian_curvature,
    mean_curvature,
};
use modlat_laplace::{EigsMethod, EigsOptions, MassKind, Spectrum, SpectrumOptions};
use modlat_mesh::TriMesh;

fn curvatures(mesh: &TriMesh, kind: MassKind) -> (Vec<f64>, Vec<f64>, Operators) {
    let ops = Operators::new(mesh, kind).unwrap();
    let h = mean_curvature(mesh, &ops.stiffness, &ops.mass).unwrap();
    let k = gaussian_curvature(mesh, &ops.mass).unwrap();
    (h, k, ops)
}

#[test]
fn sphere_mean_curvature_is_one_over_r_and_converges() {
    let radius = 2.5;
    let mut previous = f64::INFINITY;
    // (Level 1 is exact by symmetry, so the sequence starts at level 2.)
    for level in 2..=5 {
        let mesh = icosphere(level, radius);
        let (h, _, _) = curvatures(&mesh, MassKind::Voronoi);
        let max_err = h.iter().map(|v| (v * radius - 1.0).abs()).fold(0.0, f64::max);
        println!("level {level} ({} vertices): max |H R - 1| = {max_err:.3e}", mesh.n_vertices());
        // O(h²): the error falls by ~4 per halving of h (measured 4.0).
        assert!(max_err < previous / 3.0, "no O(h^2) convergence at level {level}");
        previous = max_err;
    }
    assert!(previous < 1e-5);
    // Inward-facing normals flip the sign.
    let (p, f) = icosphere(2, radius).into_parts();
    let flipped = TriMesh::new(p, f.into_iter().map(|[a, b, c]| [a, c, b]).collect()).unwrap();
    let (h, _, _) = curvatures(&flipped, MassKind::Voronoi);
    assert!(h.iter().all(|&v| v < 0.0));
}

#[test]
fn cylinder_mean_curvature_is_one_over_2r_away_from_the_rims_and_converges() {
    let (radius, height) = (1.5, 4.0);
    let mut previous = f64::INFINITY;
    for around in [12, 24, 48, 96] {
        let dz = 2.0 * std::f64::consts::PI * radius / around as f64 * 3f64.sqrt() / 2.0;
        let rings = (height / dz).round() as usize + 1;
        let mesh = cylinder(around, rings, radius, height);
        let (h, _, _) = curvatures(&mesh, MassKind::Voronoi);
        let interior: Vec<f64> = (0..mesh.n_vertices())
            .filter(|&i| (0.25 * height..=0.75 * height).contains(&mesh.positions()[i][2]))
            .map(|i| h[i])
            .collect();
        let max_err = interior.iter().map(|v| (2.0 * radius * v - 1.0).abs()).fold(0.0, f64::max);
        println!("{around} around, {rings} rings: max |2 R H - 1| in the middle half = {max_err:.3e}");
        // O(h²): measured a factor ~4 per doubling of the resolution.
        assert!(max_err < previous / 3.0, "no O(h^2) convergence at {around} around");
        previous = max_err;
    }
    assert!(previous < 2e-4);
}

#[test]
fn gaussian_curvature_satisfies_gauss_bonnet() {
    for (mesh, chi) in [(icosphere(3, 1.7), 2.0), (bumpy_sphere(2, 0.3, 11), 2.0), (cylinder(20, 9, 1.0, 2.0), 0.0)] {
        for kind in [MassKind::Barycentric, MassKind::Voronoi] {
            let (_, k, ops) = curvatures(&mesh, kind);
            let total: f64 = k.iter().zip(&ops.mass.diagonal).map(|(k, m)| k * m).sum();
            assert!((total - 2.0 * std::f64::consts::PI * chi).abs() < 1e-9, "{total} vs 2π·{chi}");
        }
    }
    // And pointwise on a sphere, 1/R² on average.
    let (_, k, ops) = curvatures(&icosphere(4, 2.0), MassKind::Voronoi);
    let mean: f64 = k.iter().zip(&ops.mass.diagonal).map(|(k, m)| k * m).sum::<f64>() / ops.mass.total_area();
    assert!((mean * 4.0 - 1.0).abs() < 1e-2);
}

#[test]
fn heat_solver_equals_the_spectral_filter() {
    // (M + tL)⁻¹ M f = Σ_k φ_k (φ_kᵀ M f) / (1 + t λ_k) over the full spectrum.
    let mesh = bumpy_sphere(2, 0.2, 5);
    let n = mesh.n_vertices();
    for kind in [MassKind::Barycentric, MassKind::Galerkin] {
        let options =
            SpectrumOptions { mass: kind, eigs: EigsOptions { method: EigsMethod::Dense, ..Default::default() } };
        let spectrum = Spectrum::compute(&mesh, n, &options).unwrap();
        let ops = Operators::with_mass(&mesh, spectrum.mass.clone()).unwrap();
        let f = Mat::from_fn(n, 2, |i, j| mesh.positions()[i][j] + (i % 7) as f64 * 0.1);
        let mf = {
            let m = spectrum.mass.matrix.as_ref();
            let mut out = Mat::<f64>::zeros(n, 2);
            for c in 0..2 {
                for j in 0..n {
                    for (i, v) in m.row_idx_of_col(j).zip(m.val_of_col(j)) {
                        out[(i, c)] += v * f[(j, c)];
                    }
                }
            }
            out
        };
        for t in [0.0, 0.01, 0.3] {
            let u = ops.heat.diffuse(f.as_ref(), t).unwrap();
            let coef = spectrum.evecs.transpose() * &mf;
            let scaled = Mat::from_fn(n, 2, |k, c| coef[(k, c)] / (1.0 + t * spectrum.evals[k].max(0.0)));
            let expected = &spectrum.evecs * &scaled;
            let err = (&u - &expected).norm_max() / expected.norm_max();
            assert!(err < 1e-8, "{kind:?}, t = {t}: relative error {err:e}");
        }
    }
}

#[test]
fn multiscale_curvature_columns_and_soft_regions() {
    let radius = 2.0;
    let mesh = icosphere(3, radius);
    let ops = Operators::new(&mesh, MassKind::Voronoi).unwrap();
    let input = DescriptorInput::new().with_mesh(&mesh).with_operators(&ops);
    let times = vec![0.0, 0.01, 0.1, 1.0];
    let d = MeanCurvature { times: times.clone() }.compute(&input).unwrap();
    assert_eq!(d.names()[2], "curv[t=0.1]");
    // Diffusion preserves ∫ f dA (1ᵀ M (M + tL)⁻¹ M f = 1ᵀ M f since L 1 = 0)
    // and flattens the (nearly constant) curvature further.
    let mass = &ops.mass.diagonal;
    let integral = |j: usize| (0..mesh.n_vertices()).map(|i| mass[i] * d.values[(i, j)]).sum::<f64>();
    let spread = |j: usize| d.values.col(j).iter().fold(0.0_f64, |m, v| m.max((v * radius - 1.0).abs()));
    for j in 1..times.len() {
        assert!((integral(j) - integral(0)).abs() < 1e-10 * integral(0).abs());
        assert!(spread(j) <= spread(j - 1) + 1e-15);
    }
    let g = GaussCurvature { times: vec![0.5] }.compute(&input).unwrap();
    assert_eq!(g.columns[0].family, "gauss");
    // Curvature needs operators; the message says so.
    let err = MeanCurvature { times: vec![0.1] }.compute(&DescriptorInput::new().with_mesh(&mesh)).unwrap_err();
    assert!(err.to_string().contains("operators"), "{err}");

    // Face labels: upper / lower hemisphere.
    let labels: Vec<usize> =
        (0..mesh.n_faces()).map(|f| usize::from(mesh.corners(f).iter().map(|p| p[2]).sum::<f64>() > 0.0) * 3).collect();
    for smooth in [None, Some(0.05)] {
        let r = FaceLabels { labels: labels.clone(), smooth }.compute(&input).unwrap();
        assert_eq!(r.names(), ["region[label=0]", "region[label=3]"]);
        for i in 0..mesh.n_vertices() {
            let s = r.values[(i, 0)] + r.values[(i, 1)];
            assert!((s - 1.0).abs() < 1e-10, "soft labels must sum to 1, got {s}");
            let z = mesh.positions()[i][2];
            if smooth.is_none() && z.abs() > 0.5 {
                assert_eq!(r.values[(i, usize::from(z > 0.0))], 1.0);
            }
        }
    }
    let ind = Indicator { name: "pole".into(), vertices: vec![0, 1], smooth: None }.compute(&input).unwrap();
    assert_eq!(ind.values.col(0).iter().sum::<f64>(), 2.0);
    let err = Indicator { name: "bad".into(), vertices: vec![100_000], smooth: None }.compute(&input).unwrap_err();
    assert!(err.to_string().contains("vertex index 100000"), "{err}");
}

#[test]
fn descriptor_families_report_progress_to_the_observer() {
    use std::sync::Mutex;
    let mesh = icosphere(2, 1.0);
    let spectrum = Spectrum::compute(&mesh, 20, &SpectrumOptions::default()).unwrap();
    let ops = Operators::with_mass(&mesh, spectrum.mass.clone()).unwrap();
    let input = DescriptorInput::new().with_mesh(&mesh).with_spectrum(&spectrum).with_operators(&ops);
    let spec =
        modlat_descriptors::DescriptorSpec::parse("hks:3,wks:2,curv:2@t=[0.01,0.1],gauss:2@t=[0.01,0.1]").unwrap();
    let seen: Mutex<Vec<(u64, Option<u64>, String)>> = Mutex::new(Vec::new());
    let record = |p: &modlat_observe::Progress<'_>| {
        assert_eq!(p.task, "descriptors");
        seen.lock().unwrap().push((p.done, p.total, p.detail.to_string()));
    };
    let (observed, _) = spec.compute_observed(&input, &record).unwrap();
    let mut seen = seen.into_inner().unwrap();
    // One event per family, counting 1..=4 in completion order, naming the family.
    assert_eq!(seen.iter().map(|e| e.0).collect::<Vec<_>>(), vec![1, 2, 3, 4]);
    assert!(seen.iter().all(|e| e.1 == Some(4)));
    seen.sort_by(|a, b| a.2.cmp(&b.2));
    assert_eq!(seen.iter().map(|e| e.2.as_str()).collect::<Vec<_>>(), ["curv", "gauss", "hks", "wks"]);
    // Observing changes nothing.
    let (plain, _) = spec.compute(&input).unwrap();
    assert_eq!(observed.values, plain.values);
    assert_eq!(observed.columns, plain.columns);
}

#[test]
fn the_heat_solver_refuses_a_bad_time_and_solves_on_the_shared_pencil() {
    // The heat step on the laplace crate's pencil: (M + tL) u = M f holds to rounding.
    let mesh = bumpy_sphere(2, 0.2, 3);
    let ops = Operators::new(&mesh, MassKind::Galerkin).unwrap();
    let n = mesh.n_vertices();
    let f = Mat::from_fn(n, 1, |i, _| mesh.positions()[i][2]);
    let t = 0.05;
    let u = ops.heat.diffuse(f.as_ref(), t).unwrap();
    let lhs = {
        let mut out = Mat::<f64>::zeros(n, 1);
        for (mat, scale) in [(&ops.mass.matrix, 1.0), (&ops.stiffness, t)] {
            let m = mat.as_ref();
            for j in 0..n {
                for (i, v) in m.row_idx_of_col(j).zip(m.val_of_col(j)) {
                    out[(i, 0)] += scale * v * u[(j, 0)];
                }
            }
        }
        out
    };
    let mut mf = Mat::<f64>::zeros(n, 1);
    let m = ops.mass.matrix.as_ref();
    for j in 0..n {
        for (i, v) in m.row_idx_of_col(j).zip(m.val_of_col(j)) {
            mf[(i, 0)] += v * f[(j, 0)];
        }
    }
    assert!((&lhs - &mf).norm_max() < 1e-12 * mf.norm_max().max(1.0), "{:e}", (&lhs - &mf).norm_max());
    assert!(ops.heat.diffuse(f.as_ref(), -1.0).is_err());
    assert!(ops.heat.diffuse(f.as_ref(), f64::NAN).is_err());
}

/// The heat solver before it moved onto the laplace pencil, verbatim in its
/// numerics (union pattern by triplets, AMD, forced supernodal, numeric LLᵀ
/// of `M + tL`, one solve): the shared-pencil solver must return the same bits.
fn heat_as_before(ops: &Operators, f: faer::MatRef<'_, f64>, t: f64) -> Mat<f64> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::sparse::linalg::SupernodalThreshold;
    use faer::sparse::linalg::cholesky::{CholeskySymbolicParams, SymmetricOrdering, factorize_symbolic_cholesky};
    use faer::sparse::{SparseColMat, SparseColMatRef, Triplet};
    use faer::{Conj, Par, Side};
    let n = ops.stiffness.nrows();
    let mut entries: Vec<(usize, usize, f64, f64)> = Vec::new();
    for (matrix, is_l) in [(ops.stiffness.as_ref(), true), (ops.mass.matrix.as_ref(), false)] {
        for j in 0..n {
            for (i, &v) in matrix.row_idx_of_col(j).zip(matrix.val_of_col(j)) {
                entries.push(if is_l { (i, j, v, 0.0) } else { (i, j, 0.0, v) });
            }
        }
    }
    let assemble = |pick: fn(&(usize, usize, f64, f64)) -> f64| {
        let triplets: Vec<Triplet<usize, usize, f64>> =
            entries.iter().map(|e| Triplet::new(e.0, e.1, pick(e))).collect();
        SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets).unwrap()
    };
    let (l, m) = (assemble(|e| e.2), assemble(|e| e.3));
    let pattern = l.symbolic().to_owned().unwrap();
    let params = CholeskySymbolicParams {
        supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
        ..Default::default()
    };
    let symbolic = factorize_symbolic_cholesky(pattern.as_ref(), Side::Lower, SymmetricOrdering::Amd, params).unwrap();
    let values: Vec<f64> = m.val().iter().zip(l.val()).map(|(m, l)| m + t * l).collect();
    let a = SparseColMatRef::new(pattern.as_ref(), &values);
    let mut factor = vec![0.0; symbolic.len_val()];
    let mut buffer = MemBuffer::new(symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()));
    let llt = symbolic
        .factorize_numeric_llt(
            &mut factor,
            a,
            Side::Lower,
            Default::default(),
            Par::Seq,
            MemStack::new(&mut buffer),
            Default::default(),
        )
        .unwrap();
    let mut u = Mat::<f64>::zeros(n, f.ncols());
    let mm = ops.mass.matrix.as_ref();
    for c in 0..f.ncols() {
        for j in 0..n {
            for (i, v) in mm.row_idx_of_col(j).zip(mm.val_of_col(j)) {
                u[(i, c)] += v * f[(j, c)];
            }
        }
    }
    if ops.mass.is_lumped() {
        u = Mat::from_fn(n, f.ncols(), |i, c| ops.mass.diagonal[i] * f[(i, c)]);
    }
    let mut buffer = MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(u.ncols(), Par::Seq));
    llt.solve_in_place_with_conj(Conj::No, u.as_mut(), Par::Seq, MemStack::new(&mut buffer));
    u
}

#[test]
fn the_heat_solver_on_the_shared_pencil_gives_the_same_bits_as_its_own_copy_did() {
    // A bumpy sphere, and a flat grid whose right angles give exactly zero
    // cotangent weights (zero entries of L, where the sign of zero matters).
    for mesh in [bumpy_sphere(2, 0.2, 7), modlat_mesh::primitives::grid(6, 5, 1.0, 1.0)] {
        let n = mesh.n_vertices();
        let f = Mat::from_fn(n, 2, |i, j| {
            mesh.positions()[i][j] + (i % 5) as f64 * 0.3 - if i % 3 == 0 { 0.0 } else { 0.4 }
        });
        for kind in [MassKind::Barycentric, MassKind::Galerkin] {
            let ops = Operators::new(&mesh, kind).unwrap();
            for t in [0.0, 1e-3, 0.05, 2.0] {
                let new = ops.heat.diffuse(f.as_ref(), t).unwrap();
                let old = heat_as_before(&ops, f.as_ref(), t);
                for c in 0..2 {
                    for i in 0..n {
                        assert_eq!(new[(i, c)].to_bits(), old[(i, c)].to_bits(), "{kind:?} t = {t}: ({i}, {c})");
                    }
                }
            }
        }
    }
}

#[test]
fn many_times_through_shared_factorisations_equal_one_solve_per_time() {
    // diffuse_many groups the times and serves each group from one
    // factorisation (shifted Lanczos); every column must equal the direct
    // solve of (M + tL) u = M f at that time. The wolf fixture with the
    // default curvature scales (50 times over [h², A/64]) and mean / Gaussian
    // curvature as inputs (rough functions, the hard case for Krylov), plus
    // t = 0, a lone time far above the rest, and both mass kinds.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/wolf0.off");
    let mesh = modlat_io::read_mesh(&path).unwrap();
    let n = mesh.n_vertices();
    for kind in [MassKind::Barycentric, MassKind::Galerkin] {
        let ops = Operators::new(&mesh, kind).unwrap();
        let h = modlat_descriptors::mean_curvature(&mesh, &ops.stiffness, &ops.mass).unwrap();
        let lumped = Operators::new(&mesh, MassKind::Barycentric).unwrap();
        let g = modlat_descriptors::gaussian_curvature(&mesh, &lumped.mass).unwrap();
        let f = Mat::from_fn(n, 2, |i, j| if j == 0 { h[i] } else { g[i] });
        let mut times = modlat_descriptors::default_curvature_times(&mesh, "curv", 50).unwrap();
        let lone = 1e4 * times[49];
        times.extend([0.0, lone]);
        let many = ops.heat.diffuse_many(f.as_ref(), &times).unwrap();
        assert_eq!(many.len(), times.len());
        let mut worst = 0.0_f64;
        for (u, &t) in many.iter().zip(&times) {
            let direct = ops.heat.diffuse(f.as_ref(), t).unwrap();
            for c in 0..2 {
                let scale = direct.col(c).iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                let diff = (0..n).fold(0.0_f64, |m, i| m.max((u[(i, c)] - direct[(i, c)]).abs()));
                worst = worst.max(diff / scale);
            }
        }
        eprintln!("{kind:?}: largest relative difference to the direct solves {worst:e}");
        assert!(worst < 1e-10, "{kind:?}: largest relative difference {worst:e}");
        // t = 0 is the input itself.
        assert_eq!(many[50], f);
    }
}
