//! Shapes and rigid motions shared by the unit tests of the contextual
//! families: an asymmetric bumpy sphere, a rotation with a translation, and
//! a vertex permutation, and the invariance check built on them.

use crate::Descriptors;
use modlat_mesh::TriMesh;
use modlat_mesh::primitives::icosphere;

/// A unit icosphere pushed in and out by a smooth bump field with no
/// symmetry (so no two vertices are alike).
pub(crate) fn bumpy_sphere(subdivisions: usize) -> TriMesh {
    icosphere(subdivisions)
        .map_positions(|p| {
            let f = 1.0 + 0.15 * (2.0 * p[0] + 0.3).sin() * (1.5 * p[1] - 0.2).cos() + 0.1 * (3.0 * p[2] + p[0]).sin();
            [1.3 * f * p[0], f * p[1], 0.8 * f * p[2]]
        })
        .unwrap_or_else(|_| icosphere(subdivisions))
}

/// A rotation (about an oblique axis) followed by a translation.
pub(crate) fn moved(mesh: &TriMesh) -> TriMesh {
    let (a, b) = (0.7f64, -1.1f64);
    let rz = |p: [f64; 3]| [a.cos() * p[0] - a.sin() * p[1], a.sin() * p[0] + a.cos() * p[1], p[2]];
    let rx = |p: [f64; 3]| [p[0], b.cos() * p[1] - b.sin() * p[2], b.sin() * p[1] + b.cos() * p[2]];
    mesh.map_positions(|p| {
        let q = rx(rz(p));
        [q[0] + 3.0, q[1] - 2.0, q[2] + 0.5]
    })
    .unwrap_or_else(|_| mesh.clone())
}

/// The mesh with its vertices in another order: `new[i] = old[order[i]]`.
pub(crate) fn permuted(mesh: &TriMesh) -> (TriMesh, Vec<usize>) {
    let n = mesh.n_vertices();
    let order: Vec<usize> = (0..n).map(|i| (i * 7919 + 13) % n).collect();
    let mut inverse = vec![0; n];
    for (i, &o) in order.iter().enumerate() {
        inverse[o] = i;
    }
    let positions = order.iter().map(|&o| mesh.positions()[o]).collect();
    let faces = mesh.faces().iter().rev().map(|f| [inverse[f[1]], inverse[f[2]], inverse[f[0]]]).collect();
    (TriMesh::new(positions, faces).unwrap_or_else(|_| mesh.clone()), order)
}

/// Asserts that `compute` gives the values it gives on `mesh` on the mesh
/// [`moved`] and, vertex for vertex, on the mesh [`permuted`]: every value
/// `x` within `tol · max(x, floor)`.
pub(crate) fn assert_rigid_and_order_invariant(
    mesh: &TriMesh,
    compute: impl Fn(&TriMesh) -> Descriptors,
    tol: f64,
    floor: f64,
) {
    let a = compute(mesh);
    let b = compute(&moved(mesh));
    let (p, order) = permuted(mesh);
    let c = compute(&p);
    for (i, &v) in order.iter().enumerate() {
        for j in 0..a.len() {
            let x = a.values[(v, j)];
            assert!((x - b.values[(v, j)]).abs() < tol * x.max(floor), "moved: vertex {v}, column {j}");
            assert!((x - c.values[(i, j)]).abs() < tol * x.max(floor), "permuted: vertex {v}, column {j}");
        }
    }
}
