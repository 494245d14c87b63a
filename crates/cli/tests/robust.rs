//! `--laplacian robust` end to end: a non-manifold mesh and a point cloud go through
//! `modlat build` and `modlat transfer`, and the transferred function agrees with the truth.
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

fn wolf(name: &str) -> modlat_mesh::TriMesh {
    modlat_io::read_mesh(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(name)).unwrap()
}

#[test]
fn robust_laplacian_builds_and_transfers_a_non_manifold_mesh_and_a_point_cloud() {
    // Source: wolf0 with every 7th face repeated (edges with three and four faces) and every 11th
    // face flipped (inconsistent orientation): non-manifold, so only the robust Laplacian fits it.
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
