//! De-embedding `d(z) = argmin_c ‖e(c) − z‖²` (paper §3.5, eq. 9;
//! docs/method.md §5, §9) for any [`modlat_embedding::Embedding`].
//!
//! * [`Deembedder`]: one solve from a start point; [`LevenbergMarquardt`]
//!   (written here on the normal equations of the analytic Jacobian's
//!   nonzero rows; the experiments' solver) and [`Lbfgs`] (argmin's L-BFGS on
//!   the embedding's fused residual gradient, the analogue of the paper's
//!   `fminunc` and the CLI's default).
//! * [`deembed`]: starts at the nearest atom `argmin_j ‖E_j − z‖` (then, by
//!   default, at the z-weighted atom barycentre, keeping the better) and
//!   returns the coordinates with a [`DeembedReport`] (iterations, residual,
//!   [`Termination`] as data, never as an error).
//!
//! Key decision: Levenberg–Marquardt rather than Gauss–Newton, because the
//! local-scaling objective has kinks where a neighbour set changes; a
//! proximal term `reg² ‖c − c₀‖² / ε₀` towards the start is on by default
//! ([`DEFAULT_PROXIMAL`]), because a transported target lies off the image of
//! the embedding and the plain least-squares minimiser over-fits it.
//!
//! ```
//! use faer::Mat;
//! use modlat_embedding::{DiffusionEmbedding, DiffusionOptions, Embedding};
//! use modlat_deembed::{deembed, LevenbergMarquardt, SolverOptions};
//! let atoms = Mat::from_fn(2, 12, |k, j| ((j + 1) as f64 * (k + 1) as f64 * 0.37).sin());
//! let emb = DiffusionEmbedding::fit(atoms.as_ref(), &DiffusionOptions { k: 4, ..Default::default() }).unwrap();
//! let z = emb.embed(&[0.2, 0.1]).unwrap();
//! // Exact inversion: no proximal term.
//! let exact = SolverOptions { proximal: None, ..Default::default() };
//! let d = deembed(&emb, &LevenbergMarquardt { options: exact }, &z).unwrap();
//! assert!(d.report.residual < 1e-8);
//! ```

mod error;
mod lbfgs;
mod lm;
mod report;
mod solver;

pub use error::DeembedError;
pub use lbfgs::Lbfgs;
pub use lm::LevenbergMarquardt;
pub use report::{DeembedReport, Deembedding, Termination};
pub use solver::{
    DEFAULT_PROXIMAL, DEFAULT_REACH, Deembedder, EXACT_START_RELATIVE, SolveStats, SolverOptions, StartRule, deembed,
    nearest_atom,
};

#[cfg(test)]
mod tests;
