//! The classical functional map: fitting `C` from descriptors and the
//! Laplacian-commutativity prior, in closed form row by row, and transporting
//! functions with it.
//!
//! # Derivation of the row-wise solve
//!
//! With `A = Φᵀ M F` (k × q, source coefficients of q descriptors),
//! `B = Φ̃ᵀ M̃ F̃` (k̃ × q, target coefficients), `Λ = diag(λ)`, `Λ̃ = diag(λ̃)`,
//! the energy
//!
//! ```text
//! E(C) = ‖C A − B‖²_F + w ‖C Λ − Λ̃ C‖²_F,        C is k̃ × k
//! ```
//!
//! separates over the rows `cᵢᵀ` of `C`: `(C A − B)ᵢ = cᵢᵀ A − Bᵢ` and
//! `(C Λ − Λ̃ C)ᵢⱼ = (λⱼ − λ̃ᵢ) Cᵢⱼ`, so
//!
//! ```text
//! E(C) = Σᵢ ‖Aᵀ cᵢ − Bᵢᵀ‖² + w Σⱼ (λ̃ᵢ − λⱼ)² Cᵢⱼ²
//! ```
//!
//! and setting the gradient of the i-th term to zero gives one k × k
//! symmetric positive semi-definite system per row:
//!
//! ```text
//! (A Aᵀ + w diag((λ̃ᵢ − λⱼ)²)ⱼ) cᵢ = A Bᵢᵀ.
//! ```
//!
//! The weight is made invariant to the shapes' scale and to the number of
//! descriptors: `w = μ ‖B‖²_F / ‖D‖_F` with `Dᵢⱼ = (λ̃ᵢ − λⱼ)²`, so that
//! `μ` (the option [`FmapOptions::laplacian_weight`]) weighs the relative
//! descriptor residual `‖CA − B‖²/‖B‖²` against the normalised commutator.
//! A ridge `ρ · tr(A Aᵀ)/k` (option [`FmapOptions::ridge`]) keeps the system
//! definite when `q < k` and λ̃ᵢ = λⱼ.
//!
//! # Optional descriptor commutativity (Nogneng & Ovsjanikov 2017)
//!
//! With [`FmapOptions::commutativity_weight`] `ν > 0`, the energy gains
//! `w_c Σ_f ‖C X_f − Y_f C‖²_F` with the multiplication operators
//! `X_f = Φᵀ M diag(f) Φ`, `Y_f = Φ̃ᵀ M̃ diag(f̃) Φ̃` (symmetric) of up to
//! [`FmapOptions::commutativity_descriptors`] evenly spaced descriptors. The
//! rows no longer decouple: with `c = vec(C)` (column-major) the normal matrix
//! is `(A Aᵀ) ⊗ I + diag(w D) + w_c Σ_f (X_f² ⊗ I − 2 X_f ⊗ Y_f + I ⊗ Y_f²)`
//! (`P ⊗ Q` indexed `[(i + j k̃), (i' + j' k̃)] = P_jj' Q_ii'`), one dense
//! `k k̃` system, limited to `k k̃ ≤` [`MAX_JOINT_UNKNOWNS`].
//! `w_c = ν ‖B‖² / Σ_f ‖Y_f‖²_F` keeps ν scale-free.

use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef, Side};
use modlat_laplace::Spectrum;

use crate::FmapError;
use crate::basis::{a_b, at_b, basis, check_functions, mass_times};

/// Largest `k · k̃` of the joint (descriptor-commutativity) solve: a dense
/// system of that many unknowns (4096² f64 = 134 MB).
pub const MAX_JOINT_UNKNOWNS: usize = 4096;

/// Parameters of [`FunctionalMap::fit`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FmapOptions {
    /// Size of the source basis (columns of C).
    pub k_source: usize,
    /// Size of the target basis (rows of C).
    pub k_target: usize,
    /// μ: weight of the Laplacian-commutativity term relative to the
    /// (normalised) descriptor term; see the module docs. Default 1: on the
    /// fixture wolves (HKS + WKS, k = 30) μ = 1e-3 / 1e-2 / 0.1 / 1 / 10 gave
    /// mean point-map errors of 51 / 49 / 42 / 4.4 / 4.9 % of √area.
    pub laplacian_weight: f64,
    /// ρ: relative ridge added to every row system.
    pub ridge: f64,
    /// ν: weight of the descriptor-commutativity term (0 = off, the default;
    /// see the module docs).
    pub commutativity_weight: f64,
    /// Largest number of descriptors whose operators enter that term.
    pub commutativity_descriptors: usize,
}

impl Default for FmapOptions {
    fn default() -> Self {
        Self {
            k_source: 60,
            k_target: 60,
            laplacian_weight: 1.0,
            ridge: 1e-12,
            commutativity_weight: 0.0,
            commutativity_descriptors: 30,
        }
    }
}

impl FmapOptions {
    /// Options with both bases of size `k`, other fields default.
    pub fn with_k(k: usize) -> Self {
        Self { k_source: k, k_target: k, ..Self::default() }
    }

    fn check(&self) -> Result<(), FmapError> {
        for (name, value) in [
            ("laplacian_weight", self.laplacian_weight),
            ("ridge", self.ridge),
            ("commutativity_weight", self.commutativity_weight),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(FmapError::BadParameter { name, value });
            }
        }
        Ok(())
    }
}

/// How well a fitted map satisfies its two constraints.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FitReport {
    /// `‖C A − B‖_F / ‖B‖_F`: relative descriptor-preservation residual.
    pub descriptor_residual: f64,
    /// `‖C Λ − Λ̃ C‖_F / (‖C‖_F max(λ̃_max, λ_max))`: relative commutator.
    pub commutator_residual: f64,
}

/// A functional map `C` (k̃ × k) taking coefficients in the source basis
/// `Φ` (|V| × k) to coefficients in the target basis `Φ̃` (|Ṽ| × k̃).
///
/// A function `f` on the source travels as `f̃ = Φ̃ C Φᵀ M f`; with a true
/// vertex correspondence `Π` (|Ṽ| × |V|, `f̃ = Π f`), the ideal is
/// `Φ̃ C ≈ Π Φ`.
#[derive(Debug, Clone, PartialEq)]
pub struct FunctionalMap {
    c: Mat<f64>,
}

impl FunctionalMap {
    /// Wraps a k̃ × k matrix.
    pub fn from_matrix(c: Mat<f64>) -> Result<Self, FmapError> {
        if c.nrows() == 0 || c.ncols() == 0 {
            return Err(FmapError::EmptyBasis);
        }
        if c.col_iter().any(|col| col.iter().any(|v| !v.is_finite())) {
            return Err(FmapError::NonFinite { what: "C" });
        }
        Ok(Self { c })
    }

    /// The matrix `C` (k̃ × k).
    pub fn matrix(&self) -> MatRef<'_, f64> {
        self.c.as_ref()
    }

    /// Source basis size `k` (columns of C).
    pub fn k_source(&self) -> usize {
        self.c.ncols()
    }

    /// Target basis size `k̃` (rows of C).
    pub fn k_target(&self) -> usize {
        self.c.nrows()
    }

    /// Fits `C` from corresponding descriptors `source_desc` (|V| × q) and
    /// `target_desc` (|Ṽ| × q, column i corresponds to column i) with the
    /// Laplacian-commutativity prior, row by row in closed form (module docs).
    pub fn fit(
        source: &Spectrum,
        target: &Spectrum,
        source_desc: MatRef<'_, f64>,
        target_desc: MatRef<'_, f64>,
        options: &FmapOptions,
    ) -> Result<(Self, FitReport), FmapError> {
        options.check()?;
        let Projected { phi, phi_t, a, b } =
            project_descriptors(source, target, options.k_source, options.k_target, source_desc, target_desc)?;
        let (k, kt) = (options.k_source, options.k_target);
        let lam = &source.evals[..k];
        let lam_t = &target.evals[..kt];
        let d = |i: usize, j: usize| (lam_t[i] - lam[j]).powi(2);
        let d_norm =
            (0..kt).flat_map(|i| (0..k).map(move |j| (i, j))).map(|(i, j)| d(i, j).powi(2)).sum::<f64>().sqrt();
        let b_norm2 = b.squared_norm_l2();
        let w = if d_norm > 0.0 { options.laplacian_weight * b_norm2 / d_norm } else { 0.0 };
        let aat = a_b(a.as_ref(), a.transpose());
        let trace = (0..k).map(|j| aat[(j, j)]).sum::<f64>();
        let ridge = options.ridge * trace.max(f64::MIN_POSITIVE) / k as f64;
        // Right-hand sides A Bᵀ: column i is A Bᵢᵀ.
        let rhs = a_b(a.as_ref(), b.transpose());
        if options.commutativity_weight > 0.0 {
            let ops = Operators { phi, phi_t, source_desc, target_desc, source, target };
            let c = joint_solve(&ops, options, aat.as_ref(), rhs.as_ref(), w, &d, ridge, b_norm2)?;
            let report = fit_report(c.as_ref(), a.as_ref(), b.as_ref(), lam, lam_t);
            return Ok((Self { c }, report));
        }
        let mut c = Mat::zeros(kt, k);
        for i in 0..kt {
            let mut sys = aat.clone();
            for j in 0..k {
                sys[(j, j)] += w * d(i, j) + ridge;
            }
            let llt = sys.llt(Side::Lower).map_err(|_| FmapError::SingularRow { row: i })?;
            let ci = llt.solve(rhs.col(i).as_mat());
            for j in 0..k {
                c[(i, j)] = ci[(j, 0)];
            }
        }
        if c.col_iter().any(|col| col.iter().any(|v| !v.is_finite())) {
            return Err(FmapError::NonFinite { what: "fitted C" });
        }
        let report = fit_report(c.as_ref(), a.as_ref(), b.as_ref(), lam, lam_t);
        Ok((Self { c }, report))
    }

    /// Spectral coefficients `C a` (k̃ × m) of transported coefficients `a` (k × m).
    pub fn transport_coefficients(&self, coeffs: MatRef<'_, f64>) -> Result<Mat<f64>, FmapError> {
        if coeffs.nrows() != self.k_source() {
            return Err(FmapError::ShapeMismatch {
                what: format!("coefficients have {} rows, C has {} columns", coeffs.nrows(), self.k_source()),
            });
        }
        Ok(a_b(self.c.as_ref(), coeffs))
    }

    /// Transports source functions `f` (|V| × m) to the target: `Φ̃ C Φᵀ M f` (|Ṽ| × m).
    pub fn transport(&self, source: &Spectrum, target: &Spectrum, f: MatRef<'_, f64>) -> Result<Mat<f64>, FmapError> {
        let phi = basis(source, self.k_source(), "source")?;
        let phi_t = basis(target, self.k_target(), "target")?;
        check_functions(f, source.n_vertices(), "functions to transport")?;
        let coeffs = at_b(phi, mass_times(&source.mass, f).as_ref());
        Ok(a_b(phi_t, a_b(self.c.as_ref(), coeffs.as_ref()).as_ref()))
    }
}

/// The inputs of the descriptor-commutativity operators.
struct Operators<'a> {
    phi: MatRef<'a, f64>,
    phi_t: MatRef<'a, f64>,
    source_desc: MatRef<'a, f64>,
    target_desc: MatRef<'a, f64>,
    source: &'a Spectrum,
    target: &'a Spectrum,
}

/// `Φᵀ M diag(f) Φ` (k × k) for column `col` of `f`, given `MΦ`.
fn multiplication_operator(phi: MatRef<'_, f64>, m_phi: MatRef<'_, f64>, f: MatRef<'_, f64>, col: usize) -> Mat<f64> {
    let fphi = Mat::from_fn(phi.nrows(), phi.ncols(), |i, j| f[(i, col)] * phi[(i, j)]);
    at_b(fphi.as_ref(), m_phi)
}

/// The joint solve with descriptor commutativity (module docs).
#[allow(clippy::too_many_arguments)]
fn joint_solve(
    ops: &Operators<'_>,
    options: &FmapOptions,
    aat: MatRef<'_, f64>,
    rhs: MatRef<'_, f64>,
    w: f64,
    d: &dyn Fn(usize, usize) -> f64,
    ridge: f64,
    b_norm2: f64,
) -> Result<Mat<f64>, FmapError> {
    let (k, kt) = (ops.phi.ncols(), ops.phi_t.ncols());
    let n = k * kt;
    if n > MAX_JOINT_UNKNOWNS {
        return Err(FmapError::BadParameter {
            name: "k_source * k_target (descriptor commutativity)",
            value: n as f64,
        });
    }
    let q = ops.source_desc.ncols();
    let count = options.commutativity_descriptors.clamp(1, q);
    let picked: Vec<usize> = (0..count).map(|i| (i * q) / count + q / (2 * count)).collect();
    let m_phi = mass_times(&ops.source.mass, ops.phi);
    let m_phi_t = mass_times(&ops.target.mass, ops.phi_t);
    let pairs: Vec<(Mat<f64>, Mat<f64>)> = picked
        .iter()
        .map(|&c| {
            (
                multiplication_operator(ops.phi, m_phi.as_ref(), ops.source_desc, c),
                multiplication_operator(ops.phi_t, m_phi_t.as_ref(), ops.target_desc, c),
            )
        })
        .collect();
    let y_norm2: f64 = pairs.iter().map(|(_, y)| y.squared_norm_l2()).sum();
    let wc = if y_norm2 > 0.0 { options.commutativity_weight * b_norm2 / y_norm2 } else { 0.0 };
    let idx = |i: usize, j: usize| i + j * kt;
    let mut g = Mat::<f64>::zeros(n, n);
    // (A Aᵀ) ⊗ I and the Laplacian diagonal.
    for j in 0..k {
        for jp in 0..k {
            for i in 0..kt {
                g[(idx(i, j), idx(i, jp))] += aat[(j, jp)];
            }
        }
    }
    for j in 0..k {
        for i in 0..kt {
            g[(idx(i, j), idx(i, j))] += w * d(i, j) + ridge;
        }
    }
    for (x, y) in &pairs {
        let x2 = a_b(x.as_ref(), x.as_ref());
        let y2 = a_b(y.as_ref(), y.as_ref());
        for j in 0..k {
            for jp in 0..k {
                let xjj = x[(j, jp)];
                for ip in 0..kt {
                    for i in 0..kt {
                        let mut v = -2.0 * xjj * y[(i, ip)];
                        if i == ip {
                            v += x2[(j, jp)];
                        }
                        if j == jp {
                            v += y2[(i, ip)];
                        }
                        g[(idx(i, j), idx(ip, jp))] += wc * v;
                    }
                }
            }
        }
    }
    let r = Mat::from_fn(n, 1, |p, _| rhs[(p / kt, p % kt)]);
    let llt = g.llt(Side::Lower).map_err(|e| FmapError::Numerical {
        step: "the commutativity fit's normal equations (Cholesky)",
        why: format!(
            "the {n} × {n} system is not positive definite ({e:?}): add descriptors or raise the Laplacian weight"
        ),
    })?;
    let sol = llt.solve(r.as_ref());
    let c = Mat::from_fn(kt, k, |i, j| sol[(idx(i, j), 0)]);
    if c.col_iter().any(|col| col.iter().any(|v| !v.is_finite())) {
        return Err(FmapError::NonFinite { what: "fitted C" });
    }
    Ok(c)
}

fn fit_report(c: MatRef<'_, f64>, a: MatRef<'_, f64>, b: MatRef<'_, f64>, lam: &[f64], lam_t: &[f64]) -> FitReport {
    let ca = a_b(c, a);
    let diff = &ca - b;
    let b_norm = b.norm_l2();
    let descriptor_residual = if b_norm > 0.0 { diff.norm_l2() / b_norm } else { diff.norm_l2() };
    let mut comm2 = 0.0;
    for i in 0..c.nrows() {
        for j in 0..c.ncols() {
            comm2 += ((lam[j] - lam_t[i]) * c[(i, j)]).powi(2);
        }
    }
    let scale = c.norm_l2() * lam.iter().chain(lam_t).fold(0.0f64, |m, v| m.max(v.abs()));
    let commutator_residual = if scale > 0.0 { comm2.sqrt() / scale } else { 0.0 };
    FitReport { descriptor_residual, commutator_residual }
}

/// Both bases and the descriptors projected on them, `A = Φᵀ M F` and
/// `B = Φ̃ᵀ M̃ F̃`, after checking the descriptors: the common start of
/// every functional-map fit.
pub(crate) struct Projected<'a> {
    pub(crate) phi: MatRef<'a, f64>,
    pub(crate) phi_t: MatRef<'a, f64>,
    pub(crate) a: Mat<f64>,
    pub(crate) b: Mat<f64>,
}

/// [`Projected`] for bases of `k_source` and `k_target` eigenfunctions.
pub(crate) fn project_descriptors<'a>(
    source: &'a Spectrum,
    target: &'a Spectrum,
    k_source: usize,
    k_target: usize,
    source_desc: MatRef<'_, f64>,
    target_desc: MatRef<'_, f64>,
) -> Result<Projected<'a>, FmapError> {
    let phi = basis(source, k_source, "source")?;
    let phi_t = basis(target, k_target, "target")?;
    check_functions(source_desc, source.n_vertices(), "source descriptors")?;
    check_functions(target_desc, target.n_vertices(), "target descriptors")?;
    if source_desc.ncols() != target_desc.ncols() {
        return Err(FmapError::ShapeMismatch {
            what: format!(
                "{} source descriptors against {} target descriptors",
                source_desc.ncols(),
                target_desc.ncols()
            ),
        });
    }
    if source_desc.ncols() == 0 {
        return Err(FmapError::NoDescriptors);
    }
    let a = at_b(phi, mass_times(&source.mass, source_desc).as_ref());
    let b = at_b(phi_t, mass_times(&target.mass, target_desc).as_ref());
    Ok(Projected { phi, phi_t, a, b })
}
