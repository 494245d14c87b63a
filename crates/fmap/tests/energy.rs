//! The exact energy solve, the orientation operators and the whole pipeline on
//! analytic cases: the fixture wolf (TOSCA wolf0) against a copy with
//! permuted vertices (the answer is the permutation), against its mirror
//! image (orientation operators change sign), and the pointwise identity
//! `⟨n × ∇f, ∇f⟩ = 0`.

#![allow(clippy::unwrap_used)] // tests: a panic is the failure report

use std::path::Path;

use faer::Mat;
use modlat_fmap::{
    FmapEnergy, FmapError, FunctionalMap, LaplacianMask, OrientationOperators, PipelineOptions, ZoomOutOptions,
    laplacian_mask, orientation_operators, point_map_between, wks_unit,
};
use modlat_laplace::{Spectrum, SpectrumOptions};
use modlat_mesh::TriMesh;

fn wolf() -> TriMesh {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/wolf0.off");
    modlat_io::read_mesh(&path).unwrap()
}

fn agreement(got: &[usize], want: &[usize]) -> f64 {
    got.iter().zip(want).filter(|(a, b)| a == b).count() as f64 / want.len() as f64
}

/// The wolf and a copy whose vertex i is vertex `order[i]` of the original.
fn permuted() -> (TriMesh, TriMesh, Vec<usize>) {
    let mesh = wolf();
    let n = mesh.n_vertices();
    let order: Vec<usize> = (0..n).map(|i| (i * 2861 + 17) % n).collect();
    let copy = mesh.permute_vertices(&order).unwrap();
    (mesh, copy, order)
}

#[test]
fn the_pipeline_recovers_a_known_permutation() {
    let (mesh, copy, order) = permuted();
    let s = Spectrum::compute(&mesh, 40, &SpectrumOptions::default()).unwrap();
    let t = Spectrum::compute(&copy, 40, &SpectrumOptions::default()).unwrap();
    let options = PipelineOptions {
        descriptors: 50,
        energy: FmapEnergy { k_source: 20, k_target: 20, ..FmapEnergy::default() },
        zoomout: Some(ZoomOutOptions { k_start: 20, k_end: 40, step: 5 }),
        ..PipelineOptions::default()
    };
    // copy → original: vertex i of the copy goes to order[i].
    let (map, report) = point_map_between((&copy, &t), (&mesh, &s), &options).unwrap();
    assert_eq!((map.from_vertices(), map.to_vertices()), (copy.n_vertices(), mesh.n_vertices()));
    let before = agreement(report.initial.images(), &order);
    let after = agreement(map.images(), &order);
    assert!(before > 0.5, "the fit alone put {before} of the vertices on their image");
    assert!(after > 0.99, "ZoomOut left {after} (fit: {before})");
    assert_eq!(report.zoomout_sizes, vec![20, 25, 30, 35, 40]);
}

#[test]
fn a_self_map_is_the_identity_matrix_with_either_mask() {
    let mesh = wolf();
    let s = Spectrum::compute(&mesh, 30, &SpectrumOptions::default()).unwrap();
    let d = wks_unit(&s, 40).unwrap();
    for mask in [LaplacianMask::Squared, LaplacianMask::Resolvent { gamma: 0.5 }] {
        let energy = FmapEnergy { k_source: 20, k_target: 20, mask, ..FmapEnergy::default() };
        let (c, report) = FunctionalMap::fit_energy(&s, &s, d.as_ref(), d.as_ref(), None, &energy).unwrap();
        // C = I makes every term zero, so it is the minimiser.
        let dev = (c.matrix() - Mat::<f64>::identity(20, 20)).norm_max();
        assert!(dev < 1e-6, "{mask:?}: C deviates from I by {dev}");
        assert!(report.descriptor_residual < 1e-6 && report.commutativity < 1e-9, "{report:?}");
    }
}

#[test]
fn masks_vanish_on_equal_eigenvalues_and_the_resolvent_one_is_bounded() {
    let ls = [0.0, 1.0, 4.0, 100.0];
    let lt = [0.0, 1.0, 9.0, 1e4];
    let sq = laplacian_mask(LaplacianMask::Squared, &ls, &lt);
    let re = laplacian_mask(LaplacianMask::Resolvent { gamma: 0.5 }, &ls, &lt);
    assert_eq!(sq[(1, 1)], 0.0);
    assert_eq!(re[(1, 1)], 0.0);
    assert_eq!(sq[(2, 2)], 25.0);
    // |R(a) − R(b)|² ≤ 2 since both lie on the circle of centre i/2, radius 1/2.
    assert!(re.col_iter().all(|c| c.iter().all(|&v| (0.0..=1.0 + 1e-12).contains(&v))), "{re:?}");
    assert!(re[(3, 0)] > re[(2, 0)] && re[(2, 0)] > re[(1, 0)]);
}

#[test]
fn orientation_operators_kill_their_own_function_and_flip_sign_under_a_mirror() {
    let mesh = wolf();
    let k = 12;
    let s = Spectrum::compute(&mesh, k, &SpectrumOptions::default()).unwrap();
    // f = φ₃: ⟨n × ∇f, ∇f⟩ = 0 on every face, so W_f e₃ = 0.
    let f = Mat::from_fn(mesh.n_vertices(), 1, |v, _| s.evecs[(v, 3)]);
    let w = &orientation_operators(&mesh, &s, k, f.as_ref()).unwrap()[0];
    let widest = w.col_iter().map(|c| c.norm_l2()).fold(0.0f64, f64::max);
    assert!(widest > 0.0, "the operator is zero");
    assert!(w.col(3).norm_l2() < 1e-10 * widest, "{} against {widest}", w.col(3).norm_l2());
    // The mirror image (x → −x, faces reversed to keep them outward) has the
    // same Laplacian and the opposite orientation.
    let mirrored: Vec<[f64; 3]> = mesh.positions().iter().map(|p| [-p[0], p[1], p[2]]).collect();
    let faces: Vec<[usize; 3]> = mesh.faces().iter().map(|f| [f[0], f[2], f[1]]).collect();
    let mirror = TriMesh::new(mirrored, faces).unwrap();
    let wm = &orientation_operators(&mirror, &s, k, f.as_ref()).unwrap()[0];
    let sum = (w + wm).norm_l2();
    assert!(sum < 1e-9 * w.norm_l2(), "W + W_mirror = {sum}");
}

#[test]
fn the_orientation_term_keeps_a_self_map_and_needs_its_operators() {
    let mesh = wolf();
    let s = Spectrum::compute(&mesh, 20, &SpectrumOptions::default()).unwrap();
    let d = wks_unit(&s, 30).unwrap();
    let picked = Mat::from_fn(d.nrows(), 5, |i, j| d[(i, 6 * j)]);
    let ops = orientation_operators(&mesh, &s, 20, picked.as_ref()).unwrap();
    let both = OrientationOperators { source: ops.clone(), target: ops };
    let energy = FmapEnergy { k_source: 20, k_target: 20, orientation: 0.5, ..FmapEnergy::default() };
    let (c, report) = FunctionalMap::fit_energy(&s, &s, d.as_ref(), d.as_ref(), Some(&both), &energy).unwrap();
    let dev = (c.matrix() - Mat::<f64>::identity(20, 20)).norm_max();
    assert!(dev < 1e-6 && report.orientation < 1e-9, "{dev} {report:?}");
    let missing = FunctionalMap::fit_energy(&s, &s, d.as_ref(), d.as_ref(), None, &energy);
    assert!(matches!(missing, Err(FmapError::BadParameter { .. })), "{missing:?}");
}
