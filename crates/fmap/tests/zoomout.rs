//! Point maps and ZoomOut on the fixture wolf (TOSCA wolf0, 4344 vertices):
//! a shape against itself, against a copy with permuted vertices (a known
//! answer), and maps of the wrong direction.

#![allow(clippy::unwrap_used)] // tests: a panic is the failure report

mod common;

use modlat_fmap::{FmapError, FunctionalMap, ZoomOutOptions, nearest_point_map, zoomout};
use modlat_laplace::{Spectrum, SpectrumOptions};
use modlat_transfer::PointMap;

use common::{agreement, perturb, wolf};

#[test]
fn zoomout_recovers_the_identity_from_a_perturbed_identity() {
    let mesh = wolf();
    let s = Spectrum::compute(&mesh, 40, &SpectrumOptions::default()).unwrap();
    let n = mesh.n_vertices();
    let identity: Vec<usize> = (0..n).collect();
    // A quarter of the vertices sent two rings away.
    let noisy = perturb(&mesh, &identity, 4, 0, 2);
    let start = agreement(&noisy, &identity);
    assert!(start < 0.8, "{start}");
    let options = ZoomOutOptions { k_start: 10, k_end: 40, step: 5 };
    let out = zoomout(&s, &s, &PointMap::new(noisy, n).unwrap(), &options).unwrap();
    let end = agreement(out.map.images(), &identity);
    assert!(end > 0.99, "ZoomOut left {end} of the vertices on their identity image (started at {start})");
    assert_eq!(out.report.sizes, vec![10, 15, 20, 25, 30, 35, 40]);
    // The final C of the identity on M-orthonormal bases is the identity matrix.
    let c = out.fmap.matrix();
    let dev = (c - faer::Mat::<f64>::identity(40, 40)).norm_max();
    assert!(dev < 0.05, "C deviates from I by {dev}");
}

#[test]
fn a_known_permutation_is_recovered_in_both_directions() {
    let mesh = wolf();
    let n = mesh.n_vertices();
    // Vertex i of the copy is vertex order[i] of the original.
    let order: Vec<usize> = (0..n).map(|i| (i * 2861 + 17) % n).collect();
    let copy = mesh.permute_vertices(&order).unwrap();
    let k = 40;
    let s = Spectrum::compute(&mesh, k, &SpectrumOptions::default()).unwrap();
    let t = Spectrum::compute(&copy, k, &SpectrumOptions::default()).unwrap();
    // The exact map copy → original is `order`; its functional map carries
    // original functions to the copy, and both recoveries read it back.
    let copy_to_original = PointMap::new(order.clone(), n).unwrap();
    let c = FunctionalMap::from_point_map(&copy_to_original, &s, &t, k, k).unwrap();
    let back = c.target_to_source(&s, &t).unwrap();
    assert!(agreement(back.images(), &order) > 0.99);
    let forward = c.source_to_target(&s, &t).unwrap();
    let mut inverse = vec![0; n];
    for (i, &o) in order.iter().enumerate() {
        inverse[o] = i;
    }
    assert!(agreement(forward.images(), &inverse) > 0.99);
    assert_eq!((forward.from_vertices(), forward.to_vertices()), (n, n));
    // ZoomOut from a perturbed permutation finds the permutation again.
    let noisy = perturb(&mesh, &order, 3, 0, 2);
    let out =
        zoomout(&t, &s, &PointMap::new(noisy, n).unwrap(), &ZoomOutOptions { k_start: 10, k_end: k, step: 5 }).unwrap();
    let got = agreement(out.map.images(), &order);
    assert!(got > 0.99, "{got} {:?}", out.report);
}

#[test]
fn maps_of_the_wrong_direction_are_shape_errors() {
    let mesh = wolf();
    let s = Spectrum::compute(&mesh, 10, &SpectrumOptions::default()).unwrap();
    // A coarser "target": the first 100 vertices' rows as a feature space.
    let small = PointMap::new(vec![0; 100], mesh.n_vertices()).unwrap();
    let e = FunctionalMap::from_point_map(&small, &s, &s, 10, 10).unwrap_err();
    assert!(matches!(e, FmapError::ShapeMismatch { .. }), "{e}");
    assert!(e.to_string().contains("from 100 to 4344"), "{e}");
    assert!(zoomout(&s, &s, &small, &ZoomOutOptions { k_start: 5, k_end: 10, step: 5 }).is_err());
    // Bad schedules are refused.
    let full = PointMap::identity(mesh.n_vertices());
    for bad in [
        ZoomOutOptions { k_start: 0, k_end: 10, step: 5 },
        ZoomOutOptions { k_start: 10, k_end: 5, step: 5 },
        ZoomOutOptions { k_start: 5, k_end: 10, step: 0 },
    ] {
        assert!(zoomout(&s, &s, &full, &bad).is_err(), "{bad:?}");
    }
    // More eigenpairs than the spectra hold.
    let e = zoomout(&s, &s, &full, &ZoomOutOptions { k_start: 5, k_end: 20, step: 5 }).unwrap_err();
    assert!(matches!(e, FmapError::NotEnoughEigenpairs { requested: 15, .. }), "{e}");
    // Nearest neighbours in a feature space need the same dimension.
    let a = faer::Mat::<f64>::zeros(5, 3);
    let b = faer::Mat::<f64>::zeros(7, 2);
    assert!(nearest_point_map(a.as_ref(), b.as_ref()).is_err());
}
