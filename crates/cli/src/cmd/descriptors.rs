//! `modlat descriptors`: descriptor functions of a mesh, written as a
//! |V| × N float64 `.npy`, with column names and the resolved parameters
//! (absolute times, energies, σ) as JSON.

use std::path::{Path, PathBuf};

use anyhow::Context;
use modlat_descriptors::{
    Descriptor, DescriptorInput, DescriptorSpec, Descriptors, FamilyKind, Operators, ResolvedFamily, ResolvedSpec,
    UserFunctions,
};
use modlat_io::{NpyArray, read_mesh, read_npy, write_npy_columns};
use modlat_laplace::{EigsOptions, MassKind, Spectrum, SpectrumOptions};

use crate::progress::Phase;

/// Arguments of `modlat descriptors`.
#[derive(clap::Args)]
pub struct Args {
    /// The mesh (OFF, OBJ or PLY).
    mesh: PathBuf,
    /// Descriptor spec, e.g. `hks:50,wks:50,curv:50` or `hks:20@t=[1e-3,1e-1]`,
    /// or the path of a `.toml` spec file.
    #[arg(long, required_unless_present = "resolved")]
    spec: Option<String>,
    /// Reuse the resolved scales of an earlier run (its `--names` JSON), so
    /// that this shape gets descriptors corresponding to that one's.
    #[arg(long, conflicts_with = "spec")]
    resolved: Option<PathBuf>,
    /// Number of eigenpairs to compute when no `--spectrum` is given.
    #[arg(long, default_value_t = 200)]
    eigs: usize,
    /// Mass matrix (barycentric, voronoi or galerkin) of the computed spectrum
    /// and of the curvature operators; a `--spectrum` file brings its own.
    #[arg(long, default_value = "barycentric")]
    mass: MassKind,
    /// A spectrum `.npz` from `modlat spectrum` (arrays evals, evecs, mass) to reuse.
    #[arg(long)]
    spectrum: Option<PathBuf>,
    /// User functions (|V| × m `.npy`) appended as columns `user[0..m]`.
    #[arg(long)]
    functions: Option<PathBuf>,
    /// Min-max normalise every column to [0, 1] (errors on a constant column).
    #[arg(long)]
    normalize: bool,
    /// Output `.npy` (|V| × N, float64, rows are vertices).
    #[arg(long)]
    out: PathBuf,
    /// Write column names and resolved parameters to this JSON file.
    #[arg(long)]
    names: Option<PathBuf>,
    /// Print the JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Summary {
    mesh: String,
    n_vertices: usize,
    n_columns: usize,
    spec: String,
    k: Option<usize>,
    mass: MassKind,
    normalized: bool,
    seconds: f64,
    resolved: ResolvedSpec,
    columns: Vec<modlat_descriptors::Column>,
}

fn read_resolved(path: &Path) -> anyhow::Result<ResolvedSpec> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let resolved = value.get("resolved").cloned().unwrap_or(value);
    serde_json::from_value(resolved).with_context(|| format!("{}: no resolved descriptor spec", path.display()))
}

fn parse_spec(spec: &str) -> anyhow::Result<DescriptorSpec> {
    let path = Path::new(spec);
    if spec.ends_with(".toml") && path.is_file() {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {spec}"))?;
        return DescriptorSpec::from_toml(&text).with_context(|| format!("in {spec}"));
    }
    Ok(DescriptorSpec::parse(spec)?)
}

/// Runs `modlat descriptors`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let quiet = args.json;
    let start = std::time::Instant::now();
    let mesh = read_mesh(&args.mesh)?;
    let (spec, resolved) = match (&args.spec, &args.resolved) {
        (Some(s), _) => (Some(parse_spec(s)?), None),
        (None, Some(path)) => (None, Some(read_resolved(path)?)),
        (None, None) => anyhow::bail!("give --spec or --resolved"),
    };
    let kinds: Vec<FamilyKind> = match (&spec, &resolved) {
        (Some(s), _) => s.families.iter().map(|f| f.kind).collect(),
        (_, Some(r)) => r
            .families
            .iter()
            .map(|f| match f {
                ResolvedFamily::Hks(_) => FamilyKind::Hks,
                ResolvedFamily::Wks(_) => FamilyKind::Wks,
                ResolvedFamily::Sihks(_) => FamilyKind::Sihks,
                ResolvedFamily::Curv(_) => FamilyKind::Curv,
                ResolvedFamily::Gauss(_) => FamilyKind::Gauss,
                ResolvedFamily::Princ(_) => FamilyKind::Princ,
                ResolvedFamily::Pca(_) => FamilyKind::Pca,
                ResolvedFamily::Sdf(_) => FamilyKind::Sdf,
                ResolvedFamily::Agd(_) => FamilyKind::Agd,
                ResolvedFamily::Gsc(_) => FamilyKind::Gsc,
                ResolvedFamily::Spin(_) => FamilyKind::Spin,
            })
            .collect(),
        _ => Vec::new(),
    };
    let needs_spectrum = kinds.iter().any(|k| matches!(k, FamilyKind::Hks | FamilyKind::Wks | FamilyKind::Sihks));
    let needs_operators =
        kinds.iter().any(|k| matches!(k, FamilyKind::Curv | FamilyKind::Gauss | FamilyKind::Princ | FamilyKind::Sdf));

    let spectrum: Option<Spectrum> = match (&args.spectrum, needs_spectrum) {
        (Some(path), _) => {
            let s = crate::spectrum_file::read_spectrum(path)?;
            anyhow::ensure!(
                s.n_vertices() == mesh.n_vertices(),
                "{} holds a spectrum of {} vertices but {} has {}",
                path.display(),
                s.n_vertices(),
                args.mesh.display(),
                mesh.n_vertices()
            );
            Some(s)
        }
        (None, true) => {
            let phase = Phase::start(format!("spectrum (eigs = {})", args.eigs), quiet);
            let options = SpectrumOptions { mass: args.mass, eigs: EigsOptions::default() };
            let s = Spectrum::compute(&mesh, args.eigs, &options).context("computing the spectrum")?;
            phase.done();
            Some(s)
        }
        (None, false) => None,
    };
    let operators = if needs_operators {
        let mass = match &spectrum {
            Some(s) => s.mass.clone(),
            None => modlat_laplace::mass_matrix(&mesh, args.mass)?,
        };
        Some(Operators::with_mass(&mesh, mass)?)
    } else {
        None
    };
    let mut input = DescriptorInput::new().with_mesh(&mesh);
    if let Some(s) = &spectrum {
        input = input.with_spectrum(s);
    }
    if let Some(o) = &operators {
        input = input.with_operators(o);
    }

    let phase = Phase::start("descriptors", quiet);
    let resolved = match (spec.as_ref(), resolved) {
        (Some(s), _) => s.resolve(&input)?,
        (None, Some(r)) => r,
        (None, None) => anyhow::bail!("give --spec or --resolved"),
    };
    let mut descriptors = resolved.compute(&input)?;
    if let Some(path) = &args.functions {
        let array = read_npy(path)?;
        let user = user_functions(&array, path)?;
        descriptors = Descriptors::concat(&[descriptors, user.compute(&input)?])?;
    }
    if args.normalize {
        descriptors = descriptors.normalized_min_max()?;
    } else {
        descriptors.check_finite()?;
    }
    phase.done();

    let (n, m) = (descriptors.n_vertices(), descriptors.len());
    // Column by column (converted to C order in blocks): no row-major copy of the matrix.
    let columns: Vec<&[f64]> = (0..m)
        .map(|j| descriptors.values.col(j).try_as_col_major().map(|c| c.as_slice()))
        .collect::<Option<_>>()
        .context("descriptor columns are not contiguous")?;
    write_npy_columns(&args.out, n, &columns)?;

    let summary = Summary {
        mesh: args.mesh.display().to_string(),
        n_vertices: n,
        n_columns: m,
        spec: spec.map(|s| s.to_string()).unwrap_or_else(|| "(resolved)".into()),
        k: spectrum.as_ref().map(Spectrum::len),
        mass: args.mass,
        normalized: args.normalize,
        seconds: start.elapsed().as_secs_f64(),
        resolved,
        columns: descriptors.columns.clone(),
    };
    let json = serde_json::to_string_pretty(&summary)?;
    if let Some(path) = &args.names {
        std::fs::write(path, &json).with_context(|| format!("writing {}", path.display()))?;
    }
    if args.json {
        println!("{json}");
    } else {
        println!("wrote {n} x {m} descriptors to {} ({:.2} s)", args.out.display(), summary.seconds);
    }
    Ok(())
}

fn user_functions(array: &NpyArray, path: &Path) -> anyhow::Result<UserFunctions> {
    let (rows, cols) = match array.shape[..] {
        [r] => (r, 1),
        [r, c] => (r, c),
        _ => anyhow::bail!("{}: user functions must be 1-d or 2-d, shape {:?}", path.display(), array.shape),
    };
    let values = faer::Mat::from_fn(rows, cols, |i, j| array.data[i * cols + j]);
    Ok(UserFunctions::unnamed(values))
}
