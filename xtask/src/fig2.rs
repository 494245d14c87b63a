//! Figure 2: self- and cross-error against the number of training HKS, for
//! the diffusion, PCA, MDS and LLE embeddings, on TOSCA horse.
//!
//! Protocol: one HKS time range `[t_min, t_max]` (the descriptor crate's
//! default, resolved once on the source); training sets of N HKS log-spaced
//! over it; a fixed test set of T HKS at the geometric midpoints of a
//! (T + 1)-point grid over the same range (unseen scales). Every embedding
//! runs through the same module / latent transport / de-embedding machinery.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use faer::Mat;
use modlat_descriptors::{DescriptorSpec, Hks, ResolvedFamily, ResolvedSpec};
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use modlat::{EmbeddingKind, MethodConfig};
use modlat_eval::{Correspondence, map_baseline_errors_percent, transfer_errors};
use modlat_fmap::FmapTransfer;

use crate::ExperimentArgs;
use crate::common::{Experiment, cell, load_shapes, mean};
use crate::method::{MethodErrors, MethodInputs, check, method_errors, with_embedding};

/// Parameters of the experiment (`xtask/config/fig2.toml`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Config {
    /// Dataset directory under the data root.
    dataset: String,
    /// Source and target shape stems (shared connectivity).
    source: String,
    target: String,
    /// Eigenpairs per shape.
    k_spectrum: usize,
    /// Numbers N of training HKS.
    train_counts: Vec<usize>,
    /// Number T of test HKS.
    test_count: usize,
    /// Embeddings to compare.
    embeddings: Vec<EmbeddingKind>,
    /// Method options (the façade's [`MethodConfig`]; `module.embedding` is overridden per curve).
    #[serde(default)]
    method: MethodConfig,
    /// Functional-map baseline options.
    fmap: modlat_fmap::FmapOptions,
}

/// Functional maps fitted on the N training HKS, tested on the test HKS.
#[derive(Debug, Clone, Serialize)]
struct FmapPoint {
    n_train: usize,
    ce: f64,
}

/// One point of one curve.
#[derive(Debug, Clone, Serialize)]
struct Point {
    embedding: EmbeddingKind,
    n_train: usize,
    errors: Option<MethodErrors>,
    failure: Option<String>,
}

fn log_spaced(a: f64, b: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![(a * b).sqrt()];
    }
    (0..n).map(|i| a * (b / a).powf(i as f64 / (n - 1) as f64)).collect()
}

fn hks(times: Vec<f64>) -> ResolvedSpec {
    ResolvedSpec { families: vec![ResolvedFamily::Hks(Hks { times, scaled: false })] }
}

/// Entry point of `cargo xtask fig2`.
pub fn run(args: &ExperimentArgs) -> Result<()> {
    let Some(exp) = Experiment::start("fig2", args)? else { return Ok(()) };
    let config: Config = exp.config(args)?;
    let dir = exp.data.join(&config.dataset);
    let paths: Vec<PathBuf> = [&config.source, &config.target].iter().map(|n| dir.join(format!("{n}.off"))).collect();
    let shapes = load_shapes(&exp, &paths, config.k_spectrum)?;
    let (src, tgt) = (&shapes[0], &shapes[1]);
    if src.mesh().n_vertices() != tgt.mesh().n_vertices() {
        bail!(
            "fig2 needs shapes with shared connectivity ({} vs {} vertices)",
            src.mesh().n_vertices(),
            tgt.mesh().n_vertices()
        );
    }
    let spec: DescriptorSpec = "hks:2".parse().context("hks spec")?;
    let range = match spec.resolve(&src.input())?.families.first() {
        Some(ResolvedFamily::Hks(h)) if h.times.len() == 2 => (h.times[0], h.times[1]),
        _ => bail!("could not resolve the default HKS range"),
    };
    exp.progress(&format!("HKS time range [{:.4e}, {:.4e}] (resolved on {})", range.0, range.1, src.name()));
    let grid = log_spaced(range.0, range.1, config.test_count + 1);
    let test_times: Vec<f64> = grid.windows(2).map(|w| (w[0] * w[1]).sqrt()).collect();
    let test_spec = hks(test_times.clone());
    let (test_f, test_ft) =
        (src.descriptors(&test_spec)?.normalized_min_max()?, tgt.descriptors(&test_spec)?.normalized_min_max()?);
    let ident = Correspondence::identity(src.mesh().n_vertices());
    let identity_ce = mean(&map_baseline_errors_percent(test_f.values.as_ref(), test_ft.values.as_ref(), &ident)?);
    let methods = config
        .embeddings
        .iter()
        .map(|&kind| Ok((kind, check(&with_embedding(&config.method, kind))?)))
        .collect::<Result<Vec<_>>>()?;
    exp.progress(&format!("identity map CE on the test HKS: {identity_ce:.3}%"));
    let mut points = Vec::new();
    let mut fmap_points = Vec::new();
    for &n in &config.train_counts {
        let train_spec = hks(log_spaced(range.0, range.1, n));
        let (f, ft) =
            (src.descriptors(&train_spec)?.normalized_min_max()?, tgt.descriptors(&train_spec)?.normalized_min_max()?);
        let all_f = concat(&f.values, &test_f.values);
        let all_ft = concat(&ft.values, &test_ft.values);
        let inputs = MethodInputs { src, tgt, f: all_f.as_ref(), ft: all_ft.as_ref(), map: &ident };
        let (fmap, _) = modlat_fmap::FunctionalMap::fit(
            src.spectrum(),
            tgt.spectrum(),
            f.values.as_ref(),
            ft.values.as_ref(),
            &config.fmap,
        )?;
        let seam = FmapTransfer::new(&fmap, src.spectrum(), tgt.spectrum());
        let ce = mean(&transfer_errors(&seam, test_f.values.as_ref(), test_ft.values.as_ref(), &ident)?.errors);
        exp.progress(&format!("N = {n:3} fmaps    : CE {ce:8.3}%"));
        fmap_points.push(FmapPoint { n_train: n, ce });
        let train: Vec<usize> = (0..n).collect();
        let test: Vec<usize> = (n..n + config.test_count).collect();
        for (kind, method) in &methods {
            let kind = *kind;
            let result = method_errors(method, &inputs, &train, &test);
            let point = match result {
                Ok(e) => {
                    exp.progress(&format!("N = {n:3} {:9}: SE {:8.3}%  CE {:8.3}%", kind.name(), e.se, e.ce));
                    Point { embedding: kind, n_train: n, errors: Some(e), failure: None }
                }
                Err(e) => {
                    exp.progress(&format!("N = {n:3} {:9}: failed: {e:#}", kind.name()));
                    Point { embedding: kind, n_train: n, errors: None, failure: Some(format!("{e:#}")) }
                }
            };
            points.push(point);
        }
    }
    let svg = exp.out.join("fig2.svg");
    plot(&svg, &config, &points, &fmap_points, identity_ce)?;
    println!("wrote {}", svg.display());
    let markdown = render(&config, &points, &fmap_points, identity_ce, range, exp.quick);
    let json = json!({ "experiment": "fig2", "quick": exp.quick, "config": config, "hks_range": [range.0, range.1],
        "test_times": test_times, "identity_ce": identity_ce, "fmaps": fmap_points, "points": points,
        "seconds": exp.elapsed() });
    exp.write(&markdown, &json)
}

fn concat(a: &Mat<f64>, b: &Mat<f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), a.ncols() + b.ncols(), |i, j| if j < a.ncols() { a[(i, j)] } else { b[(i, j - a.ncols())] })
}

fn value(points: &[Point], kind: EmbeddingKind, n: usize, ce: bool) -> Option<f64> {
    points
        .iter()
        .find(|p| p.embedding == kind && p.n_train == n)
        .and_then(|p| p.errors.as_ref())
        .map(|e| if ce { e.ce } else { e.se })
}

fn render(
    config: &Config,
    points: &[Point],
    fmaps: &[FmapPoint],
    identity_ce: f64,
    range: (f64, f64),
    quick: bool,
) -> String {
    let mut md = String::from("# Figure 2: errors against the number of training HKS (%)\n\n");
    md.push_str(&format!(
        "Generated by `cargo xtask fig2{}`; protocol in docs/experiments.md. {} `{}` → `{}` (identity ground truth); \
         training: N HKS log-spaced in t ∈ [{:.3e}, {:.3e}]; test: {} unseen HKS at the midpoints of a {}-point grid \
         over the same range. Plot: `fig2.svg` (solid SE, dashed CE). Baselines: classical functional maps \
         (k = {}) fitted on the same N training HKS, and the identity map (shared connectivity), whose CE on \
         the test HKS is {:.3}%.\n\n",
        if quick { " --quick" } else { "" },
        config.dataset,
        config.source,
        config.target,
        range.0,
        range.1,
        config.test_count,
        config.test_count + 1,
        config.fmap.k_source,
        identity_ce
    ));
    md.push_str("| N |");
    for k in &config.embeddings {
        md.push_str(&format!(" SE {0} | CE {0} |", k.name()));
    }
    md.push_str(" CE fmaps | CE identity |\n|---|");
    md.push_str(&"---|---|".repeat(config.embeddings.len()));
    md.push_str("---|---|\n");
    for &n in &config.train_counts {
        md.push_str(&format!("| {n} |"));
        for &k in &config.embeddings {
            md.push_str(&format!(" {} | {} |", cell(value(points, k, n, false)), cell(value(points, k, n, true))));
        }
        let fm = fmaps.iter().find(|p| p.n_train == n).map(|p| p.ce);
        md.push_str(&format!(" {} | {} |\n", cell(fm), cell(Some(identity_ce))));
    }
    let failures: Vec<String> = points
        .iter()
        .filter_map(|p| p.failure.as_ref().map(|f| format!("- N = {} {}: {f}", p.n_train, p.embedding.name())))
        .collect();
    if !failures.is_empty() {
        md.push_str("\nFailed points:\n");
        md.push_str(&failures.join("\n"));
        md.push('\n');
    }
    md
}

fn plot(
    path: &std::path::Path,
    config: &Config,
    points: &[Point],
    fmaps: &[FmapPoint],
    identity_ce: f64,
) -> Result<()> {
    let mut values: Vec<f64> = points.iter().filter_map(|p| p.errors.as_ref()).flat_map(|e| [e.se, e.ce]).collect();
    values.extend(fmaps.iter().map(|p| p.ce));
    values.push(identity_ce);
    let lo = values.iter().copied().filter(|v| *v > 0.0).fold(f64::INFINITY, f64::min).clamp(1e-4, 0.1);
    let hi = values.iter().copied().fold(1.0, f64::max) * 1.5;
    let xmax = config.train_counts.iter().copied().max().unwrap_or(1) as f64;
    let root = SVGBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Fig. 2: TOSCA horse, error vs number of training HKS (solid SE, dashed CE)", ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..xmax * 1.05, (lo * 0.8..hi).log_scale())
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    chart
        .configure_mesh()
        .x_desc("number of training HKS")
        .y_desc("error (%)")
        .draw()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let colors = [RED, BLUE, GREEN, MAGENTA];
    for (i, &kind) in config.embeddings.iter().enumerate() {
        let color = colors[i % colors.len()];
        let curve = |ce: bool| -> Vec<(f64, f64)> {
            config
                .train_counts
                .iter()
                .filter_map(|&n| value(points, kind, n, ce).map(|v| (n as f64, v.max(lo))))
                .collect()
        };
        chart
            .draw_series(LineSeries::new(curve(false), color.stroke_width(2)))
            .map_err(|e| anyhow::anyhow!("{e:?}"))?
            .label(format!("{} SE", kind.name()))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        chart
            .draw_series(DashedLineSeries::new(curve(true), 8, 5, color.stroke_width(2)))
            .map_err(|e| anyhow::anyhow!("{e:?}"))?
            .label(format!("{} CE", kind.name()))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], color.stroke_width(2)));
        chart
            .draw_series(curve(true).into_iter().map(|p| Circle::new(p, 3, color.filled())))
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    }
    let fm: Vec<(f64, f64)> = fmaps.iter().map(|p| (p.n_train as f64, p.ce.max(lo))).collect();
    chart
        .draw_series(DashedLineSeries::new(fm, 8, 5, BLACK.stroke_width(2)))
        .map_err(|e| anyhow::anyhow!("{e:?}"))?
        .label("fmaps CE")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], BLACK.stroke_width(2)));
    let id = vec![(0.0, identity_ce.max(lo)), (xmax * 1.05, identity_ce.max(lo))];
    chart
        .draw_series(LineSeries::new(id, RGBColor(128, 128, 128).stroke_width(1)))
        .map_err(|e| anyhow::anyhow!("{e:?}"))?
        .label("identity CE")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RGBColor(128, 128, 128).stroke_width(1)));
    chart
        .configure_series_labels()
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
        crate::common::assert_config_tables_parse::<super::Config>("fig2");
    }
}
