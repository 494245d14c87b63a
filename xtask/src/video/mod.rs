//! The video data of paper §4.2 (Fig. 9), generated here: two rigged 2D
//! meshes (an arm and two hinged boxes) animated in sync over 200 frames
//! ([`rig`]), rendered to antialiased grayscale images ([`render`]); image
//! quality metrics ([`metrics`]) and image files ([`images`]).
//!
//! `cargo xtask video-data [--size N] [--out DIR]` writes both sequences
//! under `target/video/` (default): `boxes.npy` and `arm.npy` (pixels ×
//! frames, row-major pixels, values in [0, 1]), every frame as a PNG and
//! both side by side as `video.gif`.

pub mod images;
pub mod metrics;
pub mod render;
pub mod rig;

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use crate::common::workspace_root;
use images::{Gray, write_gif, write_png};
use render::{Rig, Sequence};

/// Options of `cargo xtask video-data`.
#[derive(Args, Clone, Debug)]
pub struct VideoDataArgs {
    /// Image side in pixels.
    #[arg(long, default_value_t = 128)]
    pub size: usize,
    /// Output directory (default: `target/video`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Renders both sequences and writes them.
pub fn run(args: &VideoDataArgs) -> Result<()> {
    let out = args.out.clone().unwrap_or_else(|| workspace_root().join("target").join("video"));
    let mut sequences = Vec::new();
    for rig in [Rig::Boxes, Rig::Arm] {
        let seq = Sequence::render(rig, args.size)?;
        let dir = out.join(rig.name());
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        for (f, frame) in seq.frames.iter().enumerate() {
            let image = Gray { width: seq.size, height: seq.size, pixels: frame.clone() };
            write_png(&dir.join(format!("{f:03}.png")), &image)?;
        }
        let m = seq.matrix();
        let data: Vec<f64> =
            (0..m.nrows()).flat_map(|i| (0..m.ncols()).map(move |j| (i, j))).map(|(i, j)| m[(i, j)]).collect();
        let array = modlat_io::NpyArray::matrix(m.nrows(), m.ncols(), data)?;
        let npy = out.join(format!("{}.npy", rig.name()));
        modlat_io::write_npy(&npy, &array)?;
        println!("wrote {} ({} × {}) and {}/*.png", npy.display(), m.nrows(), m.ncols(), dir.display());
        sequences.push(seq);
    }
    let size = args.size;
    let frames: Vec<Gray> = (0..rig::FRAMES)
        .map(|f| {
            let mut canvas = Gray::new(2 * size, size);
            for (k, seq) in sequences.iter().enumerate() {
                canvas.blit(&Gray { width: size, height: size, pixels: seq.frames[f].clone() }, k * size, 0);
            }
            canvas
        })
        .collect();
    let gif = out.join("video.gif");
    write_gif(&gif, &frames, 4)?;
    println!("wrote {}", gif.display());
    Ok(())
}
