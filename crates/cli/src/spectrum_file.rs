//! The `.npz` layout of a [`Spectrum`], shared by `modlat spectrum` (writes)
//! and every command that takes `--spectrum FILE.npz` (reads).
//!
//! Arrays (float64 unless said otherwise; `numpy.load(path)` reads them):
//! - `evals`: k eigenvalues, ascending;
//! - `evecs`: |V| × k eigenvectors, M-orthonormal;
//! - `mass`: |V|, the lumped mass diagonal (for Galerkin: its row sums);
//! - `mass_kind`: one value, 0 barycentric, 1 voronoi, 2 galerkin;
//! - `residuals`: k relative residuals (omitted when unknown);
//! - for Galerkin only, `mass_rows`, `mass_cols` (int64), `mass_vals`: the
//!   full mass matrix as 0-based COO triplets, so that
//!   `scipy.sparse.coo_matrix((vals, (rows, cols)), shape=(n, n))` rebuilds it;
//! - `vertex_map` (int64, only after `--repair`): for every vertex of the
//!   spectrum, its 0-based index in the input file.
//!
//! Index arrays are read back as int64 or as float64 (the layout of earlier
//! files); every index must be an integer in range, and `mass_kind` exactly
//! 0, 1 or 2 — anything else is refused naming the array.

use std::path::Path;

use anyhow::{Context, bail};
use faer::Mat;
use modlat_io::{NpyArray, NpzArray, RowSink, read_npz_streamed, write_npz_arrays};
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
    let n = spectrum.evecs.nrows();
    // The eigenvectors go to the file column by column (converted to C order in blocks), with
    // no row-major copy of the |V| × k matrix.
    let columns: Vec<&[f64]> = (0..spectrum.evecs.ncols()).map(|j| column(&spectrum.evecs, j)).collect();
    let mut arrays: Vec<(String, NpyArray)> = vec![
        ("evals".into(), NpyArray::vector(spectrum.evals.clone())),
        ("mass".into(), NpyArray::vector(spectrum.mass.diagonal.clone())),
        ("mass_kind".into(), NpyArray::vector(vec![kind_code(spectrum.mass.kind)])),
    ];
    if !spectrum.report.residuals.is_empty() {
        arrays.push(("residuals".into(), NpyArray::vector(spectrum.report.residuals.clone())));
    }
    // Index arrays (int64): the Galerkin triplets' rows and columns, the vertex map.
    let mut indices: Vec<(&str, Vec<i64>)> = Vec::new();
    let to_i64 = |i: usize| i64::try_from(i).context("index does not fit int64");
    if spectrum.mass.kind == MassKind::Galerkin {
        let m = spectrum.mass.matrix.as_ref();
        let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
        for j in 0..m.ncols() {
            for (i, v) in m.row_idx_of_col(j).zip(m.val_of_col(j)) {
                rows.push(to_i64(i)?);
                cols.push(to_i64(j)?);
                vals.push(*v);
            }
        }
        indices.push(("mass_rows", rows));
        indices.push(("mass_cols", cols));
        arrays.push(("mass_vals".into(), NpyArray::vector(vals)));
    }
    if let Some(map) = vertex_map {
        indices.push(("vertex_map", map.iter().map(|&i| to_i64(i)).collect::<anyhow::Result<_>>()?));
    }
    let shapes: Vec<[usize; 1]> = indices.iter().map(|(_, v)| [v.len()]).collect();
    let mut refs: Vec<(&str, NpzArray<'_>)> =
        arrays.iter().map(|(name, a)| (name.as_str(), NpzArray::F64(a))).collect();
    refs.insert(1, ("evecs", NpzArray::Columns { rows: n, columns: &columns }));
    for ((name, data), shape) in indices.iter().zip(&shapes) {
        refs.push((name, NpzArray::I64 { shape, data }));
    }
    write_npz_arrays(path, &refs)?;
    Ok(())
}

/// Column `j` of a faer matrix as a slice (faer stores every column contiguously).
fn column(m: &Mat<f64>, j: usize) -> &[f64] {
    m.col(j).try_as_col_major().map(|c| c.as_slice()).unwrap_or(&[])
}

/// Receives the `evecs` array of a spectrum file straight into a (column-major) faer matrix,
/// block of rows by block of rows, noting the first non-finite entry.
#[derive(Default)]
struct EvecsSink {
    evecs: Option<Mat<f64>>,
    non_finite: Option<(usize, usize)>,
    shape: Vec<usize>,
}

impl RowSink for EvecsSink {
    fn start(&mut self, shape: &[usize]) -> Result<(), String> {
        self.shape = shape.to_vec();
        match *shape {
            [n, k] => {
                self.evecs = Some(Mat::zeros(n, k));
                Ok(())
            }
            _ => Err(format!("evecs must be a |V| x k matrix, its shape is {shape:?}")),
        }
    }

    fn rows(&mut self, first: usize, values: &[f64]) {
        let Some(evecs) = self.evecs.as_mut() else { return };
        let k = evecs.ncols();
        if k == 0 {
            return;
        }
        let rows = values.len() / k;
        for j in 0..k {
            let Some(col) = evecs.as_mut().col_mut(j).try_as_col_major_mut().map(|c| c.as_slice_mut()) else {
                return;
            };
            for (i, x) in col[first..first + rows].iter_mut().enumerate() {
                *x = values[i * k + j];
            }
        }
        if self.non_finite.is_none()
            && let Some(at) = values.iter().position(|v| !v.is_finite())
        {
            self.non_finite = Some((first + at / k, at % k));
        }
    }
}

/// Reads a spectrum written by [`write_spectrum`] (or by numpy with the same arrays).
pub fn read_spectrum(path: &Path) -> anyhow::Result<Spectrum> {
    let mut sink = EvecsSink::default();
    let arrays = read_npz_streamed(path, "evecs", &mut sink)
        .with_context(|| format!("{}: expected a spectrum written by `modlat spectrum`", path.display()))?;
    let get = |name: &str| {
        arrays.iter().find(|(n, _)| n == name).map(|(_, a)| a).with_context(|| {
            format!("{}: no array `{name}` (expected a spectrum written by `modlat spectrum`)", path.display())
        })
    };
    let evals = get("evals")?.data.clone();
    let diagonal = get("mass")?.data.clone();
    let Some(evecs) = sink.evecs else { bail!("{}: no eigenvectors read", path.display()) };
    let (n, k) = (evecs.nrows(), evecs.ncols());
    if k != evals.len() || n != diagonal.len() {
        bail!(
            "{}: inconsistent shapes: evals {}, evecs {:?}, mass {}",
            path.display(),
            evals.len(),
            sink.shape,
            diagonal.len()
        );
    }
    if let Some(i) = diagonal.iter().position(|m| !(m.is_finite() && *m > 0.0)) {
        bail!("{}: mass of vertex {i} is {} (must be positive)", path.display(), diagonal[i]);
    }
    let kind = match arrays.iter().find(|(n, _)| n == "mass_kind").map(|(_, a)| a) {
        None => MassKind::Barycentric,
        Some(code) => match code.data.as_slice() {
            [c] if *c == 0.0 => MassKind::Barycentric,
            [c] if *c == 1.0 => MassKind::Voronoi,
            [c] if *c == 2.0 => MassKind::Galerkin,
            other => bail!(
                "{}: mass_kind is {other:?}, must be one value 0 (barycentric), 1 (voronoi) or 2 (galerkin)",
                path.display()
            ),
        },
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
        // The diagonal matrix directly in CSC form (one entry per column).
        let symbolic = faer::sparse::SymbolicSparseColMat::new_checked(n, n, (0..=n).collect(), None, (0..n).collect());
        SparseMat::new(symbolic, diagonal.clone())
    };
    if let Some((i, j)) = sink.non_finite {
        bail!("{}: evecs entry ({i}, {j}) is not finite", path.display());
    }
    Ok(Spectrum::from_parts(evals, evecs, Mass { kind, diagonal, matrix })?)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use modlat_io::read_npz;
    use modlat_laplace::SpectrumOptions;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("modlat-cli-spectrum-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    /// How many entries of the archive are int64 (`'descr': '<i8'` headers).
    fn int64_entries(path: &Path) -> usize {
        let bytes = std::fs::read(path).unwrap();
        bytes.windows(14).filter(|w| w == b"'descr': '<i8'").count()
    }

    fn galerkin_spectrum() -> Spectrum {
        let mesh = modlat_mesh::primitives::icosphere(1);
        let options = SpectrumOptions { mass: MassKind::Galerkin, ..Default::default() };
        Spectrum::compute(&mesh, 4, &options).unwrap()
    }

    #[test]
    fn index_arrays_are_written_as_int64_and_float64_files_still_read() {
        let spectrum = galerkin_spectrum();
        let n = spectrum.n_vertices();
        let map: Vec<usize> = (0..n).map(|i| i + 2).collect();
        let path = scratch("galerkin.npz");
        write_spectrum(&path, &spectrum, Some(&map)).unwrap();
        // mass_rows, mass_cols and vertex_map: three int64 entries, nothing else.
        assert_eq!(int64_entries(&path), 3);
        let arrays = read_npz(&path).unwrap();
        let get = |name: &str| arrays.iter().find(|(a, _)| a == name).unwrap().1.data.clone();
        assert_eq!(get("vertex_map"), map.iter().map(|&i| i as f64).collect::<Vec<_>>());
        let back = read_spectrum(&path).unwrap();
        assert_eq!(back.mass.kind, MassKind::Galerkin);
        assert_eq!(back.mass.matrix.to_dense(), spectrum.mass.matrix.to_dense());
        assert_eq!(back.evecs, spectrum.evecs);
        // The layout of earlier files (every index as float64) is read the same.
        let old = scratch("galerkin-float64.npz");
        let f64_arrays: Vec<(String, NpyArray)> =
            arrays.iter().map(|(name, a)| (name.clone(), NpyArray::vector(a.data.clone()))).collect();
        let evecs = arrays.iter().find(|(a, _)| a == "evecs").unwrap().1.clone();
        let refs: Vec<(&str, &NpyArray)> =
            f64_arrays.iter().map(|(name, a)| (name.as_str(), if name == "evecs" { &evecs } else { a })).collect();
        modlat_io::write_npz(&old, &refs).unwrap();
        assert_eq!(int64_entries(&old), 0);
        let back_old = read_spectrum(&old).unwrap();
        assert_eq!(back_old.mass.matrix.to_dense(), spectrum.mass.matrix.to_dense());
        assert_eq!(back_old.evals, spectrum.evals);
    }

    #[test]
    fn a_nan_or_non_integer_mass_kind_is_refused_not_read_as_barycentric() {
        let spectrum =
            Spectrum::compute(&modlat_mesh::primitives::icosphere(1), 3, &SpectrumOptions::default()).unwrap();
        let path = scratch("kind.npz");
        write_spectrum(&path, &spectrum, None).unwrap();
        let arrays = read_npz(&path).unwrap();
        assert_eq!(read_spectrum(&path).unwrap().mass.kind, MassKind::Barycentric);
        for bad in [vec![f64::NAN], vec![0.5], vec![3.0], vec![-1.0], vec![f64::INFINITY], vec![0.0, 1.0], vec![]] {
            let kind = NpyArray::vector(bad.clone());
            let refs: Vec<(&str, &NpyArray)> =
                arrays.iter().map(|(name, a)| (name.as_str(), if name == "mass_kind" { &kind } else { a })).collect();
            let bad_path = scratch("bad-kind.npz");
            modlat_io::write_npz(&bad_path, &refs).unwrap();
            let e = read_spectrum(&bad_path).unwrap_err().to_string();
            assert!(e.contains("mass_kind"), "{bad:?}: {e}");
        }
    }
}
