//! Shift-invert block Lanczos with thick restarts and locking.
//!
//! The operator is `T = (L − σM)⁻¹ M`, self-adjoint in the M-inner product,
//! with eigenvalues `θ = 1 / (λ − σ)`: the smallest λ become the largest θ and
//! are well separated. The iteration keeps an M-orthonormal basis `V` (and
//! `MV` beside it, so every inner product is a dense product), expands it a
//! block of `b` vectors at a time by one multi-right-hand-side Cholesky solve,
//! orthogonalises each new block against the whole basis with two passes of
//! block classical Gram–Schmidt (BLAS-3), and records the projection
//! coefficients in `H = Vᵀ M T V` (block Arnoldi; symmetric up to rounding,
//! i.e. block Lanczos with full reorthogonalisation).
//!
//! When the basis holds `m` vectors, Rayleigh–Ritz on `H` gives Ritz pairs and,
//! from the coefficients of the next (unexpanded) block, their residual norms
//! for free. The restart keeps the best `p` Ritz vectors plus that next block
//! (thick restart / Krylov–Schur), so no information of the Krylov space is
//! lost. Ritz vectors that have converged are *locked*: they stay in the basis
//! for orthogonalisation but leave the Rayleigh–Ritz problem, decoupled with
//! their Ritz value. Convergence is decided on the true backward error of the
//! original problem (see [`crate::relative_residuals`]).
//!
//! Repeated eigenvalues: a block of size `b` finds up to `b` copies of an
//! eigenvalue from one start; copies beyond `b` are found because each restart
//! re-enters the iteration with rounding in the continuation block, but only
//! slowly, and may be missed. The completeness certificate (a second inertia
//! count, [`check_completeness`]) catches a missed copy, and `eigs` retries
//! with a doubled block.
//!
//! The shift: for σ inside the spectrum, `L − σM` is indefinite and factored
//! by `LDLᵀ`; the wanted Ritz values are the largest |θ| (the eigenvalues
//! nearest σ), the returned pairs are sorted by λ, and they are accepted only
//! if they contain every eigenvalue below σ that the inertia counts.

use std::time::Instant;

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use modlat_observe::{Observer, Progress};

use crate::block::{
    add_product, apply_mass, apply_mass_into, axpy_cols, col_mut, dot, inner_products, relative_residuals,
};
use crate::factor::{Factor, SolveScratch};
use crate::pencil::{Pencil, Shifted, check_completeness};
use crate::{EigsMethod, EigsOptions, EigsReport, LaplaceError, Mass, SparseMat, dense};

/// Relative size below which the coefficients of the full reorthogonalisation
/// pass are not applied (they are rounding noise while the basis is orthogonal).
const SKIP_RELATIVE: f64 = 1e-10;

/// [`shift_invert_block_lanczos_observed`] without an observer.
#[cfg(test)]
pub(crate) fn shift_invert_block_lanczos(
    l: &SparseMat,
    mass: &Mass,
    k: usize,
    pencil: &Pencil,
    shifted: &Shifted,
    options: &EigsOptions,
) -> Result<(Vec<f64>, Mat<f64>, EigsReport), LaplaceError> {
    shift_invert_block_lanczos_observed(l, mass, k, pencil, shifted, options, &modlat_observe::Silent)
}

/// Runs the iteration on the factored `L − σM`; see the module
/// documentation. With σ inside the spectrum the result is checked against
/// the inertia ([`LaplaceError::IncompleteSpectrum`] if an eigenvalue below σ
/// is missing, i.e. the pairs nearest σ are not the k smallest).
///
/// Reports to `observer` after every Rayleigh–Ritz step how many of the k wanted pairs have converged
/// (`eigensolve`, done = converged pairs, total = k); on success a last event
/// with done = k carries the seconds per phase in its detail.
pub(crate) fn shift_invert_block_lanczos_observed(
    l: &SparseMat,
    mass: &Mass,
    k: usize,
    pencil: &Pencil,
    shifted: &Shifted,
    options: &EigsOptions,
    observer: &dyn Observer,
) -> Result<(Vec<f64>, Mat<f64>, EigsReport), LaplaceError> {
    let n = l.nrows();
    let b = options.block_size.max(1);
    let mut m = if options.subspace > 0 { options.subspace } else { (5 * k / 2).max(k + 4 * b) };
    m = m.div_ceil(b) * b;
    while m + b > n && m >= b {
        m -= b;
    }
    if m < k + b {
        // The problem is too small for a Krylov method with this block: solve it densely.
        let t0 = Instant::now();
        let (evals, evecs) = dense::checked(l, mass, k, options.dense_max_bytes)?;
        let report = EigsReport::dense(t0.elapsed().as_secs_f64());
        return Ok((evals, evecs, report));
    }

    let (sigma, chol, factor_seconds) = (shifted.sigma, &shifted.factor, shifted.seconds);
    let below_sigma = shifted.below();
    if let Some(below) = below_sigma
        && below > k
    {
        return Err(LaplaceError::IncompleteSpectrum { sigma, below, found: k });
    }
    let t1 = Instant::now();

    let mut state = State::new(n, m, b, mass, options.seed, options.tol);
    let mut scratch = SolveScratch::new();
    let mut solves = 0;
    let mut restarts = 0;
    // Rayleigh–Ritz also runs part-way, from 2k basis vectors on and every
    // k/8 after: the iteration stops as soon as the top k have converged,
    // without filling (and restarting) a subspace sized for the slow cases.
    let check_step = (k / 8).max(b).div_ceil(b) * b;
    let mut next_check = (2 * k).div_ceil(b) * b;
    let report_progress = |converged: usize| {
        observer.progress(&Progress { task: "eigensolve", done: converged as u64, total: Some(k as u64), detail: "" })
    };
    loop {
        // Expand the basis block by block until it holds m vectors (plus the next block).
        let mut early = None;
        while state.expanded + b <= m {
            state.expand(chol, &mut scratch);
            solves += b;
            if state.expanded >= next_check && state.expanded + b <= m {
                next_check = state.expanded + check_step;
                let t = Instant::now();
                let ritz = state.rayleigh_ritz(k)?;
                state.timing[3] += t.elapsed().as_secs_f64();
                report_progress(ritz.n_converged_top);
                if ritz.n_converged_top >= k {
                    early = Some(ritz);
                    break;
                }
            }
        }
        let t = Instant::now();
        let ritz = match early {
            Some(ritz) => ritz,
            None => {
                let ritz = state.rayleigh_ritz(k)?;
                report_progress(ritz.n_converged_top);
                ritz
            }
        };
        state.timing[3] += t.elapsed().as_secs_f64();
        if ritz.n_converged_top >= k || restarts >= options.max_restarts {
            // The eigenvalues are known before the vectors: the completeness
            // certificate (one more factorisation) runs beside the Ritz
            // vectors and their residuals; it counts only if they are accepted.
            let picks = state.top_k(&ritz, k);
            let evals: Vec<f64> = picks.iter().map(|&i| sigma + 1.0 / ritz.theta[i]).collect();
            let state_ref = &state;
            let vectors_and_residuals = || {
                let t = Instant::now();
                let vectors = state_ref.ritz_combination(&ritz, &picks);
                let t_vectors = t.elapsed().as_secs_f64();
                let t = Instant::now();
                let residuals = relative_residuals(l, mass, &evals, vectors.as_ref());
                (vectors, residuals, t_vectors, t.elapsed().as_secs_f64())
            };
            let certificate = || {
                let t = Instant::now();
                (check_completeness(pencil, &evals), t.elapsed().as_secs_f64())
            };
            let ((vectors, residuals, t_vectors, t_residuals), (certified, t_certificate)) = if state.threads > 1 {
                rayon::join(vectors_and_residuals, certificate)
            } else {
                let first = vectors_and_residuals();
                let worst = first.1.iter().copied().fold(0.0, f64::max);
                // One thread: factor for the certificate only when it will count.
                let second = if worst <= options.tol { certificate() } else { (Ok(()), 0.0) };
                (first, second)
            };
            state.timing[5] += t_vectors;
            state.timing[6] += t_residuals;
            state.timing[7] += t_certificate;
            let worst = residuals.iter().copied().fold(0.0, f64::max);
            if worst <= options.tol {
                // The k Ritz values nearest σ are the k smallest eigenvalues iff
                // they include every eigenvalue below σ (counted by the inertia).
                let found = evals.iter().filter(|&&e| e < sigma).count();
                if let Some(below) = below_sigma
                    && found != below
                {
                    return Err(LaplaceError::IncompleteSpectrum { sigma, below, found });
                }
                certified?;
                let [
                    solve,
                    project,
                    orthonormalise,
                    ritz_seconds,
                    restart,
                    vectors_seconds,
                    residual_seconds,
                    certificate,
                ] = state.timing;
                let profile = format!(
                    "seconds: solve {solve:.3}, project {project:.3}, orthonormalise {orthonormalise:.3}, \
                     rayleigh-ritz {ritz_seconds:.3}, restart {restart:.3}, ritz vectors {vectors_seconds:.3}, \
                     residuals {residual_seconds:.3}, certificate {certificate:.3}; full reorthogonalisation updates {}",
                    state.full_updates
                );
                observer.progress(&Progress {
                    task: "eigensolve",
                    done: k as u64,
                    total: Some(k as u64),
                    detail: &profile,
                });
                let report = EigsReport {
                    method: EigsMethod::Lanczos,
                    sigma,
                    block_size: b,
                    restarts,
                    solves,
                    factor_nnz: chol.nnz(),
                    below_sigma,
                    interior_fallback: false,
                    residuals,
                    factor_seconds,
                    iterate_seconds: t1.elapsed().as_secs_f64(),
                };
                return Ok((evals, vectors, report));
            }
            if restarts >= options.max_restarts {
                let converged = residuals.iter().filter(|&&r| r <= options.tol).count();
                return Err(LaplaceError::NotConverged { converged, k, restarts });
            }
            // The cheap estimate was too optimistic: demand more of it.
            state.tol_estimate *= 0.1;
            if state.expanded + b <= m {
                continue; // stopped part-way: expand further before any restart
            }
        }
        let t = Instant::now();
        state.restart(&ritz, k);
        state.timing[4] += t.elapsed().as_secs_f64();
        restarts += 1;
    }
}

/// The eigenpairs of the small projected matrix of Rayleigh–Ritz. A failed
/// or non-finite decomposition is [`LaplaceError::RayleighRitz`]: taking
/// θ = 0 instead would pass off the unconverged basis as Ritz vectors.
fn ritz_eigen(hs: &Mat<f64>) -> Result<(Vec<f64>, Mat<f64>), LaplaceError> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::{ComputeEigenvectors, self_adjoint_evd, self_adjoint_evd_scratch};
    let size = hs.nrows();
    // On one thread (`Mat::self_adjoint_eigen` follows faer's global
    // parallelism, whose rounding would then depend on the thread count).
    let (mut vectors, mut s) = (Mat::<f64>::zeros(size, size), faer::diag::Diag::<f64>::zeros(size));
    let scratch = self_adjoint_evd_scratch::<f64>(size, ComputeEigenvectors::Yes, Par::Seq, Default::default());
    let mut buffer = MemBuffer::try_new(scratch)
        .map_err(|e| LaplaceError::RayleighRitz { size, reason: format!("out of memory: {e:?}") })?;
    self_adjoint_evd(
        hs.as_ref(),
        s.as_mut(),
        Some(vectors.as_mut()),
        Par::Seq,
        MemStack::new(&mut buffer),
        Default::default(),
    )
    .map_err(|e| LaplaceError::RayleighRitz { size, reason: format!("{e:?}") })?;
    let theta: Vec<f64> = s.column_vector().iter().copied().collect();
    if theta.iter().any(|t| !t.is_finite()) || (0..size).any(|j| vectors.col(j).iter().any(|v| !v.is_finite())) {
        return Err(LaplaceError::RayleighRitz { size, reason: "non-finite eigenpairs".into() });
    }
    Ok((theta, vectors))
}

/// The outcome of one Rayleigh–Ritz step.
struct Ritz {
    /// Ritz values θ of the whole basis (locked first, then active), unsorted.
    theta: Vec<f64>,
    /// Basis-column order giving θ descending.
    order: Vec<usize>,
    /// Eigenvectors of the active block of H (active × active).
    s_active: Mat<f64>,
    /// Whether each Ritz pair counts as converged.
    converged: Vec<bool>,
    /// How many of the top-k Ritz pairs count as converged.
    n_converged_top: usize,
    /// Coupling of the next block to the active Ritz vectors (b × active).
    coupling: Mat<f64>,
}

/// The basis and the projected matrix.
struct State<'a> {
    m: usize,
    b: usize,
    mass: &'a Mass,
    /// Basis, n × (m + b), M-orthonormal in its first `expanded + b` columns.
    /// (`M V` is never stored: inner products take `M x` of the new block.)
    v: Mat<f64>,
    /// Projection coefficients, (m + b) × (m + b).
    h: Mat<f64>,
    /// Columns whose images under T have been taken.
    expanded: usize,
    /// The first `locked` columns are converged, locked Ritz vectors.
    locked: usize,
    /// Their Ritz values.
    locked_theta: Vec<f64>,
    /// Relative tolerance of the residual estimate ‖r‖ / θ.
    tol_estimate: f64,
    rng: SplitMix64,
    /// Column where the last restart resumed expansion.
    restart_col: usize,
    /// Full-pass updates that were not skipped (diagnostics).
    full_updates: usize,
    /// Threads the block products and solves are split over (the rayon pool's).
    threads: usize,
    /// Reused n × b buffers of [`State::expand`].
    buffers: (Mat<f64>, Mat<f64>),
    /// Seconds in: solves, block projection, in-block orthonormalisation,
    /// Rayleigh–Ritz, restart, the final Ritz vectors, their residuals, the
    /// completeness certificate.
    timing: [f64; 8],
}

impl<'a> State<'a> {
    fn new(n: usize, m: usize, b: usize, mass: &'a Mass, seed: u64, tol: f64) -> Self {
        let mut rng = SplitMix64(seed);
        let mut v = Mat::zeros(n, m + b);
        for j in 0..b {
            for x in col_mut(&mut v, j) {
                *x = rng.next_centered();
            }
        }
        let mut state = Self {
            m,
            b,
            mass,
            v,
            h: Mat::zeros(m + b, m + b),
            expanded: 0,
            locked: 0,
            locked_theta: Vec::new(),
            tol_estimate: tol,
            rng,
            restart_col: 0,
            timing: [0.0; 8],
            full_updates: 0,
            threads: rayon::current_num_threads(),
            buffers: (Mat::zeros(0, 0), Mat::zeros(0, 0)),
        };
        state.orthonormalize_block(0);
        state
    }

    /// Takes the image of the block at `expanded`, orthogonalises it and appends it.
    fn expand(&mut self, chol: &Factor, scratch: &mut SolveScratch) {
        let (c, b) = (self.expanded, self.b);
        let filled = c + b;
        let t = Instant::now();
        // Two reused n × b buffers: the new block and `M` times it.
        let (mut x, mut mx) = std::mem::replace(&mut self.buffers, (Mat::zeros(0, 0), Mat::zeros(0, 0)));
        apply_mass_into(self.mass, self.v.subcols(c, b), &mut x);
        chol.solve_lanes(x.as_mut(), self.threads, scratch);
        self.timing[0] += t.elapsed().as_secs_f64();
        let t = Instant::now();
        // Pass 1 is local (the blocks the three-term block recurrence couples
        // to; everything right after a restart); pass 2 is against the whole
        // basis; pass 3 only where pass 2 cancelled much of a column (DGKS).
        let local_from = if c == self.restart_col { 0 } else { c.saturating_sub(b) };
        let mut coef = Mat::zeros(filled, b);
        apply_mass_into(self.mass, x.as_ref(), &mut mx);
        let step = self.coefficients(mx.as_ref(), local_from, filled);
        self.subtract(&mut x, &mut coef, step.as_ref(), local_from);
        apply_mass_into(self.mass, x.as_ref(), &mut mx);
        if local_from > 0 {
            // The full pass: its coefficients are at rounding level while the
            // basis stays orthogonal; the update is skipped when all of them
            // are below `SKIP_RELATIVE` of the column norms.
            let norms: Vec<f64> = (0..b).map(|j| dot(x.col(j), mx.col(j)).max(0.0).sqrt()).collect();
            let step = self.coefficients(mx.as_ref(), 0, filled);
            let big = (0..b).any(|j| (0..filled).any(|i| step[(i, j)].abs() > SKIP_RELATIVE * norms[j]));
            if big {
                self.subtract(&mut x, &mut coef, step.as_ref(), 0);
                apply_mass_into(self.mass, x.as_ref(), &mut mx);
                let after: Vec<f64> = (0..b).map(|j| dot(x.col(j), mx.col(j)).max(0.0).sqrt()).collect();
                if norms.iter().zip(&after).any(|(b0, a)| *a < 0.7 * b0) {
                    let step = self.coefficients(mx.as_ref(), 0, filled);
                    self.subtract(&mut x, &mut coef, step.as_ref(), 0);
                }
                self.full_updates += 1;
            } else {
                let mut dst = coef.as_mut();
                dst += step;
            }
        } else {
            // Right after a start or restart pass 1 was already full: repeat it once.
            let step = self.coefficients(mx.as_ref(), 0, filled);
            self.subtract(&mut x, &mut coef, step.as_ref(), 0);
        }
        self.h.as_mut().submatrix_mut(0, c, filled, b).copy_from(coef.as_ref());
        self.v.as_mut().subcols_mut(filled, b).copy_from(x.as_ref());
        self.buffers = (x, mx);
        self.timing[1] += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let r = self.orthonormalize_block(filled);
        self.timing[2] += t.elapsed().as_secs_f64();
        self.h.as_mut().submatrix_mut(filled, c, b, b).copy_from(r.as_ref());
        self.expanded += b;
    }

    /// `V[:, lo..hi]ᵀ (M x)`, padded with zero rows above `lo`: (hi) × b.
    fn coefficients(&self, mx: MatRef<'_, f64>, lo: usize, hi: usize) -> Mat<f64> {
        let w = hi - lo;
        let mut step = Mat::zeros(hi, mx.ncols());
        step.as_mut().subrows_mut(lo, w).copy_from(inner_products(self.v.subcols(lo, w), mx).transpose());
        step
    }

    /// `x -= V[:, lo..] step[lo..]`, and `coef += step`.
    fn subtract(&self, x: &mut Mat<f64>, coef: &mut Mat<f64>, step: MatRef<'_, f64>, lo: usize) {
        let w = step.nrows() - lo;
        add_product(x.as_mut(), self.v.subcols(lo, w), step.subrows(lo, w), -1.0);
        let mut dst = coef.as_mut();
        dst += step;
    }

    /// M-orthonormalises columns `start..start+b` of `v` among themselves
    /// (they are already orthogonal to the columns before `start`) and returns
    /// the upper-triangular `R` with `X = Q R`, column by column, two passes
    /// of modified Gram–Schmidt per column. A column that vanishes (the
    /// Krylov space became invariant) is replaced by a random vector
    /// orthogonal to everything before it, with a zero in `R`.
    fn orthonormalize_block(&mut self, start: usize) -> Mat<f64> {
        let b = self.b;
        let n = self.v.nrows();
        let mut r = Mat::zeros(b, b);
        // M q_i of the columns of this block done so far.
        let mut mq = Mat::<f64>::zeros(n, b);
        for j in 0..b {
            let col = start + j;
            let norm0 = self.m_norm(col);
            for _pass in 0..2 {
                for i in 0..j {
                    let coef = dot(mq.col(i), self.v.col(col));
                    axpy_cols(&mut self.v, start + i, col, -coef);
                    r[(i, j)] += coef;
                }
            }
            let mut norm = self.m_norm(col);
            if norm.is_nan() || norm <= 1e-10 * norm0 || norm0 == 0.0 {
                // Deflation: restart this direction at random, orthogonal to all before it.
                for x in col_mut(&mut self.v, col) {
                    *x = self.rng.next_centered();
                }
                self.project_out(col);
                self.project_out(col);
                norm = self.m_norm(col);
                r[(j, j)] = 0.0;
            } else {
                r[(j, j)] = norm;
            }
            let inv = 1.0 / norm;
            for x in col_mut(&mut self.v, col) {
                *x *= inv;
            }
            let (q, mqj) = (self.v.col_as_slice(col), mq.col_as_slice_mut(j));
            if self.mass.is_lumped() {
                mqj.iter_mut().zip(q).zip(&self.mass.diagonal).for_each(|((d, x), m)| *d = x * m);
            } else {
                let mcol = apply_mass(self.mass, self.v.subcols(col, 1));
                mq.as_mut().col_mut(j).copy_from(mcol.col(0));
            }
        }
        r
    }

    /// The M-norm of column `col`.
    fn m_norm(&self, col: usize) -> f64 {
        let x = self.v.col(col);
        if self.mass.is_lumped() {
            let x = x.try_as_col_major().map(|c| c.as_slice());
            if let Some(x) = x {
                return x.iter().zip(&self.mass.diagonal).map(|(a, m)| a * a * m).sum::<f64>().max(0.0).sqrt();
            }
        }
        let mcol = apply_mass(self.mass, self.v.subcols(col, 1));
        dot(x, mcol.col(0)).max(0.0).sqrt()
    }

    /// Removes from column `col` its M-components along all columns before it.
    fn project_out(&mut self, col: usize) {
        let mx = apply_mass(self.mass, self.v.subcols(col, 1));
        let c = inner_products(self.v.subcols(0, col), mx.as_ref()).transpose().to_owned();
        let (head, mut tail) = self.v.as_mut().split_at_col_mut(col);
        matmul(tail.as_mut().subcols_mut(0, 1), Accum::Add, head.as_ref(), c.as_ref(), -1.0, Par::Seq);
    }

    /// Rayleigh–Ritz on the active part of the basis (columns `locked..m`).
    fn rayleigh_ritz(&mut self, k: usize) -> Result<Ritz, LaplaceError> {
        let (m, b, nl) = (self.expanded, self.b, self.locked);
        let na = m - nl;
        let mut hs = Mat::zeros(na, na);
        for j in 0..na {
            for i in 0..na {
                hs[(i, j)] = 0.5 * (self.h[(nl + i, nl + j)] + self.h[(nl + j, nl + i)]);
            }
        }
        let (theta_a, s_active) = ritz_eigen(&hs)?;
        let mut coupling = Mat::zeros(b, na);
        matmul(coupling.as_mut(), Accum::Replace, self.h.submatrix(m, nl, b, na), s_active.as_ref(), 1.0, Par::Seq);
        let mut theta = self.locked_theta.clone();
        theta.extend_from_slice(&theta_a);
        let mut residual = vec![0.0; m];
        for j in 0..na {
            residual[nl + j] = (0..b).map(|i| coupling[(i, j)] * coupling[(i, j)]).sum::<f64>().sqrt();
        }
        // Wanted: the eigenvalues nearest σ, i.e. the largest |θ| (θ < 0 for λ < σ).
        let mut order: Vec<usize> = (0..m).collect();
        order.sort_by(|&x, &y| theta[y].abs().total_cmp(&theta[x].abs()));
        let converged: Vec<bool> =
            (0..m).map(|i| i < nl || residual[i] <= self.tol_estimate * theta[i].abs()).collect();
        let n_converged_top = order.iter().take(k).filter(|&&i| converged[i]).count();
        Ok(Ritz { theta, order, s_active, converged, n_converged_top, coupling })
    }

    /// Ritz vectors of the given basis-order indices: locked columns are
    /// copied (they are their own Ritz vectors), active ones are combined by
    /// one product with the active part of the basis only.
    fn ritz_combination(&self, ritz: &Ritz, picks: &[usize]) -> Mat<f64> {
        let (m, nl) = (self.expanded, self.locked);
        let n = self.v.nrows();
        let active: Vec<usize> = picks.iter().copied().filter(|&i| i >= nl).collect();
        let mut s = Mat::zeros(m - nl, active.len());
        for (c, &i) in active.iter().enumerate() {
            s.as_mut().col_mut(c).copy_from(ritz.s_active.col(i - nl));
        }
        let mut combined = Mat::zeros(n, active.len());
        add_product(combined.as_mut(), self.v.subcols(nl, m - nl), s.as_ref(), 1.0);
        let mut out = Mat::zeros(n, picks.len());
        let mut next_active = 0;
        for (c, &i) in picks.iter().enumerate() {
            if i < nl {
                out.as_mut().col_mut(c).copy_from(self.v.col(i));
            } else {
                out.as_mut().col_mut(c).copy_from(combined.col(next_active));
                next_active += 1;
            }
        }
        out
    }

    /// The basis-order indices of the top-k Ritz values (the k largest |θ|)
    /// in ascending order of `λ = σ + 1/θ`, i.e. of `1/θ`.
    fn top_k(&self, ritz: &Ritz, k: usize) -> Vec<usize> {
        let mut picks: Vec<usize> = ritz.order[..k].to_vec();
        picks.sort_by(|&x, &y| (1.0 / ritz.theta[x]).total_cmp(&(1.0 / ritz.theta[y])));
        picks
    }

    /// Thick restart. Locked columns stay where they are; converged top-k
    /// Ritz vectors join them; the best unconverged ones follow up to `p`
    /// columns; then the continuation block. Only the active part of the
    /// basis is recombined.
    fn restart(&mut self, ritz: &Ritz, k: usize) {
        let (m, b, nl_old) = (self.m, self.b, self.locked);
        let p0 = k + (m - k) / 2;
        let mut p = m - b * ((m - p0) / b);
        let mut picks: Vec<usize> = (0..nl_old).collect();
        picks.extend(ritz.order[..k].iter().copied().filter(|&i| i >= nl_old && ritz.converged[i]));
        let new_locked = picks.len();
        // Keep room for at least one block of unconverged vectors.
        while p < new_locked + b && p + b < m {
            p += b;
        }
        let rest: Vec<usize> = ritz
            .order
            .iter()
            .copied()
            .filter(|&i| i >= nl_old && !picks.contains(&i))
            .take(p.saturating_sub(new_locked))
            .collect();
        picks.extend(rest);
        let p = picks.len();
        let moved = self.ritz_combination(ritz, &picks[nl_old..]);
        let next = self.v.subcols(m, b).to_owned();
        self.v.as_mut().subcols_mut(nl_old, p - nl_old).copy_from(moved.as_ref());
        self.v.as_mut().subcols_mut(p, b).copy_from(next.as_ref());
        self.h.fill(0.0);
        for (c, &i) in picks.iter().enumerate() {
            self.h[(c, c)] = ritz.theta[i];
            if c >= new_locked {
                for r in 0..b {
                    self.h[(p + r, c)] = ritz.coupling[(r, i - nl_old)];
                }
            }
        }
        self.locked = new_locked;
        self.locked_theta = picks[..new_locked].iter().map(|&i| ritz.theta[i]).collect();
        self.expanded = p;
        self.restart_col = p;
    }
}

/// A small deterministic generator (SplitMix64) for the start block.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [-0.5, 0.5).
    fn next_centered(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MassKind, cotan_laplacian, dense, mass_matrix};
    use modlat_mesh::primitives;

    #[test]
    fn a_failed_rayleigh_ritz_is_an_error_not_theta_zero() {
        // A projected matrix with a NaN (what a broken basis gives): the
        // decomposition fails or returns NaN, and either way the step is an
        // error naming Rayleigh–Ritz — formerly every θ silently became 0.
        let mut hs = Mat::<f64>::identity(3, 3);
        hs[(1, 0)] = f64::NAN;
        hs[(0, 1)] = f64::NAN;
        match ritz_eigen(&hs) {
            Err(e @ LaplaceError::RayleighRitz { size: 3, .. }) => {
                assert!(e.to_string().contains("Rayleigh-Ritz"), "{e}")
            }
            other => panic!("expected a Rayleigh–Ritz error, got {other:?}"),
        }
        // A healthy matrix: its eigenvalues, ascending.
        let hs = Mat::from_fn(2, 2, |i, j| if i == j { [3.0, 1.0][i] } else { 0.0 });
        let (theta, vectors) = ritz_eigen(&hs).unwrap();
        assert_eq!(theta, vec![1.0, 3.0]);
        assert_eq!(vectors.nrows(), 2);
    }

    #[test]
    fn a_shift_above_half_of_lambda_k_is_caught_by_the_inertia() {
        // Icosphere (642 vertices), k = 9: λ ≈ 0, 2 (×3), 6 (×5), 12 (×7).
        // With σ = 7 (> λ_9 / 2 ≈ 3) the 9 pairs nearest σ are the five near 6
        // and four of the ten at distance ≈ 5 (near 2 and 12): λ₁ = 0, at
        // distance 7, is not among them, while the inertia counts 9 below σ.
        let mesh = primitives::icosphere(3);
        let l = cotan_laplacian(&mesh).unwrap();
        let mass = mass_matrix(&mesh, MassKind::Barycentric).unwrap();
        let options = EigsOptions::default();
        let exact = dense::generalized_eigen(&l, &mass, 16).unwrap().0;
        let pencil = Pencil::new(&l, &mass).unwrap();
        let shifted = pencil.factor(7.0).unwrap();
        assert_eq!(shifted.below(), Some(exact.iter().filter(|&&e| e < 7.0).count()));
        assert_eq!(shifted.below(), Some(9));
        match shift_invert_block_lanczos(&l, &mass, 9, &pencil, &shifted, &options) {
            Err(LaplaceError::IncompleteSpectrum { below: 9, found, .. }) => assert!(found < 9, "found {found}"),
            other => panic!("expected the inertia check to refuse, got {:?}", other.map(|r| r.0)),
        }
        // The completeness certificate: a list with a copy of λ ≈ 2 missing is
        // refused (the inertia below t ≈ 4 counts 4, the list has 3), the full list is not.
        let missing = [exact[0], exact[1], exact[2], exact[4]];
        assert!(matches!(
            check_completeness(&pencil, &missing),
            Err(LaplaceError::MissedEigenvalues { counted: 4, found: 3, .. })
        ));
        check_completeness(&pencil, &exact[..4]).unwrap();
        check_completeness(&pencil, &exact[..9]).unwrap();
        // σ = 1 (< λ_9 / 2): accepted, and equal to the dense eigenvalues.
        let shifted = pencil.factor(1.0).unwrap();
        let (evals, _, report) = shift_invert_block_lanczos(&l, &mass, 9, &pencil, &shifted, &options).unwrap();
        assert_eq!(report.below_sigma, Some(1));
        for (a, b) in evals.iter().zip(&exact) {
            assert!((a - b).abs() < 1e-8, "{evals:?} vs {exact:?}");
        }
    }
}
