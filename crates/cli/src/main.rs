//! `modlat`: the command-line interface of the modlat workspace.
//!
//! One subcommand per file under `cmd/`; each parses its own arguments
//! (a clap `Args` struct) and returns `anyhow::Result<()>`. Errors print as
//! one line on stderr and exit with status 1; progress goes to stderr, results
//! to stdout (JSON with `--json`).

mod cmd;
mod progress;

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
    /// Run the main job on two meshes (by default the fixture wolves).
    Demo(cmd::demo::Args),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info(args) => cmd::info::run(args),
        Command::Spectrum(args) => cmd::spectrum::run(args),
        Command::Demo(args) => cmd::demo::run(args),
    };
    if let Err(error) = result {
        // One line: the chain of causes joined by ": ".
        let chain: Vec<String> = error.chain().map(|c| c.to_string()).collect();
        eprintln!("modlat: error: {}", chain.join(": "));
        std::process::exit(1);
    }
}
