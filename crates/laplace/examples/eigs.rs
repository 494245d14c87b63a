//! Solve for the k smallest eigenpairs of a mesh and print what the solver
//! did; with `dense` as third argument also compare with the dense solver.
//!
//! `cargo run --release -p modlat-laplace --example eigs -- MESH K [dense]`
//! (environment: `BS` block size, `SUB` subspace dimension, `TOL` tolerance,
//! `INTERIOR` the interior-shift fraction, 0 to shift below the spectrum,
//! `MODLAT_EIGS_PROFILE=1` for every progress event of the solver on stderr,
//! the last one with the seconds per phase,
//! `MODLAT_EIGS_JSON=FILE` to write seconds, residual and eigenvalues as JSON —
//! used by `benches/python/compare_eigs.py`; it also holds the solve's CPU
//! seconds, all threads, from `/proc/self/stat` where that exists).

use std::error::Error;
use std::time::Instant;

use modlat_laplace::{EigsMethod, EigsOptions, MassKind, cotan_laplacian, eigs, eigs_observed, mass_matrix};
use modlat_observe::Progress;

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|s| s.parse().ok()).unwrap_or(default)
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(path), Some(k)) = (args.get(1), args.get(2)) else {
        return Err("usage: eigs MESH K [dense]".into());
    };
    let k: usize = k.parse()?;
    let mesh = modlat_io::read_mesh(std::path::Path::new(path))?;
    let l = cotan_laplacian(&mesh)?;
    let m = mass_matrix(&mesh, MassKind::Barycentric)?;
    let defaults = EigsOptions::default();
    let options = EigsOptions {
        method: EigsMethod::Lanczos,
        block_size: env_usize("BS", defaults.block_size),
        subspace: env_usize("SUB", defaults.subspace),
        tol: std::env::var("TOL").ok().and_then(|s| s.parse().ok()).unwrap_or(defaults.tol),
        interior_shift: match std::env::var("INTERIOR").ok().and_then(|s| s.parse::<f64>().ok()) {
            Some(f) if f > 0.0 => Some(f),
            Some(_) => None,
            None => defaults.interior_shift,
        },
        ..defaults
    };
    let cpu0 = cpu_seconds();
    let t = Instant::now();
    let profile = std::env::var_os("MODLAT_EIGS_PROFILE").is_some();
    let observer = move |p: &Progress<'_>| {
        if profile {
            eprintln!("{}: {} of {:?} converged {}", p.task, p.done, p.total, p.detail);
        }
    };
    let (evals, _, report) = eigs_observed(&l, &m, k, &options, &observer)?;
    let elapsed = t.elapsed().as_secs_f64();
    let cpu = match (cpu0, cpu_seconds()) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    println!(
        "lanczos: {:.3}s sigma {:.4e} below {:?} fallback {} factor {:.3}s iter {:.3}s restarts {} solves {} factor nnz {} max residual {:.2e}",
        elapsed,
        report.sigma,
        report.below_sigma,
        report.interior_fallback,
        report.factor_seconds,
        report.iterate_seconds,
        report.restarts,
        report.solves,
        report.factor_nnz,
        report.max_residual().unwrap_or(f64::NAN)
    );
    println!("eigenvalues {:.6e} .. {:.6e}", evals[0], evals[k - 1]);
    if let Some(out) = std::env::var_os("MODLAT_EIGS_JSON") {
        let list: Vec<String> = evals.iter().map(|e| format!("{e:e}")).collect();
        let json = format!(
            "{{\"n\": {}, \"k\": {k}, \"seconds\": {}, \"cpu_seconds\": {cpu}, \"factor_seconds\": {}, \"max_residual\": {:e}, \"restarts\": {}, \"solves\": {}, \"evals\": [{}]}}",
            mesh.n_vertices(),
            elapsed,
            report.factor_seconds,
            report.max_residual().unwrap_or(f64::NAN),
            report.restarts,
            report.solves,
            list.join(", ")
        );
        std::fs::write(out, json)?;
    }
    if args.get(3).is_some_and(|s| s == "dense") {
        let t = Instant::now();
        let dense = EigsOptions { method: EigsMethod::Dense, ..Default::default() };
        let (reference, _, _) = eigs(&l, &m, k, &dense)?;
        let worst =
            evals.iter().zip(&reference).map(|(a, b)| (a - b).abs() / b.abs().max(reference[1])).fold(0.0, f64::max);
        println!("dense: {:.3}s, largest relative difference {worst:.2e}", t.elapsed().as_secs_f64());
    }
    Ok(())
}

/// CPU seconds of the whole process so far, all threads (user + system time,
/// fields 14 and 15 of `/proc/self/stat`, in clock ticks of 1/100 s).
fn cpu_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) may hold spaces: count fields after its ')'.
    let rest = text.rsplit_once(')')?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|s| s.parse::<f64>().ok());
    Some((ticks(11)? + ticks(12)?) / 100.0)
}
