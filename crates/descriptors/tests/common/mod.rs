//! Test meshes generated in code (icospheres, cylinders, noisy spheres) and
//! the location of the real data.
#![allow(dead_code, clippy::unwrap_used)]

use std::path::PathBuf;

use modlat_mesh::TriMesh;

/// An icosphere of radius `radius` after `level` midpoint subdivisions,
/// faces counter-clockwise seen from outside.
pub fn icosphere(level: usize, radius: f64) -> TriMesh {
    let unit = modlat_mesh::primitives::icosphere(level);
    orient_outward(unit.map_positions(|v| v.map(|c| c * radius)).unwrap())
}

/// Flips every face if the signed volume is negative.
pub fn orient_outward(mesh: TriMesh) -> TriMesh {
    let mut vol = 0.0;
    for f in 0..mesh.n_faces() {
        let [a, b, c] = mesh.corners(f);
        vol += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    if vol >= 0.0 {
        return mesh;
    }
    let (p, f) = mesh.into_parts();
    TriMesh::new(p, f.into_iter().map(|[a, b, c]| [a, c, b]).collect()).unwrap()
}

/// An open cylinder of radius `radius` around the z axis, `around` vertices
/// per ring, `rings` rings over height `height`, normals pointing outward.
/// Rings are staggered by half a step so that the triangles are nearly equilateral.
pub fn cylinder(around: usize, rings: usize, radius: f64, height: f64) -> TriMesh {
    let mut p = Vec::new();
    for r in 0..rings {
        let z = height * r as f64 / (rings - 1) as f64;
        let shift = if r % 2 == 0 { 0.0 } else { 0.5 };
        for a in 0..around {
            let phi = 2.0 * std::f64::consts::PI * (a as f64 + shift) / around as f64;
            p.push([radius * phi.cos(), radius * phi.sin(), z]);
        }
    }
    let mut f = Vec::new();
    let id = |r: usize, a: usize| r * around + a % around;
    for r in 0..rings - 1 {
        for a in 0..around {
            if r % 2 == 0 {
                f.push([id(r, a), id(r, a + 1), id(r + 1, a)]);
                f.push([id(r, a + 1), id(r + 1, a + 1), id(r + 1, a)]);
            } else {
                f.push([id(r, a), id(r + 1, a + 1), id(r + 1, a)]);
                f.push([id(r, a), id(r, a + 1), id(r + 1, a + 1)]);
            }
        }
    }
    let mesh = TriMesh::new(p, f).unwrap();
    // Outward: the normal of the first face must point away from the axis.
    let [a, b, c] = mesh.corners(0);
    let n = modlat_mesh::cross(modlat_mesh::sub(b, a), modlat_mesh::sub(c, a));
    if n[0] * a[0] + n[1] * a[1] >= 0.0 {
        mesh
    } else {
        let (p, f) = mesh.into_parts();
        TriMesh::new(p, f.into_iter().map(|[a, b, c]| [a, c, b]).collect()).unwrap()
    }
}

/// A small deterministic pseudo-random generator (SplitMix64).
pub struct Rng(pub u64);

impl Rng {
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// An icosphere with radii perturbed by up to `amount` (relative), so that
/// its spectrum has no repeated eigenvalues.
pub fn bumpy_sphere(level: usize, amount: f64, seed: u64) -> TriMesh {
    let mut rng = Rng(seed);
    let s = icosphere(level, 1.0);
    let (p, f) = s.into_parts();
    // A smooth, asymmetric bump field plus small noise.
    let p = p
        .into_iter()
        .map(|v| {
            let r = 1.0 + amount * (0.6 * v[0] + 0.3 * v[1] * v[1] + 0.2 * v[2] * v[0] + 0.2 * (rng.next_f64() - 0.5));
            v.map(|c| c * r)
        })
        .collect();
    TriMesh::new(p, f).unwrap()
}

/// The real-data directory ([`modlat_io::data_for_test`]): `None` (the skip recorded) if
/// absent; a panic if absent while `MODLAT_REQUIRE_DATA` is set.
pub fn data_dir() -> Option<PathBuf> {
    // MODLAT_REQUIRE_DATA is set: a missing data directory fails the test.
    modlat_io::data_for_test().unwrap_or_else(|e| panic!("{e}"))
}

/// When `present` is false: a panic if `MODLAT_REQUIRE_DATA` asks for the data
/// ([`modlat_io::data_required`]), else the skip recorded ([`modlat_io::record_skip`]).
pub fn require_data(present: bool, path: &std::path::Path) {
    if !present {
        if modlat_io::data_required() {
            panic!("{} not found and MODLAT_REQUIRE_DATA is set", path.display());
        }
        modlat_io::record_skip(&format!("{} not found", path.display()));
    }
}

/// The workspace fixtures directory.
pub fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures")
}
