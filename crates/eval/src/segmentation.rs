//! Partition metrics of the Princeton Segmentation Benchmark (Chen,
//! Golovinskiy & Funkhouser 2009) between two per-face labellings of one
//! mesh: Rand index error, Hamming distance (with its missing and
//! false-alarm rates), global and local consistency error.
//!
//! Every metric is in [0, 1], 0 for identical partitions, and blind to the
//! label ids (only the partition counts). Faces carry weights: `None` counts
//! faces (the benchmark's Rand index, GCE and LCE), face areas weigh by area
//! (the benchmark's Hamming distance). With weights `w` the formulas are the
//! face-count ones with every count replaced by a sum of weights; for the
//! consistency errors that differs from the benchmark program's "area" GCE /
//! LCE, which divides area ratios weighted by face counts by the face count.

use std::collections::HashMap;

use crate::EvalError;

/// The four benchmark metrics of a labelling against a reference.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct SegmentationScores {
    /// 1 − Rand index: the weighted share of face pairs on which the two
    /// partitions disagree (same segment in one, different in the other).
    pub rand_index_error: f64,
    /// Hamming distance `(R_m + R_f) / 2`.
    pub hamming: f64,
    /// Missing rate `R_m`: weight of the reference segments outside their
    /// best-overlapping computed segment, over the total.
    pub hamming_missing: f64,
    /// False-alarm rate `R_f`: the same with the roles swapped.
    pub hamming_false_alarm: f64,
    /// Global consistency error (Martin et al. 2001): the smaller of the two
    /// directional refinement errors, averaged over faces.
    pub gce: f64,
    /// Local consistency error: the smaller direction chosen face by face.
    pub lce: f64,
}

impl SegmentationScores {
    /// The component-wise mean of several scores (`None` for none).
    pub fn mean(scores: &[SegmentationScores]) -> Option<SegmentationScores> {
        if scores.is_empty() {
            return None;
        }
        let n = scores.len() as f64;
        let sum = |f: fn(&SegmentationScores) -> f64| scores.iter().map(f).sum::<f64>() / n;
        Some(SegmentationScores {
            rand_index_error: sum(|s| s.rand_index_error),
            hamming: sum(|s| s.hamming),
            hamming_missing: sum(|s| s.hamming_missing),
            hamming_false_alarm: sum(|s| s.hamming_false_alarm),
            gce: sum(|s| s.gce),
            lce: sum(|s| s.lce),
        })
    }
}

/// Maps arbitrary ids to 0..k in order of first appearance.
fn compact(labels: &[usize]) -> (Vec<usize>, usize) {
    let mut ids = HashMap::new();
    let out = labels
        .iter()
        .map(|l| {
            let next = ids.len();
            *ids.entry(*l).or_insert(next)
        })
        .collect();
    (out, ids.len())
}

/// Scores `computed` against `reference` (one label per face each, ids
/// arbitrary). `weights`: one non-negative weight per face (e.g. areas), or
/// `None` to count faces.
pub fn segmentation_scores(
    computed: &[usize],
    reference: &[usize],
    weights: Option<&[f64]>,
) -> Result<SegmentationScores, EvalError> {
    let n = computed.len();
    if reference.len() != n {
        return Err(EvalError::ShapeMismatch {
            what: "reference labels (one per face)",
            expected: n,
            found: reference.len(),
        });
    }
    if n == 0 {
        return Err(EvalError::Empty { what: "no faces to compare" });
    }
    if let Some(w) = weights {
        if w.len() != n {
            return Err(EvalError::ShapeMismatch { what: "face weights (one per face)", expected: n, found: w.len() });
        }
        if w.iter().any(|x| !x.is_finite() || *x < 0.0) {
            return Err(EvalError::NonFinite { what: "face weights (finite, non-negative)", column: 0 });
        }
    }
    let weight = |f: usize| weights.map_or(1.0, |w| w[f]);
    let (a, ka) = compact(computed);
    let (b, kb) = compact(reference);
    // Contingency table n_ij (computed i, reference j) and the marginals.
    let mut table = vec![0.0; ka * kb];
    let (mut row, mut col) = (vec![0.0; ka], vec![0.0; kb]);
    let (mut total, mut squares) = (0.0, 0.0);
    for f in 0..n {
        let w = weight(f);
        table[a[f] * kb + b[f]] += w;
        row[a[f]] += w;
        col[b[f]] += w;
        total += w;
        squares += w * w;
    }
    if total.is_nan() || total <= 0.0 {
        return Err(EvalError::Empty { what: "faces of positive total weight" });
    }
    // Rand index: disagreeing pairs / all pairs, pairs of distinct faces
    // weighted by w_f w_g: (Σa² + Σb² − 2Σn²) / (W² − Σw²).
    let sq = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>();
    let pairs = total * total - squares;
    let rand_index_error =
        if pairs > 0.0 { ((sq(&row) + sq(&col) - 2.0 * sq(&table)) / pairs).clamp(0.0, 1.0) } else { 0.0 };
    // Hamming: best-overlap matches both ways.
    let best_for_reference: f64 = (0..kb).map(|j| (0..ka).map(|i| table[i * kb + j]).fold(0.0, f64::max)).sum();
    let best_for_computed: f64 = (0..ka).map(|i| (0..kb).map(|j| table[i * kb + j]).fold(0.0, f64::max)).sum();
    let hamming_missing = ((total - best_for_reference) / total).max(0.0);
    let hamming_false_alarm = ((total - best_for_computed) / total).max(0.0);
    // Consistency errors: E(S1, S2, f) = 1 − n_ij / a_i for f in cell (i, j).
    let (mut e12, mut e21, mut local) = (0.0, 0.0, 0.0);
    for i in 0..ka {
        for j in 0..kb {
            let nij = table[i * kb + j];
            if nij <= 0.0 {
                continue;
            }
            let (x, y) = (1.0 - nij / row[i], 1.0 - nij / col[j]);
            e12 += nij * x;
            e21 += nij * y;
            local += nij * x.min(y);
        }
    }
    Ok(SegmentationScores {
        rand_index_error,
        hamming: (hamming_missing + hamming_false_alarm) / 2.0,
        hamming_missing,
        hamming_false_alarm,
        gce: (e12.min(e21) / total).max(0.0),
        lce: (local / total).max(0.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn identical_and_relabelled_partitions_score_zero() {
        let a = [0, 0, 1, 1, 2, 2, 2];
        let relabelled = [9, 9, 4, 4, 7, 7, 7];
        for other in [&a[..], &relabelled[..]] {
            let s = segmentation_scores(&a, other, None).unwrap();
            assert_eq!(s, SegmentationScores::default(), "{s:?}");
        }
    }

    #[test]
    fn a_split_of_one_segment_is_a_refinement() {
        // Reference: one segment of 4 faces; computed splits it 2 + 2.
        let s = segmentation_scores(&[0, 0, 1, 1], &[5, 5, 5, 5], None).unwrap();
        // 4 of the 6 pairs disagree.
        assert!(close(s.rand_index_error, 4.0 / 6.0), "{s:?}");
        // The reference segment keeps 2 of its 4 faces in its best match.
        assert!(close(s.hamming_missing, 0.5) && close(s.hamming_false_alarm, 0.0) && close(s.hamming, 0.25));
        // A refinement has no consistency error.
        assert!(close(s.gce, 0.0) && close(s.lce, 0.0));
        // Swapping the roles swaps the Hamming rates only.
        let t = segmentation_scores(&[5, 5, 5, 5], &[0, 0, 1, 1], None).unwrap();
        assert!(
            close(t.hamming_missing, 0.0)
                && close(t.hamming_false_alarm, 0.5)
                && close(t.rand_index_error, s.rand_index_error)
        );
    }

    #[test]
    fn crossing_partitions_have_every_error() {
        // Two halves cut the other way: every cell holds one face.
        let s = segmentation_scores(&[0, 0, 1, 1], &[0, 1, 0, 1], None).unwrap();
        assert!(close(s.rand_index_error, 4.0 / 6.0));
        assert!(close(s.hamming_missing, 0.5) && close(s.hamming_false_alarm, 0.5) && close(s.hamming, 0.5));
        assert!(close(s.gce, 0.5) && close(s.lce, 0.5));
    }

    #[test]
    fn gce_takes_one_direction_for_all_and_lce_chooses_per_face() {
        // Computed {0,1,2 | 3}, reference {0 | 1,2,3}: cells (A,X)=1, (A,Y)=2, (B,Y)=1.
        // E12: A-faces 1−n/3, B-face 0: 1·(2/3) + 2·(1/3) = 4/3.
        // E21: X-face 0, Y-faces 1−n/3: 2·(1/3) + 1·(2/3) = 4/3.
        // LCE: (A,X) min(2/3, 0) = 0, (A,Y) min(1/3, 1/3), (B,Y) min(0, 2/3): 2/3.
        let s = segmentation_scores(&[0, 0, 0, 1], &[0, 1, 1, 1], None).unwrap();
        assert!(close(s.gce, (4.0 / 3.0) / 4.0), "{s:?}");
        assert!(close(s.lce, (2.0 / 3.0) / 4.0), "{s:?}");
    }

    #[test]
    fn weights_replace_counts() {
        // Face 2 weighs 2: disagreeing pairs (0,2), (1,2) weigh 2 + 2 of 1 + 2 + 2.
        let s = segmentation_scores(&[0, 0, 1], &[0, 0, 0], Some(&[1.0, 1.0, 2.0])).unwrap();
        assert!(close(s.rand_index_error, 0.8), "{s:?}");
        // Missing: the reference segment (weight 4) keeps its best match (2).
        assert!(close(s.hamming_missing, 0.5));
        // Unit weights are the face count.
        let a = [0, 0, 1, 2, 2, 1];
        let b = [3, 1, 1, 1, 2, 2];
        assert_eq!(segmentation_scores(&a, &b, Some(&[1.0; 6])).unwrap(), segmentation_scores(&a, &b, None).unwrap());
    }

    #[test]
    fn bad_inputs_are_refused() {
        assert!(matches!(segmentation_scores(&[0, 1], &[0], None), Err(EvalError::ShapeMismatch { .. })));
        assert!(matches!(segmentation_scores(&[], &[], None), Err(EvalError::Empty { .. })));
        assert!(segmentation_scores(&[0, 1], &[0, 1], Some(&[1.0, f64::NAN])).is_err());
        assert!(segmentation_scores(&[0, 1], &[0, 1], Some(&[1.0])).is_err());
        assert!(segmentation_scores(&[0, 1], &[0, 1], Some(&[0.0, 0.0])).is_err());
    }

    #[test]
    fn the_mean_is_componentwise() {
        let a = SegmentationScores { rand_index_error: 0.2, gce: 0.4, ..Default::default() };
        let m = SegmentationScores::mean(&[a, SegmentationScores::default()]).unwrap();
        assert!(close(m.rand_index_error, 0.1) && close(m.gce, 0.2) && m.lce == 0.0);
        assert!(SegmentationScores::mean(&[]).is_none());
    }
}
