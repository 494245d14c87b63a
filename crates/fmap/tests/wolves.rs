//! Functional maps on the fixture wolves (TOSCA wolf0 → wolf1, 4344 vertices,
//! shared connectivity, so the identity is the ground truth).

#![allow(clippy::unwrap_used)] // tests: a panic is the failure report

use std::path::Path;

use faer::Mat;
use modlat_descriptors::DescriptorSpec;
use modlat_fmap::{FmapOptions, FunctionalMap, ground_truth_map, point_map};
use modlat_laplace::{Spectrum, SpectrumOptions};
use modlat_mesh::TriMesh;

fn load(name: &str) -> (TriMesh, Spectrum) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(name);
    let mesh = modlat_io::read_mesh(&path).unwrap();
    let spectrum = Spectrum::compute(&mesh, 60, &SpectrumOptions::default()).unwrap();
    (mesh, spectrum)
}

/// Mean Euclidean distance between the matched vertex and the true one, relative to sqrt(area).
fn mean_point_error(mesh: &TriMesh, map: &[usize]) -> f64 {
    let p = mesh.positions();
    let total: f64 = map.iter().enumerate().map(|(j, &i)| modlat_mesh::norm(modlat_mesh::sub(p[i], p[j]))).sum();
    total / map.len() as f64 / mesh.total_area().sqrt()
}

#[test]
fn descriptor_fmap_between_wolf_poses_is_close_to_the_ground_truth() {
    let (m0, s0) = load("wolf0.off");
    let (_m1, s1) = load("wolf1.off");
    let k = 30;
    let identity: Vec<usize> = (0..m0.n_vertices()).collect();
    let truth = ground_truth_map(&s0, &s1, k, k, &identity).unwrap();
    // Near-isometric poses: the true map is nearly orthogonal on the low frequencies.
    let c = truth.matrix();
    let low = c.submatrix(0, 0, 10, 10).to_owned();
    let gram = low.transpose() * &low;
    let dev = (&gram - Mat::<f64>::identity(10, 10)).norm_max();
    assert!(dev < 0.1, "CᵀC deviates from I by {dev}");
    // A map fitted from HKS + WKS alone.
    let spec: DescriptorSpec = "hks:40,wks:40".parse().unwrap();
    let input = |s| modlat_descriptors::DescriptorInput::new().with_spectrum(s);
    let resolved = spec.resolve(&input(&s0)).unwrap();
    let f0 = resolved.compute(&input(&s0)).unwrap().normalized_min_max().unwrap();
    let f1 = resolved.compute(&input(&s1)).unwrap().normalized_min_max().unwrap();
    let (fmap, _) =
        FunctionalMap::fit(&s0, &s1, f0.values.as_ref(), f1.values.as_ref(), &FmapOptions::with_k(k)).unwrap();
    // Close to the true C (relative Frobenius distance), far closer than the zero map.
    let rel = (fmap.matrix() - truth.matrix()).norm_l2() / truth.matrix().norm_l2();
    assert!(rel < 0.7, "fitted C is {rel} away from the true C (relative)");
    // Point maps: the true C gives small errors; the fitted one is far better than chance.
    let from_truth = mean_point_error(&m0, &point_map(&s0, &s1, &truth).unwrap());
    let from_fit = mean_point_error(&m0, &point_map(&s0, &s1, &fmap).unwrap());
    let shifted: Vec<usize> = (0..m0.n_vertices()).map(|j| (j * 7919 + 13) % m0.n_vertices()).collect();
    let chance = mean_point_error(&m0, &shifted);
    assert!(from_truth < 0.05, "ground-truth C: mean point error {from_truth}");
    assert!(from_fit < 0.1 && from_fit < 0.3 * chance, "fitted C: {from_fit} vs chance {chance}");
    // The Laplacian term matters: a much weaker weight overfits the descriptors.
    let weak = FmapOptions { laplacian_weight: 1e-3, ..FmapOptions::with_k(k) };
    let (loose, _) = FunctionalMap::fit(&s0, &s1, f0.values.as_ref(), f1.values.as_ref(), &weak).unwrap();
    let loose_rel = (loose.matrix() - truth.matrix()).norm_l2() / truth.matrix().norm_l2();
    assert!(loose_rel > rel, "μ = 1e-3 gives {loose_rel}, the default {rel}");
}

/// The Laplacian-weight sweep that docs/experiments.md quotes: mean point-map
/// error (in % of √area) of the map fitted from HKS + WKS at k = 30, for
/// μ = 1e-3, 1e-2, 0.1, 1, 10.
#[test]
fn laplacian_weight_sweep_matches_the_documented_point_map_errors() {
    let (m0, s0) = load("wolf0.off");
    let (_m1, s1) = load("wolf1.off");
    let k = 30;
    let spec: DescriptorSpec = "hks:40,wks:40".parse().unwrap();
    let input = |s| modlat_descriptors::DescriptorInput::new().with_spectrum(s);
    let resolved = spec.resolve(&input(&s0)).unwrap();
    let f0 = resolved.compute(&input(&s0)).unwrap().normalized_min_max().unwrap();
    let f1 = resolved.compute(&input(&s1)).unwrap().normalized_min_max().unwrap();
    let errors: Vec<f64> = [1e-3, 1e-2, 0.1, 1.0, 10.0]
        .iter()
        .map(|&mu| {
            let options = FmapOptions { laplacian_weight: mu, ..FmapOptions::with_k(k) };
            let (fmap, _) = FunctionalMap::fit(&s0, &s1, f0.values.as_ref(), f1.values.as_ref(), &options).unwrap();
            100.0 * mean_point_error(&m0, &point_map(&s0, &s1, &fmap).unwrap())
        })
        .collect();
    eprintln!("mean point error (% of sqrt(area)) for mu = 1e-3 .. 10: {errors:?}");
    // docs/experiments.md: 51 / 49 / 42 / 4.4 / 4.9 %.
    for (got, want) in errors.iter().zip([51.0, 49.0, 42.0, 4.4, 4.9]) {
        assert!((got - want).abs() <= 0.05 * want + 0.1, "sweep {errors:?}: {got} vs the documented {want}");
    }
}
