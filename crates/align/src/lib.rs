//! Extrinsic point maps between shapes that share a pose (the meshes of a
//! category whose surfaces overlap once aligned: furniture, vases, busts,
//! and, with the non-rigid step, animals and humans in similar poses).
//!
//! Three maps, each a coarser one refined:
//! * [`rigid_point_map`]: both meshes centred and scaled to unit area, the
//!   target rigidly aligned onto the source (the best of nine starts — the
//!   identity and the principal axes of the target onto those of the source
//!   with every sign pattern — by mean symmetric nearest-neighbour distance
//!   after a few rounds of ICP, then more rounds on the best);
//! * [`affine_point_map`]: that, then rounds of affine ICP on symmetric
//!   nearest-neighbour matches (per-axis scale and shear: shapes of a category
//!   differ in proportions);
//! * [`deform_point_map`]: that, then a smooth displacement of the target in
//!   its own first Laplace–Beltrami eigenfunctions fitted to symmetric
//!   matches, coarse to fine (the non-rigid ICP of Amberg et al. 2007 with the
//!   displacement in a spectral basis).
//!
//! Every vertex of the target then goes to its nearest source vertex: the
//! result is a [`PointMap`] from the target to the source, whose pull-back
//! carries source functions to the target. Each map comes with an
//! [`AlignReport`]: per stage the rounds run, the residual and why the stage
//! stopped ([`Stop`]). The rounds are the method's budget, not a tolerance:
//! a stage that ends with its matches still changing reports
//! [`Stop::RoundLimit`] and the number that changed; callers that need a
//! settled alignment check it. Nearest neighbours go through modlat-fmap's
//! exact k-d tree.
//!
//! ```
//! use modlat_align::{RigidOptions, rigid_point_map};
//! let a = modlat_mesh::primitives::grid(12, 6, 2.0, 1.0)
//!     .map_positions(|p| [p[0], p[1], 0.3 * p[0] * p[0] + 0.2 * p[1].powi(3)])?;
//! let b = a.map_positions(|p| [p[1] + 1.0, -p[0], p[2]])?; // a quarter turn and a shift
//! let aligned = rigid_point_map(&a, &b, &RigidOptions::default())?;
//! assert!(aligned.map.images().iter().enumerate().all(|(i, &j)| i == j));
//! assert!(aligned.report.residual < 1e-9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod deform;
mod error;
mod points;
mod rigid;

pub use deform::{AffineOptions, DeformOptions, affine_point_map, deform_point_map};
pub use error::AlignError;
pub use rigid::{RigidOptions, rigid_point_map};

use modlat_transfer::PointMap;
use serde::{Deserialize, Serialize};

/// Why a stage of rounds ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stop {
    /// The nearest-neighbour matches of the last round equalled those of
    /// the round before: the alignment is a fixed point of its matching
    /// (the rigid and deformation stages stop there; more rounds would
    /// change nothing).
    MatchesFixed,
    /// The configured rounds ran out while matches were still changing
    /// ([`StageReport::changed`] of them in the last round).
    RoundLimit,
}

/// What one stage of rounds did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StageReport {
    /// Rounds of matching and fitting run.
    pub rounds: usize,
    /// Mean symmetric nearest-neighbour distance (area-weighted, in units of
    /// the unit-area shapes) at the stage's last matching.
    pub residual: f64,
    /// Matches (vertex → nearest vertex, both directions) that changed in the last round.
    pub changed: usize,
    /// Why the stage ended.
    pub stop: Stop,
}

/// The rigid stage: which start won and how it was refined.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RigidReport {
    /// The start kept: 0 the identity, 1–8 the principal-axis frames (sign
    /// patterns in binary order).
    pub start: usize,
    /// Mean symmetric nearest-neighbour distance of every start after its first rounds.
    pub start_residuals: Vec<f64>,
    /// The refinement of the best start.
    pub refine: StageReport,
    /// The rotation (or reflection, when that fits better) `R` and
    /// translation `t` of the result, `x ↦ R x + t`, between the centred
    /// unit-area target and the centred unit-area source.
    pub rotation: [[f64; 3]; 3],
    /// See `rotation`.
    pub translation: [f64; 3],
}

/// Everything an alignment did, stage by stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlignReport {
    /// The rigid alignment every map starts from.
    pub rigid: RigidReport,
    /// The affine rounds (`None` when none ran).
    pub affine: Option<StageReport>,
    /// The displacement, one stage per basis size (empty without one).
    pub deform: Vec<(usize, StageReport)>,
    /// Mean symmetric nearest-neighbour distance of the final alignment.
    pub residual: f64,
}

/// A point map from the target to the source with the report of the alignment behind it.
#[derive(Debug, Clone)]
pub struct Aligned {
    /// For every target vertex, its source vertex.
    pub map: PointMap,
    /// What the alignment did.
    pub report: AlignReport,
}
