//! The diffusion embedding of paper §3.2 (eq. 2) with the bandwidth rules of
//! docs/method.md §3.

use std::collections::BTreeMap;

use faer::{Mat, MatMut, MatRef};

use crate::kernels::{dist2, exp_nonpositive, max_of};
use crate::{Embedding, EmbeddingError, EmbeddingState};

/// Default neighbour count k of the bandwidth rules, measured on TOSCA
/// (training hks:50,wks:50,curv:50 minus every 5th, held-out cross-error):
/// wolf0→1 k = 2: 0.51 %, k = 3: 0.51 %; centaur0→1 k = 2: 1.67 %, k = 3:
/// 1.21 % (held-out self-error 0.66 % vs 0.001 %). Larger k widens the
/// kernel and cond(E) explodes (2e13 at k = 10 on the wolf). With k = 3,
/// cond(E) is 5e2–2e3, the range docs/method.md §9 reports. See docs/benchmarks.md.
pub const DEFAULT_K: usize = 3;

/// Kernel weights `exp(a_j − max a)` below `exp(−LOGIT_FLOOR)` (≈ 4e−18) are
/// set to exactly 0: they are below the rounding of the normalisation sum.
pub const LOGIT_FLOOR: f64 = 40.0;

/// How the kernel bandwidth is chosen (docs/method.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Bandwidth {
    /// The authors' code ("self-tuning"): `ε_i` = mean squared distance of
    /// atom i to its k nearest *other* atoms, `ε_c` likewise for a query (an
    /// atom at distance zero is the query itself and is skipped); kernel
    /// `exp(−d²/√(ε_c ε_j))`. The default.
    #[default]
    LocalScaling,
    /// The paper text: one global `ε` = mean over atoms of their mean squared
    /// distance to their k nearest neighbours; kernel `exp(−d²/ε)`.
    Global,
}

/// Options of [`DiffusionEmbedding::fit`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DiffusionOptions {
    /// Bandwidth rule.
    pub bandwidth: Bandwidth,
    /// Neighbour count k of the bandwidth rule (the paper gives none).
    pub k: usize,
    /// Relative distance under which two points count as the same:
    /// `d ≤ zero_tolerance · √(mean ε)`. Two atoms that close are an error
    /// ([`EmbeddingError::DuplicateAtoms`]); a query that close to an atom is
    /// that atom (skipped in its own neighbour list). Default `1e-9`.
    pub zero_tolerance: f64,
}

impl Default for DiffusionOptions {
    fn default() -> Self {
        Self { bandwidth: Bandwidth::LocalScaling, k: DEFAULT_K, zero_tolerance: 1e-9 }
    }
}

/// The diffusion embedding `e(c) = softmax_j(−‖c − c_j‖² / s_j)` over N
/// atoms (`s_j = √(ε_c ε_j)` or `ε`), Markov-normalised to sum 1; its
/// matrix `E` (N × N) is column-stochastic with the diagonal kept.
///
/// The kernel goes through log-sum-exp with distances in difference form
/// (`Σ (c_k − c_jk)²`, never `‖c‖² + ‖c_j‖² − 2 c·c_j`), so far atoms
/// underflow to exactly 0 instead of producing NaN.
#[derive(Debug, Clone, PartialEq)]
pub struct DiffusionEmbedding {
    options: DiffusionOptions,
    atoms: Mat<f64>,
    eps: Vec<f64>,
    sqrt_eps: Vec<f64>,
    global_eps: f64,
    zero_sq: f64,
    matrix: Mat<f64>,
}

/// Scratch of one evaluation: the logits `−d_j / s_j`, the k nearest atoms
/// (local scaling), the query bandwidth `ε_c` and `√ε_c` (global: `ε`, `√ε`).
struct Eval {
    logits: Vec<f64>,
    knn: Vec<usize>,
    eps_c: f64,
    sqrt_c: f64,
}

/// What a dispatched evaluation computes besides `e(c)`.
enum Op<'a> {
    Embed,
    JacobianRows { rows: &'a mut Vec<usize>, values: &'a mut Vec<f64> },
    ResidualGradient { target: &'a [f64], grad: &'a mut [f64] },
}

impl DiffusionEmbedding {
    /// Fits the embedding on `atoms` (r × N, column i is the reduced coordinate `c_i`).
    pub fn fit(atoms: MatRef<'_, f64>, options: &DiffusionOptions) -> Result<Self, EmbeddingError> {
        let (r, n) = (atoms.nrows(), atoms.ncols());
        if r == 0 {
            return Err(EmbeddingError::ShapeMismatch { what: "coordinate dimension r", expected: 1, found: 0 });
        }
        if options.k == 0 {
            return Err(EmbeddingError::InvalidOption { what: "k must be at least 1".into() });
        }
        if !(options.zero_tolerance >= 0.0 && options.zero_tolerance < 1e-2) {
            return Err(EmbeddingError::InvalidOption {
                what: format!("zero_tolerance {} must lie in [0, 1e-2)", options.zero_tolerance),
            });
        }
        if n < options.k + 1 {
            return Err(EmbeddingError::TooFewAtoms { n_atoms: n, k: options.k });
        }
        let atoms = atoms.to_owned();
        for j in 0..n {
            if let Some(i) = atoms.col_as_slice(j).iter().position(|v| !v.is_finite()) {
                return Err(EmbeddingError::NonFinite { what: "training coordinates", index: j * r + i });
            }
        }
        // Pairwise squared distances, difference form.
        let mut d2 = vec![0.0; n * n];
        for i in 0..n {
            for j in (i + 1)..n {
                let d = dist2(atoms.col_as_slice(i), atoms.col_as_slice(j));
                d2[i * n + j] = d;
                d2[j * n + i] = d;
            }
        }
        // ε_i: mean of the k smallest distances to the other atoms.
        let mut eps = Vec::with_capacity(n);
        let mut row = Vec::with_capacity(n - 1);
        for i in 0..n {
            row.clear();
            row.extend((0..n).filter(|&j| j != i).map(|j| d2[i * n + j]));
            row.select_nth_unstable_by(options.k - 1, f64::total_cmp);
            let mut nearest: Vec<f64> = row[..options.k].to_vec();
            nearest.sort_by(f64::total_cmp);
            eps.push(nearest.iter().sum::<f64>() / options.k as f64);
        }
        let global_eps = eps.iter().sum::<f64>() / n as f64;
        let zero_sq = options.zero_tolerance * options.zero_tolerance * global_eps;
        // Duplicates (and, when every atom coincides, a zero scale).
        for i in 0..n {
            for j in (i + 1)..n {
                let d = d2[i * n + j];
                if d <= zero_sq || d == 0.0 {
                    return Err(EmbeddingError::DuplicateAtoms { first: i, second: j, distance: d.sqrt() });
                }
            }
        }
        if let Some(i) = eps.iter().position(|e| !(*e > 0.0 && e.is_finite())) {
            return Err(EmbeddingError::NonFinite { what: "bandwidth", index: i });
        }
        let sqrt_eps = eps.iter().map(|e| e.sqrt()).collect();
        let mut embedding =
            Self { options: *options, atoms, eps, sqrt_eps, global_eps, zero_sq, matrix: Mat::zeros(n, n) };
        let mut matrix = Mat::<f64>::zeros(n, n);
        for j in 0..n {
            let c = embedding.atoms.col_as_slice(j).to_vec();
            embedding.embed_into(&c, matrix.col_as_slice_mut(j))?;
        }
        embedding.matrix = matrix;
        Ok(embedding)
    }

    /// The options it was fitted with.
    pub fn options(&self) -> &DiffusionOptions {
        &self.options
    }

    /// Per-atom bandwidths `ε_i` (mean squared distance to the k nearest other atoms).
    pub fn eps(&self) -> &[f64] {
        &self.eps
    }

    /// The global bandwidth (mean of the `ε_i`).
    pub fn global_eps(&self) -> f64 {
        self.global_eps
    }

    /// Rebuilds from a state written by [`Embedding::to_state`].
    pub fn from_state(state: &EmbeddingState) -> Result<Self, EmbeddingError> {
        if state.kind != "diffusion" {
            return Err(EmbeddingError::BadState { what: format!("kind '{}' is not 'diffusion'", state.kind) });
        }
        let bandwidth = match state.param("bandwidth")? {
            0.0 => Bandwidth::LocalScaling,
            1.0 => Bandwidth::Global,
            other => return Err(EmbeddingError::BadState { what: format!("bandwidth code {other}") }),
        };
        let k = state.param("k")?;
        if !(k >= 1.0 && k.fract() == 0.0) {
            return Err(EmbeddingError::BadState { what: format!("k = {k}") });
        }
        let options = DiffusionOptions { bandwidth, k: k as usize, zero_tolerance: state.param("zero_tolerance")? };
        let atoms = state.array("atoms")?.clone();
        let eps_mat = state.array("eps")?;
        let matrix = state.array("matrix")?.clone();
        let n = atoms.ncols();
        if eps_mat.nrows() != n
            || eps_mat.ncols() != 1
            || matrix.nrows() != n
            || matrix.ncols() != n
            || n < options.k + 1
        {
            return Err(EmbeddingError::BadState {
                what: format!(
                    "array shapes: atoms {}x{}, eps {}x{}, matrix {}x{}",
                    atoms.nrows(),
                    n,
                    eps_mat.nrows(),
                    eps_mat.ncols(),
                    matrix.nrows(),
                    matrix.ncols()
                ),
            });
        }
        let eps: Vec<f64> = eps_mat.col_as_slice(0).to_vec();
        if eps.iter().any(|e| !(*e > 0.0 && e.is_finite())) {
            return Err(EmbeddingError::BadState { what: "non-positive bandwidth".into() });
        }
        let sqrt_eps = eps.iter().map(|e| e.sqrt()).collect();
        Ok(Self {
            options,
            atoms,
            eps,
            sqrt_eps,
            global_eps: state.param("global_eps")?,
            zero_sq: state.param("zero_sq")?,
            matrix,
        })
    }

    fn check_input(&self, c: &[f64], out_len: usize) -> Result<(), EmbeddingError> {
        if c.len() != self.atoms.nrows() {
            return Err(EmbeddingError::ShapeMismatch {
                what: "coordinate length",
                expected: self.atoms.nrows(),
                found: c.len(),
            });
        }
        if out_len != self.atoms.ncols() {
            return Err(EmbeddingError::ShapeMismatch {
                what: "embedding output length",
                expected: self.atoms.ncols(),
                found: out_len,
            });
        }
        if let Some(i) = c.iter().position(|v| !v.is_finite()) {
            return Err(EmbeddingError::NonFinite { what: "coordinates", index: i });
        }
        Ok(())
    }

    /// Runs `op` at `c` (writing `e(c)` into `out`), compiled for AVX2/FMA
    /// when the CPU has it (`pulp` runtime dispatch). The arithmetic is the
    /// same sequence of operations either way (the four-lane sums are
    /// explicit, nothing is fused), so results do not depend on the
    /// instruction set (test `dispatched_kernel_equals_the_baseline_build_bit_for_bit`).
    fn dispatch(&self, c: &[f64], out: &mut [f64], op: Op<'_>) -> Result<(Eval, f64), EmbeddingError> {
        struct Kernel<'a> {
            embedding: &'a DiffusionEmbedding,
            c: &'a [f64],
            out: &'a mut [f64],
            op: Op<'a>,
        }
        impl pulp::WithSimd for Kernel<'_> {
            type Output = Result<(Eval, f64), EmbeddingError>;
            // Inlined (with everything it calls) into pulp's `#[target_feature]` entry.
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _: S) -> Self::Output {
                self.embedding.run(self.c, self.out, self.op)
            }
        }
        pulp::Arch::new().dispatch(Kernel { embedding: self, c, out, op })
    }

    #[inline(always)]
    fn run(&self, c: &[f64], out: &mut [f64], op: Op<'_>) -> Result<(Eval, f64), EmbeddingError> {
        let ev = self.evaluate_kernel(c, out)?;
        let value = match op {
            Op::Embed => 0.0,
            Op::JacobianRows { rows, values } => {
                self.jacobian_rows_kernel(c, out, &ev, rows, values);
                0.0
            }
            Op::ResidualGradient { target, grad } => self.residual_gradient_kernel(c, out, &ev, target, grad),
        };
        Ok((ev, value))
    }

    /// Logits and (local scaling) the neighbour set of `c`; writes
    /// the normalised embedding into `out`.
    #[inline(always)]
    fn evaluate_kernel(&self, c: &[f64], out: &mut [f64]) -> Result<Eval, EmbeddingError> {
        for (j, o) in out.iter_mut().enumerate() {
            *o = dist2(c, self.atoms.col_as_slice(j));
        }
        let mut logits = vec![0.0; out.len()];
        let (knn, eps_c, sqrt_c) = match self.options.bandwidth {
            Bandwidth::LocalScaling => {
                let (knn, eps_c) = self.nearest_above_zero(out)?;
                let sqrt_c = eps_c.sqrt();
                for ((l, &d), &se) in logits.iter_mut().zip(out.iter()).zip(&self.sqrt_eps) {
                    *l = -d / (sqrt_c * se);
                }
                (knn, eps_c, sqrt_c)
            }
            Bandwidth::Global => {
                for (l, &d) in logits.iter_mut().zip(out.iter()) {
                    *l = -d / self.global_eps;
                }
                (Vec::new(), self.global_eps, self.global_eps.sqrt())
            }
        };
        let max = max_of(&logits);
        for (o, &l) in out.iter_mut().zip(&logits) {
            // Weights below e^−40 ≈ 4e−18 of the largest are below the rounding
            // of the normalisation: set to exactly 0 (sparsifies ∂e/∂c).
            let t = l - max;
            *o = if t < -LOGIT_FLOOR { 0.0 } else { exp_nonpositive(t) };
        }
        let sum: f64 = out.iter().sum();
        if !(sum.is_finite() && sum >= 1.0) {
            return Err(EmbeddingError::NonFinite { what: "kernel normalisation", index: 0 });
        }
        for o in out.iter_mut() {
            *o /= sum;
        }
        Ok(Eval { logits, knn, eps_c, sqrt_c })
    }

    /// The k atoms nearest to the query among those farther than the zero
    /// threshold (`d2` holds the squared distances), and the mean of their
    /// squared distances `ε_c`. Sorted insertion into a fixed buffer: k is small.
    #[inline(always)]
    fn nearest_above_zero(&self, d2: &[f64]) -> Result<(Vec<usize>, f64), EmbeddingError> {
        let k = self.options.k;
        let mut best = vec![(f64::INFINITY, usize::MAX); k];
        let mut found = 0usize;
        for (j, &d) in d2.iter().enumerate() {
            if d <= self.zero_sq || d >= best[k - 1].0 {
                continue;
            }
            // Entries equal to d stay ahead of it (the first-found atom wins ties).
            let mut pos = k - 1;
            while pos > 0 && best[pos - 1].0 > d {
                best[pos] = best[pos - 1];
                pos -= 1;
            }
            best[pos] = (d, j);
            found += 1;
        }
        if found < k {
            return Err(EmbeddingError::TooFewAtoms { n_atoms: found, k });
        }
        let eps_c = best.iter().map(|b| b.0).sum::<f64>() / k as f64;
        Ok((best.into_iter().map(|b| b.1).collect(), eps_c))
    }

    /// The shared parts of the Jacobian at an evaluated point:
    /// `m = Σ_l e_l (c − c_l) / s_l`, `ā = Σ_l e_l a_l` (a the logits) and
    /// `dε = (2/k) Σ_{l ∈ knn} (c − c_l)` (zero under the global bandwidth).
    #[inline(always)]
    fn jacobian_parts(&self, c: &[f64], e: &[f64], ev: &Eval) -> (Vec<f64>, f64, Vec<f64>) {
        let r = self.atoms.nrows();
        let mut m = vec![0.0; r];
        let mut abar = 0.0;
        for (j, &ej) in e.iter().enumerate() {
            if ej == 0.0 {
                continue;
            }
            abar += ej * ev.logits[j];
            let w = ej / self.scale(ev, j);
            for (mk, (ck, ak)) in m.iter_mut().zip(c.iter().zip(self.atoms.col_as_slice(j))) {
                *mk += w * (ck - ak);
            }
        }
        (m, abar, self.eps_gradient(c, ev))
    }

    /// `dε = (2/k) Σ_{l ∈ knn} (c − c_l)`, the gradient of `ε_c` (zero under
    /// the global bandwidth).
    #[inline(always)]
    fn eps_gradient(&self, c: &[f64], ev: &Eval) -> Vec<f64> {
        let mut deps = vec![0.0; c.len()];
        if self.options.bandwidth == Bandwidth::LocalScaling {
            let f = 2.0 / self.options.k as f64;
            for &l in &ev.knn {
                for (dk, (ck, ak)) in deps.iter_mut().zip(c.iter().zip(self.atoms.col_as_slice(l))) {
                    *dk += f * (ck - ak);
                }
            }
        }
        deps
    }

    /// The rows of `∂e/∂c` at an evaluated point where `e_j ≠ 0` (the others
    /// vanish): row j is `e_j (−2 (c − c_j)/s_j + 2 m − t_j dε)`,
    /// `t_j = (a_j − ā)/(2 ε_c)` (local scaling; 0 under the global bandwidth).
    #[inline(always)]
    fn jacobian_rows_kernel(&self, c: &[f64], e: &[f64], ev: &Eval, rows: &mut Vec<usize>, values: &mut Vec<f64>) {
        let (m, abar, deps) = self.jacobian_parts(c, e, ev);
        let local = self.options.bandwidth == Bandwidth::LocalScaling;
        rows.clear();
        rows.extend(e.iter().enumerate().filter(|(_, ej)| **ej != 0.0).map(|(j, _)| j));
        let r = c.len();
        values.clear();
        values.resize(rows.len() * r, 0.0);
        for (&j, row) in rows.iter().zip(values.chunks_exact_mut(r)) {
            let ej = e[j];
            let inv_s = 1.0 / self.scale(ev, j);
            let t = if local { (ev.logits[j] - abar) / (2.0 * ev.eps_c) } else { 0.0 };
            let atom = self.atoms.col_as_slice(j);
            for (k, v) in row.iter_mut().enumerate() {
                *v = ej * (-2.0 * (c[k] - atom[k]) * inv_s + 2.0 * m[k] - t * deps[k]);
            }
        }
    }

    /// The Jacobian-free product `Jᵀ(e − z)` in one pass over the atoms of
    /// nonzero weight: with `w = e − z`, `u_j = w_j e_j / s_j`,
    /// `g = −2 (Σ_j u_j) c + 2 Σ_j u_j c_j + 2 m Σ_j w_j e_j − dε Σ_j w_j e_j t_j`
    /// (m, dε, t_j as in `jacobian_rows_kernel`; `Σ w_j e_j t_j` is taken as
    /// `(Σ w_j e_j a_j − ā Σ w_j e_j)/(2 ε_c)` so that ā is not needed first).
    /// Returns `‖e − z‖²`.
    #[inline(always)]
    fn residual_gradient_kernel(&self, c: &[f64], e: &[f64], ev: &Eval, target: &[f64], grad: &mut [f64]) -> f64 {
        let mut m = vec![0.0; c.len()];
        let (mut cost, mut abar, mut u_sum, mut we_sum, mut wea_sum) = (0.0, 0.0, 0.0, 0.0, 0.0);
        grad.fill(0.0);
        for (j, (&ej, &zj)) in e.iter().zip(target).enumerate() {
            let w = ej - zj;
            cost += w * w;
            if ej == 0.0 {
                continue;
            }
            let (a, inv_s) = (ev.logits[j], 1.0 / self.scale(ev, j));
            let (v, we) = (ej * inv_s, w * ej);
            let u = we * inv_s;
            abar += ej * a;
            u_sum += u;
            we_sum += we;
            wea_sum += we * a;
            for ((mk, gk), (ck, ak)) in m.iter_mut().zip(grad.iter_mut()).zip(c.iter().zip(self.atoms.col_as_slice(j)))
            {
                *mk += v * (ck - ak);
                *gk += u * ak;
            }
        }
        let wet_sum = match self.options.bandwidth {
            Bandwidth::LocalScaling => (wea_sum - abar * we_sum) / (2.0 * ev.eps_c),
            Bandwidth::Global => 0.0,
        };
        let deps = self.eps_gradient(c, ev);
        for k in 0..c.len() {
            grad[k] = 2.0 * grad[k] - 2.0 * u_sum * c[k] + 2.0 * m[k] * we_sum - deps[k] * wet_sum;
        }
        cost
    }

    /// The kernel scale `s_j` of atom j at an evaluated point.
    #[inline(always)]
    fn scale(&self, ev: &Eval, j: usize) -> f64 {
        match self.options.bandwidth {
            Bandwidth::LocalScaling => ev.sqrt_c * self.sqrt_eps[j],
            Bandwidth::Global => self.global_eps,
        }
    }
}

impl Embedding for DiffusionEmbedding {
    fn kind(&self) -> &'static str {
        "diffusion"
    }

    fn coord_dim(&self) -> usize {
        self.atoms.nrows()
    }

    fn embed_dim(&self) -> usize {
        self.atoms.ncols()
    }

    fn n_atoms(&self) -> usize {
        self.atoms.ncols()
    }

    fn atoms(&self) -> MatRef<'_, f64> {
        self.atoms.as_ref()
    }

    fn matrix(&self) -> MatRef<'_, f64> {
        self.matrix.as_ref()
    }

    fn embed_into(&self, c: &[f64], out: &mut [f64]) -> Result<(), EmbeddingError> {
        self.check_input(c, out.len())?;
        self.dispatch(c, out, Op::Embed).map(|_| ())
    }

    fn embed_jacobian_into(
        &self,
        c: &[f64],
        out: &mut [f64],
        mut jacobian: MatMut<'_, f64>,
    ) -> Result<(), EmbeddingError> {
        let (n, r) = (self.atoms.ncols(), self.atoms.nrows());
        if jacobian.nrows() != n || jacobian.ncols() != r {
            return Err(EmbeddingError::ShapeMismatch {
                what: "Jacobian rows x cols",
                expected: n * r,
                found: jacobian.nrows() * jacobian.ncols(),
            });
        }
        let (mut rows, mut values) = (Vec::new(), Vec::new());
        self.embed_jacobian_rows(c, out, &mut rows, &mut values)?;
        jacobian.fill(0.0);
        for (&j, row) in rows.iter().zip(values.chunks_exact(r)) {
            for (k, &v) in row.iter().enumerate() {
                jacobian[(j, k)] = v;
            }
        }
        Ok(())
    }

    fn embed_jacobian_rows(
        &self,
        c: &[f64],
        out: &mut [f64],
        rows: &mut Vec<usize>,
        values: &mut Vec<f64>,
    ) -> Result<(), EmbeddingError> {
        self.check_input(c, out.len())?;
        self.dispatch(c, out, Op::JacobianRows { rows, values }).map(|_| ())
    }

    /// The Jacobian-free product (see `residual_gradient_kernel`): O(N r), no N × r matrix.
    fn embed_residual_gradient(
        &self,
        c: &[f64],
        target: &[f64],
        out: &mut [f64],
        grad: &mut [f64],
    ) -> Result<f64, EmbeddingError> {
        self.check_input(c, out.len())?;
        crate::traits::check_residual_gradient_shapes(self.atoms.ncols(), self.atoms.nrows(), target, grad)?;
        self.dispatch(c, out, Op::ResidualGradient { target, grad }).map(|(_, cost)| cost)
    }

    fn length_scale(&self, atom: usize) -> f64 {
        match self.options.bandwidth {
            Bandwidth::LocalScaling => self.eps.get(atom).copied().unwrap_or(self.global_eps),
            Bandwidth::Global => self.global_eps,
        }
    }

    fn to_state(&self) -> EmbeddingState {
        let mut params = BTreeMap::new();
        params.insert("bandwidth".to_string(), if self.options.bandwidth == Bandwidth::Global { 1.0 } else { 0.0 });
        params.insert("k".to_string(), self.options.k as f64);
        params.insert("zero_tolerance".to_string(), self.options.zero_tolerance);
        params.insert("zero_sq".to_string(), self.zero_sq);
        params.insert("global_eps".to_string(), self.global_eps);
        let mut arrays = BTreeMap::new();
        arrays.insert("atoms".to_string(), self.atoms.clone());
        arrays.insert("eps".to_string(), Mat::from_fn(self.eps.len(), 1, |i, _| self.eps[i]));
        arrays.insert("matrix".to_string(), self.matrix.clone());
        EmbeddingState { kind: "diffusion".into(), params, arrays }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// N atoms in R^r on a smooth curve with a deterministic wiggle.
    fn atoms(r: usize, n: usize, seed: u64) -> Mat<f64> {
        Mat::from_fn(r, n, |k, j| {
            let t = j as f64 / n as f64;
            ((k + 1) as f64 * 2.1 * t + (seed % 97) as f64 * 0.01 + k as f64).sin()
                + 0.05 * (((j * 31 + k * 17) as u64 ^ seed) % 13) as f64
        })
    }

    fn both() -> [DiffusionOptions; 2] {
        [
            DiffusionOptions { k: 4, ..Default::default() },
            DiffusionOptions { bandwidth: Bandwidth::Global, k: 4, ..Default::default() },
        ]
    }

    #[test]
    fn fused_residual_gradient_equals_the_jacobian_product() {
        // Against Jᵀ(e − z) through the trait's default (the full Jacobian),
        // at points between atoms, for both bandwidth rules.
        struct Plain<'a>(&'a DiffusionEmbedding);
        impl std::fmt::Debug for Plain<'_> {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("plain")
            }
        }
        impl Embedding for Plain<'_> {
            fn kind(&self) -> &'static str {
                "plain"
            }
            fn coord_dim(&self) -> usize {
                self.0.coord_dim()
            }
            fn embed_dim(&self) -> usize {
                self.0.embed_dim()
            }
            fn n_atoms(&self) -> usize {
                self.0.n_atoms()
            }
            fn atoms(&self) -> MatRef<'_, f64> {
                self.0.atoms()
            }
            fn matrix(&self) -> MatRef<'_, f64> {
                self.0.matrix()
            }
            fn embed_into(&self, c: &[f64], out: &mut [f64]) -> Result<(), EmbeddingError> {
                self.0.embed_into(c, out)
            }
            fn embed_jacobian_into(
                &self,
                c: &[f64],
                out: &mut [f64],
                j: MatMut<'_, f64>,
            ) -> Result<(), EmbeddingError> {
                self.0.embed_jacobian_into(c, out, j)
            }
            fn length_scale(&self, atom: usize) -> f64 {
                self.0.length_scale(atom)
            }
            fn to_state(&self) -> EmbeddingState {
                self.0.to_state()
            }
        }
        for options in both() {
            let a = atoms(5, 30, 7);
            let emb = DiffusionEmbedding::fit(a.as_ref(), &options).unwrap();
            let target: Vec<f64> = emb.matrix().col(4).iter().map(|v| 0.9 * v + 0.1 / 30.0).collect();
            for t in [0.1, 0.35, 0.8] {
                let c: Vec<f64> = (0..5).map(|k| (1.0 - t) * a[(k, 3)] + t * a[(k, 11)]).collect();
                let (mut e1, mut e2) = (vec![0.0; 30], vec![0.0; 30]);
                let (mut g1, mut g2) = (vec![0.0; 5], vec![0.0; 5]);
                let c1 = emb.embed_residual_gradient(&c, &target, &mut e1, &mut g1).unwrap();
                let c2 = Plain(&emb).embed_residual_gradient(&c, &target, &mut e2, &mut g2).unwrap();
                assert_eq!(e1, e2);
                assert!((c1 - c2).abs() <= 1e-14 * c2, "{c1} vs {c2}");
                let scale = g2.iter().map(|v| v.abs()).fold(0.0, f64::max);
                assert!(scale > 0.0);
                for (x, y) in g1.iter().zip(&g2) {
                    assert!((x - y).abs() <= 1e-11 * scale, "{g1:?} vs {g2:?} ({options:?})");
                }
                // The compact rows equal the trait default's (whole Jacobian,
                // nonzero rows kept), and they are the rows of nonzero weight.
                let (mut rows1, mut rows2, mut v1, mut v2) = (vec![9], vec![9], vec![1.0], vec![1.0]);
                emb.embed_jacobian_rows(&c, &mut e1, &mut rows1, &mut v1).unwrap();
                Plain(&emb).embed_jacobian_rows(&c, &mut e2, &mut rows2, &mut v2).unwrap();
                assert_eq!((&rows1, &v1), (&rows2, &v2));
                let nonzero: Vec<usize> = (0..30).filter(|&j| e1[j] != 0.0).collect();
                assert_eq!(rows1, nonzero);
                assert_eq!(v1.len(), nonzero.len() * 5);
            }
        }
    }

    #[test]
    fn dispatched_kernel_equals_the_baseline_build_bit_for_bit() {
        // `dispatch` runs the kernels compiled for AVX2 where the CPU has it;
        // `run`, called directly here, is compiled for the baseline target.
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for options in both() {
            let e = DiffusionEmbedding::fit(atoms(7, 40, 5).as_ref(), &options).expect("fit");
            let target: Vec<f64> = (0..40).map(|j| ((j * 13) % 7) as f64 / 140.0).collect();
            for q in 0..40 {
                let c: Vec<f64> =
                    (0..7).map(|k| 0.6 * e.atoms[(k, q)] + 0.4 * e.atoms[(k, (q * 7 + 3) % 40)] + 0.01).collect();
                let (mut fast, mut base) = (vec![0.0; 40], vec![0.0; 40]);
                let (mut g_fast, mut g_base) = (vec![0.0; 7], vec![0.0; 7]);
                let (ev_fast, cost_fast) = e
                    .dispatch(&c, &mut fast, Op::ResidualGradient { target: &target, grad: &mut g_fast })
                    .expect("dispatched");
                let (ev_base, cost_base) = e
                    .run(&c, &mut base, Op::ResidualGradient { target: &target, grad: &mut g_base })
                    .expect("baseline");
                assert_eq!(bits(&fast), bits(&base));
                assert_eq!(bits(&ev_fast.logits), bits(&ev_base.logits));
                assert_eq!((ev_fast.knn, ev_fast.eps_c.to_bits()), (ev_base.knn, ev_base.eps_c.to_bits()));
                assert_eq!((bits(&g_fast), cost_fast.to_bits()), (bits(&g_base), cost_base.to_bits()));
                let (mut rows_fast, mut rows_base, mut j_fast, mut j_base) = (vec![], vec![], vec![], vec![]);
                e.dispatch(&c, &mut fast, Op::JacobianRows { rows: &mut rows_fast, values: &mut j_fast })
                    .expect("dispatched");
                e.run(&c, &mut base, Op::JacobianRows { rows: &mut rows_base, values: &mut j_base }).expect("baseline");
                assert_eq!((rows_fast, bits(&j_fast)), (rows_base, bits(&j_base)));
            }
        }
    }

    #[test]
    fn matrix_is_column_stochastic_with_diagonal_kept() {
        for opts in both() {
            let emb = DiffusionEmbedding::fit(atoms(3, 12, 1).as_ref(), &opts).unwrap();
            let e = emb.matrix();
            for j in 0..12 {
                let s: f64 = e.col(j).iter().sum();
                assert!((s - 1.0).abs() < 1e-14);
                // The atom itself is its own nearest point: the largest entry of its column.
                let max = e.col(j).iter().copied().fold(0.0, f64::max);
                assert_eq!(e[(j, j)], max);
                assert!(e[(j, j)] > 0.0);
            }
        }
    }

    #[test]
    fn local_scaling_matches_hand_computation() {
        // Four atoms on a line at 0, 1, 3, 7; k = 2.
        let a = Mat::from_fn(1, 4, |_, j| [0.0, 1.0, 3.0, 7.0][j]);
        let emb = DiffusionEmbedding::fit(a.as_ref(), &DiffusionOptions { k: 2, ..Default::default() }).unwrap();
        // ε_0 = (1 + 9)/2, ε_1 = (1 + 4)/2, ε_2 = (4 + 9)/2, ε_3 = (16 + 36)/2.
        assert_eq!(emb.eps(), &[5.0, 2.5, 6.5, 26.0]);
        // Query at 2: neighbours 1 and 3 (d² = 1, 1) → ε_c = 1.
        let e = emb.embed(&[2.0]).unwrap();
        let w: Vec<f64> =
            [4.0f64, 1.0, 1.0, 25.0].iter().zip(emb.eps()).map(|(d2, ej)| (-d2 / (1.0 * ej).sqrt()).exp()).collect();
        let s: f64 = w.iter().sum();
        for (x, y) in e.iter().zip(&w) {
            assert!((x - y / s).abs() < 1e-15);
        }
    }

    #[test]
    fn far_queries_underflow_to_zero_not_nan() {
        for opts in both() {
            let emb = DiffusionEmbedding::fit(atoms(2, 10, 3).as_ref(), &opts).unwrap();
            let e = emb.embed(&[1e6, -1e6]).unwrap();
            assert!(e.iter().all(|v| v.is_finite() && *v >= 0.0));
            assert!((e.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        }
    }

    #[test]
    fn duplicates_and_too_few_atoms_are_errors() {
        let mut a = atoms(3, 8, 2);
        for k in 0..3 {
            a[(k, 5)] = a[(k, 2)];
        }
        assert!(matches!(
            DiffusionEmbedding::fit(a.as_ref(), &DiffusionOptions { k: 3, ..Default::default() }),
            Err(EmbeddingError::DuplicateAtoms { first: 2, second: 5, .. })
        ));
        assert!(matches!(
            DiffusionEmbedding::fit(atoms(3, 4, 2).as_ref(), &DiffusionOptions { k: 4, ..Default::default() }),
            Err(EmbeddingError::TooFewAtoms { .. })
        ));
    }

    #[test]
    fn state_round_trip_is_exact() {
        for opts in both() {
            let emb = DiffusionEmbedding::fit(atoms(3, 9, 4).as_ref(), &opts).unwrap();
            let back = DiffusionEmbedding::from_state(&emb.to_state()).unwrap();
            assert_eq!(emb, back);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]

        /// e(c) is positive (or underflowed to 0), finite and sums to 1, for any query.
        #[test]
        fn embedding_is_a_probability_vector(seed in 0u64..1000, q in proptest::collection::vec(-3.0f64..3.0, 4)) {
            for opts in both() {
                let emb = DiffusionEmbedding::fit(atoms(4, 15, seed).as_ref(), &opts).unwrap();
                let e = emb.embed(&q).unwrap();
                prop_assert!(e.iter().all(|v| v.is_finite() && *v >= 0.0));
                prop_assert!(e.iter().any(|v| *v > 0.0));
                prop_assert!((e.iter().sum::<f64>() - 1.0).abs() < 1e-13);
            }
        }

        /// The analytic Jacobian matches central differences (away from neighbour-set changes).
        /// A stencil across a kink is skipped, and counted: a stencil of width
        /// 2e-6 meets a neighbour-set change only rarely, so at least 5 of the 6
        /// stencils of a case (3 directions × 2 bandwidth rules) must be checked;
        /// a kink test that fired everywhere would otherwise pass having checked nothing.
        #[test]
        fn jacobian_matches_finite_differences(seed in 0u64..1000, q in proptest::collection::vec(-1.0f64..1.0, 3)) {
            let (mut checked, mut stencils) = (0usize, 0usize);
            for opts in both() {
                let emb = DiffusionEmbedding::fit(atoms(3, 14, seed).as_ref(), &opts).unwrap();
                let n = emb.n_atoms();
                let mut e = vec![0.0; n];
                let mut jac = Mat::<f64>::zeros(n, 3);
                emb.embed_jacobian_into(&q, &mut e, jac.as_mut()).unwrap();
                let h = 1e-6;
                for k in 0..3 {
                    let (mut qp, mut qm) = (q.clone(), q.clone());
                    qp[k] += h;
                    qm[k] -= h;
                    let (ep, em) = (emb.embed(&qp).unwrap(), emb.embed(&qm).unwrap());
                    // Skip if the neighbour set changes inside the stencil (a kink).
                    let e0 = emb.embed(&q).unwrap();
                    let kink = (0..n).any(|j| ((ep[j] - e0[j]) - (e0[j] - em[j])).abs() > 1e-6);
                    stencils += 1;
                    if kink { continue; }
                    checked += 1;
                    for j in 0..n {
                        let fd = (ep[j] - em[j]) / (2.0 * h);
                        prop_assert!((fd - jac[(j, k)]).abs() < 1e-6 * (1.0 + fd.abs()), "{:?} j {} k {}: fd {} vs {}", opts.bandwidth, j, k, fd, jac[(j, k)]);
                    }
                }
            }
            prop_assert_eq!(stencils, 6);
            prop_assert!(checked >= 5, "only {} of {} stencils were away from a kink", checked, stencils);
        }
    }
}
