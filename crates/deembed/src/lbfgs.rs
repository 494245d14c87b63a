//! argmin's L-BFGS (More–Thuente line search) on the analytic gradient.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use argmin::core::{
    CostFunction, Error as ArgminError, Executor, Gradient, State, TerminationReason, TerminationStatus,
};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use modlat_embedding::{Embedding, EmbeddingError};

use crate::solver::prepare_solve;
use crate::{DeembedError, Deembedder, SolveStats, SolverOptions, Termination};

/// L-BFGS from argmin 0.11 with a More–Thuente line search: the closest
/// match to the paper's MATLAB `fminunc` (quasi-Newton). The gradient is
/// `2 Jᵀ (e(c) − z)` (+ the proximal term's).
#[derive(Debug, Clone)]
pub struct Lbfgs {
    /// Stopping rules and proximal term.
    pub options: SolverOptions,
    /// Number of correction pairs kept.
    pub memory: usize,
}

impl Default for Lbfgs {
    fn default() -> Self {
        Self { options: SolverOptions::default(), memory: 7 }
    }
}

struct Problem<'a> {
    embedding: &'a dyn Embedding,
    target: &'a [f64],
    start: &'a [f64],
    prox_w2: f64,
    /// Evaluations of e, kept outside the problem: argmin consumes the problem
    /// when a run ends in an error, and the count is reported all the same.
    evaluations: &'a AtomicUsize,
    /// The first embedding error: argmin's L-BFGS turns an error inside its
    /// line search into a termination ("line search terminated"), so the
    /// error is kept here and [`Lbfgs::solve`] returns it as an error.
    failure: &'a Mutex<Option<EmbeddingError>>,
    /// The last point evaluated, with its cost and gradient: the line search
    /// asks for the cost and then the gradient of the same point, and one
    /// fused evaluation gives both. The buffers are reused from point to point.
    last: Mutex<Evaluated>,
}

/// A point with its cost and gradient, and the embedding scratch.
#[derive(Default)]
struct Evaluated {
    valid: bool,
    point: Vec<f64>,
    cost: f64,
    grad: Vec<f64>,
    e: Vec<f64>,
}

impl Problem<'_> {
    fn prox(&self, c: &[f64]) -> f64 {
        if self.prox_w2 > 0.0 {
            self.prox_w2 * c.iter().zip(self.start).map(|(a, b)| (a - b) * (a - b)).sum::<f64>()
        } else {
            0.0
        }
    }

    /// Cost and gradient at `c`, from the cache when `c` was the last point.
    fn evaluate(&self, c: &[f64]) -> Result<(f64, Vec<f64>), ArgminError> {
        let mut last = self.last.lock().map_err(|_| ArgminError::msg("poisoned evaluation cache"))?;
        let last = &mut *last;
        if last.valid && last.point.as_slice() == c {
            return Ok((last.cost, last.grad.clone()));
        }
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        last.valid = false;
        last.e.resize(self.embedding.embed_dim(), 0.0);
        last.grad.resize(self.embedding.coord_dim(), 0.0);
        let data = match self.embedding.embed_residual_gradient(c, self.target, &mut last.e, &mut last.grad) {
            Ok(data) => data,
            Err(error) => {
                let message = ArgminError::msg(error.to_string());
                if let Ok(mut slot) = self.failure.lock() {
                    slot.get_or_insert(error);
                }
                return Err(message);
            }
        };
        for (k, gk) in last.grad.iter_mut().enumerate() {
            *gk *= 2.0;
            if self.prox_w2 > 0.0 {
                *gk += 2.0 * self.prox_w2 * (c[k] - self.start[k]);
            }
        }
        last.cost = data + self.prox(c);
        last.point.clear();
        last.point.extend_from_slice(c);
        last.valid = true;
        Ok((last.cost, last.grad.clone()))
    }
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, c: &Self::Param) -> Result<Self::Output, ArgminError> {
        Ok(self.evaluate(c)?.0)
    }
}

impl Gradient for Problem<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;

    fn gradient(&self, c: &Self::Param) -> Result<Self::Gradient, ArgminError> {
        Ok(self.evaluate(c)?.1)
    }
}

impl Deembedder for Lbfgs {
    fn name(&self) -> &'static str {
        "lbfgs"
    }

    fn options(&self) -> &SolverOptions {
        &self.options
    }

    fn solve(
        &self,
        embedding: &dyn Embedding,
        target: &[f64],
        start: &[f64],
        prox_scale: f64,
    ) -> Result<(Vec<f64>, SolveStats), DeembedError> {
        let o = &self.options;
        if self.memory == 0 {
            return Err(DeembedError::InvalidOption { what: "L-BFGS memory must be at least 1".into() });
        }
        let (prox_w2, shifted) = prepare_solve(o, embedding, target, start, prox_scale)?;
        let (evaluations, failure) = (AtomicUsize::new(0), Mutex::new(None));
        let problem = Problem {
            embedding,
            target,
            start,
            prox_w2,
            evaluations: &evaluations,
            failure: &failure,
            last: Default::default(),
        };
        let invalid = |e: ArgminError| DeembedError::InvalidOption { what: e.to_string() };
        // argmin's cost test is absolute: make `ftol` relative to the cost at
        // the start, as the option says (an absolute 1e-8 stopped solves whose
        // squared residuals are 1e-3–1e-6 after a step or two).
        let start_cost = problem.evaluate(&shifted).map_err(|_| {
            failure.lock().ok().and_then(|mut slot| slot.take()).map_or_else(
                || DeembedError::Solver { solver: "lbfgs", what: "evaluation at the start failed".into() },
                DeembedError::Embedding,
            )
        })?;
        let (tol_grad, tol_cost) = (o.gtol.max(f64::MIN_POSITIVE), o.ftol * start_cost.0);
        let solver = LBFGS::new(MoreThuenteLineSearch::new(), self.memory)
            .with_tolerance_grad(tol_grad)
            .map_err(invalid)?
            .with_tolerance_cost(tol_cost)
            .map_err(invalid)?;
        let result = Executor::new(problem, solver)
            .configure(|state| {
                state.param(shifted).max_iters(o.max_iters as u64).target_cost(o.residual_tol * o.residual_tol)
            })
            .run();
        // An embedding error is an error, wherever argmin met it (in its line
        // search it would otherwise read as a termination).
        if let Some(error) = failure.lock().ok().and_then(|mut slot| slot.take()) {
            return Err(DeembedError::Embedding(error));
        }
        let evaluations = evaluations.load(Ordering::Relaxed);
        let res = result.map_err(|error| DeembedError::Solver { solver: "lbfgs", what: error.to_string() })?;
        let state = res.state();
        let termination = match state.get_termination_status() {
            TerminationStatus::Terminated(reason) => termination_of(reason, || {
                // argmin's L-BFGS reports both of its convergence tests as
                // `SolverConverged`: the gradient test `‖∇‖₂ < tol_grad` comes
                // first, then the cost test `|Δ cost| < tol_cost`.
                let grad = state.get_gradient().map_or(f64::INFINITY, |g| g.iter().map(|v| v * v).sum::<f64>().sqrt());
                if grad < tol_grad { Termination::GradientTolerance } else { Termination::CostTolerance }
            }),
            TerminationStatus::NotTerminated => Termination::Other("not terminated".into()),
        };
        let (best, residual) = match state.get_best_param() {
            // Without the proximal term the best cost is the squared residual.
            Some(p) => (p.clone(), (prox_w2 == 0.0).then(|| state.get_best_cost().max(0.0).sqrt())),
            None => (start.to_vec(), None),
        };
        let stats = SolveStats { iterations: state.get_iter() as usize, evaluations, termination, residual };
        Ok((best, stats))
    }
}

/// The [`Termination`] of an argmin [`TerminationReason`]; `converged` tells
/// which convergence test `SolverConverged` stands for.
fn termination_of(reason: &TerminationReason, converged: impl FnOnce() -> Termination) -> Termination {
    match reason {
        TerminationReason::MaxItersReached => Termination::MaxIterations,
        TerminationReason::TargetCostReached => Termination::ResidualTolerance,
        TerminationReason::SolverConverged => converged(),
        // argmin's L-BFGS ends with this exit when its More–Thuente line search
        // finds no acceptable step.
        TerminationReason::SolverExit(text) if text.starts_with("Line search terminated") => Termination::Stalled,
        other => Termination::Other(other.text().to_string()),
    }
}
