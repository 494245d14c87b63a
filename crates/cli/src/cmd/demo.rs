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
    /// Eigenpairs per shape (the same default as `modlat eval-transfer --eigs`).
    #[arg(long, default_value_t = 200)]
    pub eigs: usize,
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
        let (spectrum, mut seconds) = compute(&mesh, args.eigs, &SpectrumOptions::default(), false)?;
        seconds.read = read;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("mesh");
        let out = args.out.join(format!("{stem}.spectrum.npz"));
        crate::spectrum_file::write_spectrum(&out, &spectrum, None)?;
        let summary = Summary {
            mesh: path.clone(),
            vertices: mesh.n_vertices(),
            dropped_vertices: 0,
            k: args.eigs,
            mass: spectrum.mass.kind.name(),
            laplacian: "cotan",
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

/// The transfer part of the demo: builds both shape modules from
/// `hks:50,wks:50,curv:50` minus every 5th column, prints the SE / CE table
/// (in-pool, held-out, identity baseline), transports a soft region function
/// and a held-out descriptor from source to target through the
/// [`modlat::Transfer`] seam, and writes coloured PLYs (source function,
/// transported function, ground truth) and `transfer.json` to the output
/// folder.
fn transfer_demo(
    args: &Args,
    source: &Path,
    target: &Path,
    spectra: &[(modlat_mesh::TriMesh, modlat_laplace::Spectrum)],
) -> anyhow::Result<()> {
    use crate::cmd::build::{Shape, shape_name};
    use crate::cmd::eval_transfer::{correspondence, evaluate, print_table};
    use modlat::Transfer;
    use modlat_io::{Colormap, PlyOptions, write_ply};

    let [(ma, sa), (mb, sb)] = spectra else { anyhow::bail!("the demo needs exactly two shapes") };
    let src = Shape::from_parts(&shape_name(source), ma.clone(), sa.clone())?;
    let dst = Shape::from_parts(&shape_name(target), mb.clone(), sb.clone())?;
    let (map, baseline) = correspondence(&src, &dst, None, None).context("the demo meshes must share connectivity")?;
    let method = modlat::Method::default();
    println!("== transfer {} -> {}", source.display(), target.display());
    let (evaluation, a, b) =
        evaluate(&src, &dst, "hks:50,wks:50,curv:50", "holdout:5", (&map, &baseline), &method, false)?;
    print_table(&evaluation);

    // A soft region function: a Gaussian bump around the vertex of largest y
    // (σ = 15 % of the bounding-box diagonal); its ground truth on the target
    // is the same values (shared connectivity).
    let p = src.mesh().positions();
    let (lo, hi) = p.iter().fold(([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]), |(lo, hi), v| {
        ([lo[0].min(v[0]), lo[1].min(v[1]), lo[2].min(v[2])], [hi[0].max(v[0]), hi[1].max(v[1]), hi[2].max(v[2])])
    });
    let diag = ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt();
    let centre = p.iter().enumerate().max_by(|x, y| x.1[1].total_cmp(&y.1[1])).map_or(0, |(i, _)| i);
    let sigma = 0.15 * diag;
    let region: Vec<f64> = p
        .iter()
        .map(|v| {
            let d2: f64 = (0..3).map(|k| (v[k] - p[centre][k]).powi(2)).sum();
            (-d2 / (2.0 * sigma * sigma)).exp()
        })
        .collect();
    // The first held-out descriptor (a WKS or HKS between training scales).
    let resolved = src.resolve("hks:50,wks:50,curv:50")?;
    let (da, db) = (src.descriptors(&resolved)?, dst.descriptors(&resolved)?);
    let split = modlat_descriptors::holdout_every(&da.columns, 5, 2)?;
    let pick = split.test.get(split.test.len() / 3).copied().unwrap_or(0);
    let norm = |d: &modlat_descriptors::Descriptors| -> anyhow::Result<Vec<f64>> {
        let m = faer::Mat::from_fn(d.n_vertices(), 1, |i, _| d.values[(i, pick)]);
        Ok(modlat_dictionary::min_max_normalize(m.as_ref())?.col_as_slice(0).to_vec())
    };
    let (held_a, held_b) = (norm(&da)?, norm(&db)?);

    let transfer = modlat::transfer(&a, &b, &method)?;
    let mut lines = Vec::new();
    for (label, f, truth) in [("region", &region, &region), ("heldout", &held_a, &held_b)] {
        let input = faer::Mat::from_fn(f.len(), 1, |i, _| f[i]);
        let out = transfer.transfer(input.as_ref())?;
        let moved = out.values.col_as_slice(0);
        let err: f64 = moved.iter().zip(truth.iter()).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
            / f.iter().map(|x| x * x).sum::<f64>().sqrt();
        let range = f.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(*v), h.max(*v)));
        for (suffix, mesh, values) in
            [("source", src.mesh(), &f[..]), ("transported", dst.mesh(), moved), ("truth", dst.mesh(), &truth[..])]
        {
            let path = args.out.join(format!("{label}_{suffix}.ply"));
            let options = PlyOptions {
                binary: true,
                scalar: Some(values),
                colormap: Colormap::Viridis,
                range: Some(range),
                rgb: None,
            };
            write_ply(&path, mesh, &options)?;
        }
        lines.push((label, 100.0 * err, 100.0 * a.dictionary().projection_loss(f)?, out.reports[0].clone()));
    }
    let (_, region_ce, region_loss, _) = &lines[0];
    println!(
        "not carried: functions of another kind than the training descriptors — a soft region around the highest \
         vertex comes out at {region_ce:.0} % cross-error ({region_loss:.1} % already lost to the dictionary); \
         PLYs {}/region_*.ply, numbers and routes in docs/experiments.md",
        args.out.display()
    );
    let (_, held_ce, held_loss, report) = &lines[1];
    println!(
        "carried: the held-out descriptor {} (between training scales) at {held_ce:.2} % cross-error \
         ({held_loss:.2} % dictionary loss, {} iterations, {}); PLYs {}/heldout_{{source,transported,truth}}.ply",
        da.columns[pick].name,
        report.iterations.unwrap_or(0),
        report.termination,
        args.out.display()
    );
    let json = args.out.join("transfer.json");
    std::fs::write(&json, serde_json::to_string_pretty(&evaluation)?)
        .with_context(|| format!("writing {}", json.display()))?;
    println!("error table: {}", json.display());
    Ok(())
}
