//! The `modlat` binary end to end: outputs numpy can read, and one-line
//! errors with a non-zero exit status on bad input.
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
    let dir = std::env::temp_dir().join(format!("modlat-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn stderr_line(out: &Output) -> String {
    let text = String::from_utf8_lossy(&out.stderr);
    text.lines().filter(|l| l.starts_with("modlat: error:")).collect::<Vec<_>>().join("\n")
}

#[test]
fn info_reports_a_clean_fixture_as_json() {
    let out = modlat(&["info", &fixture("wolf0.off"), "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["report"]["n_vertices"], 4344);
    assert_eq!(v["report"]["n_faces"], 8684);
    assert_eq!(v["report"]["problems"].as_array().unwrap().len(), 0);
}

#[test]
fn info_names_every_problem_of_a_broken_file() {
    let path = scratch("broken.off");
    std::fs::write(&path, "OFF\n5 3 0\n0 0 0\n1 0 0\nnan 1 0\n0 1 0\n7 7 7\n3 0 1 3\n3 0 1 9\n3 1 3 1\n").unwrap();
    let out = modlat(&["info", path.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "info reports, it does not fail: {}", stderr_line(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let kinds: Vec<&str> =
        v["report"]["problems"].as_array().unwrap().iter().map(|p| p["kind"].as_str().unwrap()).collect();
    for expected in ["non_finite_coordinate", "index_out_of_range", "repeated_index", "unreferenced_vertex"] {
        assert!(kinds.contains(&expected), "{expected} missing from {kinds:?}");
    }
    // --strict exits with the status its help names.
    let strict = modlat(&["info", path.to_str().unwrap(), "--strict"]);
    assert_eq!(strict.status.code(), Some(2), "{}", stderr_line(&strict));
    let clean = modlat(&["info", &fixture("wolf0.off"), "--strict"]);
    assert_eq!(clean.status.code(), Some(0));
}

#[test]
fn spectrum_writes_an_npz_with_the_documented_arrays() {
    let out_path = scratch("wolf0.npz");
    let out =
        modlat(&["spectrum", &fixture("wolf0.off"), "--eigs", "12", "--out", out_path.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", stderr_line(&out));
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(summary["max_residual"].as_f64().unwrap() <= 1e-8);
    let arrays = modlat_io::read_npz(&out_path).unwrap();
    let shape = |name: &str| arrays.iter().find(|(n, _)| n == name).map(|(_, a)| a.shape.clone());
    assert_eq!(shape("evals"), Some(vec![12]));
    assert_eq!(shape("evecs"), Some(vec![4344, 12]));
    assert_eq!(shape("mass"), Some(vec![4344]));
    assert_eq!(shape("residuals"), Some(vec![12]));
    assert!(summary.get("robust").is_none(), "the cotangent Laplacian has no flip report");
    // The robust Laplacian reports its flips; the report is the library's.
    let robust_path = scratch("wolf0-robust.npz");
    let args = ["spectrum", &fixture("wolf0.off"), "--eigs", "12", "--laplacian", "robust", "--json", "--out"];
    let out = modlat(&[&args[..], &[robust_path.to_str().unwrap()]].concat());
    assert!(out.status.success(), "{}", stderr_line(&out));
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mesh = modlat_io::read_mesh(std::path::Path::new(&fixture("wolf0.off"))).unwrap();
    let want = modlat_laplace::robust_laplacian(&mesh, &modlat_laplace::RobustOptions::default()).unwrap().report();
    assert_eq!(summary["robust"]["flips"].as_u64(), Some(want.flips as u64), "{}", summary["robust"]);
    assert_eq!(summary["robust"]["non_delaunay_edges"].as_u64(), Some(want.non_delaunay_edges as u64));
}

#[test]
fn bad_input_exits_non_zero_with_one_line_naming_the_problem() {
    let missing = modlat(&["spectrum", "/definitely/not/here.off", "--eigs", "5", "--out", "/tmp/x.npz"]);
    assert_eq!(missing.status.code(), Some(1));
    let line = stderr_line(&missing);
    assert!(line.contains("/definitely/not/here.off") && line.lines().count() == 1, "{line}");

    let nan = scratch("nan.off");
    std::fs::write(&nan, "OFF\n3 1 0\n0 0 0\n1 0 0\nnan 1 0\n3 0 1 2\n").unwrap();
    let out =
        modlat(&["spectrum", nan.to_str().unwrap(), "--eigs", "2", "--out", scratch("nan.npz").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr_line(&out).contains("vertex 2 has a non-finite coordinate"), "{}", stderr_line(&out));

    let degenerate = scratch("degenerate.off");
    std::fs::write(&degenerate, "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n2 0 0\n3 0 1 2\n3 0 1 3\n").unwrap();
    let out_npz = scratch("degenerate.npz");
    let out = modlat(&["spectrum", degenerate.to_str().unwrap(), "--eigs", "2", "--out", out_npz.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr_line(&out).contains("face 1 has zero area"), "{}", stderr_line(&out));
    assert!(!out_npz.exists(), "no output on failure");
    // Asked to, the repair drops the face and the vertex, and says which vertices survive.
    let out = modlat(&[
        "spectrum",
        degenerate.to_str().unwrap(),
        "--eigs",
        "2",
        "--out",
        out_npz.to_str().unwrap(),
        "--repair",
    ]);
    assert!(out.status.success(), "{}", stderr_line(&out));
    let arrays = modlat_io::read_npz(&out_npz).unwrap();
    let map = arrays.iter().find(|(n, _)| n == "vertex_map").map(|(_, a)| a.data.clone());
    assert_eq!(map, Some(vec![0.0, 1.0, 2.0]));

    let too_many =
        modlat(&["spectrum", &fixture("wolf0.off"), "--eigs", "5000", "--out", scratch("k.npz").to_str().unwrap()]);
    assert_eq!(too_many.status.code(), Some(1));
    assert!(stderr_line(&too_many).contains("asked for 5000 eigenpairs"), "{}", stderr_line(&too_many));
}

#[test]
fn a_spectrum_file_with_a_bad_mass_triplet_is_refused() {
    use modlat_io::{NpyArray, write_npz};
    let path = scratch("bad_spectrum.npz");
    let evals = NpyArray::vector(vec![0.0, 1.0]);
    let evecs = NpyArray::matrix(3, 2, vec![0.5; 6]).unwrap();
    let mass = NpyArray::vector(vec![1.0; 3]);
    let kind = NpyArray::vector(vec![2.0]);
    let rows = NpyArray::vector(vec![-1.0]);
    let cols = NpyArray::vector(vec![0.0]);
    let vals = NpyArray::vector(vec![1.0]);
    write_npz(
        &path,
        &[
            ("evals", &evals),
            ("evecs", &evecs),
            ("mass", &mass),
            ("mass_kind", &kind),
            ("mass_rows", &rows),
            ("mass_cols", &cols),
            ("mass_vals", &vals),
        ],
    )
    .unwrap();
    let out = modlat(&[
        "descriptors",
        &fixture("wolf0.off"),
        "--spec",
        "hks:5",
        "--spectrum",
        path.to_str().unwrap(),
        "--out",
        scratch("never.npy").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr_line(&out).contains("mass triplet (-1, 0, 1) is out of range"), "{}", stderr_line(&out));
}

#[test]
fn collection_refuses_a_duplicate_name_before_any_work() {
    let dir = scratch("collection");
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.display().to_string();
    let wolf0 = fixture("wolf0.off");
    let out = modlat(&[
        "collection",
        "add",
        &d,
        &wolf0,
        "--spec",
        "hks:6,wks:6",
        "--eigs",
        "30",
        "--k-start",
        "6",
        "--k-end",
        "12",
        "--pairwise",
        "fmap-orient-zoomout",
        "--pairwise-k",
        "10",
        "--pairwise-k-max",
        "20",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // The same name again: refused from the name alone — the path below does
    // not exist, so a refusal that read the mesh first would say so instead.
    let elsewhere = scratch("no-such-dir/wolf0.off").display().to_string();
    let out = modlat(&[
        "collection",
        "add",
        &d,
        &elsewhere,
        "--eigs",
        "30",
        "--k-start",
        "6",
        "--k-end",
        "12",
        "--pairwise",
        "fmap-orient-zoomout",
        "--pairwise-k",
        "10",
        "--pairwise-k-max",
        "20",
    ]);
    assert!(!out.status.success());
    let line = stderr_line(&out);
    assert!(line.contains("'wolf0' is already in the collection"), "{line}");
    // Two meshes of one name in one call: refused before the first is added.
    let wolf1 = fixture("wolf1.off");
    let other = scratch("wolf1.off").display().to_string();
    let out = modlat(&[
        "collection",
        "add",
        &d,
        &wolf1,
        &other,
        "--eigs",
        "30",
        "--k-start",
        "6",
        "--k-end",
        "12",
        "--pairwise",
        "fmap-orient-zoomout",
        "--pairwise-k",
        "10",
        "--pairwise-k-max",
        "20",
    ]);
    assert!(!out.status.success());
    assert!(stderr_line(&out).contains("both named 'wolf1'"), "{}", stderr_line(&out));
    let out = modlat(&["collection", "list", &d, "--json"]);
    let members: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<&str> = members.as_array().unwrap().iter().map(|m| m["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["wolf0"]);
}

/// Reads a 2-D float64 `.npy` written by modlat as (rows, cols, row-major data).
fn npy(path: &Path) -> (usize, usize, Vec<f64>) {
    let a = modlat_io::read_npy(path).unwrap();
    match a.shape.as_slice() {
        [n] => (*n, 1, a.data),
        [n, m] => (*n, *m, a.data),
        other => panic!("shape {other:?}"),
    }
}

#[test]
fn build_transfer_and_descriptors_run_end_to_end_and_agree_with_the_truth() {
    // wolf0 and wolf1 share their vertex order: the truth of a transfer is the
    // target's own descriptor.
    let (a, b) = (scratch("e2e_wolf0.mlsm"), scratch("e2e_wolf1.mlsm"));
    let (a_s, b_s) = (a.to_str().unwrap(), b.to_str().unwrap());
    let out =
        modlat(&["build", &fixture("wolf0.off"), "--spec", "hks:16,wks:16", "--eigs", "60", "--out", a_s, "--json"]);
    assert!(out.status.success(), "{}", stderr_line(&out));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["n_descriptors"], 32);
    let out = modlat(&["build", &fixture("wolf1.off"), "--spec-from", a_s, "--eigs", "60", "--out", b_s]);
    assert!(out.status.success(), "{}", stderr_line(&out));
    // Held-out descriptor: HKS at a scale between the training ones, computed
    // at the source's resolved scales on both shapes (raw values).
    let (fa, fb) = (scratch("e2e_f0.npy"), scratch("e2e_f1.npy"));
    let out = modlat(&[
        "descriptors",
        &fixture("wolf0.off"),
        "--spec",
        "hks:3",
        "--eigs",
        "60",
        "--out",
        fa.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr_line(&out));
    let names = scratch("e2e_names.json");
    let out = modlat(&[
        "descriptors",
        &fixture("wolf0.off"),
        "--spec",
        "hks:3",
        "--eigs",
        "60",
        "--out",
        scratch("x.npy").to_str().unwrap(),
        "--names",
        names.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr_line(&out));
    let g = scratch("e2e_g.npy");
    let out = modlat(&[
        "transfer",
        "--from",
        a_s,
        "--to",
        b_s,
        "--input",
        fa.to_str().unwrap(),
        "--out",
        g.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr_line(&out));
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["range"], "mapped_back_to_input");
    assert_eq!(summary["functions"], 3);
    // Truth: the same spec resolved on wolf0, computed on wolf1.
    let out = modlat(&[
        "descriptors",
        &fixture("wolf1.off"),
        "--resolved",
        names.to_str().unwrap(),
        "--eigs",
        "60",
        "--out",
        fb.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr_line(&out));
    let ((n, m, moved), (_, _, truth), (_, _, source)) = (npy(&g), npy(&fb), npy(&fa));
    assert_eq!((n, m), (4344, 3));
    for j in 0..m {
        let col = |v: &[f64]| (0..n).map(|i| v[i * m + j]).collect::<Vec<f64>>();
        let (x, t, s) = (col(&moved), col(&truth), col(&source));
        let err = x.iter().zip(&t).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
        let base = s.iter().zip(&t).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
        let norm = s.iter().map(|a| a * a).sum::<f64>().sqrt();
        // Carried within 10 % of the function, and no farther from the truth
        // than the source function itself is where the poses make them differ
        // by more than 1 % (large-time HKS barely changes with the pose).
        assert!(err / norm < 0.10, "column {j}: relative error {}", err / norm);
        assert!(err <= base.max(0.01 * norm), "column {j}: transported {err} vs identity {base}");
    }
}

#[test]
fn each_command_takes_only_its_own_flags_and_enum_typos_list_the_choices() {
    let a = scratch("flags_wolf0.mlsm");
    // `transfer` has no module-build flag.
    let out = modlat(&[
        "transfer",
        "--from",
        a.to_str().unwrap(),
        "--to",
        "x",
        "--input",
        "x",
        "--out",
        "x",
        "--max-rank",
        "5",
    ]);
    assert_eq!(out.status.code(), Some(2), "clap usage error");
    assert!(String::from_utf8_lossy(&out.stderr).contains("--max-rank"));
    // `build` has no solver flag.
    let out = modlat(&["build", &fixture("wolf0.off"), "--spec", "hks:4", "--out", "x", "--solver", "lm"]);
    assert_eq!(out.status.code(), Some(2));
    // A misspelt enum value names the choices.
    let out = modlat(&["build", &fixture("wolf0.off"), "--spec", "hks:4", "--out", "x", "--svd", "qr"]);
    let text = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && text.contains("gram") && text.contains("direct"), "{text}");
}

#[test]
fn eval_transfer_runs_end_to_end_and_refuses_to_assume_the_identity_across_face_lists() {
    let out = modlat(&[
        "eval-transfer",
        &fixture("wolf0.off"),
        &fixture("wolf1.off"),
        "--train",
        "hks:16,wks:16",
        "--test",
        "holdout:4",
        "--eigs",
        "60",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr_line(&out));
    let e: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let ce = e["held_out"]["ce"]["mean"].as_f64().unwrap();
    let baseline = e["held_out"]["baseline"]["mean"].as_f64().unwrap();
    assert!(ce < baseline / 2.0, "held-out CE {ce} % vs identity {baseline} %");
    // Same vertex count, another face list: the identity is not assumed.
    let text = std::fs::read_to_string(fixture("wolf1.off")).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let header: Vec<usize> = lines[1].split_whitespace().map(|t| t.parse().unwrap()).collect();
    let first_face = 2 + header[0];
    let (f0, f1) = (lines[first_face].clone(), lines[first_face + 1].clone());
    lines[first_face] = f1;
    lines[first_face + 1] = f0;
    let shuffled = scratch("wolf1_faces_swapped.off");
    std::fs::write(&shuffled, lines.join("\n") + "\n").unwrap();
    let out = modlat(&[
        "eval-transfer",
        &fixture("wolf0.off"),
        shuffled.to_str().unwrap(),
        "--train",
        "hks:8",
        "--test",
        "hks:2",
        "--eigs",
        "20",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr_line(&out).contains("--gt"), "{}", stderr_line(&out));
}

#[test]
fn a_module_of_another_spec_is_refused_with_the_way_to_build_corresponding_ones() {
    let (a, b) = (scratch("spec_a.mlsm"), scratch("spec_b.mlsm"));
    for (mesh, out) in [("wolf0.off", &a), ("wolf1.off", &b)] {
        let o = modlat(&["build", &fixture(mesh), "--spec", "hks:6", "--eigs", "30", "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr_line(&o));
    }
    let f = scratch("spec_f.npy");
    let o = modlat(&[
        "descriptors",
        &fixture("wolf0.off"),
        "--spec",
        "hks:1",
        "--eigs",
        "30",
        "--out",
        f.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let o = modlat(&[
        "transfer",
        "--from",
        a.to_str().unwrap(),
        "--to",
        b.to_str().unwrap(),
        "--input",
        f.to_str().unwrap(),
        "--out",
        scratch("spec_g.npy").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr_line(&o).contains("--spec-from"), "{}", stderr_line(&o));
}

#[test]
fn the_demo_runs_and_ends_on_what_is_carried() {
    let dir = scratch("demo");
    let out = modlat(&["demo", "--eigs", "60", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr_line(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let carried = stdout.lines().position(|l| l.starts_with("carried:")).expect("a 'carried:' line");
    let not_carried = stdout.lines().position(|l| l.starts_with("not carried:")).expect("a 'not carried:' line");
    assert!(not_carried < carried, "{stdout}");
    for file in ["heldout_transported.ply", "region_truth.ply", "transfer.json"] {
        assert!(dir.join(file).is_file(), "{file} missing");
    }
    // No pointer to documents outside the repository.
    assert!(!stdout.contains(concat!("shared", "/docs")), "{stdout}");
}

/// `collection add` wrote `<name>.mlsm` with a plain `std::fs::write`: an add
/// interrupted part-way left a truncated module file behind. Module files are
/// now written to a temporary file and renamed, and listed by a journal
/// record only after that; a failing shape after a good one leaves the good
/// one listed and readable, the failing one absent and no temporary file.
#[test]
fn failed_collection_add_leaves_the_previous_state_readable() {
    let dir = scratch("collection-atomic");
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.display().to_string();
    let out = modlat(&[
        "collection",
        "add",
        &d,
        &fixture("wolf0.off"),
        "--spec",
        "hks:6,wks:6",
        "--eigs",
        "30",
        "--k-start",
        "6",
        "--k-end",
        "12",
        "--pairwise",
        "fmap-orient-zoomout",
        "--pairwise-k",
        "10",
        "--pairwise-k-max",
        "20",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // The module file of the next shape cannot be written: its name is taken
    // by a non-empty directory.
    let blocked = scratch("blocked.off");
    std::fs::copy(fixture("wolf1.off"), &blocked).unwrap();
    std::fs::create_dir_all(dir.join("blocked.mlsm/keep")).unwrap();
    let out = modlat(&[
        "collection",
        "add",
        &d,
        &fixture("wolf1.off"),
        blocked.to_str().unwrap(),
        "--eigs",
        "30",
        "--k-start",
        "6",
        "--k-end",
        "12",
        "--pairwise",
        "fmap-orient-zoomout",
        "--pairwise-k",
        "10",
        "--pairwise-k-max",
        "20",
    ]);
    assert!(!out.status.success());
    assert!(stderr_line(&out).contains("blocked.mlsm"), "{}", stderr_line(&out));
    // wolf1 (before the failure) is in, blocked is not, and nothing half-written remains.
    let out = modlat(&["collection", "list", &d, "--json"]);
    assert!(out.status.success(), "{}", stderr_line(&out));
    let members: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<&str> = members.as_array().unwrap().iter().map(|m| m["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["wolf0", "wolf1"]);
    let leftovers: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    assert!(dir.join("blocked.mlsm/keep").is_dir());
    let store = modlat_collection::CollectionDir::new(&dir);
    let collection = store.read().unwrap();
    for name in ["wolf0", "wolf1"] {
        let module = store.module(&collection, name).unwrap();
        assert_eq!(module.n_vertices(), 4344);
    }
    let out = modlat(&["collection", "check", &d]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stdout));
}

#[test]
fn modules_from_plain_sample_matrices_transfer_held_out_functions() {
    // Two 1-D domains (120 and 90 samples) carrying the same family of
    // pulses: a pulse centred at s on one is the pulse at s on the other.
    let pulses = |n: usize, centres: &[f64]| {
        let mut data = vec![0.0; n * centres.len()];
        for i in 0..n {
            let x = i as f64 / (n - 1) as f64;
            for (j, c) in centres.iter().enumerate() {
                data[i * centres.len() + j] = (-(x - c).powi(2) / 0.01).exp();
            }
        }
        modlat_io::NpyArray::matrix(n, centres.len(), data).unwrap()
    };
    let train: Vec<f64> = (0..16).map(|j| 0.1 + 0.05 * j as f64).collect();
    let test = [0.325, 0.575];
    let files: Vec<PathBuf> = ["s_a.npy", "s_b.npy", "s_f.npy", "s_truth.npy"].iter().map(|f| scratch(f)).collect();
    modlat_io::write_npy(&files[0], &pulses(120, &train)).unwrap();
    modlat_io::write_npy(&files[1], &pulses(90, &train)).unwrap();
    modlat_io::write_npy(&files[2], &pulses(120, &test)).unwrap();
    modlat_io::write_npy(&files[3], &pulses(90, &test)).unwrap();
    let (a, b) = (scratch("s_a.mlsm"), scratch("s_b.mlsm"));
    for (input, out) in [(&files[0], &a), (&files[1], &b)] {
        let o =
            modlat(&["build", "--samples", input.to_str().unwrap(), "--key", "pulses", "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr_line(&o));
    }
    let g = scratch("s_g.npy");
    let o = modlat(&[
        "transfer",
        "--from",
        a.to_str().unwrap(),
        "--to",
        b.to_str().unwrap(),
        "--input",
        files[2].to_str().unwrap(),
        "--out",
        g.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr_line(&o));
    let ((n, m, moved), (_, _, truth)) = (npy(&g), npy(&files[3]));
    assert_eq!((n, m), (90, 2));
    for j in 0..m {
        let err: f64 = (0..n).map(|i| (moved[i * m + j] - truth[i * m + j]).powi(2)).sum::<f64>().sqrt();
        let norm: f64 = (0..n).map(|i| truth[i * m + j].powi(2)).sum::<f64>().sqrt();
        assert!(err / norm < 0.25, "pulse {j}: relative error {}", err / norm);
    }
    // A mesh module and a samples module do not correspond.
    let mesh_module = scratch("s_mesh.mlsm");
    let o = modlat(&[
        "build",
        &fixture("wolf0.off"),
        "--spec",
        "hks:4",
        "--eigs",
        "20",
        "--out",
        mesh_module.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let o = modlat(&[
        "transfer",
        "--from",
        a.to_str().unwrap(),
        "--to",
        mesh_module.to_str().unwrap(),
        "--input",
        files[2].to_str().unwrap(),
        "--out",
        g.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn help_is_plain_text_without_rustdoc_links() {
    // Clap takes the help from doc comments: an intra-doc link ([`Type`]) there would be printed as is.
    for command in
        ["info", "spectrum", "descriptors", "demo", "build", "transfer", "eval-transfer", "transfer-seg", "pointmap"]
    {
        let out = modlat(&[command, "--help"]);
        assert!(out.status.success(), "{command} --help failed");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("Usage: modlat"), "{command} --help: {text}");
        for (n, line) in text.lines().enumerate() {
            assert!(!line.contains("[`") && !line.contains("`]"), "{command} --help, line {n}: {line}");
        }
    }
}
