//! The functional-map energy of the modern pipeline, solved exactly: descriptor
//! preservation, Laplacian commutativity through a bounded mask, descriptor
//! commutativity (Nogneng & Ovsjanikov 2017) and, optionally, orientation
//! preservation (Ren, Poulenard, Wonka & Ovsjanikov 2018).
//!
//! With `C` (r × c) carrying source coefficients (c) to target coefficients
//! (r), `A = Φᵀ M F` (c × q), `B = Φ̃ᵀ M̃ F̃` (r × q), operator pairs
//! `(X_f, Y_f)` (c × c, r × r):
//!
//! ```text
//! E(C) = w_d/τ_d · ½‖C A − B‖² + w_l/τ_l · ½ Σᵢⱼ Mᵢⱼ Cᵢⱼ²
//!      + w_c/τ_c · ½ Σ_f ‖C X_f − Y_f C‖² + w_o/τ_o · ½ Σ_f ‖C W_f − W̃_f C‖²
//! ```
//!
//! * the Laplacian mask `M` is either `(λ̃ᵢ − λⱼ)²` (Ovsjanikov et al. 2012)
//!   or the resolvent mask of Ren, Panine, Wonka & Ovsjanikov (2019,
//!   "Structured regularization of functional map computations"):
//!   `Mᵢⱼ = |R(λ̃ᵢ) − R(λⱼ)|²` with `R(λ) = (λ^γ − i)⁻¹` on eigenvalues
//!   divided by the largest of both spectra — bounded, so the term does not
//!   swamp the others as `k` grows;
//! * the multiplication operators are `X_f = Φᵀ M diag(f) Φ`;
//! * the orientation operators `W_f` (see [`orientation_operator`](crate::orientation_operator))
//!   represent `g ↦ ⟨n × ∇f, ∇g⟩`; an orientation-preserving map commutes
//!   with them, a reflection (left-right flip) anti-commutes;
//! * the weights are relative (`w / Σ w`) and each term is divided by its
//!   size for a map with independent unit entries: `τ_d = m ‖A₁‖² / (c p)`
//!   (`A₁`: A without its constant row, `m = min(r, c)`, `p` the effective
//!   number of independent descriptors `(tr G)² / ‖G‖²`, `G = A₁ᵀ A₁`),
//!   `τ_l = m Σ M / (r c)`, `τ_op = m (r Σ‖X‖² + c Σ‖Y‖² − 2 Σ tr X tr Y) / (r c p)`
//!   (the cross-trace term is left out for the skew orientation operators);
//!   so one set of weights serves shapes of any scale, any basis size and any
//!   number of descriptors;
//! * the first column of `C` (the image of the constant function) is fixed
//!   to `±√(area_target / area_source) e₀`, which a map between surfaces
//!   must satisfy.
//!
//! `E` is quadratic in `vec(C)`, so its minimiser solves one symmetric
//! positive-definite system of `r (c − 1)` unknowns; with
//! `vec(P C Q) = (Qᵀ ⊗ P) vec(C)` (column-major, `(P ⊗ Q)` indexed
//! `[(i + j r), (i' + j' r)] = P_jj' Q_ii'`) the normal matrix is
//!
//! ```text
//! w_d' (A Aᵀ ⊗ I) + w_l' diag(vec M)
//!   + Σ_f [(X_f X_fᵀ) ⊗ I + I ⊗ (Y_fᵀ Y_f) − X_f ⊗ Y_f − X_fᵀ ⊗ Y_fᵀ]   (weighted per family)
//! ```
//!
//! and `Σ_f X_f ⊗ Y_f` is one matrix product (`Σ_f vec(X_f) vec(Y_f)ᵀ`,
//! re-indexed), so the assembly costs `O(q (rc)²)` in a GEMM and the
//! Cholesky solve `O((rc)³ / 3)`.

use faer::{Mat, MatRef};
use modlat_laplace::Spectrum;
use rayon::prelude::*;

use crate::basis::{a_b, at_b, mass_times};
use crate::fit::{Projected, project_descriptors};
use crate::{FmapError, FunctionalMap, MAX_JOINT_UNKNOWNS};

/// The Laplacian-commutativity mask of [`FmapEnergy`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum LaplacianMask {
    /// `(λ̃ᵢ − λⱼ)²` (Ovsjanikov et al. 2012).
    Squared,
    /// `|R(λ̃ᵢ) − R(λⱼ)|²`, `R(λ) = (λ^γ − i)⁻¹` on normalised eigenvalues
    /// (Ren et al. 2019); γ in (0, 1].
    Resolvent {
        /// γ.
        gamma: f64,
    },
}

/// Weights and sizes of [`FunctionalMap::fit_energy`] (module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FmapEnergy {
    /// Size of the source basis (columns of C).
    pub k_source: usize,
    /// Size of the target basis (rows of C).
    pub k_target: usize,
    /// w_d: descriptor preservation.
    pub descriptor: f64,
    /// w_l: Laplacian commutativity.
    pub laplacian: f64,
    /// w_c: descriptor commutativity (every descriptor's operator).
    pub commutativity: f64,
    /// w_o: orientation preservation (needs orientation operators).
    pub orientation: f64,
    /// The Laplacian mask.
    pub mask: LaplacianMask,
    /// Fix the first column of C to the constant function's image.
    pub fix_constant: bool,
}

impl Default for FmapEnergy {
    /// The weights pyFM's README uses (w_d = 1, w_l = 10⁻², w_c = 10⁻¹),
    /// resolvent mask γ = 0.5, k = 50.
    fn default() -> Self {
        Self {
            k_source: 50,
            k_target: 50,
            descriptor: 1.0,
            laplacian: 1e-2,
            commutativity: 1e-1,
            orientation: 0.0,
            mask: LaplacianMask::Resolvent { gamma: 0.5 },
            fix_constant: true,
        }
    }
}

/// Orientation operators of both shapes, one pair per descriptor, on bases
/// at least as large as the fit's (the leading blocks are used).
#[derive(Debug, Clone, Default)]
pub struct OrientationOperators {
    /// `W_f` on the source (c' × c' each, c' ≥ c).
    pub source: Vec<Mat<f64>>,
    /// `W̃_f` on the target (r' × r' each, r' ≥ r); pass the negated
    /// operators to look for an orientation-reversing map.
    pub target: Vec<Mat<f64>>,
}

/// The energy's terms at the solution (unweighted, un-normalised).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct EnergyReport {
    /// `‖C A − B‖ / ‖B‖`.
    pub descriptor_residual: f64,
    /// `½ Σ Mᵢⱼ Cᵢⱼ²`.
    pub laplacian: f64,
    /// `½ Σ_f ‖C X_f − Y_f C‖²`.
    pub commutativity: f64,
    /// `½ Σ_f ‖C W_f − W̃_f C‖²` (0 without orientation operators).
    pub orientation: f64,
}

impl FmapEnergy {
    fn check(&self) -> Result<(), FmapError> {
        for (name, value) in [
            ("descriptor", self.descriptor),
            ("laplacian", self.laplacian),
            ("commutativity", self.commutativity),
            ("orientation", self.orientation),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(FmapError::BadParameter { name, value });
            }
        }
        if self.descriptor + self.laplacian + self.commutativity + self.orientation <= 0.0 {
            return Err(FmapError::BadParameter { name: "sum of the energy weights", value: 0.0 });
        }
        if let LaplacianMask::Resolvent { gamma } = self.mask
            && !(gamma > 0.0 && gamma <= 1.0)
        {
            return Err(FmapError::BadParameter { name: "resolvent gamma", value: gamma });
        }
        let n = self.k_source * self.k_target;
        if n > MAX_JOINT_UNKNOWNS {
            return Err(FmapError::BadParameter { name: "k_source * k_target (energy solve)", value: n as f64 });
        }
        Ok(())
    }
}

/// The Laplacian mask (r × c) for target eigenvalues `lt` and source `ls`.
pub fn laplacian_mask(mask: LaplacianMask, ls: &[f64], lt: &[f64]) -> Mat<f64> {
    match mask {
        LaplacianMask::Squared => Mat::from_fn(lt.len(), ls.len(), |i, j| (lt[i] - ls[j]).powi(2)),
        LaplacianMask::Resolvent { gamma } => {
            let scale = ls.iter().chain(lt).fold(0.0f64, |m, v| m.max(v.abs()));
            let scale = if scale > 0.0 { scale } else { 1.0 };
            let r = |l: f64| {
                let g = (l.abs() / scale).powf(gamma);
                (g / (g * g + 1.0), 1.0 / (g * g + 1.0))
            };
            let rs: Vec<(f64, f64)> = ls.iter().map(|&l| r(l)).collect();
            let rt: Vec<(f64, f64)> = lt.iter().map(|&l| r(l)).collect();
            Mat::from_fn(lt.len(), ls.len(), |i, j| (rs[j].0 - rt[i].0).powi(2) + (rs[j].1 - rt[i].1).powi(2))
        }
    }
}

/// `vec(X_f)` of every descriptor's multiplication operator `Φᵀ M diag(f) Φ`
/// as the columns of a k² × q matrix (row `j + j' k`).
fn multiplication_operators(phi: MatRef<'_, f64>, mass: &modlat_laplace::Mass, f: MatRef<'_, f64>) -> Mat<f64> {
    let (n, k) = (phi.nrows(), phi.ncols());
    let m_phi = mass_times(mass, phi);
    let mut out = Mat::zeros(k * k, f.ncols());
    for j in 0..k {
        // Column j' of P_j: m_v φ_vj φ_vj'.
        let pj = Mat::from_fn(n, k, |v, jp| m_phi[(v, j)] * phi[(v, jp)]);
        let block = at_b(pj.as_ref(), f); // k × q, row j'
        for jp in 0..k {
            for c in 0..f.ncols() {
                out[(j + jp * k, c)] = block[(jp, c)];
            }
        }
    }
    out
}

fn leading(ops: &[Mat<f64>], k: usize, which: &'static str) -> Result<Mat<f64>, FmapError> {
    let mut out = Mat::zeros(k * k, ops.len());
    for (c, op) in ops.iter().enumerate() {
        if op.nrows() < k || op.ncols() < k {
            return Err(FmapError::ShapeMismatch {
                what: format!("{which} orientation operator is {} × {}, the basis has {k}", op.nrows(), op.ncols()),
            });
        }
        for jp in 0..k {
            for j in 0..k {
                out[(j + jp * k, c)] = op[(j, jp)];
            }
        }
    }
    if out.col_iter().any(|col| col.iter().any(|v| !v.is_finite())) {
        return Err(FmapError::NonFinite { what: which });
    }
    Ok(out)
}

/// One family of operator pairs, stacked as `vec` columns.
struct Family {
    x: Mat<f64>,
    y: Mat<f64>,
    weight: f64,
}

impl Family {
    /// `Σ ‖C X − Y C‖²`-normaliser τ (module docs).
    fn tau(&self, c: usize, r: usize, p_eff: f64, skew: bool) -> f64 {
        let m = c.min(r) as f64;
        let (mut pos, mut cross) = (0.0, 0.0);
        for f in 0..self.x.ncols() {
            pos += r as f64 * self.x.col(f).squared_norm_l2() + c as f64 * self.y.col(f).squared_norm_l2();
            let tx: f64 = (0..c).map(|j| self.x[(j + j * c, f)]).sum();
            let ty: f64 = (0..r).map(|i| self.y[(i + i * r, f)]).sum();
            cross += tx * ty;
        }
        let total = if skew { pos } else { (pos - 2.0 * cross).max(0.0) };
        if total <= 1e-12 * pos || total <= 0.0 { 1.0 } else { total * m / (r as f64 * c as f64) / p_eff }
    }

    fn op(&self, f: usize, k: usize, from_y: bool) -> Mat<f64> {
        let src = if from_y { &self.y } else { &self.x };
        Mat::from_fn(k, k, |a, b| src[(a + b * k, f)])
    }
}

/// `(tr G)² / ‖G‖²` for `G = A₁ᵀ A₁` (A without its first row).
fn effective_p(a: MatRef<'_, f64>) -> f64 {
    if a.nrows() < 2 {
        return 1.0;
    }
    let a1 = a.subrows(1, a.nrows() - 1);
    let g = at_b(a1, a1);
    let tr: f64 = (0..g.nrows()).map(|i| g[(i, i)]).sum();
    let den = g.squared_norm_l2();
    if den > 0.0 { tr * tr / den } else { 1.0 }
}

/// The energy's terms as the solve sees them: projected descriptors, the
/// mask, the operator families and every term's weight `w / Σ w / τ`.
struct Terms {
    a: Mat<f64>,
    b: Mat<f64>,
    mask: Mat<f64>,
    families: Vec<Family>,
    wd: f64,
    wl: f64,
}

/// Step 1: project the descriptors, build the mask and the operator families,
/// and normalise every weight by its term's size (module docs).
fn terms(
    source: &Spectrum,
    target: &Spectrum,
    source_desc: MatRef<'_, f64>,
    target_desc: MatRef<'_, f64>,
    orientation: Option<&OrientationOperators>,
    options: &FmapEnergy,
) -> Result<Terms, FmapError> {
    let (c, r) = (options.k_source, options.k_target);
    let Projected { phi, phi_t, a, b } = project_descriptors(source, target, c, r, source_desc, target_desc)?;
    let mask = laplacian_mask(options.mask, &source.evals[..c], &target.evals[..r]);
    let p_eff = (0.5 * (effective_p(a.as_ref()) + effective_p(b.as_ref()))).max(1e-12);
    let m = c.min(r) as f64;
    let total = options.descriptor + options.laplacian + options.commutativity + options.orientation;
    let a1_norm2 = if c > 1 { a.as_ref().subrows(1, c - 1).squared_norm_l2() } else { a.squared_norm_l2() };
    let guard = |v: f64| if v > 0.0 && v.is_finite() { v } else { 1.0 };
    let tau_d = guard(m * a1_norm2 / c as f64 / p_eff);
    let mask_sum: f64 = mask.col_iter().map(|col| col.iter().sum::<f64>()).sum();
    let tau_l = guard(m * mask_sum / (r * c) as f64);
    let mut families = Vec::new();
    if options.commutativity > 0.0 {
        let (x, y) = rayon::join(
            || multiplication_operators(phi, &source.mass, source_desc),
            || multiplication_operators(phi_t, &target.mass, target_desc),
        );
        let fam = Family { x, y, weight: 0.0 };
        let tau = fam.tau(c, r, p_eff, false);
        families.push(Family { weight: options.commutativity / total / tau, ..fam });
    }
    if options.orientation > 0.0 {
        let ops = orientation.ok_or(FmapError::BadParameter {
            name: "orientation weight without orientation operators",
            value: options.orientation,
        })?;
        if ops.source.len() != ops.target.len() || ops.source.is_empty() {
            return Err(FmapError::ShapeMismatch {
                what: format!("{} source against {} target orientation operators", ops.source.len(), ops.target.len()),
            });
        }
        let fam = Family {
            x: leading(&ops.source, c, "source orientation operators")?,
            y: leading(&ops.target, r, "target orientation operators")?,
            weight: 0.0,
        };
        let tau = fam.tau(c, r, p_eff, true);
        families.push(Family { weight: options.orientation / total / tau, ..fam });
    }
    let (wd, wl) = (options.descriptor / total / tau_d, options.laplacian / total / tau_l);
    Ok(Terms { a, b, mask, families, wd, wl })
}

/// Step 2: the normal matrix of `vec(C)` (module docs) and the right-hand side `w_d vec(B Aᵀ)`.
fn normal_equations(t: &Terms, r: usize, c: usize) -> (Mat<f64>, Vec<f64>) {
    let n = r * c;
    let aat = a_b(t.a.as_ref(), t.a.transpose());
    let families: Vec<FamilyProducts> = t.families.iter().map(|fam| FamilyProducts::new(fam, r, c)).collect();
    let mut g = Mat::<f64>::zeros(n, n);
    // Column by column (a column is `r c` entries, in the cache; columns in parallel), every
    // term in the order of the energy: the descriptor term, the Laplacian mask, then each
    // family's. Every entry is summed in the same order whatever the number of threads.
    g.par_col_iter_mut().enumerate().for_each(|(q, col)| {
        let (ip, jp) = (q % r, q / r);
        let col = col.try_as_col_major_mut().expect("an owned column is contiguous").as_slice_mut();
        // Rows (ip, j): w_d (A Aᵀ)[j, jp].
        for j in 0..c {
            col[ip + j * r] += t.wd * aat[(j, jp)];
        }
        col[q] += t.wl * t.mask[(ip, jp)];
        for f in &families {
            f.add_column(col, ip, jp, r, c);
        }
    });
    let bat = a_b(t.b.as_ref(), t.a.transpose());
    let rhs: Vec<f64> = (0..n).map(|p| t.wd * bat[(p % r, p / r)]).collect();
    (g, rhs)
}

/// The products that one operator family's block of the normal matrix,
/// `w Σ_f [(X_f X_fᵀ) ⊗ I + I ⊗ (Y_fᵀ Y_f) − X_f ⊗ Y_f − X_fᵀ ⊗ Y_fᵀ]`, is made of. Every
/// family's are held at once (one `S` of `r² × c²` each, 50 MB at k = 50), so that the normal
/// matrix is filled in one pass.
struct FamilyProducts {
    /// `S[(i + i' r), (j + j' c)] = Σ_f Y_f[i, i'] X_f[j, j']`.
    s: Mat<f64>,
    /// `Σ_f X_f X_fᵀ` (c × c).
    xxt: Mat<f64>,
    /// `Σ_f Y_fᵀ Y_f` (r × r).
    yty: Mat<f64>,
    weight: f64,
}

impl FamilyProducts {
    fn new(fam: &Family, r: usize, c: usize) -> Self {
        let mut xxt = Mat::<f64>::zeros(c, c);
        let mut yty = Mat::<f64>::zeros(r, r);
        for f in 0..fam.x.ncols() {
            let x = fam.op(f, c, false);
            let y = fam.op(f, r, true);
            xxt += a_b(x.as_ref(), x.transpose());
            yty += at_b(y.as_ref(), y.as_ref());
        }
        // The largest product of the fit (r² × c², a sum over the family's operators): on the
        // threads faer is given, each entry summed in the same order on any number of them.
        let mut s = Mat::<f64>::zeros(r * r, c * c);
        faer::linalg::matmul::matmul(
            s.as_mut(),
            faer::Accum::Replace,
            fam.y.as_ref(),
            fam.x.transpose(),
            1.0,
            faer::get_global_parallelism(),
        );
        FamilyProducts { s, xxt, yty, weight: fam.weight }
    }

    /// Adds `w Σ_f ‖C X_f − Y_f C‖²`'s part of column `(ip, jp)` of the normal matrix:
    /// `−w (S[(i + ip r), (j + jp c)] + S[(ip + i r), (jp + j c)])` at row `(i, j)`, then
    /// `w (X Xᵀ)[j, jp]` at rows `(ip, j)` and `w (Yᵀ Y)[i, ip]` at rows `(i, jp)`.
    fn add_column(&self, col: &mut [f64], ip: usize, jp: usize, r: usize, c: usize) {
        let w = self.weight;
        // Both S terms are read from one column of S (r² entries, in the cache) per block.
        for j in 0..c {
            let s1 = &column(&self.s, j + jp * c)[ip * r..(ip + 1) * r];
            let s2 = &column(&self.s, jp + j * c)[ip..];
            for (i, (gv, a)) in col[j * r..(j + 1) * r].iter_mut().zip(s1).enumerate() {
                *gv -= w * (a + s2[i * r]);
            }
        }
        for j in 0..c {
            col[ip + j * r] += w * self.xxt[(j, jp)];
        }
        for i in 0..r {
            col[i + jp * r] += w * self.yty[(i, ip)];
        }
    }
}

/// Column `j` of an owned matrix as a slice.
fn column(m: &Mat<f64>, j: usize) -> &[f64] {
    m.col(j).try_as_col_major().expect("an owned column is contiguous").as_slice()
}

/// Step 3: the fixed entries of `vec(C)` (the constant function's image
/// `±√(area_target / area_source) e₀` when asked) and how many there are.
fn constant_column(source: &Spectrum, target: &Spectrum, r: usize, fix: bool) -> Result<(Vec<f64>, usize), FmapError> {
    let mut fixed = vec![0.0; r];
    if !fix {
        return Ok((fixed, 0));
    }
    let sign = (source.evecs[(0, 0)] * target.evecs[(0, 0)]).signum();
    let area = |s: &Spectrum| s.mass.diagonal.iter().sum::<f64>();
    let (as_, at) = (area(source), area(target));
    if !(as_ > 0.0 && at > 0.0) {
        return Err(FmapError::NonFinite { what: "shape area" });
    }
    fixed[0] = sign * (at / as_).sqrt();
    Ok((fixed, r))
}

/// Step 4: the system on the free entries (the fixed ones moved to the
/// right-hand side, a ridge of 1e-12 of the mean diagonal), solved by Cholesky; C (r × c).
fn solve_free(
    mut g: Mat<f64>,
    rhs: &[f64],
    fixed: &[f64],
    free0: usize,
    r: usize,
    c: usize,
) -> Result<Mat<f64>, FmapError> {
    use faer::linalg::cholesky::llt;
    let n = r * c;
    let nf = n - free0;
    let mut rr = Mat::<f64>::from_fn(nf, 1, |p, _| rhs[p + free0]);
    if free0 > 0 {
        for p in 0..nf {
            let mut v = 0.0;
            for (q, &fq) in fixed.iter().enumerate() {
                v += g[(p + free0, q)] * fq;
            }
            rr[(p, 0)] -= v;
        }
    }
    // The free block is factored where it lies: the normal matrix is the largest array of
    // the fit (48 MB at k = 50), and a copy of it costs more than the factorisation's
    // arithmetic saves (page faults on fresh memory).
    let mut sys = g.as_mut().submatrix_mut(free0, free0, nf, nf);
    let trace = (0..nf).map(|p| sys[(p, p)]).sum::<f64>() / nf.max(1) as f64;
    for p in 0..nf {
        sys[(p, p)] += 1e-12 * trace.max(f64::MIN_POSITIVE);
    }
    let par = faer::get_global_parallelism();
    let mut mem =
        faer::dyn_stack::MemBuffer::try_new(llt::factor::cholesky_in_place_scratch::<f64>(nf, par, Default::default()))
            .map_err(|e| FmapError::Numerical {
                step: "the energy's normal equations",
                why: format!("out of memory: {e:?}"),
            })?;
    llt::factor::cholesky_in_place(
        sys.as_mut(),
        Default::default(),
        par,
        faer::dyn_stack::MemStack::new(&mut mem),
        Default::default(),
    )
    .map_err(|e| FmapError::Numerical {
        step: "the energy's normal equations (Cholesky)",
        why: format!("the {nf} × {nf} system is not positive definite ({e:?}): add descriptors or raise the weights"),
    })?;
    llt::solve::solve_in_place(sys.as_ref(), rr.as_mut(), par, faer::dyn_stack::MemStack::new(&mut []));
    let sol = rr;
    let cm = Mat::from_fn(r, c, |i, j| {
        let p = i + j * r;
        if p < free0 { fixed[p] } else { sol[(p - free0, 0)] }
    });
    if cm.col_iter().any(|col| col.iter().any(|v| !v.is_finite())) {
        return Err(FmapError::NonFinite { what: "fitted C" });
    }
    Ok(cm)
}

impl FunctionalMap {
    /// Fits `C` (k_target × k_source) by minimising the energy of the module
    /// docs exactly, from corresponding descriptors (|V| × q, |Ṽ| × q) and,
    /// when `orientation.orientation > 0`, orientation operators: the terms
    /// and their weights, the normal equations, the fixed constant column,
    /// one Cholesky solve on the free entries.
    pub fn fit_energy(
        source: &Spectrum,
        target: &Spectrum,
        source_desc: MatRef<'_, f64>,
        target_desc: MatRef<'_, f64>,
        orientation: Option<&OrientationOperators>,
        options: &FmapEnergy,
    ) -> Result<(Self, EnergyReport), FmapError> {
        options.check()?;
        let (c, r) = (options.k_source, options.k_target);
        let t = terms(source, target, source_desc, target_desc, orientation, options)?;
        let (g, rhs) = normal_equations(&t, r, c);
        let (fixed, free0) = constant_column(source, target, r, options.fix_constant)?;
        let cm = solve_free(g, &rhs, &fixed, free0, r, c)?;
        let report = energy_report(cm.as_ref(), t.a.as_ref(), t.b.as_ref(), t.mask.as_ref(), &t.families, options);
        Ok((Self::from_matrix(cm)?, report))
    }
}

fn commutator(c: MatRef<'_, f64>, fam: &Family) -> f64 {
    let (r, k) = (c.nrows(), c.ncols());
    (0..fam.x.ncols())
        .map(|f| {
            let x = fam.op(f, k, false);
            let y = fam.op(f, r, true);
            0.5 * (a_b(c, x.as_ref()) - a_b(y.as_ref(), c)).squared_norm_l2()
        })
        .sum()
}

fn energy_report(
    c: MatRef<'_, f64>,
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    mask: MatRef<'_, f64>,
    families: &[Family],
    options: &FmapEnergy,
) -> EnergyReport {
    let diff = a_b(c, a) - b;
    let bn = b.norm_l2();
    let mut lap = 0.0;
    for j in 0..c.ncols() {
        for i in 0..c.nrows() {
            lap += 0.5 * mask[(i, j)] * c[(i, j)].powi(2);
        }
    }
    let mut it = families.iter();
    let commutativity = if options.commutativity > 0.0 { it.next().map_or(0.0, |f| commutator(c, f)) } else { 0.0 };
    let orientation = if options.orientation > 0.0 { it.next().map_or(0.0, |f| commutator(c, f)) } else { 0.0 };
    EnergyReport {
        descriptor_residual: if bn > 0.0 { diff.norm_l2() / bn } else { diff.norm_l2() },
        laplacian: lap,
        commutativity,
        orientation,
    }
}
