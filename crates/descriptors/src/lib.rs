//! Descriptor functions on a shape: HKS, WKS, SI-HKS, multi-scale mean and
//! Gaussian curvature, contextual features (principal curvatures, local PCA,
//! shape diameter function), indicator / soft-region functions and user functions,
//! behind one [`Descriptor`] trait, composed by a short spec language.
//!
//! Every result is a [`Descriptors`]: a |V| × n `f64` matrix (rows are
//! vertices) with one named [`Column`] per descriptor, e.g. `hks[t=154.5]`.
//! Spectra follow `modlat-laplace`: `L φ = λ M φ`, L positive semi-definite,
//! eigenvalues ascending, eigenvectors M-orthonormal.
//!
//! Key decisions:
//! * Each family takes the weakest input that serves ([`DescriptorInput`]):
//!   HKS/WKS/SI-HKS read the spectrum only, curvature reads the mesh and
//!   [`Operators`] (`L`, `M`, and one symbolic sparse Cholesky of `M + tL`
//!   shared by every diffusion time: the `modlat_laplace::Pencil`).
//! * A spec (`hks:50,wks:50,curv:50`, or TOML) is first *resolved* into a
//!   [`ResolvedSpec`] holding the absolute times / energies / σ. Resolve on
//!   one shape (the source) and compute the same `ResolvedSpec` on others:
//!   default scales depend on the spectrum, so re-resolving per shape would
//!   break correspondence.
//! * Spectral families are dense products `(Φ∘Φ) C` with a k × n coefficient
//!   matrix; families run in parallel (rayon), curvature scales too. The
//!   `*_observed` forms ([`compute_all_observed`],
//!   [`ResolvedSpec::compute_observed`], [`DescriptorSpec::compute_observed`])
//!   report every finished family to a `modlat_observe::Observer`.
//!
//! ```
//! use modlat_descriptors::{DescriptorInput, DescriptorSpec, Operators};
//! use modlat_laplace::{MassKind, Spectrum, SpectrumOptions};
//! # let mesh = modlat_mesh::TriMesh::new(
//! #     vec![[0.,0.,0.],[1.,0.,0.],[0.,1.,0.],[0.,0.,1.]], vec![[0,2,1],[0,1,3],[0,3,2],[1,2,3]]).unwrap();
//! let spectrum = Spectrum::compute(&mesh, 4, &SpectrumOptions::default()).unwrap();
//! let ops = Operators::new(&mesh, MassKind::Barycentric).unwrap();
//! let input = DescriptorInput::new().with_mesh(&mesh).with_spectrum(&spectrum).with_operators(&ops);
//! let spec: DescriptorSpec = "hks:3,wks:2,curv:2@t=[0.01,0.1]".parse().unwrap();
//! let (descriptors, resolved) = spec.compute(&input).unwrap();
//! assert_eq!(descriptors.values.nrows(), 4);
//! assert_eq!(descriptors.len(), 7);
//! assert_eq!(resolved.n_columns(), 7);
//! assert!(descriptors.columns[0].name.starts_with("hks[t="));
//! ```

mod contextual;
mod curvature;
mod diffusion;
mod error;
mod geodesic_features;
mod input;
mod regions;
mod resolve;
mod set;
mod spec;
mod spectral;
mod spin;
#[cfg(test)]
mod test_shapes;

pub use contextual::{
    FaceBvh, LocalPca, PrincipalCurvatures, ShapeDiameter, principal_from_mean_gauss, shape_diameter,
};
pub use curvature::{
    GaussCurvature, MeanCurvature, default_curvature_times, gaussian_curvature, mean_curvature, vertex_normals,
};
pub use diffusion::{GROUP_SPREAD, HeatSolver, SHIFTED_TOL};
pub use error::DescriptorError;
pub use geodesic_features::{
    ANGLE_BINS, AverageGeodesic, DISTANCE_BINS, GEODESIC_SAMPLES, GeodesicSamples, GeodesicShapeContext,
    farthest_point_samples,
};
pub use input::{Descriptor, DescriptorInput, Operators};
pub use regions::{FaceLabels, Indicator, UserFunctions};
pub use resolve::{ResolvedFamily, ResolvedSpec, compute_all, compute_all_observed};
pub use set::{CONSTANT_RELATIVE_RANGE, Column, Descriptors, Split, holdout_every};
pub use spec::{DescriptorSpec, FamilyKind, FamilySpec};
pub use spectral::{Hks, SIHKS_PER_OCTAVE, SiHks, WKS_VARIANCE, Wks, ZERO_EIGENVALUE_RELATIVE};
pub use spin::{SPIN_ALPHA_BINS, SPIN_BETA_BINS, SpinImages};
