//! `modlat pointmap SRC DST --out MAP`: a point-to-point map from SRC to DST,
//! written as one 1-based DST vertex per SRC vertex, one per line (the
//! `.vts` convention). The methods (`--method`) are those of
//! `modlat::pointmap` (its module docs list them; `docs/experiments/fig7.md`
//! measures them); the default is `shells`. Every map is given a confidence
//! (printed, and in `--json`), with a warning below `modlat::pointmap::CONFIDENCE_WARNING`;
//! `--ply DIR` writes both meshes coloured through the map.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use modlat::Shape;
use modlat::pointmap::{CONFIDENCE_WARNING, Confidence, MatchReport, PointMapMethod, PointMapOptions, point_map};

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
    #[arg(long, value_enum, default_value_t = PointMapMethod::default())]
    method: PointMapMethod,
    /// Size of the functional map of the ZoomOut methods (basis size of the fit, ZoomOut's first k).
    #[arg(long, default_value_t = 50)]
    k: usize,
    /// ZoomOut's last basis size (the ZoomOut methods).
    #[arg(long, default_value_t = 100)]
    k_max: usize,
    /// ZoomOut's growth of k per iteration (the ZoomOut methods).
    #[arg(long, default_value_t = 5)]
    step: usize,
    /// Write SRC and DST coloured through the map into this directory (DST by its own
    /// coordinates, SRC by the colour of its image): a flipped or misplaced part shows at a
    /// glance in MeshLab or Blender.
    #[arg(long)]
    ply: Option<PathBuf>,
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
    confidence: Confidence,
    /// Below the threshold: the map probably holds a flipped or misplaced part.
    low_confidence: bool,
    /// The `shells` method's hypotheses.
    report: Option<MatchReport>,
    zoomout_sizes: Vec<usize>,
    zoomout_changed: Vec<usize>,
    ply: Option<[String; 2]>,
}

/// Runs `modlat pointmap`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let options =
        PointMapOptions { method: args.method, k: args.k, k_max: args.k_max, step: args.step, ..Default::default() };
    if args.k == 0 || args.k > args.k_max || args.step == 0 {
        bail!("need 0 < --k <= --k-max and --step > 0 (got k {}, k-max {}, step {})", args.k, args.k_max, args.step);
    }
    if let Some(dir) = &args.ply {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let quiet = args.json;
    let eigenpairs = args.method.eigenpairs_wanted(&options);
    let phase = Phase::start("spectra", quiet);
    let load = |path: &PathBuf| {
        Shape::load_config(path, eigenpairs, &args.shape).with_context(|| format!("loading {}", path.display()))
    };
    let (src, dst) = rayon::join(|| load(&args.src), || load(&args.dst));
    let (src, dst) = (src?, dst?);
    phase.done();
    let t0 = std::time::Instant::now();
    let phase = Phase::start(format!("point map ({})", args.method.name()), quiet);
    let result = point_map(&src, &dst, &options)?;
    phase.done();
    let seconds = t0.elapsed().as_secs_f64();
    let mut text = String::with_capacity(result.map.from_vertices() * 6);
    for &image in result.map.images() {
        text.push_str(&(image + 1).to_string());
        text.push('\n');
    }
    modlat::io::write_bytes_atomic(&args.out, text.as_bytes())?;
    let ply = match &args.ply {
        Some(dir) => Some(write_pictures(dir, &src, &dst, result.map.images())?),
        None => None,
    };
    let confidence = result.confidence;
    let low = confidence.value < CONFIDENCE_WARNING;
    let summary = Summary {
        src: args.src.display().to_string(),
        dst: args.dst.display().to_string(),
        method: args.method,
        src_vertices: src.n_vertices(),
        dst_vertices: dst.n_vertices(),
        seconds,
        confidence,
        low_confidence: low,
        report: result.report,
        zoomout_sizes: result.zoomout_sizes,
        zoomout_changed: result.zoomout_changed,
        ply,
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
        eprintln!(
            "modlat: confidence {:.2} (fit {:.4}, {:.1} % of the area reversed, {:.0} % of {} covered)",
            confidence.value,
            confidence.fit,
            100.0 * confidence.reversed,
            100.0 * confidence.coverage,
            summary.dst
        );
        if let Some([a, b]) = &summary.ply {
            eprintln!("modlat: wrote {a} and {b}");
        }
    }
    if low {
        eprintln!(
            "modlat: warning: low confidence ({:.2} < {CONFIDENCE_WARNING}): the map probably holds a flipped or \
             misplaced part{}",
            confidence.value,
            if args.ply.is_some() {
                "; look at the PLYs"
            } else {
                "; --ply DIR writes both meshes coloured through it"
            }
        );
    }
    Ok(())
}

/// Writes `<dir>/<dst>.ply` coloured by its own coordinates and `<dir>/<src>.ply` coloured by
/// the colours of its images; returns the two paths.
fn write_pictures(dir: &Path, src: &Shape, dst: &Shape, images: &[usize]) -> anyhow::Result<[String; 2]> {
    let target = modlat::pointmap::coordinate_colours(dst.mesh());
    let pulled: Vec<[u8; 3]> = images.iter().map(|&j| target[j]).collect();
    let name = |shape: &Shape, role: &str| dir.join(format!("{}.{role}.ply", shape.name()));
    let (a, b) = (name(src, "src"), name(dst, "dst"));
    fn options(rgb: &[[u8; 3]]) -> modlat::io::PlyOptions<'_> {
        modlat::io::PlyOptions { binary: true, rgb: Some(rgb), ..Default::default() }
    }
    modlat::io::write_ply(&a, src.mesh(), &options(&pulled))?;
    modlat::io::write_ply(&b, dst.mesh(), &options(&target))?;
    Ok([a.display().to_string(), b.display().to_string()])
}
