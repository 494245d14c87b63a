//! Figure 8 (paper §4.2): segmentation transfer on the Princeton
//! Segmentation Benchmark, scored with the benchmark's partition metrics.
//!
//! Protocol: every category of `psb/` (3 meshes, 3 human segmentations
//! each); every mesh scaled to unit area (so the descriptor scales resolved
//! on the category's first mesh mean the same on all three). For every
//! ordered pair of meshes and every human segmentation of the source, the
//! part indicators (area shares) travel to the target by
//! * `latent`: the two shapes' latent spaces (modules trained on the
//!   configured descriptors; transport of Eq. 8), argmax;
//! * `pointmap`: pull-back along the point map of the classical functional
//!   map fitted on the same descriptors, argmax;
//! * `zoomout`: the same point map refined by ZoomOut (Melzi et al. 2019,
//!   `modlat_fmap::zoomout`), argmax;
//!
//! each as the plain argmax, with the §4.2 post-processing (`+post`), with
//! the post-processing sparing the largest component of every label
//! (`+keep`), and with only the largest component of every label kept
//! (`+clean`, `modlat_segment::largest_components_only`). Every
//! transferred labelling is scored against every human segmentation of the
//! target. `human` scores each human segmentation against the other humans'
//! on the same mesh (the benchmark's consistency of people). Metrics count
//! faces (the benchmark's Rand index, GCE, LCE); the area-weighted Rand
//! index error and Hamming distance are in the JSON. One picture per
//! category (source labels, the transfers named in `pictures`, a human on the
//! target) and coloured PLYs of those transfers for every pair under
//! `target/fig8-ply/`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use faer::Mat;
use modlat_descriptors::DescriptorSpec;
use modlat_eval::{SegmentationScores, segmentation_scores};
use modlat_fmap::{FmapOptions, FunctionalMap, ZoomOutOptions, point_map, zoomout};
use modlat_latent::ShapeModule;
use modlat_segment::{
    BoundaryRefiner, LabelSet, PostProcessOptions, RefineOptions, SegmentTransferOptions, columns_to_ids,
    face_to_vertex_labels, largest_components_only, part_adjacency_of_faces, postprocess, transfer_segmentation,
    vertex_to_face_labels,
};
use modlat_transfer::{PointMap, PullBack, Transfer};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::ExperimentArgs;
use crate::common::{Experiment, Shape, workspace_root};
use modlat::MethodConfig;

use crate::method::{build_module, check};
use crate::render;

/// Parameters (`xtask/config/fig8.toml`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Config {
    /// Categories (directories of `psb/`); empty = all.
    categories: Vec<String>,
    /// Eigenpairs per shape.
    k_spectrum: usize,
    /// Descriptors: the latent spaces' training set and the functional map's
    /// descriptors (resolved on the first mesh of each category).
    descriptors: String,
    /// Functional-map options.
    fmap: FmapOptions,
    /// Run the latent route.
    latent: bool,
    /// Method options of the latent route.
    method: MethodConfig,
    /// Pixel size of one picture panel.
    picture_size: usize,
    /// Write coloured PLYs of every pair (first human segmentation of the source).
    plys: bool,
    /// Training descriptors of the latent route, when not `descriptors`
    /// (resolved the same way).
    #[serde(default)]
    latent_descriptors: Option<String>,
    /// ZoomOut schedule of the `zoomout` route (the functional map's point
    /// map refined); absent = no such route.
    #[serde(default)]
    zoomout: Option<ZoomOutOptions>,
    /// The `orient` route: the façade's default point map
    /// (`modlat::pointmap::point_map`, `fmap-orient-zoomout`) from the target
    /// to the source, pulled back; absent = no such route.
    #[serde(default)]
    orient: Option<OrientConfig>,
    /// The `rigid` route (`modlat::align::rigid_point_map`: the target
    /// rigidly aligned onto the source, nearest neighbours) and, with
    /// `zoomout`, `rigid-zoomout` (that map refined by ZoomOut).
    #[serde(default)]
    rigid: bool,
    /// A directory of per-category results (`target/fig8-cache/...`, relative
    /// to the workspace) whose latent routes are taken instead of computed,
    /// when their run had the same spectrum, descriptors and method.
    #[serde(default)]
    latent_from: Option<PathBuf>,
    /// The `consensus` route: per pair and source segmentation, the labelling
    /// of these routes (with the same variant, `+clean` or a refinement) that
    /// agrees best with the others (smallest summed Rand index error).
    #[serde(default)]
    consensus: Vec<String>,
    /// Compute nothing: every category comes from the cache, or else whole
    /// from `latent_from` (the earlier run's routes only; not part of the
    /// cache key).
    #[serde(default, skip_serializing)]
    assemble_only: bool,
    /// The route whose four metrics are listed per category (the façade's
    /// default; not part of the cache key).
    #[serde(default = "default_route", skip_serializing)]
    default_route: String,
    /// The `vote` route: the mean of the `zoomout` and `orient` indicators.
    #[serde(default)]
    vote: bool,
    /// Boundary refinements (`modlat_segment::BoundaryRefiner`), each a
    /// variant `+<name>` of every route: the refined face labels, then the
    /// largest component of every label kept.
    #[serde(default)]
    refine: BTreeMap<String, RefineOptions>,
    /// Transferred labellings drawn in the category pictures (and written as
    /// PLYs), `<route><variant>` names of the tables.
    pictures: Vec<String>,
    /// Reuse the per-category results a run with the same config left under
    /// `target/fig8-cache/` (so that categories can run in separate
    /// processes, `--config` with a subset, and one last run assembles them).
    #[serde(default)]
    reuse: bool,
    /// The non-rigid extrinsic routes (`modlat::align::deform_point_map`:
    /// rigid, affine, then a smooth spectral displacement of the target),
    /// one route per entry named by its key, and with `zoomout` also
    /// `<key>-zoomout` (that map refined by ZoomOut).
    #[serde(default)]
    deform: BTreeMap<String, modlat::align::DeformOptions>,
    /// The routes computed in this run (names of the route column without the
    /// variant, e.g. `deform-zoomout`); empty = every configured route. The
    /// members of `consensus` are computed when it is. Routes not computed
    /// are taken from `routes_from`.
    #[serde(default)]
    compute: Vec<String>,
    /// A directory of per-category results (`target/fig8-cache/...`, relative
    /// to the workspace) from a run with the same spectrum and descriptors,
    /// whose routes not computed in this run (see `compute`) are merged in.
    #[serde(default)]
    routes_from: Option<PathBuf>,
    /// More consensus routes, each named by its key, over its own members
    /// (as `consensus`).
    #[serde(default)]
    consensus_more: BTreeMap<String, Vec<String>>,
    /// With every consensus route `<c>`, also `<c>-oracle`: the member that
    /// agrees best with the target's human segmentations (uses the ground
    /// truth; an upper bound on what a selector among the members can reach).
    #[serde(default)]
    oracle: bool,
    /// A directory (relative to the workspace) where every pair's point maps
    /// are kept, keyed by route and options, and taken from on a rerun (not
    /// part of the cache key).
    #[serde(default, skip_serializing)]
    maps_cache: Option<PathBuf>,
}

impl Config {
    /// Whether route `base` (without variant) is computed in this run.
    fn computes(&self, base: &str) -> bool {
        self.compute.is_empty()
            || self.compute.iter().any(|c| c == base)
            || self
                .consensus_sets()
                .iter()
                .any(|(name, members)| self.compute.iter().any(|c| c == name) && members.iter().any(|c| c == base))
    }

    /// Every consensus route (`consensus`, then `consensus_more`) with its members.
    fn consensus_sets(&self) -> Vec<(String, Vec<String>)> {
        std::iter::once(("consensus".to_string(), self.consensus.clone()))
            .chain(self.consensus_more.clone())
            .filter(|(_, m)| !m.is_empty())
            .collect()
    }

    /// The deform routes' names: each key, then `<key>-zoomout` with ZoomOut.
    fn deform_bases(&self) -> Vec<String> {
        self.deform
            .keys()
            .flat_map(|k| std::iter::once(k.clone()).chain(self.zoomout.is_some().then(|| format!("{k}-zoomout"))))
            .collect()
    }
}

/// The route (without variant) of a route × variant name.
fn base_of(route: &str) -> &str {
    route.split('+').next().unwrap_or(route)
}

fn default_route() -> String {
    "zoomout+clean".into()
}

/// The basis sizes of the `orient` route's point map (method `fmap-orient-zoomout`).
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct OrientConfig {
    /// Size of the functional map.
    k: usize,
    /// ZoomOut's last basis size.
    k_max: usize,
    /// ZoomOut's step.
    step: usize,
}

/// Routes of the indicator functions, in table order.
const BASES: [&str; 8] = ["latent", "pointmap", "zoomout", "orient", "vote", "rigid", "rigid-zoomout", "consensus"];

/// Labelling variants of every route: the plain argmax, the paper's §4.2
/// post-processing, the same sparing the largest component of every label,
/// and the largest component of every label only; then the configured
/// refinements.
const VARIANTS: [&str; 4] = ["", "+post", "+keep", "+clean"];

/// Every route × variant name, then `human`, in table order.
fn routes(config: &Config) -> Vec<String> {
    let variants: Vec<String> =
        VARIANTS.iter().map(|v| v.to_string()).chain(config.refine.keys().map(|k| format!("+{k}"))).collect();
    let (before, after) = BASES.split_at(BASES.len() - 1);
    let bases: Vec<String> = before
        .iter()
        .map(|b| b.to_string())
        .chain(config.deform_bases())
        .chain(after.iter().map(|b| b.to_string()))
        .chain(config.consensus_more.keys().cloned())
        .chain(config.consensus_sets().into_iter().filter(|_| config.oracle).map(|(name, _)| format!("{name}-oracle")))
        .collect();
    let mut out: Vec<String> = bases.iter().flat_map(|b| variants.iter().map(move |v| format!("{b}{v}"))).collect();
    out.push("human".into());
    out
}

/// A mesh of a category with its human segmentations.
pub(crate) struct Member {
    pub(crate) shape: Shape,
    pub(crate) segs: Vec<Vec<usize>>,
    pub(crate) areas: Vec<f64>,
}

/// Scores of one category.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct CategoryResult {
    category: String,
    meshes: Vec<String>,
    /// Mean face-count scores per route.
    routes: BTreeMap<String, SegmentationScores>,
    /// Mean area-weighted scores per route.
    routes_area: BTreeMap<String, SegmentationScores>,
    /// Scored (transfer, human) comparisons per route.
    comparisons: BTreeMap<String, usize>,
    /// Mean labels of the source missing on the target, per route.
    missing_labels: BTreeMap<String, f64>,
    /// Problems met (a route that failed on a pair).
    failures: Vec<String>,
    seconds: f64,
    /// Mean seconds of one `deform_point_map` (pair), when computed.
    #[serde(default)]
    deform_seconds: Option<f64>,
}

/// A point map computed on demand.
type MapFn<'a> = Box<dyn Fn() -> Result<PointMap> + 'a>;

/// The mean of two pull-backs' results (the `vote` route).
struct Vote([PullBack; 2]);

impl Transfer for Vote {
    fn method(&self) -> &str {
        "vote"
    }

    fn source_vertices(&self) -> usize {
        self.0[0].source_vertices()
    }

    fn target_vertices(&self) -> usize {
        self.0[0].target_vertices()
    }

    fn transfer(
        &self,
        f: faer::MatRef<'_, f64>,
    ) -> Result<modlat_transfer::Transferred, modlat_transfer::TransferError> {
        let mut out = self.0[0].transfer(f)?;
        let other = self.0[1].transfer(f)?;
        out.values = Mat::from_fn(out.values.nrows(), out.values.ncols(), |i, j| {
            0.5 * (out.values[(i, j)] + other.values[(i, j)])
        });
        Ok(out)
    }
}

/// Loads mesh `id` of a category directory scaled to unit area, its spectrum,
/// operators and human segmentations.
pub(crate) fn load_member(dir: &Path, id: &str, k: usize) -> Result<Member> {
    let path = dir.join(format!("{id}.off"));
    let raw = modlat_io::read_mesh(&path).with_context(|| format!("reading {}", path.display()))?;
    let s = 1.0 / raw.total_area().sqrt();
    let mesh = raw.map_positions(|p| p.map(|c| c * s))?;
    let shape = Shape::from_mesh(id, mesh, k).with_context(|| format!("spectrum of {id}"))?;
    let mut segs = Vec::new();
    for h in 0..32 {
        let p = dir.join("seg").join(format!("{id}_{h}.seg"));
        if !p.is_file() {
            continue;
        }
        let seg = modlat_io::read_segmentation(&p)?;
        if seg.len() != shape.mesh().n_faces() {
            bail!("{}: {} labels for {} faces", p.display(), seg.len(), shape.mesh().n_faces());
        }
        segs.push(seg);
    }
    if segs.is_empty() {
        bail!("no segmentation of {id} in {}", dir.join("seg").display());
    }
    let areas = (0..shape.mesh().n_faces()).map(|f| shape.mesh().face_area(f)).collect();
    Ok(Member { shape, segs, areas })
}

/// The mesh ids of a category directory, in numeric order.
pub(crate) fn mesh_ids(dir: &Path) -> Result<Vec<String>> {
    let mut ids: Vec<(u64, String)> = std::fs::read_dir(dir)
        .with_context(|| format!("listing {}", dir.display()))?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let p = e.path();
            (p.extension().is_some_and(|x| x == "off"))
                .then(|| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
                .flatten()
        })
        .map(|s| (s.parse().unwrap_or(u64::MAX), s))
        .collect();
    ids.sort();
    Ok(ids.into_iter().map(|(_, s)| s).collect())
}

/// Accumulates scores per route.
#[derive(Default)]
struct Tally {
    faces: BTreeMap<String, Vec<SegmentationScores>>,
    area: BTreeMap<String, Vec<SegmentationScores>>,
    missing: BTreeMap<String, Vec<f64>>,
}

impl Tally {
    fn score(
        &mut self,
        route: &str,
        got: &[usize],
        truths: &[&[usize]],
        areas: &[f64],
        n_source_labels: usize,
    ) -> Result<()> {
        for truth in truths {
            self.faces.entry(route.into()).or_default().push(segmentation_scores(got, truth, None)?);
            self.area.entry(route.into()).or_default().push(segmentation_scores(got, truth, Some(areas))?);
        }
        let present = LabelSet::of(got)?.len();
        self.missing.entry(route.into()).or_default().push(n_source_labels.saturating_sub(present) as f64);
        Ok(())
    }
}

fn label_colours(labels: &[usize], ids: &LabelSet) -> Vec<[u8; 3]> {
    labels.iter().map(|&l| render::colour(ids.column(l).unwrap_or(0))).collect()
}

fn run_category(exp: &Experiment, config: &Config, category: &str, ply_dir: &Path) -> Result<CategoryResult> {
    let t0 = std::time::Instant::now();
    let dir = exp.data.join("psb").join(category);
    let ids = mesh_ids(&dir)?;
    let members: Vec<Member> =
        ids.par_iter().map(|id| load_member(&dir, id, config.k_spectrum)).collect::<Result<_>>()?;
    exp.progress(&format!("{category}: {} meshes loaded", members.len()));
    let spec = DescriptorSpec::parse(&config.descriptors)?;
    let resolved = spec.resolve(&members[0].shape.input()).with_context(|| format!("resolving on {}", ids[0]))?;
    let descriptors: Vec<Mat<f64>> = members
        .par_iter()
        .map(|m| Ok(m.shape.descriptors(&resolved)?.normalized_min_max()?.values))
        .collect::<Result<_>>()?;
    let method = check(&config.method)?;
    let reused = reused_latent(config, category)?;
    let compute_latent = config.latent && reused.is_none() && config.computes("latent");
    let latent_spec = config.latent_descriptors.clone().unwrap_or_else(|| config.descriptors.clone());
    let latent_train: Vec<Mat<f64>> = if config.latent_descriptors.is_some() && compute_latent {
        let resolved = DescriptorSpec::parse(&latent_spec)?
            .resolve(&members[0].shape.input())
            .with_context(|| format!("resolving the latent descriptors on {}", ids[0]))?;
        members
            .par_iter()
            .map(|m| Ok(m.shape.descriptors(&resolved)?.normalized_min_max()?.values))
            .collect::<Result<_>>()?
    } else {
        Vec::new()
    };
    let train = if latent_train.is_empty() { &descriptors } else { &latent_train };
    let modules: Vec<Option<ShapeModule>> = if compute_latent {
        members
            .par_iter()
            .zip(train)
            .map(|(m, d)| build_module(&method, m.shape.name(), &latent_spec, d.as_ref()).ok().map(|x| x.0))
            .collect()
    } else {
        members.iter().map(|_| None).collect()
    };
    let mut result = CategoryResult { category: category.into(), meshes: ids.clone(), ..Default::default() };
    for (i, m) in modules.iter().enumerate() {
        if compute_latent && m.is_none() {
            result.failures.push(format!("latent module of {}", ids[i]));
        }
    }
    let mut tally = Tally::default();
    let paper = SegmentTransferOptions::paper();
    let keep = PostProcessOptions { keep_largest_per_label: true, ..PostProcessOptions::default() };
    let neighbours: Vec<Vec<Vec<usize>>> = members
        .iter()
        .map(|m| modlat_mesh::vertex_neighbors(m.shape.mesh().n_vertices(), m.shape.mesh().faces()))
        .collect();
    let refiners: Vec<BTreeMap<String, BoundaryRefiner>> = members
        .par_iter()
        .map(|m| {
            config
                .refine
                .iter()
                .map(|(name, o)| Ok((name.clone(), BoundaryRefiner::new(m.shape.mesh(), o)?)))
                .collect::<Result<_>>()
        })
        .collect::<Result<_>>()?;
    let facade: Vec<modlat::Shape> = if config.orient.is_some() && config.computes("orient") {
        members
            .iter()
            .map(|m| Ok(modlat::Shape::from_parts(m.shape.name(), m.shape.mesh().clone(), m.shape.spectrum().clone())?))
            .collect::<Result<_>>()?
    } else {
        Vec::new()
    };
    let mut picture: Option<Vec<Vec<[u8; 3]>>> = None;
    let mut deform_seconds: Vec<f64> = Vec::new();
    for i in 0..members.len() {
        for j in 0..members.len() {
            if i == j {
                continue;
            }
            let (src, tgt) = (&members[i], &members[j]);
            let mut routes: Vec<(String, Box<dyn Transfer + '_>)> = Vec::new();
            if let (Some(a), Some(b)) = (&modules[i], &modules[j]) {
                match modlat::transfer(a, b, &method) {
                    Ok(t) => routes.push(("latent".into(), Box::new(t))),
                    Err(e) => result.failures.push(format!("latent {} -> {}: {e}", ids[i], ids[j])),
                }
            }
            let mut orient_map = None;
            let mut zoomout_map = None;
            let n_src = src.shape.mesh().n_vertices();
            // A point map of this pair, from the map cache when it holds one computed with the same options.
            let cached =
                |name: &str, options: String, compute: &mut dyn FnMut() -> Result<PointMap>| -> Result<PointMap> {
                    let file = config.maps_cache.as_ref().map(|d| {
                        let hash = options
                            .bytes()
                            .fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3));
                        workspace_root()
                            .join(d)
                            .join(category)
                            .join(format!("{name}_{}_{}_{hash:016x}.json", ids[i], ids[j]))
                    });
                    if let Some(f) = &file
                        && let Some(images) =
                            std::fs::read_to_string(f).ok().and_then(|t| serde_json::from_str::<Vec<usize>>(&t).ok())
                    {
                        return Ok(PointMap::new(images, n_src)?);
                    }
                    let map = compute()?;
                    if let Some(f) = &file {
                        if let Some(parent) = f.parent() {
                            std::fs::create_dir_all(parent)
                                .with_context(|| format!("creating {}", parent.display()))?;
                        }
                        std::fs::write(f, serde_json::to_string(map.images())?)
                            .with_context(|| format!("writing {}", f.display()))?;
                    }
                    Ok(map)
                };
            let base_key = serde_json::to_string(&(config.k_spectrum, &config.descriptors))?;
            if let Some(o) = config.orient.as_ref().filter(|_| config.computes("orient")) {
                let options =
                    modlat::pointmap::PointMapOptions { k: o.k, k_max: o.k_max, step: o.step, ..Default::default() };
                // From the target to the source: its pull-back carries source functions to the target.
                let key = format!("{base_key}{}", serde_json::to_string(o)?);
                match cached("orient", key, &mut || {
                    Ok(modlat::pointmap::point_map(&facade[j], &facade[i], &options)?.map)
                }) {
                    Ok(map) => orient_map = Some(map),
                    Err(e) => result.failures.push(format!("orient {} -> {}: {e}", ids[i], ids[j])),
                }
            }
            if config.computes("pointmap") || config.computes("zoomout") {
                let key = format!("{base_key}{}", serde_json::to_string(&config.fmap)?);
                let fmap = cached("pointmap", key.clone(), &mut || {
                    let (c, _) = FunctionalMap::fit(
                        src.shape.spectrum(),
                        tgt.shape.spectrum(),
                        descriptors[i].as_ref(),
                        descriptors[j].as_ref(),
                        &config.fmap,
                    )?;
                    Ok(PointMap::new(point_map(src.shape.spectrum(), tgt.shape.spectrum(), &c)?, n_src)?)
                });
                match fmap {
                    Ok(map) => {
                        if let Some(z) = &config.zoomout {
                            let zkey = format!("{key}{}", serde_json::to_string(z)?);
                            match cached("zoomout", zkey, &mut || {
                                Ok(zoomout(tgt.shape.spectrum(), src.shape.spectrum(), &map, z)?.map)
                            }) {
                                Ok(refined) => {
                                    zoomout_map = Some(refined.clone());
                                    routes.push(("zoomout".into(), Box::new(PullBack::new(refined))));
                                }
                                Err(e) => result.failures.push(format!("zoomout {} -> {}: {e}", ids[i], ids[j])),
                            }
                        }
                        routes.push(("pointmap".into(), Box::new(PullBack::new(map))));
                    }
                    Err(e) => result.failures.push(format!("pointmap {} -> {}: {e:#}", ids[i], ids[j])),
                }
            }
            let mut extrinsic: Vec<(String, String, MapFn<'_>)> = Vec::new();
            if config.rigid {
                extrinsic.push((
                    "rigid".into(),
                    "rigid".into(),
                    Box::new(|| {
                        Ok(modlat::align::rigid_point_map(src.shape.mesh(), tgt.shape.mesh(), &Default::default())?.map)
                    }),
                ));
            }
            for (name, options) in &config.deform {
                extrinsic.push((
                    name.clone(),
                    serde_json::to_string(options)?,
                    Box::new(move || {
                        Ok(modlat::align::deform_point_map(
                            src.shape.mesh(),
                            tgt.shape.mesh(),
                            tgt.shape.spectrum(),
                            options,
                        )?
                        .map)
                    }),
                ));
            }
            for (name, key, compute) in &extrinsic {
                let zoomed = format!("{name}-zoomout");
                let (plain, refined) = (config.computes(name), config.zoomout.is_some() && config.computes(&zoomed));
                if !plain && !refined {
                    continue;
                }
                let t = std::time::Instant::now();
                match cached(name, format!("{base_key}{key}"), &mut || compute()) {
                    Ok(map) => {
                        if name != "rigid" {
                            deform_seconds.push(t.elapsed().as_secs_f64());
                        }
                        if let (true, Some(z)) = (refined, &config.zoomout) {
                            let zkey = format!("{base_key}{key}{}", serde_json::to_string(z)?);
                            match cached(&zoomed, zkey, &mut || {
                                Ok(zoomout(tgt.shape.spectrum(), src.shape.spectrum(), &map, z)?.map)
                            }) {
                                Ok(r) => routes.push((zoomed.clone(), Box::new(PullBack::new(r)))),
                                Err(e) => result.failures.push(format!("{zoomed} {} -> {}: {e}", ids[i], ids[j])),
                            }
                        }
                        if plain {
                            routes.push((name.clone(), Box::new(PullBack::new(map))));
                        }
                    }
                    Err(e) => result.failures.push(format!("{name} {} -> {}: {e}", ids[i], ids[j])),
                }
            }
            if let Some(map) = &orient_map {
                routes.push(("orient".into(), Box::new(PullBack::new(map.clone()))));
                if let (true, Some(z)) = (config.vote, &zoomout_map) {
                    routes
                        .push(("vote".into(), Box::new(Vote([PullBack::new(z.clone()), PullBack::new(map.clone())]))));
                }
            }
            let mut pair_panels: Vec<Vec<[u8; 3]>> = Vec::new();
            let truths: Vec<&[usize]> = tgt.segs.iter().map(Vec::as_slice).collect();
            for (h, seg) in src.segs.iter().enumerate() {
                let source_ids = LabelSet::of(seg)?;
                let n_labels = source_ids.len();
                let allowed = part_adjacency_of_faces(src.shape.mesh(), seg)?;
                let mut labellings: BTreeMap<String, (Vec<usize>, Vec<usize>)> = BTreeMap::new();
                for (name, route) in &routes {
                    let out =
                        match transfer_segmentation(route.as_ref(), src.shape.mesh(), seg, tgt.shape.mesh(), &paper) {
                            Ok(o) => o,
                            Err(e) => {
                                result.failures.push(format!("{name} {} -> {} seg {h}: {e}", ids[i], ids[j]));
                                continue;
                            }
                        };
                    let mut refined = Vec::new();
                    for (rname, refiner) in &refiners[j] {
                        let columns = refiner.refine(out.soft.as_ref())?;
                        let faces = columns_to_ids(&columns, &out.labels)?;
                        let vertices = face_to_vertex_labels(tgt.shape.mesh(), &faces)?;
                        let (clean, _) = largest_components_only(&neighbours[j], &vertices)?;
                        refined.push((format!("+{rname}"), clean));
                    }
                    let initial = out.initial_vertex_labels;
                    let (kept, _) = postprocess(&neighbours[j], &initial, &allowed, &keep)?;
                    let (clean, _) = largest_components_only(&neighbours[j], &initial)?;
                    let fixed =
                        [("", initial.clone()), ("+post", out.vertex_labels), ("+keep", kept), ("+clean", clean)];
                    for (variant, vertex_labels) in fixed.into_iter().map(|(v, l)| (v.to_string(), l)).chain(refined) {
                        let faces = vertex_to_face_labels(tgt.shape.mesh(), &vertex_labels)?;
                        labellings.insert(format!("{name}{variant}"), (vertex_labels, faces));
                    }
                }
                let variants: Vec<String> =
                    ["+clean".to_string()].into_iter().chain(config.refine.keys().map(|k| format!("+{k}"))).collect();
                for (set, members) in config.consensus_sets() {
                    if !config.computes(&set) {
                        continue;
                    }
                    for variant in &variants {
                        let candidates: Vec<&Vec<usize>> = members
                            .iter()
                            .filter_map(|b| labellings.get(&format!("{b}{variant}")).map(|(_, f)| f))
                            .collect();
                        if candidates.len() < 2 {
                            continue;
                        }
                        let mut best = (f64::INFINITY, 0);
                        let mut oracle = (f64::INFINITY, 0);
                        for (a, fa) in candidates.iter().enumerate() {
                            let mut sum = 0.0;
                            for (b, fb) in candidates.iter().enumerate() {
                                if a != b {
                                    sum += segmentation_scores(fa, fb, None)?.rand_index_error;
                                }
                            }
                            if sum < best.0 {
                                best = (sum, a);
                            }
                            if config.oracle {
                                let mut truth = 0.0;
                                for t in &truths {
                                    truth += segmentation_scores(fa, t, None)?.rand_index_error;
                                }
                                if truth < oracle.0 {
                                    oracle = (truth, a);
                                }
                            }
                        }
                        let mut picks = vec![(set.clone(), candidates[best.1].clone())];
                        if config.oracle {
                            picks.push((format!("{set}-oracle"), candidates[oracle.1].clone()));
                        }
                        for (name, faces) in picks {
                            let vertices = face_to_vertex_labels(tgt.shape.mesh(), &faces)?;
                            labellings.insert(format!("{name}{variant}"), (vertices, faces));
                        }
                    }
                }
                for (name, (_, faces)) in &labellings {
                    tally.score(name, faces, &truths, &tgt.areas, n_labels)?;
                }
                if h != 0 {
                    continue;
                }
                for name in &config.pictures {
                    let Some((vertex_labels, faces)) = labellings.get(name) else { continue };
                    if config.plys {
                        let scalar: Vec<f64> =
                            vertex_labels.iter().map(|&l| source_ids.column(l).unwrap_or(0) as f64).collect();
                        let options = modlat_io::PlyOptions {
                            binary: true,
                            scalar: Some(&scalar),
                            range: Some((0.0, source_ids.len().max(2) as f64 - 1.0)),
                            ..Default::default()
                        };
                        let p = ply_dir.join(format!("{category}_{}_to_{}_{name}.ply", ids[i], ids[j]));
                        modlat_io::write_ply(&p, tgt.shape.mesh(), &options)?;
                    }
                    if i == 0 && j == 1 && picture.is_none() {
                        if pair_panels.is_empty() {
                            let src_colours = label_colours(seg, &source_ids);
                            pair_panels.push(render::panel(src.shape.mesh(), &|f| src_colours[f], config.picture_size));
                        }
                        let colours = label_colours(faces, &source_ids);
                        pair_panels.push(render::panel(tgt.shape.mesh(), &|f| colours[f], config.picture_size));
                    }
                }
            }
            if i == 0 && j == 1 && picture.is_none() && !pair_panels.is_empty() {
                let truth = &tgt.segs[0];
                let own = LabelSet::of(truth)?;
                let colours = label_colours(truth, &own);
                pair_panels.push(render::panel(tgt.shape.mesh(), &|f| colours[f], config.picture_size));
                picture = Some(pair_panels);
            }
        }
    }
    // Human consistency: each human against the others on the same mesh.
    for m in &members {
        for (a, seg) in m.segs.iter().enumerate() {
            let n_labels = LabelSet::of(seg)?.len();
            let others: Vec<&[usize]> =
                m.segs.iter().enumerate().filter(|(b, _)| *b != a).map(|(_, s)| s.as_slice()).collect();
            tally.score("human", seg, &others, &m.areas, n_labels)?;
        }
    }
    if let Some(panels) = picture {
        let p = exp.out.join(format!("fig8_{}.png", category.to_lowercase()));
        render::write_panels(&p, &panels, config.picture_size)?;
    }
    for (route, list) in &tally.faces {
        if let Some(mean) = SegmentationScores::mean(list) {
            result.routes.insert(route.clone(), mean);
            result.comparisons.insert(route.clone(), list.len());
        }
    }
    for (route, list) in &tally.area {
        if let Some(mean) = SegmentationScores::mean(list) {
            result.routes_area.insert(route.clone(), mean);
        }
    }
    for (route, list) in &tally.missing {
        result.missing_labels.insert(route.clone(), crate::common::mean(list));
    }
    if let Some(old) = reused {
        for (route, scores) in old.routes.into_iter().filter(|(r, _)| r.starts_with("latent")) {
            result.routes.insert(route, scores);
        }
        for (route, scores) in old.routes_area.into_iter().filter(|(r, _)| r.starts_with("latent")) {
            result.routes_area.insert(route, scores);
        }
        for (route, n) in old.comparisons.into_iter().filter(|(r, _)| r.starts_with("latent")) {
            result.comparisons.insert(route, n);
        }
        for (route, n) in old.missing_labels.into_iter().filter(|(r, _)| r.starts_with("latent")) {
            result.missing_labels.insert(route, n);
        }
        result.failures.extend(old.failures.into_iter().filter(|f| f.starts_with("latent")));
    }
    if let Some(old) = routes_from(config, category)? {
        for (route, scores) in old.routes {
            if !result.routes.contains_key(&route) && !config.computes(base_of(&route)) {
                result.routes.insert(route.clone(), scores);
                if let Some(a) = old.routes_area.get(&route) {
                    result.routes_area.insert(route.clone(), *a);
                }
                if let Some(n) = old.comparisons.get(&route) {
                    result.comparisons.insert(route.clone(), *n);
                }
                if let Some(n) = old.missing_labels.get(&route) {
                    result.missing_labels.insert(route.clone(), *n);
                }
            }
        }
        result
            .failures
            .extend(old.failures.into_iter().filter(|f| !config.computes(base_of(f.split(' ').next().unwrap_or("")))));
    }
    if !deform_seconds.is_empty() {
        result.deform_seconds = Some(crate::common::mean(&deform_seconds));
    }
    result.seconds = t0.elapsed().as_secs_f64();
    Ok(result)
}

/// The result of `category` in the earlier run under `dir`, if there is one,
/// and whether that run's config agrees with `config` on `fields`.
fn earlier_run(config: &Config, dir: &Path, category: &str, fields: &[&str]) -> Result<Option<(CategoryResult, bool)>> {
    let path = workspace_root().join(dir).join(format!("{category}.json"));
    let Ok(text) = std::fs::read_to_string(&path) else { return Ok(None) };
    let (key, old): (String, CategoryResult) =
        serde_json::from_str(&text).with_context(|| format!("reading {}", path.display()))?;
    let old_config: serde_json::Value = serde_json::from_str(&key)?;
    let now = serde_json::to_value(config)?;
    let same = fields.iter().all(|f| {
        old_config.get(f).unwrap_or(&serde_json::Value::Null) == now.get(f).unwrap_or(&serde_json::Value::Null)
    });
    Ok(Some((old, same)))
}

/// The latent routes of `category` from `config.latent_from`, when that run
/// had the same spectrum size, descriptors and method.
fn reused_latent(config: &Config, category: &str) -> Result<Option<CategoryResult>> {
    let (Some(dir), true) = (&config.latent_from, config.latent) else { return Ok(None) };
    let fields = ["k_spectrum", "descriptors", "latent_descriptors", "method", "latent"];
    Ok(earlier_run(config, dir, category, &fields)?
        .and_then(|(old, same)| (same && old.routes.keys().any(|r| r.starts_with("latent"))).then_some(old)))
}

/// The result of `category` in `config.routes_from`, when that run had the
/// same spectrum size and descriptors (its routes not computed now are merged).
fn routes_from(config: &Config, category: &str) -> Result<Option<CategoryResult>> {
    let Some(dir) = &config.routes_from else { return Ok(None) };
    let fields = ["k_spectrum", "descriptors", "fmap", "zoomout", "orient", "refine", "rigid"];
    match earlier_run(config, dir, category, &fields)? {
        Some((_, false)) => {
            bail!(
                "{}: a run with another spectrum, descriptors or point-map options",
                dir.join(format!("{category}.json")).display()
            )
        }
        found => Ok(found.map(|(old, _)| old)),
    }
}

/// The categories (sub-directories) of `root`, sorted, or `wanted` when not empty.
pub(crate) fn categories_of(root: &Path, wanted: &[String]) -> Result<Vec<String>> {
    if !wanted.is_empty() {
        return Ok(wanted.to_vec());
    }
    let mut c: Vec<String> = std::fs::read_dir(root)
        .with_context(|| format!("listing {}", root.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    c.sort();
    Ok(c)
}

/// Runs the experiment.
pub fn run(args: &ExperimentArgs) -> Result<()> {
    let Some(exp) = Experiment::start("fig8", args)? else { return Ok(()) };
    let mut config: Config = exp.config(args)?;
    // The earlier runs' routes live under target/ and are not committed: on a
    // clean checkout every route is computed, so the page stays complete.
    for (name, dir) in [("routes_from", &mut config.routes_from), ("latent_from", &mut config.latent_from)] {
        if let Some(d) = dir.take() {
            if workspace_root().join(&d).is_dir() {
                *dir = Some(d);
            } else {
                exp.progress(&format!("{name} {} is missing: its routes are computed in this run", d.display()));
                config.compute.clear();
            }
        }
    }
    let categories = categories_of(&exp.data.join("psb"), &config.categories)?;
    let ply_dir: PathBuf = workspace_root().join("target").join("fig8-ply");
    std::fs::create_dir_all(&ply_dir).with_context(|| format!("creating {}", ply_dir.display()))?;
    let cache_dir = workspace_root().join("target").join("fig8-cache").join(if args.quick { "quick" } else { "full" });
    std::fs::create_dir_all(&cache_dir).with_context(|| format!("creating {}", cache_dir.display()))?;
    // The cache key: the config without the category list and the reuse flag.
    let key = {
        let mut c = config.clone();
        c.categories.clear();
        c.reuse = false;
        serde_json::to_string(&c)?
    };
    let mut results = Vec::new();
    for category in &categories {
        let cached = cache_dir.join(format!("{category}.json"));
        if config.reuse {
            let hit = std::fs::read_to_string(&cached)
                .ok()
                .and_then(|t| serde_json::from_str::<(String, CategoryResult)>(&t).ok())
                .filter(|(k, _)| *k == key);
            if let Some((_, r)) = hit {
                exp.progress(&format!("{category}: reused {}", cached.display()));
                results.push(r);
                continue;
            }
        }
        if config.assemble_only {
            let old = config.latent_from.as_ref().map(|d| workspace_root().join(d).join(format!("{category}.json")));
            let earlier = old
                .and_then(|p| std::fs::read_to_string(p).ok())
                .and_then(|t| serde_json::from_str::<(String, CategoryResult)>(&t).ok());
            match earlier {
                Some((_, mut r)) => {
                    exp.progress(&format!("{category}: the earlier run's routes only"));
                    r.failures.push("not rerun: only the routes of the earlier run (latent_from)".into());
                    results.push(r);
                }
                None => exp.progress(&format!("{category}: no result")),
            }
            continue;
        }
        match run_category(&exp, &config, category, &ply_dir) {
            Ok(r) => {
                std::fs::write(&cached, serde_json::to_string(&(&key, &r))?)
                    .with_context(|| format!("writing {}", cached.display()))?;
                let shown: Vec<String> = [config.default_route.clone(), "rigid-zoomout+refine".into()]
                    .into_iter()
                    .chain(config.deform_bases().into_iter().map(|b| format!("{b}+refine")))
                    .chain(config.consensus_sets().into_iter().map(|(c, _)| format!("{c}+refine")))
                    .chain(["human".to_string()])
                    .collect();
                let line: Vec<String> = shown
                    .iter()
                    .filter_map(|k| r.routes.get(k).map(|s| format!("{k} {:.3}", s.rand_index_error)))
                    .collect();
                exp.progress(&format!("{category}: RI error {} ({:.0} s)", line.join(", "), r.seconds));
                results.push(r);
            }
            Err(e) => {
                exp.progress(&format!("{category}: failed: {e:#}"));
                results.push(CategoryResult {
                    category: category.clone(),
                    failures: vec![format!("{e:#}")],
                    ..Default::default()
                });
            }
        }
    }
    let all = routes(&config);
    let means: BTreeMap<String, SegmentationScores> = all
        .iter()
        .filter_map(|r| {
            let list: Vec<SegmentationScores> = results.iter().filter_map(|c| c.routes.get(r).copied()).collect();
            SegmentationScores::mean(&list).map(|m| (r.clone(), m))
        })
        .collect();
    let means_area: BTreeMap<String, SegmentationScores> = all
        .iter()
        .filter_map(|r| {
            let list: Vec<SegmentationScores> = results.iter().filter_map(|c| c.routes_area.get(r).copied()).collect();
            SegmentationScores::mean(&list).map(|m| (r.clone(), m))
        })
        .collect();
    let computed: f64 = results.iter().map(|c| c.seconds).sum();
    let config_file = args.config.as_ref().map_or("xtask/config/fig8.toml".into(), |p| p.display().to_string());
    let markdown = markdown(&config, &config_file, &results, &means, &means_area, computed);
    let json = json!({
        "config": config, "categories": results, "means": means, "means_area": means_area,
        "seconds": exp.elapsed(),
    });
    exp.write(&markdown, &json)
}

fn markdown(
    config: &Config,
    config_file: &str,
    results: &[CategoryResult],
    means: &BTreeMap<String, SegmentationScores>,
    means_area: &BTreeMap<String, SegmentationScores>,
    seconds: f64,
) -> String {
    let shown: Vec<String> = routes(config).into_iter().filter(|r| means.contains_key(r)).collect();
    let complete = |r: &str| results.iter().filter(|c| c.routes.contains_key(r)).count();
    let mut s = String::new();
    s.push_str("# Figure 8: segmentation transfer on the Princeton Segmentation Benchmark\n\n");
    s.push_str(&format!(
        "Generated by `cargo xtask fig8` (config `{config_file}`, {seconds:.0} s summed over the \
         categories for the routes computed in their run). Descriptors `{}`{} (resolved on each category's first mesh; meshes scaled to \
         unit area), {} eigenpairs, functional map k = {} / {}. Every ordered pair of a category's meshes, \
         every human segmentation of the source, scored against every human segmentation of the target; \
         `human` is one person against the others on the same mesh. Lower is better; metrics count faces \
         (the benchmark's Rand index, GCE and LCE; area-weighted values are in fig8.json).\n\n",
        config.descriptors,
        config.latent_descriptors.as_ref().map_or(String::new(), |l| format!(", the latent route trained on `{l}`")),
        config.k_spectrum,
        config.fmap.k_source,
        config.fmap.k_target
    ));
    if let Some(dir) = &config.latent_from {
        s.push_str(&format!(
            "The `latent` routes were taken from an earlier run with the same spectrum, descriptors and \
             method (`latent_from = \"{}\"`; without it they are recomputed).\n\n",
            dir.display()
        ));
    }
    s.push_str("Routes (how the source's part indicators reach the target):\n\n");
    s.push_str("- `latent`: the paper's transport through the two latent spaces (Eq. 8);\n");
    s.push_str("- `pointmap`: pull-back along the classical functional map's point map;\n");
    if let Some(z) = &config.zoomout {
        s.push_str(&format!(
            "- `zoomout`: that map refined by ZoomOut (k {} → {} by {});\n",
            z.k_start, z.k_end, z.step
        ));
    }
    if let Some(o) = &config.orient {
        s.push_str(&format!(
            "- `orient`: the façade's default point map (`modlat::pointmap`, `fmap-orient-zoomout`: WKS \
             energy with the orientation term, k = {}, ZoomOut to {} by {}) from the target to the source;\n",
            o.k, o.k_max, o.step
        ));
    }
    if config.rigid {
        s.push_str(
            "- `rigid`: the target rigidly aligned onto the source (centred, unit area; the best of the identity \
             and the 8 principal-axis frames after ICP), nearest neighbours; `rigid-zoomout` that map refined by \
             ZoomOut;\n",
        );
    }
    if config.vote {
        s.push_str("- `vote`: the mean of the `zoomout` and `orient` indicators;\n");
    }
    for (name, o) in &config.deform {
        s.push_str(&format!(
            "- `{name}`: the target rigidly aligned onto the source as in `rigid`, then {} round(s) of affine ICP \
             (symmetric nearest-neighbour matches, ridge {} towards the identity){}, nearest neighbours \
             (`modlat::align::deform_point_map`);\n",
            o.affine.rounds,
            o.affine.ridge,
            if o.k_end > 0 {
                format!(
                    ", then a smooth displacement in the target's first K eigenfunctions, K = {} → {} by {}, {} \
                     round(s) per K of symmetric matches and a least-squares fit with Dirichlet penalty μ = {}",
                    o.k_start, o.k_end, o.step, o.rounds, o.smoothness
                )
            } else {
                String::new()
            }
        ));
    }
    for (name, members) in config.consensus_sets() {
        s.push_str(&format!(
            "- `{name}`: per pair and source segmentation, the labelling of {} (same variant) that agrees best \
             with the others (smallest summed Rand index error between them; no ground truth involved){};\n",
            members.join(", "),
            if config.oracle {
                format!(
                    "; `{name}-oracle` the one of them that agrees best with the target's human segmentations \
                     (uses the ground truth: the best a selector among them can do)"
                )
            } else {
                String::new()
            }
        ));
    }
    if let Some(dir) = &config.routes_from {
        s.push_str(&format!(
            "\nComputed in this run: {}; the other routes come from the run before it with the same spectrum, \
             descriptors and point-map options (`routes_from = \"{}\"`; the same code computes them).\n",
            if config.compute.is_empty() { "every route".to_string() } else { config.compute.join(", ") },
            dir.display()
        ));
    }
    s.push_str(
        "\nVariants: plain argmax; `+post` the paper's §4.2 post-processing; `+keep` the same sparing the largest \
         component of every label; `+clean` only the largest component of every label kept (the rest take their \
         largest neighbour's label)",
    );
    for (name, o) in &config.refine {
        s.push_str(&format!(
            "; `+{name}` the boundary refinement of `modlat_segment::BoundaryRefiner` (indicators diffused on the \
             faces with weights that drop across concave creases, time {} × area, sharpness {}, convex factor {}, \
             {} step(s); argmax), then `+clean`",
            o.time, o.sharpness, o.convex, o.steps
        ));
    }
    s.push_str(".\n\n");
    s.push_str("## Means over the categories\n\n| route | categories | Rand index error | Hamming | H missing | H false alarm | GCE | LCE | RI error (area) | Hamming (area) |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for r in &shown {
        if let (Some(m), Some(a)) = (means.get(r), means_area.get(r)) {
            s.push_str(&format!(
                "| {r} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
                complete(r),
                m.rand_index_error,
                m.hamming,
                m.hamming_missing,
                m.hamming_false_alarm,
                m.gce,
                m.lce,
                a.rand_index_error,
                a.hamming
            ));
        }
    }
    let common: Vec<&CategoryResult> =
        results.iter().filter(|c| c.routes.contains_key(config.default_route.as_str())).collect();
    if common.len() < results.len() && !common.is_empty() {
        s.push_str(&format!(
            "\nOn the {} categories where every route ran ({}):\n\n| route | Rand index error | Hamming | GCE | LCE |\n|---|---|---|---|---|\n",
            common.len(),
            common.iter().map(|c| c.category.as_str()).collect::<Vec<_>>().join(", ")
        ));
        for r in &shown {
            let list: Vec<SegmentationScores> = common.iter().filter_map(|c| c.routes.get(r).copied()).collect();
            if list.len() != common.len() {
                continue;
            }
            if let Some(m) = SegmentationScores::mean(&list) {
                s.push_str(&format!(
                    "| {r} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
                    m.rand_index_error, m.hamming, m.gce, m.lce
                ));
            }
        }
    }
    // The per-category table: the paper's route, the baselines and every route's best variants.
    let refine_names: Vec<String> = config.refine.keys().map(|k| format!("+{k}")).collect();
    let columns: Vec<String> = shown
        .iter()
        .filter(|r| {
            r.as_str() == "human"
                || matches!(r.as_str(), "latent" | "latent+post" | "latent+clean" | "pointmap" | "pointmap+clean")
                || (!r.starts_with("latent")
                    && !r.starts_with("pointmap")
                    && (refine_names.iter().any(|n| r.ends_with(n.as_str()))
                        || (refine_names.is_empty() && r.ends_with("+clean"))
                        || r.as_str() == "zoomout+clean"))
        })
        .cloned()
        .collect();
    s.push_str("\n## Rand index error per category\n\n(The other variants are in fig8.json.)\n\n| category |");
    for r in &columns {
        s.push_str(&format!(" {r} |"));
    }
    s.push_str("\n|---|");
    for _ in &columns {
        s.push_str("---|");
    }
    s.push('\n');
    for c in results {
        s.push_str(&format!("| {} |", c.category));
        for r in &columns {
            s.push_str(&match c.routes.get(r) {
                Some(m) => format!(" {:.3} |", m.rand_index_error),
                None => " – |".into(),
            });
        }
        s.push('\n');
    }
    let detail: Vec<&str> = [config.default_route.as_str(), "latent+post", "human"]
        .into_iter()
        .filter(|r| means.contains_key(*r))
        .collect();
    s.push_str(&format!(
        "\n## All four metrics per category (face count): {}\n\n| category | route | RI error | Hamming | GCE | LCE | missing labels |\n|---|---|---|---|---|---|---|\n",
        detail.join(", ")
    ));
    for c in results {
        for r in &detail {
            if let Some(m) = c.routes.get(*r) {
                let miss = c.missing_labels.get(*r).map_or("–".to_string(), |v| format!("{v:.1}"));
                s.push_str(&format!(
                    "| {} | {r} | {:.3} | {:.3} | {:.3} | {:.3} | {miss} |\n",
                    c.category, m.rand_index_error, m.hamming, m.gce, m.lce
                ));
            }
        }
    }
    // Figure 11: the paper's failure cases.
    let ri = |c: &str, r: &str| {
        results
            .iter()
            .find(|x| x.category == c)
            .and_then(|x| x.routes.get(r))
            .map_or("–".to_string(), |m| format!("{:.3}", m.rand_index_error))
    };
    let d = config.default_route.as_str();
    s.push_str(&format!(
        "\n## Failure cases (paper Fig. 11: hand, bust)\n\nRand index error, default route `{d}` / `rigid+refine` / \
         `consensus-deform+refine` / paper route `latent+post` / human: Hand {} / {} / {} / {} / {}, Bust {} / {} / {} / {} / {}. \
         Hand: the descriptors barely tell the fingers apart; the latent transfer is one palm label, and the \
         point maps keep the thumb, wrist and palm but swap or merge neighbouring fingers — a swap costs little \
         in the Rand index (it compares partitions, not label names), a merge does. With the extrinsic maps every \
         finger of the pictured pair lands on its own finger; what is left is where the cuts run: the carried \
         finger parts stop short of where the target's humans cut them at the palm, and the region at the base \
         of the thumb grows. Bust: the facial parts are small \
         islands inside the face, the three busts differ in shape (the second one a curly head of hair), the \
         spectral descriptors do not locate eyes or mouth, and the busts' humans cut the head differently (5 to 11 \
         labels per segmentation); rigid, affine and non-rigid alignment all land within 0.01 of each other, so \
         what is left there is not the alignment but how the people cut. (Vase is the same story more strongly: \
         the humans give the first vase 10–12 parts and the third 1–3, so no map reproduces both.)\n",
        ri("Hand", d),
        ri("Hand", "rigid+refine"),
        ri("Hand", "consensus-deform+refine"),
        ri("Hand", "latent+post"),
        ri("Hand", "human"),
        ri("Bust", d),
        ri("Bust", "rigid+refine"),
        ri("Bust", "consensus-deform+refine"),
        ri("Bust", "latent+post"),
        ri("Bust", "human")
    ));
    let failures: Vec<String> =
        results.iter().flat_map(|c| c.failures.iter().map(move |f| format!("- {}: {f}", c.category))).collect();
    if !failures.is_empty() {
        s.push_str("\n## Failures\n\n");
        s.push_str(&failures.join("\n"));
        s.push('\n');
    }
    s.push_str(&format!(
        "\n## Pictures\n\nPer category, the first mesh with its first human segmentation, then that segmentation \
         carried to the second mesh by {} (source colours), then the first human segmentation of the second mesh \
         (its own colours):\n\n",
        config.pictures.join(", ")
    ));
    for c in results {
        if !c.routes.is_empty() {
            s.push_str(&format!("![{}](fig8_{}.png)\n", c.category, c.category.to_lowercase()));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    #[test]
    fn both_config_tables_parse() {
        crate::common::assert_config_tables_parse::<super::Config>("fig8");
        crate::common::assert_config_tables_parse::<super::Config>("fig8_contextual");
    }
}
