//! The experiment's cache under `target/collection-cache/`: spectra and
//! pairwise point maps, each keyed by a hash of its inputs (the mesh files'
//! bytes, the options) and of the code that computes it (the source files of
//! the crates it runs through and `Cargo.lock`), so a result of other code
//! is never read back.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use faer::Mat;

use crate::common::{code_fingerprint, workspace_root};

/// 64-bit FNV-1a.
pub fn fnv(h: u64, bytes: &[u8]) -> u64 {
    let mut h = h;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The FNV offset basis.
pub const FNV0: u64 = 0xcbf2_9ce4_8422_2325;

/// The hash of the code behind spectra (`spectrum`) or behind the pairwise
/// point maps (`pairwise`): [`code_fingerprint`] of the crates they run through
/// and the façade files they call (relative paths, with the manifests and
/// `Cargo.lock`), so two checkouts of the same code share a cache.
pub fn code_hash(what: &str) -> Result<u64> {
    let scope: &[&str] = match what {
        "spectrum" => &["crates/laplace", "crates/mesh", "crates/io", "crates/observe", "crates/modlat/src/shape.rs"],
        _ => &[
            "crates/laplace",
            "crates/mesh",
            "crates/io",
            "crates/observe",
            "crates/fmap",
            "crates/descriptors",
            "crates/geodesic",
            "crates/transfer",
            "crates/match",
            "crates/modlat/src/shape.rs",
            "crates/modlat/src/pointmap.rs",
            "crates/modlat/src/config.rs",
            "crates/modlat/src/lib.rs",
        ],
    };
    let fingerprint = code_fingerprint(scope)?;
    Ok(fnv(fnv(FNV0, what.as_bytes()), fingerprint.as_bytes()))
}

/// The cache directory of one kind.
pub fn dir(kind: &str) -> PathBuf {
    workspace_root().join("target").join("collection-cache").join(kind)
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    modlat_io::write_bytes_atomic(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// A point map and its seconds, as cached.
pub fn read_map(path: &Path) -> Option<(Vec<usize>, f64)> {
    let b = std::fs::read(path).ok()?;
    if b.len() < 16 || (b.len() - 16) % 4 != 0 {
        return None;
    }
    let n = u64::from_le_bytes(b[0..8].try_into().ok()?) as usize;
    let seconds = f64::from_le_bytes(b[8..16].try_into().ok()?);
    if b.len() != 16 + 4 * n {
        return None;
    }
    let map = b[16..].chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as usize).collect();
    Some((map, seconds))
}

/// Caches a point map and its seconds.
pub fn write_map(path: &Path, map: &[usize], seconds: f64) -> Result<()> {
    let mut b = Vec::with_capacity(16 + 4 * map.len());
    b.extend_from_slice(&(map.len() as u64).to_le_bytes());
    b.extend_from_slice(&seconds.to_le_bytes());
    for &v in map {
        b.extend_from_slice(&(v as u32).to_le_bytes());
    }
    write(path, &b)
}

/// A cached spectrum: evals, evecs (|V| × k), mass diagonal.
pub fn read_spectrum(path: &Path) -> Option<(Vec<f64>, Mat<f64>, Vec<f64>)> {
    let b = std::fs::read(path).ok()?;
    if b.len() < 16 {
        return None;
    }
    let n = u64::from_le_bytes(b[0..8].try_into().ok()?) as usize;
    let k = u64::from_le_bytes(b[8..16].try_into().ok()?) as usize;
    if b.len() != 16 + 8 * (k + n * k + n) {
        return None;
    }
    let f: Vec<f64> = b[16..].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect();
    let evals = f[..k].to_vec();
    let evecs = Mat::from_fn(n, k, |i, j| f[k + j * n + i]);
    let mass = f[k + n * k..].to_vec();
    Some((evals, evecs, mass))
}

/// Caches a spectrum.
pub fn write_spectrum(path: &Path, evals: &[f64], evecs: &Mat<f64>, mass: &[f64]) -> Result<()> {
    let (n, k) = (evecs.nrows(), evecs.ncols());
    let mut b = Vec::with_capacity(16 + 8 * (k + n * k + n));
    b.extend_from_slice(&(n as u64).to_le_bytes());
    b.extend_from_slice(&(k as u64).to_le_bytes());
    for v in evals {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for j in 0..k {
        for i in 0..n {
            b.extend_from_slice(&evecs[(i, j)].to_le_bytes());
        }
    }
    for v in mass {
        b.extend_from_slice(&v.to_le_bytes());
    }
    write(path, &b)
}
