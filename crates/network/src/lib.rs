//! Maps across a collection through a consistent latent functional basis
//! per member.
//!
//! Every member i gets a basis `Y_i` (K × m) of an m-dimensional latent
//! function space, expressed in its own first K Laplace–Beltrami
//! eigenfunctions, such that the functional map between any two members is
//! `C_ij ≈ Y_j Y_i⁺` — maps that agree around every cycle by construction.
//! The bases come from the given maps of a sparse map graph
//! ([`crate::latent`]: Wang, Huang & Guibas 2013, as Consistent ZoomOut uses
//! it; consistency-based weights, [`crate::weights`]), rotated to the
//! canonical consistent latent basis (Huang et al. 2019, *Limit Shapes*),
//! and refined by Consistent ZoomOut's spectral upsampling ([`sync`]). A
//! new member is solved against the fixed bases of the others through its
//! maps to a few of them, the failed ones outvoted ([`add`]), so an add
//! costs the same at any n. Point maps are nearest neighbours between the
//! embeddings `Φ_i Y_i` and `Φ_j Y_j` ([`collection_map`], with its cycle
//! consistency and a confidence); functions move along them
//! ([`CollectionTransfer`], a `modlat_transfer::Transfer`).
//!
//! The crate knows no mesh format and no pairwise method: the caller (the
//! `modlat` façade) computes the pairwise point maps and passes them in.
//! [`store`] has the versioned bytes of a member's files.
//!
//! ```
//! use faer::Mat;
//! use modlat_network::{Edge, MemberShape, NetworkOptions, sync};
//! // Three "shapes" sharing one spectrum (a path graph's eigenvectors); the maps are identities.
//! let n = 40;
//! let evecs = Mat::from_fn(n, 8, |v, j| {
//!     let x = std::f64::consts::PI * (v as f64 + 0.5) / n as f64;
//!     (if j == 0 { 1.0 } else { 2f64.sqrt() * (j as f64 * x).cos() }) / (n as f64).sqrt()
//! });
//! let shape = MemberShape::new(
//!     evecs,
//!     (0..8).map(|j| (j * j) as f64).collect(),
//!     vec![1.0; n],
//!     (0..n).map(|v| [v as f64, 0.0, 0.0]).collect(),
//! )?;
//! let id: Vec<usize> = (0..n).collect();
//! let edges = vec![
//!     Edge { from: 0, to: 1, map: id.clone() },
//!     Edge { from: 1, to: 2, map: id.clone() },
//!     Edge { from: 2, to: 0, map: id.clone() },
//! ];
//! let options = NetworkOptions { k_start: 4, k_end: 8, step: 2, samples: 20, ..Default::default() };
//! let synced = sync(&[&shape, &shape, &shape], &edges, &options)?;
//! assert_eq!(synced.bases[0].nrows(), 8);
//! # Ok::<(), modlat_network::NetworkError>(())
//! ```

mod add;
mod error;
mod fmaps;
pub mod latent;
mod linalg;
mod maps;
mod member;
mod options;
pub mod store;
mod sync;
pub mod weights;

pub use add::{AddEdge, AddResult, Fixed, add};
pub use error::NetworkError;
pub use fmaps::{fmap_of_point_map, fmap_of_samples};
pub use latent::{canonicalize, edge_residuals, latent_basis};
pub use maps::{CollectionMap, CollectionTransfer, Embedded, collection_map, point_map};
pub use member::{
    MemberShape, SIGNATURE_EIGENVALUES, choose_neighbours, farthest_points, map_graph, signature_distance,
};
pub use options::NetworkOptions;
pub use sync::{Edge, Synced, embedding, sync};
pub use weights::{cycle_weights, residual_weights};
