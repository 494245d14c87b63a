//! Conversions between numpy arrays and the core's types, and from the
//! core's errors to Python exceptions.

use faer::{Mat, MatRef};
use modlat::mesh::TriMesh;
use numpy::ndarray::{Array1, Array2, ArrayView1, ArrayView2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;

use crate::{ModlatError, NumericalError};

/// The message of an error with its chain of causes (`a: b: c`), without
/// repeating a cause that the message already spells.
pub fn message(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let part = s.to_string();
        if !text.contains(&part) {
            text.push_str(": ");
            text.push_str(&part);
        }
        source = s.source();
    }
    text
}

/// A façade error as a Python exception: `OSError` when a file could not be
/// opened or written (or a collection directory holds no collection, or its
/// lock cannot be taken), `NumericalError` (a `ModlatError`) for a numerical
/// failure ([`modlat::Error::is_numerical`]), `ModlatError` (a `ValueError`) otherwise.
pub fn err(e: modlat::Error) -> PyErr {
    use modlat::collection::CollectionError;
    use modlat::io::IoError;
    let text = message(&e);
    match &e {
        modlat::Error::Io(IoError::Open { .. } | IoError::Write { .. })
        | modlat::Error::Collection(
            CollectionError::Io { .. } | CollectionError::Lock { .. } | CollectionError::NotACollection { .. },
        ) => PyOSError::new_err(text),
        _ if e.is_numerical() => NumericalError::new_err(text),
        _ => ModlatError::new_err(text),
    }
}

/// Any error of a component crate, through the façade's error type.
pub fn to_py<E: Into<modlat::Error>>(e: E) -> PyErr {
    err(e.into())
}

/// A bad argument: `ModlatError` with this message.
pub fn bad(text: impl Into<String>) -> PyErr {
    ModlatError::new_err(text.into())
}

/// The vertex positions (n × 3) of a float64 array view.
pub fn positions(v: ArrayView2<'_, f64>) -> PyResult<Vec<[f64; 3]>> {
    if v.ncols() != 3 {
        return Err(bad(format!("V must have shape (n, 3), got {:?}", v.shape())));
    }
    Ok(v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

/// The triangles (m × 3, 0-based) of an int64 array view.
pub fn faces(f: ArrayView2<'_, i64>) -> PyResult<Vec<[usize; 3]>> {
    if f.ncols() != 3 {
        return Err(bad(format!("F must have shape (m, 3), got {:?}", f.shape())));
    }
    let mut out = Vec::with_capacity(f.nrows());
    for (i, r) in f.rows().into_iter().enumerate() {
        let mut t = [0usize; 3];
        for c in 0..3 {
            t[c] = usize::try_from(r[c]).map_err(|_| bad(format!("F[{i}, {c}] = {} is negative", r[c])))?;
        }
        out.push(t);
    }
    Ok(out)
}

/// A validated mesh from numpy `(V, F)`.
pub fn mesh(v: &PyReadonlyArray2<'_, f64>, f: &PyReadonlyArray2<'_, i64>) -> PyResult<TriMesh> {
    TriMesh::new(positions(v.as_array())?, faces(f.as_array())?).map_err(to_py)
}

/// A faer matrix (copied; any strides) from a float64 view.
pub fn mat(a: ArrayView2<'_, f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
}

/// A faer matrix from a 1-D (one column) or 2-D float64 array; `true` when it was 1-D.
pub fn functions(a: &Bound<'_, PyAny>) -> PyResult<(Mat<f64>, bool)> {
    if let Ok(one) = a.extract::<PyReadonlyArray1<'_, f64>>() {
        let v = one.as_array();
        return Ok((Mat::from_fn(v.len(), 1, |i, _| v[i]), true));
    }
    let two: PyReadonlyArray2<'_, f64> = a.extract()?;
    Ok((mat(two.as_array()), false))
}

/// A numpy float64 array (C order) from a faer matrix.
pub fn array2<'py>(py: Python<'py>, m: MatRef<'_, f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// A numpy float64 vector.
pub fn array1<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    Array1::from_vec(v).into_pyarray(py)
}

/// A numpy int64 vector of indices.
pub fn indices<'py>(py: Python<'py>, v: &[usize]) -> Bound<'py, PyArray1<i64>> {
    Array1::from_iter(v.iter().map(|&i| i as i64)).into_pyarray(py)
}

/// Indices from an int64 vector (negative entries are an error naming the position).
pub fn index_vec(a: ArrayView1<'_, i64>, what: &str) -> PyResult<Vec<usize>> {
    a.iter()
        .enumerate()
        .map(|(i, &x)| usize::try_from(x).map_err(|_| bad(format!("{what}[{i}] = {x} is negative"))))
        .collect()
}

/// Method options from the JSON of a Python dict (`None`: the defaults).
pub fn method_config(json: Option<&str>) -> PyResult<modlat::MethodConfig> {
    match json {
        None => Ok(modlat::MethodConfig::default()),
        Some(text) => serde_json::from_str(text).map_err(|e| bad(format!("invalid method options: {e}"))),
    }
}
