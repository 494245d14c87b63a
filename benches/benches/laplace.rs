//! Laplacian assembly and the eigensolve (k = 100, 200) on the fixture wolf
//! and on TOSCA cat0. The scipy side: `benches/python/eigs_scipy.py`.
#![allow(clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use modlat_benches::bench_meshes;
use modlat_laplace::{EigsOptions, MassKind, cotan_laplacian, eigs, mass_matrix};

fn assembly(c: &mut Criterion) {
    let mut group = c.benchmark_group("assemble");
    for (name, mesh) in bench_meshes() {
        let n = mesh.n_vertices();
        group.bench_function(format!("cotan/{name}/{n}v"), |b| b.iter(|| cotan_laplacian(&mesh).unwrap()));
        group.bench_function(format!("mass_barycentric/{name}/{n}v"), |b| {
            b.iter(|| mass_matrix(&mesh, MassKind::Barycentric).unwrap())
        });
    }
    group.finish();
}

fn eigensolve(c: &mut Criterion) {
    let mut group = c.benchmark_group("eigs");
    group.sample_size(10);
    for (name, mesh) in bench_meshes() {
        let n = mesh.n_vertices();
        let l = cotan_laplacian(&mesh).unwrap();
        let m = mass_matrix(&mesh, MassKind::Barycentric).unwrap();
        for k in [100, 200] {
            group.bench_function(format!("{name}/{n}v/k{k}"), |b| {
                b.iter(|| eigs(&l, &m, k, &EigsOptions::default()).unwrap())
            });
        }
    }
    group.finish();
}

criterion_group!(benches, assembly, eigensolve);
criterion_main!(benches);
