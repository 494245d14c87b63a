//! Consistent shape maps by semidefinite programming (Huang & Guibas 2013,
//! "Consistent Shape Maps via Semidefinite Programming", SGP 2013; "HG13"):
//! the joint-map baseline of the paper's Table 3.
//!
//! n shapes, shape i sampled at `m_i` points; the pairwise (partial) point
//! maps are stacked in one symmetric block matrix `X` of size `M = Σ m_i`,
//! block `X_ij` (`m_i × m_j`) being the 0/1 correspondence matrix from the
//! points of shape i to those of shape j. A cycle-consistent family of maps
//! is exactly `X = Y Yᵀ` with `Y` stacking the maps of every shape into one
//! universe, so consistency becomes `X ⪰ 0`, `X_ii = I`, `X ≥ 0` (HG13 §4).
//! The initial maps `X^in_ij` enter through the ℓ1 distance
//! `Σ_ij ‖X_ij − X^in_ij‖₁`, which on `[0, 1]` entries is linear:
//! `⟨λ 1 1ᵀ − X^in_ij, X_ij⟩` up to a constant (λ = ½ is the ℓ1 distance
//! itself; smaller λ keeps more of the input). The relaxation
//!
//! ```text
//! min ⟨C, X⟩   s.t.  X ⪰ 0,  X_ii = I,  0 ≤ X_ij ≤ 1
//! ```
//!
//! is solved by ADMM on the splitting `X = Z`, `X` in the PSD cone and `Z` in
//! the polyhedral set (HG13 solve their SDP by ADMM as well): per iteration
//! one dense eigendecomposition of the `M × M` matrix (`O(M³)`, the cost that
//! makes joint methods grow steeply in n) and an entrywise projection.
//! The step size ρ is balanced between the primal and dual residuals.
//! Rounding takes, for every point of shape i, the point of shape j with
//! the largest entry of its row of `X_ij` (a point whose row stays below
//! [`SyncOptions::min_weight`] is left unmatched).
//!
//! Key decisions: the row-sum bounds `X_ij 1 ≤ 1` of the paper's partial
//! formulation are left out (they couple entries across a row and lose the
//! closed-form projection; with one input match per row the ℓ1 cost does not
//! reward a second one); the eigendecomposition runs on one thread
//! (`Par::Seq`) unless [`SyncOptions::threads`] asks for more.
//!
//! ```
//! use modlat_sync::{SyncOptions, SyncProblem};
//! // Three shapes of three points, maps are permutations; one input map is off.
//! let mut p = SyncProblem::new(vec![3, 3, 3]).unwrap();
//! p.add_map(0, 1, &[Some(0), Some(1), Some(2)]).unwrap();
//! p.add_map(1, 2, &[Some(0), Some(1), Some(2)]).unwrap();
//! p.add_map(0, 2, &[Some(1), Some(0), Some(2)]).unwrap(); // inconsistent with 0→1→2
//! let s = p.solve(&SyncOptions::default()).unwrap();
//! assert_eq!(s.map(0, 1), vec![Some(0), Some(1), Some(2)]);
//! ```

mod error;

use std::collections::BTreeMap;
use std::time::Instant;

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use modlat_observe::{Observer, Progress, Silent};

pub use error::SyncError;

/// Largest `M = Σ m_i` accepted (a dense eigendecomposition per iteration).
pub const MAX_SIZE: usize = 8192;

/// Options of [`SyncProblem::solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyncOptions {
    /// λ in the cost `λ 1 1ᵀ − X^in` (0 < λ < 1). Default 0.3: λ = ½ is
    /// the ℓ1 distance itself, which leaves a point's two votes tied when the
    /// two directions of a pair disagree; a smaller λ lets the other shapes'
    /// maps break the tie.
    pub lambda: f64,
    /// Initial ADMM step ρ (> 0). Default 1.
    pub rho: f64,
    /// Iteration cap. Default 500.
    pub max_iterations: usize,
    /// Relative tolerance on the primal and dual residuals. Default `1e-4`.
    pub tolerance: f64,
    /// A point whose largest entry in a block row is `≤ min_weight` stays
    /// unmatched in that block's rounded map. Default 0 (every point whose
    /// row is not all zero is matched).
    pub min_weight: f64,
    /// Threads of the eigendecomposition and products (1: `Par::Seq`, the
    /// default; more: faer's rayon parallelism). Default 1.
    pub threads: usize,
}

impl Default for SyncOptions {
    fn default() -> Self {
        Self { lambda: 0.3, rho: 1.0, max_iterations: 500, tolerance: 1e-4, min_weight: 0.0, threads: 1 }
    }
}

impl SyncOptions {
    fn check(&self) -> Result<(), SyncError> {
        let bad = |name, value, range| Err(SyncError::BadOption { name, value, range });
        if !(self.lambda > 0.0 && self.lambda < 1.0) {
            return bad("lambda", self.lambda, "0 < λ < 1");
        }
        if !(self.rho > 0.0 && self.rho.is_finite()) {
            return bad("rho", self.rho, "finite, > 0");
        }
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return bad("tolerance", self.tolerance, "0 < tol < 1");
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", 0.0, "≥ 1");
        }
        if self.threads == 0 {
            return bad("threads", 0.0, "≥ 1");
        }
        if !(0.0..1.0).contains(&self.min_weight) {
            return bad("min_weight", self.min_weight, "0 ≤ w < 1");
        }
        Ok(())
    }
}

/// n shapes with their point counts and the given pairwise maps.
#[derive(Debug, Clone, PartialEq)]
pub struct SyncProblem {
    sizes: Vec<usize>,
    offsets: Vec<usize>,
    maps: BTreeMap<(usize, usize), Vec<Option<usize>>>,
}

/// What the ADMM did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyncReport {
    /// Iterations run.
    pub iterations: usize,
    /// Whether both residuals fell below the tolerance.
    pub converged: bool,
    /// `‖X − Z‖_F / max(‖X‖_F, ‖Z‖_F)` at the end.
    pub primal_residual: f64,
    /// `ρ ‖Z − Z_prev‖_F / ‖ρ U‖_F` at the end.
    pub dual_residual: f64,
    /// `⟨C, Z⟩` at the end.
    pub objective: f64,
    /// The final step ρ.
    pub rho: f64,
    /// `M = Σ m_i`.
    pub size: usize,
    /// Wall-clock seconds of the solve (set-up, ADMM, not rounding).
    pub seconds: f64,
}

/// The solved relaxation: the feasible block matrix `Z` and its rounded maps.
#[derive(Debug, Clone)]
pub struct Synchronized {
    sizes: Vec<usize>,
    offsets: Vec<usize>,
    z: Mat<f64>,
    min_weight: f64,
    /// What the solver did.
    pub report: SyncReport,
}

impl SyncProblem {
    /// A problem on shapes with `sizes[i]` points each (at least two shapes, none empty).
    pub fn new(sizes: Vec<usize>) -> Result<Self, SyncError> {
        if sizes.len() < 2 {
            return Err(SyncError::Empty { what: "a synchronisation needs at least two shapes" });
        }
        if sizes.contains(&0) {
            return Err(SyncError::Empty { what: "every shape needs at least one point" });
        }
        let total: usize = sizes.iter().sum();
        if total > MAX_SIZE {
            return Err(SyncError::TooLarge { size: total, limit: MAX_SIZE });
        }
        let offsets = sizes
            .iter()
            .scan(0, |acc, &m| {
                let o = *acc;
                *acc += m;
                Some(o)
            })
            .collect();
        Ok(Self { sizes, offsets, maps: BTreeMap::new() })
    }

    /// Number of shapes.
    pub fn n_shapes(&self) -> usize {
        self.sizes.len()
    }

    /// Points per shape.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Sets the initial map `from → to`: `map[a]` is the point of shape `to`
    /// matched with point `a` of shape `from` (`None`: unmatched). Replaces
    /// an earlier map of the same ordered pair. Both directions of a pair may
    /// be given; their votes are averaged.
    pub fn add_map(&mut self, from: usize, to: usize, map: &[Option<usize>]) -> Result<(), SyncError> {
        let n = self.sizes.len();
        for s in [from, to] {
            if s >= n {
                return Err(SyncError::ShapeOutOfRange { shape: s, n_shapes: n });
            }
        }
        if from == to {
            return Err(SyncError::SelfMap { shape: from });
        }
        if map.len() != self.sizes[from] {
            return Err(SyncError::MapLength { from, to, expected: self.sizes[from], found: map.len() });
        }
        if let Some((point, image)) =
            map.iter().enumerate().find_map(|(a, b)| b.filter(|&b| b >= self.sizes[to]).map(|b| (a, b)))
        {
            return Err(SyncError::ImageOutOfRange { from, to, point, image, n_points: self.sizes[to] });
        }
        self.maps.insert((from, to), map.to_vec());
        Ok(())
    }

    /// The cost `C` (symmetric, zero diagonal blocks).
    fn cost(&self, lambda: f64) -> Mat<f64> {
        let m = self.sizes.iter().sum();
        let mut c = Mat::<f64>::zeros(m, m);
        let n = self.sizes.len();
        for i in 0..n {
            for j in (i + 1)..n {
                let forward = self.maps.get(&(i, j));
                let backward = self.maps.get(&(j, i));
                let votes = forward.is_some() as usize + backward.is_some() as usize;
                if votes == 0 {
                    continue;
                }
                let (oi, oj) = (self.offsets[i], self.offsets[j]);
                let w = 1.0 / votes as f64;
                for a in 0..self.sizes[i] {
                    for b in 0..self.sizes[j] {
                        c[(oi + a, oj + b)] = lambda;
                    }
                }
                if let Some(f) = forward {
                    for (a, b) in f.iter().enumerate() {
                        if let Some(b) = b {
                            c[(oi + a, oj + b)] -= w;
                        }
                    }
                }
                if let Some(g) = backward {
                    for (b, a) in g.iter().enumerate() {
                        if let Some(a) = a {
                            c[(oi + a, oj + b)] -= w;
                        }
                    }
                }
                for a in 0..self.sizes[i] {
                    for b in 0..self.sizes[j] {
                        c[(oj + b, oi + a)] = c[(oi + a, oj + b)];
                    }
                }
            }
        }
        c
    }

    /// The input maps as a block matrix (diagonal blocks the identity): the ADMM's start.
    fn input_matrix(&self) -> Mat<f64> {
        let m = self.sizes.iter().sum();
        let mut x = Mat::<f64>::identity(m, m);
        for (&(i, j), map) in &self.maps {
            let (oi, oj) = (self.offsets[i], self.offsets[j]);
            for (a, b) in map.iter().enumerate() {
                if let Some(b) = b {
                    x[(oi + a, oj + b)] = 1.0;
                    x[(oj + b, oi + a)] = 1.0;
                }
            }
        }
        x
    }

    /// Solves the relaxation (module docs) and returns the rounded maps.
    ///
    /// Stopping at `max_iterations` with a residual above `tolerance` is not
    /// an error: the maps are rounded from the last iterate, and the report
    /// says so (`converged` false, the two residuals where it stopped), which
    /// callers check. A failed eigendecomposition is [`SyncError::Eigen`].
    pub fn solve(&self, options: &SyncOptions) -> Result<Synchronized, SyncError> {
        self.solve_observed(options, &Silent)
    }

    /// [`SyncProblem::solve`], reporting every iteration to `observer`
    /// (`task: "hg13"`, `total`: the iteration cap).
    pub fn solve_observed(&self, options: &SyncOptions, observer: &dyn Observer) -> Result<Synchronized, SyncError> {
        options.check()?;
        let t0 = Instant::now();
        let size: usize = self.sizes.iter().sum();
        let c = self.cost(options.lambda);
        let par = if options.threads == 1 { Par::Seq } else { Par::rayon(options.threads) };
        let mut z = self.input_matrix();
        self.project_feasible(&mut z);
        let mut u = Mat::<f64>::zeros(size, size);
        let mut rho = options.rho;
        let mut x = Mat::<f64>::zeros(size, size);
        let mut report = SyncReport {
            iterations: 0,
            converged: false,
            primal_residual: f64::INFINITY,
            dual_residual: f64::INFINITY,
            objective: f64::NAN,
            rho,
            size,
            seconds: 0.0,
        };
        for iteration in 1..=options.max_iterations {
            // X ← Π_PSD(Z − U − C/ρ).
            let v = Mat::from_fn(size, size, |i, j| z[(i, j)] - u[(i, j)] - c[(i, j)] / rho);
            psd_projection(v.as_ref(), &mut x, par).ok_or(SyncError::Eigen { size, iteration })?;
            // Z ← Π_Ω(X + U).
            let z_prev = z.clone();
            for j in 0..size {
                for i in 0..size {
                    z[(i, j)] = x[(i, j)] + u[(i, j)];
                }
            }
            self.project_feasible(&mut z);
            // U ← U + X − Z.
            let (mut r2, mut s2, mut x2, mut z2, mut u2) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for j in 0..size {
                for i in 0..size {
                    let d = x[(i, j)] - z[(i, j)];
                    u[(i, j)] += d;
                    let dz = z[(i, j)] - z_prev[(i, j)];
                    r2 += d * d;
                    s2 += dz * dz;
                    x2 += x[(i, j)] * x[(i, j)];
                    z2 += z[(i, j)] * z[(i, j)];
                    u2 += u[(i, j)] * u[(i, j)];
                }
            }
            let primal = r2.sqrt() / x2.sqrt().max(z2.sqrt()).max(f64::MIN_POSITIVE);
            let dual = s2.sqrt() / u2.sqrt().max(f64::MIN_POSITIVE / rho);
            if !(primal.is_finite() && dual.is_finite()) {
                return Err(SyncError::Eigen { size, iteration });
            }
            report.iterations = iteration;
            report.primal_residual = primal;
            report.dual_residual = dual;
            observer.progress(&Progress {
                task: "hg13",
                done: iteration as u64,
                total: Some(options.max_iterations as u64),
                detail: "",
            });
            if primal <= options.tolerance && dual <= options.tolerance {
                report.converged = true;
                break;
            }
            // Residual balancing (Boyd et al. 2011, §3.4.1); U is scaled with 1/ρ.
            if iteration % 5 == 0 {
                if primal > 10.0 * dual {
                    rho *= 2.0;
                    scale(&mut u, 0.5);
                } else if dual > 10.0 * primal {
                    rho *= 0.5;
                    scale(&mut u, 2.0);
                }
            }
        }
        let mut objective = 0.0;
        for j in 0..size {
            for i in 0..size {
                objective += c[(i, j)] * z[(i, j)];
            }
        }
        report.objective = objective;
        report.rho = rho;
        report.seconds = t0.elapsed().as_secs_f64();
        Ok(Synchronized {
            sizes: self.sizes.clone(),
            offsets: self.offsets.clone(),
            z,
            min_weight: options.min_weight,
            report,
        })
    }

    /// Π_Ω: diagonal blocks the identity, off-diagonal entries clamped to [0, 1], symmetric.
    fn project_feasible(&self, z: &mut Mat<f64>) {
        let size = z.nrows();
        for j in 0..size {
            for i in 0..j {
                let v = (0.5 * (z[(i, j)] + z[(j, i)])).clamp(0.0, 1.0);
                z[(i, j)] = v;
                z[(j, i)] = v;
            }
            z[(j, j)] = z[(j, j)].clamp(0.0, 1.0);
        }
        for (&o, &m) in self.offsets.iter().zip(&self.sizes) {
            for j in 0..m {
                for i in 0..m {
                    z[(o + i, o + j)] = if i == j { 1.0 } else { 0.0 };
                }
            }
        }
    }
}

fn scale(m: &mut Mat<f64>, s: f64) {
    for j in 0..m.ncols() {
        for v in m.col_as_slice_mut(j) {
            *v *= s;
        }
    }
}

/// `out ← V max(Λ, 0) Vᵀ` for the symmetric `v` (its lower triangle); `None` when the EVD fails.
fn psd_projection(v: MatRef<'_, f64>, out: &mut Mat<f64>, par: Par) -> Option<()> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::{ComputeEigenvectors, self_adjoint_evd, self_adjoint_evd_scratch};
    let n = v.nrows();
    let (mut q, mut s) = (Mat::<f64>::zeros(n, n), faer::diag::Diag::<f64>::zeros(n));
    let scratch = self_adjoint_evd_scratch::<f64>(n, ComputeEigenvectors::Yes, par, Default::default());
    let mut buffer = MemBuffer::new(scratch);
    let stack = MemStack::new(&mut buffer);
    self_adjoint_evd(v, s.as_mut(), Some(q.as_mut()), par, stack, Default::default()).ok()?;
    let evals: Vec<f64> = s.column_vector().iter().copied().collect();
    if evals.iter().any(|l| !l.is_finite()) {
        return None;
    }
    let positive: Vec<usize> = (0..n).filter(|&k| evals[k] > 0.0).collect();
    let b = Mat::from_fn(n, positive.len(), |i, k| q[(i, positive[k])] * evals[positive[k]].sqrt());
    matmul(out.as_mut(), Accum::Replace, b.as_ref(), b.transpose(), 1.0, par);
    Some(())
}

impl Synchronized {
    /// Number of shapes.
    pub fn n_shapes(&self) -> usize {
        self.sizes.len()
    }

    /// The feasible block matrix `Z` (`M × M`, entries in [0, 1], `Z_ii = I`).
    pub fn matrix(&self) -> MatRef<'_, f64> {
        self.z.as_ref()
    }

    /// Block `Z_ij` (`m_i × m_j`); shapes out of range give an empty block.
    pub fn block(&self, i: usize, j: usize) -> MatRef<'_, f64> {
        if i >= self.sizes.len() || j >= self.sizes.len() {
            return self.z.as_ref().submatrix(0, 0, 0, 0);
        }
        self.z.as_ref().submatrix(self.offsets[i], self.offsets[j], self.sizes[i], self.sizes[j])
    }

    /// The rounded map `i → j`: for every point of shape i, the point of
    /// shape j with the largest entry of its row of `Z_ij` (`None` when that
    /// entry is `≤ min_weight`; the identity for `i == j`; empty when out of range).
    pub fn map(&self, i: usize, j: usize) -> Vec<Option<usize>> {
        let block = self.block(i, j);
        (0..block.nrows())
            .map(|a| {
                let mut best: Option<(usize, f64)> = None;
                for b in 0..block.ncols() {
                    let v = block[(a, b)];
                    if best.is_none_or(|(_, w)| v > w) {
                        best = Some((b, v));
                    }
                }
                best.filter(|&(_, w)| w > self.min_weight).map(|(b, _)| b)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests;
