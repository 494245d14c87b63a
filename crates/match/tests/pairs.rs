//! `match_pair` and `assess` on known answers: a rigidly moved, vertex-permuted copy of a
//! mesh, the two poses of the TOSCA wolf in `fixtures/` (same connectivity, identity ground
//! truth), and maps damaged on purpose.

use modlat_laplace::{Spectrum, SpectrumOptions};
use modlat_match::{MatchError, MatchOptions, assess, match_pair};
use modlat_mesh::TriMesh;

fn wolf(name: &str) -> TriMesh {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(name);
    modlat_io::read_mesh(&path).expect("fixture mesh")
}

fn spectrum(mesh: &TriMesh, k: usize) -> Spectrum {
    Spectrum::compute(mesh, k, &SpectrumOptions::default()).expect("spectrum")
}

/// A rotation about a skew axis.
fn rotate(p: [f64; 3]) -> [f64; 3] {
    let (s, c) = (0.9f64).sin_cos();
    // About z, then about x.
    let q = [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]];
    let (s2, c2) = (-0.6f64).sin_cos();
    [q[0] + 3.0, c2 * q[1] - s2 * q[2] - 1.0, s2 * q[1] + c2 * q[2] + 0.5]
}

fn mean_error(mesh: &TriMesh, images: &[usize], truth: impl Fn(usize) -> usize) -> f64 {
    let p = mesh.positions();
    let d: f64 = (0..images.len())
        .map(|i| {
            let (a, b) = (p[images[i]], p[truth(i)]);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        })
        .sum();
    d / images.len() as f64 / mesh.total_area().sqrt()
}

#[test]
fn a_moved_and_renumbered_copy_is_matched_vertex_for_vertex() {
    let a = wolf("wolf0.off");
    let n = a.n_vertices();
    // Vertex i of `a` is vertex order[i] of `b`.
    let order: Vec<usize> = (0..n).map(|i| (i * 7919) % n).collect();
    let mut inverse = vec![0; n];
    for (i, &j) in order.iter().enumerate() {
        inverse[j] = i;
    }
    let b = a.map_positions(rotate).unwrap().permute_vertices(&inverse).unwrap();
    let o = MatchOptions::default();
    let (sa, sb) = (spectrum(&a, o.eigenpairs_wanted()), spectrum(&b, o.eigenpairs_wanted()));
    let (map, report) = match_pair((&a, &sa), (&b, &sb), &o).unwrap();
    let exact = (0..n).filter(|&i| map.images()[i] == order[i]).count();
    assert!(exact as f64 > 0.97 * n as f64, "{exact} of {n} exact ({report:?})");
    assert!(report.confidence.value > 0.7, "{:?}", report.confidence);
    assert!(report.confidence.reversed < 0.01);
    assert!(report.hypotheses.iter().filter(|h| h.fine.is_some()).count() >= 2);
}

#[test]
fn the_two_wolves_are_matched_close_to_the_truth_and_a_damaged_map_is_trusted_less() {
    let (a, b) = (wolf("wolf0.off"), wolf("wolf1.off"));
    let o = MatchOptions::default();
    let (sa, sb) = (spectrum(&a, o.eigenpairs_wanted()), spectrum(&b, o.eigenpairs_wanted()));
    let (map, report) = match_pair((&a, &sa), (&b, &sb), &o).unwrap();
    let error = mean_error(&b, map.images(), |i| i);
    assert!(error < 0.005, "mean error {error} / √area");
    // The truth is trusted at least as much as the computed map; a map with the front and
    // back thirds of the body swapped much less, and a constant map not at all.
    let truth: Vec<usize> = (0..a.n_vertices()).collect();
    let c_truth = assess((&a, &sa), (&b, &sb), &truth, 100, modlat_match::ASSESS_NORMAL_WEIGHT).unwrap();
    let p = a.positions();
    let mut by_x: Vec<usize> = (0..p.len()).collect();
    by_x.sort_by(|&i, &j| p[i][0].total_cmp(&p[j][0]));
    let third = p.len() / 3;
    let mut damaged = truth.clone();
    for r in 0..third {
        let (lo, hi) = (by_x[r], by_x[p.len() - 1 - r]);
        damaged[lo] = hi;
        damaged[hi] = lo;
    }
    let c_damaged = assess((&a, &sa), (&b, &sb), &damaged, 100, modlat_match::ASSESS_NORMAL_WEIGHT).unwrap();
    let c_constant = assess((&a, &sa), (&b, &sb), &vec![0; p.len()], 100, 0.25).unwrap();
    assert!(c_truth.value > 0.5, "{c_truth:?}");
    assert!(report.confidence.value > 0.5 * c_truth.value, "{:?} against {c_truth:?}", report.confidence);
    assert!(c_damaged.value < 0.5 * c_truth.value, "{c_damaged:?} against {c_truth:?}");
    assert!(c_constant.value < 0.1 && c_constant.coverage < 0.001, "{c_constant:?}");
}

#[test]
fn bad_options_and_short_spectra_are_refused_by_name() {
    let a = wolf("wolf0.off");
    let s = spectrum(&a, 30);
    let o = MatchOptions::default();
    match match_pair((&a, &s), (&a, &s), &o) {
        Err(MatchError::BadInput { which: "source", why }) => assert!(why.contains("30 eigenpairs"), "{why}"),
        other => panic!("{other:?}"),
    }
    for (bad, name) in [
        (MatchOptions { k_max: 10, ..MatchOptions::default() }, "k_max"),
        (MatchOptions { refine: 0, ..MatchOptions::default() }, "refine"),
        (MatchOptions { feature_weight: f64::NAN, ..MatchOptions::default() }, "feature_weight"),
        (MatchOptions { prune_margin: -0.1, ..MatchOptions::default() }, "prune_margin"),
        (MatchOptions { prune_margin: f64::NAN, ..MatchOptions::default() }, "prune_margin"),
        (MatchOptions { merge_agreement: f64::NAN, ..MatchOptions::default() }, "merge_agreement"),
        (MatchOptions { merge_distance: -0.01, ..MatchOptions::default() }, "merge_distance"),
        (MatchOptions { normal_weight_end: Some(f64::NAN), ..MatchOptions::default() }, "normal_weight_end"),
        (MatchOptions { normal_weight: -1.0, ..MatchOptions::default() }, "normal_weight"),
        (MatchOptions { intrinsic: vec![], extrinsic: false, ..MatchOptions::default() }, "intrinsic"),
    ] {
        match bad.check() {
            Err(MatchError::BadOption { name: got, .. }) => assert_eq!(got, name),
            other => panic!("{name}: {other:?}"),
        }
    }
    // A map of the wrong length is refused by the assessment.
    assert!(matches!(assess((&a, &s), (&a, &s), &[0, 1, 2], 20, 0.25), Err(MatchError::BadInput { .. })));
}

#[test]
fn the_schedule_climbs_from_shell_six_to_k_max() {
    let o = MatchOptions::default();
    let (coarse, fine) = o.schedule();
    assert_eq!(coarse, (6..=20).collect::<Vec<_>>());
    assert!(fine.windows(2).all(|w| w[0] < w[1]) && fine[0] > 20);
    assert_eq!(*fine.last().unwrap(), o.k_max);
    assert!(fine.len() <= o.fine_layers);
}

#[test]
fn the_normals_weigh_from_their_start_to_their_end_weight_linearly_in_the_shell_size() {
    let o = MatchOptions { normal_weight: 0.5, normal_weight_end: Some(0.1), k_max: 100, ..MatchOptions::default() };
    for k in [11, 15, 20] {
        assert_eq!(o.normal_weight_at(k), 0.5, "coarse shell {k}");
    }
    // Shell 60 is halfway from 20 to 100.
    assert!((o.normal_weight_at(60) - 0.3).abs() < 1e-15);
    assert!((o.normal_weight_at(100) - 0.1).abs() < 1e-15);
    assert!(o.normal_weight_at(30) > o.normal_weight_at(40));
    // Unchecked options with no fine layers to spread over: the end weight above shell 20.
    let short = MatchOptions { k_max: 12, ..o.clone() };
    assert!((short.normal_weight_at(30) - 0.1).abs() < 1e-15);
    let fixed = MatchOptions { normal_weight_end: None, ..o };
    assert!([11, 20, 60, 100].iter().all(|&k| fixed.normal_weight_at(k) == 0.5));
}

#[test]
fn candidate_maps_are_the_refined_hypotheses_maps_and_change_nothing() {
    let (a, b) = (wolf("wolf0.off"), wolf("wolf1.off"));
    let plain = MatchOptions::default();
    let asked = MatchOptions { candidate_maps: true, ..plain.clone() };
    let (sa, sb) = (spectrum(&a, plain.eigenpairs_wanted()), spectrum(&b, plain.eigenpairs_wanted()));
    let (map, report) = match_pair((&a, &sa), (&b, &sb), &plain).unwrap();
    assert!(report.hypotheses.iter().all(|h| h.map.is_none()));
    assert_eq!(report.candidate_seconds, 0.0);
    let (same, with) = match_pair((&a, &sa), (&b, &sb), &asked).unwrap();
    assert_eq!(same.images(), map.images());
    assert_eq!(with.chosen, report.chosen);
    for (i, h) in with.hypotheses.iter().enumerate() {
        assert_eq!(h.map.is_some(), h.fine.is_some(), "{}", h.name);
        if let Some(m) = &h.map {
            assert_eq!(m.len(), a.n_vertices());
            assert!(m.iter().all(|&j| j < b.n_vertices()));
        }
        if i == with.chosen {
            assert_eq!(h.map.as_deref(), Some(map.images()));
        }
    }
    // On this easy pair another refined start also converges to a good map, one the chosen map
    // agrees with almost everywhere.
    let others: Vec<&Vec<usize>> = with
        .hypotheses
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != with.chosen)
        .filter_map(|(_, h)| h.map.as_ref())
        .collect();
    assert!(!others.is_empty());
    let best = others.iter().map(|m| mean_error(&b, m, |i| i)).fold(f64::INFINITY, f64::min);
    assert!(best < 0.02, "best other refined hypothesis: {best}");
}

#[test]
fn pruning_stops_the_hypotheses_behind_without_changing_how_any_hypothesis_runs() {
    let (a, b) = (wolf("wolf0.off"), wolf("wolf1.off"));
    let base = MatchOptions { candidate_maps: true, ..MatchOptions::default() };
    let layers = base.schedule().1.len();
    let never = MatchOptions { prune_after: layers, ..base.clone() };
    // Margin 0: only the leader after `prune_after` fine layers goes on.
    let hard = MatchOptions { prune_after: 3, prune_margin: 0.0, ..base.clone() };
    let (sa, sb) = (spectrum(&a, base.eigenpairs_wanted()), spectrum(&b, base.eigenpairs_wanted()));
    let (full_map, full) = match_pair((&a, &sa), (&b, &sb), &never).unwrap();
    let (hard_map, pruned) = match_pair((&a, &sa), (&b, &sb), &hard).unwrap();
    let refined: Vec<usize> = (0..full.hypotheses.len()).filter(|&i| full.hypotheses[i].fine.is_some()).collect();
    assert!(refined.len() >= 2);
    assert!(full.hypotheses.iter().all(|h| !h.pruned));
    // The leader after three fine layers of the unpruned run is the only survivor.
    let leader = *refined
        .iter()
        .min_by(|&&i, &&j| full.hypotheses[i].fine_trace[2].total_cmp(&full.hypotheses[j].fine_trace[2]))
        .unwrap();
    for &i in &refined {
        let (f, p) = (&full.hypotheses[i], &pruned.hypotheses[i]);
        assert_eq!(f.fine_trace.len(), layers);
        assert_eq!(p.pruned, i != leader, "{}", p.name);
        // A hypothesis runs the same whether or not others run beside it: the pruned ones'
        // objectives are the first three of the unpruned run's, bit for bit, and their
        // candidate maps (carried to the last layer on request) are the same maps.
        let ran = if p.pruned { 3 } else { layers };
        assert_eq!(p.fine_trace[..], f.fine_trace[..ran], "{}", p.name);
        assert_eq!(p.fine, p.fine_trace.last().copied());
        assert_eq!(p.map, f.map, "{}", p.name);
    }
    // The survivor's map is the one it reaches without pruning.
    assert_eq!(pruned.chosen, leader);
    assert_eq!(Some(hard_map.images()), full.hypotheses[leader].map.as_deref());
    assert_eq!(Some(full_map.images()), full.hypotheses[full.chosen].map.as_deref());
    // The default margin keeps every hypothesis within 30 % of the best.
    let (_, default) = match_pair((&a, &sa), (&b, &sb), &base).unwrap();
    let best =
        refined.iter().map(|&i| full.hypotheses[i].fine_trace[base.prune_after - 1]).fold(f64::INFINITY, f64::min);
    for &i in &refined {
        let behind = full.hypotheses[i].fine_trace[base.prune_after - 1] > best * (1.0 + base.prune_margin);
        assert_eq!(default.hypotheses[i].pruned, behind, "{}", full.hypotheses[i].name);
    }
}

#[test]
fn hypotheses_that_found_the_same_alignment_are_merged_without_changing_how_any_runs() {
    let (a, b) = (wolf("wolf0.off"), wolf("wolf1.off"));
    let base = MatchOptions { candidate_maps: true, ..MatchOptions::default() };
    let never = MatchOptions { merge_agreement: 2.0, ..base.clone() };
    let (sa, sb) = (spectrum(&a, base.eigenpairs_wanted()), spectrum(&b, base.eigenpairs_wanted()));
    let (all_map, all) = match_pair((&a, &sa), (&b, &sb), &never).unwrap();
    let (map, merged) = match_pair((&a, &sa), (&b, &sb), &base).unwrap();
    assert!(all.hypotheses.iter().all(|h| h.merged_with.is_none()));
    // On this easy pair the refined starts converge to one alignment: all but one merge.
    let going_on: Vec<usize> = (0..merged.hypotheses.len())
        .filter(|&i| merged.hypotheses[i].fine.is_some() && !merged.hypotheses[i].pruned)
        .filter(|&i| merged.hypotheses[i].merged_with.is_none())
        .collect();
    let stopped = merged.hypotheses.iter().filter(|h| h.merged_with.is_some()).count();
    assert!(stopped >= 1, "{merged:?}");
    assert!(going_on.contains(&merged.chosen));
    let after = |r: &modlat_match::MatchReport, i: usize| r.hypotheses[i].fine_trace[base.prune_after - 1];
    for (i, h) in merged.hypotheses.iter().enumerate() {
        let full = &all.hypotheses[i];
        let Some(j) = h.merged_with else {
            if h.fine.is_some() && !h.pruned {
                assert_eq!(h.fine_trace, full.fine_trace, "{}", h.name);
            }
            continue;
        };
        // Merged into one that goes on and was ahead after `prune_after` layers.
        assert!(going_on.contains(&j), "{} merged into {j}", h.name);
        assert!(after(&merged, j) <= after(&merged, i), "{}", h.name);
        assert!(!h.pruned);
        // It ran as it would have on its own, up to where it stopped, and its candidate map
        // (carried to the last layer on request) is the map it reaches unmerged.
        assert_eq!(h.fine_trace[..], full.fine_trace[..base.prune_after], "{}", h.name);
        assert_eq!(h.map, full.map, "{}", h.name);
        // The two had found the same alignment: their final maps agree.
        let (mi, mj) = (full.map.as_ref().unwrap(), all.hypotheses[j].map.as_ref().unwrap());
        let apart = mean_error(&b, mi, |v| mj[v]);
        assert!(apart < 0.01, "{} and {}: {apart}", h.name, all.hypotheses[j].name);
    }
    // The chosen map is the one its hypothesis reaches unmerged, and as good as the
    // unmerged run's choice.
    assert_eq!(Some(map.images()), all.hypotheses[merged.chosen].map.as_deref());
    let (e_merged, e_all) = (mean_error(&b, map.images(), |i| i), mean_error(&b, all_map.images(), |i| i));
    assert!(e_merged < 0.02 && e_merged <= e_all + 0.002, "merged {e_merged}, all {e_all}");
}

#[test]
fn the_match_is_the_same_on_one_thread_and_on_three() {
    // The rigid starts' coarse layers run beside the intrinsic fits and the hypotheses on
    // the pool's threads; every hypothesis must still run exactly as on its own.
    let (a, b) = (wolf("wolf0.off"), wolf("wolf1.off"));
    let o = MatchOptions { candidate_maps: true, ..MatchOptions::default() };
    let (sa, sb) = (spectrum(&a, o.eigenpairs_wanted()), spectrum(&b, o.eigenpairs_wanted()));
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| match_pair((&a, &sa), (&b, &sb), &o).unwrap())
    };
    let ((m1, r1), (m3, r3)) = (on(1), on(3));
    assert_eq!(m1.images(), m3.images());
    assert_eq!(r1.chosen, r3.chosen);
    assert_eq!(r1.hypotheses.len(), r3.hypotheses.len());
    for (h1, h3) in r1.hypotheses.iter().zip(&r3.hypotheses) {
        assert_eq!(h1.name, h3.name);
        assert_eq!(h1.coarse.to_bits(), h3.coarse.to_bits(), "{}", h1.name);
        let bits = |t: &[f64]| t.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&h1.fine_trace), bits(&h3.fine_trace), "{}", h1.name);
        assert_eq!(h1.map, h3.map, "{}", h1.name);
    }
}
