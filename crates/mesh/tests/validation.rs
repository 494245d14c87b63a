//! Every problem the validation report names, the repairs and their vertex
//! maps, components and boundary loops — on hand-built meshes.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use modlat_mesh::primitives::{cylinder, grid, icosphere};
use modlat_mesh::{MeshError, Problem, RepairOptions, TriMesh, boundary_loops, connected_components, repair, validate};

fn square() -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    (vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2], [0, 2, 3]])
}

#[test]
fn clean_meshes_have_clean_reports_and_the_right_euler_characteristic() {
    let sphere = icosphere(2);
    let r = sphere.validate();
    assert!(r.is_clean(), "{r}");
    assert_eq!(r.euler_characteristic, 2);
    assert_eq!(r.n_boundary_edges, 0);
    let disk = grid(4, 3, 1.0, 1.0).validate();
    assert!(disk.is_clean());
    assert_eq!(disk.euler_characteristic, 1);
    assert_eq!(disk.n_boundary_edges, 2 * (4 + 3));
    let tube = cylinder(1.0, 2.0, 12, 4).validate();
    assert_eq!(tube.euler_characteristic, 0);
}

#[test]
fn non_finite_coordinates_are_named_and_rejected() {
    let (mut p, f) = square();
    p[2][1] = f64::NAN;
    p[3][0] = f64::INFINITY;
    let r = validate(&p, &f);
    let bad: Vec<&Problem> = r.of_kind("non_finite_coordinate").collect();
    assert_eq!(bad, vec![&Problem::NonFiniteCoordinate { vertex: 2 }, &Problem::NonFiniteCoordinate { vertex: 3 }]);
    assert!(r.has_fatal());
    assert_eq!(TriMesh::new(p, f).unwrap_err(), MeshError::NonFiniteCoordinate { vertex: 2 });
}

#[test]
fn out_of_range_and_repeated_indices_are_named_and_rejected() {
    let (p, mut f) = square();
    f.push([0, 1, 9]);
    f.push([1, 1, 2]);
    let r = validate(&p, &f);
    assert!(r.problems.contains(&Problem::IndexOutOfRange { face: 2, index: 9 }));
    assert!(r.problems.contains(&Problem::RepeatedIndex { face: 3 }));
    assert_eq!(
        TriMesh::new(p.clone(), f.clone()).unwrap_err(),
        MeshError::IndexOutOfRange { face: 2, index: 9, n_vertices: 4 }
    );
    f.remove(2);
    assert_eq!(TriMesh::new(p, f).unwrap_err(), MeshError::RepeatedIndex { face: 2, indices: [1, 1, 2] });
}

#[test]
fn zero_area_and_duplicate_faces_are_named() {
    let (mut p, mut f) = square();
    p.push([2.0, 0.0, 0.0]);
    f.push([0, 1, 4]); // collinear: zero area
    f.push([2, 0, 1]); // same vertex set as face 0
    let r = validate(&p, &f);
    assert_eq!(r.count("zero_area_face"), 1);
    assert!(matches!(r.of_kind("zero_area_face").next(), Some(Problem::ZeroAreaFace { face: 2, .. })));
    assert!(r.problems.contains(&Problem::DuplicateFace { face: 3, first: 0 }));
}

#[test]
fn non_manifold_edges_and_vertices_are_named() {
    // Three triangles on the edge (0, 1).
    let p = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 1.0, 0.0], [0.5, -1.0, 0.0], [0.5, 0.0, 1.0]];
    let f = vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]];
    let r = validate(&p, &f);
    assert!(r.problems.contains(&Problem::NonManifoldEdge { a: 0, b: 1, faces: 3 }));
    // Two triangles touching at one vertex (a bow tie).
    let p = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [-1.0, -1.0, 0.0]];
    let f = vec![[0, 1, 2], [0, 3, 4]];
    let r = validate(&p, &f);
    assert_eq!(
        r.of_kind("non_manifold_vertex").collect::<Vec<_>>(),
        vec![&Problem::NonManifoldVertex { vertex: 0, fans: 2 }]
    );
    assert_eq!(r.count("several_components"), 0, "a bow tie is one component");
}

#[test]
fn inconsistent_orientation_is_named() {
    let (p, mut f) = square();
    f[1] = [0, 3, 2]; // flipped
    let r = validate(&p, &f);
    assert_eq!(
        r.of_kind("inconsistent_orientation").collect::<Vec<_>>(),
        vec![&Problem::InconsistentOrientation { a: 0, b: 2 }]
    );
}

#[test]
fn unreferenced_vertices_and_components_are_named() {
    let (mut p, mut f) = square();
    p.push([9.0, 9.0, 9.0]); // 4: unused
    p.extend([[5.0, 0.0, 0.0], [6.0, 0.0, 0.0], [5.0, 1.0, 0.0]]); // 5..8: a second component
    f.push([5, 6, 7]);
    let r = validate(&p, &f);
    assert!(r.problems.contains(&Problem::UnreferencedVertex { vertex: 4 }));
    assert!(r.problems.contains(&Problem::SeveralComponents { count: 2, sizes: vec![4, 3] }));
    assert_eq!(r.n_components, 2);
    let text = r.to_string();
    assert!(text.contains("vertex 4: used by no face"), "{text}");
}

#[test]
fn repairs_happen_only_when_asked_and_report_the_vertex_map() {
    let (mut p, mut f) = square();
    p.push([9.0, 9.0, 9.0]); // 4: unused
    p.extend([[5.0, 0.0, 0.0], [6.0, 0.0, 0.0], [5.0, 1.0, 0.0]]); // 5, 6, 7: small component
    p.push([2.0, 0.0, 0.0]); // 8: collinear with 0, 1
    f.push([5, 6, 7]);
    f.push([0, 1, 8]); // zero area
    f.push([2, 3, 0]); // duplicate of face 1
    let mesh = TriMesh::new(p, f).unwrap();
    // Nothing asked: nothing changes.
    let (same, report) = repair(&mesh, RepairOptions::default()).unwrap();
    assert_eq!(same, mesh);
    assert!(report.dropped_faces.is_empty());
    assert_eq!(report.vertex_map.n_dropped(), 0);
    // Everything asked.
    let (fixed, report) = repair(&mesh, RepairOptions::all()).unwrap();
    assert!(fixed.validate().is_clean(), "{}", fixed.validate());
    assert_eq!(fixed.n_vertices(), 4);
    assert_eq!(fixed.n_faces(), 2);
    assert_eq!(report.dropped_faces, vec![2, 3, 4]);
    assert_eq!(report.vertex_map.new_to_old, vec![0, 1, 2, 3]);
    // Data on the original vertices survives the round trip where kept.
    let data: Vec<f64> = (0..mesh.n_vertices()).map(|i| i as f64 * 1.5).collect();
    let restricted = report.vertex_map.restrict(&data).unwrap();
    assert_eq!(restricted, vec![0.0, 1.5, 3.0, 4.5]);
    let back = report.vertex_map.extend(&restricted, f64::NAN).unwrap();
    assert_eq!(&back[..4], &data[..4]);
    assert!(back[4..].iter().all(|x| x.is_nan()));
    assert!(report.vertex_map.restrict(&data[..3]).is_none(), "length mismatch is refused");
    // Only unreferenced vertices: vertex 4 goes, indices after it shift.
    let (fixed, report) =
        repair(&mesh, RepairOptions { drop_unreferenced_vertices: true, ..Default::default() }).unwrap();
    assert_eq!(fixed.n_vertices(), 8);
    assert_eq!(report.vertex_map.old_to_new[4], None);
    assert_eq!(report.vertex_map.old_to_new[5], Some(4));
}

#[test]
fn components_are_numbered_by_decreasing_size() {
    let (mut p, mut f) = square();
    p.extend([[5.0, 0.0, 0.0], [6.0, 0.0, 0.0], [5.0, 1.0, 0.0]]);
    f.push([4, 5, 6]);
    let c = connected_components(p.len(), &f);
    assert_eq!(c.sizes, vec![4, 3]);
    assert_eq!(c.labels, vec![0, 0, 0, 0, 1, 1, 1]);
}

#[test]
fn boundary_loops_of_a_grid_and_a_cylinder() {
    let g = grid(3, 2, 1.0, 1.0);
    let loops = boundary_loops(&g);
    assert_eq!(loops.len(), 1);
    assert_eq!(loops[0].len(), 2 * (3 + 2));
    let c = cylinder(1.0, 1.0, 10, 3);
    let mut lens: Vec<usize> = boundary_loops(&c).iter().map(Vec::len).collect();
    lens.sort();
    assert_eq!(lens, vec![10, 10]);
    assert!(boundary_loops(&icosphere(1)).is_empty());
}

#[test]
fn permutation_must_be_a_permutation() {
    let (p, f) = square();
    let mesh = TriMesh::new(p, f).unwrap();
    assert!(mesh.permute_vertices(&[0, 1, 2]).is_err());
    assert!(mesh.permute_vertices(&[0, 1, 1, 3]).is_err());
    let m = mesh.permute_vertices(&[3, 2, 1, 0]).unwrap();
    assert_eq!(m.positions()[0], mesh.positions()[3]);
    assert!((m.total_area() - mesh.total_area()).abs() < 1e-15);
}

#[test]
fn a_mesh_needs_faces() {
    assert_eq!(TriMesh::new(vec![[0.0; 3]], vec![]).unwrap_err(), MeshError::NoFaces);
}
