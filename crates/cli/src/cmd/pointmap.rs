//! `modlat pointmap SRC DST --out MAP`: a point-to-point map from SRC to DST,
//! written as one 1-based DST vertex per SRC vertex, one per line (the
//! `.vts` convention). The methods (`--method`) are those of
//! `modlat::pointmap` (its module docs list them; `docs/experiments/fig7.md`
//! measures them); the default is `fmap-orient-zoomout`.

use std::path::PathBuf;

use anyhow::{Context, bail};
use modlat::Shape;
use modlat::pointmap::{PointMapMethod, PointMapOptions, PointMapResult, point_map};

use crate::progress::Phase;

/// Arguments of `modlat pointmap`.
#[derive(clap::Args)]
pub struct Args {
    /// Mesh the map goes from.
    src: PathBuf,
    /// Mesh the map goes to.
    dst: PathBuf,
    /// Output file: line i holds the 1-based DST vertex of SRC vertex i.
    #[arg(long)]
    out: PathBuf,
    /// How the map is computed.
    #[arg(long, value_enum, default_value = "fmap-orient-zoomout")]
    method: PointMapMethod,
    /// Size of the functional map (basis size of the fit, ZoomOut's first k).
    #[arg(long, default_value_t = 50)]
    k: usize,
    /// ZoomOut's last basis size (eigenpairs computed per shape).
    #[arg(long, default_value_t = 100)]
    k_max: usize,
    /// ZoomOut's growth of k per iteration.
    #[arg(long, default_value_t = 5)]
    step: usize,
    #[command(flatten)]
    shape: modlat::ShapeConfig,
    /// Print a summary as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// What `modlat pointmap` did.
#[derive(Debug, serde::Serialize)]
struct Summary {
    src: String,
    dst: String,
    method: PointMapMethod,
    src_vertices: usize,
    dst_vertices: usize,
    seconds: f64,
    zoomout_sizes: Vec<usize>,
    zoomout_changed: Vec<usize>,
}

/// Runs `modlat pointmap`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let options = PointMapOptions { method: args.method, k: args.k, k_max: args.k_max, step: args.step };
    if args.k == 0 || args.k > args.k_max || args.step == 0 {
        bail!("need 0 < --k <= --k-max and --step > 0 (got k {}, k-max {}, step {})", args.k, args.k_max, args.step);
    }
    let quiet = args.json;
    let phase = Phase::start("spectra", quiet);
    let load = |path: &PathBuf| {
        Shape::load_config(path, args.k_max, &args.shape).with_context(|| format!("loading {}", path.display()))
    };
    let (src, dst) = rayon::join(|| load(&args.src), || load(&args.dst));
    let (src, dst) = (src?, dst?);
    phase.done();
    let t0 = std::time::Instant::now();
    let phase = Phase::start(format!("point map ({})", args.method.name()), quiet);
    let PointMapResult { map, zoomout_sizes: sizes, zoomout_changed: changed } = point_map(&src, &dst, &options)?;
    phase.done();
    let seconds = t0.elapsed().as_secs_f64();
    let mut text = String::with_capacity(map.from_vertices() * 6);
    for &image in map.images() {
        text.push_str(&(image + 1).to_string());
        text.push('\n');
    }
    std::fs::write(&args.out, text).with_context(|| format!("writing {}", args.out.display()))?;
    let summary = Summary {
        src: args.src.display().to_string(),
        dst: args.dst.display().to_string(),
        method: args.method,
        src_vertices: src.n_vertices(),
        dst_vertices: dst.n_vertices(),
        seconds,
        zoomout_sizes: sizes,
        zoomout_changed: changed,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        eprintln!(
            "modlat: wrote {} ({} vertices of {} mapped to {}, {:.1} s)",
            args.out.display(),
            summary.src_vertices,
            summary.src,
            summary.dst,
            seconds
        );
    }
    Ok(())
}
