//! Shape modules, latent transport and module collections (paper §3.1–3.6,
//! docs/method.md §4–6).
//!
//! * [`ShapeModule::build`]: from one shape's training descriptors (|V| × N)
//!   alone: min-max normalisation, dictionary (`modlat-dictionary`), an
//!   embedding (`modlat-embedding`, diffusion by default, any
//!   [`modlat_embedding::Embedding`] via [`ShapeModule::build_with`]), `E`
//!   factorised ([`LatentOperator`]: `E⁺`, cond(E), `E = A Θ`).
//! * [`Transporter`]: transport between two modules sharing a descriptor spec:
//!   rank completion, then `z̃ = Ẽ E⁺ e(f)` (plain) or the §3.6 diagonal form
//!   (efficient), de-embedding on the target (`modlat-deembed`) and decoding.
//!   Batches run in parallel over functions; [`cycle_consistency`] compares a
//!   walk of shapes with the direct transport.
//! * [`ShapeModule::to_bytes`] / [`ShapeModule::from_bytes`]: the versioned
//!   `.mlsm` format (magic, version, JSON header, raw little-endian arrays,
//!   checksum); bit-exact round trip. The crate opens no files.
//! * [`Collection`]: the JSON manifest of modules sharing one spec and the
//!   [`Record`]s of its journal (one line per add, replace or drop, replayed
//!   onto the snapshot); adding a shape records only its module. The
//!   `modlat-collection` crate keeps a collection directory with them; the
//!   standalone append-only form ([`Collection::header_line`],
//!   [`Collection::member_line`], [`Collection::from_lines`]) is one file.
//! * Efficient transport ([`TransportMode::Efficient`]) uses per-module
//!   factorisations (`A`, `A⁺`, the module's own rank completion and `A_K⁺`)
//!   computed at build and on reading, so a pair's set-up is O(N).
//!
//! Domains: rows are the points of any finite domain (mesh vertices, the
//! pixels of an image, samples of a signal), columns are functions on it;
//! nothing here reads a mesh, and the two modules of a transport may have
//! domains of different sizes (`tests/vector_domain.rs`: a 1D pulse to a 2D
//! image). Every inner product is the plain Euclidean one of the paper
//! (§3.4: `U_rᵀ f`), i.e. uniform weights, which is what pixels need. For a
//! domain with point weights `w` (areas), scale row i by `√wᵢ` before
//! building and transporting and by `1/√wᵢ` after: the dictionary is then the
//! `w`-weighted one. For pixel frames turn `normalize` off
//! ([`ModuleOptions::normalize`]): intensities are already on a common scale
//! and a blank frame is a valid function.
//!
//! Key decision: a module depends on its own shape only; everything that
//! involves two shapes (rank completion, the pair map) happens in the
//! [`Transporter`], so adding a shape never touches the others.
//!
//! ```
//! use faer::Mat;
//! use modlat_latent::{ModuleOptions, ShapeModule, Transporter, TransportOptions};
//! use modlat_deembed::LevenbergMarquardt;
//! use modlat_embedding::DiffusionOptions;
//! let f = Mat::from_fn(60, 12, |i, j| ((i as f64) * 0.05 * (1.0 + j as f64 * 0.2)).sin());
//! let opts = ModuleOptions { embedding: DiffusionOptions { k: 4, ..Default::default() }, ..Default::default() };
//! let (a, _) = ShapeModule::build("a", "demo", vec![], f.as_ref(), &opts).unwrap();
//! let (b, _) = ShapeModule::build("b", "demo", vec![], f.as_ref(), &opts).unwrap();
//! let t = Transporter::new(&a, &b, &TransportOptions::default()).unwrap();
//! let g: Vec<f64> = (0..60).map(|i| ((i as f64) * 0.05 * 1.3).sin() * 0.5 + 0.5).collect();
//! let out = t.transport(&g, &LevenbergMarquardt::default()).unwrap();
//! assert_eq!(out.values.len(), 60);
//! ```

mod cache;
mod collection;
mod error;
mod module;
mod operator;
mod seam;
mod store;
mod transport;

pub use collection::{
    Anomaly, Change, Collection, JOURNAL, Journal, MANIFEST, MANIFEST_LOG, MANIFEST_VERSION, Member, MemberFile,
    Record, checksum, module_file, replacement_file,
};
pub use error::LatentError;
pub use module::{BuildReport, BuildTimings, EmbeddingFit, ModuleOptions, ShapeModule};
pub use operator::{LatentOperator, default_pinv_cutoff, joint_independent_columns, pseudo_inverse};
pub use seam::LatentTransfer;
pub use store::{FORMAT_VERSION, MAGIC, fnv1a};
pub use transport::{
    CycleReport, DEFAULT_RANK_TOL, TransportMode, TransportOptions, Transported, Transporter, cycle_consistency,
};

#[cfg(test)]
mod tests;
