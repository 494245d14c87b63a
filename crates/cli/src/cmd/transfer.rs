//! `modlat transfer`: transports functions from one module's shape to another's.
//!
//! `--via latent` (the default) carries them through the two modules' latent
//! spaces; `--via pointmap --map MAP` pulls them back along a point map from
//! the target to the source (MAP as `modlat pointmap DST SRC` writes it: line
//! j holds the 1-based source vertex of target vertex j), `g[j] = f[MAP[j]]`,
//! and needs no module.

use std::path::PathBuf;

use modlat_io::{NpyArray, read_npy, write_npy};

use super::build::{TransportArgs, load_module, method};

/// Arguments of `modlat transfer`.
#[derive(clap::Args)]
pub struct Args {
    /// Source module (`.mlsm`; `--via latent`).
    #[arg(long, required_if_eq("via", "latent"))]
    from: Option<PathBuf>,
    /// Target module (`.mlsm`; `--via latent`).
    #[arg(long, required_if_eq("via", "latent"))]
    to: Option<PathBuf>,
    /// How the functions travel.
    #[arg(long, value_enum, default_value = "latent")]
    via: Via,
    /// Point map from the target to the source (`--via pointmap`), 1-based,
    /// one line per target vertex (`modlat pointmap DST SRC --out MAP`).
    #[arg(long, required_if_eq("via", "pointmap"))]
    map: Option<PathBuf>,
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

/// The routes of `modlat transfer`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Via {
    /// Through the two modules' latent spaces.
    Latent,
    /// Along a point map (`--map`).
    Pointmap,
}

/// `--via pointmap`: `g[j] = f[map[j]]`.
fn along_pointmap(args: &Args, array: &NpyArray, rows: usize, cols: usize) -> anyhow::Result<()> {
    let Some(path) = &args.map else { anyhow::bail!("--via pointmap needs --map") };
    let images = modlat_io::read_index_map(path)?;
    let map = modlat_transfer::PointMap::new(images, rows)
        .map_err(|e| anyhow::anyhow!("{}: {e} (the input has {rows} rows)", path.display()))?;
    let f = faer::Mat::from_fn(rows, cols, |i, j| array.data[i * cols + j]);
    let g = map.pull_back(f.as_ref())?;
    let n = g.nrows();
    let data: Vec<f64> = (0..n * cols).map(|k| g[(k / cols, k % cols)]).collect();
    let out = if array.shape.len() == 1 { NpyArray::new(vec![n], data)? } else { NpyArray::matrix(n, cols, data)? };
    write_npy(&args.out, &out)?;
    if args.json {
        let summary = serde_json::json!({ "via": "pointmap", "map": path.display().to_string(), "functions": cols, "target_vertices": n });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!("{cols} functions pulled back along {} to {n} vertices -> {}", path.display(), args.out.display());
    }
    Ok(())
}

/// Runs `modlat transfer`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let array = read_npy(&args.input)?;
    let (rows, cols) = match array.shape.as_slice() {
        [n] => (*n, 1),
        [n, m] => (*n, *m),
        other => anyhow::bail!("{}: expected a 1-D or 2-D array, found shape {other:?}", args.input.display()),
    };
    if args.via == Via::Pointmap {
        return along_pointmap(&args, &array, rows, cols);
    }
    let (Some(from), Some(to)) = (&args.from, &args.to) else {
        anyhow::bail!("--via latent needs --from and --to modules")
    };
    let method = method(&super::build::ModuleArgs::default(), &args.method)?;
    let a = load_module(from, None)?;
    let b = load_module(to, Some(a.spec()))?;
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
