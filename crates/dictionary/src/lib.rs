//! SVD dictionary of one shape's training descriptors (paper §3.4,
//! docs/method.md §1–2).
//!
//! * [`min_max_normalize`]: every descriptor to `[0, 1]` on its own shape; a
//!   constant descriptor is an error, not a division by zero.
//! * [`Dictionary::fit`]: thin SVD `F = U S Vᵀ` of the |V| × N training matrix
//!   (rows are vertices), rank `r = min(N, max_rank, numerical rank)` with a
//!   relative singular-value cut-off; returns the reduced training coordinates
//!   `C = U_rᵀ F` (r × N) and the projection loss of every descriptor.
//! * [`Dictionary::encode`] / [`Dictionary::decode`]: `c = U_rᵀ f`, `f ≈ U_r c`.
//!
//! Key decision: the rank is capped at the *numerical* rank as well as at 60
//! (docs/method.md §9), and by default the SVD goes through the N × N Gram matrix
//! (fast for |V| ≫ N; the cut-off of 1e-6 is far above what squaring loses).
//!
//! ```
//! use faer::Mat;
//! use modlat_dictionary::{Dictionary, DictionaryOptions, min_max_normalize};
//! let raw = Mat::from_fn(100, 6, |i, j| ((i as f64) * 0.05 * (j + 1) as f64).sin());
//! let f = min_max_normalize(raw.as_ref()).unwrap();
//! let (dict, coords, report) = Dictionary::fit(f.as_ref(), &DictionaryOptions::default()).unwrap();
//! assert_eq!(coords.nrows(), dict.rank());
//! assert!(report.max_loss() < 1e-6);
//! ```

mod dictionary;
mod error;
mod normalize;

pub use dictionary::{Dictionary, DictionaryOptions, DictionaryReport, MIN_GRAM_CUTOFF, SvdMethod};
pub use error::DictionaryError;
pub use normalize::{CONSTANT_TOLERANCE, clip_quantiles, min_max_normalize};
