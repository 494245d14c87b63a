//! The [`Transfer`] trait and what a transfer returns.

use faer::{Mat, MatRef};

use crate::TransferError;

/// The range the transferred values are in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValueRange {
    /// The same units as the input: values are copied or combined linearly
    /// (point maps, functional maps).
    AsInput,
    /// Each function was min-max normalised to [0, 1] on the source, carried,
    /// and mapped back affinely to the source function's [min, max] (latent
    /// transport of a module trained on normalised descriptors). The result
    /// may leave that range slightly where the method extrapolates.
    MappedBackToInput,
    /// The values are what the method produced on normalised inputs, in
    /// [0, 1] up to the method's error (no mapping back was asked for).
    Normalized,
}

/// What the transfer of one function did.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct FunctionReport {
    /// Final residual of the method's inner solve, if it has one (e.g. the
    /// de-embedding residual `‖e(c) − z̃‖`).
    pub residual: Option<f64>,
    /// Iterations of the inner solve, if any.
    pub iterations: Option<usize>,
    /// Whether the inner solve converged (`true` for methods without one).
    pub converged: bool,
    /// Why the inner solve stopped, in words (empty for direct methods).
    pub termination: String,
}

impl FunctionReport {
    /// The report of a direct (non-iterative) method.
    pub fn direct() -> Self {
        Self { converged: true, ..Self::default() }
    }
}

/// The result of [`Transfer::transfer`].
#[derive(Debug, Clone, PartialEq)]
pub struct Transferred {
    /// The functions on the target shape (|V_B| × m).
    pub values: Mat<f64>,
    /// One report per function (m).
    pub reports: Vec<FunctionReport>,
    /// The range the values are in.
    pub range: ValueRange,
}

/// Carries functions from a source shape A to a target shape B.
///
/// `functions` is |V_A| × m (rows are the source's vertices, in the vertex
/// order of its mesh file; one column per function); the result is |V_B| × m.
/// Implementations refuse a wrong row count and non-finite values with a
/// [`TransferError`] and never return NaN.
pub trait Transfer: Send + Sync {
    /// A short name of the method (`latent`, `latent-efficient`, `fmap`, `pointmap`, …).
    fn method(&self) -> &str;
    /// |V_A|.
    fn source_vertices(&self) -> usize;
    /// |V_B|.
    fn target_vertices(&self) -> usize;
    /// Carries every column of `functions` to the target.
    fn transfer(&self, functions: MatRef<'_, f64>) -> Result<Transferred, TransferError>;
}

/// Checks that `functions` has `rows` rows and only finite values.
pub fn check_functions(functions: MatRef<'_, f64>, rows: usize, what: &str) -> Result<(), TransferError> {
    if functions.nrows() != rows {
        return Err(TransferError::ShapeMismatch {
            what: format!("{what} (rows = source vertices)"),
            expected: rows,
            found: functions.nrows(),
        });
    }
    for (column, col) in functions.col_iter().enumerate() {
        if let Some(row) = col.iter().position(|v| !v.is_finite()) {
            return Err(TransferError::NonFinite { row, column });
        }
    }
    Ok(())
}
