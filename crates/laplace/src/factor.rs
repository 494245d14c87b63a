//! A sparse symmetric factorisation of `L − σM` with multi-right-hand-side
//! solves (the kernel of shift-invert): Cholesky `LLᵀ` when σ lies below the
//! spectrum, `LDLᵀ` with its inertia when σ lies inside.
//!
//! The eigensolver's block solves ([`Factor::solve_lanes`]) run on a
//! supernodal factor with our own triangular sweeps: the right-hand sides are
//! interleaved row by row (`[f64; W]` per unknown, W ≤ 4), so each stored
//! entry of the factor is read once for all of them and applied with one
//! vector operation (faer's solves keep the right-hand sides as separate
//! columns), and a block of more than four columns is split into
//! groups of four solved on separate threads. Every column's arithmetic is
//! the same whichever group it is in (lanes never mix, nothing is fused), so
//! the result does not depend on the number of threads.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LdltRef, LltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use std::sync::Arc;

use faer::{Conj, MatMut, Par, Side};

#[cfg(test)]
use crate::SparseMat;

/// Which factorisation the values hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Llt,
    Ldlt,
}

/// `A = P Lᶜ Lᶜᵀ Pᵀ` or `A = P Lᶜ D Lᶜᵀ Pᵀ`: AMD-ordered, supernodal where it pays.
#[derive(Clone)]
pub(crate) struct Factor {
    symbolic: Arc<SymbolicCholesky<usize>>,
    values: Vec<f64>,
    kind: Kind,
    /// `1 / d_j` of an `LDLᵀ`, `1 / l_jj` of an `LLᵀ` (what the sweeps of
    /// [`Factor::solve_lanes`] multiply by).
    inv_diag: Vec<f64>,
}

/// The AMD ordering and symbolic factorisation of `a`'s pattern (shared by
/// every shift of one pencil: ~40 % of a factorisation on 28k vertices).
#[cfg(test)]
pub(crate) fn analyse(a: &SparseMat) -> Result<Arc<SymbolicCholesky<usize>>, String> {
    analyse_pattern(a.symbolic(), Structure::Auto)
}

/// Which structure the symbolic factorisation takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Structure {
    /// faer's choice by its flop-ratio heuristic.
    Auto,
    /// Always supernodal (what [`Factor::solve_lanes`] sweeps itself).
    Supernodal,
}

/// [`analyse`] of a pattern with the given structure.
pub(crate) fn analyse_pattern(
    pattern: SymbolicSparseColMatRef<'_, usize>,
    structure: Structure,
) -> Result<Arc<SymbolicCholesky<usize>>, String> {
    let threshold = match structure {
        Structure::Auto => None,
        Structure::Supernodal => Some(SupernodalThreshold::FORCE_SUPERNODAL),
    };
    let params = match threshold {
        Some(t) => CholeskySymbolicParams { supernodal_flop_ratio_threshold: t, ..Default::default() },
        None => CholeskySymbolicParams::default(),
    };
    factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Amd, params)
        .map(Arc::new)
        .map_err(|e| format!("symbolic factorisation: {e:?}"))
}

impl Factor {
    /// Cholesky of a positive definite `a` (both triangles stored; the lower
    /// one is read) with the pattern analysed by [`analyse`]. Fails, naming
    /// the reason, if `a` is not positive definite.
    #[cfg(test)]
    pub(crate) fn llt(a: &SparseMat, symbolic: &Arc<SymbolicCholesky<usize>>) -> Result<Self, String> {
        Self::numeric(a.as_ref(), symbolic, Kind::Llt)
    }

    /// [`Factor::llt`] of a matrix given by pattern and values.
    pub(crate) fn llt_ref(
        a: SparseColMatRef<'_, usize, f64>,
        symbolic: &Arc<SymbolicCholesky<usize>>,
    ) -> Result<Self, String> {
        Self::numeric(a, symbolic, Kind::Llt)
    }

    /// `LDLᵀ` of a symmetric, possibly indefinite `a`, without pivoting (the
    /// AMD order only). Fails on an exactly zero or non-finite pivot.
    #[cfg(test)]
    pub(crate) fn ldlt(a: &SparseMat, symbolic: &Arc<SymbolicCholesky<usize>>) -> Result<Self, String> {
        Self::ldlt_ref(a.as_ref(), symbolic)
    }

    /// [`Factor::ldlt`] of a matrix given by pattern and values.
    pub(crate) fn ldlt_ref(
        a: SparseColMatRef<'_, usize, f64>,
        symbolic: &Arc<SymbolicCholesky<usize>>,
    ) -> Result<Self, String> {
        let factor = Self::numeric(a, symbolic, Kind::Ldlt)?;
        if factor.pivots().any(|d| !d.is_finite()) {
            return Err("non-finite pivot".into());
        }
        Ok(factor)
    }

    /// The numeric factorisation of either kind on a shared symbolic one.
    fn numeric(
        a: SparseColMatRef<'_, usize, f64>,
        symbolic: &Arc<SymbolicCholesky<usize>>,
        kind: Kind,
    ) -> Result<Self, String> {
        let symbolic = Arc::clone(symbolic);
        let mut values = vec![0.0; symbolic.len_val()];
        let par = Par::Seq;
        let scratch = match kind {
            Kind::Llt => symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
            Kind::Ldlt => symbolic.factorize_numeric_ldlt_scratch::<f64>(par, Default::default()),
        };
        let mut mem = MemBuffer::try_new(scratch).map_err(|e| format!("out of memory: {e:?}"))?;
        let stack = MemStack::new(&mut mem);
        let side = Side::Lower;
        match kind {
            Kind::Llt => {
                let none = LltRegularization { dynamic_regularization_delta: 0.0, dynamic_regularization_epsilon: 0.0 };
                symbolic
                    .factorize_numeric_llt(&mut values, a, side, none, par, stack, Default::default())
                    .map(|_| ())
                    .map_err(|e| format!("{e:?}"))
            }
            Kind::Ldlt => symbolic
                .factorize_numeric_ldlt(&mut values, a, side, Default::default(), par, stack, Default::default())
                .map(|_| ())
                .map_err(|e| format!("{e:?}")),
        }?;
        let mut factor = Self { symbolic, values, kind, inv_diag: Vec::new() };
        factor.inv_diag = factor.pivots().map(|d| 1.0 / d).collect();
        Ok(factor)
    }

    /// The diagonal of the factor: D of an `LDLᵀ`, the pivots' square roots of an `LLᵀ`.
    fn pivots(&self) -> Box<dyn Iterator<Item = f64> + '_> {
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => {
                // Column j holds its diagonal entry first (row indices ascending).
                let (ptr, rows) = (s.col_ptr(), s.row_idx());
                Box::new((0..s.ncols()).map(move |j| {
                    debug_assert_eq!(rows[ptr[j]], j);
                    self.values[ptr[j]]
                }))
            }
            SymbolicCholeskyRaw::Supernodal(s) => {
                // Supernode t: a column-major block, its diagonal block on top.
                let (begin, end, val) = (s.supernode_begin(), s.supernode_end(), s.col_ptr_for_val());
                let row_ptr = s.col_ptr_for_row_idx();
                Box::new((0..s.n_supernodes()).flat_map(move |t| {
                    let ncols = end[t] - begin[t];
                    let nrows = ncols + (row_ptr[t + 1] - row_ptr[t]);
                    (0..ncols).map(move |j| self.values[val[t] + j * nrows + j])
                }))
            }
        }
    }

    /// The number of negative pivots of an `LDLᵀ`: by Sylvester's law of
    /// inertia, the number of eigenvalues of the factored matrix below 0 — for
    /// `L − σM` with M positive definite, the number of λ < σ. `None` for `LLᵀ`.
    pub(crate) fn negative_pivots(&self) -> Option<usize> {
        (self.kind == Kind::Ldlt).then(|| self.pivots().filter(|d| *d < 0.0).count())
    }

    /// Number of stored values of the factor.
    pub(crate) fn nnz(&self) -> usize {
        self.values.len()
    }

    /// Overwrites `rhs` (|V| × b) with `A⁻¹ rhs`.
    pub(crate) fn solve_in_place(&self, rhs: MatMut<'_, f64>, mem: &mut SolveScratch) {
        let b = rhs.ncols();
        if mem.cols < b {
            mem.buffer = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(b, Par::Seq));
            mem.cols = b;
        }
        let stack = MemStack::new(&mut mem.buffer);
        match self.kind {
            Kind::Llt => {
                LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(Conj::No, rhs, Par::Seq, stack)
            }
            Kind::Ldlt => {
                LdltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(Conj::No, rhs, Par::Seq, stack)
            }
        }
    }
}

impl Factor {
    /// Overwrites `rhs` (|V| × b) with `A⁻¹ rhs`, its columns in groups of at
    /// most four, the groups on up to `threads` threads (see the module
    /// documentation; a supernodal factor goes through faer's solve instead).
    /// The result is the same for every `threads`.
    pub(crate) fn solve_lanes(&self, mut rhs: MatMut<'_, f64>, threads: usize, mem: &mut SolveScratch) {
        let SymbolicCholeskyRaw::Supernodal(s) = self.symbolic.raw() else {
            return self.solve_in_place(rhs, mem);
        };
        let b = rhs.ncols();
        if b == 0 {
            return;
        }
        let sweep = Sweep {
            begin: s.supernode_begin(),
            end: s.supernode_end(),
            row_ptr: s.col_ptr_for_row_idx(),
            row_idx: s.row_idx(),
            val_ptr: s.col_ptr_for_val(),
            values: &self.values,
            inv_diag: &self.inv_diag,
            unit: self.kind == Kind::Ldlt,
        };
        let (forward, inverse) = match self.symbolic.perm() {
            Some(p) => {
                let (f, i) = p.arrays();
                (Some(f), Some(i))
            }
            None => (None, None),
        };
        // Groups of four: a sweep is bound by the latency of its dependent
        // updates, not by its width, so two two-lane groups on two threads
        // take longer than one four-lane group (docs/benchmarks.md); only a
        // block wider than four runs groups side by side.
        let n_groups = b.div_ceil(LANES);
        let bounds: Vec<(usize, usize)> = (0..n_groups).map(|g| (g * b / n_groups, (g + 1) * b / n_groups)).collect();
        let src = rhs.as_ref();
        let solve_group = |&(lo, hi): &(usize, usize)| -> Lanes {
            let mut x = Lanes::gather(src.subcols(lo, hi - lo), forward);
            x.sweep(&sweep);
            x
        };
        let solved: Vec<Lanes> = if n_groups > 1 && threads > 1 {
            use rayon::prelude::*;
            bounds.par_iter().map(solve_group).collect()
        } else {
            bounds.iter().map(solve_group).collect()
        };
        for (x, &(lo, hi)) in solved.iter().zip(&bounds) {
            x.scatter(rhs.as_mut().subcols_mut(lo, hi - lo), inverse);
        }
    }
}

/// Most right-hand sides interleaved in one sweep.
const LANES: usize = 4;

/// A supernodal factor as the sweeps read it, in faer's layout: supernode
/// `t` (columns `begin[t]..end[t]`) is a column-major panel at
/// `values[val_ptr[t]..]`, its dense diagonal block on top, then the rows
/// `row_idx[row_ptr[t]..row_ptr[t + 1]]`. `unit`: a unit lower triangle with
/// `D` on the diagonal (`LDLᵀ`), else `LLᵀ`.
struct Sweep<'a> {
    begin: &'a [usize],
    end: &'a [usize],
    row_ptr: &'a [usize],
    row_idx: &'a [usize],
    val_ptr: &'a [usize],
    values: &'a [f64],
    inv_diag: &'a [f64],
    unit: bool,
}

/// Up to [`LANES`] right-hand sides, interleaved: unknown `i` of all of them side by side.
enum Lanes {
    W1(Vec<[f64; 1]>),
    W2(Vec<[f64; 2]>),
    W3(Vec<[f64; 3]>),
    W4(Vec<[f64; 4]>),
}

impl Lanes {
    /// `P x` of the columns of `x` (1 to 4 of them), with `forward` the permutation's forward array.
    fn gather(x: faer::MatRef<'_, f64>, forward: Option<&[usize]>) -> Self {
        fn take<const W: usize>(x: faer::MatRef<'_, f64>, forward: Option<&[usize]>) -> Vec<[f64; W]> {
            let row = |i: usize| std::array::from_fn(|c| x[(i, c)]);
            match forward {
                Some(f) => f.iter().map(|&i| row(i)).collect(),
                None => (0..x.nrows()).map(row).collect(),
            }
        }
        match x.ncols() {
            1 => Self::W1(take(x, forward)),
            2 => Self::W2(take(x, forward)),
            3 => Self::W3(take(x, forward)),
            _ => Self::W4(take(x, forward)),
        }
    }

    /// Writes `Pᵀ x` into the columns of `out`, with `inverse` the permutation's inverse array.
    fn scatter(&self, out: MatMut<'_, f64>, inverse: Option<&[usize]>) {
        fn put<const W: usize>(x: &[[f64; W]], mut out: MatMut<'_, f64>, inverse: Option<&[usize]>) {
            for i in 0..out.nrows() {
                let xi = match inverse {
                    Some(inv) => &x[inv[i]],
                    None => &x[i],
                };
                for (c, v) in xi.iter().enumerate() {
                    out[(i, c)] = *v;
                }
            }
        }
        match self {
            Self::W1(x) => put(x, out, inverse),
            Self::W2(x) => put(x, out, inverse),
            Self::W3(x) => put(x, out, inverse),
            Self::W4(x) => put(x, out, inverse),
        }
    }

    /// `x ← A⁻¹ x` in the permuted order: forward sweep, diagonal, backward sweep.
    fn sweep(&mut self, f: &Sweep<'_>) {
        struct Kernel<'a, 'b, const W: usize> {
            f: &'a Sweep<'b>,
            x: &'a mut [[f64; W]],
        }
        impl<const W: usize> pulp::WithSimd for Kernel<'_, '_, W> {
            type Output = ();
            // Inlined into pulp's `#[target_feature]` entry (AVX2 where present).
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _: S) {
                sweep_lanes(self.f, self.x)
            }
        }
        let arch = pulp::Arch::new();
        match self {
            Self::W1(x) => arch.dispatch(Kernel { f, x }),
            Self::W2(x) => arch.dispatch(Kernel { f, x }),
            Self::W3(x) => arch.dispatch(Kernel { f, x }),
            Self::W4(x) => arch.dispatch(Kernel { f, x }),
        }
    }
}

/// The two triangular sweeps on interleaved right-hand sides. Forward:
/// column by column, `x_i −= l_ij x_j` below the diagonal (after `x_j /= l_jj`
/// for `LLᵀ`); backward: `x_j ← x_j / d_j − Σ_i l_ij x_i` (`LDLᵀ`) or
/// `(x_j − Σ_i l_ij x_i) / l_jj` (`LLᵀ`), the sum in two interleaved partial
/// sums. Multiplications and subtractions are separate (no fused
/// multiply-add), so every instruction set gives the same bits.
#[inline(always)]
fn sweep_lanes<const W: usize>(f: &Sweep<'_>, x: &mut [[f64; W]]) {
    let panel = |t: usize| {
        let (c0, c1) = (f.begin[t], f.end[t]);
        let below = &f.row_idx[f.row_ptr[t]..f.row_ptr[t + 1]];
        let nrows = (c1 - c0) + below.len();
        (c0, c1, below, nrows, &f.values[f.val_ptr[t]..f.val_ptr[t] + nrows * (c1 - c0)])
    };
    for t in 0..f.begin.len() {
        let (c0, c1, below, nrows, block) = panel(t);
        let ncols = c1 - c0;
        for j in 0..ncols {
            let col = &block[j * nrows..(j + 1) * nrows];
            let xj = scale_pivot(x, c0 + j, f.inv_diag[c0 + j], f.unit);
            for (xi, &l) in x[c0 + j + 1..c1].iter_mut().zip(&col[j + 1..ncols]) {
                for c in 0..W {
                    xi[c] -= l * xj[c];
                }
            }
            scatter(x, below, &col[ncols..], xj);
        }
    }
    for t in (0..f.begin.len()).rev() {
        let (c0, c1, below, nrows, block) = panel(t);
        let ncols = c1 - c0;
        for j in (0..ncols).rev() {
            let col = &block[j * nrows..(j + 1) * nrows];
            let mut acc = [[0.0; W]; 2];
            gather(&mut acc, x, below, &col[ncols..]);
            for (xi, &l) in x[c0 + j + 1..c1].iter().zip(&col[j + 1..ncols]) {
                for c in 0..W {
                    acc[1][c] += l * xi[c];
                }
            }
            finish(x, c0 + j, acc, f.inv_diag[c0 + j], f.unit);
        }
    }
}

/// `x_j` as the forward sweep applies it: divided by `l_jj` for `LLᵀ` (and stored).
#[inline(always)]
fn scale_pivot<const W: usize>(x: &mut [[f64; W]], j: usize, inv: f64, unit: bool) -> [f64; W] {
    let mut xj = x[j];
    if !unit {
        xj = std::array::from_fn(|c| xj[c] * inv);
        x[j] = xj;
    }
    xj
}

/// `x_i −= l_i x_j` for the given rows and values.
#[inline(always)]
fn scatter<const W: usize>(x: &mut [[f64; W]], rows: &[usize], vals: &[f64], xj: [f64; W]) {
    for (&i, &l) in rows.iter().zip(vals) {
        let xi = &mut x[i];
        for c in 0..W {
            xi[c] -= l * xj[c];
        }
    }
}

/// `Σ l_i x_i` for the given rows and values, alternating between two partial sums.
#[inline(always)]
fn gather<const W: usize>(acc: &mut [[f64; W]; 2], x: &[[f64; W]], rows: &[usize], vals: &[f64]) {
    let pairs = rows.len() / 2;
    for q in 0..pairs {
        for (h, a) in acc.iter_mut().enumerate() {
            let (i, l) = (rows[2 * q + h], vals[2 * q + h]);
            let xi = x[i];
            for c in 0..W {
                a[c] += l * xi[c];
            }
        }
    }
    if rows.len() % 2 == 1 {
        let (i, l) = (rows[rows.len() - 1], vals[rows.len() - 1]);
        let xi = x[i];
        for c in 0..W {
            acc[0][c] += l * xi[c];
        }
    }
}

/// The backward sweep's update of `x_j` from its two partial sums.
#[inline(always)]
fn finish<const W: usize>(x: &mut [[f64; W]], j: usize, acc: [[f64; W]; 2], inv: f64, unit: bool) {
    let xj = &mut x[j];
    for c in 0..W {
        let sum = acc[0][c] + acc[1][c];
        xj[c] = if unit { xj[c] * inv - sum } else { (xj[c] - sum) * inv };
    }
}

/// Reusable workspace of [`Factor::solve_in_place`].
pub(crate) struct SolveScratch {
    buffer: MemBuffer,
    cols: usize,
}

impl SolveScratch {
    pub(crate) fn new() -> Self {
        Self { buffer: MemBuffer::new(faer::dyn_stack::StackReq::EMPTY), cols: 0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MassKind, cotan_laplacian, mass_matrix};
    use modlat_mesh::primitives;

    /// `L − σM` for a mesh.
    fn shifted(mesh: &modlat_mesh::TriMesh, sigma: f64) -> (SparseMat, Vec<f64>) {
        let l = cotan_laplacian(mesh).unwrap();
        let mass = mass_matrix(mesh, MassKind::Barycentric).unwrap();
        let mut triplets = Vec::new();
        for j in 0..l.ncols() {
            for (i, v) in l.as_ref().row_idx_of_col(j).zip(l.as_ref().val_of_col(j)) {
                triplets.push(faer::sparse::Triplet::new(i, j, *v));
            }
            triplets.push(faer::sparse::Triplet::new(j, j, -sigma * mass.diagonal[j]));
        }
        let a = SparseMat::try_new_from_triplets(l.nrows(), l.ncols(), &triplets).unwrap();
        let dense = crate::dense::generalized_eigen(&l, &mass, l.nrows()).unwrap().0;
        (a, dense)
    }

    #[test]
    fn lane_solves_equal_faers_solve_and_do_not_depend_on_the_grouping() {
        // L − σM of an icosphere, inside the spectrum (LDLᵀ) and below it
        // (LLᵀ), on a supernodal factor: seven right-hand sides solved in
        // groups for 1, 2, 3 and 8 threads give the same bits, agree with
        // faer's own solve to rounding and solve the system.
        let mesh = primitives::icosphere(3);
        for sigma in [3.0, -0.1] {
            let (a, _) = shifted(&mesh, sigma);
            let symbolic = analyse_pattern(a.symbolic(), Structure::Supernodal).unwrap();
            let f = if sigma > 0.0 { Factor::ldlt(&a, &symbolic) } else { Factor::llt(&a, &symbolic) }.unwrap();
            let n = a.nrows();
            let b = faer::Mat::from_fn(n, 7, |i, j| ((i * (j + 2)) as f64 * 0.61).cos() + j as f64);
            let mut reference = b.clone();
            f.solve_in_place(reference.as_mut(), &mut SolveScratch::new());
            let mut first: Option<faer::Mat<f64>> = None;
            for threads in [1, 2, 3, 8] {
                let mut x = b.clone();
                f.solve_lanes(x.as_mut(), threads, &mut SolveScratch::new());
                for j in 0..7 {
                    // One column alone gives the bits of the same column in a group.
                    let mut single = b.subcols(j, 1).to_owned();
                    f.solve_lanes(single.as_mut(), 1, &mut SolveScratch::new());
                    assert!((0..n).all(|i| single[(i, 0)].to_bits() == x[(i, j)].to_bits()), "column {j}");
                }
                let scale = reference.norm_max();
                let diff = (&x - &reference).norm_max();
                assert!(diff <= 1e-12 * scale, "sigma {sigma}, threads {threads}: {diff:e} of {scale:e}");
                let mut ax = faer::Mat::<f64>::zeros(n, 7);
                faer::sparse::linalg::matmul::sparse_dense_matmul(
                    ax.as_mut(),
                    faer::Accum::Replace,
                    a.as_ref(),
                    x.as_ref(),
                    1.0,
                    Par::Seq,
                );
                assert!((&ax - &b).norm_max() <= 1e-9 * b.norm_max(), "residual, sigma {sigma}");
                match &first {
                    None => first = Some(x),
                    Some(x0) => assert!(
                        (0..7).all(|j| (0..n).all(|i| x0[(i, j)].to_bits() == x[(i, j)].to_bits())),
                        "threads {threads} changed the bits"
                    ),
                }
            }
        }
    }

    #[test]
    fn inertia_counts_the_eigenvalues_below_the_shift() {
        // Icosphere: λ ≈ l(l+1) with multiplicity 2l+1 (1, 3, 5, 7 … copies);
        // shifts between the clusters and inside them.
        let mesh = primitives::icosphere(2);
        for sigma in [0.5, 3.0, 7.5, 13.0, 25.0] {
            let (a, dense) = shifted(&mesh, sigma);
            let below = dense.iter().filter(|&&l| l < sigma).count();
            let f = Factor::ldlt(&a, &analyse(&a).unwrap()).unwrap();
            assert_eq!(f.negative_pivots(), Some(below), "sigma {sigma}");
        }
        // Below the spectrum the matrix is positive definite: no negative pivot,
        // and Cholesky succeeds; inside it Cholesky refuses.
        let (a, _) = shifted(&mesh, -0.1);
        let symbolic = analyse(&a).unwrap();
        assert_eq!(Factor::ldlt(&a, &symbolic).unwrap().negative_pivots(), Some(0));
        assert!(Factor::llt(&a, &symbolic).is_ok());
        assert!(Factor::llt(&shifted(&mesh, 3.0).0, &symbolic).is_err());
    }
}
