//! `modlat pointmap` end to end on the fixture wolves (TOSCA wolf0 → wolf1,
//! shared connectivity: the identity is the ground truth).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn modlat(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_modlat")).args(args).output().expect("modlat runs")
}

fn fixture(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(name).display().to_string()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("modlat-pointmap-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Mean Euclidean distance on wolf1 between each vertex's image and the vertex
/// itself (the true image), relative to √area.
fn identity_error(images: &[usize]) -> f64 {
    let mesh = modlat_io::read_mesh(Path::new(&fixture("wolf1.off"))).unwrap();
    let p = mesh.positions();
    let total: f64 = images.iter().enumerate().map(|(v, &i)| modlat_mesh::norm(modlat_mesh::sub(p[i], p[v]))).sum();
    total / images.len() as f64 / mesh.total_area().sqrt()
}

#[test]
fn the_default_method_maps_wolf0_onto_wolf1_near_the_identity() {
    let out_path = scratch("wolf0_wolf1.vts");
    let ply_dir = scratch("ply");
    let out = modlat(&[
        "pointmap",
        &fixture("wolf0.off"),
        &fixture("wolf1.off"),
        "--out",
        out_path.to_str().unwrap(),
        "--ply",
        ply_dir.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["method"], "shells");
    // A correct map of two poses of one shape is trusted, and says so.
    let confidence = summary["confidence"]["value"].as_f64().unwrap();
    assert!(confidence > 0.5 && confidence <= 1.0, "confidence {confidence}");
    assert_eq!(summary["low_confidence"], false);
    // Both pictures exist, are PLYs of the two meshes, and carry per-vertex colours.
    for (name, vertices) in [("wolf0.src.ply", 4344), ("wolf1.dst.ply", 4344)] {
        let path = ply_dir.join(name);
        let head = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let head = String::from_utf8_lossy(&head[..400.min(head.len())]).to_string();
        assert!(head.contains(&format!("element vertex {vertices}")), "{head}");
        assert!(head.contains("property uchar red"), "{head}");
    }
    // The file is the .vts convention: 1-based, one line per source vertex.
    let images = modlat_io::read_index_map(&out_path).unwrap();
    assert_eq!(images.len(), 4344);
    assert!(images.iter().all(|&i| i < 4344));
    let exact = images.iter().enumerate().filter(|(v, i)| v == *i).count() as f64 / images.len() as f64;
    let error = identity_error(&images);
    assert!(error < 0.02, "mean error {error} of √area (exact on {exact})");
    // Chance (a fixed shift of the indices) is far worse.
    let shifted: Vec<usize> = (0..4344).map(|v| (v * 7919 + 13) % 4344).collect();
    assert!(identity_error(&shifted) > 20.0 * error.max(1e-3));
}

#[test]
fn a_method_typo_lists_the_choices() {
    let out = modlat(&["pointmap", &fixture("wolf0.off"), &fixture("wolf1.off"), "--out", "x", "--method", "zoomot"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    for choice in [
        "shells",
        "fmap-orient-zoomout",
        "fmap-orient-discrete",
        "pool-fmap-zoomout",
        "fmap",
        "fmap-zoomout",
        "descriptor-nn",
        "descriptor-nn-zoomout",
    ] {
        assert!(err.contains(choice), "{choice} missing from: {err}");
    }
}

#[test]
fn bad_schedules_and_missing_files_are_one_line_errors() {
    let out =
        modlat(&["pointmap", &fixture("wolf0.off"), &fixture("wolf1.off"), "--out", "x", "--k", "60", "--k-max", "40"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--k-max"));
    let out = modlat(&["pointmap", "no-such.off", &fixture("wolf1.off"), "--out", "x"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no-such.off"));
}

#[test]
fn transfer_via_pointmap_pulls_functions_back_along_the_map() {
    // Source: 4 vertices, two functions; target: 3 vertices with images 3, 1, 3 (1-based).
    let input = scratch("f.npy");
    let f = modlat_io::NpyArray::matrix(4, 2, vec![10.0, -1.0, 20.0, -2.0, 30.0, -3.0, 40.0, -4.0]).unwrap();
    modlat_io::write_npy(&input, &f).unwrap();
    let map = scratch("t2s.vts");
    std::fs::write(&map, "3\n1\n3\n").unwrap();
    let out = scratch("g.npy");
    let run = modlat(&[
        "transfer",
        "--via",
        "pointmap",
        "--map",
        map.to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let g = modlat_io::read_npy(&out).unwrap();
    assert_eq!(g.shape, vec![3, 2]);
    assert_eq!(g.data, vec![30.0, -3.0, 10.0, -1.0, 30.0, -3.0]);
    // An image beyond the source's vertices is an error naming the map.
    std::fs::write(&map, "5\n1\n2\n").unwrap();
    let bad = modlat(&[
        "transfer",
        "--via",
        "pointmap",
        "--map",
        map.to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("t2s.vts"), "{}", String::from_utf8_lossy(&bad.stderr));
    // Without --map the latent route's arguments are not asked for, --map is.
    let missing = modlat(&["transfer", "--via", "pointmap", "--input", "x.npy", "--out", "y.npy"]);
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("--map"));
}
