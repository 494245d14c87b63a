//! `modlat demo`: the README's main job on two meshes (by default the fixture
//! wolves): validate both, compute their spectra, then (see
//! [`transfer_demo`]) build the shape modules and transfer functions.

use std::path::{Path, PathBuf};

use anyhow::Context;
use modlat_laplace::SpectrumOptions;

use crate::cmd::spectrum::{Seconds, Summary, compute, load_mesh, print_summary};

/// Arguments of `modlat demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Source mesh (default: fixtures/wolf0.off).
    #[arg(long)]
    pub source: Option<PathBuf>,
    /// Target mesh, in vertex correspondence with the source (default: fixtures/wolf1.off).
    #[arg(long)]
    pub target: Option<PathBuf>,
    /// Eigenpairs per shape.
    #[arg(long, default_value_t = 100)]
    pub k: usize,
    /// Output folder for the spectra, tables and coloured PLYs.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
}

/// A fixture file, found from the working directory or from the source tree.
fn fixture(name: &str) -> PathBuf {
    let local = Path::new("fixtures").join(name);
    if local.exists() {
        return local;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(name)
}

/// Runs `modlat demo`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let source = args.source.clone().unwrap_or_else(|| fixture("wolf0.off"));
    let target = args.target.clone().unwrap_or_else(|| fixture("wolf1.off"));
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut spectra = Vec::new();
    for path in [&source, &target] {
        let raw = modlat_io::read_raw(path)?;
        let report = modlat_mesh::validate(&raw.positions, &raw.faces);
        println!("== {}", path.display());
        println!("{report}");
        let (mesh, _, read) = load_mesh(path, false, false)?;
        let (spectrum, mut seconds) = compute(&mesh, args.k, &SpectrumOptions::default(), false)?;
        seconds.read = read;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("mesh");
        let out = args.out.join(format!("{stem}.spectrum.npz"));
        crate::spectrum_file::write_spectrum(&out, &spectrum, None)?;
        let summary = Summary {
            mesh: path.clone(),
            vertices: mesh.n_vertices(),
            dropped_vertices: 0,
            k: args.k,
            mass: spectrum.mass.kind.name(),
            method: spectrum.report.method,
            restarts: spectrum.report.restarts,
            max_residual: spectrum.report.max_residual(),
            eval_range: (spectrum.evals[0], spectrum.evals[spectrum.len() - 1]),
            seconds: Seconds { ..seconds },
        };
        print_summary(&summary, &out);
        spectra.push((mesh, spectrum));
    }
    transfer_demo(&args, &source, &target, &spectra)
}

/// The transfer part of the demo: filled in by the method crates.
fn transfer_demo(
    _args: &Args,
    _source: &Path,
    _target: &Path,
    _spectra: &[(modlat_mesh::TriMesh, modlat_laplace::Spectrum)],
) -> anyhow::Result<()> {
    Ok(())
}
