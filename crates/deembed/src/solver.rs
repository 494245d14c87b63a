//! The [`Deembedder`] trait, shared options, the nearest-atom start and
//! [`deembed`].

use modlat_embedding::{Embedding, column_sq_distances};

use crate::{DeembedError, DeembedReport, Deembedding, Termination};

/// Stopping rules and the optional proximal term, shared by every solver.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SolverOptions {
    /// Iteration limit.
    pub max_iters: usize,
    /// Absolute tolerance on the residual `‖e(c) − z‖`.
    pub residual_tol: f64,
    /// Relative step tolerance: stop when `‖δ‖ ≤ xtol (‖c‖ + xtol)`.
    pub xtol: f64,
    /// Relative cost-decrease tolerance: Levenberg–Marquardt stops when an
    /// accepted step lowers the cost by less than `ftol · cost`; L-BFGS (whose
    /// test is absolute, `|Δ cost| < tol`) uses `tol = ftol · cost(start)`.
    pub ftol: f64,
    /// Tolerance on the largest gradient entry.
    pub gtol: f64,
    /// Proximal weight `reg`: adds `reg² ‖c − c₀‖² / ε₀` to the cost
    /// (c₀ the start of the solve, ε₀ the [`Embedding::length_scale`] of the
    /// initial atom). Default [`DEFAULT_PROXIMAL`]; `None` = off. A transported
    /// target `z̃ = Ẽ E⁺ e(f)` of a function that is not a training descriptor
    /// lies off the image of `e`, and the minimiser of `‖e(c) − z̃‖` alone can
    /// be far from the function sought even when the solve starts at it (the
    /// residual there is higher); the term keeps the answer near the atoms
    /// that explain z̃ best, and with it Levenberg–Marquardt and L-BFGS reach
    /// the same point (docs/experiments.md, "Held-out transport outliers").
    /// A target exactly on an atom is returned before any solve, so training
    /// descriptors are unaffected; exact inversion of `e` needs `None`.
    pub proximal: Option<f64>,
    /// Where the solve starts.
    pub start: StartRule,
    /// How far from the atoms a solution may lie, in units of the widest
    /// atom bandwidth `√(max_j ε_j)` ([`Embedding::length_scale`]): a
    /// solution farther than that from every atom is discarded (if no solve
    /// stays within reach, the initial atom is returned,
    /// [`Termination::BeyondReach`]). Far from the atoms the diffusion
    /// embedding saturates towards a vertex of the simplex: the objective
    /// flattens, a solver can follow it arbitrarily far (seen on a SHREC'16
    /// partial dog: 600 and 11 600 distance units out, decoded values 40 and
    /// 550 times the training range, while the other solutions on TOSCA and
    /// SHREC'16 lie within a quarter of this reach) and the decoded function is
    /// extrapolation. Default 2; `None` = no limit.
    pub reach: Option<f64>,
}

/// The initial point of a de-embedding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum StartRule {
    /// The atom whose embedding column is nearest to z (docs/method.md §5, the authors' code).
    NearestAtom,
    /// The default: start at the nearest atom; if that solve ends above the
    /// residual tolerance, also solve from the z-weighted barycentre of the atoms `Σ_j z_j c_j / Σ_j z_j`
    /// (z clipped at 0) and keep the solution of lower residual. On the TOSCA
    /// wolves this took the held-out self-error from 5.8 % to 0.006 %: under
    /// local scaling the objective is discontinuous at every atom (the atom is
    /// skipped in its own neighbour list), so a start on an atom is often trapped.
    #[default]
    NearestAtomOrBarycentre,
    /// Solve from the `atoms` nearest atoms and the barycentre; keep the lowest residual.
    MultiStart {
        /// How many of the nearest atoms to start from (≥ 1).
        atoms: usize,
    },
}

/// Default [`SolverOptions::reach`]: twice the widest atom bandwidth.
pub const DEFAULT_REACH: f64 = 2.0;

/// Default [`SolverOptions::proximal`] weight.
pub const DEFAULT_PROXIMAL: f64 = 0.1;

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            max_iters: 50,
            residual_tol: 1e-14,
            xtol: 1e-6,
            ftol: 1e-8,
            gtol: 1e-15,
            proximal: Some(DEFAULT_PROXIMAL),
            start: StartRule::NearestAtomOrBarycentre,
            reach: Some(DEFAULT_REACH),
        }
    }
}

impl SolverOptions {
    pub(crate) fn validate(&self) -> Result<(), DeembedError> {
        let ok = self.max_iters >= 1
            && [self.residual_tol, self.xtol, self.ftol, self.gtol].iter().all(|v| v.is_finite() && *v >= 0.0)
            && self.proximal.is_none_or(|p| p.is_finite() && p >= 0.0)
            && self.reach.is_none_or(|r| r.is_finite() && r > 0.0);
        if ok { Ok(()) } else { Err(DeembedError::InvalidOption { what: format!("{self:?}") }) }
    }
}

/// Relative residual `‖E_j − z‖ ≤ 1e-10 ‖z‖` under which the nearest atom is
/// taken as the exact answer (rounding of `z̃ = Ẽ E⁺ e(f)` for a training descriptor).
pub const EXACT_START_RELATIVE: f64 = 1e-10;

/// What a solver returns besides the point.
#[derive(Debug, Clone, PartialEq)]
pub struct SolveStats {
    /// Iterations.
    pub iterations: usize,
    /// Evaluations of `e`.
    pub evaluations: usize,
    /// Why it stopped.
    pub termination: Termination,
    /// `‖e(c) − z‖` at the returned point, if the solver has it at hand
    /// (else [`deembed`] evaluates it).
    pub residual: Option<f64>,
}

/// A solver of `argmin_c ‖e(c) − z‖²` (+ the optional proximal term) from a
/// given start. Object-safe; implementations: [`crate::LevenbergMarquardt`]
/// and [`crate::Lbfgs`].
pub trait Deembedder: Send + Sync + std::fmt::Debug {
    /// Short name (`"lm"`, `"lbfgs"`).
    fn name(&self) -> &'static str;

    /// The shared options (proximal weight among them).
    fn options(&self) -> &SolverOptions;

    /// Minimises from `start` (length r). `prox_scale` is ε₀ of the proximal
    /// term. Returns the best point found and what happened.
    fn solve(
        &self,
        embedding: &dyn Embedding,
        target: &[f64],
        start: &[f64],
        prox_scale: f64,
    ) -> Result<(Vec<f64>, SolveStats), DeembedError>;
}

/// The atom j whose embedding column `E_j` is nearest to `target`, and `‖E_j − z‖`.
pub fn nearest_atom(embedding: &dyn Embedding, target: &[f64]) -> Result<(usize, f64), DeembedError> {
    check_target(embedding, target)?;
    let d2 = column_sq_distances(embedding.matrix(), target)?;
    let mut best = (0, f64::INFINITY);
    for (j, &d) in d2.iter().enumerate() {
        if d < best.1 {
            best = (j, d);
        }
    }
    Ok((best.0, best.1.sqrt()))
}

pub(crate) fn check_target(embedding: &dyn Embedding, target: &[f64]) -> Result<(), DeembedError> {
    if target.len() != embedding.embed_dim() {
        return Err(DeembedError::ShapeMismatch {
            what: "target embedding vector",
            expected: embedding.embed_dim(),
            found: target.len(),
        });
    }
    if let Some(index) = target.iter().position(|v| !v.is_finite()) {
        return Err(DeembedError::NonFinite { index });
    }
    Ok(())
}

/// What every [`Deembedder::solve`] does first: checks the options, the
/// target and the start, and returns the proximal weight `reg² / ε₀` (0 when
/// off) and the start shifted a hair (1e-6 √ε₀) off its atom. Under local
/// scaling e jumps at every atom (an atom at distance zero is skipped in the
/// query's own neighbour list), so a start exactly on one would give the
/// solver a model or gradient of the wrong branch.
pub(crate) fn prepare_solve(
    options: &SolverOptions,
    embedding: &dyn Embedding,
    target: &[f64],
    start: &[f64],
    prox_scale: f64,
) -> Result<(f64, Vec<f64>), DeembedError> {
    options.validate()?;
    check_target(embedding, target)?;
    let r = embedding.coord_dim();
    if start.len() != r {
        return Err(DeembedError::ShapeMismatch { what: "start point", expected: r, found: start.len() });
    }
    let prox_w2 = match options.proximal {
        Some(w) if prox_scale > 0.0 => w * w / prox_scale,
        _ => 0.0,
    };
    let h = 1e-6 * prox_scale.max(0.0).sqrt() / (r as f64).sqrt();
    Ok((prox_w2, start.iter().map(|v| v + h).collect()))
}

/// `d(z)`: de-embeds `target` (length D) with `solver`, started at the
/// nearest atom (docs/method.md §5). Returns reduced coordinates (length r).
pub fn deembed(
    embedding: &dyn Embedding,
    solver: &dyn Deembedder,
    target: &[f64],
) -> Result<Deembedding, DeembedError> {
    solver.options().validate()?;
    let (init_atom, initial_residual) = nearest_atom(embedding, target)?;
    let start: Vec<f64> = embedding.atoms().col(init_atom).iter().copied().collect();
    let report = |residual, iterations, evaluations, termination| DeembedReport {
        solver: solver.name(),
        init_atom,
        iterations,
        evaluations,
        initial_residual,
        residual,
        termination,
    };
    let z_norm = target.iter().map(|v| v * v).sum::<f64>().sqrt();
    if initial_residual <= solver.options().residual_tol.max(EXACT_START_RELATIVE * z_norm) {
        return Ok(Deembedding { coords: start, report: report(initial_residual, 0, 0, Termination::ExactAtStart) });
    }
    let scale = embedding.length_scale(init_atom);
    // Evaluations of e outside the solvers (residuals they did not report).
    let extra = std::cell::Cell::new(0usize);
    let residual_of = |c: &[f64]| -> Result<f64, DeembedError> {
        extra.set(extra.get() + 1);
        let e = embedding.embed(c)?;
        Ok(e.iter().zip(target).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt())
    };
    // Squared reach: solutions farther than this from every atom are discarded.
    let reach2 = solver.options().reach.map(|r| {
        let widest = (0..embedding.n_atoms()).map(|j| embedding.length_scale(j)).fold(0.0, f64::max);
        r * r * widest
    });
    let beyond_reach = std::cell::Cell::new(0usize);
    // The residual a solution competes with: infinite beyond reach.
    let score = |c: &[f64], stats: &SolveStats| -> Result<f64, DeembedError> {
        if let Some(limit) = reach2
            && !column_sq_distances(embedding.atoms(), c)?.into_iter().any(|d| d <= limit)
        {
            beyond_reach.set(beyond_reach.get() + 1);
            return Ok(f64::INFINITY);
        }
        match stats.residual {
            Some(r) => Ok(r),
            None => residual_of(c),
        }
    };
    let (mut coords, mut stats) = solver.solve(embedding, target, &start, scale)?;
    let mut residual = score(&coords, &stats)?;
    let extra_atoms = match solver.options().start {
        StartRule::NearestAtom => None,
        StartRule::NearestAtomOrBarycentre => Some(0),
        StartRule::MultiStart { atoms } => Some(atoms.saturating_sub(1)),
    };
    if let Some(extra_atoms) = extra_atoms
        && residual > solver.options().residual_tol
    {
        let atoms = embedding.atoms();
        let mut starts: Vec<Vec<f64>> = Vec::new();
        // The barycentre start reads z as weights over the atoms, which only
        // an embedding into R^N (one coordinate per atom, as the diffusion
        // embedding) has; other embeddings skip it.
        let weight: f64 = target.iter().map(|z| z.max(0.0)).sum();
        if weight > 0.0 && target.len() == atoms.ncols() {
            let mut barycentre = vec![0.0; atoms.nrows()];
            for (j, &z) in target.iter().enumerate() {
                if z > 0.0 {
                    for (b, &a) in barycentre.iter_mut().zip(atoms.col(j).iter()) {
                        *b += z * a;
                    }
                }
            }
            starts.push(barycentre.into_iter().map(|b| b / weight).collect());
        }
        if extra_atoms > 0 {
            let mut order: Vec<(f64, usize)> =
                column_sq_distances(embedding.matrix(), target)?.into_iter().zip(0..).collect();
            order.sort_by(|x, y| x.0.total_cmp(&y.0));
            for &(_, j) in order.iter().skip(1).take(extra_atoms) {
                starts.push(atoms.col(j).iter().copied().collect());
            }
        }
        let (mut iterations, mut evaluations) = (stats.iterations, stats.evaluations);
        for s in starts {
            let (c2, s2) = solver.solve(embedding, target, &s, scale)?;
            let r2 = score(&c2, &s2)?;
            iterations += s2.iterations;
            evaluations += s2.evaluations;
            if r2 < residual {
                (coords, residual, stats) = (c2, r2, s2);
            }
        }
        stats.iterations = iterations;
        stats.evaluations = evaluations;
    }
    // Never return a point worse than the initial atom (the objective jumps at
    // atoms), nor one beyond reach.
    if residual > initial_residual {
        let evaluations = stats.evaluations + extra.get();
        let why = if residual.is_infinite() && beyond_reach.get() > 0 {
            Termination::BeyondReach
        } else {
            Termination::StartWasBest
        };
        return Ok(Deembedding { coords: start, report: report(initial_residual, stats.iterations, evaluations, why) });
    }
    let evaluations = stats.evaluations + extra.get();
    Ok(Deembedding { coords, report: report(residual, stats.iterations, evaluations, stats.termination) })
}
