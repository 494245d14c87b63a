//! HKS, WKS and SI-HKS against analytic values and independent formulas.
#![allow(clippy::unwrap_used)]

mod common;

use std::f64::consts::PI;

use common::{bumpy_sphere, icosphere};
use faer::Mat;
use modlat_descriptors::{Descriptor, DescriptorInput, Hks, SiHks, Wks};
use modlat_laplace::{EigsMethod, EigsOptions, MassKind, Spectrum, SpectrumOptions};

fn dense_spectrum(mesh: &modlat_mesh::TriMesh, k: usize) -> Spectrum {
    dense_spectrum_with(mesh, k, MassKind::Barycentric)
}

fn dense_spectrum_with(mesh: &modlat_mesh::TriMesh, k: usize, mass: MassKind) -> Spectrum {
    let options = SpectrumOptions { mass, eigs: EigsOptions { method: EigsMethod::Dense, ..Default::default() } };
    Spectrum::compute(mesh, k, &options).unwrap()
}

/// Continuous unit-sphere HKS: Σ_l (2l+1)/(4π) exp(−l(l+1)t) for l < l_max.
fn sphere_hks(t: f64, l_max: usize) -> f64 {
    (0..l_max).map(|l| (2 * l + 1) as f64 / (4.0 * PI) * (-((l * (l + 1)) as f64) * t).exp()).sum()
}

fn max_relative_spread(col: faer::ColRef<'_, f64>) -> (f64, f64) {
    let mean = col.iter().sum::<f64>() / col.nrows() as f64;
    let spread = col.iter().fold(0.0_f64, |m, v| m.max((v - mean).abs())) / mean;
    (mean, spread)
}

#[test]
fn hks_is_constant_on_a_sphere_and_matches_the_spherical_harmonics_sum() {
    // 49 = 1 + 3 + … + 13 pairs: complete eigenspaces l = 0..6. The mixed
    // Voronoi mass: with the barycentric one the valence-5 vertices of the
    // icosphere stand out by ~2% at t = 0.1 (measured), with Voronoi by 0.5%.
    let mesh = icosphere(3, 1.0);
    let spectrum = dense_spectrum_with(&mesh, 49, MassKind::Voronoi);
    let times = [0.1, 0.3, 1.0, 3.0];
    let hks = Hks { times: times.to_vec(), scaled: false };
    let d = hks.compute(&DescriptorInput::new().with_spectrum(&spectrum)).unwrap();
    for (j, &t) in times.iter().enumerate() {
        let (mean, spread) = max_relative_spread(d.values.col(j));
        let truth = sphere_hks(t, 7);
        println!("t = {t}: mean {mean:.6}, truth {truth:.6}, spread {spread:.2e}");
        assert!(spread < 6e-3, "HKS not constant at t = {t}: relative spread {spread:e}");
        // Discretisation error of the 642-vertex sphere (eigenvalues, and an
        // area 0.5% below 4π): measured 2.7% at t = 0.1, 1.1% at t = 0.3.
        let tol = if t < 0.3 { 4e-2 } else { 2e-2 };
        assert!((mean - truth).abs() / truth < tol, "t = {t}: {mean} vs {truth}");
    }
    // Decay: HKS decreases in t towards 1 / area.
    for j in 1..times.len() {
        assert!(d.values[(0, j)] < d.values[(0, j - 1)]);
    }
    let area = spectrum.mass.total_area();
    let last = d.values[(0, times.len() - 1)];
    assert!((last - 1.0 / area).abs() / last < 1e-6 + (-2.0 * 3.0_f64 * 0.97).exp() * 4.0);
}

/// Mean HKS over the vertices of an icosphere at `level`, full spectrum.
fn mean_full_hks(level: usize, times: &[f64]) -> Vec<f64> {
    let mesh = icosphere(level, 1.0);
    let n = mesh.n_vertices();
    let spectrum = dense_spectrum(&mesh, n);
    let d =
        Hks { times: times.to_vec(), scaled: false }.compute(&DescriptorInput::new().with_spectrum(&spectrum)).unwrap();
    (0..times.len()).map(|j| d.values.col(j).iter().sum::<f64>() / n as f64).collect()
}

#[test]
fn small_time_hks_approaches_the_heat_kernel_asymptotics() {
    // Unit sphere (K = 1): HKS(t) = 1/(4πt) + K/(12π) + t/(60π) + O(t²). The
    // full discrete spectrum is used, so truncation plays no part; what is
    // left is the discretisation error, which must shrink like h².
    let times = [0.1, 0.2];
    let coarse = mean_full_hks(3, &times);
    let fine = mean_full_hks(4, &times);
    for (j, &t) in times.iter().enumerate() {
        let leading = 1.0 / (4.0 * PI * t);
        let asymptotic = leading + 1.0 / (12.0 * PI) + t / (60.0 * PI);
        let err = |v: f64| (v - asymptotic).abs() / asymptotic;
        let err_leading = (fine[j] - leading).abs() / leading;
        println!(
            "t = {t}: level 3 {:.5} (rel err {:.2e}), level 4 {:.5} (rel err {:.2e}), asymptotic {asymptotic:.5}, \
             leading term alone off by {err_leading:.2e}",
            coarse[j],
            err(coarse[j]),
            fine[j],
            err(fine[j])
        );
        assert!(err(fine[j]) < 1e-2, "t = {t}: relative error {:e}", err(fine[j]));
        assert!(err(fine[j]) < err(coarse[j]) / 2.5, "no O(h^2) convergence at t = {t}");
        assert!(err(fine[j]) < err_leading / 3.0, "the curvature term must improve the match");
    }
}

#[test]
fn spectral_families_equal_a_per_vertex_loop_and_integrate_as_documented() {
    let mesh = bumpy_sphere(2, 0.2, 7);
    let spectrum = dense_spectrum(&mesh, 30);
    let input = DescriptorInput::new().with_spectrum(&spectrum);
    let (l, phi) = (&spectrum.evals, &spectrum.evecs);
    let n = mesh.n_vertices();
    let times = vec![0.02, 0.2, 2.0];
    let (energies, sigma) = Wks::default_energies(&spectrum, 6).unwrap();
    let hks = Hks { times: times.clone(), scaled: false }.compute(&input).unwrap();
    let hks_scaled = Hks { times: times.clone(), scaled: true }.compute(&input).unwrap();
    let wks = Wks { energies: energies.clone(), sigma }.compute(&input).unwrap();
    let mass = &spectrum.mass.diagonal;
    for (j, &t) in times.iter().enumerate() {
        let trace: f64 = l.iter().map(|&v| (-v.max(0.0) * t).exp()).sum();
        for x in 0..n {
            let direct: f64 = (0..l.len()).map(|k| (-l[k].max(0.0) * t).exp() * phi[(x, k)].powi(2)).sum();
            assert!((hks.values[(x, j)] - direct).abs() <= 1e-12 * direct);
        }
        // ∫ HKS(·, t) dA = Σ_k exp(−λ_k t) (M-orthonormality), ∫ scaled HKS = 1.
        let integral: f64 = (0..n).map(|x| mass[x] * hks.values[(x, j)]).sum();
        let integral_scaled: f64 = (0..n).map(|x| mass[x] * hks_scaled.values[(x, j)]).sum();
        assert!((integral - trace).abs() < 1e-9 * trace);
        assert!((integral_scaled - 1.0).abs() < 1e-9);
    }
    for (j, &e) in energies.iter().enumerate() {
        let c: Vec<f64> = (1..l.len()).map(|k| (-(e - l[k].ln()).powi(2) / (2.0 * sigma * sigma)).exp()).collect();
        let total: f64 = c.iter().sum();
        for x in 0..n {
            let direct: f64 = (1..l.len()).map(|k| c[k - 1] * phi[(x, k)].powi(2)).sum::<f64>() / total;
            assert!((wks.values[(x, j)] - direct).abs() <= 1e-12 * direct);
        }
        // Each band integrates to 1 (documented normalisation).
        let integral: f64 = (0..n).map(|x| mass[x] * wks.values[(x, j)]).sum();
        assert!((integral - 1.0).abs() < 1e-9, "band {j}: {integral}");
    }
    // The variance rule: σ = 7 × the log-energy step, margins of 2σ.
    let step = energies[1] - energies[0];
    assert!((sigma - 7.0 * step).abs() < 1e-12);
    assert!((energies[0] - 2.0 * sigma - l[1].ln()).abs() < 1e-12);
    assert!((energies[5] + 2.0 * sigma - l[29].ln()).abs() < 1e-12);
}

#[test]
fn sihks_is_invariant_to_scaling_the_shape() {
    let mesh = bumpy_sphere(2, 0.2, 3);
    let big = mesh.map_positions(|p| p.map(|c| 3.0 * c)).unwrap();
    let s1 = dense_spectrum(&mesh, 40);
    let s2 = dense_spectrum(&big, 40);
    let compute = |s: &Spectrum| {
        let times = SiHks::default_times(s, 16).unwrap();
        SiHks { times, n_freq: 8 }.compute(&DescriptorInput::new().with_spectrum(s)).unwrap()
    };
    let (a, b) = (compute(&s1), compute(&s2));
    let diff = (&a.values - &b.values).norm_max() / a.values.norm_max();
    println!("SI-HKS relative change under 3x scaling: {diff:.2e}");
    assert!(diff < 1e-8);
    // HKS itself is not scale invariant at fixed times.
    let times = vec![0.1, 1.0];
    let h1 = Hks { times: times.clone(), scaled: false }.compute(&DescriptorInput::new().with_spectrum(&s1)).unwrap();
    let h2 = Hks { times, scaled: false }.compute(&DescriptorInput::new().with_spectrum(&s2)).unwrap();
    assert!((&h1.values - &h2.values).norm_max() > 1e-2 * h1.values.norm_max());
    let _ = Mat::<f64>::zeros(0, 0);
}

#[test]
fn missing_inputs_and_bad_parameters_are_named() {
    let mesh = icosphere(1, 1.0);
    let spectrum = dense_spectrum(&mesh, 10);
    let err = Hks { times: vec![1.0], scaled: false }.compute(&DescriptorInput::new().with_mesh(&mesh)).unwrap_err();
    assert!(err.to_string().contains("hks needs a spectrum"), "{err}");
    let err =
        Hks { times: vec![-1.0], scaled: false }.compute(&DescriptorInput::new().with_spectrum(&spectrum)).unwrap_err();
    assert!(err.to_string().contains("> 0"), "{err}");
    let err = Wks { energies: vec![100.0], sigma: 0.01 }
        .compute(&DescriptorInput::new().with_spectrum(&spectrum))
        .unwrap_err();
    assert!(err.to_string().contains("too far"), "{err}");
    let err = SiHks { times: vec![0.1, 0.2, 0.4], n_freq: 5 }
        .compute(&DescriptorInput::new().with_spectrum(&spectrum))
        .unwrap_err();
    assert!(err.to_string().contains("frequencies need"), "{err}");
    let err =
        SiHks { times: vec![0.1], n_freq: 1 }.compute(&DescriptorInput::new().with_spectrum(&spectrum)).unwrap_err();
    assert!(err.to_string().contains("frequencies need"), "{err}");
    let other = icosphere(2, 1.0);
    let err = DescriptorInput::new().with_mesh(&other).with_spectrum(&spectrum).n_vertices().unwrap_err();
    assert!(err.to_string().contains("vertices"), "{err}");
}
