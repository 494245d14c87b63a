//! Spectral descriptors: HKS, WKS and SI-HKS, each a few dense products on
//! the spectrum (`Φ∘Φ` times a k × n coefficient matrix), no loop per vertex.
//!
//! Conventions: `L φ_k = λ_k M φ_k`, eigenvalues ascending, eigenvectors
//! M-orthonormal, rows are vertices.

use std::f64::consts::{LN_10, PI};

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use modlat_laplace::Spectrum;

use crate::{Column, Descriptor, DescriptorError, DescriptorInput, Descriptors};

/// Eigenvalues at most this fraction of the largest one count as zero
/// (the constant modes, one per connected component).
pub const ZERO_EIGENVALUE_RELATIVE: f64 = 1e-8;

/// Indices of the eigenvalues counted as non-zero (see [`ZERO_EIGENVALUE_RELATIVE`]).
pub(crate) fn nonzero_modes(spectrum: &Spectrum) -> Vec<usize> {
    let max = spectrum.evals.iter().fold(0.0_f64, |m, &v| m.max(v.abs()));
    (0..spectrum.len()).filter(|&k| spectrum.evals[k] > ZERO_EIGENVALUE_RELATIVE * max).collect()
}

/// The first and last non-zero eigenvalue, or an error naming `family`.
pub(crate) fn nonzero_range(spectrum: &Spectrum, family: &str, needed: usize) -> Result<(f64, f64), DescriptorError> {
    let nz = nonzero_modes(spectrum);
    match (nz.first(), nz.last()) {
        (Some(&a), Some(&b)) if nz.len() >= needed && spectrum.evals[b] > spectrum.evals[a] => {
            Ok((spectrum.evals[a], spectrum.evals[b]))
        }
        _ => Err(DescriptorError::SpectrumTooShort {
            family: family.into(),
            k: spectrum.len(),
            nonzero: nz.len(),
            needed: needed.max(2),
        }),
    }
}

/// `(Φ∘Φ) C` for `Φ` restricted to the modes `modes` and coefficients `C` (|modes| × m),
/// sequential. `Φ∘Φ` is formed one block of rows at a time, so the |V| × |modes| squares are
/// never held whole (on 28k vertices and 200 modes that would be a 45 MB matrix per family).
fn squared_product(spectrum: &Spectrum, modes: &[usize], coefs: MatRef<'_, f64>) -> Mat<f64> {
    const BLOCK_ROWS: usize = 512;
    let phi = spectrum.evecs.as_ref();
    let n = phi.nrows();
    let mut out = Mat::zeros(n, coefs.ncols());
    let mut squares = Mat::zeros(BLOCK_ROWS.min(n), modes.len());
    let mut first = 0;
    while first < n {
        let rows = BLOCK_ROWS.min(n - first);
        let mut block = squares.as_mut().subrows_mut(0, rows);
        for (j, &mode) in modes.iter().enumerate() {
            let src = phi.col(mode).subrows(first, rows);
            for (x, &v) in block.as_mut().col_mut(j).iter_mut().zip(src.iter()) {
                *x = v * v;
            }
        }
        matmul(out.as_mut().subrows_mut(first, rows), Accum::Replace, block.as_ref(), coefs, 1.0, Par::Seq);
        first += rows;
    }
    out
}

/// `a · b` (sequential: parallelism is across families and columns).
fn product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::zeros(a.nrows(), b.ncols());
    matmul(out.as_mut(), Accum::Replace, a, b, 1.0, Par::Seq);
    out
}

/// `n` values log-spaced from `a` to `b` (both > 0); `[√(ab)]` when `n = 1`.
pub(crate) fn geomspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![(a * b).sqrt()],
        _ => (0..n)
            .map(|i| match i {
                0 => a,
                i if i == n - 1 => b,
                i => (a.ln() + (b.ln() - a.ln()) * i as f64 / (n - 1) as f64).exp(),
            })
            .collect(),
    }
}

/// `n` values evenly spaced from `a` to `b`; `[(a + b)/2]` when `n = 1`.
pub(crate) fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![0.5 * (a + b)],
        _ => (0..n).map(|i| a + (b - a) * i as f64 / (n - 1) as f64).collect(),
    }
}

fn check_times(family: &str, times: &[f64]) -> Result<(), DescriptorError> {
    if times.is_empty() {
        return Err(DescriptorError::BadParameter { family: family.into(), reason: "no times".into() });
    }
    if let Some(t) = times.iter().find(|t| !(**t > 0.0 && t.is_finite())) {
        return Err(DescriptorError::BadParameter {
            family: family.into(),
            reason: format!("times must be finite and > 0, got {t}"),
        });
    }
    Ok(())
}

/// Heat kernel signature (Sun, Ovsjanikov, Guibas 2009):
/// `HKS(x, t) = Σ_k exp(−λ_k t) φ_k(x)²`, one column per time.
///
/// With `scaled`, each column is divided by the heat trace `Σ_k exp(−λ_k t)`
/// (pyFM's `scaled=True`), so that `∫ HKS(·, t) dA = 1` for a lumped mass.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Hks {
    /// Diffusion times, > 0, in the squared length units of the mesh.
    pub times: Vec<f64>,
    /// Divide by the heat trace.
    #[serde(default)]
    pub scaled: bool,
}

impl Hks {
    /// The literature's default times: `n` log-spaced over
    /// `[4 ln10 / λ_max, 4 ln10 / λ_1]` (λ_1 the first non-zero eigenvalue).
    pub fn default_times(spectrum: &Spectrum, n: usize) -> Result<Vec<f64>, DescriptorError> {
        let (l1, lmax) = nonzero_range(spectrum, "hks", 2)?;
        Ok(geomspace(4.0 * LN_10 / lmax, 4.0 * LN_10 / l1, n))
    }

    /// The raw values (|V| × |times|) from a spectrum.
    pub fn values(spectrum: &Spectrum, times: &[f64], scaled: bool) -> Result<Mat<f64>, DescriptorError> {
        check_times("hks", times)?;
        let modes: Vec<usize> = (0..spectrum.len()).collect();
        // Negative round-off eigenvalues would make exp(-λt) > 1; clamp at 0.
        let coefs = Mat::from_fn(modes.len(), times.len(), |k, j| (-spectrum.evals[k].max(0.0) * times[j]).exp());
        let mut values = squared_product(spectrum, &modes, coefs.as_ref());
        if scaled {
            for j in 0..times.len() {
                let trace: f64 = coefs.col(j).iter().sum();
                for v in values.col_mut(j).iter_mut() {
                    *v /= trace;
                }
            }
        }
        Ok(values)
    }
}

impl Descriptor for Hks {
    fn name(&self) -> &str {
        "hks"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        let spectrum = input.spectrum_for("hks")?;
        let values = Self::values(spectrum, &self.times, self.scaled)?;
        let columns = self.times.iter().map(|&t| Column::new("hks", &[("t", t)])).collect();
        Descriptors::new(values, columns)
    }
}

/// Wave kernel signature (Aubry, Schlickewei, Cremers 2011):
/// `WKS(x, e) = Σ_k C_k(e) φ_k(x)² / Σ_k C_k(e)` with
/// `C_k(e) = exp(−(e − log λ_k)² / 2σ²)`, over the non-zero modes only.
///
/// `e` is a log-energy (natural log of an eigenvalue). Each band is
/// normalised by `Σ_k C_k(e)`, so with a lumped mass `∫ WKS(·, e) dA = 1`
/// exactly (M-orthonormal eigenvectors).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Wks {
    /// Log-energies `e`.
    pub energies: Vec<f64>,
    /// Band width σ (log-energy units), > 0.
    pub sigma: f64,
}

/// The WKS variance rule: σ is this many log-energy steps (Aubry et al.).
pub const WKS_VARIANCE: f64 = 7.0;

impl Wks {
    /// Default energies and σ from the spectrum: over `[log λ_1, log λ_max]`
    /// (width `w`), `n` evenly spaced log-energies with step `δ` and
    /// `σ = 7 δ`, keeping a margin of `2σ` at both ends. Solving
    /// `δ = (w − 4σ)/(n − 1)` with `σ = 7δ` gives `δ = w / (n + 27)`.
    ///
    /// (pyFM's `auto_WKS` computes σ = 7 w / n before shrinking the range,
    /// so its actual step is not σ/7 and its range inverts for n < 29.)
    pub fn default_energies(spectrum: &Spectrum, n: usize) -> Result<(Vec<f64>, f64), DescriptorError> {
        let (l1, lmax) = nonzero_range(spectrum, "wks", 2)?;
        let (lo, hi) = (l1.ln(), lmax.ln());
        let delta = (hi - lo) / (n as f64 + 27.0);
        let sigma = WKS_VARIANCE * delta;
        Ok((linspace(lo + 2.0 * sigma, hi - 2.0 * sigma, n), sigma))
    }

    /// The values (|V| × |energies|) from a spectrum.
    pub fn values(spectrum: &Spectrum, energies: &[f64], sigma: f64) -> Result<Mat<f64>, DescriptorError> {
        if !(sigma > 0.0 && sigma.is_finite()) {
            return Err(DescriptorError::BadParameter {
                family: "wks".into(),
                reason: format!("sigma must be finite and > 0, got {sigma}"),
            });
        }
        if let Some(e) = energies.iter().find(|e| !e.is_finite()) {
            return Err(DescriptorError::BadParameter {
                family: "wks".into(),
                reason: format!("energies must be finite, got {e}"),
            });
        }
        let modes = nonzero_modes(spectrum);
        if modes.is_empty() {
            return Err(DescriptorError::SpectrumTooShort {
                family: "wks".into(),
                k: spectrum.len(),
                nonzero: 0,
                needed: 1,
            });
        }
        let log_evals: Vec<f64> = modes.iter().map(|&k| spectrum.evals[k].ln()).collect();
        let mut coefs = Mat::from_fn(modes.len(), energies.len(), |k, j| {
            let d = energies[j] - log_evals[k];
            (-d * d / (2.0 * sigma * sigma)).exp()
        });
        for (j, &e) in energies.iter().enumerate() {
            let total: f64 = coefs.col(j).iter().sum();
            if total.is_nan() || total <= 1e-300 {
                return Err(DescriptorError::BadParameter {
                    family: "wks".into(),
                    reason: format!(
                        "energy e = {e} is too far from every log-eigenvalue (in [{}, {}]) for sigma = {sigma}",
                        log_evals[0],
                        log_evals[log_evals.len() - 1]
                    ),
                });
            }
            for c in coefs.col_mut(j).iter_mut() {
                *c /= total;
            }
        }
        Ok(squared_product(spectrum, &modes, coefs.as_ref()))
    }
}

impl Descriptor for Wks {
    fn name(&self) -> &str {
        "wks"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        let spectrum = input.spectrum_for("wks")?;
        let values = Self::values(spectrum, &self.energies, self.sigma)?;
        let columns = self.energies.iter().map(|&e| Column::new("wks", &[("e", e), ("sigma", self.sigma)])).collect();
        Descriptors::new(values, columns)
    }
}

/// Scale-invariant HKS (Bronstein & Kokkinos 2010).
///
/// HKS is sampled at log-spaced times `t_j = t_0 α^{j/s}`, then
/// `h_j = log HKS(x, t_j)`, `d_j = h_{j+1} − h_j` (a scaling of the shape
/// shifts `h` by a constant, which the difference removes, and shifts `j`,
/// which the Fourier magnitude removes), and the output is
/// `|DFT(d)|(ω)` for `ω = 0 .. n_freq − 1` (DC included, as in the authors' code).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SiHks {
    /// The log-spaced sampling times (at least `2 n_freq − 1`).
    pub times: Vec<f64>,
    /// Number of frequencies kept.
    pub n_freq: usize,
}

/// SI-HKS samples per doubling of time (Bronstein & Kokkinos: α = 2, step 1/16).
pub const SIHKS_PER_OCTAVE: usize = 16;

impl SiHks {
    /// Times at `per_octave` samples per doubling from `a` to (at least) `b`.
    pub fn times_between(a: f64, b: f64, per_octave: usize) -> Vec<f64> {
        let octaves = (b / a).log2().max(0.0);
        let m = (octaves * per_octave as f64).ceil() as usize + 1;
        (0..m).map(|j| a * 2f64.powf(j as f64 / per_octave as f64)).collect()
    }

    /// The default times: the HKS range `[4 ln10 / λ_max, 4 ln10 / λ_1]` at
    /// `per_octave` samples per doubling.
    pub fn default_times(spectrum: &Spectrum, per_octave: usize) -> Result<Vec<f64>, DescriptorError> {
        let (l1, lmax) = nonzero_range(spectrum, "sihks", 2)?;
        Ok(Self::times_between(4.0 * LN_10 / lmax, 4.0 * LN_10 / l1, per_octave))
    }

    /// The values (|V| × n_freq) from a spectrum.
    pub fn values(spectrum: &Spectrum, times: &[f64], n_freq: usize) -> Result<Mat<f64>, DescriptorError> {
        check_times("sihks", times)?;
        let m = times.len().saturating_sub(1);
        if n_freq == 0 || m == 0 || m / 2 + 1 < n_freq {
            return Err(DescriptorError::BadParameter {
                family: "sihks".into(),
                reason: format!(
                    "{n_freq} frequencies need at least {} time samples, got {}",
                    2 * n_freq.max(1) - 1,
                    m + 1
                ),
            });
        }
        let hks = Hks::values(spectrum, times, false)?;
        let n = hks.nrows();
        let mut diff = Mat::zeros(n, m);
        for i in 0..n {
            for j in 0..m {
                let (a, b) = (hks[(i, j)], hks[(i, j + 1)]);
                if !(a > 0.0 && b > 0.0) {
                    return Err(DescriptorError::NonFinite {
                        index: j,
                        column: format!("log hks[t={}] (HKS is not positive here)", times[j]),
                        vertex: i,
                    });
                }
                diff[(i, j)] = b.ln() - a.ln();
            }
        }
        let angle = |j: usize, w: usize| 2.0 * PI * ((w * j) % m) as f64 / m as f64;
        let cos = Mat::from_fn(m, n_freq, |j, w| angle(j, w).cos());
        let sin = Mat::from_fn(m, n_freq, |j, w| angle(j, w).sin());
        let re = product(diff.as_ref(), cos.as_ref());
        let im = product(diff.as_ref(), sin.as_ref());
        Ok(Mat::from_fn(n, n_freq, |i, w| re[(i, w)].hypot(im[(i, w)])))
    }
}

impl Descriptor for SiHks {
    fn name(&self) -> &str {
        "sihks"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        let spectrum = input.spectrum_for("sihks")?;
        let values = Self::values(spectrum, &self.times, self.n_freq)?;
        let columns = (0..self.n_freq).map(|w| Column::new("sihks", &[("w", w as f64)])).collect();
        Descriptors::new(values, columns)
    }
}
