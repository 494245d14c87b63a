//! `modlat`: the command-line interface of the modlat workspace.
//!
//! One subcommand per file under `cmd/`; each parses its own arguments
//! (a clap `Args` struct) and returns `anyhow::Result<()>`. Errors print as
//! one line on stderr and exit with status 1; progress goes to stderr, results
//! to stdout (JSON with `--json`).

mod cmd;
mod progress;
mod spectrum_file;

use clap::{Parser, Subcommand};

/// Shape correspondence through modular latent spaces.
#[derive(Parser)]
#[command(name = "modlat", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the validation report of a mesh.
    Info(cmd::info::Args),
    /// Compute the k smallest Laplace–Beltrami eigenpairs and write them as .npz.
    Spectrum(cmd::spectrum::Args),
    /// Compute descriptor functions (HKS, WKS, SI-HKS, curvature) and write them as .npy.
    Descriptors(cmd::descriptors::Args),
    /// Run the main job on two meshes (by default the fixture wolves).
    Demo(cmd::demo::Args),
    /// Build one shape's module (.mlsm) from its mesh and a training descriptor spec.
    Build(cmd::build::Args),
    /// Add shapes to / list / check a collection of modules sharing one descriptor spec.
    Collection(cmd::collection::Args),
    /// Transport functions (.npy, |V_A| x m) from one module's shape to another's.
    Transfer(cmd::transfer::Args),
    /// Self- and cross-errors of descriptor transfer between two meshes (in-pool, held-out, baseline).
    EvalTransfer(cmd::eval_transfer::Args),
    /// Carry a per-face segmentation (.seg) from one mesh to another (point map or latent spaces).
    TransferSeg(cmd::transfer_seg::Args),
    /// A point-to-point map SRC → DST (one 1-based DST vertex per SRC vertex, the .vts convention).
    Pointmap(cmd::pointmap::Args),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info(args) => cmd::info::run(args),
        Command::Spectrum(args) => cmd::spectrum::run(args),
        Command::Descriptors(args) => cmd::descriptors::run(args),
        Command::Demo(args) => cmd::demo::run(args),
        Command::Build(args) => cmd::build::run(args),
        Command::Collection(args) => cmd::collection::run(args),
        Command::Transfer(args) => cmd::transfer::run(args),
        Command::EvalTransfer(args) => cmd::eval_transfer::run(args),
        Command::TransferSeg(args) => cmd::transfer_seg::run(args),
        Command::Pointmap(args) => cmd::pointmap::run(args),
    };
    if let Err(error) = result {
        // One line: the chain of causes joined by ": ", skipping causes that
        // an outer message already spells out.
        let mut line = String::new();
        for cause in error.chain() {
            let text = cause.to_string();
            if !line.contains(&text) {
                if !line.is_empty() {
                    line.push_str(": ");
                }
                line.push_str(&text);
            }
        }
        eprintln!("modlat: error: {line}");
        let code = error.downcast_ref::<cmd::info::ExitStatus>().map_or(1, |e| e.code);
        std::process::exit(code);
    }
}
