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
use faer::MatRef;
use modlat_descriptors::{DescriptorSpec, holdout_every};
use modlat_fmap::{FmapOptions, FunctionalMap, ground_truth_map, landmark_map, project, reconstruct};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::ExperimentArgs;
use crate::common::{Experiment, cell, columns, load_shapes, mean, mean_relative_error, relative_errors, rows};
use crate::method::{MethodConfig, MethodErrors, MethodInputs, method_errors, method_errors_on};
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
    /// Our method's options.
    method: MethodConfig,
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
        "seconds": exp.elapsed() });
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
    let (f, ft) = (src.descriptors(&resolved)?, tgt.descriptors(&resolved)?);
    let split = holdout_every(&f.columns, config.holdout_every, config.holdout_offset)?;
    exp.progress(&format!(
        "{dataset} {} -> {}: {} descriptors ({} train, {} held out)",
        src.name,
        tgt.name,
        f.len(),
        split.train.len(),
        split.test.len()
    ));
    let all: Vec<usize> = (0..f.len()).collect();
    let identity = matches!(truth, Truth::Identity);
    let (src_idx, tgt_idx): (Vec<usize>, Vec<usize>) = match truth {
        Truth::Landmarks(a, b) => (a, b),
        Truth::Identity => {
            if src.mesh.n_vertices() != tgt.mesh.n_vertices() {
                bail!("{} and {} do not share connectivity", src.name, tgt.name);
            }
            ((0..src.mesh.n_vertices()).collect(), (0..tgt.mesh.n_vertices()).collect())
        }
        Truth::Barycentric(rows) => {
            if rows.len() != tgt.mesh.n_vertices() {
                bail!("{} ground-truth rows for {} vertices of {}", rows.len(), tgt.mesh.n_vertices(), tgt.name);
            }
            let faces = src.mesh.faces();
            let a = rows
                .iter()
                .map(|(t, w)| {
                    let face = faces.get(*t).with_context(|| format!("triangle {t} of {} out of range", src.name))?;
                    let corner = (0..3).fold(0, |best, c| if w[c] > w[best] { c } else { best });
                    Ok(face[corner])
                })
                .collect::<Result<Vec<usize>>>()?;
            (a, (0..tgt.mesh.n_vertices()).collect())
        }
    };
    for (&a, &b) in src_idx.iter().zip(&tgt_idx) {
        if a >= src.mesh.n_vertices() || b >= tgt.mesh.n_vertices() {
            bail!("ground-truth pair ({a}, {b}) out of range for {} / {}", src.name, tgt.name);
        }
    }
    // Errors of transported functions at the evaluation rows.
    let eval_columns = |moved: MatRef<'_, f64>, cols: &[usize]| -> Result<Vec<f64>> {
        let got = rows(moved, &tgt_idx);
        let want = rows(columns(ft.values.as_ref(), cols).as_ref(), &tgt_idx);
        let reference = rows(columns(f.values.as_ref(), cols).as_ref(), &src_idx);
        relative_errors(got.as_ref(), want.as_ref(), reference.as_ref())
    };
    let eval = |moved: MatRef<'_, f64>, cols: &[usize]| -> Result<f64> { Ok(mean(&eval_columns(moved, cols)?)) };
    let fm = &config.fmap;
    let k = fm.k_source;
    // Classical functional maps.
    let fit = |cols: &[usize], options: &FmapOptions| {
        let a = columns(f.values.as_ref(), cols);
        let b = columns(ft.values.as_ref(), cols);
        FunctionalMap::fit(&src.spectrum, &tgt.spectrum, a.as_ref(), b.as_ref(), options)
    };
    let (fmap_all, report) = fit(&all, fm)?;
    let (fmap_train, _) = fit(&split.train, fm)?;
    let dc_options = FmapOptions { commutativity_weight: config.fmap_commutativity, ..*fm };
    let fmap_dc = if config.fmap_commutativity > 0.0 {
        Some((fit(&all, &dc_options)?.0, fit(&split.train, &dc_options)?.0))
    } else {
        None
    };
    let transport = |fmap: &FunctionalMap, cols: &[usize]| {
        fmap.transport(&src.spectrum, &tgt.spectrum, columns(f.values.as_ref(), cols).as_ref())
    };
    let projection_loss = |cols: &[usize]| -> Result<f64> {
        let x = columns(f.values.as_ref(), cols);
        let back = reconstruct(&src.spectrum, project(&src.spectrum, k, x.as_ref())?.as_ref())?;
        mean_relative_error(back.as_ref(), x.as_ref(), x.as_ref())
    };
    // The floor: the best map on the same bases, from the true correspondence.
    let floor = if identity {
        ground_truth_map(&src.spectrum, &tgt.spectrum, k, fm.k_target, &src_idx)?
    } else {
        landmark_map(&src.spectrum, &tgt.spectrum, k, fm.k_target, &src_idx, &tgt_idx)?
    };
    // Truncation: the target descriptors projected on the target basis.
    let truncation_columns = |cols: &[usize]| -> Result<Vec<f64>> {
        let y = columns(ft.values.as_ref(), cols);
        let back = reconstruct(&tgt.spectrum, project(&tgt.spectrum, fm.k_target, y.as_ref())?.as_ref())?;
        eval_columns(back.as_ref(), cols)
    };
    let truncation = |cols: &[usize]| -> Result<f64> { Ok(mean(&truncation_columns(cols)?)) };
    // Baseline: identity (shared connectivity) / the true point map at the landmarks.
    let baseline_columns = |cols: &[usize]| -> Result<Vec<f64>> {
        let got = rows(columns(f.values.as_ref(), cols).as_ref(), &src_idx);
        let want = rows(columns(ft.values.as_ref(), cols).as_ref(), &tgt_idx);
        relative_errors(got.as_ref(), want.as_ref(), got.as_ref())
    };
    let baseline = |cols: &[usize]| -> Result<f64> { Ok(mean(&baseline_columns(cols)?)) };
    let mut r = PairResult {
        dataset: dataset.to_string(),
        category: pair.category.clone(),
        source: src.name.clone(),
        target: tgt.name.clone(),
        n_source: src.mesh.n_vertices(),
        n_target: tgt.mesh.n_vertices(),
        n_train: split.train.len(),
        n_test: split.test.len(),
        n_eval: tgt_idx.len(),
        fmap_se_in_pool: projection_loss(&all)?,
        fmap_ce_in_pool: eval(transport(&fmap_all, &all)?.as_ref(), &all)?,
        fmap_se_held_out: projection_loss(&split.test)?,
        fmap_ce_held_out: eval(transport(&fmap_train, &split.test)?.as_ref(), &split.test)?,
        fmap_descriptor_residual: report.descriptor_residual,
        fmap_dc_ce_held_out: match &fmap_dc {
            Some((_, train)) => Some(eval(transport(train, &split.test)?.as_ref(), &split.test)?),
            None => None,
        },
        floor_ce_in_pool: eval(transport(&floor, &all)?.as_ref(), &all)?,
        floor_ce_held_out: eval(transport(&floor, &split.test)?.as_ref(), &split.test)?,
        truncation_ce_in_pool: truncation(&all)?,
        truncation_ce_held_out: truncation(&split.test)?,
        baseline_ce_in_pool: baseline(&all)?,
        baseline_ce_held_out: baseline(&split.test)?,
        ..PairResult::default()
    };
    exp.progress(&format!(
        "  fmaps CE in-pool {:.2}% held-out {:.2}%, gt-map floor {:.2}%, truncation {:.2}%, baseline {:.2}%",
        r.fmap_ce_in_pool, r.fmap_ce_held_out, r.floor_ce_held_out, r.truncation_ce_held_out, r.baseline_ce_held_out
    ));
    let desc =
        MethodInputs { src, tgt, f: f.values.as_ref(), ft: ft.values.as_ref(), src_idx: &src_idx, tgt_idx: &tgt_idx };
    if config.method.skip {
        r.ours_error = Some("skipped by the config (method.skip)".into());
    } else {
        match method_errors(&config.method, &desc, &all, &all) {
            Ok(e) => r.ours_in_pool = Some(e),
            Err(e) => r.ours_error = Some(format!("{e:#}")),
        }
    }
    if r.ours_error.is_none() {
        match method_errors(&config.method, &desc, &split.train, &split.test) {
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
    // Functions of another kind, against the ground-truth map.
    if config.bumps > 0 {
        let n_eval = src_idx.len();
        let centers: Vec<usize> =
            (0..config.bumps).map(|j| (j * n_eval) / config.bumps + n_eval / (2 * config.bumps)).collect();
        let n_src = src.mesh.n_vertices();
        let delta = faer::Mat::from_fn(n_src, centers.len(), |i, j| if i == src_idx[centers[j]] { 1.0 } else { 0.0 });
        let t = config.bump_time * src.spectrum.mass.total_area();
        let once = src.operators.heat.diffuse(delta.as_ref(), t)?;
        let mut g = src.operators.heat.diffuse(once.as_ref(), t)?;
        for j in 0..g.ncols() {
            let (lo, hi) = g.col(j).iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
            if hi.is_nan() || hi <= lo {
                bail!("bump {j} is constant");
            }
            for v in g.col_mut(j).iter_mut() {
                *v = (*v - lo) / (hi - lo);
            }
        }
        // Truth on the target: g pulled back along the correspondence (defined at the evaluation rows).
        let mut truth = faer::Mat::<f64>::zeros(tgt.mesh.n_vertices(), g.ncols());
        for (l, (&a, &b)) in src_idx.iter().zip(&tgt_idx).enumerate() {
            let _ = l;
            for j in 0..g.ncols() {
                truth[(b, j)] = g[(a, j)];
            }
        }
        let score = |moved: MatRef<'_, f64>| -> Result<f64> {
            let got = rows(moved, &tgt_idx);
            let want = rows(truth.as_ref(), &tgt_idx);
            let reference = rows(g.as_ref(), &src_idx);
            mean_relative_error(got.as_ref(), want.as_ref(), reference.as_ref())
        };
        let fmap_moved = fmap_all.transport(&src.spectrum, &tgt.spectrum, g.as_ref())?;
        let fmaps = score(fmap_moved.as_ref())?;
        let fmaps_dc = match &fmap_dc {
            Some((all_map, _)) => Some(score(all_map.transport(&src.spectrum, &tgt.spectrum, g.as_ref())?.as_ref())?),
            None => None,
        };
        // The mirror-image truth: target vertex j matches source vertex sym(j) (hires only).
        let sym_path = exp.data.join("tosca_hires").join("symmetry").join(format!("{}.sym", pair.category));
        let sym = if identity && sym_path.is_file() {
            let m = modlat_io::read_index_map(&sym_path)?;
            (m.len() == tgt.mesh.n_vertices() && m.iter().all(|&i| i < src.mesh.n_vertices())).then_some(m)
        } else {
            None
        };
        let sym_truth = sym.as_ref().map(|m| faer::Mat::from_fn(m.len(), g.ncols(), |j, c| g[(m[j], c)]));
        let score_sym = |moved: MatRef<'_, f64>| -> Option<f64> {
            let t = sym_truth.as_ref()?;
            mean_relative_error(moved, t.as_ref(), g.as_ref()).ok()
        };
        let fmaps_vs_symmetric = score_sym(fmap_moved.as_ref());
        let floor_e = score(floor.transport(&src.spectrum, &tgt.spectrum, g.as_ref())?.as_ref())?;
        let mut ours_vs_symmetric = None;
        let (ours, ours_self) = if config.method.skip {
            (None, None)
        } else {
            let inputs = MethodInputs {
                src,
                tgt,
                f: f.values.as_ref(),
                ft: ft.values.as_ref(),
                src_idx: &src_idx,
                tgt_idx: &tgt_idx,
            };
            if let Some(t) = &sym_truth {
                ours_vs_symmetric =
                    method_errors_on(&config.method, &inputs, &all, g.as_ref(), t.as_ref()).ok().map(|e| e.ce);
            }
            match method_errors_on(&config.method, &inputs, &all, g.as_ref(), truth.as_ref()) {
                Ok(e) => (Some(e.ce), Some(e.se)),
                Err(e) => {
                    exp.progress(&format!("  ours on bumps failed: {e:#}"));
                    (None, None)
                }
            }
        };
        exp.progress(&format!(
            "  bumps: ours CE {} (SE {}), fmaps {fmaps:.2}%, floor {floor_e:.2}%",
            cell(ours),
            cell(ours_self)
        ));
        r.other_kind = Some(OtherKind {
            n_functions: g.ncols(),
            relative_time: config.bump_time,
            ours,
            ours_self,
            fmaps,
            fmaps_dc,
            floor: floor_e,
            fmaps_vs_symmetric,
            ours_vs_symmetric,
        });
    }
    // Held-out errors by family.
    let fmap_cols = eval_columns(transport(&fmap_train, &split.test)?.as_ref(), &split.test)?;
    let trunc_cols = truncation_columns(&split.test)?;
    let base_cols = baseline_columns(&split.test)?;
    let mut families: Vec<String> = split.test.iter().map(|&c| f.columns[c].family.clone()).collect();
    families.dedup();
    for family in families {
        let at: Vec<usize> = (0..split.test.len()).filter(|&i| f.columns[split.test[i]].family == family).collect();
        let pick = |v: &[f64]| mean(&at.iter().map(|&i| v[i]).collect::<Vec<_>>());
        r.held_out_by_family.push(FamilyErrors {
            family,
            n_test: at.len(),
            ours: r.ours_held_out.as_ref().map(|e| pick(&e.ce_columns)),
            fmaps: pick(&fmap_cols),
            truncation: pick(&trunc_cols),
            baseline: pick(&base_cols),
        });
    }
    r.seconds = t0.elapsed().as_secs_f64();
    Ok(r)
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
        let path = crate::common::workspace_root().join("xtask/config/table1.toml");
        let text = std::fs::read_to_string(&path).expect("config file");
        let mut table: toml::Table = toml::from_str(&text).expect("valid TOML");
        for key in ["full", "quick"] {
            let section = table.remove(key).expect("section present");
            let _: super::Config = section.try_into().expect("section parses");
        }
    }
}
