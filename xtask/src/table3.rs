//! Table 3: time to build maps among n shapes, plain and efficient transport.
//!
//! Protocol: n shapes (the first n of the configured datasets, sorted by
//! name), each with its spectrum and the descriptor pool computed once
//! (pre-processing, timed apart). "Building the maps" = one shape module per
//! shape (dictionary, embedding, `E⁺` / `A⁺`; rayon across shapes) plus the
//! pair set-up of every ordered pair (rank completion and the pair map
//! `Ẽ E⁺`, or the §3.6 diagonal; rayon across pairs). Best of `repeats`
//! runs. Modularity shows as a per-shape cost that stays flat in n.
//!
//! Two more parts: [`joint`] (HG13, the joint-map baseline, against ours on
//! the same sampled points, times and mean geodesic errors, n = 2…20) and
//! [`collection`] (an on-disk collection grown to n = 1000: add a shape,
//! one transfer, all maps from one shape, manifest and module sizes, peak
//! memory). Plots: `table3_time.svg` and `table3_collection.svg` (log–log).

mod collection;
mod joint;

use std::path::{Path, PathBuf};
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
use plotters::prelude::*;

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
    /// HG13 against ours on sampled points.
    joint: joint::JointConfig,
    /// The collection scaling.
    collection: collection::CollectionConfig,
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
    /// `modules_seconds / n`.
    module_per_shape: f64,
    /// Pair set-up seconds per ordered pair, plain and efficient.
    setup_per_pair: [f64; 2],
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
    let descriptors: Vec<Mat<f64>> = shapes
        .par_iter()
        .map(|s| Ok(s.descriptors(&spec.resolve(&s.input())?)?.normalized_min_max()?.values))
        .collect::<Result<_>>()?;
    let preprocessing = t0.elapsed().as_secs_f64();
    exp.progress(&format!("pre-processing of {} shapes: {preprocessing:.1} s", shapes.len()));
    let spec_name = config.descriptors.clone();
    let method = check(&config.method)?;
    let mut rows = Vec::new();
    for &n in &config.sizes {
        let mut best: Option<Row> = None;
        let repeats = if n <= config.repeat_up_to { config.repeats.max(1) } else { 1 };
        for _ in 0..repeats {
            let row =
                time_size(&method, &shapes.iter().map(|s| s.name()).collect::<Vec<_>>(), &descriptors, n, &spec_name)?;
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
    drop((shapes, descriptors));
    let joint_rows = joint::run(&exp, &config.joint)?;
    let collection_rows = collection::run(&exp, &config.collection)?;
    plot_time(&exp.out.join("table3_time.svg"), &rows, &joint_rows)?;
    plot_collection(&exp.out.join("table3_collection.svg"), &collection_rows)?;
    let mut markdown = render(&config, &rows, n_max, preprocessing, exp.quick);
    markdown.push_str(&render_joint(&config.joint, &joint_rows));
    markdown.push_str(&render_collection(&config.collection, &collection_rows));
    let seconds = exp.elapsed();
    markdown.push_str(&format!("\nWhole run: {seconds:.0} s.\n"));
    let json = json!({ "experiment": "table3", "quick": exp.quick, "config": config, "threads": rayon::current_num_threads(),
        "preprocessing_seconds": preprocessing, "rows": rows, "joint": joint_rows, "collection": collection_rows,
        "paper": crate::paper::TABLE3,
        "seconds": seconds });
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
        module_per_shape: modules_seconds / n as f64,
        setup_per_pair: [plain_pairs_seconds, efficient_pairs_seconds].map(|s| s / pairs.len().max(1) as f64),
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
            1e3 * r.module_per_shape,
            1e3 * r.setup_per_pair[0],
            1e3 * r.setup_per_pair[1],
            pc(|t| t.1),
            pc(|t| t.2),
            pc(|t| t.3)
        ));
    }
    md.push_str("\n![time against n](table3_time.svg)\n");
    md
}

fn render_joint(c: &joint::JointConfig, rows: &[joint::JointRow]) -> String {
    let mut md = String::from("\n## HG13 against ours: maps among n shapes on sampled points\n\n");
    md.push_str(&format!(
        "Protocol in the module docs of `xtask/src/table3/joint.rs`. The first n shapes of {} (sorted), {} points per \
         shape by farthest-point sampling of the ground-truth landmarks (so the true map between samples is known), \
         spectra k = {}, pool `{}`. Initial maps (HG13's input): nearest neighbour in descriptor space among the \
         target's samples. HG13: ADMM on the (n·{})² block matrix, λ = {}, at most {} iterations, tolerance {}, \
         eigendecomposition on {} thread(s). Ours: modules + efficient pair set-ups (the paper's Table 3 quantity), \
         and with the transport of the {} probe functions (`{}`) for every pair, rayon across shapes / pairs. \
         Error: mean geodesic distance / √area between a sample's image and its true sample, over all ordered pairs.\n\n",
        c.dataset, c.samples, c.k_spectrum, c.descriptors, c.samples, c.lambda, c.max_iterations, c.tolerance, c.threads,
        c.samples, c.probe
    ));
    md.push_str("| n | pairs | M | initial maps (s) | HG13 solve (s) | HG13 total (s) | ADMM it. | ours (s) | ours + maps (s) | HG13 / ours | error initial | error HG13 | error ours | paper HG13 | paper ours eff. |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let p = paper::TABLE3.iter().find(|t| t.0 == r.n);
        md.push_str(&format!(
            "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {}{} | {:.3} | {:.3} | {:.1}× | {:.4} | {:.4} | {:.4} | {} | {} |\n",
            r.n,
            r.pairs,
            r.block_size,
            r.initial_seconds,
            r.hg13_solve_seconds,
            r.hg13_total,
            r.hg13_iterations,
            if r.hg13_converged { "" } else { "*" },
            r.ours_total,
            r.ours_with_maps,
            r.hg13_over_ours,
            r.error_initial,
            r.error_hg13,
            r.error_ours,
            p.map_or("–".to_string(), |t| format!("{}", t.1)),
            p.map_or("–".to_string(), |t| format!("{}", t.3)),
        ));
    }
    md.push_str("\n`*`: the ADMM stopped at its iteration cap.\n");
    if let Some(net) = &c.network {
        md.push_str(&format!(
            "\n### The collection on the same shapes\n\n\
             The first n shapes as one collection of modlat-network (docs/method.md §12): the map graph of their \
             signatures ({} nearest + {} spread), `modlat pointmap`'s default map on every edge (its eigenpairs \
             computed for it), the joint solve (k = {} → {} by {}, m = ⌊{}·k⌋), then for every ordered pair the \
             nearest vertex of the target in the latent embedding of each sample. Error: as above with the image \
             snapped to the target's nearest sample (HG13's convention), unsnapped beside it; \"edges\": the graph's \
             pairwise maps themselves, snapped. Time: the pairwise maps of the graph on the first n shapes (wall time \
             as the collection grows: each size computes the edges it adds, in parallel, on top of the previous \
             size's) + the joint solve + the maps of all ordered pairs at the samples.\n\n",
            net.near, net.spread, net.k_start, net.k_end, net.step, net.alpha
        ));
        md.push_str("| n | edges | pairwise maps (s) | sync (s) | all pairs (s) | collection total (s) | HG13 total (s) | HG13 / collection | error HG13 | error collection | unsnapped | its edges |\n");
        md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
        for r in rows {
            let Some(cell) = &r.collection else { continue };
            md.push_str(&format!(
                "| {} | {} | {:.1} | {:.2} | {:.2} | {:.1} | {:.3} | {:.2}× | {:.4} | {:.4} | {:.4} | {:.4} |\n",
                r.n,
                cell.edges,
                cell.maps_seconds,
                cell.sync_seconds,
                cell.pairs_seconds,
                cell.total,
                r.hg13_total,
                cell.hg13_over_collection,
                r.error_hg13,
                cell.error,
                cell.error_vertex,
                cell.error_edges,
            ));
        }
    }
    md
}

fn render_collection(c: &collection::CollectionConfig, rows: &[collection::CollectionRow]) -> String {
    let mut md = String::from("\n## Collections to n = 1000\n\n");
    md.push_str(&format!(
        "Protocol in the module docs of `xtask/src/table3/collection.rs`. Bases: every mesh of {} (about 5k vertices each), \
         then deterministic near-isometric variants (twist and bend, amplitude {} rad) generated in memory; small \
         spectra (k = {}) and pool `{}` to keep 1000 shapes tractable on the shared machine. The collection is a \
         directory of `.mlsm` modules and the append-only manifest `collection.jsonl`. Add = variant + spectrum + \
         descriptors + module + write + manifest append of one shape, alone (median of the last {} shapes before n, \
         added one at a time); collection part = module + write + append (median). One transfer = read the manifest, read the two modules, efficient set-up, transport one function. \
         Peak memory: VmHWM of open + transfer + all-from-one (reset before).\n\n",
        c.datasets.join(", "),
        c.amplitude,
        c.k_spectrum,
        c.descriptors,
        c.adds
    ));
    md.push_str("| n | add a shape (s) | of which spectrum / descriptors / module (s) | collection part (ms) | fill to n (s) | manifest (bytes) | module per shape (kB) | open manifest (ms) | one transfer (ms) | pair set-up (µs) | all maps from one (s) | resident before / peak (MiB) |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        md.push_str(&format!(
            "| {} | {:.3} | {:.3} / {:.3} / {:.3} | {:.1} | {:.1} | {} | {:.0} | {:.2} | {:.1} | {:.1} | {:.3} | {:.0} / {:.0} |\n",
            r.n,
            r.add.total,
            r.add.spectrum,
            r.add.descriptors,
            r.add.module,
            1e3 * r.collection_part_median,
            r.fill_seconds,
            r.manifest_bytes,
            r.module_bytes_per_shape / 1e3,
            1e3 * r.open_seconds,
            1e3 * r.transfer_seconds,
            1e6 * r.setup_seconds,
            r.all_from_one_seconds,
            r.resident_mib,
            r.peak_mib
        ));
    }
    md.push_str("\n![collection scaling](table3_collection.svg)\n");
    md
}

type Series = (String, Vec<(f64, f64)>, RGBColor);

fn log_plot(path: &Path, caption: &str, y_desc: &str, series: &[Series]) -> Result<()> {
    let points = series.iter().flat_map(|s| s.1.iter()).filter(|p| p.0 > 0.0 && p.1 > 0.0);
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for &(x, y) in points {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if x1 <= 0.0 {
        return Ok(());
    }
    let root = SVGBackend::new(path, (900, 600)).into_drawing_area();
    let err = |e: &dyn std::fmt::Debug| anyhow::anyhow!("{e:?}");
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((x0 / 1.2..x1 * 1.2).log_scale(), (y0 / 2.0..y1 * 2.0).log_scale())
        .map_err(|e| err(&e))?;
    chart.configure_mesh().x_desc("n (shapes)").y_desc(y_desc).draw().map_err(|e| err(&e))?;
    for (name, pts, color) in series {
        let pts: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
        if pts.is_empty() {
            continue;
        }
        let c = *color;
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled()))).map_err(|e| err(&e))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

fn plot_time(path: &Path, rows: &[Row], joint: &[joint::JointRow]) -> Result<()> {
    let n = |v: usize| v as f64;
    let grey = RGBColor(150, 150, 150);
    let series: Vec<Series> = vec![
        ("HG13 (modlat-sync, measured)".into(), joint.iter().map(|r| (n(r.n), r.hg13_total)).collect(), RED),
        ("latent + maps on samples".into(), joint.iter().map(|r| (n(r.n), r.ours_with_maps)).collect(), MAGENTA),
        (
            "collection: pairwise maps + sync + maps".into(),
            joint.iter().filter_map(|r| r.collection.as_ref().map(|c| (n(r.n), c.total))).collect(),
            RGBColor(0, 150, 150),
        ),
        ("latent, plain".into(), rows.iter().map(|r| (n(r.n), r.plain_total)).collect(), BLUE),
        ("latent, efficient".into(), rows.iter().map(|r| (n(r.n), r.efficient_total)).collect(), GREEN),
        ("paper: HG13".into(), paper::TABLE3.iter().map(|t| (n(t.0), t.1)).collect(), RGBColor(255, 140, 0)),
        ("paper: ours".into(), paper::TABLE3.iter().map(|t| (n(t.0), t.2)).collect(), grey),
        ("paper: ours efficient".into(), paper::TABLE3.iter().map(|t| (n(t.0), t.3)).collect(), BLACK),
    ];
    log_plot(path, "Table 3: seconds to build the maps among n shapes", "seconds", &series)
}

fn plot_collection(path: &Path, rows: &[collection::CollectionRow]) -> Result<()> {
    let n = |v: usize| v as f64;
    let series: Vec<Series> = vec![
        ("add a shape (all phases)".into(), rows.iter().map(|r| (n(r.n), r.add.total)).collect(), RED),
        (
            "add: module + write + append".into(),
            rows.iter().map(|r| (n(r.n), r.add.collection_part)).collect(),
            MAGENTA,
        ),
        ("one transfer (lazy reads)".into(), rows.iter().map(|r| (n(r.n), r.transfer_seconds)).collect(), BLUE),
        ("all maps from one shape".into(), rows.iter().map(|r| (n(r.n), r.all_from_one_seconds)).collect(), GREEN),
        ("open the manifest".into(), rows.iter().map(|r| (n(r.n), r.open_seconds)).collect(), BLACK),
    ];
    log_plot(path, "Collections: seconds against n", "seconds", &series)
}

#[cfg(test)]
mod tests {
    #[test]
    fn both_config_tables_parse() {
        crate::common::assert_config_tables_parse::<super::Config>("table3");
    }
}
