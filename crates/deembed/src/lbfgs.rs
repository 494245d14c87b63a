//! argmin's L-BFGS (More–Thuente line search) on the analytic gradient.

use argmin::core::{
    CostFunction, Error as ArgminError, Executor, Gradient, State, TerminationReason, TerminationStatus,
};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use modlat_embedding::Embedding;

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
    evaluations: std::sync::atomic::AtomicUsize,
    /// The last point evaluated, with its cost and gradient: the line search
    /// asks for the cost and then the gradient of the same point, and one
    /// fused evaluation gives both. The buffers are reused from point to point.
    last: std::sync::Mutex<Evaluated>,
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
        self.evaluations.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        last.valid = false;
        last.e.resize(self.embedding.embed_dim(), 0.0);
        last.grad.resize(self.embedding.coord_dim(), 0.0);
        let data = self
            .embedding
            .embed_residual_gradient(c, self.target, &mut last.e, &mut last.grad)
            .map_err(ArgminError::new)?;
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
        let problem = Problem { embedding, target, start, prox_w2, evaluations: 0.into(), last: Default::default() };
        let invalid = |e: ArgminError| DeembedError::InvalidOption { what: e.to_string() };
        let solver = LBFGS::new(MoreThuenteLineSearch::new(), self.memory)
            .with_tolerance_grad(o.gtol.max(f64::MIN_POSITIVE))
            .map_err(invalid)?
            .with_tolerance_cost(o.ftol)
            .map_err(invalid)?;
        let result = Executor::new(problem, solver)
            .configure(|state| {
                state.param(shifted).max_iters(o.max_iters as u64).target_cost(o.residual_tol * o.residual_tol)
            })
            .run();
        match result {
            Ok(res) => {
                let state = res.state();
                let evaluations = res
                    .problem
                    .problem
                    .as_ref()
                    .map_or(0, |p| p.evaluations.load(std::sync::atomic::Ordering::Relaxed));
                let termination = match state.get_termination_status() {
                    TerminationStatus::Terminated(TerminationReason::MaxItersReached) => Termination::MaxIterations,
                    TerminationStatus::Terminated(TerminationReason::TargetCostReached) => {
                        Termination::ResidualTolerance
                    }
                    TerminationStatus::Terminated(TerminationReason::SolverConverged) => Termination::GradientTolerance,
                    TerminationStatus::Terminated(other) => Termination::Other(other.text().to_string()),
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
            // A line search that cannot find a decrease (e.g. at a kink) ends the
            // solve; the start point is kept and the failure is reported as data.
            Err(error) => Ok((
                start.to_vec(),
                SolveStats {
                    residual: None,
                    iterations: 0,
                    evaluations: 0,
                    termination: Termination::Other(format!("stalled: {error}")),
                },
            )),
        }
    }
}
