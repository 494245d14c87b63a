//! `modlat transfer`: transports functions from one module's shape to another's.

use std::path::PathBuf;

use modlat_io::{NpyArray, read_npy, write_npy};
use modlat_latent::{TransportMode, TransportOptions, Transporter};

use super::build::{MethodArgs, load_module};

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
    /// Use the §3.6 efficient (diagonal) transport.
    #[arg(long)]
    efficient: bool,
    #[command(flatten)]
    method: MethodArgs,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `modlat transfer`.
pub fn run(args: Args) -> anyhow::Result<()> {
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
    let mode = if args.efficient { TransportMode::Efficient } else { TransportMode::Plain };
    let start = std::time::Instant::now();
    let t = Transporter::new(&a, &b, &TransportOptions { mode, ..Default::default() })?;
    let solver = args.method.solver()?;
    let (g, reports) = t.transport_batch(f.as_ref(), solver.as_ref())?;
    let seconds = start.elapsed().as_secs_f64();
    let n = g.nrows();
    let data: Vec<f64> = (0..n * cols).map(|k| g[(k / cols, k % cols)]).collect();
    let out = if array.shape.len() == 1 { NpyArray::new(vec![n], data)? } else { NpyArray::matrix(n, cols, data)? };
    write_npy(&args.out, &out)?;
    let converged = reports.iter().filter(|r| r.termination.converged()).count();
    let max_residual = reports.iter().map(|r| r.residual).fold(0.0, f64::max);
    let mean_iterations = reports.iter().map(|r| r.iterations as f64).sum::<f64>() / reports.len().max(1) as f64;
    if args.json {
        let summary = serde_json::json!({
            "from": a.name(), "to": b.name(), "functions": cols, "dropped": t.dropped(),
            "converged": converged, "max_residual": max_residual, "mean_iterations": mean_iterations,
            "seconds": seconds, "reports": reports,
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{} -> {}: {cols} functions in {seconds:.3} s; {} of {} descriptors kept by rank completion; \
             {converged}/{cols} de-embeddings converged (mean {mean_iterations:.1} iterations, max residual {max_residual:.2e}) -> {}",
            a.name(),
            b.name(),
            t.kept().len(),
            a.n_descriptors(),
            args.out.display()
        );
    }
    Ok(())
}
