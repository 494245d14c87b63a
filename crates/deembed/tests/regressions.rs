//! Regression tests named after the bug they pin down.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use faer::Mat;
use modlat_deembed::{LevenbergMarquardt, SolverOptions, deembed};
use modlat_embedding::{Embedding, PcaEmbedding, PcaOptions};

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
