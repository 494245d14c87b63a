//! The latent functional basis of a map graph (Wang, Huang & Guibas 2013;
//! the formulation Consistent ZoomOut uses): with `C_e : F(b) → F(a)` the
//! functional map of edge `e = a → b` at basis size k, the bases
//! `Y_i` (k × m) minimise
//!
//! ```text
//! f(Y) = Σ_e w_e ‖C_e Y_b − Y_a‖²_F   subject to   Σ_i Y_iᵀ Y_i = n I,
//! ```
//!
//! i.e. `Y = [Y_1; …; Y_n]` holds the m smallest eigenvectors of the
//! symmetric block matrix `W` with, per edge, `W_aa += w I`,
//! `W_bb += w C_eᵀC_e`, `W_ab −= w C_e`, `W_ba −= w C_eᵀ` (scaled by √n so
//! that each `Y_i` is about orthonormal). A consistent network
//! (`C_e = Y_a Y_b⁺` for all e) has `f = 0` on a k-dimensional subspace.
//!
//! The basis is defined up to an m × m rotation; [`canonicalize`] fixes it
//! as the "canonical consistent latent basis" of Huang et al. 2019 (*Limit
//! Shapes*): the eigenvectors of `Σ_i Y_iᵀ Λ_i Y_i`, the Laplacian of the
//! limit shape in latent coordinates, ascending, so that latent column c is
//! the c-th smoothest function common to all members and truncations by
//! column keep the smoothest ones.

use std::collections::BTreeMap;

use faer::sparse::Triplet;
use faer::{Mat, MatRef};
use modlat_laplace::{EigsMethod, EigsOptions, Mass, MassKind, SparseMat};

use crate::NetworkError;
use crate::linalg::{frob, mul, mul_tn, sym_eigen};

/// Unknowns up to which the block eigenproblem is solved densely.
const DENSE_UP_TO: usize = 600;

/// Members reachable from member 0 over the edges of positive weight;
/// an error naming a few others when that is not all of them.
pub(crate) fn check_connected(n: usize, edges: &[(usize, usize)], weights: &[f64]) -> Result<(), NetworkError> {
    let mut adj = vec![Vec::new(); n];
    for (&(a, b), &w) in edges.iter().zip(weights) {
        if w > 0.0 {
            adj[a].push(b);
            adj[b].push(a);
        }
    }
    let mut seen = vec![false; n];
    let mut stack = vec![0usize];
    if n > 0 {
        seen[0] = true;
    }
    while let Some(u) = stack.pop() {
        for &v in &adj[u] {
            if !seen[v] {
                seen[v] = true;
                stack.push(v);
            }
        }
    }
    let outside: Vec<usize> = (0..n).filter(|&i| !seen[i]).collect();
    if outside.is_empty() {
        return Ok(());
    }
    // Count the components.
    let mut comp = seen.clone();
    let mut components = 1;
    for s in 0..n {
        if comp[s] {
            continue;
        }
        components += 1;
        comp[s] = true;
        let mut stack = vec![s];
        while let Some(u) = stack.pop() {
            for &v in &adj[u] {
                if !comp[v] {
                    comp[v] = true;
                    stack.push(v);
                }
            }
        }
    }
    Err(NetworkError::Disconnected { components, example: outside.into_iter().take(5).collect() })
}

/// The m smallest eigenvectors of the block matrix of the edges (module
/// docs), as one k × m block per member, scaled so that `Σ Y_iᵀY_i = n I`.
pub fn latent_basis(
    n: usize,
    k: usize,
    m: usize,
    edges: &[(usize, usize)],
    fmaps: &[Mat<f64>],
    weights: &[f64],
) -> Result<Vec<Mat<f64>>, NetworkError> {
    if m == 0 || m > k {
        return Err(NetworkError::BadOption { name: "latent size", value: m.to_string(), why: "1 ≤ m ≤ k" });
    }
    if edges.len() != fmaps.len() || edges.len() != weights.len() {
        return Err(NetworkError::Shape {
            what: format!("{} edges, {} maps, {} weights", edges.len(), fmaps.len(), weights.len()),
        });
    }
    for (&(a, b), c) in edges.iter().zip(fmaps) {
        if a >= n || b >= n || a == b {
            return Err(NetworkError::BadEdge { from: a, to: b, why: format!("members are 0..{n}, distinct") });
        }
        if c.nrows() != k || c.ncols() != k {
            return Err(NetworkError::Shape {
                what: format!("edge {a} -> {b}: a {} x {} map at k = {k}", c.nrows(), c.ncols()),
            });
        }
    }
    if weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
        return Err(NetworkError::NonFinite { what: "edge weights (must be finite, ≥ 0)".into() });
    }
    if n == 1 {
        return Ok(vec![Mat::from_fn(k, m, |i, j| if i == j { 1.0 } else { 0.0 })]);
    }
    check_connected(n, edges, weights)?;
    // Dense k × k blocks of W.
    let mut blocks: BTreeMap<(usize, usize), Mat<f64>> = BTreeMap::new();
    let eye = Mat::<f64>::identity(k, k);
    for ((&(a, b), c), &w) in edges.iter().zip(fmaps).zip(weights) {
        if w == 0.0 {
            continue;
        }
        let ctc = mul_tn(c.as_ref(), c.as_ref());
        add_block(&mut blocks, (a, a), eye.as_ref(), w, k);
        add_block(&mut blocks, (b, b), ctc.as_ref(), w, k);
        add_block(&mut blocks, (a, b), c.as_ref(), -w, k);
        add_block(&mut blocks, (b, a), c.transpose(), -w, k);
    }
    let size = n * k;
    let vectors = if size <= DENSE_UP_TO {
        let mut dense = Mat::<f64>::zeros(size, size);
        for (&(i, j), blk) in &blocks {
            for q in 0..k {
                for p in 0..k {
                    dense[(i * k + p, j * k + q)] = blk[(p, q)];
                }
            }
        }
        let (_, u) = sym_eigen(dense.as_ref())?;
        Mat::from_fn(size, m, |r, c| u[(r, c)])
    } else {
        sparse_smallest(&blocks, size, k, m)?
    };
    let scale = (n as f64).sqrt();
    Ok((0..n).map(|i| Mat::from_fn(k, m, |p, c| scale * vectors[(i * k + p, c)])).collect())
}

fn add_block(
    blocks: &mut BTreeMap<(usize, usize), Mat<f64>>,
    at: (usize, usize),
    m: MatRef<'_, f64>,
    w: f64,
    k: usize,
) {
    let blk = blocks.entry(at).or_insert_with(|| Mat::zeros(k, k));
    for q in 0..k {
        for p in 0..k {
            blk[(p, q)] += w * m[(p, q)];
        }
    }
}

/// The m smallest eigenvectors of the sparse block matrix by modlat-laplace's
/// shift-invert block Lanczos with an identity "mass", shifted a little below
/// zero (W is positive semi-definite).
fn sparse_smallest(
    blocks: &BTreeMap<(usize, usize), Mat<f64>>,
    size: usize,
    k: usize,
    m: usize,
) -> Result<Mat<f64>, NetworkError> {
    let mut triplets = Vec::new();
    let mut trace = 0.0;
    for (&(i, j), blk) in blocks {
        for q in 0..k {
            for p in 0..k {
                let v = blk[(p, q)];
                if v != 0.0 {
                    triplets.push(Triplet::new(i * k + p, j * k + q, v));
                }
                if i == j && p == q {
                    trace += v;
                }
            }
        }
    }
    let eigen_error = |source| NetworkError::Eigen { size, wanted: m, source };
    let w = SparseMat::try_new_from_triplets(size, size, &triplets)
        .map_err(|e| NetworkError::Shape { what: format!("assembling the {size} x {size} block matrix: {e:?}") })?;
    let ones: Vec<Triplet<usize, usize, f64>> = (0..size).map(|i| Triplet::new(i, i, 1.0)).collect();
    let identity = SparseMat::try_new_from_triplets(size, size, &ones)
        .map_err(|e| NetworkError::Shape { what: format!("assembling an identity: {e:?}") })?;
    let mass = Mass { kind: MassKind::Barycentric, diagonal: vec![1.0; size], matrix: identity };
    // σ = shift / Σ mass = −1e-6 of the mean diagonal of W.
    let options = EigsOptions {
        method: EigsMethod::Lanczos,
        interior_shift: None,
        shift: -1e-6 * trace.max(f64::MIN_POSITIVE),
        ..EigsOptions::default()
    };
    let (_, vectors, _) = modlat_laplace::eigs(&w, &mass, m, &options).map_err(eigen_error)?;
    Ok(vectors)
}

/// Rotates the bases to the canonical consistent latent basis (module docs):
/// `E = Σ_i Y_iᵀ diag(λ_i · area_i) Y_i` (k rows of each), eigenvectors
/// ascending, signs fixed so that each column's largest entry over all
/// members is positive. Returns the limit shape's eigenvalues `eig(E) / n`.
pub fn canonicalize(y: &mut [Mat<f64>], scaled_evals: &[&[f64]]) -> Result<Vec<f64>, NetworkError> {
    let n = y.len();
    let Some(first) = y.first() else { return Ok(Vec::new()) };
    let (k, m) = (first.nrows(), first.ncols());
    let mut e = Mat::<f64>::zeros(m, m);
    for (yi, lam) in y.iter().zip(scaled_evals) {
        if lam.len() < k {
            return Err(NetworkError::Shape { what: format!("{} eigenvalues for a basis of size {k}", lam.len()) });
        }
        let ly = Mat::from_fn(k, m, |p, c| lam[p] * yi[(p, c)]);
        e += mul_tn(yi.as_ref(), ly.as_ref());
    }
    let (values, u) = sym_eigen(e.as_ref())?;
    for yi in y.iter_mut() {
        *yi = mul(yi.as_ref(), u.as_ref());
    }
    for c in 0..m {
        let mut best = 0.0f64;
        for yi in y.iter() {
            for p in 0..k {
                let v = yi[(p, c)];
                if v.abs() > best.abs() * (1.0 + 1e-12) {
                    best = v;
                }
            }
        }
        if best < 0.0 {
            for yi in y.iter_mut() {
                for p in 0..k {
                    yi[(p, c)] = -yi[(p, c)];
                }
            }
        }
    }
    Ok(values.iter().map(|v| v / n as f64).collect())
}

/// Relative residual `‖C_e Y_b − Y_a‖_F / ‖Y_a‖_F` of every edge.
pub fn edge_residuals(edges: &[(usize, usize)], fmaps: &[Mat<f64>], y: &[Mat<f64>]) -> Vec<f64> {
    edges
        .iter()
        .zip(fmaps)
        .map(|(&(a, b), c)| {
            let diff = mul(c.as_ref(), y[b].as_ref()) - &y[a];
            frob(diff.as_ref()) / frob(y[a].as_ref()).max(f64::MIN_POSITIVE)
        })
        .collect()
}
