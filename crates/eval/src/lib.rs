//! Error metrics of descriptor transfer (paper §4.1, docs/method.md §7). This
//! crate knows no method: it compares matrices of functions (|V| × m, rows are
//! vertices, f64) given a ground-truth correspondence.
//!
//! * [`Correspondence`]: vertex pairs (identity for shared connectivity, a
//!   dense target-per-source map, or sparse `.vts` index lists), 0-based.
//! * [`relative_errors_percent`]: `100 · ‖T(f_k) − f̃_k‖ / ‖f_k‖` per function
//!   on the compared vertices: the cross-error CE (or self-error SE with S̃ = S).
//! * [`map_baseline_errors_percent`]: the same for transport by the map itself
//!   (the identity-map baseline on shared connectivity).
//! * [`column_errors_percent`]: the same on matrices with the same rows (no
//!   correspondence), e.g. the self-error of a reconstruction.
//! * [`transfer_errors`]: carries functions with any [`modlat_transfer::Transfer`]
//!   and scores them: the one evaluation of every method behind the seam.
//! * [`ErrorSummary`]: mean (the paper's number), median, max.
//! * [`segmentation_scores`]: the partition metrics of the Princeton
//!   Segmentation Benchmark (Rand index error, Hamming distance, GCE, LCE)
//!   between two per-face labellings, by face count or any face weights.
//!
//! Key decision: errors normalise by the *source* function's norm, as the
//! paper's formula does, restricted to the compared vertices.
//!
//! ```
//! use faer::Mat;
//! use modlat_eval::{Correspondence, ErrorSummary, relative_errors_percent};
//! let f = Mat::from_fn(4, 2, |i, j| (i + j) as f64 + 1.0);
//! let e = relative_errors_percent(f.as_ref(), f.as_ref(), f.as_ref(), &Correspondence::identity(4)).unwrap();
//! assert_eq!(ErrorSummary::of(&e).unwrap().max, 0.0);
//! ```

mod correspondence;
mod error;
mod errors;
mod segmentation;

pub use correspondence::Correspondence;
pub use error::EvalError;
pub use errors::{
    ErrorSummary, TransferErrors, column_errors_percent, map_baseline_errors_percent, relative_errors_percent,
    transfer_errors,
};
pub use segmentation::{SegmentationScores, segmentation_scores};
