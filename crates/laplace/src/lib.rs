//! Laplace–Beltrami operators on triangle meshes and their spectra.
//!
//! * [`cotan_laplacian`]: the cotangent stiffness matrix `L` (|V| × |V|,
//!   symmetric, **positive semi-definite**, `L · 1 = 0`).
//! * [`mass_matrix`]: lumped barycentric, mixed Voronoi or Galerkin mass `M`.
//! * [`eigs`]: the `k` smallest pairs of `L φ = λ M φ` by shift-invert block
//!   Lanczos on a sparse Cholesky factor of `L − σM` (pure Rust, on faer), with
//!   a dense fallback for small problems (`k > |V| / 4` on a mesh whose dense
//!   |V| × |V| matrices exceed [`EigsOptions::dense_max_bytes`] is refused);
//!   [`eigs_observed`] reports its progress to a `modlat_observe::Observer`.
//! * [`Pencil`]: `L` and `M` on one pattern with one shared symbolic
//!   factorisation, for factoring `L − σM` or the heat step `M + tL`.
//! * [`robust_laplacian`] / [`point_cloud_laplacian`]: the tufted-cover, intrinsic-Delaunay
//!   Laplacian of Sharp & Crane 2020 for non-manifold meshes and point clouds ([`LaplacianKind`]
//!   selects it).
//! * [`Spectrum`]: eigenvalues (ascending), M-orthonormal eigenvectors
//!   (|V| × k, rows are vertices) and the mass matrix they are orthonormal in.
//!
//! Key decision: the stiffness matrix carries the positive sign (the
//! "geometry processing" convention of libigl's `-cotmatrix`), so eigenvalues
//! are non-negative and a mesh with `c` components has `c` zero eigenvalues.
//!
//! ```
//! use modlat_laplace::{MassKind, Spectrum, SpectrumOptions};
//! # let mesh = modlat_mesh::TriMesh::new(
//! #     vec![[0.,0.,0.],[1.,0.,0.],[0.,1.,0.],[1.,1.,0.]], vec![[0,1,2],[1,3,2]]).unwrap();
//! let spectrum = Spectrum::compute(&mesh, 3, &SpectrumOptions::default()).unwrap();
//! assert!(spectrum.evals[0].abs() < 1e-10); // constants span the kernel
//! assert_eq!(spectrum.evecs.nrows(), mesh.n_vertices());
//! ```

mod block;
mod cotan;
mod dense;
mod eigs;
mod error;
mod factor;
mod lanczos;
mod mass;
mod options;
mod pencil;
mod robust;
mod spectrum;

pub use block::relative_residuals;
pub use cotan::cotan_laplacian;
pub use eigs::{eigs, eigs_observed};
pub use error::LaplaceError;
pub use mass::{Mass, MassKind, mass_matrix};
pub use options::{DENSE_MAX_BYTES, EigsMethod, EigsOptions, EigsReport};
pub use pencil::{Cholesky, FactorStructure, Pencil, PencilFactor};
pub use robust::{
    LaplacianKind, RobustOperators, RobustOptions, RobustReport, point_cloud_laplacian, robust_laplacian,
};
pub use spectrum::{Spectrum, SpectrumOptions, SpectrumTimings};

/// Sparse matrices of this crate: compressed sparse column, `usize` indices.
pub type SparseMat = faer::sparse::SparseColMat<usize, f64>;
