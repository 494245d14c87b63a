//! Regression tests named after the bug they pin down.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use faer::{Mat, MatMut, MatRef};
use modlat_deembed::{
    DeembedError, Deembedder, Lbfgs, LevenbergMarquardt, SolverOptions, StartRule, Termination, deembed,
};
use modlat_embedding::{
    DiffusionEmbedding, DiffusionOptions, Embedding, EmbeddingError, EmbeddingState, PcaEmbedding, PcaOptions,
};

/// The default start rule used to read the target as weights over the N
/// atoms, which indexed past the end of z for embeddings with D < N (PCA, MDS,
/// LLE) and panicked.
#[test]
fn default_start_rule_works_for_an_embedding_with_fewer_dimensions_than_atoms() {
    let atoms = Mat::from_fn(3, 12, |k, j| ((j + 1) as f64 * (k + 2) as f64 * 0.31).sin());
    let pca = PcaEmbedding::fit(atoms.as_ref(), &PcaOptions { dim: Some(2), ..Default::default() }).unwrap();
    assert!(pca.embed_dim() < pca.n_atoms());
    let target = pca.embed(&[0.2, -0.1, 0.3]).unwrap();
    let solver = LevenbergMarquardt { options: SolverOptions::default() };
    let result = deembed(&pca, &solver, &target);
    assert!(result.is_ok(), "{result:?}");
}

/// A diffusion embedding that fails (a named [`EmbeddingError`]) at any point
/// farther than `radius` from `centre`: a solve that starts inside and steps
/// out meets the error inside its iteration (in L-BFGS, inside the line search).
#[derive(Debug)]
struct FailsFarOut {
    inner: DiffusionEmbedding,
    centre: Vec<f64>,
    radius: f64,
}

impl FailsFarOut {
    fn check(&self, c: &[f64]) -> Result<(), EmbeddingError> {
        let d2: f64 = c.iter().zip(&self.centre).map(|(a, b)| (a - b) * (a - b)).sum();
        if d2 > self.radius * self.radius {
            return Err(EmbeddingError::NonFinite { what: "test: point out of the test region", index: 0 });
        }
        Ok(())
    }
}

impl Embedding for FailsFarOut {
    fn kind(&self) -> &'static str {
        "fails-far-out"
    }
    fn coord_dim(&self) -> usize {
        self.inner.coord_dim()
    }
    fn embed_dim(&self) -> usize {
        self.inner.embed_dim()
    }
    fn n_atoms(&self) -> usize {
        self.inner.n_atoms()
    }
    fn atoms(&self) -> MatRef<'_, f64> {
        self.inner.atoms()
    }
    fn matrix(&self) -> MatRef<'_, f64> {
        self.inner.matrix()
    }
    fn embed_into(&self, c: &[f64], out: &mut [f64]) -> Result<(), EmbeddingError> {
        self.check(c)?;
        self.inner.embed_into(c, out)
    }
    fn embed_jacobian_into(&self, c: &[f64], out: &mut [f64], jacobian: MatMut<'_, f64>) -> Result<(), EmbeddingError> {
        self.check(c)?;
        self.inner.embed_jacobian_into(c, out, jacobian)
    }
    fn embed_residual_gradient(
        &self,
        c: &[f64],
        target: &[f64],
        out: &mut [f64],
        grad: &mut [f64],
    ) -> Result<f64, EmbeddingError> {
        self.check(c)?;
        self.inner.embed_residual_gradient(c, target, out, grad)
    }
    fn length_scale(&self, atom: usize) -> f64 {
        self.inner.length_scale(atom)
    }
    fn to_state(&self) -> EmbeddingState {
        self.inner.to_state()
    }
}

fn line_atoms() -> DiffusionEmbedding {
    let atoms = Mat::from_fn(2, 12, |k, j| ((j + 1) as f64 * (k + 1) as f64 * 0.37).sin());
    DiffusionEmbedding::fit(atoms.as_ref(), &DiffusionOptions { k: 4, ..Default::default() }).unwrap()
}

/// L-BFGS turned every argmin error into `Other("stalled: …")` with zero
/// iterations and evaluations and the start point: an embedding that failed
/// part-way through a solve passed for a solver that merely stopped.
#[test]
fn lbfgs_propagates_embedding_errors_met_during_the_solve() {
    let inner = line_atoms();
    let target = inner.embed(&[0.2, 0.1]).unwrap();
    let (start, _) = modlat_deembed::nearest_atom(&inner, &target).unwrap();
    let centre: Vec<f64> = inner.atoms().col(start).iter().copied().collect();
    // The start (the nearest atom, nudged by 1e-6 √ε) is inside; any real step leaves.
    let failing = FailsFarOut { inner, centre: centre.clone(), radius: 1e-4 };
    let solver = Lbfgs { options: SolverOptions { start: StartRule::NearestAtom, ..Default::default() }, memory: 7 };
    let scale = failing.length_scale(start);
    let result = solver.solve(&failing, &target, &centre, scale);
    assert!(
        matches!(result, Err(DeembedError::Embedding(EmbeddingError::NonFinite { .. }))),
        "expected the embedding error, got {result:?}"
    );
    let result = deembed(&failing, &solver, &target);
    assert!(matches!(result, Err(DeembedError::Embedding(_))), "{result:?}");
}

/// The counts and the termination of an L-BFGS solve say what was done:
/// iterations and evaluations are those of the run, and argmin's reasons map to
/// the matching [`Termination`] (iteration limit, cost test).
#[test]
fn lbfgs_reports_its_counts_and_maps_argmin_terminations() {
    let emb = line_atoms();
    let target = emb.embed(&[0.2, 0.1]).unwrap();
    let (start, _) = modlat_deembed::nearest_atom(&emb, &target).unwrap();
    let c0: Vec<f64> = emb.atoms().col(start).iter().copied().collect();
    let scale = emb.length_scale(start);
    // Two iterations allowed, never converged by the other tests.
    let capped = SolverOptions { max_iters: 2, ftol: 0.0, gtol: 0.0, ..Default::default() };
    let (_, stats) = Lbfgs { options: capped, memory: 7 }.solve(&emb, &target, &c0, scale).unwrap();
    assert_eq!(stats.termination, Termination::MaxIterations);
    assert_eq!(stats.iterations, 2);
    // Start point, gradient and at least one line-search trial per iteration.
    assert!(stats.evaluations >= 3, "{stats:?}");
    // A huge cost tolerance stops at the first iteration by the cost test.
    let loose = SolverOptions { ftol: 1e3, gtol: 0.0, ..Default::default() };
    let (_, stats) = Lbfgs { options: loose, memory: 7 }.solve(&emb, &target, &c0, scale).unwrap();
    assert_eq!(stats.termination, Termination::CostTolerance, "{stats:?}");
    assert_eq!(stats.iterations, 1);
    // A huge gradient tolerance stops by the gradient test.
    let loose = SolverOptions { gtol: 1e3, ..Default::default() };
    let (_, stats) = Lbfgs { options: loose, memory: 7 }.solve(&emb, &target, &c0, scale).unwrap();
    assert_eq!(stats.termination, Termination::GradientTolerance, "{stats:?}");
}
