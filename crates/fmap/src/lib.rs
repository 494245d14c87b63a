//! Functional maps (Ovsjanikov et al. 2012): the classical baseline of the
//! paper's Table 1, the ground-truth floor, and point-to-point recovery.
//!
//! * [`FunctionalMap::fit`]: `C` (k̃ × k) from descriptor preservation and
//!   Laplacian commutativity, `min ‖C A − B‖² + w ‖C Λ − Λ̃ C‖²` with
//!   `A = Φᵀ M F`, `B = Φ̃ᵀ M̃ F̃`, solved in closed form one row at a time
//!   (the problem decouples; derivation in the `fit` module docs).
//! * [`FunctionalMap::transport`]: a source function `f` (|V| entries) goes
//!   to `Φ̃ C Φᵀ M f` on the target (the M-orthogonal projection `Φᵀ M` is
//!   `Φ⁺` for M-orthonormal `Φ`).
//! * [`ground_truth_map`] / [`landmark_map`]: the best map on the same bases
//!   given the true correspondence (a full vertex map, or `.vts` landmark
//!   pairs by least squares): the error it leaves is basis truncation.
//! * [`point_map`]: a target-to-source vertex map from `C` by nearest
//!   neighbours of `Φ̃ C` among the rows of `Φ` (the adjoint form).
//! * [`FunctionalMap::target_to_source`] / [`FunctionalMap::source_to_target`]:
//!   the two point maps (as `modlat_transfer::PointMap`, direction in the
//!   name) that `C` encodes by matching pushed deltas `C Φ[i, :]ᵀ` with
//!   `Φ̃[j, :]ᵀ`; [`FunctionalMap::from_point_map`]: `C` of a point map;
//!   [`zoomout`]: ZoomOut (Melzi et al. 2019) refining any initial point map;
//!   [`discrete_zoomout`]: both directions of a map refined together by the
//!   discrete optimisation of Ren et al. 2021 (bijective ZoomOut).
//! * [`FunctionalMap::fit_energy`]: the modern energy (descriptors, bounded
//!   resolvent Laplacian mask, descriptor commutativity, orientation
//!   preservation of Ren et al. 2018 through [`orientation_operators`]),
//!   minimised exactly with the constant function's image fixed.
//! * [`FunctionalMap::fit_coupled`] / [`FunctionalMap::fit_adjoint`]: the
//!   coupled (Eynard et al. 2016) and adjoint-regularised (Huang & Ovsjanikov
//!   2017) baselines, which estimate both directions of a map together.
//!
//! Conventions: rows are vertices, f64; bases are the first `k` columns of a
//! [`modlat_laplace::Spectrum`] (`L φ = λ M φ`, eigenvalues ascending,
//! eigenvectors M-orthonormal); `C` maps *source* coefficients to *target*
//! coefficients; point maps are stored target → source (`Π f` pulls `f`
//! back).
//!
//! Key decision: the Laplacian weight is normalised (`w = μ ‖B‖² / ‖D‖`,
//! `Dᵢⱼ = (λ̃ᵢ − λⱼ)²`), so one `μ` serves shapes of any scale and any
//! number of descriptors.
//!
//! ```
//! use faer::Mat;
//! use modlat_fmap::{FmapOptions, FunctionalMap};
//! use modlat_laplace::{Spectrum, SpectrumOptions};
//! # let n = 6;
//! # let positions: Vec<[f64; 3]> = (0..2 * n)
//! #     .map(|i| { let t = (i % n) as f64 / n as f64 * std::f64::consts::TAU; [t.cos(), t.sin(), (i / n) as f64] })
//! #     .collect();
//! # let faces: Vec<[usize; 3]> = (0..n).flat_map(|i| { let j = (i + 1) % n; [[i, j, n + i], [j, n + j, n + i]] }).collect();
//! # let mesh = modlat_mesh::TriMesh::new(positions, faces).unwrap();
//! let spectrum = Spectrum::compute(&mesh, 4, &SpectrumOptions::default()).unwrap();
//! let f = Mat::from_fn(mesh.n_vertices(), 2, |i, j| mesh.positions()[i][j + 1]);
//! let options = FmapOptions::with_k(4);
//! let (fmap, _report) = FunctionalMap::fit(&spectrum, &spectrum, f.as_ref(), f.as_ref(), &options).unwrap();
//! let moved = fmap.transport(&spectrum, &spectrum, f.as_ref()).unwrap();
//! assert_eq!(moved.nrows(), mesh.n_vertices());
//! ```

mod basis;
mod coupled;
mod discrete;
mod energy;
mod error;
mod fit;
mod kdtree;
mod orient;
mod pipeline;
mod pointmap;
mod seam;
mod truth;
mod zoomout;

pub use basis::{project, reconstruct};
pub use coupled::{
    AdjointOptions, CoupledOptions, CoupledReport, SYLVESTER_ACCEPTED, SYLVESTER_TOLERANCE, SylvesterReport,
    adjoint_coefficients, coupled_coefficients, solve_sylvester_masked,
};
pub use discrete::{Discrete, DiscreteOptions, DiscreteReport, discrete_zoomout};
pub use energy::{EnergyReport, FmapEnergy, LaplacianMask, OrientationOperators, laplacian_mask};
pub use error::FmapError;
pub use fit::{FitReport, FmapOptions, FunctionalMap, MAX_JOINT_UNKNOWNS};
pub use orient::orientation_operators;
pub use pipeline::{PipelineFit, PipelineOptions, PipelineReport, point_map_between, wks_unit};
pub use pointmap::{NearestSearch, nearest_rows, nearest_rows_by, point_map, pull_back};
pub use seam::FmapTransfer;
pub use truth::{ground_truth_map, landmark_map};
pub use zoomout::{ZoomOut, ZoomOutOptions, ZoomOutReport, nearest_point_map, zoomout};
