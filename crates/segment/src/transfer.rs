//! Segmentation transfer through any [`Transfer`] (paper §4.2): the source's
//! part indicators are carried to the target, the argmax gives the initial
//! labelling, the post-processing repairs it, and the corners' majority gives
//! labels per face.

use faer::Mat;
use modlat_mesh::{TriMesh, vertex_neighbors};
use modlat_transfer::Transfer;

use crate::{
    LabelSet, PostProcessOptions, PostProcessReport, SegmentError, argmax, columns_to_ids, face_label_shares,
    face_to_vertex_labels, indicators, part_adjacency_of_faces, postprocess, vertex_to_face_labels,
};

/// Which indicator functions of the source labels are carried.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IndicatorKind {
    /// The share of each vertex's incident face area carrying each label
    /// (soft along the part boundaries, exact for per-face labels).
    #[default]
    AreaShares,
    /// 0/1 indicators of the per-vertex (area-majority) labels.
    Hard,
}

/// Options of [`transfer_segmentation`].
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentTransferOptions {
    /// The indicator functions carried.
    pub indicators: IndicatorKind,
    /// The post-processing, `None` to keep the plain argmax.
    pub postprocess: Option<PostProcessOptions>,
}

impl SegmentTransferOptions {
    /// The paper's route: area-share indicators, argmax, post-processing with
    /// the paper's thresholds.
    pub fn paper() -> Self {
        Self { indicators: IndicatorKind::AreaShares, postprocess: Some(PostProcessOptions::default()) }
    }
}

/// A segmentation carried to the target.
#[derive(Debug, Clone)]
pub struct TransferredSegmentation {
    /// The source's label ids (column `j` of `soft` is `labels.ids()[j]`).
    pub labels: LabelSet,
    /// The carried indicators on the target, |Ṽ| × n_labels.
    pub soft: Mat<f64>,
    /// Argmax labels per target vertex (source ids), before post-processing.
    pub initial_vertex_labels: Vec<usize>,
    /// Final labels per target vertex (source ids).
    pub vertex_labels: Vec<usize>,
    /// Final labels per target face (source ids), the corners' majority.
    pub face_labels: Vec<usize>,
    /// What the post-processing did, when it ran.
    pub postprocess: Option<PostProcessReport>,
}

/// Carries the per-face segmentation `source_faces` of `source` to `target`
/// through `transfer` (which must go from `source` to `target`).
pub fn transfer_segmentation(
    transfer: &dyn Transfer,
    source: &TriMesh,
    source_faces: &[usize],
    target: &TriMesh,
    options: &SegmentTransferOptions,
) -> Result<TransferredSegmentation, SegmentError> {
    for (what, expected, found) in [
        ("transfer source vertices (= source mesh)", source.n_vertices(), transfer.source_vertices()),
        ("transfer target vertices (= target mesh)", target.n_vertices(), transfer.target_vertices()),
    ] {
        if expected != found {
            return Err(SegmentError::ShapeMismatch { what, expected, found });
        }
    }
    let labels = LabelSet::of(source_faces)?;
    let functions = match options.indicators {
        IndicatorKind::AreaShares => face_label_shares(source, source_faces, &labels)?,
        IndicatorKind::Hard => indicators(&face_to_vertex_labels(source, source_faces)?, &labels)?,
    };
    let soft = transfer.transfer(functions.as_ref())?.values;
    if soft.nrows() != target.n_vertices() || soft.ncols() != labels.len() {
        return Err(SegmentError::ShapeMismatch {
            what: "transferred indicators (rows = target vertices)",
            expected: target.n_vertices(),
            found: soft.nrows(),
        });
    }
    let initial_vertex_labels = columns_to_ids(&argmax(soft.as_ref())?, &labels)?;
    let (vertex_labels, report) = match &options.postprocess {
        Some(o) => {
            let neighbors = vertex_neighbors(target.n_vertices(), target.faces());
            let allowed = part_adjacency_of_faces(source, source_faces)?;
            let (out, report) = postprocess(&neighbors, &initial_vertex_labels, &allowed, o)?;
            (out, Some(report))
        }
        None => (initial_vertex_labels.clone(), None),
    };
    let face_labels = vertex_to_face_labels(target, &vertex_labels)?;
    Ok(TransferredSegmentation { labels, soft, initial_vertex_labels, vertex_labels, face_labels, postprocess: report })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::banded_cylinder;
    use modlat_transfer::{PointMap, PullBack};

    #[test]
    fn the_identity_map_carries_a_segmentation_unchanged() {
        let (mesh, bands) = banded_cylinder(3);
        let faces: Vec<usize> = vertex_to_face_labels(&mesh, &bands).unwrap().iter().map(|&l| 10 + 3 * l).collect();
        let t = PullBack::new(PointMap::identity(mesh.n_vertices()));
        for options in [SegmentTransferOptions::paper(), SegmentTransferOptions::default()] {
            let out = transfer_segmentation(&t, &mesh, &faces, &mesh, &options).unwrap();
            assert_eq!(out.face_labels, faces);
            assert_eq!(out.labels.ids(), &[10, 13, 16]);
        }
    }

    #[test]
    fn a_noisy_map_is_repaired_by_the_post_processing() {
        // Target = source; the map sends a few scattered target vertices of
        // band 0 to band 2 (single-vertex components): argmax keeps them,
        // post-processing removes them.
        let (mesh, bands) = banded_cylinder(3);
        let faces = vertex_to_face_labels(&mesh, &bands).unwrap();
        let far = 25 * 16; // a vertex of band 2
        let mut images: Vec<usize> = (0..mesh.n_vertices()).collect();
        for v in [2 * 16 + 3, 5 * 16 + 9, 7 * 16 + 1] {
            images[v] = far;
        }
        let t = PullBack::new(PointMap::new(images, mesh.n_vertices()).unwrap());
        let raw = transfer_segmentation(&t, &mesh, &faces, &mesh, &SegmentTransferOptions::default()).unwrap();
        assert_eq!(raw.initial_vertex_labels[2 * 16 + 3], 2);
        assert_ne!(raw.vertex_labels, bands);
        let fixed = transfer_segmentation(&t, &mesh, &faces, &mesh, &SegmentTransferOptions::paper()).unwrap();
        assert_eq!(fixed.vertex_labels, bands);
        assert_eq!(fixed.face_labels, faces);
        assert_eq!(fixed.postprocess.unwrap().small, 3);
    }

    #[test]
    fn a_transfer_between_other_shapes_is_refused() {
        let (mesh, bands) = banded_cylinder(3);
        let faces = vertex_to_face_labels(&mesh, &bands).unwrap();
        let t = PullBack::new(PointMap::identity(10));
        assert!(matches!(
            transfer_segmentation(&t, &mesh, &faces, &mesh, &SegmentTransferOptions::paper()),
            Err(SegmentError::ShapeMismatch { .. })
        ));
    }
}
