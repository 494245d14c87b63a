//! `modlat spectrum MESH --eigs K [--mass KIND] --out FILE.npz [--json]`.

use std::path::{Path, PathBuf};

use anyhow::Context;
use modlat_laplace::{EigsOptions, MassKind, Spectrum, SpectrumOptions};
use modlat_mesh::{RepairOptions, TriMesh, repair};
use serde::Serialize;

use crate::progress::Phase;
use crate::spectrum_file::write_spectrum;

/// Arguments of `modlat spectrum`.
#[derive(clap::Args)]
pub struct Args {
    /// Mesh file (.off, .obj, .ply).
    pub mesh: PathBuf,
    /// Number of eigenpairs.
    #[arg(long)]
    pub eigs: usize,
    /// Mass matrix: barycentric, voronoi or galerkin.
    #[arg(long, default_value = "barycentric")]
    pub mass: MassKind,
    /// Output `.npz` (arrays evals, evecs, mass, ...; see the README).
    #[arg(long)]
    pub out: PathBuf,
    /// Drop degenerate/duplicate faces and unreferenced vertices first; the
    /// vertex map applied is written as the `vertex_map` array.
    #[arg(long)]
    pub repair: bool,
    /// Largest accepted relative residual.
    #[arg(long, default_value_t = EigsOptions::default().tol)]
    pub tol: f64,
    #[command(flatten)]
    pub shape: modlat::ShapeConfig,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// What `modlat spectrum` reports.
#[derive(Serialize)]
pub struct Summary {
    /// The mesh file.
    pub mesh: PathBuf,
    /// Vertices of the mesh the spectrum is on (after any repair).
    pub vertices: usize,
    /// Vertices dropped by `--repair`.
    pub dropped_vertices: usize,
    /// Eigenpairs.
    pub k: usize,
    /// Mass kind.
    pub mass: &'static str,
    /// Laplacian (cotan or robust).
    pub laplacian: &'static str,
    /// Solver used (lanczos or dense).
    pub method: modlat_laplace::EigsMethod,
    /// Lanczos restarts.
    pub restarts: usize,
    /// Largest relative residual.
    pub max_residual: Option<f64>,
    /// Smallest and largest eigenvalue.
    pub eval_range: (f64, f64),
    /// Seconds per phase.
    pub seconds: Seconds,
    /// What the robust Laplacian's construction did (flips, edges left non-Delaunay); absent for cotan.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robust: Option<modlat_laplace::RobustReport>,
}

/// Seconds per phase of `modlat spectrum`.
#[derive(Serialize, Default)]
pub struct Seconds {
    /// Reading and validating the file.
    pub read: f64,
    /// Assembling L and M.
    pub assemble: f64,
    /// Factoring L − σM.
    pub factor: f64,
    /// The Lanczos iteration (or the dense solve).
    pub iterate: f64,
    /// Writing the .npz.
    pub write: f64,
}

/// Reads a mesh, optionally repairing it, and returns it with the vertex map applied.
pub fn load_mesh(path: &Path, with_repair: bool, quiet: bool) -> anyhow::Result<(TriMesh, Option<Vec<usize>>, f64)> {
    let phase = Phase::start(format!("reading {}", path.display()), quiet);
    let mesh = modlat_io::read_mesh(path)?;
    let (mesh, map) = if with_repair {
        let options = RepairOptions { keep_largest_component: false, ..RepairOptions::all() };
        let (fixed, report) = repair(&mesh, options).with_context(|| format!("repairing {}", path.display()))?;
        if !quiet && (report.vertex_map.n_dropped() > 0 || !report.dropped_faces.is_empty()) {
            eprintln!(
                "modlat: repair dropped {} vertices and {} faces of {}",
                report.vertex_map.n_dropped(),
                report.dropped_faces.len(),
                path.display()
            );
        }
        (fixed, Some(report.vertex_map.new_to_old))
    } else {
        (mesh, None)
    };
    Ok((mesh, map, phase.done()))
}

/// Computes the spectrum of `mesh`, reporting progress.
pub fn compute(
    mesh: &TriMesh,
    k: usize,
    options: &SpectrumOptions,
    quiet: bool,
) -> anyhow::Result<(Spectrum, Seconds)> {
    let phase = Phase::start(format!("{k} eigenpairs on {} vertices", mesh.n_vertices()), quiet);
    let (spectrum, timings) = Spectrum::compute_timed(mesh, k, options).context("computing the spectrum")?;
    phase.done();
    let seconds = Seconds {
        assemble: timings.assemble,
        factor: spectrum.report.factor_seconds,
        iterate: spectrum.report.iterate_seconds,
        ..Default::default()
    };
    Ok((spectrum, seconds))
}

/// The robust spectrum (Sharp & Crane 2020) of a mesh or point cloud file, through the façade.
fn compute_robust(args: &Args, quiet: bool) -> anyhow::Result<Computed> {
    anyhow::ensure!(
        args.mass == MassKind::Barycentric,
        "--laplacian robust comes with its own lumped mass: drop --mass {}",
        args.mass.name()
    );
    let t0 = std::time::Instant::now();
    let phase = Phase::start(format!("{} robust eigenpairs of {}", args.eigs, args.mesh.display()), quiet);
    let (shape, timings) = if args.repair {
        let (mesh, map, _) = load_mesh(&args.mesh, true, quiet)?;
        let name = modlat::shape_name(&args.mesh);
        let silent = &modlat::observe::Silent;
        let (shape, t) = modlat::Shape::from_mesh_config_observed(&name, mesh, args.eigs, &args.shape, silent)
            .context("computing the robust spectrum")?;
        phase.done();
        let robust = shape.robust_report().copied();
        let (_, mesh, spectrum, _) = shape.into_parts();
        let seconds = Seconds { assemble: t.assemble, iterate: t.eigensolve, ..Default::default() };
        return Ok((mesh, map, spectrum, seconds, robust));
    } else {
        modlat::Shape::load_config_observed(&args.mesh, args.eigs, &args.shape, &modlat::observe::Silent)
            .context("computing the robust spectrum")?
    };
    phase.done();
    let robust = shape.robust_report().copied();
    let (_, mesh, spectrum, _) = shape.into_parts();
    let seconds = Seconds {
        read: (t0.elapsed().as_secs_f64() - timings.assemble - timings.eigensolve).max(0.0),
        assemble: timings.assemble,
        factor: spectrum.report.factor_seconds,
        iterate: spectrum.report.iterate_seconds,
        ..Default::default()
    };
    Ok((mesh, None, spectrum, seconds, robust))
}

/// A computed spectrum: the mesh it is on, the repair's vertex map, the
/// spectrum, the seconds per phase and the robust Laplacian's report.
type Computed = (TriMesh, Option<Vec<usize>>, Spectrum, Seconds, Option<modlat_laplace::RobustReport>);

/// Runs `modlat spectrum`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let quiet = false;
    let (mesh, map, spectrum, mut seconds, robust) = if args.shape.laplacian == modlat_laplace::LaplacianKind::Robust {
        compute_robust(&args, quiet)?
    } else {
        let (mesh, map, read) = load_mesh(&args.mesh, args.repair, quiet)?;
        let options = SpectrumOptions { mass: args.mass, eigs: EigsOptions { tol: args.tol, ..Default::default() } };
        let (spectrum, mut seconds) = compute(&mesh, args.eigs, &options, quiet)?;
        seconds.read = read;
        (mesh, map, spectrum, seconds, None)
    };
    if let Some(r) = robust.filter(|r| !r.is_delaunay()) {
        eprintln!(
            "modlat: warning: the robust Laplacian's flip budget ran out with {} edges not intrinsic Delaunay \
             ({} flips, {} skipped over {} passes): a few cotangent weights are negative",
            r.non_delaunay_edges, r.flips, r.skipped_flips, r.passes
        );
    }
    let phase = Phase::start(format!("writing {}", args.out.display()), quiet);
    write_spectrum(&args.out, &spectrum, map.as_deref())?;
    seconds.write = phase.done();
    let summary = Summary {
        mesh: args.mesh.clone(),
        vertices: mesh.n_vertices(),
        dropped_vertices: map.as_ref().map_or(0, |m| m.len().abs_diff(mesh.n_vertices())),
        k: args.eigs,
        mass: args.mass.name(),
        laplacian: args.shape.laplacian.name(),
        method: spectrum.report.method,
        restarts: spectrum.report.restarts,
        max_residual: spectrum.report.max_residual(),
        eval_range: (spectrum.evals[0], spectrum.evals[spectrum.len() - 1]),
        seconds,
        robust,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_summary(&summary, &args.out);
    }
    Ok(())
}

/// The human-readable summary.
pub fn print_summary(s: &Summary, out: &Path) {
    println!("{}: {} vertices, k = {}, {} mass, solver {:?}", s.mesh.display(), s.vertices, s.k, s.mass, s.method);
    println!(
        "  eigenvalues {:.6e} .. {:.6e}, max relative residual {}",
        s.eval_range.0,
        s.eval_range.1,
        s.max_residual.map_or("unknown".into(), |r| format!("{r:.2e}"))
    );
    println!(
        "  seconds: read {:.3}, assemble {:.3}, factor {:.3}, iterate {:.3} ({} restarts), write {:.3}",
        s.seconds.read, s.seconds.assemble, s.seconds.factor, s.seconds.iterate, s.restarts, s.seconds.write
    );
    println!("  wrote {}", out.display());
}
