//! `modlat transfer-seg` end to end on the fixture wolves (shared
//! connectivity, so the source labels are the target's ground truth).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use modlat_eval::segmentation_scores;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(name)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("modlat-cli-seg-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Three parts of wolf0 by the face centroid along the bounding box's longest
/// axis, cut at its 30th and 70th percentiles; ids 4, 9, 2 (arbitrary, as in PSB).
fn three_parts(mesh: &modlat_mesh::TriMesh) -> Vec<usize> {
    let centroid = |f: usize| -> [f64; 3] {
        let c = mesh.corners(f);
        [0, 1, 2].map(|d| (c[0][d] + c[1][d] + c[2][d]) / 3.0)
    };
    let extent = |d: usize| {
        let v: Vec<f64> = mesh.positions().iter().map(|p| p[d]).collect();
        v.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - v.iter().cloned().fold(f64::INFINITY, f64::min)
    };
    let axis = (0..3).max_by(|&a, &b| extent(a).total_cmp(&extent(b))).unwrap();
    let mut along: Vec<f64> = (0..mesh.n_faces()).map(|f| centroid(f)[axis]).collect();
    along.sort_by(f64::total_cmp);
    let (lo, hi) = (along[along.len() * 3 / 10], along[along.len() * 7 / 10]);
    (0..mesh.n_faces())
        .map(|f| {
            let x = centroid(f)[axis];
            if x < lo {
                4
            } else if x < hi {
                9
            } else {
                2
            }
        })
        .collect()
}

#[test]
fn a_segmentation_reaches_the_other_wolf_with_the_source_ids() {
    let src = modlat_io::read_mesh(&fixture("wolf0.off")).unwrap();
    let labels = three_parts(&src);
    let seg = scratch("wolf0.seg");
    modlat_io::write_segmentation(&seg, &labels).unwrap();
    let out = scratch("wolf1.seg");
    let ply = scratch("wolf1.ply");
    let run = Command::new(env!("CARGO_BIN_EXE_modlat"))
        .args([
            "transfer-seg",
            fixture("wolf0.off").to_str().unwrap(),
            fixture("wolf1.off").to_str().unwrap(),
            "--labels",
            seg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--ply",
            ply.to_str().unwrap(),
            "--eigs",
            "40",
            "--fmap-k",
            "30",
            "--train",
            "hks:20,wks:20",
            "--json",
        ])
        .output()
        .expect("modlat runs");
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(summary["labels"], serde_json::json!([2, 4, 9]));
    let got = modlat_io::read_segmentation(&out).unwrap();
    assert_eq!(got.len(), labels.len());
    // Only the source's ids appear, and the partition matches the truth (the
    // same faces, identity correspondence) far better than chance.
    assert!(got.iter().all(|l| [2, 4, 9].contains(l)));
    let s = segmentation_scores(&got, &labels, None).unwrap();
    eprintln!("wolf0 -> wolf1 point-map transfer: {s:?}");
    assert!(s.rand_index_error < 0.15, "{s:?}");
    assert!(ply.is_file());
    // A label file of the wrong length is refused with both counts.
    modlat_io::write_segmentation(&seg, &labels[1..]).unwrap();
    let bad = Command::new(env!("CARGO_BIN_EXE_modlat"))
        .args([
            "transfer-seg",
            fixture("wolf0.off").to_str().unwrap(),
            fixture("wolf1.off").to_str().unwrap(),
            "--labels",
            seg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--eigs",
            "40",
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("8683 labels") && err.contains("8684 faces"), "{err}");
}

/// PSB Plier 201 → 202 (about 4.5k vertices each) with the default route
/// (the non-rigid extrinsic map of `deform`, boundary refinement): the
/// transferred labels are scored against the three human segmentations of
/// 202. The bound sits between what the route reaches and chance: the
/// humans among themselves are near 0.05 on pliers, a labelling of a single
/// part scores the share of face pairs the humans separate (above 0.5 here).
#[test]
fn a_psb_plier_segmentation_reaches_the_other_plier_close_to_the_humans() {
    let Some(data) = modlat_io::data_for_test().unwrap() else { return };
    let dir = data.join("psb/Plier");
    let out = scratch("plier202.seg");
    let run = Command::new(env!("CARGO_BIN_EXE_modlat"))
        .args([
            "transfer-seg",
            dir.join("201.off").to_str().unwrap(),
            dir.join("202.off").to_str().unwrap(),
            "--labels",
            dir.join("seg/201_0.seg").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--eigs",
            "40",
            "--zoomout-to",
            "40",
            "--train",
            "hks:20,wks:20,curv:10",
            "--json",
        ])
        .output()
        .expect("modlat runs");
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let got = modlat_io::read_segmentation(&out).unwrap();
    let source = modlat_io::read_segmentation(&dir.join("seg/201_0.seg")).unwrap();
    assert!(got.iter().all(|l| source.contains(l)), "only the source's ids");
    let mut errors = Vec::new();
    for h in 0..3 {
        let truth = modlat_io::read_segmentation(&dir.join(format!("seg/202_{h}.seg"))).unwrap();
        let s = segmentation_scores(&got, &truth, None).unwrap();
        let one_part = segmentation_scores(&vec![0; truth.len()], &truth, None).unwrap();
        assert!(one_part.rand_index_error > 0.5, "{one_part:?}");
        errors.push(s.rand_index_error);
    }
    let mean = errors.iter().sum::<f64>() / 3.0;
    eprintln!("Plier 201 -> 202: Rand index error {errors:?}, mean {mean:.3}");
    assert!(mean < 0.15, "{errors:?}");
}
