//! What a de-embedding did: [`DeembedReport`] and [`Termination`].

/// Why a solver stopped. Data, not an error: every variant comes with the
/// best point found.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub enum Termination {
    /// The initial atom already reproduces the target (residual ≤ tolerance).
    ExactAtStart,
    /// Every solve ended above the initial atom's residual; the atom is returned.
    StartWasBest,
    /// Every solve ended beyond the atoms' reach ([`crate::SolverOptions::reach`]),
    /// where the embedding saturates and decoding would extrapolate; the
    /// initial atom is returned.
    BeyondReach,
    /// The residual `‖e(c) − z‖` fell below the absolute tolerance.
    ResidualTolerance,
    /// The step became smaller than `xtol · (‖c‖ + xtol)`.
    StepTolerance,
    /// The relative decrease of the cost fell below `ftol`.
    CostTolerance,
    /// The gradient's largest entry fell below `gtol`.
    GradientTolerance,
    /// The iteration limit was reached.
    MaxIterations,
    /// No step decreasing the cost was found (damping exhausted / line search failed).
    Stalled,
    /// Solver-specific reason (e.g. the text of an argmin termination).
    Other(String),
}

impl Termination {
    /// `true` for the reasons that mean "converged" rather than "gave up".
    pub fn converged(&self) -> bool {
        matches!(
            self,
            Self::ExactAtStart
                | Self::ResidualTolerance
                | Self::StepTolerance
                | Self::CostTolerance
                | Self::GradientTolerance
        )
    }
}

/// Report of one de-embedding.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DeembedReport {
    /// Solver name.
    pub solver: &'static str,
    /// Index of the atom the solve started from (nearest embedding column).
    pub init_atom: usize,
    /// Iterations (accepted or not) of the solver.
    pub iterations: usize,
    /// Evaluations of `e` (with or without Jacobian).
    pub evaluations: usize,
    /// `‖e(c₀) − z‖` at the initial atom.
    pub initial_residual: f64,
    /// `‖e(c) − z‖` at the returned point (the proximal term excluded).
    pub residual: f64,
    /// Why it stopped.
    pub termination: Termination,
}

/// Result of one de-embedding: reduced coordinates and the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Deembedding {
    /// The minimiser `c` (length r).
    pub coords: Vec<f64>,
    /// What the solver did.
    pub report: DeembedReport,
}
