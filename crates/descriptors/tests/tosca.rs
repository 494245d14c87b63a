//! Two TOSCA poses with identity ground truth (the fixture wolves) get close
#![allow(clippy::unwrap_used)]
//! HKS / WKS; the cat0 end-to-end check is `#[ignore]`d (run with
//! `cargo test --release -p modlat-descriptors --test tosca -- --ignored`).

mod common;

use modlat_descriptors::{DescriptorInput, DescriptorSpec, Descriptors, Operators, ResolvedSpec};
use modlat_laplace::{MassKind, Spectrum, SpectrumOptions};
use modlat_mesh::TriMesh;

/// A mesh of the data directory (present when the directory is: a missing file fails the test).
fn load(path: &std::path::Path) -> TriMesh {
    modlat_io::read_mesh(path).unwrap_or_else(|e| panic!("{e}"))
}

fn compute(mesh: &TriMesh, k: usize, spec: &str, resolved: Option<&ResolvedSpec>) -> (Descriptors, ResolvedSpec) {
    let s = Spectrum::compute(mesh, k, &SpectrumOptions::default()).unwrap();
    let ops = Operators::with_mass(mesh, s.mass.clone()).unwrap();
    let input = DescriptorInput::new().with_mesh(mesh).with_spectrum(&s).with_operators(&ops);
    match resolved {
        Some(r) => (r.compute(&input).unwrap(), r.clone()),
        None => DescriptorSpec::parse(spec).unwrap().compute(&input).unwrap(),
    }
}

/// Median over vertices and columns of |a − b| / |a| (per family slice).
fn median_relative_difference(a: &Descriptors, b: &Descriptors, cols: std::ops::Range<usize>) -> f64 {
    let mut rel: Vec<f64> = Vec::new();
    for j in cols {
        for i in 0..a.n_vertices() {
            let (x, y) = (a.values[(i, j)], b.values[(i, j)]);
            rel.push((x - y).abs() / x.abs().max(1e-300));
        }
    }
    rel.sort_by(f64::total_cmp);
    rel[rel.len() / 2]
}

#[test]
fn two_wolf_poses_have_close_hks() {
    let dir = common::fixtures();
    let (w0, w1) = (load(&dir.join("wolf0.off")), load(&dir.join("wolf1.off")));
    let spec = "hks:10,wks:10,curv:5";
    let (a, resolved) = compute(&w0, 60, spec, None);
    let (b, _) = compute(&w1, 60, spec, Some(&resolved));
    let hks = median_relative_difference(&a, &b, 0..10);
    let wks = median_relative_difference(&a, &b, 10..20);
    let curv = median_relative_difference(&a, &b, 20..25);
    // Against a wrong map (vertex i vs i + |V|/2) the difference is large.
    let n = w0.n_vertices();
    let shifted: Vec<usize> = (0..n).map(|i| (i + n / 2) % n).collect();
    let wrong = b.select(&(0..10).collect::<Vec<_>>()).unwrap();
    let wrong =
        Descriptors::new(faer::Mat::from_fn(n, 10, |i, j| wrong.values[(shifted[i], j)]), wrong.columns.clone())
            .unwrap();
    let hks_wrong = median_relative_difference(&a, &wrong, 0..10);
    println!(
        "wolf0 vs wolf1 (shared scales): median relative difference HKS {hks:.3e}, WKS {wks:.3e}, curv {curv:.3e}; \
         HKS under a wrong map {hks_wrong:.3e}"
    );
    // Measured 6.3e-3 (HKS), 7.8e-3 (WKS), 3.5e-4 (curv) with k = 60.
    assert!(hks < 0.015, "HKS median relative difference {hks}");
    assert!(wks < 0.02, "WKS median relative difference {wks}");
    assert!(curv < 0.01, "curvature median relative difference {curv}");
    assert!(hks_wrong > 10.0 * hks);
}

#[test]
#[ignore = "cat0 has 27,894 vertices: spectrum + 150 descriptors take tens of seconds"]
fn cat0_full_set_is_finite_normalisable_and_close_to_cat1() {
    let Some(data) = common::data_dir() else { return };
    let (c0, c1) = (load(&data.join("tosca_hires/cat0.off")), load(&data.join("tosca_hires/cat1.off")));
    let (a, resolved) = compute(&c0, 200, "hks:50,wks:50,curv:50", None);
    assert_eq!((a.n_vertices(), a.len()), (27_894, 150));
    a.normalized_min_max().unwrap();
    let (b, _) = compute(&c1, 200, "", Some(&resolved));
    let hks = median_relative_difference(&a, &b, 0..50);
    println!("cat0 vs cat1: median relative HKS difference {hks:.3e}");
    // Measured 2.6e-2: the smallest times (4 ln10 / λ_200) are local and
    // see the pose's small non-isometric changes more than the wolves' k = 60.
    assert!(hks < 0.05);
    let _ = MassKind::Barycentric;
}
