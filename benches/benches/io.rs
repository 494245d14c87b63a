//! Mesh and array IO: read OFF / binary PLY of TOSCA cat0 (27894 vertices), write and read an
//! `.npz` of a 27894 × 100 eigenvector matrix (whole, and streamed by columns as the CLI does).
//! Python side: benches/python/io_bench.py.
#![allow(clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use modlat_benches::data_dir;
use modlat_io::{
    NpyArray, NpzArray, PlyOptions, RowSink, read_mesh, read_npz, read_npz_streamed, write_npz, write_npz_arrays,
    write_off, write_ply,
};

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
    // The spectrum path of the CLI: eigenvectors by columns (a column-major matrix), streamed
    // to the file; read back block by block straight into columns.
    let columns: Vec<Vec<f64>> = (0..100).map(|j| (0..n).map(|i| evecs.data[i * 100 + j]).collect()).collect();
    let refs: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
    group.bench_function(format!("write_npz_columns/{n}x100"), |b| {
        b.iter(|| write_npz_arrays(&npz, &[("evecs", NpzArray::Columns { rows: n, columns: &refs })]).unwrap())
    });
    group.bench_function(format!("read_npz_streamed/{n}x100"), |b| {
        b.iter(|| {
            let mut sink = Columns(vec![vec![0.0; n]; 100]);
            read_npz_streamed(&npz, "evecs", &mut sink).unwrap();
            sink
        })
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&scratch);
}

/// Receives a streamed matrix into its columns.
struct Columns(Vec<Vec<f64>>);

impl RowSink for Columns {
    fn start(&mut self, _shape: &[usize]) -> Result<(), String> {
        Ok(())
    }
    fn rows(&mut self, first: usize, values: &[f64]) {
        let k = self.0.len();
        for (j, col) in self.0.iter_mut().enumerate() {
            for (i, x) in col[first..first + values.len() / k].iter_mut().enumerate() {
                *x = values[i * k + j];
            }
        }
    }
}

criterion_group!(benches, io);
criterion_main!(benches);
