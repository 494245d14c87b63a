//! Segmentation transfer between two [`Shape`]s (paper §4.2), by every route
//! `modlat transfer-seg` offers: one implementation that the CLI and the
//! Python package call.
//!
//! The part indicators of the source's per-face labels travel to the target
//! through a point map (the façade's default point map, the classical
//! functional map's refined by ZoomOut, or a rigid alignment) or through the
//! two shapes' latent spaces; the argmax gives the initial labelling and a
//! [`Cleanup`] repairs it (a boundary refinement on the target's creases,
//! one connected region per label, or the paper's post-processing). The
//! default route, [`SegmentationRoute::Deform`], aligns the target onto the
//! source rigidly, affinely and then by a smooth deformation
//! ([`deform_point_map`]); [`SegmentationRoute::Consensus`] runs three
//! point-map routes and keeps the labelling that agrees best with the other
//! two. Label ids of the result are those of the source. The routes are measured in
//! `docs/experiments.md` (Figure 8).

use modlat_fmap::{FmapOptions, FunctionalMap, ZoomOutOptions, zoomout};
use modlat_segment::{
    BoundaryRefiner, IndicatorKind, PostProcessOptions, RefineOptions, SegmentTransferOptions, TransferredSegmentation,
    columns_to_ids, face_to_vertex_labels, largest_components_only, transfer_segmentation, vertex_to_face_labels,
};
use modlat_transfer::{PointMap, PullBack};

use crate::pointmap::{PointMapOptions, point_map};
use crate::{Error, Method, Shape};

pub use modlat_align::{DeformOptions, RigidOptions};
use modlat_align::{deform_point_map, rigid_point_map};

/// How the part indicators travel from the source to the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum SegmentationRoute {
    /// Pull-back along the façade's default point map from the target to the
    /// source (`modlat::pointmap`, `fmap-orient-zoomout`: WKS functional-map
    /// energy with the orientation term, then ZoomOut).
    Orient,
    /// Pull-back along the functional map's point map refined by ZoomOut.
    Zoomout,
    /// Pull-back along an extrinsic map: `dst` rigidly aligned onto `src`
    /// ([`rigid_point_map`]), nearest neighbours.
    Rigid,
    /// The [`SegmentationRoute::Rigid`] map refined by ZoomOut (from
    /// `fmap_k` to `zoomout_to` by 10).
    RigidZoomout,
    /// Pull-back along a non-rigid extrinsic map: `dst` rigidly, then
    /// affinely aligned onto `src` and deformed by a smooth displacement in
    /// its own eigenfunctions ([`deform_point_map`]), nearest neighbours
    /// (the best route on PSB).
    #[default]
    Deform,
    /// The [`SegmentationRoute::Deform`] map refined by ZoomOut (from
    /// `fmap_k` to `zoomout_to` by 10).
    DeformZoomout,
    /// Pull-back along the point map of the classical functional map
    /// (descriptor preservation + Laplacian commutativity, nearest neighbours
    /// in the spectral embedding).
    Pointmap,
    /// Transport through the two shapes' latent spaces (paper Eq. 8).
    Latent,
    /// The labelling (after the cleanup) of `deform`, `orient` and `rigid`
    /// that agrees best with the other two (the smallest summed Rand index
    /// error between them; `consensus-deform` in Figure 8).
    Consensus,
}

/// The routes of [`SegmentationRoute::Consensus`]: the two best extrinsic
/// maps and the best intrinsic one.
pub const CONSENSUS: [SegmentationRoute; 3] =
    [SegmentationRoute::Deform, SegmentationRoute::Orient, SegmentationRoute::Rigid];

/// The cleanup of the argmax labelling on the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Cleanup {
    /// Boundary refinement on the target's geometry
    /// ([`modlat_segment::BoundaryRefiner`]: the indicators diffused on the
    /// faces with weights that drop across concave creases, argmax), then
    /// [`Cleanup::Clean`] (the best cleanup on PSB).
    #[default]
    Refine,
    /// Only the largest connected component of every label is kept; the
    /// other components take their largest neighbour's label.
    Clean,
    /// The paper's §4.2 post-processing.
    Paper,
    /// The paper's post-processing sparing the largest component of every label.
    Keep,
    /// The plain argmax.
    None,
}

/// The options of [`transfer_labels`].
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentationOptions {
    /// The route of the indicators.
    pub route: SegmentationRoute,
    /// The cleanup of the argmax labelling.
    pub cleanup: Cleanup,
    /// The paper's thresholds (used by [`Cleanup::Paper`] and [`Cleanup::Keep`]).
    pub paper: PostProcessOptions,
    /// Carry 0/1 indicators of per-vertex labels instead of area shares.
    pub hard_indicators: bool,
    /// Descriptor spec (scales resolved on the source): the latent spaces'
    /// training set, and the functional map's descriptors.
    pub train: String,
    /// Basis size of the functional map (both shapes need this many eigenpairs).
    pub fmap_k: usize,
    /// ZoomOut's last basis size (from `fmap_k` by 10; capped at the eigenpairs of the shapes).
    pub zoomout_to: usize,
    /// The point map of [`SegmentationRoute::Orient`] (its method is ignored:
    /// always the default; `k_max` and `k` are capped at the eigenpairs of the shapes).
    pub pointmap: PointMapOptions,
    /// The boundary refinement of [`Cleanup::Refine`].
    pub refine: RefineOptions,
    /// The rigid alignment of [`SegmentationRoute::Rigid`] and
    /// [`SegmentationRoute::RigidZoomout`].
    pub rigid: RigidOptions,
    /// The non-rigid alignment of [`SegmentationRoute::Deform`] and
    /// [`SegmentationRoute::DeformZoomout`].
    pub deform: DeformOptions,
}

impl Default for SegmentationOptions {
    /// The defaults of `modlat transfer-seg`: the non-rigid extrinsic
    /// route ([`SegmentationRoute::Deform`], [`DeformOptions::default`]),
    /// boundary refinement then one region per label, area-share indicators, the `hks:50,wks:50,curv:50` pool,
    /// functional maps of size 20 refined to 60, the orient point map of
    /// size 30 refined to 60 by 10.
    fn default() -> Self {
        SegmentationOptions {
            route: SegmentationRoute::default(),
            cleanup: Cleanup::default(),
            paper: PostProcessOptions::default(),
            hard_indicators: false,
            train: crate::pointmap::POOL_SPEC.to_string(),
            fmap_k: 20,
            zoomout_to: 60,
            pointmap: PointMapOptions { k: 30, k_max: 60, step: 10, ..PointMapOptions::default() },
            refine: RefineOptions::default(),
            rigid: RigidOptions::default(),
            deform: DeformOptions::default(),
        }
    }
}

/// Carries `face_labels` (one label per face of `src`) to `dst` (module docs).
pub fn transfer_labels(
    src: &Shape,
    dst: &Shape,
    face_labels: &[usize],
    options: &SegmentationOptions,
    method: &Method,
) -> Result<TransferredSegmentation, Error> {
    if face_labels.len() != src.mesh().n_faces() {
        return Err(Error::Config {
            field: "labels".into(),
            why: format!("{} labels given, but {} has {} faces", face_labels.len(), src.name(), src.mesh().n_faces()),
        });
    }
    if options.route == SegmentationRoute::Consensus {
        let mut outs = Vec::with_capacity(CONSENSUS.len());
        for route in CONSENSUS {
            outs.push(transfer_labels(
                src,
                dst,
                face_labels,
                &SegmentationOptions { route, ..options.clone() },
                method,
            )?);
        }
        let mut best = (f64::INFINITY, 0);
        for (a, oa) in outs.iter().enumerate() {
            let mut sum = 0.0;
            for (b, ob) in outs.iter().enumerate() {
                if a != b {
                    sum += modlat_eval::segmentation_scores(&oa.face_labels, &ob.face_labels, None)?.rand_index_error;
                }
            }
            if sum < best.0 {
                best = (sum, a);
            }
        }
        return Ok(outs.swap_remove(best.1));
    }
    let resolved = src.resolve(&options.train)?;
    let descriptors = || -> Result<_, Error> { Ok((src.descriptors(&resolved)?, dst.descriptors(&resolved)?)) };
    let cleanup = options.cleanup;
    let paper = PostProcessOptions { keep_largest_per_label: cleanup == Cleanup::Keep, ..options.paper };
    let seg = SegmentTransferOptions {
        indicators: if options.hard_indicators { IndicatorKind::Hard } else { IndicatorKind::AreaShares },
        postprocess: matches!(cleanup, Cleanup::Paper | Cleanup::Keep).then_some(paper),
    };
    let out = match options.route {
        SegmentationRoute::Orient => {
            let eigs = src.spectrum().evals.len().min(dst.spectrum().evals.len());
            let k_max = options.pointmap.k_max.min(eigs);
            let capped = PointMapOptions {
                method: Default::default(),
                k: options.pointmap.k.min(k_max),
                k_max,
                ..options.pointmap
            };
            // From the target to the source: its pull-back carries the source's indicators.
            let map = point_map(dst, src, &capped)?.map;
            transfer_segmentation(&PullBack::new(map), src.mesh(), face_labels, dst.mesh(), &seg)?
        }
        SegmentationRoute::Pointmap | SegmentationRoute::Zoomout => {
            let (da, db) = descriptors()?;
            let fa = modlat_dictionary::min_max_normalize(da.values.as_ref())?;
            let fb = modlat_dictionary::min_max_normalize(db.values.as_ref())?;
            let (fmap, _) = FunctionalMap::fit(
                src.spectrum(),
                dst.spectrum(),
                fa.as_ref(),
                fb.as_ref(),
                &FmapOptions::with_k(options.fmap_k),
            )?;
            // For every target vertex, its source vertex.
            let images = modlat_fmap::point_map(src.spectrum(), dst.spectrum(), &fmap)?;
            let mut map = PointMap::new(images, src.mesh().n_vertices())?;
            if options.route == SegmentationRoute::Zoomout {
                let k_max = src.spectrum().evals.len().min(dst.spectrum().evals.len());
                let k_end = options.zoomout_to.min(k_max).max(options.fmap_k);
                let schedule = ZoomOutOptions { k_start: options.fmap_k, k_end, step: 10 };
                map = zoomout(dst.spectrum(), src.spectrum(), &map, &schedule)?.map;
            }
            transfer_segmentation(&PullBack::new(map), src.mesh(), face_labels, dst.mesh(), &seg)?
        }
        SegmentationRoute::Rigid
        | SegmentationRoute::RigidZoomout
        | SegmentationRoute::Deform
        | SegmentationRoute::DeformZoomout => {
            let mut map = match options.route {
                SegmentationRoute::Rigid | SegmentationRoute::RigidZoomout => {
                    rigid_point_map(src.mesh(), dst.mesh(), &options.rigid)?.map
                }
                _ => deform_point_map(src.mesh(), dst.mesh(), dst.spectrum(), &options.deform)?.map,
            };
            if matches!(options.route, SegmentationRoute::RigidZoomout | SegmentationRoute::DeformZoomout) {
                let k_max = src.spectrum().evals.len().min(dst.spectrum().evals.len());
                let k_start = options.fmap_k.min(k_max);
                let schedule = ZoomOutOptions { k_start, k_end: options.zoomout_to.min(k_max).max(k_start), step: 10 };
                map = zoomout(dst.spectrum(), src.spectrum(), &map, &schedule)?.map;
            }
            transfer_segmentation(&PullBack::new(map), src.mesh(), face_labels, dst.mesh(), &seg)?
        }
        SegmentationRoute::Consensus => {
            return Err(Error::Config { field: "route".into(), why: "consensus is resolved before this point".into() });
        }
        SegmentationRoute::Latent => {
            let (da, db) = descriptors()?;
            let spec = crate::spec_key(&resolved);
            let names = |d: &crate::Descriptors| d.columns.iter().map(|c| c.name.clone()).collect::<Vec<_>>();
            let (a, _) = method.module.build(src.name(), &spec, names(&da), da.values.as_ref())?;
            let (b, _) = method.module.build(dst.name(), &spec, names(&db), db.values.as_ref())?;
            let route = crate::transfer(&a, &b, method)?;
            transfer_segmentation(&route, src.mesh(), face_labels, dst.mesh(), &seg)?
        }
    };
    let start = match cleanup {
        Cleanup::Clean => out.initial_vertex_labels.clone(),
        Cleanup::Refine => {
            let columns = BoundaryRefiner::new(dst.mesh(), &options.refine)?.refine(out.soft.as_ref())?;
            face_to_vertex_labels(dst.mesh(), &columns_to_ids(&columns, &out.labels)?)?
        }
        Cleanup::Paper | Cleanup::Keep | Cleanup::None => return Ok(out),
    };
    let neighbors = modlat_mesh::vertex_neighbors(dst.mesh().n_vertices(), dst.mesh().faces());
    let (vertex_labels, _) = largest_components_only(&neighbors, &start)?;
    let face_labels = vertex_to_face_labels(dst.mesh(), &vertex_labels)?;
    Ok(TransferredSegmentation { vertex_labels, face_labels, ..out })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three bands along the long axis of an asymmetric blob, and the blob
    /// bent, stretched and moved (its faces are the same faces).
    fn blob_and_bent_copy() -> (TriMesh, TriMesh, Vec<usize>) {
        let blob = modlat_mesh::primitives::icosphere(3)
            .map_positions(|p| {
                [1.6 * p[0] + 0.3 * p[1] * p[1], p[1] + 0.25 * p[2] * p[0], 0.7 * p[2] + 0.2 * p[0] * p[0]]
            })
            .unwrap();
        let (c, s) = (0.6f64.cos(), 0.6f64.sin());
        let copy = blob
            .map_positions(|p| {
                let b = [p[0], p[1] * (1.0 + 0.15 * p[0]), p[2] + 0.2 * (p[0] * p[0] - 0.5) + 0.05 * p[1] * p[0]];
                [2.0 * (c * b[0] - s * b[1]) + 2.0, 2.0 * (s * b[0] + c * b[1]), 2.0 * b[2] - 1.0]
            })
            .unwrap();
        let labels = blob
            .faces()
            .iter()
            .map(|f| {
                let x = f.iter().map(|&v| blob.positions()[v][0]).sum::<f64>() / 3.0;
                if x < -0.5 {
                    3
                } else if x < 0.6 {
                    7
                } else {
                    1
                }
            })
            .collect();
        (blob, copy, labels)
    }

    use modlat_mesh::TriMesh;

    #[test]
    fn the_deform_route_carries_bands_to_a_bent_copy() {
        let (blob, copy, labels) = blob_and_bent_copy();
        let src = Shape::from_mesh("blob", blob, 30).unwrap();
        let dst = Shape::from_mesh("bent", copy, 30).unwrap();
        let method = crate::MethodConfig::default().check().unwrap();
        for (route, cleanup) in
            [(SegmentationRoute::Deform, Cleanup::None), (SegmentationRoute::Deform, Cleanup::Refine)]
        {
            let options = SegmentationOptions { route, cleanup, ..SegmentationOptions::default() };
            let out = transfer_labels(&src, &dst, &labels, &options, &method).unwrap();
            // The same faces: the transferred labels are the source's, face for face, but for a few at the cuts.
            let same = out.face_labels.iter().zip(&labels).filter(|(a, b)| a == b).count();
            assert!(same as f64 > 0.97 * labels.len() as f64, "{route:?} {cleanup:?}: {same} of {}", labels.len());
        }
        // Labels of the wrong length are refused.
        let options = SegmentationOptions { route: SegmentationRoute::Deform, ..SegmentationOptions::default() };
        assert!(transfer_labels(&src, &dst, &labels[1..], &options, &method).is_err());
    }
}
