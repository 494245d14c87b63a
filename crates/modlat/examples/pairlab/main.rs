//! Scratch harness: point maps on a dataset's pair list, mean geodesic error.
use std::path::{Path, PathBuf};
use std::time::Instant;

use modlat::Shape;
use modlat_geodesic::EdgeGraph;
use modlat_transfer::PointMap;
use rayon::prelude::*;

mod lab;

struct Loaded {
    shape: Shape,
    landmarks: Vec<usize>,
    sym: Vec<usize>,
    graph: EdgeGraph,
    sqrt_area: f64,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let get = |flag: &str, default: &str| -> String {
        args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned().unwrap_or(default.to_string())
    };
    let data = PathBuf::from(get("--data", "../shared/data/faust_5k"));
    let pairs_file = get("--pairs", "test_pairs.txt");
    let every: usize = get("--every", "1").parse().unwrap();
    let limit: usize = get("--limit", "100000").parse().unwrap();
    let k: usize = get("--k", "200").parse().unwrap();
    let step: usize = get("--landmark-step", "5").parse().unwrap();
    let methods: Vec<String> = get("--method", "default").split(',').map(String::from).collect();
    let out = get("--out", "");
    let text = std::fs::read_to_string(data.join(&pairs_file)).unwrap();
    let pairs: Vec<(String, String)> = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let mut it = l.split_whitespace();
            (it.next().unwrap().to_string(), it.next().unwrap().to_string())
        })
        .step_by(every)
        .take(limit)
        .collect();
    let mut names: Vec<String> = pairs.iter().flat_map(|(a, b)| [a.clone(), b.clone()]).collect();
    names.sort();
    names.dedup();
    let t0 = Instant::now();
    let loaded: Vec<Loaded> = names
        .par_iter()
        .map(|n| {
            let shape = Shape::load(data.join(format!("{n}.off")), k).unwrap();
            let landmarks = modlat_io::read_index_map(&data.join("corres").join(format!("{n}.vts"))).unwrap();
            let sym = modlat_io::read_index_map(&data.join("corres").join(format!("{n}.sym.vts"))).unwrap_or_default();
            let graph = EdgeGraph::new(shape.mesh());
            let sqrt_area = shape.mesh().total_area().sqrt();
            Loaded { shape, landmarks, sym, graph, sqrt_area }
        })
        .collect();
    eprintln!("loaded {} shapes in {:.1} s", loaded.len(), t0.elapsed().as_secs_f64());
    let find = |n: &str| names.iter().position(|x| x == n).unwrap();
    let mut json = Vec::new();
    for method in &methods {
        let t0 = Instant::now();
        let results: Vec<(f64, f64, f64, f64, f64, String)> = pairs
            .par_iter()
            .map(|(a, b)| {
                let (s, t) = (&loaded[find(a)], &loaded[find(b)]);
                let tp = Instant::now();
                let (map, mut info, diag) = lab::run(method, &s.shape, &t.shape);
                let secs = tp.elapsed().as_secs_f64();
                let (rf, cov) = lab::reversed_fraction(s.shape.mesh(), t.shape.mesh(), map.images());
                info = format!("rev {rf:.3} det {cov:.2} {info}");
                if !diag.is_empty() && std::env::var_os("LAB_DIAG").is_some() {
                    let (hx, hy) = (lab::hks_si(&s.shape), lab::hks_si(&t.shape));
                    info.push_str(" |");
                    for (n, obj, m) in &diag {
                        let (e, _, ns) = evaluate(m, s, t, step * 4);
                        let (rf, _) = lab::reversed_fraction(s.shape.mesh(), t.shape.mesh(), m.images());
                        let gd = lab::geodesic_distortion(s.shape.mesh(), t.shape.mesh(), m.images(), 64);
                        let hm = lab::hks_mismatch(&hx, &hy, &s.shape.spectrum().mass.diagonal, m.images());
                        info.push_str(&format!(" {n}:{obj:.4}/r{rf:.2}/g{gd:.3}/h{hm:.3}/{e:.3}/{ns:.2}"));
                    }
                }
                let (err, flip, near_sym) = evaluate(&map, s, t, step);
                (err, flip, near_sym, secs, 0.0, info)
            })
            .collect();
        let mut errs = Vec::new();
        for ((a, b), r) in pairs.iter().zip(&results) {
            println!("{method}\t{a}\t{b}\t{:.4}\t{:.4}\t{:.2}\t{:.2}s\t{}", r.0, r.1, r.2, r.3, r.5);
            errs.push(r.0);
            json.push(serde_json::json!({"method": method, "src": a, "dst": b, "err": r.0, "flip": r.1, "near_sym": r.2, "secs": r.3, "info": r.5}));
        }
        let mut sorted = errs.clone();
        sorted.sort_by(f64::total_cmp);
        let mean = errs.iter().sum::<f64>() / errs.len() as f64;
        let above = errs.iter().filter(|&&e| e > 0.1).count();
        let secs: f64 = results.iter().map(|r| r.3).sum::<f64>() / results.len() as f64;
        println!(
            "SUMMARY {method}: pairs {} mean {:.4} median {:.4} above0.1 {} max {:.3} sec/pair {:.2} wall {:.1}",
            errs.len(),
            mean,
            sorted[sorted.len() / 2],
            above,
            sorted[sorted.len() - 1],
            secs,
            t0.elapsed().as_secs_f64()
        );
    }
    if !out.is_empty() {
        std::fs::write(&out, serde_json::to_string_pretty(&json).unwrap()).unwrap();
    }
}

/// Mean error over every `step`-th landmark, the same against the symmetric truth, and the
/// fraction of landmarks nearer the symmetric truth than the truth (by 0.05).
fn evaluate(map: &PointMap, s: &Loaded, t: &Loaded, step: usize) -> (f64, f64, f64) {
    let idx: Vec<usize> = (0..s.landmarks.len().min(t.landmarks.len())).step_by(step).collect();
    let per: Vec<(f64, f64)> = idx
        .iter()
        .map(|&k| {
            let img = map.images()[s.landmarks[k]];
            let e = t.graph.distances_to(t.landmarks[k], &[img]).unwrap()[0] / t.sqrt_area;
            let f = if t.sym.len() > k {
                t.graph.distances_to(t.sym[k], &[img]).unwrap()[0] / t.sqrt_area
            } else {
                f64::NAN
            };
            (e, f)
        })
        .collect();
    let n = per.len() as f64;
    let err = per.iter().map(|p| p.0).sum::<f64>() / n;
    let flip = per.iter().map(|p| p.1).sum::<f64>() / n;
    let near = per.iter().filter(|p| p.1 + 0.05 < p.0).count() as f64 / n;
    (err, flip, near)
}

#[allow(dead_code)]
fn _unused(_: &Path) {}
