//! The corpus of bad inputs: every case is generated here (no committed blobs), carries the
//! error it must give — the variant chain of the library error and a fragment of the message —
//! and is run through the library (the façade and the component readers) and through the
//! `modlat` binary. A case passes when both answer as expected: the library with that error
//! kind and message, the binary with exit status 1 and the fragment on its one stderr line (or
//! both succeed, with finite outputs, for inputs that are accepted). No case may panic.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use modlat::ShapeConfig;
use modlat::laplace::LaplacianKind;

/// How a case is fed in.
#[derive(Clone, Copy, Debug)]
enum Run {
    /// A mesh file: `Shape::load_config` / `modlat spectrum FILE --eigs K --laplacian L`.
    Mesh { k: usize, laplacian: LaplacianKind },
    /// A `.npy` of training samples: `read_npy` + module build / `modlat build --samples FILE`.
    Samples,
    /// A `.npz`: `read_npz` / `modlat descriptors MESH --spectrum FILE` (on the good mesh).
    Npz,
    /// A `.mlsm`: `ShapeModule::from_bytes` / `modlat transfer --from FILE --to GOOD`.
    Module,
    /// A `.npy` of functions moved from the good module to itself: `Transfer::transfer` /
    /// `modlat transfer --input FILE`.
    TransferInput,
    /// A descriptor spec (the file holds it): `DescriptorSpec::parse` / `modlat build MESH --spec S`.
    Spec,
}

/// What a case must give.
#[derive(Clone, Copy, Debug)]
enum Expect {
    /// Accepted (said why), with finite outputs.
    Ok(&'static str),
    /// Refused by both: the library error's variant chain starts with `kind`, and both messages
    /// contain `fragment`.
    Err { kind: &'static str, fragment: &'static str },
    /// Refused by both with the same error kind, and messages of their own.
    Err2 { kind: &'static str, lib: &'static str, cli: &'static str },
    /// Accepted by the library reader, refused by the command (a check of the command itself).
    CliErr { fragment: &'static str },
}

struct Case {
    name: &'static str,
    file: &'static str,
    bytes: Vec<u8>,
    run: Run,
    expect: Expect,
}

const COTAN: LaplacianKind = LaplacianKind::Cotan;
const ROBUST: LaplacianKind = LaplacianKind::Robust;

fn scratch_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("modlat-corpus-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

// ---------------------------------------------------------------------------------------------
// Generators
// ---------------------------------------------------------------------------------------------

/// An octahedron (6 vertices, 8 faces) as OFF, with `extra` vertex lines and face lines.
fn octahedron_off(extra_vertices: &[&str], extra_faces: &[&str]) -> Vec<u8> {
    let v = ["1 0 0", "-1 0 0", "0 1 0", "0 -1 0", "0 0 1", "0 0 -1"];
    let f = ["3 0 2 4", "3 2 1 4", "3 1 3 4", "3 3 0 4", "3 2 0 5", "3 1 2 5", "3 3 1 5", "3 0 3 5"];
    let mut s = format!("OFF\n{} {} 0\n", v.len() + extra_vertices.len(), f.len() + extra_faces.len());
    for line in v.iter().chain(extra_vertices) {
        s.push_str(line);
        s.push('\n');
    }
    for line in f.iter().chain(extra_faces) {
        s.push_str(line);
        s.push('\n');
    }
    s.into_bytes()
}

fn off(vertices: &[[f64; 3]], faces: &[&[usize]]) -> Vec<u8> {
    let mut s = format!("OFF\n{} {} 0\n", vertices.len(), faces.len());
    for p in vertices {
        s.push_str(&format!("{:?} {:?} {:?}\n", p[0], p[1], p[2]));
    }
    for f in faces {
        s.push_str(&f.len().to_string());
        for i in *f {
            s.push_str(&format!(" {i}"));
        }
        s.push('\n');
    }
    s.into_bytes()
}

/// `.npy` bytes with a free-form header dictionary and data.
fn npy_raw(major: u8, dict: &str, data: &[u8]) -> Vec<u8> {
    let mut header = dict.to_string();
    let len_size = if major == 1 { 2 } else { 4 };
    while !(8 + len_size + header.len() + 1).is_multiple_of(64) {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY".to_vec();
    out.extend_from_slice(&[major, 0]);
    if major == 1 {
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    } else {
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    }
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

fn npy_f64(shape: &str, values: &[f64]) -> Vec<u8> {
    let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    npy_raw(1, &format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}"), &data)
}

/// `n` samples of `m` Gaussian pulses on [0, 1], row-major.
fn pulses(n: usize, m: usize) -> Vec<f64> {
    let mut data = vec![0.0; n * m];
    for i in 0..n {
        let x = i as f64 / (n - 1) as f64;
        for j in 0..m {
            let c = 0.1 + 0.8 * j as f64 / (m - 1) as f64;
            data[i * m + j] = (-(x - c).powi(2) / 0.01).exp();
        }
    }
    data
}

const N_SAMPLES: usize = 30;
const N_PULSES: usize = 8;

/// A good module (pulses on 30 samples) from the library.
fn good_module_bytes() -> Vec<u8> {
    let values = pulses(N_SAMPLES, N_PULSES);
    let m = faer::Mat::from_fn(N_SAMPLES, N_PULSES, |i, j| values[i * N_PULSES + j]);
    let method = modlat::MethodConfig::default().check().unwrap();
    let (module, _) = method.module.build("good", "samples:corpus", Vec::new(), m.as_ref()).unwrap();
    module.to_bytes()
}

use modlat_latent::fnv1a;

/// A module file whose header JSON is edited by `edit`, re-sealed with valid lengths and checksum
/// (the layout of crates/latent/src/store.rs), so the reader's later checks are reached.
fn resealed(good: &[u8], edit: impl Fn(String) -> String) -> Vec<u8> {
    let header_len = u64::from_le_bytes(good[12..20].try_into().unwrap()) as usize;
    let header = String::from_utf8(good[20..20 + header_len].to_vec()).unwrap();
    let at = 20 + header_len;
    let payload_len = u64::from_le_bytes(good[at..at + 8].try_into().unwrap()) as usize;
    let payload = &good[at + 8..at + 8 + payload_len];
    let header = edit(header);
    let mut out = good[..12].to_vec();
    out.extend_from_slice(&(header.len() as u64).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    out.extend_from_slice(&fnv1a(&[header.as_bytes(), payload]).to_le_bytes());
    out
}

/// A ZIP (`.npz`) of stored entries, as numpy.savez writes it.
fn npz(entries: &[(&str, Vec<u8>)]) -> Vec<u8> {
    let (mut out, mut central) = (Vec::new(), Vec::new());
    for (name, data) in entries {
        let offset = out.len() as u32;
        let crc = modlat_io::crc32(data);
        let header = |sig: u32, central: bool| {
            let mut h = sig.to_le_bytes().to_vec();
            if central {
                h.extend_from_slice(&20u16.to_le_bytes());
            }
            h.extend_from_slice(&20u16.to_le_bytes());
            h.extend_from_slice(&[0; 4]); // flags, method (stored)
            h.extend_from_slice(&[0; 4]); // time, date
            h.extend_from_slice(&crc.to_le_bytes());
            h.extend_from_slice(&(data.len() as u32).to_le_bytes());
            h.extend_from_slice(&(data.len() as u32).to_le_bytes());
            h.extend_from_slice(&(name.len() as u16).to_le_bytes());
            h.extend_from_slice(&[0; 2]);
            if central {
                h.extend_from_slice(&[0; 6]); // comment length, disk, internal attributes
                h.extend_from_slice(&[0; 4]); // external attributes
                h.extend_from_slice(&offset.to_le_bytes());
            }
            h.extend_from_slice(name.as_bytes());
            h
        };
        out.extend(header(0x0403_4b50, false));
        out.extend_from_slice(data);
        central.extend(header(0x0201_4b50, true));
    }
    let cd_offset = out.len() as u32;
    out.extend_from_slice(&central);
    out.extend_from_slice(&0x0605_4b50u32.to_le_bytes());
    out.extend_from_slice(&[0; 4]);
    out.extend_from_slice(&(entries.len() as u16).to_le_bytes());
    out.extend_from_slice(&(entries.len() as u16).to_le_bytes());
    out.extend_from_slice(&(central.len() as u32).to_le_bytes());
    out.extend_from_slice(&cd_offset.to_le_bytes());
    out.extend_from_slice(&[0; 2]);
    out
}

/// The corpus.
fn corpus(good_module: &[u8]) -> Vec<Case> {
    use Expect::{CliErr, Err, Err2, Ok};
    let mesh = |k| Run::Mesh { k, laplacian: COTAN };
    let robust = |k| Run::Mesh { k, laplacian: ROBUST };
    let tri = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let square = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
    let book_vertices = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.5, 0.5, 1.0]];
    let book: &[&[usize]] = &[&[0, 1, 2], &[0, 2, 3], &[0, 2, 4]];
    let bowtie_vertices = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]];
    let bowtie: &[&[usize]] = &[&[0, 1, 2], &[0, 3, 4]];
    let sphere = modlat::mesh::primitives::icosphere(2);
    // 6561 vertices: k = 2000 > |V| / 4 asks for the dense solver, whose |V|² matrix is 344 MB.
    let grid = modlat::mesh::primitives::grid(80, 80, 1.0, 1.0);
    let big_grid = off(grid.positions(), &grid.faces().iter().map(|f| &f[..]).collect::<Vec<_>>());
    let cloud = off(sphere.positions(), &[]);
    let mut cloud_ply = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\nend_header\n",
        sphere.n_vertices()
    );
    for p in sphere.positions() {
        cloud_ply.push_str(&format!("{:?} {:?} {:?}\n", p[0], p[1], p[2]));
    }
    let good_samples = pulses(N_SAMPLES, N_PULSES);
    let mut constant = good_samples.clone();
    for i in 0..N_SAMPLES {
        constant[i * N_PULSES + 3] = 0.5;
    }
    let mut duplicate = good_samples.clone();
    for i in 0..N_SAMPLES {
        duplicate[i * N_PULSES + 5] = duplicate[i * N_PULSES + 4];
    }
    let mut near_duplicate = good_samples.clone();
    for i in 0..N_SAMPLES {
        near_duplicate[i * N_PULSES + 5] = near_duplicate[i * N_PULSES + 4] * (1.0 + 1e-7 * (i as f64).sin());
    }
    let identical: Vec<f64> = (0..N_SAMPLES * N_PULSES).map(|t| good_samples[(t / N_PULSES) * N_PULSES]).collect();
    let samples_dict =
        |descr: &str, shape: &str| format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    let eight = |n: usize| vec![0u8; 8 * n];
    let mut version2 = good_module.to_vec();
    version2[8..12].copy_from_slice(&2u32.to_le_bytes());
    let mut corrupt = good_module.to_vec();
    let middle = corrupt.len() / 2;
    corrupt[middle] ^= 0x40;
    let mut huge_header = good_module.to_vec();
    huge_header[12..20].copy_from_slice(&u64::MAX.to_le_bytes());
    let mut trailing = good_module.to_vec();
    trailing.extend_from_slice(b"extra");
    let good_npz = npz(&[("evals.npy", npy_f64("(3,)", &[0.0, 1.0, 2.0]))]);
    let mut bad_crc = good_npz.clone();
    let data_at = 30 + "evals.npy".len() + 70;
    bad_crc[data_at] ^= 1;

    #[rustfmt::skip]
    let cases = vec![
        // --- OFF syntax -------------------------------------------------------------------------
        Case { name: "off-empty", file: "a.off", bytes: vec![], run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "empty file" } },
        Case { name: "off-bad-magic", file: "a.off", bytes: b"PLY\n3 1 0\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "expected an OFF header" } },
        Case { name: "off-binary", file: "a.off", bytes: b"OFF BINARY\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "binary OFF is not supported" } },
        Case { name: "off-not-utf8", file: "a.off", bytes: b"OFF\n3 1 0\n\xff\xfe 0 0\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "not valid UTF-8" } },
        Case { name: "off-truncated-vertices", file: "a.off", bytes: b"OFF\n4 1 0\n0 0 0\n1 0 0\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "declares 4 vertices, found 2" } },
        Case { name: "off-truncated-faces", file: "a.off", bytes: b"OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "declares 2 faces, found 1" } },
        Case { name: "off-truncated-inside-face", file: "a.off", bytes: b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "file ends inside face 0" } },
        Case { name: "off-negative-count", file: "a.off", bytes: b"OFF\n-3 1 0\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "expected the vertex count" } },
        Case { name: "off-count-overflows-u64", file: "a.off", bytes: b"OFF\n184467440737095516160 1 0\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "expected the vertex count" } },
        Case { name: "off-huge-vertex-count", file: "a.off", bytes: b"OFF\n9999999999999999 1 0\n0 0 0\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "declares 9999999999999999 vertices, found 1" } },
        Case { name: "off-huge-face-count", file: "a.off", bytes: b"OFF\n3 9999999999999999 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "declares 9999999999999999 faces, found 1" } },
        Case { name: "off-huge-polygon", file: "a.off", bytes: b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n999999999999 0 1 2\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "file ends inside face 0, which declares 999999999999 vertices" } },
        Case { name: "off-bad-coordinate", file: "a.off", bytes: b"OFF\n3 1 0\n0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "expected 3 vertex coordinates" } },
        Case { name: "off-nan-coordinate", file: "a.off", bytes: b"OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Mesh", fragment: "vertex 1 has a non-finite coordinate" } },
        Case { name: "off-inf-coordinate", file: "a.off", bytes: b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 -inf 0\n3 0 1 2\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Mesh", fragment: "vertex 2 has a non-finite coordinate" } },
        Case { name: "off-index-out-of-range", file: "a.off", bytes: octahedron_off(&[], &["3 0 1 17"]), run: mesh(2), expect: Err { kind: "Io/Mesh", fragment: "face 8 refers to vertex 17, but the mesh has 6 vertices" } },
        Case { name: "off-negative-index", file: "a.off", bytes: octahedron_off(&[], &["3 0 -1 2"]), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "expected 3 vertex indices for face 8" } },
        Case { name: "off-huge-index", file: "a.off", bytes: octahedron_off(&[], &["3 0 1 99999999999999999999"]), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "expected 3 vertex indices for face 8" } },
        Case { name: "off-repeated-index", file: "a.off", bytes: octahedron_off(&[], &["3 0 2 2"]), run: mesh(2), expect: Err { kind: "Io/Mesh", fragment: "face 8 repeats a vertex index" } },
        Case { name: "off-two-vertex-face", file: "a.off", bytes: octahedron_off(&[], &["2 0 1"]), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "face 8 has 2 vertices; a polygon needs at least 3" } },
        Case { name: "off-trailing-data", file: "a.off", bytes: [octahedron_off(&[], &[]), b"3 0 1 2\n".to_vec()].concat(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "unexpected data after the 6 vertices and 8 faces" } },
        // --- meshes that parse: accepted or refused by the operators ------------------------------
        Case { name: "quad-faces-triangulated", file: "a.off", bytes: off(&square, &[&[0, 1, 2, 3]]), run: mesh(2), expect: Ok("polygons are fan-triangulated") },
        Case { name: "single-triangle", file: "a.off", bytes: off(&tri, &[&[0, 1, 2]]), run: mesh(2), expect: Ok("k = 2 < |V| = 3") },
        Case { name: "k-equals-v-dense", file: "a.off", bytes: off(&tri, &[&[0, 1, 2]]), run: mesh(3), expect: Ok("k = |V| from the dense solver") },
        Case { name: "k-above-v", file: "a.off", bytes: octahedron_off(&[], &[]), run: mesh(7), expect: Err { kind: "Laplace/TooManyEigenpairs", fragment: "asked for 7 eigenpairs of a 6 x 6 problem" } },
        Case { name: "k-beyond-memory", file: "a.off", bytes: octahedron_off(&[], &[]), run: mesh(1_000_000_000_000), expect: Err { kind: "Laplace/TooManyEigenpairs", fragment: "asked for 1000000000000 eigenpairs" } },
        Case { name: "k-dense-beyond-memory", file: "a.off", bytes: big_grid, run: mesh(2000), expect: Err { kind: "Laplace/DenseTooLarge", fragment: "2000" } },
        Case { name: "zero-area-mesh-robust", file: "a.off", bytes: off(&[[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0]], &[&[0, 1, 2], &[1, 2, 3]]), run: robust(2), expect: Ok("mollified into thin triangles: finite, PSD") },
        Case { name: "k-zero", file: "a.off", bytes: octahedron_off(&[], &[]), run: mesh(0), expect: Err { kind: "Laplace/NoEigenpairs", fragment: "asked for 0 eigenpairs" } },
        Case { name: "degenerate-face-cotan", file: "a.off", bytes: octahedron_off(&["2 0 0"], &["3 0 1 6"]), run: mesh(3), expect: Err { kind: "Laplace/DegenerateFace", fragment: "face 8 has zero area" } },
        Case { name: "degenerate-face-robust", file: "a.off", bytes: octahedron_off(&["2 0 0"], &["3 0 1 6"]), run: robust(3), expect: Ok("mollified (Sharp & Crane §4.5)") },
        Case { name: "zero-area-mesh-cotan", file: "a.off", bytes: off(&[[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0]], &[&[0, 1, 2], &[1, 2, 3]]), run: mesh(2), expect: Err { kind: "Laplace/DegenerateFace", fragment: "face 0 has zero area" } },
        Case { name: "duplicate-faces", file: "a.off", bytes: octahedron_off(&[], &["3 0 2 4"]), run: mesh(3), expect: Ok("a duplicate face doubles its weights: still PSD") },
        Case { name: "duplicate-faces-robust", file: "a.off", bytes: octahedron_off(&[], &["3 0 2 4"]), run: robust(3), expect: Ok("a duplicate face joins the tufted cover") },
        Case { name: "non-manifold-edge", file: "a.off", bytes: off(&book_vertices, book), run: mesh(3), expect: Ok("a book of three faces: cotan L is still PSD") },
        Case { name: "non-manifold-edge-robust", file: "a.off", bytes: off(&book_vertices, book), run: robust(3), expect: Ok("tufted cover") },
        Case { name: "non-manifold-vertex", file: "a.off", bytes: off(&bowtie_vertices, bowtie), run: mesh(3), expect: Ok("a bow tie") },
        Case { name: "non-manifold-vertex-robust", file: "a.off", bytes: off(&bowtie_vertices, bowtie), run: robust(3), expect: Ok("tufted cover") },
        Case { name: "isolated-vertex", file: "a.off", bytes: octahedron_off(&["5 5 5"], &[]), run: mesh(3), expect: Err { kind: "Laplace/ZeroMass", fragment: "vertex 6 has zero mass" } },
        Case { name: "isolated-vertex-robust", file: "a.off", bytes: octahedron_off(&["5 5 5"], &[]), run: robust(3), expect: Err { kind: "Laplace/ZeroMass", fragment: "vertex 6 has zero mass" } },
        Case { name: "two-components", file: "a.off", bytes: octahedron_off(&["5 5 5", "6 5 5", "5 6 5"], &["3 6 7 8"]), run: mesh(3), expect: Ok("two zero eigenvalues") },
        Case { name: "point-cloud-cotan", file: "a.off", bytes: cloud.clone(), run: mesh(5), expect: Err { kind: "Io/Mesh", fragment: "the mesh has no faces" } },
        Case { name: "point-cloud-robust-off", file: "a.off", bytes: cloud, run: robust(5), expect: Ok("a vertex-only file is a point cloud") },
        Case { name: "point-cloud-robust-ply", file: "a.ply", bytes: cloud_ply.into_bytes(), run: robust(5), expect: Ok("a vertex-only PLY is a point cloud") },
        Case { name: "point-cloud-too-small", file: "a.off", bytes: off(&tri[..2], &[]), run: robust(1), expect: Err { kind: "Laplace/BadInput", fragment: "at least 3 points" } },
        // --- OBJ -------------------------------------------------------------------------------
        Case { name: "obj-zero-index", file: "a.obj", bytes: b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "OBJ indices start at 1" } },
        Case { name: "obj-relative-before-first", file: "a.obj", bytes: b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "points before the first vertex" } },
        Case { name: "obj-short-vertex", file: "a.obj", bytes: b"v 0 0\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "expected a vertex" } },
        Case { name: "obj-w-zero", file: "a.obj", bytes: b"v 0 0 0 0\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "homogeneous coordinate w = 0" } },
        Case { name: "obj-index-out-of-range", file: "a.obj", bytes: b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Mesh", fragment: "face 0 refers to vertex 8" } },
        Case { name: "obj-huge-index", file: "a.obj", bytes: b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Parse", fragment: "expected an integer vertex index" } },
        // --- PLY -------------------------------------------------------------------------------
        Case { name: "ply-no-vertex-element", file: "a.ply", bytes: b"ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Format", fragment: "no `vertex` element" } },
        Case { name: "ply-float-indices", file: "a.ply", bytes: b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar float vertex_indices\nend_header\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Format", fragment: "must be a list of integers" } },
        Case { name: "ply-negative-index", file: "a.ply", bytes: b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Format", fragment: "negative vertex index -1" } },
        Case { name: "ply-truncated-binary", file: "a.ply", bytes: [b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\nend_header\n".to_vec(), vec![0u8; 30]].concat(), run: mesh(2), expect: Err { kind: "Io/Format", fragment: "PLY" } },
        Case { name: "ply-huge-vertex-count", file: "a.ply", bytes: [b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty double x\nproperty double y\nproperty double z\nend_header\n".to_vec(), vec![0u8; 48]].concat(), run: mesh(2), expect: Err { kind: "Io/Format", fragment: "PLY" } },
        Case { name: "ply-two-vertex-face", file: "a.ply", bytes: b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n".to_vec(), run: mesh(2), expect: Err { kind: "Io/Format", fragment: "PLY face 0 has 2 vertices" } },
        // --- npy (training samples) ------------------------------------------------------------
        Case { name: "npy-bad-magic", file: "a.npy", bytes: b"NUMPY\x01\x00".to_vec(), run: Run::Samples, expect: Err { kind: "Format", fragment: "bad magic" } },
        Case { name: "npy-bad-version", file: "a.npy", bytes: b"\x93NUMPY\x09\x00\x00\x00".to_vec(), run: Run::Samples, expect: Err { kind: "Format", fragment: "unsupported npy format version 9.0" } },
        Case { name: "npy-complex-dtype", file: "a.npy", bytes: npy_raw(1, &samples_dict("<c16", "(2, 2)"), &[0; 64]), run: Run::Samples, expect: Err { kind: "Format", fragment: "unsupported npy dtype \"<c16\"" } },
        Case { name: "npy-object-dtype", file: "a.npy", bytes: npy_raw(1, &samples_dict("|O", "(2,)"), &[0; 16]), run: Run::Samples, expect: Err { kind: "Format", fragment: "object arrays" } },
        Case { name: "npy-truncated-data", file: "a.npy", bytes: npy_raw(1, &samples_dict("<f8", "(30, 8)"), &eight(100)), run: Run::Samples, expect: Err { kind: "Format", fragment: "(truncated file)" } },
        Case { name: "npy-huge-shape", file: "a.npy", bytes: npy_raw(1, &samples_dict("<f8", "(4294967296, 4294967296)"), &eight(4)), run: Run::Samples, expect: Err { kind: "Format", fragment: "overflows the number of elements" } },
        Case { name: "npy-large-shape-small-file", file: "a.npy", bytes: npy_raw(1, &samples_dict("<f8", "(100000000, 1000)"), &eight(4)), run: Run::Samples, expect: Err { kind: "Format", fragment: "needs 800000000000" } },
        Case { name: "npy-header-past-end", file: "a.npy", bytes: b"\x93NUMPY\x01\x00\xff\xff{'descr'".to_vec(), run: Run::Samples, expect: Err { kind: "Format", fragment: "declares 65535 bytes" } },
        Case { name: "npy-v2-header-past-end", file: "a.npy", bytes: b"\x93NUMPY\x02\x00\xff\xff\xff\xff{".to_vec(), run: Run::Samples, expect: Err { kind: "Format", fragment: "declares 4294967295 bytes" } },
        Case { name: "npy-bad-header", file: "a.npy", bytes: npy_raw(1, "{'descr': '<f8', 'shape': (2,), }", &eight(2)), run: Run::Samples, expect: Err { kind: "Format", fragment: "bad npy header" } },
        Case { name: "npy-1d-samples", file: "a.npy", bytes: npy_f64("(30,)", &good_samples[..30]), run: Run::Samples, expect: CliErr { fragment: "expected a 2-D array" } },
        Case { name: "npy-3d-samples", file: "a.npy", bytes: npy_f64("(2, 3, 5)", &good_samples[..30]), run: Run::Samples, expect: CliErr { fragment: "expected a 2-D array" } },
        Case { name: "npy-nan-samples", file: "a.npy", bytes: npy_f64("(30, 8)", &[vec![f64::NAN], good_samples[1..].to_vec()].concat()), run: Run::Samples, expect: Err { kind: "Module", fragment: "non-finite value in descriptor at row 0, column 0" } },
        Case { name: "npy-fortran-order", file: "a.npy", bytes: npy_raw(1, "{'descr': '<f8', 'fortran_order': True, 'shape': (30, 8), }", &(0..N_PULSES).flat_map(|j| (0..N_SAMPLES).map(move |i| (i, j))).flat_map(|(i, j)| good_samples[i * N_PULSES + j].to_le_bytes()).collect::<Vec<u8>>()), run: Run::Samples, expect: Ok("Fortran order is transposed") },
        Case { name: "npy-big-endian-f4", file: "a.npy", bytes: npy_raw(1, &samples_dict(">f4", "(30, 8)"), &good_samples.iter().flat_map(|v| (*v as f32).to_be_bytes()).collect::<Vec<u8>>()), run: Run::Samples, expect: Ok("any numeric dtype and byte order is converted") },
        // --- descriptors with no information ----------------------------------------------------
        Case { name: "constant-descriptor", file: "a.npy", bytes: npy_f64("(30, 8)", &constant), run: Run::Samples, expect: Err { kind: "Module", fragment: "descriptor 3 is constant over the shape" } },
        Case { name: "duplicate-descriptors", file: "a.npy", bytes: npy_f64("(30, 8)", &duplicate), run: Run::Samples, expect: Err { kind: "Module", fragment: "training descriptors 4 and 5 are duplicates" } },
        Case { name: "identical-columns", file: "a.npy", bytes: npy_f64("(30, 8)", &identical), run: Run::Samples, expect: Err { kind: "Module", fragment: "training descriptors 0 and 1 are duplicates" } },
        Case { name: "near-singular-E", file: "a.npy", bytes: npy_f64("(30, 8)", &near_duplicate), run: Run::Samples, expect: Ok("a nearly singular E is inverted with a relative cut-off") },
        // --- npz --------------------------------------------------------------------------------
        Case { name: "npz-truncated", file: "a.npz", bytes: good_npz[..good_npz.len() - 10].to_vec(), run: Run::Npz, expect: Err { kind: "Format", fragment: "no end-of-central-directory record" } },
        Case { name: "npz-bad-crc", file: "a.npz", bytes: bad_crc, run: Run::Npz, expect: Err { kind: "Format", fragment: "CRC" } },
        Case { name: "npz-not-zip", file: "a.npz", bytes: b"hello".to_vec(), run: Run::Npz, expect: Err { kind: "Format", fragment: "bad magic, expected PK" } },
        Case { name: "npz-missing-arrays", file: "a.npz", bytes: good_npz.clone(), run: Run::Npz, expect: CliErr { fragment: "`evecs`" } },
        // --- .mlsm ------------------------------------------------------------------------------
        Case { name: "mlsm-empty", file: "a.mlsm", bytes: vec![], run: Run::Module, expect: Err { kind: "Truncated", fragment: "magic needs 8 bytes, 0 available" } },
        Case { name: "mlsm-bad-magic", file: "a.mlsm", bytes: [b"MODLATXX".to_vec(), good_module[8..].to_vec()].concat(), run: Run::Module, expect: Err { kind: "BadMagic", fragment: "expected \"MODLATSM\"" } },
        Case { name: "mlsm-wrong-version", file: "a.mlsm", bytes: version2, run: Run::Module, expect: Err { kind: "UnsupportedVersion", fragment: "format version 2; this build reads version 1" } },
        Case { name: "mlsm-truncated", file: "a.mlsm", bytes: good_module[..good_module.len() / 2].to_vec(), run: Run::Module, expect: Err { kind: "Truncated", fragment: "array payload needs" } },
        Case { name: "mlsm-corrupt-byte", file: "a.mlsm", bytes: corrupt, run: Run::Module, expect: Err { kind: "Checksum", fragment: "checksum" } },
        Case { name: "mlsm-huge-header-length", file: "a.mlsm", bytes: huge_header, run: Run::Module, expect: Err { kind: "Truncated", fragment: "header needs 18446744073709551615 bytes" } },
        Case { name: "mlsm-trailing-bytes", file: "a.mlsm", bytes: trailing, run: Run::Module, expect: Err { kind: "BadFile", fragment: "5 trailing bytes" } },
        Case { name: "mlsm-array-past-payload", file: "a.mlsm", bytes: resealed(good_module, |h| h.replacen("\"rows\":30", "\"rows\":3000000000", 1)), run: Run::Module, expect: Err { kind: "BadFile", fragment: "runs past the payload" } },
        Case { name: "mlsm-array-size-overflow", file: "a.mlsm", bytes: resealed(good_module, |h| h.replacen("\"rows\":30,\"cols\":8", "\"rows\":4294967296,\"cols\":4294967296", 1)), run: Run::Module, expect: Err { kind: "BadFile", fragment: "runs past the payload" } },
        Case { name: "mlsm-empty-array-huge-cols", file: "a.mlsm", bytes: resealed(good_module, |h| h.replacen("\"rows\":30,\"cols\":8", "\"rows\":0,\"cols\":18446744073709551615", 1)), run: Run::Module, expect: Err { kind: "BadFile", fragment: "dictionary.basis" } },
        Case { name: "mlsm-bad-header-json", file: "a.mlsm", bytes: resealed(good_module, |h| h.replacen('{', "[", 1)), run: Run::Module, expect: Err { kind: "BadFile", fragment: "header:" } },
        Case { name: "mlsm-header-version-disagrees", file: "a.mlsm", bytes: resealed(good_module, |h| h.replacen("\"version\":1", "\"version\":7", 1)), run: Run::Module, expect: Err { kind: "BadFile", fragment: "expected 'modlat-shape-module' v1" } },
        Case { name: "mlsm-missing-array", file: "a.mlsm", bytes: resealed(good_module, |h| h.replacen("\"operator.theta\"", "\"operator.tehta\"", 1)), run: Run::Module, expect: Err { kind: "BadFile", fragment: "missing array 'operator.theta'" } },
        // --- transport ------------------------------------------------------------------------
        Case { name: "transfer-wrong-rows", file: "a.npy", bytes: npy_f64("(7, 1)", &[0.0; 7]), run: Run::TransferInput, expect: Err2 { kind: "ShapeMismatch", lib: "expected 30, found 7", cli: "has 7 rows but the source shape has 30 vertices" } },
        Case { name: "transfer-nan-input", file: "a.npy", bytes: npy_f64(&format!("({N_SAMPLES}, 1)"), &[vec![f64::NAN], vec![0.5; N_SAMPLES - 1]].concat()), run: Run::TransferInput, expect: Err { kind: "NonFinite", fragment: "function 0 has a non-finite value at vertex 0" } },
        Case { name: "modules-with-mismatched-specs", file: "a.mlsm", bytes: resealed(good_module, |h| h.replacen("samples:corpus", "samples:other", 1)), run: Run::Module, expect: Err { kind: "SpecMismatch", fragment: "descriptor spec mismatch" } },
        // --- spec language ----------------------------------------------------------------------
        Case { name: "spec-empty", file: "a.spec", bytes: b" ".to_vec(), run: Run::Spec, expect: Err { kind: "", fragment: "empty spec" } },
        Case { name: "spec-unknown-family", file: "a.spec", bytes: b"hks:4,foo:3".to_vec(), run: Run::Spec, expect: Err { kind: "", fragment: "foo" } },
        Case { name: "spec-bad-count", file: "a.spec", bytes: b"hks:abc".to_vec(), run: Run::Spec, expect: Err { kind: "", fragment: "abc" } },
        Case { name: "spec-unclosed-bracket", file: "a.spec", bytes: b"hks:20@t=[1e-3,1e-1".to_vec(), run: Run::Spec, expect: Err { kind: "", fragment: "[" } },
        Case { name: "spec-huge-count", file: "a.spec", bytes: b"hks:99999999999999999999999".to_vec(), run: Run::Spec, expect: Err { kind: "", fragment: "99999999999999999999999" } },
    ];
    cases
}

// ---------------------------------------------------------------------------------------------
// Running a case
// ---------------------------------------------------------------------------------------------

/// The variant chain of an error's `Debug` form: `Io(Parse { .. })` → `Io/Parse`.
fn kind_of(e: &impl std::fmt::Debug) -> String {
    let text = format!("{e:?}");
    let mut kinds = Vec::new();
    let mut rest = text.as_str();
    loop {
        let end = rest.find(|c: char| !(c.is_alphanumeric() || c == '_')).unwrap_or(rest.len());
        if end == 0 {
            break;
        }
        kinds.push(&rest[..end]);
        if rest[end..].starts_with('(') {
            rest = &rest[end + 1..];
        } else {
            break;
        }
    }
    kinds.join("/")
}

type LibResult = Result<(), (String, String)>;

fn err<E: std::fmt::Debug + std::fmt::Display>(e: E) -> (String, String) {
    (kind_of(&e), e.to_string())
}

fn all_finite(m: faer::MatRef<'_, f64>) -> bool {
    (0..m.ncols()).all(|j| (0..m.nrows()).all(|i| m[(i, j)].is_finite()))
}

struct Fixtures {
    dir: PathBuf,
    good_module: PathBuf,
    good_mesh: PathBuf,
    good_input: PathBuf,
}

fn run_library(case: &Case, path: &Path, fx: &Fixtures) -> LibResult {
    match case.run {
        Run::Mesh { k, laplacian } => {
            let shape = modlat::Shape::load_config(path, k, &ShapeConfig { laplacian }).map_err(err)?;
            let s = shape.spectrum();
            assert!(
                s.evals.iter().all(|v| v.is_finite()) && all_finite(s.evecs.as_ref()),
                "{}: NaN spectrum",
                case.name
            );
            assert!(s.evals.iter().all(|&v| v > -1e-8), "{}: negative eigenvalue {:?}", case.name, s.evals);
            Ok(())
        }
        Run::Samples => {
            let a = modlat_io::read_npy(path).map_err(err)?;
            let [rows, cols] = a.shape[..] else { return Ok(()) };
            let m = faer::Mat::from_fn(rows, cols, |i, j| a.data[i * cols + j]);
            let method = modlat::MethodConfig::default().check().map_err(err)?;
            method.module.build("case", "samples:corpus", Vec::new(), m.as_ref()).map_err(err)?;
            Ok(())
        }
        Run::Npz => {
            modlat_io::read_npz(path).map_err(err)?;
            Ok(())
        }
        Run::Module => {
            let bytes = std::fs::read(path).unwrap();
            modlat_latent::ShapeModule::from_bytes(&bytes, Some("samples:corpus")).map_err(err)?;
            Ok(())
        }
        Run::TransferInput => {
            let a = modlat_io::read_npy(path).map_err(err)?;
            let (rows, cols) = (a.rows(), a.cols());
            let f = faer::Mat::from_fn(rows, cols, |i, j| a.data[i * cols + j]);
            let m = modlat_latent::ShapeModule::from_bytes(&std::fs::read(&fx.good_module).unwrap(), None).unwrap();
            let method = modlat::Method::default();
            let t = modlat::transfer(&m, &m, &method).map_err(err)?;
            use modlat::Transfer;
            let moved = t.transfer(f.as_ref()).map_err(err)?;
            assert!(all_finite(moved.values.as_ref()), "{}: NaN transfer", case.name);
            Ok(())
        }
        Run::Spec => {
            let text = std::str::from_utf8(&case.bytes).unwrap();
            modlat::descriptors::DescriptorSpec::parse(text).map_err(err)?;
            Ok(())
        }
    }
}

/// Runs the binary; `Ok(())` on success (outputs checked finite), `Err(stderr)` on exit status 1.
fn run_cli(case: &Case, path: &Path, fx: &Fixtures) -> Result<(), String> {
    let p = path.to_str().unwrap().to_string();
    let out_file = |ext: &str| fx.dir.join(format!("{}.out.{ext}", case.name)).display().to_string();
    let args: Vec<String> = match case.run {
        Run::Mesh { k, laplacian } => vec![
            "spectrum".into(),
            p,
            "--eigs".into(),
            k.to_string(),
            "--laplacian".into(),
            laplacian.name().into(),
            "--out".into(),
            out_file("npz"),
        ],
        Run::Samples => vec![
            "build".into(),
            "--samples".into(),
            p,
            "--key".into(),
            "corpus".into(),
            "--out".into(),
            out_file("mlsm"),
        ],
        Run::Npz => vec![
            "descriptors".into(),
            fx.good_mesh.display().to_string(),
            "--spec".into(),
            "hks:3".into(),
            "--spectrum".into(),
            p,
            "--out".into(),
            out_file("npy"),
        ],
        Run::Module => vec![
            "transfer".into(),
            "--from".into(),
            p,
            "--to".into(),
            fx.good_module.display().to_string(),
            "--input".into(),
            fx.good_input.display().to_string(),
            "--out".into(),
            out_file("npy"),
        ],
        Run::TransferInput => vec![
            "transfer".into(),
            "--from".into(),
            fx.good_module.display().to_string(),
            "--to".into(),
            fx.good_module.display().to_string(),
            "--input".into(),
            p,
            "--out".into(),
            out_file("npy"),
        ],
        Run::Spec => vec![
            "build".into(),
            fx.good_mesh.display().to_string(),
            "--spec".into(),
            String::from_utf8(case.bytes.clone()).unwrap(),
            "--eigs".into(),
            "5".into(),
            "--out".into(),
            out_file("mlsm"),
        ],
    };
    let out = Command::new(env!("CARGO_BIN_EXE_modlat")).args(&args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!stderr.contains("panicked"), "{}: the binary panicked: {stderr}", case.name);
    match out.status.code() {
        Some(0) => {
            if let Run::Mesh { .. } = case.run {
                let arrays = modlat_io::read_npz(Path::new(&args[args.len() - 1])).unwrap();
                for (name, a) in &arrays {
                    assert!(a.data.iter().all(|v| v.is_finite()), "{}: non-finite {name} written", case.name);
                }
            }
            Ok(())
        }
        Some(1) => {
            let lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("modlat: error:")).collect();
            assert_eq!(lines.len(), 1, "{}: expected one error line, got {stderr}", case.name);
            Err(lines[0].to_string())
        }
        other => panic!("{}: exit status {other:?}: {stderr}", case.name),
    }
}

#[test]
fn every_bad_input_is_answered_as_expected_by_library_and_cli() {
    let dir = scratch_dir();
    let good = good_module_bytes();
    let good_module = dir.join("good.mlsm");
    std::fs::write(&good_module, &good).unwrap();
    let good_mesh = dir.join("good.off");
    std::fs::write(&good_mesh, octahedron_off(&[], &[])).unwrap();
    let good_input = dir.join("good_input.npy");
    std::fs::write(&good_input, npy_f64(&format!("({N_SAMPLES}, 1)"), &pulses(N_SAMPLES, N_PULSES)[..N_SAMPLES]))
        .unwrap();
    let fx = Fixtures { dir: dir.clone(), good_module, good_mesh, good_input };
    let cases = corpus(&good);
    assert!(cases.len() >= 40, "the corpus has {} cases", cases.len());
    let mut names = std::collections::HashSet::new();
    let mut failures = Vec::new();
    for case in &cases {
        assert!(names.insert(case.name), "duplicate case name {}", case.name);
        let path = dir.join(format!("{}-{}", case.name, case.file));
        std::fs::write(&path, &case.bytes).unwrap();
        let lib = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_library(case, &path, &fx)));
        let Ok(lib) = lib else {
            failures.push(format!("{}: the library panicked", case.name));
            continue;
        };
        let cli = run_cli(case, &path, &fx);
        let problem = match (case.expect, &lib, &cli) {
            (Expect::Ok(_), Ok(()), Ok(())) => None,
            (Expect::Err { kind, fragment }, Err((k, msg)), Err(line))
                if k.starts_with(kind) && msg.contains(fragment) && line.contains(fragment) =>
            {
                None
            }
            (Expect::Err2 { kind, lib: l, cli: c }, Err((k, msg)), Err(line))
                if k.starts_with(kind) && msg.contains(l) && line.contains(c) =>
            {
                None
            }
            (Expect::CliErr { fragment }, Ok(()), Err(line)) if line.contains(fragment) => None,
            _ => Some(format!("{}: expected {:?}, library gave {lib:?}, cli gave {cli:?}", case.name, case.expect)),
        };
        if problem.is_none() {
            // The table, for the log: what every case was answered with.
            match (case.expect, &lib) {
                (Expect::Ok(why), _) => eprintln!("{:<32} accepted: {why}", case.name),
                (_, Err((k, msg))) => eprintln!("{:<32} {k}: {msg}", case.name),
                (_, Ok(())) => eprintln!("{:<32} refused by the command: {cli:?}", case.name),
            }
        }
        failures.extend(problem);
    }
    assert!(failures.is_empty(), "{} of {} cases failed:\n{}", failures.len(), cases.len(), failures.join("\n"));
}
