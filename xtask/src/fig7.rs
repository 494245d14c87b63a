//! Figure 7 (paper §4.3, "Shape Correspondence"): point-to-point maps and
//! their mean geodesic error, the paper's protocol beside the functional-map
//! family.
//!
//! Protocol: for every evaluated pair (source, target) of a dataset, each
//! method gives a point map from the source to the target. The error of
//! landmark `k` is the edge-graph (Dijkstra) distance on the target between
//! the image of source landmark `a_k` and the true target landmark `b_k`
//! (`corres/<name>.vts`, line k ↔ line k), divided by √area of the target
//! (Kim et al. 2011); the same against the left-right flipped truth
//! (`<target>.sym.vts`) is reported beside it. Distances come from one
//! Dijkstra per true landmark, precomputed per target shape.
//!
//! Methods (each a `PointMap` source → target; which run is the config's choice):
//! * `paper`: the paper's Fig 7 protocol — modules trained on 20 WKS (rank
//!   cap 60), the first 40 Laplace–Beltrami eigenfunctions min-max
//!   normalised, transported, mapped back, `C = Φ̃ᵀ M̃ T(Φ)`, nearest
//!   neighbours;
//! * pipelines (config `pipelines`, e.g. `fmap-orient`, the default of
//!   `modlat pointmap`): `modlat_fmap::point_map_between` — unit-norm WKS,
//!   the functional-map energy solved exactly (optionally with the
//!   orientation-preserving term), nearest neighbours, and `+zoomout`;
//! * `fmap`: the classical WKS functional map (descriptor + Laplacian +
//!   descriptor-commutativity terms), point map by nearest neighbours;
//! * `fmap+zoomout`: the same refined by ZoomOut;
//! * `pool-nn`, `pool-nn+zoomout`, `pool-fmap+zoomout`: the latent spaces'
//!   training pool (`hks:50,wks:50,curv:50`) used directly — nearest
//!   neighbours in descriptor space, and a functional map fitted on the
//!   whole pool, each refined by ZoomOut;
//! * `pyfm`: pyFM's WKS functional map + ZoomOut, read from the maps that
//!   `benches/python/fig7_pyfm.py` wrote (when present).
//!
//! Pipelines may use any `modlat_fmap::PipelineFit`: the energy (with or
//! without orientation), coupled functional maps (Eynard et al. 2016) or the
//! adjoint-regularised map (Huang & Ovsjanikov 2017).
//!
//! Function transfer (config `transfer`): on every shape, functions built
//! from its own landmarks at a few fixed `.vts` lines (the same points on
//! every shape): Gaussian bumps of the Dijkstra distance to each, and the
//! indicators of their geodesic Voronoi cells. A map π source → target
//! carries a target function `g` to `g ∘ π` on the source, which is scored
//! against the source's own copy (relative `L²(M)` error on the source); the
//! target's coordinates are carried the same way and scored at the source
//! landmarks against the coordinates of the true images. The latent row
//! (config `latent`) carries the same functions by `modlat::transfer` from
//! the target's module to the source's (one module per shape).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use faer::Mat;
use modlat_descriptors::{DescriptorSpec, ResolvedSpec};
use modlat_fmap::{FmapOptions, FunctionalMap, ZoomOutOptions, nearest_point_map, zoomout};
use modlat_geodesic::EdgeGraph;
use modlat_transfer::PointMap;
use plotters::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::ExperimentArgs;
use crate::common::{Experiment, Shape, workspace_root};
use modlat::{MethodConfig, Transfer};

use crate::method::{build_module, check};

/// One dataset and the subset of its `test_pairs.txt` that is evaluated.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct DatasetConfig {
    /// Directory under the data root.
    name: String,
    /// Take every `every`-th pair of `test_pairs.txt` (1 = all).
    every: usize,
    /// At most this many pairs (after `every`).
    limit: usize,
}

/// The paper's protocol.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct PaperConfig {
    /// Training descriptors of the modules.
    descriptors: String,
    /// Eigenfunctions transported.
    eigenfunctions: usize,
    /// Module options (rank cap r, bandwidth, solver).
    method: MethodConfig,
}

/// One functional-map method: descriptors, fit options, recovery, refinement.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct FmapVariant {
    /// Row name in the tables.
    name: String,
    /// Descriptor spec of the fit.
    descriptors: String,
    /// Fit options.
    options: FmapOptions,
    /// Recover the point map with the adjoint form (`Φ̃ C` against `Φ`)
    /// instead of pushed deltas.
    #[serde(default)]
    adjoint: bool,
    /// Also report the map refined by ZoomOut (`<name>+zoomout`).
    zoomout: bool,
    /// How descriptor columns are scaled before the fit.
    #[serde(default)]
    scaling: Scaling,
}

fn yes() -> bool {
    true
}

/// One whole pipeline of `modlat_fmap` (WKS, energy, ZoomOut).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct PipelineVariant {
    /// Row name in the tables.
    name: String,
    /// Its options.
    options: modlat_fmap::PipelineOptions,
    /// Refine by the options' ZoomOut (`false`: the fit's map only).
    #[serde(default = "yes")]
    refine: bool,
}

/// Scaling of the descriptor columns of a functional map.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
enum Scaling {
    /// Min-max to [0, 1] (the latent modules' convention).
    #[default]
    MinMax,
    /// Unit `L²(M)` norm, `f / √(fᵀ M f)` (pyFM's convention).
    Mass,
}

/// Parameters of the experiment (`xtask/config/fig7.toml`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Config {
    /// Eigenpairs per shape (≥ ZoomOut's k_end and the paper's eigenfunctions).
    k_spectrum: usize,
    /// Datasets and pair subsets.
    datasets: Vec<DatasetConfig>,
    /// Functional-map methods.
    fmaps: Vec<FmapVariant>,
    /// Whole pipelines (`modlat_fmap::point_map_between`): `<name>` before
    /// ZoomOut and `<name>+zoomout` after.
    #[serde(default)]
    pipelines: Vec<PipelineVariant>,
    /// Also run the `pool-nn` methods.
    #[serde(default = "yes")]
    pool_nn: bool,
    /// The latent spaces' training pool (methods `pool-nn*`).
    pool: String,
    /// ZoomOut schedule.
    zoomout: ZoomOutOptions,
    /// The paper's protocol (absent: not run).
    paper: Option<PaperConfig>,
    /// Cumulative curves run from 0 to this error.
    curve_max: f64,
    /// Where pyFM's maps are (relative to the workspace root).
    pyfm_dir: String,
    /// Function transfer through every map (absent: not scored).
    #[serde(default)]
    transfer: Option<TransferConfig>,
    /// The latent transfer of the same functions (absent: not run).
    #[serde(default)]
    latent: Option<LatentConfig>,
}

/// The functions carried through every map (module docs, "Function transfer").
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct TransferConfig {
    /// Landmark lines the bumps and parts are built around (evenly spaced in the `.vts`).
    landmarks: usize,
    /// Width σ of the bumps, in units of √area.
    sigma: f64,
}

/// The latent transfer row of the function-transfer table.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct LatentConfig {
    /// Training descriptors of the modules (one module per shape).
    descriptors: String,
    /// Module options.
    method: MethodConfig,
}

/// Row name of the latent transfer in the function-transfer table.
const LATENT: &str = "latent transfer (modlat::transfer)";

/// Kinds of transferred functions, in table order.
const KINDS: [&str; 3] = ["bumps", "parts", "coordinates"];

/// The functions of one shape built from its own landmarks (line k of every
/// shape's `.vts` is the same point, so these are the same functions on every shape).
struct Functions {
    /// Gaussians `exp(−d²/2σ²)` of the Dijkstra distance to each chosen landmark (|V| × l).
    bumps: Mat<f64>,
    /// Indicators of the geodesic Voronoi cells of the chosen landmarks (|V| × l).
    parts: Mat<f64>,
}

impl Functions {
    fn new(shape: &Shape, landmarks: &[usize], t: &TransferConfig) -> Result<Self> {
        let l = t.landmarks.clamp(1, landmarks.len().max(1));
        let chosen: Vec<usize> = (0..l).map(|i| landmarks[i * landmarks.len() / l]).collect();
        let d = EdgeGraph::new(shape.mesh()).distances_from_each(&chosen)?;
        let sigma = t.sigma * shape.mesh().total_area().sqrt();
        let n = shape.mesh().n_vertices();
        let bumps = Mat::from_fn(n, l, |v, k| (-(d[(v, k)] / sigma).powi(2) / 2.0).exp());
        let cell: Vec<usize> =
            (0..n).map(|v| (0..l).min_by(|&a, &b| d[(v, a)].total_cmp(&d[(v, b)])).unwrap_or(0)).collect();
        let parts = Mat::from_fn(n, l, |v, k| if cell[v] == k { 1.0 } else { 0.0 });
        Ok(Self { bumps, parts })
    }

    /// The target's functions carried to the source: `g ∘ π` for the map π source → target.
    fn pulled(&self, map: &PointMap) -> [Mat<f64>; 2] {
        let pull = |f: &Mat<f64>| Mat::from_fn(map.from_vertices(), f.ncols(), |v, k| f[(map.images()[v], k)]);
        [pull(&self.bumps), pull(&self.parts)]
    }
}

/// Mean over columns of `‖got − want‖_M / ‖want‖_M` (lumped mass of the source).
fn relative_l2(mass: &[f64], got: &Mat<f64>, want: &Mat<f64>) -> f64 {
    let per: Vec<f64> = (0..want.ncols())
        .map(|k| {
            let (mut num, mut den) = (0.0, 0.0);
            for (v, m) in mass.iter().enumerate() {
                num += m * (got[(v, k)] - want[(v, k)]).powi(2);
                den += m * want[(v, k)].powi(2);
            }
            if den > 0.0 { (num / den).sqrt() } else { f64::NAN }
        })
        .collect();
    crate::common::mean(&per)
}

/// Relative error of the target's coordinates carried to the source
/// landmarks `a_k` (`got`, one row per vertex of the source) against the
/// coordinates of the true images `b_k`, weighted by the source's lumped mass
/// and relative to the spread of the true coordinates about their mean.
fn coordinate_error(src: &Loaded, tgt: &Loaded, got: &Mat<f64>) -> f64 {
    let pos = tgt.shape.mesh().positions();
    let mass = &src.shape.spectrum().mass.diagonal;
    let total: f64 = src.landmarks.iter().map(|&a| mass[a]).sum();
    let mut centre = [0.0; 3];
    for (&a, &b) in src.landmarks.iter().zip(&tgt.landmarks) {
        for (c, p) in centre.iter_mut().zip(pos[b]) {
            *c += mass[a] * p / total;
        }
    }
    let (mut num, mut den) = (0.0, 0.0);
    for (&a, &b) in src.landmarks.iter().zip(&tgt.landmarks) {
        for x in 0..3 {
            num += mass[a] * (got[(a, x)] - pos[b][x]).powi(2);
            den += mass[a] * (pos[b][x] - centre[x]).powi(2);
        }
    }
    if den > 0.0 { (num / den).sqrt() } else { f64::NAN }
}

/// The three transfer errors ([`KINDS`]) of the target's functions carried to the source.
fn transfer_errors(src: &Loaded, tgt: &Loaded, carried: &[Mat<f64>; 3]) -> Option<[f64; 3]> {
    let (fs, _) = (src.funcs.as_ref()?, tgt.funcs.as_ref()?);
    let mass = &src.shape.spectrum().mass.diagonal;
    Some([
        relative_l2(mass, &carried[0], &fs.bumps),
        relative_l2(mass, &carried[1], &fs.parts),
        coordinate_error(src, tgt, &carried[2]),
    ])
}

/// A point map's transfer errors.
fn map_transfer_errors(src: &Loaded, tgt: &Loaded, map: &PointMap) -> Option<[f64; 3]> {
    let ft = tgt.funcs.as_ref()?;
    let [bumps, parts] = ft.pulled(map);
    let pos = tgt.shape.mesh().positions();
    let coords = Mat::from_fn(map.from_vertices(), 3, |v, x| pos[map.images()[v]][x]);
    transfer_errors(src, tgt, &[bumps, parts, coords])
}

/// The latent transfer (`modlat::transfer`, target module → source module)
/// of the target's functions, scored like a map's.
fn latent_transfer_errors(config: &Config, src: &Loaded, tgt: &Loaded) -> Result<Option<[f64; 3]>> {
    let (Some(lc), Some(a), Some(b), Some(ft)) = (&config.latent, &src.latent, &tgt.latent, &tgt.funcs) else {
        return Ok(None);
    };
    let method = check(&lc.method)?;
    let seam = modlat::transfer(b, a, &method)?;
    let pos = tgt.shape.mesh().positions();
    let coords = Mat::from_fn(pos.len(), 3, |v, x| pos[v][x]);
    let carry = |f: &Mat<f64>| -> Result<Mat<f64>> { Ok(seam.transfer(f.as_ref())?.values) };
    let carried = [carry(&ft.bumps)?, carry(&ft.parts)?, carry(&coords)?];
    Ok(transfer_errors(src, tgt, &carried))
}

/// A shape with everything the methods and the evaluation need.
struct Loaded {
    shape: Shape,
    fmap_desc: Vec<Mat<f64>>,
    paper_desc: Mat<f64>,
    pool: Mat<f64>,
    landmarks: Vec<usize>,
    flipped: Vec<usize>,
    preprocess_seconds: f64,
    /// Functions for the transfer scores (config `transfer`).
    funcs: Option<Functions>,
    /// The latent module (config `latent`).
    latent: Option<modlat::ShapeModule>,
}

/// One method's result on one pair.
#[derive(Debug, Clone, Serialize)]
struct PairResult {
    source: String,
    target: String,
    mean: f64,
    flipped: f64,
    seconds: f64,
    /// Relative errors of the functions carried through the map ([`KINDS`]).
    transfer: Option<[f64; 3]>,
    #[serde(skip)]
    errors: Vec<f64>,
}

/// Entry point of `cargo xtask fig7`.
pub fn run(args: &ExperimentArgs) -> Result<()> {
    let Some(exp) = Experiment::start("fig7", args)? else { return Ok(()) };
    let config: Config = exp.config(args)?;
    let pyfm_dir = workspace_root().join(&config.pyfm_dir);
    let mut selections = Vec::new();
    for d in &config.datasets {
        let pairs = select_pairs(&exp.data.join(&d.name), d)?;
        selections.push((d.clone(), pairs));
    }
    write_pair_list(&pyfm_dir, exp.quick, &selections)?;
    let mut report = Vec::new();
    for (d, pairs) in &selections {
        report.push(run_dataset(&exp, &config, d, pairs, &pyfm_dir)?);
    }
    let markdown = markdown(&exp, &config, &report);
    let json = json!({ "config": config, "datasets": report.iter().map(|r| r.json()).collect::<Vec<_>>() });
    for r in &report {
        plot(&exp.out.join(format!("fig7_{}.svg", r.name)), r, config.curve_max)?;
    }
    exp.write(&markdown, &json)
}

/// Every `every`-th line of `test_pairs.txt`, at most `limit`.
fn select_pairs(dir: &Path, d: &DatasetConfig) -> Result<Vec<(String, String)>> {
    let path = dir.join("test_pairs.txt");
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let all: Vec<(String, String)> = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let mut it = l.split_whitespace();
            match (it.next(), it.next()) {
                (Some(a), Some(b)) => Ok((a.to_string(), b.to_string())),
                _ => bail!("{}: bad pair line {l:?}", path.display()),
            }
        })
        .collect::<Result<_>>()?;
    Ok(all.into_iter().step_by(d.every.max(1)).take(d.limit).collect())
}

/// The evaluated pairs as `dataset \t source \t target`, for the pyFM script.
fn write_pair_list(dir: &Path, quick: bool, selections: &[(DatasetConfig, Vec<(String, String)>)]) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut text = String::new();
    for (d, pairs) in selections {
        for (a, b) in pairs {
            text.push_str(&format!("{}\t{a}\t{b}\n", d.name));
        }
    }
    let path = dir.join(if quick { "pairs-quick.tsv" } else { "pairs-full.tsv" });
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
}

/// All methods on one dataset.
struct DatasetReport {
    name: String,
    /// Method names in the order they ran.
    order: Vec<String>,
    pairs: usize,
    results: BTreeMap<String, Vec<PairResult>>,
    /// The latent transfer's function-transfer errors per pair.
    latent: Vec<PairTransfer>,
    preprocess_seconds: f64,
}

/// The latent transfer's errors on one pair ([`KINDS`]).
#[derive(Debug, Clone, Serialize)]
struct PairTransfer {
    source: String,
    target: String,
    errors: [f64; 3],
}

impl DatasetReport {
    fn mean_of(&self, method: &str, f: impl Fn(&PairResult) -> f64) -> Option<f64> {
        let r = self.results.get(method)?;
        if r.is_empty() {
            return None;
        }
        Some(r.iter().map(f).sum::<f64>() / r.len() as f64)
    }

    /// Mean transfer error of kind `k` of a method (`LATENT` for the latent row).
    fn transfer_of(&self, method: &str, k: usize) -> Option<f64> {
        let v: Vec<f64> = if method == LATENT {
            self.latent.iter().map(|p| p.errors[k]).collect()
        } else {
            self.results.get(method)?.iter().filter_map(|p| p.transfer.map(|t| t[k])).collect()
        };
        if v.is_empty() { None } else { Some(crate::common::mean(&v)) }
    }

    fn curve(&self, method: &str, max: f64) -> Option<Vec<(f64, f64)>> {
        let r = self.results.get(method)?;
        let mut all: Vec<f64> = r.iter().flat_map(|p| p.errors.iter().copied()).collect();
        if all.is_empty() {
            return None;
        }
        all.sort_by(f64::total_cmp);
        Some(
            (0..=100)
                .map(|i| {
                    let x = max * i as f64 / 100.0;
                    let below = all.partition_point(|e| *e <= x);
                    (x, below as f64 / all.len() as f64)
                })
                .collect(),
        )
    }

    fn transfer_json(&self, method: &str) -> serde_json::Value {
        let map: serde_json::Map<String, serde_json::Value> = KINDS
            .iter()
            .enumerate()
            .map(|(k, kind)| ((*kind).to_string(), json!(self.transfer_of(method, k))))
            .collect();
        serde_json::Value::Object(map)
    }

    fn json(&self) -> serde_json::Value {
        let methods: serde_json::Map<String, serde_json::Value> = self
            .results
            .iter()
            .map(|(m, r)| {
                (
                    m.clone(),
                    json!({
                        "mean": self.mean_of(m, |p| p.mean),
                        "flipped": self.mean_of(m, |p| p.flipped),
                        "seconds_per_pair": self.mean_of(m, |p| p.seconds),
                        "curve": self.curve(m, 0.25),
                        "transfer": self.transfer_json(m),
                        "pairs": r,
                    }),
                )
            })
            .collect();
        json!({
            "dataset": self.name,
            "pairs": self.pairs,
            "preprocess_seconds_per_shape": self.preprocess_seconds,
            "methods": methods,
            "latent_transfer": { "mean": self.transfer_json(LATENT), "pairs": self.latent },
        })
    }
}

fn run_dataset(
    exp: &Experiment,
    config: &Config,
    d: &DatasetConfig,
    pairs: &[(String, String)],
    pyfm_dir: &Path,
) -> Result<DatasetReport> {
    let dir = exp.data.join(&d.name);
    let mut names: Vec<String> = pairs.iter().flat_map(|(a, b)| [a.clone(), b.clone()]).collect();
    names.sort();
    names.dedup();
    exp.progress(&format!("{}: {} pairs, {} shapes", d.name, pairs.len(), names.len()));
    let first = Shape::load(dir.join(format!("{}.off", names[0])), config.k_spectrum)?;
    let resolve = |spec: &str| -> Result<ResolvedSpec> {
        let s: DescriptorSpec = spec.parse().with_context(|| format!("descriptor spec {spec:?}"))?;
        Ok(s.resolve(&first.input())?)
    };
    let paper_spec = config.paper.as_ref().map(|p| resolve(&p.descriptors)).transpose()?;
    let pool_spec = resolve(&config.pool)?;
    let fmap_specs: Vec<ResolvedSpec> = config.fmaps.iter().map(|v| resolve(&v.descriptors)).collect::<Result<_>>()?;
    let latent_spec = config.latent.as_ref().map(|l| resolve(&l.descriptors)).transpose()?;
    let latent_method = config.latent.as_ref().map(|l| check(&l.method)).transpose()?;
    drop(first);
    let loaded: Vec<Loaded> = names
        .par_iter()
        .map(|name| -> Result<Loaded> {
            let t = Instant::now();
            let shape = Shape::load(dir.join(format!("{name}.off")), config.k_spectrum)?;
            let fmap_desc = fmap_specs
                .iter()
                .zip(&config.fmaps)
                .map(|(spec, v)| match v.scaling {
                    Scaling::MinMax => Ok(shape.descriptors(spec)?.normalized_min_max()?.values),
                    Scaling::Mass => {
                        let raw = spec.compute(&shape.input())?.values;
                        let m = &shape.spectrum().mass.diagonal;
                        let norms: Vec<f64> = (0..raw.ncols())
                            .map(|j| raw.col(j).iter().zip(m).map(|(f, w)| w * f * f).sum::<f64>().sqrt())
                            .collect();
                        if let Some(j) = norms.iter().position(|n| !(*n > 0.0 && n.is_finite())) {
                            bail!("{name}: descriptor column {j} has zero or non-finite norm");
                        }
                        Ok(Mat::from_fn(raw.nrows(), raw.ncols(), |i, j| raw[(i, j)] / norms[j]))
                    }
                })
                .collect::<Result<Vec<_>>>()?;
            let paper_desc = match &paper_spec {
                Some(spec) => shape.descriptors(spec)?.normalized_min_max()?.values,
                None => Mat::zeros(0, 0),
            };
            let pool = if config.pool_nn {
                shape.descriptors(&pool_spec)?.normalized_min_max()?.values
            } else {
                Mat::zeros(0, 0)
            };
            let corres = dir.join("corres");
            let landmarks = modlat_io::read_index_map(&corres.join(format!("{name}.vts")))?;
            let flipped = modlat_io::read_index_map(&corres.join(format!("{name}.sym.vts")))?;
            let n = shape.mesh().n_vertices();
            if let Some(v) = landmarks.iter().chain(&flipped).find(|&&v| v >= n) {
                bail!("{name}: landmark {v} beyond {n} vertices");
            }
            let preprocess_seconds = t.elapsed().as_secs_f64();
            let funcs = config.transfer.as_ref().map(|tc| Functions::new(&shape, &landmarks, tc)).transpose()?;
            let latent = match (&config.latent, &latent_spec, &latent_method) {
                (Some(lc), Some(spec), Some(method)) => {
                    let train = shape.descriptors(spec)?.normalized_min_max()?.values;
                    Some(build_module(method, name, &lc.descriptors, train.as_ref())?.0)
                }
                _ => None,
            };
            Ok(Loaded { shape, fmap_desc, paper_desc, pool, landmarks, flipped, preprocess_seconds, funcs, latent })
        })
        .collect::<Result<_>>()?;
    let by_name: HashMap<&str, &Loaded> = names.iter().map(String::as_str).zip(&loaded).collect();
    let preprocess_seconds = loaded.iter().map(|l| l.preprocess_seconds).sum::<f64>() / loaded.len() as f64;
    exp.progress(&format!("{}: shapes loaded ({preprocess_seconds:.1} s per shape)", d.name));
    // Group pairs by target: one set of landmark distances per target shape.
    let mut by_target: BTreeMap<&str, Vec<&(String, String)>> = BTreeMap::new();
    for p in pairs {
        by_target.entry(p.1.as_str()).or_default().push(p);
    }
    let mut results: BTreeMap<String, Vec<PairResult>> = BTreeMap::new();
    let mut latent_results: Vec<PairTransfer> = Vec::new();
    let mut order: Vec<String> = Vec::new();
    for (target, group) in by_target {
        let tgt = by_name[target];
        let maps: Vec<(Vec<NamedMap>, Option<[f64; 3]>)> = group
            .par_iter()
            .map(|(s, t)| {
                let src = by_name[s.as_str()];
                let mut maps = methods(config, src, tgt).with_context(|| format!("{} {s} -> {t}", d.name))?;
                if let Some(m) = read_pyfm(pyfm_dir, &d.name, s, t, src, tgt)? {
                    maps.push(m);
                }
                let latent = latent_transfer_errors(config, src, tgt)
                    .with_context(|| format!("{} {s} -> {t} latent", d.name))?;
                Ok((maps, latent))
            })
            .collect::<Result<_>>()?;
        let t0 = Instant::now();
        let distances = LandmarkDistances::new(&tgt.shape, &tgt.landmarks, &tgt.flipped)?;
        let scale = tgt.shape.mesh().total_area().sqrt();
        for ((s, t), (maps, latent)) in group.iter().zip(maps) {
            let src = by_name[s.as_str()];
            if let Some(e) = latent {
                exp.progress(&format!("{} {s} -> {t} latent transfer: {e:.3?}", d.name));
                latent_results.push(PairTransfer { source: s.clone(), target: t.clone(), errors: e });
            }
            for (method, map, seconds) in maps {
                let images: Vec<usize> = src.landmarks.iter().map(|&a| map.images()[a]).collect();
                let errors: Vec<f64> =
                    tgt.landmarks.iter().zip(&images).map(|(&b, &m)| distances.get(b, m) / scale).collect();
                let flipped: Vec<f64> =
                    tgt.flipped.iter().zip(&images).map(|(&b, &m)| distances.get(b, m) / scale).collect();
                let mean = crate::common::mean(&errors);
                let flip = crate::common::mean(&flipped);
                if !order.contains(&method) {
                    order.push(method.clone());
                }
                exp.progress(&format!("{} {s} -> {t} {method}: {mean:.4} (flipped {flip:.4}), {seconds:.2} s", d.name));
                let transfer = map_transfer_errors(src, tgt, &map);
                results.entry(method).or_default().push(PairResult {
                    source: s.clone(),
                    target: t.clone(),
                    mean,
                    flipped: flip,
                    seconds,
                    transfer,
                    errors,
                });
            }
        }
        exp.progress(&format!("{} target {target}: distances {:.1} s", d.name, t0.elapsed().as_secs_f64()));
    }
    Ok(DatasetReport {
        name: d.name.clone(),
        order,
        pairs: pairs.len(),
        results,
        latent: latent_results,
        preprocess_seconds,
    })
}

/// A method's name, its map source → target and its seconds.
type NamedMap = (String, PointMap, f64);

/// Edge-graph distances from every true (and flipped) landmark of a target.
struct LandmarkDistances {
    column: HashMap<usize, usize>,
    values: Vec<f32>,
    n: usize,
}

impl LandmarkDistances {
    fn new(shape: &Shape, landmarks: &[usize], flipped: &[usize]) -> Result<Self> {
        let mut sources: Vec<usize> = landmarks.iter().chain(flipped).copied().collect();
        sources.sort_unstable();
        sources.dedup();
        let graph = EdgeGraph::new(shape.mesh());
        let n = shape.mesh().n_vertices();
        let mut values = Vec::with_capacity(n * sources.len());
        for chunk in sources.chunks(512) {
            let d = graph.distances_from_each(chunk)?;
            for c in 0..chunk.len() {
                values.extend(d.col(c).iter().map(|&v| v as f32));
            }
        }
        let column = sources.iter().enumerate().map(|(i, &s)| (s, i)).collect();
        Ok(Self { column, values, n })
    }

    /// Distance between landmark vertex `b` and any vertex `v`.
    fn get(&self, b: usize, v: usize) -> f64 {
        self.column.get(&b).map_or(f64::NAN, |&c| self.values[c * self.n + v] as f64)
    }
}

/// Every method's map source → target with its seconds.
fn methods(config: &Config, src: &Loaded, tgt: &Loaded) -> Result<Vec<(String, PointMap, f64)>> {
    let (s, t) = (&src.shape.spectrum(), &tgt.shape.spectrum());
    let mut out = Vec::new();
    // (a) The paper's protocol.
    if let Some(paper) = &config.paper {
        let t0 = Instant::now();
        out.push(("paper".to_string(), paper_map(paper, src, tgt)?, t0.elapsed().as_secs_f64()));
    }
    // Whole pipelines, source → target.
    for v in &config.pipelines {
        let t0 = Instant::now();
        let mut options = v.options;
        if !v.refine {
            options.zoomout = None;
        }
        let (map, report) = modlat_fmap::point_map_between((src.shape.mesh(), s), (tgt.shape.mesh(), t), &options)?;
        let seconds = t0.elapsed().as_secs_f64();
        out.push((v.name.clone(), report.initial, report.fit_seconds));
        if options.zoomout.is_some() {
            out.push((format!("{}+zoomout", v.name), map, seconds));
        }
    }
    // (b, c) Functional maps, fitted target → source so that their
    // target-to-source point map goes from the source to the target (pyFM's
    // convention), and ZoomOut from them.
    for (v, (fs, ft)) in config.fmaps.iter().zip(src.fmap_desc.iter().zip(&tgt.fmap_desc)) {
        let t0 = Instant::now();
        let (c, _) = FunctionalMap::fit(t, s, ft.as_ref(), fs.as_ref(), &v.options)?;
        let map = if v.adjoint {
            PointMap::new(modlat_fmap::point_map(t, s, &c)?, t.n_vertices())?
        } else {
            c.target_to_source(t, s)?
        };
        let fit_seconds = t0.elapsed().as_secs_f64();
        out.push((v.name.clone(), map.clone(), fit_seconds));
        if v.zoomout {
            let t0 = Instant::now();
            let z = zoomout(s, t, &map, &config.zoomout)?;
            out.push((format!("{}+zoomout", v.name), z.map, fit_seconds + t0.elapsed().as_secs_f64()));
        }
    }
    // (d) The training pool used directly: nearest neighbours in descriptor space.
    if !config.pool_nn {
        return Ok(out);
    }
    let t0 = Instant::now();
    let nn = nearest_point_map(src.pool.as_ref(), tgt.pool.as_ref())?;
    let nn_seconds = t0.elapsed().as_secs_f64();
    out.push(("pool-nn".to_string(), nn.clone(), nn_seconds));
    let t0 = Instant::now();
    let z = zoomout(s, t, &nn, &config.zoomout)?;
    out.push(("pool-nn+zoomout".to_string(), z.map, nn_seconds + t0.elapsed().as_secs_f64()));
    Ok(out)
}

/// The paper's Fig 7 protocol (module docs): source → target.
fn paper_map(p: &PaperConfig, src: &Loaded, tgt: &Loaded) -> Result<PointMap> {
    let k = p.eigenfunctions;
    let spec = p.descriptors.as_str();
    let paper_method = check(&p.method)?;
    let (a, _) = build_module(&paper_method, src.shape.name(), spec, src.paper_desc.as_ref())?;
    let (b, _) = build_module(&paper_method, tgt.shape.name(), spec, tgt.paper_desc.as_ref())?;
    let method = paper_method;
    let phi = src.shape.spectrum().evecs.as_ref().subcols(0, k);
    let nt = tgt.shape.mesh().n_vertices();
    // The seam normalises each eigenfunction as the modules' training
    // descriptors were, carries it, and maps it back to its own range (a
    // constant one is carried as is).
    let transported = modlat::transfer(&a, &b, &method)?.transfer(phi)?.values;
    // C = Φ̃ᵀ M̃ T(Φ) (lumped mass), k × k.
    let phi_t = tgt.shape.spectrum().evecs.as_ref().subcols(0, k);
    let mass = &tgt.shape.spectrum().mass.diagonal;
    let weighted = Mat::from_fn(nt, k, |i, j| mass[i] * transported[(i, j)]);
    let c = phi_t.transpose() * &weighted;
    let fmap = FunctionalMap::from_matrix(c)?;
    Ok(fmap.source_to_target(src.shape.spectrum(), tgt.shape.spectrum())?)
}

/// pyFM's map of a pair (1-based target vertices, one per source vertex) and its seconds, if written.
fn read_pyfm(
    dir: &Path,
    dataset: &str,
    s: &str,
    t: &str,
    src: &Loaded,
    tgt: &Loaded,
) -> Result<Option<(String, PointMap, f64)>> {
    let stem: PathBuf = dir.join(dataset).join(format!("{s}__{t}"));
    let (txt, js) = (stem.with_extension("txt"), stem.with_extension("json"));
    if !(txt.is_file() && js.is_file()) {
        return Ok(None);
    }
    let images = modlat_io::read_index_map(&txt)?;
    if images.len() != src.shape.mesh().n_vertices() {
        bail!("{}: {} lines for {} source vertices", txt.display(), images.len(), src.shape.mesh().n_vertices());
    }
    let map = PointMap::new(images, tgt.shape.mesh().n_vertices()).with_context(|| txt.display().to_string())?;
    let timing: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&js)?)?;
    let seconds = timing["seconds"].as_f64().unwrap_or(f64::NAN);
    Ok(Some(("pyfm".to_string(), map, seconds)))
}

fn markdown(exp: &Experiment, config: &Config, report: &[DatasetReport]) -> String {
    let mut methods: Vec<&str> = Vec::new();
    for r in report {
        for m in &r.order {
            if !methods.contains(&m.as_str()) {
                methods.push(m);
            }
        }
    }
    let mut md = String::new();
    md.push_str("# Figure 7: point-to-point maps, mean geodesic error\n\n");
    md.push_str(&format!(
        "Generated by `cargo xtask fig7{}` ({:.0} s). Protocol in the module docs of `xtask/src/fig7.rs` and in \
         [experiments.md](../experiments.md). Error of a landmark: Dijkstra distance on the target between its image \
         and the true landmark, divided by √area of the target (Kim et al. 2011); cell = mean over the landmarks of \
         every pair, averaged over pairs; in brackets the same against the left-right flipped truth (`.sym.vts`). \
         Spectra: {} eigenpairs. Pipelines (`modlat_fmap::point_map_between`): {}. Closed-form functional maps: {}; \
         pool `{}`; their ZoomOut k {} → {} by {}. The paper's protocol: {}.\n\n",
        if exp.quick { " --quick" } else { "" },
        exp.elapsed(),
        config.k_spectrum,
        or_none(
            config
                .pipelines
                .iter()
                .map(|v| {
                    let (o, e) = (&v.options, &v.options.energy);
                    let fit = match &o.fit {
                        modlat_fmap::PipelineFit::Energy => format!(
                            "k = {}, weights descriptor {} / Laplacian {} ({:?} mask) / commutativity {} / \
                             orientation {} (every {}th descriptor)",
                            e.k_source,
                            e.descriptor,
                            e.laplacian,
                            e.mask,
                            e.commutativity,
                            e.orientation,
                            o.orientation_every
                        ),
                        modlat_fmap::PipelineFit::Coupled(c) if c.coupling == 0.0 => format!(
                            "the classical functional map (the coupled energy without its coupling: descriptor \
                             {} / Laplacian {} ({:?} mask)), k = {}",
                            c.descriptor, c.laplacian, c.mask, c.k_source
                        ),
                        modlat_fmap::PipelineFit::Coupled(c) => format!(
                            "coupled functional maps (Eynard et al. 2016), k = {}, weights descriptor {} / \
                             Laplacian {} ({:?} mask) / coupling {}, at most {} alternations",
                            c.k_source, c.descriptor, c.laplacian, c.mask, c.coupling, c.iterations
                        ),
                        modlat_fmap::PipelineFit::Adjoint(a) => format!(
                            "adjoint-regularised functional map (Huang & Ovsjanikov 2017), k = {}, weights \
                             descriptor {} / adjoint {} / Laplacian {} ({:?} mask)",
                            a.k_source, a.descriptor, a.adjoint, a.laplacian, a.mask
                        ),
                    };
                    format!(
                        "`{}` = {} WKS, {fit}{}",
                        v.name,
                        o.descriptors,
                        o.zoomout.filter(|_| v.refine).map_or(String::new(), |z| format!(
                            ", ZoomOut k {} → {} by {}",
                            z.k_start, z.k_end, z.step
                        ))
                    )
                })
                .collect::<Vec<_>>()
                .join("; ")
        ),
        or_none(
            config
                .fmaps
                .iter()
                .map(|v| format!(
                    "`{}` = `{}`, k = {}, μ = {}, ν = {}{}",
                    v.name,
                    v.descriptors,
                    v.options.k_source,
                    v.options.laplacian_weight,
                    v.options.commutativity_weight,
                    if v.adjoint { ", adjoint recovery" } else { "" }
                ))
                .collect::<Vec<_>>()
                .join("; ")
        ),
        config.pool,
        config.zoomout.k_start,
        config.zoomout.k_end,
        config.zoomout.step,
        match &config.paper {
            Some(p) => format!(
                "modules on `{}` (rank cap {}), the first {} eigenfunctions transported",
                p.descriptors, p.method.module.max_rank, p.eigenfunctions
            ),
            None => "not run".to_string(),
        },
    ));
    md.push_str("| method |");
    for r in report {
        md.push_str(&format!(" {} ({} pairs) |", r.name, r.pairs));
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(report.len()));
    md.push('\n');
    for &m in &methods {
        md.push_str(&format!("| {m} |"));
        for r in report {
            match (r.mean_of(m, |p| p.mean), r.mean_of(m, |p| p.flipped)) {
                (Some(e), Some(f)) => {
                    let n = r.results.get(m).map_or(0, Vec::len);
                    let partial = if n < r.pairs { format!(" [{n} of {} pairs]", r.pairs) } else { String::new() };
                    md.push_str(&format!(" {e:.4} ({f:.3}){partial} |"))
                }
                _ => md.push_str(" – |"),
            }
        }
        md.push('\n');
    }
    md.push_str(
        "\nSeconds per pair (method only; pyFM: its whole run, eigensolve and descriptors included):\n\n| method |",
    );
    for r in report {
        md.push_str(&format!(" {} |", r.name));
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(report.len()));
    md.push('\n');
    for &m in &methods {
        md.push_str(&format!("| {m} |"));
        for r in report {
            match r.mean_of(m, |p| p.seconds) {
                Some(s) => md.push_str(&format!(" {s:.2} |")),
                None => md.push_str(" – |"),
            }
        }
        md.push('\n');
    }
    md.push_str("| pre-processing per shape (spectrum, descriptors) |");
    for r in report {
        md.push_str(&format!(" {:.2} |", r.preprocess_seconds));
    }
    md.push('\n');
    if let Some(t) = &config.transfer {
        md.push_str(&transfer_table(config, t, report, &methods));
    }
    md.push_str("\nCumulative error curves (fraction of landmarks with error ≤ x, x up to ");
    md.push_str(&format!("{}):\n\n", config.curve_max));
    for r in report {
        md.push_str(&format!("![{}](fig7_{}.svg)\n", r.name, r.name));
    }
    md
}

/// The function-transfer table: methods × datasets × kinds.
fn transfer_table(config: &Config, t: &TransferConfig, report: &[DatasetReport], methods: &[&str]) -> String {
    let mut md = format!(
        "\nFunction transfer (module docs): functions on the target carried to the source through each \
         method's map (`g ∘ π`), against the same function built on the source through the ground truth; relative \
         L²(M) error on the source, mean over the functions and pairs. Bumps: `exp(−d²/2σ²)` of the Dijkstra \
         distance to {} landmarks (evenly spaced lines of the `.vts`), σ = {} √area; parts: indicators of their \
         geodesic Voronoi cells; coordinates: the target's x, y, z, scored at the source landmarks against the \
         coordinates of the true images (relative to their spread). {}\n\n| method |",
        t.landmarks,
        t.sigma,
        match &config.latent {
            Some(l) => format!(
                "Last row: the latent transfer `modlat::transfer` (target module → source module, modules on `{}`, \
                 rank cap {}) of the same functions, as in Table 1.",
                l.descriptors, l.method.module.max_rank
            ),
            None => String::new(),
        }
    );
    for r in report {
        for kind in KINDS {
            md.push_str(&format!(" {} {kind} |", r.name));
        }
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(report.len() * KINDS.len()));
    md.push('\n');
    let mut rows: Vec<&str> = methods.to_vec();
    if config.latent.is_some() {
        rows.push(LATENT);
    }
    for m in rows {
        md.push_str(&format!("| {m} |"));
        for r in report {
            for k in 0..KINDS.len() {
                match r.transfer_of(m, k) {
                    Some(e) => md.push_str(&format!(" {e:.3} |")),
                    None => md.push_str(" – |"),
                }
            }
        }
        md.push('\n');
    }
    md
}

/// `text`, or "none" when it is empty.
fn or_none(text: String) -> String {
    if text.is_empty() { "none".to_string() } else { text }
}

fn plot(path: &Path, r: &DatasetReport, max: f64) -> Result<()> {
    let root = SVGBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("Fig. 7: {} ({} pairs), cumulative geodesic error", r.name, r.pairs), ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..max, 0f64..1.0)
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    chart
        .configure_mesh()
        .x_desc("geodesic error / √area")
        .y_desc("fraction of landmarks")
        .draw()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let colors = [RED, BLUE, GREEN, MAGENTA, CYAN, RGBColor(255, 140, 0), BLACK, RGBColor(128, 128, 128)];
    for (i, m) in r.order.iter().enumerate() {
        let Some(curve) = r.curve(m, max) else { continue };
        let color = colors[i % colors.len()];
        chart
            .draw_series(LineSeries::new(curve, color.stroke_width(2)))
            .map_err(|e| anyhow::anyhow!("{e:?}"))?
            .label(m.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    root.present().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn both_config_tables_parse() {
        crate::common::assert_config_tables_parse::<super::Config>("fig7");
    }
}
