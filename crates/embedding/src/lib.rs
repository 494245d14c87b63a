//! Embeddings of reduced descriptor coordinates: the [`Embedding`] trait and
//! the diffusion embedding of paper §3.2 ([`DiffusionEmbedding`]).
//!
//! An embedding is fitted on the N training atoms `c_1..c_N` (r × N, the
//! reduced coordinates from `modlat-dictionary`) of **one** shape, maps any
//! `c ∈ R^r` to `e(c) ∈ R^D`, gives its embedding matrix `E` (D × N, column i
//! is `e(c_i)`) and the analytic Jacobian `∂e/∂c` (D × r) used by the
//! de-embedding solvers. PCA / MDS / LLE baselines implement the same trait.
//!
//! Key decision: the default bandwidth is the authors' local scaling
//! (docs/method.md §3, §9: cond(E) ~1e2–1e4 instead of 1e12+ for the global ε),
//! with k = [`DEFAULT_K`] neighbours; the kernel uses log-sum-exp on
//! difference-form distances.
//!
//! ```
//! use faer::Mat;
//! use modlat_embedding::{DiffusionEmbedding, DiffusionOptions, Embedding};
//! let atoms = Mat::from_fn(2, 12, |k, j| ((j + 1) as f64 * (k + 1) as f64 * 0.37).sin());
//! let emb = DiffusionEmbedding::fit(atoms.as_ref(), &DiffusionOptions { k: 4, ..Default::default() }).unwrap();
//! let e = emb.embed(&[0.1, -0.2]).unwrap();
//! assert!((e.iter().sum::<f64>() - 1.0).abs() < 1e-12);
//! ```

mod diffusion;
mod error;
mod kernels;
mod lle;
mod mds;
mod pca;
mod traits;

pub use diffusion::{Bandwidth, DEFAULT_K, DiffusionEmbedding, DiffusionOptions, LOGIT_FLOOR};
pub use error::EmbeddingError;
pub use kernels::column_sq_distances;
pub use lle::{LleEmbedding, LleOptions};
pub use mds::{MdsEmbedding, MdsOptions};
pub use pca::{PcaEmbedding, PcaOptions};
pub use traits::{Embedding, EmbeddingState};

/// Rebuilds a boxed embedding from a stored [`EmbeddingState`], dispatching on
/// its `kind`. Embeddings added later register their kind here.
pub fn embedding_from_state(state: &EmbeddingState) -> Result<Box<dyn Embedding>, EmbeddingError> {
    match state.kind.as_str() {
        "diffusion" => Ok(Box::new(DiffusionEmbedding::from_state(state)?)),
        "pca" => Ok(Box::new(PcaEmbedding::from_state(state)?)),
        "mds" => Ok(Box::new(MdsEmbedding::from_state(state)?)),
        "lle" => Ok(Box::new(LleEmbedding::from_state(state)?)),
        other => Err(EmbeddingError::BadState { what: format!("unknown embedding kind '{other}'") }),
    }
}
