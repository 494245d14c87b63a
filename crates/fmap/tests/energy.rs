//! The exact energy solve, the orientation operators and the whole pipeline on
//! analytic cases: the fixture wolf (TOSCA wolf0) against a copy with
//! permuted vertices (the answer is the permutation), against its mirror
//! image (orientation operators change sign), and the pointwise identity
//! `⟨n × ∇f, ∇f⟩ = 0`.

#![allow(clippy::unwrap_used)] // tests: a panic is the failure report

use std::path::Path;

use faer::Mat;
use faer::linalg::solvers::{DenseSolveCore, Solve};
use modlat_fmap::{
    FmapEnergy, FmapError, FunctionalMap, LaplacianMask, OrientationOperators, PipelineOptions, ZoomOutOptions,
    laplacian_mask, orientation_operators, point_map_between, wks_unit,
};
use modlat_laplace::{Spectrum, SpectrumOptions};
use modlat_mesh::TriMesh;

mod common;

use common::{agreement, wolf};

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

/// The two wolves of the fixtures (two poses, one connectivity), their first
/// `k` eigenpairs and four smooth functions on each (the coordinates and a
/// quadratic), which do not correspond exactly: the energy's terms conflict.
fn two_wolves(k: usize) -> (Spectrum, Spectrum, Mat<f64>, Mat<f64>) {
    let load = |name: &str| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(name);
        modlat_io::read_mesh(&path).unwrap()
    };
    let (m0, m1) = (load("wolf0.off"), load("wolf1.off"));
    let functions = |m: &TriMesh| {
        let p = m.positions();
        Mat::from_fn(m.n_vertices(), 4, |i, j| if j < 3 { p[i][j] } else { p[i][0] * p[i][1] + 0.5 * p[i][2].powi(2) })
    };
    let (f0, f1) = (functions(&m0), functions(&m1));
    let s0 = Spectrum::compute(&m0, k, &SpectrumOptions::default()).unwrap();
    let s1 = Spectrum::compute(&m1, k, &SpectrumOptions::default()).unwrap();
    (s0, s1, f0, f1)
}

/// `Φᵀ M F` on the first `k` eigenfunctions.
fn coefficients(s: &Spectrum, f: &Mat<f64>, k: usize) -> Mat<f64> {
    Mat::from_fn(k, f.ncols(), |i, c| (0..f.nrows()).map(|v| s.evecs[(v, i)] * s.mass.diagonal[v] * f[(v, c)]).sum())
}

/// `Φᵀ M diag(f) Φ` on the first `k` eigenfunctions.
fn multiplication(s: &Spectrum, f: &Mat<f64>, col: usize, k: usize) -> Mat<f64> {
    Mat::from_fn(k, k, |i, j| {
        (0..f.nrows()).map(|v| s.evecs[(v, i)] * s.mass.diagonal[v] * f[(v, col)] * s.evecs[(v, j)]).sum()
    })
}

/// `(tr G)² / ‖G‖²`, `G = A₁ᵀ A₁` (A without its first row).
fn effective(a: &Mat<f64>) -> f64 {
    let a1 = a.subrows(1, a.nrows() - 1);
    let g = a1.transpose() * a1;
    let tr: f64 = (0..g.nrows()).map(|i| g[(i, i)]).sum();
    tr * tr / g.squared_norm_l2()
}

/// The energy of the module docs of `energy.rs`, written out from its formulas (terms separately):
/// descriptor, Laplacian and commutativity, each weighted by `w / Σ w / τ`.
struct Reference {
    a: Mat<f64>,
    b: Mat<f64>,
    mask: Mat<f64>,
    ops: Vec<(Mat<f64>, Mat<f64>)>,
    w: [f64; 3],
}

impl Reference {
    fn new(s: &Spectrum, t: &Spectrum, f: &Mat<f64>, g: &Mat<f64>, o: &FmapEnergy) -> Self {
        let (c, r) = (o.k_source, o.k_target);
        let (a, b) = (coefficients(s, f, c), coefficients(t, g, r));
        let mask = laplacian_mask(o.mask, &s.evals[..c], &t.evals[..r]);
        let p = 0.5 * (effective(&a) + effective(&b));
        let m = c.min(r) as f64;
        let tau_d = m * a.subrows(1, c - 1).squared_norm_l2() / c as f64 / p;
        let tau_l = m * mask.col_iter().map(|col| col.iter().sum::<f64>()).sum::<f64>() / (r * c) as f64;
        let ops: Vec<(Mat<f64>, Mat<f64>)> =
            (0..f.ncols()).map(|q| (multiplication(s, f, q, c), multiplication(t, g, q, r))).collect();
        let tr = |x: &Mat<f64>| (0..x.nrows()).map(|i| x[(i, i)]).sum::<f64>();
        let pos: f64 = ops.iter().map(|(x, y)| r as f64 * x.squared_norm_l2() + c as f64 * y.squared_norm_l2()).sum();
        let cross: f64 = ops.iter().map(|(x, y)| tr(x) * tr(y)).sum();
        let tau_c = m * (pos - 2.0 * cross) / (r * c) as f64 / p;
        let total = o.descriptor + o.laplacian + o.commutativity;
        let w = [o.descriptor / total / tau_d, o.laplacian / total / tau_l, o.commutativity / total / tau_c];
        Reference { a, b, mask, ops, w }
    }

    /// The three weighted terms at `c`.
    fn terms(&self, c: &Mat<f64>) -> [f64; 3] {
        let d = 0.5 * (c * &self.a - &self.b).squared_norm_l2();
        let mut l = 0.0;
        for j in 0..c.ncols() {
            for i in 0..c.nrows() {
                l += 0.5 * self.mask[(i, j)] * c[(i, j)].powi(2);
            }
        }
        let k: f64 = self.ops.iter().map(|(x, y)| 0.5 * (c * x - y * c).squared_norm_l2()).sum();
        [self.w[0] * d, self.w[1] * l, self.w[2] * k]
    }
}

#[test]
fn the_energy_fit_is_stationary_where_its_terms_pull_apart() {
    // Two poses: no C satisfies the descriptors, the mask and the commutativity at once. At the
    // fit's C the gradient of the reference energy vanishes in every free entry (all but the fixed
    // first column) while each term's own gradient does not: a stationary point of the sum, not a
    // zero of every term.
    let (s, t, f, g) = two_wolves(12);
    let o = FmapEnergy { k_source: 8, k_target: 8, commutativity: 0.3, laplacian: 0.1, ..FmapEnergy::default() };
    let (fit, _) = FunctionalMap::fit_energy(&s, &t, f.as_ref(), g.as_ref(), None, &o).unwrap();
    let c = fit.matrix().to_owned();
    let reference = Reference::new(&s, &t, &f, &g, &o);
    // The constant function's image: ±√(area ratio) e₀.
    let area = |s: &Spectrum| s.mass.diagonal.iter().sum::<f64>();
    assert!((c[(0, 0)].abs() - (area(&t) / area(&s)).sqrt()).abs() < 1e-12);
    assert!((1..8).all(|i| c[(i, 0)] == 0.0));
    let h = 1e-5;
    let (mut worst, mut term_grad) = (0.0f64, [0.0f64; 3]);
    for j in 1..8 {
        for i in 0..8 {
            let (mut plus, mut minus) = (c.clone(), c.clone());
            plus[(i, j)] += h;
            minus[(i, j)] -= h;
            let (ep, em) = (reference.terms(&plus), reference.terms(&minus));
            let per: Vec<f64> = (0..3).map(|k| (ep[k] - em[k]) / (2.0 * h)).collect();
            worst = worst.max(per.iter().sum::<f64>().abs());
            for k in 0..3 {
                term_grad[k] = term_grad[k].max(per[k].abs());
            }
        }
    }
    let scale = term_grad.iter().copied().fold(0.0, f64::max);
    assert!(term_grad.iter().all(|&g| g > 1e-3 * scale), "a term is already at its own minimum: {term_grad:?}");
    assert!(worst < 1e-8 * scale, "largest ∂E/∂C_ij {worst:e} against term gradients {term_grad:?}");
    assert!((c.clone() - Mat::<f64>::identity(8, 8)).norm_l2() > 0.1, "the fit is the identity");
}

#[test]
fn the_energy_fit_recovers_the_closed_form_of_two_conflicting_terms() {
    // Descriptors and the Laplacian mask only, the constant column free: the energy separates
    // row by row, C_i (w_d A Aᵀ + w_l diag(M_i)) = w_d (B Aᵀ)_i, solved here by hand. Neither the
    // descriptor fit alone (least squares) nor the mask alone (C = 0 off the equal eigenvalues)
    // is the answer.
    let (s, t, f, g) = two_wolves(12);
    let o = FmapEnergy {
        k_source: 7,
        k_target: 6,
        commutativity: 0.0,
        laplacian: 0.5,
        fix_constant: false,
        ..FmapEnergy::default()
    };
    let (fit, _) = FunctionalMap::fit_energy(&s, &t, f.as_ref(), g.as_ref(), None, &o).unwrap();
    let reference = Reference::new(&s, &t, &f, &g, &o);
    let [wd, wl, _] = reference.w;
    let (a, b, mask) = (&reference.a, &reference.b, &reference.mask);
    let aat = a * a.transpose();
    let bat = b * a.transpose();
    let (r, c) = (o.k_target, o.k_source);
    let mut want = Mat::<f64>::zeros(r, c);
    for i in 0..r {
        let sys = Mat::from_fn(c, c, |j, jp| wd * aat[(j, jp)] + if j == jp { wl * mask[(i, j)] } else { 0.0 });
        let rhs = Mat::from_fn(c, 1, |j, _| wd * bat[(i, j)]);
        let row = sys.partial_piv_lu().solve(rhs.as_ref());
        for j in 0..c {
            want[(i, j)] = row[(j, 0)];
        }
    }
    let got = fit.matrix();
    let err = (got.to_owned() - &want).norm_l2() / want.norm_l2();
    assert!(err < 1e-8, "fit_energy differs from the closed form by {err:e}");
    // The mask moved the answer away from the descriptors' least squares.
    let lsq = b * a.transpose() * aat.partial_piv_lu().inverse();
    assert!((lsq - &want).norm_l2() > 1e-2 * want.norm_l2(), "the Laplacian term changed nothing");
}
