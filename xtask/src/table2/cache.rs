//! The training descriptors of Table 2, cached per mesh and family under a
//! hash of the code that computes them (this file, the mesh loading and the
//! descriptor crates), so that the page's code can change without
//! recomputing them.

use std::path::Path;

use anyhow::{Context, Result};
use faer::{Mat, MatRef};
use modlat_descriptors::ResolvedSpec;
use serde_json::json;

use super::Config;
use crate::common::cache_dir;
use crate::fig8::Member;

/// A stable file name for a cache key (FNV-1a 64).
fn fnv1a(text: &str) -> u64 {
    modlat_latent::fnv1a(&[text.as_bytes()])
}

/// A cache file: the key's length and bytes, then the values column by
/// column (f64, little-endian).
pub(super) fn encode_block(key: &str, block: MatRef<'_, f64>) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(8 + key.len() + 8 * block.nrows() * block.ncols());
    bytes.extend_from_slice(&(key.len() as u64).to_le_bytes());
    bytes.extend_from_slice(key.as_bytes());
    for j in 0..block.ncols() {
        for v in block.col(j).iter() {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    bytes
}

/// The block of an [`encode_block`] file, if it holds `key` with `n × cols` values.
pub(super) fn decode_block(key: &str, bytes: &[u8], n: usize, cols: usize) -> Option<Mat<f64>> {
    let head = 8 + key.len();
    let stored = u64::from_le_bytes(bytes.get(..8)?.try_into().ok()?) as usize;
    if stored != key.len() || bytes.get(8..head)? != key.as_bytes() || bytes.len() != head + 8 * n * cols {
        return None;
    }
    let v: Vec<f64> =
        bytes[head..].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or_default())).collect();
    Some(Mat::from_fn(n, cols, |i, j| v[j * n + i]))
}

/// The code the training descriptors depend on (reading, scaling and the
/// spectrum of a mesh, the descriptor families, this file's normalisation):
/// their cache is keyed by its fingerprint.
const DESCRIPTOR_CODE: &[&str] = &[
    "crates/mesh",
    "crates/io",
    "crates/laplace",
    "crates/descriptors",
    "crates/geodesic",
    "crates/observe",
    "crates/modlat",
    "xtask/src/common.rs",
    "xtask/src/fig8.rs",
    "xtask/src/table2/cache.rs",
];

/// The training descriptors of one mesh, family by family through a cache
/// under `target/table2-cache/<hash>/`, the hash of the code they depend on
/// ([`DESCRIPTOR_CODE`]) and of the data directory (file key: category,
/// mesh, eigenpairs and the resolved family, stored in the file and checked
/// on reading), so that runs which change the method or add families
/// recompute only what is new, and a code change recomputes everything.
pub(super) fn cached_descriptors(
    config: &Config,
    data: &Path,
    category: &str,
    id: &str,
    member: &Member,
    spec: &ResolvedSpec,
) -> Result<Mat<f64>> {
    let dir = cache_dir("table2", DESCRIPTOR_CODE, &json!({ "data": data }))?;
    let n = member.shape.mesh().n_vertices();
    let keys: Vec<String> = spec
        .families
        .iter()
        .map(|f| Ok(format!("{category}/{id}/k={}/{}", config.k_spectrum, serde_json::to_string(f)?)))
        .collect::<Result<_>>()?;
    let path = |key: &str| dir.join(format!("{:016x}.bin", fnv1a(key)));
    let read = |key: &str, cols: usize| decode_block(key, &std::fs::read(path(key)).ok()?, n, cols);
    let mut parts: Vec<Option<Mat<f64>>> =
        spec.families.iter().zip(&keys).map(|(f, k)| read(k, f.n_columns())).collect();
    let missing: Vec<usize> = (0..parts.len()).filter(|&i| parts[i].is_none()).collect();
    if !missing.is_empty() {
        let todo = ResolvedSpec { families: missing.iter().map(|&i| spec.families[i].clone()).collect() };
        let values = member.shape.descriptors(&todo)?.normalized_min_max()?.values;
        let mut c0 = 0;
        for &i in &missing {
            let cols = spec.families[i].n_columns();
            let block = values.subcols(c0, cols).to_owned();
            c0 += cols;
            let p = path(&keys[i]);
            std::fs::write(&p, encode_block(&keys[i], block.as_ref()))
                .with_context(|| format!("writing {}", p.display()))?;
            parts[i] = Some(block);
        }
    }
    let blocks: Vec<Mat<f64>> = parts.into_iter().flatten().collect();
    let total: usize = blocks.iter().map(|b| b.ncols()).sum();
    let mut out = Mat::zeros(n, total);
    let mut c0 = 0;
    for b in &blocks {
        out.subcols_mut(c0, b.ncols()).copy_from(b);
        c0 += b.ncols();
    }
    Ok(out)
}
