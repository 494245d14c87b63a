//! Loading a collection's shapes (spectra cached), its landmarks, its
//! pairs, the order of addition and the pairwise maps (cached).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use modlat::Shape;
use modlat::consistent::MemberShape;
use modlat::laplace::{EigsMethod, EigsReport, MassKind, Spectrum, mass_matrix};
use modlat::pointmap::PointMapOptions;
use rayon::prelude::*;

use super::cache;
use crate::common::Experiment;

/// One shape of a collection.
pub struct Loaded {
    pub name: String,
    pub shape: Shape,
    pub member: MemberShape,
    /// `.vts` landmarks, 0-based.
    pub landmarks: Vec<usize>,
}

fn unknown_report() -> EigsReport {
    EigsReport {
        method: EigsMethod::Auto,
        sigma: 0.0,
        block_size: 0,
        restarts: 0,
        solves: 0,
        residuals: Vec::new(),
        below_sigma: None,
        interior_fallback: false,
        factor_nnz: 0,
        factor_seconds: 0.0,
        iterate_seconds: 0.0,
    }
}

/// Loads `names` of `dir` with `k` eigenpairs, the spectra from the cache when present.
pub fn load(exp: &Experiment, dir: &Path, names: &[String], k: usize, code: u64) -> Result<Vec<Loaded>> {
    names
        .par_iter()
        .map(|name| -> Result<Loaded> {
            let path = dir.join(format!("{name}.off"));
            let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
            let key = cache::fnv(cache::fnv(code, &bytes), &(k as u64).to_le_bytes());
            let file = cache::dir("spectra").join(format!("{key:016x}.bin"));
            let mesh = modlat::io::read_mesh(&path)?;
            let shape = match cache::read_spectrum(&file) {
                Some((evals, evecs, mass_diag)) if evecs.nrows() == mesh.n_vertices() && evals.len() == k => {
                    let mass = mass_matrix(&mesh, MassKind::Barycentric)?;
                    if mass.diagonal.iter().zip(&mass_diag).any(|(a, b)| a != b) {
                        bail!("{}: cached mass differs from the mesh's", file.display());
                    }
                    Shape::from_parts(name, mesh, Spectrum { evals, evecs, mass, report: unknown_report() })?
                }
                _ => {
                    let t = Instant::now();
                    let shape = Shape::from_mesh(name, mesh, k)?;
                    let s = shape.spectrum();
                    cache::write_spectrum(&file, &s.evals, &s.evecs, &s.mass.diagonal)?;
                    exp.progress(&format!("spectrum of {name}: {:.1} s", t.elapsed().as_secs_f64()));
                    shape
                }
            };
            let landmarks = modlat::io::read_index_map(&dir.join("corres").join(format!("{name}.vts")))?;
            if let Some(v) = landmarks.iter().find(|&&v| v >= shape.n_vertices()) {
                bail!("{name}: landmark {v} beyond {} vertices", shape.n_vertices());
            }
            let member = modlat::network::member_shape(&shape)?;
            Ok(Loaded { name: name.clone(), shape, member, landmarks })
        })
        .collect()
}

/// Pairs of every `every`-th line of a pair list (tab- or space-separated
/// names), those whose both shapes are in `names`.
pub fn read_pairs(path: &Path, names: &[String], every: usize) -> Result<Vec<(String, String)>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut pairs = Vec::new();
    for line in text.lines().filter(|l| !l.trim().is_empty()).step_by(every.max(1)) {
        let mut it = line.split_whitespace();
        let (Some(a), Some(b)) = (it.next(), it.next()) else { bail!("{}: bad line {line:?}", path.display()) };
        if names.iter().any(|n| n == a) && names.iter().any(|n| n == b) {
            pairs.push((a.to_string(), b.to_string()));
        }
    }
    Ok(pairs)
}

/// A fixed shuffle of `0..n` (Fisher–Yates on a 64-bit LCG seeded by `seed`).
pub fn shuffled(n: usize, seed: u64) -> Vec<usize> {
    let mut v: Vec<usize> = (0..n).collect();
    let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    for i in (1..n).rev() {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let j = ((s >> 33) as usize) % (i + 1);
        v.swap(i, j);
    }
    v
}

/// Pairwise maps by (source, target) index: the map and its seconds.
pub type Maps = BTreeMap<(usize, usize), (Vec<usize>, f64)>;

/// The pairwise maps of `pairs` (indices into `shapes`), from the cache when
/// present, else computed (in parallel) and cached. Returns map and seconds per pair.
pub fn pairwise_maps(
    exp: &Experiment,
    shapes: &[Loaded],
    pairs: &[(usize, usize)],
    options: &PointMapOptions,
    code: u64,
) -> Result<Maps> {
    let mut unique: Vec<(usize, usize)> = pairs.to_vec();
    unique.sort_unstable();
    unique.dedup();
    let opt_key = cache::fnv(code, format!("{options:?}").as_bytes());
    let hashes: Vec<u64> = shapes
        .iter()
        .map(|s| {
            let p = s.shape.mesh().positions();
            let mut h = cache::fnv(cache::FNV0, &(p.len() as u64).to_le_bytes());
            for x in p {
                for c in x {
                    h = cache::fnv(h, &c.to_le_bytes());
                }
            }
            for f in s.shape.mesh().faces() {
                for c in f {
                    h = cache::fnv(h, &(*c as u64).to_le_bytes());
                }
            }
            h
        })
        .collect();
    let total = unique.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let computed = std::sync::atomic::AtomicUsize::new(0);
    #[allow(clippy::type_complexity)]
    let out: Vec<((usize, usize), (Vec<usize>, f64))> = unique
        .par_iter()
        .map(|&(a, b)| -> Result<_> {
            let key = cache::fnv(cache::fnv(opt_key, &hashes[a].to_le_bytes()), &hashes[b].to_le_bytes());
            let file: PathBuf = cache::dir("maps").join(format!("{key:016x}.bin"));
            let got = match cache::read_map(&file) {
                Some((m, s)) if m.len() == shapes[a].shape.n_vertices() => (m, s),
                _ => {
                    let (map, seconds) = modlat::network::pairwise(&shapes[a].shape, &shapes[b].shape, options)
                        .with_context(|| format!("pairwise map {} -> {}", shapes[a].name, shapes[b].name))?;
                    cache::write_map(&file, map.images(), seconds)?;
                    computed.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    (map.images().to_vec(), seconds)
                }
            };
            let d = done.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
            if d.is_multiple_of(25) || d == total {
                exp.progress(&format!(
                    "pairwise maps {d}/{total} ({} computed)",
                    computed.load(std::sync::atomic::Ordering::SeqCst)
                ));
            }
            Ok(((a, b), got))
        })
        .collect::<Result<_>>()?;
    Ok(out.into_iter().collect())
}
