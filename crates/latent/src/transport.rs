//! Transport between two shape modules (paper §3.3, §3.6).

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use modlat_deembed::{DeembedReport, Deembedder, Deembedding, deembed};
use modlat_observe::{Observer, Progress, Silent};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::cache::intersect;
use crate::operator::{joint_independent_columns, matvec, pseudo_inverse};
use crate::{LatentError, ShapeModule};

/// Default relative tolerance of rank completion (see [`joint_independent_columns`]).
pub const DEFAULT_RANK_TOL: f64 = 1e-10;

/// Which transport formula.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum TransportMode {
    /// `z̃ = X e(f)` with the pair map `X = Ẽ_S E_S⁺` (paper eq. 5), formed at set-up (O(N³) per pair).
    #[default]
    Plain,
    /// §3.6: `z̃ = Ã_S (Θ̃_S W Θ_S⁻¹) (A_S⁺ e(f))`. Each module precomputes `A`, `A⁺`
    /// and its own rank completion `K` with `A_K⁺`; the pair keeps `K_src ∩ K_dst`
    /// (at the default rank tolerance), so the set-up is a diagonal (O(N)) unless
    /// the target drops a descriptor the source keeps (then `A_S⁺` is formed).
    Efficient,
}

/// Options of [`Transporter::new`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TransportOptions {
    /// Plain or efficient formula.
    pub mode: TransportMode,
    /// Rank-completion tolerance (`None`: [`DEFAULT_RANK_TOL`]).
    pub rank_tol: Option<f64>,
    /// Optional per-descriptor weights W (length N, efficient mode only).
    pub weights: Option<Vec<f64>>,
}

/// One transported function.
#[derive(Debug, Clone, PartialEq)]
pub struct Transported {
    /// The function on the target shape (length |Ṽ|).
    pub values: Vec<f64>,
    /// Its reduced coordinates on the target.
    pub coords: Vec<f64>,
    /// What the de-embedding did.
    pub report: DeembedReport,
}

/// Which `A⁺` of the source the efficient map applies (rows = the kept descriptors).
#[derive(Debug)]
enum SourcePinv {
    /// Every descriptor kept: the operator's `A⁺`.
    Operator,
    /// The source's own independent set kept: its cached `A_K⁺`.
    Independent,
    /// Any other kept set: formed for this pair.
    Owned(Mat<f64>),
}

#[derive(Debug)]
enum Map {
    Plain(Mat<f64>),
    /// `ratio[k] = θ̃ w / θ` of kept descriptor k; the target's `A` comes from its cache.
    Efficient {
        pinv: SourcePinv,
        ratio: Vec<f64>,
    },
}

/// A ready-to-use transport from one module to another: rank completion done,
/// the pair map (plain) or diagonal (efficient) formed.
#[derive(Debug)]
pub struct Transporter<'a> {
    src: &'a ShapeModule,
    dst: &'a ShapeModule,
    kept: Vec<usize>,
    dropped: Vec<usize>,
    map: Map,
}

fn restrict_cols(m: MatRef<'_, f64>, cols: &[usize]) -> Mat<f64> {
    Mat::from_fn(m.nrows(), cols.len(), |i, j| m[(i, cols[j])])
}

impl<'a> Transporter<'a> {
    /// Prepares transport `src → dst`. Both modules must share the descriptor
    /// spec and N. Rank completion keeps the descriptors independent in both
    /// `E` and `Ẽ` ([`Transporter::dropped`] says which were dropped).
    pub fn new(src: &'a ShapeModule, dst: &'a ShapeModule, options: &TransportOptions) -> Result<Self, LatentError> {
        if src.spec != dst.spec {
            return Err(LatentError::SpecMismatch { left: src.spec.clone(), right: dst.spec.clone() });
        }
        let n = src.n_descriptors();
        if n != dst.n_descriptors() {
            return Err(LatentError::DescriptorCountMismatch { left: n, right: dst.n_descriptors() });
        }
        let tol = options.rank_tol.unwrap_or(DEFAULT_RANK_TOL);
        let (e, et) = (src.embedding.matrix(), dst.embedding.matrix());
        // If both matrices are well conditioned (σ_min > tol · σ_max), every
        // column is independent in both: nothing to drop, skip the O(N² D) pass.
        let well_conditioned = |m: &ShapeModule| {
            let s = m.operator.singular_values();
            s.len() == m.n_descriptors() && s.last().copied().unwrap_or(0.0) > tol * s.first().copied().unwrap_or(0.0)
        };
        let per_module = options.mode == TransportMode::Efficient && tol == DEFAULT_RANK_TOL;
        let (kept, dropped) = if per_module {
            // Each module's own rank completion, done once at build (see `TransportCache`).
            let kept = intersect(&src.cache.independent, &dst.cache.independent);
            let dropped = (0..n).filter(|j| kept.binary_search(j).is_err()).collect();
            (kept, dropped)
        } else if well_conditioned(src) && well_conditioned(dst) {
            ((0..n).collect(), Vec::new())
        } else {
            joint_independent_columns(e, et, tol)
        };
        if kept.is_empty() {
            return Err(LatentError::NothingKept { tolerance: tol });
        }
        let cutoff = src.operator.rel_cutoff();
        let full = dropped.is_empty();
        let map = match options.mode {
            TransportMode::Plain => {
                let (e_pinv_owned, et_s);
                let (e_pinv, et_ref) = if full {
                    (src.operator.pinv(), et)
                } else {
                    e_pinv_owned = pseudo_inverse(restrict_cols(e, &kept).as_ref(), cutoff, "restricted E")?.0;
                    et_s = restrict_cols(et, &kept);
                    (e_pinv_owned.as_ref(), et_s.as_ref())
                };
                let mut x = Mat::<f64>::zeros(et.nrows(), e.nrows());
                matmul(x.as_mut(), Accum::Replace, et_ref, e_pinv, 1.0, Par::Seq);
                Map::Plain(x)
            }
            TransportMode::Efficient => {
                if let Some(w) = &options.weights
                    && w.len() != n
                {
                    return Err(LatentError::ShapeMismatch {
                        what: "transport weights".into(),
                        expected: n,
                        found: w.len(),
                    });
                }
                let (th, tht) = (src.operator.theta(), dst.operator.theta());
                let ratio: Vec<f64> =
                    kept.iter().map(|&j| tht[j] * options.weights.as_ref().map_or(1.0, |w| w[j]) / th[j]).collect();
                let pinv = if full {
                    SourcePinv::Operator
                } else if kept == src.cache.independent {
                    SourcePinv::Independent
                } else {
                    let a = &src.cache.a;
                    let ak = Mat::from_fn(a.nrows(), kept.len(), |i, k| a[(i, kept[k])]);
                    SourcePinv::Owned(pseudo_inverse(ak.as_ref(), cutoff, "restricted A")?.0)
                };
                Map::Efficient { pinv, ratio }
            }
        };
        Ok(Self { src, dst, kept, dropped, map })
    }

    /// The source module.
    pub fn source(&self) -> &ShapeModule {
        self.src
    }

    /// The target module.
    pub fn target(&self) -> &ShapeModule {
        self.dst
    }

    /// Training descriptors kept by rank completion (ascending).
    pub fn kept(&self) -> &[usize] {
        &self.kept
    }

    /// Training descriptors dropped by rank completion (ascending).
    pub fn dropped(&self) -> &[usize] {
        &self.dropped
    }

    /// `z̃`: the target-side embedding vector of a source function `f` (length |V|).
    pub fn target_embedding(&self, f: &[f64]) -> Result<Vec<f64>, LatentError> {
        let z = self.src.embed(f)?;
        Ok(self.map_embedding(&z))
    }

    /// `z̃` from the source-side embedding vector `z = e(f)` (length N).
    fn map_embedding(&self, z: &[f64]) -> Vec<f64> {
        match &self.map {
            Map::Plain(x) => matvec(x.as_ref(), z),
            Map::Efficient { pinv, ratio } => {
                let y = match pinv {
                    SourcePinv::Operator => matvec(self.src.operator.a_pinv(), z),
                    SourcePinv::Independent => match &self.src.cache.a_pinv_independent {
                        Some(p) => matvec(p.as_ref(), z),
                        None => matvec(self.src.operator.a_pinv(), z),
                    },
                    SourcePinv::Owned(p) => matvec(p.as_ref(), z),
                };
                // z̃ = Ã (Θ̃ W Θ⁻¹ y) with zeros at the dropped descriptors.
                let mut scaled = vec![0.0; self.dst.cache.a.ncols()];
                for ((&j, v), r) in self.kept.iter().zip(&y).zip(ratio) {
                    scaled[j] = v * r;
                }
                matvec(self.dst.cache.a.as_ref(), &scaled)
            }
        }
    }

    /// Transports one function `f` (length |V|) and decodes it on the target.
    pub fn transport(&self, f: &[f64], solver: &dyn Deembedder) -> Result<Transported, LatentError> {
        let zt = self.target_embedding(f)?;
        let (values, d) = self.dst.deembed_decode(&zt, solver)?;
        Ok(Transported { values, coords: d.coords, report: d.report })
    }

    /// Transports every column of `functions` (|V| × m) → |Ṽ| × m and one
    /// report per function. The dictionary encode (r × |V| by |V| × m) and
    /// decode are one matrix product each; the embedding, map and
    /// de-embedding run per function in parallel (rayon over functions).
    /// Equal to [`Transporter::transport`] per column up to rounding.
    pub fn transport_batch(
        &self,
        functions: MatRef<'_, f64>,
        solver: &dyn Deembedder,
    ) -> Result<(Mat<f64>, Vec<DeembedReport>), LatentError> {
        self.transport_batch_observed(functions, solver, &Silent)
    }

    /// [`Transporter::transport_batch`], reporting each de-embedded function
    /// to `observer` (`task: "transport"`, `total`: the number of functions).
    pub fn transport_batch_observed(
        &self,
        functions: MatRef<'_, f64>,
        solver: &dyn Deembedder,
        observer: &dyn Observer,
    ) -> Result<(Mat<f64>, Vec<DeembedReport>), LatentError> {
        if functions.nrows() != self.src.n_vertices() {
            return Err(LatentError::ShapeMismatch {
                what: "functions to transport (rows = source vertices)".into(),
                expected: self.src.n_vertices(),
                found: functions.nrows(),
            });
        }
        let coords = self.src.dictionary.encode_mat(functions)?;
        let (done, total) = (AtomicU64::new(0), coords.ncols() as u64);
        let results: Vec<Deembedding> = (0..coords.ncols())
            .into_par_iter()
            .map(|j| -> Result<Deembedding, LatentError> {
                let z = self.src.embedding.embed(coords.col_as_slice(j))?;
                let d = deembed(self.dst.embedding.as_ref(), solver, &self.map_embedding(&z))?;
                let done = done.fetch_add(1, Ordering::Relaxed) + 1;
                observer.progress(&Progress { task: "transport", done, total: Some(total), detail: "" });
                Ok(d)
            })
            .collect::<Result<_, _>>()?;
        let mut target_coords = Mat::<f64>::zeros(self.dst.dictionary.rank(), results.len());
        let mut reports = Vec::with_capacity(results.len());
        for (j, d) in results.into_iter().enumerate() {
            target_coords.col_as_slice_mut(j).copy_from_slice(&d.coords);
            reports.push(d.report);
        }
        Ok((self.dst.dictionary.decode_mat(target_coords.as_ref(), Par::Seq)?, reports))
    }
}

/// Result of [`cycle_consistency`].
#[derive(Debug, Clone, PartialEq)]
pub struct CycleReport {
    /// The functions after the walk, on the last shape (|V_last| × m).
    pub walked: Mat<f64>,
    /// Direct transport first → last (|V_last| × m).
    pub direct: Mat<f64>,
    /// `‖walked_j − direct_j‖ / ‖direct_j‖` per function.
    pub deviation: Vec<f64>,
}

impl CycleReport {
    /// Largest relative deviation.
    pub fn max_deviation(&self) -> f64 {
        self.deviation.iter().copied().fold(0.0, f64::max)
    }
}

/// Transports `functions` (on `modules[walk[0]]`) along the walk of shapes
/// `walk` (indices into `modules`, at least 2) and compares with the direct
/// transport `walk[0] → walk[last]` (appendix A: with `e∘d = Id` they agree;
/// a closed walk compares with the self-transport `d∘e`).
pub fn cycle_consistency(
    modules: &[&ShapeModule],
    walk: &[usize],
    functions: MatRef<'_, f64>,
    solver: &dyn Deembedder,
    options: &TransportOptions,
) -> Result<CycleReport, LatentError> {
    if walk.len() < 2 {
        return Err(LatentError::ShapeMismatch { what: "walk length".into(), expected: 2, found: walk.len() });
    }
    let get = |i: usize| {
        modules.get(i).copied().ok_or_else(|| LatentError::Collection {
            what: format!("walk visits shape {i}, only {} given", modules.len()),
        })
    };
    let mut current = functions.to_owned();
    for pair in walk.windows(2) {
        let t = Transporter::new(get(pair[0])?, get(pair[1])?, options)?;
        current = t.transport_batch(current.as_ref(), solver)?.0;
    }
    let (first, last) = (get(walk[0])?, get(walk[walk.len() - 1])?);
    let direct = Transporter::new(first, last, options)?.transport_batch(functions, solver)?.0;
    let deviation = (0..direct.ncols())
        .map(|j| {
            let (w, d) = (current.col_as_slice(j), direct.col_as_slice(j));
            let num: f64 = w.iter().zip(d).map(|(a, b)| (a - b) * (a - b)).sum();
            let den: f64 = d.iter().map(|v| v * v).sum();
            if den > 0.0 { (num / den).sqrt() } else { num.sqrt() }
        })
        .collect();
    Ok(CycleReport { walked: current, direct, deviation })
}
