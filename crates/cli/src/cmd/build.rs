//! `modlat build`: one shape's module (`.mlsm`) from its mesh and a descriptor
//! spec; also the mesh → descriptors → module helpers the other method
//! commands share.

use std::path::{Path, PathBuf};

use anyhow::Context;
use modlat_descriptors::{DescriptorSpec, Descriptors, ResolvedSpec};
use modlat_latent::{BuildReport, ShapeModule};

use crate::progress::Phase;

/// Module-build parameters of `build`, `collection add` and `eval-transfer`:
/// eigenpairs for the spectral descriptors and the module options.
#[derive(clap::Args, Clone, Debug)]
pub struct ModuleArgs {
    /// Eigenpairs of the Laplace–Beltrami operator (for HKS / WKS).
    #[arg(long, default_value_t = 200)]
    pub eigs: usize,
    #[command(flatten)]
    pub module: modlat::ModuleConfig,
}

impl Default for ModuleArgs {
    fn default() -> Self {
        Self { eigs: 200, module: modlat::ModuleConfig::default() }
    }
}

/// Transport parameters of `transfer` and `eval-transfer`: the de-embedding
/// solver and the formula.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct TransportArgs {
    #[command(flatten)]
    pub solve: modlat::SolveConfig,
    #[command(flatten)]
    pub transport: modlat::TransportConfig,
}

/// The checked method of a module build and a transport.
pub fn method(module: &ModuleArgs, transport: &TransportArgs) -> anyhow::Result<modlat::Method> {
    let config = modlat::MethodConfig {
        module: module.module.clone(),
        solve: transport.solve.clone(),
        transport: transport.transport.clone(),
    };
    Ok(config.check()?)
}

pub use modlat::{Shape, shape_name};

/// Reads a mesh (or, with the robust Laplacian, a point cloud) and computes its spectrum on the
/// Laplacian of `config`, announcing the eigensolve.
pub fn load_shape(path: &Path, eigs: usize, config: &modlat::ShapeConfig, quiet: bool) -> anyhow::Result<Shape> {
    let what = match config.laplacian {
        modlat_laplace::LaplacianKind::Cotan => "spectrum",
        modlat_laplace::LaplacianKind::Robust => "robust spectrum",
    };
    let phase = Phase::start(format!("{what} of {} (eigs = {eigs})", path.display()), quiet);
    let (shape, _) = Shape::load_config_observed(path, eigs, config, &modlat::observe::Silent)
        .with_context(|| format!("{what} of {}", path.display()))?;
    phase.done();
    Ok(shape)
}

/// Parses a spec string (or a `.toml` spec file path).
pub fn parse_spec(spec: &str) -> anyhow::Result<DescriptorSpec> {
    let path = Path::new(spec);
    if spec.ends_with(".toml") && path.is_file() {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {spec}"))?;
        return DescriptorSpec::from_toml(&text).with_context(|| format!("in {spec}"));
    }
    Ok(DescriptorSpec::parse(spec)?)
}

/// Reads the resolved spec back from a module's (or a collection's) spec string.
pub fn resolved_of(spec: &str) -> anyhow::Result<ResolvedSpec> {
    serde_json::from_str(spec).context("the module's spec is not a resolved descriptor spec")
}

/// Builds a module from a descriptor set (columns of `d`, or a subset).
pub fn build_module(
    name: &str,
    spec: &str,
    d: &Descriptors,
    columns: &[usize],
    method: &modlat::Method,
) -> anyhow::Result<(ShapeModule, BuildReport)> {
    let names = columns.iter().map(|&c| d.columns[c].name.clone()).collect();
    Ok(method.module.build(name, spec, names, Shape::columns(d, columns).as_ref())?)
}

/// Writes a module file (`.mlsm`) atomically (temporary file, then rename).
pub fn save_module(path: &Path, module: &ShapeModule) -> anyhow::Result<()> {
    let tmp = path.with_extension("mlsm.tmp");
    std::fs::write(&tmp, module.to_bytes()).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}

/// Reads a module file; with `expected_spec`, another spec is an error.
pub fn load_module(path: &Path, expected_spec: Option<&str>) -> anyhow::Result<ShapeModule> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    ShapeModule::from_bytes(&bytes, expected_spec).with_context(|| format!("in {}", path.display()))
}

/// Arguments of `modlat build`.
#[derive(clap::Args)]
pub struct Args {
    /// The mesh (OFF, OBJ or PLY).
    #[arg(required_unless_present = "samples")]
    mesh: Option<PathBuf>,
    /// Instead of a mesh: a plain matrix of training functions on any domain
    /// (`.npy`, rows = domain points such as pixels, columns = functions).
    /// Modules built from samples correspond when they share `--key` and the
    /// column count.
    #[arg(long, conflicts_with_all = ["mesh", "spec", "spec_from"])]
    samples: Option<PathBuf>,
    /// The correspondence key of a `--samples` module.
    #[arg(long, default_value = "samples", requires = "samples")]
    key: String,
    /// With `--samples`: keep the values as given (no min-max normalisation;
    /// for domains where a constant column is meaningful, such as blank frames).
    #[arg(long, requires = "samples")]
    raw: bool,
    /// Training descriptor spec, e.g. `hks:50,wks:50,curv:50` (scales resolved on this mesh).
    #[arg(long, required_unless_present_any = ["spec_from", "samples"])]
    spec: Option<String>,
    /// Reuse the resolved spec (absolute scales) of an existing module, so the
    /// two modules correspond.
    #[arg(long, conflicts_with = "spec")]
    spec_from: Option<PathBuf>,
    /// Output module file (`.mlsm`).
    #[arg(long)]
    out: PathBuf,
    /// Shape name stored in the module (default: the mesh file stem).
    #[arg(long)]
    name: Option<String>,
    #[command(flatten)]
    method: ModuleArgs,
    #[command(flatten)]
    shape: modlat::ShapeConfig,
    /// Print the build report as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `modlat build`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(samples) = &args.samples {
        return run_samples(&args, samples);
    }
    let method = method(&args.method, &TransportArgs::default())?;
    let Some(mesh) = &args.mesh else { anyhow::bail!("give a mesh or --samples") };
    // Parse the spec before the (slow) spectrum, so a typo fails at once.
    let spec = args.spec.as_deref().map(parse_spec).transpose()?;
    let shape = load_shape(mesh, args.method.eigs, &args.shape, args.json)?;
    let resolved = match (&spec, &args.spec_from) {
        (Some(s), _) => s.resolve(&shape.input())?,
        (None, Some(path)) => resolved_of(load_module(path, None)?.spec())?,
        (None, None) => anyhow::bail!("give --spec or --spec-from"),
    };
    let d = shape.descriptors(&resolved)?;
    let name = args.name.clone().unwrap_or_else(|| shape.name().to_string());
    let all: Vec<usize> = (0..d.len()).collect();
    let (module, report) = build_module(&name, &modlat::spec_key(&resolved), &d, &all, &method)?;
    save_module(&args.out, &module)?;
    print_report(&args, &name, &report)
}

/// `modlat build --samples`: a module from a plain matrix of functions.
fn run_samples(args: &Args, samples: &Path) -> anyhow::Result<()> {
    let mut config = args.method.module.clone();
    config.normalize = !args.raw;
    let method = modlat::MethodConfig { module: config, ..Default::default() }.check()?;
    let array = modlat_io::read_npy(samples)?;
    let [rows, cols] = array.shape[..] else {
        anyhow::bail!("{}: expected a 2-D array (points × functions), found shape {:?}", samples.display(), array.shape)
    };
    let values = faer::Mat::from_fn(rows, cols, |i, j| array.data[i * cols + j]);
    let name = args.name.clone().unwrap_or_else(|| shape_name(samples));
    let key = format!("samples:{}", args.key);
    let (module, report) = method.module.build(&name, &key, Vec::new(), values.as_ref())?;
    save_module(&args.out, &module)?;
    print_report(args, &name, &report)
}

fn print_report(args: &Args, name: &str, report: &BuildReport) -> anyhow::Result<()> {
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "{name}: {} vertices, {} descriptors, rank {} (numerical {}), max projection loss {:.2e}, cond(E) {:.3e} -> {}",
            report.n_vertices,
            report.n_descriptors,
            report.rank,
            report.numerical_rank,
            report.max_projection_loss,
            report.cond,
            args.out.display()
        );
    }
    Ok(())
}
