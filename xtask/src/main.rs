//! `cargo xtask`: the experiment runner of the modlat workspace.
//!
//! One subcommand per experiment of the paper, one module each; every
//! experiment reads shapes from a data directory (default `../shared/data`),
//! its parameters from a TOML file (default `xtask/config/<name>.toml`,
//! `[full]` or, with `--quick`, `[quick]`), reports progress on stderr and
//! writes `docs/experiments/<name>.md` and `<name>.json` (plus plots;
//! `--quick` writes to `target/experiments-quick/` instead).
//!
//! ```text
//! cargo xtask table1 [--data DIR] [--config FILE] [--quick]
//! cargo xtask fig2   [--data DIR] [--config FILE] [--quick]
//! cargo xtask table3 [--data DIR] [--config FILE] [--quick]
//! cargo xtask fig10  [--config FILE] [--quick]   (generates its data)
//! cargo xtask video-data [--size N] [--out DIR]
//! cargo xtask fig8   [--data DIR] [--config FILE] [--quick]
//! cargo xtask fig7   [--data DIR] [--config FILE] [--quick]
//! cargo xtask table2 [--data DIR] [--config FILE] [--quick]
//! cargo xtask collection [--data DIR] [--config FILE] [--quick]
//! cargo xtask test   [--rust-only | --python-only]   (cargo tests, then pytest in target/venv)
//! cargo xtask check-pages [--dir DIR]   (every number of a generated page is in its JSON)
//! ```

mod collection;
mod common;
mod fig10;
mod fig2;
mod fig7;
mod fig8;
mod method;
mod pages;
mod paper;
mod render;
mod table1;
mod table2;
mod table3;
mod test;
mod video;

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Experiment runner: regenerates the paper's tables and figures.
#[derive(Parser)]
#[command(name = "xtask")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Options shared by every experiment.
#[derive(Args, Clone, Debug)]
pub struct ExperimentArgs {
    /// Data directory (default: `$MODLAT_DATA`, else `<workspace>/../shared/data`).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Parameter file (default: `xtask/config/<experiment>.toml`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Run the small subset (the `[quick]` table of the config), about a minute.
    #[arg(long)]
    pub quick: bool,
    /// Output directory (default: `docs/experiments`; with `--quick`, `target/experiments-quick`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Table 1: self- and cross-errors on TOSCA, ours vs functional maps, floor and identity.
    Table1(ExperimentArgs),
    /// Figure 2: errors against the number of training HKS for diffusion / PCA / MDS / LLE.
    Fig2(ExperimentArgs),
    /// Table 3: time to build maps among n shapes, plain and efficient transport.
    Table3(ExperimentArgs),
    /// Figure 10: video interpolation / extrapolation (arm from boxes), PSNR and SSIM.
    Fig10(ExperimentArgs),
    /// The video sequences of §4.2 (arm and boxes, 200 frames), rendered under `target/video`.
    VideoData(video::VideoDataArgs),
    /// Figure 8: segmentation transfer on the Princeton Segmentation Benchmark (latent, point map, humans).
    Fig8(ExperimentArgs),
    /// Figure 7: point-to-point maps (paper protocol, functional maps, ZoomOut, pyFM), mean geodesic error.
    Fig7(ExperimentArgs),
    /// Table 2: HKS / WKS transported on latent spaces of contextual features (PSB), SE and CE; Figs 4 and 6.
    Table2(ExperimentArgs),
    /// Maps across a collection: pairwise, added one at a time, after sync, HG13; confidence and function transfer.
    Collection(ExperimentArgs),
    /// The whole test suite: `cargo test --release --workspace --locked`, then the Python package's pytest in target/venv.
    Test(test::TestArgs),
    /// Checks that every number of each generated page (docs/experiments/*.md) is a number of its JSON.
    CheckPages(pages::CheckArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Table1(args) => table1::run(&args),
        Command::Fig2(args) => fig2::run(&args),
        Command::Table3(args) => table3::run(&args),
        Command::Fig10(args) => fig10::run_experiment(&args),
        Command::VideoData(args) => video::run(&args),
        Command::Fig8(args) => fig8::run(&args),
        Command::Fig7(args) => fig7::run(&args),
        Command::Table2(args) => table2::run(&args),
        Command::Collection(args) => collection::run(&args),
        Command::Test(args) => test::run_tests(&args),
        Command::CheckPages(args) => pages::run(&args),
    };
    if let Err(error) = result {
        let chain: Vec<String> = error.chain().map(|c| c.to_string()).collect();
        eprintln!("xtask: error: {}", chain.join(": "));
        std::process::exit(1);
    }
}
