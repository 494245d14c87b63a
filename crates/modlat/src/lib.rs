//! modlat: shape correspondence through modular latent spaces
//! (Ganapathi-Subramanian, Diamanti, Guibas, SGP 2018) — the façade.
//!
//! Each shape is handled on its own: a validated mesh and its spectrum
//! ([`Shape`]), descriptors from a spec, and a [`ShapeModule`] (dictionary,
//! diffusion embedding, de-embedder) built from that shape alone. A
//! [`Transfer`] then carries functions between any two shapes:
//! [`transfer`] builds the latent one; functional maps and point maps
//! ([`PullBack`]) implement the same trait. One [`Error`] type; one checked
//! configuration ([`MethodConfig`] → [`Method`]).
//!
//! ```
//! use modlat::{Method, Shape, Transfer};
//! let a = Shape::load(modlat::fixture("wolf0.off"), 100)?;
//! let b = Shape::load(modlat::fixture("wolf1.off"), 100)?;
//! let spec = a.resolve("hks:20,wks:20,curv:10")?;
//! let method = Method::default();
//! let (ma, mb) = (a.module(&spec, &method)?, b.module(&spec, &method)?);
//! let f = a.descriptors(&a.resolve("hks:3")?)?;
//! let moved = modlat::transfer(&ma, &mb, &method)?.transfer(f.values.as_ref())?;
//! assert_eq!(moved.values.nrows(), b.n_vertices());
//! # Ok::<(), modlat::Error>(())
//! ```
//!
//! The component crates are re-exported as modules ([`mesh`], [`io`],
//! [`laplace`], [`descriptors`], [`dictionary`], [`embedding`], [`deembed`],
//! [`latent`], [`collection`], [`fmap`], [`eval`], [`observe`], [`segment`],
//! [`align`]) for work below
//! the façade. [`pointmap::point_map`] and [`segmentation::transfer_labels`]
//! are the point maps and segmentation transfer of `modlat pointmap` and
//! `modlat transfer-seg`, one implementation for every front end.
//!
//! Key decision: the façade adds no algorithm. It fixes the conventions a
//! user would otherwise have to know (descriptor scales resolved once and
//! reused, min-max normalisation owned by the module, the direction of point
//! maps) and leaves every component usable on its own.

mod config;
mod error;
pub mod network;
pub mod pointmap;
pub mod segmentation;
mod shape;

pub use modlat_align as align;
pub use modlat_collection as collection;
pub use modlat_deembed as deembed;
pub use modlat_descriptors as descriptors;
pub use modlat_dictionary as dictionary;
pub use modlat_embedding as embedding;
pub use modlat_eval as eval;
pub use modlat_fmap as fmap;
pub use modlat_io as io;
pub use modlat_laplace as laplace;
pub use modlat_latent as latent;
pub use modlat_mesh as mesh;
pub use modlat_network as consistent;
pub use modlat_observe as observe;
pub use modlat_segment as segment;

pub use config::{
    BandwidthKind, CheckedModule, CheckedSolve, EmbeddingKind, Method, MethodConfig, ModuleConfig, ShapeConfig,
    SolveConfig, SolverKind, StartKind, SvdKind, TransportConfig,
};
pub use error::Error;
pub use faer;
pub use modlat_descriptors::{Descriptors, ResolvedSpec};
pub use modlat_latent::{Collection, LatentTransfer, ShapeModule};
pub use modlat_transfer::{FunctionReport, PointMap, PullBack, Transfer, TransferError, Transferred, ValueRange};
pub use shape::{Shape, module_spec, shape_name, spec_key};

/// Latent transport `src → dst` with the method's solver and formula, as a [`Transfer`].
pub fn transfer<'a>(src: &'a ShapeModule, dst: &'a ShapeModule, method: &Method) -> Result<LatentTransfer<'a>, Error> {
    Ok(LatentTransfer::new(src, dst, &method.transport, method.solve.solver())?)
}

/// The path of a mesh embedded in this repository's `fixtures/` (the TOSCA
/// wolves `wolf0.off` and `wolf1.off`, credited in `fixtures/README.md`).
pub fn fixture(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(name)
}

#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
struct ReadmeDoctests;
