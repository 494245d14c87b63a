//! The smooth-shells alignment of one hypothesis (Eisenberger, Lähner & Cremers 2020):
//! coarse to fine over shell sizes `k`, the source's shell is deformed onto the target's
//! in the product space of extrinsic coordinates, normals and spectral coordinates.
//!
//! At shell size `k` (weights `w`, `kk` of them, see [`crate::shell`]):
//!
//! * the morphed source `X̂ = S_k(R x + t) + Φ_{:k} τ` (τ: k × 3 deformation coefficients in
//!   the source's own eigenfunctions) and the target shell `Ŷ = S_k(y)`;
//! * product embeddings `[X̂, a n̂, b w ⊙ (Φ C)]` and `[Ŷ, a n_Y, b w ⊙ Φ_Y]`, with `n` the
//!   vertex normals of the shells (`a = normal weight · rms(Ŷ)`, only for `k > 10`), `C` the
//!   current functional map (`Φ_X C ≈ Π Φ_Y`, orthogonal) and `b = feature weight ·
//!   rms(Ŷ) / rms(Φ_Y)`;
//! * nearest neighbours in both directions between the sampled vertices of the two shapes;
//! * τ by least squares on both directions' matches, `Σ |X̂(i) − Ŷ(π i)|²`, with the
//!   penalty `μ s Σ_j (λ_j / λ_1) |τ_j|²` (`s` the mean diagonal of the normal matrix), so
//!   that the deformation stays smooth;
//! * `C` by least squares `Φ_X(P) C ≈ Φ_Y(Q)` on the same matches, projected onto the
//!   orthogonal matrices (the paper's area preservation), unless it is held fixed (the
//!   intrinsic hypotheses hold their map's `C` up to `k = 20`).
//!
//! The objective of a layer is the mean distance of the matches in the extrinsic part of the
//! embedding (coordinates and normals), both directions, relative to `rms(Ŷ)`: how well the
//! deformed source fits the target. The paper's MCMC search over initial deformations is
//! replaced by a deterministic set of hypotheses ([`crate::Hypothesis`]) compared by this
//! objective.

use faer::Mat;
use modlat_fmap::nearest_rows;

use crate::linalg::{mul, nearest_orthogonal, rows, solve_spd, tmul};
use crate::shell::{Side, shell_weights, vertex_normals};
use crate::{Hypothesis, MatchError, MatchOptions};

/// The state of one hypothesis along the layers.
#[derive(Debug, Clone)]
pub(crate) struct Alignment {
    /// Deformation coefficients (k × 3) in the source's eigenfunctions.
    pub tau: Mat<f64>,
    /// The functional map (`Φ_X C ≈ Π Φ_Y`), once there is one.
    pub c: Option<Mat<f64>>,
    /// `C` stays fixed while `k ≤ FIXED_UNTIL`.
    pub fixed_c: bool,
    /// The objective of every layer run so far, in order.
    pub trace: Vec<f64>,
    /// The target vertex matched to every source sample on the last layer run.
    pub matches: Vec<usize>,
}

/// Up to this shell size a hypothesis's own functional map is kept.
pub(crate) const FIXED_UNTIL: usize = 20;

impl Alignment {
    pub fn start(h: &Hypothesis) -> Self {
        Alignment {
            tau: Mat::zeros(0, 3),
            c: h.c.clone(),
            fixed_c: h.c.is_some(),
            trace: Vec::new(),
            matches: Vec::new(),
        }
    }

    /// The objective of the last layer (infinite before any).
    pub fn objective(&self) -> f64 {
        self.trace.last().copied().unwrap_or(f64::INFINITY)
    }
}

/// Embeddings of one layer (module docs), computed for chosen rows.
struct Layer<'s> {
    morph: Mat<f64>,
    shell_x: Mat<f64>,
    shell_y: Mat<f64>,
    normals_x: Mat<f64>,
    normals_y: Mat<f64>,
    normal_weight: f64,
    feature_weight: f64,
    weights: Vec<f64>,
    features: usize,
    c: Option<&'s Mat<f64>>,
    scale: f64,
}

impl Layer<'_> {
    fn source(&self, src: &Side, idx: &[usize]) -> Mat<f64> {
        let dims = 6 + self.features;
        let spectral = self.c.map(|c| {
            let kc = c.nrows().min(self.weights.len());
            mul(rows(src.phi.subcols(0, kc), idx).as_ref(), c.as_ref().submatrix(0, 0, kc, self.features))
        });
        Mat::from_fn(idx.len(), dims, |p, d| {
            let i = idx[p];
            match d {
                0..3 => self.morph[(i, d)],
                3..6 => self.normal_weight * self.normals_x[(i, d - 3)],
                _ => self.feature_weight * self.weights[d - 6] * spectral.as_ref().map_or(0.0, |f| f[(p, d - 6)]),
            }
        })
    }

    fn target(&self, dst: &Side, idx: &[usize]) -> Mat<f64> {
        let dims = 6 + self.features;
        Mat::from_fn(idx.len(), dims, |p, d| {
            let j = idx[p];
            match d {
                0..3 => self.shell_y[(j, d)],
                3..6 => self.normal_weight * self.normals_y[(j, d - 3)],
                _ => self.feature_weight * self.weights[d - 6] * dst.phi[(j, d - 6)],
            }
        })
    }
}

fn rms(m: faer::MatRef<'_, f64>) -> f64 {
    m.norm_l2() / (m.nrows() as f64).sqrt()
}

fn layer<'s>(src: &Side, dst: &Side, h: &Hypothesis, a: &'s Alignment, k: usize, o: &MatchOptions) -> Layer<'s> {
    let available = src.phi.ncols().min(dst.phi.ncols());
    let weights = shell_weights(k, available);
    let shell_x = src.shell(&weights, &h.rotation, h.shift);
    let shell_y = dst.shell(&weights, &crate::linalg::IDENTITY, [0.0; 3]);
    let kt = a.tau.nrows().min(k);
    let mut morph = shell_x.clone();
    if kt > 0 {
        morph += mul(src.phi.subcols(0, kt), a.tau.as_ref().subrows(0, kt));
    }
    let normals_x = vertex_normals(src.mesh, morph.as_ref());
    let normals_y = vertex_normals(dst.mesh, shell_y.as_ref());
    let scale = rms(shell_y.as_ref()).max(1e-12);
    let normal_weight = if k > 10 { o.normal_weight_at(k) * scale } else { 0.0 };
    let (features, feature_weight) = match &a.c {
        Some(c) => {
            let f = k.min(c.ncols()).min(weights.len());
            let w = if k <= FIXED_UNTIL { o.coarse_feature_weight } else { o.feature_weight };
            (f, w * scale / rms(dst.phi.subcols(0, f)).max(1e-300))
        }
        None => (0, 0.0),
    };
    Layer {
        morph,
        shell_x,
        shell_y,
        normals_x,
        normals_y,
        normal_weight,
        feature_weight,
        weights,
        features,
        c: a.c.as_ref(),
        scale,
    }
}

/// Runs the layers `ks` of one hypothesis on the sampled vertices `samples` (source, target),
/// updating `a`.
pub(crate) fn align(
    src: &Side,
    dst: &Side,
    h: &Hypothesis,
    a: &mut Alignment,
    ks: &[usize],
    samples: (&[usize], &[usize]),
    o: &MatchOptions,
) -> Result<(), MatchError> {
    let (ss, sd) = samples;
    for &k in ks {
        let l = layer(src, dst, h, a, k, o);
        let (es, ed) = (l.source(src, ss), l.target(dst, sd));
        let fwd = nearest_rows(es.as_ref(), ed.as_ref())?;
        let bwd = nearest_rows(ed.as_ref(), es.as_ref())?;
        let dist = |p: usize, q: usize| (0..6).map(|c| (es[(p, c)] - ed[(q, c)]).powi(2)).sum::<f64>().sqrt();
        let there = (0..ss.len()).map(|p| dist(p, fwd[p])).sum::<f64>() / ss.len() as f64;
        let back = (0..sd.len()).map(|q| dist(bwd[q], q)).sum::<f64>() / sd.len() as f64;
        let objective = 0.5 * (there + back) / l.scale;
        // Both directions' matches as (source vertex, target vertex) pairs.
        let ps: Vec<usize> = ss.iter().copied().chain(bwd.iter().map(|&p| ss[p])).collect();
        let pd: Vec<usize> = fwd.iter().map(|&q| sd[q]).chain(sd.iter().copied()).collect();
        // One gather and one Gram matrix of the source's basis at the matched rows serve
        // both least-squares fits: the deformation's (first k columns) and, when `C` is
        // fitted, the functional map's (first kk).
        let kk = l.weights.len();
        let fit_c = !(a.fixed_c && k <= FIXED_UNTIL);
        let width = if fit_c { kk.max(k) } else { k };
        let pa = rows(src.phi.subcols(0, width), &ps);
        let gram = tmul(pa.as_ref(), pa.as_ref());
        let tau = deformation(src, &l, pa.subcols(0, k), gram.submatrix(0, 0, k, k), &ps, &pd, o.smoothness)?;
        let c = if fit_c {
            let pb = rows(dst.phi.subcols(0, kk), &pd);
            let g = gram.submatrix(0, 0, kk, kk).to_owned();
            let c = solve_spd(&g, &tmul(pa.subcols(0, kk), pb.as_ref()), "the functional map")?;
            Some(nearest_orthogonal(&c)?)
        } else {
            a.c.clone()
        };
        drop(l);
        a.tau = tau;
        a.c = c;
        a.trace.push(objective);
        a.matches = fwd.iter().map(|&q| sd[q]).collect();
    }
    Ok(())
}

/// τ (k × 3) of the module docs, from the source's first `k` basis functions at the matched
/// rows (`phi`, rows `ps`) and their Gram matrix.
fn deformation(
    src: &Side,
    l: &Layer,
    phi: faer::MatRef<'_, f64>,
    gram: faer::MatRef<'_, f64>,
    ps: &[usize],
    pd: &[usize],
    mu: f64,
) -> Result<Mat<f64>, MatchError> {
    let k = phi.ncols();
    let mut g = gram.to_owned();
    if mu > 0.0 && k > 1 {
        // λ₁, the first non-zero eigenvalue (zero ones come out at rounding level, either sign).
        let max = src.evals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let l1 = src.evals.iter().copied().find(|&v| v > 1e-8 * max).unwrap_or(1.0);
        let s = (0..k).map(|j| g[(j, j)]).sum::<f64>() / k as f64;
        for j in 0..k {
            g[(j, j)] += mu * s * src.evals[j].max(0.0) / l1;
        }
    }
    let resid = Mat::from_fn(ps.len(), 3, |p, c| l.shell_y[(pd[p], c)] - l.shell_x[(ps[p], c)]);
    solve_spd(&g, &tmul(phi, resid.as_ref()), "the deformation")
}

/// The point map of the alignment at shell size `k`: every source vertex to its nearest
/// target vertex in the product embedding.
pub(crate) fn final_map(
    src: &Side,
    dst: &Side,
    h: &Hypothesis,
    a: &Alignment,
    k: usize,
    o: &MatchOptions,
) -> Result<Vec<usize>, MatchError> {
    let l = layer(src, dst, h, a, k, o);
    let all_s: Vec<usize> = (0..src.n()).collect();
    let all_d: Vec<usize> = (0..dst.n()).collect();
    Ok(nearest_rows(l.source(src, &all_s).as_ref(), l.target(dst, &all_d).as_ref())?)
}
