//! Tests of the de-embedding solvers on diffusion embeddings of synthetic atoms.

use faer::Mat;
use modlat_embedding::{Bandwidth, DiffusionEmbedding, DiffusionOptions, Embedding};
use proptest::prelude::*;

use crate::{Deembedder, Lbfgs, LevenbergMarquardt, SolverOptions, Termination, deembed, nearest_atom};

fn atoms(r: usize, n: usize, seed: u64) -> Mat<f64> {
    Mat::from_fn(r, n, |k, j| {
        let t = j as f64 / n as f64;
        ((k + 1) as f64 * 2.3 * t + (seed % 89) as f64 * 0.013 + k as f64).sin()
            + 0.04 * (((j * 29 + k * 11) as u64 ^ seed) % 17) as f64
    })
}

#[test]
fn training_atom_is_recovered_exactly_at_start() {
    let emb =
        DiffusionEmbedding::fit(atoms(3, 20, 5).as_ref(), &DiffusionOptions { k: 5, ..Default::default() }).unwrap();
    let z: Vec<f64> = emb.matrix().col(7).iter().copied().collect();
    let d = deembed(&emb, &LevenbergMarquardt::default(), &z).unwrap();
    assert_eq!(d.report.termination, Termination::ExactAtStart);
    assert_eq!(d.report.init_atom, 7);
    let c7: Vec<f64> = emb.atoms().col(7).iter().copied().collect();
    assert_eq!(d.coords, c7);
}

#[test]
fn nearest_atom_is_the_closest_column() {
    let emb =
        DiffusionEmbedding::fit(atoms(2, 10, 1).as_ref(), &DiffusionOptions { k: 3, ..Default::default() }).unwrap();
    let mut z: Vec<f64> = emb.matrix().col(4).iter().copied().collect();
    z[0] += 1e-3;
    let (j, d) = nearest_atom(&emb, &z).unwrap();
    assert_eq!(j, 4);
    assert!((d - 1e-3).abs() < 1e-15);
}

#[test]
fn bad_targets_are_errors() {
    let emb =
        DiffusionEmbedding::fit(atoms(2, 10, 1).as_ref(), &DiffusionOptions { k: 3, ..Default::default() }).unwrap();
    assert!(deembed(&emb, &LevenbergMarquardt::default(), &[0.1; 3]).is_err());
    let mut z = vec![0.1; 10];
    z[2] = f64::NAN;
    assert!(deembed(&emb, &Lbfgs::default(), &z).is_err());
}

#[test]
fn proximal_term_pulls_towards_the_start() {
    let emb = DiffusionEmbedding::fit(
        atoms(3, 20, 9).as_ref(),
        &DiffusionOptions { bandwidth: Bandwidth::Global, k: 5, ..Default::default() },
    )
    .unwrap();
    let target = emb.embed(&[0.3, -0.2, 0.5]).unwrap();
    let off = LevenbergMarquardt { options: SolverOptions { proximal: None, ..Default::default() } };
    let plain = deembed(&emb, &off, &target).unwrap();
    let strong = LevenbergMarquardt { options: SolverOptions { proximal: Some(10.0), ..Default::default() } };
    let prox = deembed(&emb, &strong, &target).unwrap();
    let c0: Vec<f64> = emb.atoms().col(plain.report.init_atom).iter().copied().collect();
    let dist = |c: &[f64]| c.iter().zip(&c0).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
    assert!(dist(&prox.coords) < dist(&plain.coords));
    assert!(prox.report.residual > plain.report.residual);
}

#[test]
fn solutions_beyond_reach_are_discarded() {
    // Ten atoms on a line (r = 1), local scaling with k = 2: the end atoms have
    // ε = (1 + 4)/2 = 2.5, the others ε = 1, so the reach is 2 √2.5 ≈ 3.16.
    // Far to the right e(c) saturates to the vertex 1_9 of the simplex, which
    // no point near the atoms attains: with z = 1_9 the residual keeps
    // falling as c → ∞, and an unguarded solve walks off.
    let line = Mat::from_fn(1, 10, |_, j| j as f64);
    let emb = DiffusionEmbedding::fit(line.as_ref(), &DiffusionOptions { k: 2, ..Default::default() }).unwrap();
    assert_eq!(emb.eps()[9], 2.5);
    let reach = crate::DEFAULT_REACH * 2.5f64.sqrt();
    let mut z = vec![0.0; 10];
    z[9] = 1.0;
    // The proximal term would hold the solve near the start: off, to test the guard alone.
    let unguarded = SolverOptions { reach: None, proximal: None, ..Default::default() };
    let (lm, lbfgs) = (LevenbergMarquardt { options: unguarded }, Lbfgs { options: unguarded, ..Default::default() });
    let solvers: [&dyn Deembedder; 2] = [&lm, &lbfgs];
    for solver in solvers {
        let d = deembed(&emb, solver, &z).unwrap();
        assert!(d.coords[0] > 9.0 + reach, "{}: unguarded solve ended at {:?}", solver.name(), d.coords);
        // The solve went down the saturating slope: the residual it reports is
        // that of its point, and below the start's.
        let e = emb.embed(&d.coords).unwrap();
        let residual = e.iter().zip(&z).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
        assert!((residual - d.report.residual).abs() <= 1e-12, "{residual} vs {}", d.report.residual);
        assert!(d.report.residual < 0.9 * d.report.initial_residual, "{:?}", d.report);
    }
    let guarded = SolverOptions { proximal: None, ..Default::default() };
    let (lm, lbfgs) = (LevenbergMarquardt { options: guarded }, Lbfgs { options: guarded, ..Default::default() });
    let solvers: [&dyn Deembedder; 2] = [&lm, &lbfgs];
    for solver in solvers {
        let d = deembed(&emb, solver, &z).unwrap();
        assert_eq!(d.report.termination, Termination::BeyondReach, "{}", solver.name());
        assert_eq!(d.coords, vec![9.0], "{}: the initial atom is returned", solver.name());
        assert_eq!(d.report.residual, d.report.initial_residual);
    }
    // A target inside the atoms' range is unaffected by the guard.
    let inside = emb.embed(&[4.3]).unwrap();
    let d = deembed(&emb, &LevenbergMarquardt { options: guarded }, &inside).unwrap();
    assert!((d.coords[0] - 4.3).abs() < 1e-6, "{:?} ({:?})", d.coords, d.report.termination);
    assert!(SolverOptions { reach: Some(0.0), ..Default::default() }.validate().is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Both solvers recover a point in the convex hull of the atoms: d(e(c)) ≈ c
    /// (checked on the residual and on the embedding of the answer).
    #[test]
    fn solvers_invert_the_embedding(seed in 0u64..1000, w in proptest::collection::vec(0.0f64..1.0, 3)) {
        for bandwidth in [Bandwidth::LocalScaling, Bandwidth::Global] {
            let a = atoms(3, 25, seed);
            let emb = DiffusionEmbedding::fit(a.as_ref(), &DiffusionOptions { bandwidth, k: 6, ..Default::default() }).unwrap();
            // A point between three atoms.
            let s: f64 = w.iter().sum::<f64>() + 1e-9;
            let c: Vec<f64> = (0..3).map(|k| (w[0] * a[(k, 3)] + w[1] * a[(k, 4)] + w[2] * a[(k, 5)]) / s).collect();
            let z = emb.embed(&c).unwrap();
            // Tight tolerances and no proximal term: this checks the solvers, not the defaults.
            let tight = SolverOptions { xtol: 1e-10, ftol: 1e-14, max_iters: 200, proximal: None, ..Default::default() };
            let (lm, lbfgs) = (LevenbergMarquardt { options: tight }, Lbfgs { options: tight, ..Default::default() });
            let solvers: [&dyn Deembedder; 2] = [&lm, &lbfgs];
            for solver in solvers {
                let d = deembed(&emb, solver, &z).unwrap();
                let zn: f64 = z.iter().map(|v| v * v).sum::<f64>().sqrt();
                let tol = if solver.name() == "lm" { 1e-7 } else { 1e-3 };
                prop_assert!(d.report.residual <= tol * zn, "{} {:?}: residual {} from {} ({:?})", solver.name(), bandwidth, d.report.residual, d.report.initial_residual, d.report.termination);
                // The known point is recovered (not merely a point no worse than
                // the start, which the fallback to the start guarantees anyway):
                // within a small fraction of the atoms' length scale.
                let scale = (0..emb.n_atoms()).map(|j| emb.length_scale(j)).fold(f64::INFINITY, f64::min).sqrt();
                let dist = d.coords.iter().zip(&c).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
                let ctol = if solver.name() == "lm" { 1e-4 } else { 5e-2 };
                prop_assert!(dist <= ctol * scale, "{} {:?}: recovered {:?}, expected {:?} (distance {} of scale {})", solver.name(), bandwidth, d.coords, c, dist, scale);
            }
        }
    }
}
