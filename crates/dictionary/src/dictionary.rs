//! The SVD dictionary of one shape's training descriptors (paper §3.4).

use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::BlockStructure;
use faer::{Accum, Mat, MatMut, MatRef, Par, Side};

use crate::DictionaryError;

/// How the thin SVD `F = U S Vᵀ` is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum SvdMethod {
    /// Eigen-decomposition of the N × N Gram matrix `FᵀF`, then `U = F V S⁻¹`
    /// re-orthonormalised by a Cholesky step. About 10× faster than a direct
    /// SVD for |V| ≫ N. Singular values below ~1e-7·σ₁ are not resolved (they
    /// are squared in the Gram matrix), so [`DictionaryOptions::rel_cutoff`]
    /// must be at least [`MIN_GRAM_CUTOFF`] with this method.
    #[default]
    Gram,
    /// faer's thin SVD of the |V| × N matrix itself (accurate to machine
    /// precision for every singular value, slower).
    Direct,
}

/// Smallest relative singular-value cut-off accepted with [`SvdMethod::Gram`].
pub const MIN_GRAM_CUTOFF: f64 = 1e-7;

/// Options of [`Dictionary::fit`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DictionaryOptions {
    /// Upper bound on the rank r (paper: 60; the authors' code: 100).
    pub max_rank: usize,
    /// Relative singular-value cut-off: only directions with `σᵢ > rel_cutoff · σ₁`
    /// count toward the numerical rank (docs/method.md §9: the extra directions
    /// carry no data and let a de-embedding solver drift). Default `1e-6`.
    pub rel_cutoff: f64,
    /// How the SVD is computed.
    pub method: SvdMethod,
    /// Run the dense products on all rayon threads (`false`: `Par::Seq`).
    pub parallel: bool,
}

impl Default for DictionaryOptions {
    fn default() -> Self {
        Self { max_rank: 60, rel_cutoff: 1e-6, method: SvdMethod::Gram, parallel: false }
    }
}

/// A rank-r orthonormal basis `U_r` (|V| × r) of one shape's training
/// descriptors, with the singular values of the full training matrix.
///
/// Encode: `c = U_rᵀ f` (reduced coordinates, length r). Decode: `f ≈ U_r c`.
#[derive(Debug, Clone, PartialEq)]
pub struct Dictionary {
    basis: Mat<f64>,
    singular_values: Vec<f64>,
    numerical_rank: usize,
}

/// What [`Dictionary::fit`] found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DictionaryReport {
    /// Kept rank r = min(N, max_rank, numerical rank).
    pub rank: usize,
    /// Number of singular values above the relative cut-off.
    pub numerical_rank: usize,
    /// Relative projection loss `‖f_i − U Uᵀ f_i‖ / ‖f_i‖` of every training descriptor.
    pub projection_loss: Vec<f64>,
}

impl DictionaryReport {
    /// Largest relative projection loss over the training descriptors.
    pub fn max_loss(&self) -> f64 {
        self.projection_loss.iter().copied().fold(0.0, f64::max)
    }
}

fn par_of(parallel: bool) -> Par {
    if parallel { Par::rayon(0) } else { Par::Seq }
}

impl Dictionary {
    /// Fits the dictionary to `descriptors` (|V| × N, rows are vertices, one
    /// column per training descriptor, already normalised).
    ///
    /// Returns the dictionary, the reduced training coordinates `C = U_rᵀ F`
    /// (r × N, column i is `c_i`) and a report with the projection loss of
    /// every descriptor.
    pub fn fit(
        descriptors: MatRef<'_, f64>,
        options: &DictionaryOptions,
    ) -> Result<(Self, Mat<f64>, DictionaryReport), DictionaryError> {
        let (rows, cols) = (descriptors.nrows(), descriptors.ncols());
        if rows == 0 || cols == 0 {
            return Err(DictionaryError::Empty { rows, cols });
        }
        if options.max_rank == 0 {
            return Err(DictionaryError::InvalidOption { what: "max_rank must be at least 1".into() });
        }
        let min_cut = if options.method == SvdMethod::Gram { MIN_GRAM_CUTOFF } else { 0.0 };
        if !(options.rel_cutoff >= min_cut && options.rel_cutoff < 1.0) {
            return Err(DictionaryError::InvalidOption {
                what: format!(
                    "rel_cutoff {} must lie in [{min_cut}, 1) for the {:?} SVD method",
                    options.rel_cutoff, options.method
                ),
            });
        }
        for j in 0..cols {
            for (i, v) in descriptors.col(j).iter().enumerate() {
                if !v.is_finite() {
                    return Err(DictionaryError::NonFinite { what: "descriptor", row: i, col: j });
                }
            }
        }
        let par = par_of(options.parallel);
        let (basis, singular_values) = match options.method {
            SvdMethod::Direct => direct_svd(descriptors, options)?,
            SvdMethod::Gram => gram_svd(descriptors, options, par)?,
        };
        let largest = singular_values.first().copied().unwrap_or(0.0);
        let numerical_rank = singular_values.iter().filter(|&&s| s > options.rel_cutoff * largest).count();
        if numerical_rank == 0 {
            return Err(DictionaryError::ZeroRank { largest });
        }
        let dictionary = Self { basis, singular_values, numerical_rank };
        let coords = dictionary.encode_mat_par(descriptors, par)?;
        // Exact residuals (not ‖f‖² − ‖Uᵀf‖², which cancels below ~1e-7).
        let decoded = dictionary.decode_mat(coords.as_ref(), par)?;
        let projection_loss = (0..cols)
            .map(|j| {
                let f = descriptors.col(j);
                let g = decoded.col(j);
                let (mut num, mut den) = (0.0, 0.0);
                for (a, b) in f.iter().zip(g.iter()) {
                    num += (a - b) * (a - b);
                    den += a * a;
                }
                if den > 0.0 { (num / den).sqrt() } else { num.sqrt() }
            })
            .collect();
        let report = DictionaryReport { rank: dictionary.rank(), numerical_rank, projection_loss };
        Ok((dictionary, coords, report))
    }

    /// Rebuilds a dictionary from stored parts (|V| × r basis, all singular values).
    pub fn from_parts(
        basis: Mat<f64>,
        singular_values: Vec<f64>,
        numerical_rank: usize,
    ) -> Result<Self, DictionaryError> {
        if basis.ncols() == 0 || basis.ncols() > singular_values.len() || numerical_rank < basis.ncols() {
            return Err(DictionaryError::ShapeMismatch {
                what: "dictionary basis columns (must be ≥ 1, ≤ singular values, ≤ numerical rank)",
                expected: singular_values.len().min(numerical_rank),
                found: basis.ncols(),
            });
        }
        Ok(Self { basis, singular_values, numerical_rank })
    }

    /// Rank r (columns of the basis).
    pub fn rank(&self) -> usize {
        self.basis.ncols()
    }

    /// Number of vertices |V| (rows of the basis).
    pub fn n_vertices(&self) -> usize {
        self.basis.nrows()
    }

    /// Number of singular values above the cut-off at fit time.
    pub fn numerical_rank(&self) -> usize {
        self.numerical_rank
    }

    /// The orthonormal basis `U_r`, |V| × r.
    pub fn basis(&self) -> MatRef<'_, f64> {
        self.basis.as_ref()
    }

    /// All singular values of the training matrix, descending (min(|V|, N) of them).
    pub fn singular_values(&self) -> &[f64] {
        &self.singular_values
    }

    /// Reduced coordinates `U_rᵀ f` of one function (length |V|) → length r.
    pub fn encode(&self, f: &[f64]) -> Result<Vec<f64>, DictionaryError> {
        if f.len() != self.n_vertices() {
            return Err(DictionaryError::ShapeMismatch {
                what: "function to encode (vertices)",
                expected: self.n_vertices(),
                found: f.len(),
            });
        }
        if let Some(i) = f.iter().position(|v| !v.is_finite()) {
            return Err(DictionaryError::NonFinite { what: "function to encode", row: i, col: 0 });
        }
        // One matrix–vector product Uᵀ f through faer's SIMD kernels.
        let mut out = vec![0.0; self.rank()];
        matmul(
            MatMut::from_column_major_slice_mut(&mut out, self.rank(), 1),
            Accum::Replace,
            self.basis.transpose(),
            MatRef::from_column_major_slice(f, f.len(), 1),
            1.0,
            Par::Seq,
        );
        Ok(out)
    }

    /// Encodes every column of `functions` (|V| × m) → r × m, as one matrix
    /// product (equal to [`Dictionary::encode`] per column up to rounding).
    pub fn encode_mat(&self, functions: MatRef<'_, f64>) -> Result<Mat<f64>, DictionaryError> {
        self.encode_mat_par(functions, Par::Seq)
    }

    /// [`Dictionary::encode_mat`] with explicit parallelism.
    pub fn encode_mat_par(&self, functions: MatRef<'_, f64>, par: Par) -> Result<Mat<f64>, DictionaryError> {
        if functions.nrows() != self.n_vertices() {
            return Err(DictionaryError::ShapeMismatch {
                what: "functions to encode (vertices)",
                expected: self.n_vertices(),
                found: functions.nrows(),
            });
        }
        let mut out = Mat::<f64>::zeros(self.rank(), functions.ncols());
        matmul(out.as_mut(), Accum::Replace, self.basis.transpose(), functions, 1.0, par);
        if let Some(j) = (0..out.ncols()).find(|&j| out.col(j).iter().any(|v| !v.is_finite())) {
            return Err(DictionaryError::NonFinite { what: "functions to encode", row: 0, col: j });
        }
        Ok(out)
    }

    /// Decodes reduced coordinates (length r) → a function `U_r c` (length |V|).
    pub fn decode(&self, c: &[f64]) -> Result<Vec<f64>, DictionaryError> {
        if c.len() != self.rank() {
            return Err(DictionaryError::ShapeMismatch {
                what: "coordinates to decode",
                expected: self.rank(),
                found: c.len(),
            });
        }
        let mut out = vec![0.0; self.n_vertices()];
        matmul(
            MatMut::from_column_major_slice_mut(&mut out, self.n_vertices(), 1),
            Accum::Replace,
            self.basis.as_ref(),
            MatRef::from_column_major_slice(c, c.len(), 1),
            1.0,
            Par::Seq,
        );
        Ok(out)
    }

    /// Decodes every column of `coords` (r × m) → |V| × m.
    pub fn decode_mat(&self, coords: MatRef<'_, f64>, par: Par) -> Result<Mat<f64>, DictionaryError> {
        if coords.nrows() != self.rank() {
            return Err(DictionaryError::ShapeMismatch {
                what: "coordinate rows to decode",
                expected: self.rank(),
                found: coords.nrows(),
            });
        }
        let mut out = Mat::<f64>::zeros(self.n_vertices(), coords.ncols());
        matmul(out.as_mut(), Accum::Replace, self.basis.as_ref(), coords, 1.0, par);
        Ok(out)
    }

    /// Relative projection loss `‖f − U Uᵀ f‖ / ‖f‖` of one function (absolute loss if `f = 0`).
    pub fn projection_loss(&self, f: &[f64]) -> Result<f64, DictionaryError> {
        let g = self.decode(&self.encode(f)?)?;
        let num: f64 = f.iter().zip(&g).map(|(a, b)| (a - b) * (a - b)).sum();
        let den: f64 = f.iter().map(|a| a * a).sum();
        Ok(if den > 0.0 { (num / den).sqrt() } else { num.sqrt() })
    }
}

/// Number of basis columns kept for singular values `s` (descending).
fn kept_rank(s: &[f64], options: &DictionaryOptions, ncols: usize) -> usize {
    let largest = s.first().copied().unwrap_or(0.0);
    let numerical = s.iter().filter(|&&v| v > options.rel_cutoff * largest).count();
    numerical.min(options.max_rank).min(ncols)
}

fn direct_svd(f: MatRef<'_, f64>, options: &DictionaryOptions) -> Result<(Mat<f64>, Vec<f64>), DictionaryError> {
    let svd = f.thin_svd().map_err(|_| DictionaryError::SvdFailed)?;
    let s: Vec<f64> = svd.S().column_vector().iter().copied().collect();
    let r = kept_rank(&s, options, f.ncols());
    let basis = svd.U().subcols(0, r).to_owned();
    Ok((basis, s))
}

fn gram_svd(
    f: MatRef<'_, f64>,
    options: &DictionaryOptions,
    par: Par,
) -> Result<(Mat<f64>, Vec<f64>), DictionaryError> {
    let n = f.ncols();
    // FᵀF: only the lower triangle is computed (and read by the eigensolver).
    let mut gram = Mat::<f64>::zeros(n, n);
    faer::linalg::matmul::triangular::matmul(
        gram.as_mut(),
        BlockStructure::TriangularLower,
        Accum::Replace,
        f.transpose(),
        BlockStructure::Rectangular,
        f,
        BlockStructure::Rectangular,
        1.0,
        par,
    );
    // The N × N eigenproblem on one thread (`Mat::self_adjoint_eigen` follows
    // faer's global parallelism; its rayon default was slower at this size).
    let (evals, v) = {
        use faer::dyn_stack::{MemBuffer, MemStack};
        use faer::linalg::evd::{ComputeEigenvectors, self_adjoint_evd, self_adjoint_evd_scratch};
        let (mut u, mut s) = (Mat::<f64>::zeros(n, n), faer::diag::Diag::<f64>::zeros(n));
        let scratch = self_adjoint_evd_scratch::<f64>(n, ComputeEigenvectors::Yes, Par::Seq, Default::default());
        let mut buffer = MemBuffer::new(scratch);
        let stack = MemStack::new(&mut buffer);
        self_adjoint_evd(gram.as_ref(), s.as_mut(), Some(u.as_mut()), Par::Seq, stack, Default::default())
            .map_err(|_| DictionaryError::SvdFailed)?;
        (s.column_vector().iter().copied().collect::<Vec<f64>>(), u)
    };
    // Descending singular values.
    let s: Vec<f64> = evals.iter().rev().map(|&l| l.max(0.0).sqrt()).collect();
    let r = kept_rank(&s, options, n).min(f.nrows());
    if r == 0 {
        return Ok((Mat::zeros(f.nrows(), 0), s));
    }
    // V_r S_r^{-1}: eigenvectors of the r largest eigenvalues, scaled.
    let scaled = Mat::from_fn(n, r, |i, k| v[(i, n - 1 - k)] / s[k]);
    let mut w = Mat::<f64>::zeros(f.nrows(), r);
    matmul(w.as_mut(), Accum::Replace, f, scaled.as_ref(), 1.0, par);
    // Re-orthonormalise W (nearly orthonormal already): W = Q R with R from WᵀW = RᵀR.
    let mut wtw = Mat::<f64>::zeros(r, r);
    matmul(wtw.as_mut(), Accum::Replace, w.transpose(), w.as_ref(), 1.0, par);
    let llt = wtw.llt(Side::Lower).map_err(|_| DictionaryError::SvdFailed)?;
    let l = llt.L();
    // Q = W L^{-T}: solve Q Lᵀ = W row by row (forward substitution on columns).
    let mut q = w;
    for k in 0..r {
        for m in 0..k {
            let lkm = l[(k, m)];
            if lkm != 0.0 {
                let (left, right) = q.as_mut().split_at_col_mut(k);
                let src = left.col(m);
                let dst = right.col_mut(0);
                for (d, s_) in dst.iter_mut().zip(src.iter()) {
                    *d -= lkm * s_;
                }
            }
        }
        let lkk = l[(k, k)];
        if lkk.is_nan() || lkk <= 0.0 {
            return Err(DictionaryError::SvdFailed);
        }
        for d in q.col_mut(k).iter_mut() {
            *d /= lkk;
        }
    }
    Ok((q, s))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// |V| × N matrix of exact rank `rank`: smooth functions on [0, 1].
    fn low_rank(rows: usize, cols: usize, rank: usize) -> Mat<f64> {
        Mat::from_fn(rows, cols, |i, j| {
            let x = i as f64 / rows as f64;
            (0..rank)
                .map(|p| ((p + 1) as f64 * x * 3.0).cos() * ((j + 1) as f64 * (p + 1) as f64 * 0.7 + 0.2).sin())
                .sum::<f64>()
        })
    }

    #[test]
    fn rank_is_capped_by_numerical_rank_and_loss_vanishes() {
        let f = low_rank(200, 30, 5);
        for method in [SvdMethod::Gram, SvdMethod::Direct] {
            let opts = DictionaryOptions { method, ..Default::default() };
            let (d, c, report) = Dictionary::fit(f.as_ref(), &opts).unwrap();
            assert_eq!(d.rank(), 5, "{method:?}");
            assert_eq!(c.nrows(), 5);
            assert!(report.max_loss() < 1e-10, "{method:?}: {}", report.max_loss());
            // Orthonormal basis.
            let b = d.basis();
            for p in 0..5 {
                for q in 0..5 {
                    let g: f64 = b.col(p).iter().zip(b.col(q).iter()).map(|(x, y)| x * y).sum();
                    assert!((g - if p == q { 1.0 } else { 0.0 }).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn max_rank_caps_and_loss_matches_dropped_singular_values() {
        let f = Mat::from_fn(50, 8, |i, j| ((i * 7 + j * 13) % 11) as f64 + (i as f64 * 0.3 + j as f64).sin());
        let opts = DictionaryOptions { max_rank: 3, method: SvdMethod::Direct, ..Default::default() };
        let (d, _, report) = Dictionary::fit(f.as_ref(), &opts).unwrap();
        assert_eq!(d.rank(), 3);
        // Frobenius loss² = sum of dropped σ².
        let dropped: f64 = d.singular_values()[3..].iter().map(|s| s * s).sum();
        let loss2: f64 = (0..8)
            .map(|j| {
                let col: Vec<f64> = f.col(j).iter().copied().collect();
                let nrm2: f64 = col.iter().map(|v| v * v).sum();
                report.projection_loss[j].powi(2) * nrm2
            })
            .sum();
        assert!((loss2 - dropped).abs() < 1e-9 * dropped.max(1.0));
    }

    #[test]
    fn gram_and_direct_span_the_same_subspace() {
        let f = Mat::from_fn(300, 20, |i, j| (-(i as f64 / 300.0 - j as f64 / 20.0).powi(2) * 30.0).exp());
        let (g, _, rg) = Dictionary::fit(f.as_ref(), &DictionaryOptions::default()).unwrap();
        let opts = DictionaryOptions { method: SvdMethod::Direct, ..Default::default() };
        let (d, _, rd) = Dictionary::fit(f.as_ref(), &opts).unwrap();
        assert_eq!(g.rank(), d.rank());
        for (a, b) in rg.projection_loss.iter().zip(&rd.projection_loss) {
            assert!((a - b).abs() < 1e-7, "{a} vs {b}");
        }
    }

    #[test]
    fn encode_of_training_column_matches_coords() {
        let f = low_rank(64, 10, 4);
        let (d, c, _) = Dictionary::fit(f.as_ref(), &DictionaryOptions::default()).unwrap();
        let col: Vec<f64> = f.col(3).iter().copied().collect();
        let e = d.encode(&col).unwrap();
        for (k, v) in e.iter().enumerate() {
            assert!((v - c[(k, 3)]).abs() <= 1e-13 * (1.0 + v.abs()));
        }
    }

    #[test]
    fn bad_inputs_are_named_errors() {
        let f = low_rank(20, 4, 2);
        let (d, _, _) = Dictionary::fit(f.as_ref(), &DictionaryOptions::default()).unwrap();
        assert!(matches!(d.encode(&[0.0; 3]), Err(DictionaryError::ShapeMismatch { .. })));
        assert!(matches!(d.decode(&[0.0; 7]), Err(DictionaryError::ShapeMismatch { .. })));
        let z = Mat::<f64>::zeros(10, 3);
        assert!(matches!(
            Dictionary::fit(z.as_ref(), &DictionaryOptions::default()),
            Err(DictionaryError::ZeroRank { .. })
        ));
        let opts = DictionaryOptions { rel_cutoff: 1e-12, ..Default::default() };
        assert!(matches!(Dictionary::fit(f.as_ref(), &opts), Err(DictionaryError::InvalidOption { .. })));
    }
}
