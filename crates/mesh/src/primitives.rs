//! Analytic test shapes: icospheres, flat grids, open cylinders.
//!
//! Used by tests across the workspace (their spectra and curvatures are known
//! in closed form) and by examples.

use std::collections::HashMap;

use crate::TriMesh;

/// The unit icosphere after `subdivisions` rounds of 1-to-4 splitting with
/// projection onto the sphere: 10·4ˢ + 2 vertices, 20·4ˢ faces, outward orientation.
pub fn icosphere(subdivisions: usize) -> TriMesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut positions: Vec<[f64; 3]> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .into_iter()
    .map(normalize)
    .collect();
    let mut faces: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut midpoint: HashMap<(usize, usize), usize> = HashMap::new();
        let mut mid = |a: usize, b: usize, positions: &mut Vec<[f64; 3]>| {
            *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (p, q) = (positions[a], positions[b]);
                positions.push(normalize([p[0] + q[0], p[1] + q[1], p[2] + q[2]]));
                positions.len() - 1
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let ab = mid(a, b, &mut positions);
            let bc = mid(b, c, &mut positions);
            let ca = mid(c, a, &mut positions);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    TriMesh { positions, faces }
}

/// The flat grid over `[0, width] × [0, height]` (z = 0) with `nx × ny`
/// squares, each cut along the same diagonal: (nx+1)(ny+1) vertices, row-major
/// (vertex `i + j (nx+1)` sits at `(i w/nx, j h/ny)`).
pub fn grid(nx: usize, ny: usize, width: f64, height: f64) -> TriMesh {
    let (nx, ny) = (nx.max(1), ny.max(1));
    let mut positions = Vec::with_capacity((nx + 1) * (ny + 1));
    for j in 0..=ny {
        for i in 0..=nx {
            positions.push([i as f64 * width / nx as f64, j as f64 * height / ny as f64, 0.0]);
        }
    }
    let id = |i: usize, j: usize| i + j * (nx + 1);
    let mut faces = Vec::with_capacity(2 * nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    TriMesh { positions, faces }
}

/// An open cylinder of radius `radius` and height `height` around the z axis,
/// with `around` vertices per ring and `rings + 1` rings (no caps).
pub fn cylinder(radius: f64, height: f64, around: usize, rings: usize) -> TriMesh {
    let (around, rings) = (around.max(3), rings.max(1));
    let mut positions = Vec::with_capacity(around * (rings + 1));
    for r in 0..=rings {
        let z = height * r as f64 / rings as f64;
        for a in 0..around {
            let phi = std::f64::consts::TAU * a as f64 / around as f64;
            positions.push([radius * phi.cos(), radius * phi.sin(), z]);
        }
    }
    let id = |a: usize, r: usize| a % around + r * around;
    let mut faces = Vec::with_capacity(2 * around * rings);
    for r in 0..rings {
        for a in 0..around {
            faces.push([id(a, r), id(a + 1, r), id(a + 1, r + 1)]);
            faces.push([id(a, r), id(a + 1, r + 1), id(a, r + 1)]);
        }
    }
    TriMesh { positions, faces }
}

fn normalize(p: [f64; 3]) -> [f64; 3] {
    let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    [p[0] / n, p[1] / n, p[2] / n]
}
