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
}

/// One method's result on one pair.
#[derive(Debug, Clone, Serialize)]
struct PairResult {
    source: String,
    target: String,
    mean: f64,
    flipped: f64,
    seconds: f64,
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
    preprocess_seconds: f64,
}

impl DatasetReport {
    fn mean_of(&self, method: &str, f: impl Fn(&PairResult) -> f64) -> Option<f64> {
        let r = self.results.get(method)?;
        if r.is_empty() {
            return None;
        }
        Some(r.iter().map(f).sum::<f64>() / r.len() as f64)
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
                        "pairs": r,
                    }),
                )
            })
            .collect();
        json!({ "dataset": self.name, "pairs": self.pairs, "preprocess_seconds_per_shape": self.preprocess_seconds, "methods": methods })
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
    let first = Shape::load(&dir.join(format!("{}.off", names[0])), config.k_spectrum)?;
    let resolve = |spec: &str| -> Result<ResolvedSpec> {
        let s: DescriptorSpec = spec.parse().with_context(|| format!("descriptor spec {spec:?}"))?;
        Ok(s.resolve(&first.input())?)
    };
    let paper_spec = config.paper.as_ref().map(|p| resolve(&p.descriptors)).transpose()?;
    let pool_spec = resolve(&config.pool)?;
    let fmap_specs: Vec<ResolvedSpec> = config.fmaps.iter().map(|v| resolve(&v.descriptors)).collect::<Result<_>>()?;
    drop(first);
    let loaded: Vec<Loaded> = names
        .par_iter()
        .map(|name| -> Result<Loaded> {
            let t = Instant::now();
            let shape = Shape::load(&dir.join(format!("{name}.off")), config.k_spectrum)?;
            let fmap_desc = fmap_specs
                .iter()
                .zip(&config.fmaps)
                .map(|(spec, v)| match v.scaling {
                    Scaling::MinMax => Ok(shape.descriptors(spec)?.values),
                    Scaling::Mass => {
                        let raw = spec.compute(&shape.input())?.values;
                        let m = &shape.spectrum.mass.diagonal;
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
                Some(spec) => shape.descriptors(spec)?.values,
                None => Mat::zeros(0, 0),
            };
            let pool = if config.pool_nn { shape.descriptors(&pool_spec)?.values } else { Mat::zeros(0, 0) };
            let corres = dir.join("corres");
            let landmarks = modlat_io::read_index_map(&corres.join(format!("{name}.vts")))?;
            let flipped = modlat_io::read_index_map(&corres.join(format!("{name}.sym.vts")))?;
            let n = shape.mesh.n_vertices();
            if let Some(v) = landmarks.iter().chain(&flipped).find(|&&v| v >= n) {
                bail!("{name}: landmark {v} beyond {n} vertices");
            }
            Ok(Loaded {
                shape,
                fmap_desc,
                paper_desc,
                pool,
                landmarks,
                flipped,
                preprocess_seconds: t.elapsed().as_secs_f64(),
            })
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
    let mut order: Vec<String> = Vec::new();
    for (target, group) in by_target {
        let tgt = by_name[target];
        let maps: Vec<Vec<(String, PointMap, f64)>> = group
            .par_iter()
            .map(|(s, t)| {
                let src = by_name[s.as_str()];
                let mut maps = methods(config, src, tgt).with_context(|| format!("{} {s} -> {t}", d.name))?;
                if let Some(m) = read_pyfm(pyfm_dir, &d.name, s, t, src, tgt)? {
                    maps.push(m);
                }
                Ok(maps)
            })
            .collect::<Result<_>>()?;
        let t0 = Instant::now();
        let distances = LandmarkDistances::new(&tgt.shape, &tgt.landmarks, &tgt.flipped)?;
        let scale = tgt.shape.mesh.total_area().sqrt();
        for ((s, t), maps) in group.iter().zip(maps) {
            let src = by_name[s.as_str()];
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
                results.entry(method).or_default().push(PairResult {
                    source: s.clone(),
                    target: t.clone(),
                    mean,
                    flipped: flip,
                    seconds,
                    errors,
                });
            }
        }
        exp.progress(&format!("{} target {target}: distances {:.1} s", d.name, t0.elapsed().as_secs_f64()));
    }
    Ok(DatasetReport { name: d.name.clone(), order, pairs: pairs.len(), results, preprocess_seconds })
}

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
        let graph = EdgeGraph::new(&shape.mesh);
        let n = shape.mesh.n_vertices();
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
    let (s, t) = (&src.shape.spectrum, &tgt.shape.spectrum);
    let mut out = Vec::new();
    // (a) The paper's protocol.
    if let Some(paper) = &config.paper {
        let t0 = Instant::now();
        out.push(("paper".to_string(), paper_map(paper, src, tgt)?, t0.elapsed().as_secs_f64()));
    }
    // Whole pipelines, source → target.
    for v in &config.pipelines {
        let t0 = Instant::now();
        let (map, report) = modlat_fmap::point_map_between((&src.shape.mesh, s), (&tgt.shape.mesh, t), &v.options)?;
        let seconds = t0.elapsed().as_secs_f64();
        out.push((v.name.clone(), report.initial, report.fit_seconds));
        if v.options.zoomout.is_some() {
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
    let (a, _) = build_module(&paper_method, &src.shape.name, spec, src.paper_desc.as_ref())?;
    let (b, _) = build_module(&paper_method, &tgt.shape.name, spec, tgt.paper_desc.as_ref())?;
    let method = paper_method;
    let phi = src.shape.spectrum.evecs.as_ref().subcols(0, k);
    let nt = tgt.shape.mesh.n_vertices();
    // The seam normalises each eigenfunction as the modules' training
    // descriptors were, carries it, and maps it back to its own range (a
    // constant one is carried as is).
    let transported = modlat::transfer(&a, &b, &method)?.transfer(phi)?.values;
    // C = Φ̃ᵀ M̃ T(Φ) (lumped mass), k × k.
    let phi_t = tgt.shape.spectrum.evecs.as_ref().subcols(0, k);
    let mass = &tgt.shape.spectrum.mass.diagonal;
    let weighted = Mat::from_fn(nt, k, |i, j| mass[i] * transported[(i, j)]);
    let c = phi_t.transpose() * &weighted;
    let fmap = FunctionalMap::from_matrix(c)?;
    Ok(fmap.source_to_target(&src.shape.spectrum, &tgt.shape.spectrum)?)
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
    if images.len() != src.shape.mesh.n_vertices() {
        bail!("{}: {} lines for {} source vertices", txt.display(), images.len(), src.shape.mesh.n_vertices());
    }
    let map = PointMap::new(images, tgt.shape.mesh.n_vertices()).with_context(|| txt.display().to_string())?;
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
                    format!(
                        "`{}` = {} WKS, k = {}, weights descriptor {} / Laplacian {} ({:?} mask) / commutativity {} / \
                         orientation {} (every {}th descriptor){}",
                        v.name,
                        o.descriptors,
                        e.k_source,
                        e.descriptor,
                        e.laplacian,
                        e.mask,
                        e.commutativity,
                        e.orientation,
                        o.orientation_every,
                        o.zoomout.map_or(String::new(), |z| format!(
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
    md.push_str("\n\nCumulative error curves (fraction of landmarks with error ≤ x, x up to ");
    md.push_str(&format!("{}):\n\n", config.curve_max));
    for r in report {
        md.push_str(&format!("![{}](fig7_{}.svg)\n", r.name, r.name));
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
