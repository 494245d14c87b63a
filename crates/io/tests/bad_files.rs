//! Hand-written bad files: every error case gives a clear error naming the path (and line).
#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

use modlat_io::{IoError, read_mesh, read_npy, read_npz, read_raw};
use modlat_mesh::MeshError;

/// A file in its own scratch directory, removed when dropped.
struct TestFile {
    path: PathBuf,
    _dir: common::Scratch,
}

impl std::ops::Deref for TestFile {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

fn write(name: &str, contents: impl AsRef<[u8]>) -> TestFile {
    let dir = common::scratch(&format!("bad-{}", name.replace('.', "-")));
    TestFile { path: common::write(&dir, name, contents), _dir: dir }
}

/// Asserts a parse error at `line` whose message contains `needle` and starts with `path:line:`.
fn assert_parse_error(name: &str, contents: &str, line: usize, needle: &str) {
    let path = write(name, contents);
    let e = read_raw(&path).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, IoError::Parse { line: l, .. } if l == line), "{name}: expected line {line}: {text}");
    assert!(text.starts_with(&format!("{}:{line}: ", path.display())), "{text}");
    assert!(text.contains(needle), "{name}: {text:?} lacks {needle:?}");
}

#[test]
fn off_errors_name_the_line() {
    assert_parse_error("empty.off", "", 1, "empty file");
    assert_parse_error("comments-only.off", "# nothing\n\n", 1, "empty file");
    assert_parse_error("magic.off", "PLY\n3 1 0\n", 1, "expected an OFF header");
    assert_parse_error("no-counts.off", "OFF\n", 1, "counts");
    assert_parse_error("bad-count.off", "OFF\nthree 1 0\n", 2, "vertex count");
    assert_parse_error("binary.off", "OFF BINARY\n", 1, "binary OFF");
    assert_parse_error("4d.off", "4OFF\n1 0 0\n", 1, "3D");
    assert_parse_error(
        "token.off",
        "OFF\n3 1 0\n0 0 0\n1.0 abc 0\n0 1 0\n3 0 1 2\n",
        4,
        r#"expected 3 vertex coordinates, found "1.0 abc 0""#,
    );
    // A short line does not swallow the next vertex in the message.
    assert_parse_error(
        "short.off",
        "OFF\n3 1 0\n0 0 0\n1.0 abc\n0 1 0\n3 0 1 2\n",
        4,
        r#"expected 3 vertex coordinates, found "1.0 abc""#,
    );
    assert_parse_error("trunc-v.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n", 4, "declares 4 vertices, found 2");
    assert_parse_error("trunc-f.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", 6, "declares 2 faces, found 1");
    assert_parse_error("inside-face.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1\n", 6, "inside face 0");
    assert_parse_error("polygon2.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n", 6, "face 0 has 2 vertices");
    assert_parse_error("neg.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", 6, "vertex indices for face 0");
}

#[test]
fn invalid_utf8_is_a_parse_error_with_line() {
    let path = write("latin1.off", b"OFF\n3 1 0\n0 0 \xff\n");
    let e = read_raw(&path).unwrap_err();
    assert!(matches!(e, IoError::Parse { line: 3, .. }), "{e}");
}

#[test]
fn out_of_range_index_passes_read_raw_and_fails_read_mesh_naming_face_and_path() {
    let path = write("range.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 2 7\n");
    let raw = read_raw(&path).unwrap();
    assert_eq!(raw.faces[1], [0, 2, 7]);
    let e = read_mesh(&path).unwrap_err();
    assert!(
        matches!(e, IoError::Mesh { source: MeshError::IndexOutOfRange { face: 1, index: 7, n_vertices: 3 }, .. }),
        "{e}"
    );
    let text = e.to_string();
    assert!(text.contains("range.off") && text.contains("face 1"), "{text}");
}

#[test]
fn out_of_range_index_in_ply_and_obj_is_reported_by_read_mesh_only() {
    let ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
        element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n4 0 1 2 5\n";
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 3 6\n";
    for (name, text) in [("r.ply", ply), ("r.obj", obj)] {
        let path = write(name, text);
        assert_eq!(read_raw(&path).unwrap().faces, vec![[0, 1, 2], [0, 1, 2], [0, 2, 5]], "{name}");
        let e = read_mesh(&path).unwrap_err();
        assert!(
            matches!(e, IoError::Mesh { source: MeshError::IndexOutOfRange { face: 2, index: 5, .. }, .. }),
            "{name}: {e}"
        );
    }
}

#[test]
fn nan_coordinate_passes_read_raw_and_fails_read_mesh_naming_vertex() {
    let path = write("nan.off", "OFF\n3 1 0\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n");
    assert!(read_raw(&path).unwrap().positions[1][1].is_nan());
    let e = read_mesh(&path).unwrap_err();
    assert!(matches!(e, IoError::Mesh { source: MeshError::NonFiniteCoordinate { vertex: 1 }, .. }), "{e}");
}

#[test]
fn repeated_index_and_no_faces_fail_read_mesh() {
    let path = write("rep.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 1\n");
    assert!(matches!(read_mesh(&path), Err(IoError::Mesh { source: MeshError::RepeatedIndex { face: 0, .. }, .. })));
    let path = write("nofaces.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n");
    assert!(matches!(read_mesh(&path), Err(IoError::Mesh { source: MeshError::NoFaces, .. })));
}

#[test]
fn unknown_extension_and_missing_file() {
    let path = write("mesh.stl", "solid");
    let e = read_mesh(&path).unwrap_err();
    assert!(matches!(&e, IoError::UnknownExtension { extension, .. } if extension == "stl"), "{e}");
    let missing = std::env::temp_dir().join("modlat-io-definitely-missing.off");
    let e = read_mesh(&missing).unwrap_err();
    assert!(matches!(e, IoError::Open { .. }), "{e}");
    assert!(e.to_string().contains("modlat-io-definitely-missing.off"), "{e}");
    for name in ["missing.ply", "missing.obj", "missing.npy", "missing.npz"] {
        let p = std::env::temp_dir().join(format!("modlat-io-{name}"));
        let e = if name.ends_with("npy") {
            read_npy(&p).map(|_| ()).unwrap_err()
        } else if name.ends_with("npz") {
            read_npz(&p).map(|_| ()).unwrap_err()
        } else {
            read_raw(&p).map(|_| ()).unwrap_err()
        };
        assert!(matches!(e, IoError::Open { .. }), "{name}: {e}");
    }
}

#[test]
fn obj_errors_name_the_line() {
    assert_parse_error("v.obj", "v 0 0 0\nv 1 x 0\n", 2, "expected a vertex");
    assert_parse_error("f.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", 4, "face 0 has 2 vertices");
    assert_parse_error("rel.obj", "v 0 0 0\nf -1 -2 -3\n", 2, "relative index -2");
    assert_parse_error("w.obj", "v 0 0 0 0\n", 1, "w = 0");
}

#[test]
fn ply_errors_name_the_path_and_reason() {
    let cases: [(&str, &[u8], &str); 6] = [
        ("empty.ply", b"", "PLY"),
        ("magic.ply", b"plx\nformat ascii 1.0\nend_header\n", "magic"),
        ("novertex.ply", b"ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n", "no `vertex`"),
        ("noz.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n", "`z`"),
        (
            "trunc.ply",
            b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n",
            "vertex",
        ),
        (
            "truncbin.ply",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0",
            "PLY",
        ),
    ];
    for (name, bytes, needle) in cases {
        let path = write(name, bytes);
        let e = read_raw(&path).unwrap_err();
        let text = e.to_string();
        assert!(text.contains(name) && text.contains(needle), "{name}: {text}");
        assert!(!text.contains('\n'), "one-line message: {text:?}");
    }
    // A two-vertex polygon and a negative index.
    let head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
        element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n";
    let e = read_raw(&write("poly2.ply", format!("{head}2 0 1\n"))).unwrap_err();
    assert!(e.to_string().contains("face 0 has 2 vertices"), "{e}");
    let e = read_raw(&write("negidx.ply", format!("{head}3 0 -1 2\n"))).unwrap_err();
    assert!(e.to_string().contains("negative vertex index -1"), "{e}");
    let e = read_raw(&write("token.ply", format!("{head}3 0 x 2\n"))).unwrap_err();
    assert!(matches!(e, IoError::Parse { line: 13, .. }), "{e}");
    // Found by fuzzing: records without properties occupy no bytes, so a
    // binary payload of 2^62 of them would be read forever from a short file.
    let bin = "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty double x\nproperty double y\n\
        property double z\nelement junk 4611686018427387904\nend_header\n";
    let mut bytes = bin.as_bytes().to_vec();
    bytes.extend_from_slice(&[0u8; 24]);
    let e = read_raw(&write("emptyrecords.ply", &bytes)).unwrap_err();
    assert!(e.to_string().contains("element `junk` declares 4611686018427387904 records but no properties"), "{e}");
}

#[test]
fn npy_bad_magic_truncated_header_and_data() {
    let good = std::fs::read(common::test_data("f8_2x3.npy")).unwrap();
    let e = read_npy(&write("magic.npy", b"\x93NUMPX\x01\x00")).unwrap_err();
    assert!(e.to_string().contains("bad magic"), "{e}");
    let e = read_npy(&write("short.npy", &good[..9])).unwrap_err();
    assert!(e.to_string().contains("header"), "{e}");
    let e = read_npy(&write("header.npy", &good[..40])).unwrap_err();
    assert!(e.to_string().contains("shorter"), "{e}");
    let e = read_npy(&write("data.npy", &good[..good.len() - 3])).unwrap_err();
    assert!(e.to_string().contains("truncated") && e.to_string().contains("data.npy"), "{e}");
    let mut extra = good.clone();
    extra.push(0);
    assert!(read_npy(&write("extra.npy", &extra)).is_err());
    let mut version = good.clone();
    version[6] = 9;
    let e = read_npy(&write("version.npy", &version)).unwrap_err();
    assert!(e.to_string().contains("version 9.0"), "{e}");
    let mut dtype = good.clone();
    let at = dtype.windows(3).position(|w| w == b"<f8").unwrap();
    dtype[at..at + 3].copy_from_slice(b"<c8");
    let e = read_npy(&write("dtype.npy", &dtype)).unwrap_err();
    assert!(e.to_string().contains("unsupported npy dtype"), "{e}");
}

#[test]
fn npz_compressed_entry_and_corruption() {
    // numpy.savez_compressed entries (deflated) are read: see tests/numpy.rs.
    let compressed = read_npz(&common::test_data("savez_compressed.npz")).unwrap();
    assert_eq!(compressed[0].1.data, vec![0.0, 1.5, 2.5]);
    let e = read_npz(&write("magic.npz", b"not a zip at all")).unwrap_err();
    assert!(e.to_string().contains("bad magic"), "{e}");
    let good = std::fs::read(common::test_data("savez.npz")).unwrap();
    let e = read_npz(&write("trunc.npz", &good[..good.len() / 2])).unwrap_err();
    assert!(e.to_string().contains("end-of-central-directory"), "{e}");
    // Flip one data byte: the CRC check catches it.
    let mut corrupt = good.clone();
    let at = corrupt.windows(6).position(|w| w == b"\x93NUMPY").unwrap() + 100;
    corrupt[at] ^= 0x40;
    let e = read_npz(&write("crc.npz", &corrupt)).unwrap_err();
    assert!(e.to_string().contains("CRC-32 mismatch"), "{e}");
}
