//! Table 1: self- and cross-errors of descriptor transport on TOSCA.
//!
//! For every configured pair (source pose → target pose) the same descriptor
//! pool (default `hks:50,wks:50,curv:50`, scales resolved once on the source)
//! is computed on both shapes and min-max normalised per shape. Two protocols:
//! *in-pool* (the paper's: test descriptors = training descriptors) and
//! *held-out* (every n-th column of each family withheld from training). Rows:
//! our method (SE, CE), classical functional maps (SE = basis projection
//! loss, CE), the ground-truth floor (best map on the same bases) and the
//! identity baseline (shared connectivity) or, for remeshed shapes, the
//! ground-truth point map itself (descriptor non-invariance).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use faer::Mat;
use modlat::{Method, MethodConfig, Transfer};
use modlat_descriptors::{DescriptorSpec, Descriptors, Split, holdout_every};
use modlat_dictionary::min_max_normalize;
use modlat_eval::{
    Correspondence, column_errors_percent, map_baseline_errors_percent, relative_errors_percent, transfer_errors,
};
use modlat_fmap::{FmapOptions, FmapTransfer, FunctionalMap, ground_truth_map, landmark_map, project, reconstruct};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::ExperimentArgs;
use crate::common::{Experiment, Shape, cell, columns, load_shapes, mean};
use crate::method::{MethodErrors, MethodInputs, method_errors, method_errors_on};
use crate::paper;

/// One source → target pair of a category.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Pair {
    category: String,
    source: String,
    target: String,
}

/// Parameters of the experiment (`xtask/config/table1.toml`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Config {
    /// Eigenpairs computed per shape (descriptors use all of them).
    k_spectrum: usize,
    /// Training descriptor pool.
    descriptors: String,
    /// Held-out protocol: every n-th column of each family is a test column.
    holdout_every: usize,
    /// Offset of the held-out columns within each family.
    holdout_offset: usize,
    /// Number of bump functions of the other-kind protocol (0: off).
    bumps: usize,
    /// Their diffusion time relative to the source area.
    bump_time: f64,
    /// Functional-map options (k = 60 by default).
    fmap: FmapOptions,
    /// Weight ν of a second functional map with descriptor commutativity (0: not run).
    #[serde(default)]
    fmap_commutativity: f64,
    /// Our method's options (the façade's [`MethodConfig`]: `module`, `solve`, `transport`).
    #[serde(default)]
    method: MethodConfig,
    /// Skip our method entirely (functional-map rows only).
    #[serde(default)]
    skip_ours: bool,
    /// Pairs of `tosca_hires` (identity ground truth).
    hires: Vec<Pair>,
    /// Pairs of `tosca_5k` (ground truth through `.vts` maps).
    tosca_5k: Vec<Pair>,
    /// Full → partial pairs of `shrec16_partial` (source under `null/`, target a
    /// `cuts_*` / `holes_*` shape; ground truth from `.baryc_gt`).
    #[serde(default)]
    partial: Vec<Pair>,
}

/// Errors (in %) of one pair.
#[derive(Debug, Clone, Default, Serialize)]
struct PairResult {
    dataset: String,
    category: String,
    source: String,
    target: String,
    n_source: usize,
    n_target: usize,
    n_train: usize,
    n_test: usize,
    /// Rows evaluated (all vertices, or landmarks).
    n_eval: usize,
    fmap_se_in_pool: f64,
    fmap_ce_in_pool: f64,
    fmap_se_held_out: f64,
    fmap_ce_held_out: f64,
    fmap_descriptor_residual: f64,
    /// Held-out CE of the functional map with descriptor commutativity.
    fmap_dc_ce_held_out: Option<f64>,
    floor_ce_in_pool: f64,
    floor_ce_held_out: f64,
    /// `‖Φ̃Φ̃ᵀM̃ f̃ − f̃‖ / ‖f‖` at the evaluation rows: no rank-k̃ output does better (in the M̃-norm).
    truncation_ce_in_pool: f64,
    truncation_ce_held_out: f64,
    /// Identity map (shared connectivity) or the ground-truth point map (remeshed).
    baseline_ce_in_pool: f64,
    baseline_ce_held_out: f64,
    ours_in_pool: Option<MethodErrors>,
    ours_held_out: Option<MethodErrors>,
    ours_error: Option<String>,
    /// Functions of another kind (heat-diffused vertex indicators) against the ground-truth map.
    other_kind: Option<OtherKind>,
    /// Held-out CE by descriptor family.
    held_out_by_family: Vec<FamilyErrors>,
    seconds: f64,
}

/// Cross-errors (in %) on functions of another kind than the descriptors: bumps
/// `(M + tL)⁻² M δ_v` around `n` source vertices, min-max normalised, compared with
/// their pull-back along the ground-truth map.
#[derive(Debug, Clone, Default, Serialize)]
struct OtherKind {
    n_functions: usize,
    /// Diffusion time, relative to the source area.
    relative_time: f64,
    ours: Option<f64>,
    ours_self: Option<f64>,
    fmaps: f64,
    /// The functional map with descriptor commutativity.
    fmaps_dc: Option<f64>,
    floor: f64,
    /// FMaps and ours against the left-right *symmetric* ground truth (hires pairs with a `.sym` file).
    fmaps_vs_symmetric: Option<f64>,
    ours_vs_symmetric: Option<f64>,
}

/// Held-out cross-errors (in %) of one descriptor family.
#[derive(Debug, Clone, Default, Serialize)]
struct FamilyErrors {
    family: String,
    n_test: usize,
    ours: Option<f64>,
    fmaps: f64,
    truncation: f64,
    baseline: f64,
}

/// Entry point of `cargo xtask table1`.
pub fn run(args: &ExperimentArgs) -> Result<()> {
    let Some(exp) = Experiment::start("table1", args)? else { return Ok(()) };
    let config: Config = exp.config(args)?;
    let mut results = Vec::new();
    let off = |dir: &std::path::Path, name: &str| dir.join(format!("{name}.off"));
    for pair in &config.hires {
        let dir = exp.data.join("tosca_hires");
        let paths = [off(&dir, &pair.source), off(&dir, &pair.target)];
        results.push(run_pair(&exp, &config, "tosca_hires", paths, pair, Truth::Identity)?);
    }
    for pair in &config.tosca_5k {
        let dir = exp.data.join("tosca_5k");
        let corres = dir.join("corres");
        let a = modlat_io::read_index_map(&corres.join(format!("{}.vts", pair.source)))?;
        let b = modlat_io::read_index_map(&corres.join(format!("{}.vts", pair.target)))?;
        if a.len() != b.len() {
            bail!("{} and {} have {} and {} landmarks", pair.source, pair.target, a.len(), b.len());
        }
        let paths = [off(&dir, &pair.source), off(&dir, &pair.target)];
        results.push(run_pair(&exp, &config, "tosca_5k", paths, pair, Truth::Landmarks(a, b))?);
    }
    for pair in &config.partial {
        // source = a full shape under null/, target = a partial shape `<kind>_<cat>_shape_<i>`.
        let root = exp.data.join("shrec16_partial");
        let kind = pair.target.split('_').next().unwrap_or_default();
        let (tdir, sdir) = (root.join(kind), root.join("null"));
        let gt = modlat_io::read_barycentric_gt(&tdir.join(format!("{}.baryc_gt", pair.target)))?;
        let paths = [off(&sdir, &pair.source), off(&tdir, &pair.target)];
        results.push(run_pair(&exp, &config, "shrec16_partial", paths, pair, Truth::Barycentric(gt))?);
    }
    let markdown = render(&config, &results, exp.quick);
    let json = json!({ "experiment": "table1", "quick": exp.quick, "config": config, "results": results,
        "paper": crate::paper::TABLE1, "seconds": exp.elapsed() });
    exp.write(&markdown, &json)
}

/// The ground-truth correspondence of a pair.
enum Truth {
    /// Shared connectivity: vertex i ↔ vertex i.
    Identity,
    /// Landmark pairs `a[l]` (source) ↔ `b[l]` (target), 0-based.
    Landmarks(Vec<usize>, Vec<usize>),
    /// Per target vertex, a source triangle and barycentric weights (SHREC'16); the
    /// corner of largest weight is the match.
    Barycentric(Vec<(usize, [f64; 3])>),
}

/// What every protocol of a pair reads: both shapes, their normalised
/// descriptors, the held-out split and the ground truth.
struct PairData<'a> {
    src: &'a Shape,
    tgt: &'a Shape,
    /// Normalised descriptors of the pool on the source and the target.
    f: Descriptors,
    ft: Descriptors,
    split: Split,
    /// Every column of the pool (the in-pool protocol).
    all: Vec<usize>,
    /// The evaluation pairs (all vertices, landmarks, or partial-shape vertices).
    map: Correspondence,
    /// Whether the truth is the identity (shared connectivity).
    identity: bool,
}

impl PairData<'_> {
    /// Columns `cols` of the source pool.
    fn source(&self, cols: &[usize]) -> Mat<f64> {
        columns(self.f.values.as_ref(), cols)
    }

    /// Columns `cols` of the target pool.
    fn target(&self, cols: &[usize]) -> Mat<f64> {
        columns(self.ft.values.as_ref(), cols)
    }

    /// Per-column CE of `transfer` on columns `cols` of the pool.
    fn transfer_columns(&self, transfer: &dyn Transfer, cols: &[usize]) -> Result<Vec<f64>> {
        Ok(transfer_errors(transfer, self.source(cols).as_ref(), self.target(cols).as_ref(), &self.map)?.errors)
    }

    /// Mean CE of `transfer` on columns `cols` of the pool.
    fn transfer_mean(&self, transfer: &dyn Transfer, cols: &[usize]) -> Result<f64> {
        Ok(mean(&self.transfer_columns(transfer, cols)?))
    }
}

/// The evaluation pairs of a ground truth, checked against both shapes.
fn correspondence(src: &Shape, tgt: &Shape, truth: Truth) -> Result<Correspondence> {
    let (ns, nt) = (src.mesh().n_vertices(), tgt.mesh().n_vertices());
    let map = match truth {
        Truth::Landmarks(a, b) => Correspondence::from_index_lists(&a, &b, ns, nt),
        Truth::Identity => {
            if ns != nt {
                bail!("{} and {} do not share connectivity", src.name(), tgt.name());
            }
            Ok(Correspondence::identity(ns))
        }
        Truth::Barycentric(rows) => {
            if rows.len() != nt {
                bail!("{} ground-truth rows for {nt} vertices of {}", rows.len(), tgt.name());
            }
            let faces = src.mesh().faces();
            let a = rows
                .iter()
                .map(|(t, w)| {
                    let face = faces.get(*t).with_context(|| format!("triangle {t} of {} out of range", src.name()))?;
                    let corner = (0..3).fold(0, |best, c| if w[c] > w[best] { c } else { best });
                    Ok(face[corner])
                })
                .collect::<Result<Vec<usize>>>()?;
            Correspondence::from_index_lists(&a, &(0..nt).collect::<Vec<_>>(), ns, nt)
        }
    };
    map.with_context(|| format!("ground truth {} -> {}", src.name(), tgt.name()))
}

/// One pair: load both shapes and the pool, then the protocols in turn —
/// functional maps with their floors ([`fmap_rows`]), ours ([`ours_rows`]),
/// functions of another kind ([`other_kind`]) and the held-out errors by
/// family ([`by_family`]).
fn run_pair(
    exp: &Experiment,
    config: &Config,
    dataset: &str,
    paths: [PathBuf; 2],
    pair: &Pair,
    truth: Truth,
) -> Result<PairResult> {
    let t0 = std::time::Instant::now();
    let shapes = load_shapes(exp, &paths, config.k_spectrum)?;
    let (src, tgt) = (&shapes[0], &shapes[1]);
    let spec: DescriptorSpec = config.descriptors.parse().with_context(|| format!("spec {:?}", config.descriptors))?;
    let resolved = spec.resolve(&src.input())?;
    let (f, ft) =
        (src.descriptors(&resolved)?.normalized_min_max()?, tgt.descriptors(&resolved)?.normalized_min_max()?);
    let split = holdout_every(&f.columns, config.holdout_every, config.holdout_offset)?;
    exp.progress(&format!(
        "{dataset} {} -> {}: {} descriptors ({} train, {} held out)",
        src.name(),
        tgt.name(),
        f.len(),
        split.train.len(),
        split.test.len()
    ));
    let identity = matches!(truth, Truth::Identity);
    let map = correspondence(src, tgt, truth)?;
    let all: Vec<usize> = (0..f.len()).collect();
    let data = PairData { src, tgt, f, ft, split, all, map, identity };
    let mut r = PairResult {
        dataset: dataset.to_string(),
        category: pair.category.clone(),
        source: src.name().to_string(),
        target: tgt.name().to_string(),
        n_source: src.mesh().n_vertices(),
        n_target: tgt.mesh().n_vertices(),
        n_train: data.split.train.len(),
        n_test: data.split.test.len(),
        n_eval: data.map.pairs().len(),
        ..PairResult::default()
    };
    let maps = fmap_rows(config, &data, &mut r)?;
    exp.progress(&format!(
        "  fmaps CE in-pool {:.2}% held-out {:.2}%, gt-map floor {:.2}%, truncation {:.2}%, baseline {:.2}%",
        r.fmap_ce_in_pool, r.fmap_ce_held_out, r.floor_ce_held_out, r.truncation_ce_held_out, r.baseline_ce_held_out
    ));
    let method = if config.skip_ours { None } else { Some(crate::method::check(&config.method)?) };
    ours_rows(exp, method.as_ref(), &data, &mut r);
    if config.bumps > 0 {
        r.other_kind = Some(other_kind(exp, config, method.as_ref(), &data, &maps, &pair.category)?);
    }
    r.held_out_by_family = by_family(config, &data, &maps, r.ours_held_out.as_ref())?;
    r.seconds = t0.elapsed().as_secs_f64();
    Ok(r)
}

/// The functional maps of a pair: fitted on every column, on the training
/// columns, with descriptor commutativity, and the ground-truth floor.
struct Maps {
    all: FunctionalMap,
    train: FunctionalMap,
    /// With descriptor commutativity (on all columns, on the training columns).
    dc: Option<(FunctionalMap, FunctionalMap)>,
    floor: FunctionalMap,
}

/// Target descriptors projected on the target basis: the truncation floor
/// (no rank-k̃ output does better), per column of `cols`.
fn truncation_columns(config: &Config, data: &PairData<'_>, cols: &[usize]) -> Result<Vec<f64>> {
    let y = data.target(cols);
    let spectrum = &data.tgt.spectrum();
    let back = reconstruct(spectrum, project(spectrum, config.fmap.k_target, y.as_ref())?.as_ref())?;
    Ok(relative_errors_percent(back.as_ref(), y.as_ref(), data.source(cols).as_ref(), &data.map)?)
}

/// Baseline: the identity (shared connectivity) / the true point map at the
/// landmarks, per column of `cols`.
fn baseline_columns(data: &PairData<'_>, cols: &[usize]) -> Result<Vec<f64>> {
    Ok(map_baseline_errors_percent(data.source(cols).as_ref(), data.target(cols).as_ref(), &data.map)?)
}

/// The functional-map rows (SE = basis projection loss, CE), the floor, the
/// truncation and the baseline, both protocols.
fn fmap_rows(config: &Config, data: &PairData<'_>, r: &mut PairResult) -> Result<Maps> {
    let (src, tgt) = (&data.src.spectrum(), &data.tgt.spectrum());
    let fm = &config.fmap;
    let k = fm.k_source;
    let fit = |cols: &[usize], options: &FmapOptions| {
        FunctionalMap::fit(src, tgt, data.source(cols).as_ref(), data.target(cols).as_ref(), options)
    };
    let (all, report) = fit(&data.all, fm)?;
    let (train, _) = fit(&data.split.train, fm)?;
    let dc_options = FmapOptions { commutativity_weight: config.fmap_commutativity, ..*fm };
    let dc = if config.fmap_commutativity > 0.0 {
        Some((fit(&data.all, &dc_options)?.0, fit(&data.split.train, &dc_options)?.0))
    } else {
        None
    };
    // The floor: the best map on the same bases, from the true correspondence.
    let floor = if data.identity {
        let src_idx: Vec<usize> = data.map.pairs().iter().map(|p| p.0).collect();
        ground_truth_map(src, tgt, k, fm.k_target, &src_idx)?
    } else {
        let (a, b): (Vec<usize>, Vec<usize>) = data.map.pairs().iter().copied().unzip();
        landmark_map(src, tgt, k, fm.k_target, &a, &b)?
    };
    let projection_loss = |cols: &[usize]| -> Result<f64> {
        let x = data.source(cols);
        let back = reconstruct(src, project(src, k, x.as_ref())?.as_ref())?;
        Ok(mean(&column_errors_percent(back.as_ref(), x.as_ref(), x.as_ref())?))
    };
    fn seam<'m>(m: &'m FunctionalMap, data: &'m PairData<'_>) -> FmapTransfer<'m> {
        FmapTransfer::new(m, data.src.spectrum(), data.tgt.spectrum())
    }
    let (all_cols, test) = (&data.all, &data.split.test);
    r.fmap_se_in_pool = projection_loss(all_cols)?;
    r.fmap_ce_in_pool = data.transfer_mean(&seam(&all, data), all_cols)?;
    r.fmap_se_held_out = projection_loss(test)?;
    r.fmap_ce_held_out = data.transfer_mean(&seam(&train, data), test)?;
    r.fmap_descriptor_residual = report.descriptor_residual;
    r.fmap_dc_ce_held_out = match &dc {
        Some((_, train)) => Some(data.transfer_mean(&seam(train, data), test)?),
        None => None,
    };
    r.floor_ce_in_pool = data.transfer_mean(&seam(&floor, data), all_cols)?;
    r.floor_ce_held_out = data.transfer_mean(&seam(&floor, data), test)?;
    r.truncation_ce_in_pool = mean(&truncation_columns(config, data, all_cols)?);
    r.truncation_ce_held_out = mean(&truncation_columns(config, data, test)?);
    r.baseline_ce_in_pool = mean(&baseline_columns(data, all_cols)?);
    r.baseline_ce_held_out = mean(&baseline_columns(data, test)?);
    Ok(Maps { all, train, dc, floor })
}

/// Our method's rows, in-pool then held-out (a failure is recorded, not fatal).
fn ours_rows(exp: &Experiment, method: Option<&Method>, data: &PairData<'_>, r: &mut PairResult) {
    let inputs = method_inputs(data);
    match method {
        None => r.ours_error = Some("skipped by the config (skip_ours)".into()),
        Some(method) => match method_errors(method, &inputs, &data.all, &data.all) {
            Ok(e) => r.ours_in_pool = Some(e),
            Err(e) => r.ours_error = Some(format!("{e:#}")),
        },
    }
    if let (Some(method), None) = (method, &r.ours_error) {
        match method_errors(method, &inputs, &data.split.train, &data.split.test) {
            Ok(e) => r.ours_held_out = Some(e),
            Err(e) => r.ours_error = Some(format!("{e:#}")),
        }
    }
    match (&r.ours_in_pool, &r.ours_held_out, &r.ours_error) {
        (Some(a), Some(b), _) => {
            exp.progress(&format!("  ours SE/CE in-pool {:.3}/{:.3}%, held-out {:.3}/{:.3}%", a.se, a.ce, b.se, b.ce))
        }
        (_, _, Some(e)) => exp.progress(&format!("  ours: not run ({e})")),
        _ => {}
    }
}

fn method_inputs<'a>(data: &'a PairData<'a>) -> MethodInputs<'a> {
    MethodInputs {
        src: data.src,
        tgt: data.tgt,
        f: data.f.values.as_ref(),
        ft: data.ft.values.as_ref(),
        map: &data.map,
    }
}

/// Functions of another kind (heat-diffused vertex indicators), against the ground-truth map.
fn other_kind(
    exp: &Experiment,
    config: &Config,
    method: Option<&Method>,
    data: &PairData<'_>,
    maps: &Maps,
    category: &str,
) -> Result<OtherKind> {
    let (src, tgt) = (data.src, data.tgt);
    let pairs = data.map.pairs();
    let n_eval = pairs.len();
    let centers: Vec<usize> =
        (0..config.bumps).map(|j| (j * n_eval) / config.bumps + n_eval / (2 * config.bumps)).collect();
    let n_src = src.mesh().n_vertices();
    let delta = Mat::from_fn(n_src, centers.len(), |i, j| if i == pairs[centers[j]].0 { 1.0 } else { 0.0 });
    let t = config.bump_time * src.spectrum().mass.total_area();
    let once = src.operators().heat.diffuse(delta.as_ref(), t)?;
    let g = min_max_normalize(src.operators().heat.diffuse(once.as_ref(), t)?.as_ref()).context("the bumps")?;
    // Truth on the target: g pulled back along the correspondence (defined at the evaluation rows).
    let mut truth = Mat::<f64>::zeros(tgt.mesh().n_vertices(), g.ncols());
    for &(a, b) in pairs {
        for j in 0..g.ncols() {
            truth[(b, j)] = g[(a, j)];
        }
    }
    let (ss, ts) = (&src.spectrum(), &tgt.spectrum());
    let score = |transfer: &dyn Transfer| -> Result<f64> {
        Ok(mean(&transfer_errors(transfer, g.as_ref(), truth.as_ref(), &data.map)?.errors))
    };
    let fmaps = score(&FmapTransfer::new(&maps.all, ss, ts))?;
    let fmaps_dc = match &maps.dc {
        Some((all_map, _)) => Some(score(&FmapTransfer::new(all_map, ss, ts))?),
        None => None,
    };
    // The mirror-image truth: target vertex j matches source vertex sym(j) (hires only).
    let sym_path = exp.data.join("tosca_hires").join("symmetry").join(format!("{category}.sym"));
    let sym = if data.identity && sym_path.is_file() {
        let m = modlat_io::read_index_map(&sym_path)?;
        (m.len() == tgt.mesh().n_vertices() && m.iter().all(|&i| i < n_src)).then_some(m)
    } else {
        None
    };
    let sym_truth = sym.as_ref().map(|m| Mat::from_fn(m.len(), g.ncols(), |j, c| g[(m[j], c)]));
    let fmaps_vs_symmetric = sym_truth.as_ref().and_then(|t| {
        let every = Correspondence::identity(n_src);
        transfer_errors(&FmapTransfer::new(&maps.all, ss, ts), g.as_ref(), t.as_ref(), &every)
            .ok()
            .map(|e| mean(&e.errors))
    });
    let floor = score(&FmapTransfer::new(&maps.floor, ss, ts))?;
    let mut ours_vs_symmetric = None;
    let (ours, ours_self) = match method {
        None => (None, None),
        Some(method) => {
            let inputs = method_inputs(data);
            if let Some(t) = &sym_truth {
                ours_vs_symmetric =
                    method_errors_on(method, &inputs, &data.all, g.as_ref(), t.as_ref()).ok().map(|e| e.ce);
            }
            match method_errors_on(method, &inputs, &data.all, g.as_ref(), truth.as_ref()) {
                Ok(e) => (Some(e.ce), Some(e.se)),
                Err(e) => {
                    exp.progress(&format!("  ours on bumps failed: {e:#}"));
                    (None, None)
                }
            }
        }
    };
    exp.progress(&format!(
        "  bumps: ours CE {} (SE {}), fmaps {fmaps:.2}%, floor {floor:.2}%",
        cell(ours),
        cell(ours_self)
    ));
    Ok(OtherKind {
        n_functions: g.ncols(),
        relative_time: config.bump_time,
        ours,
        ours_self,
        fmaps,
        fmaps_dc,
        floor,
        fmaps_vs_symmetric,
        ours_vs_symmetric,
    })
}

/// Held-out errors by descriptor family.
fn by_family(
    config: &Config,
    data: &PairData<'_>,
    maps: &Maps,
    ours: Option<&MethodErrors>,
) -> Result<Vec<FamilyErrors>> {
    let test = &data.split.test;
    let fmap_cols =
        data.transfer_columns(&FmapTransfer::new(&maps.train, data.src.spectrum(), data.tgt.spectrum()), test)?;
    let trunc_cols = truncation_columns(config, data, test)?;
    let base_cols = baseline_columns(data, test)?;
    let mut families: Vec<String> = test.iter().map(|&c| data.f.columns[c].family.clone()).collect();
    families.dedup();
    Ok(families
        .into_iter()
        .map(|family| {
            let at: Vec<usize> = (0..test.len()).filter(|&i| data.f.columns[test[i]].family == family).collect();
            let pick = |v: &[f64]| mean(&at.iter().map(|&i| v[i]).collect::<Vec<_>>());
            FamilyErrors {
                family,
                n_test: at.len(),
                ours: ours.map(|e| pick(&e.ce_columns)),
                fmaps: pick(&fmap_cols),
                truncation: pick(&trunc_cols),
                baseline: pick(&base_cols),
            }
        })
        .collect())
}

fn render(config: &Config, results: &[PairResult], quick: bool) -> String {
    let mut md = String::new();
    md.push_str("# Table 1: descriptor transport errors on TOSCA (%)\n\n");
    md.push_str("Generated by `cargo xtask table1");
    md.push_str(if quick { " --quick`" } else { "`" });
    md.push_str(&format!(
        "; protocol in docs/experiments.md. Training pool `{}` (scales resolved on the source, min-max normalised \
         per shape); held-out = every {}th column of each family (offset {}); functional maps on k = {} \
         eigenfunctions, Laplacian weight μ = {}, descriptor-commutativity variant ν = {}.\n\n",
        config.descriptors,
        config.holdout_every,
        config.holdout_offset,
        config.fmap.k_source,
        config.fmap.laplacian_weight,
        config.fmap_commutativity
    ));
    for group in results.chunk_by(|a, b| a.dataset == b.dataset) {
        if let Some(first) = group.first() {
            md.push_str(&format!("\n### {}\n\n", first.dataset));
        }
        main_table(&mut md, group);
    }
    md.push_str("\nColumns: `hires` pairs share connectivity (identity ground truth, errors over all vertices, baseline = \
        identity map); `5k` pairs are remeshed independently (errors over the 5000 `.vts` landmarks, C_gt = least-squares \
        map from the landmarks, baseline = the ground-truth point map itself, i.e. how much the descriptors change between \
        the two shapes); `partial` pairs go from a full SHREC'16 shape to a cut / holed version of it (errors over \
        every partial-shape vertex, matched to the largest-weight corner of its `.baryc_gt` triangle). Paper rows are the paper's Table 1 for the category.\n");
    let failures: Vec<String> = results
        .iter()
        .filter_map(|r| r.ours_error.as_ref().map(|e| format!("- {} → {}: {e}", r.source, r.target)))
        .collect();
    if !failures.is_empty() {
        md.push_str("\nOur method did not run on:\n");
        md.push_str(&failures.join("\n"));
        md.push('\n');
    }
    md.push_str("\n## Held-out cross-error by descriptor family (%)\n\n");
    md.push_str("| pair | family | test columns | ours | FMaps | truncation | identity / gt point map |\n|---|---|---|---|---|---|---|\n");
    for r in results {
        for fe in &r.held_out_by_family {
            md.push_str(&format!(
                "| {} {}→{} | {} | {} | {} | {} | {} | {} |\n",
                short(&r.dataset),
                r.source,
                r.target,
                fe.family,
                fe.n_test,
                cell(fe.ours),
                cell(Some(fe.fmaps)),
                cell(Some(fe.truncation)),
                cell(Some(fe.baseline))
            ));
        }
    }
    let timing: Vec<String> =
        results.iter().map(|r| format!("{} → {} {:.1} s", r.source, r.target, r.seconds)).collect();
    md.push_str(&format!(
        "\nWall time per pair (load, spectra k = {}, descriptors, all rows): {}.\n",
        config.k_spectrum,
        timing.join(", ")
    ));
    md
}

/// The main rows of Table 1 for one group of pairs (one dataset).
fn main_table(md: &mut String, results: &[PairResult]) {
    let header: Vec<String> =
        results.iter().map(|r| format!("{} {}→{}", short(&r.dataset), r.source, r.target)).collect();
    md.push_str(&format!("| row | {} |\n|---|{}\n", header.join(" | "), "---|".repeat(results.len())));
    let line = |name: &str, f: &dyn Fn(&PairResult) -> Option<f64>| {
        let cells: Vec<String> = results.iter().map(|r| cell(f(r))).collect();
        format!("| {name} | {} |\n", cells.join(" | "))
    };
    let paper = |f: fn(&paper::Table1Column) -> f64| move |r: &PairResult| paper::table1(&r.category).map(f);
    md.push_str(&line("SE, ours, in-pool", &|r| r.ours_in_pool.as_ref().map(|e| e.se)));
    md.push_str(&line("SE, ours, held-out", &|r| r.ours_held_out.as_ref().map(|e| e.se)));
    md.push_str(&line("dictionary loss of the test descriptors, held-out", &|r| {
        r.ours_held_out.as_ref().map(|e| e.dictionary_loss)
    }));
    md.push_str(&line("SE, ours (paper)", &paper(|c| c.se_ours)));
    md.push_str(&line("SE, FMaps (projection loss), in-pool", &|r| Some(r.fmap_se_in_pool)));
    md.push_str(&line("SE, FMaps (projection loss), held-out", &|r| Some(r.fmap_se_held_out)));
    md.push_str(&line("SE, FMaps (paper)", &paper(|c| c.se_fmaps)));
    md.push_str(&line("CE, ours, in-pool", &|r| r.ours_in_pool.as_ref().map(|e| e.ce)));
    md.push_str(&line("CE, ours, held-out", &|r| r.ours_held_out.as_ref().map(|e| e.ce)));
    md.push_str(&line("CE, ours (paper)", &paper(|c| c.ce_ours)));
    md.push_str(&line("CE, FMaps, in-pool", &|r| Some(r.fmap_ce_in_pool)));
    md.push_str(&line("CE, FMaps, held-out", &|r| Some(r.fmap_ce_held_out)));
    md.push_str(&line("CE, FMaps + descriptor commutativity, held-out", &|r| r.fmap_dc_ce_held_out));
    md.push_str(&line("CE, FMaps (paper)", &paper(|c| c.ce_fmaps)));
    md.push_str(&line("CE, downsampled → full (paper; not run)", &paper(|c| c.ce_scaled)));
    md.push_str(&line("CE, full → partial (paper; not run)", &|r| {
        paper::table1(&r.category).and_then(|c| c.ce_partial)
    }));
    md.push_str(&line("CE, ground-truth fmap C_gt (floor for Π f), in-pool", &|r| Some(r.floor_ce_in_pool)));
    md.push_str(&line("CE, ground-truth fmap C_gt, held-out", &|r| Some(r.floor_ce_held_out)));
    md.push_str(&line("CE, truncation floor (target projection), in-pool", &|r| Some(r.truncation_ce_in_pool)));
    md.push_str(&line("CE, truncation, held-out", &|r| Some(r.truncation_ce_held_out)));
    md.push_str(&line("CE, identity / gt point map, in-pool", &|r| Some(r.baseline_ce_in_pool)));
    md.push_str(&line("CE, identity / gt point map, held-out", &|r| Some(r.baseline_ce_held_out)));
    md.push_str(&line("other kind (bumps): CE ours", &|r| r.other_kind.as_ref().and_then(|o| o.ours)));
    md.push_str(&line("other kind (bumps): SE ours", &|r| r.other_kind.as_ref().and_then(|o| o.ours_self)));
    md.push_str(&line("other kind (bumps): CE FMaps", &|r| r.other_kind.as_ref().map(|o| o.fmaps)));
    md.push_str(&line("other kind (bumps): CE FMaps + descriptor commutativity", &|r| {
        r.other_kind.as_ref().and_then(|o| o.fmaps_dc)
    }));
    md.push_str(&line("other kind (bumps): CE C_gt (floor)", &|r| r.other_kind.as_ref().map(|o| o.floor)));
    md.push_str(&line("other kind (bumps): CE FMaps vs the mirror map", &|r| {
        r.other_kind.as_ref().and_then(|o| o.fmaps_vs_symmetric)
    }));
    md.push_str(&line("other kind (bumps): CE ours vs the mirror map", &|r| {
        r.other_kind.as_ref().and_then(|o| o.ours_vs_symmetric)
    }));
}

/// Short dataset label of a table column.
fn short(dataset: &str) -> &str {
    match dataset {
        "tosca_hires" => "hires",
        "tosca_5k" => "5k",
        "shrec16_partial" => "partial",
        other => other,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn both_config_tables_parse() {
        crate::common::assert_config_tables_parse::<super::Config>("table1");
    }
}
