//! `modlat transfer-seg`: carries a per-face segmentation (PSB `.seg`) from
//! one mesh to another (paper §4.2) by `modlat::segmentation::transfer_labels`:
//! the part indicators go through a point map or through the latent spaces,
//! the argmax gives the initial labelling and a cleanup repairs it (the
//! defaults are those of `SegmentationOptions`; the paper's post-processing
//! on request).
//! Label ids of the output are those of the source file.

use std::path::PathBuf;

use modlat::segment::{PostProcessOptions, RefineOptions};
use modlat::segmentation::{Cleanup, SegmentationOptions, SegmentationRoute, transfer_labels};
use modlat_io::{Colormap, PlyOptions, read_segmentation, write_ply, write_segmentation};

use super::build::{ModuleArgs, TransportArgs, load_shape};
use crate::progress::Phase;

/// Arguments of `modlat transfer-seg`.
#[derive(clap::Args)]
pub struct Args {
    /// Source mesh (the one the labels belong to).
    src: PathBuf,
    /// Target mesh.
    dst: PathBuf,
    /// The source's segmentation: one label per face (`.seg`).
    #[arg(long)]
    labels: PathBuf,
    /// Output segmentation of the target (`.seg`, the source's label ids).
    #[arg(long)]
    out: PathBuf,
    /// Route of the indicator functions.
    #[arg(long = "method", value_enum, default_value_t = SegmentationOptions::default().route)]
    route: SegmentationRoute,
    /// Cleanup of the argmax labelling.
    #[arg(long, value_enum, default_value_t = SegmentationOptions::default().cleanup)]
    post: Cleanup,
    /// Diffusion time of `--post refine`, a fraction of the target's area.
    #[arg(long, default_value_t = SegmentationOptions::default().refine.time)]
    refine_time: f64,
    /// Diffusion steps of `--post refine` (argmax between steps).
    #[arg(long, default_value_t = SegmentationOptions::default().refine.steps)]
    refine_steps: usize,
    /// Keep the plain argmax labelling (the same as `--post none`).
    #[arg(long)]
    no_postprocess: bool,
    /// Components under this fraction of the target's vertices become unlabelled.
    #[arg(long, default_value_t = PostProcessOptions::default().small_fraction)]
    small: f64,
    /// Components over this fraction of the target's vertices are fixed.
    #[arg(long, default_value_t = PostProcessOptions::default().large_fraction)]
    large: f64,
    /// The same as `--post keep`.
    #[arg(long)]
    keep_largest: bool,
    /// Carry 0/1 indicators of per-vertex labels instead of area shares.
    #[arg(long)]
    hard_indicators: bool,
    /// Descriptor spec (scales resolved on the source): the latent spaces'
    /// training set, and the functional map's descriptors.
    #[arg(long, default_value = "hks:50,wks:50,curv:50")]
    train: String,
    /// Basis size of the functional map (needs `--eigs` at least this large);
    /// 20 transferred PSB segmentations better than 30 or 60
    /// (docs/experiments.md, Figure 8).
    #[arg(long, default_value_t = SegmentationOptions::default().fmap_k)]
    fmap_k: usize,
    /// Last basis size of ZoomOut (from `--fmap-k` by 10; capped at `--eigs`).
    #[arg(long, default_value_t = SegmentationOptions::default().zoomout_to)]
    zoomout_to: usize,
    #[command(flatten)]
    method: ModuleArgs,
    #[command(flatten)]
    transport: TransportArgs,
    #[command(flatten)]
    shape: modlat::ShapeConfig,
    /// Also write the target coloured by label as PLY.
    #[arg(long)]
    ply: Option<PathBuf>,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// A colour per label for the PLY: the label's rank spread by the golden ratio over [0, 1].
pub fn label_scalar(labels: &[usize]) -> Vec<f64> {
    let mut ids = labels.to_vec();
    ids.sort_unstable();
    ids.dedup();
    labels.iter().map(|l| ids.binary_search(l).map_or(0.0, |r| (r as f64 * 0.618_034).fract())).collect()
}

/// Runs `modlat transfer-seg`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let quiet = args.json;
    let method = super::build::method(&args.method, &args.transport)?;
    if args.shape.laplacian == modlat_laplace::LaplacianKind::Robust {
        for path in [&args.src, &args.dst] {
            // A `.seg` holds one label per face: a point cloud has none to give or take.
            anyhow::ensure!(
                !modlat_io::read_raw(path)?.faces.is_empty(),
                "{} has no faces: segmentation transfer needs meshes (a .seg holds one label per face)",
                path.display()
            );
        }
    }
    let src = load_shape(&args.src, args.method.eigs, &args.shape, quiet)?;
    let dst = load_shape(&args.dst, args.method.eigs, &args.shape, quiet)?;
    let labels = read_segmentation(&args.labels)?;
    anyhow::ensure!(
        labels.len() == src.mesh().n_faces(),
        "{} has {} labels but {} has {} faces",
        args.labels.display(),
        labels.len(),
        args.src.display(),
        src.mesh().n_faces()
    );
    let cleanup = if args.no_postprocess {
        Cleanup::None
    } else if args.keep_largest {
        Cleanup::Keep
    } else {
        args.post
    };
    let options = SegmentationOptions {
        route: args.route,
        cleanup,
        paper: PostProcessOptions { small_fraction: args.small, large_fraction: args.large, ..Default::default() },
        hard_indicators: args.hard_indicators,
        train: args.train.clone(),
        fmap_k: args.fmap_k,
        zoomout_to: args.zoomout_to,
        refine: RefineOptions {
            time: args.refine_time,
            steps: args.refine_steps,
            ..SegmentationOptions::default().refine
        },
        ..SegmentationOptions::default()
    };
    let start = std::time::Instant::now();
    let phase = Phase::start(format!("transfer ({:?})", args.route), quiet);
    let out = transfer_labels(&src, &dst, &labels, &options, &method)?;
    phase.done();
    let seconds = start.elapsed().as_secs_f64();
    write_segmentation(&args.out, &out.face_labels)?;
    if let Some(ply) = &args.ply {
        let scalar = label_scalar(&out.vertex_labels);
        let ply_options = PlyOptions {
            scalar: Some(&scalar),
            colormap: Colormap::Viridis,
            range: Some((0.0, 1.0)),
            ..Default::default()
        };
        write_ply(ply, dst.mesh(), &ply_options)?;
    }
    let present = {
        let mut l = out.face_labels.clone();
        l.sort_unstable();
        l.dedup();
        l.len()
    };
    if args.json {
        let summary = serde_json::json!({
            "src": args.src.display().to_string(), "dst": args.dst.display().to_string(),
            "method": args.route, "post": cleanup, "labels": out.labels.ids(), "labels_present": present,
            "postprocess": out.postprocess, "seconds": seconds, "out": args.out.display().to_string(),
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        let pp = match &out.postprocess {
            Some(r) => format!(
                "post-processing: {} components, {} small, {} fixed, {} violations, {} vertices relabelled",
                r.components, r.small, r.fixed, r.violations, r.changed_vertices
            ),
            None if cleanup == Cleanup::Clean => "cleanup: largest component of every label".into(),
            None if cleanup == Cleanup::Refine => {
                "cleanup: boundaries refined on the creases, largest component of every label".into()
            }
            None => "no post-processing".into(),
        };
        println!(
            "{} -> {} ({:?}): {present} of {} labels on the target in {seconds:.2} s; {pp} -> {}",
            src.name(),
            dst.name(),
            args.route,
            out.labels.len(),
            args.out.display()
        );
    }
    Ok(())
}
