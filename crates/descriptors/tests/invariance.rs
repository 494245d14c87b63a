//! Equivariance under vertex permutation, invariance under rigid motion,
#![allow(clippy::unwrap_used)]
//! and corresponding descriptors from one resolved spec on two shapes.

mod common;

use common::bumpy_sphere;
use modlat_descriptors::{DescriptorInput, DescriptorSpec, Descriptors, Operators, ResolvedSpec};
use modlat_laplace::{EigsMethod, EigsOptions, MassKind, Spectrum, SpectrumOptions};
use modlat_mesh::TriMesh;
use proptest::prelude::*;

const SPEC: &str = "hks:6,hks:3@scaled,wks:6,sihks:4,curv:4@t=[1e-3,0.1],gauss:3@t=[1e-3,0.1]";

fn spectrum(mesh: &TriMesh) -> Spectrum {
    let options = SpectrumOptions {
        mass: MassKind::Barycentric,
        eigs: EigsOptions { method: EigsMethod::Dense, ..Default::default() },
    };
    Spectrum::compute(mesh, 30, &options).unwrap()
}

fn descriptors(mesh: &TriMesh, resolved: Option<&ResolvedSpec>) -> (Descriptors, ResolvedSpec) {
    let s = spectrum(mesh);
    let ops = Operators::with_mass(mesh, s.mass.clone()).unwrap();
    let input = DescriptorInput::new().with_mesh(mesh).with_spectrum(&s).with_operators(&ops);
    match resolved {
        Some(r) => (r.compute(&input).unwrap(), r.clone()),
        None => DescriptorSpec::parse(SPEC).unwrap().compute(&input).unwrap(),
    }
}

/// Largest |a[map[i], j] − b[i, j]| relative to the largest |a[·, j]|, over columns.
fn max_column_error(a: &Descriptors, b: &Descriptors, map: &[usize]) -> f64 {
    let mut worst = 0.0_f64;
    for j in 0..a.len() {
        let scale = a.values.col(j).iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let err = (0..b.n_vertices()).map(|i| (a.values[(map[i], j)] - b.values[(i, j)]).abs()).fold(0.0, f64::max);
        worst = worst.max(err / scale);
    }
    worst
}

fn permutation(n: usize, seed: u64) -> Vec<usize> {
    let mut rng = common::Rng(seed);
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = (rng.next_f64() * (i + 1) as f64) as usize;
        order.swap(i, j.min(i));
    }
    order
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]
    #[test]
    fn descriptors_are_equivariant_under_vertex_permutation(seed in 0u64..1_000_000) {
        let mesh = bumpy_sphere(2, 0.25, seed);
        let order = permutation(mesh.n_vertices(), seed ^ 0xabc);
        let permuted = mesh.permute_vertices(&order).unwrap();
        let (a, resolved) = descriptors(&mesh, None);
        let (b, _) = descriptors(&permuted, Some(&resolved));
        prop_assert_eq!(a.names(), b.names());
        let err = max_column_error(&a, &b, &order);
        prop_assert!(err < 1e-8, "permutation changed a descriptor by {:e}", err);
    }
}

#[test]
fn descriptors_are_invariant_under_rigid_motion() {
    let mesh = bumpy_sphere(2, 0.25, 42);
    let (c, s) = (0.6_f64.cos(), 0.6_f64.sin());
    // Rotation about (1, 1, 0)/√2 by a composite of two axis rotations, then a translation.
    let moved = mesh
        .map_positions(|p| {
            let q = [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]];
            let r = [q[0], c * q[1] - s * q[2], s * q[1] + c * q[2]];
            [r[0] + 3.0, r[1] - 1.0, r[2] + 0.5]
        })
        .unwrap();
    let (a, resolved) = descriptors(&mesh, None);
    let (b, _) = descriptors(&moved, Some(&resolved));
    let identity: Vec<usize> = (0..mesh.n_vertices()).collect();
    let err = max_column_error(&a, &b, &identity);
    println!("rigid motion: max relative change {err:.2e}");
    assert!(err < 1e-8);
    // A reflection flips the orientation: HKS stays, signed mean curvature
    // keeps its sign only because the faces are flipped with it.
    let (p, f) = mesh.clone().into_parts();
    let mirrored = TriMesh::new(
        p.into_iter().map(|v| [-v[0], v[1], v[2]]).collect(),
        f.into_iter().map(|[a, b, c]| [a, c, b]).collect(),
    )
    .unwrap();
    let (m, _) = descriptors(&mirrored, Some(&resolved));
    assert!(max_column_error(&a, &m, &identity) < 1e-8);
}

#[test]
fn one_resolved_spec_gives_corresponding_descriptors_on_a_deformed_shape() {
    // A near-isometric pair: the same bumpy sphere and a slightly different one.
    let source = bumpy_sphere(3, 0.2, 9);
    let target = bumpy_sphere(3, 0.21, 9);
    let (a, resolved) = descriptors(&source, None);
    let (b, _) = descriptors(&target, Some(&resolved));
    let identity: Vec<usize> = (0..source.n_vertices()).collect();
    let reused = max_column_error(&a, &b, &identity);
    // Resolving again on the target picks other scales (its own spectrum).
    let (c, own) = descriptors(&target, None);
    assert_ne!(own, resolved);
    assert_eq!(c.len(), a.len());
    let n = source.n_vertices();
    let wrong: Vec<usize> = (0..n).map(|i| (i + n / 2) % n).collect();
    let wrong_map = max_column_error(&a, &b, &wrong);
    println!("deformed pair, shared scales: max relative column difference {reused:.3e}, wrong map {wrong_map:.3e}");
    assert!(reused < 0.1, "measured 7.7e-2");
    assert!(wrong_map > 3.0 * reused);
}
