//! The three extrinsic maps recover known motions: a rigid copy exactly, an
//! affinely stretched copy by the affine stage, a smoothly bent copy by the
//! deformation; options, inputs and the reports are checked.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use modlat_align::{
    AffineOptions, AlignError, DeformOptions, RigidOptions, Stop, affine_point_map, deform_point_map, rigid_point_map,
};
use modlat_laplace::{Spectrum, SpectrumOptions};
use modlat_mesh::TriMesh;
use modlat_transfer::PointMap;

/// Mean distance (on `mesh`) between every vertex's image and itself.
fn mean_error(mesh: &TriMesh, map: &PointMap) -> f64 {
    let p = mesh.positions();
    let d = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    map.images().iter().enumerate().map(|(i, &j)| d(p[i], p[j])).sum::<f64>() / p.len() as f64
}

fn exact(map: &PointMap) -> usize {
    map.images().iter().enumerate().filter(|&(i, &j)| i == j).count()
}

/// A rotation about an oblique axis, a scale and a translation.
fn moved(p: [f64; 3]) -> [f64; 3] {
    let (c, s) = (0.6f64.cos(), 0.6f64.sin());
    let q = [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]];
    [3.0 * q[0] + 1.0, 3.0 * (c * q[1] - s * q[2]) - 2.0, 3.0 * (s * q[1] + c * q[2]) + 0.5]
}

/// An asymmetric blob (no symmetry that an alignment could confuse).
fn blob() -> TriMesh {
    modlat_mesh::primitives::icosphere(3)
        .map_positions(|p| [1.6 * p[0] + 0.3 * p[1] * p[1], p[1] + 0.25 * p[2] * p[0], 0.7 * p[2] + 0.2 * p[0] * p[0]])
        .unwrap()
}

#[test]
fn a_rigidly_moved_copy_is_mapped_onto_itself_and_the_report_says_it_settled() {
    // An asymmetric curved sheet, rotated, translated and scaled.
    let sheet = modlat_mesh::primitives::grid(24, 12, 2.0, 1.0)
        .map_positions(|p| [p[0], p[1], 0.3 * p[0] * p[0] + 0.2 * p[1].powi(3) + 0.1 * p[0] * p[1]])
        .unwrap();
    let copy = sheet.map_positions(moved).unwrap();
    let aligned = rigid_point_map(&sheet, &copy, &RigidOptions::default()).unwrap();
    assert_eq!(exact(&aligned.map), sheet.n_vertices());
    let r = &aligned.report;
    // The same surface: the residual is rounding noise and the matches are a fixed point.
    assert!(r.residual < 1e-9, "residual {}", r.residual);
    assert_eq!(r.rigid.refine.stop, Stop::MatchesFixed);
    assert_eq!(r.rigid.refine.changed, 0);
    assert_eq!(r.rigid.start_residuals.len(), 9);
    assert_eq!(
        r.rigid.start_residuals[r.rigid.start],
        r.rigid.start_residuals.iter().copied().fold(f64::INFINITY, f64::min)
    );
    // The rotation is orthogonal.
    let m = r.rigid.rotation;
    for a in 0..3 {
        for b in 0..3 {
            let dot: f64 = (0..3).map(|k| m[a][k] * m[b][k]).sum();
            assert!((dot - f64::from(u8::from(a == b))).abs() < 1e-12);
        }
    }
    // A mesh without area is unusable input, not a numerical failure.
    let flat = TriMesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]], vec![[0, 1, 2]]);
    if let Ok(flat) = flat {
        let e = rigid_point_map(&flat, &sheet, &RigidOptions::default()).unwrap_err();
        assert!(matches!(e, AlignError::Input { what: "source mesh", .. }), "{e}");
    }
    // No rounds for the starts is refused as an option.
    let e = rigid_point_map(&sheet, &copy, &RigidOptions { start_rounds: 0, rounds: 3 }).unwrap_err();
    assert!(matches!(&e, AlignError::Options { field, .. } if field == "rigid.start_rounds"), "{e}");
}

#[test]
fn a_round_budget_too_small_is_reported_as_a_round_limit() {
    let shape = blob();
    let copy = shape.map_positions(|p| moved([1.25 * p[0] + 0.1 * p[1], 0.85 * p[1], p[2] + 0.05 * p[0]])).unwrap();
    let aligned = rigid_point_map(&shape, &copy, &RigidOptions { start_rounds: 1, rounds: 1 }).unwrap();
    let refine = aligned.report.rigid.refine;
    assert_eq!(refine.rounds, 1);
    assert_eq!(refine.stop, Stop::RoundLimit);
    assert!(refine.changed > 0);
}

#[test]
fn an_affinely_stretched_copy_is_recovered_by_the_affine_step() {
    let shape = blob();
    // Stretched along one axis, squeezed along another, sheared, then moved.
    let copy = shape.map_positions(|p| moved([1.25 * p[0] + 0.1 * p[1], 0.85 * p[1], p[2] + 0.05 * p[0]])).unwrap();
    let spectrum = Spectrum::compute(&copy, 10, &SpectrumOptions::default()).unwrap();
    let rigid = rigid_point_map(&shape, &copy, &RigidOptions::default()).unwrap();
    let options = AffineOptions { rounds: 20, ridge: 0.0, ..AffineOptions::default() };
    let affine = affine_point_map(&shape, &copy, &options).unwrap();
    let n = shape.n_vertices();
    assert!(exact(&affine.map) as f64 > 0.95 * n as f64, "affine: {} of {n} exact", exact(&affine.map));
    assert!(
        exact(&rigid.map) < exact(&affine.map) / 2,
        "rigid {} exact, affine {}",
        exact(&rigid.map),
        exact(&affine.map)
    );
    let stage = affine.report.affine.expect("an affine stage ran");
    assert_eq!(stage.rounds, 20);
    assert!(
        affine.report.residual < 0.25 * rigid.report.residual,
        "{} vs {}",
        affine.report.residual,
        rigid.report.residual
    );
    // deform_point_map without a displacement is the affine map.
    let same = deform_point_map(
        &shape,
        &copy,
        &spectrum,
        &DeformOptions { affine: options, k_end: 0, ..DeformOptions::default() },
    )
    .unwrap();
    assert_eq!(same.map.images(), affine.map.images());
    assert!(same.report.deform.is_empty());
    let e =
        affine_point_map(&shape, &copy, &AffineOptions { ridge: f64::NAN, ..AffineOptions::default() }).unwrap_err();
    assert!(matches!(&e, AlignError::Options { field, .. } if field == "affine.ridge"), "{e}");
}

#[test]
fn a_smoothly_bent_copy_is_recovered_by_the_deformation() {
    let shape = blob();
    // A bend and a stretch that vary along the long axis (no affine map undoes them), then moved.
    let copy = shape
        .map_positions(|p| {
            moved([p[0], p[1] * (1.0 + 0.15 * p[0]), p[2] + 0.2 * (p[0] * p[0] - 0.5) + 0.05 * p[1] * p[0]])
        })
        .unwrap();
    let spectrum = Spectrum::compute(&copy, 30, &SpectrumOptions::default()).unwrap();
    let rigid = rigid_point_map(&shape, &copy, &RigidOptions::default()).unwrap();
    let affine = affine_point_map(&shape, &copy, &AffineOptions::default()).unwrap();
    let deform = deform_point_map(&shape, &copy, &spectrum, &DeformOptions::default()).unwrap();
    let (er, ea, ed) =
        (mean_error(&shape, &rigid.map), mean_error(&shape, &affine.map), mean_error(&shape, &deform.map));
    let n = shape.n_vertices();
    // The mean edge length of the blob is about 0.1: the deformation's images are within a fraction of an edge.
    assert!(ed < 0.25 * er && ed < 0.5 * ea && ed < 0.05, "errors rigid {er:.4} affine {ea:.4} deform {ed:.4}");
    assert!(exact(&deform.map) as f64 > 0.6 * n as f64, "deform: {} of {n} exact", exact(&deform.map));
    // One stage per basis size, 6 → 30 by 6, none over its round budget.
    let ks: Vec<usize> = deform.report.deform.iter().map(|(k, _)| *k).collect();
    assert_eq!(ks, vec![6, 12, 18, 24, 30]);
    assert!(deform.report.deform.iter().all(|(_, s)| s.rounds <= 5 && s.residual.is_finite()));
    assert!(deform.report.residual < affine.report.residual);
    // Options and inputs are checked.
    let bad = DeformOptions { smoothness: -1.0, ..DeformOptions::default() };
    let e = deform_point_map(&shape, &copy, &spectrum, &bad).unwrap_err();
    assert!(matches!(&e, AlignError::Options { field, .. } if field == "deform.smoothness"), "{e}");
    let small = Spectrum::compute(&modlat_mesh::primitives::icosphere(2), 10, &SpectrumOptions::default()).unwrap();
    let e = deform_point_map(&shape, &copy, &small, &DeformOptions::default()).unwrap_err();
    assert!(matches!(e, AlignError::Input { what: "target spectrum", .. }), "{e}");
}
