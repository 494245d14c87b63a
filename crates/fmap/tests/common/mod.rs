//! Helpers shared by the fixture-wolf tests (`tests/common/mod.rs`: each test
//! file that says `mod common;` compiles its own copy).
#![allow(dead_code, clippy::unwrap_used)] // not every test file uses every helper

use std::path::Path;

use modlat_mesh::TriMesh;

/// The fixture wolf (TOSCA wolf0, 4344 vertices).
pub fn wolf() -> TriMesh {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/wolf0.off");
    modlat_io::read_mesh(&path).unwrap()
}

/// Sends every `every`-th vertex (those with `v % every == offset`) to its
/// `hops`-ring neighbour: a deterministic perturbation of `map`.
pub fn perturb(mesh: &TriMesh, map: &[usize], every: usize, offset: usize, hops: usize) -> Vec<usize> {
    let nb = modlat_mesh::vertex_neighbors(mesh.n_vertices(), mesh.faces());
    map.iter()
        .enumerate()
        .map(|(v, &image)| {
            if v % every != offset {
                return image;
            }
            let mut w = image;
            for h in 0..hops {
                w = nb[w][(v + h) % nb[w].len()];
            }
            w
        })
        .collect()
}

/// The fraction of entries of `got` equal to `want`'s.
pub fn agreement(got: &[usize], want: &[usize]) -> f64 {
    got.iter().zip(want).filter(|(a, b)| a == b).count() as f64 / want.len() as f64
}
