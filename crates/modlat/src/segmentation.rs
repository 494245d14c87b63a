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
//! default route, [`SegmentationRoute::Consensus`], runs three point-map
//! routes and keeps the labelling that agrees best with the other two. Label
//! ids of the result are those of the source. The routes are measured in
//! `docs/experiments.md` (Figure 8).

use modlat_fmap::{FmapOptions, FunctionalMap, ZoomOutOptions, zoomout};
use modlat_segment::{
    BoundaryRefiner, IndicatorKind, PostProcessOptions, RefineOptions, SegmentTransferOptions, TransferredSegmentation,
    columns_to_ids, face_to_vertex_labels, largest_components_only, transfer_segmentation, vertex_to_face_labels,
};
use modlat_transfer::{PointMap, PullBack};

use crate::pointmap::{PointMapOptions, point_map};
use crate::{Error, Method, Shape};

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
    /// Pull-back along the point map of the classical functional map
    /// (descriptor preservation + Laplacian commutativity, nearest neighbours
    /// in the spectral embedding).
    Pointmap,
    /// Transport through the two shapes' latent spaces (paper Eq. 8).
    Latent,
    /// The labelling (after the cleanup) of `zoomout`, `orient` and
    /// `rigid-zoomout` that agrees best with the other two (the smallest
    /// summed Rand index error between them; the best route on PSB).
    #[default]
    Consensus,
}

/// The routes of [`SegmentationRoute::Consensus`].
pub const CONSENSUS: [SegmentationRoute; 3] =
    [SegmentationRoute::Zoomout, SegmentationRoute::Orient, SegmentationRoute::RigidZoomout];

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
}

impl Default for SegmentationOptions {
    /// The defaults of `modlat transfer-seg`: the consensus of the ZoomOut,
    /// orient and rigid-ZoomOut routes, boundary refinement then one region
    /// per label, area-share indicators, the `hks:50,wks:50,curv:50` pool,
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
        SegmentationRoute::Rigid | SegmentationRoute::RigidZoomout => {
            let mut map = rigid_point_map(src.mesh(), dst.mesh())?;
            if options.route == SegmentationRoute::RigidZoomout {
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

/// Area-weighted vertex positions of `mesh`, centred on their centroid and
/// scaled to unit total area, with the weights (a third of the incident face
/// areas per vertex, summing to 1).
fn normalised_points(mesh: &modlat_mesh::TriMesh) -> Result<(Vec<[f64; 3]>, Vec<f64>), Error> {
    let area = mesh.total_area();
    if !(area > 0.0 && area.is_finite()) {
        return Err(Error::Config { field: "mesh".into(), why: format!("total area {area} is not positive") });
    }
    let mut w = vec![0.0; mesh.n_vertices()];
    for (f, face) in mesh.faces().iter().enumerate() {
        for &v in face {
            w[v] += mesh.face_area(f) / (3.0 * area);
        }
    }
    let p = mesh.positions();
    let c = [0, 1, 2].map(|k| p.iter().zip(&w).map(|(x, w)| w * x[k]).sum::<f64>());
    let s = 1.0 / area.sqrt();
    Ok((p.iter().map(|x| [0, 1, 2].map(|k| (x[k] - c[k]) * s)).collect(), w))
}

/// The principal axes of weighted points (rows of the result, by decreasing variance).
fn principal_axes(points: &[[f64; 3]], w: &[f64]) -> Result<[[f64; 3]; 3], Error> {
    let cov = faer::Mat::from_fn(3, 3, |a, b| points.iter().zip(w).map(|(x, w)| w * x[a] * x[b]).sum::<f64>());
    let eig = cov
        .self_adjoint_eigen(faer::Side::Lower)
        .map_err(|_| Error::Config { field: "mesh".into(), why: "principal axes did not converge".into() })?;
    let u = eig.U();
    Ok([2, 1, 0].map(|j| [u[(0, j)], u[(1, j)], u[(2, j)]]))
}

/// A rotation (or reflection) `R`, a translation `t` and the residual of a fit.
type Fit = ([[f64; 3]; 3], [f64; 3], f64);

fn apply(r: &[[f64; 3]; 3], t: [f64; 3], x: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| r[i][0] * x[0] + r[i][1] * x[1] + r[i][2] * x[2] + t[i])
}

fn rows(points: &[[f64; 3]]) -> faer::Mat<f64> {
    faer::Mat::from_fn(points.len(), 3, |i, k| points[i][k])
}

/// Rigid ICP of `moving` (weights `w`) onto `fixed` from `(r, t)`:
/// `iterations` rounds of nearest neighbours and weighted Kabsch (rotations
/// keep the determinant of the start). Returns the transform and the mean
/// symmetric nearest-neighbour distance at the end.
fn icp(
    fixed: &[[f64; 3]],
    fixed_w: &[f64],
    moving: &[[f64; 3]],
    w: &[f64],
    mut r: [[f64; 3]; 3],
    mut t: [f64; 3],
    iterations: usize,
) -> Result<Fit, Error> {
    let fixed_rows = rows(fixed);
    let distance =
        |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    for _ in 0..iterations {
        let moved: Vec<[f64; 3]> = moving.iter().map(|&x| apply(&r, t, x)).collect();
        let nn = modlat_fmap::nearest_rows(rows(&moved).as_ref(), fixed_rows.as_ref())?;
        // Weighted Kabsch between moving (x) and its matches (y): y ≈ R x + t.
        let wsum: f64 = w.iter().sum();
        let mx = [0, 1, 2].map(|k| moving.iter().zip(w).map(|(x, w)| w * x[k]).sum::<f64>() / wsum);
        let my = [0, 1, 2].map(|k| nn.iter().zip(w).map(|(&j, w)| w * fixed[j][k]).sum::<f64>() / wsum);
        let h = faer::Mat::from_fn(3, 3, |a, b| {
            moving.iter().zip(&nn).zip(w).map(|((x, &j), w)| w * (fixed[j][a] - my[a]) * (x[b] - mx[b])).sum::<f64>()
        });
        let svd =
            h.svd().map_err(|_| Error::Config { field: "mesh".into(), why: "ICP SVD did not converge".into() })?;
        let (u, v) = (svd.U(), svd.V());
        let det = |m: &[[f64; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let target_sign = det(&r).signum();
        let mut d = [1.0, 1.0, 1.0];
        let uv: [[f64; 3]; 3] =
            [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| u[(i, k)] * v[(j, k)]).sum::<f64>()));
        if det(&uv).signum() != target_sign {
            d[2] = -1.0;
        }
        r = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| u[(i, k)] * d[k] * v[(j, k)]).sum::<f64>()));
        t = [0, 1, 2].map(|i| my[i] - (r[i][0] * mx[0] + r[i][1] * mx[1] + r[i][2] * mx[2]));
    }
    let moved: Vec<[f64; 3]> = moving.iter().map(|&x| apply(&r, t, x)).collect();
    let there = modlat_fmap::nearest_rows(rows(&moved).as_ref(), fixed_rows.as_ref())?;
    let back = modlat_fmap::nearest_rows(fixed_rows.as_ref(), rows(&moved).as_ref())?;
    let a: f64 = moved.iter().zip(&there).zip(w).map(|((x, &j), w)| w * distance(*x, fixed[j])).sum();
    let b: f64 = fixed.iter().zip(&back).zip(fixed_w).map(|((y, &i), w)| w * distance(*y, moved[i])).sum();
    Ok((r, t, 0.5 * (a + b)))
}

/// An extrinsic point map from `dst` to `src` (for every vertex of `dst`, a
/// vertex of `src`): both meshes centred and scaled to unit area, `dst`
/// rigidly aligned onto `src` — the best by mean symmetric nearest-neighbour
/// distance of nine starts (the identity, and the principal axes of `dst`
/// onto those of `src` with every sign pattern), each refined by a few
/// rounds of ICP, then more rounds on the best — and every vertex sent to
/// its nearest neighbour. For shapes of a category that share their pose
/// and build up to a rotation (furniture, vases, busts), not for articulated ones.
pub fn rigid_point_map(src: &modlat_mesh::TriMesh, dst: &modlat_mesh::TriMesh) -> Result<PointMap, Error> {
    let (p, pw) = normalised_points(src)?;
    let (q, qw) = normalised_points(dst)?;
    let (ap, aq) = (principal_axes(&p, &pw)?, principal_axes(&q, &qw)?);
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut starts = vec![identity];
    for signs in 0..8 {
        let s = [0, 1, 2].map(|k| if signs >> k & 1 == 1 { -1.0 } else { 1.0 });
        // x ↦ A_pᵀ diag(s) A_q x.
        starts.push([0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| ap[k][i] * s[k] * aq[k][j]).sum::<f64>())));
    }
    let mut best: Option<Fit> = None;
    for r in starts {
        let fit = icp(&p, &pw, &q, &qw, r, [0.0; 3], 5)?;
        if best.as_ref().is_none_or(|b| fit.2 < b.2) {
            best = Some(fit);
        }
    }
    let (r, t, _) = best.ok_or_else(|| Error::Config { field: "mesh".into(), why: "no alignment".into() })?;
    let (r, t, _) = icp(&p, &pw, &q, &qw, r, t, 15)?;
    let moved: Vec<[f64; 3]> = q.iter().map(|&x| apply(&r, t, x)).collect();
    let images = modlat_fmap::nearest_rows(rows(&moved).as_ref(), rows(&p).as_ref())?;
    Ok(PointMap::new(images, src.n_vertices())?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rigidly_moved_copy_is_mapped_onto_itself() {
        // An asymmetric curved sheet, rotated, translated and scaled.
        let sheet = modlat_mesh::primitives::grid(24, 12, 2.0, 1.0)
            .map_positions(|p| [p[0], p[1], 0.3 * p[0] * p[0] + 0.2 * p[1].powi(3) + 0.1 * p[0] * p[1]])
            .unwrap();
        let (c, s) = (0.6f64.cos(), 0.6f64.sin());
        let moved = sheet
            .map_positions(|p| {
                let q = [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]];
                [3.0 * q[0] + 1.0, 3.0 * (c * q[1] - s * q[2]) - 2.0, 3.0 * (s * q[1] + c * q[2]) + 0.5]
            })
            .unwrap();
        let map = rigid_point_map(&sheet, &moved).unwrap();
        let right = map.images().iter().enumerate().filter(|&(i, &j)| i == j).count();
        assert_eq!(right, sheet.n_vertices());
        // A mesh without area is refused.
        let flat = modlat_mesh::TriMesh::new(vec![[0.0; 3]; 3], vec![[0, 1, 2]]);
        if let Ok(flat) = flat {
            assert!(rigid_point_map(&flat, &sheet).is_err());
        }
    }
}
