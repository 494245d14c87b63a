//! `modlat transfer-seg`: carries a per-face segmentation (PSB `.seg`) from
//! one mesh to another (paper §4.2): the part indicators go through a point
//! map of the classical functional map or through the latent spaces, the
//! argmax gives the initial labelling and the post-processing repairs it.
//! Label ids of the output are those of the source file.

use std::path::PathBuf;

use anyhow::Context;
use faer::Mat;
use modlat_fmap::{FmapOptions, FunctionalMap, point_map};
use modlat_io::{Colormap, PlyOptions, read_segmentation, write_ply, write_segmentation};
use modlat_segment::{
    IndicatorKind, PostProcessOptions, SegmentTransferOptions, TransferredSegmentation, transfer_segmentation,
};
use modlat_transfer::{PointMap, PullBack};

use super::build::{ModuleArgs, TransportArgs, build_module, load_shape, parse_spec};
use crate::progress::Phase;

/// How the part indicators travel from the source to the target.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Route {
    /// Pull-back along the point map of the classical functional map
    /// (descriptor preservation + Laplacian commutativity, nearest neighbours
    /// in the spectral embedding).
    Pointmap,
    /// Transport through the two shapes' latent spaces (paper Eq. 8).
    Latent,
}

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
    #[arg(long = "method", value_enum, default_value_t = Route::Pointmap)]
    route: Route,
    /// Keep the plain argmax labelling (skip the §4.2 post-processing).
    #[arg(long)]
    no_postprocess: bool,
    /// Components under this fraction of the target's vertices become unlabelled.
    #[arg(long, default_value_t = PostProcessOptions::default().small_fraction)]
    small: f64,
    /// Components over this fraction of the target's vertices are fixed.
    #[arg(long, default_value_t = PostProcessOptions::default().large_fraction)]
    large: f64,
    /// Spare the largest component of every label from the small-component
    /// rule (not in the paper: it keeps parts under 5 % of the target).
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
    #[arg(long, default_value_t = 20)]
    fmap_k: usize,
    #[command(flatten)]
    method: ModuleArgs,
    #[command(flatten)]
    transport: TransportArgs,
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
    let src = load_shape(&args.src, args.method.eigs, quiet)?;
    let dst = load_shape(&args.dst, args.method.eigs, quiet)?;
    let labels = read_segmentation(&args.labels)?;
    anyhow::ensure!(
        labels.len() == src.mesh().n_faces(),
        "{} has {} labels but {} has {} faces",
        args.labels.display(),
        labels.len(),
        args.src.display(),
        src.mesh().n_faces()
    );
    let phase = Phase::start("descriptors", quiet);
    let resolved = parse_spec(&args.train)?.resolve(&src.input())?;
    let (da, db) = (src.descriptors(&resolved)?, dst.descriptors(&resolved)?);
    phase.done();
    let options = SegmentTransferOptions {
        indicators: if args.hard_indicators { IndicatorKind::Hard } else { IndicatorKind::AreaShares },
        postprocess: (!args.no_postprocess).then_some(PostProcessOptions {
            small_fraction: args.small,
            large_fraction: args.large,
            keep_largest_per_label: args.keep_largest,
            ..PostProcessOptions::default()
        }),
    };
    let start = std::time::Instant::now();
    let phase = Phase::start(format!("transfer ({:?})", args.route), quiet);
    let out: TransferredSegmentation = match args.route {
        Route::Pointmap => {
            let norm = |d: &modlat_descriptors::Descriptors| -> anyhow::Result<Mat<f64>> {
                Ok(modlat_dictionary::min_max_normalize(d.values.as_ref())?)
            };
            let (fa, fb) = (norm(&da)?, norm(&db)?);
            let fmap_options = FmapOptions::with_k(args.fmap_k);
            let (fmap, _) = FunctionalMap::fit(src.spectrum(), dst.spectrum(), fa.as_ref(), fb.as_ref(), &fmap_options)
                .context("fitting the functional map")?;
            let images = point_map(src.spectrum(), dst.spectrum(), &fmap).context("recovering the point map")?;
            let map = PointMap::new(images, src.mesh().n_vertices())?;
            transfer_segmentation(&PullBack::new(map), src.mesh(), &labels, dst.mesh(), &options)?
        }
        Route::Latent => {
            let spec = modlat::spec_key(&resolved);
            let all: Vec<usize> = (0..da.len()).collect();
            let (a, _) = build_module(src.name(), &spec, &da, &all, &method)?;
            let (b, _) = build_module(dst.name(), &spec, &db, &all, &method)?;
            let route = modlat::transfer(&a, &b, &method)?;
            transfer_segmentation(&route, src.mesh(), &labels, dst.mesh(), &options)?
        }
    };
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
            "method": args.route, "labels": out.labels.ids(), "labels_present": present,
            "postprocess": out.postprocess, "seconds": seconds, "out": args.out.display().to_string(),
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        let pp = match &out.postprocess {
            Some(r) => format!(
                "post-processing: {} components, {} small, {} fixed, {} violations, {} vertices relabelled",
                r.components, r.small, r.fixed, r.violations, r.changed_vertices
            ),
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
