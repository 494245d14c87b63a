//! Geodesic distances on triangle meshes.
//!
//! * [`EdgeGraph`] / [`dijkstra`]: exact shortest paths along mesh edges
//!   (Euclidean edge lengths), from one source, from the nearest of a set, from
//!   each of a set of landmarks (a |V| × s matrix, rayon across sources), or
//!   from one source to a few targets with an early stop. An edge path is
//!   never shorter than the geodesic of the polyhedral surface; on a regular
//!   triangulation it zig-zags at every scale, so its relative excess (the
//!   metrication error, a few percent) does not vanish under refinement. The
//!   correspondence benchmarks (Kim et al. 2011 and their successors)
//!   evaluate point maps with distances of this kind, whose error is far
//!   below the errors they measure.
//! * [`HeatSolver`] / [`heat_distances`]: the heat method (Crane, Weischedel
//!   & Wardetzky 2013) on the cotangent Laplacian and mass of
//!   `modlat-laplace`, with `t = h²` (mean edge length squared) by default.
//!   The solver factorises its two matrices once and answers any number of
//!   source sets; the function is the one-shot form.
//!
//! Key decision: an algorithm takes the weakest input it needs (a
//! [`modlat_mesh::TriMesh`]) and comes as a reusable solver beside a one-shot
//! function. Distances are in the units of the mesh coordinates;
//! vertices on a connected component without a source get `f64::INFINITY`.
//!
//! ```
//! use modlat_geodesic::{EdgeGraph, HeatOptions, HeatSolver};
//! let mesh = modlat_mesh::primitives::grid(10, 10, 1.0, 1.0);
//! let graph = EdgeGraph::new(&mesh);
//! let d = graph.distances(0).unwrap();
//! assert!((d[10] - 1.0).abs() < 1e-12); // along the bottom edge
//! let heat = HeatSolver::new(&mesh, &HeatOptions::default()).unwrap();
//! let h = heat.distances(&[0]).unwrap();
//! assert_eq!(h[0], 0.0);
//! assert!((h[10] - 1.0).abs() < 0.1);
//! ```

mod error;
mod graph;
mod heat;

pub use error::GeodesicError;
pub use graph::{EdgeGraph, dijkstra};
pub use heat::{HeatOptions, HeatSolver, heat_distances};
