//! Ad-hoc check: Lanczos vs dense on a mesh given on the command line.
use std::time::Instant;

use modlat_laplace::{EigsMethod, EigsOptions, MassKind, cotan_laplacian, eigs, mass_matrix};

fn read_off(path: &str) -> modlat_mesh::TriMesh {
    let text = std::fs::read_to_string(path).unwrap();
    let mut it = text.split_whitespace();
    assert_eq!(it.next(), Some("OFF"));
    let nv: usize = it.next().unwrap().parse().unwrap();
    let nf: usize = it.next().unwrap().parse().unwrap();
    it.next();
    let mut p = Vec::new();
    for _ in 0..nv {
        p.push([0, 1, 2].map(|_| it.next().unwrap().parse::<f64>().unwrap()));
    }
    let mut f = Vec::new();
    for _ in 0..nf {
        it.next();
        f.push([0, 1, 2].map(|_| it.next().unwrap().parse::<usize>().unwrap()));
    }
    modlat_mesh::TriMesh::new(p, f).unwrap()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mesh = read_off(&args[1]);
    let k: usize = args[2].parse().unwrap();
    let dense_too = args.get(3).is_some_and(|s| s == "dense");
    let bs: usize = std::env::var("BS").ok().and_then(|s| s.parse().ok()).unwrap_or(8);
    let sub: usize = std::env::var("SUB").ok().and_then(|s| s.parse().ok()).unwrap_or(0);
    let l = cotan_laplacian(&mesh).unwrap();
    let m = mass_matrix(&mesh, MassKind::Barycentric).unwrap();
    let opts = EigsOptions { method: EigsMethod::Lanczos, block_size: bs, subspace: sub, ..Default::default() };
    let t = Instant::now();
    let (ev, _, rep) = eigs(&l, &m, k, &opts).unwrap();
    println!(
        "lanczos: {:.3}s factor {:.3}s iter {:.3}s restarts {} solves {} maxres {:.2e}",
        t.elapsed().as_secs_f64(),
        rep.factor_seconds,
        rep.iterate_seconds,
        rep.restarts,
        rep.solves,
        rep.max_residual().unwrap_or(f64::NAN)
    );
    println!("first {:?}", &ev[..5.min(k)]);
    println!("last {:?}", &ev[k - 3..]);
    if dense_too {
        let t = Instant::now();
        let (ed, _, rep) = eigs(&l, &m, k, &EigsOptions { method: EigsMethod::Dense, ..Default::default() }).unwrap();
        println!("dense: {:.3}s maxres {:.2e}", t.elapsed().as_secs_f64(), rep.max_residual().unwrap_or(f64::NAN));
        let md = ev.iter().zip(&ed).map(|(a, b)| (a - b).abs() / b.abs().max(ed[1])).fold(0.0, f64::max);
        println!("max rel diff {md:.2e}");
    }
}
