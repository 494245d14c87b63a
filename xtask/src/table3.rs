//! Table 3: time to build maps among n shapes, plain and efficient transport.
//!
//! Protocol: n shapes (the first n of the configured datasets, sorted by
//! name), each with its spectrum and the descriptor pool computed once
//! (pre-processing, timed apart). "Building the maps" = one shape module per
//! shape (dictionary, embedding, `E⁺` / `A⁺`; rayon across shapes) plus the
//! pair set-up of every ordered pair (rank completion and the pair map
//! `Ẽ E⁺`, or the §3.6 diagonal; rayon across pairs). Best of `repeats`
//! runs. Modularity shows as a per-shape cost that stays flat in n.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use faer::Mat;
use modlat_descriptors::DescriptorSpec;
use modlat_latent::{ShapeModule, TransportMode, TransportOptions, Transporter};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::ExperimentArgs;
use crate::common::{Experiment, load_shapes};
use modlat::{Method, MethodConfig};

use crate::method::{build_module, check};
use crate::paper;

/// Parameters of the experiment (`xtask/config/table3.toml`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Config {
    /// Dataset directories under the data root, taken in order.
    datasets: Vec<String>,
    /// Collection sizes n.
    sizes: Vec<usize>,
    /// Eigenpairs per shape.
    k_spectrum: usize,
    /// Descriptor pool (resolved on the first shape, reused on all).
    descriptors: String,
    /// Timed runs per size (the best is reported).
    repeats: usize,
    /// Sizes above this run once.
    repeat_up_to: usize,
    /// Method options (the façade's [`MethodConfig`]).
    #[serde(default)]
    method: MethodConfig,
}

/// Timings (seconds) of one collection size.
#[derive(Debug, Clone, Serialize)]
struct Row {
    n: usize,
    pairs: usize,
    modules_seconds: f64,
    plain_pairs_seconds: f64,
    efficient_pairs_seconds: f64,
    plain_total: f64,
    efficient_total: f64,
    plain_per_shape: f64,
    efficient_per_shape: f64,
    dropped_by_rank_completion: usize,
}

/// Entry point of `cargo xtask table3`.
pub fn run(args: &ExperimentArgs) -> Result<()> {
    let Some(exp) = Experiment::start("table3", args)? else { return Ok(()) };
    let config: Config = exp.config(args)?;
    let n_max = config.sizes.iter().copied().max().unwrap_or(0);
    let mut paths: Vec<PathBuf> = Vec::new();
    for d in &config.datasets {
        let dir = exp.data.join(d);
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .with_context(|| format!("listing {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "off"))
            .collect();
        files.sort();
        paths.extend(files);
    }
    paths.truncate(n_max);
    if paths.len() < n_max {
        bail!("only {} shapes found for n = {n_max}", paths.len());
    }
    let t0 = Instant::now();
    let shapes = load_shapes(&exp, &paths, config.k_spectrum)?;
    let spec: DescriptorSpec = config.descriptors.parse().with_context(|| format!("spec {:?}", config.descriptors))?;
    // Scales resolved per shape: the datasets differ in units (FAUST is in metres), and timing
    // does not need corresponding descriptors.
    let descriptors: Vec<Mat<f64>> =
        shapes.par_iter().map(|s| Ok(s.descriptors(&spec.resolve(&s.input())?)?.values)).collect::<Result<_>>()?;
    let preprocessing = t0.elapsed().as_secs_f64();
    exp.progress(&format!("pre-processing of {} shapes: {preprocessing:.1} s", shapes.len()));
    let spec_name = config.descriptors.clone();
    let method = check(&config.method)?;
    let mut rows = Vec::new();
    for &n in &config.sizes {
        let mut best: Option<Row> = None;
        let repeats = if n <= config.repeat_up_to { config.repeats.max(1) } else { 1 };
        for _ in 0..repeats {
            let row = time_size(
                &method,
                &shapes.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
                &descriptors,
                n,
                &spec_name,
            )?;
            best = Some(match best {
                Some(b) if b.plain_total <= row.plain_total => {
                    Row { efficient_total: b.efficient_total.min(row.efficient_total), ..b }
                }
                _ => row,
            });
        }
        let Some(row) = best else { continue };
        exp.progress(&format!(
            "n = {n:3}: modules {:.3} s, pairs plain {:.3} s / efficient {:.3} s; per shape {:.4} / {:.4} s",
            row.modules_seconds,
            row.plain_pairs_seconds,
            row.efficient_pairs_seconds,
            row.plain_per_shape,
            row.efficient_per_shape
        ));
        rows.push(row);
    }
    let markdown = render(&config, &rows, shapes.len(), preprocessing, exp.quick);
    let json = json!({ "experiment": "table3", "quick": exp.quick, "config": config, "threads": rayon::current_num_threads(),
        "preprocessing_seconds": preprocessing, "rows": rows, "seconds": exp.elapsed() });
    exp.write(&markdown, &json)
}

fn time_size(method: &Method, names: &[&str], descriptors: &[Mat<f64>], n: usize, spec: &str) -> Result<Row> {
    let t0 = Instant::now();
    let modules: Vec<ShapeModule> = (0..n)
        .into_par_iter()
        .map(|i| Ok(build_module(method, names[i], spec, descriptors[i].as_ref())?.0))
        .collect::<Result<_>>()?;
    let modules_seconds = t0.elapsed().as_secs_f64();
    let pairs: Vec<(usize, usize)> =
        (0..n).flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j))).collect();
    let setup = |mode: TransportMode| -> Result<(f64, usize)> {
        let options = TransportOptions { mode, ..method.transport.clone() };
        let t = Instant::now();
        let dropped: usize = pairs
            .par_iter()
            .map(|&(i, j)| Ok(Transporter::new(&modules[i], &modules[j], &options)?.dropped().len()))
            .collect::<Result<Vec<usize>>>()?
            .into_iter()
            .sum();
        Ok((t.elapsed().as_secs_f64(), dropped))
    };
    let (plain_pairs_seconds, dropped) = setup(TransportMode::Plain)?;
    let (efficient_pairs_seconds, _) = setup(TransportMode::Efficient)?;
    let plain_total = modules_seconds + plain_pairs_seconds;
    let efficient_total = modules_seconds + efficient_pairs_seconds;
    Ok(Row {
        n,
        pairs: pairs.len(),
        modules_seconds,
        plain_pairs_seconds,
        efficient_pairs_seconds,
        plain_total,
        efficient_total,
        plain_per_shape: plain_total / n as f64,
        efficient_per_shape: efficient_total / n as f64,
        dropped_by_rank_completion: dropped,
    })
}

fn render(config: &Config, rows: &[Row], n_shapes: usize, preprocessing: f64, quick: bool) -> String {
    let mut md = String::from("# Table 3: seconds to build the maps among n shapes\n\n");
    md.push_str(&format!(
        "Generated by `cargo xtask table3{}`; protocol in docs/experiments.md. Shapes: the first n of {} (sorted \
         by name), descriptor pool `{}` (scales resolved per shape); {} rayon threads; best of {} runs (n ≤ {}, else one run). Maps = one module per shape + the pair \
         set-up of all n(n−1) ordered pairs. Pre-processing (spectra k = {} and descriptors of all {} shapes, not \
         in the table): {:.1} s.\n\n",
        if quick { " --quick" } else { "" },
        config.datasets.join(", "),
        config.descriptors,
        rayon::current_num_threads(),
        config.repeats.max(1),
        config.repeat_up_to,
        config.k_spectrum,
        n_shapes,
        preprocessing
    ));
    md.push_str("| n | pairs | modules (s) | pairs, plain (s) | pairs, eff. (s) | total, plain (s) | total, eff. (s) | per shape, plain (s) | per shape, eff. (s) | module per shape (ms) | pair set-up per pair, plain / eff. (ms) | paper [HG13] | paper ours | paper ours eff. |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let p = paper::TABLE3.iter().find(|t| t.0 == r.n);
        let pc = |f: fn(&(usize, f64, f64, f64)) -> f64| p.map_or("–".to_string(), |t| format!("{}", f(t)));
        md.push_str(&format!(
            "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.4} | {:.4} | {:.1} | {:.2} / {:.2} | {} | {} | {} |\n",
            r.n,
            r.pairs,
            r.modules_seconds,
            r.plain_pairs_seconds,
            r.efficient_pairs_seconds,
            r.plain_total,
            r.efficient_total,
            r.plain_per_shape,
            r.efficient_per_shape,
            1e3 * r.modules_seconds / r.n as f64,
            1e3 * r.plain_pairs_seconds / r.pairs as f64,
            1e3 * r.efficient_pairs_seconds / r.pairs as f64,
            pc(|t| t.1),
            pc(|t| t.2),
            pc(|t| t.3)
        ));
    }
    md
}

#[cfg(test)]
mod tests {
    #[test]
    fn both_config_tables_parse() {
        let path = crate::common::workspace_root().join("xtask/config/table3.toml");
        let text = std::fs::read_to_string(&path).expect("config file");
        let mut table: toml::Table = toml::from_str(&text).expect("valid TOML");
        for key in ["full", "quick"] {
            let section = table.remove(key).expect("section present");
            let _: super::Config = section.try_into().expect("section parses");
        }
    }
}
