//! One new member added with every other member's basis held fixed.
//!
//! The new shape `a` has point maps `π_j : a → b_j` to a few members
//! ([`crate::choose_neighbours`]). With the `Y_b` fixed, the joint objective
//! `Σ_j w_j ‖C_j Y_{b_j} − Y_a‖²` is minimised by the weighted mean of the
//! edges' estimates `X_j = C_j Y_{b_j}` (each edge's map carries the
//! member's latent functions onto `a`). A failed map gives an estimate far
//! from the others, so the mean is robust: the geometric median of the
//! estimates (Weiszfeld), then weights `exp(−(r_j/σ)²/2)` of each estimate's
//! distance to it (σ = the median distance, at least 0.05), a weighted mean,
//! and `reweight` more rounds around that mean. The same spectral
//! upsampling as the joint solve then runs on the new member alone: at
//! each size its maps to the neighbours are nearest neighbours between
//! `Φ_a Y_a` (at its samples) and the members' `Φ_b Y_b`, refitted at the
//! next size; the members' bases are their fixed `K × m` bases truncated to
//! `k × ⌊αk⌋`, which the canonical ordering of latent columns (smoothest
//! first) makes the smooth part of the same functions.
//!
//! Cost: O(s) pairwise maps (computed by the caller), then per level s
//! nearest-neighbour searches and s small fits: independent of n.

use faer::{Mat, MatRef};
use rayon::prelude::*;

use crate::linalg::{corner, frob, mul, select_rows};
use crate::sync::check_members;
use crate::weights::median;
use crate::{MemberShape, NetworkError, NetworkOptions, fmap_of_point_map, fmap_of_samples};

/// A member whose basis stays fixed during an add.
#[derive(Debug, Clone, Copy)]
pub struct Fixed<'a> {
    /// Its spectral data.
    pub shape: &'a MemberShape,
    /// Its latent basis (K × m).
    pub basis: MatRef<'a, f64>,
}

/// A map from the new member to one fixed member.
#[derive(Debug, Clone, PartialEq)]
pub struct AddEdge {
    /// Index into the fixed members.
    pub to: usize,
    /// One vertex of that member per vertex of the new one.
    pub map: Vec<usize>,
}

/// The result of [`add`].
#[derive(Debug, Clone)]
pub struct AddResult {
    /// The new member's basis (K × m).
    pub basis: Mat<f64>,
    /// Per edge, its weight at the first size (the vote on the input maps).
    pub input_weights: Vec<f64>,
    /// Per edge, its distance to the consensus at the first size.
    pub input_residuals: Vec<f64>,
    /// Per edge, its weight at the last size.
    pub weights: Vec<f64>,
    /// Per edge, `‖C_j Y_b − Y_a‖ / ‖Y_a‖` at the last size.
    pub residuals: Vec<f64>,
    /// Edges whose first-size weight is at least ½ (those that agree).
    pub agreeing: usize,
    /// Seconds of the solve (without the pairwise maps).
    pub seconds: f64,
}

/// Smallest σ of an add's vote.
const MIN_VOTE_SCALE: f64 = 0.05;

/// The robust consensus of estimates (module docs): the weighted mean,
/// the weights and each estimate's relative distance to it.
fn consensus(estimates: &[Mat<f64>], rounds: usize) -> (Mat<f64>, Vec<f64>, Vec<f64>) {
    let s = estimates.len();
    let (r, c) = (estimates[0].nrows(), estimates[0].ncols());
    let mean_of = |w: &[f64]| -> Mat<f64> {
        let total: f64 = w.iter().sum::<f64>().max(f64::MIN_POSITIVE);
        let mut m = Mat::<f64>::zeros(r, c);
        for (x, &wi) in estimates.iter().zip(w) {
            m += x * (wi / total);
        }
        m
    };
    // Weiszfeld's iteration for the geometric median, from the mean.
    let mut g = mean_of(&vec![1.0; s]);
    for _ in 0..20 {
        let inv: Vec<f64> = estimates.iter().map(|x| 1.0 / frob((x - &g).as_ref()).max(1e-12)).collect();
        g = mean_of(&inv);
    }
    let scale = frob(g.as_ref()).max(f64::MIN_POSITIVE);
    let distances =
        |centre: &Mat<f64>| -> Vec<f64> { estimates.iter().map(|x| frob((x - centre).as_ref()) / scale).collect() };
    let kernel = |d: &[f64]| -> Vec<f64> {
        let sigma = median(d).unwrap_or(1.0).max(MIN_VOTE_SCALE);
        d.iter().map(|v| (-(v / sigma).powi(2) / 2.0).exp()).collect()
    };
    let mut d = distances(&g);
    let mut w = kernel(&d);
    let mut y = mean_of(&w);
    for _ in 0..rounds {
        d = distances(&y);
        w = kernel(&d);
        y = mean_of(&w);
    }
    (y, w, d)
}

/// Adds a member with the others fixed (module docs).
pub fn add(
    new: &MemberShape,
    fixed: &[Fixed<'_>],
    edges: &[AddEdge],
    options: &NetworkOptions,
) -> Result<AddResult, NetworkError> {
    let t0 = std::time::Instant::now();
    let shapes: Vec<&MemberShape> = std::iter::once(new).chain(fixed.iter().map(|f| f.shape)).collect();
    check_members(&shapes, options)?;
    let (k_end, m_end) = (options.k_end, options.latent_columns());
    for (i, f) in fixed.iter().enumerate() {
        if f.basis.nrows() != k_end || f.basis.ncols() != m_end {
            return Err(NetworkError::Shape {
                what: format!(
                    "fixed member {i} has a {} x {} basis, the options make {k_end} x {m_end}",
                    f.basis.nrows(),
                    f.basis.ncols()
                ),
            });
        }
    }
    if edges.is_empty() {
        if !fixed.is_empty() {
            return Err(NetworkError::Shape { what: "a new member of a non-empty collection needs maps to it".into() });
        }
        // The first member: its latent space is its own spectral basis.
        let basis = Mat::from_fn(k_end, m_end, |i, j| if i == j { 1.0 } else { 0.0 });
        return Ok(AddResult {
            basis,
            input_weights: Vec::new(),
            input_residuals: Vec::new(),
            weights: Vec::new(),
            residuals: Vec::new(),
            agreeing: 0,
            seconds: t0.elapsed().as_secs_f64(),
        });
    }
    for e in edges {
        if e.to >= fixed.len() {
            return Err(NetworkError::BadEdge {
                from: usize::MAX,
                to: e.to,
                why: format!("{} fixed members", fixed.len()),
            });
        }
    }
    let levels = options.levels();
    let samples = new.samples(options.samples);
    let mut fmaps: Vec<Mat<f64>> = edges
        .par_iter()
        .map(|e| fmap_of_point_map(new, fixed[e.to].shape, &e.map, levels[0]))
        .collect::<Result<_, _>>()?;
    let mut first: Option<(Vec<f64>, Vec<f64>)> = None;
    for (li, &k) in levels.iter().enumerate() {
        let m = options.latent_size(k);
        let truncated: Vec<Mat<f64>> = edges.iter().map(|e| corner(fixed[e.to].basis, k, m)).collect();
        let estimates: Vec<Mat<f64>> =
            fmaps.iter().zip(&truncated).map(|(c, yb)| mul(c.as_ref(), yb.as_ref())).collect();
        let (y, w, d) = consensus(&estimates, options.reweight);
        if first.is_none() {
            first = Some((w.clone(), d.clone()));
        }
        let Some(&k_next) = levels.get(li + 1) else {
            let (input_weights, input_residuals) = first.unwrap_or_default();
            let agreeing = input_weights.iter().filter(|&&v| v >= 0.5).count();
            let residuals =
                estimates.iter().map(|x| frob((x - &y).as_ref()) / frob(y.as_ref()).max(f64::MIN_POSITIVE)).collect();
            return Ok(AddResult {
                basis: y,
                input_weights,
                input_residuals,
                weights: w,
                residuals,
                agreeing,
                seconds: t0.elapsed().as_secs_f64(),
            });
        };
        let queries = mul(select_rows(new.basis(k), &samples, k).as_ref(), y.as_ref());
        fmaps = edges
            .par_iter()
            .zip(&truncated)
            .map(|(e, yb)| {
                let target = fixed[e.to].shape;
                let points = mul(target.basis(k), yb.as_ref());
                let images = modlat_fmap::nearest_rows(queries.as_ref(), points.as_ref())?;
                fmap_of_samples(new, target, &samples, &images, k_next)
            })
            .collect::<Result<_, NetworkError>>()?;
    }
    Err(NetworkError::Shape { what: "an empty schedule".into() })
}
