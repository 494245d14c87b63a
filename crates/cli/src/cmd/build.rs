//! `modlat build`: one shape's module (`.mlsm`) from its mesh and a descriptor
//! spec; also the mesh → descriptors → module helpers the other method
//! commands share.

use std::path::{Path, PathBuf};

use anyhow::Context;
use modlat_deembed::{Deembedder, Lbfgs, LevenbergMarquardt};
use modlat_descriptors::{DescriptorInput, DescriptorSpec, Descriptors, Operators, ResolvedSpec};
use modlat_dictionary::{DictionaryOptions, SvdMethod};
use modlat_embedding::{Bandwidth, DiffusionOptions};
use modlat_io::read_mesh;
use modlat_laplace::{EigsOptions, MassKind, Spectrum, SpectrumOptions};
use modlat_latent::{BuildReport, ModuleOptions, ShapeModule};
use modlat_mesh::TriMesh;

use crate::progress::Phase;

/// Method parameters shared by `build`, `collection add`, `transfer` and `eval-transfer`.
#[derive(clap::Args, Clone, Debug)]
pub struct MethodArgs {
    /// Eigenpairs of the Laplace–Beltrami operator for HKS / WKS.
    #[arg(long = "eigs", default_value_t = 200)]
    pub eigs: usize,
    /// Neighbour count k of the bandwidth rule.
    #[arg(long, default_value_t = modlat_embedding::DEFAULT_K)]
    pub k: usize,
    /// Use the paper text's single global ε instead of the authors' local scaling.
    #[arg(long)]
    pub global_eps: bool,
    /// Upper bound on the dictionary rank r.
    #[arg(long, default_value_t = 60)]
    pub max_rank: usize,
    /// Relative singular-value cut-off of the dictionary.
    #[arg(long, default_value_t = 1e-6)]
    pub rel_cutoff: f64,
    /// De-embedding solver: lbfgs (argmin's L-BFGS, the analogue of the paper's
    /// fminunc) or lm (Levenberg–Marquardt). L-BFGS is the default because it
    /// gave the lower held-out cross-error on every TOSCA pair measured (see
    /// docs/benchmarks.md); LM reaches lower residuals (self-errors).
    #[arg(long, default_value = "lbfgs")]
    pub solver: String,
    /// Proximal weight of the de-embedding (default 0.1, `modlat_deembed::DEFAULT_PROXIMAL`); 0 = off.
    #[arg(long)]
    pub proximal: Option<f64>,
    /// De-embedding start: atom (the nearest atom) or atom+bary (also the
    /// z-weighted barycentre of the atoms, keeping the better solution).
    #[arg(long, default_value = "atom+bary")]
    pub start: String,
    /// Dictionary SVD: gram (fast, cut-off ≥ 1e-7) or direct.
    #[arg(long, default_value = "gram")]
    pub svd: String,
    /// Relative step tolerance of the de-embedding.
    #[arg(long, default_value_t = modlat_deembed::SolverOptions::default().xtol)]
    pub xtol: f64,
    /// Relative cost-decrease tolerance of the de-embedding.
    #[arg(long, default_value_t = modlat_deembed::SolverOptions::default().ftol)]
    pub ftol: f64,
    /// Iteration limit of one de-embedding solve.
    #[arg(long, default_value_t = modlat_deembed::SolverOptions::default().max_iters)]
    pub max_iters: usize,
    /// How far from the atoms a de-embedded point may lie, in widest-bandwidth
    /// units (farther solutions are discarded); 0 = no limit.
    #[arg(long, default_value_t = modlat_deembed::DEFAULT_REACH)]
    pub reach: f64,
}

impl Default for MethodArgs {
    fn default() -> Self {
        let solver = modlat_deembed::SolverOptions::default();
        Self {
            eigs: 200,
            k: modlat_embedding::DEFAULT_K,
            global_eps: false,
            max_rank: 60,
            rel_cutoff: 1e-6,
            solver: "lbfgs".into(),
            proximal: None,
            start: "atom+bary".into(),
            svd: "gram".into(),
            xtol: solver.xtol,
            ftol: solver.ftol,
            max_iters: solver.max_iters,
            reach: modlat_deembed::DEFAULT_REACH,
        }
    }
}

impl MethodArgs {
    /// The module build options these arguments describe.
    pub fn module_options(&self) -> ModuleOptions {
        ModuleOptions {
            dictionary: DictionaryOptions {
                max_rank: self.max_rank,
                rel_cutoff: self.rel_cutoff,
                method: if self.svd == "direct" { SvdMethod::Direct } else { SvdMethod::Gram },
                ..Default::default()
            },
            embedding: DiffusionOptions {
                bandwidth: if self.global_eps { Bandwidth::Global } else { Bandwidth::LocalScaling },
                k: self.k,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    /// The de-embedding solver these arguments describe.
    pub fn solver(&self) -> anyhow::Result<Box<dyn Deembedder>> {
        let start = match self.start.as_str() {
            "atom" => modlat_deembed::StartRule::NearestAtom,
            "atom+bary" => modlat_deembed::StartRule::NearestAtomOrBarycentre,
            multi if multi.starts_with("multi:") => modlat_deembed::StartRule::MultiStart {
                atoms: multi[6..].parse().map_err(|_| anyhow::anyhow!("--start multi:N needs an integer"))?,
            },
            other => anyhow::bail!("unknown --start '{other}' (expected atom, atom+bary or multi:N)"),
        };
        let options = modlat_deembed::SolverOptions {
            proximal: self.proximal.or(modlat_deembed::SolverOptions::default().proximal),
            max_iters: self.max_iters,
            xtol: self.xtol,
            ftol: self.ftol,
            start,
            reach: (self.reach != 0.0).then_some(self.reach),
            ..Default::default()
        };
        match self.solver.as_str() {
            "lm" => Ok(Box::new(LevenbergMarquardt { options })),
            "lbfgs" => Ok(Box::new(Lbfgs { options, ..Default::default() })),
            other => anyhow::bail!("unknown solver '{other}' (expected lm or lbfgs)"),
        }
    }
}

/// A mesh with the spectrum and operators its descriptors need.
pub struct Shape {
    /// Where it came from.
    pub path: PathBuf,
    /// The mesh.
    pub mesh: TriMesh,
    /// Its spectrum.
    pub spectrum: Spectrum,
    /// Its sparse operators (curvature).
    pub operators: Operators,
}

impl Shape {
    /// Reads the mesh and computes `eigs` eigenpairs and the operators.
    pub fn load(path: &Path, eigs: usize, quiet: bool) -> anyhow::Result<Self> {
        let mesh = read_mesh(path)?;
        let phase = Phase::start(format!("spectrum of {} (k = {eigs})", path.display()), quiet);
        let options = SpectrumOptions { mass: MassKind::Barycentric, eigs: EigsOptions::default() };
        let spectrum =
            Spectrum::compute(&mesh, eigs, &options).with_context(|| format!("spectrum of {}", path.display()))?;
        phase.done();
        let operators = Operators::with_mass(&mesh, spectrum.mass.clone())?;
        Ok(Self { path: path.to_path_buf(), mesh, spectrum, operators })
    }

    /// A shape from an already computed mesh and spectrum.
    pub fn from_parts(path: &Path, mesh: TriMesh, spectrum: Spectrum) -> anyhow::Result<Self> {
        let operators = Operators::with_mass(&mesh, spectrum.mass.clone())?;
        Ok(Self { path: path.to_path_buf(), mesh, spectrum, operators })
    }

    /// The descriptor input of this shape.
    pub fn input(&self) -> DescriptorInput<'_> {
        DescriptorInput::new().with_mesh(&self.mesh).with_spectrum(&self.spectrum).with_operators(&self.operators)
    }

    /// Descriptors of a resolved spec on this shape.
    pub fn descriptors(&self, spec: &ResolvedSpec) -> anyhow::Result<Descriptors> {
        let d = spec.compute(&self.input()).with_context(|| format!("descriptors of {}", self.path.display()))?;
        d.check_finite()?;
        Ok(d)
    }

    /// A short name: the file stem.
    pub fn name(&self) -> String {
        shape_name(&self.path)
    }
}

/// The name of the shape of a mesh file: its file stem.
pub fn shape_name(path: &std::path::Path) -> String {
    path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "shape".into())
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

/// The string a module stores as its spec: the resolved spec as JSON, so two
/// modules match exactly when their descriptors were computed at the same scales.
pub fn spec_key(resolved: &ResolvedSpec) -> anyhow::Result<String> {
    Ok(serde_json::to_string(resolved)?)
}

/// Reads the resolved spec back from a module's spec string.
pub fn resolved_of(spec: &str) -> anyhow::Result<ResolvedSpec> {
    serde_json::from_str(spec).context("the module's spec is not a resolved descriptor spec")
}

/// Builds a module from a descriptor set (columns of `d`, or a subset).
pub fn build_module(
    name: &str,
    spec: &str,
    d: &Descriptors,
    columns: &[usize],
    options: &ModuleOptions,
) -> anyhow::Result<(ShapeModule, BuildReport)> {
    let values = faer::Mat::from_fn(d.n_vertices(), columns.len(), |i, j| d.values[(i, columns[j])]);
    let names = columns.iter().map(|&c| d.columns[c].name.clone()).collect();
    ShapeModule::build(name, spec, names, values.as_ref(), options)
        .with_context(|| format!("building the module of {name}"))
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
    mesh: PathBuf,
    /// Training descriptor spec, e.g. `hks:50,wks:50,curv:50` (scales resolved on this mesh).
    #[arg(long, required_unless_present = "spec_from")]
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
    method: MethodArgs,
    /// Print the build report as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `modlat build`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let shape = Shape::load(&args.mesh, args.method.eigs, args.json)?;
    let resolved = match (&args.spec, &args.spec_from) {
        (Some(s), _) => parse_spec(s)?.resolve(&shape.input())?,
        (None, Some(path)) => resolved_of(load_module(path, None)?.spec())?,
        (None, None) => anyhow::bail!("give --spec or --spec-from"),
    };
    let d = shape.descriptors(&resolved)?;
    let name = args.name.clone().unwrap_or_else(|| shape.name());
    let all: Vec<usize> = (0..d.len()).collect();
    let (module, report) = build_module(&name, &spec_key(&resolved)?, &d, &all, &args.method.module_options())?;
    save_module(&args.out, &module)?;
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
