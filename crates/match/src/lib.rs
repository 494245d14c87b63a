//! Pairwise shape matching that survives symmetry: several initial hypotheses, each
//! refined by a smooth-shells alignment (Eisenberger, Lähner & Cremers, "Smooth Shells:
//! Multi-Scale Shape Registration with Functional Maps", CVPR 2020) in the product space
//! of extrinsic coordinates, normals and spectral coordinates, the winner chosen by how
//! well the deformed source fits the target, and a confidence for the map.
//!
//! [`match_pair`] runs, for a source and a target (meshes with spectra of at least
//! [`MatchOptions::k_max`] eigenpairs):
//!
//! 1. the hypotheses of [`hypotheses`](crate::Hypothesis): intrinsic functional maps at a
//!    few settings (orientation-aware, so a mirror image loses) and rigid starts (the input
//!    pose and the principal axes);
//! 2. the coarse layers (shells 6 … 20, one per size) of every hypothesis on
//!    [`MatchOptions::coarse_samples`] farthest-point samples of each shape;
//! 3. the [`MatchOptions::refine`] hypotheses of each family (intrinsic, rigid) with the
//!    lowest coarse objective through the fine layers (shell sizes growing from 20 to `k_max` on a quartic schedule, as in the
//!    paper) on [`MatchOptions::fine_samples`] samples;
//!    after the first [`MatchOptions::prune_after`] fine layers, those whose objective is more
//!    than [`MatchOptions::prune_margin`] above the best stop, and so does each whose matches
//!    agree with those of one ahead of it ([`MatchOptions::merge_agreement`]): the two have
//!    found the same alignment;
//! 4. the lowest final objective wins; its point map is every source vertex's nearest target
//!    vertex in the last layer's product embedding.
//!
//! The refinement is written from the paper (its §4–5: shells, product space, the
//! deformation in the source's eigenfunctions, the orthogonal functional map); what
//! differs is stated in `docs/method.md`: a deterministic set of hypotheses instead of the
//! MCMC search, intrinsic starts from orientation-aware functional maps, a spectral
//! smoothness penalty on the deformation instead of ARAP, and shells up to `k_max = 100`
//! instead of 500.
//!
//! The [`MatchReport`] lists every hypothesis with its objectives and gives the
//! [`Confidence`] of the result.

mod confidence;
mod error;
mod hypotheses;
mod linalg;
mod refine;
mod shell;

pub use confidence::{CONFIDENCE_WARNING, Confidence, assess, reversed_fraction};
pub use error::MatchError;
pub use hypotheses::{Hypothesis, IntrinsicVariant};
pub use linalg::{IDENTITY, Rotation};
pub use shell::{farthest_points, shell_weights};

use modlat_laplace::Spectrum;
use modlat_mesh::TriMesh;
use modlat_transfer::PointMap;
use rayon::prelude::*;

use refine::{Alignment, align, final_map};
use shell::Side;

/// Options of [`match_pair`] (module docs; defaults measured in `docs/experiments/fig7.md`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatchOptions {
    /// The last shell size; both spectra need this many eigenpairs (more are used, up to
    /// `k_max + 9`, when present).
    pub k_max: usize,
    /// Fine layers from shell 20 to `k_max`.
    pub fine_layers: usize,
    /// Farthest-point samples per shape on the coarse layers (0: every vertex).
    pub coarse_samples: usize,
    /// Farthest-point samples per shape on the fine layers (0: every vertex).
    pub fine_samples: usize,
    /// Hypotheses of each family (intrinsic, rigid) carried through the fine layers.
    pub refine: usize,
    /// Fine layers every refined hypothesis runs; after them, those whose objective is more
    /// than `prune_margin` above the best (relative) are dropped (`fine_layers` or more:
    /// never).
    pub prune_after: usize,
    /// See `prune_after`.
    pub prune_margin: f64,
    /// After the first `prune_after` fine layers, a hypothesis whose matches agree with those
    /// of one with a lower objective on at least this fraction of the source samples stops
    /// there: the two have found the same alignment (above 1: never).
    pub merge_agreement: f64,
    /// Two matches of a source sample agree when their target vertices lie within this
    /// distance (the target's coordinates scaled to unit area).
    pub merge_distance: f64,
    /// Weight of the spectral coordinates on the fine layers (relative to the coordinates).
    pub feature_weight: f64,
    /// Weight of the spectral coordinates on the coarse layers.
    pub coarse_feature_weight: f64,
    /// Weight of the normals (relative to the coordinates) from shell 11 to shell 20.
    pub normal_weight: f64,
    /// Weight of the normals on the last fine layer (`None`: `normal_weight`); from shell 20
    /// to `k_max` the weight goes from `normal_weight` to this one, linearly in the shell size:
    /// the normals hold the parts in place while the alignment forms, and weigh little once
    /// the coordinates decide where each vertex lands.
    pub normal_weight_end: Option<f64>,
    /// μ, the smoothness penalty of the deformation.
    pub smoothness: f64,
    /// Intrinsic hypotheses: one functional-map fit per variant.
    pub intrinsic: Vec<IntrinsicVariant>,
    /// Also start from the input pose and the principal axes.
    pub extrinsic: bool,
    /// WKS descriptors of the intrinsic fits.
    pub descriptors: usize,
    /// The WKS energies span the first this many eigenvalues (fewer when a spectrum has fewer).
    pub wks_eigenpairs: usize,
    /// Every `orientation_every`-th descriptor gets an orientation operator.
    pub orientation_every: usize,
    /// Also give the final map of every refined hypothesis in the report
    /// ([`HypothesisReport::map`]), to tell a wrong choice from a set of wrong hypotheses;
    /// costs one search of every source vertex per refined hypothesis.
    pub candidate_maps: bool,
}

impl Default for MatchOptions {
    fn default() -> Self {
        MatchOptions {
            k_max: 100,
            fine_layers: 20,
            coarse_samples: 1000,
            fine_samples: 3000,
            refine: 2,
            prune_after: 5,
            prune_margin: 0.3,
            merge_agreement: 0.97,
            merge_distance: 0.05,
            feature_weight: 0.25,
            coarse_feature_weight: 1.5,
            normal_weight: 0.4,
            normal_weight_end: Some(0.04),
            smoothness: 0.0,
            intrinsic: vec![IntrinsicVariant { k: 50, orientation: 0.5 }, IntrinsicVariant { k: 20, orientation: 0.1 }],
            extrinsic: true,
            descriptors: 100,
            wks_eigenpairs: 128,
            orientation_every: 4,
            candidate_maps: false,
        }
    }
}

impl MatchOptions {
    /// Checks the options against themselves.
    pub fn check(&self) -> Result<(), MatchError> {
        let bad = |name: &'static str, why: String| Err(MatchError::BadOption { name, why });
        if self.k_max < 21 {
            return bad("k_max", format!("{} is below 21 (the fine layers start above shell 20)", self.k_max));
        }
        if self.fine_layers == 0 {
            return bad("fine_layers", "must be at least 1".into());
        }
        if self.refine == 0 {
            return bad("refine", "at least one hypothesis must be refined".into());
        }
        for (name, v) in [
            ("feature_weight", self.feature_weight),
            ("coarse_feature_weight", self.coarse_feature_weight),
            ("normal_weight", self.normal_weight),
            ("normal_weight_end", self.normal_weight_end.unwrap_or(0.0)),
            ("smoothness", self.smoothness),
            ("prune_margin", self.prune_margin),
            ("merge_agreement", self.merge_agreement),
            ("merge_distance", self.merge_distance),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, format!("{v} is not finite and non-negative"));
            }
        }
        if self.intrinsic.is_empty() && !self.extrinsic {
            return bad("intrinsic", "no hypotheses: give intrinsic variants or allow the extrinsic starts".into());
        }
        for v in &self.intrinsic {
            if v.k < 2 || !(v.orientation.is_finite() && v.orientation >= 0.0) {
                return bad(
                    "intrinsic",
                    format!("variant k = {}, orientation = {} (need k ≥ 2, orientation ≥ 0)", v.k, v.orientation),
                );
            }
        }
        if !self.intrinsic.is_empty()
            && (self.descriptors == 0 || self.orientation_every == 0 || self.wks_eigenpairs < 3)
        {
            return bad(
                "descriptors",
                "the intrinsic fits need descriptors, orientation_every > 0 and wks_eigenpairs ≥ 3".into(),
            );
        }
        Ok(())
    }

    /// The weight of the normals at shell size `k` (above 10; see `normal_weight_end`).
    pub fn normal_weight_at(&self, k: usize) -> f64 {
        match self.normal_weight_end {
            Some(end) if k > refine::FIXED_UNTIL => {
                let span = self.k_max.saturating_sub(refine::FIXED_UNTIL).max(1);
                let t = ((k - refine::FIXED_UNTIL) as f64 / span as f64).min(1.0);
                self.normal_weight + t * (end - self.normal_weight)
            }
            _ => self.normal_weight,
        }
    }

    /// Eigenpairs each shape needs.
    pub fn eigenpairs_needed(&self) -> usize {
        self.k_max.max(self.intrinsic.iter().map(|v| v.k).max().unwrap_or(0))
    }

    /// Eigenpairs worth computing: the last shells use up to `k_max + 9` (their sigmoid's
    /// tail; with fewer the tail is cut) and the WKS bands `wks_eigenpairs`.
    pub fn eigenpairs_wanted(&self) -> usize {
        let wks = if self.intrinsic.is_empty() { 0 } else { self.wks_eigenpairs };
        self.eigenpairs_needed().max(self.k_max + 9).max(wks)
    }

    /// The shell sizes: 6 … 20, then `fine_layers` sizes up to `k_max` spaced as
    /// `20 + s⁴` for `s` evenly spaced in `[1, (k_max − 20)^¼]`.
    pub fn schedule(&self) -> (Vec<usize>, Vec<usize>) {
        let coarse: Vec<usize> = (6..=refine::FIXED_UNTIL).collect();
        let mut fine: Vec<usize> = Vec::new();
        let hi = ((self.k_max - refine::FIXED_UNTIL) as f64).powf(0.25);
        for i in 1..=self.fine_layers {
            let s = 1.0 + (hi - 1.0) * i as f64 / self.fine_layers as f64;
            let k = (refine::FIXED_UNTIL + s.powi(4).round() as usize).min(self.k_max);
            if k > *fine.last().unwrap_or(&refine::FIXED_UNTIL) {
                fine.push(k);
            }
        }
        (coarse, fine)
    }
}

/// Weight of the normals in the confidence's fit ([`assess`]).
pub const ASSESS_NORMAL_WEIGHT: f64 = 0.25;

/// One hypothesis as it fared.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct HypothesisReport {
    /// Its name.
    pub name: String,
    /// The objective after the coarse layers.
    pub coarse: f64,
    /// The objective after the fine layers it ran (`None`: not refined; for a pruned
    /// hypothesis, after [`MatchOptions::prune_after`] of them).
    pub fine: Option<f64>,
    /// The objective of every fine layer it ran, in order (empty: not refined); `fine` is
    /// the last.
    pub fine_trace: Vec<f64>,
    /// Dropped after [`MatchOptions::prune_after`] fine layers, too far behind the best.
    pub pruned: bool,
    /// Stopped after [`MatchOptions::prune_after`] fine layers because its matches agreed
    /// with those of this hypothesis (an index into [`MatchReport::hypotheses`]), whose
    /// objective was lower ([`MatchOptions::merge_agreement`]).
    pub merged_with: Option<usize>,
    /// Its final point map, when [`MatchOptions::candidate_maps`] asks and it was refined.
    #[serde(skip)]
    pub map: Option<Vec<usize>>,
}

/// What [`match_pair`] did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MatchReport {
    /// Every hypothesis, in the order they were made.
    pub hypotheses: Vec<HypothesisReport>,
    /// Index of the winner in `hypotheses`.
    pub chosen: usize,
    /// How far the map can be trusted.
    pub confidence: Confidence,
    /// Seconds: hypotheses (until the intrinsic ones are fitted), coarse layers (from then
    /// until the intrinsic starts' coarse layers have run; the rigid starts' coarse and first
    /// fine layers run beside the fits), fine layers (the rest), final map.
    pub seconds: [f64; 4],
    /// Seconds of the candidate maps ([`MatchOptions::candidate_maps`]; 0 without them),
    /// not part of `seconds`.
    pub candidate_seconds: f64,
}

/// Splits the hypotheses going on after the pruning into those that go on and those whose
/// matches agree with a better one's ([`MatchOptions::merge_agreement`]), each of these
/// with the index of the one it agrees with. Lowest objective first (ties: the earlier
/// hypothesis), so that of two that agree the better one goes on.
#[allow(clippy::type_complexity)]
fn merge(
    mut runs: Vec<(usize, Alignment)>,
    target: &Side,
    o: &MatchOptions,
) -> (Vec<(usize, Alignment)>, Vec<(usize, Alignment, usize)>) {
    runs.sort_by(|a, b| a.1.objective().total_cmp(&b.1.objective()).then(a.0.cmp(&b.0)));
    let near = o.merge_distance * o.merge_distance;
    let agreement = |a: &[usize], b: &[usize]| {
        let same = a
            .iter()
            .zip(b)
            .filter(|&(&p, &q)| (0..3).map(|c| (target.x[(p, c)] - target.x[(q, c)]).powi(2)).sum::<f64>() <= near)
            .count();
        same as f64 / a.len().max(1) as f64
    };
    let (mut keep, mut same): (Vec<(usize, Alignment)>, Vec<(usize, Alignment, usize)>) = (Vec::new(), Vec::new());
    for (i, a) in runs {
        match keep.iter().find(|(_, b)| agreement(&a.matches, &b.matches) >= o.merge_agreement) {
            Some(&(j, _)) => same.push((i, a, j)),
            None => keep.push((i, a)),
        }
    }
    (keep, same)
}

/// The point map from `src` to `dst` (every source vertex to a target vertex) by the
/// method of the module docs, with its report.
pub fn match_pair(
    src: (&TriMesh, &Spectrum),
    dst: (&TriMesh, &Spectrum),
    options: &MatchOptions,
) -> Result<(PointMap, MatchReport), MatchError> {
    options.check()?;
    let needed = options.eigenpairs_needed();
    for (which, s) in [("source", src.1), ("target", dst.1)] {
        if s.len() < needed {
            return Err(MatchError::BadInput {
                which,
                why: format!("its spectrum has {} eigenpairs, the match needs {needed}", s.len()),
            });
        }
    }
    let t0 = std::time::Instant::now();
    let side_s = Side::new(src.0, src.1, "source")?;
    let side_d = Side::new(dst.0, dst.1, "target")?;
    let rigid = if options.extrinsic { hypotheses::extrinsic(&side_s, &side_d)? } else { Vec::new() };
    let (coarse, fine) = options.schedule();
    let (ss, sd) = (
        farthest_points(side_s.x.as_ref(), options.coarse_samples),
        farthest_points(side_d.x.as_ref(), options.coarse_samples),
    );
    let coarse_run = |h: &Hypothesis| {
        let mut a = Alignment::start(h);
        align(&side_s, &side_d, h, &mut a, &coarse, (&ss, &sd), options).map(|()| a)
    };
    let (fs, fd) = (
        farthest_points(side_s.x.as_ref(), options.fine_samples),
        farthest_points(side_d.x.as_ref(), options.fine_samples),
    );
    // Every refined hypothesis runs the first `prune_after` fine layers; only those near the
    // best go on (on fig7's FAUST_r and TOSCA pairs, none that far behind there went on to
    // win; docs/method.md §11), and of those that agree only the best.
    let (fine_all, fine_rest) = fine.split_at(options.prune_after.min(fine.len()));
    let refine_run = |h: &Hypothesis, mut a: Alignment, layers: &[usize]| {
        align(&side_s, &side_d, h, &mut a, layers, (&fs, &fd), options).map(|()| a)
    };
    // One family of starts: the coarse layers of each, then the first fine layers of its best
    // `refine` (the coarse objectives of intrinsic starts, whose map is held on the coarse
    // layers, and of rigid ones are not comparable). With the coarse runs, the started ones
    // (index in the family) and when the coarse layers ended.
    #[allow(clippy::type_complexity)]
    let family =
        |hyps: &[Hypothesis]| -> Result<(Vec<Alignment>, Vec<(usize, Alignment)>, std::time::Instant), MatchError> {
            let runs: Vec<Alignment> = hyps.par_iter().map(coarse_run).collect::<Result<_, _>>()?;
            let coarse_done = std::time::Instant::now();
            let mut best: Vec<usize> = (0..hyps.len()).collect();
            best.sort_by(|&a, &b| runs[a].objective().total_cmp(&runs[b].objective()).then(a.cmp(&b)));
            best.truncate(options.refine);
            let started = best
                .into_par_iter()
                .map(|i| {
                    let mut a = runs[i].clone();
                    a.fixed_c = false;
                    refine_run(&hyps[i], a, fine_all).map(|a| (i, a))
                })
                .collect::<Result<Vec<_>, _>>()?;
            Ok((runs, started, coarse_done))
        };
    // The rigid starts need no functional map: their coarse and first fine layers run beside
    // the intrinsic fits (whose largest solve holds one core while the other would idle), the
    // intrinsic ones' as soon as their fits end. Every hypothesis runs as it would one after
    // the other.
    let (intrinsic, rigid_side) = rayon::join(
        || -> Result<_, MatchError> {
            let hyps = hypotheses::intrinsic(src, dst, (&side_s, &side_d), options)?;
            let fitted = std::time::Instant::now();
            let (runs, started, coarse_done) = family(&hyps)?;
            Ok((hyps, runs, started, fitted, coarse_done))
        },
        || family(&rigid),
    );
    let (mut hyps, mut coarse_runs, mut fine_runs, t1, t2) = intrinsic?;
    let (rigid_runs, rigid_started, _) = rigid_side?;
    let first_rigid = hyps.len();
    hyps.extend(rigid);
    coarse_runs.extend(rigid_runs);
    fine_runs.extend(rigid_started.into_iter().map(|(i, a)| (first_rigid + i, a)));
    let run = |runs: Vec<(usize, Alignment)>, layers: &[usize]| -> Result<Vec<(usize, Alignment)>, MatchError> {
        runs.into_par_iter().map(|(i, a)| refine_run(&hyps[i], a, layers).map(|a| (i, a))).collect()
    };
    let mut pruned: Vec<(usize, Alignment)> = Vec::new();
    let mut merged: Vec<(usize, Alignment, usize)> = Vec::new();
    if !fine_rest.is_empty() {
        let best = fine_runs.iter().map(|(_, a)| a.objective()).fold(f64::INFINITY, f64::min);
        let (keep, drop): (Vec<_>, Vec<_>) = fine_runs
            .into_iter()
            .partition(|(_, a)| a.objective().is_nan() || a.objective() <= best * (1.0 + options.prune_margin));
        pruned = drop;
        let (keep, same) = merge(keep, &side_d, options);
        merged = same;
        fine_runs = run(keep, fine_rest)?;
    }
    let t3 = std::time::Instant::now();
    let best = fine_runs
        .iter()
        .min_by(|a, b| a.1.objective().total_cmp(&b.1.objective()).then(a.0.cmp(&b.0)))
        .ok_or(MatchError::BadOption { name: "refine", why: "no hypothesis was refined".into() })?;
    let last = *fine.last().unwrap_or(&options.k_max);
    let images = final_map(&side_s, &side_d, &hyps[best.0], &best.1, last, options)?;
    let confidence = assess(src, dst, &images, options.k_max, ASSESS_NORMAL_WEIGHT)?;
    let t4 = std::time::Instant::now();
    let mut maps: Vec<Option<Vec<usize>>> = vec![None; hyps.len()];
    if options.candidate_maps {
        // The pruned and merged hypotheses are carried to the last layer here, so that every
        // refined hypothesis's map is its fully refined one.
        let stopped: Vec<(usize, Alignment)> =
            pruned.iter().cloned().chain(merged.iter().map(|(i, a, _)| (*i, a.clone()))).collect();
        let finished = run(stopped, fine_rest)?;
        let others: Vec<(usize, Vec<usize>)> = fine_runs
            .par_iter()
            .chain(finished.par_iter())
            .filter(|(i, _)| *i != best.0)
            .map(|(i, a)| final_map(&side_s, &side_d, &hyps[*i], a, last, options).map(|m| (*i, m)))
            .collect::<Result<_, _>>()?;
        for (i, m) in others {
            maps[i] = Some(m);
        }
        maps[best.0] = Some(images.clone());
    }
    let t5 = std::time::Instant::now();
    let hypotheses = hyps
        .iter()
        .zip(maps)
        .enumerate()
        .map(|(i, (h, map))| {
            let refined = fine_runs
                .iter()
                .chain(&pruned)
                .map(|(j, a)| (j, a))
                .chain(merged.iter().map(|(j, a, _)| (j, a)))
                .find(|(j, _)| **j == i)
                .map(|(_, a)| a);
            HypothesisReport {
                name: h.name.clone(),
                coarse: coarse_runs[i].objective(),
                fine: refined.map(Alignment::objective),
                fine_trace: refined.map_or_else(Vec::new, |a| a.trace[coarse.len()..].to_vec()),
                pruned: pruned.iter().any(|(j, _)| *j == i),
                merged_with: merged.iter().find(|(j, _, _)| *j == i).map(|(_, _, k)| *k),
                map,
            }
        })
        .collect();
    let secs = |a: std::time::Instant, b: std::time::Instant| (b - a).as_secs_f64();
    let report = MatchReport {
        hypotheses,
        chosen: best.0,
        confidence,
        seconds: [secs(t0, t1), secs(t1, t2), secs(t2, t3), secs(t3, t4)],
        candidate_seconds: if options.candidate_maps { secs(t4, t5) } else { 0.0 },
    };
    Ok((PointMap::new(images, dst.0.n_vertices())?, report))
}
