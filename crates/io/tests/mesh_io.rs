//! Mesh reading and writing: round trips (bit-exact), dialects, PLY scalars, atomic writes.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use modlat_io::{Colormap, IoError, PlyOptions, read_mesh, read_raw, write_off, write_ply};
use modlat_mesh::TriMesh;
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{DefaultElement, Property};
use proptest::prelude::*;

fn tetrahedron() -> TriMesh {
    TriMesh::new(
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
    .unwrap()
}

/// Writes with every writer, reads back, and checks bit-identical positions and identical faces.
fn assert_round_trips(mesh: &TriMesh, dir: &Path) {
    let bits = |m: &TriMesh| m.positions().iter().map(|p| p.map(f64::to_bits)).collect::<Vec<_>>();
    let off = dir.join("m.off");
    write_off(&off, mesh).unwrap();
    let ascii = dir.join("a.ply");
    write_ply(&ascii, mesh, &PlyOptions::default()).unwrap();
    let binary = dir.join("b.ply");
    write_ply(&binary, mesh, &PlyOptions { binary: true, ..Default::default() }).unwrap();
    for path in [off, ascii, binary] {
        let back = read_mesh(&path).unwrap();
        assert_eq!(bits(&back), bits(mesh), "{}", path.display());
        assert_eq!(back.faces(), mesh.faces(), "{}", path.display());
    }
}

#[test]
fn wolf0_fixture_has_the_documented_counts_and_round_trips() {
    let mesh = read_mesh(&common::fixtures().join("wolf0.off")).unwrap();
    assert_eq!((mesh.n_vertices(), mesh.n_faces()), (4344, 8684));
    assert_eq!(mesh.positions()[0], [3.106520, 50.349998, 52.238998]);
    assert_round_trips(&mesh, &common::scratch("wolf0"));
}

#[test]
fn awkward_floats_round_trip_bit_exactly() {
    let mesh = TriMesh::new(
        vec![[0.1, 1e-300, -2.5e300], [f64::MIN_POSITIVE, 5e-324, 1.0 / 3.0], [-0.0, f64::MAX, f64::EPSILON]],
        vec![[0, 1, 2]],
    )
    .unwrap();
    assert_round_trips(&mesh, &common::scratch("floats"));
}

fn arb_mesh() -> impl Strategy<Value = TriMesh> {
    (3usize..40).prop_flat_map(|n| {
        let coord = prop_oneof![any::<f64>().prop_filter("finite", |v| v.is_finite()), -10.0f64..10.0];
        let positions = proptest::collection::vec([coord.clone(), coord.clone(), coord], n);
        let face = (0..n, 0..n, 0..n).prop_filter("distinct", |(a, b, c)| a != b && b != c && a != c);
        let faces = proptest::collection::vec(face.prop_map(|(a, b, c)| [a, b, c]), 1..60);
        (positions, faces).prop_map(|(p, f)| TriMesh::new(p, f).unwrap())
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    #[test]
    fn random_meshes_round_trip(mesh in arb_mesh()) {
        assert_round_trips(&mesh, &common::scratch("proptest"));
    }
}

#[test]
fn coff_with_colours_comments_and_blank_lines() {
    let dir = common::scratch("coff");
    let text = "# a comment before the header\nCOFF\n\n# counts follow\n4 2 0\n\
        0 0 0 255 0 0 255   # red\n1 0 0 0 255 0 255\n\n1 1 0 0 0 255 255\n0 1 0 10 20 30 40\n\
        3 0 1 2 255 255 255 # face colour\n3 0 2 3 0.5 0.5 0.5 1\n";
    let path = common::write(&dir, "c.off", text);
    let mesh = read_mesh(&path).unwrap();
    assert_eq!(mesh.positions(), &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]);
    assert_eq!(mesh.faces(), &[[0, 1, 2], [0, 2, 3]]);
}

#[test]
fn noff_normals_are_ignored() {
    let dir = common::scratch("noff");
    let path = common::write(&dir, "n.off", "NOFF 3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n");
    assert_eq!(read_mesh(&path).unwrap().positions()[1], [1.0, 0.0, 0.0]);
}

#[test]
fn quad_mesh_is_fan_triangulated_with_same_area() {
    // A 2 x 1 strip of unit quads (area 2) and a pentagon, in OFF, OBJ and PLY.
    let dir = common::scratch("quads");
    let off = "OFF\n6 2 0\n0 0 0\n1 0 0\n2 0 0\n2 1 0\n1 1 0\n0 1 0\n4 0 1 4 5\n4 1 2 3 4\n";
    let obj = "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 2 1 0\nv 1 1 0\nv 0 1 0\ng left\nf 1 2 5 6\ng right\nf 2/1 3/1 4/1 5/1\n";
    let ply = "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\nproperty float z\n\
        element face 2\nproperty list uchar uint vertex_index\nend_header\n\
        0 0 0\n1 0 0\n2 0 0\n2 1 0\n1 1 0\n0 1 0\n4 0 1 4 5\n4 1 2 3 4\n";
    for (name, text) in [("q.off", off), ("q.OBJ", obj), ("q.ply", ply)] {
        let mesh = read_mesh(&common::write(&dir, name, text)).unwrap();
        assert_eq!(mesh.faces(), &[[0, 1, 4], [0, 4, 5], [1, 2, 3], [1, 3, 4]], "{name}");
        assert!((mesh.total_area() - 2.0).abs() < 1e-15, "{name}");
        assert!(mesh.validate().is_clean(), "{name}");
    }
}

#[test]
fn obj_matches_tobj_up_to_its_first_use_renumbering() {
    let dir = common::scratch("obj-tobj");
    let mesh = read_mesh(&common::fixtures().join("wolf0.off")).unwrap();
    // An OBJ whose faces use vertices out of file order, split into two groups.
    let mut text = String::from("# wolf as obj\n");
    for p in mesh.positions() {
        text.push_str(&format!("v {:?} {:?} {:?}\n", p[0], p[1], p[2]));
    }
    let half = mesh.n_faces() / 2;
    for (f, [a, b, c]) in mesh.faces().iter().enumerate().rev() {
        if f == half {
            text.push_str("g second\n");
        }
        text.push_str(&format!("f {}/1 {}/1 {}/1\n", a + 1, b + 1, c + 1));
    }
    text.push_str("vt 0 0\n");
    let path = common::write(&dir, "wolf.obj", &text);
    let ours = read_mesh(&path).unwrap();
    assert_eq!(ours.positions(), mesh.positions(), "vertex i must be the i-th `v` line");
    let mut faces: Vec<_> = ours.faces().to_vec();
    faces.reverse();
    assert_eq!(faces, mesh.faces());

    // tobj: per group, vertices in first-use order. Map its triangles back through positions.
    let options = tobj::LoadOptions { triangulate: true, ..Default::default() };
    let (models, _) = tobj::load_obj(&path, &options).unwrap();
    let tobj_triangles: Vec<[[f64; 3]; 3]> = models
        .iter()
        .flat_map(|m| {
            let p = &m.mesh.positions;
            m.mesh.indices.chunks(3).map(move |t| {
                t.iter()
                    .map(|&i| [p[3 * i as usize], p[3 * i as usize + 1], p[3 * i as usize + 2]])
                    .collect::<Vec<_>>()
                    .try_into()
                    .unwrap()
            })
        })
        .collect();
    let our_triangles: Vec<[[f64; 3]; 3]> = (0..ours.n_faces()).map(|f| ours.corners(f)).collect();
    assert_eq!(tobj_triangles, our_triangles);
    let tobj_vertices: usize = models.iter().map(|m| m.mesh.positions.len() / 3).sum();
    assert!(tobj_vertices > mesh.n_vertices(), "tobj duplicates the vertices shared by the two groups");
}

#[test]
fn binary_big_endian_ply_with_double_and_int_lists() {
    let dir = common::scratch("ply-be");
    let mut bytes = b"ply\nformat binary_big_endian 1.0\ncomment hand made\nelement vertex 3\n\
        property double x\nproperty double y\nproperty double z\nproperty uchar red\n\
        element face 1\nproperty list int short vertex_indices\nelement edge 1\nproperty int a\nend_header\n"
        .to_vec();
    for p in [[0.5f64, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, -3.25]] {
        for c in p {
            bytes.extend_from_slice(&c.to_be_bytes());
        }
        bytes.push(200);
    }
    bytes.extend_from_slice(&3i32.to_be_bytes());
    for i in [0i16, 1, 2] {
        bytes.extend_from_slice(&i.to_be_bytes());
    }
    bytes.extend_from_slice(&7i32.to_be_bytes());
    let mesh = read_mesh(&common::write(&dir, "be.ply", bytes)).unwrap();
    assert_eq!(mesh.positions(), &[[0.5, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, -3.25]]);
    assert_eq!(mesh.faces(), &[[0, 1, 2]]);
}

/// Reads `quality` and `red green blue` of every vertex with ply-rs-bw's generic parser.
fn scalar_properties(path: &Path) -> Vec<(f32, [u8; 3])> {
    let mut file = std::fs::File::open(path).unwrap();
    let ply = Parser::<DefaultElement>::new().read_ply(&mut file).unwrap();
    ply.payload["vertex"]
        .iter()
        .map(|v| {
            let Property::Float(q) = v["quality"] else { panic!("quality is not float") };
            let c = |k: &str| match v[k] {
                Property::UChar(c) => c,
                _ => panic!("{k} is not uchar"),
            };
            (q, [c("red"), c("green"), c("blue")])
        })
        .collect()
}

#[test]
fn ply_scalar_is_written_as_quality_and_colours() {
    let dir = common::scratch("ply-scalar");
    let mesh = tetrahedron();
    let scalar = [2.0, -1.0, 0.5, 5.0];
    for binary in [false, true] {
        let path = dir.join(format!("s{binary}.ply"));
        let options =
            PlyOptions { binary, scalar: Some(&scalar), colormap: Colormap::Coolwarm, range: None, rgb: None };
        write_ply(&path, &mesh, &options).unwrap();
        let props = scalar_properties(&path);
        let expected: Vec<(f32, [u8; 3])> =
            scalar.iter().map(|&s| (s as f32, Colormap::Coolwarm.rgb((s + 1.0) / 6.0))).collect();
        assert_eq!(props, expected);
        assert_eq!(props[1].1, Colormap::Coolwarm.rgb(0.0), "minimum gets the first colour");
        assert_eq!(props[3].1, Colormap::Coolwarm.rgb(1.0), "maximum gets the last colour");
        // Geometry is still readable and exact.
        assert_eq!(read_mesh(&path).unwrap(), mesh);
    }
    // An explicit range clamps; a constant scalar maps to the middle colour.
    let path = dir.join("range.ply");
    let options = PlyOptions { scalar: Some(&scalar), range: Some((0.0, 1.0)), ..Default::default() };
    write_ply(&path, &mesh, &options).unwrap();
    let colours: Vec<[u8; 3]> = scalar_properties(&path).iter().map(|p| p.1).collect();
    let v = Colormap::Viridis;
    assert_eq!(colours, vec![v.rgb(1.0), v.rgb(0.0), v.rgb(0.5), v.rgb(1.0)]);
    let constant = [3.0; 4];
    write_ply(&path, &mesh, &PlyOptions { scalar: Some(&constant), ..Default::default() }).unwrap();
    assert!(scalar_properties(&path).iter().all(|p| p.1 == v.rgb(0.5)));
}

#[test]
fn ply_rgb_colours_are_written_per_vertex_without_quality() {
    let dir = common::scratch("ply-rgb");
    let mesh = tetrahedron();
    let rgb = [[255, 0, 0], [0, 255, 0], [0, 0, 255], [10, 20, 30]];
    for binary in [false, true] {
        let path = dir.join(format!("c{binary}.ply"));
        write_ply(&path, &mesh, &PlyOptions { binary, rgb: Some(&rgb), ..Default::default() }).unwrap();
        let mut file = std::fs::File::open(&path).unwrap();
        let ply = Parser::<DefaultElement>::new().read_ply(&mut file).unwrap();
        let got: Vec<[u8; 3]> = ply.payload["vertex"]
            .iter()
            .map(|v| {
                assert!(!v.contains_key("quality"), "no quality without a scalar");
                let c = |k: &str| match v[k] {
                    Property::UChar(c) => c,
                    _ => panic!("{k} is not uchar"),
                };
                [c("red"), c("green"), c("blue")]
            })
            .collect();
        assert_eq!(got, rgb);
        assert_eq!(read_mesh(&path).unwrap(), mesh);
    }
    let path = dir.join("bad.ply");
    let e = write_ply(&path, &mesh, &PlyOptions { rgb: Some(&rgb[..3]), ..Default::default() }).unwrap_err();
    assert!(e.to_string().contains("3 colours") && e.to_string().contains("4 vertices"), "{e}");
    let scalar = [0.0; 4];
    let e = write_ply(&path, &mesh, &PlyOptions { rgb: Some(&rgb), scalar: Some(&scalar), ..Default::default() })
        .unwrap_err();
    assert!(e.to_string().contains("not both"), "{e}");
    assert!(!path.exists(), "a refused write leaves no file");
}

#[test]
fn bad_scalars_are_errors_naming_the_vertex_and_leave_the_old_file() {
    let dir = common::scratch("ply-bad-scalar");
    let mesh = tetrahedron();
    let path = common::write(&dir, "keep.ply", "old contents");
    let short = [1.0, 2.0];
    let e = write_ply(&path, &mesh, &PlyOptions { scalar: Some(&short), ..Default::default() }).unwrap_err();
    assert!(matches!(e, IoError::Mismatch { .. }), "{e}");
    assert!(e.to_string().contains("2 values") && e.to_string().contains("4 vertices"), "{e}");
    let nan = [1.0, 2.0, f64::NAN, 3.0];
    let e = write_ply(&path, &mesh, &PlyOptions { scalar: Some(&nan), ..Default::default() }).unwrap_err();
    assert!(e.to_string().contains("vertex 2"), "{e}");
    let e =
        write_ply(&path, &mesh, &PlyOptions { scalar: Some(&[0.0; 4]), range: Some((1.0, 0.0)), ..Default::default() })
            .unwrap_err();
    assert!(matches!(e, IoError::Mismatch { .. }), "{e}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "old contents");
}

#[test]
fn failed_write_keeps_the_existing_file_and_leaves_no_temp() {
    let dir = common::scratch("atomic");
    let mesh = tetrahedron();
    // The temporary file cannot be created when `<path>.tmp` is a directory.
    let path = common::write(&dir, "m.off", "precious");
    std::fs::create_dir(dir.join("m.off.tmp")).unwrap();
    let e = write_off(&path, &mesh).unwrap_err();
    assert!(matches!(e, IoError::Write { .. }), "{e}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "precious");
    // A successful write replaces the file and removes the temporary.
    let ok = dir.join("n.off");
    write_off(&ok, &mesh).unwrap();
    assert!(!dir.join("n.off.tmp").exists());
    assert_eq!(read_raw(&ok).unwrap().faces, mesh.faces());
    // Writing into a missing directory is a write error naming the path.
    let e = write_off(&dir.join("missing/x.off"), &mesh).unwrap_err();
    assert!(e.to_string().contains("missing/x.off"), "{e}");
}
