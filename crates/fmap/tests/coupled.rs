//! The coupled and adjoint-regularised fits on analytic cases: the masked
//! Sylvester solver against the dense Kronecker system, exact recovery of a
//! known orthogonal map, the alternation's monotone energy, the adjoint fit's
//! stationarity and its difference from the one-sided fit on a non-orthogonal
//! map, and the pipeline recovering a known vertex permutation of the wolf.

#![allow(clippy::unwrap_used)] // tests: a panic is the failure report

use std::path::Path;

use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef};
use modlat_fmap::{
    AdjointOptions, CoupledOptions, FmapError, FunctionalMap, LaplacianMask, PipelineFit, PipelineOptions,
    ZoomOutOptions, adjoint_coefficients, coupled_coefficients, point_map_between, solve_sylvester_masked,
};
use modlat_laplace::{Spectrum, SpectrumOptions};

/// Deterministic pseudo-random numbers in [-1, 1).
fn noise(seed: u64, r: usize, c: usize) -> Mat<f64> {
    let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    Mat::from_fn(r, c, |_, _| {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    })
}

/// An orthogonal k × k matrix (Q of a QR factorisation of noise).
fn orthogonal(seed: u64, k: usize) -> Mat<f64> {
    noise(seed, k, k).qr().compute_Q()
}

fn diff(x: MatRef<'_, f64>, y: MatRef<'_, f64>) -> f64 {
    (x.to_owned() - y).norm_l2()
}

/// A mask like the Laplacian's: zero on the diagonal, growing off it.
fn mask(r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |i, j| (i as f64 - j as f64).powi(2) / (r * c) as f64)
}

#[test]
fn the_masked_sylvester_solver_matches_the_dense_kronecker_system() {
    let (r, c) = (5, 4);
    let gp = noise(1, c, c);
    let gq = noise(2, r, r);
    let p = &gp * gp.transpose();
    let q = &gq * gq.transpose();
    let v = Mat::from_fn(r, c, |i, j| ((i * 7 + j * 3) % 5) as f64 * 0.3);
    let rhs = noise(3, r, c);
    // vec(X P + Q X + V∘X) = (Pᵀ ⊗ I + I ⊗ Q + diag(vec V)) vec(X), column-major.
    let n = r * c;
    let dense = Mat::from_fn(n, n, |a, b| {
        let (i, j, ip, jp) = (a % r, a / r, b % r, b / r);
        let mut s = 0.0;
        if i == ip {
            s += p[(jp, j)];
        }
        if j == jp {
            s += q[(i, ip)];
        }
        if a == b {
            s += v[(i, j)];
        }
        s
    });
    let want = dense.partial_piv_lu().solve(Mat::from_fn(n, 1, |a, _| rhs[(a % r, a / r)]));
    let (got, report) = solve_sylvester_masked(p.as_ref(), q.as_ref(), v.as_ref(), rhs.as_ref(), None).unwrap();
    // The report is the iteration's: converged, to the tolerance, in at most n + a few steps.
    assert!(report.converged && report.residual <= 1e-11, "{report:?}");
    assert!(report.iterations >= 1 && report.iterations <= n + 5, "{report:?}");
    // With Q diagonal the block preconditioner is exact: one step.
    let qd = Mat::from_fn(r, r, |i, j| if i == j { q[(i, i)] } else { 0.0 });
    let (_, one) = solve_sylvester_masked(p.as_ref(), qd.as_ref(), v.as_ref(), rhs.as_ref(), None).unwrap();
    assert!(one.converged && one.iterations == 1, "{one:?}");
    // An operator that is not positive definite is a numerical failure, named as such.
    let neg = -1.0 * &p;
    let e = solve_sylvester_masked(neg.as_ref(), qd.as_ref(), Mat::zeros(r, c).as_ref(), rhs.as_ref(), None);
    assert!(matches!(e, Err(FmapError::Numerical { .. })), "{e:?}");
    for a in 0..n {
        assert!(
            (got[(a % r, a / r)] - want[(a, 0)]).abs() < 1e-9,
            "entry {a}: {} vs {}",
            got[(a % r, a / r)],
            want[(a, 0)]
        );
    }
}

#[test]
fn both_fits_recover_an_exact_orthogonal_map() {
    let (k, q) = (8, 20);
    let a = noise(4, k, q);
    let truth = orthogonal(5, k);
    let b = &truth * &a;
    let zero = Mat::<f64>::zeros(k, k);
    let coupled = CoupledOptions { laplacian: 0.0, ..CoupledOptions::default() };
    let (c, d, report) = coupled_coefficients(a.as_ref(), b.as_ref(), zero.as_ref(), &coupled).unwrap();
    assert!(diff(c.as_ref(), truth.as_ref()) < 1e-8, "C off by {}", diff(c.as_ref(), truth.as_ref()));
    assert!(diff(d.as_ref(), truth.transpose()) < 1e-8, "D off by {}", diff(d.as_ref(), truth.transpose()));
    assert!(report.inverse_residual < 1e-8 && report.energies.iter().all(|e| *e < 1e-12), "{report:?}");
    let adjoint = AdjointOptions { laplacian: 0.0, ..AdjointOptions::default() };
    let (c, _) = adjoint_coefficients(a.as_ref(), b.as_ref(), zero.as_ref(), &adjoint).unwrap();
    assert!(diff(c.as_ref(), truth.as_ref()) < 1e-8, "adjoint C off by {}", diff(c.as_ref(), truth.as_ref()));
}

#[test]
fn the_coupled_alternation_lowers_the_energy_and_tightens_the_inverse() {
    // Few, noisy descriptors: the uncoupled fits are not each other's inverse.
    let (k, q) = (10, 6);
    let a = noise(6, k, q);
    let b = &orthogonal(7, k) * &a + 0.3 * noise(8, k, q);
    let w = mask(k, k);
    let options = CoupledOptions { coupling: 1.0, iterations: 50, tolerance: 0.0, ..CoupledOptions::default() };
    let (_, _, report) = coupled_coefficients(a.as_ref(), b.as_ref(), w.as_ref(), &options).unwrap();
    let e = &report.energies;
    assert!(e.len() > 2, "{e:?}");
    for pair in e.windows(2) {
        assert!(pair[1] <= pair[0] * (1.0 + 1e-10), "energy rose: {e:?}");
    }
    assert!(e[e.len() - 1] < 0.9 * e[0], "the coupling did not lower the energy: {e:?}");
    let uncoupled = CoupledOptions { coupling: 0.0, ..options };
    let (_, _, free) = coupled_coefficients(a.as_ref(), b.as_ref(), w.as_ref(), &uncoupled).unwrap();
    assert!(
        report.inverse_residual < 0.5 * free.inverse_residual,
        "coupled ‖CD − I‖ {} against uncoupled {}",
        report.inverse_residual,
        free.inverse_residual
    );
}

#[test]
fn the_adjoint_fit_is_stationary_and_differs_from_the_one_sided_fit_on_a_shear() {
    let (k, q) = (6, 15);
    let a = noise(9, k, q);
    // An invertible, far from orthogonal map: the one-sided fit finds it
    // exactly, the adjoint term pulls C towards orthogonality.
    let g = Mat::from_fn(k, k, |i, j| {
        if i == j {
            1.0
        } else if j == i + 1 {
            0.8
        } else {
            0.0
        }
    });
    let b = &g * &a;
    let w = mask(k, k);
    let one_sided = AdjointOptions { adjoint: 0.0, laplacian: 0.0, ..AdjointOptions::default() };
    let (c0, _) = adjoint_coefficients(a.as_ref(), b.as_ref(), w.as_ref(), &one_sided).unwrap();
    assert!(diff(c0.as_ref(), g.as_ref()) < 1e-8, "one-sided fit off by {}", diff(c0.as_ref(), g.as_ref()));
    let options = AdjointOptions { laplacian: 0.1, ..AdjointOptions::default() };
    let (c, solve) = adjoint_coefficients(a.as_ref(), b.as_ref(), w.as_ref(), &options).unwrap();
    assert!(solve.converged && solve.residual <= 1e-11, "{solve:?}");
    assert!(diff(c.as_ref(), g.as_ref()) > 1e-2, "the adjoint term changed nothing");
    // Finite differences of the energy of the module docs vanish at C.
    let m = k as f64;
    let (ta, tb) = (a.squared_norm_l2() / m, b.squared_norm_l2() / m);
    let tl = m * w.col_iter().map(|c| c.iter().sum::<f64>()).sum::<f64>() / (k * k) as f64;
    let total = options.descriptor + options.adjoint + options.laplacian;
    let energy = |x: &Mat<f64>| {
        let mut lap = 0.0;
        for j in 0..k {
            for i in 0..k {
                lap += w[(i, j)] * x[(i, j)].powi(2);
            }
        }
        0.5 * (options.descriptor / total / ta * (x * &a - &b).squared_norm_l2()
            + options.adjoint / total / tb * (x.transpose() * &b - &a).squared_norm_l2()
            + options.laplacian / total / tl * lap)
    };
    let h = 1e-6;
    let e0 = energy(&c);
    for (i, j) in [(0, 0), (1, 2), (5, 3), (2, 4)] {
        let mut plus = c.clone();
        plus[(i, j)] += h;
        let mut minus = c.clone();
        minus[(i, j)] -= h;
        let grad = (energy(&plus) - energy(&minus)) / (2.0 * h);
        assert!(grad.abs() < 1e-6 * e0.max(1.0), "∂E/∂C[{i},{j}] = {grad}");
        assert!(energy(&plus) >= e0 && energy(&minus) >= e0);
    }
}

#[test]
fn the_coupled_fit_is_a_stationary_point_of_a_dense_reference_energy() {
    // The energy of the module docs written out entry by entry (no P, Q, V, no Sylvester form),
    // its gradient by central differences in every entry of C and of D: both vanish at the
    // coupled fit's result, which is what alternating exact minimisation converges to.
    let (k, q) = (5, 12);
    let a = noise(11, k, q);
    let b = &orthogonal(12, k) * &a + 0.4 * noise(13, k, q);
    let w = mask(k, k);
    let options = CoupledOptions { coupling: 1.0, iterations: 400, tolerance: 0.0, ..CoupledOptions::default() };
    let (c, d, report) = coupled_coefficients(a.as_ref(), b.as_ref(), w.as_ref(), &options).unwrap();
    assert!(report.solves.iter().all(|s| s.converged && s.residual <= 1e-11), "{:?}", report.solves);
    assert_eq!(report.solves.len(), 2 * report.energies.len());
    let m = k as f64;
    let (ta, tb) = (a.squared_norm_l2() / m, b.squared_norm_l2() / m);
    let tl = m * w.col_iter().map(|c| c.iter().sum::<f64>()).sum::<f64>() / (k * k) as f64;
    let total = options.descriptor + options.laplacian + options.coupling;
    let (wa, wb, wl, wc) = (
        options.descriptor / total / ta,
        options.descriptor / total / tb,
        options.laplacian / total / tl,
        options.coupling / total,
    );
    let energy = |c: &Mat<f64>, d: &Mat<f64>| {
        let mut e = 0.0;
        for col in 0..q {
            for i in 0..k {
                let (mut ca, mut db) = (-b[(i, col)], -a[(i, col)]);
                for j in 0..k {
                    ca += c[(i, j)] * a[(j, col)];
                    db += d[(i, j)] * b[(j, col)];
                }
                e += wa * ca * ca + wb * db * db;
            }
        }
        for i in 0..k {
            for j in 0..k {
                e += wl * (w[(i, j)] * c[(i, j)].powi(2) + w[(j, i)] * d[(i, j)].powi(2));
                let (mut cd, mut dc) = (if i == j { -1.0 } else { 0.0 }, if i == j { -1.0 } else { 0.0 });
                for l in 0..k {
                    cd += c[(i, l)] * d[(l, j)];
                    dc += d[(i, l)] * c[(l, j)];
                }
                e += wc * (cd * cd + dc * dc);
            }
        }
        0.5 * e
    };
    let e0 = energy(&c, &d);
    assert!(
        (e0 - report.energies[report.energies.len() - 1]).abs() <= 1e-12 * e0.max(1.0),
        "energy {e0} vs {report:?}"
    );
    let h = 1e-6;
    for which in 0..2 {
        for i in 0..k {
            for j in 0..k {
                let (mut cp, mut cm, mut dp, mut dm) = (c.clone(), c.clone(), d.clone(), d.clone());
                if which == 0 {
                    cp[(i, j)] += h;
                    cm[(i, j)] -= h;
                } else {
                    dp[(i, j)] += h;
                    dm[(i, j)] -= h;
                }
                let grad = (energy(&cp, &dp) - energy(&cm, &dm)) / (2.0 * h);
                assert!(
                    grad.abs() < 1e-6,
                    "∂E/∂{}[{i},{j}] = {grad} after {} alternations, energies {:?}",
                    ["C", "D"][which],
                    report.energies.len(),
                    &report.energies[report.energies.len().saturating_sub(3)..]
                );
            }
        }
    }
}

#[test]
fn weights_that_cannot_be_solved_are_refused() {
    let a = noise(10, 4, 6);
    let w = mask(4, 4);
    let bad = CoupledOptions { coupling: f64::NAN, ..CoupledOptions::default() };
    assert!(coupled_coefficients(a.as_ref(), a.as_ref(), w.as_ref(), &bad).is_err());
    let zero = AdjointOptions { descriptor: 0.0, adjoint: 0.0, laplacian: 0.0, ..AdjointOptions::default() };
    assert!(adjoint_coefficients(a.as_ref(), a.as_ref(), w.as_ref(), &zero).is_err());
    let gamma = CoupledOptions { mask: LaplacianMask::Resolvent { gamma: 0.0 }, ..CoupledOptions::default() };
    let mesh = modlat_io::read_mesh(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/wolf0.off")).unwrap();
    let s = Spectrum::compute(&mesh, 6, &SpectrumOptions::default()).unwrap();
    let f = Mat::from_fn(mesh.n_vertices(), 2, |i, j| mesh.positions()[i][j]);
    assert!(FunctionalMap::fit_coupled(&s, &s, f.as_ref(), f.as_ref(), &gamma).is_err());
}

#[test]
fn the_pipeline_with_either_fit_recovers_a_known_permutation() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/wolf0.off");
    let mesh = modlat_io::read_mesh(&path).unwrap();
    let n = mesh.n_vertices();
    let order: Vec<usize> = (0..n).map(|i| (i * 2861 + 17) % n).collect();
    let copy = mesh.permute_vertices(&order).unwrap();
    let s = Spectrum::compute(&mesh, 40, &SpectrumOptions::default()).unwrap();
    let t = Spectrum::compute(&copy, 40, &SpectrumOptions::default()).unwrap();
    for fit in [
        PipelineFit::Coupled(CoupledOptions { k_source: 20, k_target: 20, ..CoupledOptions::default() }),
        PipelineFit::Adjoint(AdjointOptions { k_source: 20, k_target: 20, ..AdjointOptions::default() }),
    ] {
        let options = PipelineOptions {
            descriptors: 50,
            fit,
            zoomout: Some(ZoomOutOptions { k_start: 20, k_end: 40, step: 5 }),
            ..PipelineOptions::default()
        };
        let (map, report) = point_map_between((&copy, &t), (&mesh, &s), &options).unwrap();
        let agree = |m: &[usize]| m.iter().zip(&order).filter(|(a, b)| a == b).count() as f64 / n as f64;
        let (before, after) = (agree(report.initial.images()), agree(map.images()));
        assert!(before > 0.5 && after > 0.99, "{fit:?}: fit {before}, ZoomOut {after}");
        if let PipelineFit::Coupled(_) = fit {
            let r = report.coupled.unwrap();
            assert!(r.energies.windows(2).all(|p| p[1] <= p[0] * (1.0 + 1e-10)), "{:?}", r.energies);
        }
    }
}
