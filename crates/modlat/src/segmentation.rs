//! Segmentation transfer between two [`Shape`]s (paper §4.2), by every route
//! `modlat transfer-seg` offers: one implementation that the CLI and the
//! Python package call.
//!
//! The part indicators of the source's per-face labels travel to the target
//! through a point map (by default the classical functional map's, refined
//! by ZoomOut) or through the two shapes' latent spaces; the argmax gives the
//! initial labelling and a [`Cleanup`] repairs it (by default one connected
//! region per label; the paper's post-processing on request). Label ids of
//! the result are those of the source. The routes are measured in
//! `docs/experiments.md` (Figure 8).

use modlat_fmap::{FmapOptions, FunctionalMap, ZoomOutOptions, zoomout};
use modlat_segment::{
    IndicatorKind, PostProcessOptions, SegmentTransferOptions, TransferredSegmentation, largest_components_only,
    transfer_segmentation, vertex_to_face_labels,
};
use modlat_transfer::{PointMap, PullBack};

use crate::{Error, Method, Shape};

/// How the part indicators travel from the source to the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum SegmentationRoute {
    /// Pull-back along the functional map's point map refined by ZoomOut
    /// (the best route on PSB).
    #[default]
    Zoomout,
    /// Pull-back along the point map of the classical functional map
    /// (descriptor preservation + Laplacian commutativity, nearest neighbours
    /// in the spectral embedding).
    Pointmap,
    /// Transport through the two shapes' latent spaces (paper Eq. 8).
    Latent,
}

/// The cleanup of the argmax labelling on the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Cleanup {
    /// Only the largest connected component of every label is kept; the
    /// other components take their largest neighbour's label.
    #[default]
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
}

impl Default for SegmentationOptions {
    /// The defaults of `modlat transfer-seg`: ZoomOut route, largest-component
    /// cleanup, area-share indicators, the `hks:50,wks:50,curv:50` pool,
    /// functional maps of size 20 refined to 60.
    fn default() -> Self {
        SegmentationOptions {
            route: SegmentationRoute::default(),
            cleanup: Cleanup::default(),
            paper: PostProcessOptions::default(),
            hard_indicators: false,
            train: crate::pointmap::POOL_SPEC.to_string(),
            fmap_k: 20,
            zoomout_to: 60,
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
    let resolved = src.resolve(&options.train)?;
    let (da, db) = (src.descriptors(&resolved)?, dst.descriptors(&resolved)?);
    let cleanup = options.cleanup;
    let paper = PostProcessOptions { keep_largest_per_label: cleanup == Cleanup::Keep, ..options.paper };
    let seg = SegmentTransferOptions {
        indicators: if options.hard_indicators { IndicatorKind::Hard } else { IndicatorKind::AreaShares },
        postprocess: matches!(cleanup, Cleanup::Paper | Cleanup::Keep).then_some(paper),
    };
    let out = match options.route {
        SegmentationRoute::Pointmap | SegmentationRoute::Zoomout => {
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
        SegmentationRoute::Latent => {
            let spec = crate::spec_key(&resolved);
            let names = |d: &crate::Descriptors| d.columns.iter().map(|c| c.name.clone()).collect::<Vec<_>>();
            let (a, _) = method.module.build(src.name(), &spec, names(&da), da.values.as_ref())?;
            let (b, _) = method.module.build(dst.name(), &spec, names(&db), db.values.as_ref())?;
            let route = crate::transfer(&a, &b, method)?;
            transfer_segmentation(&route, src.mesh(), face_labels, dst.mesh(), &seg)?
        }
    };
    if cleanup != Cleanup::Clean {
        return Ok(out);
    }
    let neighbors = modlat_mesh::vertex_neighbors(dst.mesh().n_vertices(), dst.mesh().faces());
    let (vertex_labels, _) = largest_components_only(&neighbors, &out.initial_vertex_labels)?;
    let face_labels = vertex_to_face_labels(dst.mesh(), &vertex_labels)?;
    Ok(TransferredSegmentation { vertex_labels, face_labels, ..out })
}
