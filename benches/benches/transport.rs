//! Module build and transport: `ShapeModule::build` from a
//! descriptor matrix, pair set-up and one-function transport, plain and
//! efficient (§3.6), on the TOSCA wolves and cats.
//!
//! Inputs are the |V| × 150 descriptor matrices (`hks:50,wks:50,curv:50`,
//! scales resolved on shape 0) saved as `.npy` in `target/modlat-bench/`
//! (or `$MODLAT_BENCH_DATA`), the same files `benches/python/method_numpy.py`
//! reads, e.g.:
//! `modlat descriptors wolf0.off --spec hks:50,wks:50,curv:50 --out target/modlat-bench/wolf0.npy --names w0.json`
//! `modlat descriptors wolf1.off --resolved w0.json --out target/modlat-bench/wolf1.npy`.
//! Training = every column except every 5th of each family (offset 2); the 30
//! held-out columns are the transported functions. A missing pair is skipped.
//! Modules, solvers and transport options come from the façade's checked
//! configuration (`modlat::MethodConfig`), as in the CLI and xtask.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use faer::Mat;
use modlat::{Method, MethodConfig, SolveConfig, SolverKind, TransportConfig};
use modlat_dictionary::min_max_normalize;
use modlat_io::read_npy;
use modlat_latent::{TransportMode, Transporter};

fn data_dir() -> PathBuf {
    std::env::var_os("MODLAT_BENCH_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/modlat-bench"))
}

fn load(name: &str) -> Option<Mat<f64>> {
    let path = data_dir().join(format!("{name}.npy"));
    let a = read_npy(&path).ok()?;
    let [n, m] = a.shape[..] else { return None };
    Some(Mat::from_fn(n, m, |i, j| a.data[i * m + j]))
}

fn split(m: usize) -> (Vec<usize>, Vec<usize>) {
    (0..m).partition(|i| (i % 50) % 5 != 2)
}

fn cols(f: &Mat<f64>, idx: &[usize]) -> Mat<f64> {
    Mat::from_fn(f.nrows(), idx.len(), |i, j| f[(i, idx[j])])
}

/// The façade's default method with solver `kind` (the options every front end checks the same way).
fn method(kind: SolverKind) -> Method {
    let config =
        MethodConfig { solve: SolveConfig { solver: kind, ..SolveConfig::default() }, ..MethodConfig::default() };
    config.check().expect("the default options with either solver are valid")
}

fn bench(c: &mut Criterion) {
    let (lm, lbfgs_method) = (method(SolverKind::Lm), method(SolverKind::Lbfgs));
    for (a_name, b_name) in [("wolf0", "wolf1"), ("cat0", "cat1")] {
        let (Some(fa), Some(fb)) = (load(a_name), load(b_name)) else {
            eprintln!("transport bench: {a_name}/{b_name} .npy not found in {}, skipped", data_dir().display());
            continue;
        };
        let (train, test) = split(fa.ncols());
        let (ta, tb) = (cols(&fa, &train), cols(&fb, &train));
        let nv = fa.nrows();
        let mut group = c.benchmark_group("module_build");
        group.sample_size(10);
        group.bench_function(format!("{a_name}/{nv}v/n{}", train.len()), |bch| {
            bch.iter(|| lm.module.build(a_name, "bench", vec![], black_box(ta.as_ref())).map(|m| m.0.n_vertices()))
        });
        group.finish();
        let Ok((a, _)) = lm.module.build(a_name, "bench", vec![], ta.as_ref()) else { continue };
        let Ok((b, _)) = lm.module.build(b_name, "bench", vec![], tb.as_ref()) else { continue };
        let Ok(held) = min_max_normalize(cols(&fa, &test).as_ref()) else { continue };
        {
            // One evaluation of e(c) and ∂e/∂c at a point between two atoms.
            let emb = b.embedding();
            let (n, r) = (emb.embed_dim(), emb.coord_dim());
            let point: Vec<f64> = (0..r).map(|k| 0.7 * emb.atoms()[(k, 0)] + 0.3 * emb.atoms()[(k, 1)]).collect();
            let mut e = vec![0.0; n];
            let mut jac = Mat::<f64>::zeros(n, r);
            let mut group = c.benchmark_group("embedding_eval");
            group.bench_function(format!("{b_name}/embed"), |bch| {
                bch.iter(|| emb.embed_into(black_box(&point), &mut e).map(|_| e[0]))
            });
            group.bench_function(format!("{b_name}/embed_jacobian"), |bch| {
                bch.iter(|| emb.embed_jacobian_into(black_box(&point), &mut e, jac.as_mut()).map(|_| e[0]))
            });
            group.finish();
        }
        let functions: Vec<Vec<f64>> = (0..held.ncols()).map(|j| held.col_as_slice(j).to_vec()).collect();
        let solver = lm.solve.solver();
        let solver = solver.as_ref();
        let pair = format!("{a_name}-{b_name}");
        for (label, efficient) in [("plain", false), ("efficient", true)] {
            let topts = TransportConfig { efficient }.options();
            let mode = topts.mode;
            let mut group = c.benchmark_group("pair_setup");
            group.bench_function(format!("{label}/{pair}/n{}", train.len()), |bch| {
                bch.iter(|| Transporter::new(black_box(&a), &b, &topts).map(|t| t.kept().len()))
            });
            group.finish();
            let Ok(t) = Transporter::new(&a, &b, &topts) else { continue };

            let mut group = c.benchmark_group("transport");
            group.sample_size(10);
            group.throughput(Throughput::Elements(functions.len() as u64));
            group.bench_function(format!("{label}/{pair}/held_out{}/seq", functions.len()), |bch| {
                bch.iter(|| {
                    functions
                        .iter()
                        .map(|f| t.transport(black_box(f), solver).map(|o| o.values[0]).unwrap_or(0.0))
                        .sum::<f64>()
                })
            });
            if mode == TransportMode::Plain {
                group.bench_function(format!("{label}/{pair}/held_out{}/rayon", functions.len()), |bch| {
                    bch.iter(|| t.transport_batch(black_box(held.as_ref()), solver).map(|o| o.0.nrows()))
                });
                // The batch path on one thread: encode and decode as one matrix
                // product each instead of one matrix–vector product per function.
                let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().ok();
                if let Some(pool) = &one {
                    group.bench_function(format!("{label}/{pair}/held_out{}/batch1", functions.len()), |bch| {
                        bch.iter(|| {
                            pool.install(|| t.transport_batch(black_box(held.as_ref()), solver).map(|o| o.0.nrows()))
                        })
                    });
                }
                let lbfgs = lbfgs_method.solve.solver();
                let lbfgs = lbfgs.as_ref();
                group.bench_function(format!("{label}-lbfgs/{pair}/held_out{}/seq", functions.len()), |bch| {
                    bch.iter(|| {
                        functions
                            .iter()
                            .map(|f| t.transport(black_box(f), lbfgs).map(|o| o.values[0]).unwrap_or(0.0))
                            .sum::<f64>()
                    })
                });
                group.bench_function(format!("{label}-lbfgs/{pair}/held_out{}/rayon", functions.len()), |bch| {
                    bch.iter(|| t.transport_batch(black_box(held.as_ref()), lbfgs).map(|o| o.0.nrows()))
                });
                if let Some(pool) = &one {
                    group.bench_function(format!("{label}-lbfgs/{pair}/held_out{}/batch1", functions.len()), |bch| {
                        bch.iter(|| {
                            pool.install(|| t.transport_batch(black_box(held.as_ref()), lbfgs).map(|o| o.0.nrows()))
                        })
                    });
                }
            }
            group.finish();
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
