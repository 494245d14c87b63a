//! The joint solve of a whole map graph: Consistent ZoomOut (Huang, Ren,
//! Wonka & Ovsjanikov, SGP 2020) on the latent basis of [`crate::latent`].
//!
//! 1. The edges' point maps become functional maps at the first size
//!    `k_start` ([`crate::fmap_of_point_map`]); their 3-cycles give the first
//!    weights ([`crate::cycle_weights`]).
//! 2. At every size k of the schedule: the latent basis (m = ⌊αk⌋ columns)
//!    of the weighted block matrix; then `reweight` rounds of residual
//!    weights and a new solve (a map the rest of the graph disagrees with
//!    loses its weight); then the canonical rotation ([`crate::canonicalize`]).
//! 3. Spectral upsampling: every edge's point map is recomputed as nearest
//!    neighbours between the members' latent embeddings `Φ_a Y_a` (at the
//!    samples of `a`) and `Φ_b Y_b` (all of `b`), and refitted as a
//!    functional map at the next size; its cycles give the next weights.
//!
//! The result holds each member's basis at `k_end` (K × m).

use faer::Mat;
use rayon::prelude::*;

use crate::latent::{canonicalize, edge_residuals, latent_basis};
use crate::linalg::{mul, select_rows};
use crate::weights::{attach, cycle_weights, residual_weights};
use crate::{MemberShape, NetworkError, NetworkOptions, fmap_of_point_map, fmap_of_samples};

/// A given map of the graph: for every vertex of member `from`, a vertex of member `to`.
#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    /// The member the map goes from.
    pub from: usize,
    /// The member it goes to.
    pub to: usize,
    /// One vertex of `to` per vertex of `from`.
    pub map: Vec<usize>,
}

/// The result of [`sync`].
#[derive(Debug, Clone)]
pub struct Synced {
    /// Every member's latent basis at `k_end` (K × m, m = ⌊α K⌋).
    pub bases: Vec<Mat<f64>>,
    /// The limit shape's eigenvalues (dimensionless, `λ · area`), m.
    pub limit_eigenvalues: Vec<f64>,
    /// Per edge, its weight in the last solve.
    pub weights: Vec<f64>,
    /// Per edge, its residual `‖C_e Y_b − Y_a‖ / ‖Y_a‖` in the last solve.
    pub residuals: Vec<f64>,
    /// Per edge, its weight in the first solve (the input maps' consistency).
    pub input_weights: Vec<f64>,
    /// Per edge, its residual against the first canonical basis (the input maps at `k_start`).
    pub input_residuals: Vec<f64>,
    /// Per member, `‖Y_i‖²_F / m` of its last basis: about 1 for every member
    /// of a solve that ties them all to one latent space (`Σ Y_iᵀY_i = n I`);
    /// a member far below 1 is barely in the common latent functions (its
    /// part of the graph decoupled from the rest).
    pub balance: Vec<f64>,
    /// Seconds of the solve.
    pub seconds: f64,
}

pub(crate) fn check_members(members: &[&MemberShape], options: &NetworkOptions) -> Result<(), NetworkError> {
    options.check()?;
    for (i, m) in members.iter().enumerate() {
        if m.n_eigen() < options.k_end {
            return Err(NetworkError::Shape {
                what: format!("member {i} has {} eigenpairs, the bases need k_end = {}", m.n_eigen(), options.k_end),
            });
        }
    }
    Ok(())
}

pub(crate) fn scaled_evals(m: &MemberShape) -> Vec<f64> {
    let area = m.area();
    m.evals.iter().map(|l| l * area).collect()
}

/// The latent embedding `Φ[:, :k] Y` of a member (|V| × m).
pub fn embedding(member: &MemberShape, basis: faer::MatRef<'_, f64>) -> Mat<f64> {
    mul(member.basis(basis.nrows()), basis)
}

/// Solves the whole graph jointly (module docs).
pub fn sync(members: &[&MemberShape], edges: &[Edge], options: &NetworkOptions) -> Result<Synced, NetworkError> {
    let t0 = std::time::Instant::now();
    check_members(members, options)?;
    let n = members.len();
    for e in edges {
        if e.from >= n || e.to >= n || e.from == e.to {
            return Err(NetworkError::BadEdge { from: e.from, to: e.to, why: format!("members are 0..{n}, distinct") });
        }
    }
    let pairs: Vec<(usize, usize)> = edges.iter().map(|e| (e.from, e.to)).collect();
    let levels = options.levels();
    let k0 = levels[0];
    let mut fmaps: Vec<Mat<f64>> = edges
        .par_iter()
        .map(|e| fmap_of_point_map(members[e.from], members[e.to], &e.map, k0))
        .collect::<Result<_, _>>()?;
    let (_, mut weights) = cycle_weights(n, &pairs, &fmaps);
    let input_weights = weights.clone();
    attach(n, &pairs, &mut weights);
    let samples: Vec<Vec<usize>> = members.par_iter().map(|m| m.samples(options.samples)).collect();
    let scaled: Vec<Vec<f64>> = members.iter().map(|m| scaled_evals(m)).collect();
    let scaled_refs: Vec<&[f64]> = scaled.iter().map(Vec::as_slice).collect();
    let mut input_residuals = Vec::new();
    let mut out = None;
    for (li, &k) in levels.iter().enumerate() {
        let m = options.latent_size(k);
        let mut y = latent_basis(n, k, m, &pairs, &fmaps, &weights)?;
        for _ in 0..options.reweight {
            let r = edge_residuals(&pairs, &fmaps, &y);
            weights = residual_weights(&r);
            attach(n, &pairs, &mut weights);
            y = latent_basis(n, k, m, &pairs, &fmaps, &weights)?;
        }
        let limit = canonicalize(&mut y, &scaled_refs)?;
        let residuals = edge_residuals(&pairs, &fmaps, &y);
        if li == 0 {
            input_residuals = residuals.clone();
        }
        let Some(&k_next) = levels.get(li + 1) else {
            out = Some((y, limit, residuals));
            break;
        };
        // Spectral upsampling: maps from the embeddings at size k, fitted at k_next.
        let full: Vec<Mat<f64>> = members.par_iter().zip(&y).map(|(mem, yi)| embedding(mem, yi.as_ref())).collect();
        fmaps = edges
            .par_iter()
            .map(|e| {
                let queries = select_rows(full[e.from].as_ref(), &samples[e.from], m);
                let images = modlat_fmap::nearest_rows(queries.as_ref(), full[e.to].as_ref())?;
                fmap_of_samples(members[e.from], members[e.to], &samples[e.from], &images, k_next)
            })
            .collect::<Result<_, NetworkError>>()?;
        weights = cycle_weights(n, &pairs, &fmaps).1;
        attach(n, &pairs, &mut weights);
    }
    let Some((bases, limit_eigenvalues, residuals)) = out else {
        return Err(NetworkError::Shape { what: "an empty schedule".into() });
    };
    let balance = bases.iter().map(|y| crate::linalg::frob(y.as_ref()).powi(2) / y.ncols().max(1) as f64).collect();
    Ok(Synced {
        balance,
        bases,
        limit_eigenvalues,
        weights,
        residuals,
        input_weights,
        input_residuals,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
