//! Segmentation transfer between two [`Shape`]s (paper §4.2), by every route
//! `modlat transfer-seg` offers: one implementation that the CLI, the Python
//! package and the experiments call.
//!
//! The part indicators of the source's per-face labels travel to the target
//! through a point map (the façade's default point map, the classical
//! functional map's refined by ZoomOut, or an extrinsic alignment of
//! `modlat::align`) or through the two shapes' latent spaces; the argmax
//! gives the initial labelling and a [`Cleanup`] repairs it (a boundary
//! refinement on the target's creases, one connected region per label, or the
//! paper's post-processing). The default route, [`SegmentationRoute::Deform`],
//! aligns the target onto the source rigidly, affinely and then by a smooth
//! deformation (`modlat_align::deform_point_map`);
//! [`SegmentationRoute::Consensus`] runs three point-map routes and keeps the
//! labelling that agrees best with the other two ([`consensus`]). Label ids
//! of the result are those of the source.
//!
//! [`transfer_labels`] is one route and one cleanup. A caller that wants
//! several (an experiment comparing them) prepares the pair once
//! ([`SegmentationPair`]): each route's point map is computed once and kept,
//! the indicators carried once per source labelling ([`Carried`]), and every
//! cleanup applied to the same carried indicators. The routes are measured in
//! `docs/experiments/fig8.md`.

use std::collections::BTreeMap;
use std::str::FromStr;

pub use modlat_align::{AffineOptions, DeformOptions, RigidOptions};
use modlat_align::{AlignReport, affine_point_map, deform_point_map, rigid_point_map};
use modlat_descriptors::{Descriptors, ResolvedSpec};
use modlat_fmap::{FmapOptions, FunctionalMap, ZoomOutOptions, zoomout};
use modlat_segment::{
    BoundaryRefiner, IndicatorKind, PostProcessOptions, RefineOptions, SegmentTransferOptions, TransferredSegmentation,
    columns_to_ids, face_to_vertex_labels, largest_components_only, part_adjacency_of_faces, postprocess,
    transfer_segmentation, vertex_to_face_labels,
};
use modlat_transfer::{PointMap, PullBack};

use crate::pointmap::{PointMapOptions, point_map};
use crate::{Error, Method, Shape};

/// How the part indicators travel from the source to the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum SegmentationRoute {
    /// Pull-back along the default point map from the target to the source
    /// (fmap-orient-zoomout: WKS functional-map energy with the orientation
    /// term, then ZoomOut).
    Orient,
    /// Pull-back along the classical functional map's point map refined by ZoomOut.
    Zoomout,
    /// Pull-back along an extrinsic map: the target rigidly aligned onto the
    /// source (principal axes and ICP), nearest neighbours.
    Rigid,
    /// The rigid map refined by ZoomOut (from fmap-k to zoomout-to by 10).
    RigidZoomout,
    /// The rigid alignment, then affine ICP (per-axis scale and shear), nearest neighbours.
    Affine,
    /// Pull-back along a non-rigid extrinsic map: the target rigidly, then
    /// affinely aligned onto the source and deformed by a smooth displacement
    /// in its own eigenfunctions, nearest neighbours (the best single route
    /// on PSB).
    #[default]
    Deform,
    /// The deform map refined by ZoomOut (from fmap-k to zoomout-to by 10).
    DeformZoomout,
    /// Pull-back along the point map of the classical functional map
    /// (descriptor preservation and Laplacian commutativity, nearest
    /// neighbours in the spectral embedding).
    Pointmap,
    /// Transport through the two shapes' latent spaces (paper Eq. 8).
    Latent,
    /// Of the deform, orient and rigid labellings (after the cleanup), the
    /// one that agrees best with the other two (smallest summed Rand index
    /// error between them).
    Consensus,
}

impl SegmentationRoute {
    /// Every route, in the order of the table of Figure 8.
    pub const ALL: [SegmentationRoute; 10] = [
        SegmentationRoute::Latent,
        SegmentationRoute::Pointmap,
        SegmentationRoute::Zoomout,
        SegmentationRoute::Orient,
        SegmentationRoute::Rigid,
        SegmentationRoute::RigidZoomout,
        SegmentationRoute::Affine,
        SegmentationRoute::Deform,
        SegmentationRoute::DeformZoomout,
        SegmentationRoute::Consensus,
    ];

    /// The route's kebab-case name (`deform-zoomout`, ...), as the CLI and configs spell it.
    pub fn name(self) -> &'static str {
        match self {
            SegmentationRoute::Orient => "orient",
            SegmentationRoute::Zoomout => "zoomout",
            SegmentationRoute::Rigid => "rigid",
            SegmentationRoute::RigidZoomout => "rigid-zoomout",
            SegmentationRoute::Affine => "affine",
            SegmentationRoute::Deform => "deform",
            SegmentationRoute::DeformZoomout => "deform-zoomout",
            SegmentationRoute::Pointmap => "pointmap",
            SegmentationRoute::Latent => "latent",
            SegmentationRoute::Consensus => "consensus",
        }
    }

    /// Whether the route carries the indicators along a point map (every route
    /// but [`SegmentationRoute::Latent`] and [`SegmentationRoute::Consensus`]).
    pub fn is_point_map(self) -> bool {
        !matches!(self, SegmentationRoute::Latent | SegmentationRoute::Consensus)
    }
}

impl std::fmt::Display for SegmentationRoute {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SegmentationRoute {
    type Err = Error;

    /// A route by its name; an unknown name is an error listing the choices.
    fn from_str(s: &str) -> Result<Self, Error> {
        Self::ALL.into_iter().find(|r| r.name() == s).ok_or_else(|| Error::Config {
            field: "route".into(),
            why: format!("unknown route '{s}' (choices: {})", names(Self::ALL.map(Self::name))),
        })
    }
}

fn names<const N: usize>(list: [&str; N]) -> String {
    list.join(", ")
}

/// The routes of [`SegmentationRoute::Consensus`]: the two best extrinsic
/// maps and the best intrinsic one.
pub const CONSENSUS: [SegmentationRoute; 3] =
    [SegmentationRoute::Deform, SegmentationRoute::Orient, SegmentationRoute::Rigid];

/// The cleanup of the argmax labelling on the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Cleanup {
    /// Boundary refinement on the target's geometry (the indicators diffused
    /// on the faces with weights that drop across concave creases, argmax),
    /// then clean (the best cleanup on PSB).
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

impl Cleanup {
    /// Every cleanup, the plain argmax first.
    pub const ALL: [Cleanup; 5] = [Cleanup::None, Cleanup::Paper, Cleanup::Keep, Cleanup::Clean, Cleanup::Refine];

    /// The cleanup's name (`refine`, ...), as the CLI spells it.
    pub fn name(self) -> &'static str {
        match self {
            Cleanup::Refine => "refine",
            Cleanup::Clean => "clean",
            Cleanup::Paper => "paper",
            Cleanup::Keep => "keep",
            Cleanup::None => "none",
        }
    }
}

impl std::fmt::Display for Cleanup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Cleanup {
    type Err = Error;

    /// A cleanup by its name; an unknown name is an error listing the choices.
    fn from_str(s: &str) -> Result<Self, Error> {
        Self::ALL.into_iter().find(|c| c.name() == s).ok_or_else(|| Error::Config {
            field: "cleanup".into(),
            why: format!("unknown cleanup '{s}' (choices: {})", names(Self::ALL.map(Self::name))),
        })
    }
}

/// The options of [`transfer_labels`] and [`SegmentationPair`].
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentationOptions {
    /// The route of the indicators ([`transfer_labels`]).
    pub route: SegmentationRoute,
    /// The cleanup of the argmax labelling ([`transfer_labels`]).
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
    /// [`SegmentationRoute::DeformZoomout`]; its affine part is
    /// [`SegmentationRoute::Affine`]'s.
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

/// Carries `face_labels` (one label per face of `src`) to `dst` along
/// `options.route`, cleaned by `options.cleanup` (module docs).
pub fn transfer_labels(
    src: &Shape,
    dst: &Shape,
    face_labels: &[usize],
    options: &SegmentationOptions,
    method: &Method,
) -> Result<TransferredSegmentation, Error> {
    SegmentationPair::new(src, dst, options, method)?.transfer(options.route, options.cleanup, face_labels)
}

/// Of several labellings of the same target (one per route), the one that
/// agrees best with the others: the smallest summed Rand index error against
/// them (ties: the first). The rule of [`SegmentationRoute::Consensus`].
pub fn consensus(mut candidates: Vec<TransferredSegmentation>) -> Result<TransferredSegmentation, Error> {
    let faces: Vec<&[usize]> = candidates.iter().map(|c| c.face_labels.as_slice()).collect();
    let best = consensus_index(&faces)?;
    Ok(candidates.swap_remove(best))
}

/// The index of the labelling [`consensus`] keeps.
pub fn consensus_index(face_labels: &[&[usize]]) -> Result<usize, Error> {
    if face_labels.is_empty() {
        return Err(Error::Config { field: "consensus".into(), why: "no labellings to choose from".into() });
    }
    let mut best = (f64::INFINITY, 0);
    for (a, fa) in face_labels.iter().enumerate() {
        let mut sum = 0.0;
        for (b, fb) in face_labels.iter().enumerate() {
            if a != b {
                sum += modlat_eval::segmentation_scores(fa, fb, None)?.rand_index_error;
            }
        }
        if sum < best.0 {
            best = (sum, a);
        }
    }
    Ok(best.1)
}

/// The indicators of one source labelling carried to the target along one
/// route, before any cleanup ([`SegmentationPair::carry`]); every cleanup
/// starts from them ([`SegmentationPair::clean`]).
#[derive(Debug, Clone)]
pub struct Carried {
    /// The route they took.
    pub route: SegmentationRoute,
    /// The carried indicators and the plain argmax labelling.
    pub argmax: TransferredSegmentation,
    /// The pairs of source parts that touch (the paper's post-processing keeps to them).
    allowed: std::collections::BTreeSet<(usize, usize)>,
}

/// The route-independent work of segmentation transfers from one shape to
/// another, done once: the training descriptors, the latent modules, every
/// route's point map, the target's neighbourhoods and boundary refiner. Each
/// is computed the first time a route or cleanup needs it and kept.
pub struct SegmentationPair<'a> {
    src: &'a Shape,
    dst: &'a Shape,
    options: SegmentationOptions,
    method: Method,
    train: ResolvedSpec,
    descriptors: Option<(std::borrow::Cow<'a, Descriptors>, std::borrow::Cow<'a, Descriptors>)>,
    maps: BTreeMap<SegmentationRoute, PointMap>,
    alignments: BTreeMap<SegmentationRoute, AlignReport>,
    seconds: BTreeMap<SegmentationRoute, f64>,
    modules: Option<(modlat_latent::ShapeModule, modlat_latent::ShapeModule)>,
    neighbors: Option<Vec<Vec<usize>>>,
    refiner: Option<BoundaryRefiner>,
}

impl<'a> SegmentationPair<'a> {
    /// A pair whose training spec `options.train` is resolved on `src`.
    pub fn new(src: &'a Shape, dst: &'a Shape, options: &SegmentationOptions, method: &Method) -> Result<Self, Error> {
        let train = src.resolve(&options.train)?;
        Ok(Self::with_spec(src, dst, train, options, method))
    }

    /// A pair with a training spec resolved elsewhere (on the first shape of
    /// a collection, so that every pair's descriptors mean the same).
    pub fn with_spec(
        src: &'a Shape,
        dst: &'a Shape,
        train: ResolvedSpec,
        options: &SegmentationOptions,
        method: &Method,
    ) -> Self {
        SegmentationPair {
            src,
            dst,
            options: options.clone(),
            method: method.clone(),
            train,
            descriptors: None,
            maps: BTreeMap::new(),
            alignments: BTreeMap::new(),
            seconds: BTreeMap::new(),
            modules: None,
            neighbors: None,
            refiner: None,
        }
    }

    /// Uses descriptors of the training spec computed before on each shape
    /// ([`Shape::descriptors`], raw values), so that a shape in several pairs
    /// computes them once.
    pub fn with_descriptors(mut self, src: &'a Descriptors, dst: &'a Descriptors) -> Result<Self, Error> {
        for (d, shape) in [(src, self.src), (dst, self.dst)] {
            if d.values.nrows() != shape.n_vertices() || d.values.ncols() != self.train.n_columns() {
                return Err(Error::Config {
                    field: "descriptors".into(),
                    why: format!(
                        "{} × {} descriptors given for {} ({} vertices, {} training columns)",
                        d.values.nrows(),
                        d.values.ncols(),
                        shape.name(),
                        shape.n_vertices(),
                        self.train.n_columns()
                    ),
                });
            }
        }
        self.descriptors = Some((std::borrow::Cow::Borrowed(src), std::borrow::Cow::Borrowed(dst)));
        Ok(self)
    }

    /// The source shape.
    pub fn source(&self) -> &Shape {
        self.src
    }

    /// The target shape.
    pub fn target(&self) -> &Shape {
        self.dst
    }

    /// The options.
    pub fn options(&self) -> &SegmentationOptions {
        &self.options
    }

    fn descriptors(&mut self) -> Result<(&Descriptors, &Descriptors), Error> {
        if self.descriptors.is_none() {
            let a = self.src.descriptors(&self.train)?;
            let b = self.dst.descriptors(&self.train)?;
            self.descriptors = Some((std::borrow::Cow::Owned(a), std::borrow::Cow::Owned(b)));
        }
        match &self.descriptors {
            Some((a, b)) => Ok((a.as_ref(), b.as_ref())),
            None => Err(Error::Config { field: "descriptors".into(), why: "not computed".into() }),
        }
    }

    fn eigenpairs(&self) -> usize {
        self.src.spectrum().evals.len().min(self.dst.spectrum().evals.len())
    }

    /// ZoomOut from `k_start` to `zoomout_to` by 10 (capped at the eigenpairs) of a map from the target to the source.
    fn zoom(&self, map: &PointMap, k_start: usize) -> Result<PointMap, Error> {
        let k_max = self.eigenpairs();
        let k_start = k_start.min(k_max);
        let schedule = ZoomOutOptions { k_start, k_end: self.options.zoomout_to.min(k_max).max(k_start), step: 10 };
        Ok(zoomout(self.dst.spectrum(), self.src.spectrum(), map, &schedule)?.map)
    }

    fn compute_map(&mut self, route: SegmentationRoute) -> Result<PointMap, Error> {
        let (src, dst, o) = (self.src, self.dst, &self.options);
        Ok(match route {
            SegmentationRoute::Orient => {
                let k_max = o.pointmap.k_max.min(self.eigenpairs());
                let capped = PointMapOptions {
                    method: crate::pointmap::PointMapMethod::FmapOrientZoomout,
                    k: o.pointmap.k.min(k_max),
                    k_max,
                    ..o.pointmap.clone()
                };
                // From the target to the source: its pull-back carries the source's indicators.
                point_map(dst, src, &capped)?.map
            }
            SegmentationRoute::Pointmap => {
                let fmap_k = o.fmap_k;
                let (da, db) = self.descriptors()?;
                let fa = modlat_dictionary::min_max_normalize(da.values.as_ref())?;
                let fb = modlat_dictionary::min_max_normalize(db.values.as_ref())?;
                let (fmap, _) = FunctionalMap::fit(
                    src.spectrum(),
                    dst.spectrum(),
                    fa.as_ref(),
                    fb.as_ref(),
                    &FmapOptions::with_k(fmap_k),
                )?;
                // For every target vertex, its source vertex.
                let images = modlat_fmap::point_map(src.spectrum(), dst.spectrum(), &fmap)?;
                PointMap::new(images, src.mesh().n_vertices())?
            }
            SegmentationRoute::Rigid => {
                let aligned = rigid_point_map(src.mesh(), dst.mesh(), &o.rigid)?;
                self.alignments.insert(route, aligned.report);
                aligned.map
            }
            SegmentationRoute::Affine => {
                let aligned = affine_point_map(src.mesh(), dst.mesh(), &o.deform.affine)?;
                self.alignments.insert(route, aligned.report);
                aligned.map
            }
            SegmentationRoute::Deform => {
                let aligned = deform_point_map(src.mesh(), dst.mesh(), dst.spectrum(), &o.deform)?;
                self.alignments.insert(route, aligned.report);
                aligned.map
            }
            SegmentationRoute::Zoomout | SegmentationRoute::RigidZoomout | SegmentationRoute::DeformZoomout => {
                let base = match route {
                    SegmentationRoute::Zoomout => SegmentationRoute::Pointmap,
                    SegmentationRoute::RigidZoomout => SegmentationRoute::Rigid,
                    _ => SegmentationRoute::Deform,
                };
                let base = self.point_map(base)?.clone();
                self.zoom(&base, self.options.fmap_k)?
            }
            SegmentationRoute::Latent | SegmentationRoute::Consensus => {
                return Err(Error::Config {
                    field: "route".into(),
                    why: format!("the {route} route does not go through a point map"),
                });
            }
        })
    }

    /// The point map of a point-map route, from the target to the source
    /// (for every target vertex, its source vertex), computed once. The
    /// ZoomOut routes refine their base route's map, which is kept too.
    pub fn point_map(&mut self, route: SegmentationRoute) -> Result<&PointMap, Error> {
        if !self.maps.contains_key(&route) {
            let t0 = std::time::Instant::now();
            let map = self.compute_map(route)?;
            self.seconds.insert(route, t0.elapsed().as_secs_f64());
            self.maps.insert(route, map);
        }
        self.maps.get(&route).ok_or_else(|| Error::Config { field: "route".into(), why: "no map kept".into() })
    }

    /// Seconds spent computing the point map of `route` (its own step: a
    /// ZoomOut route's refinement, not its base map), when it was computed.
    pub fn seconds(&self, route: SegmentationRoute) -> Option<f64> {
        self.seconds.get(&route).copied()
    }

    /// What the extrinsic alignment of `route` did (rigid, affine, deform), when it ran.
    pub fn alignment(&self, route: SegmentationRoute) -> Option<&AlignReport> {
        self.alignments.get(&route)
    }

    fn modules(&mut self) -> Result<&(modlat_latent::ShapeModule, modlat_latent::ShapeModule), Error> {
        if self.modules.is_none() {
            let spec = crate::spec_key(&self.train);
            let (src_name, dst_name) = (self.src.name().to_string(), self.dst.name().to_string());
            let method = self.method.clone();
            let (da, db) = self.descriptors()?;
            let names = |d: &Descriptors| d.columns.iter().map(|c| c.name.clone()).collect::<Vec<_>>();
            let (a, _) = method.module.build(&src_name, &spec, names(da), da.values.as_ref())?;
            let (b, _) = method.module.build(&dst_name, &spec, names(db), db.values.as_ref())?;
            self.modules = Some((a, b));
        }
        self.modules.as_ref().ok_or_else(|| Error::Config { field: "route".into(), why: "no modules kept".into() })
    }

    fn transfer_options(&self) -> SegmentTransferOptions {
        SegmentTransferOptions {
            indicators: if self.options.hard_indicators { IndicatorKind::Hard } else { IndicatorKind::AreaShares },
            postprocess: None,
        }
    }

    /// Carries the indicators of `face_labels` (one label per source face)
    /// along `route` (not [`SegmentationRoute::Consensus`], which picks among
    /// cleaned labellings: [`SegmentationPair::transfer`]).
    pub fn carry(&mut self, route: SegmentationRoute, face_labels: &[usize]) -> Result<Carried, Error> {
        let (src, dst) = (self.src, self.dst);
        if face_labels.len() != src.mesh().n_faces() {
            return Err(Error::Config {
                field: "labels".into(),
                why: format!(
                    "{} labels given, but {} has {} faces",
                    face_labels.len(),
                    src.name(),
                    src.mesh().n_faces()
                ),
            });
        }
        let seg = self.transfer_options();
        let argmax = match route {
            SegmentationRoute::Consensus => {
                return Err(Error::Config {
                    field: "route".into(),
                    why: "consensus picks among cleaned labellings: use SegmentationPair::transfer".into(),
                });
            }
            SegmentationRoute::Latent => {
                let method = self.method.clone();
                let (a, b) = self.modules()?;
                let route = crate::transfer(a, b, &method)?;
                transfer_segmentation(&route, src.mesh(), face_labels, dst.mesh(), &seg)?
            }
            _ => {
                let map = self.point_map(route)?.clone();
                transfer_segmentation(&PullBack::new(map), src.mesh(), face_labels, dst.mesh(), &seg)?
            }
        };
        let allowed = part_adjacency_of_faces(src.mesh(), face_labels)?;
        Ok(Carried { route, argmax, allowed })
    }

    fn neighbors(&mut self) -> &[Vec<usize>] {
        let mesh = self.dst.mesh();
        self.neighbors.get_or_insert_with(|| modlat_mesh::vertex_neighbors(mesh.n_vertices(), mesh.faces()))
    }

    /// The carried labelling cleaned by `cleanup` (each cleanup from the same argmax).
    pub fn clean(&mut self, carried: &Carried, cleanup: Cleanup) -> Result<TransferredSegmentation, Error> {
        let out = &carried.argmax;
        let initial = &out.initial_vertex_labels;
        let dst = self.dst.mesh();
        let (vertex_labels, report) = match cleanup {
            Cleanup::None => (initial.clone(), None),
            Cleanup::Paper | Cleanup::Keep => {
                let options =
                    PostProcessOptions { keep_largest_per_label: cleanup == Cleanup::Keep, ..self.options.paper };
                let allowed = &carried.allowed;
                let (labels, report) = postprocess(self.neighbors(), initial, allowed, &options)?;
                (labels, Some(report))
            }
            Cleanup::Clean => (largest_components_only(self.neighbors(), initial)?.0, None),
            Cleanup::Refine => {
                if self.refiner.is_none() {
                    self.refiner = Some(BoundaryRefiner::new(dst, &self.options.refine)?);
                }
                let columns = match &self.refiner {
                    Some(r) => r.refine(out.soft.as_ref())?,
                    None => return Err(Error::Config { field: "refine".into(), why: "no refiner kept".into() }),
                };
                let start = face_to_vertex_labels(dst, &columns_to_ids(&columns, &out.labels)?)?;
                (largest_components_only(self.neighbors(), &start)?.0, None)
            }
        };
        let face_labels = vertex_to_face_labels(dst, &vertex_labels)?;
        Ok(TransferredSegmentation {
            labels: out.labels.clone(),
            soft: out.soft.clone(),
            initial_vertex_labels: initial.clone(),
            vertex_labels,
            face_labels,
            postprocess: report,
        })
    }

    /// One route and one cleanup: [`SegmentationPair::carry`] then
    /// [`SegmentationPair::clean`]; for [`SegmentationRoute::Consensus`], the
    /// [`consensus`] of the [`CONSENSUS`] routes with the same cleanup (a
    /// member that fails fails the consensus).
    pub fn transfer(
        &mut self,
        route: SegmentationRoute,
        cleanup: Cleanup,
        face_labels: &[usize],
    ) -> Result<TransferredSegmentation, Error> {
        if route == SegmentationRoute::Consensus {
            let mut outs = Vec::with_capacity(CONSENSUS.len());
            for member in CONSENSUS {
                outs.push(self.transfer(member, cleanup, face_labels)?);
            }
            return consensus(outs);
        }
        let carried = self.carry(route, face_labels)?;
        self.clean(&carried, cleanup)
    }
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
    fn consensus_keeps_the_labelling_closest_to_the_others() {
        let a = [0, 0, 1, 1, 2, 2];
        let b = [5, 5, 1, 1, 2, 2]; // the same partition as a, other names
        let c = [0, 1, 0, 1, 0, 1];
        assert_eq!(consensus_index(&[&c, &a, &b]).unwrap(), 1);
        assert_eq!(consensus_index(&[&a, &c]).unwrap(), 0, "a tie goes to the first");
        assert!(consensus_index(&[]).is_err());
    }

    #[test]
    fn routes_and_cleanups_are_named_once() {
        for r in SegmentationRoute::ALL {
            assert_eq!(r.name().parse::<SegmentationRoute>().unwrap(), r);
            assert_eq!(serde_json::to_value(r).unwrap(), serde_json::Value::String(r.name().into()));
        }
        for c in Cleanup::ALL {
            assert_eq!(c.name().parse::<Cleanup>().unwrap(), c);
            assert_eq!(serde_json::to_value(c).unwrap(), serde_json::Value::String(c.name().into()));
        }
        let e = "deformed".parse::<SegmentationRoute>().unwrap_err().to_string();
        assert!(e.contains("'deformed'") && e.contains("deform-zoomout") && e.contains("consensus"), "{e}");
        let e = "tidy".parse::<Cleanup>().unwrap_err().to_string();
        assert!(e.contains("'tidy'") && e.contains("none, paper, keep, clean, refine"), "{e}");
    }

    #[test]
    fn the_deform_route_carries_bands_to_a_bent_copy() {
        let (blob, copy, labels) = blob_and_bent_copy();
        let src = Shape::from_mesh("blob", blob, 30).unwrap();
        let dst = Shape::from_mesh("bent", copy, 30).unwrap();
        let method = crate::MethodConfig::default().check().unwrap();
        // The affine map cannot undo the bend: it keeps fewer faces than the deformation.
        for (route, cleanup, share) in [
            (SegmentationRoute::Deform, Cleanup::None, 0.97),
            (SegmentationRoute::Deform, Cleanup::Refine, 0.97),
            (SegmentationRoute::Affine, Cleanup::Clean, 0.9),
        ] {
            let options = SegmentationOptions { route, cleanup, ..SegmentationOptions::default() };
            let out = transfer_labels(&src, &dst, &labels, &options, &method).unwrap();
            // The same faces: the transferred labels are the source's, face for face, but for a few at the cuts.
            let same = out.face_labels.iter().zip(&labels).filter(|(a, b)| a == b).count();
            assert!(same as f64 > share * labels.len() as f64, "{route:?} {cleanup:?}: {same} of {}", labels.len());
        }
        // The cleanups of one carried labelling are those of the segmentation crate's own transfer:
        // the paper's post-processing run apart from the carrying equals it run inside.
        let mut pair = SegmentationPair::new(&src, &dst, &SegmentationOptions::default(), &method).unwrap();
        let carried = pair.carry(SegmentationRoute::Rigid, &labels).unwrap();
        let map = pair.point_map(SegmentationRoute::Rigid).unwrap().clone();
        let own = transfer_segmentation(
            &PullBack::new(map),
            src.mesh(),
            &labels,
            dst.mesh(),
            &SegmentTransferOptions::paper(),
        )
        .unwrap();
        let paper = pair.clean(&carried, Cleanup::Paper).unwrap();
        assert_eq!(paper.face_labels, own.face_labels);
        assert_eq!(pair.clean(&carried, Cleanup::None).unwrap().vertex_labels, own.initial_vertex_labels);
        assert!(pair.alignment(SegmentationRoute::Rigid).is_some() && pair.seconds(SegmentationRoute::Rigid).is_some());
        // The consensus route through the pair is the consensus of its members' labellings.
        let members: Vec<_> = CONSENSUS.iter().map(|&r| pair.transfer(r, Cleanup::Clean, &labels).unwrap()).collect();
        let picked = pair.transfer(SegmentationRoute::Consensus, Cleanup::Clean, &labels).unwrap();
        assert_eq!(picked.face_labels, consensus(members).unwrap().face_labels);
        // Labels of the wrong length are refused.
        let options = SegmentationOptions { route: SegmentationRoute::Deform, ..SegmentationOptions::default() };
        assert!(transfer_labels(&src, &dst, &labels[1..], &options, &method).is_err());
    }
}
