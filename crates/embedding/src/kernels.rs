//! Small numerical kernels of the embeddings: squared distances in
//! difference form, a vectorisable `exp` for kernel weights, a running
//! maximum, and [`column_sq_distances`], the distances from one point to
//! every column of a matrix (the de-embedding's nearest-atom search).
//!
//! Every reduction here has its lanes written out, and nothing is fused, so
//! the results are the same bits whether the caller's loop was compiled for
//! SSE2 or for AVX2 (see [`column_sq_distances`] and the diffusion kernel).

use faer::MatRef;

use crate::EmbeddingError;

/// Squared distance in difference form, with four partial sums so that the
/// loop vectorises (a single running sum may not be reordered).
#[inline(always)]
pub(crate) fn dist2(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| (x - y) * (x - y)).sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            let d = x[l] - y[l];
            acc[l] += d * d;
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `eᵗ` for `t ∈ [−LOGIT_FLOOR, 0]`, to within 2 ulp of `f64::exp`
/// (test `exp_kernel_matches_std`), written so that a loop over it vectorises:
/// `t = n ln 2 + s` with `n = round(t / ln 2)` by the 1.5·2⁵² rounding trick
/// and a two-part ln 2 (Cody–Waite), `eˢ` by its Taylor polynomial of degree
/// 13 on `|s| ≤ ln 2 / 2` (truncation below 5e−18), `2ⁿ` built in the
/// exponent bits. The libm call was a quarter of a de-embedding's time.
#[inline(always)]
pub(crate) fn exp_nonpositive(t: f64) -> f64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 · 2⁵²: adding it rounds to an integer
    const LN2_HI: f64 = 6.931_471_803_691_238e-1; // ln 2 to 32 bits (fdlibm)
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let kd = t * std::f64::consts::LOG2_E + SHIFT;
    let n = kd - SHIFT;
    let s = (t - n * LN2_HI) - n * LN2_LO;
    // Horner on 1/k!, k = 13 … 0.
    let mut p = 1.0 / 6_227_020_800.0;
    for inv_fact in [
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ] {
        p = p * s + inv_fact;
    }
    // The low bits of kd hold 2⁵¹ + n; adding the bias and shifting by 52 leaves
    // n + 1023 (in [983, 1023] here) in the exponent field.
    let scale = f64::from_bits(kd.to_bits().wrapping_add(1023) << 52);
    p * scale
}

/// The largest entry, with four running maxima so that the loop vectorises
/// (the maximum does not depend on the order).
#[inline(always)]
pub(crate) fn max_of(v: &[f64]) -> f64 {
    let mut acc = [f64::NEG_INFINITY; 4];
    let chunks = v.chunks_exact(4);
    let tail = chunks.remainder().iter().fold(f64::NEG_INFINITY, |m, &x| if x > m { x } else { m });
    for x in chunks {
        for l in 0..4 {
            if x[l] > acc[l] {
                acc[l] = x[l];
            }
        }
    }
    acc.into_iter().fold(tail, |m, x| if x > m { x } else { m })
}

/// `‖m_j − q‖²` for every column `m_j` of `m` (length `m.ncols()`), compiled
/// for AVX2/FMA when the CPU has it (`pulp` runtime dispatch, same bits
/// as the baseline build). Columns need not be contiguous; a point whose
/// length is not `m.nrows()` is a [`EmbeddingError::ShapeMismatch`].
pub fn column_sq_distances(m: MatRef<'_, f64>, q: &[f64]) -> Result<Vec<f64>, EmbeddingError> {
    if q.len() != m.nrows() {
        return Err(EmbeddingError::ShapeMismatch {
            what: "point length (rows of the matrix)",
            expected: m.nrows(),
            found: q.len(),
        });
    }
    struct Kernel<'a> {
        m: MatRef<'a, f64>,
        q: &'a [f64],
    }
    impl pulp::WithSimd for Kernel<'_> {
        type Output = Vec<f64>;
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _: S) -> Vec<f64> {
            column_sq_distances_kernel(self.m, self.q)
        }
    }
    Ok(pulp::Arch::new().dispatch(Kernel { m, q }))
}

#[inline(always)]
fn column_sq_distances_kernel(m: MatRef<'_, f64>, q: &[f64]) -> Vec<f64> {
    (0..m.ncols())
        .map(|j| match m.col(j).try_as_col_major() {
            Some(col) => dist2(col.as_slice(), q),
            None => m.col(j).iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LOGIT_FLOOR;

    #[test]
    fn exp_kernel_matches_std() {
        // A dense grid over the whole range plus its end points and the points
        // where the rounding of t / ln 2 switches (t = −(n + ½) ln 2).
        let mut worst = 0.0f64;
        let grid = (0..=400_000).map(|i| -LOGIT_FLOOR * i as f64 / 400_000.0);
        let switches = (0..58).map(|n| -(n as f64 + 0.5) * std::f64::consts::LN_2);
        for t in grid.chain(switches).chain([0.0, -0.0, -LOGIT_FLOOR, -1e-300]) {
            let (got, want) = (exp_nonpositive(t), t.exp());
            worst = worst.max((got - want).abs() / want);
        }
        assert!(worst <= 2.0 * f64::EPSILON, "max relative error {worst:e}");
    }

    #[test]
    fn column_distances_are_hand_computed_and_isa_independent() {
        // Columns (0,0,0,0,0), (1,2,2,0,0), (3,0,0,4,0) from q = 0: 0, 9, 25.
        let m = faer::mat![[0.0, 1.0, 3.0], [0.0, 2.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 4.0], [0.0, 0.0, 0.0]];
        assert_eq!(column_sq_distances(m.as_ref(), &[0.0; 5]).unwrap(), vec![0.0, 9.0, 25.0]);
        assert!(matches!(column_sq_distances(m.as_ref(), &[0.0; 4]), Err(EmbeddingError::ShapeMismatch { .. })));
        // A transposed (row-major) view takes the strided path: same values.
        let t = m.transpose().to_owned();
        assert_eq!(column_sq_distances(t.as_ref().transpose(), &[0.0; 5]).unwrap(), vec![0.0, 9.0, 25.0]);
        // Dispatched = baseline, bit for bit, on values with rounding.
        let big = faer::Mat::from_fn(37, 50, |i, j| ((i * 7 + j * 13) as f64 * 0.377).sin() * 10.0);
        let q: Vec<f64> = (0..37).map(|i| (i as f64 * 0.1).cos()).collect();
        let bits = |v: Vec<f64>| v.into_iter().map(f64::to_bits).collect::<Vec<_>>();
        assert_eq!(
            bits(column_sq_distances(big.as_ref(), &q).unwrap()),
            bits(column_sq_distances_kernel(big.as_ref(), &q))
        );
    }
}
