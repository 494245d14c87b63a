//! Segmentation transfer (paper §4.2): labels per face and per vertex, part
//! indicator functions, hard labels from soft ones, and the paper's
//! post-processing, each step its own function.
//!
//! * [`LabelSet`]: the label ids of a segmentation in a fixed order (PSB ids
//!   are arbitrary per file; column `j` of every indicator matrix is
//!   `ids()[j]`).
//! * [`face_to_vertex_labels`] (area majority of the incident faces),
//!   [`vertex_to_face_labels`] (majority of the corners),
//!   [`face_label_shares`] / [`indicators`] (|V| × n_labels), [`argmax`].
//! * Post-processing ([`postprocess`] and its steps [`label_components`],
//!   [`unlabel_small`], [`fixed_components`], [`unlabel_violations`],
//!   [`propagate`]), with the source's part layout from
//!   [`part_adjacency_of_faces`]; thresholds in [`PostProcessOptions`]
//!   (paper: 5 % and 15 % of the target's vertices); outside the paper,
//!   [`largest_components_only`] (one connected region per label).
//! * Boundary refinement on the target's own geometry ([`BoundaryRefiner`],
//!   [`RefineOptions`], [`crease_factors`]): the carried indicators diffused
//!   with edge weights that drop across concave creases, so that the argmax
//!   cuts where segmentations cut.
//! * [`transfer_segmentation`]: the whole route through any
//!   [`modlat_transfer::Transfer`] (latent transport, a point map, …).
//!
//! Key decision: the crate knows no transfer method; it carries indicator
//! functions through the transfer seam and works on labels and meshes only.
//!
//! ```
//! use modlat_mesh::primitives::cylinder;
//! use modlat_segment::{SegmentTransferOptions, transfer_segmentation, vertex_to_face_labels};
//! use modlat_transfer::{PointMap, PullBack};
//! // Two bands on a cylinder, carried by the identity map.
//! let mesh = cylinder(1.0, 2.0, 12, 20);
//! let bands: Vec<usize> = mesh.positions().iter().map(|p| (p[2] >= 1.0) as usize).collect();
//! let faces = vertex_to_face_labels(&mesh, &bands).unwrap();
//! let t = PullBack::new(PointMap::identity(mesh.n_vertices()));
//! let out = transfer_segmentation(&t, &mesh, &faces, &mesh, &SegmentTransferOptions::paper()).unwrap();
//! assert_eq!(out.face_labels, faces);
//! ```

mod error;
mod labels;
mod postprocess;
mod refine;
#[cfg(test)]
mod testing;
mod transfer;

pub use error::SegmentError;
pub use labels::{
    LabelSet, argmax, columns_to_ids, face_label_shares, face_to_vertex_labels, indicators, vertex_to_face_labels,
};
pub use postprocess::{
    LabelComponents, PostProcessOptions, PostProcessReport, fixed_components, label_components,
    largest_components_only, largest_of_each_label, part_adjacency_of_faces, postprocess, propagate, unlabel_small,
    unlabel_violations,
};
pub use refine::{BoundaryRefiner, EdgeFactor, RefineOptions, crease_factors};
pub use transfer::{IndicatorKind, SegmentTransferOptions, TransferredSegmentation, transfer_segmentation};
