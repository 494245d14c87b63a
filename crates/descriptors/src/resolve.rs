//! [`ResolvedSpec`]: a spec with every scale made absolute (the actual
//! times, energies and band widths), serialisable, so a run can be repeated
//! and the same scales applied to another shape.

use std::sync::atomic::{AtomicU64, Ordering};

use modlat_observe::{Observer, Progress, Silent};
use rayon::prelude::{IntoParallelRefIterator, ParallelIterator};

use crate::curvature::default_curvature_times;
use crate::spectral::{geomspace, linspace};
use crate::{
    ANGLE_BINS, AverageGeodesic, DISTANCE_BINS, Descriptor, DescriptorError, DescriptorInput, DescriptorSpec,
    Descriptors, FamilyKind, FamilySpec, GEODESIC_SAMPLES, GaussCurvature, GeodesicShapeContext, Hks, LocalPca,
    MeanCurvature, PrincipalCurvatures, SIHKS_PER_OCTAVE, ShapeDiameter, SiHks, SpinImages, WKS_VARIANCE, Wks,
};

/// One family with absolute scales.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum ResolvedFamily {
    /// Heat kernel signature.
    Hks(Hks),
    /// Wave kernel signature.
    Wks(Wks),
    /// Scale-invariant HKS.
    Sihks(SiHks),
    /// Multi-scale mean curvature.
    Curv(MeanCurvature),
    /// Multi-scale Gaussian curvature.
    Gauss(GaussCurvature),
    /// Principal curvatures and derived quantities.
    Princ(PrincipalCurvatures),
    /// PCA of local neighbourhoods.
    Pca(LocalPca),
    /// Shape diameter function.
    Sdf(ShapeDiameter),
    /// Average geodesic distance and distance distribution.
    Agd(AverageGeodesic),
    /// Geodesic shape contexts.
    Gsc(GeodesicShapeContext),
    /// Spin images.
    Spin(SpinImages),
}

impl ResolvedFamily {
    /// The family as a [`Descriptor`].
    pub fn descriptor(&self) -> &(dyn Descriptor + Sync) {
        match self {
            ResolvedFamily::Hks(d) => d,
            ResolvedFamily::Wks(d) => d,
            ResolvedFamily::Sihks(d) => d,
            ResolvedFamily::Curv(d) => d,
            ResolvedFamily::Gauss(d) => d,
            ResolvedFamily::Princ(d) => d,
            ResolvedFamily::Pca(d) => d,
            ResolvedFamily::Sdf(d) => d,
            ResolvedFamily::Agd(d) => d,
            ResolvedFamily::Gsc(d) => d,
            ResolvedFamily::Spin(d) => d,
        }
    }

    /// Number of columns it produces.
    pub fn n_columns(&self) -> usize {
        match self {
            ResolvedFamily::Hks(d) => d.times.len(),
            ResolvedFamily::Wks(d) => d.energies.len(),
            ResolvedFamily::Sihks(d) => d.n_freq,
            ResolvedFamily::Curv(d) => d.times.len(),
            ResolvedFamily::Gauss(d) => d.times.len(),
            ResolvedFamily::Princ(d) => 4 * d.times.len(),
            ResolvedFamily::Pca(d) => 3 * d.radii.len(),
            ResolvedFamily::Sdf(d) => d.times.len(),
            ResolvedFamily::Agd(d) => d.n_columns(),
            ResolvedFamily::Gsc(d) => d.n_columns(),
            ResolvedFamily::Spin(d) => d.n_columns(),
        }
    }
}

/// Midpoints of consecutive times, geometric (arithmetic where a time is 0).
fn between_times(times: &[f64]) -> Vec<f64> {
    times.windows(2).map(|w| if w[0] > 0.0 { (w[0] * w[1]).sqrt() } else { 0.5 * (w[0] + w[1]) }).collect()
}

impl FamilySpec {
    /// Makes the scales absolute, choosing defaults from the input where the
    /// spec gives none (see [`Hks::default_times`], [`Wks::default_energies`],
    /// [`SiHks::default_times`], [`default_curvature_times`]).
    pub fn resolve(&self, input: &DescriptorInput<'_>) -> Result<ResolvedFamily, DescriptorError> {
        let n = self.count;
        Ok(match self.kind {
            FamilyKind::Hks => {
                let times = match self.t {
                    Some([a, b]) => geomspace(a, b, n),
                    None => Hks::default_times(input.spectrum_for("hks")?, n)?,
                };
                ResolvedFamily::Hks(Hks { times, scaled: self.scaled })
            }
            FamilyKind::Wks => {
                let (energies, sigma) = match self.e {
                    Some([a, b]) => {
                        let step = if n > 1 { (b - a) / (n - 1) as f64 } else { 0.0 };
                        (linspace(a, b, n), self.sigma.unwrap_or(WKS_VARIANCE * step))
                    }
                    None => {
                        let (e, s) = Wks::default_energies(input.spectrum_for("wks")?, n)?;
                        (e, self.sigma.unwrap_or(s))
                    }
                };
                if sigma.is_nan() || sigma <= 0.0 {
                    return Err(DescriptorError::BadParameter {
                        family: "wks".into(),
                        reason: "sigma resolved to 0; give @sigma=…".into(),
                    });
                }
                ResolvedFamily::Wks(Wks { energies, sigma })
            }
            FamilyKind::Sihks => {
                let per_octave = self.per_octave.unwrap_or(SIHKS_PER_OCTAVE);
                let times = match self.t {
                    Some([a, b]) => SiHks::times_between(a, b, per_octave),
                    None => SiHks::default_times(input.spectrum_for("sihks")?, per_octave)?,
                };
                if times.len() < 2 * n - 1 {
                    return Err(DescriptorError::BadParameter {
                        family: "sihks".into(),
                        reason: format!(
                            "{n} frequencies need at least {} time samples, the range gives {} at {per_octave} per octave; \
                             widen t or raise per_octave",
                            2 * n - 1,
                            times.len()
                        ),
                    });
                }
                ResolvedFamily::Sihks(SiHks { times, n_freq: n })
            }
            FamilyKind::Curv | FamilyKind::Gauss => {
                let name = self.kind.name();
                let times = match self.t {
                    Some([a, b]) => geomspace(a, b, n),
                    None => default_curvature_times(input.mesh_for(name)?, name, n)?,
                };
                if self.kind == FamilyKind::Curv {
                    ResolvedFamily::Curv(MeanCurvature { times })
                } else {
                    ResolvedFamily::Gauss(GaussCurvature { times })
                }
            }
            FamilyKind::Princ => {
                let times = match self.t {
                    Some([a, b]) => geomspace(a, b, n),
                    None => default_curvature_times(input.mesh_for("princ")?, "princ", n)?,
                };
                ResolvedFamily::Princ(PrincipalCurvatures { times })
            }
            FamilyKind::Pca => {
                // Default radii: 2 % to 20 % of √area, log-spaced.
                let radii = match self.r {
                    Some([a, b]) => geomspace(a, b, n),
                    None => {
                        let s = input.mesh_for("pca")?.total_area().sqrt();
                        geomspace(0.02 * s, 0.2 * s, n)
                    }
                };
                ResolvedFamily::Pca(LocalPca { radii })
            }
            FamilyKind::Sdf => {
                // Default: the raw function, then n − 1 curvature-default times.
                let times = match self.t {
                    Some([a, b]) => geomspace(a, b, n),
                    None if n == 1 => vec![0.0],
                    None => {
                        let mut t = vec![0.0];
                        t.extend(default_curvature_times(input.mesh_for("sdf")?, "sdf", n - 1)?);
                        t
                    }
                };
                ResolvedFamily::Sdf(ShapeDiameter { times })
            }
            // Shape-relative scales (√area, the mean geodesic distance):
            // nothing to read from the input.
            FamilyKind::Agd => {
                ResolvedFamily::Agd(AverageGeodesic::with_count(n, self.samples.unwrap_or(GEODESIC_SAMPLES)))
            }
            FamilyKind::Gsc => {
                // Default radii: 1/2 to 3 mean geodesic distances (3 D̄ takes
                // in the whole of a sphere, 2 D̄, and of a long cylinder, 3 D̄).
                let radii = match self.r {
                    Some([a, b]) => geomspace(a, b, n),
                    None if n == 1 => vec![3.0],
                    None => geomspace(0.5, 3.0, n),
                };
                ResolvedFamily::Gsc(GeodesicShapeContext {
                    radii,
                    distance_bins: DISTANCE_BINS,
                    angle_bins: ANGLE_BINS,
                    samples: self.samples.unwrap_or(GEODESIC_SAMPLES),
                })
            }
            FamilyKind::Spin => {
                // Default support radii: 5 % to 20 % of √area, log-spaced.
                let radii = match self.r {
                    Some([a, b]) => geomspace(a, b, n),
                    None => geomspace(0.05, 0.2, n),
                };
                ResolvedFamily::Spin(SpinImages::new(radii))
            }
        })
    }
}

/// A descriptor set with absolute scales: what was computed, exactly.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ResolvedSpec {
    /// The families, in order.
    pub families: Vec<ResolvedFamily>,
}

impl DescriptorSpec {
    /// Resolves every family on `input` (e.g. the source shape).
    pub fn resolve(&self, input: &DescriptorInput<'_>) -> Result<ResolvedSpec, DescriptorError> {
        self.check()?;
        let families = self.families.iter().map(|f| f.resolve(input)).collect::<Result<_, _>>()?;
        Ok(ResolvedSpec { families })
    }

    /// Resolves on `input` and computes there: the one-shot form.
    pub fn compute(&self, input: &DescriptorInput<'_>) -> Result<(Descriptors, ResolvedSpec), DescriptorError> {
        self.compute_observed(input, &Silent)
    }

    /// [`DescriptorSpec::compute`], reporting each finished family to
    /// `observer` (see [`compute_all_observed`]).
    pub fn compute_observed(
        &self,
        input: &DescriptorInput<'_>,
        observer: &dyn Observer,
    ) -> Result<(Descriptors, ResolvedSpec), DescriptorError> {
        let resolved = self.resolve(input)?;
        Ok((resolved.compute_observed(input, observer)?, resolved))
    }
}

impl ResolvedSpec {
    /// Computes every family (in parallel) and concatenates the columns in
    /// spec order. Reusing one `ResolvedSpec` on several shapes gives them
    /// corresponding descriptors (same absolute scales).
    pub fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        self.compute_observed(input, &Silent)
    }

    /// [`ResolvedSpec::compute`], reporting each finished family to
    /// `observer` (see [`compute_all_observed`]).
    pub fn compute_observed(
        &self,
        input: &DescriptorInput<'_>,
        observer: &dyn Observer,
    ) -> Result<Descriptors, DescriptorError> {
        let descriptors: Vec<&(dyn Descriptor + Sync)> = self.families.iter().map(|f| f.descriptor()).collect();
        compute_all_observed(&descriptors, input, observer)
    }

    /// Total number of columns.
    pub fn n_columns(&self) -> usize {
        self.families.iter().map(ResolvedFamily::n_columns).sum()
    }

    /// Held-out scales *between* the training scales: for each family with
    /// n scales, the n − 1 midpoints (geometric for times, arithmetic for
    /// log-energies; WKS keeps its σ). SI-HKS columns are frequencies, not
    /// scales, and are left out. Families with a single scale are left out.
    pub fn interleaved(&self) -> ResolvedSpec {
        let families = self
            .families
            .iter()
            .filter_map(|f| match f {
                ResolvedFamily::Hks(h) if h.times.len() > 1 => {
                    Some(ResolvedFamily::Hks(Hks { times: between_times(&h.times), scaled: h.scaled }))
                }
                ResolvedFamily::Wks(w) if w.energies.len() > 1 => Some(ResolvedFamily::Wks(Wks {
                    energies: w.energies.windows(2).map(|p| 0.5 * (p[0] + p[1])).collect(),
                    sigma: w.sigma,
                })),
                ResolvedFamily::Curv(c) if c.times.len() > 1 => {
                    Some(ResolvedFamily::Curv(MeanCurvature { times: between_times(&c.times) }))
                }
                ResolvedFamily::Gauss(c) if c.times.len() > 1 => {
                    Some(ResolvedFamily::Gauss(GaussCurvature { times: between_times(&c.times) }))
                }
                _ => None,
            })
            .collect();
        ResolvedSpec { families }
    }
}

/// Computes several descriptors in parallel (rayon) and concatenates their
/// columns in the given order.
pub fn compute_all(
    descriptors: &[&(dyn Descriptor + Sync)],
    input: &DescriptorInput<'_>,
) -> Result<Descriptors, DescriptorError> {
    compute_all_observed(descriptors, input, &Silent)
}

/// [`compute_all`], reporting to `observer` once per finished family:
/// `Progress { task: "descriptors", done: families finished so far, total:
/// Some(number of families), detail: the family's name }`. Families run in
/// parallel, so events arrive in completion order (from several threads).
pub fn compute_all_observed(
    descriptors: &[&(dyn Descriptor + Sync)],
    input: &DescriptorInput<'_>,
    observer: &dyn Observer,
) -> Result<Descriptors, DescriptorError> {
    let n = input.n_vertices()?;
    let total = descriptors.len() as u64;
    let finished = AtomicU64::new(0);
    let parts = descriptors
        .par_iter()
        .map(|d| {
            let part = d.compute(input)?;
            let done = finished.fetch_add(1, Ordering::Relaxed) + 1;
            observer.progress(&Progress { task: "descriptors", done, total: Some(total), detail: d.name() });
            Ok(part)
        })
        .collect::<Result<Vec<_>, DescriptorError>>()?;
    if parts.is_empty() {
        return Ok(Descriptors::empty(n));
    }
    Descriptors::concat(&parts)
}
