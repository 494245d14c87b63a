//! `--laplacian robust` end to end: a non-manifold mesh and a point cloud go through
//! `modlat build` and `modlat transfer`, and the transferred function agrees with the truth;
//! `modlat pointmap` and `modlat eval-transfer` take the same flag, `modlat transfer-seg` refuses a
//! point cloud.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn modlat(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_modlat")).args(args).output().expect("modlat runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("modlat-robust-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(name)
}

fn wolf(name: &str) -> modlat_mesh::TriMesh {
    modlat_io::read_mesh(&fixture(name)).unwrap()
}

/// wolf0 with every 7th face repeated (edges with three and four faces) and every 11th face
/// flipped (inconsistent orientation), written as OFF: non-manifold, so only the robust
/// Laplacian fits it.
fn nonmanifold_wolf0() -> PathBuf {
    let w0 = wolf("wolf0.off");
    let mut faces: Vec<[usize; 3]> = w0.faces().to_vec();
    for (f, face) in faces.iter_mut().enumerate() {
        if f % 11 == 0 {
            face.swap(1, 2);
        }
    }
    faces.extend(w0.faces().iter().step_by(7).copied());
    let src = scratch("wolf0-nonmanifold.off");
    let mut text = format!("OFF\n{} {} 0\n", w0.n_vertices(), faces.len());
    for p in w0.positions() {
        text.push_str(&format!("{:?} {:?} {:?}\n", p[0], p[1], p[2]));
    }
    for f in &faces {
        text.push_str(&format!("3 {} {} {}\n", f[0], f[1], f[2]));
    }
    std::fs::write(&src, text).unwrap();
    let report = modlat_mesh::validate(w0.positions(), &faces);
    assert!(report.count("non_manifold_edge") > 0, "{:?}", report);
    src
}

#[test]
fn robust_laplacian_builds_and_transfers_a_non_manifold_mesh_and_a_point_cloud() {
    let src = nonmanifold_wolf0();
    // Target: wolf1's vertices only, as a PLY point cloud (vertex i of wolf1 is vertex i of wolf0).
    let w1 = wolf("wolf1.off");
    let dst = scratch("wolf1-cloud.ply");
    let mut ply = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\nend_header\n",
        w1.n_vertices()
    );
    for p in w1.positions() {
        ply.push_str(&format!("{:?} {:?} {:?}\n", p[0], p[1], p[2]));
    }
    std::fs::write(&dst, ply).unwrap();

    let (a, b) = (scratch("nm.mlsm"), scratch("cloud.mlsm"));
    let (a_s, b_s) = (a.to_str().unwrap(), b.to_str().unwrap());
    let spec = "hks:16,wks:16";
    let common = ["--eigs", "60", "--laplacian", "robust"];
    let out = modlat(&[&["build", src.to_str().unwrap(), "--spec", spec, "--out", a_s][..], &common].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    let out = modlat(&[&["build", dst.to_str().unwrap(), "--spec-from", a_s, "--out", b_s][..], &common].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    // The cotangent Laplacian refuses the point cloud, naming the file.
    let out = modlat(&["build", dst.to_str().unwrap(), "--spec-from", a_s, "--eigs", "60", "--out", b_s]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("the mesh has no faces"), "{}", stderr(&out));

    // Held-out functions: HKS at three scales between the training ones, resolved on the source
    // and computed on both shapes with the robust Laplacian (the library, in process). The
    // vertex correspondence is the identity, so the target's own values are the truth.
    let robust = modlat::ShapeConfig { laplacian: modlat::laplace::LaplacianKind::Robust };
    let sa = modlat::Shape::load_config(&src, 60, &robust).unwrap();
    let sb = modlat::Shape::load_config(&dst, 60, &robust).unwrap();
    let held_out = sa.resolve("hks:3").unwrap();
    let (fa, fb) = (sa.descriptors(&held_out).unwrap(), sb.descriptors(&held_out).unwrap());
    let (n, m) = (fa.values.nrows(), fa.values.ncols());
    let input = scratch("hks.npy");
    let flat = |d: &modlat::Descriptors| {
        (0..n).flat_map(|i| (0..m).map(move |j| (i, j))).map(|(i, j)| d.values[(i, j)]).collect::<Vec<f64>>()
    };
    modlat_io::write_npy(&input, &modlat_io::NpyArray::matrix(n, m, flat(&fa)).unwrap()).unwrap();
    let g = scratch("hks_moved.npy");
    let out = modlat(&[
        "transfer",
        "--from",
        a_s,
        "--to",
        b_s,
        "--input",
        input.to_str().unwrap(),
        "--out",
        g.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let moved = modlat_io::read_npy(&g).unwrap();
    assert_eq!(moved.shape, vec![w1.n_vertices(), m]);
    assert!(moved.data.iter().all(|v| v.is_finite()));
    let (source, truth) = (flat(&fa), flat(&fb));
    for j in 0..m {
        let col = |v: &[f64]| (0..n).map(|i| v[i * m + j]).collect::<Vec<f64>>();
        let (x, t, s) = (col(&moved.data), col(&truth), col(&source));
        let err = x.iter().zip(&t).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
        let base = s.iter().zip(&t).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
        let norm = t.iter().map(|a| a * a).sum::<f64>().sqrt();
        eprintln!("column {j}: relative error {:.4}, identity {:.4}", err / norm, base / norm);
        // The point cloud's Laplacian is not the mesh's (its low eigenvalues are ~10 % apart on
        // the wolf, see docs/benchmarks.md), so the truth itself is 20–45 % from the source
        // values: the transport must end no farther from it than the source is.
        assert!(err / norm < 0.6, "column {j}: relative error {}", err / norm);
        assert!(err <= 1.1 * base, "column {j}: transported {err} vs identity {base}");
    }
}

#[test]
fn robust_laplacian_reaches_pointmap_eval_transfer_and_transfer_seg() {
    let src = nonmanifold_wolf0();
    let w1 = fixture("wolf1.off");
    let (src_s, w1_s) = (src.to_str().unwrap(), w1.to_str().unwrap());
    // A point map from the non-manifold wolf0 to wolf1 (vertex i of one is vertex i of the
    // other): most images land near their true vertex. A random map lands at the mean pairwise
    // distance, about a third of the wolf's height.
    let map = scratch("nm-to-wolf1.txt");
    let out = modlat(&[
        "pointmap",
        src_s,
        w1_s,
        "--out",
        map.to_str().unwrap(),
        "--laplacian",
        "robust",
        "--k",
        "30",
        "--k-max",
        "60",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let images: Vec<usize> =
        std::fs::read_to_string(&map).unwrap().lines().map(|l| l.trim().parse::<usize>().unwrap() - 1).collect();
    let b = wolf("wolf1.off");
    assert_eq!(images.len(), b.n_vertices());
    let dist = |i: usize, j: usize| {
        let (p, q) = (b.positions()[i], b.positions()[j]);
        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
    };
    let mean = images.iter().enumerate().map(|(i, &j)| dist(i, j)).sum::<f64>() / images.len() as f64;
    let n = b.n_vertices();
    let random = (0..n).map(|i| dist(i, (i * 7919 + 13) % n)).sum::<f64>() / n as f64;
    eprintln!("mean error {mean:.3}, random map {random:.3}");
    assert!(mean < 0.1 * random, "mean error {mean} against {random} for a random map");

    // eval-transfer reads both meshes with the robust Laplacian: held-out HKS carried well.
    let gt = scratch("identity.gt");
    std::fs::write(&gt, (1..=n).map(|i| format!("{i}\n")).collect::<String>()).unwrap();
    let out = modlat(&[
        "eval-transfer",
        src_s,
        w1_s,
        "--laplacian",
        "robust",
        "--eigs",
        "60",
        "--train",
        "hks:16,wks:16",
        "--gt",
        gt.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (ce, baseline) =
        (json["held_out"]["ce"]["mean"].as_f64().unwrap(), json["held_out"]["baseline"]["mean"].as_f64().unwrap());
    eprintln!("held-out CE {ce:.3} %, identity {baseline:.3} %");
    // The identity (the source values read on the target) is the baseline to beat.
    assert!(ce < 0.5 * baseline, "held-out CE {ce} % against the identity's {baseline} %");

    // A point cloud has no faces to carry per-face labels to: refused, naming the file.
    let cloud = scratch("wolf1-cloud-only.off");
    let mut text = format!("OFF\n{} 0 0\n", b.n_vertices());
    for p in b.positions() {
        text.push_str(&format!("{:?} {:?} {:?}\n", p[0], p[1], p[2]));
    }
    std::fs::write(&cloud, text).unwrap();
    let labels = scratch("wolf0.seg");
    let a = wolf("wolf0.off");
    std::fs::write(&labels, (0..a.n_faces()).map(|f| format!("{}\n", f % 2)).collect::<String>()).unwrap();
    let out = modlat(&[
        "transfer-seg",
        fixture("wolf0.off").to_str().unwrap(),
        cloud.to_str().unwrap(),
        "--labels",
        labels.to_str().unwrap(),
        "--out",
        scratch("cloud.seg").to_str().unwrap(),
        "--laplacian",
        "robust",
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(stderr(&out).contains("has no faces: segmentation transfer needs meshes"), "{}", stderr(&out));
}
