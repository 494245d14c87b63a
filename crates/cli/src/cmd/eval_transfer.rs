//! `modlat eval-transfer`: self- and cross-errors (in %) of descriptor
//! transfer between two meshes, for the in-pool and held-out protocols, beside
//! the ground-truth-map (identity) baseline (docs/method.md §7).

use std::path::{Path, PathBuf};

use anyhow::Context;
use faer::Mat;
use modlat_deembed::Deembedder;
use modlat_descriptors::{Descriptors, holdout_every};
use modlat_eval::{Correspondence, ErrorSummary, column_errors_percent, map_baseline_errors_percent, transfer_errors};
use modlat_io::read_index_map;
use modlat_latent::{BuildReport, LatentTransfer, ShapeModule, TransportMode, TransportOptions, Transporter};

use super::build::{ModuleArgs, Shape, TransportArgs, build_module, load_shape, parse_spec};
use crate::progress::Phase;

/// Arguments of `modlat eval-transfer`.
#[derive(clap::Args)]
pub struct Args {
    /// Source mesh.
    src: PathBuf,
    /// Target mesh.
    dst: PathBuf,
    /// Training descriptor spec (scales resolved on the source).
    #[arg(long, default_value = "hks:50,wks:50,curv:50")]
    train: String,
    /// Test descriptors: a spec, or `holdout:N` (every N-th training column of each family withheld).
    #[arg(long, default_value = "holdout:5")]
    test: String,
    /// Ground truth: one 1-based target index per source vertex (`.gt`), or a
    /// `.vts` of source vertices paired line by line with `--gt-dst`. Without
    /// it the identity is assumed, and only when both meshes have the same
    /// face list.
    #[arg(long)]
    gt: Option<PathBuf>,
    /// The target's `.vts` when `--gt` is a sparse `.vts` pair list.
    #[arg(long, requires = "gt")]
    gt_dst: Option<PathBuf>,
    #[command(flatten)]
    module: ModuleArgs,
    #[command(flatten)]
    transport: TransportArgs,
    #[command(flatten)]
    shape: modlat::ShapeConfig,
    /// Print the result as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// SE / CE of one protocol (all in %).
#[derive(Debug, Clone, serde::Serialize)]
pub struct ProtocolErrors {
    /// Number of test functions.
    pub count: usize,
    /// Self-error (source → source through the latent space).
    pub se: ErrorSummary,
    /// Cross-error, plain transport.
    pub ce: ErrorSummary,
    /// Cross-error, §3.6 efficient transport.
    pub ce_efficient: ErrorSummary,
    /// Largest relative difference efficient vs plain transported functions.
    pub efficient_vs_plain: f64,
    /// Transport by the ground-truth map itself (identity where connectivity is shared).
    pub baseline: ErrorSummary,
    /// De-embeddings (cross) that converged.
    pub converged: usize,
    /// Mean solver iterations (cross).
    pub mean_iterations: f64,
    /// Why the de-embeddings stopped (self and cross), with counts.
    pub terminations: std::collections::BTreeMap<String, usize>,
    /// Mean final residual ‖e(c) − z‖ of the cross de-embeddings.
    pub mean_residual: f64,
    /// Cross-error (plain) of every test function, in %.
    pub ce_per_function: Vec<f64>,
    /// Baseline error of every test function, in %.
    pub baseline_per_function: Vec<f64>,
}

/// Everything `eval-transfer` measures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Evaluation {
    /// Source mesh.
    pub src: String,
    /// Target mesh.
    pub dst: String,
    /// Training columns.
    pub n_train: usize,
    /// Test columns (held-out).
    pub n_test: usize,
    /// Baseline kind.
    pub baseline: String,
    /// Source build report.
    pub src_module: BuildReport,
    /// Target build report.
    pub dst_module: BuildReport,
    /// Descriptors dropped by rank completion.
    pub dropped: usize,
    /// In-pool protocol (test = training descriptors).
    pub in_pool: ProtocolErrors,
    /// Held-out protocol.
    pub held_out: ProtocolErrors,
    /// Seconds of transport (all functions, both protocols, cross, plain).
    pub transport_seconds: f64,
}

fn normalized(d: &Descriptors, cols: &[usize]) -> anyhow::Result<Mat<f64>> {
    let m = Mat::from_fn(d.n_vertices(), cols.len(), |i, j| d.values[(i, cols[j])]);
    Ok(modlat_dictionary::min_max_normalize(m.as_ref())?)
}

/// Reads the ground truth, or takes the identity when both meshes have the
/// same face list (equal vertex counts alone do not make vertices correspond:
/// two independently remeshed shapes can have them).
pub fn correspondence(
    src: &Shape,
    dst: &Shape,
    gt: Option<&Path>,
    gt_dst: Option<&Path>,
) -> anyhow::Result<(Correspondence, String)> {
    let (ns, nd) = (src.n_vertices(), dst.n_vertices());
    Ok(match (gt, gt_dst) {
        (Some(a), Some(b)) => {
            let (ia, ib) = (read_index_map(a)?, read_index_map(b)?);
            (
                Correspondence::from_index_lists(&ia, &ib, ns, nd)?,
                format!("sparse pairs {} / {}", a.display(), b.display()),
            )
        }
        (Some(a), None) => {
            let map = read_index_map(a)?;
            anyhow::ensure!(map.len() == ns, "{}: {} lines for a source of {ns} vertices", a.display(), map.len());
            (Correspondence::from_target_map(&map, nd)?, format!("ground-truth map {}", a.display()))
        }
        (None, _) => {
            anyhow::ensure!(
                ns == nd && src.mesh().faces() == dst.mesh().faces(),
                "the meshes do not share their face list ({ns} and {nd} vertices, {} and {} faces), so their vertices \
                 need not correspond: give the ground truth with --gt (and --gt-dst for .vts pairs)",
                src.mesh().n_faces(),
                dst.mesh().n_faces()
            );
            (Correspondence::identity(ns), "identity (shared connectivity)".into())
        }
    })
}

/// The errors of one protocol: test functions `fa` on the source, `fb` their
/// partners on the target. Every error goes through the transfer seam
/// ([`modlat_eval::transfer_errors`] on a [`LatentTransfer`]); `new_solver`
/// makes the de-embedding solver of each transfer.
pub fn protocol(
    a: &ShapeModule,
    b: &ShapeModule,
    fa: &Mat<f64>,
    fb: &Mat<f64>,
    map: &Correspondence,
    new_solver: &dyn Fn() -> anyhow::Result<Box<dyn Deembedder>>,
) -> anyhow::Result<(ProtocolErrors, Mat<f64>)> {
    let efficient = TransportOptions { mode: TransportMode::Efficient, ..Default::default() };
    let self_t = LatentTransfer::new(a, a, &TransportOptions::default(), new_solver()?)?;
    let se = transfer_errors(&self_t, fa.as_ref(), fa.as_ref(), &Correspondence::identity(a.n_vertices()))?;
    let plain = LatentTransfer::new(a, b, &TransportOptions::default(), new_solver()?)?;
    let ce = transfer_errors(&plain, fa.as_ref(), fb.as_ref(), map)?;
    let eff = LatentTransfer::new(a, b, &efficient, new_solver()?)?;
    let ce_eff = transfer_errors(&eff, fa.as_ref(), fb.as_ref(), map)?;
    let (ce_out, eff_out) = (ce.transferred.values.as_ref(), ce_eff.transferred.values.as_ref());
    let diff = column_errors_percent(eff_out, ce_out, ce_out)?;
    let baseline = map_baseline_errors_percent(fa.as_ref(), fb.as_ref(), map)?;
    let reports = &ce.transferred.reports;
    let mut terminations = std::collections::BTreeMap::new();
    for (kind, list) in [("self", &se.transferred.reports), ("cross", reports)] {
        for r in list.iter() {
            *terminations.entry(format!("{kind}: {}", r.termination)).or_insert(0) += 1;
        }
    }
    let n = reports.len().max(1) as f64;
    let errors = ProtocolErrors {
        terminations,
        mean_residual: reports.iter().filter_map(|r| r.residual).sum::<f64>() / n,
        ce_per_function: ce.errors.clone(),
        baseline_per_function: baseline.clone(),
        count: fa.ncols(),
        se: ErrorSummary::of(&se.errors)?,
        ce: ErrorSummary::of(&ce.errors)?,
        ce_efficient: ErrorSummary::of(&ce_eff.errors)?,
        efficient_vs_plain: diff.iter().copied().fold(0.0, f64::max) / 100.0,
        baseline: ErrorSummary::of(&baseline)?,
        converged: reports.iter().filter(|r| r.converged).count(),
        mean_iterations: reports.iter().filter_map(|r| r.iterations).map(|i| i as f64).sum::<f64>() / n,
    };
    Ok((errors, ce.transferred.values))
}

/// Held-out test functions of both shapes and the evaluation, for two loaded
/// shapes; `truth` is the ground-truth correspondence and its description.
pub fn evaluate(
    src: &Shape,
    dst: &Shape,
    train: &str,
    test: &str,
    truth: (&Correspondence, &str),
    method: &modlat::Method,
    quiet: bool,
) -> anyhow::Result<(Evaluation, ShapeModule, ShapeModule)> {
    let (map, baseline) = truth;
    let phase = Phase::start("descriptors", quiet);
    let resolved = parse_spec(train)?.resolve(&src.input())?;
    let (da, db) = (src.descriptors(&resolved)?, dst.descriptors(&resolved)?);
    let (train_cols, ta, tb) = if let Some(n) = test.strip_prefix("holdout:") {
        let n: usize = n.parse().with_context(|| format!("holdout:N needs an integer, got '{n}'"))?;
        let split = holdout_every(&da.columns, n, n / 2)?;
        (split.train, normalized(&da, &split.test)?, normalized(&db, &split.test)?)
    } else {
        let test_resolved = parse_spec(test)?.resolve(&src.input())?;
        let (ga, gb) = (src.descriptors(&test_resolved)?, dst.descriptors(&test_resolved)?);
        let all: Vec<usize> = (0..ga.len()).collect();
        ((0..da.len()).collect(), normalized(&ga, &all)?, normalized(&gb, &all)?)
    };
    phase.done();
    let spec = format!("{}|train={:?}", modlat::spec_key(&resolved), train_cols);
    let (a, ra) = build_module(src.name(), &spec, &da, &train_cols, method)?;
    let (b, rb) = build_module(dst.name(), &spec, &db, &train_cols, method)?;
    let new_solver = || -> anyhow::Result<Box<dyn modlat_deembed::Deembedder>> { Ok(method.solve.solver()) };
    let t0 = std::time::Instant::now();
    let (pa, pb) = (normalized(&da, &train_cols)?, normalized(&db, &train_cols)?);
    let (in_pool, _) = protocol(&a, &b, &pa, &pb, map, &new_solver)?;
    let (held_out, _) = protocol(&a, &b, &ta, &tb, map, &new_solver)?;
    let dropped = Transporter::new(&a, &b, &TransportOptions::default())?.dropped().len();
    let evaluation = Evaluation {
        src: src.name().to_string(),
        dst: dst.name().to_string(),
        n_train: train_cols.len(),
        n_test: ta.ncols(),
        baseline: baseline.to_string(),
        src_module: ra,
        dst_module: rb,
        dropped,
        in_pool,
        held_out,
        transport_seconds: t0.elapsed().as_secs_f64(),
    };
    Ok((evaluation, a, b))
}

/// Prints the error table of an evaluation.
pub fn print_table(e: &Evaluation) {
    println!(
        "{} -> {}: {} training, {} held-out descriptors; baseline: {}",
        e.src, e.dst, e.n_train, e.n_test, e.baseline
    );
    println!(
        "modules: rank {} / {}, cond(E) {:.2e} / {:.2e}, max projection loss {:.2e} / {:.2e}; {} dropped by rank completion",
        e.src_module.rank,
        e.dst_module.rank,
        e.src_module.cond,
        e.dst_module.cond,
        e.src_module.max_projection_loss,
        e.dst_module.max_projection_loss,
        e.dropped
    );
    println!(
        "{:<10} {:>10} {:>10} {:>14} {:>12} {:>10}",
        "protocol", "SE %", "CE %", "CE eff. %", "baseline %", "converged"
    );
    for (name, p) in [("in-pool", &e.in_pool), ("held-out", &e.held_out)] {
        println!(
            "{:<10} {:>10.4} {:>10.4} {:>14.4} {:>12.4} {:>6}/{}",
            name, p.se.mean, p.ce.mean, p.ce_efficient.mean, p.baseline.mean, p.converged, p.count
        );
    }
}

/// Runs `modlat eval-transfer`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let method = super::build::method(&args.module, &args.transport)?;
    let src = load_shape(&args.src, args.module.eigs, &args.shape, args.json)?;
    let dst = load_shape(&args.dst, args.module.eigs, &args.shape, args.json)?;
    let (map, baseline) = correspondence(&src, &dst, args.gt.as_deref(), args.gt_dst.as_deref())?;
    let (e, _, _) = evaluate(&src, &dst, &args.train, &args.test, (&map, &baseline), &method, args.json)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&e)?);
    } else {
        print_table(&e);
    }
    Ok(())
}
