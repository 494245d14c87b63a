//! Figure 7 (paper §4.3, "Shape Correspondence"): point-to-point maps and
//! their mean geodesic error, every method through the public route users call.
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
//! Methods (each a `PointMap` source → target):
//! * every `modlat::pointmap::PointMapMethod` the config names, through
//!   `modlat::pointmap::point_map` — the function behind `modlat pointmap`
//!   and the Python `point_map` — with the confidence it returns
//!   (`modlat::pointmap::confidence` for the methods that do not make one);
//! * `paper`: the paper's Fig 7 protocol — modules trained on 20 WKS (rank
//!   cap 60), the first 40 Laplace–Beltrami eigenfunctions min-max
//!   normalised, carried by `modlat::transfer`, `C = Φ̃ᵀ M̃ T(Φ)`, nearest
//!   neighbours;
//! * `pyfm`: pyFM (PyPI `pyfmaps`) the way its README runs it, with its
//!   orientation term (`w_orient`), WKS functional map + ZoomOut, run by
//!   `benches/python/fig7_pyfm.py` in the virtual environment
//!   `target/venv-fig7` (created with `pyfmaps` when missing); its maps are
//!   kept under a directory named by the hash of the script and the config.
//!
//! Every map is cached under `target/fig7-cache/<hash>` (the hash of every
//! crate's code and of the spectrum size): a rerun of the same code reuses
//! them, a code change recomputes them, never another commit's results.
//!
//! Failures: a pair whose mean error exceeds 0.1 is classified from the
//! per-landmark errors against the truth and against its mirror
//! ([`Failure`]): a left-right flip (most landmarks nearer the mirrored
//! truth), a swapped part (a share of them), a misplaced region (far from
//! both), or local drift (errors spread, none far). For the `shells` method the
//! final map of every hypothesis it refined is scored too
//! (`MatchOptions::candidate_maps`, its seconds left out of the method's): a
//! failed pair with a refined hypothesis below the threshold is a wrong choice
//! between hypotheses, one without is a failure of the hypotheses or of the
//! refinement.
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
//!
//! Pictures (config `pictures`): for the default method on every dataset, the
//! pair of lowest, median and highest error: the target coloured by its own
//! coordinates, the source coloured through the map and through the truth.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use faer::Mat;
use modlat::pointmap::{Confidence, PointMapMethod, PointMapOptions, confidence, point_map};
use modlat::{MethodConfig, Shape, Transfer};
use modlat_descriptors::{DescriptorSpec, ResolvedSpec};
use modlat_fmap::FunctionalMap;
use modlat_geodesic::EdgeGraph;
use modlat_transfer::PointMap;
use plotters::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::ExperimentArgs;
use crate::common::{Experiment, cache_dir, mean, workspace_root};
use crate::method::{build_module, check};

/// One dataset and the subset of one of its pair lists that is evaluated.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct DatasetConfig {
    /// Directory under the data root.
    name: String,
    /// The pair list in that directory.
    #[serde(default = "default_pairs")]
    pairs: String,
    /// Name of the dataset's column in the tables (default: `name`).
    #[serde(default)]
    label: Option<String>,
    /// Take every `every`-th pair of the list (1 = all).
    every: usize,
    /// At most this many pairs (after `every`).
    limit: usize,
    /// The methods run on this dataset (default: the config's `methods`, the paper's
    /// protocol and pyFM).
    #[serde(default)]
    methods: Option<Vec<String>>,
}

fn default_pairs() -> String {
    "test_pairs.txt".into()
}

impl DatasetConfig {
    fn label(&self) -> String {
        self.label.clone().unwrap_or_else(|| self.name.clone())
    }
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

/// pyFM's run.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct PyfmConfig {
    /// Weight of pyFM's orientation-preserving term (its README's 0 flips left and right).
    w_orient: f64,
    /// The Python that creates `target/venv-fig7`.
    #[serde(default = "default_python")]
    python: String,
}

fn default_python() -> String {
    "python3".into()
}

/// Parameters of the experiment (`xtask/config/fig7.toml`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Config {
    /// Eigenpairs per shape (at least what every method needs).
    k_spectrum: usize,
    /// Datasets and pair subsets.
    datasets: Vec<DatasetConfig>,
    /// The façade's point-map methods (kebab-case names of `PointMapMethod`).
    methods: Vec<String>,
    /// The paper's protocol (absent: not run).
    paper: Option<PaperConfig>,
    /// pyFM (absent: not run).
    pyfm: Option<PyfmConfig>,
    /// Cumulative curves run from 0 to this error.
    curve_max: f64,
    /// Function transfer through every map (absent: not scored).
    #[serde(default)]
    transfer: Option<TransferConfig>,
    /// The latent transfer of the same functions (absent: not run).
    #[serde(default)]
    latent: Option<LatentConfig>,
    /// Pictures of the lowest, median and highest error of the default method.
    #[serde(default)]
    pictures: bool,
    /// The stem of the page, its JSON and its pictures (default `fig7`); a
    /// config `xtask/config/<page>.toml` run by `cargo xtask fig7 --config`
    /// writes a second page beside fig7's.
    #[serde(default = "default_page")]
    page: String,
}

fn default_page() -> String {
    "fig7".into()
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
/// Mean error above which a pair counts as failed.
const FAILED: f64 = 0.1;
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
    mean(&per)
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
    let fs = src.funcs.as_ref()?;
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
    /// The paper protocol's training descriptors (min-max normalised).
    paper_desc: Option<Mat<f64>>,
    landmarks: Vec<usize>,
    flipped: Vec<usize>,
    /// Functions for the transfer scores (config `transfer`).
    funcs: Option<Functions>,
    /// The latent module (config `latent`).
    latent: Option<modlat::ShapeModule>,
}

/// How a failed pair failed (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
enum Failure {
    /// Most landmarks (≥ 70 %) land nearer the mirrored truth than the truth.
    LeftRightFlip,
    /// A share of them (≥ 10 %) does: a part mapped to its mirror.
    SwappedPart,
    /// Far from both the truth and its mirror on ≥ 10 % of the landmarks (a part mapped elsewhere).
    MisplacedRegion,
    /// None of the above: errors spread over the shape, none far.
    LocalDrift,
}

impl Failure {
    const ALL: [Failure; 4] =
        [Failure::LeftRightFlip, Failure::SwappedPart, Failure::MisplacedRegion, Failure::LocalDrift];

    fn name(self) -> &'static str {
        match self {
            Failure::LeftRightFlip => "left–right flip",
            Failure::SwappedPart => "swapped part",
            Failure::MisplacedRegion => "misplaced region",
            Failure::LocalDrift => "local drift",
        }
    }

    /// The class of a pair from its landmark errors against the truth and the mirror.
    fn of(errors: &[f64], mirrored: &[f64]) -> Self {
        let n = errors.len().max(1) as f64;
        let nearer_mirror = errors.iter().zip(mirrored).filter(|(e, m)| **m + 0.05 < **e).count() as f64 / n;
        let far = errors.iter().zip(mirrored).filter(|(e, m)| **e > 0.25 && **m > 0.25).count() as f64 / n;
        if nearer_mirror >= 0.7 {
            Failure::LeftRightFlip
        } else if nearer_mirror >= 0.1 {
            Failure::SwappedPart
        } else if far >= 0.1 {
            Failure::MisplacedRegion
        } else {
            Failure::LocalDrift
        }
    }
}

/// One method's result on one pair.
#[derive(Debug, Clone, Serialize)]
struct PairResult {
    source: String,
    target: String,
    mean: f64,
    flipped: f64,
    /// Share of the landmarks nearer the mirrored truth than the truth.
    nearer_mirror: f64,
    /// The class of a failed pair (`None`: mean ≤ 0.1).
    failure: Option<Failure>,
    seconds: f64,
    confidence: Option<Confidence>,
    /// Relative errors of the functions carried through the map ([`KINDS`]).
    transfer: Option<[f64; 3]>,
    /// The refined hypothesis of lowest error and that error (`shells` only; the chosen one
    /// or another): below the threshold on a failed pair, the choice was wrong.
    best_hypothesis: Option<(String, f64)>,
    #[serde(skip)]
    errors: Vec<f64>,
}

/// A computed map as cached.
#[derive(Debug, Serialize, Deserialize)]
struct Cached {
    images: Vec<usize>,
    seconds: f64,
    confidence: Option<Confidence>,
    /// The final map of every refined hypothesis (`shells`).
    #[serde(default)]
    candidates: Vec<(String, Vec<usize>)>,
}

/// Entry point of `cargo xtask fig7`.
pub fn run(args: &ExperimentArgs) -> Result<()> {
    let Some(exp) = Experiment::start("fig7", args)? else { return Ok(()) };
    let config: Config = exp.config(args)?;
    for m in &config.methods {
        m.parse::<PointMapMethod>()?;
    }
    let mut selections = Vec::new();
    for d in &config.datasets {
        let pairs = select_pairs(&exp.data.join(&d.name), d)?;
        selections.push((d.clone(), pairs));
    }
    let pyfm_dir = match &config.pyfm {
        Some(p) => Some(run_pyfm(&exp, p, &selections)?),
        None => None,
    };
    let maps = map_cache(&config)?;
    let mut report = Vec::new();
    for (d, pairs) in &selections {
        report.push(run_dataset(&exp, &config, d, pairs, pyfm_dir.as_deref(), &maps)?);
    }
    let markdown = markdown(&exp, &config, &report);
    let json = json!({
        "config": config,
        "datasets": report.iter().map(|r| r.json(&config)).collect::<Vec<_>>(),
    });
    for r in &report {
        plot(&exp.out.join(format!("{}_{}.svg", config.page, r.label)), r, config.curve_max)?;
    }
    exp.write_as(&config.page, &markdown, &json)
}

/// Every `every`-th line of the dataset's pair list, at most `limit`.
fn select_pairs(dir: &Path, d: &DatasetConfig) -> Result<Vec<(String, String)>> {
    let path = dir.join(&d.pairs);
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

/// Whether `method` runs on dataset `d`.
fn runs(config: &Config, d: &DatasetConfig, method: &str) -> bool {
    match &d.methods {
        Some(list) => list.iter().any(|m| m == method),
        None => config.methods.iter().any(|m| m == method) || method == "paper" || method == "pyfm",
    }
}

/// The directory of the point-map cache: keyed by every crate's code and the spectrum size.
fn map_cache(config: &Config) -> Result<PathBuf> {
    let crates = workspace_root().join("crates");
    let mut scope: Vec<String> = std::fs::read_dir(&crates)
        .context("listing crates/")?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .map(|e| format!("crates/{}", e.file_name().to_string_lossy()))
        .collect();
    scope.sort();
    let scope: Vec<&str> = scope.iter().map(String::as_str).collect();
    cache_dir("fig7", &scope, &json!({ "k_spectrum": config.k_spectrum, "paper": config.paper }))
}

/// Runs `benches/python/fig7_pyfm.py` on every pair that runs pyFM and has no map yet;
/// returns the directory of the maps.
fn run_pyfm(
    exp: &Experiment,
    p: &PyfmConfig,
    selections: &[(DatasetConfig, Vec<(String, String)>)],
) -> Result<PathBuf> {
    let root = workspace_root();
    let dir = cache_dir(
        "fig7-pyfm",
        &["benches/python/fig7_pyfm.py", "benches/python/offmesh.py"],
        &json!({ "w_orient": p.w_orient }),
    )?;
    let mut text = String::new();
    let mut missing = 0;
    for (d, pairs) in selections {
        if d.methods.as_ref().is_some_and(|m| !m.iter().any(|x| x == "pyfm")) {
            continue;
        }
        for (a, b) in pairs {
            text.push_str(&format!("{}\t{a}\t{b}\n", d.name));
            let stem = dir.join(&d.name).join(format!("{a}__{b}"));
            if !(stem.with_extension("txt").is_file() && stem.with_extension("json").is_file()) {
                missing += 1;
            }
        }
    }
    if missing == 0 {
        return Ok(dir);
    }
    let venv = root.join("target").join("venv-fig7");
    let python = venv.join("bin").join("python");
    if !python.is_file() {
        exp.progress("creating target/venv-fig7 with pyfmaps");
        let ok = Command::new(&p.python).args(["-m", "venv"]).arg(&venv).status()?.success()
            && Command::new(&python)
                .args(["-m", "pip", "install", "-q", "numpy", "scipy", "pyfmaps"])
                .status()?
                .success();
        if !ok {
            bail!("could not create {} with pyfmaps (pip install numpy scipy pyfmaps)", venv.display());
        }
    }
    let list = dir.join("pairs.tsv");
    std::fs::write(&list, text).with_context(|| format!("writing {}", list.display()))?;
    exp.progress(&format!("pyFM on {missing} pairs"));
    let status = Command::new(&python)
        .arg(root.join("benches/python/fig7_pyfm.py"))
        .arg(&list)
        .arg(&exp.data)
        .arg(&dir)
        .arg(format!("--w-orient={}", p.w_orient))
        .env("OMP_NUM_THREADS", "1")
        .env("OPENBLAS_NUM_THREADS", "1")
        .env("MKL_NUM_THREADS", "1")
        .status()
        .context("running benches/python/fig7_pyfm.py")?;
    if !status.success() {
        bail!("benches/python/fig7_pyfm.py failed ({status})");
    }
    Ok(dir)
}

/// All methods on one dataset.
struct DatasetReport {
    label: String,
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

/// Summary numbers of one method on one dataset (all printed in the page).
#[derive(Debug, Clone, Serialize)]
struct Summary {
    mean: f64,
    flipped: f64,
    median: f64,
    failed: usize,
    seconds_per_pair: f64,
    /// Failed pairs per [`Failure`] class, in [`Failure::ALL`] order.
    failures: [usize; 4],
    /// Spearman rank correlation between the confidence and the error (`None`: fewer than 3 pairs).
    confidence_rank_correlation: Option<f64>,
    /// Pairs below the warning threshold, of them failed.
    flagged: usize,
    flagged_failed: usize,
    /// Failed pairs with a refined hypothesis below the threshold, and without (`None`: no
    /// hypotheses).
    failed_with_good_hypothesis: Option<[usize; 2]>,
}

impl DatasetReport {
    fn summary(&self, method: &str) -> Option<Summary> {
        let r = self.results.get(method)?;
        if r.is_empty() {
            return None;
        }
        let mut errors: Vec<f64> = r.iter().map(|p| p.mean).collect();
        errors.sort_by(f64::total_cmp);
        let mut failures = [0; 4];
        for p in r {
            if let Some(f) = p.failure {
                failures[Failure::ALL.iter().position(|x| *x == f).unwrap_or(3)] += 1;
            }
        }
        let with_confidence: Vec<(f64, f64)> =
            r.iter().filter_map(|p| p.confidence.map(|c| (c.value, p.mean))).collect();
        let threshold = modlat::pointmap::CONFIDENCE_WARNING;
        let flagged: Vec<&PairResult> =
            r.iter().filter(|p| p.confidence.is_some_and(|c| c.value < threshold)).collect();
        Some(Summary {
            mean: mean(&r.iter().map(|p| p.mean).collect::<Vec<_>>()),
            flipped: mean(&r.iter().map(|p| p.flipped).collect::<Vec<_>>()),
            median: errors[errors.len() / 2],
            failed: r.iter().filter(|p| p.mean > FAILED).count(),
            seconds_per_pair: mean(&r.iter().map(|p| p.seconds).collect::<Vec<_>>()),
            failures,
            confidence_rank_correlation: spearman(&with_confidence),
            flagged: flagged.len(),
            flagged_failed: flagged.iter().filter(|p| p.mean > FAILED).count(),
            failed_with_good_hypothesis: r.iter().any(|p| p.best_hypothesis.is_some()).then(|| {
                let good = r
                    .iter()
                    .filter(|p| p.mean > FAILED && p.best_hypothesis.as_ref().is_some_and(|b| b.1 <= FAILED))
                    .count();
                [good, r.iter().filter(|p| p.mean > FAILED).count() - good]
            }),
        })
    }

    /// Mean transfer error of kind `k` of a method (`LATENT` for the latent row).
    fn transfer_of(&self, method: &str, k: usize) -> Option<f64> {
        let v: Vec<f64> = if method == LATENT {
            self.latent.iter().map(|p| p.errors[k]).collect()
        } else {
            self.results.get(method)?.iter().filter_map(|p| p.transfer.map(|t| t[k])).collect()
        };
        if v.is_empty() { None } else { Some(mean(&v)) }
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

    fn json(&self, config: &Config) -> serde_json::Value {
        let methods: serde_json::Map<String, serde_json::Value> = self
            .results
            .iter()
            .map(|(m, r)| {
                (
                    m.clone(),
                    json!({
                        "summary": self.summary(m),
                        "curve": self.curve(m, config.curve_max),
                        "transfer": self.transfer_json(m),
                        "pairs": r,
                    }),
                )
            })
            .collect();
        json!({
            "dataset": self.label,
            "pairs": self.pairs,
            "preprocess_seconds_per_shape": self.preprocess_seconds,
            "methods": methods,
            "latent_transfer": { "mean": self.transfer_json(LATENT), "pairs": self.latent },
        })
    }
}

/// Spearman's rank correlation of `(x, y)` pairs (average ranks for ties); `None` for fewer than three.
fn spearman(pairs: &[(f64, f64)]) -> Option<f64> {
    if pairs.len() < 3 {
        return None;
    }
    let ranks = |v: Vec<f64>| -> Vec<f64> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        let mut r = vec![0.0; v.len()];
        let mut i = 0;
        while i < idx.len() {
            let mut j = i;
            while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
                j += 1;
            }
            let avg = (i + j) as f64 / 2.0;
            for &k in &idx[i..=j] {
                r[k] = avg;
            }
            i = j + 1;
        }
        r
    };
    let (rx, ry) = (ranks(pairs.iter().map(|p| p.0).collect()), ranks(pairs.iter().map(|p| p.1).collect()));
    let (mx, my) = (mean(&rx), mean(&ry));
    let cov: f64 = rx.iter().zip(&ry).map(|(a, b)| (a - mx) * (b - my)).sum();
    let (vx, vy): (f64, f64) = (rx.iter().map(|a| (a - mx).powi(2)).sum(), ry.iter().map(|b| (b - my).powi(2)).sum());
    (vx > 0.0 && vy > 0.0).then(|| cov / (vx * vy).sqrt())
}

fn run_dataset(
    exp: &Experiment,
    config: &Config,
    d: &DatasetConfig,
    pairs: &[(String, String)],
    pyfm_dir: Option<&Path>,
    cache: &Path,
) -> Result<DatasetReport> {
    let dir = exp.data.join(&d.name);
    let label = d.label();
    let mut names: Vec<String> = pairs.iter().flat_map(|(a, b)| [a.clone(), b.clone()]).collect();
    names.sort();
    names.dedup();
    exp.progress(&format!("{label}: {} pairs, {} shapes", pairs.len(), names.len()));
    let with_paper = config.paper.is_some() && runs(config, d, "paper");
    let with_transfer = d.methods.is_none();
    let first = Shape::load(dir.join(format!("{}.off", names[0])), config.k_spectrum)?;
    let resolve = |spec: &str| -> Result<ResolvedSpec> {
        let s: DescriptorSpec = spec.parse().with_context(|| format!("descriptor spec {spec:?}"))?;
        Ok(s.resolve(&first.input())?)
    };
    let paper_spec = config.paper.as_ref().filter(|_| with_paper).map(|p| resolve(&p.descriptors)).transpose()?;
    let latent_spec = config.latent.as_ref().filter(|_| with_transfer).map(|l| resolve(&l.descriptors)).transpose()?;
    let latent_method = config.latent.as_ref().map(|l| check(&l.method)).transpose()?;
    drop(first);
    let t_load = Instant::now();
    let loaded: Vec<Loaded> = names
        .par_iter()
        .map(|name| -> Result<Loaded> {
            let shape = Shape::load(dir.join(format!("{name}.off")), config.k_spectrum)?;
            let paper_desc = paper_spec
                .as_ref()
                .map(|spec| Ok::<_, anyhow::Error>(shape.descriptors(spec)?.normalized_min_max()?.values))
                .transpose()?;
            let corres = dir.join("corres");
            let landmarks = modlat_io::read_index_map(&corres.join(format!("{name}.vts")))?;
            let flipped = modlat_io::read_index_map(&corres.join(format!("{name}.sym.vts")))?;
            let n = shape.mesh().n_vertices();
            if let Some(v) = landmarks.iter().chain(&flipped).find(|&&v| v >= n) {
                bail!("{name}: landmark {v} beyond {n} vertices");
            }
            let funcs = config
                .transfer
                .as_ref()
                .filter(|_| with_transfer)
                .map(|tc| Functions::new(&shape, &landmarks, tc))
                .transpose()?;
            let latent = match (&config.latent, &latent_spec, &latent_method) {
                (Some(lc), Some(spec), Some(method)) => {
                    let train = shape.descriptors(spec)?.normalized_min_max()?.values;
                    Some(build_module(method, name, &lc.descriptors, train.as_ref())?.0)
                }
                _ => None,
            };
            Ok(Loaded { shape, paper_desc, landmarks, flipped, funcs, latent })
        })
        .collect::<Result<_>>()?;
    let preprocess_seconds = t_load.elapsed().as_secs_f64() * rayon::current_num_threads() as f64 / loaded.len() as f64;
    let by_name: HashMap<&str, &Loaded> = names.iter().map(String::as_str).zip(&loaded).collect();
    exp.progress(&format!("{label}: shapes loaded"));
    let methods: Vec<PointMapMethod> = config
        .methods
        .iter()
        .filter(|m| runs(config, d, m))
        .map(|m| m.parse::<PointMapMethod>())
        .collect::<Result<_, _>>()?;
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
                let context = || format!("{label} {s} -> {t}");
                let mut maps = Vec::new();
                for &m in &methods {
                    maps.push(cached_map(cache, &d.name, m, src, tgt).with_context(context)?);
                }
                if with_paper && let Some(paper) = &config.paper {
                    let t0 = Instant::now();
                    let map = paper_map(paper, src, tgt).with_context(context)?;
                    let seconds = t0.elapsed().as_secs_f64();
                    let c = confidence(&src.shape, &tgt.shape, &map)?;
                    maps.push(("paper".to_string(), map, seconds, Some(c), Vec::new()));
                }
                if let Some(dir) = pyfm_dir.filter(|_| runs(config, d, "pyfm")) {
                    maps.push(read_pyfm(dir, &d.name, s, t, src, tgt)?);
                }
                let latent = latent_transfer_errors(config, src, tgt).with_context(context)?;
                Ok((maps, latent))
            })
            .collect::<Result<_>>()?;
        let t0 = Instant::now();
        let distances = LandmarkDistances::new(&tgt.shape, &tgt.landmarks, &tgt.flipped)?;
        let scale = tgt.shape.mesh().total_area().sqrt();
        for ((s, t), (maps, latent)) in group.iter().zip(maps) {
            let src = by_name[s.as_str()];
            if let Some(e) = latent {
                latent_results.push(PairTransfer { source: s.clone(), target: t.clone(), errors: e });
            }
            for (method, map, seconds, confidence, candidates) in maps {
                // Per landmark, the distance from the image of source landmark k to target point k of `truth`.
                let errors_of = |images: &[usize], truth: &[usize]| -> Vec<f64> {
                    src.landmarks.iter().zip(truth).map(|(&a, &b)| distances.get(b, images[a]) / scale).collect()
                };
                let best_hypothesis = candidates
                    .iter()
                    .map(|(name, images)| (name.clone(), mean(&errors_of(images, &tgt.landmarks))))
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                let errors = errors_of(map.images(), &tgt.landmarks);
                let mirrored = errors_of(map.images(), &tgt.flipped);
                let mean_error = mean(&errors);
                let nearer_mirror = errors.iter().zip(&mirrored).filter(|(e, m)| **m + 0.05 < **e).count() as f64
                    / errors.len().max(1) as f64;
                let failure = (mean_error > FAILED).then(|| Failure::of(&errors, &mirrored));
                if !order.contains(&method) {
                    order.push(method.clone());
                }
                exp.progress(&format!(
                    "{label} {s} -> {t} {method}: {mean_error:.4}{}, {seconds:.2} s",
                    confidence.map_or(String::new(), |c| format!(" (confidence {:.2})", c.value))
                ));
                let transfer = map_transfer_errors(src, tgt, &map);
                results.entry(method).or_default().push(PairResult {
                    source: s.clone(),
                    target: t.clone(),
                    mean: mean_error,
                    flipped: mean(&mirrored),
                    nearer_mirror,
                    failure,
                    seconds,
                    confidence,
                    transfer,
                    best_hypothesis,
                    errors,
                });
            }
        }
        exp.progress(&format!("{label} target {target}: distances {:.1} s", t0.elapsed().as_secs_f64()));
    }
    let report =
        DatasetReport { label, order, pairs: pairs.len(), results, latent: latent_results, preprocess_seconds };
    if config.pictures {
        pictures(exp, &config.page, &report, &by_name, &cache.join(&d.name))?;
    }
    Ok(report)
}

/// A method's name, its map source → target, its seconds, its confidence and the final maps
/// of its refined hypotheses (`shells`; empty for the other methods).
type NamedMap = (String, PointMap, f64, Option<Confidence>, Vec<(String, Vec<usize>)>);

/// The façade's map of `method`, from the cache when this code computed it before.
fn cached_map(cache: &Path, dataset: &str, method: PointMapMethod, src: &Loaded, tgt: &Loaded) -> Result<NamedMap> {
    let path = cache.join(dataset).join(method.name()).join(format!("{}__{}.json", src.shape.name(), tgt.shape.name()));
    if let Ok(text) = std::fs::read_to_string(&path) {
        let c: Cached = serde_json::from_str(&text).with_context(|| format!("reading {}", path.display()))?;
        let map = PointMap::new(c.images, tgt.shape.n_vertices())?;
        return Ok((method.name().to_string(), map, c.seconds, c.confidence, c.candidates));
    }
    let mut options = PointMapOptions { method, ..Default::default() };
    options.matching.candidate_maps = true;
    let t0 = Instant::now();
    let result = point_map(&src.shape, &tgt.shape, &options)?;
    // The candidate maps are the experiment's, not the method's: their time is left out.
    let extra = result.report.as_ref().map_or(0.0, |r| r.candidate_seconds);
    let seconds = t0.elapsed().as_secs_f64() - extra;
    let confidence = Some(result.confidence);
    let candidates: Vec<(String, Vec<usize>)> = result
        .report
        .iter()
        .flat_map(|r| r.hypotheses.iter().filter_map(|h| h.map.clone().map(|m| (h.name.clone(), m))))
        .collect();
    let cached = Cached { images: result.map.images().to_vec(), seconds, confidence, candidates };
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    }
    modlat_io::write_bytes_atomic(&path, serde_json::to_string(&cached)?.as_bytes())?;
    Ok((method.name().to_string(), result.map, seconds, confidence, cached.candidates))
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

/// The paper's Fig 7 protocol (module docs): source → target.
fn paper_map(p: &PaperConfig, src: &Loaded, tgt: &Loaded) -> Result<PointMap> {
    let k = p.eigenfunctions;
    let spec = p.descriptors.as_str();
    let method = check(&p.method)?;
    let (Some(da), Some(db)) = (&src.paper_desc, &tgt.paper_desc) else { bail!("paper descriptors missing") };
    let (a, _) = build_module(&method, src.shape.name(), spec, da.as_ref())?;
    let (b, _) = build_module(&method, tgt.shape.name(), spec, db.as_ref())?;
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

/// pyFM's map of a pair (1-based target vertices, one per source vertex), its seconds and
/// its confidence (`modlat::pointmap::confidence`, so that every method is judged alike).
fn read_pyfm(dir: &Path, dataset: &str, s: &str, t: &str, src: &Loaded, tgt: &Loaded) -> Result<NamedMap> {
    let stem: PathBuf = dir.join(dataset).join(format!("{s}__{t}"));
    let (txt, js) = (stem.with_extension("txt"), stem.with_extension("json"));
    let images = modlat_io::read_index_map(&txt)?;
    if images.len() != src.shape.mesh().n_vertices() {
        bail!("{}: {} lines for {} source vertices", txt.display(), images.len(), src.shape.mesh().n_vertices());
    }
    let map = PointMap::new(images, tgt.shape.mesh().n_vertices()).with_context(|| txt.display().to_string())?;
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&js).with_context(|| format!("reading {}", js.display()))?)?;
    let Some(seconds) = timing["seconds"].as_f64() else { bail!("{}: no seconds", js.display()) };
    let c = confidence(&src.shape, &tgt.shape, &map)?;
    Ok(("pyfm".to_string(), map, seconds, Some(c), Vec::new()))
}

/// The default method's lowest, median and highest error pair of a dataset, each as one PNG:
/// the target by its coordinates, the source through the map, the source through the truth.
fn pictures(
    exp: &Experiment,
    page: &str,
    r: &DatasetReport,
    by_name: &HashMap<&str, &Loaded>,
    cache: &Path,
) -> Result<()> {
    let method = PointMapMethod::default().name();
    let Some(results) = r.results.get(method) else { return Ok(()) };
    let mut sorted: Vec<&PairResult> = results.iter().collect();
    sorted.sort_by(|a, b| a.mean.total_cmp(&b.mean));
    let picks = [("best", sorted[0]), ("median", sorted[sorted.len() / 2]), ("worst", sorted[sorted.len() - 1])];
    let size = 260;
    for (which, p) in picks {
        let (src, tgt) = (by_name[p.source.as_str()], by_name[p.target.as_str()]);
        let colours = modlat::pointmap::coordinate_colours(tgt.shape.mesh());
        let path = cache.join(method).join(format!("{}__{}.json", p.source, p.target));
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        let cached = serde_json::from_str::<Cached>(&text)?.images;
        // The truth: a source vertex takes the colour of the true image of its nearest landmark.
        let truth_of_landmark: HashMap<usize, usize> =
            src.landmarks.iter().zip(&tgt.landmarks).map(|(&a, &b)| (a, b)).collect();
        let nearest_landmark = modlat_fmap::nearest_rows(
            Mat::from_fn(src.shape.n_vertices(), 3, |i, k| src.shape.mesh().positions()[i][k]).as_ref(),
            Mat::from_fn(src.landmarks.len(), 3, |i, k| src.shape.mesh().positions()[src.landmarks[i]][k]).as_ref(),
        )?;
        let truth: Vec<[u8; 3]> =
            nearest_landmark.iter().map(|&l| colours[truth_of_landmark[&src.landmarks[l]]]).collect();
        let through: Vec<[u8; 3]> = cached.iter().map(|&j| colours[j]).collect();
        let face = |mesh: &modlat::mesh::TriMesh, c: &[[u8; 3]]| -> Vec<[u8; 3]> {
            mesh.faces()
                .iter()
                .map(|f| [0, 1, 2].map(|k| ((c[f[0]][k] as u32 + c[f[1]][k] as u32 + c[f[2]][k] as u32) / 3) as u8))
                .collect()
        };
        let (ft, fs, fg) =
            (face(tgt.shape.mesh(), &colours), face(src.shape.mesh(), &through), face(src.shape.mesh(), &truth));
        let panels = vec![
            crate::render::panel(tgt.shape.mesh(), &|f| ft[f], size),
            crate::render::panel(src.shape.mesh(), &|f| fs[f], size),
            crate::render::panel(src.shape.mesh(), &|f| fg[f], size),
        ];
        crate::render::write_panels(&exp.out.join(format!("{page}_{}_{which}.png", r.label)), &panels, size)?;
    }
    Ok(())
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
    let default = PointMapMethod::default().name();
    let mut md = String::new();
    let page = &config.page;
    let (title, command) = if page == "fig7" {
        (String::new(), String::new())
    } else {
        (format!(" ({page})"), format!(" --config xtask/config/{page}.toml"))
    };
    md.push_str(&format!("# Figure 7{title}: point-to-point maps, mean geodesic error\n\n"));
    let mut others = Vec::new();
    if let Some(p) = &config.paper {
        others.push(format!(
            "the paper's protocol (`paper`: modules on `{}`, the first eigenfunctions carried by `modlat::transfer`)",
            p.descriptors
        ));
    }
    if config.pyfm.is_some() {
        others.push(
            "pyFM (`pyfm`: `pyfmaps` with its orientation term, run by `benches/python/fig7_pyfm.py`)".to_string(),
        );
    }
    let except = if others.is_empty() { String::new() } else { format!(", except {}", others.join(" and ")) };
    md.push_str(&format!(
        "Generated by `cargo xtask fig7{}{command}` (config `xtask/config/{page}.toml`). Protocol in the module docs of \
         `xtask/src/fig7.rs` and in [experiments.md](../experiments.md). Error of a landmark: Dijkstra distance on \
         the target between its image and the true landmark, divided by √area of the target (Kim et al. 2011); \
         the mean over the landmarks of a pair, then over pairs; in brackets the same against the left-right \
         flipped truth (`.sym.vts`). Every method runs through `modlat::pointmap::point_map`, the function behind \
         `modlat pointmap` (`{default}` is its default){except}. A pair fails above {FAILED} mean error.\n\n",
        if exp.quick { " --quick" } else { "" },
    ));
    let table = |md: &mut String, title: &str, cell: &dyn Fn(&DatasetReport, &str) -> Option<String>| {
        md.push_str(title);
        md.push_str("\n\n| method |");
        for r in report {
            md.push_str(&format!(" {} ({} pairs) |", r.label, r.pairs));
        }
        md.push_str("\n|---|");
        md.push_str(&"---|".repeat(report.len()));
        md.push('\n');
        for &m in &methods {
            md.push_str(&format!("| {m} |"));
            for r in report {
                md.push_str(&format!(" {} |", cell(r, m).unwrap_or_else(|| "–".into())));
            }
            md.push('\n');
        }
        md.push('\n');
    };
    table(&mut md, "Mean error (against the mirrored truth), median, pairs above the failure threshold:", &|r, m| {
        r.summary(m).map(|s| format!("{:.4} ({:.3}), median {:.4}, {} failed", s.mean, s.flipped, s.median, s.failed))
    });
    table(
        &mut md,
        "Seconds per pair (the method alone, spectra excluded, pairs run two at a time on the two cores; pyFM: \
         its whole run on one core, eigensolve and descriptors included):",
        &|r, m| r.summary(m).map(|s| format!("{:.2}", s.seconds_per_pair)),
    );
    md.push_str(&format!(
        "Per shape, spectrum ({} eigenpairs) and the experiment's descriptors: {} s.\n\n",
        config.k_spectrum,
        report.iter().map(|r| format!("{:.2} ({})", r.preprocess_seconds, r.label)).collect::<Vec<_>>().join(", ")
    ));
    md.push_str(
        "## Failed pairs\n\nEvery pair above the threshold, classified from its landmark errors against the truth \
         and against the mirrored truth: **left–right flip** (at least 70 % of the landmarks nearer the mirror), \
         **swapped part** (at least 10 %), **misplaced region** (at least 10 % far from both), **local drift** (the \
         rest).\n\n",
    );
    table(&mut md, "Failed pairs by class (flip / swapped part / misplaced / drift):", &|r, m| {
        r.summary(m).map(|s| format!("{} / {} / {} / {}", s.failures[0], s.failures[1], s.failures[2], s.failures[3]))
    });
    for r in report {
        let Some(results) = r.results.get(default) else { continue };
        let failed: Vec<&PairResult> = results.iter().filter(|p| p.failure.is_some()).collect();
        if failed.is_empty() {
            md.push_str(&format!("`{default}` on {}: no pair fails.\n\n", r.label));
            continue;
        }
        md.push_str(&format!(
            "`{default}` on {}, the failed pairs (best refined hypothesis: the lowest error among the \
             hypotheses carried through the fine layers, the chosen one included):\n\n\
             | pair | error | class | confidence | best refined hypothesis |\n|---|---|---|---|---|\n",
            r.label
        ));
        for p in &failed {
            md.push_str(&format!(
                "| {} → {} | {:.4} | {} | {} | {} |\n",
                p.source,
                p.target,
                p.mean,
                p.failure.map_or("–", Failure::name),
                p.confidence.map_or("–".into(), |c| format!("{:.3}", c.value)),
                p.best_hypothesis.as_ref().map_or("–".into(), |(n, e)| format!("{e:.4} ({n})"))
            ));
        }
        md.push('\n');
        if let Some([good, bad]) = r.summary(default).and_then(|s| s.failed_with_good_hypothesis) {
            md.push_str(&format!(
                "In {good} of these {} pairs a refined hypothesis maps below the threshold: the choice between \
                 hypotheses failed. In the other {bad} every refined hypothesis fails: the hypotheses or the \
                 refinement failed.\n\n",
                failed.len()
            ));
        }
    }
    md.push_str(&format!(
        "## Confidence\n\nEvery map's confidence (`modlat::pointmap::confidence`: how well a rigid motion \
         and a smooth deformation of the source explain the map, and how much of the target it covers; no \
         ground truth, docs/method.md §11), \
         against its true error: Spearman's rank correlation over the evaluated pairs (negative: a higher \
         confidence goes with a lower error), and the pairs below the warning threshold `{}` with how many of \
         them failed.\n\n",
        modlat::pointmap::CONFIDENCE_WARNING
    ));
    table(&mut md, "Rank correlation; flagged pairs (of them failed):", &|r, m| {
        r.summary(m).map(|s| {
            format!(
                "{}; {} ({})",
                s.confidence_rank_correlation.map_or("–".into(), |c| format!("{c:.3}")),
                s.flagged,
                s.flagged_failed
            )
        })
    });
    if let Some(t) = &config.transfer {
        md.push_str(&transfer_table(config, t, report, &methods));
    }
    md.push_str("\nCumulative error curves (fraction of landmarks with error ≤ x, x up to ");
    md.push_str(&format!("{}):\n\n", config.curve_max));
    for r in report {
        md.push_str(&format!("![{}]({page}_{}.svg)\n", r.label, r.label));
    }
    if config.pictures {
        md.push_str(&format!(
            "\nThe lowest, median and highest error of `{default}` per dataset: the target coloured by its own \
             coordinates (red, green, blue along its principal axes), the source coloured through the map, and \
             the source coloured through the truth. A flip shows as swapped colours.\n\n"
        ));
        for r in report {
            for which in ["best", "median", "worst"] {
                md.push_str(&format!("![{} {which}]({page}_{}_{which}.png)\n", r.label, r.label));
            }
        }
    }
    md
}

/// The function-transfer table: methods × datasets × kinds.
fn transfer_table(config: &Config, t: &TransferConfig, report: &[DatasetReport], methods: &[&str]) -> String {
    let with: Vec<&DatasetReport> =
        report.iter().filter(|r| r.results.values().any(|v| v.iter().any(|p| p.transfer.is_some()))).collect();
    let mut md = format!(
        "\n## Function transfer\n\nFunctions on the target carried to the source through each method's map \
         (`g ∘ π`), against the same function built on the source through the ground truth; relative L²(M) error on \
         the source, mean over the functions and pairs. Bumps: `exp(−d²/2σ²)` of the Dijkstra distance to {} \
         landmarks (evenly spaced lines of the `.vts`), σ = {} √area; parts: indicators of their geodesic Voronoi \
         cells; coordinates: the target's x, y, z, scored at the source landmarks against the coordinates of the \
         true images (relative to their spread). {}\n\n| method |",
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
    for r in &with {
        for kind in KINDS {
            md.push_str(&format!(" {} {kind} |", r.label));
        }
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(with.len() * KINDS.len()));
    md.push('\n');
    let mut rows: Vec<&str> = methods.to_vec();
    if config.latent.is_some() {
        rows.push(LATENT);
    }
    for m in rows {
        md.push_str(&format!("| {m} |"));
        for r in &with {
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

fn plot(path: &Path, r: &DatasetReport, max: f64) -> Result<()> {
    let root = SVGBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("Fig. 7: {} ({} pairs), cumulative geodesic error", r.label, r.pairs), ("sans-serif", 20))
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
    use super::*;

    #[test]
    fn both_config_tables_parse() {
        crate::common::assert_config_tables_parse::<super::Config>("fig7");
        crate::common::assert_config_tables_parse::<super::Config>("fig7_refiners");
    }

    #[test]
    fn spearman_of_monotone_and_reversed_orders() {
        let up: Vec<(f64, f64)> = (0..6).map(|i| (i as f64, (i * i) as f64)).collect();
        assert!((spearman(&up).unwrap() - 1.0).abs() < 1e-12);
        let down: Vec<(f64, f64)> = (0..6).map(|i| (i as f64, -(i as f64).exp())).collect();
        assert!((spearman(&down).unwrap() + 1.0).abs() < 1e-12);
        assert!(spearman(&up[..2]).is_none());
        // Hand-computed: ranks x = 0 1 2 3, y = 0 2 1 3 → ρ = 1 − 6·2/(4·15) = 0.8.
        let swap = [(0.0, 0.0), (1.0, 2.0), (2.0, 1.0), (3.0, 3.0)];
        assert!((spearman(&swap).unwrap() - 0.8).abs() < 1e-12);
    }

    #[test]
    fn failures_are_classified_by_where_the_landmarks_land() {
        // Errors against the truth and against the mirror, per landmark.
        let flip = (vec![0.4; 10], vec![0.01; 10]);
        assert_eq!(Failure::of(&flip.0, &flip.1), Failure::LeftRightFlip);
        let mut e = vec![0.02; 10];
        let mut m = vec![0.4; 10];
        e[0] = 0.4;
        e[1] = 0.4;
        m[0] = 0.02;
        m[1] = 0.02;
        assert_eq!(Failure::of(&e, &m), Failure::SwappedPart);
        let mut far = vec![0.02; 10];
        far[0] = 0.5;
        far[1] = 0.5;
        assert_eq!(Failure::of(&far, &[0.5; 10]), Failure::MisplacedRegion);
        assert_eq!(Failure::of(&[0.12; 10], &[0.4; 10]), Failure::LocalDrift);
    }
}
