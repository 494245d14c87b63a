//! Mesh and array IO: read OFF / binary PLY of TOSCA cat0 (27894 vertices), write and read an
//! `.npz` of a 27894 × 100 eigenvector matrix. Python side: benches/python/io_bench.py.
#![allow(clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use modlat_benches::data_dir;
use modlat_io::{NpyArray, PlyOptions, read_mesh, read_npz, write_npz, write_off, write_ply};

fn io(c: &mut Criterion) {
    let Some(data) = data_dir() else {
        eprintln!("skipping io benches");
        return;
    };
    let off = data.join("tosca_hires/cat0.off");
    if !off.is_file() {
        eprintln!("skipping io benches: {} not found", off.display());
        return;
    }
    let mesh = read_mesh(&off).unwrap();
    let n = mesh.n_vertices();
    let scratch = std::env::temp_dir().join(format!("modlat-io-bench-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).unwrap();
    let ply = scratch.join("cat0.ply");
    write_ply(&ply, &mesh, &PlyOptions { binary: true, ..Default::default() }).unwrap();
    let evecs = NpyArray::matrix(n, 100, (0..n * 100).map(|i| (i as f64).sin()).collect()).unwrap();
    let npz = scratch.join("evecs.npz");

    let mut group = c.benchmark_group("io");
    group.sample_size(20);
    group.bench_function(format!("read_off/cat0/{n}v"), |b| b.iter(|| read_mesh(&off).unwrap()));
    group.bench_function(format!("read_ply_binary/cat0/{n}v"), |b| b.iter(|| read_mesh(&ply).unwrap()));
    let out = scratch.join("out.off");
    group.bench_function(format!("write_off/cat0/{n}v"), |b| b.iter(|| write_off(&out, &mesh).unwrap()));
    group.bench_function(format!("write_npz/{n}x100"), |b| b.iter(|| write_npz(&npz, &[("evecs", &evecs)]).unwrap()));
    group.bench_function(format!("read_npz/{n}x100"), |b| b.iter(|| read_npz(&npz).unwrap()));
    group.finish();
    let _ = std::fs::remove_dir_all(&scratch);
}

criterion_group!(benches, io);
criterion_main!(benches);
