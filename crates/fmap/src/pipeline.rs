//! The whole point-map pipeline between two meshes: WKS descriptors of unit
//! `L²(M)` norm, a fit ([`PipelineFit`]: the energy of
//! [`FunctionalMap::fit_energy`], optionally with orientation preservation,
//! or the coupled / adjoint-regularised baselines), nearest neighbours, and
//! ZoomOut.
//!
//! Directions: the map goes from `from` to `to`. The functional map is fitted
//! from `to` to `from` (it pulls functions on `to` back to `from`), so the
//! point map it encodes by nearest neighbours of pushed deltas,
//! [`FunctionalMap::target_to_source`], sends every vertex of `from` to a
//! vertex of `to`; ZoomOut then refines that map.

use faer::Mat;
use modlat_laplace::Spectrum;
use modlat_mesh::TriMesh;
use modlat_transfer::PointMap;

use crate::{FmapEnergy, FmapError, FunctionalMap, OrientationOperators, ZoomOutOptions, orientation_operators};

/// Options of [`point_map_between`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineOptions {
    /// Number of WKS energies (descriptors).
    pub descriptors: usize,
    /// The energy of the fit (its `k_source`/`k_target` are the first basis sizes).
    pub energy: FmapEnergy,
    /// Every `orientation_every`-th descriptor gets an orientation operator
    /// (used when `energy.orientation > 0`).
    pub orientation_every: usize,
    /// ZoomOut schedule (`None`: the map of the fit as it is).
    pub zoomout: Option<ZoomOutOptions>,
    /// Which fit gives the initial functional map.
    pub fit: PipelineFit,
}

/// The fit of [`point_map_between`].
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum PipelineFit {
    /// [`FunctionalMap::fit_energy`] with the options' `energy` (and orientation operators).
    #[default]
    Energy,
    /// [`FunctionalMap::fit_coupled`] (Eynard et al. 2016).
    Coupled(crate::CoupledOptions),
    /// [`FunctionalMap::fit_adjoint`] (Huang & Ovsjanikov 2017).
    Adjoint(crate::AdjointOptions),
}

impl Default for PipelineOptions {
    fn default() -> Self {
        Self {
            descriptors: 100,
            energy: FmapEnergy::default(),
            orientation_every: 4,
            zoomout: Some(ZoomOutOptions { k_start: 50, k_end: 100, step: 5 }),
            fit: PipelineFit::Energy,
        }
    }
}

/// What [`point_map_between`] did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PipelineReport {
    /// The map of the fit before ZoomOut (`from` → `to`).
    #[serde(skip)]
    pub initial: PointMap,
    /// The fitted functional map (`to` → `from`: it pulls functions on `to`
    /// back to `from`); its `source_to_target` is the initial map `to` → `from`.
    #[serde(skip)]
    pub fitted: FunctionalMap,
    /// Seconds of descriptors, fit and nearest neighbours (before ZoomOut).
    pub fit_seconds: f64,
    /// The fitted map's energy terms (`None` for the coupled and adjoint fits).
    pub energy: Option<crate::EnergyReport>,
    /// The coupled fit's report (`None` for the other fits).
    pub coupled: Option<crate::CoupledReport>,
    /// ZoomOut's basis sizes and changed vertices per iteration (empty without ZoomOut).
    pub zoomout_sizes: Vec<usize>,
    /// Vertices whose image changed at every ZoomOut iteration.
    pub zoomout_changed: Vec<usize>,
}

/// Wave kernel signatures (Aubry, Schlickewei & Cremers 2011) on every
/// non-constant eigenpair of `spectrum`: `n` log-energies evenly spaced in
/// `[log λ₁ + 2σ, log λ_max − 2σ]`, `σ = 7 (log λ_max − log λ₁) / n`, each band
/// divided by its total weight `Σ_k exp(−(e − log λ_k)²/2σ²)`, then every
/// column scaled to unit `L²(M)` norm (|V| × n).
pub fn wks_unit(spectrum: &Spectrum, n: usize) -> Result<Mat<f64>, FmapError> {
    let lmax = spectrum.evals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let modes: Vec<usize> = (0..spectrum.len()).filter(|&k| spectrum.evals[k] > 1e-10 * lmax).collect();
    if modes.len() < 2 || n == 0 {
        return Err(FmapError::NotEnoughEigenpairs { which: "source", requested: 3, available: spectrum.len() });
    }
    let logs: Vec<f64> = modes.iter().map(|&k| spectrum.evals[k].ln()).collect();
    let (lo, hi) = (logs[0], logs[logs.len() - 1]);
    let sigma = 7.0 * (hi - lo) / n as f64;
    let (a, b) = (lo + 2.0 * sigma, hi - 2.0 * sigma);
    let energies: Vec<f64> =
        (0..n).map(|i| if n == 1 { 0.5 * (a + b) } else { a + (b - a) * i as f64 / (n - 1) as f64 }).collect();
    let coefs = Mat::from_fn(modes.len(), n, |k, e| (-(energies[e] - logs[k]).powi(2) / (2.0 * sigma * sigma)).exp());
    let phi2 = Mat::from_fn(spectrum.n_vertices(), modes.len(), |v, k| spectrum.evecs[(v, modes[k])].powi(2));
    let mut w = crate::basis::a_b(phi2.as_ref(), coefs.as_ref());
    let mass = &spectrum.mass.diagonal;
    for e in 0..n {
        let total: f64 = coefs.col(e).iter().sum();
        let norm = w.col(e).iter().zip(mass).map(|(f, m)| m * (f / total).powi(2)).sum::<f64>().sqrt();
        if !(total > 0.0 && norm > 0.0 && norm.is_finite()) {
            return Err(FmapError::NonFinite { what: "WKS band" });
        }
        let s = 1.0 / (total * norm);
        for v in w.col_mut(e).iter_mut() {
            *v *= s;
        }
    }
    Ok(w)
}

/// A point map from the mesh `from` to the mesh `to` (spectra with at least
/// ZoomOut's `k_end` eigenpairs), by the pipeline of the module docs.
pub fn point_map_between(
    from: (&TriMesh, &Spectrum),
    to: (&TriMesh, &Spectrum),
    options: &PipelineOptions,
) -> Result<(PointMap, PipelineReport), FmapError> {
    let t0 = std::time::Instant::now();
    // Per-shape work of the two shapes side by side (rayon).
    let (df, dt) = rayon::join(|| wks_unit(from.1, options.descriptors), || wks_unit(to.1, options.descriptors));
    let (df, dt) = (df?, dt?);
    // The fit goes `to` → `from`: its source is `to`.
    let (c, energy, coupled) = match &options.fit {
        PipelineFit::Energy => {
            let (c, energy) = energy_fit(from, to, df.as_ref(), dt.as_ref(), options)?;
            (c, Some(energy), None)
        }
        PipelineFit::Coupled(o) => {
            let (c, _, report) = FunctionalMap::fit_coupled(to.1, from.1, dt.as_ref(), df.as_ref(), o)?;
            (c, None, Some(report))
        }
        PipelineFit::Adjoint(o) => (FunctionalMap::fit_adjoint(to.1, from.1, dt.as_ref(), df.as_ref(), o)?, None, None),
    };
    let map = c.target_to_source(to.1, from.1)?;
    let fit_seconds = t0.elapsed().as_secs_f64();
    let mut report = PipelineReport {
        initial: map.clone(),
        fitted: c,
        fit_seconds,
        energy,
        coupled,
        zoomout_sizes: Vec::new(),
        zoomout_changed: Vec::new(),
    };
    match &options.zoomout {
        None => Ok((map, report)),
        Some(z) => {
            let out = crate::zoomout(from.1, to.1, &map, z)?;
            report.zoomout_sizes = out.report.sizes;
            report.zoomout_changed = out.report.changed;
            Ok((out.map, report))
        }
    }
}

/// The energy fit `to` → `from` of [`point_map_between`], with orientation operators when asked.
fn energy_fit(
    from: (&TriMesh, &Spectrum),
    to: (&TriMesh, &Spectrum),
    df: faer::MatRef<'_, f64>,
    dt: faer::MatRef<'_, f64>,
    options: &PipelineOptions,
) -> Result<(FunctionalMap, crate::EnergyReport), FmapError> {
    let e = &options.energy;
    // The fit goes `to` → `from`: its source is `to`.
    let orient = if e.orientation > 0.0 {
        let every = options.orientation_every.max(1);
        let pick = |d: faer::MatRef<'_, f64>| {
            let cols: Vec<usize> = (0..d.ncols()).step_by(every).collect();
            Mat::from_fn(d.nrows(), cols.len(), |i, j| d[(i, cols[j])])
        };
        let (source, target) = rayon::join(
            || orientation_operators(to.0, to.1, e.k_source, pick(dt).as_ref()),
            || orientation_operators(from.0, from.1, e.k_target, pick(df).as_ref()),
        );
        Some(OrientationOperators { source: source?, target: target? })
    } else {
        None
    };
    FunctionalMap::fit_energy(to.1, from.1, dt, df, orient.as_ref(), e)
}
