//! Figure 8 (paper §4.2): segmentation transfer on the Princeton
//! Segmentation Benchmark, scored with the benchmark's partition metrics.
//!
//! Protocol: every category of `psb/` (3 meshes, 3 human segmentations
//! each); every mesh scaled to unit area (so the descriptor scales resolved
//! on the category's first mesh mean the same on all three). For every
//! ordered pair of meshes and every human segmentation of the source, the
//! part indicators (area shares) travel to the target by every route of the
//! façade (`modlat::segmentation::SegmentationRoute`: the latent spaces, the
//! classical functional map's point map with and without ZoomOut, the default
//! point map, the rigid, affine and non-rigid extrinsic alignments, the
//! consensus) and are cleaned by every cleanup (`Cleanup`: the plain argmax,
//! the paper's post-processing `+post`, the same sparing every label's
//! largest component `+keep`, only the largest component of every label
//! `+clean`, the boundary refinement then `+clean`, `+refine`). The routes
//! are the façade's own, through `SegmentationPair` (each point map computed
//! once per pair, every cleanup from the same carried indicators), so the
//! page measures what `modlat transfer-seg` computes. More consensus sets
//! (the same rule over other members) and their oracles (the member closest
//! to the target's humans: what a selector among them could reach) come on
//! top. Every transferred labelling is scored against every human
//! segmentation of the target; `human` scores each human segmentation
//! against the other humans' on the same mesh. Metrics count faces (the
//! benchmark's Rand index, GCE, LCE); area-weighted values are in the JSON.
//! One picture per category and coloured PLYs under `target/fig8-ply/`.
//!
//! Per-category results are cached under `target/fig8-cache/<hash>/`, the
//! hash of the config and of the code (`common::cache_dir`), so a rerun of
//! the same code and config assembles the page without recomputing, and
//! nothing from another version is ever read.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use modlat::MethodConfig;
use modlat::align::{DeformOptions, RigidOptions, Stop};
use modlat::segment::{LabelSet, RefineOptions};
use modlat::segmentation::{
    CONSENSUS, Carried, Cleanup, SegmentationOptions, SegmentationPair, SegmentationRoute, consensus_index,
};
use modlat_descriptors::{DescriptorSpec, Descriptors, ResolvedSpec};
use modlat_eval::{SegmentationScores, segmentation_scores};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::ExperimentArgs;
use crate::common::{Experiment, Shape, cache_dir, workspace_root};
use crate::method::check;
use crate::render;

mod page;
use page::{markdown, summary};

/// The code the per-category results depend on: every crate and the
/// experiment's computation, not its page (`fig8/page.rs`).
const COMPUTE_CODE: &[&str] = &[
    "crates",
    "xtask/Cargo.toml",
    "xtask/src/fig8.rs",
    "xtask/src/common.rs",
    "xtask/src/method.rs",
    "xtask/src/render.rs",
];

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
    /// Training descriptors of the latent route, when not `descriptors`
    /// (resolved the same way).
    #[serde(default)]
    latent_descriptors: Option<String>,
    /// The routes run (the façade's names); empty = every route.
    #[serde(default)]
    routes: Vec<SegmentationRoute>,
    /// Method options of the latent route.
    method: MethodConfig,
    /// Options of the routes and cleanups.
    #[serde(default)]
    segmentation: SegmentationConfig,
    /// More consensus routes, each named by its key, over its own members
    /// (the façade's rule, `modlat::segmentation::consensus_index`).
    #[serde(default)]
    consensus: BTreeMap<String, Vec<SegmentationRoute>>,
    /// With every consensus route `<c>`, also `<c>-oracle`: the member that
    /// agrees best with the target's human segmentations (uses the ground
    /// truth; an upper bound on what a selector among the members can reach).
    #[serde(default)]
    oracle: bool,
    /// Pixel size of one picture panel.
    picture_size: usize,
    /// Write coloured PLYs of every pair (first human segmentation of the source).
    plys: bool,
    /// Transferred labellings drawn in the category pictures (and written as
    /// PLYs), `<route><variant>` names of the tables.
    pictures: Vec<String>,
    /// The route whose four metrics are listed per category (the façade's default).
    default_route: String,
    /// The stem of the page, its JSON and its pictures (default `fig8`).
    #[serde(default = "default_page")]
    page: String,
}

fn default_page() -> String {
    "fig8".into()
}

/// The options of the façade's routes and cleanups that the config sets
/// (the rest are `SegmentationOptions::default()`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
struct SegmentationConfig {
    /// Basis size of the functional map.
    fmap_k: usize,
    /// ZoomOut's last basis size (from `fmap_k` by 10).
    zoomout_to: usize,
    /// The orient route's point map: size, ZoomOut's last size and step.
    orient: OrientConfig,
    /// The boundary refinement of `+refine`.
    refine: RefineOptions,
    /// The rigid alignment.
    rigid: RigidOptions,
    /// The non-rigid alignment (its affine part is the affine route's).
    deform: DeformOptions,
}

impl Default for SegmentationConfig {
    fn default() -> Self {
        let d = SegmentationOptions::default();
        SegmentationConfig {
            fmap_k: d.fmap_k,
            zoomout_to: d.zoomout_to,
            orient: OrientConfig { k: d.pointmap.k, k_max: d.pointmap.k_max, step: d.pointmap.step },
            refine: d.refine,
            rigid: d.rigid,
            deform: d.deform,
        }
    }
}

/// The basis sizes of the orient route's point map.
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

impl Config {
    /// The façade's options for `train`.
    fn options(&self, train: &str) -> SegmentationOptions {
        let s = &self.segmentation;
        let d = SegmentationOptions::default();
        SegmentationOptions {
            train: train.to_string(),
            fmap_k: s.fmap_k,
            zoomout_to: s.zoomout_to,
            pointmap: modlat::pointmap::PointMapOptions {
                k: s.orient.k,
                k_max: s.orient.k_max,
                step: s.orient.step,
                ..d.pointmap
            },
            refine: s.refine,
            rigid: s.rigid,
            deform: s.deform,
            ..d
        }
    }

    /// The routes asked for (all when none are named).
    fn asked(&self) -> Vec<SegmentationRoute> {
        if self.routes.is_empty() { SegmentationRoute::ALL.to_vec() } else { self.routes.clone() }
    }

    /// Every consensus route with its members: the façade's, when asked, then the config's.
    fn consensus_sets(&self) -> Vec<(String, Vec<SegmentationRoute>)> {
        let facade = self
            .asked()
            .contains(&SegmentationRoute::Consensus)
            .then(|| (SegmentationRoute::Consensus.name().to_string(), CONSENSUS.to_vec()));
        facade.into_iter().chain(self.consensus.clone()).collect()
    }

    /// The routes carried: those asked for and every consensus member, in the façade's order.
    fn carried(&self) -> Vec<SegmentationRoute> {
        let asked = self.asked();
        let sets = self.consensus_sets();
        SegmentationRoute::ALL
            .into_iter()
            .filter(|r| r.is_point_map() || *r == SegmentationRoute::Latent)
            .filter(|r| asked.contains(r) || sets.iter().any(|(_, m)| m.contains(r)))
            .collect()
    }
}

/// The name of a cleanup as a variant of a route in the tables.
fn variant(cleanup: Cleanup) -> &'static str {
    match cleanup {
        Cleanup::None => "",
        Cleanup::Paper => "+post",
        Cleanup::Keep => "+keep",
        Cleanup::Clean => "+clean",
        Cleanup::Refine => "+refine",
    }
}

/// Every route × variant name, then `human`, in table order.
fn table_routes(config: &Config) -> Vec<String> {
    let mut bases: Vec<String> = config.carried().into_iter().map(|r| r.name().to_string()).collect();
    let sets = config.consensus_sets();
    bases.extend(sets.iter().map(|(n, _)| n.clone()));
    if config.oracle {
        bases.extend(sets.iter().map(|(n, _)| format!("{n}-oracle")));
    }
    let mut out: Vec<String> =
        bases.iter().flat_map(|b| Cleanup::ALL.into_iter().map(move |c| format!("{b}{}", variant(c)))).collect();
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
    /// Mean seconds of one point map per route (a ZoomOut route: its refinement only).
    map_seconds: BTreeMap<String, f64>,
    /// Per extrinsic route, the alignments whose last stage ran out of rounds
    /// with its matches still changing (of the pairs).
    round_limits: BTreeMap<String, usize>,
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

    /// Appends another tally's scores (pairs merge in their order).
    fn extend(&mut self, other: Tally) {
        for (k, v) in other.faces {
            self.faces.entry(k).or_default().extend(v);
        }
        for (k, v) in other.area {
            self.area.entry(k).or_default().extend(v);
        }
        for (k, v) in other.missing {
            self.missing.entry(k).or_default().extend(v);
        }
    }
}

fn label_colours(labels: &[usize], ids: &LabelSet) -> Vec<[u8; 3]> {
    labels.iter().map(|&l| render::colour(ids.column(l).unwrap_or(0))).collect()
}

/// A category loaded: its members, the training spec resolved on the first
/// one and every member's descriptors of it (computed once, lent to every pair).
struct Category {
    name: String,
    ids: Vec<String>,
    members: Vec<Member>,
    train: ResolvedSpec,
    descriptors: Vec<Descriptors>,
    /// The latent route's own training set, when it has one.
    latent: Option<(ResolvedSpec, Vec<Descriptors>)>,
}

fn load_category(exp: &Experiment, config: &Config, category: &str) -> Result<Category> {
    let dir = exp.data.join("psb").join(category);
    let ids = mesh_ids(&dir)?;
    let members: Vec<Member> =
        ids.par_iter().map(|id| load_member(&dir, id, config.k_spectrum)).collect::<Result<_>>()?;
    exp.progress(&format!("{category}: {} meshes loaded", members.len()));
    let resolve = |spec: &str| -> Result<(ResolvedSpec, Vec<Descriptors>)> {
        let resolved = DescriptorSpec::parse(spec)?
            .resolve(&members[0].shape.input())
            .with_context(|| format!("resolving {spec} on {}", ids[0]))?;
        let d = members.par_iter().map(|m| Ok(m.shape.descriptors(&resolved)?)).collect::<Result<_>>()?;
        Ok((resolved, d))
    };
    let (train, descriptors) = resolve(&config.descriptors)?;
    let latent = match &config.latent_descriptors {
        Some(spec) if config.carried().contains(&SegmentationRoute::Latent) => Some(resolve(spec)?),
        _ => None,
    };
    Ok(Category { name: category.to_string(), ids, members, train, descriptors, latent })
}

/// What one ordered pair contributes.
#[derive(Default)]
struct PairOutcome {
    tally: Tally,
    failures: Vec<String>,
    /// Panels of the category picture (pair 0 → 1 only).
    panels: Vec<Vec<[u8; 3]>>,
    map_seconds: BTreeMap<String, f64>,
    round_limits: Vec<String>,
}

/// Whether an alignment's last stage ran out of rounds with its matches still changing.
fn hit_round_limit(report: &modlat::align::AlignReport) -> bool {
    let last = report.deform.last().map(|(_, s)| s).or(report.affine.as_ref()).unwrap_or(&report.rigid.refine);
    last.stop == Stop::RoundLimit
}

/// Every route and cleanup on the pair `i → j`, scored against the target's humans.
fn run_pair(
    exp: &Experiment,
    config: &Config,
    cat: &Category,
    i: usize,
    j: usize,
    ply_dir: &Path,
) -> Result<PairOutcome> {
    let (src, tgt) = (&cat.members[i], &cat.members[j]);
    let (ids, category) = (&cat.ids, cat.name.as_str());
    let method = check(&config.method)?;
    let options = config.options(&config.descriptors);
    let mut pair = SegmentationPair::with_spec(&src.shape, &tgt.shape, cat.train.clone(), &options, &method)
        .with_descriptors(&cat.descriptors[i], &cat.descriptors[j])?;
    let latent_options = config.latent_descriptors.as_deref().map(|spec| config.options(spec));
    let mut latent_pair = match (&cat.latent, &latent_options) {
        (Some((spec, d)), Some(o)) => Some(
            SegmentationPair::with_spec(&src.shape, &tgt.shape, spec.clone(), o, &method)
                .with_descriptors(&d[i], &d[j])?,
        ),
        _ => None,
    };
    let mut out = PairOutcome::default();
    let truths: Vec<&[usize]> = tgt.segs.iter().map(Vec::as_slice).collect();
    let carried = config.carried();
    let mut failed: Vec<SegmentationRoute> = Vec::new();
    for (h, seg) in src.segs.iter().enumerate() {
        let source_ids = LabelSet::of(seg)?;
        let n_labels = source_ids.len();
        // Face and vertex labels of every route × variant of this source segmentation.
        let mut labellings: BTreeMap<String, (Vec<usize>, Vec<usize>)> = BTreeMap::new();
        let mut by_route: BTreeMap<(SegmentationRoute, Cleanup), Vec<usize>> = BTreeMap::new();
        for &route in &carried {
            if failed.contains(&route) {
                continue;
            }
            let on = match (&mut latent_pair, route) {
                (Some(lp), SegmentationRoute::Latent) => lp,
                _ => &mut pair,
            };
            let c: Carried = match on.carry(route, seg) {
                Ok(c) => c,
                Err(e) => {
                    out.failures.push(format!("{route} {} -> {}: {e}", ids[i], ids[j]));
                    failed.push(route);
                    continue;
                }
            };
            for cleanup in Cleanup::ALL {
                let t = on.clean(&c, cleanup)?;
                by_route.insert((route, cleanup), t.face_labels.clone());
                labellings.insert(format!("{route}{}", variant(cleanup)), (t.vertex_labels, t.face_labels));
            }
        }
        for (name, members) in config.consensus_sets() {
            for cleanup in Cleanup::ALL {
                let candidates: Option<Vec<&[usize]>> =
                    members.iter().map(|m| by_route.get(&(*m, cleanup)).map(Vec::as_slice)).collect();
                let Some(candidates) = candidates else {
                    if h == 0 && cleanup == Cleanup::None {
                        out.failures.push(format!("{name} {} -> {}: a member failed", ids[i], ids[j]));
                    }
                    continue;
                };
                let mut picks = vec![(name.clone(), consensus_index(&candidates)?)];
                if config.oracle {
                    let mut best = (f64::INFINITY, 0);
                    for (a, fa) in candidates.iter().enumerate() {
                        let mut e = 0.0;
                        for t in &truths {
                            e += segmentation_scores(fa, t, None)?.rand_index_error;
                        }
                        if e < best.0 {
                            best = (e, a);
                        }
                    }
                    picks.push((format!("{name}-oracle"), best.1));
                }
                for (pick, a) in picks {
                    let key = format!("{}{}", members[a].name(), variant(cleanup));
                    if let Some(l) = labellings.get(&key).cloned() {
                        labellings.insert(format!("{pick}{}", variant(cleanup)), l);
                    }
                }
            }
        }
        for (name, (_, faces)) in &labellings {
            out.tally.score(name, faces, &truths, &tgt.areas, n_labels)?;
        }
        if h == 0 {
            draw_pair(config, cat, i, j, seg, &source_ids, &labellings, ply_dir, &mut out)?;
        }
    }
    for &route in &carried {
        if let Some(s) = pair.seconds(route).or_else(|| latent_pair.as_ref().and_then(|p| p.seconds(route))) {
            out.map_seconds.insert(route.name().to_string(), s);
        }
        if pair.alignment(route).is_some_and(hit_round_limit) {
            out.round_limits.push(route.name().to_string());
        }
    }
    exp.progress(&format!("{category}: {} -> {} done", ids[i], ids[j]));
    Ok(out)
}

/// The PLYs of a pair's pictured labellings and, for the pair 0 → 1, the picture's panels.
#[allow(clippy::too_many_arguments)]
fn draw_pair(
    config: &Config,
    cat: &Category,
    i: usize,
    j: usize,
    seg: &[usize],
    source_ids: &LabelSet,
    labellings: &BTreeMap<String, (Vec<usize>, Vec<usize>)>,
    ply_dir: &Path,
    out: &mut PairOutcome,
) -> Result<()> {
    let (src, tgt) = (&cat.members[i], &cat.members[j]);
    let picture = i == 0 && j == 1 && !config.pictures.is_empty();
    if picture {
        let colours = label_colours(seg, source_ids);
        out.panels.push(render::panel(src.shape.mesh(), &|f| colours[f], config.picture_size));
    }
    for name in &config.pictures {
        let Some((vertex_labels, faces)) = labellings.get(name) else { continue };
        if config.plys {
            let scalar: Vec<f64> = vertex_labels.iter().map(|&l| source_ids.column(l).unwrap_or(0) as f64).collect();
            let options = modlat_io::PlyOptions {
                binary: true,
                scalar: Some(&scalar),
                range: Some((0.0, source_ids.len().max(2) as f64 - 1.0)),
                ..Default::default()
            };
            let p = ply_dir.join(format!("{}_{}_to_{}_{name}.ply", cat.name, cat.ids[i], cat.ids[j]));
            modlat_io::write_ply(&p, tgt.shape.mesh(), &options)?;
        }
        if picture {
            let colours = label_colours(faces, source_ids);
            out.panels.push(render::panel(tgt.shape.mesh(), &|f| colours[f], config.picture_size));
        }
    }
    if picture {
        let truth = &tgt.segs[0];
        let colours = label_colours(truth, &LabelSet::of(truth)?);
        out.panels.push(render::panel(tgt.shape.mesh(), &|f| colours[f], config.picture_size));
    }
    Ok(())
}

fn run_category(exp: &Experiment, config: &Config, category: &str, ply_dir: &Path) -> Result<CategoryResult> {
    let t0 = std::time::Instant::now();
    let cat = load_category(exp, config, category)?;
    let n = cat.members.len();
    let pairs: Vec<(usize, usize)> =
        (0..n).flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j))).collect();
    let outcomes: Vec<PairOutcome> =
        pairs.par_iter().map(|&(i, j)| run_pair(exp, config, &cat, i, j, ply_dir)).collect::<Result<_>>()?;
    let mut result = CategoryResult { category: category.into(), meshes: cat.ids.clone(), ..Default::default() };
    let mut tally = Tally::default();
    let mut seconds: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for o in outcomes {
        tally.extend(o.tally);
        result.failures.extend(o.failures);
        for (route, s) in o.map_seconds {
            seconds.entry(route).or_default().push(s);
        }
        for route in o.round_limits {
            *result.round_limits.entry(route).or_default() += 1;
        }
        if !o.panels.is_empty() {
            let p = exp.out.join(format!("{}_{}.png", config.page, category.to_lowercase()));
            render::write_panels(&p, &o.panels, config.picture_size)?;
        }
    }
    result.map_seconds = seconds.into_iter().map(|(r, s)| (r, crate::common::mean(&s))).collect();
    // Human consistency: each human against the others on the same mesh.
    for m in &cat.members {
        for (a, seg) in m.segs.iter().enumerate() {
            let n_labels = LabelSet::of(seg)?.len();
            let others: Vec<&[usize]> =
                m.segs.iter().enumerate().filter(|(b, _)| *b != a).map(|(_, s)| s.as_slice()).collect();
            tally.score("human", seg, &others, &m.areas, n_labels)?;
        }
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
    result.seconds = t0.elapsed().as_secs_f64();
    Ok(result)
}

/// Means of every route over the categories where it ran, with that count.
#[derive(Debug, Clone, Serialize)]
struct Mean {
    categories: usize,
    faces: SegmentationScores,
    area: SegmentationScores,
}

fn means(config: &Config, results: &[CategoryResult]) -> BTreeMap<String, Mean> {
    table_routes(config)
        .into_iter()
        .filter_map(|r| {
            let faces: Vec<SegmentationScores> = results.iter().filter_map(|c| c.routes.get(&r).copied()).collect();
            let area: Vec<SegmentationScores> = results.iter().filter_map(|c| c.routes_area.get(&r).copied()).collect();
            let m = Mean {
                categories: faces.len(),
                faces: SegmentationScores::mean(&faces)?,
                area: SegmentationScores::mean(&area)?,
            };
            Some((r, m))
        })
        .collect()
}

/// Runs the experiment.
pub fn run(args: &ExperimentArgs) -> Result<()> {
    let Some(exp) = Experiment::start("fig8", args)? else { return Ok(()) };
    let config: Config = exp.config(args)?;
    check(&config.method)?;
    let categories = categories_of(&exp.data.join("psb"), &config.categories)?;
    let ply_dir: PathBuf = workspace_root().join("target").join("fig8-ply");
    std::fs::create_dir_all(&ply_dir).with_context(|| format!("creating {}", ply_dir.display()))?;
    // The cache key: the config without the category list, the data directory and the run's size.
    let inputs = {
        let mut c = config.clone();
        c.categories.clear();
        json!({ "config": c, "data": exp.data, "quick": exp.quick })
    };
    let cache = cache_dir("fig8", COMPUTE_CODE, &inputs)?;
    exp.progress(&format!("cache {}", cache.display()));
    let mut results = Vec::new();
    for category in &categories {
        let cached = cache.join(format!("{category}.json"));
        if let Some(r) = std::fs::read_to_string(&cached).ok().and_then(|t| serde_json::from_str(&t).ok()) {
            exp.progress(&format!("{category}: from the cache"));
            results.push(r);
            continue;
        }
        match run_category(&exp, &config, category, &ply_dir) {
            Ok(r) => {
                std::fs::write(&cached, serde_json::to_string(&r)?)
                    .with_context(|| format!("writing {}", cached.display()))?;
                let line: Vec<String> = [config.default_route.as_str(), "human"]
                    .iter()
                    .filter_map(|k| r.routes.get(*k).map(|s| format!("{k} {:.3}", s.rand_index_error)))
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
    let means = means(&config, &results);
    let computed: f64 = results.iter().map(|c| c.seconds).sum();
    let config_file = args.config.as_ref().map_or("xtask/config/fig8.toml".into(), |p| p.display().to_string());
    let summary = summary(&config, &means);
    let markdown = markdown(&config, &config_file, &results, &means, &summary, computed);
    let json = json!({
        "config": config, "categories": results, "means": means, "summary": summary,
        "seconds": computed,
    });
    exp.write_as(&config.page, &markdown, &json)
}

#[cfg(test)]
mod tests {
    #[test]
    fn both_config_tables_parse() {
        crate::common::assert_config_tables_parse::<super::Config>("fig8");
        crate::common::assert_config_tables_parse::<super::Config>("fig8_contextual");
    }

    #[test]
    fn the_routes_carried_include_every_consensus_member() {
        use modlat::segmentation::SegmentationRoute as R;
        let config: super::Config = toml::from_str(
            "categories = []\nk_spectrum = 10\ndescriptors = \"hks:3\"\nroutes = [\"latent\", \"consensus\"]\n\
             method = {}\npicture_size = 10\nplys = false\npictures = []\ndefault_route = \"consensus+refine\"\n\
             [consensus]\nconsensus-zoomout = [\"zoomout\", \"orient\"]\n",
        )
        .expect("a valid config");
        assert_eq!(config.carried(), vec![R::Latent, R::Zoomout, R::Orient, R::Rigid, R::Deform]);
        let names = super::table_routes(&config);
        assert_eq!(names.first().map(String::as_str), Some("latent"));
        assert!(names.contains(&"consensus+refine".to_string()) && names.contains(&"consensus-zoomout+post".into()));
        assert_eq!(names.last().map(String::as_str), Some("human"));
    }
}
