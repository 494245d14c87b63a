//! `modlat collection add|map|transfer|sync` end to end on the fixture
//! wolves (TOSCA wolf0 and wolf1 share their connectivity: the identity is
//! the ground truth) and a third member, wolf0 with its vertices in a known
//! shuffled order (its true map to wolf1 is that order).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn modlat(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_modlat")).args(args).output().expect("modlat runs")
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(name)
}

fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("modlat-collection-maps-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn ok(out: &Output) -> String {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Mean Euclidean distance on wolf1 between each image and its true image, relative to √area.
fn error(images: &[usize], truth: &[usize]) -> f64 {
    let mesh = modlat_io::read_mesh(&fixture("wolf1.off")).unwrap();
    let p = mesh.positions();
    let total: f64 = images.iter().zip(truth).map(|(&i, &t)| modlat_mesh::norm(modlat_mesh::sub(p[i], p[t]))).sum();
    total / images.len() as f64 / mesh.total_area().sqrt()
}

/// A permutation of `n` (a fixed multiplicative shuffle).
fn shuffle(n: usize) -> Vec<usize> {
    (0..n).map(|i| (i * 2741 + 17) % n).collect()
}

#[test]
fn maps_and_transfers_through_a_collection_of_wolves_follow_the_truth() {
    let dir = scratch("wolves");
    let coll = dir.join("coll");
    let c = coll.to_str().unwrap();
    // wolf0 with vertex i of the new file at old vertex order[i].
    let wolf0 = modlat_io::read_mesh(&fixture("wolf0.off")).unwrap();
    let n = wolf0.positions().len();
    let order = shuffle(n);
    let mut inverse = vec![0; n];
    for (i, &o) in order.iter().enumerate() {
        inverse[o] = i;
    }
    let positions = order.iter().map(|&o| wolf0.positions()[o]).collect();
    let faces = wolf0.faces().iter().map(|f| [inverse[f[0]], inverse[f[1]], inverse[f[2]]]).collect();
    let shuffled = dir.join("wolfs.off");
    modlat_io::write_off(&shuffled, &modlat_mesh::TriMesh::new(positions, faces).unwrap()).unwrap();

    let (w0, w1) = (fixture("wolf0.off"), fixture("wolf1.off"));
    let out = ok(&modlat(&[
        "collection",
        "add",
        c,
        w0.to_str().unwrap(),
        w1.to_str().unwrap(),
        "--spec",
        "hks:4,wks:4",
        "--eigs",
        "130",
    ]));
    assert!(out.contains("synced 2 members jointly"), "{out}");
    let out = ok(&modlat(&["collection", "add", c, shuffled.to_str().unwrap(), "--eigs", "130"]));
    assert!(out.contains("basis from 2 pairwise maps"), "{out}");

    // wolf0 → wolf1: near the identity, far from chance.
    let map = dir.join("w0_w1.txt");
    let summary: serde_json::Value = serde_json::from_str(&ok(&modlat(&[
        "collection",
        "map",
        c,
        "wolf0",
        "wolf1",
        "--out",
        map.to_str().unwrap(),
        "--json",
    ])))
    .unwrap();
    let images = modlat_io::read_index_map(&map).unwrap();
    assert_eq!(images.len(), n);
    assert!(images.iter().all(|&i| i < n));
    let identity: Vec<usize> = (0..n).collect();
    let e = error(&images, &identity);
    eprintln!("wolf0 → wolf1: {e:.4}");
    assert!(e < 0.01, "wolf0 → wolf1: mean error {e} of √area");
    assert!(error(&shuffle(n), &identity) > 10.0 * e);
    let confidence = summary["confidence"].as_f64().unwrap();
    assert!(confidence > 0.0 && confidence <= 1.0, "{summary}");
    assert!(summary["cycle_error"].as_f64().unwrap() < 0.05, "{summary}");

    // The shuffled wolf0 → wolf1: vertex i's true image is order[i].
    let map_s = dir.join("ws_w1.txt");
    ok(&modlat(&["collection", "map", c, "wolfs", "wolf1", "--out", map_s.to_str().unwrap()]));
    let images_s = modlat_io::read_index_map(&map_s).unwrap();
    let e = error(&images_s, &order);
    eprintln!("wolfs → wolf1: {e:.4}");
    assert!(e < 0.01, "wolfs → wolf1: mean error {e} of √area");

    // Transfer wolf1 → wolfs of two functions (the vertex index, a constant)
    // is the pull-back along the collection map wolfs → wolf1.
    let input = dir.join("f.npy");
    let f: Vec<f64> = (0..n).flat_map(|v| [v as f64, 2.5]).collect();
    modlat_io::write_npy(&input, &modlat_io::NpyArray::new(vec![n, 2], f).unwrap()).unwrap();
    let moved = dir.join("g.npy");
    ok(&modlat(&[
        "collection",
        "transfer",
        c,
        "--from",
        "wolf1",
        "--to",
        "wolfs",
        "--input",
        input.to_str().unwrap(),
        "--out",
        moved.to_str().unwrap(),
    ]));
    let g = modlat_io::read_npy(&moved).unwrap();
    assert_eq!(g.shape, vec![n, 2]);
    for (v, &i) in images_s.iter().enumerate() {
        assert_eq!((g.data[2 * v], g.data[2 * v + 1]), (i as f64, 2.5), "vertex {v}");
    }

    // A sync is the next generation; the maps stay near the truth.
    let synced: serde_json::Value = serde_json::from_str(&ok(&modlat(&["collection", "sync", c, "--json"]))).unwrap();
    assert_eq!(synced["members"], 3);
    assert!(synced["generation"].as_u64().unwrap() >= 2, "{synced}");
    ok(&modlat(&["collection", "map", c, "wolfs", "wolf1", "--out", map_s.to_str().unwrap()]));
    let e = error(&modlat_io::read_index_map(&map_s).unwrap(), &order);
    assert!(e < 0.01, "after sync, wolfs → wolf1: mean error {e} of √area");
    let check = modlat(&["collection", "check", c]);
    assert!(check.status.success(), "{}", String::from_utf8_lossy(&check.stdout));

    // Clear errors: an unknown member, functions of the wrong size.
    let out = modlat(&["collection", "map", c, "wolf0", "nobody", "--out", map.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no shape named 'nobody'"));
    let short = dir.join("short.npy");
    modlat_io::write_npy(&short, &modlat_io::NpyArray::new(vec![10], vec![0.0; 10]).unwrap()).unwrap();
    let out = modlat(&[
        "collection",
        "transfer",
        c,
        "--from",
        "wolf1",
        "--to",
        "wolf0",
        "--input",
        short.to_str().unwrap(),
        "--out",
        moved.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("10") && err.contains(&n.to_string()), "{err}");
}

/// Landmark error of a map of FAUST_r shape `a` → `b` (their `.vts` lines
/// correspond): mean Euclidean distance on `b` between the image of each of
/// `a`'s landmarks and `b`'s own, over √area of `b`.
fn landmark_error(faust: &Path, a: &str, b: &str, images: &[usize]) -> f64 {
    let la = modlat_io::read_index_map(&faust.join("corres").join(format!("{a}.vts"))).unwrap();
    let lb = modlat_io::read_index_map(&faust.join("corres").join(format!("{b}.vts"))).unwrap();
    let mesh = modlat_io::read_mesh(&faust.join(format!("{b}.off"))).unwrap();
    let p = mesh.positions();
    let total: f64 = la.iter().zip(&lb).map(|(&x, &y)| modlat_mesh::norm(modlat_mesh::sub(p[images[x]], p[y]))).sum();
    total / la.len() as f64 / mesh.total_area().sqrt()
}

/// FAUST_r as a user grows a collection: ten shapes added at once (their
/// pairwise maps and a joint solve), then two more one at a time (each
/// with its maps to a few members and its basis solved with the others
/// fixed); the collection's maps follow the ground truth.
#[test]
fn faust_ten_at_once_then_two_one_at_a_time_map_near_the_truth() {
    let Some(data) = modlat_io::data_for_test().unwrap_or_else(|e| panic!("{e}")) else { return };
    let faust = data.join("faust_5k");
    let root = scratch("faust");
    let dir = root.join("coll");
    let c = dir.to_str().unwrap();
    // Every eighth shape: all ten subjects, in different poses.
    let names: Vec<String> = (0..12).map(|i| format!("tr_reg_{:03}", 8 * i)).collect();
    let paths: Vec<String> =
        names.iter().map(|n| faust.join(format!("{n}.off")).to_str().unwrap().to_string()).collect();
    let small = ["--eigs", "130", "--near", "2", "--spread", "1"];
    let mut args = vec!["collection", "add", c];
    args.extend(paths[..10].iter().map(String::as_str));
    args.extend(["--spec", "hks:8,wks:8"]);
    args.extend(small);
    let out = ok(&modlat(&args));
    assert!(out.contains("synced 10 members jointly"), "{out}");
    for p in &paths[10..] {
        let out = ok(&modlat(&["collection", "add", c, p, "--eigs", "130"]));
        assert!(out.contains("basis from"), "{out}");
    }
    let mut errors = Vec::new();
    for (a, b) in [(10, 0), (11, 4), (3, 11), (7, 2)] {
        let map = root.join(format!("{a}_{b}.txt"));
        ok(&modlat(&["collection", "map", c, &names[a], &names[b], "--out", map.to_str().unwrap()]));
        let images = modlat_io::read_index_map(&map).unwrap();
        let e = landmark_error(&faust, &names[a], &names[b], &images);
        eprintln!("{} → {}: {e:.4}", names[a], names[b]);
        errors.push(e);
    }
    // Chance: every landmark sent to one vertex of the target.
    let n0 = modlat_io::read_mesh(&faust.join(format!("{}.off", names[10]))).unwrap().positions().len();
    let chance = landmark_error(&faust, &names[10], &names[0], &vec![0; n0]);
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(mean < 0.05 && chance > 10.0 * mean, "collection maps {errors:?} (chance {chance:.3})");
}
