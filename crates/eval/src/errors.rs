//! Relative L2 errors in % (paper §4.1, docs/method.md §7).

use faer::MatRef;
use modlat_transfer::{Transfer, Transferred};

use crate::{Correspondence, EvalError};

/// Mean / median / max of per-function errors (in %), with their count.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ErrorSummary {
    /// Mean over functions (the paper's number).
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// Largest.
    pub max: f64,
    /// Number of functions.
    pub count: usize,
}

impl ErrorSummary {
    /// Summarises per-function errors; an empty list is an error.
    pub fn of(errors: &[f64]) -> Result<Self, EvalError> {
        if errors.is_empty() {
            return Err(EvalError::Empty { what: "per-function errors" });
        }
        if errors.iter().any(|e| !e.is_finite()) {
            return Err(EvalError::NonFinite { what: "per-function errors", column: 0 });
        }
        let mut s = errors.to_vec();
        s.sort_by(f64::total_cmp);
        let n = s.len();
        let median = if n % 2 == 1 { s[n / 2] } else { 0.5 * (s[n / 2 - 1] + s[n / 2]) };
        Ok(Self { mean: s.iter().sum::<f64>() / n as f64, median, max: s[n - 1], count: n })
    }
}

fn check(what: &'static str, m: MatRef<'_, f64>) -> Result<(), EvalError> {
    for j in 0..m.ncols() {
        if m.col(j).iter().any(|v| !v.is_finite()) {
            return Err(EvalError::NonFinite { what, column: j });
        }
    }
    Ok(())
}

/// Per-function relative errors in %, compared on the pairs of `map`:
/// `100 · ‖pred[t_k] − truth[t_k]‖ / ‖reference[s_k]‖` over pairs `(s_k, t_k)`.
///
/// * `predicted`: the transported functions on the target (|V_dst| × m);
/// * `truth`: the true functions on the target (|V_dst| × m);
/// * `reference`: the source functions (|V_src| × m), whose norm normalises
///   (the paper divides by `‖f_k‖`).
///
/// With [`Correspondence::identity`] on one shape this is the cross-error /
/// self-error of paper §4.1 over all vertices.
pub fn relative_errors_percent(
    predicted: MatRef<'_, f64>,
    truth: MatRef<'_, f64>,
    reference: MatRef<'_, f64>,
    map: &Correspondence,
) -> Result<Vec<f64>, EvalError> {
    let m = predicted.ncols();
    if truth.ncols() != m || reference.ncols() != m {
        return Err(EvalError::ShapeMismatch {
            what: "function counts (predicted, truth, reference)",
            expected: m,
            found: truth.ncols().min(reference.ncols()),
        });
    }
    if predicted.nrows() != map.n_target() || truth.nrows() != map.n_target() {
        return Err(EvalError::ShapeMismatch {
            what: "target vertex count",
            expected: map.n_target(),
            found: predicted.nrows().min(truth.nrows()),
        });
    }
    if reference.nrows() != map.n_source() {
        return Err(EvalError::ShapeMismatch {
            what: "source vertex count",
            expected: map.n_source(),
            found: reference.nrows(),
        });
    }
    if m == 0 {
        return Err(EvalError::Empty { what: "functions" });
    }
    check("predicted", predicted)?;
    check("truth", truth)?;
    check("reference", reference)?;
    (0..m)
        .map(|j| {
            let (mut num, mut den) = (0.0, 0.0);
            for &(s, t) in map.pairs() {
                let d = predicted[(t, j)] - truth[(t, j)];
                num += d * d;
                den += reference[(s, j)] * reference[(s, j)];
            }
            if den > 0.0 { Ok(100.0 * (num / den).sqrt()) } else { Err(EvalError::ZeroReference { column: j }) }
        })
        .collect()
}

/// Per-function relative errors in % of matrices with the same rows (no
/// correspondence: row i of each is the same vertex, or the same compared
/// pair): `100 · ‖predicted_k − truth_k‖ / ‖reference_k‖`. With
/// `reference = truth` this is the self-error SE of paper §4.1.
pub fn column_errors_percent(
    predicted: MatRef<'_, f64>,
    truth: MatRef<'_, f64>,
    reference: MatRef<'_, f64>,
) -> Result<Vec<f64>, EvalError> {
    if reference.nrows() != predicted.nrows() {
        return Err(EvalError::ShapeMismatch {
            what: "rows of reference vs predicted",
            expected: predicted.nrows(),
            found: reference.nrows(),
        });
    }
    relative_errors_percent(predicted, truth, reference, &Correspondence::identity(predicted.nrows()))
}

/// A transfer's output with its per-function errors (see [`transfer_errors`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TransferErrors {
    /// Per-function cross-error in % ([`relative_errors_percent`]).
    pub errors: Vec<f64>,
    /// What the transfer returned: the values on the target and one report per function.
    pub transferred: Transferred,
}

/// Carries `functions` (|V_src| × m) with `transfer` and scores the result
/// against `truth` (|V_dst| × m) on the pairs of `map`, normalised by the
/// source functions: the cross-error CE of paper §4.1 of any method behind the
/// [`Transfer`] seam.
pub fn transfer_errors(
    transfer: &dyn Transfer,
    functions: MatRef<'_, f64>,
    truth: MatRef<'_, f64>,
    map: &Correspondence,
) -> Result<TransferErrors, EvalError> {
    let transferred = transfer
        .transfer(functions)
        .map_err(|e| EvalError::Transfer { method: transfer.method().to_string(), why: e.to_string() })?;
    let errors = relative_errors_percent(transferred.values.as_ref(), truth, functions, map)?;
    Ok(TransferErrors { errors, transferred })
}

/// Errors in % of transporting the source functions by the ground-truth map
/// itself: `100 · ‖f[s_k] − truth[t_k]‖ / ‖f[s_k]‖`. With
/// [`Correspondence::identity`] this is the identity-map baseline
/// (`T(f) = f`) every method must beat on meshes of shared connectivity.
pub fn map_baseline_errors_percent(
    source: MatRef<'_, f64>,
    truth: MatRef<'_, f64>,
    map: &Correspondence,
) -> Result<Vec<f64>, EvalError> {
    let m = source.ncols();
    if truth.ncols() != m {
        return Err(EvalError::ShapeMismatch {
            what: "function counts (source, truth)",
            expected: m,
            found: truth.ncols(),
        });
    }
    if source.nrows() != map.n_source() || truth.nrows() != map.n_target() {
        return Err(EvalError::ShapeMismatch {
            what: "vertex counts of source / truth vs the map",
            expected: map.n_source(),
            found: source.nrows(),
        });
    }
    if m == 0 {
        return Err(EvalError::Empty { what: "functions" });
    }
    check("source", source)?;
    check("truth", truth)?;
    (0..m)
        .map(|j| {
            let (mut num, mut den) = (0.0, 0.0);
            for &(s, t) in map.pairs() {
                let d = source[(s, j)] - truth[(t, j)];
                num += d * d;
                den += source[(s, j)] * source[(s, j)];
            }
            if den > 0.0 { Ok(100.0 * (num / den).sqrt()) } else { Err(EvalError::ZeroReference { column: j }) }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    #[test]
    fn hand_computed_relative_error() {
        // f = (3, 4) (norm 5); prediction differs from truth by (0, 1) → 20 %.
        let f = Mat::from_fn(2, 1, |i, _| [3.0, 4.0][i]);
        let truth = Mat::from_fn(2, 1, |i, _| [1.0, 1.0][i]);
        let pred = Mat::from_fn(2, 1, |i, _| [1.0, 2.0][i]);
        let e =
            relative_errors_percent(pred.as_ref(), truth.as_ref(), f.as_ref(), &Correspondence::identity(2)).unwrap();
        assert!((e[0] - 20.0).abs() < 1e-12);
        // Identity baseline: ‖(3,4) − (1,1)‖ / 5 = √13 / 5.
        let b = map_baseline_errors_percent(f.as_ref(), truth.as_ref(), &Correspondence::identity(2)).unwrap();
        assert!((b[0] - 100.0 * 13f64.sqrt() / 5.0).abs() < 1e-12);
    }

    #[test]
    fn sparse_pairs_compare_only_matched_vertices() {
        // Source 3 vertices, target 4; pairs (0→3), (2→1).
        let map = Correspondence::from_index_lists(&[0, 2], &[3, 1], 3, 4).unwrap();
        let f = Mat::from_fn(3, 1, |i, _| [1.0, 100.0, 2.0][i]);
        let truth = Mat::from_fn(4, 1, |i, _| [9.0, 2.0, 9.0, 1.0][i]);
        let b = map_baseline_errors_percent(f.as_ref(), truth.as_ref(), &map).unwrap();
        assert_eq!(b, vec![0.0]);
        let pushed = map.push(&[1.0, 100.0, 2.0]).unwrap();
        assert_eq!(pushed, vec![None, Some(2.0), None, Some(1.0)]);
        assert!(!map.covers_target_once());
        assert!(Correspondence::identity(4).covers_target_once());
    }

    #[test]
    fn column_errors_need_no_correspondence() {
        // Column 0: got (1, 2), want (1, 0), reference (3, 4): |(0, 2)| / 5 = 40 %. Column 1: exact.
        let got = Mat::from_fn(2, 2, |i, j| [[1.0, 7.0], [2.0, -1.0]][i][j]);
        let want = Mat::from_fn(2, 2, |i, j| [[1.0, 7.0], [0.0, -1.0]][i][j]);
        let reference = Mat::from_fn(2, 2, |i, j| [[3.0, 1.0], [4.0, 0.0]][i][j]);
        let e = column_errors_percent(got.as_ref(), want.as_ref(), reference.as_ref()).unwrap();
        assert!((e[0] - 40.0).abs() < 1e-12 && e[1] == 0.0, "{e:?}");
        let short = Mat::<f64>::ones(3, 2);
        assert!(matches!(
            column_errors_percent(got.as_ref(), want.as_ref(), short.as_ref()),
            Err(EvalError::ShapeMismatch { .. })
        ));
    }

    #[test]
    fn transfer_errors_score_what_the_transfer_returns() {
        use modlat_transfer::{PointMap, PullBack};
        // A (3 vertices) → B (2 vertices) along B's map to A: b0 ← a2, b1 ← a0.
        let pull = PullBack::new(PointMap::new(vec![2, 0], 3).unwrap());
        let f = Mat::from_fn(3, 1, |i, _| [3.0, 9.0, 4.0][i]);
        // Moved: (4, 3). Truth (4, 1): error |(0, 2)| over ‖f‖ on the pairs (2→0), (0→1) = 5: 40 %.
        let truth = Mat::from_fn(2, 1, |i, _| [4.0, 1.0][i]);
        let map = Correspondence::from_pairs(3, 2, vec![(2, 0), (0, 1)]).unwrap();
        let r = transfer_errors(&pull, f.as_ref(), truth.as_ref(), &map).unwrap();
        assert!((r.errors[0] - 40.0).abs() < 1e-12, "{:?}", r.errors);
        assert_eq!((r.transferred.values[(0, 0)], r.transferred.values[(1, 0)]), (4.0, 3.0));
        assert_eq!(r.transferred.reports.len(), 1);
        // A failing transfer (wrong row count) is a named error.
        let wrong = Mat::<f64>::ones(2, 1);
        assert!(matches!(
            transfer_errors(&pull, wrong.as_ref(), truth.as_ref(), &map),
            Err(EvalError::Transfer { method, .. }) if method == "pointmap"
        ));
    }

    #[test]
    fn bad_inputs_are_named_errors() {
        assert!(matches!(Correspondence::from_target_map(&[0, 5], 3), Err(EvalError::IndexOutOfRange { pair: 1, .. })));
        let z = Mat::<f64>::zeros(2, 1);
        let r = relative_errors_percent(z.as_ref(), z.as_ref(), z.as_ref(), &Correspondence::identity(2));
        assert_eq!(r, Err(EvalError::ZeroReference { column: 0 }));
        assert!(ErrorSummary::of(&[]).is_err());
        let s = ErrorSummary::of(&[3.0, 1.0, 2.0, 10.0]).unwrap();
        assert_eq!((s.mean, s.median, s.max, s.count), (4.0, 2.5, 10.0, 4));
    }
}
