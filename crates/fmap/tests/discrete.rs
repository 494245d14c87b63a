//! Discrete optimisation (bijective ZoomOut) on the fixture wolf (TOSCA wolf0,
//! 4344 vertices): a shape against itself and against a copy with permuted
//! vertices (known answers in both directions), and bad inputs.

#![allow(clippy::unwrap_used)] // tests: a panic is the failure report

mod common;

use modlat_fmap::{DiscreteOptions, FmapError, ZoomOutOptions, discrete_zoomout};
use modlat_laplace::{Spectrum, SpectrumOptions};
use modlat_transfer::PointMap;

use common::{agreement, perturb, wolf};

fn options(k_start: usize, k_end: usize) -> DiscreteOptions {
    DiscreteOptions { schedule: ZoomOutOptions { k_start, k_end, step: 5 }, ..DiscreteOptions::default() }
}

#[test]
fn the_identity_is_a_fixed_point_and_is_recovered_from_perturbed_maps() {
    let mesh = wolf();
    let n = mesh.n_vertices();
    let s = Spectrum::compute(&mesh, 40, &SpectrumOptions::default()).unwrap();
    let identity: Vec<usize> = (0..n).collect();
    // Exact maps stay exact: C_ab = C_ba = I and every row finds itself.
    let id = PointMap::identity(n);
    let out = discrete_zoomout(&s, &s, &id, &id, &options(10, 40)).unwrap();
    assert_eq!(out.ab.images(), &identity[..]);
    assert_eq!(out.ba.images(), &identity[..]);
    assert!(out.report.changed_ab.iter().chain(&out.report.changed_ba).all(|&c| c == 0), "{:?}", out.report);
    // A quarter of each direction's vertices two rings away (different ones).
    let ab = perturb(&mesh, &identity, 4, 0, 2);
    let ba = perturb(&mesh, &identity, 4, 2, 2);
    let start = agreement(&ab, &identity).max(agreement(&ba, &identity));
    assert!(start < 0.8, "{start}");
    let out =
        discrete_zoomout(&s, &s, &PointMap::new(ab, n).unwrap(), &PointMap::new(ba, n).unwrap(), &options(10, 40))
            .unwrap();
    for (name, map) in [("a → b", &out.ab), ("b → a", &out.ba)] {
        let end = agreement(map.images(), &identity);
        assert!(end > 0.99, "{name}: {end} of the vertices on their identity image (started at {start})");
    }
    assert_eq!(out.report.sizes, vec![10, 15, 20, 25, 30, 35, 40]);
}

#[test]
fn a_known_permutation_is_recovered_in_both_directions() {
    let mesh = wolf();
    let n = mesh.n_vertices();
    // Vertex i of the copy is vertex order[i] of the original.
    let order: Vec<usize> = (0..n).map(|i| (i * 2861 + 17) % n).collect();
    let mut inverse = vec![0; n];
    for (i, &o) in order.iter().enumerate() {
        inverse[o] = i;
    }
    let copy = mesh.permute_vertices(&order).unwrap();
    let k = 40;
    let s = Spectrum::compute(&mesh, k, &SpectrumOptions::default()).unwrap();
    let t = Spectrum::compute(&copy, k, &SpectrumOptions::default()).unwrap();
    // a = copy, b = original: copy → original is `order`.
    let ab = perturb(&copy, &order, 3, 0, 2);
    let ba = perturb(&mesh, &inverse, 3, 1, 2);
    let out = discrete_zoomout(&t, &s, &PointMap::new(ab, n).unwrap(), &PointMap::new(ba, n).unwrap(), &options(10, k))
        .unwrap();
    let (got_ab, got_ba) = (agreement(out.ab.images(), &order), agreement(out.ba.images(), &inverse));
    assert!(got_ab > 0.99 && got_ba > 0.99, "{got_ab} {got_ba} {:?}", out.report);
}

#[test]
fn bad_maps_weights_and_schedules_are_refused() {
    let mesh = wolf();
    let n = mesh.n_vertices();
    let s = Spectrum::compute(&mesh, 10, &SpectrumOptions::default()).unwrap();
    let full = PointMap::identity(n);
    let small = PointMap::new(vec![0; 100], n).unwrap();
    let e = discrete_zoomout(&s, &s, &small, &full, &options(5, 10)).unwrap_err();
    assert!(matches!(e, FmapError::ShapeMismatch { .. }), "{e}");
    assert!(e.to_string().contains("a → b map goes from 100 to 4344"), "{e}");
    assert!(discrete_zoomout(&s, &s, &full, &small, &options(5, 10)).is_err());
    let e = discrete_zoomout(&s, &s, &full, &full, &options(5, 20)).unwrap_err();
    assert!(matches!(e, FmapError::NotEnoughEigenpairs { requested: 20, .. }), "{e}");
    assert!(discrete_zoomout(&s, &s, &full, &full, &options(10, 5)).is_err());
    for (coupling, bijectivity) in [(0.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (f64::NAN, 1.0), (1.0, f64::INFINITY)] {
        let o = DiscreteOptions { coupling, bijectivity, ..options(5, 10) };
        let e = discrete_zoomout(&s, &s, &full, &full, &o).unwrap_err();
        assert!(matches!(e, FmapError::BadParameter { .. }), "{coupling} {bijectivity}: {e}");
    }
}
