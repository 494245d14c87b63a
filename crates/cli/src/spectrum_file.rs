//! The `.npz` layout of a [`Spectrum`], shared by `modlat spectrum` (writes)
//! and every command that takes `--spectrum FILE.npz` (reads).
//!
//! Arrays (all float64; `numpy.load(path)` reads them):
//! - `evals`: k eigenvalues, ascending;
//! - `evecs`: |V| × k eigenvectors, M-orthonormal;
//! - `mass`: |V|, the lumped mass diagonal (for Galerkin: its row sums);
//! - `mass_kind`: one value, 0 barycentric, 1 voronoi, 2 galerkin;
//! - `residuals`: k relative residuals (omitted when unknown);
//! - for Galerkin only, `mass_rows`, `mass_cols`, `mass_vals`: the full mass
//!   matrix as 0-based COO triplets, so that
//!   `scipy.sparse.coo_matrix((vals, (rows, cols)), shape=(n, n))` rebuilds it;
//! - `vertex_map` (only after `--repair`): for every vertex of the spectrum,
//!   its 0-based index in the input file.

use std::path::Path;

use anyhow::{Context, bail};
use faer::Mat;
use modlat_io::{NpyArray, read_npz, write_npz};
use modlat_laplace::{Mass, MassKind, SparseMat, Spectrum};

fn kind_code(kind: MassKind) -> f64 {
    match kind {
        MassKind::Barycentric => 0.0,
        MassKind::Voronoi => 1.0,
        MassKind::Galerkin => 2.0,
    }
}

/// Writes `spectrum` (and the optional vertex map of a repair) to `path`.
pub fn write_spectrum(path: &Path, spectrum: &Spectrum, vertex_map: Option<&[usize]>) -> anyhow::Result<()> {
    let (n, k) = (spectrum.evecs.nrows(), spectrum.evecs.ncols());
    let evecs: Vec<f64> =
        (0..n).flat_map(|i| (0..k).map(move |j| (i, j))).map(|(i, j)| spectrum.evecs[(i, j)]).collect();
    let mut arrays: Vec<(String, NpyArray)> = vec![
        ("evals".into(), NpyArray::vector(spectrum.evals.clone())),
        ("evecs".into(), NpyArray::matrix(n, k, evecs)?),
        ("mass".into(), NpyArray::vector(spectrum.mass.diagonal.clone())),
        ("mass_kind".into(), NpyArray::vector(vec![kind_code(spectrum.mass.kind)])),
    ];
    if !spectrum.report.residuals.is_empty() {
        arrays.push(("residuals".into(), NpyArray::vector(spectrum.report.residuals.clone())));
    }
    if spectrum.mass.kind == MassKind::Galerkin {
        let m = spectrum.mass.matrix.as_ref();
        let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
        for j in 0..m.ncols() {
            for (i, v) in m.row_idx_of_col(j).zip(m.val_of_col(j)) {
                rows.push(i as f64);
                cols.push(j as f64);
                vals.push(*v);
            }
        }
        arrays.push(("mass_rows".into(), NpyArray::vector(rows)));
        arrays.push(("mass_cols".into(), NpyArray::vector(cols)));
        arrays.push(("mass_vals".into(), NpyArray::vector(vals)));
    }
    if let Some(map) = vertex_map {
        arrays.push(("vertex_map".into(), NpyArray::vector(map.iter().map(|&i| i as f64).collect())));
    }
    let refs: Vec<(&str, &NpyArray)> = arrays.iter().map(|(name, a)| (name.as_str(), a)).collect();
    write_npz(path, &refs)?;
    Ok(())
}

/// Reads a spectrum written by [`write_spectrum`] (or by numpy with the same arrays).
pub fn read_spectrum(path: &Path) -> anyhow::Result<Spectrum> {
    let arrays = read_npz(path)?;
    let get = |name: &str| {
        arrays.iter().find(|(n, _)| n == name).map(|(_, a)| a).with_context(|| {
            format!("{}: no array `{name}` (expected a spectrum written by `modlat spectrum`)", path.display())
        })
    };
    let evals = get("evals")?.data.clone();
    let evecs = get("evecs")?;
    let diagonal = get("mass")?.data.clone();
    let (n, k) = (evecs.rows(), evecs.cols());
    if evecs.shape.len() != 2 || k != evals.len() || n != diagonal.len() {
        bail!(
            "{}: inconsistent shapes: evals {}, evecs {:?}, mass {}",
            path.display(),
            evals.len(),
            evecs.shape,
            diagonal.len()
        );
    }
    if let Some(i) = diagonal.iter().position(|m| !(m.is_finite() && *m > 0.0)) {
        bail!("{}: mass of vertex {i} is {} (must be positive)", path.display(), diagonal[i]);
    }
    let code = arrays.iter().find(|(n, _)| n == "mass_kind").and_then(|(_, a)| a.data.first().copied()).unwrap_or(0.0);
    let kind = match code as i64 {
        0 => MassKind::Barycentric,
        1 => MassKind::Voronoi,
        2 => MassKind::Galerkin,
        other => bail!("{}: unknown mass_kind {other}", path.display()),
    };
    let matrix = if kind == MassKind::Galerkin {
        let (rows, cols, vals) = (get("mass_rows")?, get("mass_cols")?, get("mass_vals")?);
        if rows.data.len() != vals.data.len() || cols.data.len() != vals.data.len() {
            bail!("{}: mass_rows, mass_cols and mass_vals differ in length", path.display());
        }
        let mut triplets = Vec::with_capacity(vals.data.len());
        let index = |x: f64| (x >= 0.0 && x.fract() == 0.0 && x < n as f64).then_some(x as usize);
        for ((r, c), v) in rows.data.iter().zip(&cols.data).zip(&vals.data) {
            let (Some(r), Some(c), true) = (index(*r), index(*c), v.is_finite()) else {
                bail!("{}: mass triplet ({r}, {c}, {v}) is out of range or not finite", path.display());
            };
            triplets.push(faer::sparse::Triplet::new(r, c, *v));
        }
        SparseMat::try_new_from_triplets(n, n, &triplets)
            .map_err(|e| anyhow::anyhow!("{}: mass matrix: {e:?}", path.display()))?
    } else {
        let triplets: Vec<_> = diagonal.iter().enumerate().map(|(i, &m)| faer::sparse::Triplet::new(i, i, m)).collect();
        SparseMat::try_new_from_triplets(n, n, &triplets)
            .map_err(|e| anyhow::anyhow!("{}: mass matrix: {e:?}", path.display()))?
    };
    if let Some(i) = evecs.data.iter().position(|v| !v.is_finite()) {
        bail!("{}: evecs entry ({}, {}) is not finite", path.display(), i / k.max(1), i % k.max(1));
    }
    let evecs = Mat::from_fn(n, k, |i, j| evecs.data[i * k + j]);
    Ok(Spectrum::from_parts(evals, evecs, Mass { kind, diagonal, matrix })?)
}
