//! Min-max normalisation of descriptors (docs/method.md §1), and the
//! quantile clipping that may precede it.

use faer::{Mat, MatRef};

use crate::DictionaryError;

/// Clips every column of `descriptors` to its `[q, 1 − q]` quantiles (the
/// values at ranks `round(q (|V| − 1))` and `round((1 − q)(|V| − 1))` of the
/// sorted column); `q = 0` returns the columns unchanged. Curvature-type
/// features have a few extreme vertices that would otherwise squeeze the rest
/// of a column into a narrow band of its min-max normalised range (Table 2's
/// preprocessing, `docs/experiments.md`). `q` must lie in `[0, 0.5)`; a
/// non-finite value is an error naming its place.
pub fn clip_quantiles(descriptors: MatRef<'_, f64>, q: f64) -> Result<Mat<f64>, DictionaryError> {
    if !(0.0..0.5).contains(&q) {
        return Err(DictionaryError::InvalidOption { what: format!("clip quantile {q} must lie in [0, 0.5)") });
    }
    let mut out = descriptors.to_owned();
    let n = out.nrows();
    if q == 0.0 || n == 0 {
        return Ok(out);
    }
    for j in 0..out.ncols() {
        let mut v: Vec<f64> = out.col(j).iter().copied().collect();
        if let Some(row) = v.iter().position(|x| !x.is_finite()) {
            return Err(DictionaryError::NonFinite { what: "descriptor", row, col: j });
        }
        v.sort_by(f64::total_cmp);
        let at = |p: f64| v[((p * (n - 1) as f64).round() as usize).min(n - 1)];
        let (lo, hi) = (at(q), at(1.0 - q));
        for x in out.col_mut(j).iter_mut() {
            *x = x.clamp(lo, hi);
        }
    }
    Ok(out)
}

/// Relative span under which a descriptor counts as constant:
/// `max - min <= CONSTANT_TOLERANCE * max(|min|, |max|)` (or exactly zero span).
pub const CONSTANT_TOLERANCE: f64 = 1e-12;

/// Min-max normalises every column of `descriptors` (|V| × N, rows are
/// vertices) to `[0, 1]` on its own shape.
///
/// A constant column (span at most [`CONSTANT_TOLERANCE`] relative to its
/// magnitude) is an input error, [`DictionaryError::ConstantDescriptor`],
/// never a division by zero. Non-finite values are rejected.
pub fn min_max_normalize(descriptors: MatRef<'_, f64>) -> Result<Mat<f64>, DictionaryError> {
    let (rows, cols) = (descriptors.nrows(), descriptors.ncols());
    if rows == 0 || cols == 0 {
        return Err(DictionaryError::Empty { rows, cols });
    }
    let mut out = Mat::<f64>::zeros(rows, cols);
    for j in 0..cols {
        let col = descriptors.col(j).try_as_col_major();
        let owned;
        let src: &[f64] = match col {
            Some(c) => c.as_slice(),
            None => {
                owned = descriptors.col(j).iter().copied().collect::<Vec<f64>>();
                &owned
            }
        };
        // Four independent lanes so that the loop vectorises (one running
        // min/max is a dependency chain); a NaN fails both comparisons and is
        // caught by `nan`.
        let (mut lo4, mut hi4, mut nan) = ([f64::INFINITY; 4], [f64::NEG_INFINITY; 4], false);
        let chunks = src.chunks_exact(4);
        for &v in chunks.remainder() {
            lo4[0] = if v < lo4[0] { v } else { lo4[0] };
            hi4[0] = if v > hi4[0] { v } else { hi4[0] };
            nan |= v.is_nan();
        }
        for c in chunks {
            for l in 0..4 {
                lo4[l] = if c[l] < lo4[l] { c[l] } else { lo4[l] };
                hi4[l] = if c[l] > hi4[l] { c[l] } else { hi4[l] };
                nan |= c[l].is_nan();
            }
        }
        let lo = lo4.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = hi4.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if nan || !(lo.is_finite() && hi.is_finite()) {
            let row = src.iter().position(|v| !v.is_finite()).unwrap_or(0);
            return Err(DictionaryError::NonFinite { what: "descriptor", row, col: j });
        }
        let span = hi - lo;
        if span <= CONSTANT_TOLERANCE * lo.abs().max(hi.abs()) || span == 0.0 {
            return Err(DictionaryError::ConstantDescriptor { column: j, value: lo });
        }
        let inv = 1.0 / span;
        for (d, &v) in out.col_as_slice_mut(j).iter_mut().zip(src) {
            *d = ((v - lo) * inv).clamp(0.0, 1.0);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_at_a_quantile_caps_only_the_extremes() {
        // 0, 1, ..., 100 (shuffled by a stride): the 2 % and 98 % quantiles are 2 and 98.
        let m = Mat::from_fn(101, 1, |i, _| ((i * 37) % 101) as f64);
        let c = clip_quantiles(m.as_ref(), 0.02).unwrap();
        for i in 0..101 {
            assert_eq!(c[(i, 0)], m[(i, 0)].clamp(2.0, 98.0), "row {i}");
        }
        // q = 0 leaves the column alone; a quantile outside [0, 0.5) and a NaN are errors.
        assert_eq!(clip_quantiles(m.as_ref(), 0.0).unwrap(), m);
        assert!(matches!(clip_quantiles(m.as_ref(), 0.5), Err(DictionaryError::InvalidOption { .. })));
        let mut bad = m.clone();
        bad[(7, 0)] = f64::NAN;
        assert_eq!(
            clip_quantiles(bad.as_ref(), 0.1),
            Err(DictionaryError::NonFinite { what: "descriptor", row: 7, col: 0 })
        );
    }

    #[test]
    fn columns_span_zero_to_one() {
        let f = Mat::from_fn(5, 2, |i, j| (i as f64 - 2.0).powi(2) * (j as f64 + 1.0) - 3.0);
        let g = min_max_normalize(f.as_ref()).unwrap();
        for j in 0..2 {
            let col: Vec<f64> = g.col(j).iter().copied().collect();
            let lo = col.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = col.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            assert_eq!((lo, hi), (0.0, 1.0));
            // (i-2)^2 = 1 at i = 1: (1 - 0) / (4 - 0) = 0.25 whatever the affine scaling.
            assert!((col[1] - 0.25).abs() < 1e-15);
        }
    }

    #[test]
    fn constant_column_is_a_named_error() {
        let f = Mat::from_fn(4, 3, |i, j| if j == 1 { 7.0 } else { i as f64 });
        assert_eq!(min_max_normalize(f.as_ref()), Err(DictionaryError::ConstantDescriptor { column: 1, value: 7.0 }));
    }

    #[test]
    fn nan_is_rejected() {
        let f = Mat::from_fn(3, 1, |i, _| if i == 2 { f64::NAN } else { i as f64 });
        assert!(matches!(min_max_normalize(f.as_ref()), Err(DictionaryError::NonFinite { row: 2, .. })));
    }
}
