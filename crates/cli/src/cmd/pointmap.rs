//! `modlat pointmap SRC DST --out MAP`: a point-to-point map from SRC to DST,
//! written as one 1-based DST vertex per SRC vertex, one per line (the
//! `.vts` convention).
//!
//! Methods (`--method`), all measured in `docs/experiments/fig7.md`:
//! * `fmap-orient-zoomout` (default): `modlat_fmap::point_map_between` —
//!   100 WKS of unit `L²(M)` norm, the functional-map energy (descriptor,
//!   resolvent Laplacian mask, descriptor commutativity and the
//!   orientation-preserving term of Ren et al. 2018, k = 50) solved exactly,
//!   then ZoomOut from k to k-max by step;
//! * `fmap-energy-zoomout`: the same without the orientation term;
//! * `pool-fmap-zoomout`: a functional map fitted on the latent
//!   spaces' training pool `hks:50,wks:50,curv:50` (scales resolved on SRC,
//!   columns of unit `L²(M)` norm; descriptor, Laplacian and
//!   descriptor-commutativity terms, k = 50), refined by ZoomOut
//!   (Melzi et al. 2019) from k = 50 to 100 by 5;
//! * `fmap`, `fmap-zoomout`: the classical WKS functional map (`wks:100`,
//!   min-max columns), without and with ZoomOut;
//! * `descriptor-nn`, `descriptor-nn-zoomout`: nearest neighbours in the
//!   (min-max normalised) pool descriptor space, without and with ZoomOut.
//!
//! Every functional map is fitted from DST to SRC, so that the point map it
//! encodes goes from SRC to DST.

use std::path::PathBuf;

use anyhow::{Context, bail};
use faer::Mat;
use modlat_descriptors::{DescriptorInput, DescriptorSpec, Operators, ResolvedSpec};
use modlat_fmap::{FmapOptions, FunctionalMap, ZoomOutOptions, nearest_point_map, zoomout};
use modlat_laplace::{MassKind, Spectrum, SpectrumOptions};
use modlat_mesh::TriMesh;
use modlat_transfer::PointMap;

use crate::progress::Phase;

/// The point-map methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// WKS functional-map energy with the orientation term, then ZoomOut (the default).
    FmapOrientZoomout,
    /// WKS functional-map energy without the orientation term, then ZoomOut.
    FmapEnergyZoomout,
    /// Functional map on the hks/wks/curv pool, then ZoomOut.
    PoolFmapZoomout,
    /// Classical WKS functional map.
    Fmap,
    /// Classical WKS functional map, then ZoomOut.
    FmapZoomout,
    /// Nearest neighbours in descriptor space.
    DescriptorNn,
    /// Nearest neighbours in descriptor space, then ZoomOut.
    DescriptorNnZoomout,
}

/// Arguments of `modlat pointmap`.
#[derive(clap::Args)]
pub struct Args {
    /// Mesh the map goes from.
    src: PathBuf,
    /// Mesh the map goes to.
    dst: PathBuf,
    /// Output file: line i holds the 1-based DST vertex of SRC vertex i.
    #[arg(long)]
    out: PathBuf,
    /// How the map is computed.
    #[arg(long, value_enum, default_value = "fmap-orient-zoomout")]
    method: Method,
    /// Size of the functional map (basis size of the fit, ZoomOut's first k).
    #[arg(long, default_value_t = 50)]
    k: usize,
    /// ZoomOut's last basis size (eigenpairs computed per shape).
    #[arg(long, default_value_t = 100)]
    k_max: usize,
    /// ZoomOut's growth of k per iteration.
    #[arg(long, default_value_t = 5)]
    step: usize,
    /// Print a summary as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// What `modlat pointmap` did.
#[derive(Debug, serde::Serialize)]
struct Summary {
    src: String,
    dst: String,
    method: Method,
    src_vertices: usize,
    dst_vertices: usize,
    seconds: f64,
    zoomout_sizes: Vec<usize>,
    zoomout_changed: Vec<usize>,
}

struct Loaded {
    mesh: TriMesh,
    spectrum: Spectrum,
    operators: Operators,
}

impl Loaded {
    fn input(&self) -> DescriptorInput<'_> {
        DescriptorInput::new().with_mesh(&self.mesh).with_spectrum(&self.spectrum).with_operators(&self.operators)
    }
}

fn load(path: &std::path::Path, k: usize) -> anyhow::Result<Loaded> {
    let mesh = modlat_io::read_mesh(path).with_context(|| format!("reading {}", path.display()))?;
    if mesh.n_vertices() <= k {
        bail!("{}: {} vertices cannot carry {k} eigenpairs", path.display(), mesh.n_vertices());
    }
    let spectrum = Spectrum::compute(&mesh, k, &SpectrumOptions::default())
        .with_context(|| format!("spectrum of {}", path.display()))?;
    let operators = Operators::new(&mesh, MassKind::Barycentric)?;
    Ok(Loaded { mesh, spectrum, operators })
}

/// Descriptors of `spec` on a shape: min-max columns, or unit `L²(M)` norm.
fn descriptors(shape: &Loaded, spec: &ResolvedSpec, unit_mass_norm: bool) -> anyhow::Result<Mat<f64>> {
    let d = spec.compute(&shape.input())?;
    if !unit_mass_norm {
        return Ok(d.normalized_min_max()?.values);
    }
    let m = &shape.spectrum.mass.diagonal;
    let raw = d.values;
    let mut norms = Vec::with_capacity(raw.ncols());
    for j in 0..raw.ncols() {
        let n = raw.col(j).iter().zip(m).map(|(f, w)| w * f * f).sum::<f64>().sqrt();
        if !(n > 0.0 && n.is_finite()) {
            bail!("descriptor column {j} has zero or non-finite norm");
        }
        norms.push(n);
    }
    Ok(Mat::from_fn(raw.nrows(), raw.ncols(), |i, j| raw[(i, j)] / norms[j]))
}

/// Runs `modlat pointmap`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.k == 0 || args.k > args.k_max || args.step == 0 {
        bail!("need 0 < --k <= --k-max and --step > 0 (got k {}, k-max {}, step {})", args.k, args.k_max, args.step);
    }
    let quiet = args.json;
    let phase = Phase::start("spectra", quiet);
    let (src, dst) = rayon::join(|| load(&args.src, args.k_max), || load(&args.dst, args.k_max));
    let (src, dst) = (src?, dst?);
    phase.done();
    let t0 = std::time::Instant::now();
    let phase = Phase::start(format!("point map ({:?})", args.method), quiet);
    let pool: DescriptorSpec = "hks:50,wks:50,curv:50".parse()?;
    let wks: DescriptorSpec = "wks:100".parse()?;
    let fmap_options = FmapOptions {
        k_source: args.k,
        k_target: args.k,
        laplacian_weight: 1.0,
        commutativity_weight: 0.1,
        commutativity_descriptors: 25,
        ..FmapOptions::default()
    };
    let zoom = ZoomOutOptions { k_start: args.k, k_end: args.k_max, step: args.step };
    let (s, d) = (&src.spectrum, &dst.spectrum);
    // A functional map fitted DST → SRC: its target-to-source map goes SRC → DST.
    let fitted = |spec: &DescriptorSpec, unit: bool| -> anyhow::Result<PointMap> {
        let resolved = spec.resolve(&src.input())?;
        let (fs, fd) = (descriptors(&src, &resolved, unit)?, descriptors(&dst, &resolved, unit)?);
        let (c, _) = FunctionalMap::fit(d, s, fd.as_ref(), fs.as_ref(), &fmap_options)?;
        Ok(c.target_to_source(d, s)?)
    };
    let nn = || -> anyhow::Result<PointMap> {
        let resolved = pool.resolve(&src.input())?;
        let (fs, fd) = (descriptors(&src, &resolved, false)?, descriptors(&dst, &resolved, false)?);
        Ok(nearest_point_map(fs.as_ref(), fd.as_ref())?)
    };
    let pipeline = |orientation: f64| -> anyhow::Result<PointMap> {
        let options = modlat_fmap::PipelineOptions {
            energy: modlat_fmap::FmapEnergy { k_source: args.k, k_target: args.k, orientation, ..Default::default() },
            zoomout: None,
            ..Default::default()
        };
        Ok(modlat_fmap::point_map_between((&src.mesh, s), (&dst.mesh, d), &options)?.0)
    };
    let (initial, refine) = match args.method {
        Method::FmapOrientZoomout => (pipeline(0.1)?, true),
        Method::FmapEnergyZoomout => (pipeline(0.0)?, true),
        Method::PoolFmapZoomout => (fitted(&pool, true)?, true),
        Method::Fmap => (fitted(&wks, false)?, false),
        Method::FmapZoomout => (fitted(&wks, false)?, true),
        Method::DescriptorNn => (nn()?, false),
        Method::DescriptorNnZoomout => (nn()?, true),
    };
    let (map, sizes, changed) = if refine {
        let z = zoomout(s, d, &initial, &zoom)?;
        (z.map, z.report.sizes, z.report.changed)
    } else {
        (initial, Vec::new(), Vec::new())
    };
    phase.done();
    let seconds = t0.elapsed().as_secs_f64();
    let mut text = String::with_capacity(map.from_vertices() * 6);
    for &image in map.images() {
        text.push_str(&(image + 1).to_string());
        text.push('\n');
    }
    std::fs::write(&args.out, text).with_context(|| format!("writing {}", args.out.display()))?;
    let summary = Summary {
        src: args.src.display().to_string(),
        dst: args.dst.display().to_string(),
        method: args.method,
        src_vertices: src.mesh.n_vertices(),
        dst_vertices: dst.mesh.n_vertices(),
        seconds,
        zoomout_sizes: sizes,
        zoomout_changed: changed,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        eprintln!(
            "modlat: wrote {} ({} vertices of {} mapped to {}, {:.1} s)",
            args.out.display(),
            summary.src_vertices,
            summary.src,
            summary.dst,
            seconds
        );
    }
    Ok(())
}
