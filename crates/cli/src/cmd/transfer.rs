//! `modlat transfer`: transports functions from one module's shape to another's.

use std::path::PathBuf;

use modlat_io::{NpyArray, read_npy, write_npy};

use super::build::{TransportArgs, load_module, method};

/// Arguments of `modlat transfer`.
#[derive(clap::Args)]
pub struct Args {
    /// Source module (`.mlsm`).
    #[arg(long)]
    from: PathBuf,
    /// Target module (`.mlsm`).
    #[arg(long)]
    to: PathBuf,
    /// Functions on the source, `.npy` of shape |V_A| × m (or |V_A|).
    #[arg(long)]
    input: PathBuf,
    /// Output `.npy`, |V_B| × m.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    method: TransportArgs,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `modlat transfer`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let method = method(&super::build::ModuleArgs::default(), &args.method)?;
    let a = load_module(&args.from, None)?;
    let b = load_module(&args.to, Some(a.spec()))?;
    let array = read_npy(&args.input)?;
    let (rows, cols) = match array.shape.as_slice() {
        [n] => (*n, 1),
        [n, m] => (*n, *m),
        other => anyhow::bail!("{}: expected a 1-D or 2-D array, found shape {other:?}", args.input.display()),
    };
    anyhow::ensure!(
        rows == a.n_vertices(),
        "{} has {rows} rows but the source shape has {} vertices",
        args.input.display(),
        a.n_vertices()
    );
    let f = faer::Mat::from_fn(rows, cols, |i, j| array.data[i * cols + j]);
    let start = std::time::Instant::now();
    let transfer = modlat::transfer(&a, &b, &method)?;
    let bar = crate::progress::Bar::new(args.json);
    let moved = transfer.transfer_observed(f.as_ref(), &bar)?;
    bar.finish();
    let seconds = start.elapsed().as_secs_f64();
    let (g, reports, t) = (moved.values, moved.reports, transfer.transporter());
    let n = g.nrows();
    let data: Vec<f64> = (0..n * cols).map(|k| g[(k / cols, k % cols)]).collect();
    let out = if array.shape.len() == 1 { NpyArray::new(vec![n], data)? } else { NpyArray::matrix(n, cols, data)? };
    write_npy(&args.out, &out)?;
    let converged = reports.iter().filter(|r| r.converged).count();
    let max_residual = reports.iter().filter_map(|r| r.residual).fold(0.0, f64::max);
    let mean_iterations =
        reports.iter().filter_map(|r| r.iterations).map(|i| i as f64).sum::<f64>() / reports.len().max(1) as f64;
    let range = match moved.range {
        modlat::ValueRange::MappedBackToInput => {
            "each function normalised to [0, 1] as the module's training descriptors were, carried, and mapped back to its own [min, max]"
        }
        modlat::ValueRange::AsInput => "the input's units (the module was built without normalisation)",
        modlat::ValueRange::Normalized => "normalised to [0, 1]",
    };
    if args.json {
        let summary = serde_json::json!({
            "from": a.name(), "to": b.name(), "functions": cols, "dropped": t.dropped(),
            "converged": converged, "max_residual": max_residual, "mean_iterations": mean_iterations,
            "range": moved.range, "seconds": seconds, "reports": reports,
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{} -> {}: {cols} functions in {seconds:.3} s; {} of {} descriptors kept by rank completion; \
             {converged}/{cols} de-embeddings converged (mean {mean_iterations:.1} iterations, max residual {max_residual:.2e}); \
             values: {range} -> {}",
            a.name(),
            b.name(),
            t.kept().len(),
            a.n_descriptors(),
            args.out.display()
        );
    }
    Ok(())
}
