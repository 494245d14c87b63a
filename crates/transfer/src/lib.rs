//! The transfer seam: one trait for every way of carrying functions from one
//! shape to another, and point maps whose direction is part of their type.
//!
//! * [`Transfer`]: carries an |V_A| × m matrix of functions on shape A (rows
//!   are vertices, one column per function, f64) to |V_B| × m on shape B and
//!   says what it did ([`Transferred`]: values, one [`FunctionReport`] per
//!   function, the [`ValueRange`] the values are in). Latent transport (plain
//!   and efficient), functional maps and point maps implement it, so an
//!   evaluation loop or an application (segmentation, video) is written once.
//! * [`PointMap`]: for every vertex of the shape it maps *from*, one vertex of
//!   the shape it maps *to*. [`PointMap::pull_back`] moves functions the other
//!   way (functions on `to` become functions on `from`), so carrying functions
//!   A → B takes a map B → A; [`PullBack`] is that [`Transfer`].
//!
//! Key decision: the direction of a map is in its field names and methods
//! (`from`, `to`, `image`), never in a convention to remember; a map of the
//! wrong direction is a shape error naming both counts.
//!
//! ```
//! use faer::Mat;
//! use modlat_transfer::{PointMap, PullBack, Transfer};
//! // Shape B (3 vertices) → shape A (2 vertices).
//! let b_to_a = PointMap::new(vec![1, 0, 1], 2).unwrap();
//! let transfer = PullBack::new(b_to_a);
//! let f_on_a = Mat::from_fn(2, 1, |i, _| [10.0, 20.0][i]);
//! let moved = transfer.transfer(f_on_a.as_ref()).unwrap();
//! assert_eq!(moved.values.col_as_slice(0), &[20.0, 10.0, 20.0]);
//! ```

mod error;
mod pointmap;
mod transfer;

pub use error::TransferError;
pub use pointmap::{PointMap, PullBack};
pub use transfer::{FunctionReport, Transfer, Transferred, ValueRange, check_functions};
